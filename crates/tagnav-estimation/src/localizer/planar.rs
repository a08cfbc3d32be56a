//! The planar Levenberg-Marquardt solve with Huber weights over the corners of a set of tags
//! (module docs of [`super`], step 3), its chi-square tests and its covariance (step 4).
//!
//! ## Camera tilt
//! With `tilt_sigma` set, the solve also estimates a small tilt of the camera
//! `t = (t_x, t_z)` about its own x (pitch) and z (roll) axes, with the prior
//! `t ~ N(0, tilt_sigma^2 I)`: an uneven floor, a bouncing suspension or a mount a little
//! off tilt the camera by tenths of a degree, which at 615 px of focal length moves a tag
//! by pixels — far more than its corner noise. The camera point becomes
//! `p_c = exp([t_x, 0, t_z]^) (R_cb p_b + t_cb)`, with `d p_c / d t = -[p_c]_x` (columns x
//! and z), and the prior adds `|t|^2 / tilt_sigma^2` to the robust cost. The pose's
//! information is the Schur complement of the tilt block,
//! `I_pose = H_pp - H_pt H_tt^-1 H_tp` (the tilt marginalised out).

use super::{Localizer, TagObs, PLANAR_COST_TOLERANCE, PLANAR_STEP_TOLERANCE};
use crate::tag_pose::project_with_jacobian;
use nalgebra::{Matrix2x3, Matrix3, Point2, Point3, SMatrix, SVector, Vector2, Vector3};
use tagnav_core::Se2;

/// The 5 parameters `(x, y, yaw, t_x, t_z)` of the tilted solve.
type Matrix5 = SMatrix<f64, 5, 5>;
type Vector5 = SVector<f64, 5>;
type Matrix3x5 = SMatrix<f64, 3, 5>;

/// Result of the planar solve on a set of tags.
pub(super) struct PlanarFit {
    pub(super) pose: Se2,
    /// The camera tilt `(t_x, t_z)` (rad; zero without `tilt_sigma`).
    pub(super) tilt: Vector2<f64>,
    /// Information of the pose, the tilt marginalised out.
    pub(super) info: Matrix3<f64>,
    pub(super) sum_sq_px: f64,
    pub(super) n_corners: usize,
}

/// No tilt.
pub(super) const LEVEL: Vector2<f64> = Vector2::new(0.0, 0.0);

impl Localizer {
    /// Camera-frame point of a map point for the planar pose and camera tilt, with
    /// `d p_c / d(x, y, yaw, t_x, t_z)`.
    pub(super) fn camera_point(
        &self,
        pose: &Se2,
        tilt: &Vector2<f64>,
        p: &Point3<f64>,
    ) -> (Vector3<f64>, Matrix3x5) {
        let (s, c) = pose.theta.sin_cos();
        let dx = p.x - pose.x;
        let dy = p.y - pose.y;
        let pb = Vector3::new(c * dx + s * dy, -s * dx + c * dy, p.z);
        let mut pc = self.camera_from_base_r * pb + self.camera_from_base_t;
        let dpb = Matrix3::new(-c, -s, pb.y, s, -c, -pb.x, 0.0, 0.0, 0.0);
        let mut dpose = self.camera_from_base_r * dpb;
        let mut j = Matrix3x5::zeros();
        if tilt != &LEVEL {
            let r = nalgebra::Rotation3::new(Vector3::new(tilt.x, 0.0, tilt.y));
            pc = r * pc;
            dpose = r.matrix() * dpose;
        }
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&dpose);
        // -[p_c]_x, columns x and z.
        j.set_column(3, &Vector3::new(0.0, -pc.z, pc.y));
        j.set_column(4, &Vector3::new(-pc.y, pc.x, 0.0));
        (pc, j)
    }

    /// Chi-square of a tag not in the solve against the prediction of a pose (and tilt)
    /// with covariance `p`: `r^T (sigma^2 I + J P J^T)^-1 r` over its 8 residuals.
    pub(super) fn innovation_chi2(
        &self,
        pose: &Se2,
        tilt: &Vector2<f64>,
        p: &Matrix3<f64>,
        o: &TagObs,
    ) -> f64 {
        let sigma2 = self.config.pixel_sigma.powi(2);
        let mut j = nalgebra::SMatrix::<f64, 8, 3>::zeros();
        let mut r = nalgebra::SVector::<f64, 8>::zeros();
        for (i, ((pm, z), a)) in o
            .corners_map
            .iter()
            .zip(&o.pixels)
            .zip(&o.whiten)
            .enumerate()
        {
            let (pc, dpc) = self.camera_point(pose, tilt, pm);
            let dpc = dpc.fixed_columns::<3>(0).into_owned();
            let Some((px, dpx)) = project_with_jacobian(&self.camera, &pc) else {
                return f64::INFINITY;
            };
            j.fixed_view_mut::<2, 3>(2 * i, 0)
                .copy_from(&(a * dpx * dpc));
            let ri = a * (px - z);
            r[2 * i] = ri.x;
            r[2 * i + 1] = ri.y;
        }
        let s = nalgebra::SMatrix::<f64, 8, 8>::identity() * sigma2 + j * p * j.transpose();
        match s.cholesky() {
            Some(c) => r.dot(&c.solve(&r)),
            None => f64::INFINITY,
        }
    }

    /// Unweighted chi-square of one tag's corners at a pose and tilt (infinite if not
    /// projectable).
    pub(super) fn tag_chi2(&self, pose: &Se2, tilt: &Vector2<f64>, o: &TagObs, sigma: f64) -> f64 {
        let mut c = 0.0;
        for ((p, z), a) in o.corners_map.iter().zip(&o.pixels).zip(&o.whiten) {
            let (pc, _) = self.camera_point(pose, tilt, p);
            match project_with_jacobian(&self.camera, &pc) {
                Some((px, _)) => c += (a * (px - z)).norm_squared(),
                None => return f64::INFINITY,
            }
        }
        c / (sigma * sigma)
    }

    /// Robust cost (with the tilt prior, and the yaw prior `(mean, variance)` if given),
    /// normal equations over `(x, y, yaw, t_x, t_z)`, sum of squared residuals and corner
    /// count at a pose and tilt. Without `tilt_sigma` the tilt block is the identity and
    /// its gradient zero, so the tilt stays at zero.
    #[allow(clippy::type_complexity)]
    pub(super) fn linearize(
        &self,
        obs: &[TagObs],
        active: &[bool],
        pose: &Se2,
        tilt: &Vector2<f64>,
        yaw_prior: Option<(f64, f64)>,
    ) -> Option<(f64, Matrix5, Vector5, f64, usize)> {
        let sigma = self.config.pixel_sigma;
        let k = self.config.huber_k;
        let tilted = self.config.tilt_sigma.is_some();
        let mut cost = 0.0;
        let mut h = Matrix5::zeros();
        let mut g = Vector5::zeros();
        let mut sum_sq = 0.0;
        let mut n = 0;
        for (i, o) in obs.iter().enumerate() {
            if !active[i] {
                continue;
            }
            for ((p, z), a) in o.corners_map.iter().zip(&o.pixels).zip(&o.whiten) {
                let (pc, dpc) = self.camera_point(pose, tilt, p);
                let (px, dpx) = project_with_jacobian(&self.camera, &pc)?;
                let r = a * (px - z);
                let dpx = a * dpx;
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
                let j = dpx * dpc; // 2x5
                let wj = w / (sigma * sigma);
                h += j.transpose() * j * wj;
                g += j.transpose() * r * wj;
            }
        }
        if let Some((mean, var)) = yaw_prior {
            // In the cost's units (squared sigmas), like the corners' terms.
            let d = tagnav_core::geometry::wrap_angle(pose.theta - mean);
            cost += d * d / var;
            h[(2, 2)] += 1.0 / var;
            g[2] += d / var;
        }
        match self.config.tilt_sigma {
            Some(ts) if tilted => {
                let w = 1.0 / (ts * ts);
                cost += tilt.norm_squared() * w;
                for d in 3..5 {
                    h[(d, d)] += w;
                    g[d] += tilt[d - 3] * w;
                }
            }
            _ => {
                // The tilt held at zero: an inert block.
                h.fixed_view_mut::<2, 5>(3, 0).fill(0.0);
                h.fixed_view_mut::<5, 2>(0, 3).fill(0.0);
                h[(3, 3)] = 1.0;
                h[(4, 4)] = 1.0;
                g[3] = 0.0;
                g[4] = 0.0;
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
        self.solve_planar_capped(obs, active, start, self.config.max_iterations, None)
    }

    /// Levenberg-Marquardt over `(x, y, yaw)` on the active tags' corners (and the yaw
    /// prior `(mean, variance)` if given: see `heading`).
    pub(super) fn solve_planar_capped(
        &self,
        obs: &[TagObs],
        active: &[bool],
        start: Se2,
        max_iterations: usize,
        yaw_prior: Option<(f64, f64)>,
    ) -> Option<PlanarFit> {
        let mut pose = start;
        let mut tilt = LEVEL;
        let (mut cost, mut h, mut g, mut sum_sq, mut n) =
            self.linearize(obs, active, &pose, &tilt, yaw_prior)?;
        let mut lambda = 1e-6;
        'outer: for _ in 0..max_iterations {
            let mut accepted = false;
            while lambda < 1e10 {
                let mut a = h;
                for d in 0..5 {
                    a[(d, d)] += lambda * h[(d, d)].max(1e-12);
                }
                let Some(delta) = a.cholesky().map(|c| -c.solve(&g)) else {
                    lambda *= 10.0;
                    continue;
                };
                if delta.norm() < PLANAR_STEP_TOLERANCE {
                    break 'outer; // at the optimum: no need to evaluate the step
                }
                let cand = Se2::new(pose.x + delta[0], pose.y + delta[1], pose.theta + delta[2]);
                let cand_tilt = tilt + Vector2::new(delta[3], delta[4]);
                if let Some(lin) = self.linearize(obs, active, &cand, &cand_tilt, yaw_prior) {
                    if lin.0 <= cost {
                        let small = cost - lin.0 <= PLANAR_COST_TOLERANCE * cost;
                        pose = cand;
                        tilt = cand_tilt;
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
        // The pose's information with the tilt marginalised out (Schur complement); the
        // inert block of a fixed tilt is uncoupled, so this is then H_pp itself.
        let h_pp = h.fixed_view::<3, 3>(0, 0).into_owned();
        let h_pt = h.fixed_view::<3, 2>(0, 3).into_owned();
        let h_tt = h.fixed_view::<2, 2>(3, 3).into_owned();
        let info = if h_pt.iter().all(|v| *v == 0.0) {
            h_pp
        } else {
            h_pp - h_pt * h_tt.cholesky()?.solve(&h_pt.transpose())
        };
        Some(PlanarFit {
            pose,
            tilt,
            info,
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
            for ((p, z), a) in o.corners_map.iter().zip(&o.pixels).zip(&o.whiten) {
                let (pc, dpc) = self.camera_point(&fit.pose, &fit.tilt, p);
                let (px, dpx): (Point2<f64>, Matrix2x3<f64>) =
                    project_with_jacobian(&self.camera, &pc)?;
                let dpx = a * dpx;
                let sres = (a * (px - z)).norm() / sigma;
                let w = if sres <= k { 1.0 } else { k / sres };
                let j = dpx * dpc.fixed_columns::<3>(0);
                let jm = dpx * dpc_dpm;
                m += j.transpose() * jm * (w / (sigma * sigma));
            }
            let sk = cov * m;
            extra += sk * sk.transpose() * (ps * ps);
        }
        Some(cov + extra)
    }
}
