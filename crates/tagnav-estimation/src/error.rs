//! The one error type of `tagnav-estimation`. Both the localizer and the EKF add their
//! variants here (small, immediately committed edits).

use thiserror::Error;

/// What can go wrong while estimating.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EstimationError {
    /// A value from tagnav-core was invalid.
    #[error(transparent)]
    Core(#[from] tagnav_core::CoreError),
    /// A matrix that had to be inverted (or factored) was singular or not positive definite.
    #[error("numerical failure in {context}")]
    Numerical { context: &'static str },
    /// A configuration value out of range.
    #[error("invalid config {name} = {value}: {reason}")]
    InvalidConfig {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A non-finite input value.
    #[error("non-finite {what}")]
    NonFinite { what: &'static str },
    /// Odometry older than the previous reading (odometry must arrive in time order).
    #[error("odometry stamped {stamp} s arrived after one stamped {previous} s")]
    OdometryOutOfOrder { stamp: f64, previous: f64 },
    /// A measurement stamped further ahead of the latest odometry than the filter's history
    /// (camera and odometry clocks disagree).
    #[error("measurement stamped {stamp} s is more than {limit} s ahead of the latest odometry ({latest} s)")]
    MeasurementAhead { stamp: f64, latest: f64, limit: f64 },
}
