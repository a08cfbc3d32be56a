//! # tagnav-core: the vocabulary every tagnav stage speaks
//!
//! Nothing in here does perception, estimation, simulation or planning; it only names the
//! things those stages pass to each other, so that every stage depends on this crate alone.
//!
//! ## Frames (read this once, it holds everywhere)
//! A pose is named `a_from_b`: it maps coordinates expressed in frame `b` into frame `a`,
//! so `p_a = a_from_b * p_b` and names chain like fractions:
//! `map_from_camera = map_from_base * base_from_camera`.
//!
//! | frame | axes |
//! | --- | --- |
//! | `map` | world-fixed, z up, x/y on the floor |
//! | `base` | robot base on the floor between the wheels, x forward, y left, z up (REP-103) |
//! | `camera` | optical frame: z forward along the optical axis, x right, y down in the image |
//! | `tag` | centre of the tag's black border square, **x right, y up, z out of the printed face** (toward a viewer), as seen looking at the upright tag |
//!
//! The tag frame is apriltag_ros' convention, not AprilTag 3's own (`x right, y down, z into
//! the tag`); the per-tag pose in `tagnav-vision` converts at the boundary. In this frame the
//! tag's corners, in detection order (the tag's own bottom-left, bottom-right, top-right,
//! top-left), are `(-s/2,-s/2,0)`, `(s/2,-s/2,0)`, `(s/2,s/2,0)`, `(-s/2,s/2,0)` for a black
//! border edge of `s` metres.
//!
//! ## Pixels
//! `(0,0)` is the top-left corner of the top-left pixel; pixel `(i,j)` covers
//! `[i,i+1) x [j,j+1)` and its centre is `(i+0.5, j+0.5)`. This is the convention of the
//! AprilTag reference tool's output. ROS/OpenCV calibration files put `(0,0)` at the centre
//! of the top-left pixel; the camera file loaders (`tagnav-io`) add 0.5 to their principal
//! point.
//!
//! ## Time
//! Stamps are seconds as `f64` on one clock shared by odometry, camera and laser; a value
//! with its stamp is a [`Stamped`], time-ordered poses a [`Trajectory`].
#![warn(missing_docs)]

pub mod camera;
pub mod error;
pub mod family;
pub mod fisheye;
pub mod geometry;
pub mod homography;
pub mod image;
pub mod ippe;
pub mod messages;
pub mod plane;
pub mod rig;
pub mod rng;
pub mod robot;
pub mod simd;
pub mod stamped;
pub mod tag_map;

pub use camera::{CameraModel, Distortion, Lens};
pub use error::CoreError;
pub use family::TagFamilyKind;
pub use fisheye::FisheyeDistortion;
pub use geometry::{Se2, Se3, So3};
pub use image::GrayImage;
pub use messages::{
    Belief, Detection, LaserScan, LocalizationStatus, Odometry, OdometryReading, PoseMeasurement,
    VelocityCommand,
};
pub use rig::{CameraRig, RigCamera};
pub use rng::Rng;
pub use robot::{Footprint, MotionLimits, RobotConfig};
pub use stamped::{Stamped, Trajectory};
pub use tag_map::{MappedTag, TagMap};

/// Result type of this crate.
pub type Result<T, E = CoreError> = std::result::Result<T, E>;
