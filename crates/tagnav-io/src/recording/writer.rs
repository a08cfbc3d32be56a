//! Writing a folder recording, reading by reading (`tagnav sim --export-recording`).
//!
//! The recording is written into a sibling folder `DIR.partial-<pid>` and renamed to `DIR`
//! by [`RecordingWriter::finish`], after `times.csv` and the other text files: `DIR` is
//! never a folder of images without its stamps. A writer dropped unfinished (an error)
//! removes its partial folder; a killed run leaves `DIR.partial-<pid>`, named for what it
//! is. In a `DIR` that exists, the recording's files replace those of their names once
//! the new recording is whole (`images/` in one rename); other files stay.

use super::times_csv::{times_csv, FrameEntry};
use crate::{write_atomic, IoError};
use std::path::{Path, PathBuf};
use tagnav_core::{CameraModel, GrayImage, Odometry, RobotConfig, TagMap, Trajectory};

/// Writes a folder recording: images as they come ([`RecordingWriter::frame`]), the text
/// files at the end ([`RecordingWriter::finish`]). Every file goes through
/// [`write_atomic`].
#[derive(Debug)]
pub struct RecordingWriter {
    /// The folder the recording ends up in.
    target: PathBuf,
    /// The partial folder written into until [`RecordingWriter::finish`].
    dir: PathBuf,
    /// Set by `finish`, so that drop leaves the folder.
    finished: bool,
    odometry: Vec<Odometry>,
    frames: Vec<FrameEntry>,
}

impl RecordingWriter {
    /// Starts a recording for `dir`, written into `dir.partial-<pid>` (created, with
    /// `images/` inside) until [`RecordingWriter::finish`].
    pub fn new(dir: &Path) -> Result<RecordingWriter, IoError> {
        let partial = sibling(dir, "partial");
        if partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(|source| IoError::Write {
                file: partial.clone(),
                source,
            })?;
        }
        crate::atomic::create_dir(&partial.join("images"))?;
        Ok(RecordingWriter {
            target: dir.to_path_buf(),
            dir: partial,
            finished: false,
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
        mut self,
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
        self.rename_into_place()?;
        self.finished = true;
        Ok(())
    }

    /// The partial folder becomes the target. A target that exists keeps its other files:
    /// each file of the recording replaces the one of its name (a rename), and `images/`
    /// (with its `times.csv`) replaces the old `images/` in one rename, the old one moved
    /// aside first and removed after.
    fn rename_into_place(&self) -> Result<(), IoError> {
        let write_err = |file: &Path| {
            let file = file.to_path_buf();
            move |source| IoError::Write { file, source }
        };
        match std::fs::symlink_metadata(&self.target) {
            Err(_) => {
                return std::fs::rename(&self.dir, &self.target).map_err(write_err(&self.target))
            }
            Ok(m) if !m.is_dir() => {
                return Err(IoError::OutputNotRegular {
                    file: self.target.clone(),
                    kind: crate::file::file_type_name(&m),
                })
            }
            Ok(_) => {}
        }
        let entries = std::fs::read_dir(&self.dir).map_err(write_err(&self.dir))?;
        for entry in entries {
            let name = entry.map_err(write_err(&self.dir))?.file_name();
            let (from, to) = (self.dir.join(&name), self.target.join(&name));
            if to.is_dir() {
                let old = sibling(&to, "old");
                std::fs::rename(&to, &old).map_err(write_err(&to))?;
                if let Err(e) = std::fs::rename(&from, &to) {
                    let _ = std::fs::rename(&old, &to);
                    return Err(write_err(&to)(e));
                }
                std::fs::remove_dir_all(&old).map_err(write_err(&old))?;
            } else {
                std::fs::rename(&from, &to).map_err(write_err(&to))?;
            }
        }
        std::fs::remove_dir(&self.dir).map_err(write_err(&self.dir))
    }

    /// The folder the recording is written into until it is finished.
    pub fn partial_dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// `dir.<what>-<pid>`: a sibling of `dir`, so that renames stay on one file system.
fn sibling(dir: &Path, what: &str) -> PathBuf {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".to_string());
    dir.with_file_name(format!("{name}.{what}-{}", std::process::id()))
}
