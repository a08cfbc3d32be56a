//! Both poses `camera_from_tag` of one square tag from its four corners: the planar
//! ambiguity, before any refinement. The per-tag pose (`tagnav-estimation`) refines both;
//! the mapper (`tagnav-mapping`) keeps both as initialization candidates.
//!
//! 1. Undistort the corners to normalized coordinates `n_i = (X/Z, Y/Z)` with the camera's
//!    lens model (`CameraModel::pixel_to_normalized`, any lens).
//! 2. Homography `H` from the tag plane (metres, `z = 0`, the corners of
//!    [`tag_corners`]) to normalized coordinates: the 4-point solve on the unit square
//!    (`+-1`, for conditioning), rescaled to metres, `h33 = 1`.
//! 3. Infinitesimal plane-based pose estimation (IPPE, Collins & Bartoli, "Infinitesimal
//!    Plane-Based Pose Estimation", IJCV 2014, sec. 4): with `v = (h13, h23)` the image of
//!    the tag centre and `J` the 2x2 Jacobian of the homography there, `Rv` rotates the
//!    optical axis onto the ray through `v`, `B = [I2 | -v] Rv[:, 0..2]`, `A = B^-1 J`,
//!    `gamma` = largest singular value of `A`, `R22 = A / gamma`,
//!    `b = (sqrt(1 - |R22 e1|^2), +-sqrt(1 - |R22 e2|^2))` (sign of `-(R22^T R22)_12`),
//!    `[c; a] = [R22 e1; b1] x [R22 e2; b2]`, and the two rotations are
//!    `R1 = Rv [[R22, c], [b^T, a]]`, `R2 = Rv [[R22, -c], [-b^T, a]]`.
//! 4. Each rotation's translation is the linear least squares over the four corners of
//!    `(R P_i + t)_x - u_i (R P_i + t)_z = 0`, `(R P_i + t)_y - v_i (R P_i + t)_z = 0`.

use crate::homography;
use crate::tag_map::tag_corners;
use crate::{CameraModel, CoreError, Se3};
use nalgebra::{Matrix2, Matrix3, Point2, Point3, Vector2, Vector3};

/// The two IPPE solutions `camera_from_tag` (tagnav's tag frame) of a tag of `tag_size`
/// metres seen with these raw (distorted) corners, in detection order.
///
/// Errors ([`CoreError::TagPose`], naming the stage): a corner that cannot be
/// undistorted, degenerate (collinear) corners, a tag plane through the camera centre,
/// a degenerate homography Jacobian, singular translation equations.
pub fn ippe_candidates(
    corners: &[Point2<f64>; 4],
    tag_size: f64,
    camera: &CameraModel,
) -> Result<[Se3; 2], CoreError> {
    let model = tag_corners(tag_size);
    let mut normalized = [Vector2::zeros(); 4];
    for (n, c) in normalized.iter_mut().zip(corners) {
        *n = camera.pixel_to_normalized(c).ok_or(CoreError::TagPose {
            context: "undistorting a tag corner",
        })?;
    }
    let h = homography_from_square(&normalized, tag_size)?;
    let (r1, r2) = ippe_rotations(&h)?;
    let t1 = translation_given_rotation(&r1, &model, &normalized)?;
    let t2 = translation_given_rotation(&r2, &model, &normalized)?;
    Ok([Se3::from_rt(&r1, &t1), Se3::from_rt(&r2, &t2)])
}

/// Homography mapping tag-plane points (metres, corners of [`tag_corners`]) to the given
/// normalized image points, scaled so that `h33 = 1`: solved on the unit square (`+-1`) for
/// conditioning, then rescaled to metres.
fn homography_from_square(n: &[Vector2<f64>; 4], tag_size: f64) -> Result<Matrix3<f64>, CoreError> {
    let degenerate = CoreError::TagPose {
        context: "tag homography (degenerate corners)",
    };
    let unit = homography::from_unit_square_lu(&n.map(|p| [p.x, p.y])).ok_or(degenerate.clone())?;
    let k = 2.0 / tag_size;
    let mut h = unit;
    for r in 0..3 {
        h[(r, 0)] *= k;
        h[(r, 1)] *= k;
    }
    if h.iter().any(|v| !v.is_finite()) {
        return Err(degenerate);
    }
    Ok(h)
}

/// The two IPPE rotations `camera_from_tag` for a plane-to-normalized-image homography with
/// `h33 = 1` (tag centre at the plane origin).
fn ippe_rotations(h: &Matrix3<f64>) -> Result<(Matrix3<f64>, Matrix3<f64>), CoreError> {
    let v = Vector2::new(h[(0, 2)], h[(1, 2)]);
    // Jacobian of the homography at the origin.
    let j = Matrix2::new(
        h[(0, 0)] - h[(2, 0)] * v.x,
        h[(0, 1)] - h[(2, 1)] * v.x,
        h[(1, 0)] - h[(2, 0)] * v.y,
        h[(1, 1)] - h[(2, 1)] * v.y,
    );
    // Rv: rotation taking the optical axis onto the ray through v.
    let t = v.norm();
    let rv = if t < 1e-12 {
        Matrix3::identity()
    } else {
        let s = (1.0 + t * t).sqrt();
        let cos_th = 1.0 / s;
        let sin_th = (1.0 - 1.0 / (s * s)).max(0.0).sqrt();
        let k = Matrix3::new(0.0, 0.0, v.x, 0.0, 0.0, v.y, -v.x, -v.y, 0.0) / t;
        Matrix3::identity() + k * sin_th + k * k * (1.0 - cos_th)
    };
    let b = Matrix2::new(
        rv[(0, 0)] - v.x * rv[(2, 0)],
        rv[(0, 1)] - v.x * rv[(2, 1)],
        rv[(1, 0)] - v.y * rv[(2, 0)],
        rv[(1, 1)] - v.y * rv[(2, 1)],
    );
    let binv = b.try_inverse().ok_or(CoreError::TagPose {
        context: "IPPE (tag plane through the camera centre)",
    })?;
    let a = binv * j;
    let aat = a * a.transpose();
    let gamma = (0.5
        * (aat[(0, 0)]
            + aat[(1, 1)]
            + ((aat[(0, 0)] - aat[(1, 1)]).powi(2) + 4.0 * aat[(0, 1)].powi(2)).sqrt()))
    .sqrt();
    if !(gamma.is_finite() && gamma > 1e-15) {
        return Err(CoreError::TagPose {
            context: "IPPE (degenerate homography Jacobian)",
        });
    }
    let r22 = a / gamma;
    let hh = Matrix2::identity() - r22.transpose() * r22;
    let mut bvec = Vector2::new(hh[(0, 0)].max(0.0).sqrt(), hh[(1, 1)].max(0.0).sqrt());
    if hh[(0, 1)] < 0.0 {
        bvec.y = -bvec.y;
    }
    let d = Vector3::new(r22[(0, 0)], r22[(1, 0)], bvec.x).cross(&Vector3::new(
        r22[(0, 1)],
        r22[(1, 1)],
        bvec.y,
    ));
    let (c, a3) = (Vector2::new(d.x, d.y), d.z);
    let m1 = Matrix3::new(
        r22[(0, 0)],
        r22[(0, 1)],
        c.x,
        r22[(1, 0)],
        r22[(1, 1)],
        c.y,
        bvec.x,
        bvec.y,
        a3,
    );
    let m2 = Matrix3::new(
        r22[(0, 0)],
        r22[(0, 1)],
        -c.x,
        r22[(1, 0)],
        r22[(1, 1)],
        -c.y,
        -bvec.x,
        -bvec.y,
        a3,
    );
    Ok((rv * m1, rv * m2))
}

/// Least-squares translation for a known rotation (linear in `t`).
fn translation_given_rotation(
    r: &Matrix3<f64>,
    model: &[Point3<f64>; 4],
    n: &[Vector2<f64>; 4],
) -> Result<Vector3<f64>, CoreError> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (p, q) in model.iter().zip(n) {
        let rp = r * p.coords;
        for (row, rhs) in [
            (Vector3::new(1.0, 0.0, -q.x), q.x * rp.z - rp.x),
            (Vector3::new(0.0, 1.0, -q.y), q.y * rp.z - rp.y),
        ] {
            ata += row * row.transpose();
            atb += row * rhs;
        }
    }
    ata.try_inverse()
        .map(|inv| inv * atb)
        .ok_or(CoreError::TagPose {
            context: "tag translation",
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Distortion, So3};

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
            Se3::new(
                So3::from_rpy(std::f64::consts::PI, 0.0, 0.0),
                Vector3::new(0.0, 0.0, 0.8),
            ),
        ]
        .iter()
        .enumerate()
        {
            let corners = tag_corners(size).map(|p| {
                cam.project(&truth.transform_point(&p))
                    .unwrap_or(Point2::origin())
            });
            let cands = ippe_candidates(&corners, size, &cam).unwrap();
            let best = cands
                .iter()
                .map(|c| {
                    let d = truth.inverse() * *c;
                    d.translation.norm() + d.rotation.angle()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(best < 1e-6, "case {k}: {best}");
        }
    }

    #[test]
    fn collinear_corners_are_an_error() {
        let cam = CameraModel::d435_640x480();
        let corners = [0.0, 1.0, 2.0, 3.0].map(|x| Point2::new(100.0 + 10.0 * x, 200.0));
        assert!(matches!(
            ippe_candidates(&corners, 0.16, &cam),
            Err(CoreError::TagPose { .. })
        ));
    }
}
