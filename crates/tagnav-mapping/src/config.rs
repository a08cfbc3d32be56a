//! The mapper's settings, with their defaults and reasons.

use crate::MapError;
use serde::Serialize;

/// Corner noise (px, 1 sigma): sub-pixel corners of a sharp detection.
pub const DEFAULT_PIXEL_SIGMA: f64 = 1.0;
/// Huber threshold in sigmas: residuals beyond it (blur, a misdetection) count linearly.
pub const DEFAULT_HUBER_K: f64 = 2.0;
/// Odometry translation noise per metre travelled (2 %: wheel odometry on a hard floor).
pub const DEFAULT_ODOM_TRANS_PER_M: f64 = 0.02;
/// Odometry rotation noise per radian turned (2 %).
pub const DEFAULT_ODOM_ROT_PER_RAD: f64 = 0.02;
/// Odometry rotation noise per metre travelled (rad/m: heading drift while driving).
pub const DEFAULT_ODOM_ROT_PER_M: f64 = 0.005;
/// Floor of the odometry translation sigma (m) of one step (one frame to the next, ~1 cm
/// at 0.3 m/s and 30 Hz): even a standing robot's odometry jitters.
pub const DEFAULT_ODOM_TRANS_FLOOR: f64 = 0.001;
/// Floor of the odometry rotation sigma (rad) of one step: the heading random walk of
/// encoders 0.23 m apart (~18 mrad/sqrt(m)) is ~2 mrad over a 1 cm step; a tighter floor
/// over-trusts the odometry between frames and bends the keyframe chain.
pub const DEFAULT_ODOM_ROT_FLOOR: f64 = 0.002;
/// A new keyframe after this much travel (m): 0, every frame that moved is a pose of the
/// solve. A view joined to an earlier keyframe through the odometry carries the
/// odometry's error over that stretch (wheel odometry: ~4 mrad of heading over 5 cm, a
/// pixel at 2 m), which no pose of the solve can absorb.
pub const DEFAULT_KEYFRAME_DISTANCE: f64 = 0.0;
/// A new keyframe after this much turn (rad): 0, as [`DEFAULT_KEYFRAME_DISTANCE`].
pub const DEFAULT_KEYFRAME_ANGLE: f64 = 0.0;
/// Odometry poses further apart than this (s) are a gap: no motion is known across it.
pub const DEFAULT_MAX_ODOM_GAP: f64 = 0.5;
/// Sigma of the planar constraint's height (m) and tilt (rad): a hard constraint in effect.
pub const DEFAULT_PLANAR_SIGMA: f64 = 1e-4;
/// Prior sigma of the odometry's distance scale error (5 %: far beyond a calibrated
/// robot's, so the data decide; it only keeps the solve regular where they cannot).
pub const DEFAULT_CALIBRATION_SCALE_SIGMA: f64 = 0.05;
/// Prior sigma of the odometry's heading error per metre (rad/m, about 3 degrees/m).
pub const DEFAULT_CALIBRATION_YAW_PER_M_SIGMA: f64 = 0.05;
/// Prior sigma of the odometry's heading error per radian turned (5 %).
pub const DEFAULT_CALIBRATION_YAW_PER_RAD_SIGMA: f64 = 0.05;
/// Survey position sigma (m) of a prior map's tags that give none (a tape-measure survey).
pub const DEFAULT_PRIOR_POSITION_SIGMA: f64 = 0.02;
/// Survey orientation sigma (rad, 3 degrees) of a prior map's tags (the map format has no
/// orientation sigma).
pub const DEFAULT_PRIOR_ANGLE_SIGMA: f64 = 0.05;
/// Levenberg-Marquardt iteration cap (it converges in 5-15 from the initialization).
pub const DEFAULT_MAX_ITERATIONS: usize = 50;
/// Tags whose views reproject worse than this (px RMS) after the solve disagree (moved
/// or duplicated ids): they are rejected and the solve runs again without them.
pub const DEFAULT_MAX_TAG_RMS_PX: f64 = 4.0;
/// Views of one tag used to pick its initial pose (more only cost time).
pub const INIT_MAX_VIEWS: usize = 40;

/// The mapper's settings. Every field is documented with its unit; `Default` gives the
/// consts above.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MapperConfig {
    /// Corner noise (px, 1 sigma).
    pub pixel_sigma: f64,
    /// Huber threshold (in sigmas of the corner noise).
    pub huber_k: f64,
    /// Odometry translation noise per metre travelled (fraction).
    pub odom_trans_per_m: f64,
    /// Odometry rotation noise per radian turned (fraction).
    pub odom_rot_per_rad: f64,
    /// Odometry rotation noise per metre travelled (rad/m).
    pub odom_rot_per_m: f64,
    /// Floor of the odometry translation sigma (m).
    pub odom_trans_floor: f64,
    /// Floor of the odometry rotation sigma (rad).
    pub odom_rot_floor: f64,
    /// Keyframe after this travel (m).
    pub keyframe_distance: f64,
    /// Keyframe after this turn (rad).
    pub keyframe_angle: f64,
    /// Largest spacing of odometry poses (s) that is not a gap.
    pub max_odom_gap: f64,
    /// Ground robot: the body's height, roll and pitch held to the odometry's plane (the
    /// map's floor, z = 0, when an anchor is given).
    pub planar: bool,
    /// Sigma of the planar constraint (m for the height, rad for the tilt).
    pub planar_sigma: f64,
    /// Levenberg-Marquardt iteration cap.
    pub max_iterations: usize,
    /// Tags reprojecting worse than this (px RMS over their views) are rejected.
    pub max_tag_rms_px: f64,
    /// Tag size (m) for tags no observation or anchor gives a size for.
    pub default_tag_size: Option<f64>,
    /// Estimate the odometry's systematic errors (distance scale, heading error per metre
    /// and per radian turned) with the map (`factors::calibrated`).
    pub odometry_calibration: bool,
    /// Survey position sigma (m) of prior-map tags without a `position_sigma`.
    pub prior_position_sigma: f64,
    /// Survey orientation sigma (rad) of prior-map tags.
    pub prior_angle_sigma: f64,
}

impl Default for MapperConfig {
    fn default() -> Self {
        Self {
            pixel_sigma: DEFAULT_PIXEL_SIGMA,
            huber_k: DEFAULT_HUBER_K,
            odom_trans_per_m: DEFAULT_ODOM_TRANS_PER_M,
            odom_rot_per_rad: DEFAULT_ODOM_ROT_PER_RAD,
            odom_rot_per_m: DEFAULT_ODOM_ROT_PER_M,
            odom_trans_floor: DEFAULT_ODOM_TRANS_FLOOR,
            odom_rot_floor: DEFAULT_ODOM_ROT_FLOOR,
            keyframe_distance: DEFAULT_KEYFRAME_DISTANCE,
            keyframe_angle: DEFAULT_KEYFRAME_ANGLE,
            max_odom_gap: DEFAULT_MAX_ODOM_GAP,
            planar: false,
            planar_sigma: DEFAULT_PLANAR_SIGMA,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            max_tag_rms_px: DEFAULT_MAX_TAG_RMS_PX,
            default_tag_size: None,
            odometry_calibration: true,
            prior_position_sigma: DEFAULT_PRIOR_POSITION_SIGMA,
            prior_angle_sigma: DEFAULT_PRIOR_ANGLE_SIGMA,
        }
    }
}

impl MapperConfig {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), MapError> {
        let positive = [
            ("pixel_sigma", self.pixel_sigma),
            ("huber_k", self.huber_k),
            ("odom_trans_floor", self.odom_trans_floor),
            ("odom_rot_floor", self.odom_rot_floor),
            ("max_odom_gap", self.max_odom_gap),
            ("planar_sigma", self.planar_sigma),
            ("max_tag_rms_px", self.max_tag_rms_px),
            ("prior_position_sigma", self.prior_position_sigma),
            ("prior_angle_sigma", self.prior_angle_sigma),
        ];
        check_positive(&positive)?;
        let non_negative = [
            ("odom_trans_per_m", self.odom_trans_per_m),
            ("odom_rot_per_rad", self.odom_rot_per_rad),
            ("odom_rot_per_m", self.odom_rot_per_m),
            ("keyframe_distance", self.keyframe_distance),
            ("keyframe_angle", self.keyframe_angle),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(MapError::InvalidConfig {
                    name,
                    value,
                    reason: "must be non-negative and finite",
                });
            }
        }
        if let Some(s) = self.default_tag_size {
            if !(s.is_finite() && s > 0.0) {
                return Err(MapError::InvalidConfig {
                    name: "default_tag_size",
                    value: s,
                    reason: "must be positive and finite",
                });
            }
        }
        Ok(())
    }
}

/// Each `(name, value)` is positive and finite, else the first that is not is the error.
pub(crate) fn check_positive(values: &[(&'static str, f64)]) -> Result<(), MapError> {
    for &(name, value) in values {
        if !(value.is_finite() && value > 0.0) {
            return Err(MapError::InvalidConfig {
                name,
                value,
                reason: "must be positive and finite",
            });
        }
    }
    Ok(())
}
