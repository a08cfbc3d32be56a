//! A run's results as a ROS 2 bag (`DIR/tagnav.mcap`, topics in the [module docs](super)),
//! written as the run goes: it watches the run ([`RunObserver`]) and keeps only the
//! trajectories' paths, thinned to a pose per [`PATH_SPACING_M`] or [`PATH_SPACING_S`].

use super::channels::{header, laser_scan, Channels};
use super::markers::tag_map_markers;
use super::{BASE_FRAME, CAMERA_FRAME, MAP_FRAME, ODOM_FRAME, TRUTH_FRAME};
use crate::pipeline::{Estimator, FrameResult, RunObserver, METHODS};
use nalgebra::Matrix3;
use std::path::{Path, PathBuf};
use tagnav_core::{
    CameraModel, GrayImage, LaserScan, LocalizationStatus, RobotConfig, Se2, Se3, TagMap,
};
use tagnav_io::ros::convert::{
    detection_to_ros, gray_to_compressed_png, model_to_camera_info, se2_to_pose, se3_to_transform,
};
use tagnav_io::ros::msg::{
    AprilTagDetectionArray, Path as RosPath, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, TFMessage, TransformStamped,
};
use tagnav_io::IoError;

/// The results bag's file name in an output folder.
pub const RESULTS_BAG: &str = "tagnav.mcap";
/// A path keeps a pose when the robot moved this far since the last kept one (m)...
pub const PATH_SPACING_M: f64 = 0.02;
/// ... or turned 2 degrees, or this much time passed (s): smooth in a viewer, small in memory.
pub const PATH_SPACING_S: f64 = 1.0;
const PATH_SPACING_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// Variance given to z, roll and pitch of a planar pose (m^2, rad^2): fixed by the floor.
const PLANAR_FIXED_VARIANCE: f64 = 1e-9;

/// What goes into the results bag besides the estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ResultsBagConfig {
    /// The camera frames (PNG) with their `CameraInfo`; large on long runs.
    pub images: bool,
}

/// A trajectory thinned for a `nav_msgs/Path`.
#[derive(Debug, Default)]
struct ThinPath {
    poses: Vec<(f64, Se2)>,
}

impl ThinPath {
    fn push(&mut self, t: f64, p: Se2) {
        let keep = self.poses.last().is_none_or(|(t0, p0)| {
            p0.distance(&p) >= PATH_SPACING_M
                || tagnav_core::geometry::wrap_angle(p.theta - p0.theta).abs() >= PATH_SPACING_RAD
                || t - t0 >= PATH_SPACING_S
        });
        if keep {
            self.poses.push((t, p));
        }
    }

    fn message(&self) -> RosPath {
        let t = self.poses.last().map_or(0.0, |p| p.0);
        RosPath {
            header: header(t, MAP_FRAME),
            poses: self
                .poses
                .iter()
                .map(|(t, p)| PoseStamped {
                    header: header(*t, MAP_FRAME),
                    pose: se2_to_pose(p),
                })
                .collect(),
        }
    }
}

/// The results bag being written.
pub struct ResultsBag {
    bag: Channels,
    map: TagMap,
    camera: CameraModel,
    robot: RobotConfig,
    config: ResultsBagConfig,
    started: bool,
    last_t: f64,
    method_paths: Vec<ThinPath>,
    odometry_path: ThinPath,
    truth_path: ThinPath,
}

/// The 6x6 row-major covariance of a planar pose from its `(x, y, yaw)` covariance.
pub fn planar_covariance(c: &Matrix3<f64>) -> [f64; 36] {
    let mut out = [0.0; 36];
    let at = [0usize, 1, 5];
    for (i, &r) in at.iter().enumerate() {
        for (j, &k) in at.iter().enumerate() {
            out[r * 6 + k] = c[(i, j)];
        }
    }
    for k in [2usize, 3, 4] {
        out[k * 6 + k] = PLANAR_FIXED_VARIANCE;
    }
    out
}

/// A `PoseWithCovarianceStamped` in the map frame.
fn pose_msg(t: f64, p: &Se2, c: &Matrix3<f64>) -> PoseWithCovarianceStamped {
    PoseWithCovarianceStamped {
        header: header(t, MAP_FRAME),
        pose: PoseWithCovariance {
            pose: se2_to_pose(p),
            covariance: planar_covariance(c),
        },
    }
}

/// A transform `parent_from_child` at `t`.
fn transform(t: f64, parent: &str, child: &str, parent_from_child: &Se3) -> TransformStamped {
    TransformStamped {
        header: header(t, parent),
        child_frame_id: child.to_string(),
        transform: se3_to_transform(parent_from_child),
    }
}

/// The topic of method `k`'s `what` (`pose`, `tag_pose`, `path`).
fn method_topic(k: usize, what: &str) -> String {
    let name = METHODS.get(k).copied().unwrap_or("method");
    format!("/tagnav/{name}/{what}")
}

impl ResultsBag {
    /// Starts `path` for a run on `map`, `camera` and `robot`.
    pub fn create(
        path: &Path,
        map: &TagMap,
        camera: &CameraModel,
        robot: &RobotConfig,
        config: ResultsBagConfig,
    ) -> Result<ResultsBag, IoError> {
        Ok(ResultsBag {
            bag: Channels::create(path)?,
            map: map.clone(),
            camera: *camera,
            robot: *robot,
            config,
            started: false,
            last_t: 0.0,
            method_paths: Vec::new(),
            odometry_path: ThinPath::default(),
            truth_path: ThinPath::default(),
        })
    }

    /// The static part (camera mount, tag map) at the run's first time.
    fn start(&mut self, t: f64) -> Result<(), IoError> {
        if self.started {
            return Ok(());
        }
        self.started = true;
        let mount = TFMessage {
            transforms: vec![transform(
                t,
                BASE_FRAME,
                CAMERA_FRAME,
                &self.robot.base_from_camera,
            )],
        };
        self.bag.publish("/tf_static", t, &mount)?;
        self.bag
            .publish("/tagnav/tag_map", t, &tag_map_markers(&self.map, t))
    }

    /// The true pose at `t` (simulation): `map -> base_link_truth` and its path.
    pub fn truth(&mut self, t: f64, map_from_base: &Se2) -> Result<(), IoError> {
        self.start(t)?;
        let tf = TFMessage {
            transforms: vec![transform(
                t,
                MAP_FRAME,
                TRUTH_FRAME,
                &map_from_base.to_se3(),
            )],
        };
        self.bag.publish("/tf", t, &tf)?;
        self.truth_path.push(t, *map_from_base);
        Ok(())
    }

    /// A laser scan (the laser at the base's origin).
    pub fn scan(&mut self, scan: &LaserScan) -> Result<(), IoError> {
        self.start(scan.stamp)?;
        let msg = laser_scan(scan, BASE_FRAME);
        self.bag.publish("/scan", scan.stamp, &msg)
    }

    /// Writes the paths and completes the bag.
    pub fn finish(mut self) -> Result<PathBuf, IoError> {
        let t = self.last_t;
        self.start(t)?;
        for k in 0..self.method_paths.len() {
            let msg = self.method_paths[k].message();
            self.bag.publish(&method_topic(k, "path"), t, &msg)?;
        }
        if !self.odometry_path.poses.is_empty() {
            let msg = self.odometry_path.message();
            self.bag.publish("/tagnav/odometry/path", t, &msg)?;
        }
        if !self.truth_path.poses.is_empty() {
            let msg = self.truth_path.message();
            self.bag.publish("/tagnav/ground_truth/path", t, &msg)?;
        }
        self.bag.finish()
    }
}

impl RunObserver for ResultsBag {
    fn frame(&mut self, image: Option<&GrayImage>, result: &FrameResult) -> Result<(), IoError> {
        let t = result.stamp;
        self.start(t)?;
        self.last_t = self.last_t.max(t);
        let detections = AprilTagDetectionArray {
            header: header(t, CAMERA_FRAME),
            detections: result.detections.iter().map(detection_to_ros).collect(),
        };
        self.bag.publish("/tagnav/detections", t, &detections)?;
        for (k, m) in result.methods.iter().enumerate() {
            if let Some(z) = &m.measurement {
                let msg = pose_msg(t, &z.map_from_base, &z.covariance);
                self.bag.publish(&method_topic(k, "tag_pose"), t, &msg)?;
            }
        }
        if let (true, Some(img)) = (self.config.images, image) {
            let png = gray_to_compressed_png(img, header(t, CAMERA_FRAME))?;
            self.bag.publish("/camera/image/compressed", t, &png)?;
            let info = model_to_camera_info(&self.camera, header(t, CAMERA_FRAME));
            self.bag.publish("/camera/camera_info", t, &info)?;
        }
        Ok(())
    }

    fn step(&mut self, t: f64, estimator: &Estimator) -> Result<(), IoError> {
        self.start(t)?;
        self.last_t = self.last_t.max(t);
        if self.method_paths.len() < estimator.method_count() {
            self.method_paths
                .resize_with(estimator.method_count(), ThinPath::default);
        }
        let mut map_from_base_tagnav = None;
        for k in 0..estimator.method_count() {
            let Some(b) = estimator.belief(k) else {
                continue;
            };
            if b.status == LocalizationStatus::Unlocalized {
                continue;
            }
            self.bag.publish(
                &method_topic(k, "pose"),
                t,
                &pose_msg(t, &b.map_from_base, &b.covariance),
            )?;
            self.method_paths[k].push(t, b.map_from_base);
            if METHODS.get(k) == Some(&"tagnav") || estimator.method_count() == 1 {
                map_from_base_tagnav = Some(b.map_from_base);
            }
        }
        // odom -> base_link: the odometry alone; map -> odom: the localizer's correction.
        // Without odometry, odom is the map and base_link the estimate.
        let odom_from_base = estimator.odometry_pose();
        let mut transforms = Vec::with_capacity(2);
        match (odom_from_base, map_from_base_tagnav) {
            (Some(odom_from_base), estimate) => {
                self.odometry_path.push(t, odom_from_base);
                transforms.push(transform(
                    t,
                    ODOM_FRAME,
                    BASE_FRAME,
                    &odom_from_base.to_se3(),
                ));
                if let Some(map_from_base) = estimate {
                    let map_from_odom = map_from_base * odom_from_base.inverse();
                    transforms.push(transform(t, MAP_FRAME, ODOM_FRAME, &map_from_odom.to_se3()));
                }
            }
            (None, Some(map_from_base)) => {
                transforms.push(transform(t, MAP_FRAME, ODOM_FRAME, &Se3::identity()));
                transforms.push(transform(
                    t,
                    ODOM_FRAME,
                    BASE_FRAME,
                    &map_from_base.to_se3(),
                ));
            }
            (None, None) => {}
        }
        if !transforms.is_empty() {
            self.bag.publish("/tf", t, &TFMessage { transforms })?;
        }
        Ok(())
    }
}
