//! The measurement update (module docs of [`super`], "Equations" and "Beyond the thesis"):
//! `S = P + R`, `K = P S^-1`, `x <- x + K e`, Joseph-form covariance, with the gate, the
//! innovation-matched noise scale, initialisation and the kidnap hypothesis.

use nalgebra::{Matrix3, SMatrix, Vector2, Vector3};
use tagnav_core::LocalizationStatus;

use super::lag::Lag;
use super::linalg::all_finite;
use super::linalg::spd_inverse;
use super::motion::{compose, wrap};
use super::state::{Calib, Core, Hypothesis, Measurement, StateCov, DELTA, N, NC, TAU};
use super::{EkfConfig, UpdateOutcome};
use crate::EstimationError;

/// The measurement model at the state (module docs of [`super`], "Calibration"): the
/// predicted measurement `h` and its Jacobian `H` (3 x N).
#[derive(Debug, Clone, Copy)]
pub(super) struct MeasurementModel {
    pub(super) h: Vector3<f64>,
    pub(super) jac: SMatrix<f64, 3, N>,
}

impl MeasurementModel {
    /// `h(x, tau, delta) = x' (+) (p - R(delta) p, delta) - v (tau - tau0)` for a frame of
    /// the robot's own camera (`m.calibrated`), `h = x` otherwise, at the pose `pose` and
    /// the calibration of `core`: `x' = x (+) lag^-1` is the pose `tau0` before the stamp
    /// (`lag`: the odometry's motion over `tau0`, and the base's velocity `v` there, base
    /// frame), `pivot` the planar position of the camera in the base frame (the pivot of
    /// the yaw error).
    pub(super) fn at(
        core: &Core,
        pose: &Vector3<f64>,
        m: &Measurement,
        lag: &Lag,
        pivot: &Vector2<f64>,
    ) -> Self {
        let mut jac = SMatrix::<f64, 3, N>::zeros();
        jac.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        if !m.calibrated {
            return Self { h: *pose, jac };
        }
        // the pose at the frame's time as the expansion point has it, and d x' / d x
        let (mut h, jx) = if lag.tau0 != 0.0 {
            compose(pose, &lag.motion.inverse(), pose[2].sin_cos())
        } else {
            (*pose, Matrix3::identity())
        };
        // d h / d x'
        let mut jm = Matrix3::<f64>::identity();
        let (st, ct) = h[2].sin_cos();
        let rot = |v: Vector2<f64>| Vector2::new(ct * v[0] - st * v[1], st * v[0] + ct * v[1]);
        let delta = core.calib_at(DELTA);
        if delta != 0.0 || core.cov[(DELTA, DELTA)] > 0.0 {
            let (sd, cd) = delta.sin_cos();
            // a = p - R(delta) p, the camera's planar shift in the base frame
            let rp = Vector2::new(cd * pivot[0] - sd * pivot[1], sd * pivot[0] + cd * pivot[1]);
            let ra = rot(pivot - rp);
            h[0] += ra[0];
            h[1] += ra[1];
            h[2] += delta;
            // d R(theta) a / d theta = (-(R a)_y, (R a)_x)
            jm[(0, 2)] -= ra[1];
            jm[(1, 2)] += ra[0];
            // d a / d delta = -R'(delta) p = (rp_y, -rp_x), rotated into the map frame
            let da = rot(Vector2::new(rp[1], -rp[0]));
            jac[(0, DELTA)] = da[0];
            jac[(1, DELTA)] = da[1];
            jac[(2, DELTA)] = 1.0;
        }
        let dtau = core.calib_at(TAU) - lag.tau0;
        if core.calib_at(TAU) != 0.0 || core.cov[(TAU, TAU)] > 0.0 {
            let v = &lag.velocity;
            let rv = rot(Vector2::new(v[0], v[1]));
            h[0] -= rv[0] * dtau;
            h[1] -= rv[1] * dtau;
            h[2] -= v[2] * dtau;
            jm[(0, 2)] += rv[1] * dtau;
            jm[(1, 2)] -= rv[0] * dtau;
            jac[(0, TAU)] = -rv[0];
            jac[(1, TAU)] = -rv[1];
            jac[(2, TAU)] = -v[2];
        }
        jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&(jm * jx));
        h[2] = wrap(h[2]);
        Self { h, jac }
    }

    /// The pose whose prediction is `m.z` at the current calibration (the model inverted
    /// by Gauss-Newton from `z` itself, a few steps), with the Jacobians of that pose with
    /// respect to `z` (`Hx^-1`) and to the calibration (`-Hx^-1 Hc`); `None` when `Hx` is
    /// singular (never, for a yaw error below the configured bound).
    #[allow(clippy::type_complexity)]
    pub(super) fn invert(
        core: &Core,
        m: &Measurement,
        lag: &Lag,
        pivot: &Vector2<f64>,
    ) -> Option<(Vector3<f64>, Matrix3<f64>, SMatrix<f64, 3, NC>)> {
        let mut pose = m.z;
        let mut model = Self::at(core, &pose, m, lag, pivot);
        for _ in 0..3 {
            let mut e = m.z - model.h;
            e[2] = wrap(e[2]);
            let hx = model.jac.fixed_view::<3, 3>(0, 0).into_owned();
            pose += hx.try_inverse()? * e;
            pose[2] = wrap(pose[2]);
            model = Self::at(core, &pose, m, lag, pivot);
        }
        let hx_inv = model
            .jac
            .fixed_view::<3, 3>(0, 0)
            .into_owned()
            .try_inverse()?;
        let hc = model.jac.fixed_view::<3, NC>(0, 3).into_owned();
        Some((pose, hx_inv, -hx_inv * hc))
    }
}

/// Kalman update of the full state with the pose measurement `z ~ N(h, r)` through the
/// model's Jacobian `H`, Joseph form. Returns the posterior pose, calibration, covariance
/// and the squared Mahalanobis distance of the innovation.
#[allow(clippy::type_complexity)]
pub(super) fn kalman_full(
    core: &Core,
    model: &MeasurementModel,
    z: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> Result<(Vector3<f64>, Calib, StateCov, f64), EstimationError> {
    let mut e = z - model.h;
    e[2] = wrap(e[2]);
    let p = &core.cov;
    let pht = p * model.jac.transpose();
    let s = (model.jac * pht + r).symmetric_part();
    let s_inv = spd_inverse(&s).ok_or(EstimationError::Numerical {
        context: "EKF innovation covariance S = H P H^T + R is not positive definite",
    })?;
    let d2 = e.dot(&(s_inv * e));
    // K = P H^T S^-1 (N x 3)
    let k = pht * s_inv;
    let dx = k * e;
    let mut mean = core.mean + dx.fixed_rows::<3>(0);
    mean[2] = wrap(mean[2]);
    let calib = core.calib + dx.fixed_rows::<NC>(3);
    let ikh = StateCov::identity() - k * model.jac;
    let cov = (ikh * p * ikh.transpose() + k * r * k.transpose()).symmetric_part();
    if !(d2.is_finite()
        && all_finite(mean.as_slice())
        && all_finite(calib.as_slice())
        && all_finite(cov.as_slice()))
    {
        return Err(EstimationError::Numerical {
            context: "EKF update gave a non-finite state",
        });
    }
    Ok((mean, calib, cov, d2))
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

/// Starts the pose from the measurement through the calibration states: `x = g(z, c)`
/// inverts `z = h(x, c)`, so `P_xx = Gz R Gz^T + Gc P_cc Gc^T` and `P_xc = Gc P_cc` (the
/// pose is as uncertain as the camera's time and mount, and correlated with them).
fn start_through_calibration(
    core: &mut Core,
    m: &Measurement,
    lag: &Lag,
    pivot: &Vector2<f64>,
) -> Result<(), EstimationError> {
    let Some((pose, gz, gc)) = MeasurementModel::invert(core, m, lag, pivot) else {
        return Err(EstimationError::Numerical {
            context: "the measurement model cannot be inverted at the initial measurement",
        });
    };
    let pcc = core.calib_cov();
    let pxx = (gz * m.r * gz.transpose() + gc * pcc * gc.transpose()).symmetric_part();
    let pxc = gc * pcc;
    if !(all_finite(pose.as_slice()) && all_finite(pxx.as_slice()) && all_finite(pxc.as_slice())) {
        return Err(EstimationError::Numerical {
            context: "EKF initialisation gave a non-finite state",
        });
    }
    core.mean = pose;
    core.cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&pxx);
    core.cov.fixed_view_mut::<3, NC>(0, 3).copy_from(&pxc);
    core.cov
        .fixed_view_mut::<NC, 3>(3, 0)
        .copy_from(&pxc.transpose());
    Ok(())
}

/// Fuses `m` into `core`: initialisation, gate, kidnap hypothesis, Kalman update.
/// `lag` is the odometry over the time offset's expansion point before the frame (for the
/// time offset), `pivot` the camera's planar position in the base frame (for the mount yaw).
pub(super) fn apply_measurement(
    config: &EkfConfig,
    separation: f64,
    core: &mut Core,
    m: &Measurement,
    lag: &Lag,
    pivot: &Vector2<f64>,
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
        if m.calibrated {
            start_through_calibration(core, m, lag, pivot)?;
        }
        core.counts.initializations += 1;
        core.counts.accepted += 1;
        return Ok(UpdateOutcome::Initialized);
    }
    // Measurement noise as the recent innovations show it (never below what the
    // measurement says): the median NIS of the window over chi-square(3)'s median.
    let lambda = core.nis.scale();
    // The odometry's noise over the lag (zero without the time offset): the frame measures
    // the pose `tau0` before the state's.
    let lag_noise = lag.noise;
    let r = m.r * lambda + lag_noise;
    let model = MeasurementModel::at(core, &core.mean, m, lag, pivot);
    if config.measurement_noise_window.is_some() && too_uncertain.is_none() {
        let hph = model.jac * core.cov * model.jac.transpose();
        if let Some(s_inv) = spd_inverse(&(hph.symmetric_part() + m.r + lag_noise)) {
            let mut e = m.z - model.h;
            e[2] = wrap(e[2]);
            core.nis
                .push(e.dot(&(s_inv * e)), config.measurement_noise_window);
        }
    }
    let m = &Measurement { r, ..*m };
    let (mean, calib, cov, d2) = kalman_full(core, &model, &m.z, &m.r)?;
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
                least_mahalanobis2: d2,
            };
            let h = match core.hypothesis {
                Some(h) => match kalman(&h.mean, &doubted(config, separation, &h), &m.z, &m.r) {
                    Ok((hm, hc, hd2)) if hd2 <= gate => Hypothesis {
                        mean: hm,
                        cov: hc,
                        count: h.count + 1,
                        travel: (0.0, 0.0),
                        missed: false,
                        least_mahalanobis2: h.least_mahalanobis2.min(d2),
                    },
                    _ if h.count >= 2 && !h.missed => Hypothesis { missed: true, ..h },
                    _ => fresh,
                },
                None => fresh,
            };
            // Fewer agreeing measurements suffice when they pin the robot down far from
            // where the filter has it.
            let needed = match config.kidnap_precise {
                Some(k)
                    if !h.missed
                        && position_sigma(&h.cov) <= k.position_sigma
                        && h.least_mahalanobis2 >= k.mahalanobis2 =>
                {
                    k.after.min(n)
                }
                _ => n,
            };
            if h.count >= needed {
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
            core.calib = calib;
            core.cov = cov;
            core.status = LocalizationStatus::Localized;
            core.hypothesis = None;
            core.counts.accepted += 1;
            Ok(UpdateOutcome::Accepted)
        }
    }
}
