//! Publishing messages into a bag by topic name: the channel of a topic is added the first
//! time it is written; log times are the messages' own times.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tagnav_core::LaserScan;
use tagnav_io::bag::BagWriter;
use tagnav_io::ros::msg::{Header, LaserScan as RosScan, Time};
use tagnav_io::ros::{to_cdr, RosMessage};
use tagnav_io::IoError;

/// A bag being written, by topic.
pub struct Channels {
    writer: BagWriter,
    ids: HashMap<String, u16>,
}

/// The ROS time of `t` seconds (negative or absurd times clamp to 0, which only a broken
/// clock gives: the bag stays readable).
pub fn ros_time(t: f64) -> Time {
    Time::from_seconds(t).unwrap_or_default()
}

/// A header at `t` in `frame`.
pub fn header(t: f64, frame: &str) -> Header {
    Header::new(ros_time(t), frame)
}

/// Nanoseconds of `t` seconds for a log time (0 for negative or non-finite times).
fn log_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}

impl Channels {
    /// Starts a bag at `path` (written to a temporary file until [`Channels::finish`]).
    pub fn create(path: &Path) -> Result<Channels, IoError> {
        Ok(Channels {
            writer: BagWriter::create(path)?,
            ids: HashMap::new(),
        })
    }

    /// Writes `msg` on `topic`, logged at `t` (s).
    pub fn publish<M: RosMessage>(&mut self, topic: &str, t: f64, msg: &M) -> Result<(), IoError> {
        let id = match self.ids.get(topic) {
            Some(id) => *id,
            None => {
                let id = self
                    .writer
                    .add_channel(topic, M::TYPE_NAME, M::DEFINITION)?;
                self.ids.insert(topic.to_string(), id);
                id
            }
        };
        let ns = log_ns(t);
        self.writer.write(id, ns, ns, &to_cdr(msg))
    }

    /// Completes the bag (summary, indexes) and moves it to its path.
    pub fn finish(self) -> Result<PathBuf, IoError> {
        self.writer.finish()
    }
}

/// A laser scan as a ROS message in `frame`; a beam without a return is `+inf` (REP-117).
pub fn laser_scan(scan: &LaserScan, frame: &str) -> RosScan {
    let n = scan.ranges.len();
    RosScan {
        header: header(scan.stamp, frame),
        angle_min: scan.angle_min as f32,
        angle_max: (scan.angle_min + scan.angle_increment * n.saturating_sub(1) as f64) as f32,
        angle_increment: scan.angle_increment as f32,
        time_increment: 0.0,
        scan_time: 0.0,
        range_min: scan.range_min as f32,
        range_max: scan.range_max as f32,
        ranges: scan
            .ranges
            .iter()
            .map(|r| r.map_or(f32::INFINITY, |r| r as f32))
            .collect(),
        intensities: Vec::new(),
    }
}
