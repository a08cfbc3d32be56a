//! The node: joins the DDS domain, waits for what the filters need (the calibration and
//! the camera mount, from the topics unless files give them), then runs the replay loop on
//! the live topics until it is told to stop, starting it again when the clock goes back.
//!
//! While it waits, a warning after [`SETUP_FIRST_WARN_S`], then every [`SETUP_WARN_S`], names the topic it waits for; the
//! newest frames and odometry wait with it ([`MAX_SETUP_BACKLOG`]) and are processed once
//! the setup is known (older frames are dropped and counted).

use super::inbox::{Inbound, Inbox};
use super::publish::{LiveFrames, LivePublications, LivePublisher};
use super::rx::{receive, ImageSub, OdomSub, Subscriptions};
use super::source::{warn, LiveSource, LiveStats, SourceTopics, StopRule};
use crate::replay::localize_spilling;
use crate::scenarios::ScenarioError;
use serde::Serialize;
use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tagnav_core::{CameraModel, RobotConfig, Se3, TagMap};
use tagnav_io::RecordingSetup;
use tagnav_ros::discovery::GidSize;
use tagnav_ros::{Node, NodeConfig, QosProfile};

/// Messages kept while waiting for the calibration or the mount (the newest
/// `max_queued_frames` frames and the odometry around them), processed once it comes.
pub const MAX_SETUP_BACKLOG: usize = 1000;

/// While waiting for the calibration or the mount, a first warning after this long (s)...
pub const SETUP_FIRST_WARN_S: f64 = 1.0;
/// ... then one this often (s).
pub const SETUP_WARN_S: f64 = 5.0;

/// The topics, as ROS names (relative ones resolve under the namespace). Every default is
/// relative, so that a namespace puts the whole node under it (`/robot1/tf`, as Nav2's
/// multi-robot launch remaps `/tf`); without one they are the usual `/tf`, `/tf_static`,
/// `/initialpose`, `/diagnostics`. A robot sharing one `/tf` tree with others gives
/// absolute names and a frame prefix instead.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveTopics {
    /// Images (`sensor_msgs/msg/Image`, or `CompressedImage` with `compressed`).
    pub image: String,
    /// The robot's further cameras (a multi-camera rig): each one's image and calibration
    /// topics; their frames are fused into the same filter.
    pub more_cameras: Vec<(String, String)>,
    /// The images are `CompressedImage` (jpeg, png).
    pub compressed: bool,
    /// The calibration (`sensor_msgs/msg/CameraInfo`).
    pub camera_info: String,
    /// The odometry (`nav_msgs/msg/Odometry`, or `JointState` with `joint_states`);
    /// `None`: tags alone.
    pub odometry: Option<String>,
    /// The odometry topic is `sensor_msgs/msg/JointState` (wheel angles).
    pub joint_states: bool,
    /// The camera mount (`tf2_msgs/msg/TFMessage`, transient local).
    pub tf_static: String,
    /// Poses to (re)start the filters from (`geometry_msgs/msg/PoseWithCovarianceStamped`,
    /// RViz's "2D Pose Estimate").
    pub initial_pose: String,
    /// Where `map -> odom` goes.
    pub tf: String,
    /// The estimate (`geometry_msgs/msg/PoseWithCovarianceStamped`).
    pub pose: String,
    /// The detections (`apriltag_msgs/msg/AprilTagDetectionArray`).
    pub detections: String,
    /// The tag map (`visualization_msgs/msg/MarkerArray`, transient local).
    pub tag_map: String,
    /// The node's health (`diagnostic_msgs/msg/DiagnosticArray`).
    pub diagnostics: String,
}

impl Default for LiveTopics {
    fn default() -> Self {
        LiveTopics {
            image: "camera/image_raw".into(),
            more_cameras: Vec::new(),
            compressed: false,
            camera_info: "camera/camera_info".into(),
            odometry: Some("odom".into()),
            joint_states: false,
            tf_static: "tf_static".into(),
            initial_pose: "initialpose".into(),
            tf: "tf".into(),
            pose: "tagnav/pose".into(),
            detections: "tagnav/detections".into(),
            tag_map: "tagnav/tag_map".into(),
            diagnostics: "diagnostics".into(),
        }
    }
}

/// Everything `tagnav ros` is given.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    /// Domain and namespace.
    pub node: NodeConfig,
    /// The node's name in `ros2 node list` (announced on `ros_discovery_info`).
    pub node_name: String,
    /// The ROS 2 distribution the announcement is laid out for.
    pub distro: GidSize,
    /// Topic names.
    pub topics: LiveTopics,
    /// The tag map.
    pub map: TagMap,
    /// The calibration; `None`: the first `CameraInfo`.
    pub camera: Option<CameraModel>,
    /// Every camera's calibration and `base_from_camera` (a Kalibr camchain), in the
    /// topics' order; empty: from `camera`/`robot` and the topics.
    pub rig: Vec<(CameraModel, Se3)>,
    /// The robot; `None`: TurtleBot 2's wheels and the mount from `/tf_static`.
    pub robot: Option<RobotConfig>,
    /// Frame names: the map's, the odometry's, the robot base's (REP-105). The map frame
    /// is taken as it is (robots share it).
    pub map_frame: String,
    /// The odometry frame (under `frame_prefix`).
    pub odom_frame: String,
    /// The robot base frame (under `frame_prefix`; the mount is looked up from it).
    pub base_frame: String,
    /// Put before the odometry, base and (when no message names it) camera frames:
    /// `robot1/` gives `robot1/odom`, `robot1/base_link`, for robots sharing one `/tf`.
    pub frame_prefix: String,
    /// QoS of the sensor subscriptions (images, calibration, odometry).
    pub sensor_qos: QosProfile,
    /// Frames that may wait for the pipeline ([`super::MAX_QUEUED_FRAMES`] by default).
    pub max_queued_frames: usize,
    /// Stop after this many seconds (wall time).
    pub duration_s: Option<f64>,
    /// Stop after this many seconds without a message, once one came.
    pub idle_exit_s: Option<f64>,
}

impl LiveTopics {
    /// Every camera's image and calibration topics, the first camera first.
    pub fn cameras(&self) -> Vec<(String, String)> {
        std::iter::once((self.image.clone(), self.camera_info.clone()))
            .chain(self.more_cameras.iter().cloned())
            .collect()
    }
}

impl LiveConfig {
    /// The odometry frame with the prefix.
    pub fn odom_frame(&self) -> String {
        format!("{}{}", self.frame_prefix, self.odom_frame)
    }

    /// The base frame with the prefix.
    pub fn base_frame(&self) -> String {
        format!("{}{}", self.frame_prefix, self.base_frame)
    }
}

/// What a run of the node did.
#[derive(Debug, Clone, Serialize)]
pub struct LiveSummary {
    /// Images taken from the wire.
    pub frames_received: usize,
    /// Frames fused.
    pub frames_processed: usize,
    /// Frames dropped (pipeline busy, or before the setup was complete).
    pub frames_dropped: usize,
    /// Odometry readings used.
    pub odometry_readings: usize,
    /// Estimates published.
    pub poses_published: usize,
    /// Times the filters restarted (clock back, errors).
    pub restarts: usize,
    /// Initial poses taken from the `initialpose` topic.
    pub initial_poses: usize,
    /// Warnings given.
    pub warnings: usize,
    /// Median latency from an image's arrival to its pose's publication (ms).
    pub latency_median_ms: Option<f64>,
    /// 99th percentile of that latency (ms).
    pub latency_p99_ms: Option<f64>,
    /// Largest latency (ms).
    pub latency_max_ms: Option<f64>,
    /// The last estimate: `[stamp, x, y, yaw]`.
    pub last_pose: Option<[f64; 4]>,
}

/// Static transforms received, as a tree (child -> parent).
#[derive(Default)]
struct TfTree {
    parent_of: HashMap<String, (String, Se3)>,
}

impl TfTree {
    fn to_root(&self, frame: &str) -> (String, Se3) {
        let mut at = frame.to_string();
        let mut root_from_at = Se3::identity();
        for _ in 0..64 {
            match self.parent_of.get(&at) {
                Some((parent, parent_from_at)) => {
                    root_from_at = *parent_from_at * root_from_at;
                    at = parent.clone();
                }
                None => break,
            }
        }
        (at, root_from_at)
    }

    /// `base_from_camera`, when both hang in one tree.
    fn lookup(&self, base: &str, camera: &str) -> Option<Se3> {
        let (rb, root_from_base) = self.to_root(base);
        let (rc, root_from_camera) = self.to_root(camera);
        (rb == rc).then(|| root_from_base.inverse() * root_from_camera)
    }
}

fn ros_err(e: tagnav_ros::RosError) -> ScenarioError {
    ScenarioError::Invalid(e.to_string())
}

/// Runs the node (module docs) until `config`'s stop rule, or for ever.
pub fn run(config: LiveConfig) -> Result<LiveSummary, ScenarioError> {
    let started = Instant::now();
    let mut node = Node::new(config.node.clone()).map_err(ros_err)?;
    let t = &config.topics;
    let q = config.sensor_qos;
    let cameras = t.cameras();
    if !config.rig.is_empty() && config.rig.len() != cameras.len() {
        return Err(ScenarioError::Invalid(format!(
            "the rig has {} cameras, the topics {}",
            config.rig.len(),
            cameras.len()
        )));
    }
    let mut image_subs = Vec::new();
    let mut info_subs = Vec::new();
    for (image, info) in &cameras {
        image_subs.push(if t.compressed {
            ImageSub::Compressed(node.subscribe(image, q).map_err(ros_err)?)
        } else {
            ImageSub::Raw(node.subscribe(image, q).map_err(ros_err)?)
        });
        info_subs.push(node.subscribe(info, q).map_err(ros_err)?);
    }
    let subs = Subscriptions {
        image: image_subs,
        camera_info: info_subs,
        odometry: match &t.odometry {
            Some(o) if t.joint_states => {
                Some(OdomSub::Joints(node.subscribe(o, q).map_err(ros_err)?))
            }
            Some(o) => Some(OdomSub::Odometry(node.subscribe(o, q).map_err(ros_err)?)),
            None => None,
        },
        tf_static: node
            .subscribe(&t.tf_static, QosProfile::Latched)
            .map_err(ros_err)?,
        initial_pose: node
            .subscribe(&t.initial_pose, QosProfile::Default)
            .map_err(ros_err)?,
        max_pixels: tagnav_vision::DetectorConfig::default().max_pixels,
    };
    let names = SourceTopics {
        image: cameras
            .iter()
            .map(|c| node.resolve(&c.0))
            .collect::<Result<_, _>>()
            .map_err(ros_err)?,
        camera_info: cameras
            .iter()
            .map(|c| node.resolve(&c.1))
            .collect::<Result<_, _>>()
            .map_err(ros_err)?,
        odometry: t
            .odometry
            .as_deref()
            .map(|o| node.resolve(o))
            .transpose()
            .map_err(ros_err)?,
        initial_pose: node.resolve(&t.initial_pose).map_err(ros_err)?,
        tf_static: node.resolve(&t.tf_static).map_err(ros_err)?,
        map_frame: config.map_frame.clone(),
    };
    let pubs = LivePublications {
        pose: node
            .publish(&t.pose, QosProfile::Default)
            .map_err(ros_err)?,
        tf: node
            .publish(&t.tf, QosProfile::Reliable { depth: 100 })
            .map_err(ros_err)?,
        detections: node
            .publish(&t.detections, QosProfile::Default)
            .map_err(ros_err)?,
        tag_map: node
            .publish(&t.tag_map, QosProfile::Latched)
            .map_err(ros_err)?,
    };
    let diagnostics = node
        .publish(&t.diagnostics, QosProfile::Default)
        .map_err(ros_err)?;
    node.announce(&config.node_name, config.distro)
        .map_err(ros_err)?;
    eprintln!(
        "tagnav ros: domain {}, listening on {} ({}), {}, {}{}; publishing {}, {}, {}",
        config.node.domain,
        names.image.join(", "),
        if t.compressed {
            "CompressedImage"
        } else {
            "Image"
        },
        names.camera_info.join(", "),
        names.odometry.as_deref().unwrap_or("no odometry"),
        if t.joint_states { " (JointState)" } else { "" },
        pubs.pose.topic(),
        pubs.tf.topic(),
        pubs.detections.topic(),
    );

    let inbox = Arc::new(Inbox::new(config.max_queued_frames));
    let stop = Arc::new(AtomicBool::new(false));
    let rx = {
        let (inbox, stop) = (inbox.clone(), stop.clone());
        std::thread::Builder::new()
            .name("tagnav-ros-rx".into())
            .spawn(move || receive(subs, inbox, stop))
            .map_err(|e| {
                ScenarioError::Invalid(format!("cannot start the receiving thread: {e}"))
            })?
    };
    let stats = Rc::new(RefCell::new(LiveStats::default()));
    let stop_rule = StopRule {
        deadline: config
            .duration_s
            .map(|s| started + Duration::from_secs_f64(s.max(0.0))),
        idle: config
            .idle_exit_s
            .map(|s| Duration::from_secs_f64(s.max(0.0))),
    };
    let result = (|| -> Result<(), ScenarioError> {
        let Some(setup) = wait_for_setup(&config, &names, &inbox, &stats, stop_rule)? else {
            return Ok(());
        };
        let (setup, camera_frames, backlog) = setup;
        stats.borrow_mut().camera_frames = camera_frames.clone();
        let frames = LiveFrames {
            map: config.map_frame.clone(),
            odom: config.odom_frame(),
            base: config.base_frame(),
            cameras: camera_frames,
        };
        let mut publisher =
            LivePublisher::new(pubs, frames, stats.clone(), t.joint_states, &setup.map, 0.0)
                .map_err(ros_err)?;
        let mut source = LiveSource::new(
            inbox.clone(),
            stats.clone(),
            names.clone(),
            std::iter::once(setup.camera)
                .chain(setup.more_cameras.iter().map(|c| c.0))
                .collect(),
            setup.robot,
            stop_rule,
            Some(diagnostics),
        );
        source.queue_first(backlog);
        let spill = std::env::temp_dir().join(format!("tagnav-ros-{}", std::process::id()));
        eprintln!("tagnav ros: calibration and camera mount known: localizing");
        loop {
            let run = localize_spilling(
                &setup,
                &mut source,
                Some(&mut publisher),
                Some(&spill),
                |_| {},
            );
            if let Err(e) = run {
                warn(&stats, &format!("the filters stopped: {e}: they restart"));
            }
            if source.stopped() {
                break;
            }
            stats.borrow_mut().restarts += 1;
            source.begin_run();
        }
        let _ = std::fs::remove_dir_all(&spill);
        Ok(())
    })();
    stop.store(true, Ordering::Relaxed);
    inbox.close();
    match rx.join() {
        Ok(Err(e)) => warn(&stats, &e.to_string()),
        Err(_) => warn(&stats, "the receiving thread stopped"),
        Ok(Ok(())) => {}
    }
    result?;
    let s = stats.borrow();
    let lat = s.latency_percentiles();
    Ok(LiveSummary {
        frames_received: s.frames_received + s.frames_before_setup,
        frames_processed: s.frames_processed,
        frames_dropped: inbox.dropped() + s.frames_before_setup,
        odometry_readings: s.odometry_readings,
        poses_published: s.poses_published,
        restarts: s.restarts,
        initial_poses: s.initial_poses,
        warnings: s.warnings,
        latency_median_ms: lat.map(|l| l.0),
        latency_p99_ms: lat.map(|l| l.1),
        latency_max_ms: lat.map(|l| l.2),
        last_pose: s.last_pose.map(|(t, p)| [t, p.x, p.y, p.theta]),
    })
}

/// The setup once known: the recording setup, each camera's frame id, the messages that
/// came meanwhile.
type Setup = (RecordingSetup, Vec<String>, Vec<Inbound>);

/// What is known of one camera while the node waits.
#[derive(Default, Clone)]
struct CameraState {
    calibration: Option<CameraModel>,
    frame: Option<String>,
}

/// Waits for every camera's calibration and mount (module docs): the setup and the
/// cameras' frame ids, or `None` if the node was told to stop first.
fn wait_for_setup(
    config: &LiveConfig,
    names: &SourceTopics,
    inbox: &Inbox,
    stats: &Rc<RefCell<LiveStats>>,
    stop: StopRule,
) -> Result<Option<Setup>, ScenarioError> {
    let started = Instant::now();
    let n = names.image.len();
    let mut backlog: std::collections::VecDeque<Inbound> = std::collections::VecDeque::new();
    let mut cams = vec![CameraState::default(); n];
    if let Some(c) = config.camera {
        cams[0].calibration = Some(c);
    }
    for (k, (c, _)) in config.rig.iter().enumerate() {
        if let Some(s) = cams.get_mut(k) {
            s.calibration = Some(*c);
        }
    }
    let mut tree = TfTree::default();
    let mut last_message: Option<Instant> = None;
    let mut warned_at = SETUP_FIRST_WARN_S - SETUP_WARN_S;
    let tf_static = names.tf_static.clone();
    let base = config.base_frame();
    loop {
        // camera k's mount: the rig's, the robot file's (the first camera), else /tf_static
        let mount = |k: usize, s: &CameraState| -> Option<Se3> {
            if let Some((_, m)) = config.rig.get(k) {
                return Some(*m);
            }
            if let (0, Some(r)) = (k, &config.robot) {
                return Some(r.base_from_camera);
            }
            s.frame.as_deref().and_then(|c| tree.lookup(&base, c))
        };
        let missing = cams
            .iter()
            .enumerate()
            .find(|(k, s)| s.calibration.is_none() || mount(*k, s).is_none())
            .map(|(k, _)| k);
        let Some(missing) = missing else {
            let frame_of = |k: usize, s: &CameraState| {
                s.frame.clone().unwrap_or_else(|| {
                    let suffix = if k == 0 {
                        String::new()
                    } else {
                        format!("_{k}")
                    };
                    format!(
                        "{}{}{suffix}",
                        config.frame_prefix,
                        crate::bags::CAMERA_FRAME
                    )
                })
            };
            let mut mounts = Vec::new();
            let mut calibrations = Vec::new();
            for (k, s) in cams.iter().enumerate() {
                if let (Some(c), Some(m)) = (s.calibration, mount(k, s)) {
                    calibrations.push(c);
                    mounts.push(m);
                }
            }
            let (Some(camera), Some(mount0)) = (calibrations.first(), mounts.first()) else {
                return Ok(None);
            };
            let robot = RobotConfig {
                base_from_camera: *mount0,
                ..config.robot.unwrap_or_else(RobotConfig::turtlebot2)
            };
            let frames = cams
                .iter()
                .enumerate()
                .map(|(k, s)| frame_of(k, s))
                .collect();
            return Ok(Some((
                RecordingSetup {
                    map: config.map.clone(),
                    camera: *camera,
                    robot,
                    truth: None,
                    more_cameras: calibrations
                        .iter()
                        .zip(&mounts)
                        .skip(1)
                        .map(|(c, m)| (*c, *m))
                        .collect(),
                },
                frames,
                backlog.into(),
            )));
        };
        let what = |k: usize| -> String {
            let s = &cams[k];
            if s.calibration.is_none() {
                format!("{}: no CameraInfo", names.camera_info[k])
            } else {
                format!(
                    "{tf_static}: no transform {base} -> {}",
                    s.frame
                        .as_deref()
                        .unwrap_or("(the camera's frame, not known yet)")
                )
            }
        };
        let hint = |k: usize| {
            if cams[k].calibration.is_none() {
                "--camera FILE or --rig FILE gives the calibration"
            } else {
                "--robot FILE or --rig FILE gives the mount"
            }
        };
        let now = Instant::now();
        if stop.deadline.is_some_and(|d| now >= d)
            || matches!((stop.idle, last_message), (Some(i), Some(l)) if now.duration_since(l) >= i)
        {
            warn(
                stats,
                &format!(
                    "{} came: nothing was localized ({})",
                    what(missing),
                    hint(missing)
                ),
            );
            return Ok(None);
        }
        let waited = started.elapsed().as_secs_f64();
        if waited - warned_at >= SETUP_WARN_S {
            warned_at = waited;
            let extra = if cams[missing].calibration.is_none() {
                "; the newest frames wait with it, older ones are dropped"
            } else {
                ""
            };
            warn(
                stats,
                &format!(
                    "{} after {waited:.0} s: waiting{extra} ({})",
                    what(missing),
                    hint(missing)
                ),
            );
        }
        let Some(m) = inbox.pop(Duration::from_millis(50)) else {
            continue;
        };
        last_message = Some(Instant::now());
        match m {
            Inbound::CameraInfo {
                camera: c,
                frame_id,
                index,
            } => {
                if let Some(s) = cams.get_mut(index) {
                    s.calibration.get_or_insert(c);
                    if !frame_id.is_empty() {
                        s.frame.get_or_insert(frame_id);
                    }
                }
            }
            Inbound::TfStatic(transforms) => {
                for (parent, child, parent_from_child) in transforms {
                    tree.parent_of.insert(child, (parent, parent_from_child));
                }
            }
            Inbound::Image {
                ref frame_id,
                camera,
                ..
            } => {
                if let (false, Some(s)) = (frame_id.is_empty(), cams.get_mut(camera)) {
                    s.frame
                        .get_or_insert(frame_id.trim_start_matches('/').to_string());
                }
                // the newest frames and odometry wait for the setup
                let frames = backlog
                    .iter()
                    .filter(|b| matches!(b, Inbound::Image { .. }))
                    .count();
                if frames >= config.max_queued_frames.max(1) * n {
                    if let Some(k) = backlog
                        .iter()
                        .position(|b| matches!(b, Inbound::Image { .. }))
                    {
                        backlog.remove(k);
                        stats.borrow_mut().frames_before_setup += 1;
                    }
                    // readings older than the oldest frame kept are of no use
                    while backlog
                        .front()
                        .is_some_and(|b| matches!(b, Inbound::Odometry { .. }))
                        && backlog.len() > MAX_SETUP_BACKLOG
                    {
                        backlog.pop_front();
                    }
                }
                backlog.push_back(m);
            }
            Inbound::Odometry { .. } | Inbound::InitialPose { .. } => {
                if backlog.len() >= MAX_SETUP_BACKLOG {
                    backlog.pop_front();
                }
                backlog.push_back(m);
            }
            Inbound::Warning(w) => warn(stats, &w),
        }
    }
}
