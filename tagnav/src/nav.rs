//! Obstacle-avoidance experiments (thesis chapter 2, tables 2.1-2.3): a planner drives the
//! simulated Burger from the course's start to a destination, on the true pose or on
//! tagnav's own estimate (geometric tag detections -> localizer -> EKF with wheel odometry).
//!
//! A run **succeeds** when the true pose comes within [`GOAL_TOLERANCE`] of the goal before
//! [`TIME_LIMIT`] without a collision. Runs are seeded: the seed moves the start (jitter of
//! [`START_JITTER_M`] and [`START_JITTER_RAD`]) and drives the simulator's laser, encoder and
//! camera noise. The reference time of a goal, `optimal_time_s`, is the shortest
//! collision-free path on the known map (grid search with the walls and obstacles inflated
//! by half the robot's width, then shortened by line-of-sight pulling) driven at top speed:
//! a lower bound no real run can beat.
//!
//! On the EKF estimate the planner is supervised by a
//! [`FixSeeker`](tagnav_planning::FixSeeker): once the estimate puts the goal within
//! 0.35 m while more than 0.5 m has been driven since the last fused tag measurement (or the
//! position sigma exceeds 3 cm), the robot stops, turns toward a mapped tag it should be able
//! to see, and resumes after a fix; it never arrives on a drifted estimate.

use nalgebra::Point2;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BinaryHeap;
use std::path::Path;
use tagnav_core::{
    Belief, Footprint, LocalizationStatus, MotionLimits, Rng, Se2, Trajectory, VelocityCommand,
};
use tagnav_estimation::ekf::{Ekf, EkfConfig, UpdateOutcome};
use tagnav_estimation::localizer::{Localizer, LocalizerConfig};
use tagnav_planning::{planner_by_name, FixSeeker, FixSeekerConfig};
use tagnav_sim::{footprint_collides, CameraKind, RobotSpec, SimConfig, Simulator, World};

/// Distance to the goal counted as arrived (m), as in the issue.
pub const GOAL_TOLERANCE: f64 = 0.1;
/// Time allowed per run (s), as in the issue.
pub const TIME_LIMIT: f64 = 120.0;
/// Standard deviation of the start position jitter (m).
pub const START_JITTER_M: f64 = 0.05;
/// Standard deviation of the start heading jitter (rad).
pub const START_JITTER_RAD: f64 = 0.1;
/// Planner rate (Hz): the control period of the DWA.
pub const CONTROL_HZ: f64 = 10.0;
/// Grid cell of the optimal-path search (m).
const OPTIMAL_GRID: f64 = 0.02;

/// Errors of the experiment runner.
#[derive(Debug, thiserror::Error)]
pub enum NavError {
    /// A goal that is neither a place of the world nor `x,y`.
    #[error("goal '{goal}' is not a place of world '{world}' (places: {places}) nor 'x,y'")]
    BadGoal {
        /// What was given.
        goal: String,
        /// The world.
        world: String,
        /// Its places.
        places: String,
    },
    /// `--localization` other than truth/ekf.
    #[error("unknown localization '{0}' (truth, ekf)")]
    BadLocalization(String),
    /// The goal lies inside an obstacle or outside the walls (with the footprint's margin).
    #[error("goal ({x}, {y}) is not reachable: no collision-free path on the map")]
    Unreachable {
        /// Goal x (m).
        x: f64,
        /// Goal y (m).
        y: f64,
    },
    /// From the simulator.
    #[error(transparent)]
    Sim(#[from] tagnav_sim::SimError),
    /// From the planners.
    #[error(transparent)]
    Planning(#[from] tagnav_planning::PlanningError),
    /// From the estimators.
    #[error(transparent)]
    Estimation(#[from] tagnav_estimation::EstimationError),
    /// Writing outputs.
    #[error("writing {file}: {message}")]
    Io {
        /// The file.
        file: String,
        /// What failed.
        message: String,
    },
}

/// Where the planner's pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Localization {
    /// The simulator's ground truth.
    Truth,
    /// tagnav's own estimate: localizer on the geometric camera's detections, fused with the
    /// wheel encoders in the EKF.
    Ekf,
}

impl std::str::FromStr for Localization {
    type Err = NavError;
    fn from_str(s: &str) -> Result<Self, NavError> {
        match s {
            "truth" => Ok(Localization::Truth),
            "ekf" => Ok(Localization::Ekf),
            _ => Err(NavError::BadLocalization(s.to_string())),
        }
    }
}

impl Localization {
    /// `truth` or `ekf`.
    pub fn name(&self) -> &'static str {
        match self {
            Localization::Truth => "truth",
            Localization::Ekf => "ekf",
        }
    }
}

/// A destination: a world place name or coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// The name printed (`A`, or `x,y` as given).
    pub name: String,
    /// Map coordinates (m).
    pub point: Point2<f64>,
}

/// Resolves `A`/`B`/`C` (any place of the world) or `x,y`.
pub fn parse_goal(world: &World, text: &str) -> Result<Goal, NavError> {
    if let Some(p) = world.place(text) {
        return Ok(Goal {
            name: text.to_string(),
            point: Point2::new(p.x, p.y),
        });
    }
    let parts: Vec<&str> = text.split(',').collect();
    if parts.len() == 2 {
        if let (Ok(x), Ok(y)) = (
            parts[0].trim().parse::<f64>(),
            parts[1].trim().parse::<f64>(),
        ) {
            if x.is_finite() && y.is_finite() {
                return Ok(Goal {
                    name: text.to_string(),
                    point: Point2::new(x, y),
                });
            }
        }
    }
    Err(NavError::BadGoal {
        goal: text.to_string(),
        world: world.name().to_string(),
        places: world
            .places()
            .keys()
            .cloned()
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// One run's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Planner name (`bug0`, `bug1`, `bug2`, `dwa`).
    pub planner: String,
    /// Destination.
    pub goal: Goal,
    /// Seed (start jitter and all sensor noise).
    pub seed: u64,
    /// Pose source.
    pub localization: Localization,
    /// Time allowed (s).
    pub time_limit: f64,
}

/// One run's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRecord {
    /// Planner name.
    pub planner: String,
    /// Goal name.
    pub goal: String,
    /// Seed.
    pub seed: u64,
    /// Within the tolerance of the goal in time, without collision.
    pub reached: bool,
    /// Touched a wall or an obstacle (the run ends there).
    pub collided: bool,
    /// Time when the run ended (s): arrival, collision or the limit.
    pub time_s: f64,
    /// Length driven (m).
    pub path_m: f64,
    /// Smallest distance between the footprint and any wall or obstacle along the run (m).
    pub min_clearance_m: f64,
    /// True poses at the control rate.
    #[serde(skip)]
    pub truth: Vec<(f64, Se2)>,
    /// The poses the planner was given, at the control rate.
    #[serde(skip)]
    pub estimate: Vec<(f64, Se2)>,
}

/// The start of a seeded run: the world's start moved by the jitter, redrawn (up to 20
/// times) while it collides.
pub fn jittered_start(world: &World, footprint: &Footprint, seed: u64) -> Result<Se2, NavError> {
    let base = world.place("start").ok_or_else(|| NavError::BadGoal {
        goal: "start".into(),
        world: world.name().to_string(),
        places: world
            .places()
            .keys()
            .cloned()
            .collect::<Vec<_>>()
            .join(", "),
    })?;
    let mut rng = Rng::new(seed ^ 0x5eed_5a27);
    for _ in 0..20 {
        let s = Se2::new(
            base.x + rng.gaussian(0.0, START_JITTER_M),
            base.y + rng.gaussian(0.0, START_JITTER_M),
            base.theta + rng.gaussian(0.0, START_JITTER_RAD),
        );
        if !footprint_collides(world, footprint, &s) {
            return Ok(s);
        }
    }
    Ok(base)
}

/// Drives one run.
pub fn run_once(world: &World, spec: &RunSpec) -> Result<RunRecord, NavError> {
    let robot = RobotSpec::by_name(world.robot_name())?;
    let start = jittered_start(world, &robot.footprint, spec.seed)?;
    let config = SimConfig {
        seed: spec.seed,
        camera: CameraKind::Geometric,
        laser: true,
        start: Some(start),
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(world.clone(), config)?;
    let mut planner = planner_by_name(&spec.planner, robot.limits, robot.footprint)?;
    let segments = obstacle_segments(world);
    let mut estimator = match spec.localization {
        Localization::Truth => None,
        Localization::Ekf => {
            let localizer = Localizer::new(
                world.tag_map(),
                *sim.camera_model(),
                robot.config,
                LocalizerConfig::default(),
            )?;
            let mut ekf = Ekf::new(EkfConfig::default(), robot.config)?;
            ekf.predict(&sim.initial_odometry())?;
            let cam = sim.camera_model();
            let seeker = FixSeeker::new(
                FixSeekerConfig::new(cam.fx, cam.cx, robot.footprint),
                world.tag_map().tags(),
            )?;
            Some((localizer, ekf, seeker))
        }
    };
    let control_every = (1.0 / (CONTROL_HZ * sim.dt())).round().max(1.0) as u64;
    let goal = spec.goal.point;
    let mut command = VelocityCommand::stop();
    let mut scan = None;
    let mut step: u64 = 0;
    let mut truth_path = vec![(0.0, start)];
    let mut estimate_path = Vec::new();
    let mut path_m = 0.0;
    let mut min_clearance = footprint_clearance(&robot.footprint, &start, &segments);
    let mut last = start;
    let (mut reached, mut collided) = (false, false);
    while sim.time() < spec.time_limit {
        let tick = sim.step(command)?;
        step += 1;
        path_m += (tick.truth.translation() - last.translation()).norm();
        last = tick.truth;
        if let Some(s) = tick.scan {
            scan = Some(s);
        }
        if let Some((localizer, ekf, seeker)) = estimator.as_mut() {
            ekf.predict(&tick.odometry)?;
            if let Some(dets) = tick
                .frame
                .as_ref()
                .and_then(|f| f.detections.as_ref().map(|d| (f.stamp, d)))
            {
                if let Some(m) = localizer.localize(dets.0, dets.1) {
                    if matches!(
                        ekf.update(&m)?,
                        UpdateOutcome::Accepted
                            | UpdateOutcome::Initialized
                            | UpdateOutcome::Reinitialized
                    ) {
                        seeker.on_fix();
                    }
                }
            }
        }
        if tick.collided {
            collided = true;
            break;
        }
        if (tick.truth.translation() - goal.coords).norm() < GOAL_TOLERANCE {
            reached = true;
            truth_path.push((tick.time, tick.truth));
            break;
        }
        if !step.is_multiple_of(control_every) {
            continue;
        }
        min_clearance = min_clearance.min(footprint_clearance(
            &robot.footprint,
            &tick.truth,
            &segments,
        ));
        truth_path.push((tick.time, tick.truth));
        let belief = match estimator.as_ref() {
            None => Belief {
                stamp: tick.time,
                map_from_base: tick.truth,
                covariance: nalgebra::Matrix3::identity() * 1e-6,
                status: LocalizationStatus::Localized,
            },
            Some((_, ekf, _)) => ekf.belief(),
        };
        let Some(scan) = scan.as_ref() else {
            command = VelocityCommand::stop();
            continue;
        };
        if belief.status == LocalizationStatus::Unlocalized {
            // No tag seen yet: turn slowly on the spot to find one.
            command = VelocityCommand::new(0.0, 0.8);
            continue;
        }
        estimate_path.push((tick.time, belief.map_from_base));
        let mut b = belief;
        b.stamp = tick.time;
        // near the goal on a stale estimate: get a tag fix before arriving
        if let Some(c) = estimator
            .as_mut()
            .and_then(|(_, _, s)| s.command(&b, scan, goal, robot.limits.max_w))
        {
            command = c;
            continue;
        }
        command = planner.command(&b, scan, goal);
    }
    Ok(RunRecord {
        planner: spec.planner.clone(),
        goal: spec.goal.name.clone(),
        seed: spec.seed,
        reached: reached && !collided,
        collided,
        time_s: sim.time(),
        path_m,
        min_clearance_m: min_clearance,
        truth: truth_path,
        estimate: estimate_path,
    })
}

/// Runs many specs in parallel (rayon), in the order given.
pub fn run_all(world: &World, specs: &[RunSpec]) -> Result<Vec<RunRecord>, NavError> {
    specs.par_iter().map(|s| run_once(world, s)).collect()
}

/// The walls' and obstacles' edges.
pub fn obstacle_segments(world: &World) -> Vec<(Point2<f64>, Point2<f64>)> {
    let mut out = Vec::new();
    let mut ring = |pts: &[Point2<f64>]| {
        for i in 0..pts.len() {
            out.push((pts[i], pts[(i + 1) % pts.len()]));
        }
    };
    ring(world.walls());
    for o in world.obstacles() {
        ring(o);
    }
    out
}

fn point_segment_distance(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 1e-18 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

fn segments_cross(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>, d: Point2<f64>) -> bool {
    let orient = |p: Point2<f64>, q: Point2<f64>, r: Point2<f64>| (q - p).perp(&(r - p));
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Smallest distance (m) between the footprint at `pose` and the segments; 0 when touching.
pub fn footprint_clearance(
    footprint: &Footprint,
    pose: &Se2,
    segments: &[(Point2<f64>, Point2<f64>)],
) -> f64 {
    let c = Point2::new(pose.x, pose.y);
    match *footprint {
        Footprint::Circle { radius } => segments
            .iter()
            .map(|(a, b)| (point_segment_distance(c, *a, *b) - radius).max(0.0))
            .fold(f64::INFINITY, f64::min),
        Footprint::Rectangle { length, width } => {
            let (hl, hw) = (0.5 * length, 0.5 * width);
            let corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
                .map(|(x, y)| pose.transform_point(&Point2::new(x, y)));
            let inv = pose.inverse();
            let mut best = f64::INFINITY;
            for (a, b) in segments {
                for i in 0..4 {
                    let (p, q) = (corners[i], corners[(i + 1) % 4]);
                    if segments_cross(p, q, *a, *b) {
                        return 0.0;
                    }
                    best = best
                        .min(point_segment_distance(p, *a, *b))
                        .min(point_segment_distance(*a, p, q))
                        .min(point_segment_distance(*b, p, q));
                }
                for e in [a, b] {
                    let l = inv.transform_point(e);
                    if l.x.abs() <= hl && l.y.abs() <= hw {
                        return 0.0;
                    }
                }
            }
            best
        }
    }
}

/// The shortest collision-free path from `start` to `goal` on the known map with the
/// walls and obstacles inflated by `inflation` metres: Dijkstra on an 8-connected grid of
/// [`OPTIMAL_GRID`] cells, then shortened by pulling the string (dropping every waypoint
/// the previous kept one sees past). Returns the waypoints and the length (m).
pub fn shortest_path(
    world: &World,
    start: Point2<f64>,
    goal: Point2<f64>,
    inflation: f64,
) -> Result<(Vec<Point2<f64>>, f64), NavError> {
    let segments = obstacle_segments(world);
    let (lo, hi) = world.bounds();
    let res = OPTIMAL_GRID;
    let nx = ((hi.x - lo.x) / res).ceil() as usize;
    let ny = ((hi.y - lo.y) / res).ceil() as usize;
    let center = |i: usize| {
        Point2::new(
            lo.x + ((i % nx) as f64 + 0.5) * res,
            lo.y + ((i / nx) as f64 + 0.5) * res,
        )
    };
    let free_point = |p: Point2<f64>| {
        world.is_free(&p)
            && segments
                .iter()
                .all(|(a, b)| point_segment_distance(p, *a, *b) >= inflation)
    };
    let free: Vec<bool> = (0..nx * ny).map(|i| free_point(center(i))).collect();
    let cell_of = |p: Point2<f64>| -> Option<usize> {
        let ix = ((p.x - lo.x) / res).floor();
        let iy = ((p.y - lo.y) / res).floor();
        (ix >= 0.0 && iy >= 0.0 && (ix as usize) < nx && (iy as usize) < ny)
            .then(|| iy as usize * nx + ix as usize)
    };
    // nearest free cell to a point (the exact start/goal may sit on a cell edge)
    let nearest_free = |p: Point2<f64>| -> Option<usize> {
        let c = cell_of(p)?;
        (0..nx * ny)
            .filter(|&i| free[i])
            .map(|i| (i, (center(i) - p).norm()))
            .filter(|(_, d)| *d < 3.0 * res)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
            .or(free[c].then_some(c))
    };
    let unreachable = || NavError::Unreachable {
        x: goal.x,
        y: goal.y,
    };
    let s = nearest_free(start).ok_or_else(unreachable)?;
    let g = nearest_free(goal).ok_or_else(unreachable)?;
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut parent = vec![usize::MAX; nx * ny];
    let mut heap = BinaryHeap::new();
    dist[s] = 0.0;
    heap.push(HeapItem(0.0, s));
    while let Some(HeapItem(d, i)) = heap.pop() {
        if d > dist[i] {
            continue;
        }
        if i == g {
            break;
        }
        let (x, y) = ((i % nx) as i64, (i / nx) as i64);
        for (dx, dy) in [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ] {
            let (xx, yy) = (x + dx, y + dy);
            if xx < 0 || yy < 0 || xx >= nx as i64 || yy >= ny as i64 {
                continue;
            }
            let j = yy as usize * nx + xx as usize;
            if !free[j] {
                continue;
            }
            let nd = d + res * ((dx * dx + dy * dy) as f64).sqrt();
            if nd < dist[j] {
                dist[j] = nd;
                parent[j] = i;
                heap.push(HeapItem(nd, j));
            }
        }
    }
    if !dist[g].is_finite() {
        return Err(unreachable());
    }
    let mut cells = vec![g];
    while let Some(&i) = cells.last() {
        if i == s {
            break;
        }
        cells.push(parent[i]);
    }
    cells.reverse();
    let mut pts: Vec<Point2<f64>> = cells.iter().map(|&i| center(i)).collect();
    pts[0] = start;
    if let Some(last) = pts.last_mut() {
        *last = goal;
    }
    // string pulling on the exact inflated map
    let visible = |a: Point2<f64>, b: Point2<f64>| -> bool {
        let n = ((b - a).norm() / (0.5 * res)).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let p = a + (b - a) * (k as f64 / n as f64);
            world.is_free(&p)
                && segments
                    .iter()
                    .all(|(u, v)| point_segment_distance(p, *u, *v) >= inflation - 1e-9)
        })
    };
    let mut pulled = vec![pts[0]];
    let mut i = 0;
    while i + 1 < pts.len() {
        let mut j = pts.len() - 1;
        while j > i + 1 && !visible(pts[i], pts[j]) {
            j -= 1;
        }
        pulled.push(pts[j]);
        i = j;
    }
    let len = pulled.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    Ok((pulled, len))
}

#[derive(PartialEq)]
struct HeapItem(f64, usize);
impl Eq for HeapItem {}
impl Ord for HeapItem {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        o.0.total_cmp(&self.0)
    }
}
impl PartialOrd for HeapItem {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

/// Half the width of a footprint (the clearance its centre needs when driving straight).
pub fn half_width(footprint: &Footprint) -> f64 {
    match *footprint {
        Footprint::Circle { radius } => radius,
        Footprint::Rectangle { width, .. } => 0.5 * width,
    }
}

/// `optimal_time_s` of a goal: the shortest path from the world's start inflated by half the
/// robot's width, at top speed. Returns the time and the path.
pub fn optimal_time(world: &World, goal: Point2<f64>) -> Result<(f64, Vec<Point2<f64>>), NavError> {
    let robot = RobotSpec::by_name(world.robot_name())?;
    let start = world.place("start").ok_or_else(|| NavError::Unreachable {
        x: goal.x,
        y: goal.y,
    })?;
    let (path, len) = shortest_path(
        world,
        Point2::new(start.x, start.y),
        goal,
        half_width(&robot.footprint),
    )?;
    Ok((len / robot.limits.max_v, path))
}

/// One row of the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Planner.
    pub planner: String,
    /// Goal.
    pub goal: String,
    /// Runs made.
    pub runs: usize,
    /// Fraction reached.
    pub success_rate: f64,
    /// Fastest successful run (s).
    pub t_min_s: Option<f64>,
    /// Slowest successful run (s).
    pub t_max_s: Option<f64>,
    /// Mean of the successful runs (s).
    pub t_mean_s: Option<f64>,
    /// Shortest path at top speed (s).
    pub optimal_time_s: f64,
}

/// Summaries per (planner, goal), in first-seen order.
pub fn summarize(records: &[RunRecord], optimal: &[(String, f64)]) -> Vec<Summary> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in records {
        let k = (r.planner.clone(), r.goal.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(planner, goal)| {
            let rs: Vec<&RunRecord> = records
                .iter()
                .filter(|r| r.planner == planner && r.goal == goal)
                .collect();
            let ok: Vec<f64> = rs.iter().filter(|r| r.reached).map(|r| r.time_s).collect();
            let n = ok.len();
            Summary {
                runs: rs.len(),
                success_rate: n as f64 / rs.len().max(1) as f64,
                t_min_s: ok.iter().copied().reduce(f64::min),
                t_max_s: ok.iter().copied().reduce(f64::max),
                t_mean_s: (n > 0).then(|| ok.iter().sum::<f64>() / n as f64),
                optimal_time_s: optimal
                    .iter()
                    .find(|(g, _)| *g == goal)
                    .map_or(f64::NAN, |(_, t)| *t),
                planner,
                goal,
            }
        })
        .collect()
}

/// The thesis's figures (tables 2.1-2.3, REFERENCE.md) for a planner and destination:
/// `(t min, t max, t mean, success)`. Only DWA and Bug-0 on A, B, C were measured.
pub fn thesis_figures(planner: &str, goal: &str) -> Option<(f64, f64, f64, f64)> {
    match (planner, goal) {
        ("dwa", "A") => Some((15.2, 22.7, 17.8, 0.80)),
        ("bug0", "A") => Some((38.1, 44.0, 40.3, 1.0)),
        ("dwa", "B") => Some((21.8, 40.9, 36.3, 0.70)),
        ("bug0", "B") => Some((17.1, 20.5, 18.4, 1.0)),
        ("dwa", "C") => Some((44.8, 55.0, 48.1, 0.95)),
        ("bug0", "C") => Some((29.4, 33.6, 30.9, 1.0)),
        _ => None,
    }
}

/// The table printed by `tagnav nav`: ours beside the thesis's.
pub fn format_table(summaries: &[Summary], localization: Localization) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |t| format!("{t:.1}"));
    let mut out = format!(
        "localization: {}\n{:<5} {:<7} {:>4} {:>8} {:>7} {:>7} {:>7} {:>8} {:>6}   | thesis {:>6} {:>6} {:>6} {:>7}\n",
        localization.name(),
        "goal",
        "planner",
        "runs",
        "success",
        "t min",
        "t max",
        "t mean",
        "optimal",
        "ratio",
        "t min",
        "t max",
        "t mean",
        "success"
    );
    for s in summaries {
        let ratio = s.t_mean_s.map(|m| m / s.optimal_time_s);
        let thesis = thesis_figures(&s.planner, &s.goal).map_or_else(
            || format!("{:>6} {:>6} {:>6} {:>7}", "-", "-", "-", "-"),
            |(a, b, c, d)| format!("{a:>6.1} {b:>6.1} {c:>6.1} {:>6.0}%", d * 100.0),
        );
        out.push_str(&format!(
            "{:<5} {:<7} {:>4} {:>7.0}% {:>7} {:>7} {:>7} {:>8.1} {:>6}   |        {thesis}\n",
            s.goal,
            s.planner,
            s.runs,
            s.success_rate * 100.0,
            f(s.t_min_s),
            f(s.t_max_s),
            f(s.t_mean_s),
            s.optimal_time_s,
            ratio.map_or("-".to_string(), |r| format!("{r:.2}x")),
        ));
    }
    out
}

/// The `--json` document.
#[derive(Debug, Serialize)]
pub struct Report<'a> {
    /// Every run.
    pub runs: &'a [RunRecord],
    /// Per planner and goal.
    pub summary: &'a [Summary],
}

fn io_err(file: &Path, e: impl std::fmt::Display) -> NavError {
    NavError::Io {
        file: file.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes each run's true and estimated path (TUM files) and `paths.svg` (all runs over the
/// map with the optimal paths) into `dir`, each file atomically.
pub fn write_outputs(
    dir: &Path,
    world: &World,
    records: &[RunRecord],
    localization: Localization,
    optimal: &[(String, Vec<Point2<f64>>)],
) -> Result<(), NavError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    for r in records {
        let stem = format!(
            "{}_{}_{}_seed{}",
            r.planner,
            sanitize(&r.goal),
            localization.name(),
            r.seed
        );
        let p = dir.join(format!("{stem}_truth.tum"));
        tagnav_io::write_tum(&p, &Trajectory::from_pairs(&r.truth)).map_err(|e| io_err(&p, e))?;
        if localization == Localization::Ekf {
            let p = dir.join(format!("{stem}_estimate.tum"));
            tagnav_io::write_tum(&p, &Trajectory::from_pairs(&r.estimate))
                .map_err(|e| io_err(&p, e))?;
        }
    }
    let svg = render_svg(world, records, optimal).map_err(|e| io_err(&dir.join("paths.svg"), e))?;
    let p = dir.join(format!("paths_{}.svg", localization.name()));
    tagnav_io::write_atomic(&p, svg.as_bytes()).map_err(|e| io_err(&p, e))?;
    Ok(())
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Colour of a planner's paths.
fn planner_colour(name: &str) -> plotters::style::RGBColor {
    use plotters::style::RGBColor;
    match name {
        "bug0" => RGBColor(214, 39, 40),
        "bug1" => RGBColor(255, 127, 14),
        "bug2" => RGBColor(44, 160, 44),
        "dwa" => RGBColor(31, 119, 180),
        _ => RGBColor(120, 120, 120),
    }
}

/// The map (walls, obstacles, places), every run's true path coloured by planner, and the
/// optimal paths dashed, as SVG.
pub fn render_svg(
    world: &World,
    records: &[RunRecord],
    optimal: &[(String, Vec<Point2<f64>>)],
) -> Result<String, String> {
    use plotters::prelude::*;
    let (lo, hi) = world.bounds();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 720)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .margin(15)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(lo.x - 0.1..hi.x + 0.1, lo.y - 0.1..hi.y + 0.1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .draw()
            .map_err(|e| e.to_string())?;
        let ring = |pts: &[Point2<f64>]| -> Vec<(f64, f64)> {
            let mut v: Vec<(f64, f64)> = pts.iter().map(|p| (p.x, p.y)).collect();
            if let Some(f) = v.first().copied() {
                v.push(f);
            }
            v
        };
        chart
            .draw_series(std::iter::once(PathElement::new(
                ring(world.walls()),
                BLACK.stroke_width(2),
            )))
            .map_err(|e| e.to_string())?;
        for o in world.obstacles() {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    ring(o),
                    RGBColor(150, 150, 150).filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        for (_, path) in optimal {
            let pts: Vec<(f64, f64)> = path.iter().map(|p| (p.x, p.y)).collect();
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, BLACK.stroke_width(1)))
                .map_err(|e| e.to_string())?;
        }
        let mut labelled: Vec<String> = Vec::new();
        for r in records {
            let colour = planner_colour(&r.planner);
            let pts: Vec<(f64, f64)> = r.truth.iter().map(|(_, p)| (p.x, p.y)).collect();
            let series = chart
                .draw_series(std::iter::once(PathElement::new(
                    pts,
                    colour.mix(0.6).stroke_width(1),
                )))
                .map_err(|e| e.to_string())?;
            if !labelled.contains(&r.planner) {
                labelled.push(r.planner.clone());
                series.label(r.planner.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
            }
            if r.collided {
                if let Some((_, p)) = r.truth.last() {
                    chart
                        .draw_series(std::iter::once(Cross::new(
                            (p.x, p.y),
                            5,
                            RED.stroke_width(2),
                        )))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        for (name, p) in world.places() {
            chart
                .draw_series(std::iter::once(Circle::new((p.x, p.y), 4, BLACK.filled())))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    name.clone(),
                    (p.x + 0.06, p.y + 0.06),
                    ("sans-serif", 14),
                )))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// Builds the run list: every planner x goal x run, seeds `seed..seed+runs`.
pub fn specs(
    planners: &[String],
    goals: &[Goal],
    runs: usize,
    seed: u64,
    localization: Localization,
) -> Vec<RunSpec> {
    let mut out = Vec::new();
    for p in planners {
        for g in goals {
            for k in 0..runs {
                out.push(RunSpec {
                    planner: p.clone(),
                    goal: g.clone(),
                    seed: seed.wrapping_add(k as u64),
                    localization,
                    time_limit: TIME_LIMIT,
                });
            }
        }
    }
    out
}

/// Limits of the world's robot (for reports).
pub fn robot_limits(world: &World) -> Result<MotionLimits, NavError> {
    Ok(RobotSpec::by_name(world.robot_name())?.limits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shortest_path_in_the_course_is_at_least_the_straight_line() {
        let world = World::builtin("obstacle-course").unwrap();
        for g in ["A", "B", "C"] {
            let goal = parse_goal(&world, g).unwrap();
            let (t, path) = optimal_time(&world, goal.point).unwrap();
            let s = world.place("start").unwrap();
            let straight = (goal.point - Point2::new(s.x, s.y)).norm();
            assert!(t * 0.22 >= straight - 1e-6, "{g}: {t}");
            assert!(path.len() >= 2);
        }
        assert!(parse_goal(&world, "D").is_err());
        assert_eq!(
            parse_goal(&world, "1.5,2").unwrap().point,
            Point2::new(1.5, 2.0)
        );
    }

    #[test]
    fn clearance_of_a_rectangle() {
        let segs = vec![(Point2::new(1.0, -1.0), Point2::new(1.0, 1.0))];
        let fp = Footprint::Rectangle {
            length: 0.2,
            width: 0.1,
        };
        let d = footprint_clearance(&fp, &Se2::new(0.0, 0.0, 0.0), &segs);
        assert!((d - 0.9).abs() < 1e-9);
        let d = footprint_clearance(&fp, &Se2::new(0.95, 0.0, 0.0), &segs);
        assert_eq!(d, 0.0);
    }
}
