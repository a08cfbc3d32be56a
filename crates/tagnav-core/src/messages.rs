//! What the stages pass each other: detections, odometry, laser scans, velocity commands,
//! pose measurements and beliefs.

use crate::geometry::Se2;
use crate::TagFamilyKind;
use nalgebra::{Matrix2, Matrix3, Point2};
use serde::{Deserialize, Serialize};

/// One decoded tag in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The family the code belongs to.
    pub family: TagFamilyKind,
    /// The tag id (index in the family's code list).
    pub id: u32,
    /// Bits corrected to reach the code.
    pub hamming: u32,
    /// AprilTag 3's decision margin: the mean distance of the data bits' intensities from
    /// the black/white threshold (higher is more confident).
    pub decision_margin: f32,
    /// Sub-pixel corners in the tag's own order: bottom-left, bottom-right, top-right,
    /// top-left (pixel convention of the crate docs).
    pub corners: [Point2<f64>; 4],
    /// The tag centre (the homography's image of the tag origin).
    pub center: Point2<f64>,
    /// Homography from tag coordinates (`(-1,-1)` bottom-left .. `(1,1)` top-right) to pixels.
    pub homography: Matrix3<f64>,
    /// Each corner's 2x2 covariance (px^2), in the order of `corners`, where the detector
    /// measured it (its sub-pixel corner fit); `None` otherwise.
    pub corner_covariance: Option<[Matrix2<f64>; 4]>,
    /// `Cov(corners[j], corners[j + 1 mod 4])` (px^2; rows: corner `j`'s x and y) where the
    /// detector measured it: two neighbouring corners share an edge, and so its error.
    /// Corners that share no edge are uncorrelated. `None` with `corner_covariance`.
    pub corner_cross_covariance: Option<[Matrix2<f64>; 4]>,
}

/// One wheel-odometry reading, in any of the forms robots give.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum OdometryReading {
    /// Cumulative encoder ticks of the left and right wheels.
    Ticks {
        /// Left wheel's count.
        left: i64,
        /// Right wheel's count.
        right: i64,
    },
    /// Cumulative wheel angles (rad), as a ROS `sensor_msgs/JointState` gives them.
    WheelAngles {
        /// Left wheel's angle (rad).
        left: f64,
        /// Right wheel's angle (rad).
        right: f64,
    },
    /// Wheel angular speeds (rad/s), held since the previous reading.
    WheelSpeeds {
        /// Left wheel (rad/s).
        left: f64,
        /// Right wheel (rad/s).
        right: f64,
    },
    /// Body twist: forward speed (m/s) and yaw rate (rad/s), held since the previous reading.
    Twist {
        /// Forward speed (m/s).
        v: f64,
        /// Yaw rate (rad/s).
        w: f64,
    },
    /// An integrated odometry pose `odom_from_base`.
    Pose(Se2),
}

/// A stamped odometry reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Time (s).
    pub stamp: f64,
    /// The reading.
    pub reading: OdometryReading,
}

/// A planar laser scan in the base frame (the laser sits at the base origin, beam 0 at
/// `angle_min`, counter-clockwise).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    /// Time (s).
    pub stamp: f64,
    /// Angle of the first beam (rad, from the base's x axis).
    pub angle_min: f64,
    /// Angle between beams (rad).
    pub angle_increment: f64,
    /// Shortest range the sensor reports (m).
    pub range_min: f64,
    /// Longest range the sensor reports (m).
    pub range_max: f64,
    /// Range of each beam (m); `None` where nothing was hit within range.
    pub ranges: Vec<Option<f64>>,
}

impl LaserScan {
    /// The angle of beam `i` (rad).
    pub fn angle(&self, i: usize) -> f64 {
        self.angle_min + self.angle_increment * i as f64
    }
    /// The hit points in the base frame.
    pub fn points(&self) -> impl Iterator<Item = Point2<f64>> + '_ {
        self.ranges.iter().enumerate().filter_map(|(i, r)| {
            r.map(|r| {
                let a = self.angle(i);
                Point2::new(r * a.cos(), r * a.sin())
            })
        })
    }
}

/// A velocity command for a differential-drive base.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VelocityCommand {
    /// Forward speed (m/s).
    pub v: f64,
    /// Yaw rate (rad/s, counter-clockwise positive).
    pub w: f64,
}

impl VelocityCommand {
    /// A command.
    pub fn new(v: f64, w: f64) -> Self {
        Self { v, w }
    }
    /// Standing still.
    pub fn stop() -> Self {
        Self::default()
    }
}

/// The robot pose one camera frame gives, with its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseMeasurement {
    /// Time of the camera frame (s).
    pub stamp: f64,
    /// The measured pose.
    pub map_from_base: Se2,
    /// Covariance of `(x, y, yaw)` (m^2, m rad, rad^2).
    pub covariance: Matrix3<f64>,
    /// Ids of the tags the estimate used.
    pub tags_used: Vec<u32>,
    /// Ids of mapped tags seen but rejected as inconsistent.
    pub tags_rejected: Vec<u32>,
    /// Detections whose id is not in the map (skipped).
    pub unknown_tags: usize,
    /// RMS reprojection residual of the used corners (px).
    pub residual_rms_px: f64,
}

/// Whether the filter knows where the robot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LocalizationStatus {
    /// No accepted measurement yet: the mean means nothing.
    Unlocalized,
    /// Tracking.
    Localized,
    /// Re-initialized from measurements after they kept disagreeing (kidnapping).
    Relocalized,
}

/// A stamped estimate of `map_from_base` with covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Belief {
    /// Time (s).
    pub stamp: f64,
    /// Mean pose.
    pub map_from_base: Se2,
    /// Covariance of `(x, y, yaw)`.
    pub covariance: Matrix3<f64>,
    /// Localization status.
    pub status: LocalizationStatus,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_points_follow_beam_angles() {
        let scan = LaserScan {
            stamp: 0.0,
            angle_min: 0.0,
            angle_increment: std::f64::consts::FRAC_PI_2,
            range_min: 0.1,
            range_max: 3.5,
            ranges: vec![Some(1.0), None, Some(2.0), Some(0.5)],
        };
        let pts: Vec<_> = scan.points().collect();
        assert_eq!(pts.len(), 3);
        assert!((pts[0] - Point2::new(1.0, 0.0)).norm() < 1e-12);
        assert!((pts[1] - Point2::new(-2.0, 0.0)).norm() < 1e-12);
        assert!((pts[2] - Point2::new(0.0, -0.5)).norm() < 1e-12);
    }
}
