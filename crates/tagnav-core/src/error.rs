//! The one error type of `tagnav-core`.

use thiserror::Error;

/// Everything that can go wrong while building or reading core values.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CoreError {
    /// An image of zero width or height.
    #[error("image has zero size ({width}x{height})")]
    ZeroSizeImage { width: usize, height: usize },
    /// Image dimensions beyond the configured limit, refused before allocating.
    #[error("image {width}x{height} exceeds the limit of {max_pixels} pixels")]
    ImageTooLarge {
        width: usize,
        height: usize,
        max_pixels: usize,
    },
    /// Pixel buffer length does not match `width * height`.
    #[error("image buffer holds {len} bytes, {width}x{height} needs {expected}")]
    ImageBufferSize {
        width: usize,
        height: usize,
        len: usize,
        expected: usize,
    },
    /// A parameter outside its valid range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// An unknown tag family name.
    #[error("unknown tag family '{0}' (known: tag16h5, tag25h9, tag36h10, tag36h11, tagCircle21h7, tagStandard41h12, tagStandard52h13)")]
    UnknownFamily(String),
    /// Two map entries with the same family and id.
    #[error("duplicate tag {family} id {id}")]
    DuplicateTag { family: String, id: u32 },
    /// A tag id outside its family's code list.
    #[error("tag id {id} does not exist in {family} ({ncodes} codes)")]
    UnknownTagId {
        family: String,
        id: u32,
        ncodes: usize,
    },
    /// A file that could not be read or parsed; names the file, the line (1-based, when
    /// known) and the field.
    #[error("{file}{}: {field}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    File {
        file: String,
        line: Option<usize>,
        field: String,
        message: String,
    },
    /// Several errors in one file (every bad entry of a tag map, say), each a `File` error.
    #[error("{file}: {} errors:\n{}", errors.len(), errors.iter().map(|e| format!("  {e}")).collect::<Vec<_>>().join("\n"))]
    FileErrors {
        file: String,
        errors: Vec<CoreError>,
    },
}
