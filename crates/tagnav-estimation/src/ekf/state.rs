//! The replayed filter state: [`Core`] (the state after one event), the kidnap
//! [`Hypothesis`], the window of normalised innovations and the time-ordered events of the
//! history (module docs of [`super`], "Late measurements").

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use tagnav_core::LocalizationStatus;

use super::motion::Increment;

/// Size of the filter state: the pose `(x, y, theta)`, then the calibration states.
pub(super) const N: usize = 8;
/// Number of calibration states.
pub(super) const NC: usize = N - 3;
/// Index of `eps_l`, the left wheel's scale error (true travel = measured * (1 + eps_l)).
pub(super) const EPS_L: usize = 3;
/// Index of `eps_r`, the right wheel's scale error.
pub(super) const EPS_R: usize = 4;
/// Index of `eps_b`, the wheel separation's scale error (true = nominal * (1 + eps_b)).
pub(super) const EPS_B: usize = 5;
/// Index of `tau`, the camera's time offset (s): a frame stamped `t` was taken at `t - tau`.
pub(super) const TAU: usize = 6;
/// Index of `delta`, the camera mount's yaw error (rad).
pub(super) const DELTA: usize = 7;

/// The full state covariance.
pub(super) type StateCov = SMatrix<f64, N, N>;
/// The calibration states `(eps_l, eps_r, eps_b, tau, delta)`.
pub(super) type Calib = SVector<f64, NC>;

/// Counters that are part of the replayed state.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct FusionCounts {
    pub(super) accepted: u64,
    pub(super) rejected: u64,
    pub(super) initializations: u64,
    pub(super) reinitializations: u64,
}

/// The alternative pose track that collects rejected measurements.
#[derive(Debug, Clone, Copy)]
pub(super) struct Hypothesis {
    pub(super) mean: Vector3<f64>,
    pub(super) cov: Matrix3<f64>,
    pub(super) count: usize,
    /// Wheel travel `(|dl|, |dr|)` since the hypothesis' last measurement (m).
    pub(super) travel: (f64, f64),
    /// Whether the last rejected measurement disagreed with it (one is let pass: an
    /// outlier among the measurements of a moved robot must not restart the count).
    pub(super) missed: bool,
    /// The smallest squared Mahalanobis distance from the filter's state of the rejected
    /// measurements it holds.
    pub(super) least_mahalanobis2: f64,
}

/// The filter state after one event (everything replay needs).
#[derive(Debug, Clone, Copy)]
pub(super) struct Core {
    /// Time the motion has been applied up to (s).
    pub(super) time: f64,
    /// Stamp for the belief: latest event time.
    pub(super) stamp: f64,
    /// The pose `(x, y, theta)`.
    pub(super) mean: Vector3<f64>,
    /// The calibration states `(eps_l, eps_r, eps_b, tau, delta)` (module docs of
    /// [`super`], "Calibration"); index `k - 3` for the state index `k`.
    pub(super) calib: Calib,
    /// Covariance of `(x, y, theta, eps_l, eps_r, eps_b, tau, delta)`; a state not
    /// estimated has variance 0 and stays at 0.
    pub(super) cov: StateCov,
    pub(super) status: LocalizationStatus,
    pub(super) hypothesis: Option<Hypothesis>,
    pub(super) counts: FusionCounts,
    /// Recent normalised innovations.
    pub(super) nis: NisWindow,
}

/// Largest window of [`EkfConfig::measurement_noise_window`].
pub const MAX_MEASUREMENT_NOISE_WINDOW: usize = 64;

/// Median of chi-square with 3 degrees of freedom (tables): what the NIS of a consistent
/// filter has as its median.
pub(super) const CHI2_3DOF_MEDIAN: f64 = 2.366;

/// The last normalised innovation squares `e^T (P + R)^-1 e` (measurement covariance as
/// given), a ring buffer.
#[derive(Debug, Clone, Copy)]
pub(super) struct NisWindow {
    pub(super) values: [f64; MAX_MEASUREMENT_NOISE_WINDOW],
    pub(super) len: usize,
    pub(super) next: usize,
}

impl Default for NisWindow {
    fn default() -> Self {
        Self {
            values: [0.0; MAX_MEASUREMENT_NOISE_WINDOW],
            len: 0,
            next: 0,
        }
    }
}

impl NisWindow {
    pub(super) fn push(&mut self, nis: f64, window: Option<usize>) {
        let Some(n) = window else { return };
        if !nis.is_finite() || n == 0 {
            return;
        }
        let n = n.min(MAX_MEASUREMENT_NOISE_WINDOW);
        self.values[self.next % n] = nis;
        self.next = (self.next + 1) % n;
        self.len = (self.len + 1).min(n);
    }

    /// The factor on the measurement covariance: `max(1, median / median of chi2(3))`, 1
    /// until the window holds 5 values.
    #[inline]
    pub(super) fn scale(&self) -> f64 {
        if self.len < 5 {
            return 1.0;
        }
        let mut v = self.values;
        let w = &mut v[..self.len];
        w.sort_by(|a, b| a.total_cmp(b));
        let median = if self.len % 2 == 1 {
            w[self.len / 2]
        } else {
            0.5 * (w[self.len / 2 - 1] + w[self.len / 2])
        };
        (median / CHI2_3DOF_MEDIAN).max(1.0)
    }
}

impl Core {
    /// Unlocalized; the calibration states at 0 with the prior variances `calib_var`
    /// (0 = not estimated).
    pub(super) fn start(calib_var: [f64; NC]) -> Self {
        let mut cov = StateCov::zeros();
        for i in 0..3 {
            cov[(i, i)] = UNLOCALIZED_VARIANCE;
        }
        for (i, v) in calib_var.iter().enumerate() {
            cov[(3 + i, 3 + i)] = *v;
        }
        Self {
            time: f64::NEG_INFINITY,
            stamp: 0.0,
            mean: Vector3::zeros(),
            calib: Calib::zeros(),
            cov,
            status: LocalizationStatus::Unlocalized,
            hypothesis: None,
            counts: FusionCounts::default(),
            nis: NisWindow::default(),
        }
    }

    /// The pose block of the covariance.
    pub(super) fn pose_cov(&self) -> Matrix3<f64> {
        self.cov.fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// Sets the pose and its covariance, uncorrelated with the calibration states (kept).
    pub(super) fn set_pose(&mut self, mean: Vector3<f64>, cov: &Matrix3<f64>) {
        self.mean = mean;
        let keep = self.calib_cov();
        self.cov = StateCov::zeros();
        self.cov.fixed_view_mut::<3, 3>(0, 0).copy_from(cov);
        self.cov.fixed_view_mut::<NC, NC>(3, 3).copy_from(&keep);
    }

    /// The calibration block of the covariance.
    pub(super) fn calib_cov(&self) -> SMatrix<f64, NC, NC> {
        self.cov.fixed_view::<NC, NC>(3, 3).into_owned()
    }

    /// The odometry scale states `(eps_l, eps_r, eps_b)`.
    #[inline]
    pub(super) fn scales(&self) -> Vector3<f64> {
        Vector3::new(
            self.calib[EPS_L - 3],
            self.calib[EPS_R - 3],
            self.calib[EPS_B - 3],
        )
    }

    /// The current value of state `k` (3..N).
    #[inline]
    pub(super) fn calib_at(&self, k: usize) -> f64 {
        self.calib[k - 3]
    }
}

/// Variance reported while unlocalized (the mean means nothing).
pub(super) const UNLOCALIZED_VARIANCE: f64 = 1e6;

#[derive(Debug, Clone, Copy)]
pub(super) struct Measurement {
    /// The frame's stamp, where it is fused (the time offset enters the model).
    pub(super) stamp: f64,
    /// Whether the mount and time calibration states apply (a frame of the robot's own
    /// camera); a further camera's frames are fused as given.
    pub(super) calibrated: bool,
    pub(super) z: Vector3<f64>,
    pub(super) r: Matrix3<f64>,
}

#[derive(Debug, Clone, Copy)]
pub(super) enum EventKind {
    Motion(Increment),
    Measurement(Measurement),
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Event {
    pub(super) stamp: f64,
    pub(super) kind: EventKind,
    pub(super) after: Core,
}

impl Event {
    pub(super) fn is_motion(&self) -> bool {
        matches!(self.kind, EventKind::Motion(_))
    }
}
