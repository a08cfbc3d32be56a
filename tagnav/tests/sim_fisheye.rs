#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! A fisheye (equidistant) camera through the whole chain: the simulator renders its image
//! through the lens model, the detector finds the tag, and the per-tag pose through the
//! same model lands within a few centimetres of the truth, also far off the optical axis,
//! where a pinhole model of the same corners is far off.

use nalgebra::Point2;
use tagnav_core::{CameraModel, FisheyeDistortion, RobotConfig, Se2, Se3, TagFamilyKind};
use tagnav_estimation::tag_pose::estimate_tag_pose;
use tagnav_sim::render::Renderer;
use tagnav_sim::World;
use tagnav_vision::{Detector, DetectorConfig};

/// Largest position error of the fisheye pose (m; measured: 2-3 mm at 0.5-0.8 m).
const MAX_POSITION_ERROR: f64 = 0.01;
/// Largest rotation error of the fisheye pose (rad, 3 degrees; a frontal tag's tilt is the
/// least observable: 2.5 degrees there, under 1.1 off the axis).
const MAX_ROTATION_ERROR: f64 = 0.052;
/// Largest corner error against the lens model's projection of the truth (px): the
/// detector fits straight edges to the slightly curved image of the border (1.5 px at 55
/// degrees off the axis).
const MAX_CORNER_ERROR_PX: f64 = 2.0;

/// A 640x480 fisheye of about 130 degrees across (the example camchain's cam0).
fn fisheye() -> CameraModel {
    let k = FisheyeDistortion::from_coefficients([-0.013, 0.021, -0.012, 0.0025]);
    CameraModel::equidistant(640, 480, 285.72, 285.91, 319.82, 240.11, k).unwrap()
}

#[test]
fn a_rendered_fisheye_frame_gives_the_tag_pose_through_the_fisheye_model() {
    let world = World::builtin("small-arena").unwrap();
    let tag = *world.tags().iter().find(|t| t.id == 6).unwrap(); // on the y = 0 wall, facing +y
    let camera = fisheye();
    let mut renderer = Renderer::new(&world, world.tags(), camera, Default::default(), 1).unwrap();
    renderer.set_blur(false);
    renderer.set_noise(0.0, 0.0);
    let mut det = Detector::new(DetectorConfig {
        families: vec![TagFamilyKind::Tag36h11],
        threads: 1,
        ..DetectorConfig::default()
    })
    .unwrap();
    let base_from_camera = RobotConfig::forward_camera(0.0, 0.0, 0.25);
    let pinhole = CameraModel::new(
        640,
        480,
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        Default::default(),
    )
    .unwrap();
    let mut far_off_axis = 0;
    let centre = tag.map_from_tag.translation;
    // From three places, the tag on the optical axis, then 35, 50 and -55 degrees
    // (horizontally) off it.
    for (bx, by, off) in [
        (0.859, 0.55, 0.0),
        (0.7, 0.6, 35.0),
        (1.1, 0.55, 50.0),
        (0.6, 0.5, -55.0),
    ] {
        let yaw = (centre.y - by).atan2(centre.x - bx) - f64::to_radians(off);
        let map_from_camera: Se3 = Se2::new(bx, by, yaw).to_se3() * base_from_camera;
        let (img, _) = renderer
            .render(&[map_from_camera; 3], 1.0, 0.008, 1)
            .unwrap();
        let camera_from_tag = map_from_camera.inverse() * tag.map_from_tag;
        let off_axis = {
            let t = camera_from_tag.translation;
            t.x.hypot(t.y).atan2(t.z)
        };
        let found = det.detect(&img).unwrap();
        let d = found
            .iter()
            .find(|d| d.id == tag.id)
            .unwrap_or_else(|| panic!("view {bx},{by},{off}: tag not found ({found:?})"));
        // Corners where the lens model projects the true ones.
        let truth: Vec<Point2<f64>> = tag
            .corners_in_map()
            .iter()
            .map(|p| {
                camera
                    .project(&map_from_camera.inverse().transform_point(p))
                    .unwrap()
            })
            .collect();
        for (k, t) in truth.iter().enumerate() {
            let e = (d.corners[k] - t).norm();
            assert!(
                e < MAX_CORNER_ERROR_PX,
                "view {off}: corner {k} off by {e:.2} px"
            );
        }
        let pose = estimate_tag_pose(d, tag.size, &camera, 0.5).unwrap();
        let err = pose.best.camera_from_tag.inverse() * camera_from_tag;
        let (dp, dr) = (
            (pose.best.camera_from_tag.translation - camera_from_tag.translation).norm(),
            err.rotation.angle(),
        );
        assert!(
            dp < MAX_POSITION_ERROR && dr < MAX_ROTATION_ERROR,
            "view {off} ({:.0} deg off axis): {dp:.4} m, {:.2} deg",
            off_axis.to_degrees(),
            dr.to_degrees()
        );
        // The same corners through a pinhole model: far off once the lens bends the rays.
        let wrong = estimate_tag_pose(d, tag.size, &pinhole, 0.5).unwrap();
        let dw = (wrong.best.camera_from_tag.translation - camera_from_tag.translation).norm();
        eprintln!(
            "view {off}: {:.0} deg off axis, fisheye {dp:.4} m {:.2} deg, pinhole {dw:.3} m",
            off_axis.to_degrees(),
            dr.to_degrees()
        );
        if off_axis > 0.5 {
            far_off_axis += 1;
            assert!(dw > 5.0 * dp.max(0.01), "{dw} vs {dp}");
        }
    }
    assert!(far_off_axis >= 1);
}
