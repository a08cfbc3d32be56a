//! The folder recording (images + `times.csv` + `odom.csv`) as a [`RecordingSource`].

use super::times_csv::{list_frames, FrameEntry};
use super::{
    CameraFrame, ImageSource, RecordingInfo, RecordingSetup, RecordingSource, SensorEvent,
};
use crate::odometry_csv::OdometryCsvStream;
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

/// Where a folder recording's readings come from.
#[derive(Debug)]
enum Readings {
    /// Readings in memory.
    Memory(std::vec::IntoIter<Odometry>),
    /// An odometry file read line by line as the replay goes (checked whole at `open`).
    File(OdometryCsvStream),
}

impl Iterator for Readings {
    type Item = Result<Odometry, IoError>;
    fn next(&mut self) -> Option<Self::Item> {
        match self {
            Readings::Memory(v) => v.next().map(Ok),
            Readings::File(s) => s.next(),
        }
    }
}

/// A folder recording's frames and odometry, replayed as events. The odometry file is
/// read line by line as the events are given: memory does not grow with its length.
#[derive(Debug)]
pub struct FolderRecording {
    name: String,
    frames: Vec<FrameEntry>,
    odometry: Readings,
    /// Number of readings.
    readings: usize,
    /// The current reading (`None`: the next is to be read).
    current: Option<Odometry>,
    /// No reading left.
    readings_done: bool,
    /// Whether the current reading has been given out (its frames come next).
    reading_given: bool,
    /// Index of the next frame.
    frame: usize,
    /// The odometry file's name, for warnings (`odometry` when none was given).
    odometry_file: String,
}

impl FolderRecording {
    /// Reads the files of a recording (tag map, camera, robot, the images' stamps, ground
    /// truth; the odometry file is checked line by line here and read again as the events
    /// are given; the images are read as their events are processed).
    pub fn open(paths: &FolderPaths) -> Result<(RecordingSetup, FolderRecording), IoError> {
        let map = crate::tag_map::load_tag_map(&paths.map)?;
        let camera = crate::camera::load_camera(&paths.camera)?;
        let robot = crate::robot::load_robot(&paths.robot)?;
        let frames = list_frames(&paths.images)?;
        let odometry = match &paths.odom {
            // Every line is checked before the first event: a bad line refuses the file.
            Some(p) => Some((
                crate::odometry_csv::check_odometry_csv(p)?.1,
                OdometryCsvStream::open(p)?,
            )),
            None => None,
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
            more_cameras: Vec::new(),
        };
        let mut rec = FolderRecording::new(name, frames, Vec::new());
        if let (Some(p), Some((n, stream))) = (&paths.odom, odometry) {
            rec.odometry_file = p.display().to_string();
            rec.odometry = Readings::File(stream);
            rec.readings = n;
        }
        Ok((setup, rec))
    }

    /// A recording of `frames` (in arrival order) and `odometry` (in time order).
    pub fn new(name: String, frames: Vec<FrameEntry>, odometry: Vec<Odometry>) -> Self {
        FolderRecording {
            name,
            frames,
            readings: odometry.len(),
            odometry: Readings::Memory(odometry.into_iter()),
            current: None,
            readings_done: false,
            reading_given: false,
            frame: 0,
            odometry_file: "odometry".to_string(),
        }
    }

    /// The next frame's event; `None` after the last.
    fn next_frame(&mut self) -> Option<SensorEvent> {
        let f = self.frames.get(self.frame)?;
        self.frame += 1;
        Some(SensorEvent::Frame(CameraFrame {
            stamp: f.stamp,
            arrival: f.arrival,
            image: ImageSource::File(f.path.clone()),
            camera: 0,
        }))
    }
}

impl RecordingSource for FolderRecording {
    fn next_event(&mut self) -> Option<Result<SensorEvent, IoError>> {
        loop {
            if self.current.is_none() && !self.readings_done {
                match self.odometry.next() {
                    Some(Ok(o)) => {
                        self.current = Some(o);
                        self.reading_given = false;
                    }
                    // One line lost (the file changed since it was checked): said, skipped.
                    Some(Err(e)) => return Some(Err(e)),
                    None => self.readings_done = true,
                }
            }
            let Some(o) = self.current else {
                // After the last reading: the frames that arrived later.
                return self.next_frame().map(Ok);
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
                return self.next_frame().map(Ok);
            }
            self.current = None;
        }
    }

    fn describe(&self) -> RecordingInfo {
        RecordingInfo {
            name: self.name.clone(),
            frames: Some(self.frames.len()),
            odometry: Some(self.readings),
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
                SensorEvent::Prior(p) => out.push(("p", p.stamp)),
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
