//! Seeded synthetic runs: a known tag map, a known trajectory, the detections a rig of
//! cameras would make (with corner noise) and drifting odometry, for tests and benchmarks.
//!
//! The world is a rectangular room (`room_x` x `room_y` m) with `tags` tags on its walls,
//! facing in, at heights of 0.25-0.55 m; the body drives counter-clockwise around a rounded
//! rectangle `path_margin` inside the walls at `speed`, so the walls are on its right.
//! Camera 0 looks forward, camera 1 (with two cameras) to the right, toward the wall.
//! A tag is detected when its four corners project inside the image with a 4 px margin,
//! it faces the camera (more than 15 degrees off edge-on), is nearer than 5 m and spans at
//! least 12 px. Corner noise is Gaussian (`pixel_noise` px per coordinate). Odometry poses
//! at every frame integrate the true increments with relative errors (`odom_noise` of the
//! distance, per axis, and of the turn, plus `odom_noise / 4` rad per metre of heading
//! drift), and optionally a systematic heading error per metre (`odom_yaw_per_m`, unequal
//! wheel radii) and the random walk of wheel encoders (`odom_walk` m/sqrt(m) per wheel,
//! wheels `ODOM_WALK_WHEEL_SEPARATION` apart: a travel error of `odom_walk / sqrt(2)` and a
//! heading error of `sqrt(2) odom_walk / separation` rad, times the square root of each
//! increment's distance, as the simulator's encoders): planar, as wheel odometry.

use crate::input::{MapCamera, OdometryPoses, TagObservation};
use crate::MapperConfig;
use nalgebra::{Matrix3, Point2, Vector3};
use tagnav_core::tag_map::tag_corners;
use tagnav_core::{
    CameraModel, MappedTag, Rng, RobotConfig, Se2, Se3, Stamped, TagFamilyKind, TagMap, Trajectory,
};

/// A synthetic run's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticConfig {
    /// Seed of every random draw.
    pub seed: u64,
    /// Camera frames.
    pub frames: usize,
    /// Frame rate (Hz).
    pub rate_hz: f64,
    /// Number of tags on the walls.
    pub tags: usize,
    /// One or two cameras.
    pub cameras: usize,
    /// Room size along x and y (m).
    pub room_x: f64,
    /// Room size along y (m).
    pub room_y: f64,
    /// Distance of the path from the walls (m).
    pub path_margin: f64,
    /// Body speed (m/s).
    pub speed: f64,
    /// Tag black border edge (m).
    pub tag_size: f64,
    /// Corner noise (px, 1 sigma per coordinate).
    pub pixel_noise: f64,
    /// Relative odometry error (1 sigma, fraction of each increment).
    pub odom_noise: f64,
    /// Systematic odometry heading error (rad per metre driven): unequal wheel radii.
    pub odom_yaw_per_m: f64,
    /// Random walk of each wheel's distance (m per sqrt(m) travelled); 0: none.
    pub odom_walk: f64,
}

/// Wheel separation (m) of the `odom_walk` model (the simulator's robot's).
pub const ODOM_WALK_WHEEL_SEPARATION: f64 = 0.23;

impl Default for SyntheticConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            frames: 4500,
            rate_hz: 15.0,
            tags: 80,
            cameras: 2,
            room_x: 12.0,
            room_y: 8.0,
            path_margin: 1.6,
            speed: 0.3,
            tag_size: 0.16,
            pixel_noise: 0.5,
            odom_noise: 0.01,
            odom_yaw_per_m: 0.0,
            odom_walk: 0.0,
        }
    }
}

/// A synthetic run.
#[derive(Debug, Clone)]
pub struct SyntheticRun {
    /// The rig.
    pub cameras: Vec<MapCamera>,
    /// The true tag map.
    pub map: TagMap,
    /// Detections, in time order.
    pub observations: Vec<TagObservation>,
    /// Odometry `odom_from_body` (drifting), one pose per frame.
    pub odometry: OdometryPoses,
    /// True `map_from_body` per frame.
    pub truth: Trajectory<Se3>,
}

/// The rig: camera 0 forward at 0.3 m height, camera 1 to the right.
pub fn rig(cameras: usize) -> Vec<MapCamera> {
    let model = CameraModel::d435_640x480();
    let forward = RobotConfig::forward_camera(0.1, 0.0, 0.3);
    let right = Se3::from_xyz_rpy(0.0, -0.1, 0.3, 0.0, 0.0, -std::f64::consts::FRAC_PI_2)
        * RobotConfig::forward_camera(0.0, 0.0, 0.0);
    [("cam0", forward), ("cam1", right)]
        .into_iter()
        .take(cameras.clamp(1, 2))
        .map(|(name, body_from_camera)| MapCamera {
            name: name.into(),
            model,
            body_from_camera,
        })
        .collect()
}

/// Tags evenly around the walls (a little jitter), facing in.
fn wall_tags(c: &SyntheticConfig, rng: &mut Rng) -> Vec<MappedTag> {
    let (hx, hy) = (c.room_x / 2.0, c.room_y / 2.0);
    let perimeter = 2.0 * (c.room_x + c.room_y);
    (0..c.tags)
        .map(|i| {
            let s = (i as f64 + 0.5 + rng.range(-0.2, 0.2)) * perimeter / c.tags as f64;
            // walk the walls counter-clockwise from (-hx, -hy)
            let (x, y, inward) = if s < c.room_x {
                (-hx + s, -hy, Vector3::y())
            } else if s < c.room_x + c.room_y {
                (hx, -hy + s - c.room_x, -Vector3::x())
            } else if s < 2.0 * c.room_x + c.room_y {
                (hx - (s - c.room_x - c.room_y), hy, -Vector3::y())
            } else {
                (-hx, hy - (s - 2.0 * c.room_x - c.room_y), Vector3::x())
            };
            let up = Vector3::z();
            let r = Matrix3::from_columns(&[up.cross(&inward), up, inward]);
            MappedTag {
                family: TagFamilyKind::Tag36h11,
                id: i as u32,
                size: c.tag_size,
                map_from_tag: Se3::from_rt(&r, &Vector3::new(x, y, rng.range(0.25, 0.55))),
                position_sigma: None,
            }
        })
        .collect()
}

/// The body pose at arc length `s` along the rounded-rectangle path.
fn path_pose(c: &SyntheticConfig, s: f64) -> Se2 {
    let (hx, hy) = (
        c.room_x / 2.0 - c.path_margin,
        c.room_y / 2.0 - c.path_margin,
    );
    let r = 0.8_f64.min(hx).min(hy);
    let (lx, ly) = (2.0 * (hx - r), 2.0 * (hy - r));
    let arc = std::f64::consts::FRAC_PI_2 * r;
    let total = 2.0 * (lx + ly) + 4.0 * arc;
    let mut s = s.rem_euclid(total);
    // straight segments and quarter turns, counter-clockwise from the bottom side
    let corners = [
        (hx - r, -hy + r),
        (hx - r, hy - r),
        (-hx + r, hy - r),
        (-hx + r, -hy + r),
    ];
    let lengths = [lx, ly, lx, ly];
    let start = [(-hx + r, -hy), (hx, -hy + r), (hx - r, hy), (-hx, hy - r)];
    for k in 0..4 {
        let heading = k as f64 * std::f64::consts::FRAC_PI_2;
        if s < lengths[k] {
            let (x0, y0) = start[k];
            return Se2::new(x0 + s * heading.cos(), y0 + s * heading.sin(), heading);
        }
        s -= lengths[k];
        if s < arc {
            let a = heading - std::f64::consts::FRAC_PI_2 + s / r;
            let (cx, cy) = corners[k];
            return Se2::new(cx + r * a.cos(), cy + r * a.sin(), heading + s / r);
        }
        s -= arc;
    }
    Se2::new(start[0].0, start[0].1, 0.0)
}

/// The corners a camera sees of a tag, if it detects it.
fn detect(cam: &CameraModel, camera_from_tag: &Se3, size: f64) -> Option<[Point2<f64>; 4]> {
    let to_camera = -camera_from_tag.translation.normalize();
    let normal = camera_from_tag.rotation.rotate(&Vector3::z());
    if normal.dot(&to_camera) < 0.26 || camera_from_tag.translation.norm() > 5.0 {
        return None;
    }
    let margin = 4.0;
    let mut out = [Point2::origin(); 4];
    for (o, p) in out.iter_mut().zip(tag_corners(size)) {
        let px = cam.project(&camera_from_tag.transform_point(&p))?;
        if px.x < margin
            || px.y < margin
            || px.x > cam.width as f64 - margin
            || px.y > cam.height as f64 - margin
        {
            return None;
        }
        *o = px;
    }
    ((out[0] - out[2]).norm() >= 12.0).then_some(out)
}

/// Generates a run.
pub fn generate(c: &SyntheticConfig) -> SyntheticRun {
    let mut rng = Rng::new(c.seed);
    let cameras = rig(c.cameras);
    let tags = wall_tags(c, &mut rng);
    let mut observations = Vec::new();
    let mut odometry = Vec::with_capacity(c.frames);
    let mut truth = Vec::with_capacity(c.frames);
    let mut odom = Se2::identity();
    let mut prev: Option<Se2> = None;
    for k in 0..c.frames {
        let t = k as f64 / c.rate_hz;
        let pose = path_pose(c, c.speed * t);
        if let Some(p) = prev {
            let d = p.inverse() * pose;
            let dist = d.translation().norm();
            let noisy = Se2::new(
                d.x + rng.gaussian(0.0, c.odom_noise * dist),
                d.y + rng.gaussian(0.0, c.odom_noise * dist),
                d.theta
                    + c.odom_yaw_per_m * dist
                    + rng.gaussian(
                        0.0,
                        c.odom_noise * d.theta.abs() + c.odom_noise / 4.0 * dist,
                    ),
            );
            // drawn only when asked for: runs without it keep their random sequence
            let noisy = if c.odom_walk > 0.0 {
                let walk = c.odom_walk * dist.sqrt();
                let along = rng.gaussian(0.0, walk / std::f64::consts::SQRT_2);
                let turn = rng.gaussian(
                    0.0,
                    std::f64::consts::SQRT_2 * walk / ODOM_WALK_WHEEL_SEPARATION,
                );
                Se2::new(noisy.x + along, noisy.y, noisy.theta + turn)
            } else {
                noisy
            };
            odom = odom * noisy;
        }
        prev = Some(pose);
        let body = pose.to_se3();
        truth.push(Stamped::new(t, body));
        odometry.push(Stamped::new(t, odom.to_se3()));
        for (ci, cam) in cameras.iter().enumerate() {
            let map_from_camera = body * cam.body_from_camera;
            for tag in &tags {
                let camera_from_tag = map_from_camera.inverse() * tag.map_from_tag;
                if let Some(corners) = detect(&cam.model, &camera_from_tag, tag.size) {
                    let corners = corners.map(|p| {
                        Point2::new(
                            p.x + rng.gaussian(0.0, c.pixel_noise),
                            p.y + rng.gaussian(0.0, c.pixel_noise),
                        )
                    });
                    observations.push(TagObservation {
                        stamp: t,
                        camera: ci,
                        family: tag.family,
                        id: tag.id,
                        corners,
                        size: Some(tag.size),
                    });
                }
            }
        }
    }
    SyntheticRun {
        cameras,
        map: TagMap::new(tags).unwrap_or_default(),
        observations,
        odometry: Trajectory::new(odometry),
        truth: Trajectory::new(truth),
    }
}

/// A synthetic run with what mapping it takes: the anchor (the first tag seen, at its true
/// pose) and the planar mapper settings. The benchmark and the timing example both map
/// this.
#[derive(Debug, Clone)]
pub struct AnchoredRun {
    /// The run.
    pub run: SyntheticRun,
    /// The anchor: the first tag observed, at its true pose.
    pub anchor: TagMap,
    /// The mapper's settings: the defaults, planar (the body drives on the floor).
    pub config: MapperConfig,
}

/// Generates the run of `config` and anchors it on its first tag seen; `None` when no tag
/// is seen at all.
pub fn anchored_run(config: &SyntheticConfig) -> Option<AnchoredRun> {
    let run = generate(config);
    let first = run.observations.first()?;
    let tag = *run
        .map
        .tags()
        .iter()
        .find(|t| t.family == first.family && t.id == first.id)?;
    let anchor = TagMap::new(vec![tag]).ok()?;
    Some(AnchoredRun {
        run,
        anchor,
        config: MapperConfig {
            planar: true,
            ..MapperConfig::default()
        },
    })
}

/// The benchmark's walk-through: `frames` frames of the default run (80 tags, two cameras,
/// 15 Hz, 0.3 m/s around a 12 x 8 m room), anchored on its first tag seen.
pub fn benchmark_run(frames: usize) -> Option<AnchoredRun> {
    anchored_run(&SyntheticConfig {
        frames,
        ..SyntheticConfig::default()
    })
}
