//! The one error type of `tagnav-core`.

use thiserror::Error;

/// Everything that can go wrong while building or reading core values.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CoreError {
    /// An image of zero width or height.
    #[error("image has zero size ({width}x{height})")]
    ZeroSizeImage {
        /// Width (pixels).
        width: usize,
        /// Height (pixels).
        height: usize,
    },
    /// Image dimensions beyond the configured limit, refused before allocating.
    #[error("image {width}x{height} exceeds the limit of {max_pixels} pixels")]
    ImageTooLarge {
        /// Width (pixels).
        width: usize,
        /// Height (pixels).
        height: usize,
        /// The limit in force.
        max_pixels: usize,
    },
    /// Pixel buffer length does not match `width * height`.
    #[error("image buffer holds {len} bytes, {width}x{height} needs {expected}")]
    ImageBufferSize {
        /// Width (pixels).
        width: usize,
        /// Height (pixels).
        height: usize,
        /// Bytes given.
        len: usize,
        /// Bytes needed.
        expected: usize,
    },
    /// A parameter outside its valid range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The valid range, in words.
        reason: &'static str,
    },
    /// An unknown tag family name.
    #[error("unknown tag family '{0}' (known: tag16h5, tag25h9, tag36h10, tag36h11, tagCircle21h7, tagStandard41h12, tagStandard52h13)")]
    UnknownFamily(String),
    /// Two map entries with the same family and id.
    #[error("duplicate tag {family} id {id}")]
    DuplicateTag {
        /// The family.
        family: String,
        /// The id.
        id: u32,
    },
    /// A tag id outside its family's code list.
    #[error("tag id {id} does not exist in {family} ({ncodes} codes)")]
    UnknownTagId {
        /// The family.
        family: String,
        /// The id.
        id: u32,
        /// Number of codes in the family.
        ncodes: usize,
    },
    /// The two-solution pose of one tag (`ippe`) cannot be computed from these corners.
    #[error("single-tag pose: {context}")]
    TagPose {
        /// The stage that failed (undistortion, homography, IPPE, translation).
        context: &'static str,
    },
}
