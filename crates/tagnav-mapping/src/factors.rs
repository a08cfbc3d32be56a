//! The factors of the global solve: residuals, robust weights and Jacobians.
//!
//! Unknowns are keyframe body poses `map_from_body` (`B`) and tag poses `map_from_tag`
//! (`T`), each updated by a right perturbation, `B <- B exp(db)`, `T <- T exp(dt)`, with
//! `d = (rho, phi)` as in `Se3::exp`.
//!
//! - **Corner reprojection** (each corner `P` of the tag, in the tag frame, seen by a camera
//!   mounted at `key_from_camera = Q` on keyframe `B`): `y = B^-1 T P` (keyframe body frame),
//!   `p = Q^-1 y` (camera frame), `r = (pi(p) - z) / sigma_px` with `pi` the camera model's
//!   projection. `dy/ddb = [-I | [y]x]`, `dy/ddt = R_B^T R_T [I | -[P]x]`,
//!   `dp/d. = R_Q^T dy/d.`; `dpi/dp` is the camera model's `project_with_jacobian`, so any
//!   lens model works. Robust loss: Huber on the corner's 2-D residual norm `e = |r|`,
//!   `rho(e^2) = e^2` for `e <= k`, `2 k e - k^2` beyond; iteratively reweighted with
//!   `w = min(1, k / e)`.
//! - **Odometry between-factor** (consecutive keyframes `i`, `j` of one segment, measured
//!   `Z = odom_from_body_i^-1 odom_from_body_j`): `r = W log(Z_c^-1 B_i^-1 B_j)` with
//!   `W = diag(1/sigma)`, `sigma_trans = floor + k_t |t_Z|`,
//!   `sigma_rot = floor + k_r |angle_Z| + k_rt |t_Z|`, and `Z_c` the motion corrected by
//!   the odometry calibration `c` ([`calibrated`]: distance scale, heading error per metre
//!   and per radian), one unknown of the solve shared by all factors: a systematic error
//!   (unequal wheel radii) is not noise, and taken as noise it turns the whole map.
//!   Jacobians by central differences.
//! - **Tag prior** (a surveyed map, `--prior`): `r = W log(P^-1 T)`, `W` from the survey's
//!   position and orientation sigmas.
//! - **Planar constraint** (ground robot, plane `map_from_plane = P`): with `E = P^-1 B`,
//!   `r = (E.t_z, (R_E e_z)_x, (R_E e_z)_y) / sigma`: the body's height over the plane and
//!   its tilt. Jacobians by central differences.

use nalgebra::{
    Matrix2x3, Matrix3, Matrix3x6, Matrix6, Point2, Point3, SMatrix, Vector2, Vector3, Vector6,
};
use tagnav_core::geometry::skew;
use tagnav_core::{CameraModel, Se3, So3};

/// Step of the central differences on the tangent space.
const TANGENT_STEP: f64 = 1e-6;

/// One corner's linearization: weighted residual and Jacobians (rows already weighted by
/// `sqrt(w)`).
pub(crate) struct CornerTerm {
    pub r: Vector2<f64>,
    pub jb: SMatrix<f64, 2, 6>,
    pub jt: SMatrix<f64, 2, 6>,
}

/// Huber cost and weight of a residual norm `e` (in sigmas).
pub(crate) fn huber(e: f64, k: f64) -> (f64, f64) {
    if e <= k {
        (e * e, 1.0)
    } else {
        (2.0 * k * e - k * k, k / e)
    }
}

/// The projection and its Jacobian `d pixel / d point` (the camera model's own, any lens).
fn project_with_jacobian(
    cam: &CameraModel,
    p: &Point3<f64>,
) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
    cam.project_with_jacobian(&p.coords)
}

/// The corner residual's raw error (px) at the current poses; `None` behind the camera.
pub(crate) fn corner_error(
    cam: &CameraModel,
    b: &Se3,
    t: &Se3,
    q: &Se3,
    p: &Point3<f64>,
    z: &Point2<f64>,
) -> Option<Vector2<f64>> {
    let y = b.inverse().transform_point(&t.transform_point(p));
    let pc = q.inverse().transform_point(&y);
    cam.project(&pc).map(|px| px - z)
}

/// Linearizes one corner (see the module docs).
#[allow(clippy::too_many_arguments)]
pub(crate) fn corner_term(
    cam: &CameraModel,
    b: &Se3,
    t: &Se3,
    q: &Se3,
    p: &Point3<f64>,
    z: &Point2<f64>,
    sigma: f64,
    k: f64,
) -> Option<CornerTerm> {
    let y = b.inverse().transform_point(&t.transform_point(p));
    let pc = q.inverse().transform_point(&y);
    let (px, jp) = project_with_jacobian(cam, &pc)?;
    let r = (px - z) / sigma;
    let (_, w) = huber(r.norm(), k);
    let sw = w.sqrt();
    let rq_t = q.rotation.matrix().transpose();
    let mut dy_db = Matrix3x6::zeros();
    dy_db
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-Matrix3::identity()));
    dy_db
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&skew(&y.coords));
    let mut dp_dt = Matrix3x6::zeros();
    dp_dt
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    dp_dt
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(&p.coords)));
    let rbt_rt = b.rotation.matrix().transpose() * t.rotation.matrix();
    let a = jp * rq_t / sigma * sw;
    Some(CornerTerm {
        r: r * sw,
        jb: a * dy_db,
        jt: a * rbt_rt * dp_dt,
    })
}

/// The odometry calibration applied to a measured relative motion `Z = (R, t)` of a
/// keyframe whose vertical (the odometry frame's z, the gravity axis of a VIO) is `up` in
/// its body frame: `Z_c = (Rot(up, -(c1 |t| + c2 turned)) R, (1 - c0) t)`, with `turned`
/// the turn about `up` (`log(R) . up`) and `c = (c0, c1, c2, ..)` the scale error of the
/// travelled distance, the heading error per metre and per radian turned (wheel odometry:
/// unequal wheel radii and a wrong wheel separation; VIO: scale and yaw drift). Planar
/// odometry has `up = z`. `c = 0` is the odometry as measured.
pub(crate) fn calibrated(z: &Se3, up: &Vector3<f64>, c: &Vector6<f64>) -> Se3 {
    let dist = z.translation.norm();
    let turned = z.rotation.log().dot(up);
    let correction = So3::exp(&(up * -(c[1] * dist + c[2] * turned)));
    Se3::new(correction * z.rotation, z.translation * (1.0 - c[0]))
}

/// The odometry factor's whitened residual `W log(Z_c^-1 B_i^-1 B_j)`.
pub(crate) fn odometry_residual(
    bi: &Se3,
    bj: &Se3,
    z: &Se3,
    up: &Vector3<f64>,
    w: &Vector6<f64>,
    c: &Vector6<f64>,
) -> Vector6<f64> {
    (calibrated(z, up, c).inverse() * bi.inverse() * *bj)
        .log()
        .component_mul(w)
}

fn perturbed(b: &Se3, k: usize, h: f64) -> Se3 {
    let mut d = Vector6::zeros();
    d[k] = h;
    *b * Se3::exp(&d)
}

/// The odometry factor's linearization: residual and Jacobians on both poses and on the
/// calibration (central differences).
pub(crate) struct OdometryTerm {
    pub r: Vector6<f64>,
    pub ji: Matrix6<f64>,
    pub jj: Matrix6<f64>,
    pub jc: Matrix6<f64>,
}

/// The odometry factor: residual and Jacobians (central differences).
pub(crate) fn odometry_term(
    bi: &Se3,
    bj: &Se3,
    z: &Se3,
    up: &Vector3<f64>,
    w: &Vector6<f64>,
    c: &Vector6<f64>,
) -> OdometryTerm {
    let r = odometry_residual(bi, bj, z, up, w, c);
    let mut ji = Matrix6::zeros();
    let mut jj = Matrix6::zeros();
    let mut jc = Matrix6::zeros();
    let h = TANGENT_STEP;
    for k in 0..6 {
        let dp = odometry_residual(&perturbed(bi, k, h), bj, z, up, w, c);
        let dm = odometry_residual(&perturbed(bi, k, -h), bj, z, up, w, c);
        ji.set_column(k, &((dp - dm) / (2.0 * h)));
        let dp = odometry_residual(bi, &perturbed(bj, k, h), z, up, w, c);
        let dm = odometry_residual(bi, &perturbed(bj, k, -h), z, up, w, c);
        jj.set_column(k, &((dp - dm) / (2.0 * h)));
    }
    for k in 0..CALIBRATION_PARAMETERS {
        let mut cp = *c;
        cp[k] += h;
        let mut cm = *c;
        cm[k] -= h;
        let dp = odometry_residual(bi, bj, z, up, w, &cp);
        let dm = odometry_residual(bi, bj, z, up, w, &cm);
        jc.set_column(k, &((dp - dm) / (2.0 * h)));
    }
    OdometryTerm { r, ji, jj, jc }
}

/// Parameters of the odometry calibration in use (of the six of its block).
pub(crate) const CALIBRATION_PARAMETERS: usize = 3;

/// A prior on a tag pose (a survey): whitened residual `W log(P^-1 T)`.
pub(crate) fn tag_prior_residual(t: &Se3, prior: &Se3, w: &Vector6<f64>) -> Vector6<f64> {
    (prior.inverse() * *t).log().component_mul(w)
}

/// The tag prior: residual and Jacobian on the tag (central differences).
pub(crate) fn tag_prior_term(
    t: &Se3,
    prior: &Se3,
    w: &Vector6<f64>,
) -> (Vector6<f64>, Matrix6<f64>) {
    let r = tag_prior_residual(t, prior, w);
    let mut j = Matrix6::zeros();
    for k in 0..6 {
        let dp = tag_prior_residual(&perturbed(t, k, TANGENT_STEP), prior, w);
        let dm = tag_prior_residual(&perturbed(t, k, -TANGENT_STEP), prior, w);
        j.set_column(k, &((dp - dm) / (2.0 * TANGENT_STEP)));
    }
    (r, j)
}

/// The planar constraint's whitened residual.
pub(crate) fn planar_residual(plane_inv: &Se3, b: &Se3, sigma: f64) -> Vector3<f64> {
    let e = *plane_inv * *b;
    let up = e.rotation.rotate(&Vector3::z());
    Vector3::new(e.translation.z, up.x, up.y) / sigma
}

/// The planar constraint: residual and Jacobian (central differences).
pub(crate) fn planar_term(
    plane_inv: &Se3,
    b: &Se3,
    sigma: f64,
) -> (Vector3<f64>, SMatrix<f64, 3, 6>) {
    let r = planar_residual(plane_inv, b, sigma);
    let mut j = SMatrix::<f64, 3, 6>::zeros();
    for k in 0..6 {
        let dp = planar_residual(plane_inv, &perturbed(b, k, TANGENT_STEP), sigma);
        let dm = planar_residual(plane_inv, &perturbed(b, k, -TANGENT_STEP), sigma);
        j.set_column(k, &((dp - dm) / (2.0 * TANGENT_STEP)));
    }
    (r, j)
}

/// Odometry whitening weights `1 / sigma` of a measured relative motion.
pub(crate) fn odometry_weights(z: &Se3, c: &crate::MapperConfig) -> Vector6<f64> {
    let dist = z.translation.norm();
    let angle = z.rotation.angle();
    let st = c.odom_trans_floor + c.odom_trans_per_m * dist;
    let sr = c.odom_rot_floor + c.odom_rot_per_rad * angle + c.odom_rot_per_m * dist;
    Vector6::new(1.0 / st, 1.0 / st, 1.0 / st, 1.0 / sr, 1.0 / sr, 1.0 / sr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_jacobians_match_finite_differences() {
        let cam = CameraModel::d435_640x480();
        let b = Se3::from_xyz_rpy(0.3, -0.2, 0.0, 0.0, 0.0, 0.4);
        let q = Se3::from_xyz_rpy(0.1, 0.0, 0.3, -1.5, 0.0, -1.6);
        let cam_pose = b * q;
        let t = cam_pose * Se3::from_xyz_rpy(0.05, -0.02, 1.8, 2.9, 0.2, 0.1);
        let p = Point3::new(0.07, -0.07, 0.0);
        let z = Point2::new(300.0, 200.0);
        let term = corner_term(&cam, &b, &t, &q, &p, &z, 1.0, 1e9).unwrap();
        let h = 1e-6;
        for k in 0..6 {
            let e = |bb: &Se3, tt: &Se3| corner_error(&cam, bb, tt, &q, &p, &z).unwrap();
            let fd_b = (e(&perturbed(&b, k, h), &t) - e(&perturbed(&b, k, -h), &t)) / (2.0 * h);
            let fd_t = (e(&b, &perturbed(&t, k, h)) - e(&b, &perturbed(&t, k, -h))) / (2.0 * h);
            assert!(
                (fd_b - term.jb.column(k)).norm() < 1e-2 * (1.0 + fd_b.norm()),
                "b{k}"
            );
            assert!(
                (fd_t - term.jt.column(k)).norm() < 1e-2 * (1.0 + fd_t.norm()),
                "t{k}"
            );
        }
    }

    #[test]
    fn huber_is_quadratic_then_linear() {
        assert_eq!(huber(1.0, 2.0), (1.0, 1.0));
        let (c, w) = huber(4.0, 2.0);
        assert_eq!((c, w), (12.0, 0.5));
    }
}
