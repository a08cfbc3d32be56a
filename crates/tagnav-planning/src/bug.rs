//! Bug-0 (as the thesis describes it), Bug-1 and Bug-2 (Lumelsky and Stepanov 1987).
//!
//! All three alternate two behaviours: *go to goal* (turn toward the goal and drive
//! straight) and *follow the boundary* of the obstacle met ([`crate::boundary`]). They
//! differ in when they leave the boundary:
//! - **Bug-0** (thesis section 2.2.2, steps 1-2): as soon as the robot can head toward the
//!   goal with no obstacle in the way.
//! - **Bug-1**: after going once all around the obstacle from the hit point H, remembering
//!   the boundary point L nearest the goal; it then goes back along the boundary (the
//!   shorter way) to L and leaves there.
//! - **Bug-2**: on meeting the M-line (start to goal) again at a point nearer the goal than
//!   H, with the way toward the goal free.
//!
//! Loops are detected: Bug-0 meeting an obstacle again at a hit point it already used (or
//! making no progress for a while) flips its following side; Bug-1/Bug-2 coming back to H
//! without a leave point flip side too (Bug-2 then leaves on the M-line with a shorter free
//! way toward the goal, as the classic rule), so no run circles for ever.

use crate::boundary::{stopping_speed, Side, WallFollower};
use crate::shape::{bearing, goal_in_base, pose_is_finite, PoseHistory, Shape};
use crate::{Planner, PlanningError};
use nalgebra::Point2;
use tagnav_core::plane::point_segment_distance;
use tagnav_core::{Belief, Footprint, LaserScan, MotionLimits, VelocityCommand};

/// Gain from heading error (rad) to yaw rate when going to the goal (1/s).
const GOAL_HEADING_GAIN: f64 = 2.5;

/// How a Bug planner chooses its following side at a hit point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TurnRule {
    /// Always turn left (obstacle kept on the right), as the thesis's runs did.
    Left,
    /// Always turn right.
    Right,
    /// Turn to the side whose nearest free direction is closer to the goal bearing.
    TowardGoal,
}

/// Settings of the Bug planners.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BugConfig {
    /// Speed and acceleration limits.
    pub limits: MotionLimits,
    /// The robot's outline.
    pub footprint: Footprint,
    /// Distance the outline keeps from obstacles when stopping (m).
    pub safety_margin: f64,
    /// Distance kept between the base origin and the followed boundary (m).
    pub wall_distance: f64,
    /// Free distance ahead of the outline below which an obstacle is "met" (m).
    pub hit_distance: f64,
    /// Free distance toward the goal needed to leave a boundary (m; or the goal distance if
    /// shorter).
    pub leave_distance: f64,
    /// Distance to the goal counted as arrived (m).
    pub goal_tolerance: f64,
    /// Side choice at hit points.
    pub turn: TurnRule,
    /// Seconds without moving 0.1 m before the robot counts as stuck (it then follows the
    /// other way).
    pub stall_time: f64,
}

impl BugConfig {
    /// Defaults for a robot: wall distance = circumscribed radius + 0.08 m (narrow enough to
    /// keep to one side of the course's 0.5 m gaps).
    pub fn new(limits: MotionLimits, footprint: Footprint) -> Self {
        let r = footprint.circumscribed_radius();
        Self {
            limits,
            footprint,
            safety_margin: 0.03,
            wall_distance: r + 0.08,
            hit_distance: r + 0.05,
            leave_distance: 1.2,
            goal_tolerance: 0.04,
            turn: TurnRule::TowardGoal,
            stall_time: 8.0,
        }
    }

    fn validate(&self) -> Result<(), PlanningError> {
        let checks: [(&'static str, f64); 10] = [
            ("max_v", self.limits.max_v),
            ("max_w", self.limits.max_w),
            ("max_acc_v", self.limits.max_acc_v),
            ("max_acc_w", self.limits.max_acc_w),
            ("footprint", self.footprint.circumscribed_radius()),
            ("wall_distance", self.wall_distance),
            ("hit_distance", self.hit_distance),
            ("leave_distance", self.leave_distance),
            ("goal_tolerance", self.goal_tolerance),
            ("stall_time", self.stall_time),
        ];
        crate::error::require_positive(&checks)?;
        if !(self.safety_margin.is_finite() && self.safety_margin >= 0.0) {
            return Err(PlanningError::InvalidParameter {
                name: "safety_margin",
                value: self.safety_margin,
                reason: "must be non-negative and finite",
            });
        }
        if self.wall_distance <= self.footprint.circumscribed_radius() {
            return Err(PlanningError::InvalidParameter {
                name: "wall_distance",
                value: self.wall_distance,
                reason: "must exceed the footprint's circumscribed radius",
            });
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Variant {
    Bug0,
    Bug1,
    Bug2,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Bug1Phase {
    /// Going all around, recording the nearest point.
    Circle,
    /// Going to the recorded leave point.
    ToLeave,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Follow {
    side: Side,
    hit: Point2<f64>,
    hit_goal_distance: f64,
    travelled: f64,
    /// Bug-1: nearest point to the goal so far, its goal distance, and the travel at it.
    best: Point2<f64>,
    best_goal_distance: f64,
    travel_at_best: f64,
    phase: Bug1Phase,
    /// Whether the robot has left the hit point's neighbourhood since the hit.
    left_hit: bool,
    /// Whether `hit` has been moved onto the settled following track (see
    /// [`ANCHOR_TRAVEL`]).
    anchored: bool,
    /// `travelled` when H was anchored (Bug-1 measures its loop from there).
    loop_from: f64,
    /// Bug-2: went all round once without a leave point; now leaves on the M-line with
    /// only [`RELAXED_LEAVE`] free toward the goal.
    relaxed: bool,
}

impl Follow {
    /// Follows the boundary the other way round, the loop bookkeeping restarted.
    fn turn_back(&mut self) {
        self.side = self.side.flipped();
        self.left_hit = false;
        self.travelled = 0.0;
        self.loop_from = 0.0;
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    ToGoal,
    Follow(Follow),
}

/// The machinery shared by the three Bug planners.
#[derive(Debug, Clone)]
struct Bug {
    variant: Variant,
    config: BugConfig,
    shape: Shape,
    mode: Mode,
    start: Option<Point2<f64>>,
    last_pos: Option<Point2<f64>>,
    hits: Vec<Point2<f64>>,
    flip: bool,
    /// Set after a loop: leaving also needs being nearer the goal than at the hit point.
    strict: bool,
    history: std::collections::VecDeque<(f64, Point2<f64>)>,
    goal: Option<Point2<f64>>,
    poses: PoseHistory,
}

/// Radius around a hit point counted as "back at the hit point" (m).
const RETURN_RADIUS: f64 = 0.2;
/// Travel along the boundary (m) after which Bug-1's point H, that "back at the hit point"
/// (the loop closed) is measured from, moves to where the robot is: by then the follower has settled at its wall
/// distance and onto the boundary it will really go round (from a corner hit in a narrow
/// gap it may follow the other side's obstacle), so a full loop passes within centimetres
/// of H. The position of the hit itself was up to the hit distance off that track and,
/// after a side switch in a gap, not on the loop at all (Bug-1 then circled for ever).
const ANCHOR_TRAVEL: f64 = 0.4;
/// Distance from the M-line counted as on it (m).
const M_LINE_TOLERANCE: f64 = 0.06;
/// Free way toward the goal (m) that lets Bug-2 leave at an M-line point after a whole
/// loop found none with the full `leave_distance` (another obstacle close behind this one
/// across the M-line, as the long wall above the U): the classic rule, leave if the robot
/// can move toward the goal; it then meets the other obstacle and follows that one.
const RELAXED_LEAVE: f64 = 0.3;

/// Where the robot is on its way, for the boundary-following rules.
#[derive(Debug, Clone, Copy)]
struct Progress {
    /// Position now (map).
    pos: Point2<f64>,
    /// Where the run started (one end of Bug-2's M-line).
    start: Point2<f64>,
    /// The goal (map).
    goal: Point2<f64>,
    /// Distance moved since the previous call (m).
    step: f64,
    /// Free way toward the goal (m).
    free_to_goal: f64,
    /// Distance to the goal (m).
    goal_distance: f64,
}

impl Bug {
    fn new(variant: Variant, config: BugConfig) -> Result<Self, PlanningError> {
        config.validate()?;
        Ok(Self {
            variant,
            config,
            shape: Shape::new(config.footprint),
            mode: Mode::ToGoal,
            start: None,
            last_pos: None,
            hits: Vec::new(),
            flip: false,
            strict: false,
            history: std::collections::VecDeque::new(),
            goal: None,
            poses: PoseHistory::default(),
        })
    }

    fn reset(&mut self) {
        self.mode = Mode::ToGoal;
        self.start = None;
        self.last_pos = None;
        self.hits.clear();
        self.flip = false;
        self.strict = false;
        self.history.clear();
        self.goal = None;
        self.poses.clear();
    }

    fn follower(&self, side: Side) -> WallFollower {
        WallFollower::new(
            side,
            self.config.wall_distance,
            self.config.safety_margin,
            self.shape,
            self.config.limits,
        )
    }

    /// The side to turn to at a hit: rule, then loop flips.
    fn choose_side(&self, points: &[Point2<f64>], goal_bearing: f64) -> Side {
        let side = match self.config.turn {
            TurnRule::Left => Side::Right,
            TurnRule::Right => Side::Left,
            TurnRule::TowardGoal => {
                let need = self.config.leave_distance;
                let mut side = Side::Right;
                for k in 1..=36 {
                    let d = (k as f64 * 5.0).to_radians();
                    if self
                        .shape
                        .free_distance(points, goal_bearing + d, self.config.safety_margin)
                        > need
                    {
                        side = Side::Right; // free to the left: turn left, obstacle on the right
                        break;
                    }
                    if self
                        .shape
                        .free_distance(points, goal_bearing - d, self.config.safety_margin)
                        > need
                    {
                        side = Side::Left;
                        break;
                    }
                }
                side
            }
        };
        if self.flip {
            side.flipped()
        } else {
            side
        }
    }

    fn command(&mut self, belief: &Belief, scan: &LaserScan, goal: Point2<f64>) -> VelocityCommand {
        let pose = belief.map_from_base;
        if !pose_is_finite(&pose) || !goal.x.is_finite() || !goal.y.is_finite() {
            return VelocityCommand::stop();
        }
        if self.goal.is_some_and(|g| (g - goal).norm() > 1e-9) {
            self.reset();
        }
        self.goal = Some(goal);
        let pos = Point2::new(pose.x, pose.y);
        let start = *self.start.get_or_insert(pos);
        let step = self.last_pos.map_or(0.0, |p| (pos - p).norm());
        self.last_pos = Some(pos);
        self.poses.push(belief.stamp, pose);
        let (points, _) = self.poses.scan_points_now(scan, &pose);
        let g = goal_in_base(&pose, goal);
        let goal_distance = g.coords.norm();
        if goal_distance < self.config.goal_tolerance {
            return VelocityCommand::stop();
        }
        let goal_bearing = bearing(g.coords);
        let margin = self.config.safety_margin;

        self.check_stall(belief.stamp, pos);
        let free_to_goal = self.shape.free_distance(&points, goal_bearing, margin);
        if let Mode::Follow(mut f) = self.mode {
            let progress = Progress {
                pos,
                start,
                goal,
                step,
                free_to_goal,
                goal_distance,
            };
            if self.leaves_boundary(&mut f, &progress) {
                self.mode = Mode::ToGoal;
            } else {
                self.mode = Mode::Follow(f);
                return self.follower(f.side).command(&points, f64::INFINITY);
            }
        }
        // Go to goal, or start following the obstacle met on the way.
        let hit_free = self.config.hit_distance - self.shape.half_length();
        if free_to_goal < hit_free.min(goal_distance) {
            return self.start_following(&points, goal_bearing, pos, goal);
        }
        self.go_to_goal(&points, goal_bearing, goal_distance)
    }

    /// Watchdog: no 0.1 m of movement within `stall_time` -> stuck; follow the other way
    /// and leave only nearer the goal.
    fn check_stall(&mut self, stamp: f64, pos: Point2<f64>) {
        self.history.push_back((stamp, pos));
        while self
            .history
            .front()
            .is_some_and(|(t, _)| stamp - t > self.config.stall_time)
        {
            self.history.pop_front();
        }
        let span = self.history.front().map_or(0.0, |(t, _)| stamp - t);
        let spread = self
            .history
            .iter()
            .map(|(_, p)| (p - pos).norm())
            .fold(0.0, f64::max);
        if span > 0.9 * self.config.stall_time && spread < 0.1 {
            self.history.clear();
            self.flip = !self.flip;
            self.strict = true;
            if let Mode::Follow(f) = &mut self.mode {
                f.turn_back();
                f.anchored = false;
                f.hit = pos;
            }
        }
    }

    /// One step of boundary following: the variant's leave rule (Bug-0: a free way toward
    /// the goal; Bug-1: round the whole boundary, then back to its point nearest the goal;
    /// Bug-2: the M-line nearer the goal than the hit point), with the loop guards. Returns
    /// whether the robot leaves the boundary now.
    fn leaves_boundary(&self, f: &mut Follow, at: &Progress) -> bool {
        let leave_need = self.config.leave_distance.min(at.goal_distance);
        f.travelled += at.step;
        if self.variant == Variant::Bug1 && !f.anchored && f.travelled >= ANCHOR_TRAVEL {
            // Bug-1: H onto the settled track; the loop bookkeeping restarts there (the
            // loop from H round to H covers the whole boundary again). Bug-0 and Bug-2
            // only use H as a loop guard and keep the hit position.
            f.anchored = true;
            f.left_hit = false;
            f.hit = at.pos;
            f.loop_from = f.travelled;
            f.travel_at_best = f.travelled;
            f.best = at.pos;
            f.best_goal_distance = (at.goal - at.pos).norm();
        }
        if (at.pos - f.hit).norm() > 2.0 * RETURN_RADIUS {
            f.left_hit = true;
        }
        let back_at_hit = (f.anchored || self.variant != Variant::Bug1)
            && f.left_hit
            && (at.pos - f.hit).norm() < RETURN_RADIUS;
        let way_free = at.free_to_goal >= leave_need;
        let d_goal_map = (at.goal - at.pos).norm();
        let mut leave = false;
        match self.variant {
            Variant::Bug0 => {
                leave = way_free
                    && f.travelled > 0.15
                    && (!self.strict || d_goal_map < f.hit_goal_distance - 0.2);
                if back_at_hit && !leave {
                    f.turn_back();
                }
            }
            Variant::Bug1 => {
                if d_goal_map < f.best_goal_distance {
                    f.best = at.pos;
                    f.best_goal_distance = d_goal_map;
                    f.travel_at_best = f.travelled;
                }
                match f.phase {
                    Bug1Phase::Circle => {
                        let around = f.travelled - f.loop_from;
                        if back_at_hit && around > 1.0 {
                            f.phase = Bug1Phase::ToLeave;
                            // the shorter way back to L along the boundary
                            if f.travel_at_best - f.loop_from > 0.5 * around {
                                f.side = f.side.flipped();
                            }
                        }
                    }
                    Bug1Phase::ToLeave => {
                        if (at.pos - f.best).norm() < RETURN_RADIUS && way_free {
                            leave = true;
                        }
                    }
                }
            }
            Variant::Bug2 => {
                let on_m_line =
                    point_segment_distance(&at.pos, &at.start, &at.goal).0 < M_LINE_TOLERANCE;
                let free_enough = way_free
                    || (f.relaxed && at.free_to_goal >= RELAXED_LEAVE.min(at.goal_distance));
                if on_m_line
                    && d_goal_map < f.hit_goal_distance - 0.1
                    && free_enough
                    && f.travelled > 0.2
                {
                    leave = true;
                } else if back_at_hit {
                    // went all round without a leave point: try the other way, and
                    // accept a shorter free way toward the goal
                    f.turn_back();
                    f.relaxed = true;
                }
            }
        }
        leave
    }

    /// An obstacle is in the way: choose the side (Bug-0 remembers its hit points and flips
    /// on a loop) and start following its boundary.
    fn start_following(
        &mut self,
        points: &[Point2<f64>],
        goal_bearing: f64,
        pos: Point2<f64>,
        goal: Point2<f64>,
    ) -> VelocityCommand {
        let side = self.choose_side(points, goal_bearing);
        if self.variant == Variant::Bug0 {
            if self
                .hits
                .iter()
                .any(|h| (h - pos).norm() < 1.5 * RETURN_RADIUS)
            {
                // met this obstacle here before: a loop; go the other way this time and
                // leave only nearer the goal than this hit point
                self.flip = !self.flip;
                self.strict = true;
            }
            self.hits.push(pos);
        }
        let side = if self.variant == Variant::Bug0 {
            self.choose_side(points, goal_bearing)
        } else {
            side
        };
        let d_goal_map = (goal - pos).norm();
        let f = Follow {
            side,
            hit: pos,
            hit_goal_distance: d_goal_map,
            travelled: 0.0,
            best: pos,
            best_goal_distance: d_goal_map,
            travel_at_best: 0.0,
            phase: Bug1Phase::Circle,
            left_hit: false,
            anchored: false,
            loop_from: 0.0,
            relaxed: false,
        };
        self.mode = Mode::Follow(f);
        self.follower(side).command(points, f64::INFINITY)
    }

    fn go_to_goal(
        &self,
        points: &[Point2<f64>],
        goal_bearing: f64,
        goal_distance: f64,
    ) -> VelocityCommand {
        let l = self.config.limits;
        let w = (GOAL_HEADING_GAIN * goal_bearing).clamp(-l.max_w, l.max_w);
        let free = self
            .shape
            .free_distance(points, 0.0, self.config.safety_margin);
        let c = goal_bearing.cos().max(0.0);
        let v = if goal_bearing.abs() > 0.6 {
            0.0
        } else {
            (l.max_v * c * c)
                .min(stopping_speed(free, l.max_acc_v))
                .min(2.0 * free)
                .min(1.5 * goal_distance + 0.05)
        };
        VelocityCommand::new(v, w)
    }
}

macro_rules! bug_planner {
    ($name:ident, $variant:expr, $label:literal, $doc:literal) => {
        #[doc = $doc]
        #[derive(Debug, Clone)]
        pub struct $name(Bug);

        impl $name {
            /// A planner with these settings.
            pub fn new(config: BugConfig) -> Result<Self, PlanningError> {
                Ok(Self(Bug::new($variant, config)?))
            }
        }

        impl Planner for $name {
            fn name(&self) -> &str {
                $label
            }
            fn command(
                &mut self,
                belief: &Belief,
                scan: &LaserScan,
                goal: Point2<f64>,
            ) -> VelocityCommand {
                self.0.command(belief, scan, goal)
            }
            fn reset(&mut self) {
                self.0.reset();
            }
        }
    };
}

bug_planner!(
    Bug0,
    Variant::Bug0,
    "bug0",
    "Bug-0: leave the boundary as soon as the way to the goal is free."
);
bug_planner!(
    Bug1,
    Variant::Bug1,
    "bug1",
    "Bug-1: circle the obstacle, leave at its point nearest the goal."
);
bug_planner!(
    Bug2,
    Variant::Bug2,
    "bug2",
    "Bug-2: leave where the M-line is met nearer the goal."
);
