//! A ROS 2 bag (MCAP) as a [`RecordingSource`]: `tagnav localize --bag run.mcap`.
//!
//! The topics are chosen by type ([`super::bag_topics`]). Before the stream, one pass over
//! the bag's start finds what the setup needs and the files do not give: the camera's
//! calibration (the first `CameraInfo`, when no camera file is given) and its mount
//! (`base_from_camera`, composed from `/tf_static` and `/tf` between the base frame and the
//! camera's optical frame, when no robot file is given); a ground-truth topic is read
//! whole in that pass. Then the messages stream:
//! - a header stamp is the measurement time, the log time the arrival time;
//! - images are decoded to gray as they come (mono8, mono16, rgb8, bgr8, rgba8, bgra8,
//!   uyvy, yuyv; jpeg and png when compressed);
//! - odometry: wheel angles of a `JointState` (the robot file's wheel joints: the names
//!   that contain `left` and `right`), the pose of an `Odometry`, the twist of a
//!   `TwistStamped`;
//! - [`ArrivalOrder`] puts them in the folder recording's processing order.
//!
//! Memory stays bounded by one chunk of the bag and the frames waiting for their odometry
//! reading. A bag cut short (no footer or summary) gives its intact messages, then a
//! warning saying where it stopped; a message that does not decode is skipped with a
//! warning naming its topic and log time; odometry stamped before the previous reading is
//! skipped too (the filters need time order), frames out of order go through the filter's
//! history as late frames.

use super::arrival::ArrivalOrder;
use super::bag_topics::{choose_topics, FrameKind, OdometryKind, TopicChoice, Topics, TruthKind};
use super::{
    CameraFrame, ImageSource, RecordingInfo, RecordingSetup, RecordingSource, SensorEvent,
};
use crate::bag::{BagMessage, BagReader, SummaryState};
use crate::ros::convert;
use crate::ros::from_cdr;
use crate::ros::msg;
use crate::IoError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tagnav_core::{CameraModel, Odometry, OdometryReading, RobotConfig, Se3, Stamped, Trajectory};

/// Frame the camera mount is looked up from when none is given: REP-105's robot base.
pub const DEFAULT_BASE_FRAME: &str = "base_link";

/// At most this many skipped-message warnings are kept word for word (the rest counted).
const MAX_WARNINGS: usize = 20;

/// The files and choices of a bag recording.
#[derive(Debug, Clone, PartialEq)]
pub struct BagPaths {
    /// The bag (`.mcap`).
    pub bag: PathBuf,
    /// Tag map (YAML).
    pub map: PathBuf,
    /// Camera calibration; `None`: the bag's `CameraInfo`.
    pub camera: Option<PathBuf>,
    /// Robot description; `None`: TurtleBot 2's wheels and the bag's camera mount (tf).
    pub robot: Option<PathBuf>,
    /// Ground truth (TUM); `None`: a ground-truth topic, if the bag has one.
    pub gt: Option<PathBuf>,
    /// Topics chosen by the user.
    pub topics: TopicChoice,
    /// The robot's base frame for the camera mount (default [`DEFAULT_BASE_FRAME`]).
    pub base_frame: Option<String>,
}

/// A bag's messages replayed as events.
pub struct BagRecording {
    file: PathBuf,
    reader: BagReader,
    topics: Topics,
    order: ArrivalOrder,
    wheels: Option<WheelJoints>,
    info: RecordingInfo,
    max_pixels: usize,
    last_odometry_stamp: Option<f64>,
    last_log_ns: u64,
    log_out_of_order: usize,
    skipped: usize,
    warnings: Vec<String>,
    done: bool,
}

/// Indices of the left and right wheel joints in a `JointState`.
#[derive(Debug, Clone, Default)]
struct WheelJoints {
    names: Option<(String, String)>,
    at: Option<(usize, usize)>,
}

impl WheelJoints {
    /// The wheel angles of a joint state: the joints named like `*left*` and `*right*` (the
    /// first message decides which ones).
    fn angles(&mut self, js: &msg::JointState) -> Result<(f64, f64), String> {
        let find = |names: &[String], key: &str| {
            let hits: Vec<usize> = names
                .iter()
                .enumerate()
                .filter(|(_, n)| n.to_ascii_lowercase().contains(key))
                .map(|(i, _)| i)
                .collect();
            match hits.as_slice() {
                [i] => Ok(*i),
                [] => Err(format!("no joint named *{key}* in {names:?}")),
                _ => Err(format!("several joints named *{key}* in {names:?}")),
            }
        };
        let (l, r) = match (&self.names, self.at) {
            // same names at the same places: the usual case
            (Some((ln, rn)), Some((l, r)))
                if js.name.get(l) == Some(ln) && js.name.get(r) == Some(rn) =>
            {
                (l, r)
            }
            _ => {
                let (l, r) = (find(&js.name, "left")?, find(&js.name, "right")?);
                self.names = Some((js.name[l].clone(), js.name[r].clone()));
                self.at = Some((l, r));
                (l, r)
            }
        };
        match (js.position.get(l), js.position.get(r)) {
            (Some(&a), Some(&b)) => Ok((a, b)),
            _ => Err(format!(
                "{} names but {} positions",
                js.name.len(),
                js.position.len()
            )),
        }
    }
}

/// Seconds of a ROS stamp; the same nanoseconds give the same seconds as [`log_seconds`]
/// (a frame and a reading logged at one instant must compare equal).
fn seconds(t: &msg::Time) -> f64 {
    t.to_nanoseconds() as f64 / 1e9
}

/// Seconds of an MCAP log time (ns).
fn log_seconds(ns: u64) -> f64 {
    ns as f64 / 1e9
}

/// A ROS frame id without its leading slash (tf2 ignores it).
fn frame_id(s: &str) -> &str {
    s.trim_start_matches('/')
}

impl BagRecording {
    /// Opens a bag recording: the tag map and the files given, the topics, the setup the
    /// bag gives (module docs); the messages are read as their events are processed.
    /// `max_pixels` bounds each decoded image.
    pub fn open(
        paths: &BagPaths,
        max_pixels: usize,
    ) -> Result<(RecordingSetup, BagRecording), IoError> {
        let map = crate::tag_map::load_tag_map(&paths.map)?;
        let camera_file = paths
            .camera
            .as_deref()
            .map(crate::camera::load_camera)
            .transpose()?;
        let robot_file = paths
            .robot
            .as_deref()
            .map(crate::robot::load_robot)
            .transpose()?;
        let gt_file = paths
            .gt
            .as_deref()
            .map(|p| crate::tum::read_tum(p).map(|t| t.to_se2()))
            .transpose()?;
        let reader = BagReader::open(&paths.bag)?;
        // Without a summary (a bag cut short) the channels are known only by reading it.
        let channels = match reader.summary_state() {
            SummaryState::Present => reader.channels(),
            _ => BagReader::scan(&paths.bag)?.channels,
        };
        let mut topics = choose_topics(&paths.bag, &channels, &paths.topics, robot_file.is_some())?;
        if gt_file.is_some() {
            topics.truth = None;
        }
        let base_frame = paths.base_frame.as_deref().unwrap_or(DEFAULT_BASE_FRAME);
        let need = SetupNeeds {
            camera: camera_file.is_none(),
            mount: robot_file.is_none(),
            frames_are_images: topics.frames.1 != FrameKind::Detections,
        };
        let found = scan_setup(&paths.bag, &topics, need, base_frame)?;
        let camera = match camera_file {
            Some(c) => c,
            None => found.camera.ok_or_else(|| IoError::BagSetup {
                file: paths.bag.clone(),
                what: "camera calibration".into(),
                reason: match &topics.camera_info {
                    Some(t) => format!("no message on {t} could be read"),
                    None => "the bag has no sensor_msgs/msg/CameraInfo topic: give --camera".into(),
                },
            })?,
        };
        let robot = match robot_file {
            Some(r) => r,
            None => {
                let base_from_camera = found.mount.map_err(|reason| IoError::BagSetup {
                    file: paths.bag.clone(),
                    what: format!("camera mount ({base_frame} -> camera)"),
                    reason,
                })?;
                RobotConfig {
                    base_from_camera,
                    ..RobotConfig::turtlebot2()
                }
            }
        };
        let truth = gt_file.or(found.truth);
        // the summary's message count of a topic, for progress bars
        let count_of = |topic: &str| {
            channels
                .iter()
                .find(|c| *c.topic == *topic)
                .and_then(|c| c.message_count)
                .and_then(|n| usize::try_from(n).ok())
        };
        let frame_count = count_of(&topics.frames.0);
        let odometry_count = topics.odometry.as_ref().and_then(|(t, _)| count_of(t));
        let name = paths
            .bag
            .file_stem()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "bag".to_string());
        let mut warnings = found.warnings;
        if topics.odometry.is_none() {
            warnings.push(format!(
                "{}: no odometry topic (JointState with --robot, Odometry or TwistStamped): tags alone",
                paths.bag.display()
            ));
        }
        let setup = RecordingSetup {
            map,
            camera,
            robot,
            truth,
            more_cameras: Vec::new(),
        };
        let rec = BagRecording {
            file: paths.bag.clone(),
            reader,
            wheels: topics
                .odometry
                .as_ref()
                .filter(|(_, k)| *k == OdometryKind::JointState)
                .map(|_| WheelJoints::default()),
            topics,
            order: ArrivalOrder::default(),
            info: RecordingInfo {
                name,
                frames: frame_count,
                odometry: odometry_count,
            },
            max_pixels,
            last_odometry_stamp: None,
            last_log_ns: 0,
            log_out_of_order: 0,
            skipped: 0,
            warnings,
            done: false,
        };
        Ok((setup, rec))
    }

    /// The topics this recording reads.
    pub fn topics(&self) -> &Topics {
        &self.topics
    }

    /// A skipped message: counted, and named while few.
    fn skip(&mut self, m: &BagMessage, reason: impl std::fmt::Display) {
        self.skipped += 1;
        if self.skipped <= MAX_WARNINGS {
            self.warnings.push(format!(
                "{}: {} at log time {:.6} s: skipped: {reason}",
                self.file.display(),
                m.topic,
                log_seconds(m.log_time_ns)
            ));
        }
    }

    /// Turns one message of a chosen topic into events (or a skip).
    fn take(&mut self, m: BagMessage) {
        if m.log_time_ns < self.last_log_ns {
            self.log_out_of_order += 1;
        }
        self.last_log_ns = self.last_log_ns.max(m.log_time_ns);
        let arrival = log_seconds(m.log_time_ns);
        if *m.topic == *self.topics.frames.0 {
            match self.frame_event(&m, arrival) {
                Ok(e) => self.order.push_frame(e, arrival),
                Err(e) => self.skip(&m, e),
            }
        } else if self
            .topics
            .odometry
            .as_ref()
            .is_some_and(|(t, _)| **t == *m.topic)
        {
            match self.odometry(&m) {
                Ok(o) => {
                    if self.last_odometry_stamp.is_some_and(|t| o.stamp < t) {
                        let prev = self.last_odometry_stamp.unwrap_or(o.stamp);
                        self.skip(
                            &m,
                            format!(
                                "stamp {:.6} s before the previous reading's {prev:.6} s",
                                o.stamp
                            ),
                        );
                        return;
                    }
                    self.last_odometry_stamp = Some(o.stamp);
                    self.order.push_odometry(o, arrival);
                }
                Err(e) => self.skip(&m, e),
            }
        }
    }

    /// A frame message as an event.
    fn frame_event(&self, m: &BagMessage, arrival: f64) -> Result<SensorEvent, IoError> {
        let frame = |stamp: f64, image| {
            SensorEvent::Frame(CameraFrame {
                stamp,
                arrival,
                image: ImageSource::Gray(image),
                camera: 0,
            })
        };
        Ok(match self.topics.frames.1 {
            FrameKind::Raw => {
                let img: msg::Image = from_cdr(&m.data)?;
                let stamp = seconds(&img.header.stamp);
                frame(stamp, convert::image_into_gray(img)?)
            }
            FrameKind::Compressed => {
                let img: msg::CompressedImage = from_cdr(&m.data)?;
                frame(
                    seconds(&img.header.stamp),
                    convert::compressed_to_gray(&img, self.max_pixels)?,
                )
            }
            FrameKind::Detections => {
                let a: msg::AprilTagDetectionArray = from_cdr(&m.data)?;
                let value = a
                    .detections
                    .iter()
                    .map(convert::detection_from_ros)
                    .collect::<Result<Vec<_>, _>>()?;
                SensorEvent::Detections(Stamped {
                    stamp: seconds(&a.header.stamp),
                    value,
                })
            }
        })
    }

    /// An odometry message as a reading.
    fn odometry(&mut self, m: &BagMessage) -> Result<Odometry, String> {
        let kind = self.topics.odometry.as_ref().map(|(_, k)| *k);
        let stamped = |stamp: &msg::Time, reading| Odometry {
            stamp: seconds(stamp),
            reading,
        };
        match kind {
            Some(OdometryKind::JointState) => {
                let js: msg::JointState = from_cdr(&m.data).map_err(|e| e.to_string())?;
                let wheels = self.wheels.get_or_insert_with(WheelJoints::default);
                let (left, right) = wheels.angles(&js)?;
                Ok(stamped(
                    &js.header.stamp,
                    OdometryReading::WheelAngles { left, right },
                ))
            }
            Some(OdometryKind::Odometry) => {
                let o: msg::Odometry = from_cdr(&m.data).map_err(|e| e.to_string())?;
                let odom_from_base =
                    convert::pose_to_se2(&o.pose.pose).map_err(|e| e.to_string())?;
                Ok(stamped(
                    &o.header.stamp,
                    OdometryReading::Pose(odom_from_base),
                ))
            }
            Some(OdometryKind::Twist) => {
                let t: msg::TwistStamped = from_cdr(&m.data).map_err(|e| e.to_string())?;
                Ok(stamped(
                    &t.header.stamp,
                    OdometryReading::Twist {
                        v: t.twist.linear.x,
                        w: t.twist.angular.z,
                    },
                ))
            }
            None => Err("not the odometry topic".into()),
        }
    }

    /// Warnings so far: skipped messages, a truncated bag, log times out of order.
    fn summary_warnings(&mut self) {
        if self.skipped > MAX_WARNINGS {
            self.warnings.push(format!(
                "{}: {} messages skipped in all ({} listed)",
                self.file.display(),
                self.skipped,
                MAX_WARNINGS
            ));
        }
        if self.log_out_of_order > 0 {
            self.warnings.push(format!(
                "{}: {} messages logged earlier than the one before them (processed in file order)",
                self.file.display(),
                self.log_out_of_order
            ));
        }
        if let Some(stop) = self.reader.stop() {
            self.warnings.push(stop.to_error().to_string());
        }
    }
}

impl RecordingSource for BagRecording {
    fn next_event(&mut self) -> Option<Result<SensorEvent, IoError>> {
        loop {
            if let Some(e) = self.order.pop() {
                return Some(Ok(e));
            }
            if self.done {
                return None;
            }
            match self.reader.next_message() {
                Some(Ok(m)) => self.take(m),
                Some(Err(e)) => {
                    self.done = true;
                    self.order.finish();
                    return Some(Err(e));
                }
                None => {
                    self.done = true;
                    self.order.finish();
                    self.summary_warnings();
                }
            }
        }
    }

    fn describe(&self) -> RecordingInfo {
        self.info.clone()
    }

    fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn odometry_source(&self) -> String {
        match &self.topics.odometry {
            Some((topic, _)) => format!("{} {topic}", self.file.display()),
            None => self.file.display().to_string(),
        }
    }
}

/// What the setup pass must find in the bag.
#[derive(Debug, Clone, Copy)]
struct SetupNeeds {
    camera: bool,
    mount: bool,
    frames_are_images: bool,
}

/// What the setup pass found.
struct FoundSetup {
    camera: Option<CameraModel>,
    mount: Result<Se3, String>,
    truth: Option<Trajectory>,
    warnings: Vec<String>,
}

/// The transforms of `/tf_static` and `/tf` (the first of each child), as a tree.
#[derive(Default)]
struct TfTree {
    /// child -> (parent, parent_from_child)
    parent_of: HashMap<String, (String, Se3)>,
}

impl TfTree {
    fn add(&mut self, tf: &msg::TFMessage) -> Result<(), IoError> {
        for t in &tf.transforms {
            let child = frame_id(&t.child_frame_id).to_string();
            if let std::collections::hash_map::Entry::Vacant(e) = self.parent_of.entry(child) {
                let parent_from_child = convert::transform_to_se3(&t.transform)?;
                e.insert((frame_id(&t.header.frame_id).to_string(), parent_from_child));
            }
        }
        Ok(())
    }

    /// `root_from_frame` and the root's name, up the tree (cycles cut at 64 levels).
    fn to_root(&self, frame: &str) -> (String, Se3) {
        let mut at = frame.to_string();
        let mut root_from_frame = Se3::identity();
        for _ in 0..64 {
            match self.parent_of.get(&at) {
                Some((parent, parent_from_at)) => {
                    root_from_frame = *parent_from_at * root_from_frame;
                    at = parent.clone();
                }
                None => break,
            }
        }
        (at, root_from_frame)
    }

    /// `base_from_camera`, when both frames hang in the same tree.
    fn lookup(&self, base: &str, camera: &str) -> Option<Se3> {
        let (root_b, root_from_base) = self.to_root(base);
        let (root_c, root_from_camera) = self.to_root(camera);
        (root_b == root_c).then(|| root_from_base.inverse() * root_from_camera)
    }
}

/// One pass over the bag for what the setup needs (module docs); it stops as soon as it has
/// it, unless a ground-truth topic is to be read whole.
fn scan_setup(
    bag: &Path,
    topics: &Topics,
    need: SetupNeeds,
    base_frame: &str,
) -> Result<FoundSetup, IoError> {
    let mut found = FoundSetup {
        camera: None,
        mount: Err(String::new()),
        truth: None,
        warnings: Vec::new(),
    };
    if !need.camera && !need.mount && topics.truth.is_none() {
        return Ok(found);
    }
    let mut reader = BagReader::open(bag)?;
    let mut tree = TfTree::default();
    let mut camera_frame: Option<String> = None;
    let mut truth: Vec<Stamped<Se3>> = Vec::new();
    let is = |t: &Option<String>, topic: &str| t.as_deref() == Some(topic);
    while let Some(m) = reader.next_message() {
        let m = m?;
        let topic = &*m.topic;
        if is(&topics.camera_info, topic) && (found.camera.is_none() || camera_frame.is_none()) {
            let info: msg::CameraInfo = from_cdr(&m.data)?;
            camera_frame.get_or_insert_with(|| frame_id(&info.header.frame_id).to_string());
            if need.camera && found.camera.is_none() {
                found.camera = Some(convert::camera_info_to_model(&info)?);
            }
        } else if topics.tf.iter().any(|t| t == topic) {
            tree.add(&from_cdr::<msg::TFMessage>(&m.data)?)?;
        } else if topic == topics.frames.0 && camera_frame.is_none() && need.frames_are_images {
            // the frame id of the images, when there is no camera_info
            camera_frame = Some(frame_id(&header_frame_id(&m, topics.frames.1)?).to_string());
        } else if let Some((t, kind)) = &topics.truth {
            if t == topic {
                truth.push(truth_pose(&m, *kind)?);
            }
        }
        let camera_done = !need.camera || found.camera.is_some();
        let mount_done = !need.mount
            || camera_frame
                .as_deref()
                .is_some_and(|c| tree.lookup(base_frame, c).is_some());
        if camera_done && mount_done && topics.truth.is_none() {
            break;
        }
    }
    if need.mount {
        found.mount = match &camera_frame {
            None => Err("the camera's frame id is not known (no camera_info or image read)".into()),
            Some(c) => tree.lookup(base_frame, c).ok_or_else(|| {
                format!(
                    "no transform from {base_frame} to {c} in /tf_static or /tf (frames: {}); give --robot or --base-frame",
                    {
                        let mut f: Vec<&str> = tree.parent_of.keys().map(|s| s.as_str()).collect();
                        f.sort();
                        f.join(", ")
                    }
                )
            }),
        };
    }
    if topics.truth.is_some() {
        truth.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
        found.truth = Some(Trajectory::new(truth).to_se2());
    }
    Ok(found)
}

/// The frame id in a frame message's header.
fn header_frame_id(m: &BagMessage, kind: FrameKind) -> Result<String, IoError> {
    Ok(match kind {
        FrameKind::Raw => from_cdr::<msg::Image>(&m.data)?.header.frame_id,
        FrameKind::Compressed => from_cdr::<msg::CompressedImage>(&m.data)?.header.frame_id,
        FrameKind::Detections => {
            from_cdr::<msg::AprilTagDetectionArray>(&m.data)?
                .header
                .frame_id
        }
    })
}

/// A ground-truth message as a stamped `map_from_base`.
fn truth_pose(m: &BagMessage, kind: TruthKind) -> Result<Stamped<Se3>, IoError> {
    let (stamp, pose) = match kind {
        TruthKind::PoseStamped => {
            let p: msg::PoseStamped = from_cdr(&m.data)?;
            (p.header.stamp, p.pose)
        }
        TruthKind::PoseWithCovariance => {
            let p: msg::PoseWithCovarianceStamped = from_cdr(&m.data)?;
            (p.header.stamp, p.pose.pose)
        }
        TruthKind::Odometry => {
            let o: msg::Odometry = from_cdr(&m.data)?;
            (o.header.stamp, o.pose.pose)
        }
    };
    Ok(Stamped {
        stamp: seconds(&stamp),
        value: convert::pose_to_se3(&pose)?,
    })
}
