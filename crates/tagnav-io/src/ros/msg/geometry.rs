//! `geometry_msgs`: points, rotations, poses, twists and transforms, with their covariance
//! and stamped forms.

use super::builtin::Header;

ros_message! {
    /// `geometry_msgs/msg/Point`: a position (m).
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct Point = "geometry_msgs/msg/Point", t_point!();
    {
        /// x (m).
        x: f64,
        /// y (m).
        y: f64,
        /// z (m).
        z: f64,
    }
}

ros_message! {
    /// `geometry_msgs/msg/Quaternion`: a rotation as `x i + y j + z k + w` (identity by
    /// default, as the definition's default values say).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Quaternion = "geometry_msgs/msg/Quaternion", t_quaternion!();
    {
        /// i component.
        x: f64,
        /// j component.
        y: f64,
        /// k component.
        z: f64,
        /// Real part.
        w: f64,
    }
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

ros_message! {
    /// `geometry_msgs/msg/Vector3`: a free vector (m, m/s, rad/s, ... by context).
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct Vector3 = "geometry_msgs/msg/Vector3", t_vector3!();
    {
        /// x.
        x: f64,
        /// y.
        y: f64,
        /// z.
        z: f64,
    }
}

ros_message! {
    /// `geometry_msgs/msg/Pose`: position and orientation of a frame in its parent.
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct Pose = "geometry_msgs/msg/Pose", concat!(
        t_pose!(),
        dep!("geometry_msgs/Point", t_point!()),
        dep!("geometry_msgs/Quaternion", t_quaternion!())
    );
    {
        /// Origin of the frame (m).
        position: Point,
        /// Orientation of the frame.
        orientation: Quaternion,
    }
}

ros_message! {
    /// `geometry_msgs/msg/PoseWithCovariance`: a pose and its 6x6 covariance.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct PoseWithCovariance = "geometry_msgs/msg/PoseWithCovariance",
        concat!(t_pose_cov!(), d_pose!());
    {
        /// The pose.
        pose: Pose,
        /// Row-major 6x6 covariance of (x, y, z, rotation about x, about y, about z), in the
        /// parent frame.
        covariance: [f64; 36],
    }
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

ros_message! {
    /// `geometry_msgs/msg/PoseWithCovarianceStamped`.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct PoseWithCovarianceStamped = "geometry_msgs/msg/PoseWithCovarianceStamped",
        concat!(
            t_pose_cov_stamped!(),
            d_header!(),
            dep!("geometry_msgs/PoseWithCovariance", t_pose_cov!()),
            d_pose!()
        );
    {
        /// Stamp and parent frame.
        header: Header,
        /// The pose with its covariance.
        pose: PoseWithCovariance,
    }
}

ros_message! {
    /// `geometry_msgs/msg/PoseStamped`.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct PoseStamped = "geometry_msgs/msg/PoseStamped",
        concat!(t_pose_stamped!(), d_header!(), d_pose!());
    {
        /// Stamp and parent frame.
        header: Header,
        /// The pose.
        pose: Pose,
    }
}

ros_message! {
    /// `geometry_msgs/msg/Twist`: linear (m/s) and angular (rad/s) velocity.
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct Twist = "geometry_msgs/msg/Twist",
        concat!(t_twist!(), dep!("geometry_msgs/Vector3", t_vector3!()));
    {
        /// Linear velocity (m/s).
        linear: Vector3,
        /// Angular velocity (rad/s).
        angular: Vector3,
    }
}

ros_message! {
    /// `geometry_msgs/msg/TwistWithCovariance`.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct TwistWithCovariance = "geometry_msgs/msg/TwistWithCovariance",
        concat!(t_twist_cov!(), d_twist!());
    {
        /// The twist.
        twist: Twist,
        /// Row-major 6x6 covariance of (vx, vy, vz, wx, wy, wz).
        covariance: [f64; 36],
    }
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}

ros_message! {
    /// `geometry_msgs/msg/TwistStamped`.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct TwistStamped = "geometry_msgs/msg/TwistStamped",
        concat!(t_twist_stamped!(), d_header!(), d_twist!());
    {
        /// Stamp and the frame the twist is expressed in.
        header: Header,
        /// The twist.
        twist: Twist,
    }
}

ros_message! {
    /// `geometry_msgs/msg/Transform`: the pose of a child frame in its parent
    /// (`parent_from_child`).
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct Transform = "geometry_msgs/msg/Transform", concat!(
        t_transform!(),
        dep!("geometry_msgs/Vector3", t_vector3!()),
        dep!("geometry_msgs/Quaternion", t_quaternion!())
    );
    {
        /// Origin of the child in the parent (m).
        translation: Vector3,
        /// Orientation of the child in the parent.
        rotation: Quaternion,
    }
}

ros_message! {
    /// `geometry_msgs/msg/TransformStamped`: `header.frame_id`\_from\_`child_frame_id`.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct TransformStamped = "geometry_msgs/msg/TransformStamped",
        concat!(t_transform_stamped!(), d_header!(), d_transform!());
    {
        /// Stamp and parent frame.
        header: Header,
        /// The child frame.
        child_frame_id: String,
        /// `parent_from_child`.
        transform: Transform,
    }
}
