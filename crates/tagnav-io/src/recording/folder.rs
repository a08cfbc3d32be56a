//! The folder recording (images + `times.csv` + `odom.csv`) as a [`RecordingSource`].

use super::times_csv::{list_frames, FrameEntry};
use super::{
    CameraFrame, ImageSource, RecordingInfo, RecordingSetup, RecordingSource, SensorEvent,
};
use crate::IoError;
use std::path::PathBuf;
use tagnav_core::Odometry;

/// The files of a folder recording (any paths; `tagnav localize` takes each on its own).
#[derive(Debug, Clone, PartialEq)]
pub struct FolderPaths {
    /// Tag map (YAML).
    pub map: PathBuf,
    /// Camera calibration (ROS `camera_info` or OpenCV YAML).
    pub camera: PathBuf,
    /// Robot description (YAML).
    pub robot: PathBuf,
    /// Folder of images (stamps in `times.csv` or in the file names).
    pub images: PathBuf,
    /// Odometry CSV, if any.
    pub odom: Option<PathBuf>,
    /// Ground truth (TUM), if any.
    pub gt: Option<PathBuf>,
}

/// A folder recording's frames and odometry, replayed as events.
#[derive(Debug, Clone)]
pub struct FolderRecording {
    name: String,
    frames: Vec<FrameEntry>,
    odometry: Vec<Odometry>,
    /// Index of the current odometry reading.
    reading: usize,
    /// Whether the current reading has been given out (its frames come next).
    reading_given: bool,
    /// Index of the next frame.
    frame: usize,
    /// The odometry file's name, for warnings (`odometry` when none was given).
    odometry_file: String,
}

impl FolderRecording {
    /// Reads the files of a recording (tag map, camera, robot, the images' stamps, odometry,
    /// ground truth; the images themselves are read as their events are processed).
    pub fn open(paths: &FolderPaths) -> Result<(RecordingSetup, FolderRecording), IoError> {
        let map = crate::tag_map::load_tag_map(&paths.map)?;
        let camera = crate::camera::load_camera(&paths.camera)?;
        let robot = crate::robot::load_robot(&paths.robot)?;
        let frames = list_frames(&paths.images)?;
        let odometry = match &paths.odom {
            Some(p) => crate::odometry_csv::read_odometry_csv(p)?.1,
            None => Vec::new(),
        };
        let truth = match &paths.gt {
            Some(p) => Some(crate::tum::read_tum(p)?.to_se2()),
            None => None,
        };
        // The images folder's parent names the recording (`rec/images` -> `rec`).
        let name = paths
            .images
            .parent()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "recording".to_string());
        let setup = RecordingSetup {
            map,
            camera,
            robot,
            truth,
        };
        let mut rec = FolderRecording::new(name, frames, odometry);
        if let Some(p) = &paths.odom {
            rec.odometry_file = p.display().to_string();
        }
        Ok((setup, rec))
    }

    /// A recording of `frames` (in arrival order) and `odometry` (in time order).
    pub fn new(name: String, frames: Vec<FrameEntry>, odometry: Vec<Odometry>) -> Self {
        FolderRecording {
            name,
            frames,
            odometry,
            reading: 0,
            reading_given: false,
            frame: 0,
            odometry_file: "odometry".to_string(),
        }
    }

    fn next_frame(&mut self) -> SensorEvent {
        let f = &self.frames[self.frame];
        self.frame += 1;
        SensorEvent::Frame(CameraFrame {
            stamp: f.stamp,
            arrival: f.arrival,
            image: ImageSource::File(f.path.clone()),
        })
    }
}

impl RecordingSource for FolderRecording {
    fn next_event(&mut self) -> Option<Result<SensorEvent, IoError>> {
        loop {
            let Some(o) = self.odometry.get(self.reading).copied() else {
                // After the last reading: the frames that arrived later.
                return (self.frame < self.frames.len()).then(|| Ok(self.next_frame()));
            };
            if !self.reading_given {
                self.reading_given = true;
                return Some(Ok(SensorEvent::Odometry(o)));
            }
            if self
                .frames
                .get(self.frame)
                .is_some_and(|f| f.arrival <= o.stamp)
            {
                return Some(Ok(self.next_frame()));
            }
            self.reading += 1;
            self.reading_given = false;
        }
    }

    fn describe(&self) -> RecordingInfo {
        RecordingInfo {
            name: self.name.clone(),
            frames: Some(self.frames.len()),
            odometry: Some(self.odometry.len()),
        }
    }

    fn odometry_source(&self) -> String {
        self.odometry_file.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::OdometryReading;

    fn frame(stamp: f64, arrival: f64) -> FrameEntry {
        FrameEntry {
            path: PathBuf::from(format!("{stamp}.png")),
            stamp,
            arrival,
        }
    }

    fn odom(stamp: f64) -> Odometry {
        Odometry {
            stamp,
            reading: OdometryReading::Twist { v: 0.0, w: 0.0 },
        }
    }

    /// The events as `("o", stamp)` / `("f", stamp)`.
    fn order(mut rec: FolderRecording) -> Vec<(&'static str, f64)> {
        let mut out = Vec::new();
        while let Some(e) = rec.next_event() {
            match e.unwrap() {
                SensorEvent::Odometry(o) => out.push(("o", o.stamp)),
                SensorEvent::Frame(f) => out.push(("f", f.stamp)),
                SensorEvent::Detections(d) => out.push(("d", d.stamp)),
            }
        }
        out
    }

    #[test]
    fn frames_follow_the_reading_at_or_after_their_arrival() {
        let frames = vec![
            frame(0.0, 0.02),
            frame(0.1, 0.12),
            frame(0.2, 0.2),
            frame(0.5, 0.6),
        ];
        let odometry = vec![odom(0.0), odom(0.1), odom(0.2)];
        let rec = FolderRecording::new("r".into(), frames.clone(), odometry);
        assert_eq!(
            order(rec),
            vec![
                ("o", 0.0),
                ("o", 0.1),
                ("f", 0.0),
                ("o", 0.2),
                ("f", 0.1),
                ("f", 0.2),
                ("f", 0.5)
            ]
        );
        // without odometry: the frames in arrival order
        let rec = FolderRecording::new("r".into(), frames, Vec::new());
        assert_eq!(rec.describe().frames, Some(4));
        let stamps: Vec<f64> = order(rec).iter().map(|e| e.1).collect();
        assert_eq!(stamps, vec![0.0, 0.1, 0.2, 0.5]);
    }
}
