//! The inputs of `tagnav map`: the rig (one camera file and its mount today), the odometry
//! (a TUM file of 6-DoF body poses, or the planar odometry CSV forms integrated here), and
//! the observations (a detections JSON-lines file, or a recording folder's images run
//! through the detector).

use anyhow::Context;
use std::path::Path;
use tagnav::vision::{Detector, DetectorConfig};
use tagnav_core::{
    Odometry, OdometryReading, RobotConfig, Se2, Se3, Stamped, TagFamilyKind, Trajectory,
};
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
/// motion, twists held since the previous reading).
pub fn integrate_planar(
    readings: &[Odometry],
    robot: &RobotConfig,
) -> Result<OdometryPoses, String> {
    let mut pose = Se2::identity();
    let mut out = Vec::with_capacity(readings.len());
    let mut last: Option<Odometry> = None;
    let per_tick = 2.0 * std::f64::consts::PI * robot.wheel_radius / robot.ticks_per_revolution;
    let (r, d) = (robot.wheel_radius, robot.wheel_separation);
    for (i, o) in readings.iter().enumerate() {
        let step = match (last.map(|l| l.reading), o.reading) {
            (_, OdometryReading::Pose(p)) => {
                pose = p;
                None
            }
            (
                Some(OdometryReading::Ticks {
                    left: l0,
                    right: r0,
                }),
                OdometryReading::Ticks { left, right },
            ) => {
                let dl = (left as i128 - l0 as i128) as f64 * per_tick;
                let dr = (right as i128 - r0 as i128) as f64 * per_tick;
                Some((0.5 * (dl + dr), (dr - dl) / d))
            }
            (
                Some(OdometryReading::WheelAngles {
                    left: l0,
                    right: r0,
                }),
                OdometryReading::WheelAngles { left, right },
            ) => {
                let (dl, dr) = ((left - l0) * r, (right - r0) * r);
                Some((0.5 * (dl + dr), (dr - dl) / d))
            }
            (Some(_), OdometryReading::WheelSpeeds { left, right }) => {
                let dt = o.stamp - last.map_or(o.stamp, |l| l.stamp);
                let (dl, dr) = (left * r * dt, right * r * dt);
                Some((0.5 * (dl + dr), (dr - dl) / d))
            }
            (Some(_), OdometryReading::Twist { v, w }) => {
                let dt = o.stamp - last.map_or(o.stamp, |l| l.stamp);
                Some((v * dt, w * dt))
            }
            _ => None,
        };
        if let Some((ds, dth)) = step {
            if !(ds.is_finite() && dth.is_finite()) {
                return Err(format!("odometry reading {} is not finite", i + 1));
            }
            pose = pose * Se2::exp(&nalgebra::Vector3::new(ds, 0.0, dth));
        }
        out.push(Stamped::new(o.stamp, pose.to_se3()));
        last = Some(*o);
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
    mut progress: impl FnMut(usize, usize),
) -> anyhow::Result<(Vec<TagObservation>, Vec<String>)> {
    let frames = list_frames(images)?;
    let total = frames.len();
    let name = images.display().to_string();
    let mut rec = FolderRecording::new(name, frames, Vec::new());
    let config = DetectorConfig {
        families,
        ..DetectorConfig::default()
    };
    let max_pixels = config.max_pixels;
    let mut detector = Detector::new(config).context("detector configuration")?;
    let mut obs = Vec::new();
    let mut warnings = Vec::new();
    let mut done = 0;
    while let Some(event) = rec.next_event() {
        let frame = match event {
            Ok(SensorEvent::Frame(f)) => f,
            Ok(_) => continue,
            Err(e) => {
                warnings.push(format!("skipped a frame: {e}"));
                continue;
            }
        };
        done += 1;
        progress(done, total);
        let image = match frame.image.load(max_pixels) {
            Ok(i) => i,
            Err(e) => {
                warnings.push(format!("skipped a frame: {e}"));
                continue;
            }
        };
        let dets = match detector.detect(&image) {
            Ok(d) => d,
            Err(e) => {
                warnings.push(format!("frame at {:.3} s: {e}", frame.stamp));
                continue;
            }
        };
        for d in dets {
            obs.push(TagObservation {
                stamp: frame.stamp,
                camera: 0,
                family: d.family,
                id: d.id,
                corners: d.corners,
                size: None,
            });
        }
    }
    // frames come in arrival order; the mapper needs stamp order
    obs.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
    Ok((obs, warnings))
}
