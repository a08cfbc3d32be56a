//! # The ROS 2 bags tagnav writes
//!
//! - [`ResultsBag`]: a run's results, `DIR/tagnav.mcap` of `localize` and `sim`, for
//!   Foxglove, Lichtblick, Rerun or `ros2 bag play` + RViz;
//! - [`SensorBag`]: a simulated run's raw sensor streams (`sim --export-bag run.mcap`), a
//!   recording other ROS tools can play and `tagnav localize --bag` reads.
//!
//! Both are MCAP files with ROS 2 schemas (`ros2msg`, CDR), written through
//! [`tagnav_io::bag::BagWriter`] (a temporary file renamed when complete). Frames follow
//! REP-105 and REP-103:
//!
//! ```text
//! map ──> odom ──> base_link ──> camera_optical_frame     (/tf, /tf_static)
//!  └────> base_link_truth                                  (simulation: the ground truth)
//! ```
//! `odom -> base_link` is the odometry-only trajectory, `map -> odom` the correction the
//! localizer makes to it (`map_from_odom = map_from_base * odom_from_base^-1`, REP-105:
//! the localizer corrects odometry, it does not replace it).
//!
//! | topic | type | what |
//! | --- | --- | --- |
//! | `/tf`, `/tf_static` | `tf2_msgs/msg/TFMessage` | the frames above |
//! | `/tagnav/<method>/pose` | `geometry_msgs/msg/PoseWithCovarianceStamped` | each method's filter, per step |
//! | `/tagnav/<method>/tag_pose` | `geometry_msgs/msg/PoseWithCovarianceStamped` | each method's tag-only pose, per frame |
//! | `/tagnav/<method>/path`, `/tagnav/odometry/path`, `/tagnav/ground_truth/path` | `nav_msgs/msg/Path` | the trajectories, at the end |
//! | `/tagnav/detections` | `apriltag_msgs/msg/AprilTagDetectionArray` | the tags of each frame |
//! | `/tagnav/tag_map` | `visualization_msgs/msg/MarkerArray` | a plate and the id of each mapped tag |
//! | `/camera/image/compressed`, `/camera/camera_info` | `sensor_msgs/msg/CompressedImage` (PNG), `sensor_msgs/msg/CameraInfo` | the frames (optional) |
//! | `/scan` | `sensor_msgs/msg/LaserScan` | the laser (simulation) |

pub(crate) mod channels;
pub(crate) mod markers;
pub(crate) mod results;
pub(crate) mod sensors;

pub use channels::Channels;
pub use results::{ResultsBag, ResultsBagConfig, RESULTS_BAG};
pub use sensors::SensorBag;

/// The map frame.
pub const MAP_FRAME: &str = "map";
/// The odometry frame.
pub const ODOM_FRAME: &str = "odom";
/// The robot's base.
pub const BASE_FRAME: &str = "base_link";
/// The camera's optical frame (z forward, x right, y down).
pub const CAMERA_FRAME: &str = "camera_optical_frame";
/// The true base in simulation.
pub const TRUTH_FRAME: &str = "base_link_truth";
