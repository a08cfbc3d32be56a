//! A simulated run's raw sensor streams as a ROS 2 bag (`tagnav sim --export-bag run.mcap`),
//! as a robot's drivers would have recorded them:
//!
//! | topic | type | stamp / log time |
//! | --- | --- | --- |
//! | `/camera/image_raw` | `sensor_msgs/msg/Image` (mono8) | exposure middle / arrival |
//! | `/detections` | `apriltag_msgs/msg/AprilTagDetectionArray` (the geometric camera, instead of images) | exposure middle / arrival |
//! | `/camera/camera_info` | `sensor_msgs/msg/CameraInfo` (plumb_bob) | with each image |
//! | `/joint_states` | `sensor_msgs/msg/JointState` (`wheel_left_joint`, `wheel_right_joint`: encoder angles, rad) | each step |
//! | `/odom` | `nav_msgs/msg/Odometry` (`odom` -> `base_link`, dead reckoning of the encoders) | each step |
//! | `/tf` | `odom` -> `base_link` (the same dead reckoning) | each step |
//! | `/tf_static` | `base_link` -> `camera_optical_frame` | at the start |
//! | `/scan` | `sensor_msgs/msg/LaserScan` | each scan |
//! | `/ground_truth` | `geometry_msgs/msg/PoseStamped` (`map` frame) | each step and frame stamp / the step |
//!
//! Within a step the frame is logged before the odometry of the same time, the order in
//! which [`tagnav_io::ArrivalOrder`] gives them back (a frame follows the first reading at
//! or after its arrival).

use super::channels::{header, laser_scan, Channels};
use super::results::planar_covariance;
use super::{BASE_FRAME, CAMERA_FRAME, MAP_FRAME, ODOM_FRAME};
use nalgebra::Matrix3;
use std::path::{Path, PathBuf};
use tagnav_core::{CameraModel, LaserScan, OdometryReading, RobotConfig, Se2};
use tagnav_io::ros::convert::{
    detection_to_ros, gray_to_image, model_to_camera_info, se2_to_pose, se3_to_transform,
};
use tagnav_io::ros::msg::{
    AprilTagDetectionArray, JointState, Odometry as RosOdometry, PoseStamped, PoseWithCovariance,
    TFMessage, TransformStamped, TwistWithCovariance,
};
use tagnav_io::IoError;
use tagnav_sim::SimTick;

/// The wheel joints' names (TurtleBot's).
pub const WHEEL_JOINTS: [&str; 2] = ["wheel_left_joint", "wheel_right_joint"];

/// The sensor bag being written.
pub struct SensorBag {
    bag: Channels,
    camera: CameraModel,
    robot: RobotConfig,
    /// Dead reckoning of the encoders: `odom_from_base` and the last ticks.
    odom_from_base: Se2,
    last_ticks: Option<(i64, i64)>,
}

impl SensorBag {
    /// Starts `path` for a simulated robot and camera; the encoders' first reading is at 0.
    pub fn create(
        path: &Path,
        camera: &CameraModel,
        robot: &RobotConfig,
    ) -> Result<SensorBag, IoError> {
        let mut bag = SensorBag {
            bag: Channels::create(path)?,
            camera: *camera,
            robot: *robot,
            odom_from_base: Se2::identity(),
            last_ticks: None,
        };
        let mount = TFMessage {
            transforms: vec![TransformStamped {
                header: header(0.0, BASE_FRAME),
                child_frame_id: CAMERA_FRAME.into(),
                transform: se3_to_transform(&robot.base_from_camera),
            }],
        };
        bag.bag.publish("/tf_static", 0.0, &mount)?;
        bag.odometry(0.0, 0, 0)?;
        Ok(bag)
    }

    /// Encoder ticks as wheel angles (rad).
    fn angles(&self, left: i64, right: i64) -> (f64, f64) {
        let per_tick = 2.0 * std::f64::consts::PI / self.robot.ticks_per_revolution;
        (left as f64 * per_tick, right as f64 * per_tick)
    }

    /// The encoders at `t`: joint states, and the dead-reckoned odometry and tf.
    fn odometry(&mut self, t: f64, left: i64, right: i64) -> Result<(), IoError> {
        let (al, ar) = self.angles(left, right);
        let joints = JointState {
            header: header(t, BASE_FRAME),
            name: WHEEL_JOINTS.iter().map(|s| s.to_string()).collect(),
            position: vec![al, ar],
            velocity: Vec::new(),
            effort: Vec::new(),
        };
        self.bag.publish("/joint_states", t, &joints)?;
        if let Some((l0, r0)) = self.last_ticks {
            let (dl, dr) = {
                let (a0, b0) = self.angles(l0, r0);
                (
                    (al - a0) * self.robot.wheel_radius,
                    (ar - b0) * self.robot.wheel_radius,
                )
            };
            let xi = nalgebra::Vector3::new(
                0.5 * (dl + dr),
                0.0,
                (dr - dl) / self.robot.wheel_separation,
            );
            self.odom_from_base = self.odom_from_base * Se2::exp(&xi);
        }
        self.last_ticks = Some((left, right));
        let odom = RosOdometry {
            header: header(t, ODOM_FRAME),
            child_frame_id: BASE_FRAME.into(),
            pose: PoseWithCovariance {
                pose: se2_to_pose(&self.odom_from_base),
                covariance: planar_covariance(&Matrix3::zeros()),
            },
            twist: TwistWithCovariance::default(),
        };
        self.bag.publish("/odom", t, &odom)?;
        let tf = TFMessage {
            transforms: vec![TransformStamped {
                header: header(t, ODOM_FRAME),
                child_frame_id: BASE_FRAME.into(),
                transform: se3_to_transform(&self.odom_from_base.to_se3()),
            }],
        };
        self.bag.publish("/tf", t, &tf)
    }

    /// The true pose at `stamp`, logged at `log_t`.
    fn truth(&mut self, stamp: f64, log_t: f64, map_from_base: &Se2) -> Result<(), IoError> {
        let msg = PoseStamped {
            header: header(stamp, MAP_FRAME),
            pose: se2_to_pose(map_from_base),
        };
        self.bag.publish("/ground_truth", log_t, &msg)
    }

    /// One simulator step: its frame (image and calibration), its odometry, its scan, the
    /// truth.
    pub fn tick(&mut self, tick: &SimTick) -> Result<(), IoError> {
        let t = tick.time;
        if let Some(frame) = &tick.frame {
            if let Some(img) = &frame.image {
                let image = gray_to_image(img, header(frame.stamp, CAMERA_FRAME));
                self.bag.publish("/camera/image_raw", t, &image)?;
            } else if let Some(found) = &frame.detections {
                // the geometric camera: its projected corners, as apriltag_ros would give them
                let msg = AprilTagDetectionArray {
                    header: header(frame.stamp, CAMERA_FRAME),
                    detections: found.iter().map(detection_to_ros).collect(),
                };
                self.bag.publish("/detections", t, &msg)?;
            }
            let info = model_to_camera_info(&self.camera, header(frame.stamp, CAMERA_FRAME));
            self.bag.publish("/camera/camera_info", t, &info)?;
            self.truth(frame.true_time, t, &frame.truth)?;
        }
        if let OdometryReading::Ticks { left, right } = tick.odometry.reading {
            self.odometry(tick.odometry.stamp, left, right)?;
        }
        if let Some(scan) = &tick.scan {
            self.scan(scan)?;
        }
        self.truth(t, t, &tick.truth)
    }

    /// A laser scan at the base's origin.
    fn scan(&mut self, scan: &LaserScan) -> Result<(), IoError> {
        self.bag
            .publish("/scan", scan.stamp, &laser_scan(scan, BASE_FRAME))
    }

    /// Completes the bag.
    pub fn finish(self) -> Result<PathBuf, IoError> {
        self.bag.finish()
    }
}
