//! The one error type of `tagnav-sim`.

use thiserror::Error;

/// Everything that can go wrong while loading a world or running the simulator.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// A world file that could not be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// The file.
        file: String,
        /// What the system said.
        message: String,
    },
    /// A world file that is not valid YAML or does not match the schema.
    #[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Yaml {
        /// The file.
        file: String,
        /// The line of the problem, where known.
        line: Option<u64>,
        /// What the parser said.
        message: String,
    },
    /// A world file that parses but describes an impossible world: names the file, the
    /// entry (e.g. `tags[3] (id 7)`), the field and, where known, the line.
    #[error("{file}{}: {entry}: {field}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    World {
        /// The file.
        file: String,
        /// The entry's line in the file, where known.
        line: Option<u64>,
        /// The entry, e.g. `tags[3] (id 7)`.
        entry: String,
        /// The entry's field.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// No built-in world of that name.
    #[error("unknown world '{0}' (built-in: small-arena, large-arena, obstacle-course, hall)")]
    UnknownWorld(String),
    /// No robot of that name.
    #[error("unknown robot '{0}' (known: turtlebot2, burger)")]
    UnknownRobot(String),
    /// No driver of that name, or bad driver parameters.
    #[error("unknown driver '{name}': {reason}")]
    UnknownDriver {
        /// The driver asked for.
        name: String,
        /// Why it cannot be made.
        reason: String,
    },
    /// A world file that could not be read (missing, not a regular file, too large, not
    /// UTF-8): `tagnav_io`'s message, which names the file (kept as text: this enum is
    /// `Clone + PartialEq`, `IoError` is not).
    #[error("{0}")]
    Read(String),
    /// No built-in error profile of that name.
    #[error("unknown error profile '{0}' (built-in: ideal, thesis-lab, home-made)")]
    UnknownErrorProfile(String),
    /// No camera of that name.
    #[error("unknown camera '{0}' (known: rendered, geometric)")]
    UnknownCamera(String),
    /// No fault of that name.
    #[error("unknown fault '{0}' (known: moved-tag, false-tags, camera-dropout, wheel-slip, kidnap, blur)")]
    UnknownFault(String),
    /// A place the configuration or a driver needs is not in the world.
    #[error("world '{world}' has no place '{place}'")]
    MissingPlace {
        /// The world's name.
        world: String,
        /// The place asked for.
        place: String,
    },
    /// A configuration value outside its valid range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidConfig {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The valid range.
        reason: &'static str,
    },
    /// A velocity command with a NaN or infinite component.
    #[error("velocity command is not finite (v = {v}, w = {w})")]
    NonFiniteCommand {
        /// Linear velocity (m/s).
        v: f64,
        /// Angular velocity (rad/s).
        w: f64,
    },
    /// The start pose puts the robot's footprint into a wall or an obstacle.
    #[error("start pose ({x:.3}, {y:.3}) puts the robot into a wall or obstacle")]
    StartInCollision {
        /// Start position (m).
        x: f64,
        /// Start position (m).
        y: f64,
    },
    /// An error of tagnav-core (camera model, images, tag families).
    #[error(transparent)]
    Core(#[from] tagnav_core::CoreError),
}
