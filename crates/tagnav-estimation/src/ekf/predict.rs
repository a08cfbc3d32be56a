//! Prediction (module docs of [`super`], "Equations" and "Wheel calibration"):
//! `x <- x * delta`, `P <- F P F^T + V M V^T + G Q_t G^T`, extended by the wheel scale
//! states, applied to a fraction of an odometry interval when a measurement falls inside it.

use nalgebra::{Matrix3x2, Matrix5, Vector2, Vector3};
use tagnav_core::{LocalizationStatus, Se2};

use super::linalg::{all_finite, sandwich};
use super::motion::{self, compose, motion_noise, Increment};
use super::state::{Core, Hypothesis};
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
    let (part, b) = if config.wheel_scale_sigma.is_some() {
        scaled_part(inc, fraction, &core.scale, core.mean[2], separation)
    } else {
        (inc.delta(fraction), Matrix3x2::zeros())
    };
    let (mean, f) = compose(&core.mean, &part, sc);
    let q = motion_noise(&config.process, inc, fraction, dt_part, sc);
    let mut f5 = Matrix5::identity();
    f5.fixed_view_mut::<3, 3>(0, 0).copy_from(&f);
    f5.fixed_view_mut::<3, 2>(0, 3).copy_from(&b);
    let mut cov = f5 * core.cov * f5.transpose();
    {
        let mut pose = cov.fixed_view_mut::<3, 3>(0, 0);
        pose += q;
    }
    if config.wheel_scale_sigma.is_some() && config.wheel_scale_walk > 0.0 {
        let (dl, dr) = wheel_travel(inc, fraction, separation);
        cov[(3, 3)] += config.wheel_scale_walk * dl.abs();
        cov[(4, 4)] += config.wheel_scale_walk * dr.abs();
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
/// scale states, and its Jacobian (world frame) with respect to `(eps_l, eps_r)` at
/// heading `theta` (first order: the chord along the mid heading).
pub(super) fn scaled_part(
    inc: &Increment,
    fraction: f64,
    scale: &Vector2<f64>,
    theta: f64,
    separation: f64,
) -> (Se2, Matrix3x2<f64>) {
    let (dl, dr) = wheel_travel(inc, fraction, separation);
    let (cl, cr) = (dl * (1.0 + scale[0]), dr * (1.0 + scale[1]));
    let ds = 0.5 * (cl + cr);
    let dth = (cr - cl) / separation;
    let xi = Vector3::new(ds, inc.xi[1] * fraction, dth);
    let part = motion::exp_unwrapped(&xi);
    // d(x, y, theta) / d(ds, dth) along the mid heading, times d(ds, dth) / d(eps)
    let (sp, cp) = (theta + 0.5 * dth).sin_cos();
    let g = nalgebra::Matrix3x2::new(cp, -0.5 * ds * sp, sp, 0.5 * ds * cp, 0.0, 1.0);
    let d = nalgebra::Matrix2::new(0.5 * dl, 0.5 * dr, -dl / separation, dr / separation);
    (part, g * d)
}
