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
//!
//! Every run goes through the one closed loop, [`crate::pipeline::SimPipeline`], with the
//! planner as its controller ([`NavController`], in `run`): on the truth without any
//! estimator, on the EKF with one method (the default localizer and filter, corners
//! weighted with the fixed pixel noise). The search for the optimal path is
//! [`tagnav_planning::global`]; the summary, table and files are in `report`, the figure
//! of all paths in [`crate::plots::nav_paths`].

mod report;
mod run;

pub use report::{
    format_table, summarize, thesis_figures, write_outputs, Report, Summary, ThesisFigures,
};
pub use run::{run_all, run_once, NavController};

use nalgebra::Point2;
use serde::Serialize;
use tagnav_core::plane::{ring_edges, Segment};
use tagnav_core::Trajectory;
use tagnav_core::{Footprint, MotionLimits, Rng, Se2};
use tagnav_planning::global::{shortest_path, KnownMap, DEFAULT_CELL_M};
use tagnav_sim::{footprint_collides, RobotSpec, World};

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
    /// The world has no start to measure the optimal path from.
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
    /// From the pipeline (simulator, estimators).
    #[error(transparent)]
    Pipeline(#[from] crate::pipeline::PipelineError),
    /// Writing an output file (the file and the OS error are in the source).
    #[error(transparent)]
    Io(#[from] tagnav_io::IoError),
    /// Drawing the paths figure failed (plotters' message).
    #[error("drawing {}: {message}", file.display())]
    Draw {
        /// The figure's file.
        file: std::path::PathBuf,
        /// plotters' message.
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
    Err(not_a_place(world, text))
}

/// [`NavError::BadGoal`] for a name that is not a place of `world`.
fn not_a_place(world: &World, name: &str) -> NavError {
    NavError::BadGoal {
        goal: name.to_string(),
        world: world.name().to_string(),
        places: world
            .places()
            .keys()
            .cloned()
            .collect::<Vec<_>>()
            .join(", "),
    }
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
    /// True poses at the control rate (and at the arrival).
    #[serde(skip)]
    pub truth: Trajectory,
    /// The poses the planner was given, at the control rate.
    #[serde(skip)]
    pub estimate: Trajectory,
}

/// The start of a seeded run: the world's start moved by the jitter, redrawn (up to 20
/// times) while it collides.
pub fn jittered_start(world: &World, footprint: &Footprint, seed: u64) -> Result<Se2, NavError> {
    let base = world
        .place("start")
        .ok_or_else(|| not_a_place(world, "start"))?;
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

/// The walls' and obstacles' edges.
pub fn obstacle_segments(world: &World) -> Vec<Segment> {
    let mut out: Vec<Segment> = ring_edges(world.walls()).collect();
    for o in world.obstacles() {
        out.extend(ring_edges(o));
    }
    out
}

/// A world as the global search sees it.
struct WorldMap<'a>(&'a World);

impl KnownMap for WorldMap<'_> {
    fn bounds(&self) -> (Point2<f64>, Point2<f64>) {
        self.0.bounds()
    }
    fn is_free(&self, p: &Point2<f64>) -> bool {
        self.0.is_free(p)
    }
    fn edges(&self) -> Vec<Segment> {
        obstacle_segments(self.0)
    }
}

/// The reference of a goal: the shortest collision-free path from the world's start on
/// the map inflated by half the robot's width, and the time it takes at top speed.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimalRoute {
    /// Goal name.
    pub goal: String,
    /// Length of the path over the robot's top speed (s).
    pub time_s: f64,
    /// The path's waypoints, start to goal.
    pub path: Vec<Point2<f64>>,
}

/// `optimal_time_s` of a goal: the shortest path from the world's start on the map
/// inflated by half the robot's width, at top speed.
pub fn optimal_route(world: &World, goal: &Goal) -> Result<OptimalRoute, NavError> {
    let robot = RobotSpec::by_name(world.robot_name())?;
    let p = goal.point;
    let start = world
        .place("start")
        .ok_or(NavError::Unreachable { x: p.x, y: p.y })?;
    let path = shortest_path(
        &WorldMap(world),
        Point2::new(start.x, start.y),
        p,
        robot.footprint.half_width(),
        DEFAULT_CELL_M,
    )?;
    Ok(OptimalRoute {
        goal: goal.name.clone(),
        time_s: path.length_m / robot.limits.max_v,
        path: path.waypoints,
    })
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
            let route = optimal_route(&world, &goal).unwrap();
            let s = world.place("start").unwrap();
            let straight = (goal.point - Point2::new(s.x, s.y)).norm();
            assert!(
                route.time_s * 0.22 >= straight - 1e-6,
                "{g}: {}",
                route.time_s
            );
            assert!(route.path.len() >= 2);
        }
        assert!(matches!(
            parse_goal(&world, "D"),
            Err(NavError::BadGoal { .. })
        ));
        assert_eq!(
            parse_goal(&world, "1.5,2").unwrap().point,
            Point2::new(1.5, 2.0)
        );
    }
}
