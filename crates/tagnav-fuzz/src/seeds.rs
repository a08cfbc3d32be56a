//! The seed inputs of each target, made from the repository's own valid files and from
//! small generated images; `fuzz seed-corpus` writes them to `corpus/<target>/`.
//!
//! A seed named `valid-*` must be accepted by its target unmutated (the smoke test checks
//! it): the harness then still reaches the readers' success paths.

use std::path::{Path, PathBuf};
use tagnav_core::TagFamilyKind;
use tagnav_io::recording::times_csv::{times_csv, FrameEntry};

/// The repository's root (two levels above this crate).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The committed corpus folder of `target`.
pub fn corpus_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("corpus")
        .join(target)
}

/// The images folder the `times_csv` target resolves file names in (its frames exist).
pub const FRAMES_DIR: &str = "examples/recording/images";

/// Pixels per tag cell of the generated tag image.
const CELL_PX: usize = 5;
/// White margin around the generated tag (px).
const MARGIN_PX: usize = 10;
/// The tag36h11 id drawn in the generated image.
pub const SEED_TAG_ID: u32 = 7;

/// A tag36h11 tag ([`SEED_TAG_ID`]) on white, 8-bit gray: (width, height, pixels).
pub fn tag_pixels() -> Result<(usize, usize, Vec<u8>), String> {
    let bitmap = TagFamilyKind::Tag36h11
        .family()
        .render(SEED_TAG_ID)
        .map_err(|e| e.to_string())?;
    let side = bitmap.size * CELL_PX + 2 * MARGIN_PX;
    let mut px = vec![230u8; side * side];
    for y in MARGIN_PX..side - MARGIN_PX {
        for x in MARGIN_PX..side - MARGIN_PX {
            let (cx, cy) = ((x - MARGIN_PX) / CELL_PX, (y - MARGIN_PX) / CELL_PX);
            px[y * side + x] = if bitmap.is_white(cx, cy) { 230 } else { 25 };
        }
    }
    Ok((side, side, px))
}

fn encode(
    w: usize,
    h: usize,
    px: &[u8],
    color: image::ExtendedColorType,
    format: image::ImageFormat,
) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    let (w, h) = (w as u32, h as u32);
    match format {
        image::ImageFormat::Png => image::codecs::png::PngEncoder::new(&mut out)
            .write_image(px, w, h, color)
            .map_err(|e| e.to_string())?,
        image::ImageFormat::Jpeg => {
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
                .write_image(px, w, h, color)
                .map_err(|e| e.to_string())?
        }
        _ => image::codecs::pnm::PnmEncoder::new(&mut out)
            .write_image(px, w, h, color)
            .map_err(|e| e.to_string())?,
    }
    Ok(out)
}

fn read(path: PathBuf) -> Result<(String, Vec<u8>), String> {
    let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let part = |p: Option<&Path>| {
        p.and_then(Path::file_name)
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let (dir, name) = (part(path.parent()), part(Some(&path)));
    Ok((format!("valid-{dir}-{name}"), bytes))
}

/// The CDR bytes of each message of `rosbags_fixture.jsonl` (its `"cdr"` hex field).
fn fixture_cdr() -> Result<Vec<(String, Vec<u8>)>, String> {
    let path = repo_root().join("crates/tagnav-io/tests/data/rosbags_fixture.jsonl");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let field = |key: &str| {
            let start = line.find(&format!("\"{key}\": \""))? + key.len() + 5;
            let len = line.get(start..)?.find('"')?;
            line.get(start..start + len)
        };
        let (Some(hex), Some(ty)) = (field("cdr"), field("type")) else {
            continue;
        };
        let bytes: Option<Vec<u8>> = (0..hex.len() / 2)
            .map(|k| u8::from_str_radix(hex.get(2 * k..2 * k + 2)?, 16).ok())
            .collect();
        let short = ty.rsplit('/').next().unwrap_or(ty);
        let seen = |b: &Vec<u8>| out.iter().any(|(_, o): &(String, Vec<u8>)| o == b);
        if let Some(bytes) = bytes.filter(|b| b.len() <= 4096 && !seen(b)) {
            out.push((format!("valid-{i:02}-{short}.cdr"), bytes));
        }
    }
    Ok(out)
}

/// Lines of `examples/map/detections.jsonl` in the `detections` seed.
const DETECTIONS_SEED_LINES: usize = 24;

/// The seeds of `target` (name, bytes).
pub fn seeds(target: &str) -> Result<Vec<(String, Vec<u8>)>, String> {
    let root = repo_root();
    let files = |names: &[&str]| -> Result<Vec<(String, Vec<u8>)>, String> {
        names.iter().map(|n| read(root.join(n))).collect()
    };
    match target {
        "bag" => files(&[
            "crates/tagnav-io/tests/data/mcap_zstd.mcap",
            "crates/tagnav-io/tests/data/mcap_lz4.mcap",
        ]),
        "cdr" => fixture_cdr(),
        "image" => {
            use image::{ExtendedColorType as C, ImageFormat as F};
            let (w, h, px) = tag_pixels()?;
            let rgb: Vec<u8> = (0..16 * 12 * 3).map(|i| (i * 37 % 251) as u8).collect();
            Ok(vec![
                ("valid-tag.png".into(), encode(w, h, &px, C::L8, F::Png)?),
                ("valid-tag.jpg".into(), encode(w, h, &px, C::L8, F::Jpeg)?),
                ("valid-tag.pgm".into(), encode(w, h, &px, C::L8, F::Pnm)?),
                (
                    "valid-rgb.png".into(),
                    encode(16, 12, &rgb, C::Rgb8, F::Png)?,
                ),
                (
                    "valid-rgb.jpg".into(),
                    encode(16, 12, &rgb, C::Rgb8, F::Jpeg)?,
                ),
            ])
        }
        "camera" => files(&[
            "examples/config/camera.yaml",
            "examples/config/camera_opencv.yaml",
        ]),
        "camchain" => files(&["examples/config/camchain.yaml"]),
        "detections" => {
            // the first lines of the mapping example: a whole file is too long to mutate well
            let (_, bytes) = read(root.join("examples/map/detections.jsonl"))?;
            let head: Vec<u8> = bytes
                .split_inclusive(|&b| b == b'\n')
                .take(DETECTIONS_SEED_LINES)
                .flatten()
                .copied()
                .collect();
            Ok(vec![("valid-map-detections-head.jsonl".into(), head)])
        }
        "tag_map" => files(&["examples/config/map.yaml"]),
        "robot" => files(&[
            "examples/config/robot.yaml",
            "examples/recording/robot.yaml",
        ]),
        "world" => files(&["worlds/small-arena.yaml", "worlds/obstacle-course.yaml"]),
        "tum" => files(&["examples/recording/gt.tum"]),
        "odometry_csv" => files(&[
            "examples/recording/odom_pose.csv",
            "examples/recording/odom_ticks.csv",
            "examples/recording/odom_twist.csv",
        ]),
        "times_csv" => {
            let frames: Vec<FrameEntry> = (0..3)
                .map(|i| FrameEntry {
                    path: PathBuf::from(format!("frame_{i:06}.png")),
                    stamp: 0.1 * f64::from(i),
                    arrival: 0.1 * f64::from(i) + 0.02,
                })
                .collect();
            Ok(vec![(
                "valid-times.csv".into(),
                times_csv(&frames).into_bytes(),
            )])
        }
        "detector" => {
            let (w, h, px) = tag_pixels()?;
            let mut out = Vec::new();
            for cfg in 0u8..2 {
                let mut b = vec![cfg];
                b.extend_from_slice(&(w as u16).to_le_bytes());
                b.extend_from_slice(&px);
                debug_assert_eq!(b.len(), 3 + w * h);
                out.push((format!("valid-tag-cfg{cfg}.gray"), b));
            }
            Ok(out)
        }
        other => Err(format!("no target {other:?}")),
    }
}
