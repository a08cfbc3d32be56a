//! # The tick: sim -> vision -> estimation -> planning -> sim
//!
//! One [`SimPipeline::tick`] reads as the data flows:
//!
//! 1. **sim** steps the world under the last command: ground truth, wheel-encoder odometry
//!    and, at the camera rate, a rendered image ([`tagnav_sim::Simulator::step`]);
//! 2. **vision** finds the tags in the image ([`tagnav_vision::Detector::detect`]);
//! 3. **estimation**, for every configured method on the same detections and the same
//!    odometry: the localizer turns the frame's tags into a robot pose
//!    ([`Localizer::localize`](tagnav_estimation::localizer::Localizer::localize)) and the
//!    EKF predicts with the odometry and fuses that pose
//!    ([`Ekf::predict`](tagnav_estimation::ekf::Ekf::predict),
//!    [`Ekf::update`](tagnav_estimation::ekf::Ekf::update));
//! 4. **planning** picks the next velocity command from the time, the truth (scripted
//!    drivers) or the beliefs, the frame's results and the laser scan (a [`Controller`],
//!    e.g. a planner), via a [`Commander`].
//!
//! Steps 2-3 without a simulator are the [`Estimator`], which `tagnav localize` feeds from
//! a recording. Everything the run produced is kept in a [`RunLog`] (its trajectories
//! [`Series`], streamed to disk on long runs).
//!
//! Which methods run is an [`EstimatorConfig`]. The comparison of `sim`, `demo` and
//! `localize` ([`EstimatorConfig::comparison`], the methods [`METHODS`]): `thesis` = the
//! thesis's localizer (per-tag poses, mean x and y, first tag's yaw) with the thesis's
//! filter (`EkfConfig::thesis`: fixed noise, no gating); `tagnav` = the joint robust solve
//! with the default filter (measurement covariances, chi-square gating, kidnap recovery),
//! the solve weighting corners with the corner noise its own residuals show over the recent
//! frames (`PixelNoise`, started at the configured `pixel_sigma`); with
//! [`MethodSpec::map_refiner`] (`--refine-map`) it also re-solves its tag map as it goes,
//! the given map as the prior ([`refine`]). A filter without
//! measurements, started at the known first pose, gives the odometry-only trajectory. The
//! `nav` experiments run one method (or none, on the truth) with a planner as the
//! controller.

mod estimator;
mod log;
mod observer;
pub mod refine;
pub mod series;

pub use estimator::{
    detector_config_for, Estimator, EstimatorConfig, FrameResult, MethodFrame, MethodSpec,
    StageTimes,
};
pub use log::{MethodLog, RunLog};
pub use observer::RunObserver;
pub use series::{Series, SeriesIter, Stamped};

use estimator::detect_frame;
use std::time::Instant;
use tagnav_core::{Belief, LaserScan, TagMap, VelocityCommand};
use tagnav_estimation::EstimationError;
use tagnav_sim::{SimError, SimTick, Simulator};
use tagnav_vision::{Detector, DetectorConfig, VisionError};
use thiserror::Error;

/// The methods compared on every `sim`, `demo` and `localize` run, in this order everywhere.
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
    /// The map refiner's configuration or camera.
    #[error("map refiner: {0}")]
    Mapping(#[from] tagnav_mapping::MapError),
    /// A frame of a camera the estimator was not given.
    #[error("a frame of camera {camera}, which the estimator does not have")]
    NoSuchCamera {
        /// The camera's index.
        camera: usize,
    },
}

/// What a [`Controller`] sees after a tick: the tick itself, what its camera frame gave
/// (if it had one) and the estimator's beliefs.
pub struct TickView<'a> {
    /// The simulator's step.
    pub tick: &'a SimTick,
    /// The frame's detections and each method's measurement and filter outcome.
    pub frame: Option<&'a FrameResult>,
    /// The estimator after the tick.
    pub estimator: &'a Estimator,
}

impl TickView<'_> {
    /// The tick's laser scan, if it had one.
    pub fn scan(&self) -> Option<&LaserScan> {
        self.tick.scan.as_ref()
    }

    /// Method `k`'s belief after the tick.
    pub fn belief(&self, k: usize) -> Option<Belief> {
        self.estimator.belief(k)
    }
}

/// Anything that closes the loop on the estimate, e.g. a planner: given what a tick
/// produced, the command for the next tick.
pub trait Controller {
    /// The velocity command for the next tick.
    fn command(&mut self, view: &TickView<'_>) -> VelocityCommand;
}

/// Where the next velocity command comes from.
pub enum Commander<'a> {
    /// A scripted driver of the simulator (circle, tour...), which sees the truth.
    Driver(&'a mut dyn tagnav_sim::Driver),
    /// A controller on the estimate (a planner), which sees the beliefs and the scan.
    Controller(&'a mut dyn Controller),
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
    /// Wires a simulator to the comparison ([`EstimatorConfig::comparison`]), with the map
    /// the world's survey gives.
    pub fn new(sim: Simulator) -> Result<SimPipeline, PipelineError> {
        SimPipeline::with_config(sim, &EstimatorConfig::comparison())
    }

    /// Wires a simulator to the methods `config` names, with the map the world's survey
    /// gives.
    pub fn with_config(
        sim: Simulator,
        config: &EstimatorConfig,
    ) -> Result<SimPipeline, PipelineError> {
        let map = sim.world().tag_map();
        SimPipeline::with_map(sim, config, map)
    }

    /// Wires a simulator to the methods `config` names, localizing on `map` (a built map,
    /// say) instead of the world's survey; the simulator still renders the world's tags.
    pub fn with_map(
        sim: Simulator,
        config: &EstimatorConfig,
        map: TagMap,
    ) -> Result<SimPipeline, PipelineError> {
        let detector = match sim.config().camera {
            tagnav_sim::CameraKind::Rendered => Some(detector_config_for(&map)),
            tagnav_sim::CameraKind::Geometric => None,
        };
        let mut estimator = Estimator::with_config(
            map,
            *sim.camera_model(),
            sim.robot().config,
            detector,
            sim.truth(),
            config,
        )?;
        estimator.odometry(&sim.initial_odometry())?;
        let mut log = RunLog::for_estimator(&estimator);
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
        let mut result = None;
        if let Some(frame) = &tick.frame {
            // vision + estimation (every method, same detections)
            let r = self.estimator.frame(
                frame.stamp,
                frame.image.as_ref(),
                frame.detections.as_deref(),
            )?;
            self.record_frame(&tick, &r);
            result = Some(r);
        }
        self.record_step(&tick);
        // planning: the command for the next tick
        self.command = match commander {
            Commander::Driver(d) => d.command(tick.time, &tick.truth),
            Commander::Controller(c) => c.command(&TickView {
                tick: &tick,
                frame: result.as_ref(),
                estimator: &self.estimator,
            }),
        };
        Ok(tick)
    }

    /// Runs a scripted driver until the simulated time reaches `end_s` or the driver is
    /// done, giving each tick (with its frame's results and the estimator after it) to
    /// `on_tick` in order: the same ticks, estimates and log as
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
        mut on_tick: impl FnMut(&TickView<'_>) -> Result<(), E>,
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
        // The run's length is known: the log's series get their room once.
        let config = self.sim.config();
        let steps = ((end_s - self.sim.time()) * config.physics_hz).ceil();
        if steps.is_finite() && steps > 0.0 {
            let frames = steps * config.camera_hz / config.physics_hz;
            self.log.reserve(steps as usize, frames.ceil() as usize);
        }
        let mut ahead = step_to_frame(&mut self.sim, &mut self.command, driver, end_s)?;
        self.estimator.times.sim_s += ahead.1;
        while !ahead.0.is_empty() {
            let ticks = std::mem::take(&mut ahead.0);
            for tick in ticks {
                self.predict(&tick)?;
                let mut result = None;
                if let Some(frame) = &tick.frame {
                    // vision on frame k, while the simulator makes the steps to frame k + 1
                    let (sim, command, detector) = (
                        &mut self.sim,
                        &mut self.command,
                        self.estimator.detector.as_mut(),
                    );
                    let fit = self.estimator.fit_corners;
                    let (detected, stepped) = rayon::join(
                        || {
                            let started = Instant::now();
                            detect_frame(
                                detector,
                                frame.image.as_ref(),
                                frame.detections.as_deref(),
                                fit,
                            )
                            .map(|d| (d, started.elapsed().as_secs_f64()))
                        },
                        || step_to_frame(sim, command, driver, end_s),
                    );
                    let (detections, detect_s) = detected.map_err(PipelineError::from)?;
                    ahead = stepped?;
                    self.estimator.times.detect_s += detect_s;
                    self.estimator.times.sim_s += ahead.1;
                    let r = self.estimator.fuse(frame.stamp, detections)?;
                    self.record_frame(&tick, &r);
                    result = Some(r);
                }
                self.record_step(&tick);
                on_tick(&TickView {
                    tick: &tick,
                    frame: result.as_ref(),
                    estimator: &self.estimator,
                })?;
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
            self.log.record_truth(frame.true_time, frame.truth);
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
