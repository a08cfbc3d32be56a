//! Walk-throughs: the 6-DoF path of a rig carried through a world, and the drifting
//! odometry a visual-inertial estimator reports along it (what `tagnav map` takes).
//!
//! **The route** is the ground robot's: the world's robot driven by a scripted driver
//! (`tour`, `waypoints`, `circle`) through the simulator's physics, so that it keeps off
//! walls and obstacles; its true `map_from_base` at every physics step ([`route`]).
//!
//! **Hand-held** ([`handheld_path`]): a person walks the route's curve at walking speed.
//! Progress along the route is measured as `u = s + r_turn |theta|` (arc length plus the
//! turns at [`TURN_RADIUS_M`] per radian, so that a turn on the spot takes time) and
//! advances at `du/dt = v (1 + 0.1 sin(2 pi t / 17 s + phi))`. With the step frequency
//! `f` and seeded phases `phi_i`, the body (x forward, y left, z up) is at
//!
//! ```text
//! p   = route(u) + sway sin(pi f t + phi_1) n_left + (0, 0, h + bob sin(2 pi f t))
//! yaw = theta(u) + look sin(2 pi f_look t + phi_2)          (looking around)
//! pitch = pitch_amp (sin(2 pi 0.11 t + phi_3) + 0.3 sin(2 pi f t + 0.5))
//! roll  = roll_amp sin(pi f t + phi_4)                      (rocking with the steps)
//! map_from_body = (p, Rz(yaw) Ry(pitch) Rx(roll))
//! ```
//!
//! **Planar** ([`planar_path`]): the route itself, the body on the floor.
//!
//! **Odometry** ([`drift_odometry`], [`VioDrift`]): what a VIO reports. Roll and pitch are
//! observable from gravity and do not drift (a slowly varying tilt error, first-order
//! Gauss-Markov with time constant [`TILT_TAU_S`]); yaw and position drift. Per step `k`
//! with true displacement `dp` (map frame, length `d`):
//!
//! ```text
//! dpsi_k = dpsi_{k-1} + b dt + N(0, yaw_rw^2 d)              (yaw error: bias, random walk)
//! p^_k   = p^_{k-1} + (1 + s) Rz(dpsi_{k-1}) dp + N(0, pos_rw^2 d I)
//! R^_k   = Rz(dpsi_k) R_k T_k                                (T_k: the tilt error)
//! ```
//!
//! with a seeded scale error `s` and yaw bias `b`, in an odometry frame that starts at the
//! first pose's position and heading (zero position and yaw, true roll and pitch). Planar
//! odometry keeps `z`, roll and pitch exact (a ground robot's wheel odometry).

use crate::{driver_by_name, CameraKind, SimConfig, SimError, Simulator, World};
use nalgebra::Vector3;
use tagnav_core::{
    CameraModel, CameraRig, FisheyeDistortion, RigCamera, Rng, RobotConfig, Se2, Se3, So3, Stamped,
    Trajectory,
};

/// Progress along the route per radian turned (m/rad): a person turns on the spot at
/// walking speed / this (about 1.7 rad/s at 1 m/s).
pub const TURN_RADIUS_M: f64 = 0.6;
/// Time constant of the VIO's tilt error (s): gravity pulls it back within seconds.
pub const TILT_TAU_S: f64 = 10.0;
/// Longest route driven (s of simulated driving) when the driver never finishes.
pub const MAX_ROUTE_S: f64 = 1800.0;

/// How a person carries the rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandheldConfig {
    /// Walking speed (m/s).
    pub speed: f64,
    /// Height of the rig's body frame above the floor (m).
    pub height: f64,
    /// Step frequency (Hz).
    pub step_hz: f64,
    /// Vertical bobbing amplitude (m).
    pub bob_m: f64,
    /// Side-to-side sway amplitude (m).
    pub sway_m: f64,
    /// Pitch amplitude (rad).
    pub pitch_rad: f64,
    /// Roll amplitude (rad).
    pub roll_rad: f64,
    /// Looking around: yaw amplitude about the walking direction (rad).
    pub look_rad: f64,
    /// Looking around: frequency (Hz).
    pub look_hz: f64,
}

/// Walking speed (m/s): an unhurried walk indoors.
pub const DEFAULT_WALK_SPEED: f64 = 1.0;
/// Rig height (m): held at head height.
pub const DEFAULT_RIG_HEIGHT: f64 = 1.6;
/// Step frequency (Hz) of a walk at about 1 m/s.
pub const DEFAULT_STEP_HZ: f64 = 1.8;

impl Default for HandheldConfig {
    fn default() -> Self {
        Self {
            speed: DEFAULT_WALK_SPEED,
            height: DEFAULT_RIG_HEIGHT,
            step_hz: DEFAULT_STEP_HZ,
            // a head bobs 2-3 cm and sways about 2 cm at each step
            bob_m: 0.025,
            sway_m: 0.02,
            // a few degrees of nodding and rocking, +-12 degrees of looking around
            pitch_rad: 0.06,
            roll_rad: 0.035,
            look_rad: 0.2,
            look_hz: 0.15,
        }
    }
}

impl HandheldConfig {
    /// Checks the values (positive speed, height and step rate; amplitudes finite, >= 0).
    pub fn validate(&self) -> Result<(), SimError> {
        for (name, value) in [
            ("speed", self.speed),
            ("height", self.height),
            ("step_hz", self.step_hz),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::InvalidConfig {
                    name,
                    value,
                    reason: "must be positive",
                });
            }
        }
        for (name, value) in [
            ("bob_m", self.bob_m),
            ("sway_m", self.sway_m),
            ("pitch_rad", self.pitch_rad),
            ("roll_rad", self.roll_rad),
            ("look_rad", self.look_rad),
            ("look_hz", self.look_hz),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SimError::InvalidConfig {
                    name,
                    value,
                    reason: "must be finite and non-negative",
                });
            }
        }
        Ok(())
    }
}

/// The drift of the odometry (see the module docs for the model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VioDrift {
    /// Position random walk (m per square-root metre travelled, per axis).
    pub pos_rw: f64,
    /// Yaw random walk (rad per square-root metre travelled).
    pub yaw_rw: f64,
    /// Sigma of the scale error (fraction).
    pub scale_sigma: f64,
    /// Sigma of the yaw bias (rad/s).
    pub yaw_bias_sigma: f64,
    /// Sigma of the tilt error (rad, each of roll and pitch).
    pub tilt_sigma: f64,
}

impl Default for VioDrift {
    /// About 1 % of the distance travelled: a good VIO indoors.
    fn default() -> Self {
        Self {
            pos_rw: 0.005,
            yaw_rw: 0.002,
            scale_sigma: 0.005,
            // 0.6 degrees a minute
            yaw_bias_sigma: 1.7e-4,
            // 0.1 degrees
            tilt_sigma: 1.7e-3,
        }
    }
}

/// The route: the world's robot driven by `driver` (a name as `sim --driver` takes) until
/// the driver is done, `max_s` is reached or [`MAX_ROUTE_S`]; true `map_from_base` at each
/// physics step (the first at time 0).
pub fn route(
    world: &World,
    driver: &str,
    seed: u64,
    max_s: f64,
) -> Result<Trajectory<Se2>, SimError> {
    let mut driver = driver_by_name(driver, world, seed)?;
    let config = SimConfig {
        seed,
        camera: CameraKind::Geometric,
        laser: false,
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(world.clone(), config)?;
    let mut out = vec![Stamped::new(0.0, sim.truth())];
    let end = max_s.min(MAX_ROUTE_S);
    while sim.time() < end && !driver.done() {
        let cmd = driver.command(sim.time(), &sim.truth());
        let tick = sim.step(cmd)?;
        out.push(Stamped::new(tick.time, tick.truth));
    }
    Ok(Trajectory::new(out))
}

/// Samples `(time, map_from_body)` at `rate_hz` from 0 while `f(t)` gives a pose.
fn sample(rate_hz: f64, mut f: impl FnMut(f64) -> Option<Se3>) -> Trajectory<Se3> {
    let mut out = Vec::new();
    let mut k = 0u64;
    loop {
        let t = k as f64 / rate_hz;
        let Some(p) = f(t) else { break };
        out.push(Stamped::new(t, p));
        k += 1;
    }
    Trajectory::new(out)
}

/// The route on the floor (the ground robot), sampled at `rate_hz`.
pub fn planar_path(route: &Trajectory<Se2>, rate_hz: f64) -> Trajectory<Se3> {
    let poses = &route.poses;
    let mut i = 0;
    sample(rate_hz, |t| {
        while i + 1 < poses.len() && poses[i + 1].stamp < t {
            i += 1;
        }
        let a = poses.get(i)?;
        let b = poses.get(i + 1)?;
        let f = ((t - a.stamp) / (b.stamp - a.stamp).max(1e-12)).clamp(0.0, 1.0);
        Some(a.value.interpolate(&b.value, f).to_se3())
    })
}

/// The hand-held path along `route` (see the module docs), sampled at `rate_hz` until the
/// end of the route.
pub fn handheld_path(
    route: &Trajectory<Se2>,
    config: &HandheldConfig,
    rate_hz: f64,
    seed: u64,
) -> Result<Trajectory<Se3>, SimError> {
    config.validate()?;
    let mut rng = Rng::new(seed ^ 0x4841_4e44);
    let phase: Vec<f64> = (0..6)
        .map(|_| rng.range(0.0, std::f64::consts::TAU))
        .collect();
    // progress u, position and unwrapped heading at each route sample
    let mut u = Vec::with_capacity(route.len());
    let mut theta = Vec::with_capacity(route.len());
    let mut acc = 0.0;
    for (k, p) in route.poses.iter().enumerate() {
        if k > 0 {
            let q = &route.poses[k - 1].value;
            let dth = tagnav_core::geometry::wrap_angle(p.value.theta - q.theta);
            acc += (p.value.translation() - q.translation()).norm() + TURN_RADIUS_M * dth.abs();
            theta.push(theta[k - 1] + dth);
        } else {
            theta.push(p.value.theta);
        }
        u.push(acc);
    }
    let dt = 1.0 / rate_hz;
    let mut progress = 0.0;
    let mut i = 0;
    let c = *config;
    let step = std::f64::consts::TAU * c.step_hz;
    Ok(sample(rate_hz, |t| {
        if t > 0.0 {
            progress +=
                c.speed * (1.0 + 0.1 * (std::f64::consts::TAU * t / 17.0 + phase[0]).sin()) * dt;
        }
        while i + 1 < u.len() && u[i + 1] < progress {
            i += 1;
        }
        if i + 1 >= u.len() {
            return None;
        }
        let f = ((progress - u[i]) / (u[i + 1] - u[i]).max(1e-12)).clamp(0.0, 1.0);
        let (a, b) = (&route.poses[i].value, &route.poses[i + 1].value);
        let xy = a.translation() + f * (b.translation() - a.translation());
        let heading = theta[i] + f * (theta[i + 1] - theta[i]);
        let left = Vector3::new(-heading.sin(), heading.cos(), 0.0);
        let p = Vector3::new(xy.x, xy.y, c.height + c.bob_m * (step * t).sin())
            + c.sway_m * (0.5 * step * t + phase[1]).sin() * left;
        let yaw = heading + c.look_rad * (std::f64::consts::TAU * c.look_hz * t + phase[2]).sin();
        let pitch = c.pitch_rad
            * ((std::f64::consts::TAU * 0.11 * t + phase[3]).sin() + 0.3 * (step * t + 0.5).sin());
        let roll = c.roll_rad * (0.5 * step * t + phase[4]).sin();
        Some(Se3::new(So3::from_rpy(roll, pitch, yaw), p))
    }))
}

/// The odometry `odom_from_body` along `truth` (see the module docs); `planar` keeps the
/// height, roll and pitch exact.
pub fn drift_odometry(
    truth: &Trajectory<Se3>,
    drift: &VioDrift,
    planar: bool,
    seed: u64,
) -> Trajectory<Se3> {
    let mut rng = Rng::new(seed ^ 0x5649_4f00);
    let scale = rng.gaussian(0.0, drift.scale_sigma);
    let bias = rng.gaussian(0.0, drift.yaw_bias_sigma);
    let Some(first) = truth.poses.first() else {
        return Trajectory::default();
    };
    // the odometry frame: at the first pose's position and heading
    let (_, _, yaw0) = first.value.rotation.to_rpy();
    let odom_from_map = Se3::new(So3::from_rpy(0.0, 0.0, yaw0), first.value.translation).inverse();
    let mut dpsi = 0.0;
    let mut tilt = Vector3::zeros();
    let mut p_hat = Vector3::zeros();
    let mut out = Vec::with_capacity(truth.len());
    for (k, s) in truth.poses.iter().enumerate() {
        let in_odom = odom_from_map * s.value;
        if k > 0 {
            let prev = odom_from_map * truth.poses[k - 1].value;
            let dt = s.stamp - truth.poses[k - 1].stamp;
            let dp = in_odom.translation - prev.translation;
            let d = dp.norm();
            let rz = So3::from_rpy(0.0, 0.0, dpsi);
            let mut noise =
                Vector3::new(rng.normal(), rng.normal(), rng.normal()) * drift.pos_rw * d.sqrt();
            if planar {
                noise.z = 0.0;
            }
            p_hat += (1.0 + scale) * rz.rotate(&dp) + noise;
            dpsi += bias * dt + rng.normal() * drift.yaw_rw * d.sqrt();
            if !planar {
                // first-order Gauss-Markov: stationary sigma tilt_sigma
                let a = (-dt / TILT_TAU_S).exp();
                let q = drift.tilt_sigma * (1.0 - a * a).sqrt();
                tilt.x = a * tilt.x + q * rng.normal();
                tilt.y = a * tilt.y + q * rng.normal();
            }
        } else {
            p_hat = in_odom.translation;
        }
        let rotation = So3::from_rpy(0.0, 0.0, dpsi) * in_odom.rotation * So3::exp(&tilt);
        out.push(Stamped::new(s.stamp, Se3::new(rotation, p_hat)));
    }
    Trajectory::new(out)
}

/// The walk-through rig: two 640x480 equidistant fisheyes of about 130 degrees (the
/// example camchain's lens), 10 cm apart, looking 40 degrees left and right of forward and
/// 20 degrees down (toward tags on the walls below head height).
pub fn handheld_rig() -> Result<CameraRig, SimError> {
    let k = FisheyeDistortion::from_coefficients([-0.013, 0.021, -0.012, 0.0025]);
    let model = CameraModel::equidistant(640, 480, 285.72, 285.91, 320.32, 240.11, k)?;
    let down = 20f64.to_radians();
    let cameras = [
        ("cam0", 0.05, 40f64.to_radians()),
        ("cam1", -0.05, -40f64.to_radians()),
    ]
    .into_iter()
    .map(|(name, y, yaw)| RigCamera {
        name: name.into(),
        model,
        body_from_camera: Se3::new(So3::from_rpy(0.0, down, yaw), Vector3::new(0.05, y, 0.0))
            * RobotConfig::forward_camera(0.0, 0.0, 0.0),
    })
    .collect();
    Ok(CameraRig { cameras })
}

/// The ground robot's rig: its one camera (`model`) at its `base_from_camera`.
pub fn robot_rig(robot: &RobotConfig, model: CameraModel) -> CameraRig {
    CameraRig::single("cam0", model, robot.base_from_camera)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn hall_route() -> Trajectory<Se2> {
        route(&World::builtin("hall").unwrap(), "tour", 1, 60.0).unwrap()
    }

    #[test]
    fn the_hand_held_path_walks_at_head_height_and_moves_in_six_dof() {
        let r = hall_route();
        let c = HandheldConfig::default();
        let p = handheld_path(&r, &c, 60.0, 1).unwrap();
        assert!(p.len() > 600);
        let z: Vec<f64> = p.poses.iter().map(|s| s.value.translation.z).collect();
        assert!(z.iter().all(|z| (z - c.height).abs() <= c.bob_m + 1e-9));
        let (mut roll, mut pitch) = (0.0_f64, 0.0_f64);
        for s in &p.poses {
            let (r, q, _) = s.value.rotation.to_rpy();
            roll = roll.max(r.abs());
            pitch = pitch.max(q.abs());
        }
        assert!(
            roll > 0.5 * c.roll_rad && pitch > 0.5 * c.pitch_rad,
            "{roll} {pitch}"
        );
        // walking speed: path length over time about 1 m/s
        let len: f64 = p
            .poses
            .windows(2)
            .map(|w| (w[1].value.translation - w[0].value.translation).norm())
            .sum();
        let t = p.poses.last().unwrap().stamp;
        assert!((0.8..1.4).contains(&(len / t)), "{} m/s", len / t);
    }

    #[test]
    fn vio_drift_keeps_tilt_bounded_and_lets_yaw_and_position_wander() {
        let p = handheld_path(&hall_route(), &HandheldConfig::default(), 60.0, 1).unwrap();
        let drift = VioDrift {
            yaw_rw: 0.01,
            pos_rw: 0.02,
            ..VioDrift::default()
        };
        let odom = drift_odometry(&p, &drift, false, 3);
        assert_eq!(odom.len(), p.len());
        // the odometry's frame: at the first pose's position and heading
        let first = odom.poses[0].value;
        assert!(first.translation.norm() < 1e-12 && first.rotation.to_rpy().2.abs() < 1e-12);
        // relative motion: tilt error bounded by a few sigma, yaw and position drift
        let (t0, o0) = (p.poses[0].value, first);
        let (t1, o1) = (
            p.poses.last().unwrap().value,
            odom.poses.last().unwrap().value,
        );
        let truth_rel = t0.inverse() * t1;
        let odom_rel = o0.inverse() * o1;
        let (tr, tp, ty) = truth_rel.rotation.to_rpy();
        let (or, op, oy) = odom_rel.rotation.to_rpy();
        assert!(
            (tr - or).abs() < 6.0 * drift.tilt_sigma + 0.01
                && (tp - op).abs() < 6.0 * drift.tilt_sigma + 0.01
        );
        let dp = (truth_rel.translation - odom_rel.translation).norm();
        assert!(dp > 1e-3 || (ty - oy).abs() > 1e-4, "no drift at all");
        // planar odometry stays on the floor
        let flat = planar_path(&hall_route(), 50.0);
        let o = drift_odometry(&flat, &drift, true, 3);
        assert!(o.poses.iter().all(|s| s.value.translation.z.abs() < 1e-12));
    }
}
