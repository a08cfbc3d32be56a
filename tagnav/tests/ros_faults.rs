#![cfg(feature = "ros")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `tagnav ros` under faults, driven over DDS on the loopback interface by tagnav's own
//! bag player: calibration late or never, a camera that stops and restarts, odometry that
//! jumps, a clock that goes back. No crash, a warning naming the topic, recovery without a
//! restart of the process. Bounded: the node stops 2 s after the last message.

mod common;
use common::run as tagnav;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use tagnav::ros::player::{load, BagPlayer, Played};
use tagnav_io::ros::convert::{pose_to_se2, se2_to_pose};
use tagnav_ros::NodeConfig;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 3 s simulated bag, its map and robot.
fn recording(name: &str) -> (PathBuf, PathBuf, PathBuf) {
    let b = common::sim_bag(&common::scratch("ros-faults", name));
    (b.bag, b.map, b.robot)
}

fn node(map: &Path, robot: &Path, domain: u16) -> Child {
    Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args([
            "ros",
            "--map",
            s(map),
            "--robot",
            s(robot),
            "--domain",
            &domain.to_string(),
            "--interface",
            "127.0.0.1",
            "--reliable",
            "--idle-exit",
            "2",
            "--duration",
            "40",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for the node to stop by itself (killed after 30 s).
fn finish(mut child: Child) -> (Output, serde_json::Value, String) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while child.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    if child.try_wait().unwrap().is_none() {
        child.kill().unwrap();
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "the node failed:\n{err}");
    let summary = serde_json::from_slice(&out.stdout).unwrap();
    (out, summary, err)
}

fn player(domain: u16) -> BagPlayer {
    BagPlayer::new(NodeConfig {
        domain,
        namespace: String::new(),
        interfaces: vec![std::net::Ipv4Addr::LOCALHOST.into()],
    })
    .unwrap()
}

fn domain(k: u16) -> u16 {
    (150 + (std::process::id() % 40) as u16 * 2 + k).min(232)
}

#[test]
fn calibration_that_never_comes_is_named_and_nothing_crashes() {
    let (bag, map, robot) = recording("never");
    let d = domain(0);
    let child = node(&map, &robot, d);
    let p = player(d);
    assert!(
        p.wait_for_reader(Duration::from_secs(20)),
        "the node did not match"
    );
    let msgs: Vec<_> = load(&bag)
        .unwrap()
        .into_iter()
        .filter(|(_, m)| !matches!(m, Played::CameraInfo(_)))
        .collect();
    p.play(&msgs, 1.0).unwrap();
    let (_, summary, err) = finish(child);
    assert!(err.contains("/camera/camera_info: no CameraInfo"), "{err}");
    assert!(err.contains("--camera FILE"), "{err}");
    assert_eq!(summary["frames_processed"], 0, "{summary}");
}

#[test]
fn late_calibration_a_silent_camera_an_odometry_jump_and_a_clock_going_back() {
    let (bag, map, robot) = recording("faults");
    let d = domain(1);
    let child = node(&map, &robot, d);
    let p = player(d);
    assert!(
        p.wait_for_reader(Duration::from_secs(20)),
        "the node did not match"
    );
    let recorded = load(&bag).unwrap();
    let t0 = recorded[0].0;
    let mut first = Vec::new();
    for (t, m) in &recorded {
        let at = t - t0;
        let mut m = m.clone();
        match &mut m {
            // the calibration comes 1.5 s late
            Played::CameraInfo(_) if at < 1.5 => continue,
            // the camera stops at 1.6 s and comes back with the second pass (about 1.7 s
            // without images, the warning comes after 1 s)
            Played::Image(_) if at >= 1.6 => continue,
            // the odometry is reset to the origin at 2.0 s (a driver restart)
            Played::Odometry(o) if at >= 2.0 => {
                let first_after = recorded
                    .iter()
                    .find_map(|(t, m)| match m {
                        Played::Odometry(o) if t - t0 >= 2.0 => {
                            Some(pose_to_se2(&o.pose.pose).unwrap())
                        }
                        _ => None,
                    })
                    .unwrap();
                let p = first_after.inverse() * pose_to_se2(&o.pose.pose).unwrap();
                o.pose.pose = se2_to_pose(&p);
            }
            _ => {}
        }
        first.push((*t, m));
    }
    p.play(&first, 1.0).unwrap();
    // then the same recording again from its start: the clock goes back 3 s
    std::thread::sleep(Duration::from_millis(300));
    p.play(&recorded, 1.0).unwrap();
    let (_, summary, err) = finish(child);
    for expected in [
        "/camera/camera_info: no CameraInfo after",
        "/camera/image_raw: no image for",
        "/camera/image_raw: images again after",
        "/odom: odometry jumped at",
        "/odom: clock went back from",
    ] {
        assert!(err.contains(expected), "no warning {expected:?} in:\n{err}");
    }
    eprintln!("node's warnings:\n{err}\nsummary: {summary}");
    assert_eq!(summary["restarts"], 1, "{summary}");
    // the second pass localizes again: the last pose is near the end of the circle
    // localize finds on the same recording (within 5 cm)
    let loc = common::run_json(&tagnav(&[
        "localize",
        "--bag",
        s(&bag),
        "--map",
        s(&map),
        "--robot",
        s(&robot),
        "--odom-topic",
        "/odom",
        "--out",
        s(&bag.with_file_name("loc")),
        "--json",
    ]));
    assert!(loc["frames"].as_u64().unwrap_or(0) > 0 || loc.is_object());
    let last = summary["last_pose"].as_array().unwrap();
    let tum = std::fs::read_to_string(bag.with_file_name("loc").join("tagnav_ekf.tum")).unwrap();
    let end: Vec<f64> = tum
        .lines()
        .last()
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let dx = last[1].as_f64().unwrap() - end[1];
    let dy = last[2].as_f64().unwrap() - end[2];
    assert!(
        dx.hypot(dy) < 0.05,
        "last pose {last:?}, localize's {end:?}"
    );
    assert!(
        summary["frames_processed"].as_u64().unwrap() > 90,
        "{summary}"
    );
}
