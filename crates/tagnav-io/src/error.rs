//! The one error type of `tagnav-io`: every variant names the file, and the line and field
//! where known; errors of the libraries underneath are kept as sources.

use std::fmt;
use std::path::PathBuf;
use thiserror::Error;

/// Everything that can go wrong reading or writing a tagnav file.
#[derive(Debug, Error)]
pub enum IoError {
    /// A file or folder could not be read.
    #[error("{}: cannot read: {}", file.display(), crate::file::os_reason(source))]
    Read {
        /// The file.
        file: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file or folder could not be written (or created).
    #[error("{}: cannot write: {}", file.display(), crate::file::os_reason(source))]
    Write {
        /// The file.
        file: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// An input that is not a regular file (a directory, a named pipe, a device, a
    /// socket): refused before it is opened for reading, so that nothing blocks.
    #[error("{}: is {kind}, not a regular file", file.display())]
    NotRegularFile {
        /// The file.
        file: PathBuf,
        /// What it is instead ("a directory", "a named pipe (FIFO)", ...).
        kind: &'static str,
    },
    /// An output path that names something other than a regular file: it is never
    /// replaced (a device node, a pipe or a folder stays what it is).
    #[error(
        "{}: is {kind}; outputs are written only as regular files (whole, then renamed into place), choose another path",
        file.display()
    )]
    OutputNotRegular {
        /// The path.
        file: PathBuf,
        /// What it is ("a character device", ...).
        kind: &'static str,
    },
    /// An input file larger than the cap of its kind.
    #[error(
        "{}: larger than {limit_bytes} bytes, the limit for this kind of file ({raise})",
        file.display()
    )]
    FileTooLarge {
        /// The file.
        file: PathBuf,
        /// The cap in force, in bytes.
        limit_bytes: u64,
        /// How to raise the cap (an environment variable or an option).
        raise: &'static str,
    },
    /// A text file that is not UTF-8.
    #[error("{}: not UTF-8 text (invalid byte at offset {offset})", file.display())]
    NotUtf8 {
        /// The file.
        file: PathBuf,
        /// Byte offset (0-based) of the first invalid byte.
        offset: usize,
    },
    /// A problem with a file as a whole (its name, say), not with one of its lines.
    #[error("{}: {message}", file.display())]
    File {
        /// The file.
        file: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An output folder another tagnav run is writing into.
    #[error(
        "{}: another tagnav run{} is writing into this folder (lock file {}); wait for it or choose another --out",
        dir.display(), pid.map(|p| format!(" (pid {p})")).unwrap_or_default(), lock.display()
    )]
    FolderLocked {
        /// The folder.
        dir: PathBuf,
        /// The lock file.
        lock: PathBuf,
        /// The other run's process id, when its lock file names it.
        pid: Option<u32>,
    },
    /// A JPEG whose data ends before its end-of-image marker: the decoder would fill the
    /// missing rows with grey.
    #[error("{}: truncated JPEG: {detail}", file.display())]
    TruncatedJpeg {
        /// The file.
        file: PathBuf,
        /// What is missing.
        detail: String,
    },
    /// Text that is not YAML.
    #[error("{}{}: (yaml): {source}", file.display(), Line(*line))]
    Yaml {
        /// The file.
        file: PathBuf,
        /// Line (1-based) when the parser knows it.
        line: Option<usize>,
        /// The parser's error (boxed: it is large).
        #[source]
        source: Box<serde_saphyr::Error>,
    },
    /// A bad field of a YAML file: `file:line: field: reason`.
    #[error("{}{}: {field}: {message}", file.display(), Line(*line))]
    Field {
        /// The file.
        file: PathBuf,
        /// Line (1-based), when known.
        line: Option<usize>,
        /// The field's path, e.g. `tags[3].size`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// Several errors in one file (every bad entry of a tag map, say), each a `Field` error.
    #[error("{}: {} errors:\n{}", file.display(), errors.len(), Indented(errors))]
    Fields {
        /// The file.
        file: PathBuf,
        /// One error per bad field.
        errors: Vec<IoError>,
    },
    /// A bad line of a line-based text file (CSV, TUM): `file:line: reason`.
    #[error("{}:{line}: {message}", file.display())]
    Line {
        /// The file.
        file: PathBuf,
        /// Line (1-based).
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// The content is not a PNG, JPEG or PNM image.
    #[error("{}: not an image (expected PNG, JPEG or PGM/PPM)", file.display())]
    NotAnImage {
        /// The file.
        file: PathBuf,
    },
    /// The header or the pixel data could not be decoded (truncated or corrupt file).
    #[error("{}: truncated or corrupt {format} image: {source}", file.display())]
    CorruptImage {
        /// The file.
        file: PathBuf,
        /// The format the content was recognised as (`PNG`, `JPEG`, `PNM`).
        format: String,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },
    /// Zero width or height.
    #[error("{}: image has zero size ({width}x{height})", file.display())]
    ZeroSizeImage {
        /// The file.
        file: PathBuf,
        /// Width from the header.
        width: u64,
        /// Height from the header.
        height: u64,
    },
    /// More pixels than allowed; refused before decoding.
    #[error("{}: image {width}x{height} exceeds the limit of {max_pixels} pixels", file.display())]
    ImageTooLarge {
        /// The file.
        file: PathBuf,
        /// Width from the header.
        width: u64,
        /// Height from the header.
        height: u64,
        /// The limit in force.
        max_pixels: usize,
    },
    /// The decoder needed more memory than allowed for the pixel limit.
    #[error("{}: decoder memory limit exceeded: {source}", file.display())]
    DecoderLimit {
        /// The file.
        file: PathBuf,
        /// The decoder's error.
        #[source]
        source: image::error::LimitError,
    },
    /// The PNG encoder failed.
    #[error("{}: cannot encode PNG: {source}", file.display())]
    Encode {
        /// The file.
        file: PathBuf,
        /// The encoder's error.
        #[source]
        source: image::ImageError,
    },
    /// Bytes that are not a valid CDR message of the expected ROS 2 type.
    #[error("CDR {type_name}: byte {offset}: {reason}")]
    Cdr {
        /// The ROS 2 type being decoded (`sensor_msgs/msg/Image`).
        type_name: &'static str,
        /// Byte offset of the failing read, from the start of the buffer (header included).
        offset: usize,
        /// What is wrong, with its numbers.
        reason: crate::ros::CdrFault,
    },
    /// A well-formed ROS 2 message whose content tagnav cannot use (an unsupported image
    /// encoding or distortion model, sizes that disagree, an unknown tag family).
    #[error("{type_name}: {field}: {message}")]
    RosContent {
        /// The ROS 2 type (`sensor_msgs/msg/Image`).
        type_name: &'static str,
        /// The field at fault (`encoding`, `data`, `distortion_model`).
        field: &'static str,
        /// What is wrong with it (naming the value).
        message: String,
    },
    /// The buffer of a `sensor_msgs/msg/CompressedImage` could not be decoded.
    #[error("sensor_msgs/msg/CompressedImage (format {format:?}): cannot decode: {source}")]
    RosImageDecode {
        /// The message's `format` string.
        format: String,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },
    /// A bag recording's topic for a role is missing, ambiguous or of the wrong type.
    #[error("{}: {role} topic: {message}", file.display())]
    BagTopic {
        /// The bag.
        file: PathBuf,
        /// What the topic is for (`images`, `odometry`, ...).
        role: &'static str,
        /// What is wrong, the option that chooses the topic, and the bag's topics with
        /// their types and counts, one per line.
        message: String,
    },
    /// Something a recording's setup needs that the bag does not give.
    #[error("{}: {what}: {reason}", file.display())]
    BagSetup {
        /// The bag.
        file: PathBuf,
        /// What was looked for (`camera calibration`, `camera mount`).
        what: String,
        /// Why it was not found.
        reason: String,
    },
    /// Not an MCAP file: it does not start with the MCAP magic (or is shorter than it).
    #[error("{}: not an MCAP file ({found})", file.display())]
    BagNotMcap {
        /// The file.
        file: PathBuf,
        /// What was found instead, e.g. `empty file` or `starts with 89 50 4e 47 ..`.
        found: String,
    },
    /// The bag ends early: the data up to `offset` was read, the record there is cut.
    #[error("{}: truncated at byte {offset}{}: {messages_read} messages read", file.display(), inside)]
    BagTruncated {
        /// The file.
        file: PathBuf,
        /// Where the intact data ends.
        offset: u64,
        /// Which record was cut, e.g. ` inside the Chunk record at offset 4711 (declared 800000 bytes)`.
        inside: String,
        /// Messages read before it.
        messages_read: u64,
    },
    /// A CRC of the bag does not match its data.
    #[error("{}: {what} at offset {offset}: CRC mismatch: recorded {recorded:08x}, computed {computed:08x}", file.display())]
    BagCrc {
        /// The file.
        file: PathBuf,
        /// What the CRC covers: `chunk` or `data section` (the DataEnd record's offset).
        what: &'static str,
        /// The byte offset of the chunk (or of the DataEnd record).
        offset: u64,
        /// The CRC the file records.
        recorded: u32,
        /// The CRC of the bytes read.
        computed: u32,
    },
    /// A chunk compressed with a compression this reader does not know.
    #[error("{}: chunk at offset {offset}: unknown compression `{compression}` (known: zstd, lz4, none)", file.display())]
    BagCompression {
        /// The file.
        file: PathBuf,
        /// The chunk's byte offset.
        offset: u64,
        /// The chunk's compression string.
        compression: String,
    },
    /// A message on a channel no Channel record announced.
    #[error("{}: message in the record at offset {offset} is on unknown channel {channel_id}", file.display())]
    BagUnknownChannel {
        /// The file.
        file: PathBuf,
        /// The byte offset of the message's record (its chunk, when in a chunk).
        offset: u64,
        /// The channel id.
        channel_id: u16,
    },
    /// A damaged record of a bag: a length beyond the limit, an unparsable body, a chunk that
    /// does not decompress.
    #[error("{}: {what} at offset {offset}: {message}", file.display())]
    BagCorrupt {
        /// The file.
        file: PathBuf,
        /// The record's byte offset (its chunk, when in a chunk).
        offset: u64,
        /// The record's kind, e.g. `Chunk record`.
        what: String,
        /// What is wrong.
        message: String,
        /// The MCAP library's error, when it found the problem.
        #[source]
        source: Option<Box<mcap::McapError>>,
    },
    /// Writing a bag failed (in the MCAP library, or a bad use such as an unknown channel).
    #[error("{}: cannot write the bag: {message}", file.display())]
    BagWrite {
        /// The file.
        file: PathBuf,
        /// What failed.
        message: String,
        /// The MCAP library's error, when it failed there.
        #[source]
        source: Option<Box<mcap::McapError>>,
    },
}

impl IoError {
    /// The `(line, field)` of every field error this error holds (one for a `Field`, each
    /// of a `Fields`, `"(yaml)"` for a YAML syntax error; none for other kinds): what a
    /// caller or a test needs to point at the places in the file.
    pub fn field_errors(&self) -> Vec<(Option<usize>, String)> {
        match self {
            IoError::Field { line, field, .. } => vec![(*line, field.clone())],
            IoError::Yaml { line, .. } => vec![(*line, "(yaml)".to_string())],
            IoError::Fields { errors, .. } => {
                errors.iter().flat_map(IoError::field_errors).collect()
            }
            _ => vec![],
        }
    }
}

/// `:line` when the line is known, nothing otherwise.
struct Line(Option<usize>);

impl fmt::Display for Line {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self.0 {
            Some(l) => write!(f, ":{l}"),
            None => Ok(()),
        }
    }
}

/// One error a line, indented by two spaces.
struct Indented<'a>(&'a [IoError]);

impl fmt::Display for Indented<'_> {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("\n")?;
            }
            write!(f, "  {e}")?;
        }
        Ok(())
    }
}
