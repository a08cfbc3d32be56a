//! Writing a folder recording, reading by reading (`tagnav sim --export-recording`).

use super::times_csv::{times_csv, FrameEntry};
use crate::{write_atomic, IoError};
use std::path::{Path, PathBuf};
use tagnav_core::{CameraModel, GrayImage, Odometry, RobotConfig, TagMap, Trajectory};

/// Writes a folder recording: images as they come ([`RecordingWriter::frame`]), the text
/// files at the end ([`RecordingWriter::finish`]). Every file goes through
/// [`write_atomic`].
#[derive(Debug)]
pub struct RecordingWriter {
    dir: PathBuf,
    odometry: Vec<Odometry>,
    frames: Vec<FrameEntry>,
}

impl RecordingWriter {
    /// Starts a recording in `dir` (created, with `images/` inside).
    pub fn new(dir: &Path) -> Result<RecordingWriter, IoError> {
        crate::atomic::create_dir(&dir.join("images"))?;
        Ok(RecordingWriter {
            dir: dir.to_path_buf(),
            odometry: Vec::new(),
            frames: Vec::new(),
        })
    }

    /// Adds an odometry reading (readings in time order, all of one form).
    pub fn odometry(&mut self, reading: Odometry) {
        self.odometry.push(reading);
    }

    /// Writes a frame's image as `images/frame_NNNNNN.png` (numbered from 0).
    pub fn frame(&mut self, stamp: f64, arrival: f64, image: &GrayImage) -> Result<(), IoError> {
        let name = format!("frame_{:06}.png", self.frames.len());
        crate::image::save_gray_png(image, &self.dir.join("images").join(&name))?;
        self.frames.push(FrameEntry {
            path: PathBuf::from(name),
            stamp,
            arrival,
        });
        Ok(())
    }

    /// Writes `odom.csv`, `images/times.csv`, `gt.tum` (the ground truth) and the map,
    /// camera and robot YAML files.
    pub fn finish(
        self,
        map: &TagMap,
        camera: &CameraModel,
        robot: &RobotConfig,
        truth: &Trajectory,
    ) -> Result<(), IoError> {
        let write = |name: &str, text: String| write_atomic(&self.dir.join(name), text.as_bytes());
        write(
            "odom.csv",
            crate::odometry_csv::odometry_csv(&self.odometry),
        )?;
        write("images/times.csv", times_csv(&self.frames))?;
        crate::tum::write_tum(&self.dir.join("gt.tum"), truth)?;
        write("map.yaml", crate::tag_map::tag_map_yaml(map))?;
        write("camera.yaml", crate::camera::camera_yaml(camera))?;
        write("robot.yaml", crate::robot::robot_yaml(robot))?;
        Ok(())
    }
}
