#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Property: whatever order the measurements arrive in (within the history), the filter
//! ends where in-order delivery ends, with a finite state and a symmetric positive-definite
//! covariance; irregular odometry (repeated stamps, gaps, every reading form) included.

use nalgebra::Matrix3;
use proptest::prelude::*;
use tagnav_core::{Odometry, OdometryReading, PoseMeasurement, Rng, RobotConfig, Se2};
use tagnav_estimation::ekf::{Ekf, EkfConfig};

struct Case {
    odometry: Vec<Odometry>,
    measurements: Vec<PoseMeasurement>,
    delays: Vec<f64>,
}

fn make_case(seed: u64, n_odom: usize, n_meas: usize, form: u8) -> Case {
    let mut rng = Rng::new(seed);
    let mut t = 0.0;
    let mut ticks = (0i64, 0i64);
    let mut pose = Se2::new(0.3, -0.2, 0.1);
    let mut odometry = Vec::new();
    for _ in 0..n_odom {
        // repeated stamps, 10 ms steps and gaps
        t += match rng.below(4) {
            0 => 0.0,
            1 => 0.2,
            _ => 0.01,
        };
        let (v, w) = (rng.range(-0.3, 0.5), rng.range(-1.0, 1.0));
        let reading = match form {
            0 => {
                ticks.0 += rng.below(40) as i64 - 10;
                ticks.1 += rng.below(40) as i64 - 10;
                OdometryReading::Ticks {
                    left: ticks.0,
                    right: ticks.1,
                }
            }
            1 => OdometryReading::WheelSpeeds {
                left: v / 0.035,
                right: (v + 0.2 * w) / 0.035,
            },
            2 => OdometryReading::Twist { v, w },
            _ => {
                pose = pose * Se2::new(0.01 * v, 0.001 * w, 0.01 * w);
                OdometryReading::Pose(pose)
            }
        };
        odometry.push(Odometry { stamp: t, reading });
    }
    let t_end = t;
    let mut measurements = Vec::new();
    let mut delays = Vec::new();
    for i in 0..n_meas {
        // some stamps exactly on odometry stamps
        let stamp = if i % 3 == 0 {
            odometry[rng.below(n_odom as u64) as usize].stamp
        } else {
            rng.range(0.0, t_end)
        };
        let outlier = rng.chance(0.2);
        let s = rng.range(0.02, 0.2);
        measurements.push(PoseMeasurement {
            stamp,
            map_from_base: Se2::new(
                rng.gaussian(0.0, 0.1) + if outlier { 2.0 } else { 0.0 },
                rng.gaussian(0.0, 0.1),
                rng.gaussian(0.0, 0.1),
            ),
            covariance: Matrix3::from_diagonal_element(s * s),
            tags_used: vec![1],
            tags_rejected: vec![],
            unknown_tags: 0,
            residual_rms_px: 0.2,
        });
        delays.push(rng.range(0.0, 0.6));
    }
    Case {
        odometry,
        measurements,
        delays,
    }
}

/// Delivers each measurement at `stamp + delay` (before the first odometry stamped later),
/// the rest at the end.
fn deliver(case: &Case, delays: &[f64]) -> Ekf {
    // with every calibration state on
    let config = EkfConfig {
        separation_scale_sigma: Some(tagnav_estimation::ekf::DEFAULT_SEPARATION_SCALE_SIGMA),
        time_offset_sigma: Some(tagnav_estimation::ekf::DEFAULT_TIME_OFFSET_SIGMA),
        mount_yaw_sigma: Some(tagnav_estimation::ekf::DEFAULT_MOUNT_YAW_SIGMA),
        ..EkfConfig::default()
    };
    let mut ekf = Ekf::new(config, RobotConfig::turtlebot2()).unwrap();
    let mut order: Vec<usize> = (0..case.measurements.len()).collect();
    let at = |i: usize| case.measurements[i].stamp + delays[i];
    order.sort_by(|&a, &b| at(a).total_cmp(&at(b)).then(a.cmp(&b)));
    let mut j = 0;
    for o in &case.odometry {
        while j < order.len() && at(order[j]) < o.stamp {
            ekf.update(&case.measurements[order[j]]).unwrap();
            j += 1;
        }
        ekf.predict(o).unwrap();
    }
    for &i in &order[j..] {
        ekf.update(&case.measurements[i]).unwrap();
    }
    ekf
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn arrival_order_does_not_change_the_result(
        seed in 0u64..100_000,
        n_odom in 2usize..120,
        n_meas in 1usize..30,
        form in 0u8..4,
    ) {
        let case = make_case(seed, n_odom, n_meas, form);
        // in order: measurements sorted by stamp; ties with odometry go after it
        let in_order = deliver(&case, &vec![0.0; n_meas]);
        let late = deliver(&case, &case.delays);
        let (a, b) = (in_order.belief(), late.belief());
        let d = (a.map_from_base.to_vector() - b.map_from_base.to_vector()).abs().max()
            .max((a.covariance - b.covariance).abs().max());
        prop_assert!(d <= 1e-9, "difference {d}: {a:?} vs {b:?}");
        let (sa, sb) = (in_order.stats(), late.stats());
        prop_assert_eq!(
            (sa.accepted, sa.rejected, sa.initializations, sa.reinitializations),
            (sb.accepted, sb.rejected, sb.initializations, sb.reinitializations)
        );
        for b in [a, b] {
            prop_assert!(b.map_from_base.to_vector().iter().all(|v| v.is_finite()));
            let p = b.covariance;
            prop_assert!((p - p.transpose()).abs().max() == 0.0);
            prop_assert!(p.symmetric_eigenvalues().min() > 0.0, "{p}");
        }
    }
}
