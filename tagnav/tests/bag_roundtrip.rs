#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! A simulated run exported as a ROS 2 bag (`tagnav sim --export-bag`) and localized again
//! (`tagnav localize --bag`) gives the figures of the run itself; both runs write a results
//! bag; bad bags give errors naming the file, and a non-zero exit, and leave no output bag.

mod common;
use common::{run as tagnav, run_json as json};
use std::path::{Path, PathBuf};
use tagnav_io::bag::BagReader;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Topic -> message count of a bag, read by tagnav's reader.
fn counts(bag: &Path) -> std::collections::BTreeMap<String, u64> {
    let mut r = BagReader::open(bag).unwrap();
    let mut c = std::collections::BTreeMap::new();
    while let Some(m) = r.next_message() {
        *c.entry(m.unwrap().topic.to_string()).or_insert(0) += 1;
    }
    assert!(r.stop().is_none(), "{:?}", r.stop());
    c
}

fn temp(name: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("tagnav-bag-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    root
}

#[test]
fn export_bag_then_localize_gives_the_same_figures() {
    let root = temp("roundtrip");
    let bag = root.join("run.mcap");
    let sim = json(&tagnav(&[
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
        "--json",
    ]));
    let loc_out = root.join("loc");
    let loc = json(&tagnav(&[
        "localize",
        "--bag",
        s(&bag),
        "--map",
        s(&root.join("run.map.yaml")),
        "--robot",
        s(&root.join("run.robot.yaml")),
        "--out",
        s(&loc_out),
        "--json",
    ]));
    common::assert_same_figures(&sim, &loc);

    // The exported bag holds the raw streams, one image and camera_info per frame.
    let raw = counts(&bag);
    let frames = sim["frames"].as_u64().unwrap();
    assert_eq!(raw["/camera/image_raw"], frames);
    assert_eq!(raw["/camera/camera_info"], frames);
    assert!(raw["/joint_states"] > frames && raw["/odom"] == raw["/joint_states"]);
    assert_eq!(raw["/tf_static"], 1);
    assert!(raw.contains_key("/scan") && raw.contains_key("/ground_truth"));

    // Both runs wrote a results bag with the estimates, detections and map.
    for dir in [root.join("sim"), loc_out] {
        let c = counts(&dir.join("tagnav.mcap"));
        assert_eq!(c["/tagnav/detections"], frames, "{}", dir.display());
        assert_eq!(c["/tagnav/tag_map"], 1);
        assert!(c["/tagnav/tagnav/pose"] > 10 && c["/tf"] > 10, "{c:?}");
        assert_eq!(c["/tagnav/tagnav/path"], 1);
        // 3 s: short enough for the frames to be in it
        assert_eq!(c["/camera/image/compressed"], frames);
    }
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bad_bags_are_refused_cleanly() {
    let root = temp("bad");
    let bag = root.join("run.mcap");
    json(&tagnav(&[
        "sim",
        "--duration",
        "1",
        "--out",
        s(&root.join("sim")),
        "--export-bag",
        s(&bag),
        "--json",
    ]));
    let map = root.join("run.map.yaml");
    let robot = root.join("run.robot.yaml");
    let bytes = std::fs::read(&bag).unwrap();
    let localize = |bag: &Path, out: &Path, extra: &[&str]| {
        let mut a = vec![
            "localize",
            "--bag",
            s(bag),
            "--map",
            s(&map),
            "--robot",
            s(&robot),
            "--out",
            s(out),
        ];
        a.extend_from_slice(extra);
        tagnav(&a)
    };

    // Truncated (no summary, no footer): what is intact is read, with a warning saying
    // where the bag stopped.
    let cut = root.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = localize(&cut, &root.join("cut"), &["--json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("cut.mcap") && err.contains("truncated"),
        "{err}"
    );
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(m["frames"].as_u64().unwrap() > 5, "{m}");

    // Not a bag at all; an empty file; a flipped byte (CRC): errors naming the file, no
    // results bag left behind.
    for (name, data) in [
        ("text.mcap", b"hello, not a bag".to_vec()),
        ("empty.mcap", Vec::new()),
        ("crc.mcap", {
            let mut b = bytes.clone();
            let i = b.len() / 2;
            b[i] ^= 0x55;
            b
        }),
    ] {
        let p = root.join(name);
        std::fs::write(&p, &data).unwrap();
        let out_dir = root.join(format!("out-{name}"));
        let out = localize(&p, &out_dir, &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: {err}");
        assert!(err.contains(name), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(
            !out_dir.join("tagnav.mcap").exists(),
            "{name}: a half-written bag"
        );
    }

    // A topic the bag does not have: the error lists the bag's topics.
    let out = localize(&bag, &root.join("topic"), &["--image-topic", "/nope"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("/nope is not in the bag"), "{err}");
    assert!(
        err.contains("/camera/image_raw") && err.contains("sensor_msgs/msg/Image"),
        "{err}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn the_example_bag_localizes() {
    let ex = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/bag");
    let root = temp("example");
    let m = json(&tagnav(&[
        "localize",
        "--bag",
        s(&ex.join("run.mcap")),
        "--map",
        s(&ex.join("run.map.yaml")),
        "--robot",
        s(&ex.join("run.robot.yaml")),
        "--out",
        s(&root),
        "--json",
    ]));
    // detections instead of images, the ground truth from its topic
    assert_eq!(m["frames"], 60);
    assert_eq!(m["frames_with_tags"], 60);
    let rmse = m["methods"]["tagnav"]["ekf"]["rmse_pos_m"]
        .as_f64()
        .unwrap();
    assert!(rmse > 0.0 && rmse < 0.05, "{m}");
    std::fs::remove_dir_all(&root).unwrap();
}
