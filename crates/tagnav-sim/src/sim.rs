//! The simulator loop: one `step` advances the physics by `dt`; the camera and the laser
//! fire at their sub-rates.
//!
//! ## Motion
//! The base tracks the command within its limits: each step the actual `(v, w)` moves
//! toward the (speed-clamped) command by at most `max_acc * dt`, then the pose moves along
//! the exact arc `pose * exp((v dt, 0, w dt))`. If the footprint at the new pose touches a
//! wall or an obstacle the robot stays put, its speed drops to zero and the tick says
//! `collided`.
//!
//! ## Encoders
//! See [`crate::config::OdometryNoise`]: the true wheel travels `(v -+ w b / 2) dt` are
//! scaled, perturbed and quantized to cumulative ticks.
//!
//! ## Frames
//! A frame is exposed over `[t - exposure, t]` where `t` is the step it is emitted on; its
//! `stamp` and `truth` are the middle of the exposure (where its tags' corners are, the
//! blur being symmetric about it).

use crate::config::{CameraKind, Fault, SimConfig};
use crate::geom::{point_in_polygon, point_segment_distance, segments_intersect};
use crate::render::{ExposureState, Renderer};
use crate::robot::RobotSpec;
use crate::{laser, SimError, World};
use nalgebra::Point2;
use std::collections::VecDeque;
use tagnav_core::{
    CameraModel, Detection, Footprint, GrayImage, LaserScan, MappedTag, Odometry, OdometryReading,
    Rng, Se2, Se3, VelocityCommand,
};

/// One camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Middle of the exposure (s).
    pub stamp: f64,
    /// True `map_from_base` at `stamp`.
    pub truth: Se2,
    /// The rendered image (`CameraKind::Rendered`), else `None`.
    pub image: Option<GrayImage>,
    /// `CameraKind::Geometric`: the visible tags' noisy projected corners (always `Some`,
    /// maybe empty). `CameraKind::Rendered`: `None`, except that the `false-tags` fault
    /// puts its spurious detections here; the pipeline appends these to what its detector
    /// finds in `image`.
    pub detections: Option<Vec<Detection>>,
    /// Exposure time (s) the frame was taken with.
    pub exposure: f64,
}

/// What one step produced.
#[derive(Debug, Clone, PartialEq)]
pub struct SimTick {
    /// Time at the end of the step (s).
    pub time: f64,
    /// True `map_from_base` at `time`.
    pub truth: Se2,
    /// Cumulative encoder ticks at `time` (`OdometryReading::Ticks`).
    pub odometry: Odometry,
    /// A camera frame, on camera steps.
    pub frame: Option<CameraFrame>,
    /// A laser scan, on laser steps.
    pub scan: Option<LaserScan>,
    /// True when the robot touched a wall or an obstacle this step (it stopped at contact).
    pub collided: bool,
    /// True on the step the `kidnap` fault carried the robot away.
    pub kidnapped: bool,
}

/// The simulator.
pub struct Simulator {
    world: World,
    config: SimConfig,
    robot: RobotSpec,
    dt: f64,
    steps: u64,
    truth: Se2,
    v: f64,
    w: f64,
    wheel_distance: [f64; 2],
    wheel_scale: [f64; 2],
    ticks: [i64; 2],
    camera_every: u64,
    laser_every: u64,
    history: VecDeque<(f64, Se2)>,
    rng_odometry: Rng,
    rng_laser: Rng,
    rng_camera: Rng,
    rng_faults: Rng,
    true_tags: Vec<MappedTag>,
    renderer: Option<Renderer>,
    exposure: ExposureState,
    kidnap_done: bool,
    collisions: u64,
}

impl Simulator {
    /// A simulator of `world`, the robot at `config.start` (or the world's start).
    pub fn new(world: World, config: SimConfig) -> Result<Simulator, SimError> {
        config.validate()?;
        let robot_name = config
            .robot
            .clone()
            .unwrap_or_else(|| world.robot_name().to_string());
        let robot = RobotSpec::by_name(&robot_name)?;
        let start = match config.start {
            Some(s) => s,
            None => world.place("start").ok_or_else(|| SimError::MissingPlace {
                world: world.name().to_string(),
                place: "start".into(),
            })?,
        };
        if footprint_collides(&world, &robot.footprint, &start) {
            return Err(SimError::StartInCollision {
                x: start.x,
                y: start.y,
            });
        }
        let dt = 1.0 / config.physics_hz;
        let camera_every = (config.physics_hz / config.camera_hz).round().max(1.0) as u64;
        let laser_every = (config.physics_hz / config.laser_config.hz)
            .round()
            .max(1.0) as u64;
        let mut root = Rng::new(config.seed);
        let mut rng_odometry = root.fork(1);
        let rng_laser = root.fork(2);
        let rng_camera = root.fork(3);
        let rng_faults = root.fork(4);
        let s = config.odometry_noise.scale_sigma;
        let wheel_scale = [rng_odometry.gaussian(0.0, s), rng_odometry.gaussian(0.0, s)];
        let mut true_tags = world.tags().to_vec();
        if config.has(Fault::MovedTag) && !true_tags.is_empty() {
            let i = config.fault_params.moved_tag_index.min(true_tags.len() - 1);
            let t = &mut true_tags[i];
            let p = config.fault_params;
            // Shift along the tag's own x (along its face) and twist about its normal.
            let moved = Se3::from_xyz_rpy(p.moved_tag_shift, 0.0, 0.0, 0.0, 0.0, p.moved_tag_twist);
            t.map_from_tag = t.map_from_tag * moved;
        }
        let renderer = match config.camera {
            CameraKind::Rendered => Some(Renderer::new(
                &world,
                &true_tags,
                config.camera_model,
                config.sensor,
                config.seed,
            )?),
            CameraKind::Geometric => None,
        };
        let mut history = VecDeque::new();
        history.push_back((0.0, start));
        let exposure = ExposureState::new(&config.sensor);
        Ok(Simulator {
            world,
            robot,
            dt,
            steps: 0,
            truth: start,
            v: 0.0,
            w: 0.0,
            wheel_distance: [0.0; 2],
            wheel_scale,
            ticks: [0; 2],
            camera_every,
            laser_every,
            history,
            rng_odometry,
            rng_laser,
            rng_camera,
            rng_faults,
            true_tags,
            renderer,
            exposure,
            kidnap_done: false,
            collisions: 0,
            config,
        })
    }

    /// Advances by `dt()` under `command`.
    pub fn step(&mut self, command: VelocityCommand) -> Result<SimTick, SimError> {
        if !(command.v.is_finite() && command.w.is_finite()) {
            return Err(SimError::NonFiniteCommand {
                v: command.v,
                w: command.w,
            });
        }
        let dt = self.dt;
        let lim = self.robot.limits;
        let tv = command.v.clamp(-lim.max_v, lim.max_v);
        let tw = command.w.clamp(-lim.max_w, lim.max_w);
        self.v += (tv - self.v).clamp(-lim.max_acc_v * dt, lim.max_acc_v * dt);
        self.w += (tw - self.w).clamp(-lim.max_acc_w * dt, lim.max_acc_w * dt);
        let next = self.truth * Se2::exp(&nalgebra::Vector3::new(self.v * dt, 0.0, self.w * dt));
        let mut collided = false;
        let (v, w) = if footprint_collides(&self.world, &self.robot.footprint, &next) {
            collided = true;
            self.collisions += 1;
            self.v = 0.0;
            self.w = 0.0;
            (0.0, 0.0)
        } else {
            self.truth = next;
            (self.v, self.w)
        };
        self.steps += 1;
        let time = self.time();
        // Encoders.
        let half_b = 0.5 * self.robot.config.wheel_separation;
        let travel = [(v - w * half_b) * dt, (v + w * half_b) * dt];
        let p = self.config.fault_params;
        let slipping = self.config.has(Fault::WheelSlip) && time >= p.slip.0 && time < p.slip.1;
        for (k, &dd) in travel.iter().enumerate() {
            let mut meas = dd * (1.0 + self.wheel_scale[k])
                + self.config.odometry_noise.walk * dd.abs().sqrt() * self.rng_odometry.normal();
            if slipping && k == 0 {
                meas += p.slip_fraction * dd;
            }
            self.wheel_distance[k] += meas;
            let cfg = &self.robot.config;
            let rev = self.wheel_distance[k] / (std::f64::consts::TAU * cfg.wheel_radius);
            self.ticks[k] = (rev * cfg.ticks_per_revolution).round() as i64;
        }
        // Kidnap.
        let mut kidnapped = false;
        if self.config.has(Fault::Kidnap) && !self.kidnap_done && time >= p.kidnap_time {
            self.kidnap_done = true;
            let to = p
                .kidnap_to
                .or_else(|| self.world.place("kidnap"))
                .unwrap_or_else(|| self.mirrored_start());
            if !footprint_collides(&self.world, &self.robot.footprint, &to) {
                self.truth = to;
                self.v = 0.0;
                self.w = 0.0;
                kidnapped = true;
                // The exposure history must not blur across the jump.
                self.history.clear();
            }
        }
        self.history.push_back((time, self.truth));
        while self.history.len() > 64 {
            self.history.pop_front();
        }
        let odometry = Odometry {
            stamp: time,
            reading: OdometryReading::Ticks {
                left: self.ticks[0],
                right: self.ticks[1],
            },
        };
        let frame = if self.steps.is_multiple_of(self.camera_every) {
            self.make_frame(time)?
        } else {
            None
        };
        let scan = if self.config.laser && self.steps.is_multiple_of(self.laser_every) {
            Some(laser::scan(
                &self.world,
                &self.truth,
                time,
                &self.config.laser_config,
                &mut self.rng_laser,
            ))
        } else {
            None
        };
        Ok(SimTick {
            time,
            truth: self.truth,
            odometry,
            frame,
            scan,
            collided,
            kidnapped,
        })
    }

    /// The encoder reading at time 0 (all zeros), the baseline for the first tick.
    pub fn initial_odometry(&self) -> Odometry {
        Odometry {
            stamp: 0.0,
            reading: OdometryReading::Ticks { left: 0, right: 0 },
        }
    }

    fn mirrored_start(&self) -> Se2 {
        let (lo, hi) = self.world.bounds();
        let s = self.world.place("start").unwrap_or(self.truth);
        let c = Point2::new(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y));
        Se2::new(
            2.0 * c.x - s.x,
            2.0 * c.y - s.y,
            s.theta + std::f64::consts::PI,
        )
    }

    /// Pose at time `t` from the recent history (interpolated).
    fn pose_at(&self, t: f64) -> Se2 {
        let mut prev: Option<&(f64, Se2)> = None;
        for h in &self.history {
            if h.0 >= t {
                return match prev {
                    Some(p) if h.0 > p.0 => p.1.interpolate(&h.1, (t - p.0) / (h.0 - p.0)),
                    _ => h.1,
                };
            }
            prev = Some(h);
        }
        self.truth
    }

    fn make_frame(&mut self, time: f64) -> Result<Option<CameraFrame>, SimError> {
        let p = self.config.fault_params;
        if self.config.has(Fault::CameraDropout) && time >= p.dropout.0 && time < p.dropout.1 {
            return Ok(None);
        }
        let blur_fault = self.config.has(Fault::Blur);
        let base_from_camera = self.robot.config.base_from_camera;
        let mut exposure = self.exposure.exposure();
        if blur_fault {
            exposure = exposure.max(p.blur_exposure);
        }
        let t0 = (time - exposure).max(0.0);
        let mid = 0.5 * (t0 + time);
        let poses = [t0, mid, time].map(|t| self.history_pose(t));
        let (image, exposure, mid_time) = match &mut self.renderer {
            Some(renderer) => {
                let mut cams = poses.map(|b| b.to_se3() * base_from_camera);
                if blur_fault {
                    // Camera shake: extra rotation over the exposure, about the mid pose.
                    let s = p.blur_shake * exposure;
                    let yaw = self.rng_camera.gaussian(0.0, s);
                    let pitch = self.rng_camera.gaussian(0.0, s);
                    let half = Se3::from_xyz_rpy(0.0, 0.0, 0.0, 0.5 * pitch, 0.5 * yaw, 0.0);
                    cams[0] = cams[1] * half.inverse();
                    cams[2] = cams[1] * half;
                }
                let frame_seed = self.rng_camera.next_u64();
                let (img, mean) =
                    renderer.render(&cams, self.exposure.gain(), exposure, frame_seed)?;
                self.exposure.update(mean, &self.config.sensor);
                (Some(img), exposure, mid)
            }
            None => (None, 0.0, time),
        };
        let truth = self.history_pose(mid_time);
        let mut detections = match self.config.camera {
            CameraKind::Geometric => Some(crate::geometric::detections(
                &self.world,
                &self.true_tags,
                &self.config.camera_model,
                &(truth.to_se3() * base_from_camera),
                self.config.geometric_pixel_sigma,
                &mut self.rng_camera,
            )),
            CameraKind::Rendered => None,
        };
        if self.config.has(Fault::FalseTags) && self.rng_faults.chance(p.false_tag_rate) {
            let fake = crate::geometric::false_detection(
                &self.true_tags,
                &self.config.camera_model,
                &mut self.rng_faults,
            );
            if let Some(f) = fake {
                detections.get_or_insert_with(Vec::new).push(f);
            }
        }
        Ok(Some(CameraFrame {
            stamp: mid_time,
            truth,
            image,
            detections,
            exposure,
        }))
    }

    fn history_pose(&self, t: f64) -> Se2 {
        self.pose_at(t)
    }

    /// Physics step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt
    }
    /// True `map_from_base`.
    pub fn truth(&self) -> Se2 {
        self.truth
    }
    /// The robot.
    pub fn robot(&self) -> &RobotSpec {
        &self.robot
    }
    /// The camera model.
    pub fn camera_model(&self) -> &CameraModel {
        &self.config.camera_model
    }
    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    /// The tags as they really are (differs from `world().tag_map()` under `moved-tag`).
    pub fn true_tags(&self) -> &[MappedTag] {
        &self.true_tags
    }
    /// Steps so far that ended in a collision.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }
    /// Physics steps between camera frames.
    pub fn camera_every(&self) -> u64 {
        self.camera_every
    }
}

/// Whether the footprint at `pose` touches a wall or an obstacle (or is outside the room).
pub fn footprint_collides(world: &World, footprint: &Footprint, pose: &Se2) -> bool {
    let c = Point2::new(pose.x, pose.y);
    if !point_in_polygon(&c, world.walls()) {
        return true;
    }
    if world.obstacles().iter().any(|o| point_in_polygon(&c, o)) {
        return true;
    }
    match *footprint {
        Footprint::Circle { radius } => world
            .faces()
            .iter()
            .any(|f| point_segment_distance(&c, &f.a, &f.b).0 < radius),
        Footprint::Rectangle { length, width } => {
            let (hl, hw) = (0.5 * length, 0.5 * width);
            let corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
                .map(|(x, y)| pose.transform_point(&Point2::new(x, y)));
            for i in 0..4 {
                let (a, b) = (corners[i], corners[(i + 1) % 4]);
                if world
                    .faces()
                    .iter()
                    .any(|f| segments_intersect(&a, &b, &f.a, &f.b))
                {
                    return true;
                }
            }
            // An obstacle wholly inside the footprint.
            world
                .obstacles()
                .iter()
                .any(|o| o.first().is_some_and(|p| point_in_polygon(p, &corners)))
        }
    }
}
