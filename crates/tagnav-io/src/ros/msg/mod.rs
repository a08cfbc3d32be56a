//! ROS 2 message types tagnav reads and writes, as plain structs with the fields in ROS
//! order (ROS 2 **Humble** definitions; see [`defs`] for the sources).
//!
//! | file | package | types |
//! | --- | --- | --- |
//! | [`builtin`] | `builtin_interfaces`, `std_msgs` | [`Time`], [`Duration`], [`Header`], [`ColorRGBA`] |
//! | [`geometry`] | `geometry_msgs` | [`Point`], [`Quaternion`], [`Pose`], [`PoseWithCovariance`], [`PoseWithCovarianceStamped`], [`PoseStamped`], [`Vector3`], [`Twist`], [`TwistWithCovariance`], [`TwistStamped`], [`Transform`], [`TransformStamped`] |
//! | [`sensor`] | `sensor_msgs` | [`Image`], [`CompressedImage`], [`CameraInfo`], [`RegionOfInterest`], [`JointState`], [`LaserScan`] |
//! | [`nav`] | `nav_msgs`, `tf2_msgs` | [`Odometry`], [`Path`], [`TFMessage`] |
//! | [`apriltag`] | `apriltag_msgs` | [`AprilTagPoint`], [`AprilTagDetection`], [`AprilTagDetectionArray`] |
//! | [`visualization`] | `visualization_msgs` | [`Marker`], [`MarkerArray`], [`UVCoordinate`], [`MeshFile`] |
//!
//! Each type implements [`RosMessage`](crate::ros::RosMessage) (CDR encoding in field order)
//! and [`CdrField`](crate::ros::CdrField) (so that it can be nested and sequenced), and
//! [`ToRosValue`](crate::ros::ToRosValue) (its fields as a generic tree).

#[macro_use]
pub mod defs;

/// Declares a message struct (attributes and documented fields as written) and its
/// [`RosMessage`](crate::ros::RosMessage) and [`CdrField`](crate::ros::CdrField) impls, which
/// encode and decode the fields in the order listed.
macro_rules! ros_message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident = $type_name:literal, $definition:expr;
        { $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)? }
    ) => {
        $(#[$meta])*
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl $crate::ros::RosMessage for $name {
            const TYPE_NAME: &'static str = $type_name;
            const DEFINITION: &'static str = $definition;
            fn encode(&self, w: &mut $crate::ros::CdrWriter) {
                $( $crate::ros::CdrField::write(&self.$field, w); )*
            }
            fn decode(r: &mut $crate::ros::CdrReader<'_>) -> Result<Self, $crate::IoError> {
                Ok(Self { $( $field: $crate::ros::CdrField::read(r)?, )* })
            }
        }

        impl $crate::ros::CdrField for $name {
            const MIN_SIZE: usize = 1;
            fn write(&self, w: &mut $crate::ros::CdrWriter) {
                $crate::ros::RosMessage::encode(self, w);
            }
            fn read(r: &mut $crate::ros::CdrReader<'_>) -> Result<Self, $crate::IoError> {
                <Self as $crate::ros::RosMessage>::decode(r)
            }
        }

        impl $crate::ros::ToRosValue for $name {
            fn to_ros_value(&self) -> $crate::ros::RosValue {
                $crate::ros::RosValue::Struct(vec![
                    $( ($crate::ros::value::field_name(stringify!($field)), $crate::ros::ToRosValue::to_ros_value(&self.$field)), )*
                ])
            }
        }

        impl $crate::ros::ToRosValue for Vec<$name> {
            fn to_ros_value(&self) -> $crate::ros::RosValue {
                $crate::ros::RosValue::List(
                    self.iter().map($crate::ros::ToRosValue::to_ros_value).collect(),
                )
            }
        }

        impl $crate::ros::CdrField for Vec<$name> {
            const MIN_SIZE: usize = 4;
            fn write(&self, w: &mut $crate::ros::CdrWriter) {
                w.push_seq(self);
            }
            fn read(r: &mut $crate::ros::CdrReader<'_>) -> Result<Self, $crate::IoError> {
                r.read_seq()
            }
        }
    };
}

pub mod apriltag;
pub mod builtin;
pub mod geometry;
pub mod nav;
pub mod sensor;
pub mod visualization;

pub use apriltag::{AprilTagDetection, AprilTagDetectionArray, AprilTagPoint};
pub use builtin::{ColorRGBA, Duration, Header, Time};
pub use geometry::{
    Point, Pose, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, Transform,
    TransformStamped, Twist, TwistStamped, TwistWithCovariance, Vector3,
};
pub use nav::{Odometry, Path, TFMessage};
pub use sensor::{CameraInfo, CompressedImage, Image, JointState, LaserScan, RegionOfInterest};
pub use visualization::{Marker, MarkerArray, MeshFile, UVCoordinate};
