//! # tagnav-planning
//!
//! Local planners that turn a pose belief, a laser scan and a goal into a velocity command:
//! Bug-0 (as the thesis describes it), Bug-1 and Bug-2 (Lumelsky and Stepanov) and the
//! Dynamic Window Approach (Fox, Burgard and Thrun 1997; thesis eq. 2.7-2.12).
//!
//! - [`bug`]: the three Bug planners, with loop detection;
//! - [`boundary`]: boundary following on the laser (one side, set distance, footprint-aware
//!   braking);
//! - [`dwa`]: dynamic window, admissible velocities, footprint rollouts on the laser's
//!   points, heading/clearance/velocity score, with a path through [`grid`] (an occupancy
//!   grid built from the scans as the robot goes, no prior map) as the heading target and a
//!   stall recovery;
//! - [`fix`]: arrive on a fresh fix: near the goal, with a stale estimate, stop and turn
//!   toward a mapped tag the camera should see, wait for a tag measurement, then finish;
//! - [`global`]: the shortest collision-free path on a known map (grid search on the
//!   inflated map, then string pulling), the reference the experiments compare against;
//! - [`shape`]: the footprint's distance queries, scan helpers, and the pose history that
//!   re-expresses a scan taken up to a control period ago in the current base frame.
//!
//! Benchmark (`benches/dwa.rs`): one DWA evaluation on 360 beams in a cluttered box,
//! 0.36-0.65 ms on the shared 2-core build machine depending on its load (aim: under 1 ms);
//! a full tick (grid update, replanning every 0.5 s, DWA) about 1.4 ms.

#![warn(missing_docs)]

pub mod boundary;
pub mod bug;
pub mod dwa;
pub mod error;
pub mod fix;
pub mod global;
pub mod grid;
pub mod shape;

pub use boundary::{Side, WallFollower};
pub use bug::{Bug0, Bug1, Bug2, BugConfig, TurnRule};
pub use dwa::{is_admissible, Candidate, Dwa, DwaChoice, DwaConfig};
pub use error::PlanningError;
pub use fix::{FixSeeker, FixSeekerConfig, Landmark, SeekState};
pub use global::{shortest_path, KnownMap, ShortestPath};
pub use grid::OccupancyGrid;
pub use shape::Shape;

use nalgebra::Point2;
use tagnav_core::{Belief, Footprint, LaserScan, MotionLimits, VelocityCommand};

/// A planner: belief, laser scan and goal in, velocity command out. Called once per
/// control period.
pub trait Planner {
    /// The planner's name (`bug0`, `bug1`, `bug2`, `dwa`).
    fn name(&self) -> &str;
    /// The command for this control period. `goal` is in the map frame.
    fn command(&mut self, belief: &Belief, scan: &LaserScan, goal: Point2<f64>) -> VelocityCommand;
    /// Forgets all state (a new run).
    fn reset(&mut self) {}
}

/// Names [`planner_by_name`] knows.
pub const PLANNER_NAMES: [&str; 4] = ["bug0", "bug1", "bug2", "dwa"];

/// A planner by name with default settings for the given robot.
pub fn planner_by_name(
    name: &str,
    limits: MotionLimits,
    footprint: Footprint,
) -> Result<Box<dyn Planner>, PlanningError> {
    Ok(match name {
        "bug0" => Box::new(Bug0::new(BugConfig::new(limits, footprint))?),
        "bug1" => Box::new(Bug1::new(BugConfig::new(limits, footprint))?),
        "bug2" => Box::new(Bug2::new(BugConfig::new(limits, footprint))?),
        "dwa" => Box::new(Dwa::new(DwaConfig::new(limits, footprint))?),
        _ => {
            return Err(PlanningError::UnknownPlanner {
                name: name.to_string(),
            })
        }
    })
}
