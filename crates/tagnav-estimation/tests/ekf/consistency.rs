//! Consistency over Monte Carlo runs, outlier gating, kidnapping and initialisation.

use super::sim::*;
use nalgebra::{Matrix3, Vector3};
use tagnav_core::{LocalizationStatus, PoseMeasurement, Rng, RobotConfig, Se2};
use tagnav_estimation::ekf::{Ekf, EkfConfig, UpdateOutcome};

#[test]
fn nees_is_consistent_over_100_monte_carlo_runs() {
    let robot = RobotConfig::turtlebot2();
    let runs = 100;
    let duration = 12.0;
    let every = 10; // NEES every 0.1 s
    let steps = (duration * ODOM_HZ) as usize + 1;
    let mut sum = vec![0.0; steps];
    let mut count = vec![0usize; steps];
    for seed in 0..runs {
        let path = if seed % 2 == 0 {
            Path::Circle
        } else {
            Path::FigureEight
        };
        let run = simulate(&Scenario::new(1000 + seed, duration, path), &robot);
        let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
        let (beliefs, _) = run_in_order(&mut ekf, &run);
        // from 0.5 s on: the camera's time offset (drawn from the filter's prior, 50 ms)
        // may hold the first frame back by a tenth of a second
        for k in (5 * every..steps).step_by(every) {
            let b = &beliefs[k];
            assert_ne!(b.status, LocalizationStatus::Unlocalized);
            let p = b.covariance;
            assert!((p - p.transpose()).norm() < 1e-12 * p.norm());
            assert!(p.symmetric_eigenvalues().min() > 0.0, "P not PD: {p}");
            let e = pose_error(b, &run.truth[k]);
            sum[k] += e.dot(&(p.try_inverse().unwrap() * e));
            count[k] += 1;
        }
    }
    let dof = 3.0 * runs as f64;
    let lo = chi2_quantile(-1.959964, dof) / runs as f64;
    let hi = chi2_quantile(1.959964, dof) / runs as f64;
    let means: Vec<f64> = (0..steps)
        .filter(|&k| count[k] > 0)
        .map(|k| sum[k] / count[k] as f64)
        .collect();
    let overall = means.iter().sum::<f64>() / means.len() as f64;
    let inside =
        means.iter().filter(|m| (lo..=hi).contains(*m)).count() as f64 / means.len() as f64;
    println!(
        "NEES over {runs} runs: time-averaged mean {overall:.3} (3 dof), 95 % band of the \
         {runs}-run mean [{lo:.3}, {hi:.3}], {:.1} % of {} sample times inside",
        100.0 * inside,
        means.len()
    );
    assert!((lo..=hi).contains(&overall), "mean NEES {overall}");
    assert!(
        inside >= 0.85,
        "only {inside} of the sample times inside the band"
    );
}

fn outlier_figures(config: EkfConfig, seed: u64) -> (f64, f64, Ekf) {
    let robot = RobotConfig::turtlebot2();
    let mut sc = Scenario::new(seed, 60.0, Path::FigureEight);
    let clean = simulate(&sc, &robot);
    sc.outlier_rate = 0.1;
    let dirty = simulate(&sc, &robot);
    // Same truth and odometry, different measurements only where outliers were drawn.
    assert_eq!(clean.truth, dirty.truth);
    let mut e1 = Ekf::new(config, robot).unwrap();
    let (b1, _) = run_in_order(&mut e1, &clean);
    let mut e2 = Ekf::new(config, robot).unwrap();
    let (b2, _) = run_in_order(&mut e2, &dirty);
    (
        position_rmse(&b1, &clean.truth, 1.0),
        position_rmse(&b2, &dirty.truth, 1.0),
        e2,
    )
}

#[test]
fn outliers_are_gated_and_the_thesis_filter_is_not() {
    let seed = 77;
    let (clean, dirty, ekf) = outlier_figures(EkfConfig::default(), seed);
    let (th_clean, th_dirty, _) = outlier_figures(EkfConfig::thesis(), seed);
    let stats = ekf.stats();
    println!(
        "position RMSE, 10 % outliers of 0.5-2 m: tagnav {:.4} m clean, {:.4} m with outliers \
         (x{:.3}); thesis {:.4} m clean, {:.4} m with outliers (x{:.3}); tagnav stats {stats:?}",
        clean,
        dirty,
        dirty / clean,
        th_clean,
        th_dirty,
        th_dirty / th_clean
    );
    assert!(dirty <= 1.2 * clean, "tagnav {dirty} vs {clean}");
    assert!(
        th_dirty >= 3.0 * th_clean,
        "thesis {th_dirty} vs {th_clean}"
    );
    assert!(th_dirty >= 3.0 * dirty);
    // about 10 % of 1200 measurements rejected (outliers plus 1 % of good ones), no false
    // relocalization
    assert!(stats.rejected >= 100 && stats.rejected <= 160, "{stats:?}");
    assert_eq!(stats.reinitializations, 0);
}

#[test]
fn kidnapped_robot_is_relocalized_within_5_measurements() {
    let robot = RobotConfig::turtlebot2();
    let mut sc = Scenario::new(5, 30.0, Path::Circle);
    sc.kidnap_at = Some(15.0);
    sc.kidnap_by = (2.0, 0.0);
    let run = simulate(&sc, &robot);
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    let mut j = 0;
    let mut after_kidnap = 0usize;
    let mut relocalized_at = None;
    let mut outcomes = Vec::new();
    for (k, o) in run.odometry.iter().enumerate() {
        while j < run.measurements.len() && run.measurements[j].stamp < o.stamp {
            let m = &run.measurements[j];
            let out = ekf.update(m).unwrap();
            if m.stamp >= 15.0 {
                after_kidnap += 1;
                outcomes.push(out);
                if relocalized_at.is_none() && out == UpdateOutcome::Reinitialized {
                    relocalized_at = Some(after_kidnap);
                    let b = ekf.belief();
                    assert_eq!(b.status, LocalizationStatus::Relocalized);
                    // right away near the truth (the state sits at the previous odometry
                    // time, < 10 ms before the measurement)
                    let e = pose_error(&b, &run.truth[k - 1]);
                    println!(
                        "error right after re-initialisation: {:.3} m",
                        e.xy().norm()
                    );
                    assert!(e.xy().norm() < 0.12, "{e}");
                }
            }
            j += 1;
        }
        ekf.predict(o).unwrap();
        if o.stamp < 15.0 && o.stamp > 1.0 {
            let e = pose_error(&ekf.belief(), &run.truth[k]);
            assert!(e.xy().norm() < 0.15, "before kidnap at {}: {e}", o.stamp);
        }
    }
    let n = relocalized_at.expect("never relocalized");
    let last = run.odometry.len() - 1;
    let e = pose_error(&ekf.belief(), &run.truth[last]);
    println!(
        "kidnapped 2 m at 15 s: relocalized at measurement {n} after the jump; outcomes {:?}; \
         final error {:.3} m; stats {:?}",
        &outcomes[..n.min(outcomes.len())],
        e.xy().norm(),
        ekf.stats()
    );
    assert!(n <= 5);
    assert_eq!(ekf.stats().reinitializations, 1);
    assert!(e.xy().norm() < 0.15);
    assert_eq!(ekf.belief().status, LocalizationStatus::Localized);
}

/// The measurement after the jump at which a kidnapped filter re-initialises.
fn relocalized_after_kidnap(meas_scale: f64) -> Option<usize> {
    let robot = RobotConfig::turtlebot2();
    let mut sc = Scenario::new(5, 20.0, Path::Circle);
    sc.kidnap_at = Some(10.0);
    sc.kidnap_by = (2.0, 0.0);
    sc.meas_scale = meas_scale;
    let run = simulate(&sc, &robot);
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    let (mut j, mut after) = (0, 0);
    for o in &run.odometry {
        while j < run.measurements.len() && run.measurements[j].stamp < o.stamp {
            let m = &run.measurements[j];
            let out = ekf.update(m).unwrap();
            if m.stamp >= 10.0 {
                after += 1;
                if out == UpdateOutcome::Reinitialized {
                    return Some(after);
                }
            }
            j += 1;
        }
        ekf.predict(o).unwrap();
    }
    None
}

#[test]
fn precise_measurements_relocalize_a_kidnapped_robot_sooner() {
    // Fixes good to 2-6 mm (the pipeline's near tags): two agreeing ones are a kidnap.
    let precise = relocalized_after_kidnap(0.1);
    // Fixes of 4-12 cm (far lone tags, whose mirror poses repeat): the full count of 4.
    let vague = relocalized_after_kidnap(2.0);
    println!("re-initialised at measurement {precise:?} (precise), {vague:?} (vague)");
    assert_eq!(precise, Some(2));
    assert!(vague.is_some_and(|n| (4..=6).contains(&n)), "{vague:?}");
}

#[test]
fn no_prior_needed_localized_at_the_first_measurement() {
    let robot = RobotConfig::turtlebot2();
    let mut sc = Scenario::new(9, 6.0, Path::FigureEight);
    // 3 m and 90 degrees from the map origin (where an unlocalized filter's mean sits)
    sc.start = Se2::new(3.0 * 0.6, 3.0 * 0.8, std::f64::consts::FRAC_PI_2);
    sc.measurements_from = 1.0; // the camera sees no tag during the first second
    let run = simulate(&sc, &robot);
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    let mut j = 0;
    for (k, o) in run.odometry.iter().enumerate() {
        while j < run.measurements.len() && run.measurements[j].stamp < o.stamp {
            let out = ekf.update(&run.measurements[j]).unwrap();
            if j == 0 {
                assert_eq!(out, UpdateOutcome::Initialized);
                let b = ekf.belief();
                assert_eq!(b.status, LocalizationStatus::Localized);
                let truth = run.truth[k - 1].interpolate(&run.truth[k], 0.5);
                let e = pose_error(&b, &truth);
                println!(
                    "no prior: first measurement at {:.4} s gives error {:.3} m, {:.3} rad",
                    run.measurements[0].stamp,
                    e.xy().norm(),
                    e[2].abs()
                );
                assert!(e.xy().norm() < 0.25 && e[2].abs() < 0.15, "{e}");
            } else {
                assert_ne!(out, UpdateOutcome::Reinitialized, "measurement {j}");
            }
            j += 1;
        }
        ekf.predict(o).unwrap();
        if o.stamp < 1.0 {
            assert_eq!(ekf.belief().status, LocalizationStatus::Unlocalized);
        }
    }
    let e = pose_error(&ekf.belief(), run.truth.last().unwrap());
    assert!(e.xy().norm() < 0.1, "{e}");
    assert_eq!(ekf.stats().initializations, 1);

    // For comparison: a filter given a confident wrong prior (the map origin) rejects the
    // first measurements and needs the kidnap recovery.
    let mut wrong = Ekf::new(EkfConfig::default(), robot).unwrap();
    wrong
        .set_pose(0.0, Se2::identity(), Matrix3::from_diagonal_element(0.01))
        .unwrap();
    run_in_order(&mut wrong, &run);
    println!("with a wrong prior instead: {:?}", wrong.stats());
    assert_eq!(wrong.stats().reinitializations, 1);
}

#[test]
fn works_on_measurements_alone() {
    // no odometry at all: every measurement is fused against the last state
    let robot = RobotConfig::turtlebot2();
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    let mut rng = Rng::new(8);
    let truth = Se2::new(2.0, -1.0, 1.0);
    let cov = Matrix3::from_diagonal(&Vector3::new(4e-4, 4e-4, 1e-4));
    for i in 0..2000 {
        let mut z = Se2::new(
            truth.x + rng.gaussian(0.0, 0.02),
            truth.y + rng.gaussian(0.0, 0.02),
            truth.theta + rng.gaussian(0.0, 0.01),
        );
        if i % 10 == 5 {
            z.x += 1.0; // outlier
        }
        ekf.update(&PoseMeasurement {
            stamp: i as f64 * 0.05,
            map_from_base: z,
            covariance: cov,
            tags_used: vec![2],
            tags_rejected: vec![],
            unknown_tags: 0,
            residual_rms_px: 0.2,
        })
        .unwrap();
    }
    let b = ekf.belief();
    assert!(b.map_from_base.distance(&truth) < 0.01, "{b:?}");
    assert!((b.stamp - 1999.0 * 0.05).abs() < 1e-9);
    let s = ekf.stats();
    assert!(s.rejected >= 200 && s.rejected < 230, "{s:?}");
    assert_eq!(s.reinitializations, 0);
}

#[test]
fn a_vague_measurement_does_not_start_the_filter_nor_move_it() {
    // A lone far tag whose planar ambiguity survives: metres of spread. It must neither
    // initialise the filter nor count toward re-initialisation.
    let robot = RobotConfig::turtlebot2();
    let mk = |t: f64, x: f64, sigma: f64| PoseMeasurement {
        stamp: t,
        map_from_base: Se2::new(x, 1.0, 0.0),
        covariance: Matrix3::from_diagonal(&Vector3::new(sigma * sigma, 0.01 * 0.01, 0.01)),
        tags_used: vec![2],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.3,
    };
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    let out = ekf.update(&mk(0.0, 4.0, 1.5)).unwrap();
    assert!(
        matches!(out, UpdateOutcome::TooUncertain { position_sigma } if (position_sigma - 1.5).abs() < 1e-9),
        "{out:?}"
    );
    assert_eq!(ekf.belief().status, LocalizationStatus::Unlocalized);
    assert_eq!(
        ekf.update(&mk(0.1, 1.0, 0.02)).unwrap(),
        UpdateOutcome::Initialized
    );
    // Many vague, mutually consistent measurements far away: rejected, never re-initialised.
    for i in 0..10 {
        let out = ekf.update(&mk(0.2 + 0.1 * i as f64, 4.0, 0.5)).unwrap();
        assert!(matches!(out, UpdateOutcome::Rejected { .. }), "{out:?}");
    }
    let x = ekf.belief().map_from_base.x;
    assert!((x - 1.0).abs() < 1e-9, "x = {x}, stats {:?}", ekf.stats());
    assert_eq!(ekf.stats().reinitializations, 0);
    // The thesis baseline takes whatever comes first.
    let mut thesis = Ekf::new(EkfConfig::thesis(), robot).unwrap();
    assert_eq!(
        thesis.update(&mk(0.0, 4.0, 1.5)).unwrap(),
        UpdateOutcome::Initialized
    );
}
