//! # tagnav-io: every file tagnav reads or writes
//!
//! | module | format | read | write |
//! | --- | --- | --- | --- |
//! | [`camera`] | ROS `camera_info` / OpenCV calibration YAML | [`load_camera`] | [`camera_yaml`] |
//! | [`camchain`] | Kalibr camera chain (`camchain.yaml`): a [`tagnav_core::CameraRig`] | [`read_camchain`] | - |
//! | [`tag_map`] | tag map YAML | [`load_tag_map`] | [`tag_map_yaml`] |
//! | [`detections_jsonl`] | tag detections, one JSON object a line (`tagnav map`) | [`read_detections_jsonl`] | [`write_detections_jsonl`] |
//! | [`robot`] | robot description YAML | [`load_robot`] | [`robot_yaml`] |
//! | [`odometry_csv`] | wheel odometry CSV | [`read_odometry_csv`] | [`odometry_csv()`] |
//! | [`tum`] | TUM trajectories (evo) | [`read_tum`] | [`write_tum`] |
//! | [`image`] | PNG, JPEG, PGM/PPM as 8-bit gray | [`load_gray`] | [`save_gray_png`] |
//! | [`recording`] | a robot's recording (folder) | [`FolderRecording`] | [`RecordingWriter`] |
//! | [`ros`] | ROS 2 messages (CDR) and their conversions | [`ros::from_cdr`] | [`ros::to_cdr`] |
//! | [`bag`] | ROS 2 bags (MCAP container; messages as bytes) | [`BagReader`] | [`BagWriter`] |
//!
//! Every file is written through [`write_atomic`] (temporary sibling, then rename), so no
//! reader ever sees half a file; every input is opened through [`open_input`] (regular
//! files only, never blocking) and text through [`read_text`] (size-capped, BOM dropped).
//! Every error is an [`IoError`] naming the file, and the line and field where known.
//!
//! A recording is read as a time-ordered stream of [`SensorEvent`]s through the
//! [`RecordingSource`] trait, so that a folder, a ROS 2 bag or the simulator feed the same
//! pipeline.
#![warn(missing_docs)]

pub mod atomic;
pub mod bag;
pub mod camchain;
pub mod camera;
mod csv;
pub mod detections_jsonl;
mod error;
pub mod file;
pub mod image;
pub mod odometry_csv;
pub mod recording;
pub mod robot;
pub mod ros;
pub mod tag_map;
pub mod tum;
mod yaml;

pub use atomic::{create_dir, lock_folder, write_atomic, write_atomic_with, FolderLock};
pub use bag::{BagMessage, BagReader, BagStop, BagSummary, BagWriter, ChannelInfo};
pub use camchain::{camchain_yaml, parse_camchain, read_camchain};
pub use camera::{camera_yaml, load_camera, parse_camera};
pub use detections_jsonl::{
    detections_jsonl, parse_detections_jsonl, read_detections_jsonl, write_detections_jsonl,
    DetectionRecord,
};
pub use error::IoError;
pub use file::{open_input, read_text, TextKind};
pub use image::{load_gray, save_gray_png};
pub use odometry_csv::{
    check_odometry_csv, odometry_csv, parse_odometry_csv, read_odometry_csv, OdometryCsvForm,
    OdometryCsvStream,
};
pub use recording::{
    ArrivalOrder, BagPaths, BagRecording, CameraFrame, FolderPaths, FolderRecording, ImageSource,
    PosePrior, RecordingInfo, RecordingSetup, RecordingSource, RecordingWriter, SensorEvent,
    TopicChoice, DEFAULT_BASE_FRAME,
};
pub use robot::{load_robot, parse_robot, robot_yaml};
pub use ros::{from_cdr, to_cdr, RosMessage};
pub use tag_map::{built_tag_map_yaml, load_tag_map, parse_tag_map, tag_map_yaml, TagMapStats};
pub use tum::{parse_tum, read_tum, write_tum, write_tum_pairs, write_tum_se3, write_tum_stream};

/// A file of the repository's `examples/config/`, for the tests that load the documented
/// example files.
#[cfg(test)]
pub(crate) fn example_config(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/config")
        .join(name)
}
