//! Scenarios: a simulated run from its description ([`SimSpec`]) to its figures
//! ([`Metrics`], the `metrics.json` of `tagnav sim`) and files (TUM trajectories, plots).
//!
//! The built-in experiments are the thesis's two real-robot runs ([`demo_specs`]): the
//! small-arena circle (thesis: 5.34 cm total average error) and the large-arena tour
//! (13.1 cm).

use crate::eval::{planar_metrics, ErrorSample, ErrorSeries, PlanarMetrics, EVO_MAX_DIFF_S};
use crate::pipeline::{PipelineError, RunLog, Series, SimPipeline, StageTimes, TickView, METHODS};
use crate::plots::{self, colors, MapSketch, RunPlot, Trace, TraceStyle};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tagnav_core::LocalizationStatus;
use tagnav_sim::{
    driver_by_name, CalibrationTruth, CameraKind, ErrorProfile, Fault, SimConfig, SimError,
    Simulator, World,
};
use thiserror::Error;

/// The thesis's total average error (mean of the x and y mean absolute errors), small real
/// arena, circle drive (sec. 3.2.5): 7.22 cm x, 3.47 cm y.
pub const THESIS_SMALL_ARENA_MAE_XY_M: f64 = 0.0534;
/// The same, large real arena, hand-driven tour: 16.38 cm x, 9.82 cm y.
pub const THESIS_LARGE_ARENA_MAE_XY_M: f64 = 0.131;

/// What can go wrong in a scenario.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// Setting up the simulator or driver failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The pipeline failed.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// Plotting failed.
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] tagnav_io::IoError),
    /// A bad value.
    #[error("{0}")]
    Invalid(String),
}

/// A simulated run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSpec {
    /// Built-in world name or world file.
    pub world: String,
    /// Driver name (`circle`, `tour`, `waypoints`, with `:params`).
    pub driver: String,
    /// Simulated seconds.
    pub duration_s: f64,
    /// Seed of every random source.
    pub seed: u64,
    /// Faults switched on.
    pub faults: Vec<Fault>,
    /// Camera kind.
    pub camera: CameraKind,
    /// How the simulated world deviates from what the robot is told, and the profile's
    /// name (`ideal`, `thesis-lab`, `home-made`, or the `--errors-file`).
    pub errors: (String, ErrorProfile),
    /// Where the run's log spills to disk as it goes (temporary files, removed at the end:
    /// the output folder), so that memory does not grow with the run's length; `None`:
    /// the log is held in memory.
    pub spill_dir: Option<PathBuf>,
    /// Refine the map while localizing with the tagnav method
    /// ([`crate::pipeline::refine`]); `None`: it localizes on the given map throughout.
    pub refine_map: Option<tagnav_mapping::RefinerConfig>,
}

impl SimSpec {
    /// A run of `world` with `driver` for `duration_s`, seed 1, rendered camera, no faults.
    pub fn new(world: &str, driver: &str, duration_s: f64) -> SimSpec {
        SimSpec {
            world: world.to_string(),
            driver: driver.to_string(),
            duration_s,
            seed: 1,
            faults: Vec::new(),
            camera: CameraKind::Rendered,
            errors: ("ideal".to_string(), ErrorProfile::ideal()),
            spill_dir: None,
            refine_map: None,
        }
    }

    /// Loads the world: a built-in name, else a file.
    pub fn load_world(&self) -> Result<World, SimError> {
        if World::builtin_names().contains(&self.world.as_str()) {
            World::builtin(&self.world)
        } else {
            World::load(Path::new(&self.world))
        }
    }
}

/// The thesis's two experiments with tagnav's defaults: small-arena circle and
/// large-arena tour, each with the thesis's figure.
pub fn demo_specs(quick: bool) -> Vec<(SimSpec, &'static str, f64)> {
    let (small, large) = if quick { (10.0, 20.0) } else { (60.0, 120.0) };
    vec![
        (
            SimSpec::new("small-arena", "circle", small),
            "small arena, circle",
            THESIS_SMALL_ARENA_MAE_XY_M,
        ),
        (
            SimSpec::new("large-arena", "tour", large),
            "large arena, tour",
            THESIS_LARGE_ARENA_MAE_XY_M,
        ),
    ]
}

/// Figures of one method. A figure that cannot be computed is absent from the JSON, with
/// its reason in [`Metrics::missing`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MethodMetrics {
    /// Tag-only poses against the truth at their frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag_only: Option<PlanarMetrics>,
    /// Filtered poses against the truth at each step, from the first fix on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ekf: Option<PlanarMetrics>,
}

/// `metrics.json`.
///
/// Never `null` or `NaN` in its JSON (write it with [`Metrics::to_json`], the guard of
/// [`crate::metrics_json`]): a figure that cannot be computed (no fix, no pose paired with
/// the ground truth, no ground truth) is absent, and [`Metrics::missing`] says why, keyed
/// by the figure's dotted path (`methods.thesis.ekf`, `robustness.tagnav.first_fix_s`,
/// `odometry`); a number that came out non-finite is removed the same way, its reason
/// [`crate::metrics_json::NOT_FINITE`]. A normal run has no `missing` member.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// World name.
    pub world: String,
    /// Driver.
    pub driver: String,
    /// Seed.
    pub seed: u64,
    /// Simulated (or recorded) seconds.
    pub duration_s: f64,
    /// Wall-clock seconds the run took (simulate + detect + estimate).
    pub wall_s: f64,
    /// Camera frames.
    pub frames: usize,
    /// Frames with at least one detected tag.
    pub frames_with_tags: usize,
    /// `rendered` or `geometric` (or `recording`).
    pub camera: String,
    /// Faults switched on.
    pub faults: Vec<String>,
    /// The simulator's error profile and the true values it drew (absent in the ideal world
    /// and for recordings).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub errors: Option<ErrorsTruth>,
    /// Per method (`thesis`, `tagnav`).
    pub methods: BTreeMap<String, MethodMetrics>,
    /// Wheel odometry alone from the known start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub odometry: Option<PlanarMetrics>,
    /// Per method: how the filter coped (gating, recoveries, worst error spells).
    pub robustness: BTreeMap<String, Robustness>,
    /// Per method: the calibration its filter estimated by the end of the run, with the
    /// simulator's true values (absent for a method that estimates none; see
    /// [`crate::calibration`]).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub calibration: BTreeMap<String, crate::calibration::CalibrationReport>,
    /// Per method that refines its map (`--refine-map`): what the refinements did and the
    /// given and refined maps' tag errors against the true tags (absent when none does).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub map_refinement: BTreeMap<String, crate::pipeline::refine::MapRefinementReport>,
    /// Wall time per stage (s).
    pub timing: StageTimes,
    /// Gaps in a recording's odometry, bridged with tags alone (`tagnav localize`; absent
    /// when there were none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gaps: Vec<crate::replay::OdometryGap>,
    /// Frames (or events) of a recording skipped, per reason (absent when none were).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub skipped_frames: BTreeMap<String, usize>,
    /// The figures that are absent and why, by dotted path (absent when every figure is
    /// there).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub missing: BTreeMap<String, String>,
}

impl Metrics {
    /// The JSON of `metrics.json` and `--json`, pretty, without `null` or `NaN` (see the
    /// type's docs).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        crate::metrics_json::to_json_pretty(self)
    }
}

/// Why the figures of `estimate` against `truth` are missing (given that they are).
fn missing_reason(truth: &Series, estimate: &Series, empty: &str) -> String {
    if truth.is_empty() {
        "no ground truth to compare with".to_string()
    } else if estimate.is_empty() {
        empty.to_string()
    } else {
        format!(
            "none of its {} poses lies within {EVO_MAX_DIFF_S} s of a ground-truth pose",
            estimate.len()
        )
    }
}

/// A simulated run's error profile and the calibration values it drew: what a
/// self-calibrating estimator should find.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorsTruth {
    /// The profile's name (`thesis-lab`, `home-made`, or the errors file).
    pub profile: String,
    /// Mean camera stamp minus true mid-exposure time (s).
    pub camera_time_offset_s: f64,
    /// The true mount's yaw against the nominal one (degrees).
    pub mount_yaw_deg: f64,
    /// True wheel radius over nominal (both wheels).
    pub wheel_radius_scale: f64,
    /// True wheel separation over nominal.
    pub wheel_separation_scale: f64,
    /// Per wheel (left, right): true travel over what the encoders report.
    pub wheel_travel_scale: [f64; 2],
}

impl std::fmt::Display for ErrorsTruth {
    /// The console's line: the profile and the true values it drew.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "errors {}: camera clock {:+.1} ms, mount yaw {:+.2} deg, wheel radius x{:.4}, separation x{:.4} (true values drawn)",
            self.profile,
            1e3 * self.camera_time_offset_s,
            self.mount_yaw_deg,
            self.wheel_radius_scale,
            self.wheel_separation_scale
        )
    }
}

impl ErrorsTruth {
    /// The report of profile `profile`'s draw.
    pub fn new(profile: &str, c: &CalibrationTruth) -> ErrorsTruth {
        ErrorsTruth {
            profile: profile.to_string(),
            camera_time_offset_s: c.camera_time_offset_s,
            mount_yaw_deg: c.mount_yaw_rad.to_degrees(),
            wheel_radius_scale: c.wheel_radius_scale,
            wheel_separation_scale: c.wheel_separation_scale,
            wheel_travel_scale: c.wheel_travel_scale,
        }
    }
}

/// How a filter coped over a run: the largest position error and the longest spell it
/// stayed more than [`OFF_THRESHOLD_M`] off, after its first fix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Robustness {
    /// Time of the first fix (s); absent when the filter never got one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_fix_s: Option<f64>,
    /// Largest position error after the first fix (m); absent when no filtered pose was
    /// paired with the ground truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_error_m: Option<f64>,
    /// Longest time spent more than `OFF_THRESHOLD_M` off (s).
    pub longest_off_s: f64,
    /// Total time more than `OFF_THRESHOLD_M` off (s).
    pub total_off_s: f64,
    /// Position error at the end of the run (m); absent as `max_error_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_error_m: Option<f64>,
    /// Measurements the gate rejected.
    pub rejected: usize,
    /// Re-initialisations (kidnap recoveries).
    pub reinitialized: usize,
}

/// A filter counts as lost when further off than this (m).
pub const OFF_THRESHOLD_M: f64 = 0.10;

fn robustness(truth: &Series, log: &crate::pipeline::MethodLog) -> Robustness {
    let first_fix_s = log
        .status
        .iter()
        .find(|s| s.1 != LocalizationStatus::Unlocalized)
        .map(|s| s.0);
    let errors = ErrorSeries::new(truth, &log.ekf, EVO_MAX_DIFF_S);
    let (mut max_error_m, mut longest, mut total, mut spell_start) = (0.0f64, 0.0f64, 0.0, None);
    let mut prev_t: Option<f64> = None;
    let mut final_error_m = None;
    for ErrorSample {
        stamp: t,
        position_m: e,
        ..
    } in errors.iter()
    {
        final_error_m = Some(e);
        max_error_m = max_error_m.max(e);
        let dt = prev_t.map_or(0.0, |p| t - p);
        prev_t = Some(t);
        if e > OFF_THRESHOLD_M {
            total += dt;
            let s = *spell_start.get_or_insert(t);
            longest = longest.max(t - s);
        } else {
            spell_start = None;
        }
    }
    Robustness {
        first_fix_s,
        max_error_m: final_error_m.map(|_| max_error_m),
        longest_off_s: longest,
        total_off_s: total,
        final_error_m,
        rejected: log.rejected,
        reinitialized: log.reinitialized,
    }
}

/// The figures of a run log against its ground truth (`log.truth`).
pub fn metrics_of(log: &RunLog, head: MetricsHead) -> Metrics {
    let truth = &log.truth;
    let fig = |est: &Series| planar_metrics(truth, est, EVO_MAX_DIFF_S);
    let mut methods = BTreeMap::new();
    let mut robust = BTreeMap::new();
    let mut missing = BTreeMap::new();
    let no_fix = "the filter never got a fix";
    for (name, m) in METHODS.iter().zip(&log.methods) {
        let figures = MethodMetrics {
            tag_only: fig(&m.tag_only),
            ekf: fig(&m.ekf),
        };
        if figures.tag_only.is_none() {
            let why = "no frame gave a tag-only pose (no usable tag seen)";
            missing.insert(
                format!("methods.{name}.tag_only"),
                missing_reason(truth, &m.tag_only, why),
            );
        }
        if figures.ekf.is_none() {
            missing.insert(
                format!("methods.{name}.ekf"),
                missing_reason(truth, &m.ekf, no_fix),
            );
        }
        methods.insert(name.to_string(), figures);
        let r = robustness(truth, m);
        if r.first_fix_s.is_none() {
            missing.insert(format!("robustness.{name}.first_fix_s"), no_fix.to_string());
        }
        if r.max_error_m.is_none() {
            let why = missing_reason(truth, &m.ekf, no_fix);
            for field in ["max_error_m", "final_error_m"] {
                missing.insert(format!("robustness.{name}.{field}"), why.clone());
            }
        }
        robust.insert(name.to_string(), r);
    }
    let odometry = fig(&log.odometry);
    if odometry.is_none() {
        missing.insert(
            "odometry".to_string(),
            missing_reason(truth, &log.odometry, "no odometry was recorded"),
        );
    }
    Metrics {
        world: head.world,
        driver: head.driver,
        seed: head.seed,
        duration_s: head.duration_s,
        wall_s: head.wall_s,
        frames: log.frames,
        frames_with_tags: log.frames_with_tags,
        camera: head.camera,
        faults: head.faults,
        errors: None,
        methods,
        odometry,
        robustness: robust,
        calibration: BTreeMap::new(),
        map_refinement: BTreeMap::new(),
        timing: head.timing,
        gaps: Vec::new(),
        skipped_frames: BTreeMap::new(),
        missing,
    }
}

/// The descriptive part of [`Metrics`].
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsHead {
    /// World name.
    pub world: String,
    /// Driver.
    pub driver: String,
    /// Seed.
    pub seed: u64,
    /// Duration (s).
    pub duration_s: f64,
    /// Wall time (s).
    pub wall_s: f64,
    /// Camera kind name.
    pub camera: String,
    /// Fault names.
    pub faults: Vec<String>,
    /// Wall time per stage.
    pub timing: StageTimes,
}

/// A finished simulated run.
pub struct SimRun {
    /// The description.
    pub spec: SimSpec,
    /// What was recorded.
    pub log: RunLog,
    /// The figures.
    pub metrics: Metrics,
    /// The world (for plots).
    pub world: World,
    /// The camera the simulator used.
    pub camera: tagnav_core::CameraModel,
    /// The robot the simulator drove.
    pub robot: tagnav_core::RobotConfig,
}

/// Runs a spec through the whole pipeline; `on_tick` sees every step's output (progress
/// bars, recording export).
pub fn run_sim(
    spec: &SimSpec,
    on_tick: impl FnMut(&TickView<'_>) -> Result<(), ScenarioError>,
) -> Result<SimRun, ScenarioError> {
    run_sim_with(spec, |_| Ok(()), on_tick)
}

/// What a simulated run is made of, before its first step.
pub struct SimSetup<'a> {
    /// The world.
    pub world: &'a World,
    /// The camera the simulator renders with.
    pub camera: &'a tagnav_core::CameraModel,
    /// The robot it drives.
    pub robot: &'a tagnav_core::RobotConfig,
}

/// [`run_sim`], with `on_start` told the world, camera and robot before the first step
/// (to start files that need them, e.g. a bag).
pub fn run_sim_with(
    spec: &SimSpec,
    on_start: impl FnOnce(&SimSetup<'_>) -> Result<(), ScenarioError>,
    on_tick: impl FnMut(&TickView<'_>) -> Result<(), ScenarioError>,
) -> Result<SimRun, ScenarioError> {
    run_sim_on(spec, None, on_start, on_tick)
}

/// [`run_sim_with`], the robot localizing on `map` (a built map) instead of the world's
/// tags when given; the simulator renders the world's tags either way.
pub fn run_sim_on(
    spec: &SimSpec,
    map: Option<tagnav_core::TagMap>,
    on_start: impl FnOnce(&SimSetup<'_>) -> Result<(), ScenarioError>,
    mut on_tick: impl FnMut(&TickView<'_>) -> Result<(), ScenarioError>,
) -> Result<SimRun, ScenarioError> {
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(ScenarioError::Invalid(format!(
            "duration must be a positive number of seconds, got {}",
            spec.duration_s
        )));
    }
    let world = spec.load_world()?;
    let mut driver = driver_by_name(&spec.driver, &world, spec.seed)?;
    let config = SimConfig {
        seed: spec.seed,
        camera: spec.camera,
        faults: spec.faults.clone(),
        errors: spec.errors.1,
        ..SimConfig::default()
    };
    let started = Instant::now();
    let sim = Simulator::new(world.clone(), config)?;
    let methods = crate::pipeline::EstimatorConfig::comparison().with_map_refiner(spec.refine_map);
    let mut pipeline = match map {
        Some(m) => SimPipeline::with_map(sim, &methods, m)?,
        None => SimPipeline::with_config(sim, &methods)?,
    };
    if let Some(dir) = &spec.spill_dir {
        tagnav_io::create_dir(dir)?;
        pipeline.log.spill_to(dir);
    }
    on_start(&SimSetup {
        world: &world,
        camera: pipeline.sim.camera_model(),
        robot: &pipeline.sim.robot().config,
    })?;
    pipeline.run_driver(driver.as_mut(), spec.duration_s, &mut on_tick)?;
    let wall_s = started.elapsed().as_secs_f64();
    let camera = *pipeline.sim.camera_model();
    let robot = pipeline.sim.robot().config;
    let timing = pipeline.estimator.times;
    let errors = (!spec.errors.1.is_ideal())
        .then(|| ErrorsTruth::new(&spec.errors.0, &pipeline.sim.calibration_truth()));
    let calibration = pipeline
        .estimator
        .calibration_reports(&crate::calibration::sim_truth(&pipeline.sim));
    let truth_map = tagnav_core::TagMap::new(pipeline.sim.true_tags().to_vec()).ok();
    let map_refinement = pipeline
        .estimator
        .map_refinement_reports(truth_map.as_ref());
    let log = pipeline.log;
    let mut metrics = metrics_of(
        &log,
        MetricsHead {
            world: world.name().to_string(),
            driver: spec.driver.clone(),
            seed: spec.seed,
            duration_s: log.truth.last().map_or(0.0, |t| t.0),
            wall_s,
            camera: spec.camera.name().to_string(),
            faults: spec.faults.iter().map(|f| f.name().to_string()).collect(),
            timing,
        },
    );
    metrics.errors = errors;
    metrics.calibration = calibration;
    metrics.map_refinement = map_refinement;
    Ok(SimRun {
        spec: spec.clone(),
        log,
        metrics,
        world,
        camera,
        robot,
    })
}

/// The map of a world, for the XY plot.
pub fn map_sketch(world: &World) -> MapSketch {
    let mut sketch = MapSketch::from_tag_map(&world.tag_map());
    sketch.walls = vec![world.walls().iter().map(|p| (p.x, p.y)).collect()];
    sketch.obstacles = world
        .obstacles()
        .iter()
        .map(|o| o.iter().map(|p| (p.x, p.y)).collect())
        .collect();
    sketch
}

/// The traces of a run log, in drawing order, with their file names.
pub fn traces(log: &RunLog) -> Vec<(String, Trace<'_>)> {
    let mut out = vec![(
        "odometry".to_string(),
        Trace {
            label: "odometry".into(),
            color: colors::ODOMETRY,
            style: TraceStyle::Line,
            poses: Cow::Borrowed(&log.odometry),
        },
    )];
    let style = [
        (colors::THESIS_TAG, colors::THESIS_EKF),
        (colors::TAGNAV_TAG, colors::TAGNAV_EKF),
    ];
    for ((name, m), (c_tag, _)) in METHODS.iter().zip(&log.methods).zip(style) {
        out.push((
            format!("{name}_tag_only"),
            Trace {
                label: format!("{name} tag-only"),
                color: c_tag,
                style: TraceStyle::Dots,
                poses: Cow::Borrowed(&m.tag_only),
            },
        ));
    }
    for ((name, m), (_, c_ekf)) in METHODS.iter().zip(&log.methods).zip(style) {
        out.push((
            format!("{name}_ekf"),
            Trace {
                label: format!("{name} ekf"),
                color: c_ekf,
                style: TraceStyle::Line,
                poses: Cow::Borrowed(&m.ekf),
            },
        ));
    }
    out
}

/// Writes a run's files into `dir` (created if needed), each through a temporary file:
/// `ground_truth.tum`, `odometry.tum`, `<method>_tag_only.tum`, `<method>_ekf.tum`,
/// `metrics.json`, and the plots (`xy`, `pose_time`, `error_time` as PNG and SVG).
/// Returns the files written.
pub fn write_outputs(
    dir: &Path,
    title: &str,
    truth: &Series,
    log: &RunLog,
    metrics: &Metrics,
    map: Option<MapSketch>,
) -> Result<Vec<PathBuf>, ScenarioError> {
    tagnav_io::create_dir(dir)?;
    // The figures were read from the log: a failed read of a spilled series stops here.
    let check = |log: &RunLog, truth: &Series| {
        log.check()
            .and_then(|()| truth.check())
            .map_err(|source| tagnav_io::IoError::Read {
                file: dir.to_path_buf(),
                source,
            })
    };
    check(log, truth)?;
    let mut written = Vec::new();
    let gt = dir.join("ground_truth.tum");
    // Row by row: a long run's trajectories are not copied whole to be written.
    tagnav_io::write_tum_stream(&gt, truth.iter())?;
    written.push(gt);
    let traces = traces(log);
    for (name, t) in &traces {
        let p = dir.join(format!("{name}.tum"));
        tagnav_io::write_tum_stream(&p, t.poses.iter())?;
        written.push(p);
    }
    let mpath = dir.join("metrics.json");
    let json = metrics
        .to_json()
        .map_err(|e| ScenarioError::Invalid(format!("metrics.json: {e}")))?;
    tagnav_io::write_atomic(&mpath, format!("{json}\n").as_bytes())?;
    written.push(mpath);
    let run = RunPlot {
        title: title.to_string(),
        truth: Cow::Borrowed(truth),
        traces: traces.into_iter().map(|(_, t)| t).collect(),
        map,
    };
    written.extend(plots::write_run_plots(&run, dir)?);
    check(log, truth)?;
    Ok(written)
}

/// Writes a simulated run's files (see [`write_outputs`]).
pub fn write_sim_outputs(run: &SimRun, dir: &Path) -> Result<Vec<PathBuf>, ScenarioError> {
    let mut title = format!(
        "{}, {}, seed {}, {} camera",
        run.metrics.world, run.spec.driver, run.spec.seed, run.metrics.camera
    );
    if !run.metrics.faults.is_empty() {
        title.push_str(&format!(", fault {}", run.metrics.faults.join("+")));
    }
    write_outputs(
        dir,
        &title,
        &run.log.truth,
        &run.log,
        &run.metrics,
        Some(map_sketch(&run.world)),
    )
}

/// The run's figures as the table `tagnav sim` prints (cm, deg), then the calibration the
/// filters estimated (with its 2-sigma and, simulated, the truth).
pub fn metrics_table(m: &Metrics) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<18} {:>6} {:>9} {:>9} {:>10} {:>9} {:>9} {:>12} {:>9}\n",
        "estimate",
        "n",
        "rmse_x",
        "rmse_y",
        "rmse_pos",
        "rmse_yaw",
        "mae_x",
        "mae_xy_mean",
        "max_pos"
    ));
    s.push_str(&format!(
        "{:<18} {:>6} {:>9} {:>9} {:>10} {:>9} {:>9} {:>12} {:>9}\n",
        "", "", "(cm)", "(cm)", "(cm)", "(deg)", "(cm)", "(cm)", "(cm)"
    ));
    let mut row = |name: &str, e: &Option<PlanarMetrics>| match e {
        Some(e) => s.push_str(&format!(
            "{:<18} {:>6} {:>9.2} {:>9.2} {:>10.2} {:>9.2} {:>9.2} {:>12.2} {:>9.2}\n",
            name,
            e.n,
            100.0 * e.rmse_x_m,
            100.0 * e.rmse_y_m,
            100.0 * e.rmse_pos_m,
            e.rmse_yaw_deg,
            100.0 * e.mae_x_m,
            100.0 * e.mae_xy_mean_m,
            100.0 * e.max_pos_m
        )),
        None => s.push_str(&format!("{name:<18} {:>6}  (no estimate)\n", 0)),
    };
    for name in METHODS {
        if let Some(mm) = m.methods.get(name) {
            row(&format!("{name} tag-only"), &mm.tag_only);
            row(&format!("{name} ekf"), &mm.ekf);
        }
    }
    row("odometry", &m.odometry);
    s.push_str(&crate::calibration::calibration_table(&m.calibration));
    s
}
