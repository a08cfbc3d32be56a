//! `tagnav eval GT.tum EST.tum [--align] [--json]`: absolute pose error as `evo_ape tum`.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::eval::{ape, associate, ApeOptions, PlanarMetrics, EVO_MAX_DIFF_S};
use tagnav_io::read_tum;

use super::out::outln;

/// Largest `--t-max-diff` (s): a day; past that any two trajectories "match".
const MAX_T_MAX_DIFF_S: f64 = 86_400.0;

/// Arguments of `tagnav eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Ground-truth (reference) trajectory, TUM format.
    pub gt: PathBuf,
    /// Estimated trajectory, TUM format.
    pub est: PathBuf,
    /// Align the estimate onto the ground truth first (SE(3) Umeyama, as `evo_ape -a`).
    #[arg(short = 'a', long)]
    pub align: bool,
    /// Timestamp association tolerance (s), as evo's `--t_max_diff`.
    #[arg(long, default_value_t = EVO_MAX_DIFF_S, allow_negative_numbers = true,
          value_parser = super::values::f64_in(0.0, MAX_T_MAX_DIFF_S, " s"))]
    pub t_max_diff: f64,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `tagnav eval`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // `ape` takes (stamp, pose) pairs.
    let gt = read_tum(&args.gt)?.to_pairs();
    let est = read_tum(&args.est)?.to_pairs();
    let options = ApeOptions {
        align: args.align,
        max_diff: args.t_max_diff,
    };
    let result = ape(&gt, &est, options)
        .with_context(|| format!("{} vs {}", args.gt.display(), args.est.display()))?;

    // Per-axis figures on the same associated (and, with --align, aligned) poses.
    let t_gt: Vec<f64> = gt.iter().map(|p| p.0).collect();
    let t_est: Vec<f64> = est.iter().map(|p| p.0).collect();
    let pairs: Vec<_> = associate(&t_gt, &t_est, options.max_diff)
        .into_iter()
        .map(|(i, j)| {
            let e = match result.alignment {
                Some(t) => t * est[j].1,
                None => est[j].1,
            };
            (gt[i].1.to_se2(), e.to_se2())
        })
        .collect();
    let planar = PlanarMetrics::from_pairs(&pairs);
    let s = result.stats;

    if args.json {
        let v = serde_json::json!({
            "reference": args.gt.display().to_string(),
            "estimate": args.est.display().to_string(),
            "aligned": args.align,
            "pairs": s.n,
            "ape_translation_m": s,
            "planar": planar,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        outln!("APE w.r.t. translation part (m)")?;
        outln!(
            "({})",
            if args.align {
                "with SE(3) Umeyama alignment"
            } else {
                "not aligned"
            }
        )?;
        outln!("{} of {} estimated poses associated\n", s.n, est.len())?;
        for (name, value) in [
            ("max", s.max),
            ("mean", s.mean),
            ("median", s.median),
            ("min", s.min),
            ("rmse", s.rmse),
            ("sse", s.sse),
            ("std", s.std),
        ] {
            outln!("{name:>10}\t{value:.6}")?;
        }
        if let Some(m) = planar {
            outln!("\nplanar (x, y, yaw):")?;
            outln!("    rmse_x_m\t{:.6}", m.rmse_x_m)?;
            outln!("    rmse_y_m\t{:.6}", m.rmse_y_m)?;
            outln!("  rmse_pos_m\t{:.6}", m.rmse_pos_m)?;
            outln!("rmse_yaw_deg\t{:.6}", m.rmse_yaw_deg)?;
            outln!("     mae_x_m\t{:.6}", m.mae_x_m)?;
            outln!("     mae_y_m\t{:.6}", m.mae_y_m)?;
            outln!(
                "mae_xy_mean_m\t{:.6}  (the thesis's total average error)",
                m.mae_xy_mean_m
            )?;
            outln!("   max_pos_m\t{:.6}", m.max_pos_m)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
