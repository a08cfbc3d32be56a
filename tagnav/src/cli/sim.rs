//! `tagnav sim`: a simulated run through renderer, detector, both localizers and filters;
//! trajectories, metrics and plots written to `--out`.

use anyhow::Context;
use std::cell::RefCell;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::bags::{ResultsBag, ResultsBagConfig, SensorBag, RESULTS_BAG};
use tagnav::pipeline::{RunObserver, TickView};
use tagnav::scenarios::{metrics_table, run_sim_on, write_sim_outputs, SimSetup, SimSpec};
use tagnav_core::{Odometry, OdometryReading, Trajectory};
use tagnav_io::RecordingWriter;
use tagnav_sim::{CameraKind, Fault, SimTick};

use super::out::{out, outln};

/// Longest simulated run by default (s): an hour. The run's log streams to the output
/// folder (about 22 kB per simulated second with the rendered camera), so an hour is about
/// 80 MB of disk while it runs; `TAGNAV_MAX_SIM_SECONDS` raises it.
pub const MAX_SIM_SECONDS: f64 = 3600.0;
/// Environment variable that raises [`MAX_SIM_SECONDS`].
pub const MAX_SIM_SECONDS_ENV: &str = "TAGNAV_MAX_SIM_SECONDS";
/// Shortest simulated run (s): one camera frame at 10 Hz.
const MIN_SIM_SECONDS: f64 = 0.1;

/// The parser of `--duration`: [`MIN_SIM_SECONDS`] to the bound in force.
fn duration_parser() -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    super::values::f64_in(
        MIN_SIM_SECONDS,
        super::values::bound_from_env(MAX_SIM_SECONDS_ENV, MAX_SIM_SECONDS),
        " s (the upper bound is $TAGNAV_MAX_SIM_SECONDS, default 3600: set it to run longer)",
    )
}

/// Simulated seconds of a run without `--duration` (a walk-through: its whole route).
pub const DEFAULT_SIM_SECONDS: f64 = 60.0;

/// Arguments of `tagnav sim`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:
  tagnav sim --world large-arena --driver tour --duration 120 --out out/sim
  tagnav sim --world small-arena --camera geometric --export-bag out/run.mcap
  tagnav sim --world small-arena --errors thesis-lab --seed 2 --out out/lab
  tagnav sim --world large-arena --driver tour --errors-file examples/errors/home-made.yaml
  tagnav sim --world small-arena --camera geometric --errors home-made --refine-map --out out/refined
  tagnav sim --world hall --walkthrough handheld --export-walkthrough out/walk
  tagnav sim --world hall --driver tour --camera geometric --map-from-walkthrough planar --out out/built
  tagnav sim --ros --world small-arena --duration 600 --out out/live   # then: tagnav ros --map out/live/map.yaml
  tagnav map --detections out/walk/detections.jsonl --cameras out/walk/camchain.yaml \\
             --odom out/walk/odom.tum --anchor out/walk/anchor.yaml --out out/walk/map.yaml \\
             --compare out/walk/truth.yaml

--errors makes the simulated world differ from what the robot is told, as a real one does:
the tags are not where the map says, the camera calibration and mount are a little off,
the camera's clock lags the odometry's and drops or delays frames, the wheels are not the
size of the data sheet and slip, the floor is not flat. ideal (the default) has none of it;
thesis-lab models the thesis's lab (Vicon survey, D435 factory calibration, TurtleBot 2);
home-made a tape-measured map and a printed-checkerboard calibration. --errors-file takes a
YAML of the same parameters (examples/errors/*.yaml, docs in ARCHITECTURE.md). Ground truth
stays exact; the \"errors\" section of metrics.json gives the true calibration values drawn.

--refine-map refines the tag map while localizing (tagnav method): every 10 s of data the
mapper of `tagnav map` re-solves the map from the run's detections and odometry so far, the
given map as the prior, and the localizer goes on with the refined map; tags more than 3
prior sigmas off are flagged as moved (console and metrics.json \"map_refinement\", with the
given and refined maps' tag errors against the true tags). Design and cost: ARCHITECTURE.md.

A walk-through (--walkthrough handheld|planar) drives the route of --driver (default tour)
once: hand-held, a person at head height with two fisheye cameras and 6-DoF VIO odometry;
planar, the world's robot with its camera. It writes what `tagnav map` takes (detections,
Kalibr camchain, TUM odometry, the true map and trajectory, an anchor) and no run outputs.
Its detections come from the geometric camera unless --camera rendered.

With --ros the simulator runs in real time as a ROS 2 robot: it publishes its camera
(Image, CameraInfo), odometry (Odometry, JointState, tf odom -> base_link), the camera
mount (tf_static), the true pose (ground_truth, PoseStamped in map) and /clock (sim time),
and takes geometry_msgs/Twist on cmd_vel: the first command takes over from --driver, each
one drives for 0.5 s. Steer it with: ros2 run teleop_twist_keyboard teleop_twist_keyboard")]
pub struct Args {
    /// World: a built-in name (small-arena, large-arena, obstacle-course, hall) or a world file.
    #[arg(long, default_value = "small-arena")]
    pub world: String,
    /// Driver: circle, tour, waypoints (parameters after a colon, e.g. circle:0.5,0.2);
    /// default circle, tour for a walk-through.
    #[arg(long)]
    pub driver: Option<String>,
    /// Simulated seconds (default 60, a walk-through's whole route; at most $TAGNAV_MAX_SIM_SECONDS, default 3600).
    #[arg(long, allow_negative_numbers = true, value_parser = duration_parser())]
    pub duration: Option<f64>,
    /// Seed of every random source.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "out/sim")]
    pub out: PathBuf,
    /// Fault to switch on (repeatable): moved-tag, false-tags, camera-dropout, wheel-slip, kidnap, blur.
    #[arg(long = "fault")]
    pub faults: Vec<String>,
    /// Error profile of the simulated world: ideal (none), thesis-lab, home-made.
    #[arg(long, default_value = "ideal", value_parser = tagnav_sim::errors::PROFILE_NAMES, conflicts_with = "errors_file")]
    pub errors: String,
    /// Error profile from a YAML file (the fields of examples/errors/thesis-lab.yaml; missing ones zero).
    #[arg(long)]
    pub errors_file: Option<PathBuf>,
    /// Camera: rendered (images through the detector) or geometric (projected corners);
    /// default rendered, geometric for a walk-through.
    #[arg(long)]
    pub camera: Option<String>,
    /// Print metrics.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write the run as a recording for `tagnav localize` (images, times.csv, odom.csv, gt.tum, map/camera/robot YAML).
    #[arg(long)]
    pub export_recording: Option<PathBuf>,
    /// Also write the raw sensor streams as a ROS 2 bag (MCAP: images, or detections with the geometric camera; camera_info, joint states, odometry, tf, laser, ground truth), with the map and robot YAML beside it (NAME.map.yaml, NAME.robot.yaml).
    #[arg(long)]
    pub export_bag: Option<PathBuf>,
    /// A walk-through for `tagnav map` instead of a run: handheld[:SPEED,HEIGHT,RATE] (two
    /// fisheyes at head height, 6-DoF VIO odometry; default 1 m/s, 1.6 m, 20 Hz) or
    /// planar[:RATE] (the world's robot, its camera at 10 Hz); needs --export-walkthrough.
    #[arg(long, requires = "export_walkthrough")]
    pub walkthrough: Option<String>,
    /// The walk-through's folder: detections.jsonl, camchain.yaml, odom.tum, truth.yaml,
    /// truth.tum, anchor.yaml.
    #[arg(long, requires = "walkthrough")]
    pub export_walkthrough: Option<PathBuf>,
    /// Localize on a map built from a first drive instead of the world's tags: a
    /// walk-through (planar or handheld, along --driver's route, else the world's tour; seed
    /// --seed + 1000) mapped by `tagnav map`'s mapper
    /// (OUT/built_map.yaml and its plot); the run is then repeated on the true map
    /// (OUT/true-map/) and both are printed.
    #[arg(long, conflicts_with = "walkthrough", value_parser = ["planar", "handheld"])]
    pub map_from_walkthrough: Option<String>,
    /// Refine the tag map while localizing (tagnav method): every 10 s of data the map is
    /// re-solved from the run's detections and odometry so far, the given map as the prior
    /// (2 cm, 3 degrees: a tape-measured survey; a tag's own position_sigma where the map
    /// gives one), and the localizer goes on with it; tags whose views put them more than 3
    /// prior sigmas from the map are flagged as moved. metrics.json "map_refinement" has
    /// the given and refined maps' tag errors against the true tags.
    #[arg(long, conflicts_with = "walkthrough")]
    #[cfg_attr(feature = "ros", arg(conflicts_with = "ros"))]
    pub refine_map: bool,
    /// With --refine-map: the survey's position sigma (m) of tags whose map gives no
    /// position_sigma (default 0.02, a tape measure).
    #[arg(long, requires = "refine_map", allow_negative_numbers = true)]
    pub survey_sigma: Option<f64>,
    /// With --refine-map: the survey's orientation sigma (degrees, default 3: stuck by eye).
    #[arg(long, requires = "refine_map", allow_negative_numbers = true)]
    pub survey_angle_sigma: Option<f64>,
    /// Camera frames in the results bag (OUT/tagnav.mcap): auto (runs up to 10 s), on, off.
    #[arg(long, default_value = "auto", value_parser = ["auto", "on", "off"])]
    pub bag_images: String,
    /// Run live on ROS 2 instead (real time): publish the sensors on the topics `tagnav ros`
    /// reads (camera/image_raw, camera/camera_info, odom, joint_states, tf, tf_static,
    /// ground_truth, /clock) and drive by cmd_vel once one comes; writes only OUT/map.yaml
    /// and OUT/robot.yaml.
    #[cfg(feature = "ros")]
    #[arg(long, conflicts_with_all = ["walkthrough", "map_from_walkthrough", "export_bag", "export_recording"])]
    pub ros: bool,
    /// With --ros: the DDS domain (ROS_DOMAIN_ID), 0..=232.
    #[cfg(feature = "ros")]
    #[arg(long, default_value_t = 0, requires = "ros", value_parser = clap::value_parser!(u16).range(0..=232))]
    pub domain: u16,
    /// With --ros: the namespace of every topic but /clock.
    #[cfg(feature = "ros")]
    #[arg(long, default_value = "", requires = "ros")]
    pub namespace: String,
    /// With --ros: use only this network interface (its address; repeatable), e.g. 127.0.0.1.
    #[cfg(feature = "ros")]
    #[arg(long, requires = "ros")]
    pub interface: Vec<std::net::IpAddr>,
    /// With --ros: the velocity commands' topic (geometry_msgs/Twist).
    #[cfg(feature = "ros")]
    #[arg(long, default_value = "cmd_vel", requires = "ros")]
    pub cmd_vel_topic: String,
    /// With --ros: the ROS 2 distribution whose ros_discovery_info layout to announce the node (tagnav_sim) in.
    #[cfg(feature = "ros")]
    #[arg(long, default_value = "jazzy", value_parser = ["jazzy", "humble"], requires = "ros")]
    pub ros_distro: String,
}

/// `tagnav sim --ros` (see `tagnav::ros::sim`).
#[cfg(feature = "ros")]
fn run_ros(args: &Args) -> anyhow::Result<ExitCode> {
    let mut spec = spec_of(args)?;
    spec.spill_dir = None;
    tagnav_io::create_dir(&args.out)?;
    let config = tagnav::ros::sim::SimRosConfig {
        node: tagnav_ros::NodeConfig {
            domain: args.domain,
            namespace: args.namespace.clone(),
            interfaces: args.interface.clone(),
        },
        cmd_vel: args.cmd_vel_topic.clone(),
        speed: 1.0,
        distro: super::ros::distro(&args.ros_distro),
    };
    let (map, robot) = (args.out.join("map.yaml"), args.out.join("robot.yaml"));
    let summary = tagnav::ros::sim::run(&spec, &config, |setup| {
        tagnav_io::write_atomic(
            &map,
            tagnav_io::tag_map_yaml(&setup.world.tag_map()).as_bytes(),
        )?;
        tagnav_io::write_atomic(&robot, tagnav_io::robot_yaml(setup.robot).as_bytes())?;
        eprintln!(
            "tagnav sim --ros: localize it with: tagnav ros --map {} --domain {}{}",
            map.display(),
            args.domain,
            if args.namespace.is_empty() {
                String::new()
            } else {
                format!(" --namespace {}", args.namespace)
            }
        );
        Ok(())
    })?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&summary)?)?;
    } else {
        outln!(
            "{:.1} s simulated: {} steps, {} frames published; {} cmd_vel received ({} steps driven by them); the robot ends at x {:.3} m, y {:.3} m, yaw {:.1} deg",
            summary.simulated_s,
            summary.steps,
            summary.frames,
            summary.cmd_vel_received,
            summary.cmd_vel_steps,
            summary.final_truth[0],
            summary.final_truth[1],
            summary.final_truth[2].to_degrees()
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Simulated seconds up to which `--bag-images auto` puts the frames in the results bag.
const AUTO_BAG_IMAGES_MAX_S: f64 = 10.0;

/// The bags a run writes as it goes.
#[derive(Default)]
struct Bags {
    results: Option<ResultsBag>,
    sensors: Option<SensorBag>,
}

impl Bags {
    /// Starts the results bag (and the sensor bag, when asked) once the setup is known.
    fn start(
        &mut self,
        args: &Args,
        spec: &SimSpec,
        setup: &SimSetup<'_>,
    ) -> Result<(), tagnav_io::IoError> {
        let images = match args.bag_images.as_str() {
            "on" => true,
            "off" => false,
            _ => spec.duration_s <= AUTO_BAG_IMAGES_MAX_S,
        };
        self.results = Some(ResultsBag::create(
            &args.out.join(RESULTS_BAG),
            &setup.world.tag_map(),
            setup.camera,
            setup.robot,
            ResultsBagConfig { images },
        )?);
        if let Some(path) = &args.export_bag {
            self.sensors = Some(SensorBag::create(path, setup.camera, setup.robot)?);
        }
        Ok(())
    }

    /// One tick into both bags.
    fn tick(&mut self, view: &TickView<'_>) -> Result<(), tagnav_io::IoError> {
        let tick = view.tick;
        if let Some(b) = self.results.as_mut() {
            if let (Some(result), Some(frame)) = (view.frame, &tick.frame) {
                b.frame(frame.image.as_ref(), result)?;
                b.truth(frame.true_time, &frame.truth)?;
            }
            b.step(tick.time, view.estimator)?;
            b.truth(tick.time, &tick.truth)?;
            if let Some(scan) = &tick.scan {
                b.scan(scan)?;
            }
        }
        if let Some(s) = self.sensors.as_mut() {
            s.tick(tick)?;
        }
        Ok(())
    }
}

/// The map and robot files beside an exported bag: `run.mcap` -> `run.map.yaml`, `run.robot.yaml`.
fn beside_bag(bag: &std::path::Path, what: &str) -> PathBuf {
    let stem = bag
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "run".into());
    bag.with_file_name(format!("{stem}.{what}.yaml"))
}

/// Parses the spec of a sim command line.
pub fn spec_of(args: &Args) -> anyhow::Result<SimSpec> {
    let faults = args
        .faults
        .iter()
        .map(|f| f.parse::<Fault>().map_err(anyhow::Error::from))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let camera: CameraKind = args.camera.as_deref().unwrap_or("rendered").parse()?;
    let errors = errors_of(&args.errors, args.errors_file.as_deref())?;
    Ok(SimSpec {
        world: args.world.clone(),
        driver: args.driver.clone().unwrap_or_else(|| "circle".into()),
        duration_s: args.duration.unwrap_or(DEFAULT_SIM_SECONDS),
        seed: args.seed,
        faults,
        camera,
        errors,
        // The run's log streams into the output folder as it goes (removed at the end).
        spill_dir: Some(args.out.clone()),
        refine_map: refiner_config(args.refine_map, args.survey_sigma, args.survey_angle_sigma)?,
    })
}

/// The map refiner's settings of `--refine-map [--survey-sigma M] [--survey-angle-sigma
/// DEG]`, checked; `None` without `--refine-map`.
pub fn refiner_config(
    refine_map: bool,
    survey_sigma: Option<f64>,
    survey_angle_sigma: Option<f64>,
) -> anyhow::Result<Option<tagnav_mapping::RefinerConfig>> {
    if !refine_map {
        return Ok(None);
    }
    let d = tagnav_mapping::RefinerConfig::default();
    let config = tagnav_mapping::RefinerConfig {
        prior_position_sigma: survey_sigma.unwrap_or(d.prior_position_sigma),
        prior_angle_sigma: survey_angle_sigma.map_or(d.prior_angle_sigma, f64::to_radians),
        ..d
    };
    config
        .validate()
        .map_err(|e| anyhow::anyhow!("--survey-sigma / --survey-angle-sigma: {e}"))?;
    Ok(Some(config))
}

/// The error profile of `--errors NAME` or `--errors-file FILE`, with its name.
pub fn errors_of(
    name: &str,
    file: Option<&std::path::Path>,
) -> anyhow::Result<(String, tagnav_sim::ErrorProfile)> {
    match file {
        Some(path) => {
            let text = tagnav_io::read_text(path, tagnav_io::TextKind::Config)?;
            let profile = tagnav_sim::ErrorProfile::from_yaml(&text, &path.display().to_string())?;
            Ok((path.display().to_string(), profile))
        }
        None => Ok((name.to_string(), tagnav_sim::ErrorProfile::by_name(name)?)),
    }
}

/// A progress bar on a terminal, nothing otherwise.
pub fn progress_bar(total_s: f64, what: &str) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new((total_s * 10.0).round() as u64);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {msg} sim s ({elapsed} wall)")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(what.to_string());
    Some(bar)
}

/// Starts `--export-recording`: needs the rendered camera (images).
fn start_recording(dir: &std::path::Path, spec: &SimSpec) -> anyhow::Result<RecordingWriter> {
    if spec.camera != CameraKind::Rendered {
        anyhow::bail!("--export-recording needs the rendered camera (images)");
    }
    let mut writer = RecordingWriter::new(dir)?;
    // The encoders' reading at time 0, as the simulator's first baseline.
    writer.odometry(Odometry {
        stamp: 0.0,
        reading: OdometryReading::Ticks { left: 0, right: 0 },
    });
    Ok(writer)
}

/// Records one step: odometry, and the frame's image if there is one (stamped at the
/// exposure, arrived at the tick).
fn record(writer: &mut RecordingWriter, tick: &SimTick) -> Result<(), tagnav_io::IoError> {
    writer.odometry(tick.odometry);
    if let Some(frame) = &tick.frame {
        if let Some(img) = &frame.image {
            writer.frame(frame.stamp, tick.time, img)?;
        }
    }
    Ok(())
}

/// Says so when the driver ended the run before `--duration` (a tour is driven once).
pub fn warn_if_ended_early(spec: &SimSpec, simulated_s: f64) {
    // One tick of slack: the run stops on a tick, not at the exact second.
    const SLACK_S: f64 = 0.05;
    if simulated_s + SLACK_S < spec.duration_s {
        eprintln!(
            "warning: the {} driver finished after {simulated_s:.1} s of the {} s asked for (--duration): \
             the run ends with it (a tour is driven once, waypoints are visited once)",
            spec.driver, spec.duration_s
        );
    }
}

/// Runs `tagnav sim`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if args.walkthrough.is_some() {
        return super::walkthrough::run(&args);
    }
    #[cfg(feature = "ros")]
    if args.ros {
        return run_ros(&args);
    }
    let spec = spec_of(&args)?;
    // Held to the end: a second run into the same folder fails at once.
    let _lock = tagnav_io::lock_folder(&args.out)?;
    let built = match &args.map_from_walkthrough {
        Some(kind) => Some(super::walkthrough::map_from_walkthrough(&args, kind)?),
        None => None,
    };
    let bar = progress_bar(spec.duration_s, &format!("{} {}", spec.world, spec.driver));
    let mut recorder = match &args.export_recording {
        Some(dir) => Some(start_recording(dir, &spec)?),
        None => None,
    };
    let bags = RefCell::new(Bags::default());
    let run = run_sim_on(
        &spec,
        built.clone(),
        |setup| Ok(bags.borrow_mut().start(&args, &spec, setup)?),
        |view| {
            let tick = view.tick;
            bags.borrow_mut().tick(view)?;
            if let Some(b) = &bar {
                b.set_position((tick.time * 10.0).round() as u64);
                b.set_message(format!("{:.1}/{:.0}", tick.time, spec.duration_s));
            }
            if let Some(r) = recorder.as_mut() {
                record(r, tick)?;
            }
            Ok(())
        },
    )?;
    let bags = bags.into_inner();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(note) = run.log.spill_note() {
        eprintln!("warning: {note}");
    }
    let mut files = write_sim_outputs(&run, &args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(b) = bags.results {
        files.push(b.finish()?);
    }
    if let (Some(b), Some(path)) = (bags.sensors, &args.export_bag) {
        b.finish()?;
        tagnav_io::write_atomic(
            &beside_bag(path, "map"),
            tagnav_io::tag_map_yaml(&run.world.tag_map()).as_bytes(),
        )?;
        tagnav_io::write_atomic(
            &beside_bag(path, "robot"),
            tagnav_io::robot_yaml(&run.robot).as_bytes(),
        )?;
    }
    if let Some(r) = recorder {
        let truth = Trajectory::from_pairs(&run.log.truth.to_vec());
        r.finish(&run.world.tag_map(), &run.camera, &run.robot, &truth)?;
    }
    warn_if_ended_early(&spec, run.metrics.duration_s);
    if built.is_some() {
        return compare_with_true_map(&spec, &run, &args);
    }
    if args.json {
        outln!("{}", run.metrics.to_json()?)?;
    } else {
        let m = &run.metrics;
        outln!(
            "{} / {} / seed {} / {} camera: {:.1} s simulated in {:.1} s, {} frames, {} with tags",
            m.world,
            m.driver,
            m.seed,
            m.camera,
            m.duration_s,
            m.wall_s,
            m.frames,
            m.frames_with_tags
        )?;
        if let Some(e) = &m.errors {
            outln!("{e}")?;
        }
        out!("{}", metrics_table(m))?;
        for (name, r) in &m.map_refinement {
            outln!("{name:>7} {r}")?;
        }
        outln!(
            "wall time: sim (physics + rendering) {:.1} s, detection {:.1} s, localizers + filters {:.2} s",
            m.timing.sim_s, m.timing.detect_s, m.timing.estimate_s
        )?;
        for name in tagnav::pipeline::METHODS {
            let Some(r) = m.robustness.get(name) else {
                continue;
            };
            outln!(
                "{name:>7} ekf: first fix {}, worst {}, longest > {:.0} cm off {:.1} s, gate rejected {}, recoveries {}",
                r.first_fix_s.map_or("never".to_string(), |t| format!("{t:.2} s")),
                r.max_error_m.map_or("-".to_string(), |e| format!("{:.1} cm", 100.0 * e)),
                100.0 * tagnav::scenarios::OFF_THRESHOLD_M,
                r.longest_off_s,
                r.rejected,
                r.reinitialized
            )?;
        }
        outln!("wrote {} files to {}", files.len(), args.out.display())?;
        if let Some(dir) = &args.export_recording {
            outln!("recording in {}", dir.display())?;
        }
        if let Some(bag) = &args.export_bag {
            outln!(
                "bag {} (with {} and {}): tagnav localize --bag {} --map {} --robot {}",
                bag.display(),
                beside_bag(bag, "map").display(),
                beside_bag(bag, "robot").display(),
                bag.display(),
                beside_bag(bag, "map").display(),
                beside_bag(bag, "robot").display()
            )?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `--map-from-walkthrough`: the same run on the world's true map (in `OUT/true-map/`),
/// then both tables and the ratio of tagnav's EKF position RMSE.
fn compare_with_true_map(
    spec: &SimSpec,
    built: &tagnav::scenarios::SimRun,
    args: &Args,
) -> anyhow::Result<ExitCode> {
    let dir = args.out.join("true-map");
    let true_spec = SimSpec {
        spill_dir: Some(dir.clone()),
        ..spec.clone()
    };
    let bar = progress_bar(spec.duration_s, "same run on the true map");
    let truth = run_sim_on(
        &true_spec,
        None,
        |_| Ok(()),
        |view| {
            if let Some(b) = &bar {
                b.set_position((view.tick.time * 10.0).round() as u64);
            }
            Ok(())
        },
    )?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    write_sim_outputs(&truth, &dir).with_context(|| format!("writing {}", dir.display()))?;
    outln!(
        "on the built map ({}):",
        args.out.join("built_map.yaml").display()
    )?;
    out!("{}", metrics_table(&built.metrics))?;
    outln!("on the true map ({}):", dir.display())?;
    out!("{}", metrics_table(&truth.metrics))?;
    let rmse = |m: &tagnav::scenarios::Metrics| {
        m.methods
            .get("tagnav")
            .and_then(|x| x.ekf.as_ref())
            .map(|e| e.rmse_pos_m)
    };
    if let (Some(b), Some(t)) = (rmse(&built.metrics), rmse(&truth.metrics)) {
        outln!(
            "tagnav ekf position RMSE: {:.2} cm on the built map, {:.2} cm on the true map ({:.2}x)",
            100.0 * b,
            100.0 * t,
            b / t.max(1e-12)
        )?;
    }
    Ok(ExitCode::SUCCESS)
}
