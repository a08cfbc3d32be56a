//! Helpers shared by the CLI tests: the binary, scratch directories, JSON-lines output.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

/// The `tagnav` binary under test.
pub fn tagnav() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tagnav"))
}

/// A fresh, empty directory for one test (`suite` and `name` keep tests apart).
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-{suite}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Each stdout line parsed as JSON (a line that is not JSON fails the test).
pub fn json_lines(stdout: &[u8]) -> Vec<Value> {
    String::from_utf8_lossy(stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}")))
        .collect()
}

/// Runs `cmd`, asserts it succeeded (showing its stderr if not), and returns its JSON lines.
pub fn run_ok(cmd: &mut Command) -> Vec<Value> {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    json_lines(&out.stdout)
}

/// Runs the tagnav binary with `args`.
pub fn run(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(args)
        .output()
        .unwrap()
}

/// The JSON a successful run printed.
pub fn run_json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A 3 s simulated small-arena circle (seed 2) exported as a bag into `root`, and what
/// `sim --json` printed: the ROS tests replay it.
pub struct SimBag {
    /// `root/run.mcap`.
    pub bag: PathBuf,
    /// The world's map beside it.
    pub map: PathBuf,
    /// The robot beside it.
    pub robot: PathBuf,
    /// `sim --json`'s figures of the run.
    pub figures: Value,
}

/// Writes the [`SimBag`] into `root` (the run's outputs in `root/sim`).
pub fn sim_bag(root: &std::path::Path) -> SimBag {
    let bag = root.join("run.mcap");
    let out = run(&[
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
        "--export-bag",
        bag.to_str().unwrap(),
        "--json",
    ]);
    SimBag {
        figures: run_json(&out),
        bag,
        map: root.join("run.map.yaml"),
        robot: root.join("run.robot.yaml"),
    }
}

/// `sim --json` and `localize --json` of the same run agree: frame counts, and every
/// method's and the odometry's figures within 1e-6 m (or deg).
pub fn assert_same_figures(sim: &serde_json::Value, loc: &serde_json::Value) {
    assert_eq!(sim["frames"], loc["frames"]);
    assert_eq!(sim["frames_with_tags"], loc["frames_with_tags"]);
    assert!(
        sim["frames_with_tags"].as_u64().unwrap() > 0,
        "no tags seen"
    );
    for method in ["thesis", "tagnav"] {
        for kind in ["tag_only", "ekf"] {
            let (a, b) = (&sim["methods"][method][kind], &loc["methods"][method][kind]);
            assert_eq!(a["n"], b["n"], "{method} {kind}");
            for key in ["rmse_pos_m", "rmse_yaw_deg", "mae_xy_mean_m", "max_pos_m"] {
                let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
                assert!(
                    (x - y).abs() < 1e-6,
                    "{method} {kind} {key}: sim {x}, localize {y}"
                );
            }
        }
    }
    let (x, y) = (
        sim["odometry"]["rmse_pos_m"].as_f64().unwrap(),
        loc["odometry"]["rmse_pos_m"].as_f64().unwrap(),
    );
    assert!((x - y).abs() < 1e-6, "odometry: sim {x}, localize {y}");
}
