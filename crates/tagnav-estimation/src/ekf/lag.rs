//! The odometry around a camera frame that the time offset's model needs (module docs of
//! [`super`], "Calibration"): the base's motion over the estimated offset before the
//! frame's stamp, the base's velocity there, and the odometry noise over that motion.

use nalgebra::{Matrix3, Vector3};
use tagnav_core::Se2;

use super::motion::Increment;
use super::predict::{scaled_part, velocity, wheel_travel};
use super::state::Core;
use super::EkfConfig;

/// The time offset's expansion point for one frame.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lag {
    /// The offset `tau0` (s) the model is expanded about: the estimate, within `[0, what
    /// the history's odometry covers]`.
    pub(super) tau0: f64,
    /// `odom(t - tau0)^-1 odom(t)`: the base's motion from `t - tau0` to the stamp `t`
    /// (corrected by the scale states).
    pub(super) motion: Se2,
    /// The base's velocity `(vx, vy, omega)` in the base frame about `t - tau0`, averaged
    /// over [`super::VELOCITY_WINDOW_SECONDS`] centred there (not past `t`).
    pub(super) velocity: Vector3<f64>,
    /// Covariance (map frame, `(x, y, theta)`) the odometry's own noise gives `motion`:
    /// the error of the pose at `t - tau0` as known from the pose at `t`.
    pub(super) noise: Matrix3<f64>,
}

impl Lag {
    /// No lag: the frame at its stamp with no velocity.
    pub(super) fn none() -> Self {
        Self {
            tau0: 0.0,
            motion: Se2::identity(),
            velocity: Vector3::zeros(),
            noise: Matrix3::zeros(),
        }
    }
}

/// The time offset's expansion for a frame stamped `t` at the state `core`: `tau0` the
/// offset's estimate within what `intervals_latest_first` (the odometry intervals up to `t`,
/// the one covering `t` first, each used only up to `t`) reach back to, their motion over
/// `[t - tau0, t]`, the velocity over `window` seconds centred at `t - tau0` (not past `t`)
/// and the wheel random walk and time floor over the lag.
pub(super) fn lag_at<'a>(
    config: &EkfConfig,
    separation: f64,
    core: &Core,
    t: f64,
    intervals_latest_first: impl Iterator<Item = &'a Increment> + Clone,
    window: f64,
) -> Lag {
    let tau_hat = core.calib_at(super::state::TAU);
    // How far back the odometry reaches.
    let earliest = intervals_latest_first
        .clone()
        .map(|inc| inc.t_start)
        .fold(t, f64::min);
    let tau0 = tau_hat.clamp(0.0, (t - earliest).max(0.0));
    let from = t - tau0;
    let mut motion = Se2::identity();
    let mut travel = 0.0;
    let (mut vsum, mut vdur) = (Vector3::zeros(), 0.0);
    let (w0, w1) = (from - 0.5 * window, (from + 0.5 * window).min(t));
    let part = |inc: &Increment, fraction: f64| {
        if config.scales_odometry() {
            scaled_part(inc, fraction, &core.scales(), 0.0, separation).0
        } else {
            inc.delta(fraction)
        }
    };
    for inc in intervals_latest_first {
        let (a, b) = (inc.t_start, inc.t_end.min(t));
        let duration = inc.t_end - inc.t_start;
        if b < w0.min(from) {
            break;
        }
        if duration > 0.0 {
            // the velocity window
            let overlap = b.min(w1) - a.max(w0);
            if overlap > 0.0 {
                vsum += velocity(config, inc, core, separation) * overlap;
                vdur += overlap;
            }
            // the lag: the part of [a, b] after `from`
            let (la, lb) = (a.max(from), b);
            if lb > la {
                let fraction = (lb - la) / duration;
                motion = part(inc, fraction) * motion;
                let (dl, dr) = wheel_travel(inc, fraction, separation);
                travel += dl.abs() + dr.abs();
            }
        } else if a > from && a <= t {
            motion = part(inc, 1.0) * motion;
        }
    }
    let velocity = if vdur > 0.0 {
        vsum / vdur
    } else {
        Vector3::zeros()
    };
    // Wheel random walk over the lag (module docs, "Equations"): along and across the
    // path about `walk (|dl| + |dr|) / 4`, in heading `walk (|dl| + |dr|) / d^2`, plus the
    // time floor.
    let walk = config.process.wheel_walk;
    let ps = config.process.per_second;
    let pos = walk * travel / 4.0 + ps[0].max(ps[1]) * tau0;
    let yaw = if separation > 0.0 {
        walk * travel / (separation * separation)
    } else {
        0.0
    } + ps[2] * tau0;
    Lag {
        tau0,
        motion,
        velocity,
        noise: Matrix3::from_diagonal(&Vector3::new(pos, pos, yaw)),
    }
}
