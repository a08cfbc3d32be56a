//! # tagnav-sim: a deterministic simulator of the thesis's worlds
//!
//! Worlds ([`World`], YAML) hold walls, obstacles, tags, places and light; a
//! [`Simulator`] drives a [`RobotSpec`] through one with velocity commands and returns a
//! [`SimTick`] per physics step: ground truth, encoder ticks, and at their sub-rates camera
//! frames (rendered 8-bit images, or geometric detections) and laser scans. Faults
//! ([`Fault`]) can be switched on by name. Same seed, same bytes.
//!
//! This crate depends on `tagnav-core` only, never on the robot software it tests.
//!
//! ```no_run
//! use tagnav_sim::{driver_by_name, SimConfig, Simulator, World};
//! let world = World::builtin("small-arena")?;
//! let mut driver = driver_by_name("circle", &world, 1)?;
//! let mut sim = Simulator::new(world, SimConfig::default())?;
//! while sim.time() < 10.0 {
//!     let cmd = driver.command(sim.time(), &sim.truth());
//!     let tick = sim.step(cmd)?;
//!     if let Some(frame) = tick.frame { /* detect tags in frame.image */ let _ = frame; }
//! }
//! # Ok::<(), tagnav_sim::SimError>(())
//! ```

#![warn(missing_docs)]

pub mod config;
pub mod drivers;
pub mod error;
pub mod errors;
pub mod geom;
pub mod geometric;
pub mod laser;
pub mod render;
pub mod robot;
pub mod sim;
pub mod tag_frames;
pub mod walk;
pub mod world;

pub use config::{
    CameraKind, CameraSensor, Fault, FaultParams, LaserConfig, OdometryNoise, SimConfig,
};
pub use drivers::{driver_by_name, CircleDriver, Driver, TourDriver, WaypointDriver};
pub use error::SimError;
pub use errors::{CalibrationTruth, ErrorDraw, ErrorProfile};
pub use robot::RobotSpec;
pub use sim::{footprint_collides, CameraFrame, SimTick, Simulator};
pub use world::World;
