#![cfg(feature = "ros")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `tagnav ros` in this process against RustDDS publishers and readers on the loopback
//! interface: `/initialpose` sets the filters, namespaces and frame prefixes keep two
//! robots on one domain apart. Bounded: each node stops 2 s after its last message (or
//! at a deadline), each recording is 3 s.

mod common;
use common::run as tagnav;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tagnav::ros::player::{load, BagPlayer, Played};
use tagnav::ros::{run, LiveConfig, LiveSummary, LiveTopics};
use tagnav_core::Se2;
use tagnav_io::ros::convert::{pose_to_se2, se2_to_pose};
use tagnav_io::ros::msg::{
    Header, Odometry, PoseWithCovariance, PoseWithCovarianceStamped, TFMessage, Time,
};
use tagnav_ros::{Node, NodeConfig, QosProfile, Subscription};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 3 s simulated bag, its map and robot.
fn recording(name: &str) -> (PathBuf, PathBuf, PathBuf) {
    let root = common::scratch("ros-live", name);
    let bag = root.join("run.mcap");
    let out = tagnav(&[
        "sim",
        "--world",
        "small-arena",
        "--driver",
        "circle",
        "--duration",
        "3",
        "--seed",
        "2",
        "--out",
        s(&root.join("sim")),
        "--export-bag",
        s(&bag),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (bag, root.join("run.map.yaml"), root.join("run.robot.yaml"))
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
        // each node took exactly its own robot's messages
        assert_eq!(
            s.frames_received,
            count(msgs, |m| matches!(m, Played::Image(_))),
            "robot{}",
            k + 1
        );
        assert_eq!(
            s.odometry_readings,
            count(msgs, |m| matches!(m, Played::Odometry(_))),
            "robot{}",
            k + 1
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
