//! `tagnav map`: the tag map from one recorded walk-through (detections or images, and
//! odometry), anchored on known tags or on the first tag seen; the map YAML that
//! `localize --map` reads, a JSON report and the keyframe trajectory.

use super::map_input::{detect_folder, load_odometry, read_bag, read_detections, rig_from_camera};
use super::out::outln;
use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav_core::TagFamilyKind;
use tagnav_io::TagMapStats;
use tagnav_mapping::{build_map_with_prior, MapperConfig};

/// Arguments of `tagnav map`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:
  tagnav map --detections examples/map/detections.jsonl --cameras examples/map/camera.yaml \\
             --robot examples/map/robot.yaml --odom examples/map/odom.tum \\
             --anchor examples/map/anchor.yaml --planar --out out/map.yaml \\
             --report out/map_report.json --trajectory out/map_traj.tum
  tagnav map --images rec/images --camera rec/camera.yaml --robot rec/robot.yaml \\
             --odom rec/odom.csv --anchor anchor.yaml --size 0.16 --planar --out built.yaml
  tagnav map --bag run.mcap --anchor anchor.yaml --planar --out built.yaml --size 0.16

Detections: one JSON object a line, {\"t\": s, \"camera\": \"cam0\", \"family\": \"tag36h11\",
\"id\": 7, \"corners\": [[x, y] x 4], \"size\": m (optional)}, raw pixels, in time order.
Odometry: a TUM file of body poses (6-DoF), or the folder CSV forms with --robot.
Without --anchor (or --prior) the first tag seen is the map's origin. --prior survey.yaml
refines a surveyed map (corrects its errors). Then: tagnav localize --map built.yaml")]
pub struct Args {
    /// Detections, JSON lines (see below).
    #[arg(long, conflicts_with_all = ["images", "bag"], required_unless_present_any = ["images", "bag"])]
    pub detections: Option<PathBuf>,
    /// A ROS 2 bag (MCAP), read as `localize --bag` reads it: images (or apriltag
    /// detection arrays), CameraInfo (else --camera), odometry (JointState with --robot,
    /// Odometry or TwistStamped), the camera mount from /tf_static (else --robot). Needs
    /// --anchor (the bag reader takes a tag map).
    #[arg(long, conflicts_with = "images", requires = "anchor")]
    pub bag: Option<PathBuf>,
    /// Bag: the image topic.
    #[arg(long, requires = "bag")]
    pub image_topic: Option<String>,
    /// Bag: the odometry topic.
    #[arg(long, requires = "bag")]
    pub odom_topic: Option<String>,
    /// Bag: apriltag_ros detections (AprilTagDetectionArray) to use instead of images.
    #[arg(long, requires = "bag")]
    pub detections_topic: Option<String>,
    /// The cameras of the detections: a Kalibr camchain.yaml (cam0, cam1, ... with their
    /// mounts), or one camera file (ROS camera_info or OpenCV YAML) mounted by --robot.
    #[arg(long, requires = "detections")]
    pub cameras: Option<PathBuf>,
    /// The camera's name in the detections file.
    #[arg(long, default_value = "cam0")]
    pub camera_name: String,
    /// Folder of images (as `localize`): stamps in times.csv or the file names.
    #[arg(long, requires = "camera", conflicts_with = "bag")]
    pub images: Option<PathBuf>,
    /// The camera of the images (ROS camera_info or OpenCV YAML).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Robot description (YAML): the camera mount base_from_camera, and the wheels for CSV odometry.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Odometry: TUM body poses (.tum/.txt) or CSV (t,left_ticks,right_ticks | t,v,w | t,x,y,yaw);
    /// with --bag, the bag's unless given.
    #[arg(long, required_unless_present = "bag")]
    pub odom: Option<PathBuf>,
    /// Known tags (a tag map YAML): held at their poses, they fix the map frame.
    #[arg(long)]
    pub anchor: Option<PathBuf>,
    /// A surveyed map (tag map YAML) to refine: its tags start at their poses and are held
    /// to them by their position_sigma (default 2 cm) and 3 degrees; its frame is the map's.
    #[arg(long)]
    pub prior: Option<PathBuf>,
    /// Tag size (m) for detections without one and tags not in the anchor.
    #[arg(long, allow_negative_numbers = true, value_parser = super::values::f64_in(1e-4, 100.0, " m"))]
    pub size: Option<f64>,
    /// Ground robot: the body stays on the floor plane (z, roll, pitch fixed).
    #[arg(long)]
    pub planar: bool,
    /// Take the odometry as it is: do not estimate its distance scale and heading drift
    /// with the map.
    #[arg(long)]
    pub no_odometry_calibration: bool,
    /// Corner noise (px, 1 sigma).
    #[arg(long, allow_negative_numbers = true, default_value_t = tagnav_mapping::config::DEFAULT_PIXEL_SIGMA,
          value_parser = super::values::f64_in(0.01, 100.0, " px"))]
    pub pixel_sigma: f64,
    /// Tag families to detect (with --images); default: the anchor's families, else tag36h11.
    #[arg(long, value_delimiter = ',')]
    pub family: Vec<String>,
    /// The built map (YAML).
    #[arg(long)]
    pub out: PathBuf,
    /// The report (JSON): per tag views, residuals, sigma; rejected tags; warnings.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// The keyframe trajectory map_from_body (TUM).
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// A reference map (a survey, the simulator's truth): print and report the built map's
    /// errors against it, as mapped and after the best rigid alignment.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// The map's plot (tags with 3-sigma ellipses, anchors, trajectory): PLOT.svg and
    /// PLOT.png; default beside --out (out/map.yaml -> out/map.svg, out/map.png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// No plot.
    #[arg(long, conflicts_with = "plot")]
    pub no_plot: bool,
}

/// A spinner on a terminal while the mapper runs (it reports no progress of its own).
fn spinner(what: &str) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_message(what.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    Some(bar)
}

/// Runs `tagnav map`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let t0 = std::time::Instant::now();
    let robot = match &args.robot {
        Some(p) => Some(tagnav_io::load_robot(p)?),
        None => None,
    };
    let reference = match &args.compare {
        Some(p) => Some(tagnav_io::load_tag_map(p)?),
        None => None,
    };
    let anchor = match &args.anchor {
        Some(p) => Some(tagnav_io::load_tag_map(p)?),
        None => None,
    };
    let prior = match &args.prior {
        Some(p) => Some(tagnav_io::load_tag_map(p)?),
        None => None,
    };
    let families = || -> anyhow::Result<Vec<TagFamilyKind>> {
        let mut families = Vec::new();
        for name in &args.family {
            let kind: TagFamilyKind = name.parse().with_context(|| format!("--family {name}"))?;
            families.push(kind);
        }
        if families.is_empty() {
            for t in anchor.iter().chain(prior.iter()).flat_map(|a| a.tags()) {
                if !families.contains(&t.family) {
                    families.push(t.family);
                }
            }
        }
        if families.is_empty() {
            families.push(TagFamilyKind::Tag36h11);
        }
        Ok(families)
    };
    let frames_bar =
        |done: usize, total: usize, bar: &mut Option<Option<indicatif::ProgressBar>>| {
            let b = bar
                .get_or_insert_with(|| super::sim::progress_bar(total as f64 / 10.0, "detecting"));
            if let Some(b) = b {
                b.set_position(done as u64);
                b.set_message(format!("{done}/{total} frames"));
            }
        };
    let mut bar = None;
    let mut bag_odometry = None;
    let (rig, observations, mut warnings, source) = if let Some(bag) = &args.bag {
        let Some(anchor_path) = &args.anchor else {
            anyhow::bail!("--bag needs --anchor (the bag reader takes a tag map)");
        };
        let paths = tagnav_io::BagPaths {
            bag: bag.clone(),
            map: anchor_path.clone(),
            camera: args.camera.clone(),
            robot: args.robot.clone(),
            gt: None,
            topics: tagnav_io::TopicChoice {
                image: args.image_topic.clone(),
                camera_info: None,
                odometry: args.odom_topic.clone(),
                detections: args.detections_topic.clone(),
                truth: None,
            },
            base_frame: None,
        };
        let inputs = read_bag(&paths, families()?, |d, t| frames_bar(d, t, &mut bar))
            .with_context(|| format!("reading {}", bag.display()))?;
        bag_odometry = Some(inputs.odometry);
        (
            inputs.rig,
            inputs.observations,
            inputs.warnings,
            bag.clone(),
        )
    } else if let Some(det) = &args.detections {
        let camera = args
            .cameras
            .as_ref()
            .context("--detections needs --cameras (the camera file of the detections)")?;
        let rig = rig_from_camera(camera, robot.as_ref(), &args.camera_name)?;
        let obs = read_detections(det, &rig)?;
        (rig, obs, Vec::new(), det.clone())
    } else {
        let (Some(images), Some(camera)) = (&args.images, &args.camera) else {
            anyhow::bail!(
                "give --detections FILE --cameras CAM, --images DIR --camera CAM, or --bag BAG"
            );
        };
        let rig = rig_from_camera(camera, robot.as_ref(), &args.camera_name)?;
        let (obs, w) = detect_folder(images, families()?, |d, t| frames_bar(d, t, &mut bar))?;
        (rig, obs, w, images.clone())
    };
    if let Some(Some(b)) = bar {
        b.finish_and_clear();
    }
    let (odometry, odom_name) = match (&args.odom, bag_odometry) {
        (Some(p), _) => (load_odometry(p, robot.as_ref())?, p.display().to_string()),
        (None, Some(o)) => (o, format!("{} (odometry)", source.display())),
        (None, None) => anyhow::bail!("give --odom (TUM body poses or the odometry CSV)"),
    };
    let config = MapperConfig {
        planar: args.planar,
        odometry_calibration: !args.no_odometry_calibration,
        pixel_sigma: args.pixel_sigma,
        default_tag_size: args.size,
        ..MapperConfig::default()
    };
    let bar = spinner(&format!("mapping {} views", observations.len()));
    let result = build_map_with_prior(
        &rig,
        &observations,
        &odometry,
        anchor.as_ref(),
        prior.as_ref(),
        &config,
    );
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let result =
        result.with_context(|| format!("mapping {} with {odom_name}", source.display()))?;
    warnings.extend(result.report.warnings.iter().cloned());
    let stats = |t: &tagnav_core::MappedTag| {
        let s = result
            .report
            .tags
            .iter()
            .find(|s| s.family == t.family && s.id == t.id)?;
        let mut covariance = [0.0; 36];
        for (k, v) in covariance.iter_mut().enumerate() {
            *v = s.covariance[(k / 6, k % 6)];
        }
        Some(TagMapStats {
            views: s.views,
            covariance,
        })
    };
    // every output is built before the first is written; each is written whole
    let map_text = tagnav_io::built_tag_map_yaml(&result.map, stats);
    let wall_s = t0.elapsed().as_secs_f64();
    let comparison = reference
        .as_ref()
        .and_then(|r| tagnav_mapping::compare_maps(&result.map, r));
    let report_text = serde_json::to_string_pretty(&serde_json::json!({
        "detections": source.display().to_string(),
        "odometry": odom_name,
        "anchor": args.anchor.as_ref().map(|p| p.display().to_string()),
        "prior": args.prior.as_ref().map(|p| p.display().to_string()),
        "config": config,
        "wall_s": wall_s,
        "comparison": comparison,
        "result": result.report,
    }))?;
    tagnav_io::write_atomic(&args.out, map_text.as_bytes())?;
    if let Some(p) = &args.report {
        tagnav_io::write_atomic(p, report_text.as_bytes())?;
    }
    if let Some(p) = &args.trajectory {
        tagnav_io::write_tum_se3(p, &result.trajectory)?;
    }
    let plot_files = if args.no_plot {
        None
    } else {
        let stem = args
            .plot
            .clone()
            .unwrap_or_else(|| args.out.with_extension(""));
        let title = format!(
            "{}: {} tags from {}",
            args.out.display(),
            result.map.len(),
            source.display()
        );
        let plot =
            tagnav::plots::map_plot::MapPlot::from_result(title, &result, reference.as_ref());
        Some(tagnav::plots::map_plot::write_map_plot(&plot, &stem)?)
    };
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let r = &result.report;
    for t in &r.rejected {
        eprintln!(
            "warning: tag {} {} ({} views) not mapped: {}",
            t.family, t.id, t.views, t.reason
        );
    }
    outln!(
        "{}: {} tags mapped ({} rejected) from {} frames ({} keyframes, {} views, {} segments), {} iterations, reprojection {:.3} px RMS, {:.2} s",
        args.out.display(),
        result.map.len(),
        r.rejected.len(),
        r.frames,
        r.keyframes,
        r.views,
        r.segments,
        r.iterations,
        r.rms_px,
        wall_s
    )?;
    if let Some([svg, png]) = &plot_files {
        outln!("plot: {} and {}", svg.display(), png.display())?;
    }
    if let Some(c) = &comparison {
        outln!(
            "against {}: {} tags, position error median {:.2} mm, max {:.2} mm, rotation max {:.3} deg, yaw max {:.3} deg; after the best rigid alignment median {:.2} mm, max {:.2} mm",
            args.compare.as_ref().map_or(String::new(), |p| p.display().to_string()),
            c.tags,
            1e3 * c.median_m,
            1e3 * c.max_m,
            c.max_rotation_deg,
            c.max_yaw_deg,
            1e3 * c.aligned_median_m,
            1e3 * c.aligned_max_m
        )?;
    }
    Ok(ExitCode::SUCCESS)
}
