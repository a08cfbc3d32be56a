#![cfg(feature = "ros")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `tagnav ros` against an independent DDS: Eclipse Cyclone DDS (the Python `cyclonedds`
//! package, `tools/ros_interop.py`) plays a simulated recording's images, calibration,
//! odometry and `/tf_static` in the ROS 2 wire format and records tagnav's `/tf` and pose.
//! The poses are `tagnav localize`'s on the same bag, and `map -> odom` composed with the
//! odometry gives them (REP-105).
//!
//! Loopback only: tagnav on `--interface 127.0.0.1`, Cyclone on 127.0.0.1 with unicast
//! discovery; bounded (the node stops 3 s after the last message, at most 60 s).
//!
//! Needs Python with `cyclonedds` and `mcap` (`pip install cyclonedds==11.0.1 mcap==1.6.0`;
//! `TAGNAV_ROS_PYTHON` names the interpreter, default `python3`); without them the test
//! fails saying so, unless `TAGNAV_SKIP_ROS_INTEROP=1`.

mod common;
use common::run as tagnav;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The interpreter with the packages, or `None` when the test is opted out.
fn python() -> Option<String> {
    let py = std::env::var("TAGNAV_ROS_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args(["-c", "import cyclonedds.domain, mcap.reader"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        return Some(py);
    }
    if std::env::var("TAGNAV_SKIP_ROS_INTEROP").as_deref() == Ok("1") {
        eprintln!("skipped: TAGNAV_SKIP_ROS_INTEROP=1 and {py} lacks cyclonedds or mcap");
        return None;
    }
    panic!(
        "the ROS 2 interoperability test needs Python with cyclonedds and mcap: \
         `pip install cyclonedds==11.0.1 mcap==1.6.0` (TAGNAV_ROS_PYTHON={py}), \
         or set TAGNAV_SKIP_ROS_INTEROP=1 to skip it"
    );
}

/// `stamp (µs) -> (x, y, yaw)` of a TUM file.
fn tum(path: &Path) -> BTreeMap<i64, (f64, f64, f64)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            let yaw = 2.0 * v[6].atan2(v[7]); // planar: qz, qw
            ((v[0] * 1e6).round() as i64, (v[1], v[2], yaw))
        })
        .collect()
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

#[test]
fn cyclone_dds_plays_a_recording_and_gets_localizes_poses_back() {
    let Some(py) = python() else {
        return;
    };
    let root = common::scratch("ros", "interop");
    let common::SimBag {
        bag, map, robot, ..
    } = common::sim_bag(&root);
    // the reference: localize on the same bag, with the Odometry topic the node reads
    let loc = tagnav(&[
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
        s(&root.join("loc")),
        "--json",
    ]);
    assert!(
        loc.status.success(),
        "{}",
        String::from_utf8_lossy(&loc.stderr)
    );
    let reference = tum(&root.join("loc").join("tagnav_ekf.tum"));

    let domain = (100 + std::process::id() % 100).to_string();
    let mut node = Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args([
            "ros",
            "--map",
            s(&map),
            "--robot",
            s(&robot),
            "--domain",
            &domain,
            "--interface",
            "127.0.0.1",
            "--reliable",
            "--queue",
            "200",
            "--idle-exit",
            "3",
            "--duration",
            "60",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let got_path = root.join("got.json");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tools/ros_interop.py");
    let play = Command::new(&py)
        .arg(&script)
        .args(["--bag", s(&bag), "--out", s(&got_path), "--domain", &domain])
        .output()
        .unwrap();
    // the node stops by itself 3 s after the last message; make sure it does
    let deadline = Instant::now() + Duration::from_secs(30);
    while node.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    if node.try_wait().unwrap().is_none() {
        node.kill().unwrap();
    }
    let out = node.wait_with_output().unwrap();
    let node_err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        play.status.success(),
        "ros_interop.py failed:\n{}\nnode:\n{node_err}",
        String::from_utf8_lossy(&play.stderr)
    );
    assert!(out.status.success(), "node failed:\n{node_err}");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let got: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&got_path).unwrap()).unwrap();

    // every frame and reading went through, none dropped
    let frames = got["published"]["/camera/image_raw"].as_u64().unwrap();
    assert_eq!(frames, 90);
    assert_eq!(
        summary["frames_processed"].as_u64().unwrap(),
        frames,
        "{summary}\n{node_err}"
    );
    assert_eq!(summary["frames_dropped"].as_u64().unwrap(), 0, "{summary}");
    assert_eq!(
        summary["odometry_readings"].as_u64(),
        got["published"]["/odom"].as_u64(),
        "{summary}"
    );
    // Cyclone received every pose the node published
    let poses = got["poses"].as_array().unwrap();
    assert_eq!(
        poses.len() as u64,
        summary["poses_published"].as_u64().unwrap()
    );
    assert!(poses.len() as u64 >= frames - 2, "{} poses", poses.len());

    // the last pose at each stamp is localize's estimate there
    let mut last: BTreeMap<i64, &serde_json::Value> = BTreeMap::new();
    for p in poses {
        last.insert((num(&p[0]) * 1e6).round() as i64, p);
    }
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    for (t, p) in &last {
        let Some((x, y, yaw)) = reference.get(t) else {
            continue;
        };
        compared += 1;
        worst = worst
            .max((num(&p[1]) - x).abs())
            .max((num(&p[2]) - y).abs())
            .max(wrap(num(&p[3]) - yaw).abs());
        // the covariance is the filter's: positive, small once localized
        assert!(num(&p[4]) > 0.0 && num(&p[5]) > 0.0 && num(&p[6]) > 0.0);
    }
    assert!(
        compared as f64 >= 0.9 * last.len() as f64,
        "{compared} of {}",
        last.len()
    );
    assert!(worst < 1e-6, "largest difference from localize: {worst}");

    // REP-105: map -> odom composed with the robot's odometry at the same stamp is the pose
    let odom: BTreeMap<i64, (f64, f64, f64)> = got["odom"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            (
                (num(&o[0]) * 1e6).round() as i64,
                (num(&o[1]), num(&o[2]), num(&o[3])),
            )
        })
        .collect();
    let tf: Vec<&serde_json::Value> = got["tf"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t[1] == "map" && t[2] == "odom")
        .collect();
    assert!(
        tf.len() as u64 >= frames,
        "{} map -> odom transforms",
        tf.len()
    );
    let mut checked = 0;
    for (t, p) in &last {
        let (Some(m), Some(o)) = (
            tf.iter()
                .rev()
                .find(|m| (num(&m[0]) * 1e6).round() as i64 == *t),
            odom.get(t),
        ) else {
            continue;
        };
        let (mx, my, myaw) = (num(&m[3]), num(&m[4]), num(&m[5]));
        let (c, sn) = (myaw.cos(), myaw.sin());
        let (x, y) = (mx + c * o.0 - sn * o.1, my + sn * o.0 + c * o.1);
        assert!(
            (x - num(&p[1])).abs() < 1e-6 && (y - num(&p[2])).abs() < 1e-6,
            "at {t} us"
        );
        assert!(wrap(myaw + o.2 - num(&p[3])).abs() < 1e-6);
        checked += 1;
    }
    assert!(checked > 10, "{checked} transforms checked");
    eprintln!(
        "{} poses, {compared} compared with localize (largest difference {worst:.1e}), {checked} map -> odom checked; latency median {} ms, p99 {} ms",
        poses.len(),
        summary["latency_median_ms"],
        summary["latency_p99_ms"]
    );
}

/// What Cyclone DDS reports of the node, as `ros2 node list` would read it.
fn discovery_seen_by_cyclone(
    py: &str,
    gid_bytes: &str,
    distro: &str,
    domain: u16,
) -> serde_json::Value {
    let root = common::scratch("ros", &format!("discovery-{distro}"));
    let map = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/config/map.yaml");
    let mut node = Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(["ros", "--map", s(&map), "--domain", &domain.to_string()])
        .args([
            "--interface",
            "127.0.0.1",
            "--namespace",
            "robot1",
            "--node-name",
        ])
        .args([
            "localizer",
            "--ros-distro",
            distro,
            "--duration",
            "8",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let got_path = root.join("discovery.json");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tools/ros_discovery.py");
    let listen = Command::new(py)
        .arg(&script)
        .args(["--out", s(&got_path), "--domain", &domain.to_string()])
        .args(["--seconds", "5", "--gid-bytes", gid_bytes])
        .output()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while node.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    if node.try_wait().unwrap().is_none() {
        node.kill().unwrap();
    }
    let out = node.wait_with_output().unwrap();
    assert!(
        listen.status.success(),
        "ros_discovery.py failed:\n{}",
        String::from_utf8_lossy(&listen.stderr)
    );
    assert!(
        out.status.success(),
        "node failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&std::fs::read(&got_path).unwrap()).unwrap()
}

#[test]
fn cyclone_dds_lists_the_node_as_ros2_node_list_would() {
    let Some(py) = python() else {
        return;
    };
    let base = 60 + (std::process::id() % 15) as u16 * 2;
    // both layouts at once, on two domains
    let runs: Vec<(&str, serde_json::Value)> = std::thread::scope(|scope| {
        let handles: Vec<_> = [("jazzy", "16", base), ("humble", "24", base + 1)]
            .into_iter()
            .map(|(distro, bytes, domain)| {
                let py = py.clone();
                scope.spawn(move || {
                    (
                        distro,
                        discovery_seen_by_cyclone(&py, bytes, distro, domain),
                    )
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (distro, got) in runs {
        let nodes = got["nodes"].as_array().unwrap();
        assert_eq!(nodes.len(), 1, "{distro}: {got}");
        let n = &nodes[0];
        assert_eq!(n["name"], "localizer");
        assert_eq!(n["namespace"], "/robot1");
        // the gid is a participant Cyclone discovered (Humble pads it with zeros)
        let participants: Vec<&str> = got["participants"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p.as_str().unwrap())
            .collect();
        assert!(
            participants.contains(&n["gid"].as_str().unwrap()),
            "{distro}: gid {} not among {participants:?}",
            n["gid"]
        );
        assert!(n["padding"].as_array().unwrap().iter().all(|b| b == 0));
        // its writers and readers are the endpoints of its topics
        let endpoint = |kind: &str, topic: &str| -> String {
            got[kind]
                .as_array()
                .unwrap()
                .iter()
                .find(|e| e[1] == topic)
                .unwrap_or_else(|| panic!("{distro}: no {kind} on {topic}: {got}"))[0]
                .as_str()
                .unwrap()
                .to_string()
        };
        let has = |list: &str, gid: &str| n[list].as_array().unwrap().iter().any(|g| g == gid);
        for topic in [
            "rt/robot1/tagnav/pose",
            "rt/robot1/tf",
            "rt/robot1/diagnostics",
        ] {
            assert!(
                has("writers", &endpoint("publications", topic)),
                "{distro}: {topic}"
            );
        }
        for topic in [
            "rt/robot1/camera/image_raw",
            "rt/robot1/odom",
            "rt/robot1/initialpose",
        ] {
            assert!(
                has("readers", &endpoint("subscriptions", topic)),
                "{distro}: {topic}"
            );
        }
        eprintln!(
            "{distro}: node /robot1/localizer, {} readers, {} writers, gid {}",
            n["readers"].as_array().unwrap().len(),
            n["writers"].as_array().unwrap().len(),
            n["gid"]
        );
    }
}
