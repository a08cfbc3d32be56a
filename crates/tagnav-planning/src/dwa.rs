//! The Dynamic Window Approach (Fox, Burgard and Thrun 1997; thesis eq. 2.7-2.12), on the
//! laser's points and the robot's real outline, with a grid path as its heading target.
//!
//! Each control period of `dt` seconds:
//! 1. **Dynamic window** (eq. 2.7-2.8): the velocities reachable within `dt` from the current
//!    `(v_c, w_c)` under the acceleration limits, cut to the robot's limits:
//!    `v in [v_c - a_v dt, v_c + a_v dt] ∩ [0, v_max]`, `w in [w_c - a_w dt, w_c + a_w dt] ∩ [-w_max, w_max]`.
//! 2. **Rollouts** (eq. 2.9-2.11): each sampled `(v, w)` held for the horizon gives a circular
//!    arc `x = v/w sin(wt)`, `y = v/w (1 - cos(wt))`, `theta = wt`. At every rollout step
//!    the outline (rectangle for the Burger) is placed on the arc and its distance to each
//!    laser point is taken; the first step where it comes within the safety margin ends
//!    the arc at `dist` metres and `ang` radians along it.
//! 3. **Admissible velocities** (Fox et al. eq. 4): the robot must be able to stop before the
//!    hit: `v <= sqrt(2 dist' a_v)` and `|w| <= sqrt(2 ang' a_w)`, where `dist'`, `ang'` are
//!    what is left after the one control period that passes before braking can start.
//! 4. **Score** (eq. 2.12): `alpha heading + beta clearance + gamma velocity`, each in
//!    `[0, 1]`: `heading = 1 - |angle to target| / pi` at the pose the arc reaches after the
//!    heading time, `clearance = min(c - margin, c_max) / c_max` with `c` the smallest
//!    outline-to-point distance along the arc, `velocity = v / v_max`.
//!
//! The target is not the goal itself but a point on the shortest path to it through an
//! occupancy grid the planner builds from its scans as it goes ([`crate::grid`]; no prior
//! map); this removes the local minima that made the thesis's DWA loop. If the robot still
//! makes no progress (stall or oscillation), the planner follows the boundary for a while
//! ([`crate::boundary`]), and when only stopping is admissible it rotates on the spot or
//! backs out.

use crate::boundary::{Side, WallFollower};
use crate::grid::OccupancyGrid;
use crate::shape::{bearing, goal_in_base, pose_is_finite, scan_points, PoseHistory, Shape};
use crate::{Planner, PlanningError};
use nalgebra::Point2;
use std::collections::VecDeque;
use std::f64::consts::PI;
use tagnav_core::{Belief, Footprint, LaserScan, MotionLimits, Se2, VelocityCommand};

/// Settings of the DWA planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DwaConfig {
    /// Speed and acceleration limits.
    pub limits: MotionLimits,
    /// The robot's outline (used as is for collision checks).
    pub footprint: Footprint,
    /// Control period assumed when belief stamps do not give one (s).
    pub control_period: f64,
    /// Samples of `v` across the dynamic window.
    pub v_samples: usize,
    /// Samples of `w` across the dynamic window.
    pub w_samples: usize,
    /// Rollout horizon (s).
    pub horizon: f64,
    /// Rollout time step (s).
    pub rollout_step: f64,
    /// Time along the arc at which the heading term is evaluated (s).
    pub heading_time: f64,
    /// Outline-to-point distance counted as a collision (m).
    pub safety_margin: f64,
    /// Clearance above which more clearance earns nothing (m).
    pub clearance_cap: f64,
    /// Weight of the heading term (alpha).
    pub alpha: f64,
    /// Weight of the clearance term (beta).
    pub beta: f64,
    /// Weight of the velocity term (gamma).
    pub gamma: f64,
    /// Plan on an occupancy grid built from the scans (else head straight for the goal).
    pub use_grid: bool,
    /// Grid edge (m), centred on the first pose.
    pub grid_extent: f64,
    /// Grid cell (m).
    pub grid_resolution: f64,
    /// Grid path: hard clearance (m) from obstacle cells.
    pub path_hard_clearance: f64,
    /// Grid path: clearance (m) inside which cost rises.
    pub path_soft_clearance: f64,
    /// Grid path: cost factor at the hard clearance.
    pub path_soft_weight: f64,
    /// Seconds between replans.
    pub replan_period: f64,
    /// Farthest path point used as target (m along the path).
    pub lookahead: f64,
    /// Distance to the goal counted as arrived (m).
    pub goal_tolerance: f64,
    /// Window (s) over which the robot must move `stall_distance`, else a stall.
    pub stall_time: f64,
    /// See `stall_time` (m).
    pub stall_distance: f64,
    /// Seconds of boundary following after a stall.
    pub recovery_time: f64,
}

impl DwaConfig {
    /// Defaults for a robot.
    pub fn new(limits: MotionLimits, footprint: Footprint) -> Self {
        let half_width = footprint.half_width();
        Self {
            limits,
            footprint,
            control_period: 0.1,
            v_samples: 7,
            w_samples: 15,
            horizon: 1.5,
            rollout_step: 0.1,
            heading_time: 0.6,
            safety_margin: 0.04,
            clearance_cap: 0.25,
            alpha: 1.0,
            beta: 0.4,
            gamma: 0.3,
            use_grid: true,
            grid_extent: 16.0,
            grid_resolution: 0.05,
            // the DWA's own need (half width + safety margin) plus half a grid cell
            path_hard_clearance: half_width + 0.04 + 0.025,
            path_soft_clearance: footprint.circumscribed_radius() + 0.2,
            path_soft_weight: 3.0,
            replan_period: 0.5,
            lookahead: 0.7,
            goal_tolerance: 0.04,
            stall_time: 3.0,
            stall_distance: 0.1,
            recovery_time: 4.0,
        }
    }

    fn validate(&self) -> Result<(), PlanningError> {
        let checks: [(&'static str, f64); 16] = [
            ("max_v", self.limits.max_v),
            ("max_w", self.limits.max_w),
            ("max_acc_v", self.limits.max_acc_v),
            ("max_acc_w", self.limits.max_acc_w),
            ("footprint", self.footprint.circumscribed_radius()),
            ("control_period", self.control_period),
            ("horizon", self.horizon),
            ("rollout_step", self.rollout_step),
            ("heading_time", self.heading_time),
            ("clearance_cap", self.clearance_cap),
            ("grid_extent", self.grid_extent),
            ("grid_resolution", self.grid_resolution),
            ("path_hard_clearance", self.path_hard_clearance),
            ("lookahead", self.lookahead),
            ("goal_tolerance", self.goal_tolerance),
            ("stall_time", self.stall_time),
        ];
        crate::error::require_positive(&checks)?;
        for (name, value) in [
            ("alpha", self.alpha),
            ("beta", self.beta),
            ("gamma", self.gamma),
            ("safety_margin", self.safety_margin),
            ("path_soft_weight", self.path_soft_weight),
            ("stall_distance", self.stall_distance),
            ("recovery_time", self.recovery_time),
            ("replan_period", self.replan_period),
            ("path_soft_clearance", self.path_soft_clearance),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(PlanningError::InvalidParameter {
                    name,
                    value,
                    reason: "must be non-negative and finite",
                });
            }
        }
        if self.v_samples < 2 || self.w_samples < 2 {
            return Err(PlanningError::InvalidParameter {
                name: "v_samples/w_samples",
                value: self.v_samples.min(self.w_samples) as f64,
                reason: "need at least 2 samples",
            });
        }
        let cells = self.grid_extent / self.grid_resolution;
        if cells > 2000.0 {
            return Err(PlanningError::InvalidParameter {
                name: "grid_extent",
                value: self.grid_extent,
                reason: "grid over 2000 cells a side",
            });
        }
        Ok(())
    }
}

/// One evaluated `(v, w)` pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// The velocities.
    pub command: VelocityCommand,
    /// Arc length (m) to the first collision, `INFINITY` if none within the horizon.
    pub dist: f64,
    /// Turn (rad) to the first collision, `INFINITY` if none.
    pub angle: f64,
    /// Smallest outline-to-point distance along the arc's last third, or at the collision
    /// (m). (The start is left out of the score: every arc starts where the robot is.)
    pub clearance: f64,
    /// Whether the robot can stop before the collision.
    pub admissible: bool,
    /// The score (eq. 2.12); meaningful when admissible.
    pub score: f64,
}

/// The result of one DWA evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct DwaChoice {
    /// The best admissible command (stop when none moves).
    pub best: Candidate,
    /// How many candidates were admissible.
    pub admissible: usize,
    /// How many were evaluated.
    pub evaluated: usize,
}

/// Edge of the point buckets (m).
const BUCKET_CELL: f64 = 0.1;

/// Whether `(v, w)` can be stopped within `dist` metres and `angle` radians after one
/// control period `dt`, braking at `acc_v`, `acc_w` (Fox et al. 1997, eq. 4, on what is
/// left after the period).
pub fn is_admissible(
    v: f64,
    w: f64,
    dist: f64,
    angle: f64,
    dt: f64,
    acc_v: f64,
    acc_w: f64,
) -> bool {
    let dist_left = dist - v.abs() * dt;
    let angle_left = angle - w.abs() * dt;
    let ok_v = v.abs() < 1e-9 || (dist_left >= 0.0 && v.abs() <= (2.0 * dist_left * acc_v).sqrt());
    let ok_w =
        w.abs() < 1e-9 || (angle_left >= 0.0 && w.abs() <= (2.0 * angle_left * acc_w).sqrt());
    ok_v && ok_w
}

/// The DWA planner.
#[derive(Debug, Clone)]
pub struct Dwa {
    config: DwaConfig,
    shape: Shape,
    current: VelocityCommand,
    last_stamp: Option<f64>,
    last_scan_stamp: Option<f64>,
    grid: Option<OccupancyGrid>,
    path: Vec<Point2<f64>>,
    last_plan: Option<f64>,
    history: VecDeque<(f64, Point2<f64>)>,
    recovery: Option<(f64, Side)>,
    goal: Option<Point2<f64>>,
    scratch: Vec<Point2<f64>>,
    buckets: Buckets,
    candidates: Vec<Candidate>,
    poses: PoseHistory,
}

/// Points sorted into square buckets so a rollout pose visits only the points near it.
#[derive(Debug, Clone, Default)]
struct Buckets {
    origin: f64,
    cell: f64,
    n: usize,
    start: Vec<u32>,
    points: Vec<[f64; 2]>,
    keys: Vec<(u32, [f64; 2])>,
}

impl Buckets {
    /// Fills the buckets with `points` inside the square `[-reach, reach]^2`.
    fn fill(&mut self, points: &[Point2<f64>], reach: f64, cell: f64) {
        self.origin = -reach;
        self.cell = cell;
        self.n = ((2.0 * reach / cell).ceil() as usize).max(1);
        let n = self.n;
        self.keys.clear();
        for p in points {
            let ix = ((p.x - self.origin) / cell).floor();
            let iy = ((p.y - self.origin) / cell).floor();
            if ix >= 0.0 && iy >= 0.0 && (ix as usize) < n && (iy as usize) < n {
                self.keys
                    .push(((iy as usize * n + ix as usize) as u32, [p.x, p.y]));
            }
        }
        self.keys.sort_unstable_by_key(|k| k.0);
        self.start.clear();
        self.start.resize(n * n + 1, 0);
        for k in &self.keys {
            self.start[k.0 as usize + 1] += 1;
        }
        for i in 0..n * n {
            self.start[i + 1] += self.start[i];
        }
        self.points.clear();
        self.points.extend(self.keys.iter().map(|k| k.1));
    }

    /// Calls `f` on every point in the buckets overlapping the square of half-side `r`
    /// around `(x, y)`.
    #[inline]
    fn near(&self, x: f64, y: f64, r: f64, mut f: impl FnMut(f64, f64)) {
        let n = self.n as i64;
        let lo = |v: f64| (((v - r - self.origin) / self.cell).floor() as i64).clamp(0, n - 1);
        let hi = |v: f64| (((v + r - self.origin) / self.cell).floor() as i64).clamp(0, n - 1);
        if x + r < self.origin
            || y + r < self.origin
            || x - r > -self.origin
            || y - r > -self.origin
        {
            return;
        }
        let (x0, x1, y0, y1) = (lo(x), hi(x), lo(y), hi(y));
        for iy in y0..=y1 {
            let row = iy as usize * self.n;
            let a = self.start[row + x0 as usize] as usize;
            let b = self.start[row + x1 as usize + 1] as usize;
            for p in &self.points[a..b] {
                f(p[0], p[1]);
            }
        }
    }
}

impl Dwa {
    /// A DWA planner with these settings.
    pub fn new(config: DwaConfig) -> Result<Self, PlanningError> {
        config.validate()?;
        Ok(Self {
            config,
            shape: Shape::new(config.footprint),
            current: VelocityCommand::stop(),
            last_stamp: None,
            last_scan_stamp: None,
            grid: None,
            path: Vec::new(),
            last_plan: None,
            history: VecDeque::new(),
            recovery: None,
            goal: None,
            scratch: Vec::new(),
            buckets: Buckets::default(),
            candidates: Vec::new(),
            poses: PoseHistory::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &DwaConfig {
        &self.config
    }

    /// Every candidate of the last evaluation.
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates
    }

    /// The current grid path (map frame), empty without one.
    pub fn path(&self) -> &[Point2<f64>] {
        &self.path
    }

    /// One DWA evaluation: from the current velocity, over control period `dt`, with the
    /// laser points in the base frame and the target in the base frame.
    pub fn evaluate(
        &mut self,
        current: VelocityCommand,
        dt: f64,
        points: &[Point2<f64>],
        target: Point2<f64>,
    ) -> DwaChoice {
        let c = &self.config;
        let l = c.limits;
        let reach =
            l.max_v * c.horizon + self.shape.circumscribed_radius() + c.clearance_cap + 0.05;
        self.scratch.clear();
        self.scratch.extend(
            points
                .iter()
                .filter(|p| p.x.abs() < reach && p.y.abs() < reach && p.coords.norm() < reach),
        );
        let pts = &self.scratch;
        self.buckets.fill(pts, reach, BUCKET_CELL);
        // Margin: if already closer than the margin, refuse any arc that gets closer still.
        let d0 = self.shape.clearance(pts);
        let margin = c.safety_margin.min(d0 - 1e-4).max(0.0);

        let v_lo = (current.v - l.max_acc_v * dt).max(0.0);
        let v_hi = (current.v + l.max_acc_v * dt).min(l.max_v).max(v_lo);
        let w_lo = (current.w - l.max_acc_w * dt).max(-l.max_w);
        let w_hi = (current.w + l.max_acc_w * dt).min(l.max_w).max(w_lo);
        let base_steps = (c.horizon / c.rollout_step).ceil().max(1.0);
        let target_distance = target.coords.norm();
        let skip = self.shape.circumscribed_radius() + c.clearance_cap + 0.05;
        let collide_r = self.shape.circumscribed_radius() + c.safety_margin + 0.01;

        let mut best: Option<Candidate> = None;
        self.candidates.clear();
        let mut admissible = 0;
        let mut evaluated = 0;
        let nw = c.w_samples;
        for iv in 0..c.v_samples {
            let v = v_lo + (v_hi - v_lo) * iv as f64 / (c.v_samples - 1) as f64;
            for iw in 0..=nw {
                // the last sample is w = 0 (straight) when the window holds it
                let w = if iw == nw {
                    if w_lo <= 0.0 && w_hi >= 0.0 {
                        0.0
                    } else {
                        continue;
                    }
                } else {
                    w_lo + (w_hi - w_lo) * iw as f64 / (nw - 1) as f64
                };
                evaluated += 1;
                let mut clearance = f64::INFINITY;
                let mut dist = f64::INFINITY;
                let mut angle = f64::INFINITY;
                // finer steps on sharp turns: outline corners move at most ~2 cm a step
                let steps = base_steps
                    .max(w.abs() * c.horizon * self.shape.circumscribed_radius() / 0.02)
                    as usize;
                let step = c.horizon / steps as f64;
                for k in 1..=steps {
                    let t = k as f64 * step;
                    let (x, y, th) = arc(v, w, t);
                    let (s, co) = th.sin_cos();
                    // early steps only need the collision test; the last third the clearance
                    let scoring = 3 * k >= 2 * steps;
                    let r = if scoring { skip } else { collide_r };
                    let mut m = f64::INFINITY;
                    let shape = self.shape;
                    self.buckets.near(x, y, r, |px, py| {
                        let dx = px - x;
                        let dy = py - y;
                        let qx = co * dx + s * dy;
                        let qy = -s * dx + co * dy;
                        m = m.min(shape.distance(qx, qy));
                    });
                    if scoring {
                        clearance = clearance.min(m);
                    }
                    if m < margin {
                        clearance = clearance.min(m);
                        let tp = (k - 1) as f64 * step;
                        dist = v * tp;
                        angle = w.abs() * tp;
                        break;
                    }
                }
                let ok = is_admissible(v, w, dist, angle, dt, l.max_acc_v, l.max_acc_w);
                let th_t = if v > 1e-3 {
                    c.heading_time.min(0.5 * target_distance / v)
                } else {
                    c.heading_time
                };
                let (hx, hy, hth) = arc(v, w, th_t.min(c.horizon));
                let to_target = (target.y - hy).atan2(target.x - hx);
                let heading = 1.0 - tagnav_core::geometry::wrap_angle(to_target - hth).abs() / PI;
                let clear = ((clearance - margin).max(0.0) / c.clearance_cap).min(1.0);
                let vel = v / l.max_v;
                let score = c.alpha * heading + c.beta * clear + c.gamma * vel;
                let cand = Candidate {
                    command: VelocityCommand::new(v, w),
                    dist,
                    angle,
                    clearance,
                    admissible: ok,
                    score,
                };
                self.candidates.push(cand);
                if ok {
                    admissible += 1;
                    if best.is_none_or(|b| score > b.score) {
                        best = Some(cand);
                    }
                }
            }
        }
        let best = best.unwrap_or(Candidate {
            command: VelocityCommand::stop(),
            dist: 0.0,
            angle: 0.0,
            clearance: d0,
            admissible: false,
            score: f64::NEG_INFINITY,
        });
        DwaChoice {
            best,
            admissible,
            evaluated,
        }
    }

    /// Updates the grid from a new scan and replans when due; returns the target in the
    /// map frame.
    fn target(
        &mut self,
        pose: &Se2,
        scan_pose: &Se2,
        scan: &LaserScan,
        goal: Point2<f64>,
        stamp: f64,
    ) -> Point2<f64> {
        let c = self.config;
        if !c.use_grid {
            return goal;
        }
        let pos = Point2::new(pose.x, pose.y);
        let grid = self.grid.get_or_insert_with(|| {
            let size = (c.grid_extent / c.grid_resolution).round() as usize;
            OccupancyGrid::new(pos, size, c.grid_resolution)
        });
        let new_scan = self.last_scan_stamp != Some(scan.stamp);
        if new_scan {
            self.last_scan_stamp = Some(scan.stamp);
            let no_hit: Vec<f64> = scan
                .ranges
                .iter()
                .enumerate()
                .filter(|(_, r)| r.is_none())
                .map(|(i, _)| scan.angle(i))
                .collect();
            let points = scan_points(scan);
            grid.integrate(scan_pose, &points, &no_hit, scan.range_max.min(3.0));
        }
        let due = self
            .last_plan
            .is_none_or(|t| stamp - t >= c.replan_period || stamp < t);
        if due || self.path.is_empty() {
            self.last_plan = Some(stamp);
            let plan = grid
                .plan(
                    pos,
                    goal,
                    c.path_hard_clearance,
                    c.path_soft_clearance,
                    c.path_soft_weight,
                )
                .or_else(|| {
                    grid.plan(
                        pos,
                        goal,
                        0.5 * c.path_hard_clearance,
                        c.path_soft_clearance,
                        c.path_soft_weight,
                    )
                });
            self.path = plan.map(|(p, _)| p).unwrap_or_default();
        }
        if self.path.len() < 2 {
            return goal;
        }
        let skip = self.shape.circumscribed_radius();
        if (goal - pos).norm() < 3.0
            && grid.segment_clear_from(pos, goal, c.path_hard_clearance, skip)
        {
            return goal;
        }
        // nearest path point, then the farthest one within the lookahead in line of sight
        // (or, if none is, the one a short way along the path)
        let (mut i0, mut best) = (0, f64::INFINITY);
        for (i, p) in self.path.iter().enumerate() {
            let d = (p - pos).norm();
            if d < best {
                best = d;
                i0 = i;
            }
        }
        let mut target = None;
        let mut fallback = self.path[self.path.len() - 1];
        let mut along = 0.0;
        let mut fallback_set = false;
        for i in i0 + 1..self.path.len() {
            along += (self.path[i] - self.path[i - 1]).norm();
            if along > c.lookahead {
                break;
            }
            if !fallback_set && along >= 0.25 {
                fallback = self.path[i];
                fallback_set = true;
            }
            if grid.segment_clear_from(pos, self.path[i], c.path_hard_clearance, skip) {
                target = Some(self.path[i]);
            }
        }
        target.unwrap_or(fallback)
    }

    fn stalled(&mut self, stamp: f64, pos: Point2<f64>) -> bool {
        self.history.push_back((stamp, pos));
        while let Some(&(t, _)) = self.history.front() {
            if stamp - t > self.config.stall_time {
                self.history.pop_front();
            } else {
                break;
            }
        }
        let Some(&(t0, _)) = self.history.front() else {
            return false;
        };
        if stamp - t0 < 0.9 * self.config.stall_time {
            return false;
        }
        let spread = self
            .history
            .iter()
            .map(|(_, p)| (p - pos).norm())
            .fold(0.0, f64::max);
        spread < self.config.stall_distance
    }
}

/// Pose `(x, y, theta)` after holding `(v, w)` for `t` seconds from the origin (eq. 2.9-2.11
/// integrated for constant velocities).
#[inline]
pub fn arc(v: f64, w: f64, t: f64) -> (f64, f64, f64) {
    let th = w * t;
    if w.abs() < 1e-6 {
        (v * t, 0.0, th)
    } else {
        let r = v / w;
        (r * th.sin(), r * (1.0 - th.cos()), th)
    }
}

impl Planner for Dwa {
    fn name(&self) -> &str {
        "dwa"
    }

    fn command(&mut self, belief: &Belief, scan: &LaserScan, goal: Point2<f64>) -> VelocityCommand {
        let pose = belief.map_from_base;
        if !pose_is_finite(&pose)
            || !goal.x.is_finite()
            || !goal.y.is_finite()
            || !belief.stamp.is_finite()
        {
            self.current = VelocityCommand::stop();
            return self.current;
        }
        if self.goal.is_some_and(|g| (g - goal).norm() > 1e-9) {
            self.path.clear();
            self.last_plan = None;
        }
        self.goal = Some(goal);
        let stamp = belief.stamp;
        let dt = match self.last_stamp {
            Some(t) if stamp - t > 0.005 && stamp - t < 1.0 => stamp - t,
            _ => self.config.control_period,
        };
        self.last_stamp = Some(stamp);
        let pos = Point2::new(pose.x, pose.y);
        if (goal - pos).norm() < self.config.goal_tolerance {
            self.current = VelocityCommand::stop();
            self.history.clear();
            return self.current;
        }
        self.poses.push(stamp, pose);
        let (mut points, scan_pose) = self.poses.scan_points_now(scan, &pose);
        let target_map = self.target(&pose, &scan_pose, scan, goal, stamp);
        let target = goal_in_base(&pose, target_map);
        // Remembered obstacles inside the laser's blind zone (range_min) join the points.
        if let Some(grid) = &self.grid {
            let blind = scan.range_min.max(0.0) + 2.0 * grid.resolution();
            let inv = pose.inverse();
            points.extend(
                grid.occupied_near(pos, blind)
                    .into_iter()
                    .map(|q| inv.transform_point(&q)),
            );
        }

        if let Some((until, side)) = self.recovery {
            if stamp < until {
                let f = WallFollower::new(
                    side,
                    self.shape.circumscribed_radius() + 0.13,
                    self.config.safety_margin,
                    self.shape,
                    self.config.limits,
                );
                self.current = f.command(&points, f64::INFINITY);
                return self.current;
            }
            self.recovery = None;
            self.history.clear();
            self.path.clear();
        }
        if self.stalled(stamp, pos) {
            // Follow the boundary toward the target's side for a while.
            let side = match WallFollower::nearest(&points) {
                Some(p) => {
                    let rel = tagnav_core::geometry::wrap_angle(
                        bearing(target.coords) - bearing(p.coords),
                    );
                    if rel > 0.0 {
                        Side::Right
                    } else {
                        Side::Left
                    }
                }
                None => Side::Right,
            };
            self.recovery = Some((stamp + self.config.recovery_time, side));
            self.history.clear();
        }

        let choice = self.evaluate(self.current, dt, &points, target);
        let mut cmd = choice.best.command;
        if choice.best.command.v.abs() < 1e-9 && choice.best.command.w.abs() < 1e-9 {
            // Only stopping is admissible (or nothing is): rotate toward the target if the
            // outline can, else back out slowly if the rear is free.
            let turn = bearing(target.coords);
            let rotation_free = self.shape.clearance(&points) > 0.0
                && points
                    .iter()
                    .all(|p| p.coords.norm() > self.shape.circumscribed_radius() + 0.01);
            if rotation_free {
                let l = self.config.limits;
                cmd = VelocityCommand::new(
                    0.0,
                    (2.0 * turn).clamp(-l.max_w, l.max_w).clamp(
                        -l.max_acc_w * dt - self.current.w.abs(),
                        l.max_acc_w * dt + self.current.w.abs(),
                    ),
                );
            } else if self
                .shape
                .free_distance(&points, PI, self.config.safety_margin)
                > 0.05
            {
                cmd = VelocityCommand::new(-0.05, 0.0);
            }
        }
        self.current = cmd;
        cmd
    }

    fn reset(&mut self) {
        self.current = VelocityCommand::stop();
        self.last_stamp = None;
        self.last_scan_stamp = None;
        self.grid = None;
        self.path.clear();
        self.last_plan = None;
        self.history.clear();
        self.recovery = None;
        self.goal = None;
        self.poses.clear();
    }
}
