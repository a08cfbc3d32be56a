//! Which topics of a bag are the camera, the odometry, the ground truth: found by message
//! type when there is one candidate, else chosen by the user (`--image-topic`, ...). An
//! ambiguous or missing topic is an error that lists the bag's topics with their types
//! and message counts.
//!
//! | role | types | when several |
//! | --- | --- | --- |
//! | images | `sensor_msgs/msg/Image`, `sensor_msgs/msg/CompressedImage` | the one raw topic, else the one compressed topic |
//! | detections | `apriltag_msgs/msg/AprilTagDetectionArray` | used when the bag has no images, or when chosen |
//! | camera_info | `sensor_msgs/msg/CameraInfo` | the one beside the image topic (`<ns>/camera_info`) |
//! | odometry | `sensor_msgs/msg/JointState` (with a robot file: the wheel geometry), `nav_msgs/msg/Odometry`, `geometry_msgs/msg/TwistStamped` | the first type in this order with one topic |
//! | ground truth | `geometry_msgs/msg/PoseStamped`, `geometry_msgs/msg/PoseWithCovarianceStamped`, `nav_msgs/msg/Odometry` | a topic named `*ground_truth*`, `*groundtruth*`, `*mocap*` or `*vicon*` |
//! | transforms | `tf2_msgs/msg/TFMessage` on `/tf` and `/tf_static` | all |

use crate::bag::ChannelInfo;
use crate::IoError;
use std::fmt::Write as _;
use std::path::Path;

/// Message type names (the MCAP schema names rosbag2 writes).
pub mod types {
    /// Raw image.
    pub const IMAGE: &str = "sensor_msgs/msg/Image";
    /// JPEG/PNG image.
    pub const COMPRESSED_IMAGE: &str = "sensor_msgs/msg/CompressedImage";
    /// Camera calibration.
    pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
    /// Joint positions (wheel angles).
    pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
    /// Integrated odometry.
    pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";
    /// Body twist.
    pub const TWIST_STAMPED: &str = "geometry_msgs/msg/TwistStamped";
    /// A stamped pose.
    pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
    /// A stamped pose with covariance.
    pub const POSE_WITH_COVARIANCE_STAMPED: &str = "geometry_msgs/msg/PoseWithCovarianceStamped";
    /// Transforms.
    pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
    /// apriltag_ros' detections.
    pub const APRILTAG_DETECTIONS: &str = "apriltag_msgs/msg/AprilTagDetectionArray";
}

/// The user's choices of topics (`None`: found by type).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopicChoice {
    /// The camera's images (`--image-topic`).
    pub image: Option<String>,
    /// The camera's calibration (`--camera-info-topic`).
    pub camera_info: Option<String>,
    /// The odometry (`--odom-topic`).
    pub odometry: Option<String>,
    /// Detections made elsewhere (`--detections-topic`), instead of images.
    pub detections: Option<String>,
    /// The ground truth (`--gt-topic`).
    pub truth: Option<String>,
}

/// How the frames are given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    /// `sensor_msgs/msg/Image`.
    Raw,
    /// `sensor_msgs/msg/CompressedImage`.
    Compressed,
    /// `apriltag_msgs/msg/AprilTagDetectionArray`.
    Detections,
}

/// How the odometry is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OdometryKind {
    /// Wheel angles of a `sensor_msgs/msg/JointState`.
    JointState,
    /// The pose of a `nav_msgs/msg/Odometry`.
    Odometry,
    /// The twist of a `geometry_msgs/msg/TwistStamped`.
    Twist,
}

/// How the ground truth is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TruthKind {
    /// `geometry_msgs/msg/PoseStamped`.
    PoseStamped,
    /// `geometry_msgs/msg/PoseWithCovarianceStamped`.
    PoseWithCovariance,
    /// `nav_msgs/msg/Odometry`.
    Odometry,
}

/// The topics a bag recording reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Topics {
    /// The frames' topic and form.
    pub frames: (String, FrameKind),
    /// The calibration's topic, if the bag has one.
    pub camera_info: Option<String>,
    /// The odometry's topic and form, if the bag has one.
    pub odometry: Option<(String, OdometryKind)>,
    /// The ground truth's topic and form, if any.
    pub truth: Option<(String, TruthKind)>,
    /// `/tf` and `/tf_static`, those the bag has.
    pub tf: Vec<String>,
}

/// The bag's topics as a table (topic, type, messages), for error messages.
pub fn topic_table(channels: &[ChannelInfo]) -> String {
    let mut rows: Vec<&ChannelInfo> = channels.iter().collect();
    rows.sort_by(|a, b| a.topic.cmp(&b.topic));
    let width = rows.iter().map(|c| c.topic.len()).max().unwrap_or(0);
    let mut s = String::new();
    for c in rows {
        let count = c
            .message_count
            .map_or("? messages".to_string(), |n| format!("{n} messages"));
        let _ = writeln!(s, "  {:width$}  {}  {count}", c.topic, c.type_name);
    }
    if s.is_empty() {
        s.push_str("  (no topics)\n");
    }
    s
}

/// Chooses the topics of a bag (module docs); `wheels_known`: a robot file gives the wheel
/// geometry that joint states need.
pub fn choose_topics(
    bag: &Path,
    channels: &[ChannelInfo],
    choice: &TopicChoice,
    wheels_known: bool,
) -> Result<Topics, IoError> {
    let err = |role: &'static str, problem: String, option: &'static str| IoError::BagTopic {
        file: bag.to_path_buf(),
        role,
        message: format!(
            "{problem} (choose with {option}); the bag's topics:\n{}",
            topic_table(channels)
        ),
    };
    let of_type = |t: &str| -> Vec<&ChannelInfo> {
        let mut v: Vec<&ChannelInfo> = channels.iter().filter(|c| &*c.type_name == t).collect();
        v.dedup_by(|a, b| a.topic == b.topic);
        v
    };
    let named = |topic: &str, role: &'static str, option: &'static str, allowed: &[&str]| {
        let c = channels
            .iter()
            .find(|c| &*c.topic == topic)
            .ok_or_else(|| err(role, format!("{topic} is not in the bag"), option))?;
        if allowed.contains(&&*c.type_name) {
            Ok(c.type_name.to_string())
        } else {
            Err(err(
                role,
                format!(
                    "{topic} is a {}, not one of {}",
                    c.type_name,
                    allowed.join(", ")
                ),
                option,
            ))
        }
    };
    let one = |cands: Vec<&ChannelInfo>,
               role: &'static str,
               option: &'static str|
     -> Result<Option<String>, IoError> {
        match cands.as_slice() {
            [] => Ok(None),
            [c] => Ok(Some(c.topic.to_string())),
            several => Err(err(
                role,
                format!(
                    "several candidates: {}",
                    several
                        .iter()
                        .map(|c| &*c.topic)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                option,
            )),
        }
    };

    // Frames: images, or detections made elsewhere.
    let frames = if let Some(t) = &choice.detections {
        named(
            t,
            "detections",
            "--detections-topic",
            &[types::APRILTAG_DETECTIONS],
        )?;
        (t.clone(), FrameKind::Detections)
    } else if let Some(t) = &choice.image {
        let ty = named(
            t,
            "images",
            "--image-topic",
            &[types::IMAGE, types::COMPRESSED_IMAGE],
        )?;
        let kind = if ty == types::IMAGE {
            FrameKind::Raw
        } else {
            FrameKind::Compressed
        };
        (t.clone(), kind)
    } else if let Some(t) = one(of_type(types::IMAGE), "images", "--image-topic")? {
        (t, FrameKind::Raw)
    } else if let Some(t) = one(of_type(types::COMPRESSED_IMAGE), "images", "--image-topic")? {
        (t, FrameKind::Compressed)
    } else if let Some(t) = one(
        of_type(types::APRILTAG_DETECTIONS),
        "detections",
        "--detections-topic",
    )? {
        (t, FrameKind::Detections)
    } else {
        return Err(err(
            "images",
            "no sensor_msgs/msg/Image, CompressedImage or apriltag_msgs/msg/AprilTagDetectionArray topic"
                .to_string(),
            "--image-topic",
        ));
    };

    // The calibration: the one topic, or the one beside the images.
    let camera_info = match &choice.camera_info {
        Some(t) => {
            named(
                t,
                "camera_info",
                "--camera-info-topic",
                &[types::CAMERA_INFO],
            )?;
            Some(t.clone())
        }
        None => {
            let cands = of_type(types::CAMERA_INFO);
            let beside = frames
                .0
                .rsplit_once('/')
                .map(|(ns, _)| format!("{ns}/camera_info"));
            match cands.iter().find(|c| Some(c.topic.to_string()) == beside) {
                Some(c) if cands.len() > 1 => Some(c.topic.to_string()),
                _ => one(cands, "camera_info", "--camera-info-topic")?,
            }
        }
    };

    // The ground truth before the odometry: a truth topic is not an odometry candidate.
    let truth_types = [
        types::POSE_STAMPED,
        types::POSE_WITH_COVARIANCE_STAMPED,
        types::ODOMETRY,
    ];
    let truth_name = match &choice.truth {
        Some(t) => Some((
            t.clone(),
            named(t, "ground truth", "--gt-topic", &truth_types)?,
        )),
        None => {
            let cands: Vec<&ChannelInfo> = channels
                .iter()
                .filter(|c| truth_types.contains(&&*c.type_name) && looks_like_truth(&c.topic))
                .collect();
            one(cands, "ground truth", "--gt-topic")?.and_then(|t| {
                channels
                    .iter()
                    .find(|c| *c.topic == *t)
                    .map(|c| (t, c.type_name.to_string()))
            })
        }
    };
    let truth = truth_name.map(|(t, ty)| {
        let kind = match ty.as_str() {
            types::POSE_STAMPED => TruthKind::PoseStamped,
            types::POSE_WITH_COVARIANCE_STAMPED => TruthKind::PoseWithCovariance,
            _ => TruthKind::Odometry,
        };
        (t, kind)
    });
    let truth_topic = truth.as_ref().map(|(t, _)| t.clone());

    let odometry_types = [types::JOINT_STATE, types::ODOMETRY, types::TWIST_STAMPED];
    let kind_of = |ty: &str| match ty {
        types::JOINT_STATE => OdometryKind::JointState,
        types::ODOMETRY => OdometryKind::Odometry,
        _ => OdometryKind::Twist,
    };
    let odometry = match &choice.odometry {
        Some(t) => {
            let ty = named(t, "odometry", "--odom-topic", &odometry_types)?;
            Some((t.clone(), kind_of(&ty)))
        }
        None => {
            let mut found = None;
            for ty in odometry_types {
                if ty == types::JOINT_STATE && !wheels_known {
                    continue;
                }
                let cands = of_type(ty)
                    .into_iter()
                    .filter(|c| truth_topic.as_deref() != Some(&*c.topic))
                    .collect();
                if let Some(t) = one(cands, "odometry", "--odom-topic")? {
                    found = Some((t, kind_of(ty)));
                    break;
                }
            }
            found
        }
    };
    if odometry
        .as_ref()
        .is_some_and(|(_, k)| *k == OdometryKind::JointState && !wheels_known)
    {
        return Err(err(
            "odometry",
            "joint states need the wheel radius and separation: give --robot".to_string(),
            "--odom-topic",
        ));
    }
    let tf = channels
        .iter()
        .filter(|c| &*c.type_name == types::TF_MESSAGE && matches!(&*c.topic, "/tf" | "/tf_static"))
        .map(|c| c.topic.to_string())
        .collect();
    Ok(Topics {
        frames,
        camera_info,
        odometry,
        truth,
        tf,
    })
}

/// A topic name that says it is a ground truth.
fn looks_like_truth(topic: &str) -> bool {
    let t = topic.to_ascii_lowercase();
    ["ground_truth", "groundtruth", "mocap", "vicon"]
        .iter()
        .any(|k| t.contains(k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn ch(id: u16, topic: &str, ty: &str) -> ChannelInfo {
        ChannelInfo {
            id,
            topic: Arc::from(topic),
            type_name: Arc::from(ty),
            schema_encoding: "ros2msg".into(),
            message_encoding: "cdr".into(),
            message_count: Some(10),
        }
    }

    fn bag() -> Vec<ChannelInfo> {
        vec![
            ch(1, "/camera/image_raw", types::IMAGE),
            ch(2, "/camera/image_raw/compressed", types::COMPRESSED_IMAGE),
            ch(3, "/camera/camera_info", types::CAMERA_INFO),
            ch(4, "/odom", types::ODOMETRY),
            ch(5, "/joint_states", types::JOINT_STATE),
            ch(6, "/tf", types::TF_MESSAGE),
            ch(7, "/tf_static", types::TF_MESSAGE),
            ch(8, "/ground_truth", types::POSE_STAMPED),
        ]
    }

    #[test]
    fn finds_each_role_by_type() {
        let p = Path::new("run.mcap");
        let t = choose_topics(p, &bag(), &TopicChoice::default(), false).unwrap();
        assert_eq!(t.frames, ("/camera/image_raw".into(), FrameKind::Raw));
        assert_eq!(t.camera_info.as_deref(), Some("/camera/camera_info"));
        assert_eq!(t.odometry, Some(("/odom".into(), OdometryKind::Odometry)));
        assert_eq!(
            t.truth,
            Some(("/ground_truth".into(), TruthKind::PoseStamped))
        );
        assert_eq!(t.tf, vec!["/tf".to_string(), "/tf_static".to_string()]);
        // with the wheel geometry known, the wheels themselves
        let t = choose_topics(p, &bag(), &TopicChoice::default(), true).unwrap();
        assert_eq!(
            t.odometry,
            Some(("/joint_states".into(), OdometryKind::JointState))
        );
    }

    #[test]
    fn ambiguity_and_absence_list_the_topics() {
        let p = Path::new("run.mcap");
        let mut channels = bag();
        channels.push(ch(9, "/camera2/image_raw", types::IMAGE));
        let e = choose_topics(p, &channels, &TopicChoice::default(), false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("several candidates: /camera/image_raw, /camera2/image_raw"),
            "{e}"
        );
        assert!(e.contains("--image-topic"), "{e}");
        let row = e
            .lines()
            .find(|l| l.contains("/joint_states"))
            .unwrap_or_default();
        assert!(
            row.contains("sensor_msgs/msg/JointState") && row.ends_with("10 messages"),
            "{e}"
        );
        // the choice settles it
        let choice = TopicChoice {
            image: Some("/camera2/image_raw".into()),
            ..TopicChoice::default()
        };
        let t = choose_topics(p, &channels, &choice, false).unwrap();
        assert_eq!(t.frames.0, "/camera2/image_raw");
        // a named topic that is missing, or of the wrong type
        let choice = TopicChoice {
            odometry: Some("/wheels".into()),
            ..TopicChoice::default()
        };
        let e = choose_topics(p, &bag(), &choice, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("/wheels is not in the bag"), "{e}");
        let choice = TopicChoice {
            odometry: Some("/camera/camera_info".into()),
            ..TopicChoice::default()
        };
        let e = choose_topics(p, &bag(), &choice, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("is a sensor_msgs/msg/CameraInfo"), "{e}");
        // no frames at all
        let e = choose_topics(p, &bag()[3..], &TopicChoice::default(), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no sensor_msgs/msg/Image"), "{e}");
        // joint states without the wheel geometry
        let choice = TopicChoice {
            odometry: Some("/joint_states".into()),
            ..TopicChoice::default()
        };
        let e = choose_topics(p, &bag(), &choice, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("give --robot"), "{e}");
    }

    #[test]
    fn detections_stand_in_for_images() {
        let p = Path::new("run.mcap");
        let channels = vec![
            ch(1, "/detections", types::APRILTAG_DETECTIONS),
            ch(2, "/odom", types::ODOMETRY),
        ];
        let t = choose_topics(p, &channels, &TopicChoice::default(), false).unwrap();
        assert_eq!(t.frames, ("/detections".into(), FrameKind::Detections));
        assert_eq!(t.camera_info, None);
    }
}
