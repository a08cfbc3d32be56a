//! The differential-drive simulator of these tests (crate docs) and its error measures.

use nalgebra::{Matrix3, Vector3};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{Belief, Odometry, OdometryReading, PoseMeasurement, Rng, RobotConfig, Se2};
use tagnav_estimation::ekf::{Ekf, EkfConfig, ProcessNoise, UpdateOutcome};

pub(crate) const ODOM_HZ: f64 = 100.0;
pub(crate) const MEAS_HZ: f64 = 20.0;
/// Measurement stamps are offset from the odometry grid so that the filter has to split
/// odometry intervals at measurement times.
pub(crate) const MEAS_PHASE: f64 = 0.0037;

#[derive(Clone, Copy)]
pub(crate) enum Path {
    /// 0.3 m/s, 0.3 rad/s: a 1 m radius circle.
    Circle,
    /// 0.3 m/s with the yaw rate swinging +-0.6 rad/s over 20 s: a figure eight.
    FigureEight,
}

pub(crate) fn command(path: Path, t: f64) -> (f64, f64) {
    match path {
        Path::Circle => (0.3, 0.3),
        Path::FigureEight => (0.3, 0.6 * (2.0 * std::f64::consts::PI * t / 20.0).sin()),
    }
}

#[derive(Clone, Copy)]
pub(crate) struct Scenario {
    pub(crate) seed: u64,
    pub(crate) duration: f64,
    pub(crate) path: Path,
    pub(crate) start: Se2,
    pub(crate) process: ProcessNoise,
    /// Standard deviation of each wheel's scale error, drawn once per run.
    pub(crate) wheel_scale_sigma: f64,
    /// Standard deviation of the wheel separation's scale error (true / nominal - 1),
    /// drawn once per run.
    pub(crate) separation_scale_sigma: f64,
    /// Standard deviation of the camera's time offset (s; stamp = true time + offset),
    /// drawn once per run.
    pub(crate) time_offset_sigma: f64,
    /// Standard deviation of the camera mount's yaw error (rad, about the camera), drawn
    /// once per run.
    pub(crate) mount_yaw_sigma: f64,
    /// The calibration errors to use instead of drawing them.
    pub(crate) calibration: Option<Calib>,
    /// Factor on the measurement noise's standard deviations (1: 2-6 cm, 1-4 cm rad).
    pub(crate) meas_scale: f64,
    pub(crate) outlier_rate: f64,
    /// At this time the truth jumps by `kidnap_by` (map frame), unseen by odometry.
    pub(crate) kidnap_at: Option<f64>,
    pub(crate) kidnap_by: (f64, f64),
    /// No measurements before this time.
    pub(crate) measurements_from: f64,
    /// No measurements after this time.
    pub(crate) measurements_until: f64,
    /// Offset of the measurement stamps from the odometry grid (s).
    pub(crate) phase: f64,
}

impl Scenario {
    pub(crate) fn new(seed: u64, duration: f64, path: Path) -> Self {
        Self {
            seed,
            duration,
            path,
            start: Se2::new(0.5, -0.2, 0.3),
            process: EkfConfig::default().process,
            wheel_scale_sigma: EkfConfig::default().wheel_scale_sigma.unwrap_or(0.0),
            separation_scale_sigma: EkfConfig::default().separation_scale_sigma.unwrap_or(0.0),
            time_offset_sigma: EkfConfig::default().time_offset_sigma.unwrap_or(0.0),
            mount_yaw_sigma: EkfConfig::default().mount_yaw_sigma.unwrap_or(0.0),
            calibration: None,
            meas_scale: 1.0,
            outlier_rate: 0.0,
            kidnap_at: None,
            kidnap_by: (0.0, 0.0),
            measurements_from: 0.0,
            measurements_until: f64::INFINITY,
            phase: MEAS_PHASE,
        }
    }
}

pub(crate) struct Run {
    pub(crate) odometry: Vec<Odometry>,
    pub(crate) truth: Vec<Se2>,
    pub(crate) measurements: Vec<PoseMeasurement>,
    pub(crate) outlier: Vec<bool>,
    /// The run's wheel scale errors (true travel = measured * (1 + eps)).
    pub(crate) scale: (f64, f64),
    /// The run's calibration errors (`scale` repeated in it).
    pub(crate) calib: Calib,
}

/// A run's calibration errors, as the filter's states define them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Calib {
    pub(crate) eps_l: f64,
    pub(crate) eps_r: f64,
    /// True separation / nominal - 1.
    pub(crate) eps_b: f64,
    /// Camera stamp - true time (s).
    pub(crate) tau: f64,
    /// The camera turned about its own vertical axis (rad).
    pub(crate) delta: f64,
}

/// Probabilistic Robotics' decomposition, signed translation for backwards motion.
pub(crate) fn rot_trans_rot(d: &Se2) -> (f64, f64, f64) {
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

pub(crate) fn simulate(s: &Scenario, robot: &RobotConfig) -> Run {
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
        calib: Calib {
            eps_l: 0.0,
            eps_r: 0.0,
            eps_b: 0.0,
            tau: 0.0,
            delta: 0.0,
        },
    };
    let [a1, a2, a3, a4] = s.process.alpha;
    let ps = s.process.per_second;
    // each wheel's scale error of this run (true travel = measured * (1 + eps))
    let scale = (
        motion_rng.gaussian(0.0, s.wheel_scale_sigma),
        motion_rng.gaussian(0.0, s.wheel_scale_sigma),
    );
    // the other calibration errors, from their own stream (the runs' odometry and
    // measurement noise stay those drawn without them)
    let mut calib_rng = rng.fork(4);
    let mut calib = Calib {
        eps_l: scale.0,
        eps_r: scale.1,
        eps_b: calib_rng.gaussian(0.0, s.separation_scale_sigma),
        tau: calib_rng.gaussian(0.0, s.time_offset_sigma),
        delta: calib_rng.gaussian(0.0, s.mount_yaw_sigma),
    };
    if let Some(c) = s.calibration {
        calib = c;
    }
    let scale = (calib.eps_l, calib.eps_r);
    run.scale = scale;
    run.calib = calib;
    let true_d = d * (1.0 + calib.eps_b);
    // the camera's planar position in the base frame, and its shift by the mount's yaw
    let c = robot.base_from_camera.translation;
    let (sd, cd) = calib.delta.sin_cos();
    let mount = Se2::new(
        c[0] - (cd * c[0] - sd * c[1]),
        c[1] - (sd * c[0] + cd * c[1]),
        calib.delta,
    );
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
        let odo = Se2::exp(&Vector3::new(0.5 * (dl + dr), 0.0, (dr - dl) / true_d));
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
            // taken at `tm`, stamped `tm + tau`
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
            // what the localizer makes of the camera's pose with the nominal mount
            let at = at * mount;
            let sx = meas_rng.range(0.02, 0.06) * s.meas_scale;
            let sy = meas_rng.range(0.02, 0.06) * s.meas_scale;
            let st = meas_rng.range(0.01, 0.04) * s.meas_scale;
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
                stamp: tm + calib.tau,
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
pub(crate) fn run_in_order(ekf: &mut Ekf, run: &Run) -> (Vec<Belief>, Vec<UpdateOutcome>) {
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

pub(crate) fn pose_error(b: &Belief, truth: &Se2) -> Vector3<f64> {
    let m = b.map_from_base;
    Vector3::new(
        truth.x - m.x,
        truth.y - m.y,
        wrap_angle(truth.theta - m.theta),
    )
}

/// Position RMSE over odometry steps from `from_s` seconds on.
pub(crate) fn position_rmse(beliefs: &[Belief], truth: &[Se2], from_s: f64) -> f64 {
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
pub(crate) fn chi2_quantile(p_z: f64, dof: f64) -> f64 {
    let h = 2.0 / (9.0 * dof);
    dof * (1.0 - h + p_z * h.sqrt()).powi(3)
}
