//! The `ros2msg` text of every message, as macros expanding to string literals so that
//! [`RosMessage::DEFINITION`](crate::ros::RosMessage::DEFINITION) can be assembled with
//! `concat!` at compile time.
//!
//! Field lists are ROS 2 **Humble**'s (ros2/common_interfaces `humble` branch,
//! ros2/rcl_interfaces for `builtin_interfaces`, ros2/geometry2 for `tf2_msgs`,
//! christianrauch/apriltag_msgs 2.0.1), comments dropped, every non-builtin field type
//! written with its package (`geometry_msgs/Point position`) so that no name depends on the
//! enclosing package. A dependency section is rosbag2's: a line of 80 `=`, `MSG: pkg/Type`,
//! the dependency's text (the `dep!` macro).

/// One dependency section: newline, 80 `=`, `MSG: <name>`, the text.
macro_rules! dep {
    ($name:literal, $text:expr) => {
        concat!(
            "\n================================================================================\nMSG: ",
            $name,
            "\n",
            $text
        )
    };
}

macro_rules! t_time {
    () => {
        "int32 sec\nuint32 nanosec\n"
    };
}
macro_rules! t_duration {
    () => {
        "int32 sec\nuint32 nanosec\n"
    };
}
macro_rules! t_header {
    () => {
        "builtin_interfaces/Time stamp\nstring frame_id\n"
    };
}
macro_rules! t_color {
    () => {
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n"
    };
}
macro_rules! t_point {
    () => {
        "float64 x\nfloat64 y\nfloat64 z\n"
    };
}
macro_rules! t_quaternion {
    () => {
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
    };
}
macro_rules! t_vector3 {
    () => {
        "float64 x\nfloat64 y\nfloat64 z\n"
    };
}
macro_rules! t_pose {
    () => {
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
    };
}
macro_rules! t_pose_cov {
    () => {
        "geometry_msgs/Pose pose\nfloat64[36] covariance\n"
    };
}
macro_rules! t_pose_cov_stamped {
    () => {
        "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n"
    };
}
macro_rules! t_pose_stamped {
    () => {
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n"
    };
}
macro_rules! t_twist {
    () => {
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"
    };
}
macro_rules! t_twist_cov {
    () => {
        "geometry_msgs/Twist twist\nfloat64[36] covariance\n"
    };
}
macro_rules! t_twist_stamped {
    () => {
        "std_msgs/Header header\ngeometry_msgs/Twist twist\n"
    };
}
macro_rules! t_transform {
    () => {
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    };
}
macro_rules! t_transform_stamped {
    () => {
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
    };
}
macro_rules! t_roi {
    () => {
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
    };
}
macro_rules! t_image {
    () => {
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n"
    };
}
macro_rules! t_compressed_image {
    () => {
        "std_msgs/Header header\nstring format\nuint8[] data\n"
    };
}
macro_rules! t_camera_info {
    () => {
        concat!(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n",
            "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n",
            "uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n"
        )
    };
}
macro_rules! t_joint_state {
    () => {
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
    };
}
macro_rules! t_laser_scan {
    () => {
        concat!(
            "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\n",
            "float32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\n",
            "float32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n"
        )
    };
}
macro_rules! t_odometry {
    () => {
        concat!(
            "std_msgs/Header header\nstring child_frame_id\n",
            "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
        )
    };
}
macro_rules! t_path {
    () => {
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n"
    };
}
macro_rules! t_tf_message {
    () => {
        "geometry_msgs/TransformStamped[] transforms\n"
    };
}
macro_rules! t_apriltag_point {
    () => {
        "float64 x\nfloat64 y\n"
    };
}
macro_rules! t_apriltag_detection {
    () => {
        concat!(
            "string family\nint32 id\nint32 hamming\nfloat32 goodness\nfloat32 decision_margin\n",
            "apriltag_msgs/Point centre\napriltag_msgs/Point[4] corners\nfloat64[9] homography\n"
        )
    };
}
macro_rules! t_apriltag_detection_array {
    () => {
        "std_msgs/Header header\napriltag_msgs/AprilTagDetection[] detections\n"
    };
}
macro_rules! t_uv {
    () => {
        "float32 u\nfloat32 v\n"
    };
}
macro_rules! t_mesh_file {
    () => {
        "string filename\nuint8[] data\n"
    };
}
macro_rules! t_marker {
    () => {
        concat!(
            "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n",
            "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n",
            "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n",
            "int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n",
            "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n",
            "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n",
            "builtin_interfaces/Duration lifetime\nbool frame_locked\n",
            "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n",
            "string texture_resource\nsensor_msgs/CompressedImage texture\n",
            "visualization_msgs/UVCoordinate[] uv_coordinates\nstring text\n",
            "string mesh_resource\nvisualization_msgs/MeshFile mesh_file\n",
            "bool mesh_use_embedded_materials\n"
        )
    };
}
macro_rules! t_marker_array {
    () => {
        "visualization_msgs/Marker[] markers\n"
    };
}

/// The sections of `Header` and the `Time` it holds.
macro_rules! d_header {
    () => {
        concat!(
            dep!("std_msgs/Header", t_header!()),
            dep!("builtin_interfaces/Time", t_time!())
        )
    };
}
/// The sections of `Pose`, `Point`, `Quaternion`.
macro_rules! d_pose {
    () => {
        concat!(
            dep!("geometry_msgs/Pose", t_pose!()),
            dep!("geometry_msgs/Point", t_point!()),
            dep!("geometry_msgs/Quaternion", t_quaternion!())
        )
    };
}
/// The sections of `Twist` and `Vector3`.
macro_rules! d_twist {
    () => {
        concat!(
            dep!("geometry_msgs/Twist", t_twist!()),
            dep!("geometry_msgs/Vector3", t_vector3!())
        )
    };
}
/// The sections of `Transform`, `Vector3`, `Quaternion`.
macro_rules! d_transform {
    () => {
        concat!(
            dep!("geometry_msgs/Transform", t_transform!()),
            dep!("geometry_msgs/Vector3", t_vector3!()),
            dep!("geometry_msgs/Quaternion", t_quaternion!())
        )
    };
}
/// Everything `Marker` depends on.
macro_rules! d_marker {
    () => {
        concat!(
            d_header!(),
            d_pose!(),
            dep!("geometry_msgs/Vector3", t_vector3!()),
            dep!("std_msgs/ColorRGBA", t_color!()),
            dep!("builtin_interfaces/Duration", t_duration!()),
            dep!("sensor_msgs/CompressedImage", t_compressed_image!()),
            dep!("visualization_msgs/UVCoordinate", t_uv!()),
            dep!("visualization_msgs/MeshFile", t_mesh_file!())
        )
    };
}
