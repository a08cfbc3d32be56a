#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! A ROS 2 bag written by an independent implementation (the Python `rosbags` package,
//! `tools/ros_fixture.py`) read by tagnav: every message comes out of the bag reader as
//! rosbags wrote it (topic, log time, bytes), and as a recording the bag gives its camera
//! (CameraInfo), camera mount (tf), odometry and frames.

use serde_json::Value;
use std::path::PathBuf;
use tagnav_core::{OdometryReading, RobotConfig};
use tagnav_io::bag::BagReader;
use tagnav_io::{BagPaths, BagRecording, RecordingSource, SensorEvent, TopicChoice};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/config")
        .join(name)
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn every_message_of_the_rosbags_bag_is_read_as_written() {
    let expected: Vec<Value> = std::fs::read_to_string(data("rosbags_fixture.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|v| v["direction"] == "in")
        .collect();
    let mut reader = BagReader::open(&data("rosbags_fixture.mcap")).unwrap();
    let mut got = Vec::new();
    while let Some(m) = reader.next_message() {
        got.push(m.unwrap());
    }
    assert!(reader.stop().is_none(), "{:?}", reader.stop());
    assert_eq!(got.len(), expected.len());
    for e in &expected {
        let topic = e["topic"].as_str().unwrap();
        let m = got
            .iter()
            .find(|m| &*m.topic == topic)
            .unwrap_or_else(|| panic!("{topic} not read"));
        assert_eq!(&*m.type_name, e["type"].as_str().unwrap(), "{topic}");
        assert_eq!(m.log_time_ns, e["log_time_ns"].as_u64().unwrap(), "{topic}");
        assert_eq!(m.data, unhex(e["cdr"].as_str().unwrap()), "{topic}");
    }
}

fn paths(topics: TopicChoice, robot: Option<PathBuf>) -> BagPaths {
    BagPaths {
        bag: data("rosbags_fixture.mcap"),
        map: example("map.yaml"),
        camera: None,
        robot,
        gt: None,
        topics,
        base_frame: None,
    }
}

#[test]
fn the_bag_gives_camera_mount_odometry_and_frames() {
    // Ten raw image topics: the choice is the user's, and the error says so.
    let err = BagRecording::open(&paths(TopicChoice::default(), None), 1 << 24)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("several candidates") && err.contains("--image-topic"),
        "{err}"
    );
    assert!(
        err.contains("/camera/yuyv") && err.contains("sensor_msgs/msg/Image"),
        "{err}"
    );

    let choice = TopicChoice {
        image: Some("/camera/mono8".into()),
        ..TopicChoice::default()
    };
    let (setup, mut rec) = BagRecording::open(&paths(choice.clone(), None), 1 << 24).unwrap();
    // CameraInfo: K with the half-pixel shift, plumb_bob coefficients
    let c = setup.camera;
    assert_eq!((c.width, c.height, c.fx, c.fy), (640, 480, 615.0, 616.0));
    assert_eq!((c.cx, c.cy), (320.0, 240.0));
    // tf_static: base_link -> camera_link -> camera_optical, the usual optical rotation
    let expected = RobotConfig::forward_camera(0.1, 0.0, 0.2);
    let d = (setup.robot.base_from_camera.matrix() - expected.matrix())
        .abs()
        .max();
    assert!(d < 1e-12, "{:?}", setup.robot.base_from_camera);
    // without a robot file the odometry is nav_msgs/Odometry's pose
    let mut events = Vec::new();
    while let Some(e) = rec.next_event() {
        events.push(e.unwrap());
    }
    let odometry: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            SensorEvent::Odometry(o) => Some(o),
            _ => None,
        })
        .collect();
    assert_eq!(odometry.len(), 1);
    let OdometryReading::Pose(p) = odometry[0].reading else {
        panic!("{:?}", odometry[0])
    };
    assert!((p.x - 1.0).abs() < 1e-12 && (p.theta - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    let frames: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            SensorEvent::Frame(f) => Some(f),
            _ => None,
        })
        .collect();
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].stamp, 1_700_000_000.0);
    let img = frames[0].image.load(1 << 24).unwrap();
    assert_eq!((img.width(), img.height()), (8, 6));

    // With the wheel geometry known, the wheels' joint states are the odometry.
    let (_, mut rec) =
        BagRecording::open(&paths(choice, Some(example("robot.yaml"))), 1 << 24).unwrap();
    let mut wheels = None;
    while let Some(e) = rec.next_event() {
        if let SensorEvent::Odometry(o) = e.unwrap() {
            wheels = Some(o.reading);
        }
    }
    assert_eq!(
        wheels,
        Some(OdometryReading::WheelAngles {
            left: 12.5,
            right: -3.25
        })
    );
}

#[test]
fn detections_of_apriltag_ros_stand_in_for_images() {
    let choice = TopicChoice {
        detections: Some("/detections".into()),
        ..TopicChoice::default()
    };
    let (_, mut rec) = BagRecording::open(&paths(choice, None), 1 << 24).unwrap();
    let mut found = Vec::new();
    while let Some(e) = rec.next_event() {
        if let SensorEvent::Detections(d) = e.unwrap() {
            found.extend(d.value);
        }
    }
    assert_eq!(found.len(), 2);
    assert_eq!(found[0].id, 7);
    assert_eq!(
        (found[0].corners[0].x, found[0].corners[0].y),
        (300.0, 260.0)
    );
}

/// A bag written here with faults: an image in an encoding tagnav does not read, an
/// odometry reading stamped before the previous one, messages logged out of order.
#[test]
fn faults_inside_a_bag_are_warnings_naming_topic_and_time() {
    use tagnav_io::ros::convert::{gray_to_image, model_to_camera_info};
    use tagnav_io::ros::msg::{Header, Image, JointState, Time};
    use tagnav_io::{to_cdr, BagWriter, RosMessage};
    let dir = std::env::temp_dir().join(format!("tagnav-bagfaults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("faults.mcap");
    let mut w = BagWriter::create(&path).unwrap();
    let img_ch = w
        .add_channel("/cam/image_raw", Image::TYPE_NAME, Image::DEFINITION)
        .unwrap();
    let info_ch = w
        .add_channel(
            "/cam/camera_info",
            tagnav_io::ros::msg::CameraInfo::TYPE_NAME,
            tagnav_io::ros::msg::CameraInfo::DEFINITION,
        )
        .unwrap();
    let js_ch = w
        .add_channel(
            "/joint_states",
            JointState::TYPE_NAME,
            JointState::DEFINITION,
        )
        .unwrap();
    let ns = |t: f64| (t * 1e9) as u64;
    let header = |t: f64| Header::new(Time::from_seconds(t).unwrap(), "cam");
    let camera = tagnav_core::CameraModel::d435_640x480();
    let gray = tagnav_core::GrayImage::new(640, 480).unwrap();
    w.write(
        info_ch,
        ns(0.0),
        ns(0.0),
        &to_cdr(&model_to_camera_info(&camera, header(0.0))),
    )
    .unwrap();
    for (k, t) in [0.0, 0.1, 0.05, 0.2].iter().enumerate() {
        let js = JointState {
            header: header(*t),
            name: vec!["left_wheel".into(), "right_wheel".into()],
            position: vec![k as f64, k as f64],
            ..JointState::default()
        };
        // the third reading is stamped (and logged) before the second
        w.write(js_ch, ns(*t), ns(*t), &to_cdr(&js)).unwrap();
    }
    let mut bayer = gray_to_image(&gray, header(0.15));
    bayer.encoding = "bayer_rggb8".into();
    w.write(img_ch, ns(0.15), ns(0.15), &to_cdr(&bayer))
        .unwrap();
    w.write(
        img_ch,
        ns(0.18),
        ns(0.18),
        &to_cdr(&gray_to_image(&gray, header(0.18))),
    )
    .unwrap();
    w.finish().unwrap();

    let paths = BagPaths {
        bag: path.clone(),
        map: example("map.yaml"),
        camera: None,
        robot: Some(example("robot.yaml")),
        gt: None,
        topics: TopicChoice::default(),
        base_frame: None,
    };
    // no tf: the mount comes from the robot file; the camera from camera_info
    let (setup, mut rec) = BagRecording::open(&paths, 1 << 24).unwrap();
    assert_eq!(setup.camera.width, 640);
    let (mut frames, mut readings) = (0, 0);
    while let Some(e) = rec.next_event() {
        match e.unwrap() {
            SensorEvent::Frame(_) => frames += 1,
            SensorEvent::Odometry(_) => readings += 1,
            SensorEvent::Detections(_) | SensorEvent::Prior(_) => {}
        }
    }
    assert_eq!((frames, readings), (1, 3));
    let warnings = rec.take_warnings().join("\n");
    assert!(
        warnings.contains("/cam/image_raw") && warnings.contains("bayer_rggb8"),
        "{warnings}"
    );
    assert!(
        warnings.contains("/joint_states") && warnings.contains("before the previous reading"),
        "{warnings}"
    );
    assert!(warnings.contains("logged earlier"), "{warnings}");
    std::fs::remove_dir_all(&dir).unwrap();
}
