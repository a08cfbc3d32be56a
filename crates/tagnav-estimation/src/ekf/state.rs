//! The replayed filter state: [`Core`] (the state after one event), the kidnap
//! [`Hypothesis`], the window of normalised innovations and the time-ordered events of the
//! history (module docs of [`super`], "Late measurements").

use nalgebra::{Matrix3, Matrix5, Vector2, Vector3};
use tagnav_core::LocalizationStatus;

use super::motion::Increment;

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
    /// Wheel scale corrections `(eps_l, eps_r)`: true travel = measured * (1 + eps).
    pub(super) scale: Vector2<f64>,
    /// Covariance of `(x, y, theta, eps_l, eps_r)`.
    pub(super) cov: Matrix5<f64>,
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
    /// Unlocalized; the scale states at their prior (variance `scale_var`, 0 = not
    /// estimated).
    pub(super) fn start(scale_var: f64) -> Self {
        let mut cov = Matrix5::zeros();
        for i in 0..3 {
            cov[(i, i)] = UNLOCALIZED_VARIANCE;
        }
        cov[(3, 3)] = scale_var;
        cov[(4, 4)] = scale_var;
        Self {
            time: f64::NEG_INFINITY,
            stamp: 0.0,
            mean: Vector3::zeros(),
            scale: Vector2::zeros(),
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

    /// Sets the pose and its covariance, uncorrelated with the scale states (kept).
    pub(super) fn set_pose(&mut self, mean: Vector3<f64>, cov: &Matrix3<f64>) {
        self.mean = mean;
        let keep = self.cov.fixed_view::<2, 2>(3, 3).into_owned();
        self.cov = Matrix5::zeros();
        self.cov.fixed_view_mut::<3, 3>(0, 0).copy_from(cov);
        self.cov.fixed_view_mut::<2, 2>(3, 3).copy_from(&keep);
    }
}

/// Variance reported while unlocalized (the mean means nothing).
pub(super) const UNLOCALIZED_VARIANCE: f64 = 1e6;

#[derive(Debug, Clone, Copy)]
pub(super) struct Measurement {
    pub(super) stamp: f64,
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
