//! The three files that describe a robot in its map, shared by `localize` and `locate`.

use std::path::PathBuf;

/// `--map`, `--camera`, `--robot`.
#[derive(clap::Args, Debug)]
pub struct SetupFiles {
    /// Tag map (YAML).
    #[arg(long)]
    pub map: PathBuf,
    /// Camera calibration (ROS camera_info or OpenCV YAML).
    #[arg(long)]
    pub camera: PathBuf,
    /// Robot description (YAML: camera mount, wheels).
    #[arg(long)]
    pub robot: PathBuf,
}
