//! The simulator's walk-throughs through `tagnav map`: a hand-held walk (two fisheyes at
//! head height, 6-DoF VIO odometry) around the hall's loop, exported by `tagnav sim
//! --walkthrough handheld --export-walkthrough` and mapped from the files (detections
//! JSON lines, Kalibr camchain, TUM odometry, one anchor tag), against the world's tags;
//! and the map plot beside the map.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Median tag position error bound, anchored on the tag seen most (m; measured 59.3 mm for
/// seed 1, 15-59 mm over seeds 1-8: the loop's drift and the anchor's orientation are
/// what is left).
const MAX_MEDIAN_M: f64 = 0.08;
/// Largest tag position error bound (m; measured 99.7 mm).
const MAX_MAX_M: f64 = 0.15;
/// Median error after the best rigid alignment (m; measured 10.4 mm): the map's shape.
const MAX_ALIGNED_MEDIAN_M: f64 = 0.02;
/// Largest tag yaw error (deg; measured 0.98).
const MAX_YAW_DEG: f64 = 1.5;

fn tagnav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(args)
        .output()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-walk-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_hand_held_walk_through_maps_its_tags() {
    let dir = scratch("handheld");
    let o = tagnav(&[
        "sim",
        "--world",
        "hall",
        "--walkthrough",
        "handheld",
        "--seed",
        "1",
        "--export-walkthrough",
        s(&dir),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "detections.jsonl",
        "camchain.yaml",
        "odom.tum",
        "truth.yaml",
        "truth.tum",
        "anchor.yaml",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    // the rig as written: two equidistant cameras
    let rig = tagnav_io::read_camchain(&dir.join("camchain.yaml")).unwrap();
    assert_eq!(rig.cameras.len(), 2);
    assert!(rig
        .cameras
        .iter()
        .all(|c| matches!(c.model.lens, tagnav_core::Lens::Equidistant(_))));
    // the odometry is 6-DoF: the rig bobs and tilts
    let odom = tagnav_io::read_tum(&dir.join("odom.tum")).unwrap();
    let zs: Vec<f64> = odom.poses.iter().map(|p| p.value.translation.z).collect();
    let span =
        zs.iter().copied().fold(f64::MIN, f64::max) - zs.iter().copied().fold(f64::MAX, f64::min);
    assert!(span > 0.03, "height varies by {span} m only");
    let o = tagnav(&[
        "map",
        "--detections",
        s(&dir.join("detections.jsonl")),
        "--cameras",
        s(&dir.join("camchain.yaml")),
        "--odom",
        s(&dir.join("odom.tum")),
        "--anchor",
        s(&dir.join("anchor.yaml")),
        "--pixel-sigma",
        "0.5",
        "--out",
        s(&dir.join("map.yaml")),
        "--report",
        s(&dir.join("report.json")),
        "--compare",
        s(&dir.join("truth.yaml")),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let c = &report["comparison"];
    let truth = tagnav_io::load_tag_map(&dir.join("truth.yaml")).unwrap();
    assert_eq!(
        c["tags"].as_u64().unwrap() as usize,
        truth.len(),
        "every tag mapped"
    );
    let f = |k: &str| c[k].as_f64().unwrap();
    assert!(f("median_m") < MAX_MEDIAN_M, "{c}");
    assert!(f("max_m") < MAX_MAX_M, "{c}");
    assert!(f("aligned_median_m") < MAX_ALIGNED_MEDIAN_M, "{c}");
    assert!(f("max_yaw_deg") < MAX_YAW_DEG, "{c}");
    // the plot beside the map
    for f in ["map.svg", "map.png"] {
        let m = std::fs::metadata(dir.join(f)).unwrap();
        assert!(m.len() > 1000, "{f}: {} bytes", m.len());
    }
    let svg = std::fs::read_to_string(dir.join("map.svg")).unwrap();
    assert!(svg.contains("(anchor)"), "the anchor is marked");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_walk_through_needs_its_folder_and_a_known_kind() {
    let o = tagnav(&["sim", "--world", "hall", "--walkthrough", "handheld"]);
    assert!(!o.status.success());
    let dir = scratch("bad");
    let o = tagnav(&[
        "sim",
        "--walkthrough",
        "swimming",
        "--export-walkthrough",
        s(&dir),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("handheld") && e.contains("planar"), "{e}");
    assert!(!dir.join("detections.jsonl").exists());
}

/// Bound on tagnav's EKF position RMSE on the map built from the first drive (m; measured
/// 3.26 cm over the first 40 s of the second drive, 1.02 cm on the true map).
const MAX_BUILT_MAP_RMSE_M: f64 = 0.05;

#[test]
fn a_drive_localizes_on_the_map_built_from_a_first_drive() {
    let dir = scratch("map-from-walkthrough");
    let o = tagnav(&[
        "sim",
        "--world",
        "hall",
        "--driver",
        "tour",
        "--camera",
        "geometric",
        "--duration",
        "40",
        "--map-from-walkthrough",
        "planar",
        "--out",
        s(&dir),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let built = tagnav_io::load_tag_map(&dir.join("built_map.yaml")).unwrap();
    assert!(built.len() >= 15, "{} tags", built.len());
    assert!(
        dir.join("built_map.png").is_file() && dir.join("walkthrough/detections.jsonl").is_file()
    );
    let metrics = |p: PathBuf| -> f64 {
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        m["methods"]["tagnav"]["ekf"]["rmse_pos_m"]
            .as_f64()
            .unwrap()
    };
    let on_built = metrics(dir.join("metrics.json"));
    let on_true = metrics(dir.join("true-map/metrics.json"));
    assert!(on_built < MAX_BUILT_MAP_RMSE_M, "{stdout}");
    assert!(
        on_true <= on_built,
        "the true map is the better one: {stdout}"
    );
    assert!(
        stdout.contains("on the built map") && stdout.contains("on the true map"),
        "{stdout}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Obstacle-course planar walk-through (waypoints driver), anchored on the tag seen most
/// (tag 15): median tag position error bound (m; measured 4.0 mm for seed 3, 13.8 mm for
/// seed 4). The chain's first view of the anchor is far (about 4.5 m, ~20 px): both
/// ambiguity branches reproject alike there, and the wrong one turned the whole map by
/// about 55 degrees about the anchor (3.0 m median error, 1.17 px RMS on both seeds).
const OBSTACLE_MAX_MEDIAN_M: f64 = 0.02;
/// Largest tag position error bound there (m; measured 6.9 and 17.4 mm).
const OBSTACLE_MAX_MAX_M: f64 = 0.03;
/// Reprojection RMS bound (px; measured 0.67 with 0.5 px corner noise, 1.17 on the
/// wrong branch).
const OBSTACLE_MAX_RMS_PX: f64 = 0.8;

#[test]
fn a_far_first_view_of_the_anchor_does_not_turn_the_map() {
    for seed in ["3", "4"] {
        let dir = scratch(&format!("obstacle-{seed}"));
        let o = tagnav(&[
            "sim",
            "--world",
            "obstacle-course",
            "--driver",
            "waypoints",
            "--walkthrough",
            "planar",
            "--seed",
            seed,
            "--export-walkthrough",
            s(&dir),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = tagnav(&[
            "map",
            "--detections",
            s(&dir.join("detections.jsonl")),
            "--cameras",
            s(&dir.join("camchain.yaml")),
            "--odom",
            s(&dir.join("odom.tum")),
            "--anchor",
            s(&dir.join("anchor.yaml")),
            "--planar",
            "--pixel-sigma",
            "0.5",
            "--no-plot",
            "--out",
            s(&dir.join("map.yaml")),
            "--report",
            s(&dir.join("report.json")),
            "--compare",
            s(&dir.join("truth.yaml")),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap())
                .unwrap();
        let c = &report["comparison"];
        let f = |k: &str| c[k].as_f64().unwrap();
        assert!(c["tags"].as_u64().unwrap() >= 8, "seed {seed}: {c}");
        assert!(f("median_m") < OBSTACLE_MAX_MEDIAN_M, "seed {seed}: {c}");
        assert!(f("max_m") < OBSTACLE_MAX_MAX_M, "seed {seed}: {c}");
        let rms = report["result"]["rms_px"].as_f64().unwrap();
        assert!(rms < OBSTACLE_MAX_RMS_PX, "seed {seed}: {rms} px RMS");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
