//! # ROS 2 on the wire, pure Rust, no ROS install
//!
//! A ROS 2 node is a DDS participant: its topics are DDS topics, its messages CDR (XCDR1)
//! samples. This crate speaks that directly on [RustDDS](https://crates.io/crates/rustdds)
//! (RTPS 2.x, the protocol of ROS 2's default rmw layers: Fast DDS, Cyclone DDS, Connext)
//! with tagnav's own CDR codec and message structs ([`tagnav_io::ros`]), so the same
//! structs serve the bags (MCAP) and the live wire.
//!
//! What makes a DDS topic a ROS 2 topic (the rmw conventions, as `rmw_cyclonedds` and
//! `rmw_fastrtps` implement them; [`names`]):
//!
//! ```text
//! ROS name      /robot1/camera/image_raw       (relative names resolve under the namespace)
//! DDS topic     rt/robot1/camera/image_raw     ("rt" + the fully qualified name)
//! ROS type      sensor_msgs/msg/Image
//! DDS type      sensor_msgs::msg::dds_::Image_
//! sample        encapsulation 00 01 00 00 (CDR little-endian) + the fields in ROS order
//! ```
//!
//! QoS profiles ([`qos`]) are rclcpp's: sensor data (best effort, volatile, keep last 5),
//! the default (reliable, volatile, keep last 10), and latched topics such as
//! `/tf_static` (reliable, transient local, keep last 1).
//!
//! [`Node`] owns one participant with its publisher and subscriber; [`Publication`] and
//! [`Subscription`] are typed by a [`RosMessage`](tagnav_io::ros::RosMessage). A
//! subscription is a `mio` 1 event source ([`Subscription::register`]), so one thread can
//! wait on all of them.
//!
//! Discovery is RustDDS's: SPDP multicast on 239.255.0.1 and, for participants on the same
//! host, unicast to `127.0.0.1` on the well-known ports (RTPS 9.6.1.1: port
//! `7400 + 250 * domain + 10 + 2 * participant`), so two processes on one machine find
//! each other even where the loopback interface has no multicast.

pub mod clock;
pub mod diagnostics;
pub mod discovery;
mod error;
pub mod names;
mod node;
pub mod qos;

pub use error::RosError;
pub use names::{dds_topic_name, dds_type_name, resolve_name};
pub use node::{Node, NodeConfig, Publication, Received, Subscription};
pub use qos::QosProfile;

/// Re-exported `mio` 1, to wait on [`Subscription`]s.
pub use rustdds::mio1 as mio;
