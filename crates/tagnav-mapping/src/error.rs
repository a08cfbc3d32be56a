//! The one error type of `tagnav-mapping`.

use tagnav_core::{CoreError, TagFamilyKind};
use thiserror::Error;

/// Everything that stops a map from being built. Every variant names what was wrong with
/// which input; the caller adds the file names.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MapError {
    /// Observations must come in time order (equal stamps are one frame).
    #[error("observation {index}: stamp {stamp} s is before the previous one ({previous} s); observations must be in time order")]
    NonMonotonicStamp {
        /// Index (0-based) of the observation.
        index: usize,
        /// Its stamp (s).
        stamp: f64,
        /// The stamp before it (s).
        previous: f64,
    },
    /// An observation names a camera index the rig does not have.
    #[error("observation {index}: camera {camera} is not in the rig ({cameras} cameras)")]
    UnknownCamera {
        /// Index (0-based) of the observation.
        index: usize,
        /// The camera index.
        camera: usize,
        /// Number of cameras of the rig.
        cameras: usize,
    },
    /// A corner or stamp that is NaN or infinite.
    #[error("observation {index}: {what} is not finite")]
    NonFinite {
        /// Index (0-based) of the observation.
        index: usize,
        /// Which value.
        what: &'static str,
    },
    /// A tag whose size no input gives.
    #[error("tag {family} id {id}: no size (give it per detection, in the anchor map, or as the default size)")]
    MissingTagSize {
        /// The family.
        family: TagFamilyKind,
        /// The id.
        id: u32,
    },
    /// Two sizes given for one tag.
    #[error("tag {family} id {id}: two sizes given ({first} m and {second} m)")]
    ConflictingTagSize {
        /// The family.
        family: TagFamilyKind,
        /// The id.
        id: u32,
        /// The first size (m).
        first: f64,
        /// The other size (m).
        second: f64,
    },
    /// An anchor tag no observation sees: the map frame cannot be fixed by it.
    #[error("anchor tag {family} id {id} is never seen in the observations")]
    AnchorNotSeen {
        /// The family.
        family: TagFamilyKind,
        /// The id.
        id: u32,
    },
    /// No odometry to chain the frames with.
    #[error("no odometry poses")]
    NoOdometry,
    /// Odometry poses out of time order or not finite.
    #[error("odometry pose {index}: {reason}")]
    BadOdometry {
        /// Index (0-based) of the pose.
        index: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// Nothing to map: no observation lies within the odometry's time span.
    #[error("no usable observations: {reason}")]
    NothingToMap {
        /// Why.
        reason: String,
    },
    /// A configuration value out of its range.
    #[error("invalid mapper setting {name} = {value}: {reason}")]
    InvalidConfig {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The valid range, in words.
        reason: &'static str,
    },
    /// The normal equations could not be solved (a factorization failed at every damping).
    #[error("the least-squares solve failed: {what}")]
    SolveFailed {
        /// What could not be factorized.
        what: &'static str,
    },
    /// The map could not be built from the result.
    #[error(transparent)]
    Core(#[from] CoreError),
}
