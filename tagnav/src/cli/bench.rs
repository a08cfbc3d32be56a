//! `tagnav bench`: measures the README's table of current figures and prints it as
//! Markdown (see `tagnav::figures`), so the README is refreshed by running it.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::figures::{measure, FiguresConfig};

use super::out::out;

/// Arguments of `tagnav bench`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example (the README's table, with the accuracy rows):\n  \
    cargo run --release -- bench --accuracy --out figures.md\n\
    The large arena's accuracy rows and range tables alone (the same figures as --accuracy):\n  \
    cargo run --release -- bench --accuracy-world large-arena\n\
    Quick check that everything runs (numbers not for quoting):\n  \
    cargo run --release -- bench --quick\n\
    Corner accuracy against exact truth, beside AprilTag 3 on the same frames:\n  \
    cargo run --release -- bench --corners\n\
    Single-tag pose accuracy at 0.5-4 m, beside AprilTag 3's estimate_tag_pose:\n  \
    cargo run --release -- bench --tag-pose\n\
    The error budget of the thesis-lab profile (each error source alone, seeds 1-5):\n  \
    cargo run --release -- bench --error-budget --errors thesis-lab\n\
    The whole profile against the thesis's real robot, rendered camera:\n  \
    cargo run --release -- bench --error-budget --errors thesis-lab --whole-only"
)]
pub struct Args {
    /// Short versions of every measurement (seconds instead of minutes; not for quoting).
    #[arg(long)]
    pub quick: bool,
    /// Also the accuracy rows: EKF and tag-only RMSE of both methods over seeds 1-5 (several minutes).
    #[arg(long)]
    pub accuracy: bool,
    /// Instead of the table: only the accuracy rows (and range tables) of one world,
    /// without the timings (the large arena's: about 1.5 minutes).
    #[arg(long = "accuracy-world", value_name = "WORLD", value_parser = ["small-arena", "large-arena"])]
    pub accuracy_world: Option<String>,
    /// Instead of the table: the corner-accuracy benchmark (tagnav with and without its
    /// corner fit, and AprilTag 3 when its tool is found, on frames with exact truth).
    #[arg(long)]
    pub corners: bool,
    /// Instead of the table: the single-tag pose benchmark (tagnav's pose against AprilTag
    /// 3's estimate_tag_pose at 0.5-4 m, on frames with exact truth).
    #[arg(long = "tag-pose")]
    pub tag_pose: bool,
    /// Instead of the table: the error budget of a simulator error profile (`--errors`),
    /// each of its sources switched on alone, both methods' EKF error on both thesis
    /// experiments over seeds 1 to `--seeds`.
    #[arg(long = "error-budget")]
    pub error_budget: bool,
    /// With --error-budget: only the ideal world and the whole profile (e.g. the rendered
    /// camera's figures against the thesis's real robot, without the per-source runs).
    #[arg(long = "whole-only", requires = "error_budget")]
    pub whole_only: bool,
    /// The error budget's profile: thesis-lab, home-made.
    #[arg(long, default_value = "thesis-lab", value_parser = tagnav_sim::errors::PROFILE_NAMES, conflicts_with = "errors_file")]
    pub errors: String,
    /// The error budget's profile from a YAML file (examples/errors/*.yaml).
    #[arg(long, value_name = "FILE")]
    pub errors_file: Option<PathBuf>,
    /// The error budget's camera: rendered or geometric (fast).
    #[arg(long, default_value = "rendered", value_parser = ["rendered", "geometric"])]
    pub camera: String,
    /// The error budget's seeds: 1 to N.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub seeds: u64,
    /// Frames of the corner benchmark (six tags each; --quick: 12).
    #[arg(long, value_name = "N", default_value_t = 120, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub corner_frames: u32,
    /// Seed of the corner benchmark's frames.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// The AprilTag 3 reference tool (default: $TAGNAV_APRILTAG_REF, else
    /// shared/tools/apriltag-ref/apriltag_ref beside the repository).
    #[arg(long = "apriltag-ref", value_name = "PATH")]
    pub apriltag_ref: Option<PathBuf>,
    /// Write the table to FILE (atomically) instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Runs `tagnav bench`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if args.corners {
        return corners(&args);
    }
    if args.tag_pose {
        return tag_pose(&args);
    }
    if args.error_budget {
        return error_budget(&args);
    }
    let config = FiguresConfig {
        quick: args.quick,
        accuracy: args.accuracy,
        accuracy_world: args.accuracy_world,
        apriltag_ref: args.apriltag_ref,
    };
    let started = std::time::Instant::now();
    let table = measure(&config, &mut |what| {
        eprintln!("bench [{:5.1} s] {what}", started.elapsed().as_secs_f64());
    })?;
    let text = table.markdown();
    emit(args.out.as_deref(), &text)
}

/// `tagnav bench --corners`.
fn corners(args: &Args) -> anyhow::Result<ExitCode> {
    let reference = tagnav::figures::reference::locate(args.apriltag_ref.as_deref())?;
    if reference.is_none() {
        eprintln!(
            "bench: AprilTag 3's reference tool not found: tagnav's rows only (build it: \
             apt-get install -y libapriltag-dev libstb-dev; sh shared/tools/apriltag-ref/build.sh)"
        );
    }
    let config = tagnav::figures::corners::CornerBenchConfig {
        frames: if args.quick {
            12
        } else {
            args.corner_frames as usize
        },
        seed: args.seed,
        reference,
    };
    let started = std::time::Instant::now();
    let report = tagnav::figures::corners::corner_benchmark(&config, &mut |what| {
        eprintln!("bench [{:5.1} s] {what}", started.elapsed().as_secs_f64());
    })?;
    let machine = tagnav::figures::Machine::current();
    let text = format!("{}\n\n{}", machine.header(), report.markdown());
    emit(args.out.as_deref(), &text)
}

/// `tagnav bench --tag-pose`.
fn tag_pose(args: &Args) -> anyhow::Result<ExitCode> {
    let reference = tagnav::figures::reference::locate(args.apriltag_ref.as_deref())?;
    if reference.is_none() {
        eprintln!("bench: AprilTag 3's reference tool not found: tagnav's columns only");
    }
    let config = tagnav::figures::tag_pose::PoseBenchConfig {
        repeats: if args.quick { 1 } else { 2 },
        seed: args.seed,
        reference,
    };
    let started = std::time::Instant::now();
    let report = tagnav::figures::tag_pose::pose_benchmark(&config, &mut |what| {
        eprintln!("bench [{:5.1} s] {what}", started.elapsed().as_secs_f64());
    })?;
    let machine = tagnav::figures::Machine::current();
    let text = format!("{}\n\n{}", machine.header(), report.markdown());
    emit(args.out.as_deref(), &text)
}

/// `tagnav bench --error-budget`.
fn error_budget(args: &Args) -> anyhow::Result<ExitCode> {
    let config = tagnav::figures::error_budget::ErrorBudgetConfig {
        profile: super::sim::errors_of(&args.errors, args.errors_file.as_deref())?,
        camera: args.camera.parse()?,
        seeds: (1..=args.seeds).collect(),
        quick: args.quick,
        whole_only: args.whole_only,
    };
    let started = std::time::Instant::now();
    let budget = tagnav::figures::error_budget::error_budget(&config, &mut |what| {
        eprintln!("bench [{:6.1} s] {what}", started.elapsed().as_secs_f64());
    })?;
    let machine = tagnav::figures::Machine::current();
    let text = format!(
        "Printed by `tagnav bench --error-budget --errors {} --camera {} --seeds {}{}`{}:\n\n{}\n\n{}",
        config.profile.0,
        args.camera,
        args.seeds,
        if args.whole_only { " --whole-only" } else { "" },
        if args.quick { " --quick" } else { "" },
        machine.header(),
        budget.markdown()
    );
    emit(args.out.as_deref(), &text)
}

/// Writes `text` to `out` (atomically) or, without it, to stdout.
fn emit(out: Option<&std::path::Path>, text: &str) -> anyhow::Result<ExitCode> {
    match out {
        Some(path) => {
            tagnav_io::write_atomic(path, text.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            eprintln!("bench: wrote {}", path.display());
        }
        None => out!("{text}")?,
    }
    Ok(ExitCode::SUCCESS)
}
