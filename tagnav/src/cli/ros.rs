//! `tagnav ros`: the localizer as a ROS 2 node, next to a robot's own stack (camera
//! driver, wheel odometry, Nav2), without a ROS install. See `tagnav::ros`.

use super::out::outln;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav::ros::{run, LiveConfig, LiveTopics};
use tagnav_ros::{NodeConfig, QosProfile};

/// Arguments of `tagnav ros`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:
  tagnav ros --map map.yaml
  tagnav ros --map map.yaml --camera cam.yaml --robot robot.yaml --domain 7 --namespace robot1
  tagnav ros --map map.yaml --namespace robot2 --frame-prefix robot2/ --tf-topic /tf --tf-static-topic /tf_static
  tagnav ros --map map.yaml --camera-topic front_camera --camera-topic rear_camera --rig camchain.yaml
  tagnav ros --map map.yaml --image-topic camera/image_raw/compressed --compressed \\
             --odom-topic joint_states --joint-states --robot robot.yaml

Subscribes (sensor-data QoS: best effort, keep last 5; --reliable for reliable): the images,
the CameraInfo (unless --camera), the odometry (nav_msgs/Odometry, or JointState with
--joint-states and the wheels of --robot) and tf_static (transient local: the mount
base_link -> camera frame, unless --robot), and initialpose (PoseWithCovarianceStamped in the
map frame, RViz's 2D Pose Estimate: the filters are set to that pose and covariance).
Publishes tf map -> odom (REP-105), tagnav/pose (PoseWithCovarianceStamped),
tagnav/detections (AprilTagDetectionArray), tagnav/tag_map (MarkerArray, transient local)
and diagnostics. Every topic name is relative by default and resolves under --namespace
(/robot1/tf, /robot1/odom, ...: one robot per namespace, as Nav2's multi-robot launch does);
robots sharing one /tf tree give --tf-topic /tf --tf-static-topic /tf_static and a
--frame-prefix (robot1/odom, robot1/base_link; map stays shared unless --map-frame).
Several cameras of one robot: --camera-topic NAME repeated (NAME/image_raw, NAME/camera_info;
mounts from tf_static, or every calibration and mount from --rig camchain.yaml), each frame
fused into the one filter. The node shows in ros2 node list (--node-name, --ros-distro).
Check with: ros2 topic echo /tagnav/pose")]
pub struct Args {
    /// Tag map (YAML).
    #[arg(long)]
    pub map: PathBuf,
    /// Camera calibration (ROS camera_info or OpenCV YAML); else the CameraInfo topic.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Robot description (YAML: camera mount, wheels); else TurtleBot 2's wheels and the mount from /tf_static.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// DDS domain (ROS_DOMAIN_ID), 0..=232.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=232))]
    pub domain: u16,
    /// Use only this network interface (its address; repeatable), e.g. 127.0.0.1 to stay on this machine.
    #[arg(long)]
    pub interface: Vec<std::net::IpAddr>,
    /// Namespace of the relative topic names.
    #[arg(long, default_value = "")]
    pub namespace: String,
    /// Image topic.
    #[arg(long, default_value = "camera/image_raw")]
    pub image_topic: String,
    /// A camera of the robot by its namespace (repeatable: a multi-camera rig, every camera's frames fused into the one filter): NAME/image_raw (NAME/image_raw/compressed with --compressed) and NAME/camera_info; replaces --image-topic and --camera-info-topic.
    #[arg(long, conflicts_with_all = ["image_topic", "camera_info_topic"])]
    pub camera_topic: Vec<String>,
    /// The cameras' calibrations and mounts on the base (a Kalibr camchain.yaml, cam0, cam1, ... in the order of --camera-topic; T_cam_imu is camera_from_base); else each camera's CameraInfo and /tf_static.
    #[arg(long, conflicts_with = "camera")]
    pub rig: Option<PathBuf>,
    /// The image topic carries sensor_msgs/CompressedImage (jpeg, png).
    #[arg(long)]
    pub compressed: bool,
    /// CameraInfo topic.
    #[arg(long, default_value = "camera/camera_info")]
    pub camera_info_topic: String,
    /// Odometry topic (nav_msgs/Odometry; JointState with --joint-states).
    #[arg(long, default_value = "odom")]
    pub odom_topic: String,
    /// The odometry topic is sensor_msgs/JointState (wheel angles; tagnav then publishes odom -> base_link too).
    #[arg(long)]
    pub joint_states: bool,
    /// No odometry: tags alone.
    #[arg(long, conflicts_with_all = ["joint_states"])]
    pub no_odom: bool,
    /// Static transforms topic (relative: under the namespace; /tf_static to share the tree).
    #[arg(long, default_value = "tf_static")]
    pub tf_static_topic: String,
    /// Where map -> odom goes (relative: under the namespace; /tf to share the tree).
    #[arg(long, default_value = "tf")]
    pub tf_topic: String,
    /// Poses that (re)start the filters (PoseWithCovarianceStamped in the map frame: RViz's "2D Pose Estimate").
    #[arg(long, default_value = "initialpose")]
    pub initial_pose_topic: String,
    /// The estimate's topic.
    #[arg(long, default_value = "tagnav/pose")]
    pub pose_topic: String,
    /// The node's health (diagnostic_msgs/DiagnosticArray).
    #[arg(long, default_value = "diagnostics")]
    pub diagnostics_topic: String,
    /// The map frame (shared by the robots: no prefix).
    #[arg(long, default_value = "map")]
    pub map_frame: String,
    /// The odometry frame (after --frame-prefix).
    #[arg(long, default_value = "odom")]
    pub odom_frame: String,
    /// The robot's base frame (after --frame-prefix; the camera mount is looked up from it).
    #[arg(long, default_value = tagnav_io::DEFAULT_BASE_FRAME)]
    pub base_frame: String,
    /// Put before the odometry and base frames (and the camera's, when no message names it): robot1/ gives robot1/odom, robot1/base_link.
    #[arg(long, default_value = "")]
    pub frame_prefix: String,
    /// Subscribe to the sensors reliably (keep last 50) instead of best effort.
    #[arg(long)]
    pub reliable: bool,
    /// Frames that may wait while one is processed (a newer frame pushes the oldest out).
    #[arg(long, default_value_t = tagnav::ros::MAX_QUEUED_FRAMES, value_parser = super::values::count_in(1, 1000, ""))]
    pub queue: usize,
    /// Stop after this many seconds.
    #[arg(long, value_parser = super::values::f64_in(0.0, 1e9, " s"), allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Stop after this many seconds without any message (once one came).
    #[arg(long, value_parser = super::values::f64_in(0.0, 1e9, " s"), allow_negative_numbers = true)]
    pub idle_exit: Option<f64>,
    /// The node's name in `ros2 node list`.
    #[arg(long, default_value = "tagnav")]
    pub node_name: String,
    /// The ROS 2 distribution whose ros_discovery_info layout to announce the node in (humble: 24-byte gids; jazzy: 16, also Iron, Kilted, Rolling).
    #[arg(long, default_value = "jazzy", value_parser = ["jazzy", "humble"])]
    pub ros_distro: String,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The gid layout of a `--ros-distro` name.
pub fn distro(name: &str) -> tagnav_ros::discovery::GidSize {
    match name {
        "humble" => tagnav_ros::discovery::GidSize::Humble,
        _ => tagnav_ros::discovery::GidSize::Jazzy,
    }
}

/// Runs `tagnav ros`.
pub fn run_cmd(args: Args) -> anyhow::Result<ExitCode> {
    let map = tagnav_io::tag_map::load_tag_map(&args.map)?;
    let camera = args
        .camera
        .as_deref()
        .map(tagnav_io::camera::load_camera)
        .transpose()?;
    let robot = args
        .robot
        .as_deref()
        .map(tagnav_io::robot::load_robot)
        .transpose()?;
    let rig = match &args.rig {
        Some(path) => tagnav_io::read_camchain(path)?
            .cameras
            .into_iter()
            .map(|c| (c.model, c.body_from_camera))
            .collect(),
        None => Vec::new(),
    };
    let mut cameras: Vec<(String, String)> = args
        .camera_topic
        .iter()
        .map(|name| {
            let name = name.trim_end_matches('/');
            let image = if args.compressed {
                format!("{name}/image_raw/compressed")
            } else {
                format!("{name}/image_raw")
            };
            (image, format!("{name}/camera_info"))
        })
        .collect();
    if cameras.is_empty() {
        cameras.push((args.image_topic.clone(), args.camera_info_topic.clone()));
    }
    if !rig.is_empty() && rig.len() != cameras.len() {
        anyhow::bail!(
            "{}: {} cameras, but {} camera topics (--camera-topic)",
            args.rig
                .as_deref()
                .map_or(String::new(), |p| p.display().to_string()),
            rig.len(),
            cameras.len()
        );
    }
    let config = LiveConfig {
        rig,
        node_name: args.node_name.clone(),
        distro: distro(&args.ros_distro),
        node: NodeConfig {
            domain: args.domain,
            namespace: args.namespace.clone(),
            interfaces: args.interface.clone(),
        },
        topics: LiveTopics {
            image: cameras[0].0.clone(),
            more_cameras: cameras[1..].to_vec(),
            compressed: args.compressed,
            camera_info: cameras[0].1.clone(),
            odometry: (!args.no_odom).then(|| args.odom_topic.clone()),
            joint_states: args.joint_states,
            tf_static: args.tf_static_topic.clone(),
            initial_pose: args.initial_pose_topic.clone(),
            tf: args.tf_topic.clone(),
            pose: args.pose_topic.clone(),
            diagnostics: args.diagnostics_topic.clone(),
            ..LiveTopics::default()
        },
        map,
        camera,
        robot,
        map_frame: args.map_frame.clone(),
        odom_frame: args.odom_frame.clone(),
        base_frame: args.base_frame.clone(),
        frame_prefix: args.frame_prefix.clone(),
        sensor_qos: if args.reliable {
            QosProfile::Reliable { depth: 50 }
        } else {
            QosProfile::SensorData
        },
        max_queued_frames: args.queue,
        duration_s: args.duration,
        idle_exit_s: args.idle_exit,
    };
    let summary = run(config)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&summary)?)?;
    } else {
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} ms"));
        outln!(
            "frames: {} received, {} processed, {} dropped; odometry readings: {}; poses published: {}; restarts: {}; warnings: {}",
            summary.frames_received,
            summary.frames_processed,
            summary.frames_dropped,
            summary.odometry_readings,
            summary.poses_published,
            summary.restarts,
            summary.warnings
        )?;
        outln!(
            "latency image arrival -> pose published: median {}, p99 {}, max {}",
            ms(summary.latency_median_ms),
            ms(summary.latency_p99_ms),
            ms(summary.latency_max_ms)
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `tagnav ros-bench`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:
  tagnav ros-bench                 # 20 s of 640x480 frames at 30 Hz
  tagnav ros-bench --seconds 60 --json

Simulates a run (tagnav sim --export-bag), plays its images, calibration and odometry in
real time over DDS on 127.0.0.1 (reliable, so that every frame arrives) to a tagnav ros
node in the same process, and prints the latency from each image's arrival at the node to
its pose's publication: median, 99th percentile and largest, with the frames dropped.")]
pub struct BenchArgs {
    /// Seconds to play (30 frames a second); past 20 s the 20 s recording is played again,
    /// its stamps shifted so that the clock goes on (each loop's start is an odometry jump).
    #[arg(long, default_value_t = 20.0, value_parser = super::values::f64_in(1.0, 600.0, " s"), allow_negative_numbers = true)]
    pub seconds: f64,
    /// Simulated world.
    #[arg(long, default_value = "small-arena")]
    pub world: String,
    /// Print the node's summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `tagnav ros-bench`.
pub fn bench(args: BenchArgs) -> anyhow::Result<ExitCode> {
    use anyhow::Context;
    use tagnav::ros::player::{load, BagPlayer};
    let dir = std::env::temp_dir().join(format!("tagnav-ros-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let bag = dir.join("run.mcap");
    let exe = std::env::current_exe().context("finding the tagnav binary")?;
    let sim = std::process::Command::new(exe)
        .args([
            "sim",
            "--world",
            &args.world,
            "--driver",
            "circle",
            "--seed",
            "1",
        ])
        .arg("--duration")
        .arg(args.seconds.min(BENCH_BAG_S).to_string())
        .arg("--out")
        .arg(dir.join("sim"))
        .arg("--export-bag")
        .arg(&bag)
        .output()
        .context("running tagnav sim")?;
    anyhow::ensure!(
        sim.status.success(),
        "tagnav sim failed: {}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let map = tagnav_io::tag_map::load_tag_map(&dir.join("run.map.yaml"))?;
    let robot = tagnav_io::robot::load_robot(&dir.join("run.robot.yaml"))?;
    let messages = load(&bag)?;
    let domain = 200 + (std::process::id() % 30) as u16;
    let node = NodeConfig {
        domain,
        namespace: String::new(),
        interfaces: vec![std::net::Ipv4Addr::LOCALHOST.into()],
    };
    let config = LiveConfig {
        node: node.clone(),
        topics: LiveTopics::default(),
        map,
        camera: None,
        rig: Vec::new(),
        node_name: "tagnav".into(),
        distro: tagnav_ros::discovery::GidSize::default(),
        robot: Some(robot),
        map_frame: "map".into(),
        odom_frame: "odom".into(),
        base_frame: tagnav_io::DEFAULT_BASE_FRAME.into(),
        frame_prefix: String::new(),
        sensor_qos: QosProfile::Reliable { depth: 50 },
        max_queued_frames: tagnav::ros::MAX_QUEUED_FRAMES,
        duration_s: Some(args.seconds + 60.0),
        idle_exit_s: Some(2.0),
    };
    let node_thread = std::thread::spawn(move || run(config));
    let player = BagPlayer::new(node)?;
    anyhow::ensure!(
        player.wait_for_reader(std::time::Duration::from_secs(30)),
        "the node did not subscribe within 30 s"
    );
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let sampler = {
        let stop = stop.clone();
        std::thread::spawn(move || sample_resources(&stop))
    };
    let loops = (args.seconds / BENCH_BAG_S).ceil().max(1.0) as usize;
    let bag_s = args.seconds.min(BENCH_BAG_S);
    for k in 0..loops {
        player.play_shifted(&messages, 1.0, k as f64 * bag_s)?;
    }
    let summary = node_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the node's thread stopped"))??;
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let resources = sampler.join().unwrap_or_default();
    let _ = std::fs::remove_dir_all(&dir);
    if args.json {
        let mut v = serde_json::to_value(&summary)?;
        v["resources"] = serde_json::json!(resources
            .iter()
            .map(|(t, rss, cpu)| serde_json::json!({"t_s": t, "rss_mib": rss, "cpu_percent": cpu}))
            .collect::<Vec<_>>());
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(ExitCode::SUCCESS);
    }
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} ms"));
    outln!(
        "{:.0} s at 30 Hz, 640x480 mono8 over DDS (127.0.0.1): {} frames received, {} processed, {} dropped",
        args.seconds,
        summary.frames_received,
        summary.frames_processed,
        summary.frames_dropped
    )?;
    outln!(
        "latency image arrival -> pose published: median {}, p99 {}, max {} (goal: at most 33 ms)",
        ms(summary.latency_median_ms),
        ms(summary.latency_p99_ms),
        ms(summary.latency_max_ms)
    )?;
    for (t, rss, cpu) in &resources {
        outln!("at {t:>5.0} s: resident memory {rss:.1} MiB, CPU {cpu:.0} % of one core over the last {RESOURCE_PERIOD_S:.0} s")?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Length of the recording `ros-bench` plays (again and again past it), s.
const BENCH_BAG_S: f64 = 20.0;
/// How often `ros-bench` samples the process's memory and CPU (s).
const RESOURCE_PERIOD_S: f64 = 30.0;

/// `(seconds since start, resident MiB, CPU % of one core since the last sample)` of this
/// process every [`RESOURCE_PERIOD_S`] until `stop` (Linux `/proc`; nothing elsewhere).
fn sample_resources(stop: &std::sync::atomic::AtomicBool) -> Vec<(f64, f64, f64)> {
    let rss = || -> Option<f64> {
        let s = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
        let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb / 1024.0)
    };
    // utime + stime in clock ticks (fields 14 and 15; USER_HZ is 100 on Linux)
    let cpu = || -> Option<f64> {
        let s = std::fs::read_to_string("/proc/self/stat").ok()?;
        let rest = &s[s.rfind(')')? + 2..];
        let f: Vec<&str> = rest.split_whitespace().collect();
        Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
    };
    let start = std::time::Instant::now();
    let mut out = Vec::new();
    let mut last = (0.0, cpu().unwrap_or(0.0));
    let mut next = RESOURCE_PERIOD_S;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(std::time::Duration::from_millis(200));
        let t = start.elapsed().as_secs_f64();
        if t >= next {
            next += RESOURCE_PERIOD_S;
            if let (Some(r), Some(c)) = (rss(), cpu()) {
                out.push((t, r, 100.0 * (c - last.1) / (t - last.0)));
                last = (t, c);
            }
        }
    }
    out
}
