//! What the node publishes, as the run goes: a [`RunObserver`] of the replay loop.
//!
//! | when | topic | type | what |
//! | --- | --- | --- | --- |
//! | each frame | `tagnav/detections` | `apriltag_msgs/msg/AprilTagDetectionArray` | the tags seen, in the camera's frame |
//! | each frame fused | `tagnav/pose` | `geometry_msgs/msg/PoseWithCovarianceStamped` | the filter's `map_from_base`, its 3x3 (x, y, yaw) covariance in the 6x6 (z, roll, pitch fixed at 1e-9) |
//! | each frame fused, each odometry step | `/tf` | `tf2_msgs/msg/TFMessage` | `map -> odom` (and `odom -> base_link` when tagnav integrates the wheels) |
//! | an `initialpose` taken | `tagnav/pose`, `/tf` | as above | the filter set to that pose |
//! | at the start | `tagnav/tag_map` | `visualization_msgs/msg/MarkerArray` (transient local) | the tags of the map |
//!
//! The estimate is the `tagnav` method's (the comparison's second method; the thesis's
//! method runs beside it, as in `localize`, and is not published).

use super::source::{stamp_key, warn, LiveStats};
use crate::bags::channels::header;
use crate::bags::markers::tag_map_markers;
use crate::bags::results::planar_covariance;
use crate::pipeline::{Estimator, FrameResult, RunObserver, METHODS};
use std::cell::RefCell;
use std::rc::Rc;
use std::time::Instant;
use tagnav_core::{Belief, GrayImage, LocalizationStatus, Se2, TagMap};
use tagnav_estimation::ekf::UpdateOutcome;
use tagnav_io::ros::convert::{detection_to_ros, se2_to_pose, se3_to_transform};
use tagnav_io::ros::msg::{
    AprilTagDetectionArray, MarkerArray, PoseWithCovariance, PoseWithCovarianceStamped, TFMessage,
    TransformStamped,
};
use tagnav_io::{IoError, PosePrior};
use tagnav_ros::{Publication, RosError};

/// The frame names the node publishes in.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveFrames {
    /// The map (`map`).
    pub map: String,
    /// The odometry's frame (`odom`).
    pub odom: String,
    /// The robot's base (`base_link`).
    pub base: String,
    /// Each camera's optical frame (from its calibration's header), in the topics' order.
    pub cameras: Vec<String>,
}

/// The node's writers.
pub struct LivePublications {
    /// The estimate.
    pub pose: Publication<PoseWithCovarianceStamped>,
    /// `/tf`.
    pub tf: Publication<TFMessage>,
    /// The detections.
    pub detections: Publication<AprilTagDetectionArray>,
    /// The tag map (latched).
    pub tag_map: Publication<MarkerArray>,
}

/// Publishes the run as it goes (module docs).
pub struct LivePublisher {
    pubs: LivePublications,
    frames: LiveFrames,
    stats: Rc<RefCell<LiveStats>>,
    /// tagnav integrates the wheels (JointState): it publishes `odom -> base_link` too.
    own_odometry: bool,
}

/// Index of the published method among the estimator's.
fn published_method(estimator: &Estimator) -> usize {
    if estimator.method_count() == 1 {
        0
    } else {
        METHODS.iter().position(|m| *m == "tagnav").unwrap_or(0)
    }
}

impl LivePublisher {
    /// A publisher on `pubs`; the tag map is sent at once (latched).
    pub(crate) fn new(
        pubs: LivePublications,
        frames: LiveFrames,
        stats: Rc<RefCell<LiveStats>>,
        own_odometry: bool,
        map: &TagMap,
        t: f64,
    ) -> Result<LivePublisher, RosError> {
        let mut markers = tag_map_markers(map, t);
        for m in &mut markers.markers {
            m.header.frame_id = frames.map.clone();
        }
        pubs.tag_map.send(&markers)?;
        Ok(LivePublisher {
            pubs,
            frames,
            stats,
            own_odometry,
        })
    }

    /// `map -> odom` (and `odom -> base_link`) for `map_from_base` at `t`.
    fn send_tf(&self, t: f64, map_from_base: &Se2, estimator: &Estimator) -> Result<(), RosError> {
        let odom_from_base = if self.own_odometry {
            estimator.odometry_pose()
        } else {
            self.stats.borrow().odom_pose_at(t)
        };
        // Without odometry, odom is the map and base_link the estimate.
        let odom_from_base = odom_from_base.unwrap_or(*map_from_base);
        let map_from_odom = *map_from_base * odom_from_base.inverse();
        let tf = |parent: &str, child: &str, p: &Se2| TransformStamped {
            header: header(t, parent),
            child_frame_id: child.to_string(),
            transform: se3_to_transform(&p.to_se3()),
        };
        let mut transforms = vec![tf(&self.frames.map, &self.frames.odom, &map_from_odom)];
        if self.own_odometry {
            transforms.push(tf(&self.frames.odom, &self.frames.base, &odom_from_base));
        }
        self.pubs.tf.send(&TFMessage { transforms })
    }

    /// Camera `k`'s frame: as its messages name it, else as the setup had it.
    fn camera_frame(&self, k: usize) -> String {
        let named = self.stats.borrow().camera_frames.get(k).cloned();
        named
            .filter(|f| !f.is_empty())
            .or_else(|| self.frames.cameras.get(k).cloned())
            .unwrap_or_default()
    }

    /// The estimate on the pose topic.
    fn send_pose(&self, b: &Belief) {
        let msg = PoseWithCovarianceStamped {
            header: header(b.stamp, &self.frames.map),
            pose: PoseWithCovariance {
                pose: se2_to_pose(&b.map_from_base),
                covariance: planar_covariance(&b.covariance),
            },
        };
        if let Err(e) = self.pubs.pose.send(&msg) {
            warn(&self.stats, &e.to_string());
        }
    }

    fn belief(estimator: &Estimator) -> Option<Belief> {
        estimator
            .belief(published_method(estimator))
            .filter(|b| b.status != LocalizationStatus::Unlocalized)
    }
}

impl RunObserver for LivePublisher {
    fn frame(&mut self, _image: Option<&GrayImage>, result: &FrameResult) -> Result<(), IoError> {
        let msg = AprilTagDetectionArray {
            header: header(result.stamp, &self.camera_frame(result.camera)),
            detections: result.detections.iter().map(detection_to_ros).collect(),
        };
        if let Err(e) = self.pubs.detections.send(&msg) {
            warn(&self.stats, &e.to_string());
        }
        Ok(())
    }

    fn fused(&mut self, result: &FrameResult, estimator: &Estimator) -> Result<(), IoError> {
        let k = published_method(estimator);
        let fixed = result
            .methods
            .get(k)
            .and_then(|m| m.outcome.as_ref())
            .is_some_and(|o| {
                matches!(
                    o,
                    UpdateOutcome::Accepted
                        | UpdateOutcome::Initialized
                        | UpdateOutcome::Reinitialized
                )
            });
        if let Some(b) = Self::belief(estimator) {
            self.send_pose(&b);
            if let Err(e) = self.send_tf(b.stamp, &b.map_from_base, estimator) {
                warn(&self.stats, &e.to_string());
            }
        }
        let now = Instant::now();
        let mut s = self.stats.borrow_mut();
        s.frames_processed += 1;
        if let Some(b) = Self::belief(estimator) {
            s.poses_published += 1;
            s.last_pose = Some((b.stamp, b.map_from_base));
        }
        if fixed {
            s.last_fix = Some(now);
        }
        if let Some(taken) = s.taken.remove(&(result.camera, stamp_key(result.stamp))) {
            s.add_latency(now.duration_since(taken).as_secs_f64() * 1e3);
        }
        Ok(())
    }

    fn prior(&mut self, prior: &PosePrior, estimator: &Estimator) -> Result<(), IoError> {
        if let Some(b) = Self::belief(estimator) {
            self.send_pose(&b);
            if let Err(e) = self.send_tf(prior.stamp.max(b.stamp), &b.map_from_base, estimator) {
                warn(&self.stats, &e.to_string());
            }
            let mut s = self.stats.borrow_mut();
            s.poses_published += 1;
            s.last_pose = Some((b.stamp, b.map_from_base));
        }
        Ok(())
    }

    fn step(&mut self, t: f64, estimator: &Estimator) -> Result<(), IoError> {
        if let Some(b) = Self::belief(estimator) {
            if let Err(e) = self.send_tf(t.max(b.stamp), &b.map_from_base, estimator) {
                warn(&self.stats, &e.to_string());
            }
        }
        Ok(())
    }
}
