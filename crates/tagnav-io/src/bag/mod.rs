//! ROS 2 bags as MCAP files: the container layer, bytes in, bytes out.
//!
//! [MCAP](https://mcap.dev/spec) is a file of records, each `opcode: u8, length: u64 (LE),
//! body`, between two 8-byte magics `\x89MCAP0\r\n`:
//!
//! ```text
//! magic | Header | data section: Schema, Channel, Chunk(Schema, Channel, Message..), MessageIndex..
//!       | DataEnd(crc of the data section) | summary: Schema, Channel, Statistics, ChunkIndex..
//!       | SummaryOffset.. | Footer(summary_start, summary_offset_start, summary_crc) | magic
//! ```
//!
//! A ROS 2 bag uses the profile `ros2`: schemas of encoding `ros2msg` (the `.msg` text, with
//! dependencies appended), named for the type (`sensor_msgs/msg/Image`), and messages of
//! encoding `cdr`. What the message bytes mean is another module's business; here a message
//! is a channel (topic, type), a sequence number, two times in nanoseconds and its bytes.
//!
//! - [`BagReader`] streams the messages in file order with memory bounded by one chunk:
//!   the file is read in pieces into the sans-io `mcap::sans_io::LinearReader`, chunk CRCs
//!   are checked before any of a chunk's messages come out and the data section's CRC at its
//!   end, record lengths are capped at [`MAX_RECORD_BYTES`]. A bag cut short (a recorder
//!   that crashed leaves no footer nor summary) yields every message of its complete chunks;
//!   then [`BagReader::stop`] says where and why it ended.
//! - [`BagWriter`] writes chunked, indexed bags with a summary, profile `ros2`, through the
//!   `mcap` crate's writer, to a temporary sibling renamed on [`BagWriter::finish`].
//!
//! Compressed chunks (`zstd`, `lz4`) are decoded by pure-Rust decoders (`decompress`); the
//! writer's chunks are not compressed (the `mcap` crate compresses only through the C
//! libraries; camera frames, the bulk of a bag, gain little from fast compression).

mod decompress;
mod framer;
mod reader;
mod summary;
mod writer;

pub use reader::{BagReader, BagStop, BagSummary, RecordAt, SummaryState};
pub use writer::BagWriter;

use std::sync::Arc;

/// The longest record (or chunk, compressed or not) accepted: 256 MiB. An 8K RGBA frame is
/// 133 MB; a length beyond this is corruption, refused before any allocation.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// The schema encoding of ROS 2 message definitions.
pub const ROS2_SCHEMA_ENCODING: &str = "ros2msg";
/// The message encoding of ROS 2 messages.
pub const ROS2_MESSAGE_ENCODING: &str = "cdr";
/// The profile of a ROS 2 bag.
pub const ROS2_PROFILE: &str = "ros2";

/// One channel of a bag: a topic with its type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The channel id messages refer to.
    pub id: u16,
    /// The topic, e.g. `/camera/image_raw`.
    pub topic: Arc<str>,
    /// The schema's name: the message type, e.g. `sensor_msgs/msg/Image` ("" without schema).
    pub type_name: Arc<str>,
    /// The schema's encoding: `ros2msg` in a ROS 2 bag ("" without schema).
    pub schema_encoding: String,
    /// The messages' encoding: `cdr` in a ROS 2 bag.
    pub message_encoding: String,
    /// The message count of the summary's statistics (or of a full pass by
    /// [`BagReader::scan`]); `None` when unknown.
    pub message_count: Option<u64>,
}

impl ChannelInfo {
    /// Whether the channel carries ROS 2 messages (`ros2msg` schema, `cdr` messages), the
    /// only kind tagnav decodes.
    pub fn is_ros2(&self) -> bool {
        self.schema_encoding == ROS2_SCHEMA_ENCODING
            && self.message_encoding == ROS2_MESSAGE_ENCODING
    }
}

/// One message of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// Its channel's id.
    pub channel_id: u16,
    /// Its channel's topic.
    pub topic: Arc<str>,
    /// Its channel's message type (schema name).
    pub type_name: Arc<str>,
    /// The writer's sequence number.
    pub sequence: u32,
    /// When it was recorded (ns since the epoch).
    pub log_time_ns: u64,
    /// When it was published (ns since the epoch).
    pub publish_time_ns: u64,
    /// The serialized message (CDR in a ROS 2 bag).
    pub data: Vec<u8>,
}

/// The name of an MCAP record's opcode, for error messages.
pub(crate) fn opcode_name(opcode: u8) -> &'static str {
    match opcode {
        0x01 => "Header",
        0x02 => "Footer",
        0x03 => "Schema",
        0x04 => "Channel",
        0x05 => "Message",
        0x06 => "Chunk",
        0x07 => "MessageIndex",
        0x08 => "ChunkIndex",
        0x09 => "Attachment",
        0x0A => "AttachmentIndex",
        0x0B => "Statistics",
        0x0C => "Metadata",
        0x0D => "MetadataIndex",
        0x0E => "SummaryOffset",
        0x0F => "DataEnd",
        _ => "unknown record",
    }
}
