//! `tagnav demo`: the thesis's two experiments end to end (small-arena circle, large-arena
//! tour), both methods on the same frames, side by side with the thesis's figures; each
//! in the ideal world and under an error profile (`thesis-lab` by default: the world as
//! the thesis's real lab got it wrong).

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::scenarios::{demo_specs, metrics_table, run_sim, write_sim_outputs};

use super::out::{out, outln};

/// Arguments of `tagnav demo`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:
  tagnav demo                      # 60 s small arena, 120 s large arena; ideal and thesis-lab
  tagnav demo --quick --out out/q  # 10 s and 20 s runs
  tagnav demo --errors home-made --seed 3")]
pub struct Args {
    /// Output directory (one folder per experiment).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Short runs (10 s and 20 s instead of 60 s and 120 s), for CI.
    #[arg(long)]
    pub quick: bool,
    /// Seed.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub seed: u64,
    /// Error profile run beside the ideal world: thesis-lab, home-made, or ideal (the ideal
    /// world only).
    #[arg(long, default_value = "thesis-lab", value_parser = tagnav_sim::errors::PROFILE_NAMES)]
    pub errors: String,
}

fn cm(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{:.2}", 100.0 * v))
}

/// Runs `tagnav demo`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Held to the end: a second run into the same folder fails at once.
    let _lock = tagnav_io::lock_folder(&args.out)?;
    let mut rows = Vec::new();
    let mut profiles = vec![("ideal".to_string(), tagnav_sim::ErrorProfile::ideal())];
    if args.errors != "ideal" {
        profiles.push(super::sim::errors_of(&args.errors, None)?);
    }
    let runs = demo_specs(args.quick)
        .into_iter()
        .flat_map(|(spec, label, figure)| {
            profiles
                .iter()
                .map(move |p| (spec.clone(), label, figure, p.clone()))
        });
    for (mut spec, base_label, thesis_figure, errors) in runs {
        spec.seed = args.seed;
        let ideal = errors.0 == "ideal";
        let label = format!("{base_label}, {}", errors.0);
        let label = label.as_str();
        spec.errors = errors;
        let mut dir = args
            .out
            .join(format!("{}-{}", spec.world, spec.driver.replace(':', "_")));
        if !ideal {
            dir.as_mut_os_string().push(format!("-{}", spec.errors.0));
        }
        let bar = super::sim::progress_bar(spec.duration_s, label);
        let run = run_sim(&spec, |view| {
            let tick = view.tick;
            if let Some(b) = &bar {
                b.set_position((tick.time * 10.0).round() as u64);
                b.set_message(format!("{:.1}/{:.0}", tick.time, spec.duration_s));
            }
            Ok(())
        })
        .with_context(|| label.to_string())?;
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        write_sim_outputs(&run, &dir).with_context(|| format!("writing {}", dir.display()))?;
        let m = &run.metrics;
        outln!(
            "== {label}: {} ({:.0} s simulated in {:.1} s, {} frames, {} with tags, {} camera)",
            m.world,
            m.duration_s,
            m.wall_s,
            m.frames,
            m.frames_with_tags,
            m.camera
        )?;
        if let Some(e) = &m.errors {
            outln!("{e}")?;
        }
        out!("{}", metrics_table(m))?;
        outln!("plots and trajectories: {}\n", dir.display())?;
        rows.push((label.to_string(), thesis_figure, run.metrics, dir));
    }

    outln!("Total average error (mean of the x and y mean absolute errors, cm), as the thesis reports it:")?;
    outln!(
        "{:<34} {:>14} {:>14} {:>14} {:>16} {:>16}",
        "experiment",
        "thesis (paper)",
        "thesis ekf",
        "tagnav ekf",
        "tagnav rmse_pos",
        "thesis rmse_pos"
    )?;
    for (label, figure, m, _) in &rows {
        let get = |name: &str| m.methods.get(name).and_then(|x| x.ekf);
        outln!(
            "{:<34} {:>14} {:>14} {:>14} {:>16} {:>16}",
            label,
            format!("{:.2}", 100.0 * figure),
            cm(get("thesis").map(|e| e.mae_xy_mean_m)),
            cm(get("tagnav").map(|e| e.mae_xy_mean_m)),
            cm(get("tagnav").map(|e| e.rmse_pos_m)),
            cm(get("thesis").map(|e| e.rmse_pos_m)),
        )?;
    }
    outln!(
        "\n\"thesis (paper)\" is the real-robot figure of the thesis (sec. 3.2.5); \"thesis ekf\" is the thesis's\n\
         method (per-tag poses averaged, first tag's yaw, fixed-noise EKF) re-run here on the same simulated frames;\n\
         \"ideal\" is a world exactly as the robot is told, the error profile one that is not (tagnav sim --help)."
    )?;
    for (label, _, _, dir) in &rows {
        outln!(
            "{label}: {}/{{xy,pose_time,error_time}}.{{png,svg}}, metrics.json, *.tum",
            dir.display()
        )?;
    }
    Ok(ExitCode::SUCCESS)
}
