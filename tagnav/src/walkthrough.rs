//! Simulated walk-throughs for `tagnav map`: a rig carried (hand-held, two fisheyes) or
//! driven (the ground robot's camera) through a world, its camera frames turned into
//! detections, and the files `tagnav map` takes written to a folder.
//!
//! The path and the odometry's drift are `tagnav_sim::walk`'s. Each frame (both cameras
//! at the same stamp) gives detections either from the **geometric** camera (each visible
//! tag's corners through the lens model plus Gaussian corner noise, with the simulator's
//! visibility rules: in front, inside the image, facing, at least 20 px, not behind a
//! face) or from the **rendered** camera (the renderer through the lens, then tagnav's
//! detector: about 40 times slower).
//!
//! The folder: `detections.jsonl`, `camchain.yaml` (Kalibr, `T_cam_imu` = camera_from_body),
//! `odom.tum` (the drifting odometry, `odom_from_body`), `truth.yaml` (the world's tags),
//! `truth.tum` (true `map_from_body`), `anchor.yaml` (the tag seen in the most frames, at its
//! true pose: the one tag that fixes the map frame).

use tagnav_core::{CameraRig, Se3, TagMap, Trajectory};
use tagnav_io::DetectionRecord;
use tagnav_sim::render::Renderer;
use tagnav_sim::walk::{self, HandheldConfig, VioDrift};
use tagnav_sim::{CameraKind, SimConfig, SimError, World};
use tagnav_vision::{Detector, DetectorConfig, VisionError};
use thiserror::Error;

/// The default frame rate of the hand-held rig (Hz): a VIO camera pair's.
pub const DEFAULT_HANDHELD_CAMERA_HZ: f64 = 20.0;
/// The default rate of the odometry poses (Hz): a VIO's output rate.
pub const DEFAULT_ODOM_HZ: f64 = 60.0;
/// Corner noise of the geometric camera (px, 1 sigma): a sharp detection's sub-pixel
/// corners (the mapper's default noise model is 1 px).
pub const DEFAULT_PIXEL_SIGMA: f64 = 0.5;
/// Exposure of the rendered frames (s): short, as a VIO camera's.
const RENDER_EXPOSURE_S: f64 = 0.004;

/// What can go wrong.
#[derive(Debug, Error)]
pub enum WalkthroughError {
    /// The simulator (world, route, path, renderer).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The detector.
    #[error(transparent)]
    Vision(#[from] VisionError),
    /// Writing the folder.
    #[error(transparent)]
    File(#[from] tagnav_io::IoError),
    /// A bad setting.
    #[error("{0}")]
    Invalid(String),
}

/// How the rig is carried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WalkKind {
    /// A person walking with two fisheyes at head height, 6-DoF VIO odometry.
    Handheld,
    /// The world's ground robot with its camera, planar odometry.
    Planar,
}

impl std::str::FromStr for WalkKind {
    type Err = WalkthroughError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "handheld" => Ok(Self::Handheld),
            "planar" => Ok(Self::Planar),
            _ => Err(WalkthroughError::Invalid(format!(
                "unknown walk-through `{s}`: handheld (a person with two fisheyes) or planar (the ground robot)"
            ))),
        }
    }
}

/// A walk-through's settings.
#[derive(Debug, Clone)]
pub struct WalkSpec {
    /// How the rig is carried.
    pub kind: WalkKind,
    /// The route's driver (`tour`, `waypoints`, `circle:...`).
    pub driver: String,
    /// Seed of every random source.
    pub seed: u64,
    /// Longest walk-through (s).
    pub max_s: f64,
    /// Geometric or rendered detections.
    pub camera: CameraKind,
    /// Corner noise of the geometric camera (px).
    pub pixel_sigma: f64,
    /// Camera frame rate (Hz).
    pub camera_hz: f64,
    /// Odometry rate (Hz); frames are taken at every `round(odom_hz / camera_hz)`-th pose.
    pub odom_hz: f64,
    /// How a person carries the rig.
    pub handheld: HandheldConfig,
    /// The odometry's drift.
    pub drift: VioDrift,
}

impl WalkSpec {
    /// The defaults for `kind`: the hand-held rig at 20 Hz, the robot's camera at the
    /// simulator's rate.
    pub fn new(kind: WalkKind, driver: &str, seed: u64, max_s: f64) -> Self {
        Self {
            kind,
            driver: driver.to_string(),
            seed,
            max_s,
            camera: CameraKind::Geometric,
            pixel_sigma: DEFAULT_PIXEL_SIGMA,
            camera_hz: match kind {
                WalkKind::Handheld => DEFAULT_HANDHELD_CAMERA_HZ,
                WalkKind::Planar => SimConfig::default().camera_hz,
            },
            odom_hz: DEFAULT_ODOM_HZ,
            handheld: HandheldConfig::default(),
            drift: VioDrift::default(),
        }
    }
}

/// A simulated walk-through.
#[derive(Debug, Clone)]
pub struct Walkthrough {
    /// The rig.
    pub rig: CameraRig,
    /// The world's tags.
    pub truth_map: TagMap,
    /// True `map_from_body`, at the odometry rate.
    pub truth: Trajectory<Se3>,
    /// The odometry `odom_from_body`, drifting.
    pub odometry: Trajectory<Se3>,
    /// Detections in time order (camera = index in `rig`).
    pub detections: Vec<DetectionRecord>,
    /// Camera frames (per camera).
    pub frames: usize,
}

impl Walkthrough {
    /// The anchor of a map of this walk-through: the tag seen in the most frames (the
    /// first seen of those), at its true pose, as one would survey the tag the walk sees
    /// best.
    pub fn anchor_tag(&self) -> Option<TagMap> {
        let mut views: Vec<((tagnav_core::TagFamilyKind, u32), usize)> = Vec::new();
        for d in &self.detections {
            match views.iter_mut().find(|(k, _)| *k == (d.family, d.id)) {
                Some((_, n)) => *n += 1,
                None => views.push(((d.family, d.id), 1)),
            }
        }
        // the most views; among equals the first seen (max_by_key keeps the last maximum)
        let best = views.iter().rev().max_by_key(|(_, n)| *n)?.0;
        let t = self.truth_map.get(best.0, best.1)?;
        TagMap::new(vec![*t]).ok()
    }

    /// Path length (m) of the true trajectory.
    pub fn length_m(&self) -> f64 {
        self.truth
            .poses
            .windows(2)
            .map(|w| (w[1].value.translation - w[0].value.translation).norm())
            .sum()
    }

    /// Writes the folder (see the module docs); returns the files written.
    pub fn write(
        &self,
        dir: &std::path::Path,
    ) -> Result<Vec<std::path::PathBuf>, WalkthroughError> {
        tagnav_io::create_dir(dir)?;
        let names: Vec<&str> = self.rig.names().collect();
        let mut files = Vec::new();
        let mut put = |name: &str, text: String| -> Result<(), WalkthroughError> {
            let p = dir.join(name);
            tagnav_io::write_atomic(&p, text.as_bytes())?;
            files.push(p);
            Ok(())
        };
        put(
            "detections.jsonl",
            tagnav_io::detections_jsonl(&self.detections, &names),
        )?;
        put(
            "camchain.yaml",
            tagnav_io::camchain_yaml(&self.rig, &dir.join("camchain.yaml"))?,
        )?;
        put("odom.tum", tagnav_io::tum::tum_text(&self.odometry))?;
        put("truth.tum", tagnav_io::tum::tum_text(&self.truth))?;
        put("truth.yaml", tagnav_io::tag_map_yaml(&self.truth_map))?;
        if let Some(a) = self.anchor_tag() {
            put("anchor.yaml", tagnav_io::tag_map_yaml(&a))?;
        }
        Ok(files)
    }
}

/// Simulates a walk-through of `world`; `progress(done, total)` after each frame.
pub fn simulate_walkthrough(
    world: &World,
    spec: &WalkSpec,
    mut progress: impl FnMut(usize, usize),
) -> Result<Walkthrough, WalkthroughError> {
    for (name, v) in [
        ("camera_hz", spec.camera_hz),
        ("odom_hz", spec.odom_hz),
        ("pixel_sigma", spec.pixel_sigma + 1.0),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(WalkthroughError::Invalid(format!(
                "walk-through {name} = {v}: must be positive"
            )));
        }
    }
    if spec.max_s.is_nan() || spec.max_s <= 0.0 {
        return Err(WalkthroughError::Invalid(format!(
            "walk-through max_s = {}: must be positive",
            spec.max_s
        )));
    }
    let route = walk::route(world, &spec.driver, spec.seed, f64::INFINITY)?;
    let (rig, truth, planar) = match spec.kind {
        WalkKind::Handheld => (
            walk::handheld_rig()?,
            walk::handheld_path(&route, &spec.handheld, spec.odom_hz, spec.seed)?,
            false,
        ),
        WalkKind::Planar => {
            let robot = tagnav_sim::RobotSpec::by_name(world.robot_name())?;
            (
                walk::robot_rig(&robot.config, SimConfig::default().camera_model),
                walk::planar_path(&route, spec.odom_hz),
                true,
            )
        }
    };
    let truth = Trajectory::new(
        truth
            .poses
            .into_iter()
            .take_while(|p| p.stamp <= spec.max_s)
            .collect(),
    );
    if truth.len() < 2 {
        return Err(WalkthroughError::Invalid(format!(
            "the {} route of {} is empty",
            spec.driver,
            world.name()
        )));
    }
    let odometry = walk::drift_odometry(&truth, &spec.drift, planar, spec.seed);
    let every = (spec.odom_hz / spec.camera_hz).round().max(1.0) as usize;
    let mut rng = tagnav_core::Rng::new(spec.seed ^ 0x4445_5445);
    let mut detections = Vec::new();
    let mut rendered = match spec.camera {
        CameraKind::Geometric => None,
        CameraKind::Rendered => {
            let renderers = rig
                .cameras
                .iter()
                .map(|c| {
                    let mut r =
                        Renderer::new(world, world.tags(), c.model, Default::default(), spec.seed)?;
                    r.set_blur(false);
                    Ok(r)
                })
                .collect::<Result<Vec<_>, SimError>>()?;
            let mut families = Vec::new();
            for t in world.tags() {
                if !families.contains(&t.family) {
                    families.push(t.family);
                }
            }
            let detector = Detector::new(DetectorConfig {
                families,
                // the corner fit, as `tagnav map --images` detects
                refine_corners: true,
                ..DetectorConfig::default()
            })?;
            Some((renderers, detector))
        }
    };
    // frames strictly inside the odometry (the last pose bounds the last frame)
    let last = truth.poses.last().map_or(0.0, |p| p.stamp);
    let frames: Vec<_> = truth
        .poses
        .iter()
        .step_by(every)
        .filter(|s| s.stamp < last)
        .collect();
    let total = frames.len();
    for (n, s) in frames.into_iter().enumerate() {
        for (ci, cam) in rig.cameras.iter().enumerate() {
            let map_from_camera = s.value * cam.body_from_camera;
            let mut push = |d: &tagnav_core::Detection| {
                let size = world
                    .tags()
                    .iter()
                    .find(|t| t.family == d.family && t.id == d.id)
                    .map(|t| t.size);
                detections.push(DetectionRecord {
                    stamp: s.stamp,
                    camera: ci,
                    family: d.family,
                    id: d.id,
                    corners: d.corners,
                    size,
                });
            };
            match rendered.as_mut() {
                None => {
                    for d in tagnav_sim::geometric::detections(
                        world,
                        world.tags(),
                        &cam.model,
                        &map_from_camera,
                        spec.pixel_sigma,
                        &mut rng,
                    ) {
                        push(&d);
                    }
                }
                Some((renderers, detector)) => {
                    let seed = spec.seed ^ ((n as u64) << 8 | ci as u64);
                    let (img, _) = renderers[ci].render(
                        &[map_from_camera; 3],
                        1.0,
                        RENDER_EXPOSURE_S,
                        seed,
                    )?;
                    for d in detector.detect(&img)? {
                        // the world's ids only (a misdecode of another family's code)
                        if world
                            .tags()
                            .iter()
                            .any(|t| t.family == d.family && t.id == d.id)
                        {
                            push(&d);
                        }
                    }
                }
            }
        }
        progress(n + 1, total);
    }
    Ok(Walkthrough {
        rig,
        truth_map: world.tag_map(),
        truth,
        odometry,
        detections,
        frames: total,
    })
}
