//! `rosgraph_msgs/msg/Clock` (ROS 2 Humble, ros2/rcl_interfaces): the simulated time on
//! `/clock`, which nodes started with `use_sim_time` take as their clock. One field:
//!
//! ```text
//! Clock = builtin_interfaces/Time clock
//! ```

use tagnav_io::ros::msg::Time;
use tagnav_io::ros::{CdrField, CdrReader, CdrWriter, RosMessage};
use tagnav_io::IoError;

/// `rosgraph_msgs/msg/Clock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Clock {
    /// The time now.
    pub clock: Time,
}

impl RosMessage for Clock {
    const TYPE_NAME: &'static str = "rosgraph_msgs/msg/Clock";
    const DEFINITION: &'static str = concat!(
        "builtin_interfaces/Time clock\n",
        "\n================================================================================\nMSG: builtin_interfaces/Time\n",
        "int32 sec\nuint32 nanosec\n",
    );
    fn encode(&self, w: &mut CdrWriter) {
        self.clock.write(w);
    }
    fn decode(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
        Ok(Clock {
            clock: Time::read(r)?,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use tagnav_io::ros::{from_cdr, to_cdr};

    #[test]
    fn clock_is_a_time_in_cdr() {
        let m = Clock {
            clock: Time {
                sec: 12,
                nanosec: 500_000_000,
            },
        };
        let bytes = to_cdr(&m);
        assert_eq!(bytes, [0, 1, 0, 0, 12, 0, 0, 0, 0, 0x65, 0xcd, 0x1d]);
        assert_eq!(from_cdr::<Clock>(&bytes).unwrap(), m);
    }
}
