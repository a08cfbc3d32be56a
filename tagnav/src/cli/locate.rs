//! `tagnav locate`: the robot's pose in the map from each image's tags, with covariance,
//! as JSON lines.
//!
//! One line per image on stdout:
//! `{"type":"pose","file","method","x","y","yaw","covariance":[[3x3 over x, y, yaw]],
//!   "tags_used","tags_rejected","unknown_tags","residual_rms_px","n_detections"}`,
//! or `{"type":"no_pose","file","method","n_detections"}` when no mapped tag gave a pose.
//! The detector searches the families the map uses. Bad map, camera or robot files stop
//! with an error naming the file, line and field of every bad entry. A bad image gets an
//! error on stderr naming it and a `{"type":"error","file","error"}` line; the other images
//! are processed and the exit status is 1 at the end.

use crate::cli::pose::{load_and_detect, report_failed};
use serde_json::json;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::estimation::localizer::{
    Localizer, LocalizerConfig, LocalizerMethod, DEFAULT_PIXEL_SIGMA,
};
use tagnav::vision::{Detector, DetectorConfig};
use tagnav_io::{load_camera, load_robot, load_tag_map};

/// Arguments of `tagnav locate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The map, camera and robot files.
    #[command(flatten)]
    pub setup: super::setup::SetupFiles,
    /// Estimator: tagnav (joint robust solve) or thesis (the baseline).
    #[arg(long, default_value = "tagnav")]
    pub method: String,
    /// Corner noise of the pixel-noise model (px per axis).
    #[arg(long = "pixel-sigma", default_value_t = DEFAULT_PIXEL_SIGMA, allow_negative_numbers = true,
          value_parser = super::values::f64_in(super::pose::MIN_PIXEL_SIGMA, super::pose::MAX_PIXEL_SIGMA, " px"))]
    pub pixel_sigma: f64,
    /// Images (PNG, JPEG, PGM).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

/// Runs `tagnav locate`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let map = load_tag_map(&args.setup.map)?;
    let camera = load_camera(&args.setup.camera)?;
    let robot = load_robot(&args.setup.robot)?;
    let method: LocalizerMethod = args
        .method
        .parse()
        .map_err(|_| anyhow::anyhow!("--method must be tagnav or thesis, got {}", args.method))?;
    let mut families: Vec<_> = map.tags().iter().map(|t| t.family).collect();
    families.sort();
    families.dedup();
    if families.is_empty() {
        anyhow::bail!("{}: the map has no tags", args.setup.map.display());
    }
    let localizer = Localizer::new(
        map,
        camera,
        robot,
        LocalizerConfig {
            method,
            pixel_sigma: args.pixel_sigma,
            ..LocalizerConfig::default()
        },
    )?;
    let config = DetectorConfig {
        families,
        ..DetectorConfig::default()
    };
    let max_pixels = config.max_pixels;
    let mut detector = Detector::new(config)?;
    let method_name = match method {
        LocalizerMethod::Thesis => "thesis",
        LocalizerMethod::Tagnav => "tagnav",
    };
    let mut out = super::out::Console::new();
    let mut failed = 0usize;
    for (i, path) in args.images.iter().enumerate() {
        let file = path.display().to_string();
        let detections = match load_and_detect(path, &camera, max_pixels, &mut detector) {
            Ok((_, d)) => d,
            Err(e) => {
                failed += 1;
                report_failed(&mut out, &file, &e)?;
                continue;
            }
        };
        let line = match localizer.localize(i as f64, &detections) {
            Some(m) => {
                let c = m.covariance;
                json!({
                    "type": "pose", "file": file, "method": method_name,
                    "x": m.map_from_base.x, "y": m.map_from_base.y, "yaw": m.map_from_base.theta,
                    "covariance": [[c[(0,0)], c[(0,1)], c[(0,2)]], [c[(1,0)], c[(1,1)], c[(1,2)]], [c[(2,0)], c[(2,1)], c[(2,2)]]],
                    "tags_used": m.tags_used, "tags_rejected": m.tags_rejected,
                    "unknown_tags": m.unknown_tags, "residual_rms_px": m.residual_rms_px,
                    "n_detections": detections.len(),
                })
            }
            None => json!({"type": "no_pose", "file": file, "method": method_name,
                           "n_detections": detections.len()}),
        };
        writeln!(out, "{line}")?;
        out.flush()?;
    }
    out.flush()?;
    Ok(if failed > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
