//! Golden record: a 3 s small-arena run (circle driver, seed 1, rendered camera) and the
//! detector's output on the shared photos, compared with the committed files in
//! `tests/golden/`. Any change of behaviour (one pixel of one frame, one digit of one
//! metric, one detection) fails here with a diff of the lines that changed.
//!
//! - `sim3_frames.txt`: one line per camera frame: index, stamp, size and the FNV-1a 64
//!   hash of its gray pixels (row-major, one byte per pixel):
//!   `h = 0xcbf29ce484222325; for each byte b: h = (h ^ b) * 0x100000001b3 (mod 2^64)`.
//! - `sim3_metrics.json`: the run's `tagnav sim --json` metrics without wall times
//!   (`wall_s` and `timing` removed).
//! - `detections.jsonl`: per image of `real-tags/images`, `apriltag-test/*.jpg` and
//!   `no-tags/images` (shared data, sorted by path) one line per detection and one per
//!   image, the detector at its defaults (tag36h11, decimate 2).
//!
//! After an intended change, rewrite them with
//! `TAGNAV_BLESS=1 cargo test -p tagnav --test golden` and commit the diff.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use tagnav::scenarios::{run_sim, SimSpec};
use tagnav_core::GrayImage;
use tagnav_vision::{Detector, DetectorConfig};

/// Most differing lines a failure prints.
const MAX_DIFF_LINES: usize = 12;

/// FNV-1a, 64 bits, of `bytes`.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn golden_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("golden")
        .join(name)
}

/// The lines where `expected` and `actual` differ (line by line), at most
/// [`MAX_DIFF_LINES`] of them, as `-` / `+` pairs with line numbers; empty when equal.
fn diff(expected: &str, actual: &str) -> String {
    let (e, a): (Vec<&str>, Vec<&str>) = (expected.lines().collect(), actual.lines().collect());
    let mut out = String::new();
    let mut shown = 0;
    let mut differing = 0;
    for i in 0..e.len().max(a.len()) {
        let (x, y) = (e.get(i), a.get(i));
        if x == y {
            continue;
        }
        differing += 1;
        if shown < MAX_DIFF_LINES {
            shown += 1;
            out.push_str(&format!(
                "line {}:\n  - {}\n  + {}\n",
                i + 1,
                x.unwrap_or(&"(none)"),
                y.unwrap_or(&"(none)")
            ));
        }
    }
    if differing > shown {
        out.push_str(&format!(
            "... and {} more differing lines\n",
            differing - shown
        ));
    }
    if differing > 0 {
        out.insert_str(
            0,
            &format!(
                "{differing} of {} expected lines differ ({} lines now):\n",
                e.len(),
                a.len()
            ),
        );
    }
    out
}

/// Compares `actual` with the golden file `name`, or rewrites it with `TAGNAV_BLESS=1`;
/// the failure message, if any.
fn compare(name: &str, actual: &str) -> Option<String> {
    let path = golden_path(name);
    if std::env::var("TAGNAV_BLESS").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, actual).unwrap();
        println!("blessed {}", path.display());
        return None;
    }
    let expected = match std::fs::read_to_string(&path) {
        Ok(e) => e,
        Err(e) => return Some(format!("{}: {e}", path.display())),
    };
    let d = diff(&expected, actual);
    (!d.is_empty()).then(|| {
        format!(
            "output differs from the golden file {}\n{d}",
            path.display()
        )
    })
}

/// Compares each `(golden file, output)` pair and fails with every mismatch.
fn check(pairs: &[(&str, &str)]) {
    let failures: Vec<String> = pairs.iter().filter_map(|(n, a)| compare(n, a)).collect();
    assert!(
        failures.is_empty(),
        "{}\nIf the change is intended: TAGNAV_BLESS=1 cargo test -p tagnav --test golden, \
         and commit the new files.",
        failures.join("\n")
    );
}

#[test]
fn sim_3s_small_arena_frames_and_metrics() {
    let mut frames = String::new();
    let mut n = 0usize;
    let run = run_sim(&SimSpec::new("small-arena", "circle", 3.0), |view| {
        if let Some(f) = &view.tick.frame {
            let img = f.image.as_ref().expect("rendered camera gives images");
            frames.push_str(&format!(
                "{n:3} t={:?} {}x{} fnv1a64={:016x}\n",
                f.stamp,
                img.width(),
                img.height(),
                fnv1a64(img.data())
            ));
            n += 1;
        }
        Ok(())
    })
    .unwrap();
    assert!(n > 0, "no frames");
    let mut metrics = serde_json::to_value(&run.metrics).unwrap();
    let obj = metrics.as_object_mut().unwrap();
    obj.remove("wall_s");
    obj.remove("timing");
    let metrics = format!("{}\n", serde_json::to_string_pretty(&metrics).unwrap());
    check(&[
        ("sim3_frames.txt", &frames),
        ("sim3_metrics.json", &metrics),
    ]);
}

/// The shared photos, sorted by path relative to the data folder.
fn photos(data: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for (folder, ext) in [
        ("real-tags/images", None),
        ("apriltag-test", Some("jpg")),
        ("no-tags/images", None),
    ] {
        let dir = data.join(folder);
        let entries = std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for e in entries {
            let p = e.unwrap().path();
            let wanted = match ext {
                Some(x) => p.extension().is_some_and(|y| y == x),
                None => true,
            };
            if p.is_file() && wanted {
                let name = p.file_name().unwrap().to_string_lossy().to_string();
                out.push(format!("{folder}/{name}"));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn detections_on_the_shared_photos() {
    let Some(data) = tagnav_testdata::shared_data(env!("CARGO_MANIFEST_DIR")) else {
        return;
    };
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    let mut lines = String::new();
    for file in photos(&data) {
        let img = image::open(data.join(&file))
            .unwrap_or_else(|e| panic!("{file}: {e}"))
            .to_luma8();
        let (w, h) = (img.width() as usize, img.height() as usize);
        let g = GrayImage::from_vec(w, h, img.into_raw()).unwrap();
        let dets = det.detect(&g).unwrap();
        for d in &dets {
            let corners: Vec<[f64; 2]> = d.corners.iter().map(|p| [p.x, p.y]).collect();
            let v = serde_json::json!({"type": "detection", "file": file,
                "family": d.family.name(), "id": d.id, "hamming": d.hamming,
                "decision_margin": d.decision_margin, "center": [d.center.x, d.center.y],
                "corners": corners});
            lines.push_str(&format!("{v}\n"));
        }
        let v = serde_json::json!({"type": "image", "file": file, "width": w, "height": h,
            "n_detections": dets.len()});
        lines.push_str(&format!("{v}\n"));
    }
    check(&[("detections.jsonl", &lines)]);
}

#[test]
fn diff_names_the_lines_that_changed() {
    assert_eq!(diff("a\nb\n", "a\nb\n"), "");
    let d = diff("a\nb\nc\n", "a\nB\n");
    assert!(
        d.starts_with("2 of 3 expected lines differ (2 lines now):"),
        "{d}"
    );
    assert!(d.contains("line 2:\n  - b\n  + B\n"), "{d}");
    assert!(d.contains("line 3:\n  - c\n  + (none)\n"), "{d}");
}

#[test]
fn fnv1a64_known_values() {
    // The published FNV-1a 64 test vectors.
    assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
}
