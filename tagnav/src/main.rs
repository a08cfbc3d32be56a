//! The `tagnav` command line. Each subcommand lives in `cli/<name>.rs` with its own `Args`
//! and `run`; this file only dispatches.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cli;

/// AprilTag localization and navigation for mobile robots, in pure Rust.
#[derive(Parser)]
#[command(name = "tagnav", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the thesis experiments end to end (small arena circle, large arena tour) and compare with the thesis.
    Demo(cli::demo::Args),
    /// Detect AprilTags in images; prints JSON lines like the AprilTag 3 reference tool.
    Detect(cli::detect::Args),
    /// Write a printable sheet of tags (SVG, exact physical size).
    Tags(cli::tags::Args),
    /// Per-tag 6-DOF pose (camera_from_tag) of every tag in images, both ambiguity solutions.
    Pose(cli::pose::Args),
    /// Robot pose in the map from each image's tags, with covariance.
    Locate(cli::locate::Args),
    /// Show or check simulator worlds.
    World(cli::world::Args),
    /// Simulate a run through renderer, detector, localizer and filter; write trajectories, metrics and plots.
    Sim(cli::sim::Args),
    /// Absolute pose error of an estimated TUM trajectory against ground truth (as evo_ape).
    Eval(cli::eval::Args),
    /// Localize a recording (images + odometry) of your own robot.
    Localize(cli::localize::Args),
    /// Build the tag map from one recorded walk-through (detections or images, and odometry).
    Map(cli::map::Args),
    /// Obstacle-avoidance experiments: Bug-0/1/2 and DWA in the obstacle course.
    Nav(cli::nav::Args),
    /// Measure the table of current figures (detector vs AprilTag 3, render, pipeline, EKF, DWA) as Markdown.
    Bench(cli::bench::Args),
    /// A ROS 2 node (pure Rust, no ROS install): images, CameraInfo, odometry in; /tf map -> odom, pose, detections out.
    #[cfg(feature = "ros")]
    Ros(cli::ros::Args),
    /// Latency of `tagnav ros` over DDS on this machine: image arrival to pose published (median, p99).
    #[cfg(feature = "ros")]
    RosBench(cli::ros::BenchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => cli::demo::run(a),
        Command::Detect(a) => cli::detect::run(a),
        Command::Tags(a) => cli::tags::run(a),
        Command::Pose(a) => cli::pose::run(a),
        Command::Locate(a) => cli::locate::run(a),
        Command::World(a) => cli::world::run(a),
        Command::Sim(a) => cli::sim::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Localize(a) => cli::localize::run(a),
        Command::Map(a) => cli::map::run(a),
        Command::Nav(a) => cli::nav::run(a),
        Command::Bench(a) => cli::bench::run(a),
        #[cfg(feature = "ros")]
        Command::Ros(a) => cli::ros::run_cmd(a),
        #[cfg(feature = "ros")]
        Command::RosBench(a) => cli::ros::bench(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => match cli::out::StdoutError::find(&e) {
            // The reader went away (`| head`): nothing to tell it, or anyone.
            Some(s) if s.is_broken_pipe() => ExitCode::from(cli::out::BROKEN_PIPE_STATUS),
            Some(s) => {
                eprintln!("error: {s}");
                ExitCode::FAILURE
            }
            None => {
                eprintln!("error: {}", cli::error_message(&e));
                ExitCode::FAILURE
            }
        },
    }
}
