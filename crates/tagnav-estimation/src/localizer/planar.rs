//! The planar Levenberg-Marquardt solve with Huber weights over the corners of a set of tags
//! (module docs of [`super`], step 3), its chi-square tests and its covariance (step 4).

use super::{Localizer, TagObs, PLANAR_COST_TOLERANCE, PLANAR_STEP_TOLERANCE};
use crate::tag_pose::project_with_jacobian;
use nalgebra::{Matrix2x3, Matrix3, Point2, Point3, Vector3};
use tagnav_core::Se2;

/// Result of the planar solve on a set of tags.
pub(super) struct PlanarFit {
    pub(super) pose: Se2,
    pub(super) info: Matrix3<f64>,
    pub(super) sum_sq_px: f64,
    pub(super) n_corners: usize,
}

impl Localizer {
    /// Camera-frame point of a map point for the planar pose, with `d p_c / d(x, y, yaw)`.
    pub(super) fn camera_point(&self, pose: &Se2, p: &Point3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let (s, c) = pose.theta.sin_cos();
        let dx = p.x - pose.x;
        let dy = p.y - pose.y;
        let pb = Vector3::new(c * dx + s * dy, -s * dx + c * dy, p.z);
        let pc = self.camera_from_base_r * pb + self.camera_from_base_t;
        let dpb = Matrix3::new(-c, -s, pb.y, s, -c, -pb.x, 0.0, 0.0, 0.0);
        (pc, self.camera_from_base_r * dpb)
    }

    /// Chi-square of a tag not in the solve against the prediction of a pose with
    /// covariance `p`: `r^T (sigma^2 I + J P J^T)^-1 r` over its 8 residuals.
    pub(super) fn innovation_chi2(&self, pose: &Se2, p: &Matrix3<f64>, o: &TagObs) -> f64 {
        let sigma2 = self.config.pixel_sigma.powi(2);
        let mut j = nalgebra::SMatrix::<f64, 8, 3>::zeros();
        let mut r = nalgebra::SVector::<f64, 8>::zeros();
        for (i, (pm, z)) in o.corners_map.iter().zip(&o.pixels).enumerate() {
            let (pc, dpc) = self.camera_point(pose, pm);
            let Some((px, dpx)) = project_with_jacobian(&self.camera, &pc) else {
                return f64::INFINITY;
            };
            j.fixed_view_mut::<2, 3>(2 * i, 0).copy_from(&(dpx * dpc));
            r[2 * i] = px.x - z.x;
            r[2 * i + 1] = px.y - z.y;
        }
        let s = nalgebra::SMatrix::<f64, 8, 8>::identity() * sigma2 + j * p * j.transpose();
        match s.cholesky() {
            Some(c) => r.dot(&c.solve(&r)),
            None => f64::INFINITY,
        }
    }

    /// Unweighted chi-square of one tag's corners at a pose (infinite if not projectable).
    pub(super) fn tag_chi2(&self, pose: &Se2, o: &TagObs, sigma: f64) -> f64 {
        let mut c = 0.0;
        for (p, z) in o.corners_map.iter().zip(&o.pixels) {
            let (pc, _) = self.camera_point(pose, p);
            match project_with_jacobian(&self.camera, &pc) {
                Some((px, _)) => c += (px - z).norm_squared(),
                None => return f64::INFINITY,
            }
        }
        c / (sigma * sigma)
    }

    /// Robust cost, normal equations and per-tag chi-square at a pose.
    #[allow(clippy::type_complexity)]
    pub(super) fn linearize(
        &self,
        obs: &[TagObs],
        active: &[bool],
        pose: &Se2,
    ) -> Option<(f64, Matrix3<f64>, Vector3<f64>, f64, usize)> {
        let sigma = self.config.pixel_sigma;
        let k = self.config.huber_k;
        let mut cost = 0.0;
        let mut h = Matrix3::zeros();
        let mut g = Vector3::zeros();
        let mut sum_sq = 0.0;
        let mut n = 0;
        for (i, o) in obs.iter().enumerate() {
            if !active[i] {
                continue;
            }
            for (p, z) in o.corners_map.iter().zip(&o.pixels) {
                let (pc, dpc) = self.camera_point(pose, p);
                let (px, dpx) = project_with_jacobian(&self.camera, &pc)?;
                let r = px - z;
                let r2 = r.norm_squared();
                sum_sq += r2;
                n += 1;
                let s = r2.sqrt() / sigma;
                let (rho, w) = if s <= k {
                    (s * s, 1.0)
                } else {
                    (2.0 * k * s - k * k, k / s)
                };
                cost += rho;
                let j = dpx * dpc; // 2x3
                let wj = w / (sigma * sigma);
                h += j.transpose() * j * wj;
                g += j.transpose() * r * wj;
            }
        }
        Some((cost, h, g, sum_sq, n))
    }

    pub(super) fn solve_planar(
        &self,
        obs: &[TagObs],
        active: &[bool],
        start: Se2,
    ) -> Option<PlanarFit> {
        self.solve_planar_capped(obs, active, start, self.config.max_iterations)
    }

    /// Levenberg-Marquardt over `(x, y, yaw)` on the active tags' corners.
    pub(super) fn solve_planar_capped(
        &self,
        obs: &[TagObs],
        active: &[bool],
        start: Se2,
        max_iterations: usize,
    ) -> Option<PlanarFit> {
        let mut pose = start;
        let (mut cost, mut h, mut g, mut sum_sq, mut n) = self.linearize(obs, active, &pose)?;
        let mut lambda = 1e-6;
        'outer: for _ in 0..max_iterations {
            let mut accepted = false;
            while lambda < 1e10 {
                let mut a = h;
                for d in 0..3 {
                    a[(d, d)] += lambda * h[(d, d)].max(1e-12);
                }
                let Some(delta) = a.cholesky().map(|c| -c.solve(&g)) else {
                    lambda *= 10.0;
                    continue;
                };
                if delta.norm() < PLANAR_STEP_TOLERANCE {
                    break 'outer; // at the optimum: no need to evaluate the step
                }
                let cand = Se2::new(pose.x + delta.x, pose.y + delta.y, pose.theta + delta.z);
                if let Some(lin) = self.linearize(obs, active, &cand) {
                    if lin.0 <= cost {
                        let small = cost - lin.0 <= PLANAR_COST_TOLERANCE * cost;
                        pose = cand;
                        (cost, h, g, sum_sq, n) = lin;
                        lambda = (lambda * 0.1).max(1e-12);
                        accepted = true;
                        if small {
                            break 'outer;
                        }
                        break;
                    }
                }
                lambda *= 10.0;
            }
            if !accepted {
                break;
            }
        }
        Some(PlanarFit {
            pose,
            info: h,
            sum_sq_px: sum_sq,
            n_corners: n,
        })
    }

    pub(super) fn covariance(
        &self,
        obs: &[TagObs],
        active: &[bool],
        fit: &PlanarFit,
    ) -> Option<Matrix3<f64>> {
        let cov = fit.info.cholesky()?.inverse();
        if !obs
            .iter()
            .zip(active)
            .any(|(o, a)| *a && o.position_sigma.is_some_and(|s| s > 0.0))
        {
            return Some(cov);
        }
        let sigma = self.config.pixel_sigma;
        let k = self.config.huber_k;
        let mut extra = Matrix3::zeros();
        for (o, _) in obs
            .iter()
            .zip(active)
            .filter(|(o, a)| **a && o.position_sigma.is_some())
        {
            let ps = o.position_sigma.unwrap_or(0.0);
            // J_k^T W_k (d r_k / d t_k): 3x3. d p_c / d P_map = R_cb Rz(-yaw).
            let (s, c) = fit.pose.theta.sin_cos();
            let rz = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
            let dpc_dpm = self.camera_from_base_r * rz;
            let mut m = Matrix3::zeros();
            for (p, z) in o.corners_map.iter().zip(&o.pixels) {
                let (pc, dpc) = self.camera_point(&fit.pose, p);
                let (px, dpx): (Point2<f64>, Matrix2x3<f64>) =
                    project_with_jacobian(&self.camera, &pc)?;
                let sres = (px - z).norm() / sigma;
                let w = if sres <= k { 1.0 } else { k / sres };
                let j = dpx * dpc;
                let jm = dpx * dpc_dpm;
                m += j.transpose() * jm * (w / (sigma * sigma));
            }
            let sk = cov * m;
            extra += sk * sk.transpose() * (ps * ps);
        }
        Some(cov + extra)
    }
}
