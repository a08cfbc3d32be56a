#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `metrics.json` of degenerate runs: no `null`, no `NaN`, and every absent figure says why.

use tagnav::metrics_json::{MISSING_KEY, NOT_FINITE};
use tagnav::pipeline::{MethodLog, RunLog, StageTimes};
use tagnav::scenarios::{metrics_of, Metrics, MetricsHead};
use tagnav_core::{LocalizationStatus, Se2};

fn head() -> MetricsHead {
    MetricsHead {
        world: "hand-made".into(),
        driver: "none".into(),
        seed: 0,
        duration_s: 1.0,
        wall_s: 0.0,
        camera: "recording".into(),
        faults: Vec::new(),
        timing: StageTimes::default(),
    }
}

/// A log of two methods with a ground truth every 0.1 s for 1 s.
fn log_with_truth() -> RunLog {
    let mut log = RunLog::default();
    log.methods.resize_with(2, MethodLog::default);
    for i in 0..=10 {
        log.record_truth(f64::from(i) * 0.1, Se2::new(0.1 * f64::from(i), 0.0, 0.0));
    }
    log
}

/// The JSON text, checked for `null` and `NaN`, and parsed.
fn json(m: &Metrics) -> (String, serde_json::Value) {
    let text = m.to_json().unwrap();
    assert!(!text.contains("null"), "{text}");
    assert!(!text.contains("NaN"), "{text}");
    let v = serde_json::from_str(&text).unwrap();
    (text, v)
}

#[test]
fn a_run_without_a_fix_or_a_matched_pose_names_each_missing_figure() {
    let mut log = log_with_truth();
    // thesis: never a fix; tagnav: tag-only poses, none within 0.01 s of the truth
    log.methods[0]
        .status
        .push((0.0, LocalizationStatus::Unlocalized));
    for t in [0.05, 0.55] {
        log.methods[1].tag_only.push(t, Se2::new(0.0, 0.0, 0.0));
    }
    let m = metrics_of(&log, head());
    let (text, v) = json(&m);
    let missing = &v[MISSING_KEY];
    assert!(missing.is_object(), "{text}");
    for (path, says) in [
        ("methods.thesis.ekf", "never got a fix"),
        ("methods.thesis.tag_only", "no frame gave a tag-only pose"),
        (
            "methods.tagnav.tag_only",
            "none of its 2 poses lies within 0.01 s",
        ),
        ("robustness.thesis.first_fix_s", "never got a fix"),
        ("robustness.thesis.max_error_m", "never got a fix"),
        ("robustness.thesis.final_error_m", "never got a fix"),
        ("odometry", "no odometry was recorded"),
    ] {
        let why = missing[path]
            .as_str()
            .unwrap_or_else(|| panic!("{path}: {text}"));
        assert!(why.contains(says), "{path}: {why}");
    }
    // the absent figures are absent, not null
    assert!(v["methods"]["thesis"].get("ekf").is_none(), "{text}");
    assert!(v.get("odometry").is_none(), "{text}");
    assert!(v["robustness"]["thesis"].get("first_fix_s").is_none());
    // the counts that exist are there
    assert_eq!(v["robustness"]["thesis"]["rejected"], 0);
    // and the JSON reads back into the same figures
    let back: Metrics = serde_json::from_str(&text).unwrap();
    assert_eq!(back, m);
}

#[test]
fn a_run_without_ground_truth_says_so() {
    let mut log = RunLog::default();
    log.methods.resize_with(2, MethodLog::default);
    for i in 0..5 {
        let t = f64::from(i) * 0.1;
        log.methods[1].ekf.push(t, Se2::new(0.0, 0.0, 0.0));
        log.odometry.push(t, Se2::new(0.0, 0.0, 0.0));
    }
    let (text, v) = json(&metrics_of(&log, head()));
    for path in [
        "methods.tagnav.ekf",
        "odometry",
        "robustness.tagnav.max_error_m",
    ] {
        assert_eq!(
            v[MISSING_KEY][path], "no ground truth to compare with",
            "{path}: {text}"
        );
    }
}

#[test]
fn a_figure_that_overflows_is_named_not_written_as_null() {
    let mut log = log_with_truth();
    // positions so large that the squared errors overflow to infinity
    for i in 0..=10 {
        let t = f64::from(i) * 0.1;
        log.methods[1].ekf.push(t, Se2::new(1e200, -1e200, 0.0));
    }
    let m = metrics_of(&log, head());
    let ekf = m.methods["tagnav"].ekf.unwrap();
    assert!(ekf.rmse_x_m.is_infinite(), "{ekf:?}");
    let (text, v) = json(&m);
    for field in ["rmse_x_m", "rmse_y_m", "rmse_pos_m"] {
        let path = format!("methods.tagnav.ekf.{field}");
        assert_eq!(v[MISSING_KEY][path.as_str()], NOT_FINITE, "{path}: {text}");
        assert!(v["methods"]["tagnav"]["ekf"].get(field).is_none());
    }
    // the finite figures of the same estimate stay
    assert_eq!(v["methods"]["tagnav"]["ekf"]["n"], 11);
    assert!(v["methods"]["tagnav"]["ekf"]["mae_x_m"].as_f64().unwrap() > 1e199);
}
