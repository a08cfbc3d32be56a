//! The one error type of `tagnav-vision`.

use std::sync::Arc;

use tagnav_core::TagFamilyKind;
use thiserror::Error;

/// Everything the detector can refuse.
#[derive(Debug, Error, Clone)]
pub enum VisionError {
    /// A configuration field outside its valid range.
    #[error("invalid detector config: {name} = {value}: {reason}")]
    InvalidConfig {
        /// The field.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// No tag family configured.
    #[error("invalid detector config: no tag family given")]
    NoFamilies,
    /// The same family listed twice.
    #[error("invalid detector config: family {0} listed twice")]
    DuplicateFamily(TagFamilyKind),
    /// An image with zero width or height.
    #[error("image has zero size ({width}x{height})")]
    ZeroSizeImage {
        /// Image width (px).
        width: usize,
        /// Image height (px).
        height: usize,
    },
    /// An image past the configured `max_pixels`, refused before allocating.
    #[error("image {width}x{height} exceeds the detector's limit of {max_pixels} pixels")]
    ImageTooLarge {
        /// Image width (px).
        width: usize,
        /// Image height (px).
        height: usize,
        /// The configured limit (pixels).
        max_pixels: usize,
    },
    /// The decimated image is wider or taller than the quad stage supports.
    #[error("decimated image {width}x{height} exceeds {max_side} px per side (raise decimate)")]
    DecimatedTooLarge {
        /// Decimated width (px).
        width: usize,
        /// Decimated height (px).
        height: usize,
        /// The largest side the quad stage takes (px).
        max_side: usize,
    },
    /// The thread pool for `threads > 1` could not be built.
    #[error("could not start {threads} detector threads")]
    ThreadPool {
        /// Threads asked for.
        threads: usize,
        /// Why rayon refused (shared so that the error stays `Clone`).
        #[source]
        source: Arc<rayon::ThreadPoolBuildError>,
    },
}
