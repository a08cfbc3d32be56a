//! rclcpp's QoS profiles (`rmw_qos_profile_sensor_data`, `rmw_qos_profile_default`, and the
//! transient-local profile of `/tf_static` and latched topics), as DDS policies.
//!
//! | profile | reliability | durability | history |
//! | --- | --- | --- | --- |
//! | [`QosProfile::SensorData`] | best effort | volatile | keep last 5 |
//! | [`QosProfile::Default`] | reliable | volatile | keep last 10 |
//! | [`QosProfile::Latched`] | reliable | transient local | keep last 1 |
//!
//! Matching (DDS 2.2.3): a best-effort reader takes a reliable writer's samples; a reliable
//! reader does not match a best-effort writer; a transient-local reader needs a
//! transient-local writer. So tagnav reads images best effort (any camera driver matches)
//! and `/tf_static` transient local (it gets the mount published before it started).

use rustdds::policy::{Durability, History, Reliability};
use rustdds::{QosPolicies, QosPolicyBuilder};

/// How long a reliable writer may block when its history is full (rclcpp's 100 ms default
/// for `max_blocking_time` is too long for a control loop; the history drops old samples
/// first anyway).
const MAX_BLOCKING_MS: i64 = 10;

/// A ROS 2 QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosProfile {
    /// Best effort, volatile, keep last 5: cameras, lasers.
    SensorData,
    /// Reliable, volatile, keep last 10: most topics.
    Default,
    /// Reliable, transient local, keep last 1: `/tf_static`, maps, markers.
    Latched,
    /// Reliable, volatile, keep last `depth`.
    Reliable {
        /// History depth.
        depth: i32,
    },
}

impl QosProfile {
    /// The DDS policies of the profile.
    pub fn policies(self) -> QosPolicies {
        let reliable = Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(MAX_BLOCKING_MS),
        };
        let (reliability, durability, depth) = match self {
            QosProfile::SensorData => (Reliability::BestEffort, Durability::Volatile, 5),
            QosProfile::Default => (reliable, Durability::Volatile, 10),
            QosProfile::Latched => (reliable, Durability::TransientLocal, 1),
            QosProfile::Reliable { depth } => (reliable, Durability::Volatile, depth.max(1)),
        };
        QosPolicyBuilder::new()
            .reliability(reliability)
            .durability(durability)
            .history(History::KeepLast { depth })
            .build()
    }
}
