//! One seeded run of a planner through the pipeline: the [`NavController`] closes the loop
//! (the planner as the pipeline's commander, supervised by a [`FixSeeker`] on the EKF
//! estimate) and records what the run's report needs.

use super::{jittered_start, obstacle_segments, Localization, NavError, RunRecord, RunSpec};
use super::{CONTROL_HZ, GOAL_TOLERANCE};
use crate::pipeline::{Commander, Controller, EstimatorConfig, MethodSpec, SimPipeline, TickView};
use nalgebra::Point2;
use rayon::prelude::*;
use tagnav_core::plane::{footprint_clearance, Segment};
use tagnav_core::{Belief, Footprint, LaserScan, LocalizationStatus, Se2, VelocityCommand};
use tagnav_core::{Stamped, Trajectory};
use tagnav_estimation::ekf::EkfConfig;
use tagnav_estimation::ekf::UpdateOutcome;
use tagnav_estimation::localizer::LocalizerConfig;
use tagnav_planning::{planner_by_name, FixSeeker, FixSeekerConfig, Planner};
use tagnav_sim::{CameraKind, RobotSpec, SimConfig, Simulator, World};

/// Turn rate (rad/s) while no tag has been seen yet: slowly on the spot, to find one.
const SEARCH_TURN_RAD_S: f64 = 0.8;
/// Covariance scale of the belief made from the truth (a certain pose).
const TRUTH_COVARIANCE: f64 = 1e-6;

/// The estimator a run navigates on: none on the truth; on the EKF one method, the
/// default localizer and filter without the pixel-noise adaptation.
fn estimator_config(localization: Localization) -> EstimatorConfig {
    match localization {
        Localization::Truth => EstimatorConfig::none(),
        Localization::Ekf => EstimatorConfig {
            methods: vec![MethodSpec {
                name: "ekf",
                localizer: LocalizerConfig::default(),
                ekf: EkfConfig::default(),
                adapt_pixel_noise: false,
                // The planner experiments keep the localizer they were measured with: the
                // corner fit and the belief's ranking of ambiguous minima change the EKF
                // estimate slightly, and Bug-2 seed 60 to C (a run that already takes
                // 108.6 of its 120 s circling the U) then misses C.
                corner_fit: false,
                prior_ranking: false,
                map_refiner: None,
            }],
            odometry_only: false,
        },
    }
}

/// The planner as the pipeline's controller, with what the run's report needs.
pub struct NavController {
    planner: Box<dyn Planner>,
    /// On the EKF estimate: get a fresh fix before arriving.
    seeker: Option<FixSeeker>,
    goal: Point2<f64>,
    footprint: Footprint,
    max_w: f64,
    segments: Vec<Segment>,
    /// Simulator steps per control period.
    control_every: u64,
    step: u64,
    command: VelocityCommand,
    /// The last laser scan.
    scan: Option<LaserScan>,
    last: Se2,
    /// True poses at the control rate (and the arrival).
    pub truth: Trajectory,
    /// The poses the planner was given, at the control rate.
    pub estimate: Trajectory,
    /// Length driven (m).
    pub path_m: f64,
    /// Smallest footprint clearance at the control rate (m).
    pub min_clearance_m: f64,
    /// Within the tolerance of the goal.
    pub reached: bool,
    /// Touched something.
    pub collided: bool,
}

impl NavController {
    /// A controller for `spec` driving `robot` from `start` in `world`, at [`CONTROL_HZ`]
    /// of `sim`'s steps.
    fn new(
        world: &World,
        spec: &RunSpec,
        robot: &RobotSpec,
        start: Se2,
        sim: &Simulator,
    ) -> Result<NavController, NavError> {
        let planner = planner_by_name(&spec.planner, robot.limits, robot.footprint)?;
        let seeker = match spec.localization {
            Localization::Truth => None,
            Localization::Ekf => {
                let cam = sim.camera_model();
                Some(FixSeeker::new(
                    FixSeekerConfig::new(cam.fx, cam.cx, robot.footprint),
                    world.tag_map().tags(),
                )?)
            }
        };
        let segments = obstacle_segments(world);
        Ok(NavController {
            planner,
            seeker,
            goal: spec.goal.point,
            footprint: robot.footprint,
            max_w: robot.limits.max_w,
            min_clearance_m: footprint_clearance(&robot.footprint, &start, &segments),
            segments,
            control_every: (1.0 / (CONTROL_HZ * sim.dt())).round().max(1.0) as u64,
            step: 0,
            command: VelocityCommand::stop(),
            scan: None,
            last: start,
            truth: Trajectory::new(vec![Stamped::new(0.0, start)]),
            estimate: Trajectory::default(),
            path_m: 0.0,
            reached: false,
            collided: false,
        })
    }

    /// The run is over (collision or arrival).
    pub fn finished(&self) -> bool {
        self.collided || self.reached
    }

    /// The pose the planner navigates on: the truth, or the filter's belief.
    fn belief(&self, view: &TickView<'_>) -> Option<Belief> {
        match self.seeker {
            None => Some(Belief {
                stamp: view.tick.time,
                map_from_base: view.tick.truth,
                covariance: nalgebra::Matrix3::identity() * TRUTH_COVARIANCE,
                status: LocalizationStatus::Localized,
            }),
            Some(_) => view.belief(0),
        }
    }

    /// One control period's command (the truth already recorded).
    fn control(&mut self, view: &TickView<'_>) -> VelocityCommand {
        let Some(mut belief) = self.belief(view) else {
            return VelocityCommand::stop();
        };
        let Some(scan) = self.scan.as_ref() else {
            return VelocityCommand::stop();
        };
        if belief.status == LocalizationStatus::Unlocalized {
            return VelocityCommand::new(0.0, SEARCH_TURN_RAD_S);
        }
        let time = view.tick.time;
        self.estimate
            .poses
            .push(Stamped::new(time, belief.map_from_base));
        belief.stamp = time;
        // near the goal on a stale estimate: get a tag fix before arriving
        if let Some(c) = self
            .seeker
            .as_mut()
            .and_then(|s| s.command(&belief, scan, self.goal, self.max_w))
        {
            return c;
        }
        self.planner.command(&belief, scan, self.goal)
    }
}

impl Controller for NavController {
    fn command(&mut self, view: &TickView<'_>) -> VelocityCommand {
        let tick = view.tick;
        self.step += 1;
        self.path_m += (tick.truth.translation() - self.last.translation()).norm();
        self.last = tick.truth;
        if let Some(s) = &tick.scan {
            self.scan = Some(s.clone());
        }
        let fixed = view.frame.and_then(|f| f.methods.first()).is_some_and(|m| {
            matches!(
                m.outcome,
                Some(
                    UpdateOutcome::Accepted
                        | UpdateOutcome::Initialized
                        | UpdateOutcome::Reinitialized
                )
            )
        });
        if let (true, Some(seeker)) = (fixed, self.seeker.as_mut()) {
            seeker.on_fix();
        }
        if tick.collided {
            self.collided = true;
            return VelocityCommand::stop();
        }
        if (tick.truth.translation() - self.goal.coords).norm() < GOAL_TOLERANCE {
            self.reached = true;
            self.truth.poses.push(Stamped::new(tick.time, tick.truth));
            return VelocityCommand::stop();
        }
        if !self.step.is_multiple_of(self.control_every) {
            return self.command;
        }
        self.min_clearance_m = self.min_clearance_m.min(footprint_clearance(
            &self.footprint,
            &tick.truth,
            &self.segments,
        ));
        self.truth.poses.push(Stamped::new(tick.time, tick.truth));
        self.command = self.control(view);
        self.command
    }
}

/// Drives one run through the pipeline.
pub fn run_once(world: &World, spec: &RunSpec) -> Result<RunRecord, NavError> {
    let robot = RobotSpec::by_name(world.robot_name())?;
    let start = jittered_start(world, &robot.footprint, spec.seed)?;
    let config = SimConfig {
        seed: spec.seed,
        camera: CameraKind::Geometric,
        laser: true,
        start: Some(start),
        ..SimConfig::default()
    };
    let sim = Simulator::new(world.clone(), config)?;
    let mut nav = NavController::new(world, spec, &robot, start, &sim)?;
    let mut pipeline = SimPipeline::with_config(sim, &estimator_config(spec.localization))?;
    while pipeline.sim.time() < spec.time_limit {
        pipeline.tick(&mut Commander::Controller(&mut nav))?;
        if nav.finished() {
            break;
        }
    }
    Ok(RunRecord {
        planner: spec.planner.clone(),
        goal: spec.goal.name.clone(),
        seed: spec.seed,
        reached: nav.reached && !nav.collided,
        collided: nav.collided,
        time_s: pipeline.sim.time(),
        path_m: nav.path_m,
        min_clearance_m: nav.min_clearance_m,
        truth: nav.truth,
        estimate: nav.estimate,
    })
}

/// Runs many specs in parallel (rayon), in the order given.
pub fn run_all(world: &World, specs: &[RunSpec]) -> Result<Vec<RunRecord>, NavError> {
    specs.par_iter().map(|s| run_once(world, s)).collect()
}
