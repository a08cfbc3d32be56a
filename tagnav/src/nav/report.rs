//! The report of a batch of runs: the summary per planner and goal, the table beside the
//! thesis's figures, the `--json` document, and the files (TUM paths, the SVG of all paths).

use super::{Localization, NavError, OptimalRoute, RunRecord};
use serde::Serialize;
use std::path::Path;
use tagnav_sim::World;

/// One row of the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Planner.
    pub planner: String,
    /// Goal.
    pub goal: String,
    /// Runs made.
    pub runs: usize,
    /// Fraction reached.
    pub success_rate: f64,
    /// Fastest successful run (s).
    pub t_min_s: Option<f64>,
    /// Slowest successful run (s).
    pub t_max_s: Option<f64>,
    /// Mean of the successful runs (s).
    pub t_mean_s: Option<f64>,
    /// Shortest path at top speed (s).
    pub optimal_time_s: f64,
}

/// Summaries per (planner, goal), in first-seen order.
pub fn summarize(records: &[RunRecord], optimal: &[OptimalRoute]) -> Vec<Summary> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in records {
        let k = (r.planner.clone(), r.goal.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(planner, goal)| {
            let rs: Vec<&RunRecord> = records
                .iter()
                .filter(|r| r.planner == planner && r.goal == goal)
                .collect();
            let ok: Vec<f64> = rs.iter().filter(|r| r.reached).map(|r| r.time_s).collect();
            let n = ok.len();
            Summary {
                runs: rs.len(),
                success_rate: n as f64 / rs.len().max(1) as f64,
                t_min_s: ok.iter().copied().reduce(f64::min),
                t_max_s: ok.iter().copied().reduce(f64::max),
                t_mean_s: (n > 0).then(|| ok.iter().sum::<f64>() / n as f64),
                optimal_time_s: optimal
                    .iter()
                    .find(|o| o.goal == goal)
                    .map_or(f64::NAN, |o| o.time_s),
                planner,
                goal,
            }
        })
        .collect()
}

/// What the thesis measured for a planner and destination (tables 2.1-2.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisFigures {
    /// Fastest successful run (s).
    pub t_min_s: f64,
    /// Slowest successful run (s).
    pub t_max_s: f64,
    /// Mean of the successful runs (s).
    pub t_mean_s: f64,
    /// Fraction of runs that arrived.
    pub success_rate: f64,
}

/// The thesis's figures (tables 2.1-2.3, REFERENCE.md) for a planner and destination.
/// Only DWA and Bug-0 on A, B, C were measured.
pub fn thesis_figures(planner: &str, goal: &str) -> Option<ThesisFigures> {
    let (t_min_s, t_max_s, t_mean_s, success_rate) = match (planner, goal) {
        ("dwa", "A") => (15.2, 22.7, 17.8, 0.80),
        ("bug0", "A") => (38.1, 44.0, 40.3, 1.0),
        ("dwa", "B") => (21.8, 40.9, 36.3, 0.70),
        ("bug0", "B") => (17.1, 20.5, 18.4, 1.0),
        ("dwa", "C") => (44.8, 55.0, 48.1, 0.95),
        ("bug0", "C") => (29.4, 33.6, 30.9, 1.0),
        _ => return None,
    };
    Some(ThesisFigures {
        t_min_s,
        t_max_s,
        t_mean_s,
        success_rate,
    })
}

/// The table printed by `tagnav nav`: ours beside the thesis's.
pub fn format_table(summaries: &[Summary], localization: Localization) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |t| format!("{t:.1}"));
    let mut out = format!(
        "localization: {}\n{:<5} {:<7} {:>4} {:>8} {:>7} {:>7} {:>7} {:>8} {:>6}   | thesis {:>6} {:>6} {:>6} {:>7}\n",
        localization.name(),
        "goal",
        "planner",
        "runs",
        "success",
        "t min",
        "t max",
        "t mean",
        "optimal",
        "ratio",
        "t min",
        "t max",
        "t mean",
        "success"
    );
    for s in summaries {
        let ratio = s.t_mean_s.map(|m| m / s.optimal_time_s);
        let thesis = thesis_figures(&s.planner, &s.goal).map_or_else(
            || format!("{:>6} {:>6} {:>6} {:>7}", "-", "-", "-", "-"),
            |f| {
                format!(
                    "{:>6.1} {:>6.1} {:>6.1} {:>6.0}%",
                    f.t_min_s,
                    f.t_max_s,
                    f.t_mean_s,
                    f.success_rate * 100.0
                )
            },
        );
        out.push_str(&format!(
            "{:<5} {:<7} {:>4} {:>7.0}% {:>7} {:>7} {:>7} {:>8.1} {:>6}   |        {thesis}\n",
            s.goal,
            s.planner,
            s.runs,
            s.success_rate * 100.0,
            f(s.t_min_s),
            f(s.t_max_s),
            f(s.t_mean_s),
            s.optimal_time_s,
            ratio.map_or("-".to_string(), |r| format!("{r:.2}x")),
        ));
    }
    out
}

/// The `--json` document.
#[derive(Debug, Serialize)]
pub struct Report<'a> {
    /// Every run.
    pub runs: &'a [RunRecord],
    /// Per planner and goal.
    pub summary: &'a [Summary],
}

/// Writes each run's true and estimated path (TUM files) and `paths.svg` (all runs over the
/// map with the optimal paths) into `dir`, each file atomically.
pub fn write_outputs(
    dir: &Path,
    world: &World,
    records: &[RunRecord],
    localization: Localization,
    optimal: &[OptimalRoute],
) -> Result<(), NavError> {
    tagnav_io::create_dir(dir)?;
    for r in records {
        let stem = format!(
            "{}_{}_{}_seed{}",
            r.planner,
            sanitize(&r.goal),
            localization.name(),
            r.seed
        );
        let p = dir.join(format!("{stem}_truth.tum"));
        tagnav_io::write_tum(&p, &r.truth)?;
        if localization == Localization::Ekf {
            let p = dir.join(format!("{stem}_estimate.tum"));
            tagnav_io::write_tum(&p, &r.estimate)?;
        }
    }
    let p = dir.join(format!("paths_{}.svg", localization.name()));
    let svg = crate::plots::nav_paths::render_svg(world, records, optimal).map_err(|message| {
        NavError::Draw {
            file: p.clone(),
            message,
        }
    })?;
    tagnav_io::write_atomic(&p, svg.as_bytes())?;
    Ok(())
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
