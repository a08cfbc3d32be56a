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
    Numerical {
        /// Which computation failed.
        context: &'static str,
    },
    /// A configuration value out of range.
    #[error("invalid config {name} = {value}: {reason}")]
    InvalidConfig {
        /// The field.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A localizer method name that is not `thesis` or `tagnav`.
    #[error("unknown localizer method '{name}' (known: thesis, tagnav)")]
    UnknownMethod {
        /// The name given.
        name: String,
    },
    /// A non-finite input value.
    #[error("non-finite {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// Odometry older than the previous reading (odometry must arrive in time order).
    #[error("odometry stamped {stamp} s arrived after one stamped {previous} s")]
    OdometryOutOfOrder {
        /// Stamp of the reading refused (s).
        stamp: f64,
        /// Stamp of the previous reading (s).
        previous: f64,
    },
    /// A measurement stamped further ahead of the latest odometry than the filter's history
    /// (camera and odometry clocks disagree).
    #[error("measurement stamped {stamp} s is more than {limit} s ahead of the latest odometry ({latest} s)")]
    MeasurementAhead {
        /// Stamp of the measurement (s).
        stamp: f64,
        /// Stamp of the latest odometry (s).
        latest: f64,
        /// How far ahead a measurement may be: the filter's history (s).
        limit: f64,
    },
}
