//! `apriltag_msgs` as christianrauch/apriltag_msgs 2.0.1 defines it, the package
//! christianrauch/apriltag_ros publishes.
//!
//! apriltag_ros fills a detection straight from AprilTag 3's `apriltag_detection_t`:
//! `family` = the family's name (`tag36h11`), `centre` = `det->c`, `corners` = `det->p`
//! (bottom-left, bottom-right, top-right, top-left in the tag's own frame), `homography` =
//! `det->H` row-major.

use super::builtin::Header;

ros_message! {
    /// `apriltag_msgs/msg/Point`: a pixel position (not `geometry_msgs/Point`: no z).
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct AprilTagPoint = "apriltag_msgs/msg/Point", t_apriltag_point!();
    {
        /// Column (px).
        x: f64,
        /// Row (px).
        y: f64,
    }
}

ros_message! {
    /// `apriltag_msgs/msg/AprilTagDetection`: one decoded tag.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct AprilTagDetection = "apriltag_msgs/msg/AprilTagDetection", concat!(
        t_apriltag_detection!(),
        dep!("apriltag_msgs/Point", t_apriltag_point!())
    );
    {
        /// Family name (`tag36h11`).
        family: String,
        /// Tag id.
        id: i32,
        /// Bits corrected.
        hamming: i32,
        /// Unused by AprilTag 3 (0).
        goodness: f32,
        /// AprilTag 3's decision margin.
        decision_margin: f32,
        /// Tag centre (px).
        centre: AprilTagPoint,
        /// Corners (px), AprilTag 3's order.
        corners: [AprilTagPoint; 4],
        /// Row-major 3x3 homography from tag coordinates to pixels.
        homography: [f64; 9],
    }
}

ros_message! {
    /// `apriltag_msgs/msg/AprilTagDetectionArray`: the tags found in one image.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct AprilTagDetectionArray = "apriltag_msgs/msg/AprilTagDetectionArray", concat!(
        t_apriltag_detection_array!(),
        d_header!(),
        dep!("apriltag_msgs/AprilTagDetection", t_apriltag_detection!()),
        dep!("apriltag_msgs/Point", t_apriltag_point!())
    );
    {
        /// The image's stamp and frame.
        header: Header,
        /// The detections.
        detections: Vec<AprilTagDetection>,
    }
}
