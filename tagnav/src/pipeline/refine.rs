//! The map refined while localizing, wired into a method ([`MethodSpec::map_refiner`]):
//! the method's odometry readings are dead-reckoned into body poses and its frames'
//! detections (the ones it localizes on) collected; when a refinement is due
//! ([`tagnav_mapping::refine`]), the map is re-solved with the given map as the prior and
//! the method's localizer localizes on the refined map from the next frame on.
//!
//! A refinement that fails (too little data yet, say) keeps the map as it was and is
//! counted; the run goes on.
//!
//! The refinement's solve is a smoother too: its latest keyframe pose, carried to now by
//! the odometry, starts the method's filter while that is still unlocalized (no single
//! frame's fix was certain enough, e.g. one far tag), with the covariance
//! `diag(START_POSITION_SIGMA^2, START_POSITION_SIGMA^2, START_YAW_SIGMA^2)`.
//!
//! [`MethodSpec::map_refiner`]: super::MethodSpec::map_refiner

use serde::{Deserialize, Serialize};
use tagnav_core::{Detection, Odometry, OdometryReading, RobotConfig, Se2, TagMap};
use tagnav_mapping::{MapCamera, MapError, MapRefiner, Refinement, RefinerConfig};

/// Planar dead reckoning of odometry readings into `odom_from_base` (the odometry's own
/// frame, starting at the identity): wheel ticks or angles through the robot's wheel radius
/// and separation, speeds and twists over the time since the previous reading, poses as
/// given: each step the exact arc `pose * exp(ds, 0, dtheta)` of `ds = (dl + dr) / 2`,
/// `dtheta = (dr - dl) / b` (`dl`, `dr` the wheels' travel, `b` their separation).
#[derive(Debug, Clone, Copy)]
pub struct DeadReckoning {
    pose: Se2,
    last: Option<Odometry>,
    per_tick: f64,
    wheel_radius: f64,
    wheel_separation: f64,
}

impl DeadReckoning {
    /// Starts at the identity for `robot`'s wheels.
    pub fn new(robot: &RobotConfig) -> DeadReckoning {
        DeadReckoning {
            pose: Se2::identity(),
            last: None,
            per_tick: 2.0 * std::f64::consts::PI * robot.wheel_radius / robot.ticks_per_revolution,
            wheel_radius: robot.wheel_radius,
            wheel_separation: robot.wheel_separation,
        }
    }

    /// The pose after one more reading; `Err` (the pose unchanged) for a step that is not
    /// finite.
    pub fn add(&mut self, o: &Odometry) -> Result<Se2, NonFiniteStep> {
        let (r, d) = (self.wheel_radius, self.wheel_separation);
        let step = match (self.last.map(|l| l.reading), o.reading) {
            (_, OdometryReading::Pose(p)) => {
                self.pose = p;
                None
            }
            (
                Some(OdometryReading::Ticks {
                    left: l0,
                    right: r0,
                }),
                OdometryReading::Ticks { left, right },
            ) => {
                let dl = (left as i128 - l0 as i128) as f64 * self.per_tick;
                let dr = (right as i128 - r0 as i128) as f64 * self.per_tick;
                Some((0.5 * (dl + dr), (dr - dl) / d))
            }
            (
                Some(OdometryReading::WheelAngles {
                    left: l0,
                    right: r0,
                }),
                OdometryReading::WheelAngles { left, right },
            ) => {
                let (dl, dr) = ((left - l0) * r, (right - r0) * r);
                Some((0.5 * (dl + dr), (dr - dl) / d))
            }
            (Some(_), OdometryReading::WheelSpeeds { left, right }) => {
                let dt = o.stamp - self.last.map_or(o.stamp, |l| l.stamp);
                let (dl, dr) = (left * r * dt, right * r * dt);
                Some((0.5 * (dl + dr), (dr - dl) / d))
            }
            (Some(_), OdometryReading::Twist { v, w }) => {
                let dt = o.stamp - self.last.map_or(o.stamp, |l| l.stamp);
                Some((v * dt, w * dt))
            }
            _ => None,
        };
        if let Some((ds, dth)) = step {
            if !(ds.is_finite() && dth.is_finite()) {
                return Err(NonFiniteStep);
            }
            self.pose = self.pose * Se2::exp(&nalgebra::Vector3::new(ds, 0.0, dth));
        }
        self.last = Some(*o);
        Ok(self.pose)
    }

    /// Forgets the last reading (an odometry gap): the next one is a reference only.
    pub fn forget(&mut self) {
        self.last = None;
    }
}

/// An odometry step that is not a finite number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NonFiniteStep;

/// What a method's map refinement did over the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RefinementSummary {
    /// Refinements that gave a map.
    pub solves: usize,
    /// Refinements that failed (the map kept as it was); the last one's reason in
    /// `last_error`.
    pub failures: usize,
    /// Why the last failed refinement failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_error: Option<String>,
    /// Wall time of all refinements (s).
    pub total_s: f64,
    /// Wall time of the longest one (s).
    pub max_s: f64,
    /// Stamp of the last refinement's data (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_stamp_s: Option<f64>,
    /// Tags the last refinement placed.
    pub tags_refined: usize,
    /// Tags the last refinement flagged as moved (`family id`).
    pub moved: Vec<String>,
    /// Times the filter, still unlocalized, was started from a refinement's pose.
    #[serde(default)]
    pub filter_starts: usize,
}

/// Oldest keyframe (s before the latest odometry) of a refinement whose pose may start the
/// filter: beyond it, the odometry that carries the pose to now has drifted too far.
pub const START_MAX_AGE_S: f64 = 5.0;
/// Position sigma (m) of a start from a refinement: the smoother's pose from many views and
/// the odometry is good to centimetres, and half the bound of a fix that may start the
/// filter (`DEFAULT_INIT_MAX_POSITION_SIGMA`, 0.2 m) leaves room for its calibration.
pub const START_POSITION_SIGMA: f64 = 0.1;
/// Yaw sigma (rad, 3 degrees) of a start from a refinement.
pub const START_YAW_SIGMA: f64 = 0.05;

/// A method's refiner and its dead reckoning.
#[derive(Debug, Clone)]
pub struct MethodRefiner {
    refiner: MapRefiner,
    odometry: DeadReckoning,
    last: Option<Refinement>,
    /// The start the last frame's refinement offers (stamp, `map_from_base`).
    start: Option<(f64, Se2)>,
    summary: RefinementSummary,
}

impl MethodRefiner {
    /// A refiner of `map` for the robot's camera.
    pub(super) fn new(
        config: RefinerConfig,
        map: &TagMap,
        camera: tagnav_core::CameraModel,
        robot: &RobotConfig,
    ) -> Result<MethodRefiner, MapError> {
        let refiner = MapRefiner::new(
            config,
            MapCamera {
                name: "cam0".into(),
                model: camera,
                body_from_camera: robot.base_from_camera,
            },
            map.clone(),
        )?;
        Ok(MethodRefiner {
            refiner,
            odometry: DeadReckoning::new(robot),
            last: None,
            start: None,
            summary: RefinementSummary::default(),
        })
    }

    /// One odometry reading (a non-finite one is skipped, as the filter rejects it).
    pub(super) fn odometry(&mut self, o: &Odometry) {
        if let Ok(pose) = self.odometry.add(o) {
            self.refiner.add_odometry(o.stamp, pose.to_se3());
        }
    }

    /// An odometry gap: no motion is integrated across it.
    pub(super) fn gap(&mut self) {
        self.odometry.forget();
    }

    /// One frame's detections; a refined map when one was due and solved.
    pub(super) fn frame(&mut self, stamp: f64, detections: &[Detection]) -> Option<TagMap> {
        self.start = None;
        self.refiner.add_frame(stamp, detections);
        if !self.refiner.due(stamp) {
            return None;
        }
        let started = std::time::Instant::now();
        let result = self.refiner.refine(stamp);
        let seconds = started.elapsed().as_secs_f64();
        self.summary.total_s += seconds;
        self.summary.max_s = self.summary.max_s.max(seconds);
        match result {
            Ok(r) => {
                self.summary.solves += 1;
                self.summary.last_stamp_s = Some(r.stamp);
                self.summary.tags_refined = r.tags.iter().filter(|t| !t.rejected).count();
                self.summary.moved = r
                    .moved()
                    .map(|t| format!("{} {}", t.family, t.id))
                    .collect();
                let map = r.map.clone();
                self.start = self.start_of(&r);
                self.last = Some(r);
                Some(map)
            }
            Err(e) => {
                self.summary.failures += 1;
                self.summary.last_error = Some(e.to_string());
                None
            }
        }
    }

    /// The smoother's latest pose carried to the latest odometry reading:
    /// `map_from_kf * odom_from_kf^-1 * odom_from_now`, if its keyframe is recent.
    fn start_of(&self, r: &Refinement) -> Option<(f64, Se2)> {
        let kf = r.map_from_body?;
        let now = self.refiner.latest_odometry()?;
        if now.stamp - kf.stamp > START_MAX_AGE_S {
            return None;
        }
        let odom_from_kf = self.refiner.odom_from_body_at(kf.stamp)?;
        let map_from_now = kf.value * (odom_from_kf.inverse() * now.value);
        Some((now.stamp, map_from_now.to_se2()))
    }

    /// The start the last refinement offers an unlocalized filter (stamp, `map_from_base`),
    /// and its covariance ([`START_POSITION_SIGMA`], [`START_YAW_SIGMA`]); `None` when the
    /// last frame gave no refinement or its smoother has no recent keyframe.
    pub(super) fn start(&self) -> Option<(f64, Se2, nalgebra::Matrix3<f64>)> {
        let (stamp, pose) = self.start?;
        let p = START_POSITION_SIGMA * START_POSITION_SIGMA;
        let y = START_YAW_SIGMA * START_YAW_SIGMA;
        Some((
            stamp,
            pose,
            nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(p, p, y)),
        ))
    }

    /// Counts a start of the filter from the smoother.
    pub(super) fn started_filter(&mut self) {
        self.summary.filter_starts += 1;
    }

    /// The given map (the prior).
    pub fn prior(&self) -> &TagMap {
        self.refiner.prior()
    }

    /// What the refinements did so far.
    pub fn summary(&self) -> &RefinementSummary {
        &self.summary
    }

    /// The last refinement, if one succeeded.
    pub fn last(&self) -> Option<&Refinement> {
        self.last.as_ref()
    }
}

/// A map's tag errors against the true tags (the simulator's), over the tags the last
/// refinement placed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TagErrors {
    /// Tags compared.
    pub tags: usize,
    /// Median position error (m).
    pub median_position_m: f64,
    /// Largest position error (m).
    pub max_position_m: f64,
    /// Largest yaw error (deg): the heading of the tag's face normal about the map's z.
    pub max_yaw_deg: f64,
    /// Largest rotation error (deg).
    pub max_rotation_deg: f64,
}

/// A method's map refinement in `metrics.json`: what it did and, in a simulation, the
/// given and the refined map's errors against the true tags.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapRefinementReport {
    /// What the refinements did.
    #[serde(flatten)]
    pub summary: RefinementSummary,
    /// The given map's errors, over the tags the last refinement placed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub given_map_error: Option<TagErrors>,
    /// The last refined map's errors, over the same tags.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined_map_error: Option<TagErrors>,
}

impl MapRefinementReport {
    /// The report of `summary` and the `last` refinement, its maps compared with `truth`
    /// when there is one.
    pub fn new(
        summary: &RefinementSummary,
        last: Option<&Refinement>,
        given: &TagMap,
        truth: Option<&TagMap>,
    ) -> MapRefinementReport {
        let errors = |map: &TagMap| -> Option<TagErrors> {
            let (last, truth) = (last?, truth?);
            let placed: Vec<tagnav_core::MappedTag> = last
                .tags
                .iter()
                .filter(|t| !t.rejected)
                .filter_map(|t| map.get(t.family, t.id).copied())
                .collect();
            let c = tagnav_mapping::compare_maps(&TagMap::new(placed).ok()?, truth)?;
            Some(TagErrors {
                tags: c.tags,
                median_position_m: c.median_m,
                max_position_m: c.max_m,
                max_yaw_deg: c.max_yaw_deg,
                max_rotation_deg: c.max_rotation_deg,
            })
        };
        MapRefinementReport {
            summary: summary.clone(),
            given_map_error: errors(given),
            refined_map_error: last.and_then(|l| errors(&l.map)),
        }
    }
}

impl std::fmt::Display for MapRefinementReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.summary;
        write!(
            f,
            "map refined {} times ({} failed), {:.2} s in all, longest {:.3} s; {} tags placed",
            s.solves, s.failures, s.total_s, s.max_s, s.tags_refined
        )?;
        let e = |x: &Option<TagErrors>| {
            x.map_or("-".to_string(), |e| {
                format!(
                    "median {:.1} cm, max {:.1} cm, max yaw {:.1} deg",
                    100.0 * e.median_position_m,
                    100.0 * e.max_position_m,
                    e.max_yaw_deg
                )
            })
        };
        if self.given_map_error.is_some() || self.refined_map_error.is_some() {
            write!(
                f,
                "; tag error given map {}, refined {}",
                e(&self.given_map_error),
                e(&self.refined_map_error)
            )?;
        }
        if s.moved.is_empty() {
            write!(f, "; no tag looks moved")
        } else {
            write!(f, "; looks moved: {}", s.moved.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ticks(stamp: f64, left: i64, right: i64) -> Odometry {
        Odometry {
            stamp,
            reading: OdometryReading::Ticks { left, right },
        }
    }

    #[test]
    fn dead_reckoning_integrates_ticks_and_forgets_over_a_gap() {
        let robot = RobotConfig::turtlebot2();
        let per_rev = robot.ticks_per_revolution;
        let mut d = DeadReckoning::new(&robot);
        // the first reading is the reference
        assert_eq!(d.add(&ticks(0.0, 0, 0)).unwrap(), Se2::identity());
        // one revolution of both wheels: 2 pi r straight ahead
        let rev = per_rev.round() as i64;
        let p = d.add(&ticks(1.0, rev, rev)).unwrap();
        let travelled = 2.0 * std::f64::consts::PI * robot.wheel_radius * rev as f64 / per_rev;
        assert!((p.x - travelled).abs() < 1e-9 && p.y.abs() < 1e-12 && p.theta.abs() < 1e-12);
        // a gap: the next reading only sets the reference again
        d.forget();
        let q = d.add(&ticks(5.0, 10 * rev, 3 * rev)).unwrap();
        assert_eq!(q, p);
        // the right wheel alone turns the robot left by its travel over the separation
        let r = d.add(&ticks(6.0, 10 * rev, 4 * rev)).unwrap();
        assert!(
            (r.theta - travelled / robot.wheel_separation).abs() < 1e-9,
            "{r:?}"
        );
        // a twist that is not finite is an error, the pose unchanged
        let bad = Odometry {
            stamp: 7.0,
            reading: OdometryReading::Twist {
                v: f64::NAN,
                w: 0.0,
            },
        };
        assert_eq!(d.add(&bad), Err(NonFiniteStep));
    }
}
