//! `tagnav localize`: a recording of your own robot (images + odometry) through the
//! detector, both localizers and filters; TUM trajectories, metrics (with a ground truth)
//! and plots.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::plots::MapSketch;
use tagnav::replay::localize;
use tagnav::scenarios::{metrics_table, write_outputs};
use tagnav_io::{FolderPaths, FolderRecording, RecordingSource};

/// Arguments of `tagnav localize`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The map, camera and robot files.
    #[command(flatten)]
    pub setup: super::setup::SetupFiles,
    /// Folder of images: stamps in times.csv (file,t[,arrival]) or in the file names.
    #[arg(long)]
    pub images: PathBuf,
    /// Odometry CSV: t,left_ticks,right_ticks | t,v,w | t,x,y,yaw.
    #[arg(long)]
    pub odom: Option<PathBuf>,
    /// Ground truth (TUM), for metrics.
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/localize")]
    pub out: PathBuf,
    /// Print metrics.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `tagnav localize`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let (setup, mut rec) = FolderRecording::open(&FolderPaths {
        map: args.setup.map.clone(),
        camera: args.setup.camera.clone(),
        robot: args.setup.robot.clone(),
        images: args.images.clone(),
        odom: args.odom.clone(),
        gt: args.gt.clone(),
    })?;
    let info = rec.describe();
    if info.frames == Some(0) {
        anyhow::bail!("{}: no images", args.images.display());
    }
    if let (Some(odom), Some(0)) = (&args.odom, info.odometry) {
        eprintln!(
            "warning: {}: no odometry readings (a header only): localizing with tags alone, \
             as a recording without odometry",
            odom.display()
        );
    }
    let frames = info.frames.unwrap_or(0);
    let name = info.name;
    let bar = super::sim::progress_bar(frames as f64 / 10.0, "frames");
    let out = localize(&setup, &mut rec, |done| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
            b.set_message(format!("{done}"));
        }
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    for w in &out.warnings {
        eprintln!("warning: {w}");
    }
    let title = format!("recording {name}");
    let files = write_outputs(
        &args.out,
        &title,
        &out.log.truth,
        &out.log,
        &out.metrics,
        Some(MapSketch::from_tag_map(&setup.map)),
    )
    .with_context(|| format!("writing {}", args.out.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out.metrics)?);
    } else {
        let m = &out.metrics;
        println!(
            "{name}: {} frames ({} with tags), {} odometry readings, {:.1} s recorded, {:.1} s wall",
            m.frames,
            m.frames_with_tags,
            out.odometry_readings,
            m.duration_s,
            m.wall_s
        );
        for g in &m.gaps {
            println!(
                "odometry gap {:.3}-{:.3} s in {}: {} frames localized with tags alone",
                g.from, g.to, g.source, g.frames
            );
        }
        for (reason, n) in &m.skipped_frames {
            println!("skipped {n} frames: {reason}");
        }
        if setup.truth.is_some() {
            print!("{}", metrics_table(m));
        } else {
            println!("(no --gt: trajectories and plots only)");
        }
        println!("wrote {} files to {}", files.len(), args.out.display());
    }
    Ok(ExitCode::SUCCESS)
}
