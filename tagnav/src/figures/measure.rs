//! The measurements behind each row of the figures table (see the parent module).

use super::fixtures::{cluttered_scan, tag_frame, CircleFeed, ODOMETRY_DT_S};
use super::reference::{self, FrameTimes};
use super::timing::{seconds_per_call, Summary};
use super::{range, FiguresConfig, FiguresError, Row, Table};
use crate::scenarios::{run_sim, SimSpec};
use nalgebra::Point2;
use std::path::PathBuf;
use std::time::Instant;
use tagnav_core::{
    CameraModel, GrayImage, PoseMeasurement, RobotConfig, Se2, TagFamilyKind, VelocityCommand,
};
use tagnav_estimation::ekf::{Ekf, EkfConfig};
use tagnav_estimation::localizer::{Localizer, LocalizerConfig, LocalizerMethod};
use tagnav_estimation::tag_pose::estimate_tag_pose;
use tagnav_planning::shape::scan_points;
use tagnav_planning::{Dwa, DwaConfig};
use tagnav_sim::render::Renderer;
use tagnav_sim::{driver_by_name, CameraSensor, SimConfig, Simulator, World};
use tagnav_vision::{Detector, DetectorConfig};

/// How long each measurement runs.
struct Sizes {
    /// Rendered frames the detectors are timed on.
    frames: usize,
    /// Timed detector runs per frame.
    detect_repeats: usize,
    /// Samples of the sub-second timings.
    samples: usize,
    /// Simulated seconds of the one-thread render+detect loop, and its runs.
    pipeline_s: f64,
    pipeline_runs: usize,
    /// Simulated seconds of the `tagnav sim` run, and its runs.
    sim_s: f64,
    sim_runs: usize,
    /// Calls per sample of the microsecond timings (localizer, EKF, DWA).
    batch_localize: usize,
    batch_ekf: usize,
    batch_dwa: usize,
    /// Accuracy runs: small-arena and large-arena seconds, seeds.
    accuracy_s: (f64, f64),
    seeds: u64,
}

impl Sizes {
    fn of(quick: bool) -> Sizes {
        if quick {
            Sizes {
                frames: 6,
                detect_repeats: 3,
                samples: 3,
                pipeline_s: 0.5,
                pipeline_runs: 1,
                sim_s: 0.5,
                sim_runs: 1,
                batch_localize: 2,
                batch_ekf: 20,
                batch_dwa: 2,
                accuracy_s: (2.0, 8.0),
                seeds: 1,
            }
        } else {
            Sizes {
                frames: 120,
                detect_repeats: 11,
                samples: 21,
                pipeline_s: 30.0,
                pipeline_runs: 3,
                sim_s: 60.0,
                sim_runs: 3,
                batch_localize: 20,
                batch_ekf: 1000,
                batch_dwa: 20,
                accuracy_s: (60.0, 120.0),
                seeds: 5,
            }
        }
    }
}

/// Every row, in table order.
pub(super) fn all(
    config: &FiguresConfig,
    table: &mut Table,
    progress: &mut dyn FnMut(&str),
) -> Result<(), FiguresError> {
    let sizes = Sizes::of(config.quick);
    if let Some(world) = &config.accuracy_world {
        let rows = accuracy_rows(&sizes, Some(world), &mut table.notes, progress)?;
        table.rows.extend(rows);
        return Ok(());
    }
    // Looked for first, so that a wrong `--apriltag-ref` fails before minutes of work.
    let tool = reference::locate(config.apriltag_ref.as_deref())?;
    progress(&format!("rendering {} small-arena frames", sizes.frames));
    let frames = small_arena_frames(sizes.frames)?;
    progress("timing the detector");
    detector_rows(tool.as_deref(), &sizes, &frames, table, progress)?;
    progress("timing the renderer");
    table.rows.extend(render_rows(&sizes)?);
    progress("timing the one-thread render+detect loop");
    table.rows.push(pipeline_row(&sizes)?);
    progress("timing a tagnav sim run");
    table.rows.push(sim_row(&sizes)?);
    progress("timing the localizers, the EKF and DWA");
    table.rows.extend(estimator_rows(&sizes)?);
    table.rows.push(dwa_row(&sizes)?);
    if config.accuracy {
        let rows = accuracy_rows(&sizes, None, &mut table.notes, progress)?;
        table.rows.extend(rows);
    }
    Ok(())
}

/// The first `n` rendered frames of a small-arena circle, seed 1 (30 Hz).
fn small_arena_frames(n: usize) -> Result<Vec<GrayImage>, FiguresError> {
    let world = World::builtin("small-arena")?;
    let mut driver = driver_by_name("circle", &world, 1)?;
    let mut sim = Simulator::new(world, SimConfig::default())?;
    let mut frames = Vec::with_capacity(n);
    while frames.len() < n {
        let command = driver.command(sim.time(), &sim.truth());
        if let Some(image) = sim.step(command)?.frame.and_then(|f| f.image) {
            frames.push(image);
        }
    }
    Ok(frames)
}

/// The one-thread tag36h11 detector at AprilTag 3's defaults (decimate 2).
fn one_thread_detector() -> Result<Detector, FiguresError> {
    Ok(Detector::new(DetectorConfig {
        families: vec![TagFamilyKind::Tag36h11],
        threads: 1,
        ..DetectorConfig::default()
    })?)
}

/// Times the detector on each frame (`repeats` runs after one untimed one).
fn time_detector(frames: &[GrayImage], repeats: usize) -> Result<FrameTimes, FiguresError> {
    let mut det = one_thread_detector()?;
    let mut times = FrameTimes::default();
    for f in frames {
        det.detect(f)?;
        let mut ms = Vec::with_capacity(repeats);
        for _ in 0..repeats.max(1) {
            let t = Instant::now();
            det.detect(f)?;
            ms.push(1e3 * t.elapsed().as_secs_f64());
        }
        times.push(&mut ms);
    }
    Ok(times)
}

/// Saves `frames` as PNGs in a fresh temporary folder; returns the folder and the files.
fn save_frames(frames: &[GrayImage]) -> Result<(PathBuf, Vec<PathBuf>), FiguresError> {
    let dir = std::env::temp_dir().join(format!("tagnav-bench-{}", std::process::id()));
    let io = |source| FiguresError::Io {
        path: dir.clone(),
        source,
    };
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(io)?;
    }
    std::fs::create_dir_all(&dir).map_err(io)?;
    let mut files = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let p = dir.join(format!("frame_{i:04}.png"));
        tagnav_io::save_gray_png(f, &p)?;
        files.push(p);
    }
    Ok((dir, files))
}

/// The detector row, and with the reference tool its timing and the ratio.
fn detector_rows(
    tool: Option<&std::path::Path>,
    sizes: &Sizes,
    frames: &[GrayImage],
    table: &mut Table,
    progress: &mut dyn FnMut(&str),
) -> Result<(), FiguresError> {
    const WHAT: &str = "detector";
    let ours = time_detector(frames, sizes.detect_repeats)?
        .per_frame()
        .ok_or(FiguresError::NoFigure {
            what: WHAT,
            why: "no frames",
        })?;
    let r = sizes.detect_repeats;
    let export = format!(
        "`tagnav sim --duration {:.0} --export-recording rec`, then `tagnav detect -t 1 -r {r} --warmup 1 --no-detections rec/images/*.png`",
        (sizes.frames as f64 / 30.0).ceil()
    );
    let theirs = match tool {
        Some(tool) => {
            progress(&format!("timing AprilTag 3 ({})", tool.display()));
            let (dir, files) = save_frames(frames)?;
            let t = reference::time_files(tool, &files, r);
            // The frames are scratch files: a failure to remove them is not worth an error.
            let _ = std::fs::remove_dir_all(&dir);
            t?.per_frame()
        }
        None => None,
    };
    let what = format!(
        "detector, ms per rendered small-arena frame (640x480, tag36h11, decimate 2, 1 thread; mean of {} frames' medians of {r} runs); reference: AprilTag 3",
        frames.len()
    );
    let command = match theirs {
        Some(_) => format!(
            "{export}; `apriltag_ref -t 1 -r {r} --warmup 1 --no-detections rec/images/*.png`"
        ),
        None => export,
    };
    table.rows.push(Row {
        what,
        tagnav: ours.cell("ms", 2),
        reference: theirs.map_or("-".to_string(), |t| t.cell("ms", 2)),
        command: command.clone(),
    });
    match theirs {
        Some(t) => table.rows.push(Row {
            what: "detector speed: AprilTag 3's time / tagnav's (same frames, same run)".into(),
            tagnav: format!("{:.2}x", t.median / ours.median),
            reference: "1x".into(),
            command,
        }),
        None => table.notes.push(format!(
            "AprilTag 3 column empty: the reference tool was not found (`--apriltag-ref PATH`, `{}`, or `{}` beside the repository; build it with `apt-get install -y libapriltag-dev libstb-dev` and `sh {}`).",
            reference::APRILTAG_REF_ENV,
            reference::APRILTAG_REF_RELATIVE,
            "shared/tools/apriltag-ref/build.sh"
        )),
    }
    Ok(())
}

/// Rendering one mid-circle 640x480 small-arena frame with motion blur, one and two
/// threads (the poses of `cargo bench -p tagnav-sim --bench render`).
fn render_rows(sizes: &Sizes) -> Result<Vec<Row>, FiguresError> {
    let world = World::builtin("small-arena")?;
    let camera = CameraModel::d435_640x480();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    // Mid-circle; the exposure sweeps 0.4 rad/s * 16 ms of yaw (about 4 px of streak).
    let mid = Se2::new(1.0, 0.7, 0.0);
    let poses = [-0.008, 0.0, 0.008].map(|dt| {
        Se2::new(mid.x + 0.2 * dt, mid.y, mid.theta + 0.67 * dt).to_se3() * base_from_camera
    });
    let mut rows = Vec::new();
    for threads in [1usize, 2] {
        let sensor = CameraSensor {
            // 1: this thread only; 0: the pool it runs in (here one of two threads).
            threads: if threads == 1 { 1 } else { 0 },
            ..CameraSensor::default()
        };
        let r = Renderer::new(&world, world.tags(), camera, sensor, 1)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let samples = pool.install(|| {
            seconds_per_call(sizes.samples, 1, || {
                r.render(&poses, 1.0, 0.016, 7).map(|_| ())
            })
        })?;
        let t = Summary::of(&samples).ok_or(FiguresError::NoFigure {
            what: "render",
            why: "no samples",
        })?;
        let env = if threads == 1 {
            ""
        } else {
            "RAYON_NUM_THREADS=2 "
        };
        let bench = if threads == 1 { "1_thread" } else { "rayon" };
        rows.push(Row {
            what: format!(
                "render one 640x480 small-arena frame with motion blur, {threads} thread{}",
                if threads == 1 { "" } else { "s" }
            ),
            tagnav: t.scaled(1e3).cell("ms", 2),
            reference: "-".into(),
            command: format!(
                "`{env}cargo bench -p tagnav-sim --bench render -- render_640x480_blur_{bench}`"
            ),
        });
    }
    Ok(rows)
}

/// One run of the one-thread render+detect loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneThreadRun {
    /// Simulated seconds.
    pub sim_s: f64,
    /// Camera frames.
    pub frames: usize,
    /// Tags decoded over all frames.
    pub tags: usize,
    /// Wall seconds in the simulator (physics, rendering, laser, odometry).
    pub render_s: f64,
    /// Wall seconds in the detector.
    pub detect_s: f64,
}

impl OneThreadRun {
    /// Simulated seconds per wall second of simulator + detector.
    pub fn real_time_factor(&self) -> f64 {
        self.sim_s / (self.render_s + self.detect_s)
    }
}

/// A `seconds` small-arena circle (seed 1): the simulator (render, laser, odometry) and the
/// one-thread detector, both on this thread.
pub fn render_and_detect_one_thread(seconds: f64) -> Result<OneThreadRun, FiguresError> {
    let world = World::builtin("small-arena")?;
    let mut driver = driver_by_name("circle", &world, 1)?;
    let mut cfg = SimConfig::default();
    cfg.sensor.threads = 1;
    let mut sim = Simulator::new(world, cfg)?;
    let mut det = one_thread_detector()?;
    let mut run = OneThreadRun {
        sim_s: seconds,
        frames: 0,
        tags: 0,
        render_s: 0.0,
        detect_s: 0.0,
    };
    while sim.time() < seconds {
        let c = driver.command(sim.time(), &sim.truth());
        let t0 = Instant::now();
        let tick = sim.step(c)?;
        run.render_s += t0.elapsed().as_secs_f64();
        if let Some(image) = tick.frame.and_then(|f| f.image) {
            let t1 = Instant::now();
            run.tags += det.detect(&image)?.len();
            run.detect_s += t1.elapsed().as_secs_f64();
            run.frames += 1;
        }
    }
    Ok(run)
}

fn pipeline_row(sizes: &Sizes) -> Result<Row, FiguresError> {
    let mut factors = Vec::new();
    for _ in 0..sizes.pipeline_runs {
        factors.push(render_and_detect_one_thread(sizes.pipeline_s)?.real_time_factor());
    }
    let t = Summary::of(&factors).ok_or(FiguresError::NoFigure {
        what: "render+detect",
        why: "no runs",
    })?;
    Ok(Row {
        what: format!(
            "render+detect on one thread, small-arena circle {} s at 30 Hz, real-time factor (simulated s / wall s)",
            sizes.pipeline_s
        ),
        tagnav: t.cell("x", 2),
        reference: "-".into(),
        command: format!(
            "`TAGNAV_BENCH_SECONDS={} cargo bench -p tagnav --bench pipeline`",
            sizes.pipeline_s
        ),
    })
}

fn sim_row(sizes: &Sizes) -> Result<Row, FiguresError> {
    let mut walls = Vec::new();
    for _ in 0..sizes.sim_runs {
        let t = Instant::now();
        run_sim(&SimSpec::new("small-arena", "circle", sizes.sim_s), |_| {
            Ok(())
        })?;
        walls.push(t.elapsed().as_secs_f64());
    }
    let t = Summary::of(&walls).ok_or(FiguresError::NoFigure {
        what: "sim",
        why: "no runs",
    })?;
    Ok(Row {
        what: format!(
            "`tagnav sim` small-arena circle {} s, rendered camera, wall time (without writing files)",
            sizes.sim_s
        ),
        tagnav: t.cell("s", 2),
        reference: "-".into(),
        command: format!("`tagnav sim --world small-arena --duration {}`", sizes.sim_s),
    })
}

/// Robot pose from a 9-tag frame (tagnav; reference: the thesis's method), one tag's
/// pose, one EKF predict+update.
fn estimator_rows(sizes: &Sizes) -> Result<Vec<Row>, FiguresError> {
    let cam = CameraModel::d435_640x480();
    let (map, dets) = tag_frame(9, 42).ok_or(FiguresError::NoFigure {
        what: "localize",
        why: "no 9-tag frame drawn",
    })?;
    let us = |s: Vec<f64>| {
        Summary::of(&s)
            .map(|t| t.scaled(1e6).cell("us", 1))
            .ok_or(FiguresError::NoFigure {
                what: "estimator",
                why: "no samples",
            })
    };
    let localize = |method| -> Result<String, FiguresError> {
        let loc = Localizer::new(
            map.clone(),
            cam,
            RobotConfig::turtlebot2(),
            LocalizerConfig {
                method,
                pixel_sigma: 0.5,
                ..LocalizerConfig::default()
            },
        )?;
        let s = seconds_per_call(sizes.samples, sizes.batch_localize, || {
            loc.localize(0.0, &dets)
                .map(|_| ())
                .ok_or(FiguresError::NoFigure {
                    what: "localize",
                    why: "no pose from the 9-tag frame",
                })
        })?;
        us(s)
    };
    let mut rows = vec![Row {
        what: "robot pose from one 9-tag frame (tagnav localizer; reference: the thesis's method)"
            .into(),
        tagnav: localize(LocalizerMethod::Tagnav)?,
        reference: localize(LocalizerMethod::Thesis)?,
        command: "`cargo bench -p tagnav --bench estimation -- localize`".into(),
    }];
    let mut i = 0;
    let s = seconds_per_call(sizes.samples, sizes.batch_localize, || {
        i = (i + 1) % dets.len();
        estimate_tag_pose(&dets[i], super::fixtures::TAG_SIZE_M, &cam, 0.5).map(|_| ())
    })?;
    rows.push(Row {
        what: "one tag's 6-DOF pose (both ambiguity branches, refinement, covariance)".into(),
        tagnav: us(s)?,
        reference: "-".into(),
        command: "`cargo bench -p tagnav --bench estimation -- \"tag pose\"`".into(),
    });
    let mut feed = CircleFeed::new(1);
    let mut ekf = Ekf::new(EkfConfig::default(), feed.robot)?;
    for _ in 0..300 {
        let o = feed.odometry();
        ekf.predict(&o)?;
        ekf.update(&feed.measurement(o.stamp + 0.4 * ODOMETRY_DT_S))?;
    }
    let s = seconds_per_call(sizes.samples, sizes.batch_ekf, || {
        let o = feed.odometry();
        let m = feed.measurement(o.stamp + 0.4 * ODOMETRY_DT_S);
        ekf.predict(&o)?;
        ekf.update(&m).map(|_| ())
    })?;
    rows.push(Row {
        what: "EKF: one odometry predict + one pose update (100 Hz, in order; includes making the inputs)"
            .into(),
        tagnav: us(s)?,
        reference: "-".into(),
        command: "`cargo bench -p tagnav --bench estimation -- \"ekf predict + update (in order)\"`".into(),
    });
    Ok(rows)
}

fn dwa_row(sizes: &Sizes) -> Result<Row, FiguresError> {
    let config = DwaConfig::new(
        tagnav_core::MotionLimits::burger(),
        tagnav_core::Footprint::burger(),
    );
    let points = scan_points(&cluttered_scan());
    let mut dwa = Dwa::new(config)?;
    let current = VelocityCommand::new(0.15, 0.3);
    let s = seconds_per_call::<FiguresError>(sizes.samples, sizes.batch_dwa, || {
        std::hint::black_box(dwa.evaluate(current, 0.1, &points, Point2::new(2.0, 1.0)));
        Ok(())
    })?;
    let t = Summary::of(&s).ok_or(FiguresError::NoFigure {
        what: "dwa",
        why: "no samples",
    })?;
    Ok(Row {
        what: "one DWA step, 360-beam cluttered scan".into(),
        tagnav: t.scaled(1e6).cell("us", 1),
        reference: "-".into(),
        command: "`cargo bench -p tagnav --bench dwa -- dwa_evaluate_360_beams`".into(),
    })
}

/// EKF position RMSE (cm), and the tag-only pose's position (cm) and yaw (deg) RMSE, of
/// tagnav (reference: the thesis's method on the same frames), small-arena circle and
/// large-arena tour, mean (min-max) over the seeds.
/// `only`: just this world's rows.
fn accuracy_rows(
    sizes: &Sizes,
    only: Option<&str>,
    notes: &mut Vec<String>,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Row>, FiguresError> {
    let mut rows = Vec::new();
    for (world, driver, seconds) in [
        ("small-arena", "circle", sizes.accuracy_s.0),
        ("large-arena", "tour", sizes.accuracy_s.1),
    ] {
        if only.is_some_and(|w| w != world) {
            continue;
        }
        let (mut ours, mut theirs) = (Vec::new(), Vec::new());
        // tag-only (position cm, yaw deg) per seed: tagnav, thesis
        let (mut ours_tag, mut theirs_tag) = (Vec::new(), Vec::new());
        // tag-only error against range, every frame of every seed: tagnav, thesis
        let mut by_range: [Vec<range::RangeSample>; 2] = [Vec::new(), Vec::new()];
        // tagnav's fixes given the filter's heading (`MethodFrame::heading_aided`)
        let mut by_range_heading: Vec<range::RangeSample> = Vec::new();
        for seed in 1..=sizes.seeds {
            progress(&format!(
                "accuracy: {world} {driver} {seconds} s, seed {seed}"
            ));
            let mut spec = SimSpec::new(world, driver, seconds);
            spec.seed = seed;
            // Each method's fixes beside the true pose at their frame.
            let mut fixes: [Vec<(Se2, PoseMeasurement)>; 2] = [Vec::new(), Vec::new()];
            let mut heading_fixes: Vec<(Se2, PoseMeasurement)> = Vec::new();
            let run = run_sim(&spec, |view| {
                if let (Some(frame), Some(result)) = (&view.tick.frame, view.frame) {
                    for (name, list) in ["tagnav", "thesis"].iter().zip(fixes.iter_mut()) {
                        let k = crate::pipeline::METHODS.iter().position(|m| m == name);
                        let Some(m) = k.and_then(|k| result.methods.get(k)) else {
                            continue;
                        };
                        if let Some(z) = &m.measurement {
                            list.push((frame.truth, z.clone()));
                        }
                        if let (Some(z), true) = (&m.heading_aided, *name == "tagnav") {
                            heading_fixes.push((frame.truth, z.clone()));
                        }
                    }
                }
                Ok(())
            })?;
            let map = run.world.tag_map();
            let to_samples = |list: &[(Se2, PoseMeasurement)]| -> Vec<range::RangeSample> {
                list.iter()
                    .filter_map(|(truth, z)| {
                        range::sample(&map, &run.robot.base_from_camera, truth, z)
                    })
                    .collect()
            };
            for (list, out) in fixes.iter().zip(by_range.iter_mut()) {
                out.extend(to_samples(list));
            }
            by_range_heading.extend(to_samples(&heading_fixes));
            let rmse = |name: &str| {
                run.metrics
                    .methods
                    .get(name)
                    .and_then(|m| m.ekf)
                    .map(|e| 100.0 * e.rmse_pos_m)
                    .ok_or(FiguresError::NoFigure {
                        what: "accuracy",
                        why: "a filter never got a fix",
                    })
            };
            ours.push(rmse("tagnav")?);
            theirs.push(rmse("thesis")?);
            let tag_only = |name: &str| {
                run.metrics
                    .methods
                    .get(name)
                    .and_then(|m| m.tag_only)
                    .map(|e| (100.0 * e.rmse_pos_m, e.rmse_yaw_deg))
                    .ok_or(FiguresError::NoFigure {
                        what: "accuracy",
                        why: "no frame gave a tag-only pose",
                    })
            };
            ours_tag.push(tag_only("tagnav")?);
            theirs_tag.push(tag_only("thesis")?);
        }
        // mean (min-max) over the seeds
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let cell = |v: &[f64], unit: &str| {
            Summary::of(v)
                .map(|s| {
                    Summary {
                        median: mean(v),
                        ..s
                    }
                    .cell(unit, 2)
                })
                .ok_or(FiguresError::NoFigure {
                    what: "accuracy",
                    why: "no runs",
                })
        };
        rows.push(Row {
            what: format!(
                "EKF position RMSE, {world} {driver} {seconds} s, mean (min-max) of seeds 1 to {}; reference: the thesis's method on the same frames",
                sizes.seeds
            ),
            tagnav: cell(&ours, "cm")?,
            reference: cell(&theirs, "cm")?,
            command: format!(
                "`tagnav sim --world {world} --driver {driver} --duration {seconds} --seed S --json`, S = 1 to {}",
                sizes.seeds
            ),
        });
        let position: fn(&(f64, f64)) -> f64 = |p| p.0;
        let yaw: fn(&(f64, f64)) -> f64 = |p| p.1;
        for (what, unit, pick) in [("position", "cm", position), ("yaw", "deg", yaw)] {
            let o: Vec<f64> = ours_tag.iter().map(pick).collect();
            let t: Vec<f64> = theirs_tag.iter().map(pick).collect();
            let ratio = mean(&o) / mean(&t).max(1e-12);
            rows.push(Row {
                what: format!(
                    "tag-only {what} RMSE (every frame's pose from its tags alone), {world} {driver} {seconds} s, mean (min-max) of seeds 1 to {}; reference: the thesis's method on the same frames; tagnav / thesis {ratio:.2}x",
                    sizes.seeds
                ),
                tagnav: cell(&o, unit)?,
                reference: cell(&t, unit)?,
                command: format!(
                    "`tagnav sim --world {world} --driver {driver} --duration {seconds} --seed S --json`, S = 1 to {}",
                    sizes.seeds
                ),
            });
        }
        let [ours_bins, theirs_bins] = [0, 1].map(|k| range::bins(&by_range[k]));
        let reach = |b: &[range::RangeBin]| {
            let at = |share| {
                range::useful_range_m(b, share).map_or("none".to_string(), |r| format!("{r:.1} m"))
            };
            format!(
                "{} (median fix: {})",
                at(range::USEFUL_SHARE),
                at(range::MEDIAN_SHARE)
            )
        };
        rows.push(Row {
            what: format!(
                "useful range: the tag-only pose within {:.0} cm in {:.0} % of the frames (in brackets: the median frame within it) out to (bins of {:.1} m by the distance from the true camera to the nearest used tag), {world} {driver} {seconds} s, seeds 1 to {}; reference: the thesis's method",
                100.0 * range::USEFUL_ERROR_M,
                100.0 * range::USEFUL_SHARE,
                range::BIN_M,
                sizes.seeds
            ),
            tagnav: reach(&ours_bins),
            reference: reach(&theirs_bins),
            command: "`tagnav bench --accuracy` (the bins are printed under the table)".into(),
        });
        let heading_bins = range::bins(&by_range_heading);
        rows.push(Row {
            what: format!(
                "useful range given the filter's heading: the same tags' pose re-solved with the tagnav filter's yaw before the frame (not a tag-only pose; never fed to the filter), within {:.0} cm in {:.0} % of the frames (median frame), {world} {driver} {seconds} s, seeds 1 to {}; reference: tagnav's tag-only pose",
                100.0 * range::USEFUL_ERROR_M,
                100.0 * range::USEFUL_SHARE,
                sizes.seeds
            ),
            tagnav: reach(&heading_bins),
            reference: reach(&ours_bins),
            command: "`tagnav bench --accuracy` (the bins are printed under the table)".into(),
        });
        notes.push(format!(
            "Tag-only position error by range, {world} {driver} {seconds} s, seeds 1 to {} (`tagnav bench --accuracy`):\n\n{}",
            sizes.seeds,
            range::markdown(&ours_bins, &theirs_bins)
        ));
        notes.push(format!(
            "Position error by range of tagnav's pose given the filter's heading (not tag-only), beside its tag-only pose, {world} {driver} {seconds} s, seeds 1 to {} (`tagnav bench --accuracy`):\n\n{}",
            sizes.seeds,
            range::markdown_of(&[
                ("tagnav given the filter's heading", &heading_bins),
                ("tagnav tag-only", &ours_bins)
            ])
        ));
    }
    Ok(rows)
}
