//! `nav_msgs` (Odometry, Path) and `tf2_msgs` (TFMessage, the type of `/tf` and
//! `/tf_static`).

use super::builtin::Header;
use super::geometry::{PoseStamped, PoseWithCovariance, TransformStamped, TwistWithCovariance};

ros_message! {
    /// `nav_msgs/msg/Odometry`: pose of `child_frame_id` in `header.frame_id` and its twist
    /// in `child_frame_id`.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct Odometry = "nav_msgs/msg/Odometry", concat!(
        t_odometry!(),
        d_header!(),
        dep!("geometry_msgs/PoseWithCovariance", t_pose_cov!()),
        d_pose!(),
        dep!("geometry_msgs/TwistWithCovariance", t_twist_cov!()),
        d_twist!()
    );
    {
        /// Stamp and the parent (odometry) frame.
        header: Header,
        /// The body frame.
        child_frame_id: String,
        /// `frame_id_from_child` with covariance.
        pose: PoseWithCovariance,
        /// Velocity of the body, in the body frame, with covariance.
        twist: TwistWithCovariance,
    }
}

ros_message! {
    /// `nav_msgs/msg/Path`: a sequence of stamped poses.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct Path = "nav_msgs/msg/Path", concat!(
        t_path!(),
        d_header!(),
        dep!("geometry_msgs/PoseStamped", t_pose_stamped!()),
        d_pose!()
    );
    {
        /// Stamp and the frame of the poses.
        header: Header,
        /// The poses, in order.
        poses: Vec<PoseStamped>,
    }
}

ros_message! {
    /// `tf2_msgs/msg/TFMessage`: transforms published on `/tf` and `/tf_static`.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct TFMessage = "tf2_msgs/msg/TFMessage", concat!(
        t_tf_message!(),
        dep!("geometry_msgs/TransformStamped", t_transform_stamped!()),
        d_header!(),
        d_transform!()
    );
    {
        /// The transforms.
        transforms: Vec<TransformStamped>,
    }
}
