#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Seeded simulations of a differential-drive robot (encoder ticks, pose measurements with
//! covariance) checking the EKF against the simulated truth.
//!
//! The simulator here is independent of the filter's code: it integrates commanded wheel
//! speeds into cumulative encoder ticks, and draws the true motion from the odometry with
//! each wheel's scale error (drawn once per run) and random walk (variance proportional to
//! its travel), the alpha model of
//! *Probabilistic Robotics* (`sample_motion_model_odometry`, table 5.6) and a
//! time-proportional floor, i.e. the noise the filter claims to model. Measurements
//! are the true pose plus Gaussian noise of a covariance drawn per frame.

use nalgebra::{Matrix3, Vector3};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{
    Belief, LocalizationStatus, Odometry, OdometryReading, PoseMeasurement, Rng, RobotConfig, Se2,
};
use tagnav_estimation::ekf::{Ekf, EkfConfig, EkfStats, ProcessNoise, UpdateOutcome};
use tagnav_estimation::EstimationError;

const ODOM_HZ: f64 = 100.0;
const MEAS_HZ: f64 = 20.0;
/// Measurement stamps are offset from the odometry grid so that the filter has to split
/// odometry intervals at measurement times.
const MEAS_PHASE: f64 = 0.0037;

#[derive(Clone, Copy)]
enum Path {
    /// 0.3 m/s, 0.3 rad/s: a 1 m radius circle.
    Circle,
    /// 0.3 m/s with the yaw rate swinging +-0.6 rad/s over 20 s: a figure eight.
    FigureEight,
}

fn command(path: Path, t: f64) -> (f64, f64) {
    match path {
        Path::Circle => (0.3, 0.3),
        Path::FigureEight => (0.3, 0.6 * (2.0 * std::f64::consts::PI * t / 20.0).sin()),
    }
}

#[derive(Clone, Copy)]
struct Scenario {
    seed: u64,
    duration: f64,
    path: Path,
    start: Se2,
    process: ProcessNoise,
    /// Standard deviation of each wheel's scale error, drawn once per run.
    wheel_scale_sigma: f64,
    outlier_rate: f64,
    /// At this time the truth jumps by `kidnap_by` (map frame), unseen by odometry.
    kidnap_at: Option<f64>,
    kidnap_by: (f64, f64),
    /// No measurements before this time.
    measurements_from: f64,
    /// No measurements after this time.
    measurements_until: f64,
    /// Offset of the measurement stamps from the odometry grid (s).
    phase: f64,
}

impl Scenario {
    fn new(seed: u64, duration: f64, path: Path) -> Self {
        Self {
            seed,
            duration,
            path,
            start: Se2::new(0.5, -0.2, 0.3),
            process: EkfConfig::default().process,
            wheel_scale_sigma: EkfConfig::default().wheel_scale_sigma.unwrap_or(0.0),
            outlier_rate: 0.0,
            kidnap_at: None,
            kidnap_by: (0.0, 0.0),
            measurements_from: 0.0,
            measurements_until: f64::INFINITY,
            phase: MEAS_PHASE,
        }
    }
}

struct Run {
    odometry: Vec<Odometry>,
    truth: Vec<Se2>,
    measurements: Vec<PoseMeasurement>,
    outlier: Vec<bool>,
    /// The run's wheel scale errors (true travel = measured * (1 + eps)).
    scale: (f64, f64),
}

/// Probabilistic Robotics' decomposition, signed translation for backwards motion.
fn rot_trans_rot(d: &Se2) -> (f64, f64, f64) {
    let chord = d.x.hypot(d.y);
    if chord < 1e-12 {
        return (0.0, 0.0, d.theta);
    }
    let (rot1, trans) = if d.x < 0.0 {
        (wrap_angle((-d.y).atan2(-d.x)), -chord)
    } else {
        (d.y.atan2(d.x), chord)
    };
    (rot1, trans, wrap_angle(d.theta - rot1))
}

fn simulate(s: &Scenario, robot: &RobotConfig) -> Run {
    let mut rng = Rng::new(s.seed);
    let mut motion_rng = rng.fork(1);
    let mut meas_rng = rng.fork(2);
    let mut outlier_rng = rng.fork(3);
    let dt = 1.0 / ODOM_HZ;
    let n = (s.duration * ODOM_HZ).round() as usize;
    let (r, d, tpr) = (
        robot.wheel_radius,
        robot.wheel_separation,
        robot.ticks_per_revolution,
    );
    let to_ticks = |phi: f64| (phi * tpr / (2.0 * std::f64::consts::PI)).round() as i64;
    let (mut phi_l, mut phi_r) = (0.0, 0.0);
    let mut ticks = (0i64, 0i64);
    let mut truth = s.start;
    let mut run = Run {
        odometry: vec![Odometry {
            stamp: 0.0,
            reading: OdometryReading::Ticks { left: 0, right: 0 },
        }],
        truth: vec![truth],
        measurements: Vec::new(),
        outlier: Vec::new(),
        scale: (0.0, 0.0),
    };
    let [a1, a2, a3, a4] = s.process.alpha;
    let ps = s.process.per_second;
    // each wheel's scale error of this run (true travel = measured * (1 + eps))
    let scale = (
        motion_rng.gaussian(0.0, s.wheel_scale_sigma),
        motion_rng.gaussian(0.0, s.wheel_scale_sigma),
    );
    run.scale = scale;
    let mut kidnapped = false;
    for k in 1..=n {
        let t = k as f64 * dt;
        let (v, w) = command(s.path, t - dt);
        phi_l += (v - w * d / 2.0) / r * dt;
        phi_r += (v + w * d / 2.0) / r * dt;
        let new_ticks = (to_ticks(phi_l), to_ticks(phi_r));
        let per_tick = 2.0 * std::f64::consts::PI * r / tpr;
        let dl = (new_ticks.0 - ticks.0) as f64 * per_tick;
        let dr = (new_ticks.1 - ticks.1) as f64 * per_tick;
        ticks = new_ticks;
        // the true wheel travel: the run's scale errors, then each wheel's random walk
        // (variance k |travel|)
        let k = s.process.wheel_walk;
        let (dl, dr) = (dl * (1.0 + scale.0), dr * (1.0 + scale.1));
        let dl = dl + motion_rng.gaussian(0.0, (k * dl.abs()).sqrt());
        let dr = dr + motion_rng.gaussian(0.0, (k * dr.abs()).sqrt());
        // that motion (exact arc), then the true motion sampled around it
        let odo = Se2::exp(&Vector3::new(0.5 * (dl + dr), 0.0, (dr - dl) / d));
        let (r1, tr, r2) = rot_trans_rot(&odo);
        let r1n = r1 + motion_rng.gaussian(0.0, (a1 * r1 * r1 + a2 * tr * tr).sqrt());
        let trn = tr + motion_rng.gaussian(0.0, (a3 * tr * tr + a4 * (r1 * r1 + r2 * r2)).sqrt());
        let r2n = r2 + motion_rng.gaussian(0.0, (a1 * r2 * r2 + a2 * tr * tr).sqrt());
        let (s0, c0) = truth.theta.sin_cos();
        let moved = truth * Se2::new(trn * r1n.cos(), trn * r1n.sin(), r1n + r2n);
        let nx = motion_rng.gaussian(0.0, (ps[0] * dt).sqrt());
        let ny = motion_rng.gaussian(0.0, (ps[1] * dt).sqrt());
        let nt = motion_rng.gaussian(0.0, (ps[2] * dt).sqrt());
        let mut next = Se2::new(
            moved.x + c0 * nx - s0 * ny,
            moved.y + s0 * nx + c0 * ny,
            moved.theta + nt,
        );
        let mut jumped = false;
        if let Some(tk) = s.kidnap_at {
            if !kidnapped && t >= tk {
                next = Se2::new(next.x + s.kidnap_by.0, next.y + s.kidnap_by.1, next.theta);
                kidnapped = true;
                jumped = true;
            }
        }
        run.odometry.push(Odometry {
            stamp: t,
            reading: OdometryReading::Ticks {
                left: ticks.0,
                right: ticks.1,
            },
        });
        run.truth.push(next);
        // measurements inside (t - dt, t]
        let prev = truth;
        truth = next;
        loop {
            let j = run.measurements.len();
            let tm = s.measurements_from + j as f64 / MEAS_HZ + s.phase;
            if tm > t || tm > s.measurements_until {
                break;
            }
            let f = ((tm - (t - dt)) / dt).clamp(0.0, 1.0);
            let at = if jumped {
                truth
            } else {
                prev.interpolate(&truth, f)
            };
            let sx = meas_rng.range(0.02, 0.06);
            let sy = meas_rng.range(0.02, 0.06);
            let st = meas_rng.range(0.01, 0.04);
            let rho = meas_rng.range(-0.5, 0.5);
            let cov = Matrix3::new(
                sx * sx,
                rho * sx * sy,
                0.0,
                rho * sx * sy,
                sy * sy,
                0.0,
                0.0,
                0.0,
                st * st,
            );
            let l = cov.cholesky().unwrap().l();
            let e = l * Vector3::new(meas_rng.normal(), meas_rng.normal(), meas_rng.normal());
            let mut z = Se2::new(at.x + e[0], at.y + e[1], at.theta + e[2]);
            let is_outlier = outlier_rng.chance(s.outlier_rate);
            if is_outlier {
                let dist = outlier_rng.range(0.5, 2.0);
                let dir = outlier_rng.range(-std::f64::consts::PI, std::f64::consts::PI);
                z = Se2::new(z.x + dist * dir.cos(), z.y + dist * dir.sin(), z.theta);
            }
            run.measurements.push(PoseMeasurement {
                stamp: tm,
                map_from_base: z,
                covariance: cov,
                tags_used: vec![0],
                tags_rejected: vec![],
                unknown_tags: 0,
                residual_rms_px: 0.3,
            });
            run.outlier.push(is_outlier);
        }
    }
    run
}

/// Feeds odometry and measurements in stamp order; returns the belief after each odometry
/// reading and each measurement's outcome.
fn run_in_order(ekf: &mut Ekf, run: &Run) -> (Vec<Belief>, Vec<UpdateOutcome>) {
    let mut beliefs = Vec::with_capacity(run.odometry.len());
    let mut outcomes = Vec::with_capacity(run.measurements.len());
    let mut j = 0;
    for o in &run.odometry {
        while j < run.measurements.len() && run.measurements[j].stamp < o.stamp {
            outcomes.push(ekf.update(&run.measurements[j]).unwrap());
            j += 1;
        }
        ekf.predict(o).unwrap();
        beliefs.push(ekf.belief());
    }
    (beliefs, outcomes)
}

fn pose_error(b: &Belief, truth: &Se2) -> Vector3<f64> {
    let m = b.map_from_base;
    Vector3::new(
        truth.x - m.x,
        truth.y - m.y,
        wrap_angle(truth.theta - m.theta),
    )
}

/// Position RMSE over odometry steps from `from_s` seconds on.
fn position_rmse(beliefs: &[Belief], truth: &[Se2], from_s: f64) -> f64 {
    let k0 = (from_s * ODOM_HZ) as usize;
    let sq: Vec<f64> = beliefs[k0..]
        .iter()
        .zip(&truth[k0..])
        .map(|(b, t)| {
            let e = pose_error(b, t);
            e[0] * e[0] + e[1] * e[1]
        })
        .collect();
    (sq.iter().sum::<f64>() / sq.len() as f64).sqrt()
}

/// Chi-square quantile by the Wilson-Hilferty approximation (accurate to < 0.5 % for the
/// hundreds of degrees of freedom used here).
fn chi2_quantile(p_z: f64, dof: f64) -> f64 {
    let h = 2.0 / (9.0 * dof);
    dof * (1.0 - h + p_z * h.sqrt()).powi(3)
}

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
        for k in (every..steps).step_by(every) {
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

/// Runs the scenario once in order and once with each frame delivered `0..max_delay` s
/// after its stamp; returns the largest difference of the trajectories (beliefs `lag` s
/// back, after every late frame arrived) and of the final beliefs, and both runs' stats.
fn late_versus_in_order(
    seed: u64,
    phase: f64,
    max_delay: f64,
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
    let mut a = Ekf::new(EkfConfig::default(), robot).unwrap();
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
    let mut b = Ekf::new(EkfConfig::default(), robot).unwrap();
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
        let dm = (x.map_from_base.to_vector() - y.map_from_base.to_vector())
            .abs()
            .max();
        let dp = (x.covariance - y.covariance).abs().max();
        worst = worst.max(dm).max(dp);
    }
    let (fa, fb) = (a.belief(), b.belief());
    worst = worst
        .max(
            (fa.map_from_base.to_vector() - fb.map_from_base.to_vector())
                .abs()
                .max(),
        )
        .max((fa.covariance - fb.covariance).abs().max());
    (
        worst,
        a.stats(),
        b.stats(),
        out_of_order,
        run.measurements.len(),
    )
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
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    run_in_order(&mut ekf, &run);
    let before = ekf.belief();
    let mut old = run.measurements[10].clone(); // stamped about 4.5 s ago
    old.map_from_base = Se2::new(9.0, 9.0, 0.0);
    let out = ekf.update(&old).unwrap();
    assert!(matches!(out, UpdateOutcome::TooOld { .. }), "{out:?}");
    assert_eq!(ekf.stats().too_old, 1);
    assert_eq!(ekf.belief(), before);
}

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
fn bad_input_is_an_error_and_leaves_the_filter_unchanged() {
    let robot = RobotConfig::turtlebot2();
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    ekf.set_pose(
        0.0,
        Se2::new(1.0, 1.0, 0.0),
        Matrix3::from_diagonal_element(0.01),
    )
    .unwrap();
    let twist = |stamp, v, w| Odometry {
        stamp,
        reading: OdometryReading::Twist { v, w },
    };
    ekf.predict(&twist(0.0, 0.1, 0.0)).unwrap();
    ekf.predict(&twist(0.1, 0.1, 0.0)).unwrap();
    let before = ekf.belief();
    for bad in [
        twist(0.2, f64::NAN, 0.0),
        twist(0.2, 0.1, f64::INFINITY),
        twist(f64::NAN, 0.1, 0.0),
        Odometry {
            stamp: 0.2,
            reading: OdometryReading::WheelSpeeds {
                left: f64::NAN,
                right: 1.0,
            },
        },
        Odometry {
            stamp: 0.2,
            reading: OdometryReading::Pose(Se2 {
                x: f64::NAN,
                y: 0.0,
                theta: 0.0,
            }),
        },
    ] {
        let err = ekf.predict(&bad).unwrap_err();
        assert!(matches!(err, EstimationError::NonFinite { .. }), "{err:?}");
        assert_eq!(ekf.belief(), before);
    }
    // finite input whose motion noise overflows: refused, and the history restored
    let err = ekf.predict(&twist(0.2, 1e300, 0.0)).unwrap_err();
    assert!(matches!(err, EstimationError::Numerical { .. }), "{err:?}");
    assert_eq!(ekf.belief(), before);
    let err = ekf.predict(&twist(0.05, 0.1, 0.0)).unwrap_err();
    assert!(
        matches!(err, EstimationError::OdometryOutOfOrder { .. }),
        "{err:?}"
    );
    assert_eq!(ekf.belief(), before);

    let good = PoseMeasurement {
        stamp: 0.1,
        map_from_base: Se2::new(1.01, 1.0, 0.0),
        covariance: Matrix3::from_diagonal_element(0.01),
        tags_used: vec![1],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.2,
    };
    let mut m = good.clone();
    m.map_from_base.x = f64::NAN;
    assert!(ekf.update(&m).is_err());
    let mut m = good.clone();
    m.covariance[(1, 1)] = f64::NAN;
    assert!(ekf.update(&m).is_err());
    let mut m = good.clone();
    m.covariance = Matrix3::zeros();
    assert!(matches!(
        ekf.update(&m),
        Err(EstimationError::Numerical { .. })
    ));
    let mut m = good.clone();
    m.stamp = f64::INFINITY;
    assert!(ekf.update(&m).is_err());
    // a camera clock 10 s ahead of the odometry
    let mut m = good.clone();
    m.stamp = 10.0;
    assert!(matches!(
        ekf.update(&m),
        Err(EstimationError::MeasurementAhead { .. })
    ));
    assert_eq!(ekf.belief(), before);
    assert_eq!(ekf.stats().accepted + ekf.stats().rejected, 0);
    // and it still works
    assert_eq!(ekf.update(&good).unwrap(), UpdateOutcome::Accepted);
    ekf.predict(&twist(0.2, 0.1, 0.0)).unwrap();
    let b = ekf.belief();
    assert!(b.map_from_base.to_vector().iter().all(|v| v.is_finite()));

    // bad configuration
    let c = EkfConfig {
        gate_chi2: Some(-1.0),
        ..EkfConfig::default()
    };
    assert!(Ekf::new(c, robot).is_err());
    let mut c = EkfConfig::default();
    c.process.alpha[2] = f64::NAN;
    assert!(Ekf::new(c, robot).is_err());
    let mut c = EkfConfig::default();
    c.process.wheel_walk = -1e-6;
    assert!(Ekf::new(c, robot).is_err());
    // kidnap recovery without a gate
    let c = EkfConfig {
        gate_chi2: None,
        ..EkfConfig::default()
    };
    assert!(Ekf::new(c, robot).is_err());
}

#[test]
fn yaw_innovation_is_wrapped() {
    let robot = RobotConfig::turtlebot2();
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    let cov = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.01));
    ekf.set_pose(0.0, Se2::new(0.0, 0.0, 3.1), cov).unwrap();
    let m = PoseMeasurement {
        stamp: 0.0,
        map_from_base: Se2::new(0.0, 0.0, -3.1), // 0.083 rad away across +-pi
        covariance: cov,
        tags_used: vec![1],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.2,
    };
    assert_eq!(ekf.update(&m).unwrap(), UpdateOutcome::Accepted);
    let th = ekf.belief().map_from_base.theta;
    // halfway between 3.1 and -3.1 the short way round: pi
    assert!((th.abs() - std::f64::consts::PI).abs() < 1e-9, "{th}");
}

#[test]
fn thesis_config_ignores_the_measurement_covariance() {
    let robot = RobotConfig::turtlebot2();
    let mk = |sigma: f64| PoseMeasurement {
        stamp: 0.0,
        map_from_base: Se2::new(1.0, 2.0, 0.3),
        covariance: Matrix3::from_diagonal_element(sigma * sigma),
        tags_used: vec![1],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.2,
    };
    for config in [EkfConfig::thesis(), EkfConfig::default()] {
        let mut a = Ekf::new(config, robot).unwrap();
        let mut b = Ekf::new(config, robot).unwrap();
        a.update(&mk(0.01)).unwrap();
        b.update(&mk(0.5)).unwrap();
        let same = a.belief().covariance == b.belief().covariance;
        assert_eq!(same, config == EkfConfig::thesis());
    }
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
