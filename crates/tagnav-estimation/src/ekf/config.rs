//! The filter's configuration: [`EkfConfig`] with its defaults (each a named constant with
//! its reason) and the thesis's baseline [`EkfConfig::thesis`].

use nalgebra::{Matrix3, Vector3};

use super::{MotionModel, ProcessNoise, MAX_MEASUREMENT_NOISE_WINDOW};
use crate::EstimationError;

/// Chi-square 99 % quantile with 3 degrees of freedom (tables, e.g. NIST/SEMATECH
/// e-Handbook 1.3.6.7.4): gate on the 3-dof pose innovation.
pub const CHI2_3DOF_99: f64 = 11.345;

/// Default gate: chi-square 3 dof 99 %, so 1 % of good measurements are refused.
pub const DEFAULT_GATE_CHI2: f64 = CHI2_3DOF_99;

/// Default number of agreeing rejected measurements before re-initialising: 4 frames at
/// 10-30 Hz is 0.1-0.4 s, long enough that two random outliers (which rarely agree with
/// each other) do not move the filter, short enough to recover within 5 measurements.
pub const DEFAULT_KIDNAP_AFTER: usize = 4;

/// Default fast re-initialisation: 2 agreeing rejected measurements suffice when their
/// hypothesis is known to 3 cm and each lay at least 1000 (a squared Mahalanobis distance,
/// about 32 sigma) from the filter's state. Two precise fixes that agree with each other and
/// lie that far from the state are a moved robot, not two outliers. The repeated outliers,
/// a far lone tag's mirror pose in consecutive frames, claimed 1.3-1.9 cm and lay 18-145
/// from the state in the large-arena tour of seed 2 (re-initialising on them after 2 cost
/// that run 1.25 -> 3.00 cm EKF RMSE); the 56 cm jump of the 40 s small-arena kidnap
/// (seed 1) lay 42,000 from it with fixes of 7-10 mm.
pub const DEFAULT_KIDNAP_PRECISE: PreciseKidnap = PreciseKidnap {
    after: 2,
    position_sigma: 0.03,
    mahalanobis2: 1000.0,
};

/// Re-initialise sooner when the rejected measurements are precise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreciseKidnap {
    /// Agreeing rejected measurements in a row that re-initialise (at most `kidnap_after`).
    pub after: usize,
    /// Largest position standard deviation (m, larger eigenvalue of the x-y block) of the
    /// hypothesis for `after` to apply.
    pub position_sigma: f64,
    /// Smallest squared Mahalanobis distance from the filter's state each of the
    /// hypothesis' measurements must have had for `after` to apply.
    pub mahalanobis2: f64,
}

/// Default bound on the position standard deviation (m) of a measurement that may start (or
/// restart) the filter: a lone far tag whose planar ambiguity survives spans metres between
/// its two branches, and starting on the wrong one costs seconds of error; 0.2 m admits every
/// multi-tag frame and every near tag.
pub const DEFAULT_INIT_MAX_POSITION_SIGMA: f64 = 0.2;

/// Odometry the base's velocity is averaged over for the time offset's Jacobian (s, centred
/// on the frame's time as estimated, not past its stamp). The velocity is the regressor of
/// the offset, and a regressor with noise biases the estimate toward its expansion point
/// with too small a variance (errors in variables): with the wheel random walk of a Kobuki,
/// 0.1 s of odometry (2 % velocity noise at 0.2 m/s) left the offset 35 ms off with a
/// sigma of 9 ms on the small-arena circle. Over 0.3 s the noise is 1 %, and since the
/// offset is expanded about its estimate (the exact odometry over the estimated lag enters
/// `h`), the window's lag in a turn is multiplied only by the offset's remaining error.
pub const VELOCITY_WINDOW_SECONDS: f64 = 0.3;

/// Default history: 1.5 s holds camera frames delivered up to a second late at any
/// odometry rate, a few hundred events at 100 Hz.
pub const DEFAULT_HISTORY_SECONDS: f64 = 1.5;

/// Most events (odometry readings and measurements) the late-measurement history holds,
/// whatever its `history_seconds`: 1.5 s at 2.7 kHz, far above any wheel encoder's rate,
/// so the history is bounded by the memory of a few thousand states (about 4 MB) and a late
/// frame's replay by as many steps, when odometry comes faster (a recording of 10^7 lines
/// over a few minutes). Past it the oldest events leave the history early (a measurement
/// older than what is left is refused as too old).
pub const MAX_HISTORY_EVENTS: usize = 4096;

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

/// Default prior standard deviation of the wheel separation's scale error: 1 %, 2 mm on a
/// TurtleBot 2's 230 mm (the contact patch of a 20 mm wide tyre moves by more under load).
pub const DEFAULT_SEPARATION_SCALE_SIGMA: f64 = 0.01;

/// Default prior standard deviation of the camera-odometry time offset: 50 ms, a frame and
/// a half at 30 Hz (USB cameras stamp on arrival, after exposure, readout and transfer).
pub const DEFAULT_TIME_OFFSET_SIGMA: f64 = 0.05;

/// Default prior standard deviation of the camera mount's yaw error: 1 degree, a bracket
/// set square to the base by eye.
pub const DEFAULT_MOUNT_YAW_SIGMA: f64 = 0.017_453_292_519_943_295;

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

/// Largest prior standard deviation of the time offset (s): past it the offset is not a
/// calibration but clocks that disagree, and the linear model (the base's velocity times
/// the offset) no longer holds over the turns of a run.
pub const MAX_TIME_OFFSET_SIGMA: f64 = 1.0;

/// Largest prior standard deviation of the mount yaw error (rad, about 11 degrees): the
/// measurement model is linearised in it.
pub const MAX_MOUNT_YAW_SIGMA: f64 = 0.2;

/// Where the measurement covariance comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeasurementNoise {
    /// The measurement's own covariance, multiplied by `scale` (1 = trust it as it is).
    FromMeasurement {
        /// Factor on the measurement's covariance.
        scale: f64,
    },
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
    /// Re-initialise after fewer agreeing measurements when their hypothesis is precise;
    /// `None`: always `kidnap_after`.
    pub kidnap_precise: Option<PreciseKidnap>,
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
    /// Estimate the wheel separation's scale error `eps_b` (true separation = nominal *
    /// (1 + eps_b); module docs, "Calibration"): its prior standard deviation; `None` takes
    /// the separation as given. Walks as the wheel scales do, per metre of the two wheels'
    /// mean travel.
    pub separation_scale_sigma: Option<f64>,
    /// Estimate the camera-odometry time offset `tau` (s; a frame stamped `t` was taken at
    /// `t - tau`, and is fused there): its prior standard deviation; `None` fuses frames at
    /// their stamps.
    pub time_offset_sigma: Option<f64>,
    /// Estimate the camera mount's yaw error `delta` (rad; the camera turned by `delta`
    /// about its own vertical axis from the mount the robot description gives): its prior
    /// standard deviation; `None` takes the mount as given.
    pub mount_yaw_sigma: Option<f64>,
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
    /// on, kidnap recovery on, 1.5 s of history, the wheel scales estimated (the separation
    /// scale, the time offset and the mount yaw available, off).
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
            kidnap_precise: Some(DEFAULT_KIDNAP_PRECISE),
            history_seconds: DEFAULT_HISTORY_SECONDS,
            init_max_position_sigma: Some(DEFAULT_INIT_MAX_POSITION_SIGMA),
            wheel_scale_sigma: Some(DEFAULT_WHEEL_SCALE_SIGMA),
            wheel_scale_walk: DEFAULT_WHEEL_SCALE_WALK,
            // Off by default (ARCHITECTURE.md, "Self-calibration", for the figures): the
            // time offset halves the tagnav EKF's error under the thesis-lab clock but is
            // not observable on the ideal small-arena circle after the start, where it
            // costs 0.06 -> 0.25 cm; the mount yaw costs the ideal large-arena tour
            // 1.14 -> 1.40 cm; the separation scale trades with the wheel scales on a
            // circle (a fixed curvature shows two of the three odometry scales).
            separation_scale_sigma: None,
            time_offset_sigma: None,
            mount_yaw_sigma: None,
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
            kidnap_precise: None,
            history_seconds: DEFAULT_HISTORY_SECONDS,
            init_max_position_sigma: None,
            wheel_scale_sigma: None,
            wheel_scale_walk: 0.0,
            separation_scale_sigma: None,
            time_offset_sigma: None,
            mount_yaw_sigma: None,
            kidnap_odometry_doubt: 0.0,
            measurement_noise_window: None,
        }
    }

    /// Prior variances of the calibration states `(eps_l, eps_r, eps_b, tau, delta)` (0 for
    /// one not estimated).
    pub(super) fn calib_variances(&self) -> [f64; super::state::NC] {
        let v = |s: Option<f64>| s.map_or(0.0, |s| s * s);
        let w = v(self.wheel_scale_sigma);
        [
            w,
            w,
            v(self.separation_scale_sigma),
            v(self.time_offset_sigma),
            v(self.mount_yaw_sigma),
        ]
    }

    /// Whether the wheel odometry is corrected by estimated scales (either the wheels' or
    /// the separation's).
    pub(super) fn scales_odometry(&self) -> bool {
        self.wheel_scale_sigma.is_some() || self.separation_scale_sigma.is_some()
    }

    /// Whether a measurement's model involves the time offset or the mount yaw.
    pub(super) fn calibrates_camera(&self) -> bool {
        self.time_offset_sigma.is_some() || self.mount_yaw_sigma.is_some()
    }

    pub(super) fn validate(&self) -> Result<(), EstimationError> {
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
        if let Some(k) = self.kidnap_precise {
            if k.after == 0 || self.kidnap_after.is_some_and(|n| k.after > n) {
                return bad(
                    "kidnap_precise.after",
                    k.after as f64,
                    "must be >= 1 and at most kidnap_after",
                );
            }
            if !(k.mahalanobis2.is_finite() && k.mahalanobis2 >= 0.0) {
                return bad(
                    "kidnap_precise.mahalanobis2",
                    k.mahalanobis2,
                    "must be finite and >= 0",
                );
            }
            if !(k.position_sigma.is_finite() && k.position_sigma >= 0.0) {
                return bad(
                    "kidnap_precise.position_sigma",
                    k.position_sigma,
                    "must be finite and >= 0",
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
        if let Some(s) = self.separation_scale_sigma {
            if !(s.is_finite() && s > 0.0 && s < 0.5) {
                return bad("separation_scale_sigma", s, "must be finite, > 0 and < 0.5");
            }
        }
        if let Some(s) = self.time_offset_sigma {
            if !(s.is_finite() && s > 0.0 && s <= MAX_TIME_OFFSET_SIGMA) {
                return bad(
                    "time_offset_sigma",
                    s,
                    "must be finite, > 0 and <= MAX_TIME_OFFSET_SIGMA (1 s)",
                );
            }
        }
        if let Some(s) = self.mount_yaw_sigma {
            if !(s.is_finite() && s > 0.0 && s <= MAX_MOUNT_YAW_SIGMA) {
                return bad(
                    "mount_yaw_sigma",
                    s,
                    "must be finite, > 0 and <= MAX_MOUNT_YAW_SIGMA (0.2 rad)",
                );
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
