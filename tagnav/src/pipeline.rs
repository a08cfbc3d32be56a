//! # The tick: sim -> vision -> estimation -> planning -> sim
//!
//! One [`SimPipeline::tick`] reads as the data flows:
//!
//! 1. **sim** steps the world under the last command: ground truth, wheel-encoder odometry
//!    and, at the camera rate, a rendered image ([`tagnav_sim::Simulator::step`]);
//! 2. **vision** finds the tags in the image ([`tagnav_vision::Detector::detect`]);
//! 3. **estimation**, for both methods on the same detections and the same odometry: the
//!    localizer turns the frame's tags into a robot pose ([`Localizer::localize`]) and the
//!    EKF predicts with the odometry and fuses that pose ([`Ekf::predict`], [`Ekf::update`]);
//! 4. **planning** picks the next velocity command from the time, the truth (scripted
//!    drivers) or the belief and the laser scan (planners), via a [`Commander`].
//!
//! Steps 2-3 without a simulator are the [`Estimator`], which `tagnav localize` feeds from
//! a recording. Everything the run produced is kept in a [`RunLog`].
//!
//! The two methods ([`METHODS`]): `thesis` = the thesis's localizer (per-tag poses, mean x
//! and y, first tag's yaw) with the thesis's filter ([`EkfConfig::thesis`]: fixed noise, no
//! gating); `tagnav` = the joint robust solve with the default filter (measurement
//! covariances, chi-square gating, kidnap recovery), the solve weighting corners with the
//! corner noise its own residuals show over the recent frames ([`PixelNoise`], started at
//! the configured `pixel_sigma`). A third filter without measurements,
//! started at the known first pose, gives the odometry-only trajectory.

use std::time::Instant;
use tagnav_core::{
    Belief, CameraModel, Detection, GrayImage, LaserScan, LocalizationStatus, Odometry,
    PoseMeasurement, RobotConfig, Se2, TagFamilyKind, TagMap, VelocityCommand,
};
use tagnav_estimation::ekf::{Ekf, EkfConfig, UpdateOutcome};
use tagnav_estimation::localizer::{Localizer, LocalizerConfig, LocalizerMethod, PixelNoise};
use tagnav_estimation::EstimationError;
use tagnav_sim::{SimError, SimTick, Simulator};
use tagnav_vision::{Detector, DetectorConfig, VisionError};
use thiserror::Error;

/// The methods compared on every run, in this order everywhere.
pub const METHODS: [&str; 2] = ["thesis", "tagnav"];

/// What can go wrong in the pipeline.
#[derive(Debug, Error)]
pub enum PipelineError {
    /// The simulator failed.
    #[error("simulator: {0}")]
    Sim(#[from] SimError),
    /// The detector failed.
    #[error("detector: {0}")]
    Vision(#[from] VisionError),
    /// Localizer or filter failed.
    #[error("estimation: {0}")]
    Estimation(#[from] EstimationError),
}

/// One method: a localizer and its filter, and (tagnav) the running corner-noise estimate
/// the localizer weights with.
struct Method {
    localizer: Localizer,
    ekf: Ekf,
    pixel_noise: Option<PixelNoise>,
}

/// What one camera frame gave one method.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodFrame {
    /// The tag-only pose of this frame, if the localizer found one.
    pub measurement: Option<PoseMeasurement>,
    /// What the filter made of it.
    pub outcome: Option<UpdateOutcome>,
}

/// What one camera frame gave.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameResult {
    /// Stamp of the frame (s).
    pub stamp: f64,
    /// Tags detected (plus injected ones).
    pub detections: Vec<Detection>,
    /// Per method, in [`METHODS`] order.
    pub methods: [MethodFrame; 2],
}

/// Vision + estimation for both methods, fed with odometry and camera frames.
pub struct Estimator {
    detector: Option<Detector>,
    methods: [Method; 2],
    odometry_only: Ekf,
    /// Wall time spent so far in detection and in estimation (s).
    pub times: StageTimes,
}

/// Wall time spent per stage (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageTimes {
    /// Simulator steps (physics, rendering, laser).
    pub sim_s: f64,
    /// Tag detection.
    pub detect_s: f64,
    /// Localizers and filters.
    pub estimate_s: f64,
}

/// Most detector threads the pipeline asks for (the detector's parallel stages gain little
/// past a few threads at 640x480).
const PIPELINE_DETECTOR_THREADS: usize = 4;

/// The detector configuration for a map: AprilTag 3's defaults with the map's families, on
/// as many threads as the machine has (up to [`PIPELINE_DETECTOR_THREADS`]; the detections
/// do not depend on the thread count).
pub fn detector_config_for(map: &TagMap) -> DetectorConfig {
    let mut families: Vec<TagFamilyKind> = Vec::new();
    for t in map.tags() {
        if !families.contains(&t.family) {
            families.push(t.family);
        }
    }
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, PIPELINE_DETECTOR_THREADS);
    DetectorConfig {
        families,
        threads,
        ..DetectorConfig::default()
    }
}

impl Estimator {
    /// Builds both methods for a map, camera and robot. `start` is the known initial pose,
    /// used only by the odometry-only trajectory (the filters localize globally).
    /// `detector`: `None` for a camera that delivers detections (geometric).
    pub fn new(
        map: TagMap,
        camera: CameraModel,
        robot: RobotConfig,
        detector: Option<DetectorConfig>,
        start: Se2,
    ) -> Result<Estimator, PipelineError> {
        let method =
            |loc: LocalizerConfig, ekf: EkfConfig, adapt: bool| -> Result<Method, PipelineError> {
                Ok(Method {
                    localizer: Localizer::new(map.clone(), camera, robot, loc)?,
                    ekf: Ekf::new(ekf, robot)?,
                    pixel_noise: adapt.then(|| PixelNoise::for_config(&loc)).transpose()?,
                })
            };
        let thesis = method(
            LocalizerConfig {
                method: LocalizerMethod::Thesis,
                ..LocalizerConfig::thesis()
            },
            EkfConfig::thesis(),
            false,
        )?;
        let tagnav = method(LocalizerConfig::default(), EkfConfig::default(), true)?;
        let mut odometry_only = Ekf::new(EkfConfig::thesis(), robot)?;
        odometry_only.set_pose(0.0, start, nalgebra::Matrix3::identity() * 1e-9)?;
        let detector = detector.map(Detector::new).transpose()?;
        Ok(Estimator {
            detector,
            methods: [thesis, tagnav],
            odometry_only,
            times: StageTimes::default(),
        })
    }

    /// Every filter predicts with one odometry reading.
    pub fn odometry(&mut self, odometry: &Odometry) -> Result<(), PipelineError> {
        let started = Instant::now();
        for m in &mut self.methods {
            m.ekf.predict(odometry)?;
        }
        self.odometry_only.predict(odometry)?;
        self.times.estimate_s += started.elapsed().as_secs_f64();
        Ok(())
    }

    /// One camera frame: detect the tags in `image` (and add `injected` detections: a
    /// geometric camera's, or the false-tags fault's), localize with both methods, fuse.
    pub fn frame(
        &mut self,
        stamp: f64,
        image: Option<&GrayImage>,
        injected: Option<&[Detection]>,
    ) -> Result<FrameResult, PipelineError> {
        // vision
        let started = Instant::now();
        let detections = detect_frame(self.detector.as_mut(), image, injected)?;
        self.times.detect_s += started.elapsed().as_secs_f64();
        // estimation
        self.fuse(stamp, detections)
    }

    /// Estimation for one frame's detections: both methods localize on the same
    /// detections and fuse.
    fn fuse(
        &mut self,
        stamp: f64,
        detections: Vec<Detection>,
    ) -> Result<FrameResult, PipelineError> {
        let detected = Instant::now();
        let mut out: [MethodFrame; 2] = std::array::from_fn(|_| MethodFrame {
            measurement: None,
            outcome: None,
        });
        for (m, o) in self.methods.iter_mut().zip(out.iter_mut()) {
            if let Some(noise) = &m.pixel_noise {
                m.localizer.set_pixel_sigma(noise.sigma())?;
            }
            o.measurement = m.localizer.localize(stamp, &detections);
            if let Some(z) = &o.measurement {
                if let Some(noise) = &mut m.pixel_noise {
                    noise.add(z);
                }
                o.outcome = Some(m.ekf.update(z)?);
            }
        }
        self.times.estimate_s += detected.elapsed().as_secs_f64();
        Ok(FrameResult {
            stamp,
            detections,
            methods: out,
        })
    }

    /// The filters' beliefs, in [`METHODS`] order.
    pub fn beliefs(&self) -> [Belief; 2] {
        [self.methods[0].ekf.belief(), self.methods[1].ekf.belief()]
    }

    /// The odometry-only pose (dead reckoning from the start).
    pub fn odometry_pose(&self) -> Se2 {
        self.odometry_only.belief().map_from_base
    }

    /// The filters' counters, in [`METHODS`] order.
    pub fn ekf_stats(&self) -> [tagnav_estimation::ekf::EkfStats; 2] {
        [self.methods[0].ekf.stats(), self.methods[1].ekf.stats()]
    }
}

/// Vision: the tags the detector finds in `image` (none without a detector or an image),
/// then the `injected` ones (a geometric camera's, or the false-tags fault's).
fn detect_frame(
    detector: Option<&mut Detector>,
    image: Option<&GrayImage>,
    injected: Option<&[Detection]>,
) -> Result<Vec<Detection>, VisionError> {
    let mut detections = match (image, detector) {
        (Some(img), Some(det)) => det.detect(img)?,
        _ => Vec::new(),
    };
    detections.extend(injected.unwrap_or_default().iter().cloned());
    Ok(detections)
}

/// Where the next velocity command comes from.
pub enum Commander<'a> {
    /// A scripted driver of the simulator (circle, tour...), which sees the truth.
    Driver(&'a mut dyn tagnav_sim::Driver),
    /// Anything else, e.g. a planner: given the tick and the tagnav belief.
    Func(&'a mut dyn FnMut(&SimTick, &Belief, Option<&LaserScan>) -> VelocityCommand),
}

/// One method's recorded outputs.
#[derive(Debug, Clone, Default)]
pub struct MethodLog {
    /// Tag-only poses, at their frames' stamps.
    pub tag_only: Vec<(f64, Se2)>,
    /// Filter beliefs after each odometry step, once localized.
    pub ekf: Vec<(f64, Se2)>,
    /// Status of the filter after each odometry step.
    pub status: Vec<(f64, LocalizationStatus)>,
    /// Measurements rejected by the filter's gate.
    pub rejected: usize,
    /// Re-initialisations (kidnap recoveries).
    pub reinitialized: usize,
}

/// Everything a run produced. Figures are computed from these trajectories against the
/// ground truth by timestamp association, as `tagnav eval` (evo) does on the TUM files.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// Ground truth: the pose after each step and at each frame's stamp, in time order.
    pub truth: Vec<(f64, Se2)>,
    /// Odometry-only pose after each odometry step.
    pub odometry: Vec<(f64, Se2)>,
    /// Per method, in [`METHODS`] order.
    pub methods: [MethodLog; 2],
    /// Camera frames processed.
    pub frames: usize,
    /// Frames in which at least one tag was detected.
    pub frames_with_tags: usize,
    /// Steps on which the robot touched something.
    pub collisions: usize,
}

impl RunLog {
    /// Records one frame's results.
    pub fn record_frame(&mut self, frame: &FrameResult) {
        self.frames += 1;
        if !frame.detections.is_empty() {
            self.frames_with_tags += 1;
        }
        for (log, m) in self.methods.iter_mut().zip(&frame.methods) {
            if let Some(z) = &m.measurement {
                log.tag_only.push((frame.stamp, z.map_from_base));
            }
            match m.outcome {
                Some(UpdateOutcome::Rejected { .. }) => log.rejected += 1,
                Some(UpdateOutcome::Reinitialized) => log.reinitialized += 1,
                _ => {}
            }
        }
    }

    /// Records the estimates after one odometry step.
    pub fn record_step(&mut self, time: f64, estimator: &Estimator) {
        self.odometry.push((time, estimator.odometry_pose()));
        for (log, b) in self.methods.iter_mut().zip(estimator.beliefs()) {
            log.status.push((time, b.status));
            if b.status != LocalizationStatus::Unlocalized {
                log.ekf.push((time, b.map_from_base));
            }
        }
    }

    /// Records a ground-truth pose (kept in time order).
    pub fn record_truth(&mut self, time: f64, pose: Se2) {
        let at = self.truth.partition_point(|p| p.0 <= time);
        self.truth.insert(at, (time, pose));
    }
}

/// The simulator wired to the estimator.
pub struct SimPipeline {
    /// The simulator.
    pub sim: Simulator,
    /// Vision + estimation.
    pub estimator: Estimator,
    /// What happened so far.
    pub log: RunLog,
    command: VelocityCommand,
}

impl SimPipeline {
    /// Wires a simulator to both methods, with the map the world's survey gives.
    pub fn new(sim: Simulator) -> Result<SimPipeline, PipelineError> {
        let map = sim.world().tag_map();
        let detector = match sim.config().camera {
            tagnav_sim::CameraKind::Rendered => Some(detector_config_for(&map)),
            tagnav_sim::CameraKind::Geometric => None,
        };
        let mut estimator = Estimator::new(
            map,
            *sim.camera_model(),
            sim.robot().config,
            detector,
            sim.truth(),
        )?;
        estimator.odometry(&sim.initial_odometry())?;
        let mut log = RunLog::default();
        log.record_truth(sim.time(), sim.truth());
        log.record_step(sim.time(), &estimator);
        Ok(SimPipeline {
            sim,
            estimator,
            log,
            command: VelocityCommand::stop(),
        })
    }

    /// One tick: sim -> vision -> estimation -> planning.
    pub fn tick(&mut self, commander: &mut Commander) -> Result<SimTick, PipelineError> {
        // sim: the world moves under the last command; encoders and maybe a camera frame
        let started = Instant::now();
        let tick = self.sim.step(self.command)?;
        self.estimator.times.sim_s += started.elapsed().as_secs_f64();
        self.predict(&tick)?;
        if let Some(frame) = &tick.frame {
            // vision + estimation (both methods, same detections)
            let result = self.estimator.frame(
                frame.stamp,
                frame.image.as_ref(),
                frame.detections.as_deref(),
            )?;
            self.record_frame(&tick, &result);
        }
        self.record_step(&tick);
        // planning: the command for the next tick
        self.command = match commander {
            Commander::Driver(d) => d.command(tick.time, &tick.truth),
            Commander::Func(f) => f(&tick, &self.estimator.beliefs()[1], tick.scan.as_ref()),
        };
        Ok(tick)
    }

    /// Runs a scripted driver until the simulated time reaches `end_s` or the driver is
    /// done, giving each tick to `on_tick` in order: the same ticks, estimates and log as
    /// calling [`SimPipeline::tick`] in a loop, in less wall time on a multi-core machine.
    ///
    /// A scripted driver looks only at the truth, so the simulator need not wait for the
    /// estimator: while the detector reads frame `k`, the simulator steps (and renders)
    /// up to frame `k + 1` on the other cores (`rayon::join`); the estimator then takes
    /// frame `k`'s detections and the buffered steps in their order. The stage times
    /// overlap, so they may add up to more than the wall time.
    pub fn run_driver<E: From<PipelineError>>(
        &mut self,
        driver: &mut dyn tagnav_sim::Driver,
        end_s: f64,
        mut on_tick: impl FnMut(&SimTick) -> Result<(), E>,
    ) -> Result<(), E> {
        // The detector runs beside the renderer here, so on one thread: a pool of its own
        // would compete with the renderer's for the same cores (measured: a 60 s
        // small-arena run 13.5-14.1 s with one detector thread, 14.5-15.1 s with two).
        if let Some(det) = &mut self.estimator.detector {
            if det.config().threads > 1 {
                let config = DetectorConfig {
                    threads: 1,
                    ..det.config().clone()
                };
                *det = Detector::new(config).map_err(PipelineError::from)?;
            }
        }
        let mut ahead = step_to_frame(&mut self.sim, &mut self.command, driver, end_s)?;
        self.estimator.times.sim_s += ahead.1;
        while !ahead.0.is_empty() {
            let ticks = std::mem::take(&mut ahead.0);
            for tick in ticks {
                self.predict(&tick)?;
                if let Some(frame) = &tick.frame {
                    // vision on frame k, while the simulator makes the steps to frame k + 1
                    let (sim, command, detector) = (
                        &mut self.sim,
                        &mut self.command,
                        self.estimator.detector.as_mut(),
                    );
                    let (detected, stepped) = rayon::join(
                        || {
                            let started = Instant::now();
                            detect_frame(
                                detector,
                                frame.image.as_ref(),
                                frame.detections.as_deref(),
                            )
                            .map(|d| (d, started.elapsed().as_secs_f64()))
                        },
                        || step_to_frame(sim, command, driver, end_s),
                    );
                    let (detections, detect_s) = detected.map_err(PipelineError::from)?;
                    ahead = stepped?;
                    self.estimator.times.detect_s += detect_s;
                    self.estimator.times.sim_s += ahead.1;
                    let result = self.estimator.fuse(frame.stamp, detections)?;
                    self.record_frame(&tick, &result);
                }
                self.record_step(&tick);
                on_tick(&tick)?;
            }
        }
        Ok(())
    }

    /// The filters predict with a tick's odometry; collisions are counted.
    fn predict(&mut self, tick: &SimTick) -> Result<(), PipelineError> {
        if tick.collided {
            self.log.collisions += 1;
        }
        self.estimator.odometry(&tick.odometry)
    }

    /// Logs a frame's results and the truth at its stamp.
    fn record_frame(&mut self, tick: &SimTick, result: &FrameResult) {
        self.log.record_frame(result);
        if let Some(frame) = &tick.frame {
            self.log.record_truth(frame.stamp, frame.truth);
        }
    }

    /// Logs the truth and the estimates after a tick.
    fn record_step(&mut self, tick: &SimTick) {
        self.log.record_truth(tick.time, tick.truth);
        self.log.record_step(tick.time, &self.estimator);
    }
}

/// Steps the simulator under a scripted driver, each step's command from the driver, up
/// to and including the next step with a camera frame, while the time is before `end_s`
/// and the driver is not done. Returns the steps and the wall time they took (s).
fn step_to_frame(
    sim: &mut Simulator,
    command: &mut VelocityCommand,
    driver: &mut dyn tagnav_sim::Driver,
    end_s: f64,
) -> Result<(Vec<SimTick>, f64), PipelineError> {
    let started = Instant::now();
    let mut ticks = Vec::new();
    while sim.time() + 1e-9 < end_s && !driver.done() {
        let tick = sim.step(*command)?;
        *command = driver.command(tick.time, &tick.truth);
        let frame = tick.frame.is_some();
        ticks.push(tick);
        if frame {
            break;
        }
    }
    Ok((ticks, started.elapsed().as_secs_f64()))
}
