//! Arrive on a fresh fix: navigation that knows its position comes from tags.
//!
//! A robot navigating on its own estimate (EKF of wheel odometry and tag measurements)
//! drifts between tag sightings; its forward camera sees only a narrow cone, so near a goal
//! it may see no tag at all and would stop where the *estimate* says the goal is, off by the
//! drift. [`FixSeeker`] watches the approach: once the belief puts the goal within
//! [`FixSeekerConfig::approach_radius`] and the position is stale (more than
//! [`FixSeekerConfig::max_travel_since_fix`] driven since the last accepted tag measurement,
//! or a position standard deviation above [`FixSeekerConfig::max_position_sigma`]), it takes
//! over from the planner: it stops, turns on the spot toward the mapped tag that should be
//! visible with the least turning (face toward the robot, within range, laser line of sight
//! clear), waits there for a fix, tries the next tag after [`FixSeekerConfig::dwell`]
//! seconds, and hands back to the planner as soon as a fix has come. The final approach is
//! then short (under the approach radius), so it adds little drift.
//!
//! The success test of a run is unchanged: it is the true position; this only makes the
//! estimate trustworthy where it matters.

use crate::shape::{bearing, pose_is_finite, scan_points, Shape};
use crate::PlanningError;
use nalgebra::{Point2, Vector2, Vector3};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{Belief, Footprint, LaserScan, MappedTag, VelocityCommand};

/// Settings of the fix seeker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixSeekerConfig {
    /// Belief distance to the goal (m) inside which arrival needs a fresh fix.
    pub approach_radius: f64,
    /// Distance driven since the last fix (m) beyond which the position is stale.
    pub max_travel_since_fix: f64,
    /// Position standard deviation (m, sqrt of the trace of the xy covariance) beyond which
    /// the position is stale.
    pub max_position_sigma: f64,
    /// Half the camera's horizontal field of view (rad).
    pub half_fov: f64,
    /// Farthest distance (m) at which a tag of size 1 m is expected to be detected: a tag
    /// of size `s` counts as in range up to `s * range_per_metre`.
    pub range_per_metre: f64,
    /// Smallest cosine between a tag's face normal and the direction to the robot.
    pub min_facing_cos: f64,
    /// How close (rad) the tag's bearing must be to straight ahead before waiting.
    pub aim_tolerance: f64,
    /// Turn rate when aiming (rad/s; also capped by the robot's limit).
    pub turn_rate: f64,
    /// Seconds to wait facing a tag for a fix before trying another.
    pub dwell: f64,
    /// Clearance (m) the outline, swept round on the spot, must keep from the laser's points
    /// for the seeker to turn; otherwise the planner keeps control.
    pub turn_clearance: f64,
    /// The robot's outline.
    pub footprint: Footprint,
}

/// Default approach radius (m): a few goal tolerances, so the last stretch after the fix is
/// about a second and a half of driving.
pub const DEFAULT_APPROACH_RADIUS: f64 = 0.35;
/// Default stale distance (m): beyond the approach radius, so the final approach after a
/// fix never needs a second one; drift over it is millimetres.
pub const DEFAULT_MAX_TRAVEL_SINCE_FIX: f64 = 0.5;
/// Default stale sigma (m): a third of the 0.1 m goal tolerance.
pub const DEFAULT_MAX_POSITION_SIGMA: f64 = 0.03;

impl FixSeekerConfig {
    /// Defaults for a camera of focal length `fx` and half-width `cx` (pixels) on a robot
    /// with this footprint: the field of view from the pinhole, 30 px per tag side at the
    /// farthest range (a sharp-image detection with margin).
    pub fn new(fx: f64, cx: f64, footprint: Footprint) -> Self {
        Self {
            approach_radius: DEFAULT_APPROACH_RADIUS,
            max_travel_since_fix: DEFAULT_MAX_TRAVEL_SINCE_FIX,
            max_position_sigma: DEFAULT_MAX_POSITION_SIGMA,
            half_fov: (cx / fx).atan(),
            range_per_metre: fx / 30.0,
            min_facing_cos: 0.4,
            aim_tolerance: 0.12,
            turn_rate: 1.2,
            dwell: 1.0,
            turn_clearance: 0.03,
            footprint,
        }
    }

    fn validate(&self) -> Result<(), PlanningError> {
        crate::error::require_positive(&[
            ("approach_radius", self.approach_radius),
            ("max_travel_since_fix", self.max_travel_since_fix),
            ("max_position_sigma", self.max_position_sigma),
            ("half_fov", self.half_fov),
            ("range_per_metre", self.range_per_metre),
            ("aim_tolerance", self.aim_tolerance),
            ("turn_rate", self.turn_rate),
            ("dwell", self.dwell),
            ("footprint", self.footprint.circumscribed_radius()),
        ])?;
        for (name, v) in [
            ("min_facing_cos", self.min_facing_cos),
            ("turn_clearance", self.turn_clearance),
        ] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return Err(PlanningError::InvalidParameter {
                    name,
                    value: v,
                    reason: "must be within 0..1",
                });
            }
        }
        if self.aim_tolerance >= self.half_fov {
            return Err(PlanningError::InvalidParameter {
                name: "aim_tolerance",
                value: self.aim_tolerance,
                reason: "must be below half the field of view",
            });
        }
        Ok(())
    }
}

/// A mapped tag as the seeker sees it: centre on the floor plan, face normal, size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// Centre (map, m).
    pub centre: Point2<f64>,
    /// Unit normal of the face, pointing into the free space (map).
    pub normal: Vector2<f64>,
    /// Side of the tag's border square (m).
    pub size: f64,
}

impl Landmark {
    /// From a tag of the map: its centre and its face normal (tag z) projected on the floor.
    /// `None` for a tag lying flat (normal within 30 degrees of vertical).
    pub fn from_tag(tag: &MappedTag) -> Option<Self> {
        let n = tag.map_from_tag.rotation.rotate(&Vector3::z());
        let flat = Vector2::new(n.x, n.y);
        let len = flat.norm();
        (len > 0.5).then(|| Landmark {
            centre: Point2::new(
                tag.map_from_tag.translation.x,
                tag.map_from_tag.translation.y,
            ),
            normal: flat / len,
            size: tag.size,
        })
    }
}

/// What the seeker is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SeekState {
    /// The planner drives.
    Idle,
    /// Turning toward, or waiting in front of, landmark `index`.
    Aiming {
        /// Landmark index.
        index: usize,
        /// Stamp since when it has been straight ahead (within the aim tolerance).
        aimed: Option<f64>,
    },
    /// No landmark should be visible from here: turning slowly on the spot.
    Scanning,
}

/// The arrive-on-a-fresh-fix supervisor; see the module docs.
#[derive(Debug, Clone)]
pub struct FixSeeker {
    config: FixSeekerConfig,
    shape: Shape,
    landmarks: Vec<Landmark>,
    travelled: f64,
    last_pos: Option<Point2<f64>>,
    state: SeekState,
    /// Landmarks tried without a fix since the last fix.
    tried: Vec<usize>,
}

impl FixSeeker {
    /// A seeker for these tags.
    pub fn new(config: FixSeekerConfig, tags: &[MappedTag]) -> Result<Self, PlanningError> {
        config.validate()?;
        Ok(Self {
            shape: Shape::new(config.footprint),
            landmarks: tags.iter().filter_map(Landmark::from_tag).collect(),
            config,
            travelled: 0.0,
            last_pos: None,
            state: SeekState::Idle,
            tried: Vec::new(),
        })
    }

    /// The landmarks in use.
    pub fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    /// What it is doing.
    pub fn state(&self) -> SeekState {
        self.state
    }

    /// Distance driven (m, by the belief) since the last fix.
    pub fn travelled_since_fix(&self) -> f64 {
        self.travelled
    }

    /// To be called when a tag measurement was fused into the belief.
    pub fn on_fix(&mut self) {
        self.travelled = 0.0;
        self.tried.clear();
        self.state = SeekState::Idle;
    }

    /// Whether landmark `l` should be detectable from `belief`'s pose if the robot turned to
    /// it, and its bearing in the base frame (rad).
    fn visible_bearing(
        &self,
        l: &Landmark,
        belief: &Belief,
        points: &[Point2<f64>],
    ) -> Option<f64> {
        let pose = belief.map_from_base;
        let to_robot = Vector2::new(pose.x, pose.y) - l.centre.coords;
        let d = to_robot.norm();
        if d < 1e-6 || d > l.size * self.config.range_per_metre {
            return None;
        }
        if l.normal.dot(&to_robot) < self.config.min_facing_cos * d {
            return None;
        }
        let b = wrap_angle(bearing(-to_robot) - pose.theta);
        // laser line of sight: no return well short of the tag within a beam's width
        let (s, c) = b.sin_cos();
        let blocked = points.iter().any(|p| {
            let along = c * p.x + s * p.y;
            let across = -s * p.x + c * p.y;
            along > 0.0 && along < d - 0.1 && across.abs() < 0.03 + 0.02 * along
        });
        (!blocked).then_some(b)
    }

    /// The best landmark to turn to: visible, not tried, least turning to bring into view.
    fn pick(&self, belief: &Belief, points: &[Point2<f64>]) -> Option<usize> {
        self.landmarks
            .iter()
            .enumerate()
            .filter(|(i, _)| !self.tried.contains(i))
            .filter_map(|(i, l)| {
                self.visible_bearing(l, belief, points)
                    .map(|b| (i, b.abs()))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// Whether the position needs a fix before arriving at `goal`.
    pub fn needs_fix(&self, belief: &Belief, goal: Point2<f64>) -> bool {
        let pose = belief.map_from_base;
        let near = (Point2::new(pose.x, pose.y) - goal).norm() < self.config.approach_radius;
        let c = belief.covariance;
        let sigma = (c[(0, 0)] + c[(1, 1)]).max(0.0).sqrt();
        near && (self.travelled > self.config.max_travel_since_fix
            || sigma.is_nan()
            || sigma > self.config.max_position_sigma)
    }

    /// Once per control period, before the planner: `Some(command)` to take over, `None` to
    /// let the planner drive. `max_w` is the robot's turn-rate limit.
    pub fn command(
        &mut self,
        belief: &Belief,
        scan: &LaserScan,
        goal: Point2<f64>,
        max_w: f64,
    ) -> Option<VelocityCommand> {
        let pose = belief.map_from_base;
        if !pose_is_finite(&pose) {
            return None;
        }
        let pos = Point2::new(pose.x, pose.y);
        if let Some(last) = self.last_pos {
            self.travelled += (pos - last).norm();
        }
        self.last_pos = Some(pos);
        if !self.needs_fix(belief, goal) {
            self.state = SeekState::Idle;
            return None;
        }
        let points = scan_points(scan);
        // turning on the spot must not sweep the outline into anything
        let room = points
            .iter()
            .map(|p| p.coords.norm())
            .fold(f64::INFINITY, f64::min);
        if room < self.shape.circumscribed_radius() + self.config.turn_clearance {
            self.state = SeekState::Idle;
            return None;
        }
        let now = belief.stamp;
        if let SeekState::Aiming {
            index,
            aimed: Some(t0),
        } = self.state
        {
            if now - t0 > self.config.dwell {
                // faced it and waited without a fix: try another one
                self.tried.push(index);
                self.state = SeekState::Idle;
            }
        }
        // keep the current target while it stays visible, else pick (or scan)
        let current = match self.state {
            SeekState::Aiming { index, aimed } => self
                .landmarks
                .get(index)
                .and_then(|l| self.visible_bearing(l, belief, &points))
                .map(|b| (index, aimed, b)),
            _ => None,
        };
        let target = current.or_else(|| {
            self.pick(belief, &points).and_then(|i| {
                self.landmarks
                    .get(i)
                    .and_then(|l| self.visible_bearing(l, belief, &points))
                    .map(|b| (i, None, b))
            })
        });
        let rate = self.config.turn_rate.min(max_w);
        let w = match target {
            Some((index, aimed, b)) => {
                let on = b.abs() <= self.config.aim_tolerance;
                self.state = SeekState::Aiming {
                    index,
                    aimed: if on { aimed.or(Some(now)) } else { None },
                };
                if on {
                    0.0
                } else {
                    (2.0 * b).clamp(-rate, rate)
                }
            }
            None => {
                self.tried.clear();
                self.state = SeekState::Scanning;
                0.5 * rate
            }
        };
        Some(VelocityCommand::new(0.0, w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::{LocalizationStatus, Se2, Se3, TagFamilyKind};

    fn wall_tag(id: u32, x: f64, y: f64, normal_yaw: f64) -> MappedTag {
        // tag z along the normal, tag y up: rotation with columns (x, y, z) of the tag axes
        let (s, c) = normal_yaw.sin_cos();
        let z = Vector3::new(c, s, 0.0);
        let yv = Vector3::z();
        let xv = yv.cross(&z);
        let r = nalgebra::Matrix3::from_columns(&[xv, yv, z]);
        MappedTag {
            family: TagFamilyKind::Tag36h11,
            id,
            size: 0.14,
            map_from_tag: Se3::from_rt(&r, &Vector3::new(x, y, 0.15)),
            position_sigma: None,
        }
    }

    fn belief(x: f64, y: f64, th: f64, t: f64, sigma: f64) -> Belief {
        Belief {
            stamp: t,
            map_from_base: Se2::new(x, y, th),
            covariance: nalgebra::Matrix3::identity() * sigma * sigma * 0.5,
            status: LocalizationStatus::Localized,
        }
    }

    fn empty_scan() -> LaserScan {
        LaserScan {
            stamp: 0.0,
            angle_min: 0.0,
            angle_increment: std::f64::consts::PI / 180.0,
            range_min: 0.12,
            range_max: 3.5,
            ranges: vec![None; 360],
        }
    }

    fn seeker(tags: &[MappedTag]) -> FixSeeker {
        FixSeeker::new(
            FixSeekerConfig::new(615.0, 320.0, Footprint::burger()),
            tags,
        )
        .unwrap()
    }

    #[test]
    fn landmark_normal_is_the_tag_face() {
        let l = Landmark::from_tag(&wall_tag(0, 5.0, 2.0, std::f64::consts::PI)).unwrap();
        assert!((l.normal - Vector2::new(-1.0, 0.0)).norm() < 1e-9);
        assert!((l.centre - Point2::new(5.0, 2.0)).norm() < 1e-9);
    }

    #[test]
    fn far_from_the_goal_or_fresh_it_lets_the_planner_drive() {
        let tags = [wall_tag(0, 5.0, 2.0, std::f64::consts::PI)];
        let mut s = seeker(&tags);
        let scan = empty_scan();
        let goal = Point2::new(4.0, 2.0);
        // far away
        assert!(s
            .command(&belief(1.0, 2.0, 0.0, 0.0, 0.01), &scan, goal, 2.8)
            .is_none());
        // drive 2 m toward the goal without a fix, then arrive near it: stale -> takes over
        for k in 1..=25 {
            let x = 1.0 + 0.11 * k as f64;
            let _ = s.command(&belief(x, 2.0, 0.0, 0.1 * k as f64, 0.01), &scan, goal, 2.8);
        }
        assert!(s.travelled_since_fix() > 2.0);
        let c = s.command(&belief(3.8, 2.0, 0.0, 3.0, 0.01), &scan, goal, 2.8);
        assert!(c.is_some());
        // a fix: fresh again, planner drives
        s.on_fix();
        assert!(s
            .command(&belief(3.8, 2.0, 0.0, 3.1, 0.01), &scan, goal, 2.8)
            .is_none());
        // fresh by distance but too uncertain: takes over
        assert!(s
            .command(&belief(3.8, 2.0, 0.0, 3.2, 0.05), &scan, goal, 2.8)
            .is_some());
    }

    #[test]
    fn turns_toward_the_visible_tag_and_waits_facing_it() {
        // tags: one behind-left facing the robot, one to the right facing away (invisible)
        let tags = [
            wall_tag(0, 1.0, 3.0, -std::f64::consts::FRAC_PI_2), // faces -y, robot is below
            wall_tag(1, 3.0, 1.0, -std::f64::consts::FRAC_PI_2), // faces -y, robot is above
        ];
        let mut s = seeker(&tags);
        let scan = empty_scan();
        let goal = Point2::new(2.0, 2.0);
        let b = belief(2.0, 2.0, 0.0, 0.0, 0.1);
        let c = s.command(&b, &scan, goal, 2.8).unwrap();
        assert_eq!(c.v, 0.0);
        // tag 0 is at bearing 135 deg: turn left
        assert!(c.w > 0.0, "{c:?}");
        assert_eq!(
            s.state(),
            SeekState::Aiming {
                index: 0,
                aimed: None
            }
        );
        // facing it (bearing 135 deg): wait still
        let th = 0.75 * std::f64::consts::PI;
        let c = s
            .command(&belief(2.0, 2.0, th, 0.5, 0.1), &scan, goal, 2.8)
            .unwrap();
        assert_eq!((c.v, c.w), (0.0, 0.0));
        // no fix within the dwell: nothing else visible -> scans on the spot
        let c = s
            .command(&belief(2.0, 2.0, th, 1.6, 0.1), &scan, goal, 2.8)
            .unwrap();
        assert_eq!(s.state(), SeekState::Scanning);
        assert!(c.w > 0.0);
    }

    #[test]
    fn a_tag_behind_a_laser_return_is_not_aimed_at() {
        let tags = [wall_tag(0, 2.0, 4.0, -std::f64::consts::FRAC_PI_2)];
        let mut s = seeker(&tags);
        let mut scan = empty_scan();
        // an obstacle 1 m straight ahead (+y) of a robot facing +x: beam 90
        scan.ranges[90] = Some(1.0);
        let b = belief(2.0, 2.0, 0.0, 0.0, 0.1);
        let c = s.command(&b, &scan, Point2::new(2.0, 2.1), 2.8).unwrap();
        assert_eq!(s.state(), SeekState::Scanning);
        assert!(c.w > 0.0 && c.v == 0.0);
    }

    #[test]
    fn no_turning_when_the_outline_would_sweep_into_something() {
        let tags = [wall_tag(0, 2.0, 4.0, -std::f64::consts::FRAC_PI_2)];
        let mut s = seeker(&tags);
        let mut scan = empty_scan();
        scan.ranges[180] = Some(0.13);
        let b = belief(2.0, 2.0, 0.0, 0.0, 0.1);
        assert!(s.command(&b, &scan, Point2::new(2.0, 2.1), 2.8).is_none());
    }

    #[test]
    fn bad_settings_are_refused() {
        let mut c = FixSeekerConfig::new(615.0, 320.0, Footprint::burger());
        c.dwell = 0.0;
        assert!(matches!(
            FixSeeker::new(c, &[]),
            Err(PlanningError::InvalidParameter { name: "dwell", .. })
        ));
        let mut c = FixSeekerConfig::new(615.0, 320.0, Footprint::burger());
        c.aim_tolerance = 1.0;
        assert!(matches!(
            FixSeeker::new(c, &[]),
            Err(PlanningError::InvalidParameter {
                name: "aim_tolerance",
                ..
            })
        ));
    }
}
