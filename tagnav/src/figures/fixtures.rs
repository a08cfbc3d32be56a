//! Seeded synthetic inputs of the estimator and planner figures: a frame of 9 tags seen
//! by the thesis's D435 camera on a TurtleBot 2, a robot on a circle feeding the EKF, and
//! a cluttered 360-beam laser scan for DWA.

use nalgebra::{Matrix3, Point2, Vector3};
use std::f64::consts::PI;
use tagnav_core::tag_map::tag_corners;
use tagnav_core::{
    CameraModel, Detection, LaserScan, MappedTag, Odometry, OdometryReading, PoseMeasurement, Rng,
    RobotConfig, Se2, Se3, TagFamilyKind, TagMap,
};

/// Edge of the synthetic tags (m), the thesis's printed size.
pub const TAG_SIZE_M: f64 = 0.14;
/// Corner noise of the synthetic detections (px), a typical rendered-frame residual.
pub const CORNER_NOISE_PX: f64 = 0.5;
/// Odometry period of the EKF feed (s): the simulator's 100 Hz.
pub const ODOMETRY_DT_S: f64 = 0.01;

/// A map of `ntags` tags 0.5-3 m in front of the robot at `(0.3, -0.2, 0.4)`, viewed at up
/// to about 60 degrees, and their detections with [`CORNER_NOISE_PX`] of corner noise.
pub fn tag_frame(ntags: usize, seed: u64) -> Option<(TagMap, Vec<Detection>)> {
    let cam = CameraModel::d435_640x480();
    let mut rng = Rng::new(seed);
    let truth = Se2::new(0.3, -0.2, 0.4);
    let map_from_camera = truth.to_se3() * RobotConfig::turtlebot2().base_from_camera;
    let (mut tags, mut dets) = (Vec::new(), Vec::new());
    // Candidates that fall partly outside the image are drawn again; this bounds the draws.
    for _ in 0..1000 * ntags.max(1) {
        if tags.len() == ntags {
            break;
        }
        let d = rng.range(0.5, 3.0);
        let heading = truth.theta + rng.range(-0.35, 0.35);
        let elevation = rng.range(-0.2, 0.2);
        let center = map_from_camera.translation
            + Vector3::new(
                d * elevation.cos() * heading.cos(),
                d * elevation.cos() * heading.sin(),
                d * elevation.sin(),
            );
        let facing = heading + PI + rng.range(-1.0, 1.0);
        let n = Vector3::new(facing.cos(), facing.sin(), 0.0);
        let up = Vector3::z();
        let map_from_tag = Se3::from_rt(&Matrix3::from_columns(&[up.cross(&n), up, n]), &center);
        let camera_from_tag = map_from_camera.inverse() * map_from_tag;
        let mut corners = [Point2::origin(); 4];
        let mut inside = true;
        for (c, p) in corners.iter_mut().zip(tag_corners(TAG_SIZE_M)) {
            match cam.project(&camera_from_tag.transform_point(&p)) {
                Some(px) if cam.contains(&px) => {
                    *c = Point2::new(
                        px.x + rng.gaussian(0.0, CORNER_NOISE_PX),
                        px.y + rng.gaussian(0.0, CORNER_NOISE_PX),
                    )
                }
                _ => inside = false,
            }
        }
        if !inside {
            continue;
        }
        let id = tags.len() as u32;
        tags.push(MappedTag {
            family: TagFamilyKind::Tag36h11,
            id,
            size: TAG_SIZE_M,
            map_from_tag,
            position_sigma: None,
        });
        dets.push(Detection {
            family: TagFamilyKind::Tag36h11,
            id,
            hamming: 0,
            decision_margin: 50.0,
            corners,
            center: Point2::origin(),
            homography: Matrix3::identity(),
            corner_covariance: None,
            corner_cross_covariance: None,
        });
    }
    if tags.len() < ntags {
        return None;
    }
    TagMap::new(tags).ok().map(|m| (m, dets))
}

/// A TurtleBot 2 on the unit circle (1 m/s, 1 rad/s): wheel ticks every
/// [`ODOMETRY_DT_S`] and noisy pose measurements (3 cm, 0.02 rad).
pub struct CircleFeed {
    /// The robot whose wheels tick.
    pub robot: RobotConfig,
    k: u64,
    rng: Rng,
}

impl CircleFeed {
    /// The feed at time 0.
    pub fn new(seed: u64) -> CircleFeed {
        CircleFeed {
            robot: RobotConfig::turtlebot2(),
            k: 0,
            rng: Rng::new(seed),
        }
    }

    /// The next odometry reading (cumulative ticks).
    pub fn odometry(&mut self) -> Odometry {
        let t = self.k as f64 * ODOMETRY_DT_S;
        self.k += 1;
        let (r, d) = (self.robot.wheel_radius, self.robot.wheel_separation);
        let per_rad = self.robot.ticks_per_revolution / (2.0 * PI);
        Odometry {
            stamp: t,
            reading: OdometryReading::Ticks {
                left: ((1.0 - d / 2.0) / r * t * per_rad).round() as i64,
                right: ((1.0 + d / 2.0) / r * t * per_rad).round() as i64,
            },
        }
    }

    /// A noisy measurement of the true pose at `stamp`.
    pub fn measurement(&mut self, stamp: f64) -> PoseMeasurement {
        let p = Se2::new(stamp.sin(), 1.0 - stamp.cos(), stamp);
        PoseMeasurement {
            stamp,
            map_from_base: Se2::new(
                p.x + self.rng.gaussian(0.0, 0.03),
                p.y + self.rng.gaussian(0.0, 0.03),
                p.theta + self.rng.gaussian(0.0, 0.02),
            ),
            covariance: Matrix3::new(9e-4, 0.0, 0.0, 0.0, 9e-4, 0.0, 0.0, 0.0, 4e-4),
            tags_used: vec![3],
            tags_rejected: vec![],
            unknown_tags: 0,
            residual_rms_px: 0.3,
        }
    }
}

/// A 360-beam scan from inside a 1.2 m x 1.0 m box with a 5 cm post 0.35 m ahead-left:
/// many points within DWA's rollouts, its expensive case.
pub fn cluttered_scan() -> LaserScan {
    let inc = 2.0 * PI / 360.0;
    let ranges = (0..360)
        .map(|i| {
            let a = inc * i as f64;
            let (c, s) = (a.cos(), a.sin());
            let mut r = f64::INFINITY;
            if c.abs() > 1e-9 {
                r = r.min(0.6 / c.abs());
            }
            if s.abs() > 1e-9 {
                r = r.min(0.5 / s.abs());
            }
            let (px, py, pr) = (0.35, 0.15, 0.05);
            let b = c * px + s * py;
            let disc = b * b - (px * px + py * py - pr * pr);
            if disc >= 0.0 && b - disc.sqrt() > 0.0 {
                r = r.min(b - disc.sqrt());
            }
            (0.12..=3.5).contains(&r).then_some(r)
        })
        .collect();
    LaserScan {
        stamp: 0.0,
        angle_min: 0.0,
        angle_increment: inc,
        range_min: 0.12,
        range_max: 3.5,
        ranges,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nine_tags_in_view() {
        let (map, dets) = tag_frame(9, 42).unwrap_or_else(|| panic!("no frame"));
        assert_eq!(dets.len(), 9);
        assert_eq!(map.tags().len(), 9);
    }

    #[test]
    fn scan_has_every_beam() {
        assert!(cluttered_scan().ranges.iter().all(|r| r.is_some()));
    }
}
