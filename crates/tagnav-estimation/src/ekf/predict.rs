//! Prediction (module docs of [`super`], "Equations" and "Wheel calibration"):
//! `x <- x * delta`, `P <- F P F^T + V M V^T + G Q_t G^T`, extended by the wheel scale
//! states, applied to a fraction of an odometry interval when a measurement falls inside it.

use nalgebra::{Matrix3, Vector3};
use tagnav_core::{LocalizationStatus, Se2};

use super::linalg::{all_finite, sandwich};
use super::motion::{self, compose, motion_noise, Increment};
use super::state::{Core, Hypothesis, StateCov, EPS_B, EPS_L, EPS_R};
use super::EkfConfig;
use crate::EstimationError;

/// Applies the motion of `inc` from `core.time` (or its start) up to `until`.
pub(super) fn apply_motion(
    config: &EkfConfig,
    separation: f64,
    core: &mut Core,
    inc: &Increment,
    until: f64,
) -> Result<(), EstimationError> {
    let duration = inc.t_end - inc.t_start;
    let from = core.time.max(inc.t_start);
    let until = until.min(inc.t_end);
    // A zero-length interval (two readings with one stamp) is only ever applied whole: no
    // measurement can fall inside it.
    let fraction = if duration > 0.0 {
        ((until - from) / duration).clamp(0.0, 1.0)
    } else {
        1.0
    };
    core.time = core.time.max(until);
    if fraction == 0.0 || core.status == LocalizationStatus::Unlocalized {
        return Ok(());
    }
    let dt_part = duration.max(0.0) * fraction;
    let sc = core.mean[2].sin_cos();
    let (part, b) = if config.scales_odometry() {
        scaled_part(inc, fraction, &core.scales(), core.mean[2], separation)
    } else {
        (inc.delta(fraction), Matrix3::zeros())
    };
    let (mean, f) = compose(&core.mean, &part, sc);
    let q = motion_noise(&config.process, inc, fraction, dt_part, sc);
    let mut fx = StateCov::identity();
    fx.fixed_view_mut::<3, 3>(0, 0).copy_from(&f);
    fx.fixed_view_mut::<3, 3>(0, EPS_L).copy_from(&b);
    let mut cov = fx * core.cov * fx.transpose();
    {
        let mut pose = cov.fixed_view_mut::<3, 3>(0, 0);
        pose += q;
    }
    if config.wheel_scale_walk > 0.0 {
        let (dl, dr) = wheel_travel(inc, fraction, separation);
        if config.wheel_scale_sigma.is_some() {
            cov[(EPS_L, EPS_L)] += config.wheel_scale_walk * dl.abs();
            cov[(EPS_R, EPS_R)] += config.wheel_scale_walk * dr.abs();
        }
        if config.separation_scale_sigma.is_some() {
            cov[(EPS_B, EPS_B)] += config.wheel_scale_walk * 0.5 * (dl.abs() + dr.abs());
        }
    }
    let cov = cov.symmetric_part();
    let hypothesis = match core.hypothesis {
        Some(h) => {
            let hsc = h.mean[2].sin_cos();
            let (hm, hf) = compose(&h.mean, &part, hsc);
            let hq = motion_noise(&config.process, inc, fraction, dt_part, hsc);
            let (dl, dr) = wheel_travel(inc, fraction, separation);
            Some(Hypothesis {
                mean: hm,
                cov: sandwich(&hf, &h.cov) + hq,
                count: h.count,
                travel: (h.travel.0 + dl.abs(), h.travel.1 + dr.abs()),
                missed: h.missed,
                least_mahalanobis2: h.least_mahalanobis2,
            })
        }
        None => None,
    };
    if !all_finite(mean.as_slice()) || !all_finite(cov.as_slice()) {
        return Err(EstimationError::Numerical {
            context: "EKF prediction gave a non-finite state",
        });
    }
    core.mean = mean;
    core.cov = cov;
    core.hypothesis = hypothesis;
    Ok(())
}

/// The wheel travel `(dl, dr)` as measured over the fraction `fraction` of `inc`.
pub(super) fn wheel_travel(inc: &Increment, fraction: f64, separation: f64) -> (f64, f64) {
    let ds = inc.xi[0] * fraction;
    let dth = inc.xi[2] * fraction;
    (ds - 0.5 * separation * dth, ds + 0.5 * separation * dth)
}

/// The motion of the fraction `fraction` of `inc` with the wheel travel corrected by the
/// scale states `(eps_l, eps_r, eps_b)`, and its Jacobian (world frame) with respect to
/// them at heading `theta` (first order: the chord along the mid heading).
pub(super) fn scaled_part(
    inc: &Increment,
    fraction: f64,
    scale: &Vector3<f64>,
    theta: f64,
    separation: f64,
) -> (Se2, Matrix3<f64>) {
    let (ds, dth) = scaled_twist(inc, fraction, scale, separation);
    let (dl, dr) = wheel_travel(inc, fraction, separation);
    let xi = Vector3::new(ds, inc.xi[1] * fraction, dth);
    let part = motion::exp_unwrapped(&xi);
    // d(x, y, theta) / d(ds, dth) along the mid heading, times d(ds, dth) / d(eps)
    let (sp, cp) = (theta + 0.5 * dth).sin_cos();
    let g = nalgebra::Matrix3x2::new(cp, -0.5 * ds * sp, sp, 0.5 * ds * cp, 0.0, 1.0);
    let b = separation * (1.0 + scale[2]);
    let d = nalgebra::Matrix2x3::new(
        0.5 * dl,
        0.5 * dr,
        0.0,
        -dl / b,
        dr / b,
        -dth / (1.0 + scale[2]),
    );
    (part, g * d)
}

/// The corrected `(ds, dth)` of the fraction `fraction` of `inc`: each wheel's measured
/// travel times `1 + eps`, the turn over the separation times `1 + eps_b`.
pub(super) fn scaled_twist(
    inc: &Increment,
    fraction: f64,
    scale: &Vector3<f64>,
    separation: f64,
) -> (f64, f64) {
    let (dl, dr) = wheel_travel(inc, fraction, separation);
    let (cl, cr) = (dl * (1.0 + scale[0]), dr * (1.0 + scale[1]));
    (0.5 * (cl + cr), (cr - cl) / (separation * (1.0 + scale[2])))
}

/// The base's velocity `(vx, vy, omega)` in the base frame over the odometry interval
/// `inc` (corrected by the scale states); zero for an interval of no duration.
pub(super) fn velocity(
    config: &EkfConfig,
    inc: &Increment,
    core: &Core,
    separation: f64,
) -> Vector3<f64> {
    let duration = inc.t_end - inc.t_start;
    if duration.is_nan() || duration <= 0.0 {
        return Vector3::zeros();
    }
    let (ds, dth) = if config.scales_odometry() {
        scaled_twist(inc, 1.0, &core.scales(), separation)
    } else {
        (inc.xi[0], inc.xi[2])
    };
    Vector3::new(ds, inc.xi[1], dth) / duration
}
