//! `diagnostic_msgs/msg/DiagnosticArray` (ROS 2 Humble, ros2/common_interfaces), the
//! message of `/diagnostics` that `rqt_robot_monitor` and the diagnostic aggregator read.
//! Written by hand on tagnav-io's CDR codec (fields in ROS order):
//!
//! ```text
//! DiagnosticArray  = std_msgs/Header header, DiagnosticStatus[] status
//! DiagnosticStatus = byte level (OK 0, WARN 1, ERROR 2, STALE 3), string name,
//!                    string message, string hardware_id, KeyValue[] values
//! KeyValue         = string key, string value
//! ```

use tagnav_io::ros::msg::Header;
use tagnav_io::ros::{CdrField, CdrReader, CdrWriter, RosMessage};
use tagnav_io::IoError;

/// `DiagnosticStatus.level`: all is well.
pub const OK: u8 = 0;
/// `DiagnosticStatus.level`: working, with a problem.
pub const WARN: u8 = 1;
/// `DiagnosticStatus.level`: not working.
pub const ERROR: u8 = 2;
/// `DiagnosticStatus.level`: no news.
pub const STALE: u8 = 3;

/// One key and its value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyValue {
    /// The key.
    pub key: String,
    /// The value, as text.
    pub value: String,
}

/// The state of one part of the system.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DiagnosticStatus {
    /// [`OK`], [`WARN`], [`ERROR`] or [`STALE`].
    pub level: u8,
    /// What is described (`tagnav: localization`).
    pub name: String,
    /// What is going on, one line.
    pub message: String,
    /// The hardware (empty for software).
    pub hardware_id: String,
    /// Figures.
    pub values: Vec<KeyValue>,
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosticArray {
    /// Stamp (and an empty frame).
    pub header: Header,
    /// One status per part.
    pub status: Vec<DiagnosticStatus>,
}

impl CdrField for KeyValue {
    const MIN_SIZE: usize = 8;
    fn write(&self, w: &mut CdrWriter) {
        w.push_string(&self.key);
        w.push_string(&self.value);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
        Ok(KeyValue {
            key: r.read_string()?,
            value: r.read_string()?,
        })
    }
}

impl CdrField for DiagnosticStatus {
    const MIN_SIZE: usize = 17;
    fn write(&self, w: &mut CdrWriter) {
        w.push_u8(self.level);
        w.push_string(&self.name);
        w.push_string(&self.message);
        w.push_string(&self.hardware_id);
        w.push_seq(&self.values);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
        Ok(DiagnosticStatus {
            level: r.read_u8()?,
            name: r.read_string()?,
            message: r.read_string()?,
            hardware_id: r.read_string()?,
            values: r.read_seq()?,
        })
    }
}

impl RosMessage for DiagnosticArray {
    const TYPE_NAME: &'static str = "diagnostic_msgs/msg/DiagnosticArray";
    const DEFINITION: &'static str = concat!(
        "std_msgs/Header header\ndiagnostic_msgs/DiagnosticStatus[] status\n",
        "\n================================================================================\nMSG: std_msgs/Header\n",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
        "\n================================================================================\nMSG: builtin_interfaces/Time\n",
        "int32 sec\nuint32 nanosec\n",
        "\n================================================================================\nMSG: diagnostic_msgs/DiagnosticStatus\n",
        "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\nstring message\nstring hardware_id\ndiagnostic_msgs/KeyValue[] values\n",
        "\n================================================================================\nMSG: diagnostic_msgs/KeyValue\n",
        "string key\nstring value\n",
    );
    fn encode(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.push_seq(&self.status);
    }
    fn decode(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
        Ok(DiagnosticArray {
            header: Header::read(r)?,
            status: r.read_seq()?,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use tagnav_io::ros::{from_cdr, to_cdr};

    #[test]
    fn diagnostics_round_trip_through_cdr() {
        let m = DiagnosticArray {
            header: Header::default(),
            status: vec![DiagnosticStatus {
                level: WARN,
                name: "tagnav: camera".into(),
                message: "no CameraInfo".into(),
                hardware_id: String::new(),
                values: vec![KeyValue {
                    key: "frames".into(),
                    value: "3".into(),
                }],
            }],
        };
        let bytes = to_cdr(&m);
        // header 4 + stamp 8 + frame_id 4+1 (pad to 4) + count 4 + level 1 ...
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(from_cdr::<DiagnosticArray>(&bytes).unwrap(), m);
    }
}
