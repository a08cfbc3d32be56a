#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `tagnav pose` and `tagnav locate` on images rendered here by ray casting tag bitmaps
//! (from the family tables) seen from a known robot pose: the printed poses are checked
//! against that truth. Also bad images and bad files.

mod common;
use common::{json_lines, run_ok, scratch, tagnav};
use nalgebra::{Matrix3, Point2, Vector3};
use serde_json::Value;
use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};
use tagnav_core::{CameraModel, RobotConfig, Se2, Se3, So3, TagFamilyKind};

const SIZE: f64 = 0.14;

/// The tags of the test scene: (id, map_from_tag), vertical tags facing roughly -x.
fn scene_tags() -> Vec<(u32, Se3)> {
    vec![
        (
            0,
            Se3::new(
                So3::from_rpy(FRAC_PI_2, 0.0, -FRAC_PI_2),
                Vector3::new(1.2, 0.15, 0.25),
            ),
        ),
        (
            5,
            Se3::new(
                So3::from_rpy(FRAC_PI_2, 0.0, -FRAC_PI_2 + 0.4),
                Vector3::new(1.5, -0.35, 0.32),
            ),
        ),
    ]
}

fn truth() -> Se2 {
    Se2::new(0.05, -0.02, 0.03)
}

/// Renders the scene seen by the D435 model on a TurtleBot 2 at `truth()`: 2x2 samples
/// per pixel, tag cells black (25) or white (230) on a white wall.
fn render(path: &Path) {
    let cam = CameraModel::d435_640x480();
    let map_from_camera = truth().to_se3() * RobotConfig::turtlebot2().base_from_camera;
    let fam = TagFamilyKind::Tag36h11.family();
    let cell = SIZE / fam.width_at_border as f64;
    let half = cell * fam.total_width as f64 / 2.0;
    let tags: Vec<(Se3, tagnav_core::family::TagBitmap)> = scene_tags()
        .into_iter()
        .map(|(id, m)| (map_from_camera.inverse() * m, fam.render(id).unwrap()))
        .collect();
    let shade = |u: f64, v: f64| -> f64 {
        let ray = cam.unproject(&Point2::new(u, v)).unwrap();
        let mut best: Option<(f64, f64)> = None;
        for (camera_from_tag, bitmap) in &tags {
            let n = camera_from_tag.rotation.rotate(&Vector3::z());
            let t = camera_from_tag.translation;
            let lambda = n.dot(&t) / n.dot(&ray);
            if lambda <= 0.0 {
                continue;
            }
            let p = camera_from_tag
                .inverse()
                .transform_point(&nalgebra::Point3::from(ray * lambda));
            if p.x.abs() >= half || p.y.abs() >= half {
                continue;
            }
            let cx = ((p.x + half) / cell) as usize;
            let cy = ((half - p.y) / cell) as usize;
            let value = if bitmap.is_white(cx, cy) { 230.0 } else { 25.0 };
            if best.is_none_or(|b| lambda < b.0) {
                best = Some((lambda, value));
            }
        }
        best.map(|b| b.1).unwrap_or(230.0)
    };
    let img = image::GrayImage::from_fn(cam.width, cam.height, |x, y| {
        let mut s = 0.0;
        for (dx, dy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
            s += shade(x as f64 + dx, y as f64 + dy);
        }
        image::Luma([(s / 4.0).round() as u8])
    });
    img.save(path).unwrap();
}

fn write_configs(d: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/config");
    let camera = examples.join("camera.yaml");
    let robot = examples.join("robot.yaml");
    let mut map = String::from("tags:\n");
    for (id, m) in scene_tags() {
        let t = m.translation;
        let q = m.rotation.quaternion;
        map.push_str(&format!(
            "  - id: {id}\n    family: tag36h11\n    size: {SIZE}\n    position: {{x: {}, y: {}, z: {}}}\n    quaternion: {{x: {}, y: {}, z: {}, w: {}}}\n",
            t.x, t.y, t.z, q.i, q.j, q.k, q.w
        ));
    }
    let map_path = d.join("map.yaml");
    std::fs::write(&map_path, map).unwrap();
    (map_path, camera, robot)
}

#[test]
fn pose_and_locate_recover_the_rendered_truth() {
    let d = scratch("cli-pose", "truth");
    let png = d.join("frame.png");
    render(&png);
    let (map, camera, robot) = write_configs(&d);

    // tagnav pose: each tag's camera_from_tag against the truth.
    let lines = run_ok(
        tagnav()
            .args(["pose", "--family", "tag36h11", "--size", "0.14", "--camera"])
            .arg(&camera)
            .arg(&png),
    );
    let map_from_camera = truth().to_se3() * RobotConfig::turtlebot2().base_from_camera;
    let poses: Vec<&Value> = lines.iter().filter(|l| l["type"] == "pose").collect();
    assert_eq!(poses.len(), 2, "{lines:?}");
    for p in &poses {
        let id = p["id"].as_u64().unwrap() as u32;
        let (_, m) = scene_tags().into_iter().find(|(i, _)| *i == id).unwrap();
        let want = (map_from_camera.inverse() * m).translation;
        let t: Vec<f64> = p["translation"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let err = (Vector3::new(t[0], t[1], t[2]) - want).norm();
        assert!(err < 0.02 * want.norm(), "tag {id}: {t:?} vs {want:?}");
        assert_eq!(p["frame"], "tagnav");
        assert_eq!(p["quaternion"].as_array().unwrap().len(), 4);
        assert!(p["reprojection_rms_px"].as_f64().unwrap() < 1.0);
        assert!(p.get("alternative").is_some());
    }
    let image = lines.last().unwrap();
    assert_eq!(image["type"], "image");
    assert_eq!(image["n_poses"], 2);

    // tagnav locate, both methods: the robot pose.
    for method in ["tagnav", "thesis"] {
        let lines = run_ok(
            tagnav()
                .args(["locate", "--method", method, "--map"])
                .arg(&map)
                .arg("--camera")
                .arg(&camera)
                .arg("--robot")
                .arg(&robot)
                .arg(&png),
        );
        assert_eq!(lines.len(), 1);
        let l = &lines[0];
        assert_eq!(l["type"], "pose", "{l}");
        assert_eq!(l["method"], method);
        let (x, y, yaw) = (
            l["x"].as_f64().unwrap(),
            l["y"].as_f64().unwrap(),
            l["yaw"].as_f64().unwrap(),
        );
        let t = truth();
        println!(
            "{method}: x {x:.4} y {y:.4} yaw {yaw:.4} (truth {:.4} {:.4} {:.4})",
            t.x, t.y, t.theta
        );
        let tol = if method == "tagnav" { 0.02 } else { 0.1 };
        assert!(((x - t.x).powi(2) + (y - t.y).powi(2)).sqrt() < tol, "{l}");
        assert!((yaw - t.theta).abs() < 0.05, "{l}");
        let cov = l["covariance"].as_array().unwrap();
        assert_eq!(cov.len(), 3);
        assert!(cov[0][0].as_f64().unwrap() > 0.0);
        let mut used: Vec<u64> = l["tags_used"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        used.sort();
        assert_eq!(used, vec![0, 5]);
    }
}

#[test]
fn bad_images_are_named_and_the_rest_processed() {
    let d = scratch("cli-pose", "bad");
    let png = d.join("frame.png");
    render(&png);
    let missing = d.join("missing.png");
    let small = d.join("small.png");
    image::GrayImage::from_pixel(64, 48, image::Luma([200]))
        .save(&small)
        .unwrap();
    let (map, camera, robot) = write_configs(&d);
    let out = tagnav()
        .args(["locate", "--map"])
        .arg(&map)
        .arg("--camera")
        .arg(&camera)
        .arg("--robot")
        .arg(&robot)
        .arg(&missing)
        .arg(&small)
        .arg(&png)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("missing.png"), "{stderr}");
    assert!(
        stderr.contains("small.png") && stderr.contains("64x48"),
        "{stderr}"
    );
    let lines = json_lines(&out.stdout);
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0]["type"], "error");
    assert_eq!(lines[1]["type"], "error");
    assert_eq!(lines[2]["type"], "pose");
}

#[test]
fn bad_config_files_give_file_line_field() {
    let d = scratch("cli-pose", "badcfg");
    let png = d.join("frame.png");
    image::GrayImage::from_pixel(640, 480, image::Luma([200]))
        .save(&png)
        .unwrap();
    let (_, camera, robot) = write_configs(&d);
    let map = d.join("bad_map.yaml");
    std::fs::write(
        &map,
        "tags:\n  - id: 1\n    family: tag36h11\n    size: -0.1\n    pose: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}\n  - id: 2\n    family: tag99h1\n    size: 0.1\n    pose: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}\n",
    )
    .unwrap();
    let out = tagnav()
        .args(["locate", "--map"])
        .arg(&map)
        .arg("--camera")
        .arg(&camera)
        .arg("--robot")
        .arg(&robot)
        .arg(&png)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bad_map.yaml:4: tags[0].size"), "{stderr}");
    assert!(
        stderr.contains("bad_map.yaml:7: tags[1].family"),
        "{stderr}"
    );
    let out = tagnav()
        .args(["pose", "--size", "0.1", "--camera"])
        .arg(&map)
        .arg(&png)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad_map.yaml"));
    let _ = Matrix3::<f64>::identity();
}
