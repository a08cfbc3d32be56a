//! Recordings: what a robot's sensors gave, as one time-ordered stream of events.
//!
//! A recording is read through [`RecordingSource`]: whatever holds it (a folder, a ROS 2
//! bag, the simulator), it yields [`SensorEvent`]s (odometry readings, camera frames,
//! detections) in the order the pipeline should process them, so that every source feeds
//! the same loop (`tagnav localize`). What does not change during a recording (tag map,
//! camera, robot, ground truth) is a [`RecordingSetup`], read once beside the stream.
//!
//! ## The folder recording
//! ```text
//! images/            frames (PNG, JPEG, PGM), with images/times.csv (file,t[,arrival])
//!                    or stamps as file names (1699999999.123456.png)
//! odom.csv           wheel odometry: t,left_ticks,right_ticks | t,v,w | t,x,y,yaw
//! gt.tum             ground truth (optional), TUM: t x y z qx qy qz qw
//! map.yaml camera.yaml robot.yaml   the tag map, the calibration, the robot
//! ```
//! (formats: [`crate::odometry_csv`], [`times_csv`], [`crate::tum`], [`crate::camera`],
//! [`crate::tag_map`], [`crate::robot`].) [`FolderRecording`] reads it, [`RecordingWriter`]
//! writes it (`tagnav sim --export-recording`).
//!
//! ## Event order
//! Events come in arrival order as the simulator's pipeline sees them: each odometry
//! reading `k` (stamp `t_k`), then the frames that arrived in `(t_(k-1), t_k]` (arrival
//! order); frames that arrived after the last reading come last. A recording without
//! odometry is its frames in arrival order.

pub mod arrival;
mod bag;
pub mod bag_topics;
mod folder;
pub mod times_csv;
mod writer;

pub use arrival::ArrivalOrder;
pub use bag::{BagPaths, BagRecording, DEFAULT_BASE_FRAME};
pub use bag_topics::TopicChoice;
pub use folder::{FolderPaths, FolderRecording};
pub use times_csv::FrameEntry;
pub use writer::RecordingWriter;

use crate::IoError;
use std::borrow::Cow;
use std::path::PathBuf;
use tagnav_core::{
    CameraModel, Detection, GrayImage, Odometry, RobotConfig, Se2, Stamped, TagMap, Trajectory,
};

/// One event of a recording.
#[derive(Debug, Clone)]
pub enum SensorEvent {
    /// A wheel-odometry reading.
    Odometry(Odometry),
    /// A camera image.
    Frame(CameraFrame),
    /// Tag detections made elsewhere (a recorded detector's output), at the frame's stamp.
    Detections(Stamped<Vec<Detection>>),
    /// A pose the filters are to be set to (a user's "2D Pose Estimate": ROS's
    /// `/initialpose`); recordings on disk have none.
    Prior(PosePrior),
}

/// A known pose with its uncertainty, given by a user or another system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosePrior {
    /// When the robot was there (s, the odometry's clock).
    pub stamp: f64,
    /// The pose.
    pub map_from_base: Se2,
    /// Covariance of `(x, y, yaw)`.
    pub covariance: nalgebra::Matrix3<f64>,
}

/// A camera frame of a recording.
#[derive(Debug, Clone)]
pub struct CameraFrame {
    /// Stamp (s): the middle of the exposure.
    pub stamp: f64,
    /// When the frame reached the computer (s); orders it against odometry.
    pub arrival: f64,
    /// The pixels, or where to read them.
    pub image: ImageSource,
    /// Which camera took it: 0 the setup's [`RecordingSetup::camera`], `k` its
    /// `more_cameras[k - 1]`.
    pub camera: usize,
}

/// Where a frame's pixels are.
#[derive(Debug, Clone)]
pub enum ImageSource {
    /// An image file, read when the frame is processed (PNG, JPEG, PGM).
    File(PathBuf),
    /// Pixels already decoded (a bag's image message, a rendered frame).
    Gray(GrayImage),
}

impl ImageSource {
    /// The 8-bit gray pixels; files are read with the pixel limit `max_pixels` (see
    /// [`crate::image::load_gray`]).
    pub fn load(&self, max_pixels: usize) -> Result<Cow<'_, GrayImage>, IoError> {
        match self {
            ImageSource::File(path) => crate::image::load_gray(path, max_pixels).map(Cow::Owned),
            ImageSource::Gray(img) => Ok(Cow::Borrowed(img)),
        }
    }
}

/// What a recording says about itself before its first event.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingInfo {
    /// A name for tables and plot titles (the folder's name, the bag's).
    pub name: String,
    /// Number of camera frames, when known in advance (for progress bars).
    pub frames: Option<usize>,
    /// Number of odometry readings, when known in advance.
    pub odometry: Option<usize>,
}

/// A recording read as a time-ordered stream of sensor events (see the module docs on the
/// order). `None` ends the stream.
///
/// ## Errors: one event lost, or the end
/// `Some(Err(e))` is one event the source could not give (a corrupt message, a line that
/// does not parse): the consumer reports it, counts it as skipped and asks for the next
/// event; the stream goes on. A source that cannot go on after an error (a truncated file,
/// an index that does not parse) gives that error once and then `None`, so the consumer
/// keeps what came before it. Every call must make progress (an error is never repeated
/// for the same event). What makes a whole recording unusable (its setup files, an
/// unreadable odometry file) is an error of the source's constructor, before the first
/// event. Images are read when their frame is processed ([`ImageSource::load`]): an image
/// that cannot be read is the consumer's to skip, like an image of the wrong size.
pub trait RecordingSource {
    /// The next event, `None` at the end.
    fn next_event(&mut self) -> Option<Result<SensorEvent, IoError>>;
    /// What the recording says about itself.
    fn describe(&self) -> RecordingInfo;
    /// Warnings since the last call: what the source skipped or could not read (a bag's
    /// undecodable messages, where a truncated bag stopped), for the user to see.
    fn take_warnings(&mut self) -> Vec<String> {
        Vec::new()
    }
    /// The odometry's source, as warnings about it name it (a file name, a topic).
    fn odometry_source(&self) -> String {
        "odometry".to_string()
    }
}

/// What stays the same during a recording.
#[derive(Debug, Clone)]
pub struct RecordingSetup {
    /// The tag map.
    pub map: TagMap,
    /// The camera.
    pub camera: CameraModel,
    /// The robot.
    pub robot: RobotConfig,
    /// Ground truth `map_from_base`, if the recording has one.
    pub truth: Option<Trajectory>,
    /// The robot's further cameras (a multi-camera rig, live): each one's calibration and
    /// `base_from_camera`; their frames are fused into the same filters.
    pub more_cameras: Vec<(CameraModel, tagnav_core::Se3)>,
}
