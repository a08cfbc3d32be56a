//! # `tagnav ros`: the localizer live on a ROS 2 robot
//!
//! One process, one DDS participant ([`tagnav_ros::Node`]), no ROS install. It subscribes
//! to the camera, its calibration, the odometry and `/tf_static`, runs each frame through
//! **the same loop as `tagnav localize --bag`** ([`crate::replay`]: the sensor events of a
//! [`RecordingSource`](tagnav_io::RecordingSource), here [`LiveSource`], and the
//! [`Estimator`](crate::pipeline::Estimator)), and publishes what the filter makes of it
//! as it goes ([`LivePublisher`], a [`RunObserver`](crate::pipeline::RunObserver)).
//!
//! ```text
//! DDS readers ──(rx thread: decode)──> Inbox ──> LiveSource ──> replay loop ──> LivePublisher ──> DDS writers
//!   image, camera_info, odom|joint_states,      (order, checks)   (detect, localize,   (pose, /tf, detections)
//!   /tf_static                                                       fuse)
//! ```
//!
//! - **Order**: a frame is fused after the first odometry reading stamped at or after its
//!   arrival ([`tagnav_io::ArrivalOrder`], as for a bag); live, the arrival is the latest
//!   odometry stamp received when the frame came (or the frame's own stamp, if later).
//!   A camera publishing in the order a bag logged it therefore gives `localize`'s
//!   estimates exactly (the interoperability test checks it).
//! - **Frames are dropped, never queued for long**: at most [`MAX_QUEUED_FRAMES`] wait; a
//!   newer one pushes the oldest out (counted in the diagnostics). Odometry is never dropped.
//! - **Frames** (REP-105): `map -> odom` on `/tf` is the correction
//!   `map_from_odom = map_from_base * odom_from_base^-1`, with the robot's own
//!   `odom_from_base` (the `Odometry` message's pose at the estimate's stamp); the robot
//!   keeps publishing `odom -> base_link`. With `JointState` odometry tagnav integrates the
//!   wheels itself and publishes `odom -> base_link` too.
//! - **Faults** ([`source`]): calibration late or never, a camera that stops and restarts,
//!   odometry that jumps, a clock that goes back: a warning naming the topic, and the node
//!   goes on (a clock going back restarts the filters; see [`source`]).

mod inbox;
mod node;
pub mod player;
mod publish;
mod rx;
pub mod sim;
pub mod source;

pub use node::{run, LiveConfig, LiveSummary, LiveTopics};
pub use publish::LivePublisher;
pub use source::LiveSource;

/// Frames that may wait for the pipeline; a newer frame pushes the oldest out. Two: one
/// being read while one is processed, so a burst costs at most one frame period of delay.
pub const MAX_QUEUED_FRAMES: usize = 2;
