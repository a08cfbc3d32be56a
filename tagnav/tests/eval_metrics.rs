#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Metrics on hand-made trajectories whose figures are known by construction, and
//! `tagnav eval` on bad input.

use std::process::Command;
use tagnav::eval::{ape, ApeOptions, PlanarMetrics, EVO_MAX_DIFF_S};
use tagnav_core::{Se2, Se3};

fn tum_line(t: f64, p: Se2) -> String {
    let (s, c) = (p.theta / 2.0).sin_cos();
    format!("{t:.6} {} {} 0 0 0 {s} {c}\n", p.x, p.y)
}

#[test]
fn constant_offset_gives_that_offset_everywhere() {
    // A square path, estimate shifted by (3 cm, -4 cm) and 2 degrees: every position error
    // is 5 cm, x error 3 cm, y error 4 cm, yaw 2 degrees.
    let truth: Vec<(f64, Se2)> = (0..400)
        .map(|i| {
            let t = i as f64 * 0.05;
            (t, Se2::new((t * 0.3).cos(), (t * 0.2).sin(), t * 0.1))
        })
        .collect();
    let est: Vec<(f64, Se2)> = truth
        .iter()
        .map(|(t, p)| {
            (
                *t + 0.004,
                Se2::new(p.x + 0.03, p.y - 0.04, p.theta + 2f64.to_radians()),
            )
        })
        .collect();
    let m = PlanarMetrics::from_trajectories(&truth, &est, EVO_MAX_DIFF_S).unwrap();
    assert_eq!(m.n, 400);
    assert!((m.rmse_pos_m - 0.05).abs() < 1e-9);
    assert!((m.max_pos_m - 0.05).abs() < 1e-9);
    assert!((m.mae_x_m - 0.03).abs() < 1e-9 && (m.rmse_x_m - 0.03).abs() < 1e-9);
    assert!((m.mae_y_m - 0.04).abs() < 1e-9 && (m.rmse_y_m - 0.04).abs() < 1e-9);
    assert!((m.mae_xy_mean_m - 0.035).abs() < 1e-9);
    assert!((m.rmse_yaw_deg - 2.0).abs() < 1e-6);
    // evo's APE on the same poses: every error 5 cm; aligned away completely.
    let as3 =
        |v: &[(f64, Se2)]| -> Vec<(f64, Se3)> { v.iter().map(|(t, p)| (*t, p.to_se3())).collect() };
    let r = ape(&as3(&truth), &as3(&est), ApeOptions::default()).unwrap();
    assert!((r.stats.rmse - 0.05).abs() < 1e-9 && r.stats.std < 1e-9);
    let r = ape(
        &as3(&truth),
        &as3(&est),
        ApeOptions {
            align: true,
            ..ApeOptions::default()
        },
    )
    .unwrap();
    assert!(r.stats.max < 1e-9, "{:?}", r.stats);
}

#[test]
fn estimates_far_from_any_truth_stamp_are_not_counted() {
    let truth: Vec<(f64, Se2)> = (0..10)
        .map(|i| (i as f64, Se2::new(i as f64, 0.0, 0.0)))
        .collect();
    // Two matched (errors 0.1 and 0.3), one 0.5 s away from any truth stamp.
    let est = vec![
        (1.0, Se2::new(1.1, 0.0, 0.0)),
        (2.5, Se2::new(9.0, 9.0, 0.0)),
        (3.005, Se2::new(3.0, 0.3, 0.0)),
    ];
    let m = PlanarMetrics::from_trajectories(&truth, &est, EVO_MAX_DIFF_S).unwrap();
    assert_eq!(m.n, 2);
    assert!((m.mae_x_m - 0.05).abs() < 1e-12);
    assert!((m.mae_y_m - 0.15).abs() < 1e-12);
    assert!((m.rmse_pos_m - (0.05f64).sqrt()).abs() < 1e-12);
    assert!((m.max_pos_m - 0.3).abs() < 1e-12);
}

fn tagnav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn eval_cli_names_the_bad_line_and_fails() {
    let dir = std::env::temp_dir().join(format!("tagnav-eval-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gt = dir.join("gt.tum");
    let est = dir.join("est.tum");
    let mut text = String::from("# t x y z qx qy qz qw\n");
    for i in 0..5 {
        text.push_str(&tum_line(i as f64, Se2::new(i as f64, 0.0, 0.0)));
    }
    std::fs::write(&gt, &text).unwrap();
    std::fs::write(&est, format!("{text}5.0 1.0 2.0 oops 0 0 0 1\n")).unwrap();
    let out = tagnav(&["eval", gt.to_str().unwrap(), est.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("est.tum:7"), "{err}");

    let out = tagnav(&[
        "eval",
        gt.to_str().unwrap(),
        dir.join("missing.tum").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("missing.tum"), "{err}");

    // Nothing in common in time: a clear error, not empty figures.
    let far: String = (0..5)
        .map(|i| tum_line(100.0 + i as f64, Se2::identity()))
        .collect();
    std::fs::write(&est, far).unwrap();
    let out = tagnav(&["eval", gt.to_str().unwrap(), est.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("no matching timestamps"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
