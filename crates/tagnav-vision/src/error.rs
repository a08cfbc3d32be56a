//! The one error type of `tagnav-vision`.

use tagnav_core::TagFamilyKind;
use thiserror::Error;

/// Everything the detector can refuse.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum VisionError {
    /// A configuration field outside its valid range.
    #[error("invalid detector config: {name} = {value}: {reason}")]
    InvalidConfig {
        name: &'static str,
        value: f64,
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
    ZeroSizeImage { width: usize, height: usize },
    /// An image past the configured `max_pixels`, refused before allocating.
    #[error("image {width}x{height} exceeds the detector's limit of {max_pixels} pixels")]
    ImageTooLarge {
        width: usize,
        height: usize,
        max_pixels: usize,
    },
    /// The decimated image is wider or taller than the quad stage supports.
    #[error("decimated image {width}x{height} exceeds {max_side} px per side (raise decimate)")]
    DecimatedTooLarge {
        width: usize,
        height: usize,
        max_side: usize,
    },
    /// The thread pool for `threads > 1` could not be built.
    #[error("could not start {threads} detector threads: {message}")]
    ThreadPool { threads: usize, message: String },
}
