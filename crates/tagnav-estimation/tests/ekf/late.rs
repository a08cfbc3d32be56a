//! Late and out-of-order measurements against in-order delivery.

use super::sim::*;
use tagnav_core::{Rng, RobotConfig, Se2};
use tagnav_estimation::ekf::{Ekf, EkfConfig, EkfStats, UpdateOutcome};

/// Runs the scenario once in order and once with each frame delivered `0..max_delay` s
/// after its stamp; returns the largest difference of the trajectories (beliefs `lag` s
/// back, after every late frame arrived) and of the final beliefs, and both runs' stats.
fn late_versus_in_order(
    seed: u64,
    phase: f64,
    max_delay: f64,
) -> (f64, EkfStats, EkfStats, usize, usize) {
    late_versus_in_order_with(seed, phase, max_delay, exact_order_config())
}

/// The default filter.
fn exact_order_config() -> EkfConfig {
    EkfConfig::default()
}

fn late_versus_in_order_with(
    seed: u64,
    phase: f64,
    max_delay: f64,
    config: EkfConfig,
) -> (f64, EkfStats, EkfStats, usize, usize) {
    let robot = RobotConfig::turtlebot2();
    let mut sc = Scenario::new(seed, 20.0, Path::FigureEight);
    sc.phase = phase;
    sc.outlier_rate = 0.1;
    sc.kidnap_at = Some(10.0);
    sc.kidnap_by = (0.0, 2.0);
    let run = simulate(&sc, &robot);
    let lag = max_delay + 0.1;
    let lag_steps = (lag * ODOM_HZ) as usize;

    // in order
    let mut a = Ekf::new(config, robot).unwrap();
    let mut traj_a = Vec::new();
    let mut j = 0;
    for (k, o) in run.odometry.iter().enumerate() {
        while j < run.measurements.len() && run.measurements[j].stamp < o.stamp {
            a.update(&run.measurements[j]).unwrap();
            j += 1;
        }
        a.predict(o).unwrap();
        if k >= lag_steps {
            traj_a.push(a.belief_at(run.odometry[k - lag_steps].stamp).unwrap());
        }
    }

    while j < run.measurements.len() {
        a.update(&run.measurements[j]).unwrap();
        j += 1;
    }

    // each frame delivered 0-200 ms after its stamp: out of order among frames and odometry
    let mut rng = Rng::new(seed + 4);
    let mut deliveries: Vec<(f64, usize)> = run
        .measurements
        .iter()
        .enumerate()
        .map(|(i, m)| (m.stamp + rng.range(0.0, max_delay), i))
        .collect();
    deliveries.sort_by(|x, y| x.0.total_cmp(&y.0));
    let out_of_order = deliveries.windows(2).filter(|w| w[1].1 < w[0].1).count();
    let mut b = Ekf::new(config, robot).unwrap();
    let mut traj_b = Vec::new();
    let mut d = 0;
    for (k, o) in run.odometry.iter().enumerate() {
        while d < deliveries.len() && deliveries[d].0 < o.stamp {
            let out = b.update(&run.measurements[deliveries[d].1]).unwrap();
            assert!(!matches!(out, UpdateOutcome::TooOld { .. }));
            d += 1;
        }
        b.predict(o).unwrap();
        if k >= lag_steps {
            traj_b.push(b.belief_at(run.odometry[k - lag_steps].stamp).unwrap());
        }
    }
    while d < deliveries.len() {
        b.update(&run.measurements[deliveries[d].1]).unwrap();
        d += 1;
    }
    let mut worst = 0.0f64;
    for (x, y) in traj_a.iter().zip(&traj_b) {
        assert_eq!(x.stamp, y.stamp);
        assert_eq!(x.status, y.status);
        let dm = pose_difference(&x.map_from_base, &y.map_from_base);
        let dp = (x.covariance - y.covariance).abs().max();
        worst = worst.max(dm).max(dp);
    }
    let (fa, fb) = (a.belief(), b.belief());
    worst = worst
        .max(pose_difference(&fa.map_from_base, &fb.map_from_base))
        .max((fa.covariance - fb.covariance).abs().max());
    (
        worst,
        a.stats(),
        b.stats(),
        out_of_order,
        run.measurements.len(),
    )
}

/// The largest coordinate difference of two poses, the yaw's wrapped.
fn pose_difference(a: &Se2, b: &Se2) -> f64 {
    let d = a.to_vector() - b.to_vector();
    d[0].abs()
        .max(d[1].abs())
        .max(tagnav_core::geometry::wrap_angle(d[2]).abs())
}

#[test]
fn with_the_calibration_states_late_frames_give_the_in_order_trajectory() {
    // The time offset enters the model through the odometry's velocity before the frame
    // and over the interval covering it, which late delivery sees as in-order delivery does
    // once that interval has come.
    let config = EkfConfig {
        separation_scale_sigma: Some(tagnav_estimation::ekf::DEFAULT_SEPARATION_SCALE_SIGMA),
        time_offset_sigma: Some(tagnav_estimation::ekf::DEFAULT_TIME_OFFSET_SIGMA),
        mount_yaw_sigma: Some(tagnav_estimation::ekf::DEFAULT_MOUNT_YAW_SIGMA),
        ..EkfConfig::default()
    };
    let (worst, sa, sb, _, n) = late_versus_in_order_with(31, MEAS_PHASE, 0.2, config);
    println!("calibration states on: largest difference from in-order {worst:.2e} over {n} frames");
    assert!(worst <= 1e-9, "{worst}");
    assert_eq!(
        (sa.accepted, sa.rejected, sa.reinitializations),
        (sb.accepted, sb.rejected, sb.reinitializations)
    );
}

#[test]
fn late_out_of_order_frames_give_the_in_order_trajectory() {
    let (worst, sa, sb, out_of_order, n) = late_versus_in_order(31, MEAS_PHASE, 0.2);
    println!(
        "late frames: {} of {n} delivered after later odometry, {out_of_order} out of order \
         among themselves; largest difference from in-order {worst:.2e}; in-order {sa:?}, \
         late {sb:?}",
        sb.late,
    );
    assert!(worst <= 1e-9, "{worst}");
    assert!(sb.late > n as u64 / 2);
    assert!(out_of_order > 10);
    assert_eq!(
        (sa.accepted, sa.rejected, sa.reinitializations),
        (sb.accepted, sb.rejected, sb.reinitializations)
    );
    assert_eq!(sa.reinitializations, 1);
}

#[test]
fn late_frames_on_the_odometry_grid_and_up_to_a_second_late() {
    // measurement stamps equal to odometry stamps (ties), and delays up to 1.2 s (history
    // 1.5 s), other seeds
    for (seed, phase, delay) in [(41, 0.0, 0.2), (42, 0.0, 1.2), (43, 0.0071, 1.2)] {
        let (worst, sa, sb, _, _) = late_versus_in_order(seed, phase, delay);
        assert!(worst <= 1e-9, "seed {seed}: {worst}");
        assert_eq!(
            (sa.accepted, sa.rejected, sa.reinitializations),
            (sb.accepted, sb.rejected, sb.reinitializations),
            "seed {seed}"
        );
        assert_eq!(sb.too_old, 0);
    }
}

#[test]
fn measurements_older_than_the_history_are_refused_and_counted() {
    let robot = RobotConfig::turtlebot2();
    let run = simulate(&Scenario::new(3, 5.0, Path::Circle), &robot);
    let mut ekf = Ekf::new(exact_order_config(), robot).unwrap();
    run_in_order(&mut ekf, &run);
    let before = ekf.belief();
    let mut old = run.measurements[10].clone(); // stamped about 4.5 s ago
    old.map_from_base = Se2::new(9.0, 9.0, 0.0);
    let out = ekf.update(&old).unwrap();
    assert!(matches!(out, UpdateOutcome::TooOld { .. }), "{out:?}");
    assert_eq!(ekf.stats().too_old, 1);
    assert_eq!(ekf.belief(), before);
}
