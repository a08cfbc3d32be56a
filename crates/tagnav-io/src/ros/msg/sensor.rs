//! `sensor_msgs`: raw and compressed images, camera calibration, joint states, laser scans.

use super::builtin::Header;

ros_message! {
    /// `sensor_msgs/msg/Image`: an uncompressed image.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct Image = "sensor_msgs/msg/Image",
        concat!(t_image!(), d_header!());
    {
        /// Acquisition time and the camera's optical frame.
        header: Header,
        /// Rows.
        height: u32,
        /// Columns.
        width: u32,
        /// Pixel encoding (`mono8`, `rgb8`, `bgr8`, `mono16`, `yuv422`, ...).
        encoding: String,
        /// 1 when multi-byte samples are big-endian.
        is_bigendian: u8,
        /// Bytes per row (at least `width` times the pixel size).
        step: u32,
        /// `step * height` bytes, row after row.
        data: Vec<u8>,
    }
}

ros_message! {
    /// `sensor_msgs/msg/CompressedImage`: a JPEG or PNG buffer.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct CompressedImage = "sensor_msgs/msg/CompressedImage",
        concat!(t_compressed_image!(), d_header!());
    {
        /// Acquisition time and the camera's optical frame.
        header: Header,
        /// `jpeg`, `png`, or image_transport's `"<encoding>; <codec> compressed <encoding>"`.
        format: String,
        /// The compressed file's bytes.
        data: Vec<u8>,
    }
}

ros_message! {
    /// `sensor_msgs/msg/RegionOfInterest`: a sub-window of the image.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct RegionOfInterest = "sensor_msgs/msg/RegionOfInterest", t_roi!();
    {
        /// Leftmost column.
        x_offset: u32,
        /// Topmost row.
        y_offset: u32,
        /// Rows (0: the full image).
        height: u32,
        /// Columns (0: the full image).
        width: u32,
        /// True when the ROI is to be rectified.
        do_rectify: bool,
    }
}

ros_message! {
    /// `sensor_msgs/msg/CameraInfo`: calibration of a pinhole camera (ROS pixel convention:
    /// `(0,0)` is the centre of the top-left pixel).
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct CameraInfo = "sensor_msgs/msg/CameraInfo", concat!(
        t_camera_info!(),
        d_header!(),
        dep!("sensor_msgs/RegionOfInterest", t_roi!())
    );
    {
        /// Stamp and the camera's optical frame.
        header: Header,
        /// Image rows.
        height: u32,
        /// Image columns.
        width: u32,
        /// `plumb_bob`, `rational_polynomial`, `equidistant`, ...
        distortion_model: String,
        /// Distortion coefficients (`plumb_bob`: k1, k2, p1, p2, k3).
        d: Vec<f64>,
        /// Row-major intrinsic matrix `[fx 0 cx; 0 fy cy; 0 0 1]`.
        k: [f64; 9],
        /// Row-major rectification rotation.
        r: [f64; 9],
        /// Row-major 3x4 projection matrix of the rectified image.
        p: [f64; 12],
        /// Horizontal binning (0 or 1: none).
        binning_x: u32,
        /// Vertical binning (0 or 1: none).
        binning_y: u32,
        /// Region of interest (all zero: the full image).
        roi: RegionOfInterest,
    }
}

ros_message! {
    /// `sensor_msgs/msg/JointState`: named joints' positions, velocities and efforts (each
    /// array empty or as long as `name`).
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct JointState = "sensor_msgs/msg/JointState",
        concat!(t_joint_state!(), d_header!());
    {
        /// Stamp.
        header: Header,
        /// Joint names.
        name: Vec<String>,
        /// Positions (rad or m).
        position: Vec<f64>,
        /// Velocities (rad/s or m/s).
        velocity: Vec<f64>,
        /// Efforts (N m or N).
        effort: Vec<f64>,
    }
}

ros_message! {
    /// `sensor_msgs/msg/LaserScan`: one sweep of a planar range finder.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct LaserScan = "sensor_msgs/msg/LaserScan",
        concat!(t_laser_scan!(), d_header!());
    {
        /// Time of the first ray and the scanner's frame.
        header: Header,
        /// Angle of the first ray (rad).
        angle_min: f32,
        /// Angle of the last ray (rad).
        angle_max: f32,
        /// Angle between rays (rad).
        angle_increment: f32,
        /// Time between rays (s).
        time_increment: f32,
        /// Time between scans (s).
        scan_time: f32,
        /// Smallest valid range (m).
        range_min: f32,
        /// Largest valid range (m).
        range_max: f32,
        /// Ranges (m); out-of-range values are to be discarded.
        ranges: Vec<f32>,
        /// Intensities (device units), empty or one per range.
        intensities: Vec<f32>,
    }
}
