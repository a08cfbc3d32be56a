//! The live topics as a [`RecordingSource`]: the events the replay loop processes, in
//! the bag's processing order, with the checks a live robot needs.
//!
//! ## Faults, each a warning naming the topic, none a crash
//! - **Calibration late or never**: before the first `CameraInfo` the node cannot start
//!   (see [`super::node`]); later calibrations of another size are refused with a warning
//!   (frames of another size are skipped by the replay loop, as in a bag).
//! - **A camera that stops**: after [`SILENCE_S`] without an image, a warning; the filter
//!   dead-reckons on odometry meanwhile, and the diagnostics' `last_fix_age_s` grows. When
//!   images come again, a warning says how long they were missing, and they are fused as
//!   before (a frame too far past the odometry is bridged by the loop's gap handling).
//!   The same for the odometry.
//! - **Odometry that jumps** (a driver restarted, an encoder reset): a reading implying a
//!   speed over [`JUMP_SPEED_M_S`] (and a step over [`JUMP_MIN_M`]) or a turn rate over
//!   [`JUMP_YAW_RATE`] is taken as a reset: the jump is removed (an offset re-bases every
//!   later reading, so the filter sees no motion over it), and `map -> odom` absorbs it.
//! - **A clock that goes back** (a bag replayed again with sim time): odometry stamped
//!   more than [`CLOCK_BACK_S`] before the last reading (or, without odometry, a frame
//!   that far before the last frame) ends the current run of the loop; the node starts a
//!   new one (new filters, global initialization) with that reading first. Smaller steps
//!   back are skipped with a warning, as in a bag.

use super::inbox::{Inbound, Inbox};
use std::cell::RefCell;
use std::collections::{HashMap, VecDeque};
use std::rc::Rc;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{CameraModel, Odometry, OdometryReading, RobotConfig, Se2};
use tagnav_io::ros::msg::{Header, Time};
use tagnav_io::{
    ArrivalOrder, CameraFrame, ImageSource, IoError, PosePrior, RecordingInfo, RecordingSource,
    SensorEvent,
};
use tagnav_ros::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue, OK, WARN};
use tagnav_ros::Publication;

/// A topic silent this long (s of wall time) gets a warning.
pub const SILENCE_S: f64 = 1.0;
/// Odometry implying more than this speed (m/s) between two readings has jumped: faster
/// than any ground robot tagnav serves.
pub const JUMP_SPEED_M_S: f64 = 5.0;
/// ... and moved more than this (m): a small step at a high rate is noise, not a jump.
pub const JUMP_MIN_M: f64 = 0.2;
/// Odometry implying more than this turn rate (rad/s) has jumped.
pub const JUMP_YAW_RATE: f64 = 10.0;
/// A clock going back more than this (s) restarts the filters; less is a reading out of
/// order, skipped.
pub const CLOCK_BACK_S: f64 = 0.5;
/// Latencies kept for the median and 99th percentile (the last ones).
pub const LATENCY_WINDOW: usize = 4096;
/// Diagnostics are published this often (s of wall time).
pub const DIAGNOSTICS_PERIOD_S: f64 = 1.0;
/// Robot odometry poses kept for `map -> odom` (about 20 s at 100 Hz).
const ODOM_HISTORY: usize = 2000;
/// Warnings printed word for word (later ones only every 100th).
const PRINTED_WARNINGS: usize = 200;

/// What the source and the publisher share (one thread).
#[derive(Debug, Default)]
pub struct LiveStats {
    /// Images taken from the wire.
    pub frames_received: usize,
    /// Frames fused.
    pub frames_processed: usize,
    /// Frames dropped before the filters were ready (no calibration or mount yet).
    pub frames_before_setup: usize,
    /// Odometry readings used.
    pub odometry_readings: usize,
    /// Runs of the loop started again (clock went back, a filter error).
    pub restarts: usize,
    /// Warnings given.
    pub warnings: usize,
    /// Poses published.
    pub poses_published: usize,
    /// Initial poses taken (`/initialpose`).
    pub initial_poses: usize,
    /// The last estimate published: stamp and `map_from_base`.
    pub last_pose: Option<(f64, Se2)>,
    /// When the last measurement was fused (wall time).
    pub last_fix: Option<Instant>,
    /// Arrival-to-publication latencies of the last frames (ms).
    pub latencies_ms: VecDeque<f64>,
    /// Each camera's frame id (the latest its images or calibration named).
    pub(crate) camera_frames: Vec<String>,
    /// When each waiting frame was taken from the wire, by camera and stamp (ns).
    pub(crate) taken: HashMap<(usize, i64), Instant>,
    /// The robot's own `odom_from_base`, by stamp (Odometry input).
    pub(crate) odom_poses: VecDeque<(f64, Se2)>,
}

impl LiveStats {
    /// Median and 99th percentile of the kept latencies (ms), nearest rank.
    pub fn latency_percentiles(&self) -> Option<(f64, f64, f64)> {
        let mut v: Vec<f64> = self.latencies_ms.iter().copied().collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let rank = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some((rank(0.5), rank(0.99), v[v.len() - 1]))
    }

    /// Records one frame's latency.
    pub(crate) fn add_latency(&mut self, ms: f64) {
        if self.latencies_ms.len() == LATENCY_WINDOW {
            self.latencies_ms.pop_front();
        }
        self.latencies_ms.push_back(ms);
    }

    /// The robot's `odom_from_base` at `t`, interpolated between the readings around it
    /// (the nearest one outside their span).
    pub(crate) fn odom_pose_at(&self, t: f64) -> Option<Se2> {
        let k = self.odom_poses.partition_point(|(s, _)| *s < t);
        let after = self.odom_poses.get(k);
        let before = k.checked_sub(1).and_then(|i| self.odom_poses.get(i));
        match (before, after) {
            (Some((t0, p0)), Some((t1, p1))) if t1 > t0 => {
                let a = (t - t0) / (t1 - t0);
                Some(Se2::new(
                    p0.x + a * (p1.x - p0.x),
                    p0.y + a * (p1.y - p0.y),
                    p0.theta + a * wrap_angle(p1.theta - p0.theta),
                ))
            }
            (_, Some((_, p))) | (Some((_, p)), None) => Some(*p),
            (None, None) => None,
        }
    }
}

/// Prints a warning (capped) and counts it.
pub(crate) fn warn(stats: &RefCell<LiveStats>, message: &str) {
    let n = {
        let Ok(mut s) = stats.try_borrow_mut() else {
            return;
        };
        s.warnings += 1;
        s.warnings
    };
    if n <= PRINTED_WARNINGS || n % 100 == 0 {
        eprintln!("warning: {message}");
    }
}

/// The nanoseconds of a stamp, as a key.
pub(crate) fn stamp_key(t: f64) -> i64 {
    (t * 1e9).round() as i64
}

/// The topic names warnings use.
#[derive(Debug, Clone)]
pub struct SourceTopics {
    /// Images, one topic per camera.
    pub image: Vec<String>,
    /// Calibration.
    pub camera_info: Vec<String>,
    /// Odometry, if any.
    pub odometry: Option<String>,
    /// Poses to start from (`/initialpose`).
    pub initial_pose: String,
    /// Static transforms.
    pub tf_static: String,
    /// The frame those poses must be in (the map's).
    pub map_frame: String,
}

/// When the node stops by itself.
#[derive(Debug, Clone, Copy, Default)]
pub struct StopRule {
    /// After this much wall time from the start.
    pub deadline: Option<Instant>,
    /// After this long without any message, once one came.
    pub idle: Option<Duration>,
}

/// The re-basing of odometry readings after jumps.
#[derive(Debug, Clone, Copy)]
struct Rebase {
    /// `forwarded = pose_offset * raw` for poses.
    pose_offset: Se2,
    /// `forwarded = raw - angle_offset` for wheel angles.
    angle_offset: (f64, f64),
    /// The last raw reading.
    last: Option<(f64, OdometryReading)>,
}

impl Default for Rebase {
    fn default() -> Self {
        Rebase {
            pose_offset: Se2::identity(),
            angle_offset: (0.0, 0.0),
            last: None,
        }
    }
}

impl Rebase {
    /// The reading to forward, and a description of the jump if `raw` jumped.
    fn apply(
        &mut self,
        stamp: f64,
        raw: OdometryReading,
        wheel_radius: f64,
    ) -> (OdometryReading, Option<String>) {
        let mut jump = None;
        if let Some((t0, prev)) = self.last {
            let dt = (stamp - t0).max(1e-6);
            match (prev, raw) {
                (OdometryReading::Pose(p0), OdometryReading::Pose(p1)) => {
                    let d = p0.inverse() * p1;
                    let dist = d.x.hypot(d.y);
                    let turn = d.theta.abs();
                    if (dist > JUMP_MIN_M && dist / dt > JUMP_SPEED_M_S)
                        || turn / dt > JUMP_YAW_RATE
                    {
                        // forwarded(p1) = forwarded(p0): no motion over the jump
                        self.pose_offset = self.pose_offset * p0 * p1.inverse();
                        jump = Some(format!(
                            "{dist:.3} m and {:.1} deg in {dt:.3} s",
                            turn.to_degrees()
                        ));
                    }
                }
                (
                    OdometryReading::WheelAngles {
                        left: l0,
                        right: r0,
                    },
                    OdometryReading::WheelAngles {
                        left: l1,
                        right: r1,
                    },
                ) => {
                    let dist = (l1 - l0).abs().max((r1 - r0).abs()) * wheel_radius;
                    if dist > JUMP_MIN_M && dist / dt > JUMP_SPEED_M_S {
                        self.angle_offset.0 += l1 - l0;
                        self.angle_offset.1 += r1 - r0;
                        jump = Some(format!("a wheel turned {dist:.3} m in {dt:.3} s"));
                    }
                }
                _ => {}
            }
        }
        self.last = Some((stamp, raw));
        let out = match raw {
            OdometryReading::Pose(p) => OdometryReading::Pose(self.pose_offset * p),
            OdometryReading::WheelAngles { left, right } => OdometryReading::WheelAngles {
                left: left - self.angle_offset.0,
                right: right - self.angle_offset.1,
            },
            other => other,
        };
        (out, jump)
    }
}

/// The live topics as events (module docs).
pub struct LiveSource {
    inbox: Arc<Inbox>,
    stats: Rc<RefCell<LiveStats>>,
    topics: SourceTopics,
    /// Every camera's calibration, in the topics' order.
    cameras: Vec<CameraModel>,
    robot: RobotConfig,
    stop: StopRule,
    diagnostics: Option<Publication<DiagnosticArray>>,
    order: ArrivalOrder,
    rebase: Rebase,
    last_odometry: Option<f64>,
    last_frame: Option<f64>,
    /// The reading (or frame) that starts the next run after the clock went back.
    held: Option<Inbound>,
    /// Messages to take before the inbox's (those that came during the setup).
    first: VecDeque<Inbound>,
    restart: bool,
    stopped: bool,
    last_message: Option<Instant>,
    last_image: Option<Instant>,
    last_odometry_wall: Option<Instant>,
    image_silent: bool,
    odometry_silent: bool,
    last_diagnostics: Instant,
    calibration_warned: bool,
}

impl LiveSource {
    /// A source on `inbox` for a node set up with `camera` and `robot`.
    pub(crate) fn new(
        inbox: Arc<Inbox>,
        stats: Rc<RefCell<LiveStats>>,
        topics: SourceTopics,
        cameras: Vec<CameraModel>,
        robot: RobotConfig,
        stop: StopRule,
        diagnostics: Option<Publication<DiagnosticArray>>,
    ) -> LiveSource {
        LiveSource {
            inbox,
            stats,
            topics,
            cameras,
            robot,
            stop,
            diagnostics,
            order: ArrivalOrder::default(),
            rebase: Rebase::default(),
            last_odometry: None,
            last_frame: None,
            held: None,
            first: VecDeque::new(),
            restart: false,
            stopped: false,
            last_message: None,
            last_image: None,
            last_odometry_wall: None,
            image_silent: false,
            odometry_silent: false,
            last_diagnostics: Instant::now(),
            calibration_warned: false,
        }
    }

    /// Messages to take before the inbox's.
    pub(crate) fn queue_first(&mut self, messages: Vec<Inbound>) {
        self.first.extend(messages);
    }

    /// Whether the stream ended because the node is to stop (else: a restart).
    pub fn stopped(&self) -> bool {
        self.stopped
    }

    /// Gets ready for a new run of the loop (after the clock went back or an error).
    pub fn begin_run(&mut self) {
        self.order = ArrivalOrder::default();
        self.rebase = Rebase::default();
        self.last_odometry = None;
        self.last_frame = None;
        self.restart = false;
        if let Ok(mut s) = self.stats.try_borrow_mut() {
            s.taken.clear();
            s.odom_poses.clear();
        }
    }

    fn warn(&self, message: &str) {
        warn(&self.stats, message);
    }

    /// Stops, restarts, watchdogs and diagnostics, between messages.
    fn tick(&mut self) {
        let now = Instant::now();
        if self.stop.deadline.is_some_and(|d| now >= d) {
            self.stopped = true;
        }
        if let (Some(idle), Some(last)) = (self.stop.idle, self.last_message) {
            if now.duration_since(last) >= idle {
                self.stopped = true;
            }
        }
        let silent =
            |t: Option<Instant>| t.is_some_and(|t| now.duration_since(t).as_secs_f64() > SILENCE_S);
        if silent(self.last_image) && !self.image_silent {
            self.image_silent = true;
            self.warn(&format!(
                "{}: no image for {SILENCE_S} s (last stamped {:.3} s): dead reckoning on odometry until images come again",
                self.topics.image.join(", "),
                self.last_frame.unwrap_or(f64::NAN)
            ));
        }
        if let Some(topic) = &self.topics.odometry {
            if silent(self.last_odometry_wall) && !self.odometry_silent {
                self.odometry_silent = true;
                self.warn(&format!(
                    "{topic}: no odometry for {SILENCE_S} s (last stamped {:.3} s): frames are localized with tags alone",
                    self.last_odometry.unwrap_or(f64::NAN)
                ));
            }
        }
        if now.duration_since(self.last_diagnostics).as_secs_f64() >= DIAGNOSTICS_PERIOD_S {
            self.last_diagnostics = now;
            self.publish_diagnostics(now);
        }
    }

    fn publish_diagnostics(&self, now: Instant) {
        let Some(p) = &self.diagnostics else {
            return;
        };
        let Ok(s) = self.stats.try_borrow() else {
            return;
        };
        let fix_age = s.last_fix.map(|t| now.duration_since(t).as_secs_f64());
        let (median, p99, _) = s
            .latency_percentiles()
            .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        let dropped = self.inbox.dropped();
        let (level, message) = match fix_age {
            None => (WARN, "no fix yet".to_string()),
            Some(a) if a > 5.0 => (WARN, format!("no fix for {a:.1} s")),
            Some(_) if self.image_silent => {
                (WARN, format!("{}: no images", self.topics.image.join(", ")))
            }
            Some(_) => (OK, "localized".to_string()),
        };
        let kv = |key: &str, value: String| KeyValue {
            key: key.to_string(),
            value,
        };
        let ms = |v: f64| {
            if v.is_finite() {
                format!("{v:.1}")
            } else {
                "none".into()
            }
        };
        let t = self.last_odometry.or(self.last_frame).unwrap_or(0.0);
        let msg = DiagnosticArray {
            header: Header::new(Time::from_seconds(t).unwrap_or_default(), ""),
            status: vec![DiagnosticStatus {
                level,
                name: "tagnav: localization".into(),
                message,
                hardware_id: String::new(),
                values: vec![
                    kv("frames_received", s.frames_received.to_string()),
                    kv("frames_processed", s.frames_processed.to_string()),
                    kv(
                        "frames_dropped",
                        (dropped + s.frames_before_setup).to_string(),
                    ),
                    kv("latency_median_ms", ms(median)),
                    kv("latency_p99_ms", ms(p99)),
                    kv(
                        "last_fix_age_s",
                        fix_age.map_or("none".into(), |a| format!("{a:.2}")),
                    ),
                    kv("odometry_readings", s.odometry_readings.to_string()),
                    kv("restarts", s.restarts.to_string()),
                    kv("warnings", s.warnings.to_string()),
                ],
            }],
        };
        drop(s);
        if let Err(e) = p.send(&msg) {
            self.warn(&e.to_string());
        }
    }

    /// A pose to set the filters to (module docs): in the map frame (or no frame), with a
    /// positive-definite covariance; it takes effect at the newest sensor stamp received
    /// (the robot is there now; a user's click carries the wall clock, which the sensors'
    /// clock need not share), in the processing order.
    fn initial_pose(
        &mut self,
        stamp: f64,
        frame_id: &str,
        map_from_base: Se2,
        covariance: nalgebra::Matrix3<f64>,
    ) {
        let topic = self.topics.initial_pose.clone();
        if !frame_id.is_empty() && frame_id != self.topics.map_frame {
            self.warn(&format!(
                "{topic}: pose in frame {frame_id:?}, not the map frame {:?}: ignored",
                self.topics.map_frame
            ));
            return;
        }
        let cov = covariance.symmetric_part();
        if !cov.iter().all(|v| v.is_finite()) || cov.cholesky().is_none() {
            self.warn(&format!(
                "{topic}: the (x, y, yaw) covariance is not positive definite (diagonal {:.3e}, {:.3e}, {:.3e}): pose ignored",
                cov[(0, 0)],
                cov[(1, 1)],
                cov[(2, 2)]
            ));
            return;
        }
        let at = self.last_odometry.or(self.last_frame).unwrap_or(stamp);
        eprintln!(
            "tagnav ros: {topic}: filters set to x {:.3} m, y {:.3} m, yaw {:.1} deg (sd {:.3} m, {:.3} m, {:.1} deg) at {at:.3} s",
            map_from_base.x,
            map_from_base.y,
            map_from_base.theta.to_degrees(),
            cov[(0, 0)].sqrt(),
            cov[(1, 1)].sqrt(),
            cov[(2, 2)].sqrt().to_degrees()
        );
        if let Ok(mut s) = self.stats.try_borrow_mut() {
            s.initial_poses += 1;
        }
        let arrival = self.last_odometry.map_or(at, |t| at.max(t + 1e-9));
        self.order.push_frame(
            SensorEvent::Prior(PosePrior {
                stamp: at,
                map_from_base,
                covariance: cov,
            }),
            arrival,
        );
    }

    /// Camera `k`'s frame id, as its messages name it (for the detections' header).
    fn name_frame(&self, k: usize, frame_id: &str) {
        let frame_id = frame_id.trim_start_matches('/');
        if frame_id.is_empty() {
            return;
        }
        if let Ok(mut s) = self.stats.try_borrow_mut() {
            if let Some(f) = s.camera_frames.get_mut(k) {
                if f != frame_id {
                    *f = frame_id.to_string();
                }
            }
        }
    }

    /// Handles one message; `false` when the run must end (the clock went back).
    fn take(&mut self, m: Inbound) -> bool {
        let now = Instant::now();
        self.last_message = Some(now);
        match m {
            Inbound::Image {
                stamp,
                image,
                taken,
                camera,
                frame_id,
            } => {
                self.name_frame(camera, &frame_id);
                if self.topics.odometry.is_none()
                    && self.last_frame.is_some_and(|t| stamp < t - CLOCK_BACK_S)
                {
                    self.warn(&format!(
                        "{}: clock went back from {:.3} s to {stamp:.3} s: the filters restart",
                        self.topics.image.get(camera).map_or("", |s| s.as_str()),
                        self.last_frame.unwrap_or(stamp)
                    ));
                    self.held = Some(Inbound::Image {
                        stamp,
                        frame_id: String::new(),
                        image,
                        taken,
                        camera,
                    });
                    return false;
                }
                if self.image_silent {
                    self.image_silent = false;
                    let gap = self
                        .last_image
                        .map_or(0.0, |t| now.duration_since(t).as_secs_f64());
                    self.warn(&format!(
                        "{}: images again after {gap:.1} s",
                        self.topics.image.get(camera).map_or("", |s| s.as_str())
                    ));
                }
                self.last_image = Some(now);
                self.last_frame = Some(stamp);
                if let Ok(mut s) = self.stats.try_borrow_mut() {
                    s.frames_received += 1;
                    s.taken.insert((camera, stamp_key(stamp)), taken);
                    if s.taken.len() > 64 {
                        s.taken
                            .retain(|_, t| now.duration_since(*t).as_secs_f64() < 5.0);
                    }
                }
                // arrival on the odometry's clock: after the last reading received
                let arrival = self.last_odometry.map_or(stamp, |t| stamp.max(t + 1e-9));
                self.order.push_frame(
                    SensorEvent::Frame(CameraFrame {
                        stamp,
                        arrival,
                        image: ImageSource::Gray(image),
                        camera,
                    }),
                    arrival,
                );
            }
            Inbound::Odometry { stamp, reading } => {
                let topic = self.topics.odometry.clone().unwrap_or_default();
                if let Some(last) = self.last_odometry {
                    if stamp < last - CLOCK_BACK_S {
                        self.warn(&format!(
                            "{topic}: clock went back from {last:.3} s to {stamp:.3} s: the filters restart"
                        ));
                        self.held = Some(Inbound::Odometry { stamp, reading });
                        return false;
                    }
                    if stamp <= last {
                        self.warn(&format!(
                            "{topic}: reading stamped {stamp:.6} s, not after the previous one's {last:.6} s: skipped"
                        ));
                        return true;
                    }
                }
                if self.odometry_silent {
                    self.odometry_silent = false;
                    let gap = self
                        .last_odometry_wall
                        .map_or(0.0, |t| now.duration_since(t).as_secs_f64());
                    self.warn(&format!("{topic}: odometry again after {gap:.1} s"));
                }
                self.last_odometry_wall = Some(now);
                let (forwarded, jump) = self.rebase.apply(stamp, reading, self.robot.wheel_radius);
                if let Some(j) = jump {
                    self.warn(&format!(
                        "{topic}: odometry jumped at {stamp:.3} s ({j}): taken as a reset, the jump is removed"
                    ));
                }
                self.last_odometry = Some(stamp);
                if let Ok(mut s) = self.stats.try_borrow_mut() {
                    s.odometry_readings += 1;
                    if let OdometryReading::Pose(p) = reading {
                        if s.odom_poses.len() == ODOM_HISTORY {
                            s.odom_poses.pop_front();
                        }
                        s.odom_poses.push_back((stamp, p));
                    }
                }
                self.order.push_odometry(
                    Odometry {
                        stamp,
                        reading: forwarded,
                    },
                    stamp,
                );
            }
            Inbound::CameraInfo {
                camera,
                index,
                frame_id,
            } => {
                self.name_frame(index, &frame_id);
                let Some(known) = self.cameras.get(index).copied() else {
                    return true;
                };
                if (camera.width, camera.height) != (known.width, known.height)
                    && !self.calibration_warned
                {
                    self.calibration_warned = true;
                    self.warn(&format!(
                        "{}: calibration for {}x{} images, the node runs with {}x{}: ignored (restart the node to change cameras)",
                        self.topics.camera_info.get(index).map_or("", |s| s.as_str()), camera.width, camera.height, known.width, known.height
                    ));
                }
            }
            Inbound::InitialPose {
                stamp,
                frame_id,
                map_from_base,
                covariance,
            } => self.initial_pose(stamp, &frame_id, map_from_base, covariance),
            Inbound::TfStatic(_) => {}
            Inbound::Warning(w) => self.warn(&w),
        }
        true
    }
}

impl RecordingSource for LiveSource {
    fn next_event(&mut self) -> Option<Result<SensorEvent, IoError>> {
        if let Some(m) = self.held.take() {
            let _ = self.take(m);
        }
        loop {
            if let Some(e) = self.order.pop() {
                return Some(Ok(e));
            }
            if self.restart || self.stopped {
                return None;
            }
            self.tick();
            if self.stopped {
                self.order.finish();
                continue;
            }
            let next = match self.first.pop_front() {
                Some(m) => Some(m),
                None => self.inbox.pop(Duration::from_millis(20)),
            };
            if let Some(m) = next {
                if !self.take(m) {
                    self.restart = true;
                    self.order.finish();
                }
            }
        }
    }

    fn describe(&self) -> RecordingInfo {
        RecordingInfo {
            name: "live".to_string(),
            frames: None,
            odometry: None,
        }
    }

    fn odometry_source(&self) -> String {
        self.topics
            .odometry
            .clone()
            .unwrap_or_else(|| "odometry".into())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;

    fn pose(r: OdometryReading) -> Se2 {
        match r {
            OdometryReading::Pose(p) => p,
            _ => panic!("not a pose"),
        }
    }

    #[test]
    fn an_odometry_reset_is_removed_and_later_motion_kept() {
        let mut r = Rebase::default();
        let p = |x: f64| OdometryReading::Pose(Se2::new(x, 0.0, 0.0));
        assert!(r.apply(0.00, p(1.00), 0.035).1.is_none());
        assert!(r.apply(0.01, p(1.01), 0.035).1.is_none());
        // the driver restarts at the origin
        let (out, jump) = r.apply(0.02, p(0.0), 0.035);
        assert!(jump.is_some());
        assert!((pose(out).x - 1.01).abs() < 1e-12);
        // motion after the reset is forwarded as it is
        let (out, jump) = r.apply(0.03, p(0.01), 0.035);
        assert!(jump.is_none());
        assert!((pose(out).x - 1.02).abs() < 1e-12);
    }

    #[test]
    fn fast_but_plausible_motion_is_no_jump() {
        let mut r = Rebase::default();
        let w = |a: f64| OdometryReading::WheelAngles { left: a, right: a };
        r.apply(0.0, w(0.0), 0.035);
        // 2 m/s for 0.1 s
        assert!(r.apply(0.1, w(0.2 / 0.035), 0.035).1.is_none());
        // an encoder reset: 100 rad in 0.01 s
        let (out, jump) = r.apply(0.11, w(100.0), 0.035);
        assert!(jump.is_some());
        match out {
            OdometryReading::WheelAngles { left, .. } => assert!((left - 0.2 / 0.035).abs() < 1e-9),
            _ => panic!(),
        }
    }

    #[test]
    fn odometry_poses_interpolate_and_latencies_rank() {
        let mut s = LiveStats::default();
        s.odom_poses.push_back((1.0, Se2::new(0.0, 0.0, 0.0)));
        s.odom_poses.push_back((2.0, Se2::new(1.0, 2.0, 0.5)));
        let p = s.odom_pose_at(1.5).unwrap();
        assert!(
            (p.x - 0.5).abs() < 1e-12
                && (p.y - 1.0).abs() < 1e-12
                && (p.theta - 0.25).abs() < 1e-12
        );
        assert_eq!(s.odom_pose_at(3.0).unwrap().x, 1.0);
        assert_eq!(s.odom_pose_at(0.0).unwrap().x, 0.0);
        for ms in 1..=100 {
            s.add_latency(ms as f64);
        }
        assert_eq!(s.latency_percentiles(), Some((50.0, 99.0, 100.0)));
    }
}
