//! The inputs of `tagnav map`: the rig (one camera file and its mount today), the odometry
//! (a TUM file of 6-DoF body poses, or the planar odometry CSV forms integrated here), and
//! the observations (a detections JSON-lines file, or a recording folder's images run
//! through the detector).

use anyhow::Context;
use std::path::Path;
use tagnav::pipeline::refine::DeadReckoning;
use tagnav::vision::{Detector, DetectorConfig};
use tagnav_core::{Odometry, RobotConfig, Se3, Stamped, TagFamilyKind, Trajectory};
use tagnav_io::recording::times_csv::list_frames;
use tagnav_io::{FolderRecording, RecordingSource, SensorEvent};
use tagnav_mapping::{MapCamera, OdometryPoses, TagObservation};

/// The rig from one camera file and its mount (`base_from_camera` of the robot file, or
/// the identity: the body is the camera; the camera is named `name` in detections), or
/// from a Kalibr `camchain.yaml` (its cameras by name, mounts from `T_cam_imu`/`T_cn_cnm1`).
///
/// The one place a rig is made: a camera chain (several named cameras with their
/// `body_from_camera`) becomes a `Vec<MapCamera>` here.
pub fn rig_from_camera(
    camera: &Path,
    robot: Option<&RobotConfig>,
    name: &str,
) -> anyhow::Result<Vec<MapCamera>> {
    let model = match tagnav_io::load_camera(camera) {
        Ok(model) => model,
        Err(camera_error) => {
            // not a single camera: a Kalibr camchain (cam0, cam1, ... with their mounts)
            return match tagnav_io::read_camchain(camera) {
                Ok(rig) => Ok(rig
                    .cameras
                    .into_iter()
                    .map(|c| MapCamera {
                        name: c.name,
                        model: c.model,
                        body_from_camera: c.body_from_camera,
                    })
                    .collect()),
                Err(chain_error) => Err(anyhow::anyhow!(
                    "{camera_error}\n(nor is it a Kalibr camchain: {chain_error})"
                )),
            };
        }
    };
    Ok(vec![MapCamera {
        name: name.to_string(),
        model,
        body_from_camera: robot.map_or_else(Se3::identity, |r| r.base_from_camera),
    }])
}

/// Odometry poses `odom_from_body`: a TUM file (`.tum`, `.txt`) as given, a CSV (the
/// folder recording's forms) integrated with the robot's wheels.
pub fn load_odometry(path: &Path, robot: Option<&RobotConfig>) -> anyhow::Result<OdometryPoses> {
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if !is_csv {
        return Ok(tagnav_io::read_tum(path)?);
    }
    let (_, readings) = tagnav_io::read_odometry_csv(path)?;
    let robot = robot.with_context(|| {
        format!(
            "{}: wheel odometry needs --robot (wheel radius, separation, ticks per revolution)",
            path.display()
        )
    })?;
    integrate_planar(&readings, robot).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Dead reckoning of planar odometry readings into body poses (exact arcs for wheel
/// motion, twists held since the previous reading; [`DeadReckoning`]).
pub fn integrate_planar(
    readings: &[Odometry],
    robot: &RobotConfig,
) -> Result<OdometryPoses, String> {
    let mut dead_reckoning = DeadReckoning::new(robot);
    let mut out = Vec::with_capacity(readings.len());
    for (i, o) in readings.iter().enumerate() {
        let pose = dead_reckoning
            .add(o)
            .map_err(|_| format!("odometry reading {} is not finite", i + 1))?;
        out.push(Stamped::new(o.stamp, pose.to_se3()));
    }
    Ok(Trajectory::new(out))
}

/// Observations from a detections JSON-lines file.
pub fn read_detections(path: &Path, rig: &[MapCamera]) -> anyhow::Result<Vec<TagObservation>> {
    let names: Vec<&str> = rig.iter().map(|c| c.name.as_str()).collect();
    let records = tagnav_io::read_detections_jsonl(path, &names)?;
    Ok(records
        .into_iter()
        .map(|r| TagObservation {
            stamp: r.stamp,
            camera: r.camera,
            family: r.family,
            id: r.id,
            corners: r.corners,
            size: r.size,
        })
        .collect())
}

/// Observations from a recording folder's images: every frame through the detector (camera
/// 0 of the rig), with a progress callback `(done, total)`.
pub fn detect_folder(
    images: &Path,
    families: Vec<TagFamilyKind>,
    progress: impl FnMut(usize, usize),
) -> anyhow::Result<(Vec<TagObservation>, Vec<String>)> {
    let frames = list_frames(images)?;
    let name = images.display().to_string();
    let mut rec = FolderRecording::new(name, frames, Vec::new());
    let (obs, _, warnings) = detect_recording(&mut rec, families, progress)?;
    Ok((obs, warnings))
}

/// A recording's events as the mapper's inputs: every image through the detector (or the
/// recorded detections), as camera 0's observations in stamp order; the odometry readings;
/// the warnings (skipped events). `progress(done, total)` after each frame.
pub fn detect_recording(
    rec: &mut dyn RecordingSource,
    families: Vec<TagFamilyKind>,
    mut progress: impl FnMut(usize, usize),
) -> anyhow::Result<(Vec<TagObservation>, Vec<Odometry>, Vec<String>)> {
    let total = rec.describe().frames.unwrap_or(0);
    let config = DetectorConfig {
        families,
        // the corner fit: a quarter of AprilTag 3's corner error, and the mapper's
        // single-anchor heading is only as good as the anchor's corners
        refine_corners: true,
        ..DetectorConfig::default()
    };
    let max_pixels = config.max_pixels;
    let mut detector = Detector::new(config).context("detector configuration")?;
    let mut obs = Vec::new();
    let mut readings = Vec::new();
    let mut warnings = Vec::new();
    let mut done = 0;
    let push = |obs: &mut Vec<TagObservation>, stamp: f64, dets: Vec<tagnav_core::Detection>| {
        obs.extend(
            dets.iter()
                .map(|d| TagObservation::from_detection(stamp, 0, d)),
        );
    };
    while let Some(event) = rec.next_event() {
        warnings.extend(rec.take_warnings());
        let frame = match event {
            Ok(SensorEvent::Frame(f)) => f,
            Ok(SensorEvent::Odometry(o)) => {
                readings.push(o);
                continue;
            }
            Ok(SensorEvent::Detections(d)) => {
                done += 1;
                progress(done, total.max(done));
                push(&mut obs, d.stamp, d.value);
                continue;
            }
            // a mapping run has no filter to set
            Ok(SensorEvent::Prior(_)) => continue,
            Err(e) => {
                warnings.push(format!("skipped an event: {e}"));
                continue;
            }
        };
        done += 1;
        progress(done, total.max(done));
        let image = match frame.image.load(max_pixels) {
            Ok(i) => i,
            Err(e) => {
                warnings.push(format!("skipped a frame: {e}"));
                continue;
            }
        };
        match detector.detect(&image) {
            Ok(d) => push(&mut obs, frame.stamp, d),
            Err(e) => warnings.push(format!("frame at {:.3} s: {e}", frame.stamp)),
        }
    }
    warnings.extend(rec.take_warnings());
    // frames come in arrival order; the mapper needs stamp order
    obs.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
    readings.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
    Ok((obs, readings, warnings))
}

/// What `tagnav map --bag` reads from a bag: the camera (its `CameraInfo`, or the file
/// given) mounted by tf (or the robot file), the detections of its images (or its
/// apriltag detection arrays), and its odometry dead-reckoned into body poses.
pub struct BagInputs {
    /// The rig (one camera, `cam0`).
    pub rig: Vec<MapCamera>,
    /// Observations, in stamp order.
    pub observations: Vec<TagObservation>,
    /// Body poses from the bag's odometry.
    pub odometry: OdometryPoses,
    /// What was skipped.
    pub warnings: Vec<String>,
}

/// Reads a ROS 2 bag for the mapper through the bag recording `localize --bag` uses.
/// `anchor` is the tag map handed to the reader (the bag recording needs one).
pub fn read_bag(
    paths: &tagnav_io::BagPaths,
    families: Vec<TagFamilyKind>,
    progress: impl FnMut(usize, usize),
) -> anyhow::Result<BagInputs> {
    let max_pixels = DetectorConfig::default().max_pixels;
    let (setup, mut rec) = tagnav_io::BagRecording::open(paths, max_pixels)?;
    let (observations, readings, warnings) = detect_recording(&mut rec, families, progress)?;
    if readings.is_empty() {
        anyhow::bail!(
            "{}: no odometry readings (JointState with --robot, Odometry or TwistStamped): the mapper needs odometry",
            paths.bag.display()
        );
    }
    let odometry = integrate_planar(&readings, &setup.robot)
        .map_err(|e| anyhow::anyhow!("{}: {e}", paths.bag.display()))?;
    Ok(BagInputs {
        rig: vec![MapCamera {
            name: "cam0".into(),
            model: setup.camera,
            body_from_camera: setup.robot.base_from_camera,
        }],
        observations,
        odometry,
        warnings,
    })
}
