//! # The odometry / tag-pose extended Kalman filter
//!
//! State: the planar pose `map_from_base = (x, y, theta)` with its 3x3 covariance, by
//! default the two wheels' scale errors (see "Wheel calibration" below), and on request the
//! wheel separation's scale, the camera's time offset and its mount's yaw ("Calibration").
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
//! ## Calibration (`separation_scale_sigma`, `time_offset_sigma`, `mount_yaw_sigma`)
//! The state extends to `(x, y, theta, eps_l, eps_r, eps_b, tau, delta)` (a state not
//! configured keeps variance 0 and never moves; [`Ekf::calibration`] reports each estimated
//! one with its standard deviation). Each starts at 0 with its prior variance.
//! - **Separation scale** `eps_b`: the true separation is `d (1 + eps_b)`, so the corrected
//!   turn is `dth = (dr (1 + eps_r) - dl (1 + eps_l)) / (d (1 + eps_b))`; `B` gains the
//!   column `G (0, -dth / (1 + eps_b))`. It walks by `wheel_scale_walk` per metre of the
//!   wheels' mean travel. A fixed curvature (a circle) shows two combinations of the three
//!   scales (`ds` and `dth` per metre), so `eps_b` needs turns of both signs or changing
//!   curvature.
//! - **Time offset** `tau` (s): a frame stamped `t` was taken at `t - tau` (the camera's
//!   stamp minus the true mid-exposure time). It is fused at its stamp, the model expanded
//!   about the current estimate `tau0` (clamped to `[0, the odometry the history holds]`):
//!   `h = x (+) L^-1 - v (tau - tau0)`, `L = odom(t - tau0)^-1 odom(t)` the base's motion
//!   over the last `tau0` as the odometry (corrected by the scales) has it, `v = (R(theta')
//!   (vx, vy), omega)` the base's velocity about `t - tau0` (`theta'` the heading there),
//!   averaged over [`VELOCITY_WINDOW_SECONDS`] centred there (not past the stamp).
//!   `H_x` is the composition's Jacobian (`motion.rs`, `compose`) times the mount's at
//!   `x (+) L^-1`; `H_tau = -v`. The odometry's own noise over `L` (the wheel random walk
//!   and the time floor) is added to the frame's covariance: the frame measures the pose
//!   `tau0` back, the state is the pose now. Why not simpler:
//!   - `h = x - v tau` about `tau0 = 0` with `v` over 0.1 s (the first version) put the
//!     velocity's noise (the wheel random walk: 2 % over 0.1 s at 0.2 m/s) into the
//!     predicted measurement, multiplied by the whole offset; the fixes show no such
//!     jitter, so the filter read it as evidence of a small offset: on the small-arena
//!     circle with the thesis-lab clock (offset 80 +- 20 ms) the estimate stayed at about
//!     45 ms whatever the truth, with a sigma of 9 ms (5 of 20 seeds within 2 sigma;
//!     errors in variables, the regressor's noise biasing its coefficient to zero).
//!     Expanded about the estimate, the velocity multiplies only the remaining error, and
//!     averaged over 0.3 s its noise is half as large: 20 of 20 (ARCHITECTURE.md,
//!     "Self-calibration").
//!   - Fusing at `stamp - tau0` as an event of the history changes the events' order with
//!     the estimate and made the result depend on arrival order.
//!
//!   The linear remainder costs `a (tau - tau0)^2 / 2` under an acceleration `a`. A time
//!   shift of a constant-twist path is the same path, so `tau` is observable only where
//!   the twist changes (on the circle: the start).
//! - **Mount yaw** `delta` (rad): the true camera is turned by `delta` about the base's
//!   vertical at the camera's origin, `base_from_camera_true = (R_z(delta), c - R_z(delta) c)
//!   base_from_camera` with `c` the camera's planar position in the base frame (the
//!   simulator's error profile uses the same convention). The localizer, using the nominal
//!   mount, measures `map_from_camera base_from_camera^-1 = x (+) (c - R(delta) c, delta)`:
//!   `h = (p + R(theta) a, theta + delta)`, `a = c - R(delta) c`, with
//!   `dh/dtheta = (-(R a)_y, (R a)_x, 1)` and `dh/ddelta = (R(theta) (Rc_y, -Rc_x), 1)`
//!   (`Rc = R(delta) c`). A differential drive moves along its heading, so `delta` shows as
//!   the angle between the measured heading and the measured direction of travel.
//! - **Initialisation** through the model: the first pose inverts `z = h(x, c)` at the
//!   calibration's current value (Gauss-Newton from `z`), with `P_xx = Gz R Gz^T +
//!   Gc P_cc Gc^T`, `P_xc = Gc P_cc` (`Gz = Hx^-1`, `Gc = -Hx^-1 Hc`), so the pose is as
//!   uncertain as the camera's time and mount and correlated with them.
//! - The update is the Kalman update with this `H` (`S = H P H^T + R`, Joseph form with
//!   `I - K H`). Frames of further cameras ([`Ekf::update_other_camera`]) are fused with
//!   `h = x`: the mount and time states are the robot's own camera's.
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
//!   the earlier ones of the run; `kidnap_precise.after` of them suffice when the
//!   hypothesis' position is known to `kidnap_precise.position_sigma`) and the status becomes
//!   [`LocalizationStatus::Relocalized`] until the next accepted measurement.
//! - **Late measurements**: odometry and measurements are kept in a time-ordered history of
//!   `history_seconds`, each with the filter state after it. A measurement is fused at its own
//!   stamp: the odometry interval around it is split (a fraction of the twist before, the
//!   rest after), and every later event is re-applied. A measurement newer than all odometry
//!   is fused at once against the latest state and re-fused at its stamp when the odometry
//!   covering it arrives. The result does not depend on arrival order (with the
//!   calibration states too: the time offset's odometry comes from the intervals before the
//!   frame and the one covering it). Measurements older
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

mod calibration;
mod config;
mod lag;
mod linalg;
mod motion;
mod predict;
mod state;
mod update;

pub use calibration::{Calibration, Estimate};
pub use config::*;
pub use motion::{MotionModel, ProcessNoise};
pub use state::MAX_MEASUREMENT_NOISE_WINDOW;

use std::collections::VecDeque;

use nalgebra::{Matrix3, Vector2, Vector3};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{Belief, LocalizationStatus, Odometry, PoseMeasurement, RobotConfig, Se2};

use crate::EstimationError;
use linalg::spd_inverse;
use motion::OdometryTracker;
use predict::apply_motion;
use state::{Core, Event, EventKind, Measurement, DELTA, EPS_B, EPS_L, EPS_R, NC, TAU};
use update::apply_measurement;

/// What became of one measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateOutcome {
    /// The filter was unlocalized; the state is now this measurement.
    Initialized,
    /// Fused.
    Accepted,
    /// Outside the gate (`mahalanobis2` = squared Mahalanobis distance of the innovation).
    Rejected {
        /// The squared Mahalanobis distance of the innovation.
        mahalanobis2: f64,
    },
    /// Rejected, but the last `kidnap_after` measurements agreed with each other: the state
    /// was re-initialised from them.
    Reinitialized,
    /// Stamped before the history kept for late measurements; not fused.
    TooOld {
        /// The measurement's stamp (s).
        stamp: f64,
        /// The oldest stamp the history still holds (s).
        oldest: f64,
    },
    /// Too uncertain (position standard deviation in m) to start the filter, or to count
    /// toward re-initialisation; not fused (`EkfConfig::init_max_position_sigma`).
    TooUncertain {
        /// The measurement's position standard deviation (m).
        position_sigma: f64,
    },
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
            base: Core::start(config.calib_variances()),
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

    /// Forgets the odometry reference: the next reading only sets it again (no motion is
    /// predicted from the reading before), the estimate stays as it is. For a gap in the
    /// odometry whose motion is unknown (the dead-reckoned trajectory holds its pose over
    /// it).
    pub fn forget_odometry(&mut self) {
        self.tracker = OdometryTracker::default();
    }

    /// Restarts the filter after a gap in the odometry: the estimate and the history are
    /// dropped (the filter is [`LocalizationStatus::Unlocalized`] and re-initialises from
    /// the next measurement that may start it, as at the start of a run), the odometry
    /// reference is forgotten ([`Ekf::forget_odometry`]) and nothing stamped before `stamp`
    /// can be fused any more. A filter predicted over the gap with the last odometry would
    /// claim a precision it does not have; without a motion model over the gap, a pose is
    /// known only from the measurements after it. The wheel scale estimate and the
    /// counters are kept.
    pub fn restart(&mut self, stamp: f64) -> Result<(), EstimationError> {
        if !stamp.is_finite() {
            return Err(EstimationError::NonFinite {
                what: "restart stamp",
            });
        }
        let current = *self.current();
        let mut core = Core::start(self.config.calib_variances());
        core.calib = current.calib;
        core.cov
            .fixed_view_mut::<NC, NC>(3, 3)
            .copy_from(&current.calib_cov());
        core.counts = current.counts;
        core.time = stamp;
        core.stamp = stamp;
        self.base = core;
        self.base_stamp = stamp;
        self.events.clear();
        self.forget_odometry();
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
            after: Core::start([0.0; NC]),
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

    /// Fuses one pose measurement of the robot's camera (the one of its `RobotConfig`) at
    /// its own time, `stamp - tau` with the time offset estimated so far (replaying later
    /// odometry if it is late), through the mount and time calibration states.
    pub fn update(
        &mut self,
        measurement: &PoseMeasurement,
    ) -> Result<UpdateOutcome, EstimationError> {
        self.update_from(measurement, true)
    }

    /// Fuses one pose measurement of a further camera (another mount, maybe another
    /// clock): at its stamp, as given, without the mount and time calibration states
    /// (which describe the robot's own camera).
    pub fn update_other_camera(
        &mut self,
        measurement: &PoseMeasurement,
    ) -> Result<UpdateOutcome, EstimationError> {
        self.update_from(measurement, false)
    }

    fn update_from(
        &mut self,
        measurement: &PoseMeasurement,
        own_camera: bool,
    ) -> Result<UpdateOutcome, EstimationError> {
        if !measurement.stamp.is_finite() {
            return Err(EstimationError::NonFinite {
                what: "measurement stamp",
            });
        }
        let calibrated = own_camera && self.config.calibrates_camera();
        // Fused at its stamp, the offset entering through the model's velocity term (module
        // docs, "Calibration": fusing at `stamp - tau` as estimated on arrival biased the
        // offset on millimetre-precise fixes and made the result depend on arrival order).
        let stamp = measurement.stamp;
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
        let m = Measurement {
            stamp,
            calibrated,
            z,
            r,
        };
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
                after: Core::start([0.0; NC]),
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
        Some((
            Vector2::new(c.calib_at(EPS_L), c.calib_at(EPS_R)),
            c.cov.fixed_view::<2, 2>(EPS_L, EPS_L).into_owned(),
        ))
    }

    /// The calibration estimated so far, each parameter with its standard deviation; a
    /// parameter the configuration does not estimate is `None`.
    pub fn calibration(&self) -> Calibration {
        let c = self.current();
        let est = |on: bool, k: usize| {
            on.then(|| Estimate {
                value: c.calib_at(k),
                sigma: c.cov[(k, k)].max(0.0).sqrt(),
            })
        };
        let wheels = self.config.wheel_scale_sigma.is_some();
        Calibration {
            wheel_scale_left: est(wheels, EPS_L),
            wheel_scale_right: est(wheels, EPS_R),
            separation_scale: est(self.config.separation_scale_sigma.is_some(), EPS_B),
            time_offset_s: est(self.config.time_offset_sigma.is_some(), TAU),
            mount_yaw_rad: est(self.config.mount_yaw_sigma.is_some(), DELTA),
            correlation: {
                let mut r = [[0.0; NC]; NC];
                for (i, row) in r.iter_mut().enumerate() {
                    for (j, v) in row.iter_mut().enumerate() {
                        let d = c.cov[(3 + i, 3 + i)] * c.cov[(3 + j, 3 + j)];
                        *v = if d > 0.0 {
                            c.cov[(3 + i, 3 + j)] / d.sqrt()
                        } else {
                            0.0
                        };
                    }
                }
                r
            },
        }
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
        let pivot = self.pivot();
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
                    let lag = if m.calibrated && self.config.time_offset_sigma.is_some() {
                        let covering = next_motion.filter(|inc| m.stamp > inc.t_start);
                        let before = self.events.range(..i).rev().filter_map(|e| match e.kind {
                            EventKind::Motion(ref inc) => Some(inc),
                            EventKind::Measurement(_) => None,
                        });
                        lag::lag_at(
                            &self.config,
                            self.robot.wheel_separation,
                            &core,
                            m.stamp,
                            covering.into_iter().chain(before),
                            VELOCITY_WINDOW_SECONDS,
                        )
                    } else {
                        lag::Lag::none()
                    };
                    let outcome = apply_measurement(
                        &self.config,
                        self.robot.wheel_separation,
                        &mut core,
                        m,
                        &lag,
                        &pivot,
                    )?;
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

    /// The camera's planar position in the base frame: the pivot of the mount yaw error.
    fn pivot(&self) -> Vector2<f64> {
        let t = self.robot.base_from_camera.translation;
        Vector2::new(t[0], t[1])
    }

    /// After a failed replay from `from` and the removal of the inserted event: recomputes
    /// the states as they were (the same operations on the same events, so it succeeds as it
    /// did before).
    fn restore(&mut self, from: usize) {
        let _ = self.replay(from);
    }

    /// Drops events older than the history window, and the oldest beyond
    /// [`MAX_HISTORY_EVENTS`].
    fn prune(&mut self) {
        let newest = match self.events.back() {
            Some(e) => e.stamp,
            None => return,
        };
        let limit = newest - self.config.history_seconds;
        while self.events.len() > 1 {
            let full = self.events.len() > MAX_HISTORY_EVENTS;
            match self.events.front() {
                Some(front) if front.stamp < limit || full => {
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
