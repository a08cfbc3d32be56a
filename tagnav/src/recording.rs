//! A robot's recording, and localizing it (`tagnav localize`).
//!
//! A recording is a folder (any paths can be given separately on the command line):
//!
//! ```text
//! images/            frames (PNG, JPEG, PGM), with images/times.csv (file,t[,arrival])
//!                    or stamps as file names (1699999999.123456.png)
//! odom.csv           wheel odometry: t,left_ticks,right_ticks | t,v,w | t,x,y,yaw
//! gt.tum             ground truth (optional), TUM: t x y z qx qy qz qw
//! map.yaml camera.yaml robot.yaml   the tag map, the calibration, the robot
//! ```
//!
//! (formats: [`crate::formats`], [`tagnav_core::files`], [`crate::tum`].) Frames and
//! odometry go through the same [`Estimator`] as a simulated run, in the order they
//! arrived: every odometry reading, then the frames that arrived by its stamp; so a
//! recording that `tagnav sim --export-recording` wrote gives the figures of the run itself.

use crate::formats::{self, FormatError, FrameEntry};
use crate::pipeline::{detector_config_for, Estimator, RunLog};
use crate::scenarios::{metrics_of, Metrics, MetricsHead, ScenarioError, SimRun, SimSpec};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tagnav_core::{CameraModel, Odometry, RobotConfig, Se2, TagMap};
use tagnav_sim::{CameraKind, SimTick};

/// A loaded recording.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The tag map.
    pub map: TagMap,
    /// The camera.
    pub camera: CameraModel,
    /// The robot.
    pub robot: RobotConfig,
    /// Frames in arrival order.
    pub frames: Vec<FrameEntry>,
    /// Odometry in time order (may be empty).
    pub odometry: Vec<Odometry>,
    /// Ground truth, if given.
    pub truth: Option<Vec<(f64, Se2)>>,
}

impl Recording {
    /// Loads the files of a recording.
    pub fn load(
        map: &Path,
        camera: &Path,
        robot: &Path,
        images: &Path,
        odom: Option<&Path>,
        gt: Option<&Path>,
    ) -> Result<Recording, ScenarioError> {
        let core = |e: tagnav_core::CoreError| ScenarioError::Invalid(e.to_string());
        let fmt = |e: FormatError| ScenarioError::Invalid(e.to_string());
        let map = tagnav_core::files::load_tag_map(map).map_err(core)?;
        let camera = tagnav_core::files::load_camera(camera).map_err(core)?;
        let robot = tagnav_core::files::load_robot(robot).map_err(core)?;
        let frames = formats::list_frames(images).map_err(fmt)?;
        let odometry = match odom {
            Some(p) => formats::read_odometry_csv(p).map_err(fmt)?.1,
            None => Vec::new(),
        };
        let truth = match gt {
            Some(p) => Some(
                crate::tum::read_tum(p)
                    .map_err(|e| ScenarioError::Invalid(e.to_string()))?
                    .into_iter()
                    .map(|(t, pose)| (t, pose.to_se2()))
                    .collect(),
            ),
            None => None,
        };
        Ok(Recording {
            map,
            camera,
            robot,
            frames,
            odometry,
            truth,
        })
    }
}

/// A localized recording.
pub struct LocalizedRecording {
    /// What was recorded (truth = the recording's ground truth, or empty).
    pub log: RunLog,
    /// Figures (against the ground truth, when given).
    pub metrics: Metrics,
}

/// Runs a recording through vision and estimation; `progress(done, total)` per frame.
pub fn localize(
    rec: &Recording,
    name: &str,
    mut progress: impl FnMut(usize, usize),
) -> Result<LocalizedRecording, ScenarioError> {
    let started = Instant::now();
    let detector = detector_config_for(&rec.map);
    let max_pixels = detector.max_pixels;
    // The odometry-only trajectory starts at the true pose when known.
    let start = match (&rec.truth, rec.odometry.first()) {
        (Some(gt), Some(o)) if !gt.is_empty() => {
            let times: Vec<f64> = gt.iter().map(|p| p.0).collect();
            let i = times.partition_point(|&t| t < o.stamp).min(gt.len() - 1);
            gt[i].1
        }
        (Some(gt), None) if !gt.is_empty() => gt[0].1,
        _ => Se2::identity(),
    };
    let mut est = Estimator::new(
        rec.map.clone(),
        rec.camera,
        rec.robot,
        Some(detector),
        start,
    )?;
    let mut log = RunLog::default();
    let total = rec.frames.len();
    let mut next = 0;
    let run_frame =
        |est: &mut Estimator, log: &mut RunLog, f: &FrameEntry| -> Result<(), ScenarioError> {
            let img = crate::image_io::load_gray(&f.path, max_pixels)
                .map_err(|e| ScenarioError::Invalid(e.to_string()))?;
            let r = est.frame(f.stamp, Some(&img), None)?;
            log.record_frame(&r);
            Ok(())
        };
    for o in &rec.odometry {
        est.odometry(o)?;
        while next < total && rec.frames[next].arrival <= o.stamp {
            run_frame(&mut est, &mut log, &rec.frames[next])?;
            next += 1;
            progress(next, total);
        }
        log.record_step(o.stamp, &est);
    }
    let no_odometry = rec.odometry.is_empty();
    while next < total {
        run_frame(&mut est, &mut log, &rec.frames[next])?;
        if no_odometry {
            log.record_step(rec.frames[next].stamp, &est);
        }
        next += 1;
        progress(next, total);
    }
    if no_odometry {
        log.odometry.clear();
    }
    log.truth = rec.truth.clone().unwrap_or_default();
    let first = rec
        .odometry
        .first()
        .map(|o| o.stamp)
        .or(rec.frames.first().map(|f| f.stamp))
        .unwrap_or(0.0);
    let last = rec
        .odometry
        .last()
        .map(|o| o.stamp)
        .into_iter()
        .chain(rec.frames.last().map(|f| f.stamp))
        .fold(first, f64::max);
    let metrics = metrics_of(
        &log,
        MetricsHead {
            world: name.to_string(),
            driver: "recording".to_string(),
            seed: 0,
            duration_s: last - first,
            wall_s: started.elapsed().as_secs_f64(),
            camera: "recording".to_string(),
            faults: Vec::new(),
            timing: est.times,
        },
    );
    Ok(LocalizedRecording { log, metrics })
}

/// Writes a simulated run as a recording, tick by tick ([`RecordingWriter::record`]) and
/// then the rest ([`RecordingWriter::finish`]).
pub struct RecordingWriter {
    dir: PathBuf,
    odometry: Vec<Odometry>,
    frames: Vec<(String, f64, f64)>,
}

impl RecordingWriter {
    /// Starts a recording in `dir` (created; `images/` inside). Needs the rendered camera.
    pub fn new(dir: &Path, spec: &SimSpec) -> Result<RecordingWriter, ScenarioError> {
        if spec.camera != CameraKind::Rendered {
            return Err(ScenarioError::Invalid(
                "--export-recording needs the rendered camera (images)".into(),
            ));
        }
        let images = dir.join("images");
        std::fs::create_dir_all(&images).map_err(|source| ScenarioError::Io {
            file: images.clone(),
            source,
        })?;
        Ok(RecordingWriter {
            dir: dir.to_path_buf(),
            // The encoders' reading at time 0, as the simulator's first baseline.
            odometry: vec![Odometry {
                stamp: 0.0,
                reading: tagnav_core::OdometryReading::Ticks { left: 0, right: 0 },
            }],
            frames: Vec::new(),
        })
    }

    /// Records one step: odometry, and the frame's image if there is one.
    pub fn record(&mut self, tick: &SimTick) -> Result<(), ScenarioError> {
        self.odometry.push(tick.odometry);
        if let Some(frame) = &tick.frame {
            if let Some(img) = &frame.image {
                let name = format!("frame_{:06}.png", self.frames.len());
                let path = self.dir.join("images").join(&name);
                crate::image_io::save_gray_png(img, &path)
                    .map_err(|e| ScenarioError::Invalid(e.to_string()))?;
                self.frames.push((name, frame.stamp, tick.time));
            }
        }
        Ok(())
    }

    /// Writes `odom.csv`, `images/times.csv`, `gt.tum` and the YAML files.
    pub fn finish(self, run: &SimRun) -> Result<(), ScenarioError> {
        let write = |name: &str, text: String| -> Result<(), ScenarioError> {
            let p = self.dir.join(name);
            crate::plots::write_atomic(&p, text.as_bytes())?;
            Ok(())
        };
        write("odom.csv", formats::odometry_csv(&self.odometry))?;
        write("images/times.csv", formats::times_csv(&self.frames))?;
        let gt = self.dir.join("gt.tum");
        crate::tum::write_tum(&gt, &run.log.truth).map_err(|source| ScenarioError::Io {
            file: gt.clone(),
            source,
        })?;
        write("map.yaml", formats::tag_map_yaml(&run.world.tag_map()))?;
        write("camera.yaml", formats::camera_yaml(&run.camera))?;
        write("robot.yaml", formats::robot_yaml(&run.robot))?;
        Ok(())
    }
}
