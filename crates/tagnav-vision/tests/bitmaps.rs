#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `TagFamily::render` against the official AprilTag bitmaps (AprilRobotics/apriltag-imgs,
//! copied to `shared/data/tag-images/`, one pixel per cell), pixel for pixel.

use std::path::Path;
use tagnav_core::TagFamilyKind;

/// (folder, file prefix, family) of every family with official bitmaps in the shared data.
const SETS: [(&str, &str, TagFamilyKind); 5] = [
    ("tag36h11", "tag36_11_", TagFamilyKind::Tag36h11),
    (
        "tagStandard41h12",
        "tag41_12_",
        TagFamilyKind::TagStandard41h12,
    ),
    ("tag25h9", "tag25_09_", TagFamilyKind::Tag25h9),
    ("tag16h5", "tag16_05_", TagFamilyKind::Tag16h5),
    ("tagCircle21h7", "tag21_07_", TagFamilyKind::TagCircle21h7),
];

#[test]
fn render_matches_official_bitmaps() {
    let Some(data) = tagnav_testdata::shared_data(env!("CARGO_MANIFEST_DIR")) else {
        println!("SKIP render_matches_official_bitmaps: shared/data not found");
        return;
    };
    let root = data.join("tag-images");
    if !root.is_dir() {
        println!(
            "SKIP render_matches_official_bitmaps: {} missing",
            root.display()
        );
        return;
    }
    let mut checked = 0;
    for (folder, prefix, kind) in SETS {
        let family = kind.family();
        let mut files: Vec<_> = std::fs::read_dir(root.join(folder))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "png"))
            .collect();
        files.sort();
        assert!(!files.is_empty(), "no bitmaps in {folder}");
        for path in files {
            let id = id_of(&path, prefix);
            let official = image::open(&path).unwrap().to_rgba8();
            let rendered = family.render(id).unwrap();
            assert_eq!(
                official.width() as usize,
                rendered.size,
                "{}",
                path.display()
            );
            assert_eq!(
                official.height() as usize,
                rendered.size,
                "{}",
                path.display()
            );
            for (x, y, px) in official.enumerate_pixels() {
                let [r, g, b, a] = px.0;
                if a == 0 {
                    // Transparent corner cells of tagCircle21h7: no cell. The renderer
                    // leaves them black (outside the white ring); nothing to compare.
                    continue;
                }
                assert!(
                    r == g && g == b && (r == 0 || r == 255),
                    "{}: grey pixel",
                    path.display()
                );
                assert_eq!(
                    rendered.is_white(x as usize, y as usize),
                    r == 255,
                    "{} {kind} id {id}: cell ({x},{y})",
                    path.display()
                );
            }
            checked += 1;
        }
    }
    println!("checked {checked} official bitmaps");
    assert!(checked >= 60);
}

fn id_of(path: &Path, prefix: &str) -> u32 {
    let stem = path.file_stem().unwrap().to_str().unwrap();
    stem.strip_prefix(prefix).unwrap().parse().unwrap()
}
