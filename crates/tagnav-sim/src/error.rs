//! The one error type of `tagnav-sim`.

use thiserror::Error;

/// Everything that can go wrong while loading a world or running the simulator.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// A world file that could not be read.
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    /// A world file that is not valid YAML or does not match the schema.
    #[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Yaml {
        file: String,
        line: Option<u64>,
        message: String,
    },
    /// A world file that parses but describes an impossible world: names the file, the
    /// entry (e.g. `tags[3] (id 7)`) and the field.
    #[error("{file}: {entry}: {field}: {message}")]
    World {
        file: String,
        entry: String,
        field: String,
        message: String,
    },
    /// No built-in world of that name.
    #[error("unknown world '{0}' (built-in: small-arena, large-arena, obstacle-course)")]
    UnknownWorld(String),
    /// No robot of that name.
    #[error("unknown robot '{0}' (known: turtlebot2, burger)")]
    UnknownRobot(String),
    /// No driver of that name, or bad driver parameters.
    #[error("unknown driver '{name}': {reason}")]
    UnknownDriver { name: String, reason: String },
    /// No fault of that name.
    #[error("unknown fault '{0}' (known: moved-tag, false-tags, camera-dropout, wheel-slip, kidnap, blur)")]
    UnknownFault(String),
    /// A place the configuration or a driver needs is not in the world.
    #[error("world '{world}' has no place '{place}'")]
    MissingPlace { world: String, place: String },
    /// A configuration value outside its valid range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidConfig {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A velocity command with a NaN or infinite component.
    #[error("velocity command is not finite (v = {v}, w = {w})")]
    NonFiniteCommand { v: f64, w: f64 },
    /// The start pose puts the robot's footprint into a wall or an obstacle.
    #[error("start pose ({x:.3}, {y:.3}) puts the robot into a wall or obstacle")]
    StartInCollision { x: f64, y: f64 },
    /// An error of tagnav-core (camera model, images, tag families).
    #[error(transparent)]
    Core(#[from] tagnav_core::CoreError),
}
