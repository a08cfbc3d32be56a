//! # ROS 2 messages, pure Rust
//!
//! The message layer of tagnav's ROS 2 bag support (issue #20): [`cdr`] encodes and
//! decodes CDR (XCDR1, what ROS 2's rmw layers put on the wire and rosbag2 stores),
//! [`msg`] holds the message types tagnav reads and writes as plain structs, and
//! [`convert`] turns them into tagnav's own types and back.
//!
//! Message definitions are ROS 2 **Humble**'s (the LTS release most robots run; Jazzy's
//! versions of these types have the same fields). No code is generated: each type lists
//! its fields once ([`msg`]'s `ros_message!` macro) and carries its `ros2msg` schema text
//! ([`RosMessage::DEFINITION`]) in rosbag2's form, the text an MCAP file stores as the
//! channel's schema.
//!
//! ```text
//! to_cdr(&m)    = 00 01 00 00  ++  fields in ROS order (see cdr)
//! from_cdr(b)   checks the header (00 01 little-endian, 00 00 big-endian), then decodes;
//!               bytes after the last field (rmw's padding) are ignored
//! ```

pub mod cdr;
pub mod convert;
pub mod msg;
pub mod value;

pub use cdr::{CdrFault, CdrField, CdrReader, CdrWriter};
pub use value::{RosValue, ToRosValue};

use crate::IoError;

/// A ROS 2 message type with its CDR encoding.
pub trait RosMessage: Sized {
    /// The name rosbag2 writes as the MCAP schema name (`sensor_msgs/msg/Image`).
    const TYPE_NAME: &'static str;
    /// The `ros2msg` schema text: the type's `.msg` text, then each dependency (once) as a
    /// line of 80 `=`, `MSG: pkg/Type` and its text (rosbag2's form).
    const DEFINITION: &'static str;
    /// Appends the fields, in ROS order.
    fn encode(&self, w: &mut CdrWriter);
    /// Reads the fields, in ROS order.
    fn decode(r: &mut CdrReader<'_>) -> Result<Self, IoError>;
}

/// The CDR bytes of `m`, encapsulation header (`00 01 00 00`, little-endian) included.
pub fn to_cdr<M: RosMessage>(m: &M) -> Vec<u8> {
    let mut w = CdrWriter::new();
    m.encode(&mut w);
    w.into_bytes()
}

/// Decodes CDR bytes (header included) as `M`; errors are [`IoError::Cdr`] naming
/// `M::TYPE_NAME` and the byte offset.
pub fn from_cdr<M: RosMessage>(bytes: &[u8]) -> Result<M, IoError> {
    let mut r = CdrReader::new(bytes, M::TYPE_NAME)?;
    M::decode(&mut r)
}
