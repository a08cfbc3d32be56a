#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! tagnav's ROS 2 message layer against an independent implementation: the `rosbags`
//! Python package's CDR serializer and ROS 2 Humble types (`tools/ros_fixture.py` wrote
//! `tests/data/rosbags_fixture.jsonl`, one message a line, the messages of
//! `rosbags_fixture.mcap` and the output types).
//!
//! For every line: decoding the CDR bytes with tagnav's struct gives rosbags' field values
//! (f64 exactly, f32 at f32 precision), and encoding that struct gives the same bytes. For
//! images: the gray conversion gives the value the script computed from the documented
//! formula. With `TAGNAV_BLESS=1`, every type's `DEFINITION` is written to
//! `tests/data/ros2msg_definitions.json` for `tools/check_ros2msg_schemas.py`.

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;
use tagnav_io::ros::convert;
use tagnav_io::ros::msg::*;
use tagnav_io::ros::{RosValue, ToRosValue};
use tagnav_io::{from_cdr, to_cdr, RosMessage};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn lines() -> Vec<Value> {
    std::fs::read_to_string(data("rosbags_fixture.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

/// Asserts that tagnav's value tree equals rosbags' JSON.
fn same(ours: &RosValue, theirs: &Value, path: &str) {
    match (ours, theirs) {
        (RosValue::Struct(fields), Value::Object(map)) => {
            let names: Vec<_> = fields.iter().map(|(n, _)| *n).collect();
            let mut theirs_names: Vec<_> = map.keys().map(String::as_str).collect();
            let mut sorted = names.clone();
            sorted.sort_unstable();
            theirs_names.sort_unstable();
            assert_eq!(sorted, theirs_names, "{path}: field names");
            for (n, v) in fields {
                same(v, &map[*n], &format!("{path}.{n}"));
            }
        }
        (RosValue::Bytes(b), Value::Object(map)) => {
            assert_eq!(b, &unhex(map["hex"].as_str().unwrap()), "{path}")
        }
        (RosValue::List(items), Value::Array(arr)) => {
            assert_eq!(items.len(), arr.len(), "{path}: length");
            for (i, (a, b)) in items.iter().zip(arr).enumerate() {
                same(a, b, &format!("{path}[{i}]"));
            }
        }
        (RosValue::F64(a), Value::Number(n)) => assert_eq!(*a, n.as_f64().unwrap(), "{path}"),
        (RosValue::F32(a), Value::Number(n)) => {
            assert_eq!(*a, n.as_f64().unwrap() as f32, "{path}")
        }
        (RosValue::Int(a), Value::Number(n)) => assert_eq!(Some(*a), n.as_i64(), "{path}"),
        (RosValue::UInt(a), Value::Number(n)) => assert_eq!(Some(*a), n.as_u64(), "{path}"),
        (RosValue::Bool(a), Value::Bool(b)) => assert_eq!(a, b, "{path}"),
        (RosValue::Text(a), Value::String(b)) => assert_eq!(a, b, "{path}"),
        (a, b) => panic!("{path}: tagnav has {a:?}, rosbags {b}"),
    }
}

/// Decodes, compares the fields, re-encodes; returns the message.
fn check<M: RosMessage + ToRosValue>(line: &Value) -> M {
    let topic = line["topic"].as_str().unwrap();
    let bytes = unhex(line["cdr"].as_str().unwrap());
    let m: M = from_cdr(&bytes).unwrap_or_else(|e| panic!("{topic}: {e}"));
    same(&m.to_ros_value(), &line["fields"], topic);
    assert_eq!(
        to_cdr(&m),
        bytes,
        "{topic}: re-encoded bytes differ from rosbags'"
    );
    m
}

#[test]
fn every_fixture_message_decodes_to_rosbags_values_and_reencodes_to_its_bytes() {
    let mut seen = BTreeMap::<String, usize>::new();
    for line in lines() {
        let ty = line["type"].as_str().unwrap().to_string();
        let gray = line
            .get("expected_gray")
            .map(|g| unhex(g.as_str().unwrap()));
        match ty.as_str() {
            "sensor_msgs/msg/Image" => {
                let m: Image = check(&line);
                let g = convert::image_to_gray(&m).unwrap();
                assert_eq!((g.width(), g.height()), (8, 6));
                assert_eq!(Some(g.data().to_vec()), gray, "{}", line["topic"]);
            }
            "sensor_msgs/msg/CompressedImage" => {
                let m: CompressedImage = check(&line);
                let g = convert::compressed_to_gray(&m, 1000).unwrap();
                assert_eq!((g.width(), g.height()), (8, 6));
                if let Some(gray) = gray {
                    assert_eq!(g.data(), &gray[..], "{}", line["topic"]);
                }
            }
            "sensor_msgs/msg/CameraInfo" => {
                let m: CameraInfo = check(&line);
                let cam = convert::camera_info_to_model(&m).unwrap();
                assert_eq!((cam.cx, cam.cy), (320.0, 240.0)); // 319.5 + 0.5, 239.5 + 0.5
                let back = convert::model_to_camera_info(&cam, m.header.clone());
                assert_eq!((back.k, back.p, &back.d), (m.k, m.p, &m.d));
            }
            "nav_msgs/msg/Odometry" => {
                let m: Odometry = check(&line);
                let t = convert::pose_to_se3(&m.pose.pose).unwrap();
                let p = t.to_se2();
                assert!((p.theta - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
            }
            "sensor_msgs/msg/JointState" => drop(check::<JointState>(&line)),
            "geometry_msgs/msg/TwistStamped" => drop(check::<TwistStamped>(&line)),
            "tf2_msgs/msg/TFMessage" => {
                let m: TFMessage = check(&line);
                for t in &m.transforms {
                    let se3 = convert::transform_to_se3(&t.transform).unwrap();
                    let back = convert::se3_to_transform(&se3);
                    assert!((back.rotation.w - t.transform.rotation.w).abs() < 1e-12);
                }
            }
            "apriltag_msgs/msg/AprilTagDetectionArray" => {
                let m: AprilTagDetectionArray = check(&line);
                for d in &m.detections {
                    let det = convert::detection_from_ros(d).unwrap();
                    assert_eq!(det.family, tagnav_core::TagFamilyKind::Tag36h11);
                    let back = convert::detection_to_ros(&det);
                    assert_eq!(back.family, "tag36h11");
                    assert_eq!((back.corners, back.homography), (d.corners, d.homography));
                }
            }
            "geometry_msgs/msg/PoseWithCovarianceStamped" => {
                drop(check::<PoseWithCovarianceStamped>(&line))
            }
            "nav_msgs/msg/Path" => drop(check::<Path>(&line)),
            "visualization_msgs/msg/MarkerArray" => drop(check::<MarkerArray>(&line)),
            "sensor_msgs/msg/LaserScan" => drop(check::<LaserScan>(&line)),
            other => panic!("no check for {other}"),
        }
        *seen.entry(ty).or_default() += 1;
    }
    assert_eq!(seen.len(), 12, "{seen:?}");
    assert_eq!(seen["sensor_msgs/msg/Image"], 11);
}

/// `(type name, definition)` of every type tagnav defines.
fn definitions() -> Vec<(&'static str, &'static str)> {
    macro_rules! defs {
        ($($t:ty),* $(,)?) => { vec![$((<$t>::TYPE_NAME, <$t>::DEFINITION)),*] };
    }
    defs![
        Time,
        Duration,
        Header,
        ColorRGBA,
        Point,
        Quaternion,
        Vector3,
        Pose,
        PoseWithCovariance,
        PoseWithCovarianceStamped,
        PoseStamped,
        Twist,
        TwistWithCovariance,
        TwistStamped,
        Transform,
        TransformStamped,
        Image,
        CompressedImage,
        RegionOfInterest,
        CameraInfo,
        JointState,
        LaserScan,
        Odometry,
        Path,
        TFMessage,
        AprilTagPoint,
        AprilTagDetection,
        AprilTagDetectionArray,
        UVCoordinate,
        MeshFile,
        Marker,
        MarkerArray,
    ]
}

#[test]
fn definitions_file_is_current() {
    let defs: BTreeMap<_, _> = definitions().into_iter().collect();
    let text = serde_json::to_string_pretty(&defs).unwrap() + "\n";
    let path = data("ros2msg_definitions.json");
    if std::env::var("TAGNAV_BLESS").as_deref() == Ok("1") {
        std::fs::write(&path, &text).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        committed, text,
        "definitions changed: run TAGNAV_BLESS=1 cargo test -p tagnav-io --test ros_fixture, then tools/check_ros2msg_schemas.py"
    );
}
