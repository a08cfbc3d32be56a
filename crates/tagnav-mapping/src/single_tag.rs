//! Both poses of one tag from its four corners (the planar ambiguity), for initialization:
//! the IPPE solutions of `tagnav_core::ippe` (undistortion through the camera model, the
//! 4-point homography, Collins & Bartoli's IPPE, the linear translation), the same as the
//! per-tag pose of `tagnav-estimation` starts from, each kept only when the tag lies in
//! front of the camera.
//!
//! No refinement: the global solve refines every pose; which of the two solutions is kept
//! is decided by the other views of the tag (`init`).

use nalgebra::Point2;
use tagnav_core::ippe::ippe_candidates;
use tagnav_core::tag_map::tag_corners;
use tagnav_core::{CameraModel, Se3};

/// Points closer to the camera than this (m) are not a valid pose.
const MIN_DEPTH: f64 = 1e-3;

/// The two poses `camera_from_tag` (tagnav's tag frame) of a tag of `size` metres seen
/// with these raw corners; `None` when the corners cannot be undistorted or are degenerate,
/// or a corner of either pose lies behind the camera.
pub fn tag_pose_candidates(
    camera: &CameraModel,
    corners: &[Point2<f64>; 4],
    size: f64,
) -> Option<[Se3; 2]> {
    let out = ippe_candidates(corners, size, camera).ok()?;
    let object = tag_corners(size);
    let in_front = out.iter().all(|pose| {
        pose.rotation
            .quaternion
            .coords
            .iter()
            .all(|v| v.is_finite())
            && object
                .iter()
                .all(|p| pose.transform_point(p).z >= MIN_DEPTH)
    });
    in_front.then_some(out)
}

/// RMS reprojection error (px) of a tag pose over its four corners; `None` when a corner
/// falls behind the camera.
pub fn reprojection_rms(
    camera: &CameraModel,
    camera_from_tag: &Se3,
    corners: &[Point2<f64>; 4],
    size: f64,
) -> Option<f64> {
    let mut sum = 0.0;
    for (p, z) in tag_corners(size).iter().zip(corners) {
        let px = camera.project(&camera_from_tag.transform_point(p))?;
        sum += (px - z).norm_squared();
    }
    Some((sum / 4.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::Distortion;

    #[test]
    fn one_of_the_two_candidates_is_the_true_pose() {
        let cam = CameraModel {
            distortion: Distortion {
                k1: -0.2,
                k2: 0.05,
                ..Default::default()
            },
            ..CameraModel::d435_640x480()
        };
        let size = 0.16;
        for (k, truth) in [
            Se3::from_xyz_rpy(0.1, -0.05, 1.5, 2.9, 0.3, 0.2),
            Se3::from_xyz_rpy(-0.3, 0.1, 2.5, 3.0, -0.5, -0.1),
            Se3::from_xyz_rpy(0.0, 0.0, 0.8, std::f64::consts::PI, 0.0, 0.0),
        ]
        .iter()
        .enumerate()
        {
            let corners = tag_corners(size).map(|p| {
                cam.project(&truth.transform_point(&p))
                    .unwrap_or(Point2::origin())
            });
            let cands = tag_pose_candidates(&cam, &corners, size).unwrap();
            let best = cands
                .iter()
                .map(|c| {
                    let d = truth.inverse() * *c;
                    d.translation.norm() + d.rotation.angle()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(best < 1e-6, "case {k}: {best}");
            let rms = cands
                .iter()
                .filter_map(|c| reprojection_rms(&cam, c, &corners, size))
                .fold(f64::INFINITY, f64::min);
            assert!(rms < 1e-6, "case {k}: {rms} px");
        }
    }
}
