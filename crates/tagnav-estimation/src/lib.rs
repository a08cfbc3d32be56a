//! # tagnav-estimation
//!
//! From tag observations (corners, never images) to robot poses:
//! - [`tag_pose`]: one tag's `camera_from_tag` from its four corners, both solutions of the
//!   planar ambiguity, refined, with covariance;
//! - [`localizer`]: the robot's `map_from_base` from all tags of one frame (the thesis's
//!   method and tagnav's joint robust solve behind one API);
//! - [`ekf`]: wheel odometry and pose measurements fused in an extended Kalman filter.

#![warn(missing_docs)]

pub mod ekf;
pub mod error;
pub mod localizer;
pub mod tag_pose;

pub use error::EstimationError;

/// Result type of this crate.
pub type Result<T, E = EstimationError> = std::result::Result<T, E>;
