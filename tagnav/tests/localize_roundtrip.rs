#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! A simulated run exported as a recording (`tagnav sim --export-recording`) and localized
//! again (`tagnav localize`) gives the figures of the run itself; bad recordings give
//! errors naming the file and line, and a non-zero exit.

mod common;
use common::{run as tagnav, run_json as json};
use std::path::Path;

fn localize_args(rec: &Path, out: &Path) -> Vec<String> {
    let p = |n: &str| rec.join(n).to_string_lossy().to_string();
    vec![
        "localize".into(),
        "--map".into(),
        p("map.yaml"),
        "--camera".into(),
        p("camera.yaml"),
        "--robot".into(),
        p("robot.yaml"),
        "--images".into(),
        p("images"),
        "--odom".into(),
        p("odom.csv"),
        "--gt".into(),
        p("gt.tum"),
        "--out".into(),
        out.to_string_lossy().to_string(),
        "--json".into(),
    ]
}

#[test]
fn export_then_localize_gives_the_same_figures() {
    let root = std::env::temp_dir().join(format!("tagnav-rec-{}", std::process::id()));
    let rec = root.join("rec");
    let sim = json(&tagnav(&[
        "sim",
        "--world",
        "small-arena",
        "--driver",
        "circle",
        "--duration",
        "3",
        "--seed",
        "2",
        "--out",
        root.join("sim").to_str().unwrap(),
        "--export-recording",
        rec.to_str().unwrap(),
        "--json",
    ]));
    let args = localize_args(&rec, &root.join("loc"));
    let loc = json(&tagnav(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
    ));
    common::assert_same_figures(&sim, &loc);
    assert!(root.join("loc").join("xy.png").is_file());

    // A malformed odometry line: the error names file and line, the exit is non-zero.
    let odom = std::fs::read_to_string(rec.join("odom.csv")).unwrap();
    let mut lines: Vec<&str> = odom.lines().collect();
    lines[5] = "0.1,12,abc";
    std::fs::write(rec.join("odom.csv"), lines.join("\n")).unwrap();
    let out = tagnav(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("odom.csv:6"), "{err}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn missing_files_are_named() {
    let root = std::env::temp_dir().join(format!("tagnav-rec-missing-{}", std::process::id()));
    std::fs::create_dir_all(root.join("images")).unwrap();
    let args = localize_args(&root, &root.join("out"));
    let out = tagnav(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("map.yaml"), "{err}");
    // A times.csv naming an image that is not there.
    std::fs::write(
        root.join("images").join("times.csv"),
        "file,t\nframe_000000.png,0.1\n",
    )
    .unwrap();
    let cam = tagnav_core::CameraModel::d435_640x480();
    std::fs::write(root.join("camera.yaml"), tagnav_io::camera_yaml(&cam)).unwrap();
    std::fs::write(
        root.join("robot.yaml"),
        tagnav_io::robot_yaml(&tagnav_core::RobotConfig::turtlebot2()),
    )
    .unwrap();
    let world = tagnav_sim::World::builtin("small-arena").unwrap();
    std::fs::write(
        root.join("map.yaml"),
        tagnav_io::tag_map_yaml(&world.tag_map()),
    )
    .unwrap();
    let out = tagnav(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("times.csv:2") && err.contains("frame_000000.png"),
        "{err}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}
