//! Both poses of one tag from its four corners (the planar ambiguity), for initialization.
//!
//! 1. The corners are undistorted to normalized coordinates with the camera model's
//!    `pixel_to_normalized` (so any lens model works).
//! 2. The homography `H` from the tag plane (metres, `z = 0`) to normalized coordinates is
//!    the 4-point solve of `tagnav_core::homography` (`h33 = 1`).
//! 3. Infinitesimal plane-based pose estimation (IPPE; Collins & Bartoli, "Infinitesimal
//!    Plane-Based Pose Estimation", IJCV 2014, sec. 4): `v = (h13, h23)` is the image of the
//!    tag centre, `J` the Jacobian of the homography there, `Rv` the rotation taking the
//!    optical axis onto the ray through `v`, `B = [I2 | -v] Rv[:, 0..2]`, `A = B^-1 J`,
//!    `gamma` the largest singular value of `A`, `R22 = A / gamma`,
//!    `b = (sqrt(1 - |R22 e1|^2), s sqrt(1 - |R22 e2|^2))` with `s` the sign of
//!    `-(R22^T R22)_12`, `[c; a] = [R22 e1; b1] x [R22 e2; b2]`; the two rotations are
//!    `Rv [[R22, c], [b^T, a]]` and `Rv [[R22, -c], [-b^T, a]]`.
//! 4. Each rotation's translation is the linear least squares over the corners of
//!    `(R P + t)_x - x (R P + t)_z = 0`, `(R P + t)_y - y (R P + t)_z = 0`.
//!
//! No refinement: the global solve refines every pose; which of the two solutions is kept
//! is decided by the other views of the tag (`init`).

use nalgebra::{Matrix2, Matrix3, Point2, Point3, Vector2, Vector3};
use tagnav_core::homography;
use tagnav_core::tag_map::tag_corners;
use tagnav_core::{CameraModel, Se3, So3};

/// Points closer to the camera than this (m) are not a valid pose.
const MIN_DEPTH: f64 = 1e-3;

/// The two poses `camera_from_tag` (tagnav's tag frame) of a tag of `size` metres seen
/// with these raw corners; `None` when the corners cannot be undistorted or are degenerate.
pub fn tag_pose_candidates(
    camera: &CameraModel,
    corners: &[Point2<f64>; 4],
    size: f64,
) -> Option<[Se3; 2]> {
    let mut normalized = [[0.0; 2]; 4];
    for (n, c) in normalized.iter_mut().zip(corners) {
        let v = camera.pixel_to_normalized(c)?;
        *n = [v.x, v.y];
    }
    let object = tag_corners(size);
    let src: [[f64; 2]; 4] = object.map(|p| [p.x, p.y]);
    let h = homography::from_correspondences(&src, &normalized)?;
    let rotations = ippe_rotations(&h)?;
    let mut out = [Se3::identity(); 2];
    for (o, r) in out.iter_mut().zip(rotations) {
        let t = translation(&r, &object, &normalized)?;
        let pose = Se3::from_rt(&r, &t);
        if object.iter().any(|p| pose.transform_point(p).z < MIN_DEPTH) {
            return None;
        }
        *o = pose;
    }
    Some(out)
}

/// The two IPPE rotations of a homography from the tag plane to normalized coordinates.
fn ippe_rotations(h: &Matrix3<f64>) -> Option<[Matrix3<f64>; 2]> {
    let v = Vector2::new(h[(0, 2)], h[(1, 2)]);
    let jac = Matrix2::new(
        h[(0, 0)] - h[(2, 0)] * v.x,
        h[(0, 1)] - h[(2, 1)] * v.x,
        h[(1, 0)] - h[(2, 0)] * v.y,
        h[(1, 1)] - h[(2, 1)] * v.y,
    );
    let rv = rotation_to_ray(&v);
    let b = Matrix2::new(
        rv[(0, 0)] - v.x * rv[(2, 0)],
        rv[(0, 1)] - v.x * rv[(2, 1)],
        rv[(1, 0)] - v.y * rv[(2, 0)],
        rv[(1, 1)] - v.y * rv[(2, 1)],
    );
    let a = b.try_inverse()? * jac;
    // largest singular value of a 2x2 matrix: sqrt of the larger eigenvalue of A^T A
    let ata = a.transpose() * a;
    let tr = ata.trace();
    let det = ata.determinant();
    let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
    let gamma = (0.5 * tr + disc).sqrt();
    if !(gamma.is_finite() && gamma > 0.0) {
        return None;
    }
    let r22 = a / gamma;
    let c1 = r22.column(0).into_owned();
    let c2 = r22.column(1).into_owned();
    let b1 = (1.0 - c1.norm_squared()).max(0.0).sqrt();
    let mut b2 = (1.0 - c2.norm_squared()).max(0.0).sqrt();
    if -(r22.transpose() * r22)[(0, 1)] < 0.0 {
        b2 = -b2;
    }
    let ca = Vector3::new(c1.x, c1.y, b1).cross(&Vector3::new(c2.x, c2.y, b2));
    let (c, a33) = (Vector2::new(ca.x, ca.y), ca.z);
    let r1 = Matrix3::new(
        r22[(0, 0)],
        r22[(0, 1)],
        c.x,
        r22[(1, 0)],
        r22[(1, 1)],
        c.y,
        b1,
        b2,
        a33,
    );
    let r2 = Matrix3::new(
        r22[(0, 0)],
        r22[(0, 1)],
        -c.x,
        r22[(1, 0)],
        r22[(1, 1)],
        -c.y,
        -b1,
        -b2,
        a33,
    );
    let out = [rv * r1, rv * r2];
    out.iter()
        .all(|r| r.iter().all(|v| v.is_finite()))
        .then_some(out)
}

/// The rotation taking the optical axis `(0, 0, 1)` onto the ray through `(v, 1)`.
fn rotation_to_ray(v: &Vector2<f64>) -> Matrix3<f64> {
    let ray = Vector3::new(v.x, v.y, 1.0).normalize();
    let axis = Vector3::z().cross(&ray);
    let s = axis.norm();
    if s < 1e-12 {
        return Matrix3::identity();
    }
    So3::exp(&(axis / s * s.atan2(ray.z))).matrix()
}

/// Least-squares translation of rotation `r` over the corners' normalized coordinates.
fn translation(
    r: &Matrix3<f64>,
    object: &[Point3<f64>; 4],
    normalized: &[[f64; 2]; 4],
) -> Option<Vector3<f64>> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (p, [x, y]) in object.iter().zip(normalized) {
        let rp = r * p.coords;
        // t_x - x t_z = x (R P)_z - (R P)_x ; t_y - y t_z = y (R P)_z - (R P)_y
        for (row, rhs) in [
            (Vector3::new(1.0, 0.0, -x), x * rp.z - rp.x),
            (Vector3::new(0.0, 1.0, -y), y * rp.z - rp.y),
        ] {
            ata += row * row.transpose();
            atb += row * rhs;
        }
    }
    ata.try_inverse().map(|i| i * atb)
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
