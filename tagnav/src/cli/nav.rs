//! `tagnav nav`: obstacle-avoidance experiments in the obstacle course (thesis tables
//! 2.1-2.3), every run seeded; table beside the thesis's figures, or `--json`.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::nav::{self, Localization};
use tagnav::sim::World;
use tagnav_planning::PLANNER_NAMES;

use super::out::{out, outln};

/// Most runs per planner and goal by default. The runs are planned up front and every
/// run's record is held for the summary (measured: about 4 kB and 0.2 s a run), so 10 000
/// runs of `--all` (12 combinations) take about 500 MB and several hours;
/// `TAGNAV_MAX_NAV_RUNS` raises it.
pub const MAX_NAV_RUNS: usize = 10_000;
/// Environment variable that raises [`MAX_NAV_RUNS`].
pub const MAX_NAV_RUNS_ENV: &str = "TAGNAV_MAX_NAV_RUNS";

/// The parser of `--runs`: 1 to the bound in force.
fn runs_parser() -> impl Fn(&str) -> Result<usize, String> + Clone + Send + Sync + 'static {
    let bound = super::values::bound_from_env(MAX_NAV_RUNS_ENV, MAX_NAV_RUNS as f64);
    super::values::count_in(
        1,
        bound as usize,
        " (the upper bound is $TAGNAV_MAX_NAV_RUNS, default 10000: set it for more runs)",
    )
}

/// Arguments of `tagnav nav`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A built-in world name or a world YAML file.
    #[arg(long, default_value = "obstacle-course")]
    pub world: String,
    /// Planner: bug0, bug1, bug2 or dwa.
    #[arg(long, default_value = "dwa")]
    pub planner: String,
    /// Destination: a place of the world (A, B, C) or `x,y` in metres.
    #[arg(long, default_value = "A", allow_hyphen_values = true)]
    pub goal: String,
    /// Runs per planner and goal (seeds seed, seed+1, ...).
    #[arg(long, default_value_t = 20, allow_negative_numbers = true, value_parser = runs_parser())]
    pub runs: usize,
    /// First seed.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub seed: u64,
    /// Pose the planner navigates on: truth or ekf (tagnav's own estimate).
    #[arg(long, default_value = "truth")]
    pub localization: String,
    /// Folder for each run's path (TUM) and the SVG plot of all paths over the map.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the runs and the summary as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Every planner on A, B and C (ignores --planner and --goal).
    #[arg(long)]
    pub all: bool,
}

/// Runs `tagnav nav`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Held to the end: a second run into the same folder fails at once.
    let _lock = match &args.out {
        Some(dir) => Some(tagnav_io::lock_folder(dir)?),
        None => None,
    };
    let world = if World::builtin_names().contains(&args.world.as_str()) {
        World::builtin(&args.world)?
    } else {
        World::load(std::path::Path::new(&args.world))?
    };
    let localization: Localization = args.localization.parse()?;
    if args.runs == 0 {
        anyhow::bail!("--runs must be at least 1");
    }
    let (planners, goals): (Vec<String>, Vec<nav::Goal>) = if args.all {
        (
            PLANNER_NAMES.iter().map(|s| s.to_string()).collect(),
            ["A", "B", "C"]
                .iter()
                .map(|g| nav::parse_goal(&world, g))
                .collect::<Result<_, _>>()?,
        )
    } else {
        if !PLANNER_NAMES.contains(&args.planner.as_str()) {
            anyhow::bail!("unknown planner '{}' (bug0, bug1, bug2, dwa)", args.planner);
        }
        (
            vec![args.planner.clone()],
            vec![nav::parse_goal(&world, &args.goal)?],
        )
    };
    let optimal = goals
        .iter()
        .map(|g| nav::optimal_route(&world, g).with_context(|| format!("goal {}", g.name)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let specs = nav::specs(&planners, &goals, args.runs, args.seed, localization);
    let records = nav::run_all(&world, &specs)?;
    let summary = nav::summarize(&records, &optimal);
    if let Some(dir) = &args.out {
        nav::write_outputs(dir, &world, &records, localization, &optimal)?;
    }
    if args.json {
        let report = nav::Report {
            runs: &records,
            summary: &summary,
        };
        outln!("{}", serde_json::to_string(&report)?)?;
    } else {
        out!("{}", nav::format_table(&summary, localization))?;
        if let Some(dir) = &args.out {
            outln!("paths and plot written to {}", dir.display())?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
