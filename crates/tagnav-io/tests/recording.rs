#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! A recording written by `RecordingWriter` reads back through `FolderRecording` as the same
//! events; bad recordings give errors naming the file.

use std::path::{Path, PathBuf};
use tagnav_core::{
    CameraModel, GrayImage, MappedTag, Odometry, OdometryReading, RobotConfig, Se2, Se3,
    TagFamilyKind, TagMap, Trajectory,
};
use tagnav_io::{
    FolderPaths, FolderRecording, IoError, RecordingSource, RecordingWriter, SensorEvent,
};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-io-rec-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn paths(dir: &Path) -> FolderPaths {
    FolderPaths {
        map: dir.join("map.yaml"),
        camera: dir.join("camera.yaml"),
        robot: dir.join("robot.yaml"),
        images: dir.join("images"),
        odom: Some(dir.join("odom.csv")),
        gt: Some(dir.join("gt.tum")),
    }
}

fn ticks(stamp: f64, left: i64, right: i64) -> Odometry {
    Odometry {
        stamp,
        reading: OdometryReading::Ticks { left, right },
    }
}

fn one_tag_map() -> TagMap {
    TagMap::new(vec![MappedTag {
        family: TagFamilyKind::Tag36h11,
        id: 3,
        size: 0.16,
        map_from_tag: Se3::from_xyz_rpy(1.0, 0.5, 0.3, 1.5, 0.0, 1.5),
        position_sigma: None,
    }])
    .unwrap()
}

#[test]
fn written_recording_reads_back_as_the_same_events() {
    let dir = temp_dir("rt").join("run1");
    let mut w = RecordingWriter::new(&dir).unwrap();
    let img = GrayImage::from_vec(4, 3, (0..12).map(|i| i as u8 * 20).collect()).unwrap();
    w.odometry(ticks(0.0, 0, 0));
    w.odometry(ticks(0.1, 10, 12));
    w.frame(0.08, 0.1, &img).unwrap();
    w.odometry(ticks(0.2, 20, 25));
    w.frame(0.18, 0.21, &img).unwrap();
    let map = one_tag_map();
    let truth = Trajectory::from_pairs(&[(0.0, Se2::identity()), (0.2, Se2::new(0.1, 0.0, 0.1))]);
    w.finish(
        &map,
        &CameraModel::d435_640x480(),
        &RobotConfig::turtlebot2(),
        &truth,
    )
    .unwrap();

    let (setup, mut rec) = FolderRecording::open(&paths(&dir)).unwrap();
    assert_eq!(setup.map.len(), 1);
    assert_eq!(setup.camera, CameraModel::d435_640x480());
    assert_eq!(setup.truth.as_ref().unwrap().len(), 2);
    let info = rec.describe();
    assert_eq!(
        (info.name.as_str(), info.frames, info.odometry),
        ("run1", Some(2), Some(3))
    );
    let mut seen = Vec::new();
    while let Some(e) = rec.next_event() {
        match e.unwrap() {
            SensorEvent::Odometry(o) => seen.push(format!("o{}", o.stamp)),
            SensorEvent::Frame(f) => {
                assert_eq!(*f.image.load(1000).unwrap(), img);
                seen.push(format!("f{}@{}", f.stamp, f.arrival));
            }
            SensorEvent::Detections(_) => panic!("a folder has no detections"),
            SensorEvent::Prior(_) => panic!("a folder has no priors"),
        }
    }
    // the frame that arrived at 0.1 follows the reading at 0.1; the one at 0.21 comes last
    assert_eq!(seen, ["o0", "o0.1", "f0.08@0.1", "o0.2", "f0.18@0.21"]);
    std::fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn bad_recordings_name_the_file() {
    let dir = temp_dir("bad");
    let e = FolderRecording::open(&paths(&dir)).unwrap_err();
    assert!(matches!(e, IoError::Read { .. }), "{e}");
    assert!(e.to_string().contains("map.yaml"), "{e}");
    // an image folder without times.csv whose file names are not stamps
    let mut w = RecordingWriter::new(&dir).unwrap();
    let img = GrayImage::from_vec(2, 2, vec![0; 4]).unwrap();
    w.frame(0.0, 0.0, &img).unwrap();
    w.finish(
        &one_tag_map(),
        &CameraModel::d435_640x480(),
        &RobotConfig::turtlebot2(),
        &Trajectory::default(),
    )
    .unwrap();
    std::fs::remove_file(dir.join("images").join("times.csv")).unwrap();
    let e = FolderRecording::open(&paths(&dir)).unwrap_err();
    assert!(matches!(e, IoError::File { .. }), "{e}");
    assert!(!e.to_string().contains(":0:"), "{e}");
    assert!(e.to_string().contains("frame_000000.png"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recording_appears_whole_or_not_at_all() {
    let root = temp_dir("whole");
    let dir = root.join("rec");
    let img = GrayImage::from_vec(4, 3, vec![7; 12]).unwrap();
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        v.sort();
        v
    };
    // unfinished (an error on the way): nothing is left
    let mut w = RecordingWriter::new(&dir).unwrap();
    w.frame(0.1, 0.1, &img).unwrap();
    assert!(w.partial_dir().join("images/frame_000000.png").is_file());
    assert!(!dir.exists(), "frames go to the partial folder");
    drop(w);
    assert!(names(&root).is_empty(), "{:?}", names(&root));
    // into a folder that holds other files and an older recording
    std::fs::create_dir_all(dir.join("images")).unwrap();
    std::fs::write(dir.join("images/frame_000009.png"), "old").unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let mut w = RecordingWriter::new(&dir).unwrap();
    w.odometry(ticks(0.0, 0, 0));
    w.frame(0.1, 0.1, &img).unwrap();
    let truth = Trajectory::from_pairs(&[(0.0, Se2::identity())]);
    w.finish(
        &one_tag_map(),
        &CameraModel::d435_640x480(),
        &RobotConfig::turtlebot2(),
        &truth,
    )
    .unwrap();
    assert_eq!(names(&root), ["rec"]);
    assert_eq!(
        names(&dir.join("images")),
        ["frame_000000.png", "times.csv"]
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(dir.join("odom.csv").is_file() && dir.join("gt.tum").is_file());
    std::fs::remove_dir_all(&root).unwrap();
}
