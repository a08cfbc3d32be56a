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
//! A frame is exposed over `[t - exposure, t]` where `t` is the step it is taken on; its
//! `true_time` and `truth` are the middle of the exposure (where its tags' corners are, the
//! blur being symmetric about it). Its `stamp` is `true_time` in the ideal world; an error
//! profile ([`crate::errors`]) offsets and jitters it, drops frames and delivers some late
//! (a later step's tick carries them, at most one frame per tick, oldest first).
//!
//! ## Error profiles
//! [`SimConfig::errors`] draws the true world once ([`ErrorDraw`]): the renderer and the
//! geometric camera use the true camera model, mount and tags (the base lifted onto the
//! floor's height field), the encoders the true wheel radius and separation with slip;
//! [`Simulator::camera_model`], [`Simulator::robot`] and the world's map stay nominal,
//! what the robot is told.

use crate::config::{CameraKind, Fault, SimConfig};
use crate::errors::ErrorDraw;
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
    /// The frame's stamp as the robot's clock reads it (s): `true_time`, plus the error
    /// profile's clock offset and jitter.
    pub stamp: f64,
    /// Middle of the exposure (s, true time).
    pub true_time: f64,
    /// True `map_from_base` at `true_time`.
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
    /// The true world of the error profile.
    draw: ErrorDraw,
    /// Per-frame error draws (jitter, drops, late frames, vibration).
    rng_frames: Rng,
    /// Frames taken, waiting for their delivery time, oldest due first.
    pending: VecDeque<(f64, CameraFrame)>,
}

impl Simulator {
    /// A simulator of `world`, the robot at `config.start` (or the world's start).
    pub fn new(world: World, mut config: SimConfig) -> Result<Simulator, SimError> {
        config.validate()?;
        // The profile's image formation acts through the sensor's settings.
        config.errors.optics.apply(&mut config.sensor);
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
        let mut rng_errors = root.fork(5);
        let rng_frames = root.fork(6);
        let draw = ErrorDraw::draw(
            &config.errors,
            &mut rng_errors,
            &config.camera_model,
            &robot.config.base_from_camera,
            world.tags(),
            wheel_scale,
        )?;
        let mut true_tags = draw.tags.clone();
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
                draw.camera,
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
            draw,
            rng_frames,
            pending: VecDeque::new(),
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
        let v_before = self.v;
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
        // Encoders: the wheels' travel at the true separation (turning more than the body
        // when they skid), read through the true radius.
        let errors = self.config.errors.odometry;
        let cal = self.draw.calibration;
        let mut half_b = 0.5 * self.robot.config.wheel_separation;
        if errors.wheel_separation_sigma > 0.0 || errors.turn_slip > 0.0 {
            half_b *= cal.wheel_separation_scale * (1.0 + errors.turn_slip);
        }
        let travel = [(v - w * half_b) * dt, (v + w * half_b) * dt];
        let p = self.config.fault_params;
        let slipping = self.config.has(Fault::WheelSlip) && time >= p.slip.0 && time < p.slip.1;
        let speed_change = (self.v - v_before).abs();
        for (k, &dd) in travel.iter().enumerate() {
            let mut meas = dd * (1.0 + self.wheel_scale[k])
                + self.config.odometry_noise.walk * dd.abs().sqrt() * self.rng_odometry.normal();
            if slipping && k == 0 {
                meas += p.slip_fraction * dd;
            }
            if errors.accel_slip_s > 0.0 && dd != 0.0 {
                meas += errors.accel_slip_s * speed_change * dd.signum();
            }
            if errors.wheel_radius_sigma > 0.0 {
                meas /= 1.0 + self.draw.wheel_radius_error();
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
        let taken = if self.steps.is_multiple_of(self.camera_every) {
            self.make_frame(time)?
        } else {
            None
        };
        let frame = self.deliver(time, taken);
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
        let timing = self.config.errors.timing;
        if timing.drop_rate > 0.0 && self.rng_frames.chance(timing.drop_rate) {
            return Ok(None);
        }
        let blur_fault = self.config.has(Fault::Blur);
        let vibration = self.camera_vibration();
        let mount = self.draw.base_from_camera;
        let mut exposure = self.exposure.exposure();
        if blur_fault {
            exposure = exposure.max(p.blur_exposure);
        }
        // A rolling shutter's last row ends its exposure at the emit time; the frame's
        // time is its middle row's.
        let readout_s = self.config.sensor.readout_s;
        let (t0, mid, t1) = if readout_s > 0.0 {
            let mid = (time - 0.5 * (exposure + readout_s)).max(0.0);
            ((mid - 0.5 * exposure).max(0.0), mid, mid + 0.5 * exposure)
        } else {
            let t0 = (time - exposure).max(0.0);
            (t0, 0.5 * (t0 + time), time)
        };
        // The camera at time t, its sway referred to the frame's middle.
        let camera_at = |sim: &Self, t: f64, mid: f64| {
            sim.draw.map_from_base3(&sim.history_pose(t)) * vibration.mount_at(&mount, t - mid)
        };
        let (image, exposure, mid_time) = match self.renderer.as_ref() {
            Some(renderer) => {
                let mut cams = [t0, mid, t1].map(|t| camera_at(self, t, mid));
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
                let readout = (readout_s > 0.0).then(|| {
                    if blur_fault {
                        crate::render::Readout::from_exposure(&cams, exposure, readout_s)
                    } else {
                        Some(crate::render::Readout {
                            map_from_camera_first: camera_at(self, mid - 0.5 * readout_s, mid),
                            map_from_camera_last: camera_at(self, mid + 0.5 * readout_s, mid),
                        })
                    }
                });
                let (img, mean) = renderer.render_rolling(
                    &cams,
                    readout.flatten().as_ref(),
                    self.exposure.gain(),
                    exposure,
                    frame_seed,
                )?;
                self.exposure.update(mean, &self.config.sensor);
                (Some(img), exposure, mid)
            }
            None if readout_s > 0.0 => (None, 0.0, (time - 0.5 * readout_s).max(0.0)),
            None => (None, 0.0, time),
        };
        let truth = self.history_pose(mid_time);
        let mut detections = match self.config.camera {
            CameraKind::Geometric => {
                let readout = (readout_s > 0.0).then(|| crate::render::Readout {
                    map_from_camera_first: camera_at(self, mid_time - 0.5 * readout_s, mid_time),
                    map_from_camera_last: camera_at(self, mid_time + 0.5 * readout_s, mid_time),
                });
                Some(crate::geometric::detections_rolling(
                    &self.world,
                    &self.true_tags,
                    &self.draw.camera,
                    &camera_at(self, mid_time, mid_time),
                    readout.as_ref(),
                    self.config.geometric_pixel_sigma,
                    &mut self.rng_camera,
                ))
            }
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
        let mut stamp = mid_time;
        if timing != crate::errors::TimingErrors::default() {
            stamp += self.draw.calibration.camera_time_offset_s
                + timing.jitter_s * self.rng_frames.normal();
        }
        Ok(Some(CameraFrame {
            stamp,
            true_time: mid_time,
            truth,
            image,
            detections,
            exposure,
        }))
    }

    fn history_pose(&self, t: f64) -> Se2 {
        self.pose_at(t)
    }

    /// This frame's vibration of the true camera mount: a tilt, and with a sway frequency
    /// its rate (see the error model).
    fn camera_vibration(&mut self) -> Vibration {
        let c = self.config.errors.camera;
        let s = c.vibration_sigma_rad;
        if s == 0.0 {
            return Vibration::default();
        }
        let tilt = [s * self.rng_frames.normal(), s * self.rng_frames.normal()];
        let rate = if c.vibration_hz > 0.0 {
            let r = std::f64::consts::TAU * c.vibration_hz * s;
            [r * self.rng_frames.normal(), r * self.rng_frames.normal()]
        } else {
            [0.0; 2]
        };
        Vibration { tilt, rate }
    }

    /// The frame this tick delivers: the oldest taken frame whose delivery time has come
    /// (a frame is due when taken, or `late_s` after its exposure when the profile makes it
    /// late).
    fn deliver(&mut self, time: f64, taken: Option<CameraFrame>) -> Option<CameraFrame> {
        if let Some(frame) = taken {
            let timing = self.config.errors.timing;
            let due = if timing.late_rate > 0.0 && self.rng_frames.chance(timing.late_rate) {
                frame.true_time + timing.late_s
            } else {
                time
            };
            let at = self
                .pending
                .iter()
                .position(|(d, _)| *d > due)
                .unwrap_or(self.pending.len());
            self.pending.insert(at, (due, frame));
        }
        match self.pending.front() {
            Some((due, _)) if *due <= time + 1e-9 => self.pending.pop_front().map(|(_, f)| f),
            _ => None,
        }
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
    /// The camera model the robot is told: `SimConfig::camera_model`, with the error
    /// profile's distortion residual (the renderer uses [`ErrorDraw::camera`]).
    pub fn camera_model(&self) -> &CameraModel {
        &self.draw.told_camera
    }
    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    /// The tags as they really are (differs from `world().tag_map()` under `moved-tag`
    /// and with a map error).
    pub fn true_tags(&self) -> &[MappedTag] {
        &self.true_tags
    }
    /// The true world the error profile drew (camera, mount, tags, calibration).
    pub fn error_draw(&self) -> &ErrorDraw {
        &self.draw
    }
    /// The calibration values the error profile set: what an estimator should find.
    pub fn calibration_truth(&self) -> crate::CalibrationTruth {
        self.draw.calibration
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

/// One frame's camera vibration: a roll and pitch tilt about the base's axes at the
/// camera's origin (rad), and their rates (rad/s) when the profile gives the sway a
/// frequency.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Vibration {
    tilt: [f64; 2],
    rate: [f64; 2],
}

impl Vibration {
    /// The true mount `dt` seconds after the frame's middle: `R(tilt + rate dt) R_mount`.
    fn mount_at(&self, mount: &Se3, dt: f64) -> Se3 {
        if *self == Self::default() {
            return *mount;
        }
        let [roll, pitch] = [0, 1].map(|i| self.tilt[i] + self.rate[i] * dt);
        let r = tagnav_core::So3::from_rpy(roll, pitch, 0.0);
        Se3::new(r * mount.rotation, mount.translation)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_swaying_camera_turns_over_the_exposure_and_a_still_one_does_not() {
        // A camera looking along the base's x axis (its optical axis across the pitch axis).
        let q = std::f64::consts::FRAC_PI_2;
        let mount = Se3::from_xyz_rpy(0.1, 0.0, 0.3, -q, 0.0, -q);
        assert_eq!(Vibration::default().mount_at(&mount, 0.01), mount);
        let tilt_only = Vibration {
            tilt: [0.004, -0.003],
            rate: [0.0; 2],
        };
        assert_eq!(
            tilt_only.mount_at(&mount, -0.01),
            tilt_only.mount_at(&mount, 0.01)
        );
        // 0.2 rad/s of pitch over a 20 ms exposure: the optical axis sweeps 4 mrad.
        let sway = Vibration {
            tilt: [0.0, 0.002],
            rate: [0.0, 0.2],
        };
        let axis = |m: Se3| m.rotation.rotate(&nalgebra::Vector3::z());
        let (a, b) = (
            axis(sway.mount_at(&mount, -0.01)),
            axis(sway.mount_at(&mount, 0.01)),
        );
        assert!((a.angle(&b) - 0.004).abs() < 1e-9, "{}", a.angle(&b));
        // At the frame's middle the camera holds the frame's tilt.
        let still = Vibration {
            rate: [0.0; 2],
            ..sway
        };
        assert_eq!(sway.mount_at(&mount, 0.0), still.mount_at(&mount, 0.0));
    }
}
