#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! TUM trajectory files: round trip, the format's fields, malformed lines.

use std::path::PathBuf;

use nalgebra::Vector3;
use tagnav_core::{Se2, Se3, So3, Trajectory};
use tagnav_io::{read_tum, write_tum, write_tum_se3, IoError};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-tum-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn planar_round_trip_and_field_layout() {
    let dir = temp_dir("planar");
    let path = dir.join("traj.tum");
    let poses: Vec<(f64, Se2)> = (0..50)
        .map(|i| {
            let t = 1_700_000_000.0 + i as f64 * 0.033;
            (
                t,
                Se2::new(0.1 * i as f64, -0.05 * i as f64, -3.0 + 0.13 * i as f64),
            )
        })
        .collect();
    write_tum(&path, &Trajectory::from_pairs(&poses)).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    // no temporary file left behind
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    let first = text.lines().find(|l| !l.starts_with('#')).unwrap();
    let f: Vec<f64> = first.split(' ').map(|s| s.parse().unwrap()).collect();
    assert_eq!(f.len(), 8);
    // t x y z qx qy qz qw with z = 0 and a rotation about z: (0, 0, sin(yaw/2), cos(yaw/2))
    let yaw: f64 = -3.0;
    let s = if (yaw / 2.0).cos() < 0.0 { -1.0 } else { 1.0 };
    assert!((f[0] - poses[0].0).abs() < 1e-6);
    assert_eq!((f[3], f[4], f[5]), (0.0, 0.0, 0.0));
    assert!((f[6] - s * (yaw / 2.0).sin()).abs() < 1e-9);
    assert!((f[7] - s * (yaw / 2.0).cos()).abs() < 1e-9);

    let back = read_tum(&path).unwrap().to_pairs();
    assert_eq!(back.len(), poses.len());
    for ((t, p), (tb, pb)) in poses.iter().zip(&back) {
        assert!((t - tb).abs() < 1e-6);
        let q = pb.to_se2();
        assert!(p.distance(&q) < 1e-8, "{p:?} vs {q:?}");
        assert!(tagnav_core::geometry::wrap_angle(p.theta - q.theta).abs() < 1e-8);
        assert!(pb.translation.z.abs() < 1e-12);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn se3_round_trip() {
    let dir = temp_dir("se3");
    let path = dir.join("traj.txt");
    let poses = vec![
        (0.0, Se3::from_xyz_rpy(1.0, 2.0, 0.3, 0.1, -0.2, 2.9)),
        (
            0.5,
            Se3::new(So3::identity(), Vector3::new(-1.0, 0.0, 1e-3)),
        ),
    ];
    write_tum_se3(&path, &Trajectory::from_pairs(&poses)).unwrap();
    let back = read_tum(&path).unwrap().to_pairs();
    for ((_, p), (_, q)) in poses.iter().zip(&back) {
        assert!((p.translation - q.translation).norm() < 1e-8);
        assert!(p.rotation.quaternion.angle_to(&q.rotation.quaternion) < 1e-8);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn comments_and_blank_lines_are_skipped_quaternions_normalised() {
    let dir = temp_dir("comments");
    let path = dir.join("t.tum");
    std::fs::write(
        &path,
        "# evo header\n\n1.0 1 2 3 0 0 0 2\n  # indented comment\n2.0 0 0 0 0 0 1 1\n",
    )
    .unwrap();
    let back = read_tum(&path).unwrap();
    assert_eq!(back.len(), 2);
    assert!(back.poses[0].value.rotation.angle() < 1e-12);
    assert!((back.poses[1].value.to_se2().theta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn malformed_lines_name_file_and_line() {
    let dir = temp_dir("bad");
    let cases = [
        ("1.0 1 2 3 0 0 0\n", "7 fields"),
        ("1.0 1 2 3 0 0 0 1 9\n", "more than 8"),
        ("1.0 1 two 3 0 0 0 1\n", "field 3"),
        ("1.0 1 2 nan 0 0 0 1\n", "not finite"),
        ("1.0 1 2 3 0 0 0 0\n", "zero norm"),
    ];
    for (i, (bad, what)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{i}.tum"));
        std::fs::write(&path, format!("# ok\n0.5 0 0 0 0 0 0 1\n{bad}")).unwrap();
        match read_tum(&path) {
            Err(e @ IoError::Line { line: 3, .. }) => {
                let msg = e.to_string();
                assert!(msg.contains(&format!("bad{i}.tum:3")), "{msg}");
                assert!(msg.contains(what), "{msg} lacks {what}");
            }
            other => panic!("case {i}: {other:?}"),
        }
    }
    let missing = dir.join("missing.tum");
    match read_tum(&missing) {
        Err(e @ IoError::Read { .. }) => assert!(e.to_string().contains("missing.tum")),
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn writing_into_a_missing_directory_fails_cleanly() {
    let dir = temp_dir("nodir");
    let path = dir.join("no").join("such").join("t.tum");
    let one = Trajectory::from_pairs(&[(0.0, Se2::identity())]);
    assert!(matches!(write_tum(&path, &one), Err(IoError::Write { .. })));
    assert!(!path.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
