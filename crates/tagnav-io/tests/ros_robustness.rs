#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! tagnav's CDR decoding of ROS 2 messages never panics: every message round-trips, every
//! strict prefix of a valid message is an error, flipped bytes and random bytes give a
//! message or an error (never a panic, never a huge allocation).

use proptest::prelude::*;
use std::path::PathBuf;
use tagnav_io::ros::msg::*;
use tagnav_io::{from_cdr, to_cdr, IoError, RosMessage};

fn fixture_blobs() -> Vec<(String, Vec<u8>)> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/rosbags_fixture.jsonl");
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let hex = v["cdr"].as_str().unwrap();
            let bytes = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                .collect();
            (v["type"].as_str().unwrap().to_string(), bytes)
        })
        .collect()
}

/// Decodes `bytes` as the type named `ty`: `Some(Ok)`/`Some(Err)`, `None` for a type not
/// listed here.
fn decode_as(ty: &str, bytes: &[u8]) -> Option<Result<(), IoError>> {
    fn d<M: RosMessage>(b: &[u8]) -> Result<(), IoError> {
        from_cdr::<M>(b).map(drop)
    }
    Some(match ty {
        "sensor_msgs/msg/Image" => d::<Image>(bytes),
        "sensor_msgs/msg/CompressedImage" => d::<CompressedImage>(bytes),
        "sensor_msgs/msg/CameraInfo" => d::<CameraInfo>(bytes),
        "sensor_msgs/msg/JointState" => d::<JointState>(bytes),
        "sensor_msgs/msg/LaserScan" => d::<LaserScan>(bytes),
        "nav_msgs/msg/Odometry" => d::<Odometry>(bytes),
        "nav_msgs/msg/Path" => d::<Path>(bytes),
        "geometry_msgs/msg/TwistStamped" => d::<TwistStamped>(bytes),
        "geometry_msgs/msg/PoseWithCovarianceStamped" => d::<PoseWithCovarianceStamped>(bytes),
        "tf2_msgs/msg/TFMessage" => d::<TFMessage>(bytes),
        "apriltag_msgs/msg/AprilTagDetectionArray" => d::<AprilTagDetectionArray>(bytes),
        "visualization_msgs/msg/MarkerArray" => d::<MarkerArray>(bytes),
        _ => return None,
    })
}

const ALL_TYPES: [&str; 12] = [
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/JointState",
    "sensor_msgs/msg/LaserScan",
    "nav_msgs/msg/Odometry",
    "nav_msgs/msg/Path",
    "geometry_msgs/msg/TwistStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "tf2_msgs/msg/TFMessage",
    "apriltag_msgs/msg/AprilTagDetectionArray",
    "visualization_msgs/msg/MarkerArray",
];

#[test]
fn every_strict_prefix_is_an_error_with_an_offset_inside_it() {
    for (ty, bytes) in fixture_blobs() {
        assert!(decode_as(&ty, &bytes).unwrap().is_ok(), "{ty}");
        for cut in 0..bytes.len() {
            match decode_as(&ty, &bytes[..cut]).unwrap() {
                Err(IoError::Cdr {
                    offset, type_name, ..
                }) => {
                    assert!(offset <= cut, "{ty} cut at {cut}: offset {offset}");
                    assert_eq!(type_name, ty);
                }
                other => panic!("{ty} cut at {cut}: {other:?}"),
            }
        }
    }
}

#[test]
fn flipped_bytes_never_panic() {
    let mut errors = 0;
    let mut total = 0;
    for (_, bytes) in fixture_blobs() {
        for i in 0..bytes.len() {
            for mask in [0xff_u8, 0x80, 0x01] {
                let mut b = bytes.clone();
                b[i] ^= mask;
                // any type, not only the right one: misparsed bytes must not panic either
                for other in ALL_TYPES {
                    total += 1;
                    errors += usize::from(decode_as(other, &b).unwrap().is_err());
                }
            }
        }
    }
    // most corruptions of the wrong-typed decodes fail; the exact share is not the point
    assert!(errors > 0 && errors < total, "{errors} of {total}");
}

#[test]
fn a_count_of_four_billion_is_refused_without_allocating() {
    // Image with height/width set, then encoding string "mono8", ..., data count 4e9
    let mut img = Image {
        height: 1,
        width: 1,
        encoding: "mono8".into(),
        step: 1,
        data: vec![7],
        ..Default::default()
    };
    let mut b = to_cdr(&img);
    let n = b.len();
    b[n - 5..n - 1].copy_from_slice(&4_000_000_000u32.to_le_bytes());
    let e = from_cdr::<Image>(&b).unwrap_err();
    assert!(e.to_string().contains("4000000000"), "{e}");
    img.data.clear();
    assert_eq!(from_cdr::<Image>(&to_cdr(&img)).unwrap(), img);
}

fn rt<M: RosMessage + PartialEq + std::fmt::Debug>(m: M) {
    let b = to_cdr(&m);
    assert_eq!(&b[..4], &[0, 1, 0, 0]);
    assert_eq!(from_cdr::<M>(&b).unwrap(), m, "{}", M::TYPE_NAME);
}

#[test]
fn every_type_round_trips() {
    let stamp = Time {
        sec: 1_700_000_000,
        nanosec: 123_456_789,
    };
    let header = Header::new(stamp, "camera_optical");
    let q = Quaternion {
        x: 0.1,
        y: -0.2,
        z: 0.3,
        w: 0.927,
    };
    let pose = Pose {
        position: Point {
            x: 1.0,
            y: -2.0,
            z: 3.5,
        },
        orientation: q,
    };
    let mut cov = [0.0; 36];
    cov.iter_mut()
        .enumerate()
        .for_each(|(i, c)| *c = i as f64 * 0.5);
    let twist = Twist {
        linear: Vector3 {
            x: 0.5,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: -0.25,
        },
    };
    let transform = Transform {
        translation: Vector3 {
            x: 0.1,
            y: 0.2,
            z: 0.3,
        },
        rotation: q,
    };
    let ts = TransformStamped {
        header: header.clone(),
        child_frame_id: "base_link".into(),
        transform,
    };
    let color = ColorRGBA {
        r: 0.25,
        g: 0.5,
        b: 0.75,
        a: 1.0,
    };
    let det = AprilTagDetection {
        family: "tag36h11".into(),
        id: 3,
        hamming: 1,
        goodness: 0.0,
        decision_margin: 55.5,
        centre: AprilTagPoint { x: 10.5, y: 20.25 },
        corners: [
            AprilTagPoint { x: 1.0, y: 2.0 },
            AprilTagPoint { x: 3.0, y: 4.0 },
            AprilTagPoint { x: 5.0, y: 6.0 },
            AprilTagPoint { x: 7.0, y: 8.0 },
        ],
        homography: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
    };
    let compressed = CompressedImage {
        header: header.clone(),
        format: "png".into(),
        data: vec![1, 2, 3],
    };
    let marker = Marker {
        header: header.clone(),
        ns: "tags".into(),
        id: 4,
        r#type: Marker::LINE_STRIP,
        action: Marker::ADD,
        pose,
        scale: Vector3 {
            x: 0.1,
            y: 0.1,
            z: 0.1,
        },
        color,
        lifetime: Duration { sec: 2, nanosec: 5 },
        frame_locked: true,
        points: vec![pose.position, Point::default()],
        colors: vec![color, color],
        texture_resource: "t".into(),
        texture: compressed.clone(),
        uv_coordinates: vec![UVCoordinate { u: 0.5, v: 0.25 }],
        text: "hello".into(),
        mesh_resource: "package://m".into(),
        mesh_file: MeshFile {
            filename: "a.stl".into(),
            data: vec![9; 5],
        },
        mesh_use_embedded_materials: true,
    };
    rt(stamp);
    rt(Duration {
        sec: -3,
        nanosec: 7,
    });
    rt(header.clone());
    rt(color);
    rt(pose.position);
    rt(q);
    rt(twist.linear);
    rt(pose);
    rt(PoseWithCovariance {
        pose,
        covariance: cov,
    });
    rt(PoseWithCovarianceStamped {
        header: header.clone(),
        pose: PoseWithCovariance {
            pose,
            covariance: cov,
        },
    });
    rt(PoseStamped {
        header: header.clone(),
        pose,
    });
    rt(twist);
    rt(TwistWithCovariance {
        twist,
        covariance: cov,
    });
    rt(TwistStamped {
        header: header.clone(),
        twist,
    });
    rt(transform);
    rt(ts.clone());
    rt(Image {
        header: header.clone(),
        height: 2,
        width: 3,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 9,
        data: (0..18).collect(),
    });
    rt(compressed.clone());
    let roi = RegionOfInterest {
        x_offset: 1,
        y_offset: 2,
        height: 3,
        width: 4,
        do_rectify: true,
    };
    rt(roi);
    rt(CameraInfo {
        header: header.clone(),
        height: 480,
        width: 640,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, 0.2, 0.3, 0.4, 0.5],
        k: [1.0; 9],
        r: [2.0; 9],
        p: [3.0; 12],
        binning_x: 1,
        binning_y: 2,
        roi,
    });
    rt(JointState {
        header: header.clone(),
        name: vec!["l".into(), "r".into()],
        position: vec![1.0, 2.0],
        velocity: vec![],
        effort: vec![0.5],
    });
    rt(LaserScan {
        header: header.clone(),
        angle_min: -1.0,
        angle_max: 1.0,
        angle_increment: 0.5,
        time_increment: 0.001,
        scan_time: 0.1,
        range_min: 0.1,
        range_max: 10.0,
        ranges: vec![1.0, 2.0, 3.0, 4.0, 5.0],
        intensities: vec![9.0; 5],
    });
    rt(Odometry {
        header: header.clone(),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose,
            covariance: cov,
        },
        twist: TwistWithCovariance {
            twist,
            covariance: cov,
        },
    });
    rt(Path {
        header: header.clone(),
        poses: vec![
            PoseStamped {
                header: header.clone(),
                pose,
            };
            3
        ],
    });
    rt(TFMessage {
        transforms: vec![ts.clone(), ts],
    });
    rt(det.centre);
    rt(det.clone());
    rt(AprilTagDetectionArray {
        header,
        detections: vec![det.clone(), det],
    });
    rt(UVCoordinate { u: 1.0, v: 2.0 });
    rt(marker.mesh_file.clone());
    rt(marker.clone());
    rt(MarkerArray {
        markers: vec![marker.clone(), Marker::default(), marker],
    });
}

#[test]
fn time_from_and_to_seconds() {
    let t = Time::from_seconds(1.5).unwrap();
    assert_eq!((t.sec, t.nanosec), (1, 500_000_000));
    let t = Time::from_seconds(-0.25).unwrap();
    assert_eq!((t.sec, t.nanosec), (-1, 750_000_000));
    assert_eq!(t.to_seconds(), -0.25);
    // rounds to the nearest nanosecond
    let t = Time::from_seconds(2.000_000_000_6).unwrap();
    assert_eq!((t.sec, t.nanosec), (2, 1));
    assert_eq!(
        Time::from_nanoseconds(1_700_000_000_123_456_789)
            .unwrap()
            .to_nanoseconds(),
        1_700_000_000_123_456_789
    );
    assert!(Time::from_seconds(f64::NAN).is_none());
    assert!(Time::from_seconds(3e9).is_none());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Random bodies behind a valid header: every type decodes or fails, never panics.
    #[test]
    fn random_bytes_never_panic(body in proptest::collection::vec(any::<u8>(), 0..600), be in any::<bool>()) {
        let mut b = vec![0, u8::from(!be), 0, 0];
        b.extend_from_slice(&body);
        for ty in ALL_TYPES {
            let _ = decode_as(ty, &b);
        }
    }

    /// Images of any size and content round-trip.
    #[test]
    fn images_round_trip(w in 0u32..20, h in 0u32..20, enc in "[a-z0-9]{0,8}", seed in any::<u8>()) {
        let img = Image {
            header: Header::new(Time { sec: i32::from(seed), nanosec: 1 }, "f"),
            height: h,
            width: w,
            encoding: enc,
            is_bigendian: seed & 1,
            step: w,
            data: (0..w * h).map(|i| (i as u8).wrapping_mul(seed)).collect(),
        };
        prop_assert_eq!(from_cdr::<Image>(&to_cdr(&img)).unwrap(), img);
    }
}
