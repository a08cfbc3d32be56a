#![cfg(feature = "ros")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The whole loop on one machine: `tagnav sim --ros` (the simulated robot, real time) and
//! `tagnav ros` (the localizer, calibration from CameraInfo, mount from /tf_static), two
//! processes on the loopback interface; this test reads the simulator's ground truth and
//! tagnav's pose, and sends `cmd_vel`. Bounded: 9 simulated seconds, the node stops 2 s
//! after the simulator.

mod common;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use tagnav_core::Se2;
use tagnav_io::ros::convert::pose_to_se2;
use tagnav_io::ros::msg::{PoseStamped, PoseWithCovarianceStamped, Twist, Vector3};
use tagnav_ros::{Node, NodeConfig, QosProfile, Subscription};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

fn drain<M: tagnav_io::RosMessage>(sub: &mut Subscription<M>, into: &mut Vec<M>) {
    while let Some(r) = sub.take() {
        into.push(r.unwrap().message);
    }
}

fn finish(mut child: Child, within: Duration) -> Output {
    let deadline = Instant::now() + within;
    while child.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    if child.try_wait().unwrap().is_none() {
        child.kill().unwrap();
    }
    child.wait_with_output().unwrap()
}

/// The true pose at `t`, interpolated between the truth samples around it.
fn truth_at(truth: &[(f64, Se2)], t: f64) -> Option<Se2> {
    let k = truth.partition_point(|(s, _)| *s < t);
    let (t1, p1) = truth.get(k)?;
    let (t0, p0) = truth.get(k.checked_sub(1)?)?;
    let a = (t - t0) / (t1 - t0).max(1e-9);
    Some(Se2::new(
        p0.x + a * (p1.x - p0.x),
        p0.y + a * (p1.y - p0.y),
        p0.theta + a * wrap(p1.theta - p0.theta),
    ))
}

#[test]
fn sim_ros_and_tagnav_ros_close_the_loop_and_cmd_vel_drives_the_robot() {
    let root = common::scratch("ros-sim", "loop");
    let domain = (95 + std::process::id() % 5).to_string();
    let sim_dir = root.join("sim");
    let sim = Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args([
            "sim",
            "--ros",
            "--world",
            "small-arena",
            "--driver",
            "circle",
            "--duration",
            "9",
            "--seed",
            "3",
            "--domain",
            &domain,
            "--interface",
            "127.0.0.1",
            "--json",
            "--out",
        ])
        .arg(&sim_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let map = sim_dir.join("map.yaml");
    let deadline = Instant::now() + Duration::from_secs(20);
    while !map.exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(map.exists(), "sim --ros wrote no map.yaml");
    let node = Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args([
            "ros",
            "--map",
            s(&map),
            "--domain",
            &domain,
            "--interface",
            "127.0.0.1",
            "--idle-exit",
            "2",
            "--duration",
            "40",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let test = Node::new(NodeConfig {
        domain: domain.parse().unwrap(),
        namespace: String::new(),
        interfaces: vec![std::net::Ipv4Addr::LOCALHOST.into()],
    })
    .unwrap();
    let mut truth_sub: Subscription<PoseStamped> = test
        .subscribe("ground_truth", QosProfile::Reliable { depth: 5000 })
        .unwrap();
    let mut pose_sub: Subscription<PoseWithCovarianceStamped> = test
        .subscribe("tagnav/pose", QosProfile::Reliable { depth: 1000 })
        .unwrap();
    let cmd = test
        .publish::<Twist>("cmd_vel", QosProfile::Default)
        .unwrap();
    let (mut truth_msgs, mut poses) = (Vec::new(), Vec::new());
    // once tagnav localizes, 1.5 s more of the circle, then 2 s of turning in place at
    // 0.6 rad/s (10 Hz), then no command: the robot stops
    const W: f64 = 0.6;
    let mut first_pose: Option<Instant> = None;
    let mut sent = 0;
    let mut next_cmd = Instant::now();
    let end = Instant::now() + Duration::from_secs(40);
    while Instant::now() < end {
        drain(&mut truth_sub, &mut truth_msgs);
        drain(&mut pose_sub, &mut poses);
        if first_pose.is_none() && !poses.is_empty() {
            first_pose = Some(Instant::now());
        }
        if let Some(t0) = first_pose {
            let since = t0.elapsed().as_secs_f64();
            if (1.5..3.5).contains(&since) && Instant::now() >= next_cmd {
                cmd.send(&Twist {
                    linear: Vector3::default(),
                    angular: Vector3 {
                        x: 0.0,
                        y: 0.0,
                        z: W,
                    },
                })
                .unwrap();
                sent += 1;
                next_cmd = Instant::now() + Duration::from_millis(100);
            }
        }
        std::thread::sleep(Duration::from_millis(10));
        if truth_msgs
            .last()
            .is_some_and(|m: &PoseStamped| m.header.stamp.to_seconds() >= 8.99)
        {
            break;
        }
    }
    let sim_out = finish(sim, Duration::from_secs(20));
    let sim_err = String::from_utf8_lossy(&sim_out.stderr).to_string();
    assert!(sim_out.status.success(), "sim --ros failed:\n{sim_err}");
    let node_out = finish(node, Duration::from_secs(20));
    let node_err = String::from_utf8_lossy(&node_out.stderr).to_string();
    assert!(node_out.status.success(), "tagnav ros failed:\n{node_err}");
    drain(&mut pose_sub, &mut poses);
    let sim_summary: serde_json::Value = serde_json::from_slice(&sim_out.stdout).unwrap();
    let summary: serde_json::Value = serde_json::from_slice(&node_out.stdout).unwrap();
    eprintln!("sim: {sim_summary}\nnode: {summary}");

    let truth: Vec<(f64, Se2)> = truth_msgs
        .iter()
        .map(|m| (m.header.stamp.to_seconds(), pose_to_se2(&m.pose).unwrap()))
        .collect();
    assert!(truth.len() > 1000, "{} truth samples", truth.len());

    // tagnav's poses against the simulator's truth at their stamps
    let mut errors: Vec<f64> = poses
        .iter()
        .filter_map(|p| {
            let t = p.header.stamp.to_seconds();
            let e = pose_to_se2(&p.pose.pose).unwrap();
            truth_at(&truth, t).map(|g| (e.x - g.x).hypot(e.y - g.y))
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let frames = sim_summary["frames"].as_u64().unwrap() as usize;
    assert!(
        errors.len() as f64 >= 0.5 * frames as f64,
        "{} poses compared for {frames} frames published\n{node_err}",
        errors.len()
    );
    let median = errors[errors.len() / 2];
    let p90 = errors[(errors.len() * 9) / 10];
    eprintln!(
        "{} poses against the truth: median {:.2} mm, 90th percentile {:.2} mm, max {:.2} mm",
        errors.len(),
        1e3 * median,
        1e3 * p90,
        1e3 * errors[errors.len() - 1]
    );
    assert!(
        median < 0.05 && p90 < 0.10,
        "median {median} m, p90 {p90} m"
    );

    // cmd_vel drove the robot: a turn in place at W (the circle driver never stands), then,
    // once the commands stopped, it stood still to the end
    assert!(sent >= 15, "{sent} commands sent");
    assert!(sim_summary["cmd_vel_received"].as_u64().unwrap() >= 15);
    let dt = 1.0 / 150.0;
    let still = |a: &Se2, b: &Se2| (a.x - b.x).hypot(a.y - b.y) < 1e-5;
    let turning: Vec<usize> = (1..truth.len())
        .filter(|&k| {
            still(&truth[k - 1].1, &truth[k].1)
                && (wrap(truth[k].1.theta - truth[k - 1].1.theta) - W * dt).abs() < 0.2 * W * dt
        })
        .collect();
    let turn_s = turning.len() as f64 * dt;
    let turned: f64 = turning
        .iter()
        .map(|&k| wrap(truth[k].1.theta - truth[k - 1].1.theta))
        .sum();
    // the steps the simulator says cmd_vel drove (2 s of commands, fewer simulated seconds
    // if the machine is too busy for real time), turning in place at W
    let driven = sim_summary["cmd_vel_steps"].as_u64().unwrap() as f64;
    eprintln!(
        "turned {turned:.3} rad in place over {turn_s:.2} s ({driven} steps driven by cmd_vel)"
    );
    assert!(turn_s >= 0.5, "{turn_s} s turning in place");
    // (the first steps of each command ramp up to the rate: the robot's acceleration limit)
    assert!(
        turning.len() as f64 >= 0.7 * driven && turning.len() as f64 <= driven + 5.0,
        "{} steps turning in place, {driven} driven by cmd_vel",
        turning.len()
    );
    assert!(
        (turned - W * turn_s).abs() < 0.05,
        "{turned} rad in {turn_s} s"
    );
    // the last second: the robot stands
    let last = truth.last().unwrap();
    let a_second_before = truth_at(&truth, last.0 - 1.0).unwrap();
    assert!(
        still(&a_second_before, &last.1) && wrap(a_second_before.theta - last.1.theta).abs() < 1e-6,
        "moving at the end: {a_second_before:?} -> {:?}",
        last.1
    );
}
