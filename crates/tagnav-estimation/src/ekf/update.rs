//! The measurement update (module docs of [`super`], "Equations" and "Beyond the thesis"):
//! `S = P + R`, `K = P S^-1`, `x <- x + K e`, Joseph-form covariance, with the gate, the
//! innovation-matched noise scale, initialisation and the kidnap hypothesis.

use nalgebra::{Matrix3, Matrix5, Vector2, Vector3};
use tagnav_core::LocalizationStatus;

use super::linalg::all_finite;
use super::linalg::spd_inverse;
use super::motion::wrap;
use super::state::{Core, Hypothesis, Measurement};
use super::{EkfConfig, UpdateOutcome};
use crate::EstimationError;

/// Kalman update of the full state with the pose measurement `z ~ N(., r)`,
/// `H = [I_3 0]`, Joseph form. Returns the posterior pose, scale, covariance and the
/// squared Mahalanobis distance of the innovation.
#[allow(clippy::type_complexity)]
pub(super) fn kalman_full(
    core: &Core,
    z: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> Result<(Vector3<f64>, Vector2<f64>, Matrix5<f64>, f64), EstimationError> {
    let mut e = z - core.mean;
    e[2] = wrap(e[2]);
    let p = &core.cov;
    let s = core.pose_cov() + r;
    let s_inv = spd_inverse(&s).ok_or(EstimationError::Numerical {
        context: "EKF innovation covariance S = P + R is not positive definite",
    })?;
    let d2 = e.dot(&(s_inv * e));
    // K = P H^T S^-1 (5x3)
    let pht = p.fixed_view::<5, 3>(0, 0).into_owned();
    let k = pht * s_inv;
    let dx = k * e;
    let mut mean = core.mean + dx.fixed_rows::<3>(0);
    mean[2] = wrap(mean[2]);
    let scale = core.scale + dx.fixed_rows::<2>(3);
    let mut ikh = Matrix5::identity();
    {
        let mut left = ikh.fixed_view_mut::<5, 3>(0, 0);
        left -= k;
    }
    let cov = (ikh * p * ikh.transpose() + k * r * k.transpose()).symmetric_part();
    if !(d2.is_finite()
        && all_finite(mean.as_slice())
        && all_finite(scale.as_slice())
        && all_finite(cov.as_slice()))
    {
        return Err(EstimationError::Numerical {
            context: "EKF update gave a non-finite state",
        });
    }
    Ok((mean, scale, cov, d2))
}

/// Kalman update of `(mean, cov)` with `z ~ N(., r)`, `H = I`, Joseph form. Returns the
/// posterior and the squared Mahalanobis distance of the innovation.
pub(super) fn kalman(
    mean: &Vector3<f64>,
    cov: &Matrix3<f64>,
    z: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> Result<(Vector3<f64>, Matrix3<f64>, f64), EstimationError> {
    let mut e = z - mean;
    e[2] = wrap(e[2]);
    let s = cov + r;
    let s_inv = spd_inverse(&s).ok_or(EstimationError::Numerical {
        context: "EKF innovation covariance S = P + R is not positive definite",
    })?;
    let d2 = e.dot(&(s_inv * e));
    let k = cov * s_inv;
    let mut new_mean = mean + k * e;
    new_mean[2] = wrap(new_mean[2]);
    let ikh = Matrix3::identity() - k;
    let new_cov = (ikh * cov * ikh.transpose() + k * r * k.transpose()).symmetric_part();
    if !(d2.is_finite() && all_finite(new_mean.as_slice()) && all_finite(new_cov.as_slice())) {
        return Err(EstimationError::Numerical {
            context: "EKF update gave a non-finite state",
        });
    }
    Ok((new_mean, new_cov, d2))
}

/// Square root of the larger eigenvalue of the x-y block of a pose covariance (m).
pub(super) fn position_sigma(r: &Matrix3<f64>) -> f64 {
    let (a, b, c) = (r[(0, 0)], r[(0, 1)], r[(1, 1)]);
    let half_trace = 0.5 * (a + c);
    let det = a * c - b * b;
    (half_trace + (half_trace * half_trace - det).max(0.0).sqrt())
        .max(0.0)
        .sqrt()
}

/// The hypothesis' covariance with the doubt about the wheels since its last measurement:
/// each wheel's travel off by up to `kidnap_odometry_doubt` of it (a systematic error, so
/// the standard deviation grows with the distance, not its square root), as an isotropic
/// position variance `(k ds)^2` and a heading variance `(k (|dl| + |dr|) / d)^2`.
pub(super) fn doubted(config: &EkfConfig, separation: f64, h: &Hypothesis) -> Matrix3<f64> {
    let k = config.kidnap_odometry_doubt;
    let ds = 0.5 * (h.travel.0 + h.travel.1);
    let dth = (h.travel.0 + h.travel.1) / separation;
    let mut c = h.cov;
    c[(0, 0)] += (k * ds).powi(2);
    c[(1, 1)] += (k * ds).powi(2);
    c[(2, 2)] += (k * dth).powi(2);
    c
}

/// Restarts the pose at `mean` with covariance `cov` (the scale states kept) and `status`;
/// a `cov` that is not positive definite is the numerical failure `context`.
fn restart(
    core: &mut Core,
    mean: Vector3<f64>,
    cov: &Matrix3<f64>,
    status: LocalizationStatus,
    context: &'static str,
) -> Result<(), EstimationError> {
    if spd_inverse(cov).is_none() {
        return Err(EstimationError::Numerical { context });
    }
    core.set_pose(mean, cov);
    core.status = status;
    core.hypothesis = None;
    Ok(())
}

pub(super) fn apply_measurement(
    config: &EkfConfig,
    separation: f64,
    core: &mut Core,
    m: &Measurement,
) -> Result<UpdateOutcome, EstimationError> {
    let too_uncertain = config
        .init_max_position_sigma
        .map(|max| (max, position_sigma(&m.r)))
        .filter(|&(max, sigma)| sigma.is_nan() || sigma > max);
    if core.status == LocalizationStatus::Unlocalized {
        if let Some((_, sigma)) = too_uncertain {
            return Ok(UpdateOutcome::TooUncertain {
                position_sigma: sigma,
            });
        }
        restart(
            core,
            m.z,
            &m.r,
            LocalizationStatus::Localized,
            "initial measurement covariance is not positive definite",
        )?;
        core.counts.initializations += 1;
        core.counts.accepted += 1;
        return Ok(UpdateOutcome::Initialized);
    }
    // Measurement noise as the recent innovations show it (never below what the
    // measurement says): the median NIS of the window over chi-square(3)'s median.
    let lambda = core.nis.scale();
    let r = m.r * lambda;
    if config.measurement_noise_window.is_some() && too_uncertain.is_none() {
        if let Some(s_inv) = spd_inverse(&(core.pose_cov() + m.r)) {
            let mut e = m.z - core.mean;
            e[2] = wrap(e[2]);
            core.nis
                .push(e.dot(&(s_inv * e)), config.measurement_noise_window);
        }
    }
    let m = &Measurement { r, ..*m };
    let (mean, scale, cov, d2) = kalman_full(core, &m.z, &m.r)?;
    match config.gate_chi2 {
        Some(gate) if d2 > gate => {
            core.counts.rejected += 1;
            let Some(n) = config.kidnap_after else {
                return Ok(UpdateOutcome::Rejected { mahalanobis2: d2 });
            };
            if too_uncertain.is_some() {
                // Too vague to argue that the robot was moved; the hypothesis stays as it is.
                return Ok(UpdateOutcome::Rejected { mahalanobis2: d2 });
            }
            let fresh = Hypothesis {
                mean: m.z,
                cov: m.r,
                count: 1,
                travel: (0.0, 0.0),
                missed: false,
            };
            let h = match core.hypothesis {
                Some(h) => match kalman(&h.mean, &doubted(config, separation, &h), &m.z, &m.r) {
                    Ok((hm, hc, hd2)) if hd2 <= gate => Hypothesis {
                        mean: hm,
                        cov: hc,
                        count: h.count + 1,
                        travel: (0.0, 0.0),
                        missed: false,
                    },
                    _ if h.count >= 2 && !h.missed => Hypothesis { missed: true, ..h },
                    _ => fresh,
                },
                None => fresh,
            };
            if h.count >= n {
                restart(
                    core,
                    h.mean,
                    &h.cov,
                    LocalizationStatus::Relocalized,
                    "re-initialisation covariance is not positive definite",
                )?;
                core.counts.reinitializations += 1;
                return Ok(UpdateOutcome::Reinitialized);
            }
            core.hypothesis = Some(h);
            Ok(UpdateOutcome::Rejected { mahalanobis2: d2 })
        }
        _ => {
            core.mean = mean;
            core.scale = scale;
            core.cov = cov;
            core.status = LocalizationStatus::Localized;
            core.hypothesis = None;
            core.counts.accepted += 1;
            Ok(UpdateOutcome::Accepted)
        }
    }
}
