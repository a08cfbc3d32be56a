//! # The odometry / tag-pose extended Kalman filter
//!
//! State: the planar pose `map_from_base = (x, y, theta)` with its 3x3 covariance, and by
//! default the two wheels' scale errors (see "Wheel calibration" below).
//! Velocities are not in the state: every odometry form tagnav takes (ticks, wheel speeds,
//! twists, poses) is used as the *input* of the motion model, which already says how the base
//! moved over each interval; a velocity state would only be needed to extrapolate between
//! odometry readings or to fuse velocity observations, neither of which happens here, and it
//! would add two states whose dynamics (a random-walk acceleration) we would have to invent.
//!
//! ## Equations (thesis eq. 3.20-3.27, Simon 2006 pp. 407-410)
//! Prediction (eq. 3.22-3.23): `x <- x * delta`, `P <- F P F^T + V M V^T + G Q_t G^T`.
//! - Wheel motion (eq. 3.17-3.18): wheel travel `dl`, `dr` (from ticks:
//!   `2 pi r dticks / ticks_per_revolution`; from wheel speeds `r w dt`) gives
//!   `ds = (dr + dl) / 2`, `dth = (dr - dl) / d`; a twist gives `ds = v dt`, `dth = w dt`;
//!   speeds and twists are held over the interval since the previous reading.
//! - `delta = exp(ds, 0, dth)`, the exact constant-curvature arc
//!   (`x += ds sinc(dth/2) cos(theta + dth/2)`, straight line `x += ds cos theta` in the
//!   limit) where eq. 3.19 as printed steps along the final heading (available as
//!   [`MotionModel::ThesisEq319`], used by [`EkfConfig::thesis`]). An odometry pose reading
//!   gives `delta = odom_from_prev^-1 odom_from_cur` directly.
//! - Noise: `delta` decomposed into `rot1, trans, rot2` (*Probabilistic Robotics* table 5.6,
//!   signed `trans` when reversing) with variances `M = diag(a1 rot1^2 + a2 trans^2,
//!   a3 trans^2 + a4 (rot1^2 + rot2^2), a1 rot2^2 + a2 trans^2)`, `V` the Jacobian of
//!   `g = (x + trans cos(theta + rot1), y + trans sin(theta + rot1), theta + rot1 + rot2)`;
//!   plus a floor `Q_t = per_second * dt` in the body frame (`G` its rotation). As in the
//!   book, the alpha part depends on the odometry rate (variance per interval grows with
//!   the square of the interval's motion): tune the alphas for the rate you run.
//! - Wheel random walk (tagnav's default, Siegwart et al. eq. 5.9): each wheel's travel
//!   error has variance `wheel_walk * |travel|`, which adds the same variance however the
//!   motion is split into readings; it enters `M` as a full covariance of
//!   `(rot1, trans, rot2)` (see `motion.rs`). The default alphas are zero.
//!
//! Update with a pose measurement `z` (`h(x) = x`, `H = I`):
//! `e = z - x` with the yaw wrapped to `(-pi, pi]` (eq. 3.24), `S = P + R`,
//! `K = P S^-1` (eq. 3.25), `x <- x + K e` (eq. 3.26), and instead of eq. 3.27 the Joseph
//! form `P <- (I - K) P (I - K)^T + K R K^T`, symmetrised, which stays positive
//! semi-definite under rounding.
//!
//! ## Wheel calibration (tagnav's default; Martinelli, Tomatis, Siegwart 2007, "Simultaneous
//! localization and odometry self calibration for mobile robots")
//! A wheel whose radius is off by a fraction `eps` turns every reading into a systematic
//! error: half a percent between the wheels turns the heading by 2.5 degrees per full spin,
//! which no white process noise describes. With `wheel_scale_sigma` set, the state is
//! `(x, y, theta, eps_l, eps_r)`, the true travel of each wheel being the measured one times
//! `1 + eps`. Prediction corrects the wheel travel with the current `eps` and extends `F`
//! with `B = d(x, y, theta) / d(eps)`, `G D` where `G = [[c, -ds s / 2], [s, ds c / 2],
//! [0, 1]]` (heading `theta + dth / 2`) and `D = [[dl / 2, dr / 2], [-dl / d, dr / d]]`;
//! `eps` starts at 0 with variance `wheel_scale_sigma^2` and walks by `wheel_scale_walk`
//! per metre rolled. The pose measurement `H = [I_3 0]` makes `eps` observable as soon as the
//! robot turns and drives between fixes; the belief reports the pose block.
//!
//! ## Beyond the thesis
//! - **Outlier gating**: a measurement with `e^T S^-1 e > gate` (default 11.345, the 99 %
//!   point of chi-square with 3 dof) is rejected and counted.
//! - **Global localization**: the filter starts [`LocalizationStatus::Unlocalized`]; the first
//!   measurement initialises the state with its own covariance.
//! - **Kidnapping**: rejected measurements are tracked by a second hypothesis (a copy of the
//!   filter started at the first rejected measurement, predicted by the same odometry). When
//!   `kidnap_after` rejected measurements in a row agree with that hypothesis (each inside
//!   the same gate), the state is re-initialised from it (the latest measurement fused with
//!   the earlier ones of the run) and the status becomes
//!   [`LocalizationStatus::Relocalized`] until the next accepted measurement.
//! - **Late measurements**: odometry and measurements are kept in a time-ordered history of
//!   `history_seconds`, each with the filter state after it. A measurement is fused at its own
//!   stamp: the odometry interval around it is split (a fraction of the twist before, the
//!   rest after), and every later event is re-applied. A measurement newer than all odometry
//!   is fused at once against the latest state and re-fused at its stamp when the odometry
//!   covering it arrives. The result does not depend on arrival order. Measurements older
//!   than the history are refused ([`UpdateOutcome::TooOld`]) and counted; measurements
//!   stamped more than the history ahead of the latest odometry are an error
//!   ([`EstimationError::MeasurementAhead`]: the clocks disagree).
//!
//! ## Use
//! ```
//! use nalgebra::Matrix3;
//! use tagnav_core::{LocalizationStatus, Odometry, OdometryReading, PoseMeasurement, RobotConfig, Se2};
//! use tagnav_estimation::ekf::{Ekf, EkfConfig, UpdateOutcome};
//!
//! let mut ekf = Ekf::new(EkfConfig::default(), RobotConfig::turtlebot2())?;
//! assert_eq!(ekf.belief().status, LocalizationStatus::Unlocalized);
//! ekf.predict(&Odometry { stamp: 0.00, reading: OdometryReading::Ticks { left: 0, right: 0 } })?;
//! ekf.predict(&Odometry { stamp: 0.01, reading: OdometryReading::Ticks { left: 30, right: 32 } })?;
//! let frame = PoseMeasurement {
//!     stamp: 0.005, // a camera frame from between the two odometry readings
//!     map_from_base: Se2::new(1.0, 2.0, 0.5),
//!     covariance: Matrix3::from_diagonal_element(1e-3),
//!     tags_used: vec![4], tags_rejected: vec![], unknown_tags: 0, residual_rms_px: 0.3,
//! };
//! assert_eq!(ekf.update(&frame)?, UpdateOutcome::Initialized);
//! assert_eq!(ekf.belief().status, LocalizationStatus::Localized);
//! assert_eq!(ekf.stats().late, 1);
//! # Ok::<(), tagnav_estimation::EstimationError>(())
//! ```

mod motion;

pub use motion::{MotionModel, ProcessNoise};

use std::collections::VecDeque;

use nalgebra::{Matrix3, Matrix3x2, Matrix5, Vector2, Vector3};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{Belief, LocalizationStatus, Odometry, PoseMeasurement, RobotConfig, Se2};

use crate::EstimationError;
use motion::{compose, motion_noise, wrap, Increment, OdometryTracker};

/// Chi-square 99 % quantile with 3 degrees of freedom (tables, e.g. NIST/SEMATECH
/// e-Handbook 1.3.6.7.4): gate on the 3-dof pose innovation.
pub const CHI2_3DOF_99: f64 = 11.345;

/// Default gate: chi-square 3 dof 99 %, so 1 % of good measurements are refused.
pub const DEFAULT_GATE_CHI2: f64 = CHI2_3DOF_99;

/// Default number of agreeing rejected measurements before re-initialising: 4 frames at
/// 10-30 Hz is 0.1-0.4 s, long enough that two random outliers (which rarely agree with
/// each other) do not move the filter, short enough to recover within 5 measurements.
pub const DEFAULT_KIDNAP_AFTER: usize = 4;

/// Default bound on the position standard deviation (m) of a measurement that may start (or
/// restart) the filter: a lone far tag whose planar ambiguity survives spans metres between
/// its two branches, and starting on the wrong one costs seconds of error; 0.2 m admits every
/// multi-tag frame and every near tag.
pub const DEFAULT_INIT_MAX_POSITION_SIGMA: f64 = 0.2;

/// Default history: 1.5 s holds camera frames delivered up to a second late at any
/// odometry rate, a few hundred events at 100 Hz.
pub const DEFAULT_HISTORY_SECONDS: f64 = 1.5;

/// Default alpha1..4: none; the wheel random walk ([`DEFAULT_WHEEL_WALK`]) models the
/// encoders without depending on the odometry rate (the alpha model's variance per interval
/// grows with the square of the interval's motion, so its figures hold for one rate only).
pub const DEFAULT_ALPHA: [f64; 4] = [0.0; 4];

/// Default wheel random walk: (3 mm)^2 per metre each wheel rolls, a Kobuki-class encoder
/// on a hard floor (heading drifts a few degrees per 10 m).
pub const DEFAULT_WHEEL_WALK: f64 = 9e-6;

/// Default prior standard deviation of each wheel's scale error: 1 %, a tyre's radius
/// known to a third of a millimetre, or its wear and pressure.
pub const DEFAULT_WHEEL_SCALE_SIGMA: f64 = 0.01;

/// Default random walk of the wheel scale errors: (0.1 %)^2 per metre rolled, so a change
/// of load or floor is followed within tens of metres.
pub const DEFAULT_WHEEL_SCALE_WALK: f64 = 1e-6;

/// Default doubt of the re-initialisation hypothesis about the wheels: half of each wheel's
/// travel (a wheel spinning on a slippery patch counts half as much again as it rolls).
pub const DEFAULT_KIDNAP_ODOMETRY_DOUBT: f64 = 0.5;

/// Default window of [`EkfConfig::measurement_noise_window`]: 15 measurements, half a
/// second at 30 Hz; its median ignores up to 7 outliers, so a kidnap is re-initialised
/// (after [`DEFAULT_KIDNAP_AFTER`] measurements) before it could inflate the noise.
pub const DEFAULT_MEASUREMENT_NOISE_WINDOW: usize = 15;

/// Default time-proportional floor, for motion the encoders miss (slip, a push while
/// standing): (0.3 mm)^2/s along and across, (1 mrad)^2/s in yaw.
pub const DEFAULT_PER_SECOND: [f64; 3] = [1e-7, 1e-7, 1e-6];

/// The thesis filter's fixed measurement standard deviations (5 cm, 0.05 rad): the thesis
/// gives no figures; these are the accuracy it reports for the tag localization.
pub const THESIS_MEASUREMENT_SIGMA: [f64; 3] = [0.05, 0.05, 0.05];

/// The thesis filter's fixed process noise rates (body frame, per second): 5 cm/sqrt(s),
/// 0.05 rad/sqrt(s), independent of the motion.
pub const THESIS_PER_SECOND: [f64; 3] = [0.0025, 0.0025, 0.0025];

/// Where the measurement covariance comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeasurementNoise {
    /// The measurement's own covariance, multiplied by `scale` (1 = trust it as it is).
    FromMeasurement { scale: f64 },
    /// A fixed covariance of `(x, y, yaw)`, ignoring the measurement's (the thesis).
    Fixed(Matrix3<f64>),
}

/// Configuration of the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfConfig {
    /// How wheel motion moves the base.
    pub motion: MotionModel,
    /// Motion-model noise.
    pub process: ProcessNoise,
    /// Measurement covariance.
    pub measurement: MeasurementNoise,
    /// Mahalanobis gate on the squared innovation distance; `None` accepts everything.
    pub gate_chi2: Option<f64>,
    /// Re-initialise after this many rejected measurements in a row that agree with each
    /// other; `None` never does (needs `gate_chi2`).
    pub kidnap_after: Option<usize>,
    /// How far back (s, behind the newest event) late measurements can still be fused.
    pub history_seconds: f64,
    /// Only a measurement whose position standard deviation (m, the square root of the
    /// larger eigenvalue of its x-y covariance) is at most this may initialise the filter or
    /// feed a re-initialisation hypothesis; `None` takes the first measurement as it comes.
    pub init_max_position_sigma: Option<f64>,
    /// Estimate each wheel's scale error (module docs, "Wheel calibration"): the prior
    /// standard deviation of the two scale states; `None` keeps the odometry as given.
    pub wheel_scale_sigma: Option<f64>,
    /// Random walk of the scale states: variance per metre the wheel rolls (1/m).
    pub wheel_scale_walk: f64,
    /// Inflate the measurement covariance by what the last this-many normalised innovations
    /// show: `R <- R max(1, median(NIS) / 2.366)` over the window's normalised innovations
    /// `e^T (P + R)^-1 e` (covariance matching; measurements too vague to start the filter
    /// are left out); `None` takes the
    /// measurement covariance as given. At most [`MAX_MEASUREMENT_NOISE_WINDOW`].
    pub measurement_noise_window: Option<usize>,
    /// How far the re-initialisation hypothesis doubts the wheels: each wheel's travel
    /// between two of its measurements may be off by this fraction (slip, a push), so that
    /// measurements of a robot whose odometry went wrong still agree with each other.
    pub kidnap_odometry_doubt: f64,
}

impl Default for EkfConfig {
    /// tagnav's filter: measurement covariances as given, motion-proportional noise, gate
    /// on, kidnap recovery on, 1.5 s of history.
    fn default() -> Self {
        Self {
            motion: MotionModel::ExactArc,
            process: ProcessNoise {
                alpha: DEFAULT_ALPHA,
                per_second: Vector3::from(DEFAULT_PER_SECOND),
                wheel_walk: DEFAULT_WHEEL_WALK,
            },
            measurement: MeasurementNoise::FromMeasurement { scale: 1.0 },
            gate_chi2: Some(DEFAULT_GATE_CHI2),
            kidnap_after: Some(DEFAULT_KIDNAP_AFTER),
            history_seconds: DEFAULT_HISTORY_SECONDS,
            init_max_position_sigma: Some(DEFAULT_INIT_MAX_POSITION_SIGMA),
            wheel_scale_sigma: Some(DEFAULT_WHEEL_SCALE_SIGMA),
            wheel_scale_walk: DEFAULT_WHEEL_SCALE_WALK,
            kidnap_odometry_doubt: DEFAULT_KIDNAP_ODOMETRY_DOUBT,
            measurement_noise_window: Some(DEFAULT_MEASUREMENT_NOISE_WINDOW),
        }
    }
}

impl EkfConfig {
    /// The thesis's filter as a baseline: its motion step (eq. 3.19 as printed), fixed
    /// measurement noise (the measurement's covariance ignored), fixed process noise, no
    /// gating, no kidnap recovery. The thesis assumed a known start; here it is initialised
    /// from the first measurement. Late measurements are handled as in tagnav's filter (the
    /// thesis does not say), so comparisons isolate the model, the noise and the gate.
    pub fn thesis() -> Self {
        let s = THESIS_MEASUREMENT_SIGMA;
        Self {
            motion: MotionModel::ThesisEq319,
            process: ProcessNoise {
                alpha: [0.0; 4],
                per_second: Vector3::from(THESIS_PER_SECOND),
                wheel_walk: 0.0,
            },
            measurement: MeasurementNoise::Fixed(Matrix3::from_diagonal(&Vector3::new(
                s[0] * s[0],
                s[1] * s[1],
                s[2] * s[2],
            ))),
            gate_chi2: None,
            kidnap_after: None,
            history_seconds: DEFAULT_HISTORY_SECONDS,
            init_max_position_sigma: None,
            wheel_scale_sigma: None,
            wheel_scale_walk: 0.0,
            kidnap_odometry_doubt: 0.0,
            measurement_noise_window: None,
        }
    }

    /// Prior variance of the scale states (0 when not estimated).
    fn scale_variance(&self) -> f64 {
        self.wheel_scale_sigma.map_or(0.0, |s| s * s)
    }

    fn validate(&self) -> Result<(), EstimationError> {
        let bad = |name: &'static str, value: f64, reason: &'static str| {
            Err(EstimationError::InvalidConfig {
                name,
                value,
                reason,
            })
        };
        for (i, a) in self.process.alpha.iter().enumerate() {
            if !(a.is_finite() && *a >= 0.0) {
                let name = ["alpha1", "alpha2", "alpha3", "alpha4"][i];
                return bad(name, *a, "must be finite and >= 0");
            }
        }
        let w = self.process.wheel_walk;
        if !(w.is_finite() && w >= 0.0) {
            return bad("wheel_walk", w, "must be finite and >= 0");
        }
        for v in self.process.per_second.iter() {
            if !(v.is_finite() && *v >= 0.0) {
                return bad("per_second", *v, "must be finite and >= 0");
            }
        }
        match self.measurement {
            MeasurementNoise::FromMeasurement { scale } => {
                if !(scale.is_finite() && scale > 0.0) {
                    return bad("measurement scale", scale, "must be finite and > 0");
                }
            }
            MeasurementNoise::Fixed(r) => {
                if !r.iter().all(|v| v.is_finite()) || r.symmetric_part().cholesky().is_none() {
                    return bad(
                        "fixed measurement covariance",
                        r[(0, 0)],
                        "must be finite, symmetric positive definite",
                    );
                }
            }
        }
        if let Some(g) = self.gate_chi2 {
            if !(g.is_finite() && g > 0.0) {
                return bad("gate_chi2", g, "must be finite and > 0");
            }
        }
        if let Some(n) = self.kidnap_after {
            if n == 0 {
                return bad("kidnap_after", 0.0, "must be >= 1");
            }
            if self.gate_chi2.is_none() {
                return bad(
                    "kidnap_after",
                    n as f64,
                    "needs gate_chi2 (without a gate nothing is rejected)",
                );
            }
        }
        if !(self.history_seconds.is_finite() && self.history_seconds >= 0.0) {
            return bad("history_seconds", self.history_seconds, "must be >= 0");
        }
        if let Some(s) = self.wheel_scale_sigma {
            if !(s.is_finite() && s > 0.0 && s < 0.5) {
                return bad("wheel_scale_sigma", s, "must be finite, > 0 and < 0.5");
            }
        }
        if let Some(n) = self.measurement_noise_window {
            if n == 0 || n > MAX_MEASUREMENT_NOISE_WINDOW {
                return bad(
                    "measurement_noise_window",
                    n as f64,
                    "must be 1..=MAX_MEASUREMENT_NOISE_WINDOW",
                );
            }
        }
        let k = self.kidnap_odometry_doubt;
        if !(k.is_finite() && k >= 0.0) {
            return bad("kidnap_odometry_doubt", k, "must be finite and >= 0");
        }
        if !(self.wheel_scale_walk.is_finite() && self.wheel_scale_walk >= 0.0) {
            return bad(
                "wheel_scale_walk",
                self.wheel_scale_walk,
                "must be finite and >= 0",
            );
        }
        if let Some(s) = self.init_max_position_sigma {
            if !(s.is_finite() && s > 0.0) {
                return bad("init_max_position_sigma", s, "must be finite and > 0");
            }
        }
        Ok(())
    }
}

/// What became of one measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateOutcome {
    /// The filter was unlocalized; the state is now this measurement.
    Initialized,
    /// Fused.
    Accepted,
    /// Outside the gate (`mahalanobis2` = squared Mahalanobis distance of the innovation).
    Rejected { mahalanobis2: f64 },
    /// Rejected, but the last `kidnap_after` measurements agreed with each other: the state
    /// was re-initialised from them.
    Reinitialized,
    /// Stamped before the history kept for late measurements; not fused.
    TooOld { stamp: f64, oldest: f64 },
    /// Too uncertain (position standard deviation in m) to start the filter, or to count
    /// toward re-initialisation; not fused (`EkfConfig::init_max_position_sigma`).
    TooUncertain { position_sigma: f64 },
}

/// Counters of the filter. `accepted`, `rejected`, `initializations` and
/// `reinitializations` count the measurements as fused at their own time (they equal those
/// of in-order delivery); the others count calls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EkfStats {
    /// Measurements fused.
    pub accepted: u64,
    /// Measurements gated out.
    pub rejected: u64,
    /// First initialisations (from unlocalized).
    pub initializations: u64,
    /// Re-initialisations after kidnapping.
    pub reinitializations: u64,
    /// Odometry readings taken.
    pub predictions: u64,
    /// Measurements that arrived stamped before the latest odometry and were fused by replay.
    pub late: u64,
    /// Measurements older than the history, refused.
    pub too_old: u64,
}

/// Counters that are part of the replayed state.
#[derive(Debug, Clone, Copy, Default)]
struct FusionCounts {
    accepted: u64,
    rejected: u64,
    initializations: u64,
    reinitializations: u64,
}

/// The alternative pose track that collects rejected measurements.
#[derive(Debug, Clone, Copy)]
struct Hypothesis {
    mean: Vector3<f64>,
    cov: Matrix3<f64>,
    count: usize,
    /// Wheel travel `(|dl|, |dr|)` since the hypothesis' last measurement (m).
    travel: (f64, f64),
    /// Whether the last rejected measurement disagreed with it (one is let pass: an
    /// outlier among the measurements of a moved robot must not restart the count).
    missed: bool,
}

/// The filter state after one event (everything replay needs).
#[derive(Debug, Clone, Copy)]
struct Core {
    /// Time the motion has been applied up to (s).
    time: f64,
    /// Stamp for the belief: latest event time.
    stamp: f64,
    /// The pose `(x, y, theta)`.
    mean: Vector3<f64>,
    /// Wheel scale corrections `(eps_l, eps_r)`: true travel = measured * (1 + eps).
    scale: Vector2<f64>,
    /// Covariance of `(x, y, theta, eps_l, eps_r)`.
    cov: Matrix5<f64>,
    status: LocalizationStatus,
    hypothesis: Option<Hypothesis>,
    counts: FusionCounts,
    /// Recent normalised innovations.
    nis: NisWindow,
}

/// Largest window of [`EkfConfig::measurement_noise_window`].
pub const MAX_MEASUREMENT_NOISE_WINDOW: usize = 64;

/// Median of chi-square with 3 degrees of freedom (tables): what the NIS of a consistent
/// filter has as its median.
const CHI2_3DOF_MEDIAN: f64 = 2.366;

/// The last normalised innovation squares `e^T (P + R)^-1 e` (measurement covariance as
/// given), a ring buffer.
#[derive(Debug, Clone, Copy)]
struct NisWindow {
    values: [f64; MAX_MEASUREMENT_NOISE_WINDOW],
    len: usize,
    next: usize,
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
    fn push(&mut self, nis: f64, window: Option<usize>) {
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
    fn scale(&self) -> f64 {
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
    fn start(scale_var: f64) -> Self {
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
    fn pose_cov(&self) -> Matrix3<f64> {
        self.cov.fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// Sets the pose and its covariance, uncorrelated with the scale states (kept).
    fn set_pose(&mut self, mean: Vector3<f64>, cov: &Matrix3<f64>) {
        self.mean = mean;
        let keep = self.cov.fixed_view::<2, 2>(3, 3).into_owned();
        self.cov = Matrix5::zeros();
        self.cov.fixed_view_mut::<3, 3>(0, 0).copy_from(cov);
        self.cov.fixed_view_mut::<2, 2>(3, 3).copy_from(&keep);
    }
}

/// Variance reported while unlocalized (the mean means nothing).
const UNLOCALIZED_VARIANCE: f64 = 1e6;

#[derive(Debug, Clone, Copy)]
struct Measurement {
    stamp: f64,
    z: Vector3<f64>,
    r: Matrix3<f64>,
}

#[derive(Debug, Clone, Copy)]
enum EventKind {
    Motion(Increment),
    Measurement(Measurement),
}

#[derive(Debug, Clone, Copy)]
struct Event {
    stamp: f64,
    kind: EventKind,
    after: Core,
}

impl Event {
    fn is_motion(&self) -> bool {
        matches!(self.kind, EventKind::Motion(_))
    }
}

/// The odometry / pose-measurement EKF (see the module docs).
#[derive(Debug, Clone)]
pub struct Ekf {
    config: EkfConfig,
    robot: RobotConfig,
    tracker: OdometryTracker,
    /// State before the oldest event in `events`.
    base: Core,
    /// Stamp of the newest event dropped from the history (nothing older can be fused).
    base_stamp: f64,
    events: VecDeque<Event>,
    predictions: u64,
    late: u64,
    too_old: u64,
}

impl Ekf {
    /// A filter, unlocalized, with no history.
    pub fn new(config: EkfConfig, robot: RobotConfig) -> Result<Ekf, EstimationError> {
        config.validate()?;
        robot.validate()?;
        Ok(Ekf {
            config,
            robot,
            tracker: OdometryTracker::default(),
            base: Core::start(config.scale_variance()),
            base_stamp: f64::NEG_INFINITY,
            events: VecDeque::new(),
            predictions: 0,
            late: 0,
            too_old: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EkfConfig {
        &self.config
    }

    /// Sets a known pose (a prior), dropping the history; the filter is then
    /// [`LocalizationStatus::Localized`]. Odometry continues from its previous reading.
    pub fn set_pose(
        &mut self,
        stamp: f64,
        map_from_base: Se2,
        covariance: Matrix3<f64>,
    ) -> Result<(), EstimationError> {
        let z = checked_pose(&map_from_base, "prior pose")?;
        let cov = checked_cov(&covariance, "prior covariance")?;
        if !stamp.is_finite() {
            return Err(EstimationError::NonFinite {
                what: "prior stamp",
            });
        }
        let mut core = *self.current();
        core.set_pose(z, &cov);
        core.status = LocalizationStatus::Localized;
        core.hypothesis = None;
        core.time = core.time.max(stamp);
        core.stamp = core.stamp.max(stamp);
        self.base = core;
        self.base_stamp = core.time.max(stamp);
        self.events.clear();
        Ok(())
    }

    /// Takes one odometry reading: predicts the state over the interval since the previous
    /// reading (the first reading only sets the reference). Readings must come in time
    /// order. NaN/inf values are an error and leave the filter unchanged.
    pub fn predict(&mut self, odometry: &Odometry) -> Result<(), EstimationError> {
        let (inc, tracker) = self.tracker.next(
            odometry,
            &self.robot,
            &self.config.process,
            self.config.motion,
        )?;
        let event = Event {
            stamp: inc.t_end,
            kind: EventKind::Motion(inc),
            after: Core::start(0.0),
        };
        // Motion goes after every event stamped at or before its end that is a motion, and
        // after measurements stamped strictly before its end; before later measurements.
        let pos = self
            .events
            .iter()
            .rposition(|e| e.stamp < inc.t_end || (e.stamp == inc.t_end && e.is_motion()))
            .map_or(0, |i| i + 1);
        // Measurements between the previous motion and `pos` were fused without knowing
        // this interval: replay them too.
        let replay_from = self
            .events
            .range(..pos)
            .rposition(|e| e.is_motion())
            .map_or(0, |i| i + 1);
        self.events.insert(pos, event);
        match self.replay(replay_from) {
            Ok(_) => {
                self.tracker = tracker;
                self.predictions += 1;
                self.prune();
                Ok(())
            }
            Err(e) => {
                self.events.remove(pos);
                self.restore(replay_from);
                Err(e)
            }
        }
    }

    /// Fuses one pose measurement at its own stamp (replaying later odometry if it is late).
    pub fn update(
        &mut self,
        measurement: &PoseMeasurement,
    ) -> Result<UpdateOutcome, EstimationError> {
        let stamp = measurement.stamp;
        if !stamp.is_finite() {
            return Err(EstimationError::NonFinite {
                what: "measurement stamp",
            });
        }
        let z = checked_pose(&measurement.map_from_base, "measurement pose")?;
        let r = match self.config.measurement {
            MeasurementNoise::FromMeasurement { scale } => {
                checked_cov(&measurement.covariance, "measurement covariance")? * scale
            }
            MeasurementNoise::Fixed(r) => r.symmetric_part(),
        };
        if spd_inverse(&r).is_none() {
            return Err(EstimationError::Numerical {
                context: "measurement covariance is not positive definite",
            });
        }
        if let Some(latest) = self.tracker.last_stamp() {
            // A stamp far beyond the odometry would push all of the history out of the
            // window and lock the filter: the clocks disagree.
            if stamp > latest + self.config.history_seconds {
                return Err(EstimationError::MeasurementAhead {
                    stamp,
                    latest,
                    limit: self.config.history_seconds,
                });
            }
        }
        if stamp < self.base_stamp {
            self.too_old += 1;
            return Ok(UpdateOutcome::TooOld {
                stamp,
                oldest: self.base_stamp,
            });
        }
        // After everything stamped earlier, after motion stamped at the same time, and among
        // measurements of the same stamp in the order of their values, so that the order
        // (which matters to the gate) never depends on the order of arrival.
        let m = Measurement { stamp, z, r };
        let pos = self
            .events
            .iter()
            .rposition(|e| {
                e.stamp < stamp
                    || (e.stamp == stamp
                        && match e.kind {
                            EventKind::Motion(_) => true,
                            EventKind::Measurement(ref other) => {
                                value_order(other, &m) != std::cmp::Ordering::Greater
                            }
                        })
            })
            .map_or(0, |i| i + 1);
        let is_late = self.events.range(pos..).any(|e| e.is_motion());
        self.events.insert(
            pos,
            Event {
                stamp,
                kind: EventKind::Measurement(m),
                after: Core::start(0.0),
            },
        );
        match self.replay(pos) {
            Ok(outcome) => {
                if is_late {
                    self.late += 1;
                }
                self.prune();
                Ok(outcome.unwrap_or(UpdateOutcome::Accepted))
            }
            Err(e) => {
                self.events.remove(pos);
                self.restore(pos);
                Err(e)
            }
        }
    }

    /// The current estimate.
    pub fn belief(&self) -> Belief {
        belief_of(self.current())
    }

    /// The estimate right after the last event stamped at or before `stamp`, if the history
    /// still holds it (late measurements fused since are included).
    pub fn belief_at(&self, stamp: f64) -> Option<Belief> {
        if stamp < self.base_stamp {
            return None;
        }
        match self.events.iter().rposition(|e| e.stamp <= stamp) {
            Some(i) => Some(belief_of(&self.events[i].after)),
            None => Some(belief_of(&self.base)),
        }
    }

    /// The estimated wheel scale corrections `(eps_l, eps_r)` (true travel = measured *
    /// (1 + eps)) with their covariance; `None` when they are not estimated
    /// ([`EkfConfig::wheel_scale_sigma`]).
    pub fn wheel_scale(&self) -> Option<(Vector2<f64>, nalgebra::Matrix2<f64>)> {
        self.config.wheel_scale_sigma?;
        let c = self.current();
        Some((c.scale, c.cov.fixed_view::<2, 2>(3, 3).into_owned()))
    }

    /// Counters.
    pub fn stats(&self) -> EkfStats {
        let c = self.current().counts;
        EkfStats {
            accepted: c.accepted,
            rejected: c.rejected,
            initializations: c.initializations,
            reinitializations: c.reinitializations,
            predictions: self.predictions,
            late: self.late,
            too_old: self.too_old,
        }
    }

    fn current(&self) -> &Core {
        self.events.back().map_or(&self.base, |e| &e.after)
    }

    /// Recomputes the states of events `from..` in place. Returns the outcome of the event
    /// at `from` when it is a measurement. On error the states are partly rewritten: the
    /// caller removes the event it inserted and calls [`Ekf::restore`].
    fn replay(&mut self, from: usize) -> Result<Option<UpdateOutcome>, EstimationError> {
        let mut core = if from == 0 {
            self.base
        } else {
            self.events[from - 1].after
        };
        let mut first = None;
        for i in from..self.events.len() {
            match self.events[i].kind {
                EventKind::Motion(ref inc) => {
                    apply_motion(
                        &self.config,
                        self.robot.wheel_separation,
                        &mut core,
                        inc,
                        inc.t_end,
                    )?;
                    core.stamp = core.stamp.max(inc.t_end);
                }
                EventKind::Measurement(ref m) => {
                    // The odometry interval that covers the measurement, if known: apply the
                    // part of it up to the measurement's stamp.
                    let next_motion = self.events.range(i + 1..).find_map(|e| match e.kind {
                        EventKind::Motion(ref inc) => Some(inc),
                        EventKind::Measurement(_) => None,
                    });
                    if let Some(inc) = next_motion {
                        if m.stamp > core.time && m.stamp > inc.t_start {
                            apply_motion(
                                &self.config,
                                self.robot.wheel_separation,
                                &mut core,
                                inc,
                                m.stamp,
                            )?;
                        }
                    }
                    let outcome =
                        apply_measurement(&self.config, self.robot.wheel_separation, &mut core, m)?;
                    core.stamp = core.stamp.max(m.stamp);
                    if i == from {
                        first = Some(outcome);
                    }
                }
            }
            self.events[i].after = core;
        }
        Ok(first)
    }

    /// After a failed replay from `from` and the removal of the inserted event: recomputes
    /// the states as they were (the same operations on the same events, so it succeeds as it
    /// did before).
    fn restore(&mut self, from: usize) {
        let _ = self.replay(from);
    }

    /// Drops events older than the history window.
    fn prune(&mut self) {
        let newest = match self.events.back() {
            Some(e) => e.stamp,
            None => return,
        };
        let limit = newest - self.config.history_seconds;
        while self.events.len() > 1 {
            match self.events.front() {
                Some(front) if front.stamp < limit => {
                    self.base = front.after;
                    self.base_stamp = front.stamp;
                    self.events.pop_front();
                }
                _ => break,
            }
        }
    }
}

/// A total order on measurements by value (pose, then covariance).
fn value_order(a: &Measurement, b: &Measurement) -> std::cmp::Ordering {
    a.z.iter()
        .chain(a.r.iter())
        .zip(b.z.iter().chain(b.r.iter()))
        .map(|(x, y)| x.total_cmp(y))
        .find(|o| o.is_ne())
        .unwrap_or(std::cmp::Ordering::Equal)
}

fn belief_of(core: &Core) -> Belief {
    Belief {
        stamp: core.stamp,
        map_from_base: Se2::from_vector(&core.mean),
        covariance: core.pose_cov(),
        status: core.status,
    }
}

fn checked_pose(p: &Se2, what: &'static str) -> Result<Vector3<f64>, EstimationError> {
    if p.x.is_finite() && p.y.is_finite() && p.theta.is_finite() {
        Ok(Vector3::new(p.x, p.y, wrap_angle(p.theta)))
    } else {
        Err(EstimationError::NonFinite { what })
    }
}

fn checked_cov(c: &Matrix3<f64>, what: &'static str) -> Result<Matrix3<f64>, EstimationError> {
    if c.iter().all(|v| v.is_finite()) {
        Ok(c.symmetric_part())
    } else {
        Err(EstimationError::NonFinite { what })
    }
}

/// Applies the motion of `inc` from `core.time` (or its start) up to `until`.
fn apply_motion(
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

/// True when every value is finite: NaN and infinities propagate through the sum, which is
/// cheaper than testing each value (a sum overflowing near 1e308 also counts as not finite,
/// far beyond any pose or covariance).
fn all_finite(values: &[f64]) -> bool {
    values.iter().sum::<f64>().is_finite()
}

/// The inverse of a symmetric positive-definite 3x3 matrix through its Cholesky factor
/// `S = L L^T` (`S^-1 = L^-T L^-1`); `None` when a pivot is not positive (not PD).
fn spd_inverse(s: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let d0 = s[(0, 0)];
    if d0.is_nan() || d0 <= 0.0 {
        return None;
    }
    let l00 = d0.sqrt();
    let l10 = s[(1, 0)] / l00;
    let l20 = s[(2, 0)] / l00;
    let d1 = s[(1, 1)] - l10 * l10;
    if d1.is_nan() || d1 <= 0.0 {
        return None;
    }
    let l11 = d1.sqrt();
    let l21 = (s[(2, 1)] - l20 * l10) / l11;
    let d2 = s[(2, 2)] - l20 * l20 - l21 * l21;
    if d2.is_nan() || d2 <= 0.0 {
        return None;
    }
    let l22 = d2.sqrt();
    // M = L^-1 (lower triangular)
    let m00 = 1.0 / l00;
    let m11 = 1.0 / l11;
    let m22 = 1.0 / l22;
    let m10 = -l10 * m00 * m11;
    let m21 = -l21 * m11 * m22;
    let m20 = -(l20 * m00 + l21 * m10) * m22;
    // S^-1 = M^T M
    let a00 = m00 * m00 + m10 * m10 + m20 * m20;
    let a01 = m10 * m11 + m20 * m21;
    let a02 = m20 * m22;
    let a11 = m11 * m11 + m21 * m21;
    let a12 = m21 * m22;
    let a22 = m22 * m22;
    let inv = Matrix3::new(a00, a01, a02, a01, a11, a12, a02, a12, a22);
    all_finite(inv.as_slice()).then_some(inv)
}

/// `F P F^T` for the motion Jacobian `F = [[1, 0, a], [0, 1, b], [0, 0, 1]]`, symmetric by
/// construction.
fn sandwich(f: &Matrix3<f64>, p: &Matrix3<f64>) -> Matrix3<f64> {
    let (a, b) = (f[(0, 2)], f[(1, 2)]);
    let p02 = p[(0, 2)] + a * p[(2, 2)];
    let p12 = p[(1, 2)] + b * p[(2, 2)];
    let p00 = p[(0, 0)] + 2.0 * a * p[(0, 2)] + a * a * p[(2, 2)];
    let p11 = p[(1, 1)] + 2.0 * b * p[(1, 2)] + b * b * p[(2, 2)];
    let p01 = p[(0, 1)] + a * p[(1, 2)] + b * p[(0, 2)] + a * b * p[(2, 2)];
    Matrix3::new(p00, p01, p02, p01, p11, p12, p02, p12, p[(2, 2)])
}

/// The wheel travel `(dl, dr)` as measured over the fraction `fraction` of `inc`.
fn wheel_travel(inc: &Increment, fraction: f64, separation: f64) -> (f64, f64) {
    let ds = inc.xi[0] * fraction;
    let dth = inc.xi[2] * fraction;
    (ds - 0.5 * separation * dth, ds + 0.5 * separation * dth)
}

/// The motion of the fraction `fraction` of `inc` with the wheel travel corrected by the
/// scale states, and its Jacobian (world frame) with respect to `(eps_l, eps_r)` at
/// heading `theta` (first order: the chord along the mid heading).
fn scaled_part(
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

/// Kalman update of the full state with the pose measurement `z ~ N(., r)`,
/// `H = [I_3 0]`, Joseph form. Returns the posterior pose, scale, covariance and the
/// squared Mahalanobis distance of the innovation.
#[allow(clippy::type_complexity)]
fn kalman_full(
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
fn kalman(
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
fn position_sigma(r: &Matrix3<f64>) -> f64 {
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
fn doubted(config: &EkfConfig, separation: f64, h: &Hypothesis) -> Matrix3<f64> {
    let k = config.kidnap_odometry_doubt;
    let ds = 0.5 * (h.travel.0 + h.travel.1);
    let dth = (h.travel.0 + h.travel.1) / separation;
    let mut c = h.cov;
    c[(0, 0)] += (k * ds).powi(2);
    c[(1, 1)] += (k * ds).powi(2);
    c[(2, 2)] += (k * dth).powi(2);
    c
}

fn apply_measurement(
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
        if spd_inverse(&m.r).is_none() {
            return Err(EstimationError::Numerical {
                context: "initial measurement covariance is not positive definite",
            });
        }
        core.set_pose(m.z, &m.r);
        core.status = LocalizationStatus::Localized;
        core.hypothesis = None;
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
                if spd_inverse(&h.cov).is_none() {
                    return Err(EstimationError::Numerical {
                        context: "re-initialisation covariance is not positive definite",
                    });
                }
                core.set_pose(h.mean, &h.cov);
                core.status = LocalizationStatus::Relocalized;
                core.hypothesis = None;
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

#[cfg(test)]
mod tests {
    use super::*;
    use motion::exp_unwrapped;

    #[test]
    fn spd_inverse_inverts_and_refuses_indefinite() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 2.0);
        let inv = spd_inverse(&a).unwrap();
        assert!((inv * a - Matrix3::identity()).norm() < 1e-12);
        assert!(spd_inverse(&Matrix3::zeros()).is_none());
        assert!(spd_inverse(&Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0)).is_none());
        let mut n = a;
        n[(2, 2)] = f64::NAN;
        assert!(spd_inverse(&n).is_none());
    }

    #[test]
    fn exp_unwrapped_matches_se2_exp() {
        for xi in [Vector3::new(0.3, 0.1, 0.5), Vector3::new(-0.2, 0.0, 1e-8)] {
            let a = exp_unwrapped(&xi);
            let b = Se2::exp(&xi);
            assert!(a.distance(&b) < 1e-15 && (a.theta - b.theta).abs() < 1e-15);
        }
    }
}
