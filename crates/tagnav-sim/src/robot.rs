//! The simulated robots: TurtleBot 2 and TurtleBot 3 Burger (figures in `shared/REFERENCE.md`).

use crate::SimError;
use tagnav_core::{Footprint, MotionLimits, RobotConfig};

/// A robot the simulator can drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotSpec {
    /// "turtlebot2" or "burger".
    pub name: &'static str,
    /// Outline on the floor, for collisions.
    pub footprint: Footprint,
    /// Speed and acceleration limits the base enforces on commands.
    pub limits: MotionLimits,
    /// Wheels, encoders and camera mount (what the robot software is told).
    pub config: RobotConfig,
    /// Height of the robot body (m), for the record.
    pub height: f64,
}

impl RobotSpec {
    /// A robot by name: "turtlebot2" (354 x 354 x 420 mm, 0.65 m/s, 3.14 rad/s, wheels r
    /// 0.035 m, separation 0.230 m) or "burger" (138 x 178 x 192 mm, 0.22 m/s, 2.84 rad/s,
    /// wheels r 0.033 m, separation 0.160 m).
    pub fn by_name(name: &str) -> Result<RobotSpec, SimError> {
        match name {
            "turtlebot2" => Ok(RobotSpec {
                name: "turtlebot2",
                footprint: Footprint::turtlebot2(),
                limits: MotionLimits::turtlebot2(),
                config: RobotConfig::turtlebot2(),
                height: 0.420,
            }),
            "burger" => Ok(RobotSpec {
                name: "burger",
                footprint: Footprint::burger(),
                limits: MotionLimits::burger(),
                config: RobotConfig::burger(),
                height: 0.192,
            }),
            _ => Err(SimError::UnknownRobot(name.to_string())),
        }
    }

    /// The names `by_name` knows.
    pub fn names() -> &'static [&'static str] {
        &["turtlebot2", "burger"]
    }
}
