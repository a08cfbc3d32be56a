#![cfg(feature = "ros")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `tagnav ros` in this process against RustDDS publishers and readers on the loopback
//! interface: `/initialpose` sets the filters, namespaces and frame prefixes keep two
//! robots on one domain apart. Bounded: each node stops 2 s after its last message (or
//! at a deadline), each recording is 3 s.

mod common;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tagnav::ros::player::{load, BagPlayer, Played};
use tagnav::ros::{run, LiveConfig, LiveSummary, LiveTopics};
use tagnav_core::Se2;
use tagnav_io::ros::convert::{pose_to_se2, se2_to_pose};
use tagnav_io::ros::msg::{
    Header, Odometry, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, TFMessage, Time,
};
use tagnav_ros::{Node, NodeConfig, QosProfile, Subscription};

/// A 3 s simulated bag, its map and robot.
fn recording(name: &str) -> (PathBuf, PathBuf, PathBuf) {
    let b = common::sim_bag(&common::scratch("ros-live", name));
    (b.bag, b.map, b.robot)
}

fn domain(k: u32) -> u16 {
    (10 + (std::process::id() % 40) * 2 + k) as u16
}

fn node_config(domain: u16, namespace: &str) -> NodeConfig {
    NodeConfig {
        domain,
        namespace: namespace.into(),
        interfaces: vec![std::net::Ipv4Addr::LOCALHOST.into()],
    }
}

/// The node's configuration: map and robot from files, sensors reliable (every message
/// counts), stops 2 s after its last message or after `duration` s.
fn live(domain: u16, namespace: &str, map: &Path, robot: &Path, duration: f64) -> LiveConfig {
    LiveConfig {
        node: node_config(domain, namespace),
        topics: LiveTopics::default(),
        map: tagnav_io::tag_map::load_tag_map(map).unwrap(),
        camera: None,
        rig: Vec::new(),
        node_name: "tagnav".into(),
        distro: tagnav_ros::discovery::GidSize::Jazzy,
        robot: Some(tagnav_io::robot::load_robot(robot).unwrap()),
        map_frame: "map".into(),
        odom_frame: "odom".into(),
        base_frame: tagnav_io::DEFAULT_BASE_FRAME.into(),
        frame_prefix: String::new(),
        sensor_qos: QosProfile::Reliable { depth: 50 },
        max_queued_frames: 200,
        duration_s: Some(duration),
        idle_exit_s: Some(2.0),
    }
}

fn spawn(config: LiveConfig) -> std::thread::JoinHandle<LiveSummary> {
    std::thread::spawn(move || run(config).unwrap())
}

/// Every sample waiting on `sub`.
fn drain<M: tagnav_io::RosMessage>(sub: &mut Subscription<M>, into: &mut Vec<M>) {
    while let Some(r) = sub.take() {
        into.push(r.unwrap().message);
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

fn near(a: &Se2, b: &Se2, tol: f64) -> bool {
    (a.x - b.x).abs() < tol && (a.y - b.y).abs() < tol && wrap(a.theta - b.theta).abs() < tol
}

fn stamp(t: f64) -> Time {
    Time::from_seconds(t).unwrap()
}

#[test]
fn initialpose_sets_the_filter_at_that_pose_with_that_covariance() {
    let (bag, map, robot) = recording("initialpose");
    let d = domain(0);
    let node = spawn(live(d, "", &map, &robot, 40.0));
    let player = BagPlayer::new(node_config(d, "")).unwrap();
    let test = Node::new(node_config(d, "")).unwrap();
    let initial = test
        .publish::<PoseWithCovarianceStamped>("initialpose", QosProfile::Default)
        .unwrap();
    let mut poses_sub = test
        .subscribe::<PoseWithCovarianceStamped>("tagnav/pose", QosProfile::Reliable { depth: 1000 })
        .unwrap();
    let mut tf_sub = test
        .subscribe::<TFMessage>("tf", QosProfile::Reliable { depth: 1000 })
        .unwrap();
    assert!(
        player.wait_for_reader(Duration::from_secs(20)),
        "the node did not match"
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while initial.matched() == 0 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(initial.matched() > 0, "the node does not read initialpose");

    // The bag's calibration and odometry, no images: no tag ever fixes the pose, so what
    // the node publishes comes from the initial pose and the odometry alone.
    let recorded = load(&bag).unwrap();
    let odometry: Vec<Odometry> = recorded
        .iter()
        .filter_map(|(_, m)| match m {
            Played::Odometry(o) => Some((**o).clone()),
            _ => None,
        })
        .collect();
    if let Some((_, m)) = recorded
        .iter()
        .find(|(_, m)| matches!(m, Played::CameraInfo(_)))
    {
        player.send(m).unwrap();
    }
    let (mut poses, mut tfs) = (Vec::new(), Vec::new());
    let send_odom = |o: &Odometry, t: f64| {
        let mut o = o.clone();
        o.header.stamp = stamp(t);
        player.send(&Played::Odometry(Box::new(o))).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    };
    // a third of the motion, then the robot stands 1.5 s, then moves on with the rest
    let third = odometry.len() / 3;
    let mut t = 0.0;
    for o in &odometry[..third] {
        t = o.header.stamp.to_seconds();
        send_odom(o, t);
    }
    let standing = odometry[third - 1].clone();
    let odom_at_stop = pose_to_se2(&standing.pose.pose).unwrap();
    // a pose in the odometry frame: refused (not the map frame)
    let mut wrong = PoseWithCovarianceStamped {
        header: Header::new(stamp(t), "odom"),
        pose: PoseWithCovariance {
            pose: se2_to_pose(&Se2::new(9.0, 9.0, 0.0)),
            covariance: [0.0; 36],
        },
    };
    wrong.pose.covariance[0] = 0.04;
    wrong.pose.covariance[7] = 0.09;
    wrong.pose.covariance[35] = 0.01;
    // x-y correlation too: the whole (x, y, yaw) block is taken
    wrong.pose.covariance[1] = 0.01;
    wrong.pose.covariance[6] = 0.01;
    let prior = Se2::new(1.25, -0.5, 0.75);
    let mut msg = wrong.clone();
    msg.header.frame_id = "map".into();
    msg.pose.pose = se2_to_pose(&prior);
    for k in 0..150 {
        t += 0.01;
        send_odom(&standing, t);
        if k == 30 {
            initial.send(&wrong).unwrap();
        }
        if k == 50 {
            initial.send(&msg).unwrap();
        }
        drain(&mut poses_sub, &mut poses);
    }
    let shift = t + 0.01 - odometry[third].header.stamp.to_seconds();
    for o in &odometry[third..] {
        send_odom(o, o.header.stamp.to_seconds() + shift);
        drain(&mut tf_sub, &mut tfs);
    }
    let summary = node.join().unwrap();
    drain(&mut poses_sub, &mut poses);
    drain(&mut tf_sub, &mut tfs);
    eprintln!("summary: {summary:?}");
    assert_eq!(summary.initial_poses, 1, "{summary:?}");
    assert_eq!(summary.frames_received, 0);
    // one pose: the initial pose (no tag was seen, no frame fused), with the covariance given
    assert_eq!(poses.len(), 1, "{} poses", poses.len());
    assert!(near(
        &pose_to_se2(&poses[0].pose.pose).unwrap(),
        &prior,
        1e-9
    ));
    let c = &poses[0].pose.covariance;
    for (i, expected) in [(0, 0.04), (7, 0.09), (35, 0.01), (1, 0.01), (6, 0.01)] {
        assert!(
            (c[i] - expected).abs() < 1e-9,
            "covariance[{i}] = {} for {expected}",
            c[i]
        );
    }
    // then, moving on: REP-105's map -> odom stays the initial pose's (the filter follows
    // the odometry from there), map_from_odom = prior * odom_from_base(stop)^-1
    let map_from_odom = prior * odom_at_stop.inverse();
    let moving: Vec<Se2> = tfs
        .iter()
        .flat_map(|m| m.transforms.iter())
        .filter(|t| t.header.frame_id == "map" && t.child_frame_id == "odom")
        .map(|t| {
            tagnav_io::ros::convert::transform_to_se3(&t.transform)
                .unwrap()
                .to_se2()
        })
        .collect();
    assert!(moving.len() > 100, "{} map -> odom", moving.len());
    for m in &moving {
        assert!(near(m, &map_from_odom, 1e-6), "{m:?} vs {map_from_odom:?}");
    }
    let last_odom = pose_to_se2(&odometry.last().unwrap().pose.pose).unwrap();
    let moved = odom_at_stop.inverse() * last_odom;
    assert!(moved.x.hypot(moved.y) > 0.3, "the robot moved {moved:?}");
}

#[test]
fn two_robots_in_two_namespaces_share_a_domain_and_not_their_topics() {
    let (bag, map, robot) = recording("namespaces");
    let d = domain(1);
    let mut configs = Vec::new();
    for ns in ["robot1", "robot2"] {
        let mut c = live(d, ns, &map, &robot, 40.0);
        c.frame_prefix = format!("{ns}/");
        configs.push(c);
    }
    let nodes: Vec<_> = configs.into_iter().map(spawn).collect();
    let players = [
        BagPlayer::new(node_config(d, "robot1")).unwrap(),
        BagPlayer::new(node_config(d, "robot2")).unwrap(),
    ];
    let test = Node::new(node_config(d, "")).unwrap();
    let mut tf_subs: Vec<Subscription<TFMessage>> = ["/robot1/tf", "/robot2/tf", "/tf"]
        .iter()
        .map(|t| {
            test.subscribe(t, QosProfile::Reliable { depth: 1000 })
                .unwrap()
        })
        .collect();
    let mut pose_subs: Vec<Subscription<PoseWithCovarianceStamped>> =
        ["/robot1/tagnav/pose", "/robot2/tagnav/pose", "/tagnav/pose"]
            .iter()
            .map(|t| {
                test.subscribe(t, QosProfile::Reliable { depth: 1000 })
                    .unwrap()
            })
            .collect();
    for p in &players {
        assert!(p.wait_for_reader(Duration::from_secs(20)), "no match");
    }
    let recorded = load(&bag).unwrap();
    // robot1 plays the whole recording, robot2 its first second only
    let cut = recorded[0].0 + 1.0;
    let short: Vec<_> = recorded.iter().filter(|(t, _)| *t < cut).cloned().collect();
    let [p1, p2] = players;
    let plays = [
        {
            let m = recorded.clone();
            std::thread::spawn(move || p1.play(&m, 1.0).unwrap())
        },
        {
            let m = short.clone();
            std::thread::spawn(move || p2.play(&m, 1.0).unwrap())
        },
    ];
    // what the readers hold is taken as it comes (a reader may forget a writer's samples
    // once the writer is gone)
    let mut tfs = vec![Vec::new(), Vec::new(), Vec::new()];
    let mut poses = vec![Vec::new(), Vec::new(), Vec::new()];
    let mut take = |tfs: &mut Vec<Vec<TFMessage>>, poses: &mut Vec<Vec<_>>| {
        for k in 0..3 {
            drain(&mut tf_subs[k], &mut tfs[k]);
            drain(&mut pose_subs[k], &mut poses[k]);
        }
    };
    while plays.iter().any(|p| !p.is_finished()) {
        take(&mut tfs, &mut poses);
        std::thread::sleep(Duration::from_millis(20));
    }
    let linger = Instant::now() + Duration::from_millis(1500);
    while Instant::now() < linger {
        take(&mut tfs, &mut poses);
        std::thread::sleep(Duration::from_millis(20));
    }
    for p in plays {
        p.join().unwrap();
    }
    let summaries: Vec<LiveSummary> = nodes.into_iter().map(|n| n.join().unwrap()).collect();
    take(&mut tfs, &mut poses);
    let count =
        |msgs: &[(f64, Played)], f: fn(&Played) -> bool| msgs.iter().filter(|(_, m)| f(m)).count();
    for (k, msgs) in [(0, &recorded), (1, &short)] {
        let s = &summaries[k];
        eprintln!("robot{}: {s:?}", k + 1);
        // each node took its own robot's messages and none of the other's (the other robot
        // plays 3x more or less of each); on a loaded machine the last few of a best-effort
        // stream may be lost before the node stops
        let within = |got: usize, sent: usize| got <= sent && got + 3 >= sent;
        let (frames, odometry) = (
            count(msgs, |m| matches!(m, Played::Image(_))),
            count(msgs, |m| matches!(m, Played::Odometry(_))),
        );
        assert!(
            within(s.frames_received, frames),
            "robot{}: {} frames received, {frames} sent",
            k + 1,
            s.frames_received
        );
        assert!(
            within(s.odometry_readings, odometry),
            "robot{}: {} odometry readings received, {odometry} sent",
            k + 1,
            s.odometry_readings
        );
        // the test's reader sees its robot's poses (those sent before it matched excepted)
        assert!(
            poses[k].len() <= s.poses_published && poses[k].len() + 3 >= s.poses_published,
            "robot{}: {} poses received, {} published",
            k + 1,
            poses[k].len(),
            s.poses_published
        );
        assert!(s.poses_published > 10, "robot{}: {s:?}", k + 1);
        // its transforms name its own frames, under the shared map
        let prefix = format!("robot{}/", k + 1);
        let pairs: Vec<(String, String)> = tfs[k]
            .iter()
            .flat_map(|m| m.transforms.iter())
            .map(|t| (t.header.frame_id.clone(), t.child_frame_id.clone()))
            .collect();
        assert!(!pairs.is_empty());
        assert!(
            pairs
                .iter()
                .all(|p| *p == ("map".to_string(), format!("{prefix}odom"))),
            "{pairs:?}"
        );
        assert!(poses[k].iter().all(|p| p.header.frame_id == "map"));
    }
    assert!(
        tfs[2].is_empty() && poses[2].is_empty(),
        "{} transforms, {} poses outside the namespaces",
        tfs[2].len(),
        poses[2].len()
    );
}

/// The recording's true poses (`/ground_truth`), in time order.
fn ground_truth(bag: &Path) -> Vec<(f64, Se2)> {
    let mut r = tagnav_io::bag::BagReader::open(bag).unwrap();
    let mut out = Vec::new();
    while let Some(m) = r.next_message() {
        let m = m.unwrap();
        if &*m.topic == "/ground_truth" {
            let p: PoseStamped = tagnav_io::from_cdr(&m.data).unwrap();
            out.push((p.header.stamp.to_seconds(), pose_to_se2(&p.pose).unwrap()));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

fn truth_at(truth: &[(f64, Se2)], t: f64) -> Se2 {
    let k = truth
        .partition_point(|(s, _)| *s < t)
        .clamp(1, truth.len() - 1);
    let ((t0, p0), (t1, p1)) = (truth[k - 1], truth[k]);
    p0.interpolate(&p1, ((t - t0) / (t1 - t0).max(1e-9)).clamp(0.0, 1.0))
}

#[test]
fn two_cameras_of_one_robot_are_fused_into_one_filter() {
    let (bag, map, robot_file) = recording("two-cameras");
    let robot = tagnav_io::robot::load_robot(&robot_file).unwrap();
    let recorded = load(&bag).unwrap();
    let truth = ground_truth(&bag);
    let info = recorded
        .iter()
        .find_map(|(_, m)| match m {
            Played::CameraInfo(c) => Some((**c).clone()),
            _ => None,
        })
        .unwrap();
    let camera = tagnav_io::ros::convert::camera_info_to_model(&info).unwrap();
    // A rear camera: the front one's mount turned half a turn about the base's z axis,
    // its frames rendered from the true poses by the simulator's renderer.
    let turn = tagnav_core::Se3::from_xyz_rpy(0.0, 0.0, 0.0, 0.0, 0.0, std::f64::consts::PI);
    let rear_mount = turn * robot.base_from_camera;
    let world = tagnav_sim::World::builtin("small-arena").unwrap();
    let sensor = tagnav_sim::SimConfig::default().sensor;
    let renderer =
        tagnav_sim::render::Renderer::new(&world, world.tags(), camera, sensor, 7).unwrap();
    let exposure = tagnav_sim::render::ExposureState::new(&sensor);
    let front_stop = recorded[0].0 + 1.5;
    let mut plan: Vec<(f64, &str, Played)> = Vec::new();
    let (mut front_frames, mut rear_frames) = (0, 0);
    for (t, m) in &recorded {
        match m {
            Played::Image(img) => {
                let stamp = img.header.stamp.to_seconds();
                // the front camera stops at 1.5 s, the rear one sees the whole run
                if *t < front_stop {
                    let mut f = img.clone();
                    f.header.frame_id = "front_optical".into();
                    plan.push((*t, "front/image_raw", Played::Image(f)));
                    front_frames += 1;
                }
                let cam = truth_at(&truth, stamp).to_se3() * rear_mount;
                let (gray, _) = renderer
                    .render(
                        &[cam, cam, cam],
                        exposure.gain(),
                        exposure.exposure(),
                        k_seed(stamp),
                    )
                    .unwrap();
                let h = Header::new(img.header.stamp, "rear_optical");
                plan.push((
                    *t,
                    "rear/image_raw",
                    Played::Image(tagnav_io::ros::convert::gray_to_image(&gray, h)),
                ));
                rear_frames += 1;
            }
            Played::CameraInfo(c) => {
                for (topic, frame) in [
                    ("front/camera_info", "front_optical"),
                    ("rear/camera_info", "rear_optical"),
                ] {
                    let mut c = (**c).clone();
                    c.header.frame_id = frame.into();
                    plan.push((*t, topic, Played::CameraInfo(Box::new(c))));
                }
            }
            Played::Odometry(_) => plan.push((*t, "odom", m.clone())),
            Played::TfStatic(_) => {}
        }
    }

    let d = domain(2);
    let mut config = live(d, "", &map, &robot_file, 40.0);
    config.topics.image = "front/image_raw".into();
    config.topics.camera_info = "front/camera_info".into();
    config.topics.more_cameras = vec![("rear/image_raw".into(), "rear/camera_info".into())];
    config.rig = vec![(camera, robot.base_from_camera), (camera, rear_mount)];
    let node = spawn(config);
    let test = Node::new(node_config(d, "")).unwrap();
    let q = QosProfile::Reliable { depth: 50 };
    let images: Vec<tagnav_ros::Publication<tagnav_io::ros::msg::Image>> =
        ["front/image_raw", "rear/image_raw"]
            .iter()
            .map(|t| test.publish(t, q).unwrap())
            .collect();
    let infos: Vec<tagnav_ros::Publication<tagnav_io::ros::msg::CameraInfo>> =
        ["front/camera_info", "rear/camera_info"]
            .iter()
            .map(|t| test.publish(t, q).unwrap())
            .collect();
    let odom = test.publish::<Odometry>("odom", q).unwrap();
    let mut pose_sub = test
        .subscribe::<PoseWithCovarianceStamped>("tagnav/pose", QosProfile::Reliable { depth: 1000 })
        .unwrap();
    let mut det_sub = test
        .subscribe::<tagnav_io::ros::msg::AprilTagDetectionArray>(
            "tagnav/detections",
            QosProfile::Reliable { depth: 1000 },
        )
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while (images.iter().any(|p| p.matched() == 0) || odom.matched() == 0)
        && Instant::now() < deadline
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        images.iter().all(|p| p.matched() > 0),
        "the node did not match"
    );
    std::thread::sleep(Duration::from_millis(500));
    let (mut poses, mut dets) = (Vec::new(), Vec::new());
    let start = Instant::now();
    let t0 = plan[0].0;
    for (t, topic, m) in &plan {
        let due = start + Duration::from_secs_f64(t - t0);
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        let k = usize::from(topic.starts_with("rear"));
        match m {
            Played::Image(x) => images[k].send(x).unwrap(),
            Played::CameraInfo(x) => infos[k].send(x).unwrap(),
            Played::Odometry(x) => odom.send(x).unwrap(),
            Played::TfStatic(_) => {}
        }
        drain(&mut pose_sub, &mut poses);
        drain(&mut det_sub, &mut dets);
    }
    let linger = Instant::now() + Duration::from_millis(1500);
    while Instant::now() < linger {
        drain(&mut pose_sub, &mut poses);
        drain(&mut det_sub, &mut dets);
        std::thread::sleep(Duration::from_millis(20));
    }
    let summary = node.join().unwrap();
    eprintln!("summary: {summary:?}");
    // every frame of both cameras went through the one filter
    assert_eq!(
        summary.frames_processed,
        front_frames + rear_frames,
        "{summary:?}"
    );
    let seen = |frame: &str| {
        dets.iter()
            .filter(|d: &&tagnav_io::ros::msg::AprilTagDetectionArray| {
                d.header.frame_id == frame && !d.detections.is_empty()
            })
            .count()
    };
    let (front_seen, rear_seen) = (seen("front_optical"), seen("rear_optical"));
    eprintln!(
        "frames with tags: front {front_seen} of {front_frames}, rear {rear_seen} of {rear_frames} ({} detection messages, frames {:?}; {} poses)",
        dets.len(),
        dets.iter().map(|d| d.header.frame_id.clone()).collect::<std::collections::BTreeSet<_>>(),
        poses.len()
    );
    assert!(
        front_seen > 10 && rear_seen > 20,
        "front {front_seen}, rear {rear_seen}"
    );
    // after the front camera stopped, the rear camera alone keeps the estimate on the
    // truth (its own mount), and the covariance small
    let after: Vec<f64> = poses
        .iter()
        .filter(|p| p.header.stamp.to_seconds() > front_stop + 0.2)
        .map(|p| {
            let e = pose_to_se2(&p.pose.pose).unwrap();
            let g = truth_at(&truth, p.header.stamp.to_seconds());
            (e.x - g.x).hypot(e.y - g.y)
        })
        .collect();
    assert!(
        after.len() > 20,
        "{} poses after the front camera stopped",
        after.len()
    );
    let worst = after.iter().cloned().fold(0.0, f64::max);
    let last = poses.last().unwrap();
    eprintln!(
        "rear camera alone: {} poses, largest error {:.1} mm, last sd x {:.1} mm",
        after.len(),
        1e3 * worst,
        1e3 * last.pose.covariance[0].sqrt()
    );
    assert!(
        worst < 0.03,
        "largest error {worst} m with the rear camera alone"
    );
    assert!(last.pose.covariance[0] < 0.02f64.powi(2));
}

/// A frame's noise seed from its stamp.
fn k_seed(stamp: f64) -> u64 {
    (stamp * 1e6).round() as u64
}
