#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Partial data is not lost: `tagnav localize` on a recording whose odometry has a gap, or
//! is a header only, or with bad frames, warns (naming the file and what was skipped), goes
//! on with the rest and says in `metrics.json` what was skipped; it fails only when no frame
//! could be used.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tagnav(args: &[String]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(args)
        .output()
        .unwrap()
}

/// A 3 s small-arena recording (rendered frames at 30 Hz, odometry at 150 Hz).
fn recording(root: &Path) -> PathBuf {
    let rec = root.join("rec");
    let out = tagnav(
        &[
            "sim",
            "--duration",
            "3",
            "--seed",
            "3",
            "--out",
            root.join("sim").to_str().unwrap(),
            "--export-recording",
            rec.to_str().unwrap(),
        ]
        .map(String::from),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    rec
}

/// `localize` of `rec` with `images` and `odom`, `--json`; the output, its metrics (when
/// it succeeded) and its stderr.
fn localize(
    rec: &Path,
    images: &Path,
    odom: &Path,
    out: &Path,
) -> (Output, serde_json::Value, String) {
    let p = |n: &str| rec.join(n).to_string_lossy().to_string();
    let args: Vec<String> = vec![
        "localize".into(),
        "--map".into(),
        p("map.yaml"),
        "--camera".into(),
        p("camera.yaml"),
        "--robot".into(),
        p("robot.yaml"),
        "--images".into(),
        images.to_string_lossy().to_string(),
        "--odom".into(),
        odom.to_string_lossy().to_string(),
        "--gt".into(),
        p("gt.tum"),
        "--out".into(),
        out.to_string_lossy().to_string(),
        "--json".into(),
    ];
    let o = tagnav(&args);
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    let json = if o.status.success() {
        serde_json::from_slice(&o.stdout).unwrap()
    } else {
        serde_json::Value::Null
    };
    (o, json, stderr)
}

/// The odometry file's rows (after the header) whose stamp passes `keep`.
fn odom_rows(rec: &Path, keep: impl Fn(f64) -> bool, to: &Path) {
    let text = std::fs::read_to_string(rec.join("odom.csv")).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for l in lines {
        let t: f64 = l.split(',').next().unwrap().parse().unwrap();
        if keep(t) {
            out.push_str(l);
            out.push('\n');
        }
    }
    std::fs::write(to, out).unwrap();
}

#[test]
fn odometry_gaps_and_bad_frames_are_reported_and_skipped() {
    let root = std::env::temp_dir().join(format!("tagnav-partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let rec = recording(&root);
    let images = rec.join("images");
    let (o, whole, stderr) = localize(&rec, &images, &rec.join("odom.csv"), &root.join("l0"));
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    assert!(whole.get("gaps").is_none() && whole.get("skipped_frames").is_none());
    let frames = whole["frames"].as_u64().unwrap();
    assert!(frames > 80, "{frames}");

    // The odometry ends 2 s before the last frame: today's abort becomes a warning.
    let short = root.join("odom_short.csv");
    odom_rows(&rec, |t| t <= 1.0, &short);
    let (o, m, stderr) = localize(&rec, &images, &short, &root.join("l1"));
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("odom_short.csv: no odometry from 1.0"),
        "{stderr}"
    );
    let gaps = m["gaps"].as_array().unwrap();
    assert_eq!(gaps.len(), 1, "{gaps:?}");
    let g = &gaps[0];
    assert!(g["source"].as_str().unwrap().ends_with("odom_short.csv"));
    assert!((g["from"].as_f64().unwrap() - 1.0).abs() < 0.01, "{g}");
    assert!(g["to"].as_f64().unwrap() > 2.9, "{g}");
    // frames more than 1.5 s past the last reading: 2.5 s to 3 s at 30 Hz
    let in_gap = g["frames"].as_u64().unwrap();
    assert!((10..=20).contains(&in_gap), "{g}");
    assert_eq!(
        m["frames"].as_u64().unwrap(),
        frames,
        "every frame localized"
    );
    // the filters give poses over the gap from the tags alone, close to the truth
    let ekf = &m["methods"]["tagnav"]["ekf"];
    assert!(ekf["max_pos_m"].as_f64().unwrap() < 0.1, "{ekf}");
    assert!(root.join("l1").join("tagnav_ekf.tum").exists());

    // A hole of 1.8 s in the middle: the frames inside it with tags alone, the filters
    // again on odometry after it.
    let hole = root.join("odom_hole.csv");
    odom_rows(&rec, |t| !(1.0 < t && t < 2.8), &hole);
    let (o, m, stderr) = localize(&rec, &images, &hole, &root.join("l2"));
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("odom_hole.csv: no odometry from 1.0"),
        "{stderr}"
    );
    let g = &m["gaps"][0];
    assert!((g["to"].as_f64().unwrap() - 2.8).abs() < 0.01, "{g}");
    let in_gap = g["frames"].as_u64().unwrap();
    assert!((50..=56).contains(&in_gap), "{g}");
    assert_eq!(m["frames"].as_u64().unwrap(), frames);

    // A header only: a recording without odometry, said so.
    let header = root.join("odom_header.csv");
    odom_rows(&rec, |_| false, &header);
    let (o, m, stderr) = localize(&rec, &images, &header, &root.join("l3"));
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("odom_header.csv: no odometry readings (a header only)"),
        "{stderr}"
    );
    // no odometry figure, and metrics.json says why (no null)
    assert!(m.get("odometry").is_none(), "{m}");
    assert_eq!(m["missing"]["odometry"], "no odometry was recorded", "{m}");

    // Bad frames: one not an image, one 64x48, one 1200x1600; the others are localized.
    let bad = root.join("bad_images");
    std::fs::create_dir_all(&bad).unwrap();
    for e in std::fs::read_dir(&images).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), bad.join(e.file_name())).unwrap();
    }
    std::fs::write(bad.join("frame_000005.png"), b"not a png").unwrap();
    let small = tagnav_core::GrayImage::filled(64, 48, 128).unwrap();
    tagnav_io::save_gray_png(&small, &bad.join("frame_000006.png")).unwrap();
    let big = tagnav_core::GrayImage::filled(1200, 1600, 128).unwrap();
    tagnav_io::save_gray_png(&big, &bad.join("frame_000007.png")).unwrap();
    let (o, m, stderr) = localize(&rec, &bad, &rec.join("odom.csv"), &root.join("l4"));
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("frame_000005.png: not an image"),
        "{stderr}"
    );
    assert!(
        stderr.contains("frame_000006.png: skipped: image is 64x48, the camera file says 640x480"),
        "{stderr}"
    );
    assert!(
        stderr.contains("frame_000007.png: skipped: image is 1200x1600"),
        "{stderr}"
    );
    assert_eq!(m["skipped_frames"]["unreadable image"], 1);
    assert_eq!(m["skipped_frames"]["image size differs from the camera"], 2);
    assert_eq!(m["frames"].as_u64().unwrap(), frames - 3);

    // Every frame bad: the run cannot do its job.
    let all_bad = root.join("all_bad");
    std::fs::create_dir_all(&all_bad).unwrap();
    std::fs::copy(images.join("times.csv"), all_bad.join("times.csv")).unwrap();
    for e in std::fs::read_dir(&images).unwrap() {
        let name = e.unwrap().file_name();
        if name.to_string_lossy().ends_with(".png") {
            tagnav_io::save_gray_png(&small, &all_bad.join(name)).unwrap();
        }
    }
    let (o, _, stderr) = localize(&rec, &all_bad, &rec.join("odom.csv"), &root.join("l5"));
    assert!(!o.status.success());
    assert!(
        stderr.contains("no frame of the recording could be used"),
        "{stderr}"
    );
    assert!(stderr.contains("64x48"), "{stderr}");
    let _ = std::fs::remove_dir_all(&root);
}
