//! Odometry forms, motion steps and the wheel error states.

use super::sim::*;
use nalgebra::{Matrix3, Vector3};
use tagnav_core::{Odometry, OdometryReading, RobotConfig, Se2};
use tagnav_estimation::ekf::{Ekf, EkfConfig, ProcessNoise};

/// Drives the same wheel motion and feeds it as ticks, wheel speeds, twists and odometry
/// poses; compares with each other and with the analytic circle.
#[test]
fn odometry_forms_agree_on_the_same_motion() {
    let robot = RobotConfig::turtlebot2();
    let (r, d) = (robot.wheel_radius, robot.wheel_separation);
    let (v, w) = (0.2, 0.4); // circle of radius 0.5 m
    let (wl, wr) = ((v - w * d / 2.0) / r, (v + w * d / 2.0) / r);
    let dt = 0.02;
    let n = 400; // 8 s: 3.2 rad around the circle
    let forms: Vec<Box<dyn Fn(usize) -> OdometryReading>> = vec![
        Box::new(|k| {
            let t = k as f64 * dt;
            let tpr = robot.ticks_per_revolution;
            let to = |phi: f64| (phi * tpr / (2.0 * std::f64::consts::PI)).round() as i64;
            OdometryReading::Ticks {
                left: to(wl * t),
                right: to(wr * t),
            }
        }),
        Box::new(|_| OdometryReading::WheelSpeeds {
            left: wl,
            right: wr,
        }),
        Box::new(|_| OdometryReading::Twist { v, w }),
        Box::new(|k| {
            // an odometry frame rotated and shifted from the map: only relative motion counts
            let t = k as f64 * dt;
            let rr = v / w;
            let local = Se2::new(rr * (w * t).sin(), rr * (1.0 - (w * t).cos()), w * t);
            OdometryReading::Pose(Se2::new(5.0, -3.0, 2.0) * local)
        }),
    ];
    let start = Se2::new(1.0, 2.0, -0.5);
    let mut finals = Vec::new();
    for form in &forms {
        let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
        ekf.set_pose(0.0, start, Matrix3::from_diagonal_element(1e-4))
            .unwrap();
        for k in 0..=n {
            ekf.predict(&Odometry {
                stamp: k as f64 * dt,
                reading: form(k),
            })
            .unwrap();
        }
        finals.push(ekf.belief());
    }
    let t = n as f64 * dt;
    let rr = v / w;
    let analytic = start * Se2::new(rr * (w * t).sin(), rr * (1.0 - (w * t).cos()), w * t);
    for (i, b) in finals.iter().enumerate() {
        let e = pose_error(b, &analytic);
        println!(
            "odometry form {i}: error vs analytic circle {:.2e} m, {:.2e} rad",
            e.xy().norm(),
            e[2].abs()
        );
        // ticks: quantised to 1/2578 rev (0.085 mm); the others are exact
        let tol = if i == 0 { 1e-3 } else { 1e-9 };
        assert!(e.xy().norm() < tol && e[2].abs() < tol, "form {i}: {e}");
    }
    for b in &finals[2..] {
        let dp = (b.covariance - finals[1].covariance).abs().max();
        assert!(dp < 1e-12, "covariances differ by {dp}");
    }
}

#[test]
fn thesis_motion_step_drifts_where_the_exact_arc_does_not() {
    // dead reckoning on a 0.5 m circle at 50 Hz, twist odometry
    let robot = RobotConfig::turtlebot2();
    let (v, w, dt, n) = (0.2, 0.4, 0.02, 400);
    let start = Se2::new(0.0, 0.0, 0.0);
    let mut errors = Vec::new();
    for config in [EkfConfig::default(), EkfConfig::thesis()] {
        let mut ekf = Ekf::new(config, robot).unwrap();
        ekf.set_pose(0.0, start, Matrix3::from_diagonal_element(1e-6))
            .unwrap();
        for k in 0..=n {
            ekf.predict(&Odometry {
                stamp: k as f64 * dt,
                reading: OdometryReading::Twist { v, w },
            })
            .unwrap();
        }
        let t = n as f64 * dt;
        let truth = Se2::new(0.5 * (w * t).sin(), 0.5 * (1.0 - (w * t).cos()), w * t);
        errors.push(ekf.belief().map_from_base.distance(&truth));
    }
    println!(
        "dead reckoning 8 s on a 0.5 m circle at 50 Hz: exact arc {:.1e} m, thesis eq. 3.19 {:.1e} m",
        errors[0], errors[1]
    );
    assert!(errors[0] < 1e-12);
    // eq. 3.19 steps along the final heading: each step lands ds*dth/2 off the arc
    assert!(errors[1] > 1e-3 && errors[1] < 0.05, "{}", errors[1]);
}

#[test]
fn wheel_random_walk_does_not_depend_on_the_odometry_rate() {
    // Driving 1 m straight ahead at 1, 10 and 100 readings: with only the wheel random walk
    // (variance k per metre each wheel rolls) the along-track and heading variances are
    // k / 2 and 2 k / d^2 whatever the rate; the alpha model's shrink with the rate.
    let robot = RobotConfig::turtlebot2();
    let k = 1e-4;
    let d = robot.wheel_separation;
    let run = |config: EkfConfig, steps: usize| {
        let mut ekf = Ekf::new(config, robot).unwrap();
        ekf.set_pose(0.0, Se2::new(0.0, 0.0, 0.0), Matrix3::zeros())
            .unwrap();
        for i in 0..=steps {
            let s = i as f64 / steps as f64;
            ekf.predict(&Odometry {
                stamp: s,
                reading: OdometryReading::Twist { v: 1.0, w: 0.0 },
            })
            .unwrap();
        }
        ekf.belief().covariance
    };
    let wheel = EkfConfig {
        process: ProcessNoise {
            alpha: [0.0; 4],
            per_second: Vector3::zeros(),
            wheel_walk: k,
        },
        wheel_scale_sigma: None,
        ..EkfConfig::default()
    };
    for steps in [1, 10, 100] {
        let p = run(wheel, steps);
        assert!((p[(0, 0)] / (k / 2.0) - 1.0).abs() < 1e-9, "{steps}: {p}");
        assert!(
            (p[(2, 2)] / (2.0 * k / (d * d)) - 1.0).abs() < 1e-9,
            "{steps}: {p}"
        );
    }
    let mut alpha = wheel;
    alpha.process.wheel_walk = 0.0;
    alpha.process.alpha = [0.0, 0.0, k, 0.0];
    let (one, many) = (run(alpha, 1), run(alpha, 100));
    assert!(many[(0, 0)] < 0.02 * one[(0, 0)], "{one} vs {many}");
}

#[test]
fn wheel_scale_errors_are_learned_and_dead_reckoning_improves() {
    // 20 s of a figure eight with fixes, then 10 s without: the filter that estimates the
    // wheel scale errors (drawn at 1 %) knows them to a fraction of their prior spread and
    // drifts far less in the blind 10 s than the same filter taking the odometry as given;
    // its error at the end stays inside its covariance.
    let robot = RobotConfig::turtlebot2();
    let mut with_sum = 0.0;
    let mut without_sum = 0.0;
    let mut nees_sum = 0.0;
    let runs = 20;
    for seed in 0..runs {
        let mut sc = Scenario::new(7000 + seed, 30.0, Path::FigureEight);
        sc.measurements_until = 20.0;
        let run = simulate(&sc, &robot);
        let mut with = Ekf::new(EkfConfig::default(), robot).unwrap();
        run_in_order(&mut with, &run);
        let mut without = Ekf::new(
            EkfConfig {
                wheel_scale_sigma: None,
                ..EkfConfig::default()
            },
            robot,
        )
        .unwrap();
        run_in_order(&mut without, &run);
        let truth = run.truth.last().unwrap();
        let (b, c) = (with.belief(), without.belief());
        with_sum += (b.map_from_base.x - truth.x).hypot(b.map_from_base.y - truth.y);
        without_sum += (c.map_from_base.x - truth.x).hypot(c.map_from_base.y - truth.y);
        let e = pose_error(&b, truth);
        nees_sum += e.dot(&(b.covariance.try_inverse().unwrap() * e));
        assert!(without.wheel_scale().is_none());
        let (eps, p) = with.wheel_scale().unwrap();
        for (k, t) in [run.scale.0, run.scale.1].into_iter().enumerate() {
            let z = (eps[k] - t) / p[(k, k)].sqrt();
            assert!(z.abs() < 4.0, "seed {seed}: eps {} vs {t}, z {z}", eps[k]);
            assert!(p[(k, k)].sqrt() < 0.5 * sc.wheel_scale_sigma);
        }
    }
    let n = runs as f64;
    println!(
        "after 10 s blind: mean position error {:.4} m with scale states, {:.4} m without; \
         mean NEES {:.2}",
        with_sum / n,
        without_sum / n,
        nees_sum / n
    );
    assert!(with_sum < 0.5 * without_sum);
    assert!(nees_sum / n < 6.0);
}

/// After a gap in the odometry, `restart` leaves the filter unlocalized with no odometry
/// reference: a measurement far ahead of the last reading is fused (it would be refused as
/// from another clock before), the next reading predicts nothing, and `forget_odometry`
/// keeps the pose while the reading after the gap does not move it.
#[test]
fn restart_after_an_odometry_gap() {
    use tagnav_core::{LocalizationStatus, PoseMeasurement};
    use tagnav_estimation::ekf::UpdateOutcome;
    use tagnav_estimation::EstimationError;
    let robot = RobotConfig::turtlebot2();
    let ticks = |k: i64| Odometry {
        stamp: k as f64 * 0.1,
        reading: OdometryReading::Ticks {
            left: 100 * k,
            right: 100 * k,
        },
    };
    let z = |stamp: f64, x: f64| PoseMeasurement {
        stamp,
        map_from_base: Se2::new(x, 0.0, 0.0),
        covariance: Matrix3::from_diagonal_element(1e-4),
        tags_used: vec![1],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.3,
    };
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    for k in 0..=10 {
        ekf.predict(&ticks(k)).unwrap();
    }
    ekf.update(&z(1.0, 0.5)).unwrap();
    // 5 s after the last reading: the clocks seem to disagree
    assert!(matches!(
        ekf.update(&z(6.0, 2.0)),
        Err(EstimationError::MeasurementAhead { .. })
    ));
    let accepted = ekf.stats().accepted;
    ekf.restart(6.0).unwrap();
    assert_eq!(ekf.belief().status, LocalizationStatus::Unlocalized);
    assert_eq!(ekf.stats().accepted, accepted, "counters kept");
    // older than the restart: refused
    assert!(matches!(
        ekf.update(&z(5.0, 2.0)).unwrap(),
        UpdateOutcome::TooOld { .. }
    ));
    assert_eq!(
        ekf.update(&z(6.0, 2.0)).unwrap(),
        UpdateOutcome::Initialized
    );
    // the reading after the gap only sets the reference: the wheels' travel over the gap
    // (ticks 10 -> 60) does not move the pose
    ekf.predict(&ticks(60)).unwrap();
    assert!((ekf.belief().map_from_base.x - 2.0).abs() < 1e-9);
    ekf.predict(&ticks(61)).unwrap();
    assert!(
        ekf.belief().map_from_base.x > 2.0,
        "odometry goes on after it"
    );

    let mut dead = Ekf::new(EkfConfig::thesis(), robot).unwrap();
    dead.set_pose(0.0, Se2::identity(), Matrix3::identity() * 1e-9)
        .unwrap();
    for k in 0..=10 {
        dead.predict(&ticks(k)).unwrap();
    }
    let before = dead.belief().map_from_base.x;
    dead.forget_odometry();
    dead.predict(&ticks(60)).unwrap();
    assert_eq!(dead.belief().map_from_base.x, before);
    assert_eq!(dead.belief().status, LocalizationStatus::Localized);
}

/// Odometry far faster than any encoder (10 kHz): the history keeps at most
/// `MAX_HISTORY_EVENTS` events, so a measurement 1 s late (inside `history_seconds`, but
/// beyond the events kept) is refused as too old instead of the history growing with the
/// rate; one inside the kept events is fused late.
#[test]
fn the_history_is_bounded_in_events_too() {
    use tagnav_core::PoseMeasurement;
    use tagnav_estimation::ekf::{UpdateOutcome, MAX_HISTORY_EVENTS};
    let robot = RobotConfig::turtlebot2();
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    ekf.set_pose(0.0, Se2::identity(), Matrix3::from_diagonal_element(1e-4))
        .unwrap();
    let dt = 1e-4;
    for k in 0..20_000 {
        ekf.predict(&Odometry {
            stamp: k as f64 * dt,
            reading: OdometryReading::Ticks {
                left: k / 10,
                right: k / 10,
            },
        })
        .unwrap();
    }
    let z = |stamp: f64| PoseMeasurement {
        stamp,
        map_from_base: Se2::new(0.0, 0.0, 0.0),
        covariance: Matrix3::from_diagonal_element(1e-2),
        tags_used: vec![1],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.3,
    };
    let now = 19_999.0 * dt;
    assert!(matches!(
        ekf.update(&z(now - 1.0)).unwrap(),
        UpdateOutcome::TooOld { .. }
    ));
    let kept = (MAX_HISTORY_EVENTS / 2) as f64 * dt;
    assert!(!matches!(
        ekf.update(&z(now - kept)).unwrap(),
        UpdateOutcome::TooOld { .. }
    ));
    assert_eq!(ekf.stats().late, 1);
}
