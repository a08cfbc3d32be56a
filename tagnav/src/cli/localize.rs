//! `tagnav localize`: a recording of your own robot (a ROS 2 bag, or a folder of images +
//! odometry) through the detector, both localizers and filters; TUM trajectories, metrics
//! (with a ground truth), plots and a results bag (`tagnav.mcap`).

use super::out::{out, outln};
use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::bags::{ResultsBag, ResultsBagConfig, RESULTS_BAG};
use tagnav::pipeline::EstimatorConfig;
use tagnav::pipeline::RunObserver;
use tagnav::plots::MapSketch;
use tagnav::replay::localize_with;
use tagnav::scenarios::{metrics_table, write_outputs};
use tagnav_io::{
    BagPaths, BagRecording, FolderPaths, FolderRecording, RecordingSetup, RecordingSource,
    TopicChoice,
};

/// Frames up to which `--bag-images auto` puts the camera frames into the results bag
/// (10 s at 30 Hz: a few tens of MB of PNG).
const AUTO_BAG_IMAGES_MAX_FRAMES: usize = 300;

/// Arguments of `tagnav localize`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:
  tagnav localize --bag run.mcap --map map.yaml --out out/run
  tagnav localize --bag run.mcap --map map.yaml --robot robot.yaml --image-topic /cam/image_raw
  tagnav localize --images rec/images --odom rec/odom.csv --map rec/map.yaml \\
                  --camera rec/camera.yaml --robot rec/robot.yaml --gt rec/gt.tum
  tagnav localize --bag run.mcap --map map.yaml --refine-map --out out/refined

A bag's topics are found by type (Image or CompressedImage, CameraInfo, JointState with
--robot, else Odometry, else TwistStamped; a *ground_truth* pose topic; /tf and
/tf_static); the camera and its mount come from the bag unless --camera / --robot are
given. Outputs in --out: TUM trajectories, metrics.json, plots and tagnav.mcap.

--refine-map refines the map while localizing (tagnav method), as `tagnav sim --refine-map`
does: the refinements and the tags flagged as moved are in metrics.json \"map_refinement\".")]
pub struct Args {
    /// A ROS 2 bag (MCAP) to localize.
    #[arg(long, conflicts_with = "images")]
    pub bag: Option<PathBuf>,
    /// Folder of images: stamps in times.csv (file,t[,arrival]) or in the file names.
    #[arg(long, required_unless_present = "bag")]
    pub images: Option<PathBuf>,
    /// Tag map (YAML).
    #[arg(long)]
    pub map: PathBuf,
    /// Camera calibration (ROS camera_info or OpenCV YAML); with --bag: else the bag's CameraInfo.
    #[arg(long, required_unless_present = "bag")]
    pub camera: Option<PathBuf>,
    /// Robot description (YAML: camera mount, wheels); with --bag: else the mount from tf.
    #[arg(long, required_unless_present = "bag")]
    pub robot: Option<PathBuf>,
    /// Odometry CSV (folder form): t,left_ticks,right_ticks | t,v,w | t,x,y,yaw.
    #[arg(long, conflicts_with = "bag")]
    pub odom: Option<PathBuf>,
    /// Ground truth (TUM), for metrics.
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Refine the tag map while localizing (tagnav method; see `tagnav sim --help`): the
    /// map re-solved every 10 s of data with the given map as the prior, tags that look
    /// moved flagged in metrics.json "map_refinement".
    #[arg(long)]
    pub refine_map: bool,
    /// With --refine-map: the survey's position sigma (m) of tags whose map gives no
    /// position_sigma (default 0.02, a tape measure).
    #[arg(long, requires = "refine_map", allow_negative_numbers = true)]
    pub survey_sigma: Option<f64>,
    /// With --refine-map: the survey's orientation sigma (degrees, default 3: stuck by eye).
    #[arg(long, requires = "refine_map", allow_negative_numbers = true)]
    pub survey_angle_sigma: Option<f64>,
    /// Bag: the image topic (Image or CompressedImage).
    #[arg(long, requires = "bag")]
    pub image_topic: Option<String>,
    /// Bag: the CameraInfo topic.
    #[arg(long, requires = "bag")]
    pub camera_info_topic: Option<String>,
    /// Bag: the odometry topic (JointState, Odometry or TwistStamped).
    #[arg(long, requires = "bag")]
    pub odom_topic: Option<String>,
    /// Bag: apriltag_ros detections (AprilTagDetectionArray) to use instead of images.
    #[arg(long, requires = "bag")]
    pub detections_topic: Option<String>,
    /// Bag: the ground-truth topic (PoseStamped, PoseWithCovarianceStamped or Odometry).
    #[arg(long, requires = "bag")]
    pub gt_topic: Option<String>,
    /// Bag: the robot's base frame, for the camera mount from tf.
    #[arg(long, requires = "bag", default_value = tagnav_io::DEFAULT_BASE_FRAME)]
    pub base_frame: String,
    /// Camera frames in tagnav.mcap: auto (up to 300 frames), on, off.
    #[arg(long, default_value = "auto", value_parser = ["auto", "on", "off"])]
    pub bag_images: String,
    /// Output directory.
    #[arg(long, default_value = "out/localize")]
    pub out: PathBuf,
    /// Print metrics.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Opens the recording the arguments name.
fn open(args: &Args) -> anyhow::Result<(RecordingSetup, Box<dyn RecordingSource>)> {
    if let Some(bag) = &args.bag {
        let paths = BagPaths {
            bag: bag.clone(),
            map: args.map.clone(),
            camera: args.camera.clone(),
            robot: args.robot.clone(),
            gt: args.gt.clone(),
            topics: TopicChoice {
                image: args.image_topic.clone(),
                camera_info: args.camera_info_topic.clone(),
                odometry: args.odom_topic.clone(),
                detections: args.detections_topic.clone(),
                truth: args.gt_topic.clone(),
            },
            base_frame: Some(args.base_frame.clone()),
        };
        let max_pixels = tagnav_vision::DetectorConfig::default().max_pixels;
        let (setup, rec) = BagRecording::open(&paths, max_pixels)?;
        return Ok((setup, Box::new(rec)));
    }
    let (Some(images), Some(camera), Some(robot)) = (&args.images, &args.camera, &args.robot)
    else {
        anyhow::bail!("a folder recording needs --images, --camera and --robot (or give --bag)");
    };
    let (setup, rec) = FolderRecording::open(&FolderPaths {
        map: args.map.clone(),
        camera: camera.clone(),
        robot: robot.clone(),
        images: images.clone(),
        odom: args.odom.clone(),
        gt: args.gt.clone(),
    })?;
    Ok((setup, Box::new(rec)))
}

/// Runs `tagnav localize`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let refiner =
        super::sim::refiner_config(args.refine_map, args.survey_sigma, args.survey_angle_sigma)?;
    // Held to the end: a second run into the same folder fails at once.
    let _lock = tagnav_io::lock_folder(&args.out)?;
    let (setup, mut rec) = open(&args)?;
    let info = rec.describe();
    if info.frames == Some(0) {
        anyhow::bail!(
            "{}: no frames",
            args.bag
                .as_ref()
                .or(args.images.as_ref())
                .map_or(String::new(), |p| p.display().to_string())
        );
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
    let images = match args.bag_images.as_str() {
        "on" => true,
        "off" => false,
        _ => info.frames.is_some_and(|n| n <= AUTO_BAG_IMAGES_MAX_FRAMES),
    };
    let mut bag = ResultsBag::create(
        &args.out.join(RESULTS_BAG),
        &setup.map,
        &setup.camera,
        &setup.robot,
        ResultsBagConfig { images },
    )?;
    let bar = super::sim::progress_bar(frames as f64 / 10.0, "frames");
    let methods = EstimatorConfig::comparison().with_map_refiner(refiner);
    let out = localize_with(
        &setup,
        rec.as_mut(),
        Some(&mut bag as &mut dyn RunObserver),
        Some(&args.out),
        &methods,
        |done| {
            if let Some(b) = &bar {
                b.set_position(done as u64);
                b.set_message(format!("{done}"));
            }
        },
    )?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    for w in &out.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(note) = out.log.spill_note() {
        eprintln!("warning: {note}");
    }
    if let Some(truth) = &setup.truth {
        for s in &truth.poses {
            // the ground truth as its own frame, as in simulation
            bag.truth(s.stamp, &s.value)?;
        }
    }
    let title = format!("recording {name}");
    let mut files = write_outputs(
        &args.out,
        &title,
        &out.log.truth,
        &out.log,
        &out.metrics,
        Some(MapSketch::from_tag_map(&setup.map)),
    )
    .with_context(|| format!("writing {}", args.out.display()))?;
    files.push(bag.finish()?);
    if args.json {
        outln!("{}", out.metrics.to_json()?)?;
    } else {
        let m = &out.metrics;
        outln!(
            "{name}: {} frames ({} with tags), {} odometry readings, {:.1} s recorded, {:.1} s wall",
            m.frames,
            m.frames_with_tags,
            out.odometry_readings,
            m.duration_s,
            m.wall_s
        )?;
        for g in &m.gaps {
            outln!(
                "odometry gap {:.3}-{:.3} s in {}: {} frames localized with tags alone",
                g.from,
                g.to,
                g.source,
                g.frames
            )?;
        }
        for (reason, n) in &m.skipped_frames {
            outln!("skipped {n} frames: {reason}")?;
        }
        if setup.truth.is_some() {
            out!("{}", metrics_table(m))?;
        } else {
            outln!("(no --gt: trajectories and plots only)")?;
        }
        for (name, r) in &m.map_refinement {
            outln!("{name:>7} {r}")?;
        }
        outln!("wrote {} files to {}", files.len(), args.out.display())?;
    }
    Ok(ExitCode::SUCCESS)
}
