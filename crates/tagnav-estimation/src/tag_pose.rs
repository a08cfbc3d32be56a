//! One tag's pose `camera_from_tag` from its four detected corners.
//!
//! ## Frames
//! The result is in tagnav's tag frame (crate docs of `tagnav-core`): origin at the centre of
//! the black border square, **x right, y up, z out of the printed face**. AprilTag 3's own
//! `estimate_tag_pose` uses x right, y down, z into the tag; the two differ by a half turn
//! about x, `tagnav_from_apriltag3 = Rx(pi)`, see [`TagPoseSolution::camera_from_tag_apriltag3`].
//!
//! ## Method
//! 1. Undistort the corners to normalized coordinates `n_i = (X/Z, Y/Z)` with the camera's
//!    lens model (pinhole with plumb_bob, or equidistant fisheye: `CameraModel`).
//! 2. Homography `H` from the tag plane (metres, `z = 0`) to normalized coordinates by the
//!    4-point DLT with `h33 = 1` (exact for 4 points).
//! 3. Infinitesimal plane-based pose estimation (IPPE, Collins & Bartoli, IJCV 2014, sec. 4):
//!    with `v = (h13, h23)` the image of the tag centre and `J` the 2x2 Jacobian of the
//!    homography there, `Rv` rotates the optical axis onto the ray through `v`,
//!    `B = [I2 | -v] Rv[:, 0..2]`, `A = B^-1 J`, `gamma` = largest singular value of `A`,
//!    `R22 = A / gamma`, `b = (sqrt(1 - |R22 e1|^2), +-sqrt(1 - |R22 e2|^2))` (sign of
//!    `-(R22^T R22)_12`), `[c; a] = [R22 e1; b1] x [R22 e2; b2]`, and the two rotations are
//!    `R1 = Rv [[R22, c], [b^T, a]]`, `R2 = Rv [[R22, -c], [-b^T, a]]` (the planar ambiguity).
//!    The translation of each follows linearly: `(R P_i + t)_x - u_i (R P_i + t)_z = 0`,
//!    `(R P_i + t)_y - v_i (R P_i + t)_z = 0`, least squares over the four corners.
//!    Steps 1-3 are `tagnav_core::ippe`, shared with the mapper's initialization.
//! 4. Each solution is refined by Levenberg-Marquardt on SE(3) over the distorted pixel
//!    residuals `r_i = pi(T P_i) - z_i`, with the left perturbation `T <- exp(xi) T` and the
//!    analytic Jacobian `dr/dxi = (d pixel / dP) [I | -[P]x]`
//!    (`CameraModel::project_with_jacobian`; pinhole: `K D(n) dn/dP`, `D` the distortion
//!    Jacobian, `dn/dP = [[1/Z, 0, -X/Z^2], [0, 1/Z, -Y/Z^2]]`).
//! 5. The solution with the lower reprojection error is `best`; its covariance is
//!    `(J^T J)^-1 sigma_px^2` over `xi = (rho, phi)` of the left perturbation (camera frame).

use crate::{EstimationError, Result};
use nalgebra::{Matrix2x3, Matrix3, Matrix6, Point2, Point3, SMatrix, SVector, Vector3, Vector6};
use tagnav_core::geometry::skew;
use tagnav_core::tag_map::tag_corners;
use tagnav_core::{CameraModel, Detection, Se3, So3};

/// Iteration cap of the Levenberg-Marquardt refinement (it converges in 3-6 from IPPE).
const LM_MAX_ITERATIONS: usize = 30;
/// Initial LM damping (relative to the diagonal of `J^T J`): small, IPPE starts close.
const LM_INITIAL_LAMBDA: f64 = 1e-4;
/// Stop when a step changes the pose by less than this (tangent norm).
const LM_STEP_TOLERANCE: f64 = 1e-9;
/// Stop when a step lowers the cost by less than this fraction.
const LM_COST_TOLERANCE: f64 = 1e-9;
/// Two refined solutions closer than this (rad and relative translation) are the same one.
const SAME_SOLUTION_TOLERANCE: f64 = 1e-6;
/// Points closer to the camera plane than this (m) cannot be projected.
const MIN_DEPTH: f64 = 1e-6;

/// One solution of the planar ambiguity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagPoseSolution {
    /// Pose of the tag (tagnav's tag frame: z out of the face) in the camera optical frame.
    pub camera_from_tag: Se3,
    /// RMS distance between the detected corners and the corners this pose projects (px).
    pub reprojection_rms_px: f64,
}

impl TagPoseSolution {
    /// The same pose in AprilTag 3's tag frame (x right, y down, z into the tag), i.e. what
    /// `estimate_tag_pose` of the C library reports: `camera_from_tag * Rx(pi)`.
    pub fn camera_from_tag_apriltag3(&self) -> Se3 {
        self.camera_from_tag * tagnav_from_apriltag3()
    }
}

/// The rotation between tagnav's tag frame and AprilTag 3's: a half turn about x
/// (`y -> -y`, `z -> -z`). Maps AprilTag 3 tag coordinates into tagnav tag coordinates.
pub fn tagnav_from_apriltag3() -> Se3 {
    Se3::new(
        So3::from_matrix(&Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)),
        Vector3::zeros(),
    )
}

/// A tag's pose: the better solution of the planar ambiguity, the other one, and the
/// covariance of the better one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagPose {
    /// The solution with the lower reprojection error (what AprilTag 3 returns).
    pub best: TagPoseSolution,
    /// The other solution of the ambiguity; `None` when both refine to the same pose.
    pub alternative: Option<TagPoseSolution>,
    /// Covariance of `best` over the left-perturbation tangent `(rho, phi)` in the camera
    /// frame: `camera_from_tag = exp(xi) * best.camera_from_tag`, `xi ~ N(0, covariance)`.
    pub covariance: Matrix6<f64>,
}

impl TagPose {
    /// Both solutions, best first.
    pub fn solutions(&self) -> impl Iterator<Item = &TagPoseSolution> {
        std::iter::once(&self.best).chain(self.alternative.iter())
    }
}

/// Estimates a tag's `camera_from_tag` from a detection's corners.
///
/// `tag_size` is the black border edge (m), `pixel_sigma` the standard deviation of the
/// corner noise along each image axis (px), used for the covariance.
///
/// Errors: non-finite corners, `tag_size` or `pixel_sigma` not positive, corners that
/// cannot be undistorted, degenerate (collinear) corners, singular normal equations.
pub fn estimate_tag_pose(
    detection: &Detection,
    tag_size: f64,
    camera: &CameraModel,
    pixel_sigma: f64,
) -> Result<TagPose> {
    estimate_tag_pose_from_corners(&detection.corners, tag_size, camera, pixel_sigma)
}

/// [`estimate_tag_pose`] from the four corners alone (detection order: the tag's
/// bottom-left, bottom-right, top-right, top-left).
pub fn estimate_tag_pose_from_corners(
    corners: &[Point2<f64>; 4],
    tag_size: f64,
    camera: &CameraModel,
    pixel_sigma: f64,
) -> Result<TagPose> {
    if !(tag_size.is_finite() && tag_size > 0.0) {
        return Err(EstimationError::InvalidConfig {
            name: "tag_size",
            value: tag_size,
            reason: "must be positive and finite",
        });
    }
    if !(pixel_sigma.is_finite() && pixel_sigma > 0.0) {
        return Err(EstimationError::InvalidConfig {
            name: "pixel_sigma",
            value: pixel_sigma,
            reason: "must be positive and finite",
        });
    }
    let model = tag_corners(tag_size);
    let mut sols = Vec::with_capacity(2);
    for start in ippe_candidates(corners, tag_size, camera)? {
        if let Ok(refined) = refine_pose(&start, &model, corners, camera) {
            sols.push(refined);
        }
    }
    sols.sort_by(|a, b| a.rms.total_cmp(&b.rms));
    let mut it = sols.into_iter();
    let best = it.next().ok_or(EstimationError::Numerical {
        context: "refining the tag pose",
    })?;
    let alternative = it
        .next()
        .filter(|alt| !same_pose(&alt.pose, &best.pose))
        .map(|alt| TagPoseSolution {
            camera_from_tag: alt.pose,
            reprojection_rms_px: alt.rms,
        });
    let info = best.jtj;
    let covariance = info
        .cholesky()
        .map(|c| c.inverse() * (pixel_sigma * pixel_sigma))
        .ok_or(EstimationError::Numerical {
            context: "inverting the tag pose information matrix",
        })?;
    Ok(TagPose {
        best: TagPoseSolution {
            camera_from_tag: best.pose,
            reprojection_rms_px: best.rms,
        },
        alternative,
        covariance,
    })
}

/// The four corners' joint 8x8 covariance (px^2, `x0, y0, x1, y1, ...`): each corner's own
/// 2x2 block and, where the detector gave them, the blocks of neighbouring corners, which
/// share an edge (`Detection::corner_cross_covariance`).
#[derive(Debug, Clone, Copy)]
pub struct CornerCovariance<'a> {
    /// Each corner's covariance.
    pub corners: &'a [nalgebra::Matrix2<f64>; 4],
    /// `Cov(corner j, corner j+1 mod 4)`; `None`: uncorrelated.
    pub neighbours: Option<&'a [nalgebra::Matrix2<f64>; 4]>,
}

impl<'a> CornerCovariance<'a> {
    /// A detection's corner covariance, `None` where the detector measured none.
    pub fn of(detection: &'a Detection) -> Option<Self> {
        Some(CornerCovariance {
            corners: detection.corner_covariance.as_ref()?,
            neighbours: detection.corner_cross_covariance.as_ref(),
        })
    }

    /// The joint 8x8 matrix; `Err` for a non-finite entry.
    pub fn matrix(&self) -> Result<SMatrix<f64, 8, 8>> {
        let mut m = SMatrix::<f64, 8, 8>::zeros();
        for (k, s) in self.corners.iter().enumerate() {
            m.fixed_view_mut::<2, 2>(2 * k, 2 * k).copy_from(s);
        }
        if let Some(cross) = self.neighbours {
            for (k, c) in cross.iter().enumerate() {
                let l = (k + 1) % 4;
                m.fixed_view_mut::<2, 2>(2 * k, 2 * l).copy_from(c);
                m.fixed_view_mut::<2, 2>(2 * l, 2 * k)
                    .copy_from(&c.transpose());
            }
        }
        if m.iter().all(|v| v.is_finite()) {
            Ok(m)
        } else {
            Err(EstimationError::NonFinite {
                what: "corner covariance",
            })
        }
    }
}

/// The covariance of a tag pose fitted to `corners` (unweighted least squares, as
/// [`estimate_tag_pose`] does) when the corners carry the joint covariance `S` (the
/// detector's corner fit): the sandwich `A^-1 J^T S J A^-1`, `A = J^T J`, `J` the 8x6
/// reprojection Jacobian at `camera_from_tag`, over the same left-perturbation tangent as
/// [`TagPose::covariance`].
pub fn tag_pose_covariance_from_corners(
    camera_from_tag: &Se3,
    corners: &[Point2<f64>; 4],
    corner_covariance: &SMatrix<f64, 8, 8>,
    tag_size: f64,
    camera: &CameraModel,
) -> Result<Matrix6<f64>> {
    let fail = EstimationError::Numerical {
        context: "tag pose covariance from corner covariances",
    };
    let model = tag_corners(tag_size);
    let (jac, _) = linearize(camera_from_tag, &model, corners, camera).ok_or(fail.clone())?;
    let a_inv = (jac.transpose() * jac)
        .cholesky()
        .ok_or(fail.clone())?
        .inverse();
    let cov = a_inv * (jac.transpose() * corner_covariance * jac) * a_inv;
    cov.iter().all(|v| v.is_finite()).then_some(cov).ok_or(fail)
}

/// A covariance over the left-perturbation tangent `(rho, phi)` of `camera_from_tag`
/// ([`TagPose::covariance`]) as the covariance of the tag's position and of its rotation
/// vector, both in the camera frame: the convention of ROS's `PoseWithCovariance`, and
/// the errors a user measures, `t_true - t` and `log(R_true R^T)`. To first order
/// `exp(xi) T` moves the position by `rho + phi x t` and the rotation by `phi`, so
/// `Cov(position, rotation) = G Cov(rho, phi) G^T`, `G = [[I, -[t]x], [0, I]]`. Far tags
/// need it: a tilt of the tag about its own centre is, in `(rho, phi)`, a rotation about
/// the camera and a translation of distance times as much, and past a few degrees the
/// error's `(rho, phi)` is no longer linear in the tilt.
pub fn position_rotation_covariance(
    camera_from_tag: &Se3,
    covariance: &Matrix6<f64>,
) -> Matrix6<f64> {
    let mut g = Matrix6::identity();
    g.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(&camera_from_tag.translation)));
    g * covariance * g.transpose()
}

/// The covariance of a single tag's pose as tagnav reports it: over the position and the
/// rotation vector of `best`, both in the camera frame ([`position_rotation_covariance`]),
/// from the corners' joint covariance (the corner fit's, else `pixel_sigma^2 I`), made
/// consistent with what the corners show:
///
/// 1. each solution's covariance is the sandwich of [`tag_pose_covariance_from_corners`],
///    scaled by `max(1, chi2 / 2)` where its corners' residuals `r` disagree with their
///    covariance `S` more than chance allows (`chi2 = r^T S^-1 r`, 8 residuals less 6 pose
///    parameters);
/// 2. the planar ambiguity: the other solution is as likely as `exp(-(chi2_alt -
///    chi2_best) / (2 c))` against the better one, `c` the better one's scale of step 1
///    (far, face-on tags: often near 1), so the
///    covariance about `best` is the mixture's second moment,
///    `p_b S_b + p_a (S_a + d d^T)`, `d` the other solution's offset from `best`.
pub fn reported_covariance(
    pose: &TagPose,
    corners: &[Point2<f64>; 4],
    corner_covariance: Option<CornerCovariance<'_>>,
    tag_size: f64,
    camera: &CameraModel,
    pixel_sigma: f64,
) -> Result<Matrix6<f64>> {
    let joint = match corner_covariance {
        Some(c) => c.matrix()?,
        None => SMatrix::<f64, 8, 8>::identity() * (pixel_sigma * pixel_sigma),
    };
    let fail = EstimationError::Numerical {
        context: "reported tag pose covariance",
    };
    let joint_chol = joint.cholesky().ok_or(fail.clone())?;
    let model = tag_corners(tag_size);
    // A solution's covariance (position, rotation) and the chi-square of its residuals.
    let solution = |camera_from_tag: &Se3| -> Result<(Matrix6<f64>, f64)> {
        let (_, res) = linearize(camera_from_tag, &model, corners, camera).ok_or(fail.clone())?;
        let chi2 = res.dot(&joint_chol.solve(&res));
        let left =
            tag_pose_covariance_from_corners(camera_from_tag, corners, &joint, tag_size, camera)?;
        let scale = (chi2 / 2.0).max(1.0);
        Ok((
            position_rotation_covariance(camera_from_tag, &left) * scale,
            chi2,
        ))
    };
    let best = pose.best.camera_from_tag;
    let (cov_best, chi2_best) = solution(&best)?;
    let Some(alt) = pose.alternative.map(|a| a.camera_from_tag) else {
        return Ok(cov_best);
    };
    let Ok((cov_alt, chi2_alt)) = solution(&alt) else {
        return Ok(cov_best);
    };
    // The likelihood ratio with the corner covariances as scaled for `best` (corners that
    // disagree with their covariances weigh the two solutions less sharply).
    let scale = (chi2_best / 2.0).max(1.0);
    let odds = (-(chi2_alt - chi2_best).max(0.0) / (2.0 * scale)).exp();
    let (p_best, p_alt) = (1.0 / (1.0 + odds), odds / (1.0 + odds));
    let dt = alt.translation - best.translation;
    let dr = (alt.rotation * best.rotation.inverse()).log();
    let d = Vector6::new(dt.x, dt.y, dt.z, dr.x, dr.y, dr.z);
    let cov = cov_best * p_best + (cov_alt + d * d.transpose()) * p_alt;
    cov.iter().all(|v| v.is_finite()).then_some(cov).ok_or(fail)
}

/// The two IPPE solutions `camera_from_tag` (unrefined, `tagnav_core::ippe`), for callers
/// that refine differently (the localizer's planar solve uses them only as seeds).
pub(crate) fn ippe_candidates(
    corners: &[Point2<f64>; 4],
    tag_size: f64,
    camera: &CameraModel,
) -> Result<[Se3; 2]> {
    if corners
        .iter()
        .any(|c| !(c.x.is_finite() && c.y.is_finite()))
    {
        return Err(EstimationError::NonFinite { what: "tag corner" });
    }
    tagnav_core::ippe::ippe_candidates(corners, tag_size, camera).map_err(|e| match e {
        tagnav_core::CoreError::TagPose { context } => EstimationError::Numerical { context },
        _ => EstimationError::Numerical {
            context: "single-tag pose",
        },
    })
}

fn same_pose(a: &Se3, b: &Se3) -> bool {
    let scale = a.translation.norm().max(1e-9);
    (a.rotation.inverse() * b.rotation).angle() < SAME_SOLUTION_TOLERANCE
        && (a.translation - b.translation).norm() < SAME_SOLUTION_TOLERANCE * scale
}

/// Projects a camera-frame point to a distorted pixel with the 2x3 Jacobian
/// `d pixel / d point` ([`CameraModel::project_with_jacobian`], any lens). `None` behind
/// (or at) the camera plane: the tag's corners must be in front of the camera, even for a
/// fisheye that sees further round.
pub(crate) fn project_with_jacobian(
    camera: &CameraModel,
    p: &Vector3<f64>,
) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
    if p.z <= MIN_DEPTH {
        return None;
    }
    camera.project_with_jacobian(p)
}

struct Refined {
    pose: Se3,
    rms: f64,
    jtj: Matrix6<f64>,
}

/// Residuals (8), Jacobian (8x6, left perturbation) and cost of a pose.
fn linearize(
    pose: &Se3,
    model: &[Point3<f64>; 4],
    obs: &[Point2<f64>; 4],
    camera: &CameraModel,
) -> Option<(SMatrix<f64, 8, 6>, SVector<f64, 8>)> {
    let mut jac = SMatrix::<f64, 8, 6>::zeros();
    let mut res = SVector::<f64, 8>::zeros();
    for (i, (p, z)) in model.iter().zip(obs).enumerate() {
        let pc = pose.transform_point(p).coords;
        let (px, dpx) = project_with_jacobian(camera, &pc)?;
        res[2 * i] = px.x - z.x;
        res[2 * i + 1] = px.y - z.y;
        let mut dp = SMatrix::<f64, 3, 6>::zeros();
        dp.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        dp.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&pc)));
        jac.fixed_view_mut::<2, 6>(2 * i, 0).copy_from(&(dpx * dp));
    }
    Some((jac, res))
}

fn cost_of(pose: &Se3, model: &[Point3<f64>; 4], obs: &[Point2<f64>; 4], cam: &CameraModel) -> f64 {
    let mut c = 0.0;
    for (p, z) in model.iter().zip(obs) {
        let pc = pose.transform_point(p);
        if pc.z <= MIN_DEPTH {
            return f64::INFINITY;
        }
        match cam.project(&pc) {
            Some(px) => c += (px - z).norm_squared(),
            None => return f64::INFINITY,
        }
    }
    c
}

/// Levenberg-Marquardt on SE(3) over the four corners' pixel residuals.
fn refine_pose(
    start: &Se3,
    model: &[Point3<f64>; 4],
    obs: &[Point2<f64>; 4],
    camera: &CameraModel,
) -> Result<Refined> {
    let fail = EstimationError::Numerical {
        context: "tag pose refinement",
    };
    let mut pose = *start;
    let mut cost = cost_of(&pose, model, obs, camera);
    if !cost.is_finite() {
        return Err(fail);
    }
    let mut lambda = LM_INITIAL_LAMBDA;
    for _ in 0..LM_MAX_ITERATIONS {
        let (jac, res) = linearize(&pose, model, obs, camera).ok_or(fail.clone())?;
        let jtj = jac.transpose() * jac;
        let g = jac.transpose() * res;
        let mut improved = false;
        let mut small_step = false;
        while lambda < 1e12 {
            let mut a = jtj;
            for k in 0..6 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(delta) = a.cholesky().map(|c| -c.solve(&g)) else {
                lambda *= 10.0;
                continue;
            };
            if delta.norm() < LM_STEP_TOLERANCE {
                small_step = true;
                improved = true;
                break; // converged: the step need not be evaluated
            }
            let cand = Se3::exp(&Vector6::from(delta)) * pose;
            let c = cost_of(&cand, model, obs, camera);
            if c <= cost {
                small_step =
                    delta.norm() < LM_STEP_TOLERANCE || cost - c <= LM_COST_TOLERANCE * cost;
                pose = cand;
                cost = c;
                lambda = (lambda * 0.1).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved || small_step {
            break;
        }
    }
    let (jac, _) = linearize(&pose, model, obs, camera).ok_or(fail)?;
    Ok(Refined {
        pose,
        rms: (cost / 4.0).sqrt(),
        jtj: jac.transpose() * jac,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn project_corners(cam: &CameraModel, camera_from_tag: &Se3, size: f64) -> [Point2<f64>; 4] {
        tag_corners(size).map(|p| cam.project(&camera_from_tag.transform_point(&p)).unwrap())
    }

    #[test]
    fn exact_corners_give_the_true_pose() {
        let cam = CameraModel::d435_640x480();
        let truth = Se3::new(
            So3::from_rpy(std::f64::consts::PI + 0.3, 0.4, 0.1),
            Vector3::new(0.1, -0.05, 1.2),
        );
        let corners = project_corners(&cam, &truth, 0.14);
        let tp = estimate_tag_pose_from_corners(&corners, 0.14, &cam, 0.5).unwrap();
        let b = tp.best.camera_from_tag;
        assert!((b.translation - truth.translation).norm() < 1e-9);
        assert!((b.rotation.inverse() * truth.rotation).angle() < 1e-9);
        assert!(tp.best.reprojection_rms_px < 1e-8);
        let alt = tp.alternative.unwrap();
        assert!(alt.reprojection_rms_px > tp.best.reprojection_rms_px);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let cam = CameraModel {
            distortion: tagnav_core::Distortion {
                k1: -0.2,
                k2: 0.05,
                p1: 0.001,
                p2: -0.002,
                k3: 0.0,
            },
            ..CameraModel::d435_640x480()
        };
        let pose = Se3::from_xyz_rpy(0.2, -0.1, 1.5, 2.9, 0.3, -0.2);
        let model = tag_corners(0.2);
        let obs = [Point2::origin(); 4];
        let (jac, res) = linearize(&pose, &model, &obs, &cam).unwrap();
        let h = 1e-6;
        for k in 0..6 {
            let mut d = Vector6::zeros();
            d[k] = h;
            let (_, rp) = linearize(&(Se3::exp(&d) * pose), &model, &obs, &cam).unwrap();
            let (_, rm) = linearize(&(Se3::exp(&-d) * pose), &model, &obs, &cam).unwrap();
            let fd = (rp - rm) / (2.0 * h);
            assert!(
                (fd - jac.column(k)).norm() < 1e-4 * (1.0 + fd.norm()),
                "{k}"
            );
        }
        assert!(res.iter().all(|v| v.is_finite()));
    }
}
