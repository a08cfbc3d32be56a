#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Per-tag pose against synthetic projections whose generating pose is the truth.

use nalgebra::{Matrix3, Point2, Vector3, Vector6};
use std::f64::consts::PI;
use tagnav_core::tag_map::tag_corners;
use tagnav_core::{CameraModel, Detection, Distortion, Rng, Se3, So3, TagFamilyKind};
use tagnav_estimation::tag_pose::{
    estimate_tag_pose, estimate_tag_pose_from_corners, tagnav_from_apriltag3,
};
use tagnav_estimation::EstimationError;

fn distorted_camera() -> CameraModel {
    CameraModel {
        distortion: Distortion {
            k1: -0.25,
            k2: 0.06,
            p1: 0.0015,
            p2: -0.001,
            k3: -0.004,
        },
        ..CameraModel::d435_640x480()
    }
}

/// A tag facing the camera (its z toward the camera) at `t`, turned by `yaw_view` about its
/// own vertical axis and `pitch_view` about its horizontal axis.
fn facing(t: Vector3<f64>, yaw_view: f64, pitch_view: f64) -> Se3 {
    // Head-on: tag x = camera x, tag y = -camera y (up), tag z = -camera z.
    let head_on = So3::from_matrix(&Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0));
    let turn = So3::from_rpy(pitch_view, yaw_view, 0.0);
    Se3::new(head_on * turn, t)
}

fn project(cam: &CameraModel, camera_from_tag: &Se3, size: f64) -> Option<[Point2<f64>; 4]> {
    let mut out = [Point2::origin(); 4];
    for (o, p) in out.iter_mut().zip(tag_corners(size)) {
        let px = cam.project(&camera_from_tag.transform_point(&p))?;
        if !cam.contains(&px) {
            return None;
        }
        *o = px;
    }
    Some(out)
}

fn detection(corners: [Point2<f64>; 4]) -> Detection {
    Detection {
        family: TagFamilyKind::Tag36h11,
        id: 0,
        hamming: 0,
        decision_margin: 40.0,
        corners,
        center: Point2::origin(),
        homography: Matrix3::identity(),
        corner_covariance: None,
        corner_cross_covariance: None,
    }
}

fn rot_err(a: &Se3, b: &Se3) -> f64 {
    (a.rotation.inverse() * b.rotation).angle()
}

#[test]
fn noise_free_corners_give_the_pose_with_and_without_distortion() {
    let mut rng = Rng::new(1);
    let mut n = 0;
    for cam in [CameraModel::d435_640x480(), distorted_camera()] {
        while n < 400 {
            let t = Vector3::new(
                rng.range(-0.4, 0.4),
                rng.range(-0.3, 0.3),
                rng.range(0.3, 3.0),
            );
            let truth = facing(t, rng.range(-1.2, 1.2), rng.range(-0.8, 0.8));
            let Some(c) = project(&cam, &truth, 0.14) else {
                continue;
            };
            n += 1;
            let tp = estimate_tag_pose(&detection(c), 0.14, &cam, 0.5).unwrap();
            let b = tp.best.camera_from_tag;
            assert!(
                (b.translation - truth.translation).norm() < 1e-7,
                "{b:?} {truth:?}"
            );
            assert!(rot_err(&b, &truth) < 1e-7);
            assert!(tp.best.reprojection_rms_px < 1e-6);
        }
        n = 0;
    }
}

#[test]
fn apriltag3_frame_conversion() {
    let cam = CameraModel::d435_640x480();
    // An upright tag straight ahead, head-on, 1 m away.
    let truth = facing(Vector3::new(0.0, 0.0, 1.0), 0.0, 0.0);
    let c = project(&cam, &truth, 0.2).unwrap();
    // Detection order: bottom-left first (larger image v, smaller u), counter-clockwise.
    assert!(c[0].x < c[1].x && c[0].y > c[3].y && c[2].x > c[3].x);
    let tp = estimate_tag_pose(&detection(c), 0.2, &cam, 0.5).unwrap();
    let r = tp.best.camera_from_tag.rotation;
    // tagnav: z out of the face, toward the camera; y up in the image (camera -y).
    assert!((r.rotate(&Vector3::z()) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
    assert!((r.rotate(&Vector3::y()) - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-9);
    // AprilTag 3's frame (x right, y down, z into the tag): identity rotation head-on,
    // same translation.
    let at3 = tp.best.camera_from_tag_apriltag3();
    assert!(at3.rotation.angle() < 1e-9);
    assert!((at3.translation - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-9);
    // The conversion is a half turn about x and its own inverse.
    let h = tagnav_from_apriltag3();
    assert!(((h * h).rotation).angle() < 1e-12);
    assert!((h.rotation.angle() - PI).abs() < 1e-12);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let cam = CameraModel::d435_640x480();
    let truth = facing(Vector3::new(0.0, 0.0, 1.0), 0.3, 0.0);
    let good = project(&cam, &truth, 0.14).unwrap();
    let mut nan = good;
    nan[1].y = f64::NAN;
    assert!(matches!(
        estimate_tag_pose_from_corners(&nan, 0.14, &cam, 0.5),
        Err(EstimationError::NonFinite { .. })
    ));
    let mut inf = good;
    inf[0].x = f64::INFINITY;
    assert!(matches!(
        estimate_tag_pose_from_corners(&inf, 0.14, &cam, 0.5),
        Err(EstimationError::NonFinite { .. })
    ));
    let same = [Point2::new(100.0, 100.0); 4];
    assert!(matches!(
        estimate_tag_pose_from_corners(&same, 0.14, &cam, 0.5),
        Err(EstimationError::Numerical { .. })
    ));
    let collinear = [
        Point2::new(10.0, 10.0),
        Point2::new(20.0, 20.0),
        Point2::new(30.0, 30.0),
        Point2::new(40.0, 40.0),
    ];
    assert!(matches!(
        estimate_tag_pose_from_corners(&collinear, 0.14, &cam, 0.5),
        Err(EstimationError::Numerical { .. })
    ));
    for (size, sigma, field) in [
        (0.0, 0.5, "tag_size"),
        (0.14, -1.0, "pixel_sigma"),
        (f64::NAN, 0.5, "tag_size"),
    ] {
        let r = estimate_tag_pose_from_corners(&good, size, &cam, sigma);
        assert!(
            matches!(r, Err(EstimationError::InvalidConfig { name, .. }) if name == field),
            "{r:?}"
        );
    }
}

/// Oblique views (30-60 degrees, 0.5-1.5 m) with 0.5 px noise: the lower-error solution is
/// the right one, and the 6-DOF covariance is consistent (mean NEES near 6).
#[test]
fn noisy_oblique_views_ambiguity_and_covariance() {
    let cam = CameraModel::d435_640x480();
    let mut rng = Rng::new(11);
    let sigma = 0.5;
    let (mut n, mut right, mut nees_sum) = (0usize, 0usize, 0.0);
    while n < 1000 {
        let t = Vector3::new(
            rng.range(-0.2, 0.2),
            rng.range(-0.15, 0.15),
            rng.range(0.5, 1.5),
        );
        let s = if rng.chance(0.5) { 1.0 } else { -1.0 };
        let truth = facing(t, s * rng.range(0.5, 1.0), rng.range(-0.2, 0.2));
        let Some(mut c) = project(&cam, &truth, 0.14) else {
            continue;
        };
        n += 1;
        for p in &mut c {
            p.x += rng.gaussian(0.0, sigma);
            p.y += rng.gaussian(0.0, sigma);
        }
        let tp = estimate_tag_pose(&detection(c), 0.14, &cam, sigma).unwrap();
        let alt_err = tp
            .alternative
            .map(|a| rot_err(&a.camera_from_tag, &truth))
            .unwrap_or(f64::INFINITY);
        if rot_err(&tp.best.camera_from_tag, &truth) <= alt_err {
            right += 1;
        }
        // Error in the left-perturbation tangent: truth = exp(xi) * best.
        let xi: Vector6<f64> = (truth * tp.best.camera_from_tag.inverse()).log();
        nees_sum += (xi.transpose() * tp.covariance.try_inverse().unwrap() * xi)[0];
    }
    let rate = right as f64 / n as f64;
    let nees = nees_sum / n as f64;
    println!("oblique views: right branch {rate:.3}, mean 6-dof NEES {nees:.2}");
    assert!(rate >= 0.99, "{rate}");
    // 95 % band of the mean of n chi-square(6) draws: 6 +- 1.96 sqrt(12 / n).
    let half = 1.96 * (12.0 / n as f64).sqrt();
    assert!((nees - 6.0).abs() <= half, "{nees} outside 6 +- {half}");
}

/// Far, nearly face-on views (2.5-4 m, within 15 degrees) with 0.1 px noise, where one view
/// often cannot tell its two ambiguity solutions apart: the plain least-squares covariance
/// of the better one is far too small whenever the other was right, while the reported
/// covariance (position and rotation vector, the ambiguity in it) is consistent.
#[test]
fn far_face_on_views_report_a_consistent_covariance_with_the_ambiguity() {
    use tagnav_estimation::tag_pose::{
        position_rotation_covariance, reported_covariance, CornerCovariance,
    };
    let cam = CameraModel::d435_640x480();
    let mut rng = Rng::new(23);
    let sigma = 0.1;
    let corner_cov = [nalgebra::Matrix2::identity() * (sigma * sigma); 4];
    let (mut n, mut wrong) = (0usize, 0usize);
    let (mut nees_plain, mut nees_reported) = (Vec::new(), Vec::new());
    while n < 600 {
        let t = Vector3::new(
            rng.range(-0.3, 0.3),
            rng.range(-0.2, 0.2),
            rng.range(2.5, 4.0),
        );
        let truth = facing(t, rng.range(-0.25, 0.25), rng.range(-0.25, 0.25));
        let Some(mut c) = project(&cam, &truth, 0.09) else {
            continue;
        };
        n += 1;
        for p in &mut c {
            p.x += rng.gaussian(0.0, sigma);
            p.y += rng.gaussian(0.0, sigma);
        }
        let tp = estimate_tag_pose(&detection(c), 0.09, &cam, sigma).unwrap();
        let best = tp.best.camera_from_tag;
        if rot_err(&best, &truth) > 0.2 {
            wrong += 1;
        }
        let dt = truth.translation - best.translation;
        let dr = (truth.rotation * best.rotation.inverse()).log();
        let e = Vector6::new(dt.x, dt.y, dt.z, dr.x, dr.y, dr.z);
        let nees = |p: &nalgebra::Matrix6<f64>| (e.transpose() * p.try_inverse().unwrap() * e)[0];
        nees_plain.push(nees(&position_rotation_covariance(&best, &tp.covariance)));
        let joint = CornerCovariance {
            corners: &corner_cov,
            neighbours: None,
        };
        let reported = reported_covariance(&tp, &c, Some(joint), 0.09, &cam, sigma).unwrap();
        nees_reported.push(nees(&reported));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let inside = |v: &[f64]| v.iter().filter(|x| **x <= 12.59).count() as f64 / v.len() as f64;
    println!(
        "far face-on views: {wrong} of {n} on the wrong branch; mean NEES plain {:.1} ({:.0} % \
         inside the 95 % bound), reported {:.2} ({:.0} %)",
        mean(&nees_plain),
        100.0 * inside(&nees_plain),
        mean(&nees_reported),
        100.0 * inside(&nees_reported)
    );
    assert!(wrong >= 30, "the scenes should test the ambiguity: {wrong}");
    assert!(mean(&nees_plain) > 20.0, "{}", mean(&nees_plain));
    // The mixture's second moment about the better solution is conservative where the two
    // solutions are equally likely (the truth lies between them), so the mean may fall
    // below 6; it must not exceed the 95 % band of a consistent estimate.
    let half = 1.96 * (12.0 / n as f64).sqrt();
    let m = mean(&nees_reported);
    assert!(m <= 6.0 + half && m >= 2.0, "mean NEES {m}");
    assert!(inside(&nees_reported) >= 0.95, "{}", inside(&nees_reported));
}
