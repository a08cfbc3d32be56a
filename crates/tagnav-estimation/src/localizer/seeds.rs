//! Step 1 of the Tagnav solve (module docs of [`super`]): every tag alone gives its planar
//! hypotheses (local minima of a single-tag fit seeded by its IPPE yaws, or a yaw grid),
//! and the helpers that compare and fuse them for the consensus of step 2.

use super::{Localizer, TagObs, SEED_MAX_ITERATIONS, SEED_YAW_GRID};
use nalgebra::{Matrix3, Vector3};
use tagnav_core::Se2;

/// One local minimum of a single tag's planar fit.
pub(super) struct SingleFit {
    pub(super) pose: Se2,
    pub(super) chi2: f64,
    pub(super) cov: Matrix3<f64>,
}

pub(super) fn pose_difference(a: &Se2, b: &Se2) -> Vector3<f64> {
    Vector3::new(
        a.x - b.x,
        a.y - b.y,
        tagnav_core::geometry::wrap_angle(a.theta - b.theta),
    )
}

/// Squared Mahalanobis distance between two independent planar estimates.
pub(super) fn mahalanobis2(a: &SingleFit, b: &SingleFit) -> f64 {
    let d = pose_difference(&a.pose, &b.pose);
    match (a.cov + b.cov).cholesky() {
        Some(c) => d.dot(&c.solve(&d)),
        None => f64::INFINITY,
    }
}

/// Information-weighted mean of the single-tag minima (the one nearest `seed` per tag in
/// `set`), `(sum C_k^-1)^-1 sum C_k^-1 x_k`, with yaw differences taken about the seed's.
pub(super) fn fused_start(seed: &SingleFit, fits: &[Vec<SingleFit>], set: &[bool]) -> Se2 {
    let mut info = Matrix3::zeros();
    let mut acc = Vector3::zeros();
    for (f, in_set) in fits.iter().zip(set) {
        if !*in_set {
            continue;
        }
        let Some(m) = f
            .iter()
            .min_by(|a, b| mahalanobis2(seed, a).total_cmp(&mahalanobis2(seed, b)))
        else {
            continue;
        };
        let Some(w) = m.cov.cholesky().map(|c| c.inverse()) else {
            continue;
        };
        info += w;
        acc += w * pose_difference(&m.pose, &seed.pose);
    }
    match info.cholesky() {
        Some(c) => {
            let d = c.solve(&acc);
            Se2::new(seed.pose.x + d.x, seed.pose.y + d.y, seed.pose.theta + d.z)
        }
        None => seed.pose,
    }
}

/// Two fits that converged to the same minimum (well inside one standard deviation).
pub(super) fn same_minimum(a: &SingleFit, b: &SingleFit) -> bool {
    let d = pose_difference(&a.pose, &b.pose);
    a.cov.cholesky().is_some_and(|c| d.dot(&c.solve(&d)) < 1e-2)
}

impl Localizer {
    /// The planar poses tag `k` alone gives (its local minima, best first): from the yaws
    /// of its two ambiguity solutions (translation solved linearly for each yaw, then a
    /// planar LM on its corners); if neither fits, from the best yaw of a coarse grid.
    pub(super) fn single_tag_fits(&self, obs: &[TagObs], k: usize) -> Vec<SingleFit> {
        let thr = self.config.tag_chi2_threshold;
        let sigma = self.config.pixel_sigma;
        let mut active = vec![false; obs.len()];
        active[k] = true;
        let o = &obs[k];
        let mut out: Vec<SingleFit> = Vec::with_capacity(2);
        let try_seed = |start: Se2, out: &mut Vec<SingleFit>| {
            let Some(fit) =
                self.solve_planar_capped(obs, &active, start, SEED_MAX_ITERATIONS, None)
            else {
                return;
            };
            let chi2 = self.tag_chi2(&fit.pose, &fit.tilt, o, sigma);
            let Some(cov) = fit.info.cholesky().map(|c| c.inverse()) else {
                return;
            };
            let f = SingleFit {
                pose: fit.pose,
                chi2,
                cov,
            };
            if !out.iter().any(|g| same_minimum(g, &f)) {
                out.push(f);
            }
        };
        for cand in o.candidates.iter().flatten() {
            if let Some(p) = self.pose_given_yaw(o, cand.theta) {
                try_seed(p, &mut out);
            }
        }
        if out.iter().all(|f| f.chi2 > thr) {
            let mut grid_best: Option<(Se2, f64)> = None;
            for i in 0..SEED_YAW_GRID {
                let yaw = i as f64 * std::f64::consts::TAU / SEED_YAW_GRID as f64;
                if let Some(p) = self.pose_given_yaw(o, yaw) {
                    let c = self.tag_chi2(&p, &super::planar::LEVEL, o, sigma);
                    if grid_best.is_none_or(|b| c < b.1) {
                        grid_best = Some((p, c));
                    }
                }
            }
            if let Some((p, _)) = grid_best {
                try_seed(p, &mut out);
            }
        }
        out.sort_by(|a, b| a.chi2.total_cmp(&b.chi2));
        out
    }

    /// For a fixed yaw the camera centre `c` (height known) enters the projection
    /// constraints linearly: with `R = R_cb Rz(-yaw)`, `a = R (P - (0, 0, c_z))`,
    /// `a_x - u a_z = c_x (r1_x - u r1_z) + c_y (r2_x - u r2_z)` (same for y, v).
    pub(super) fn pose_given_yaw(&self, o: &TagObs, yaw: f64) -> Option<Se2> {
        let (s, c) = yaw.sin_cos();
        let rz_t = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
        let r = self.camera_from_base_r * rz_t;
        let b = self.robot.base_from_camera.translation;
        let cz = b.z;
        let (r1, r2) = (r.column(0), r.column(1));
        let mut ata = nalgebra::Matrix2::zeros();
        let mut atb = nalgebra::Vector2::zeros();
        for (p, n) in o.corners_map.iter().zip(&o.normalized) {
            let a = r * Vector3::new(p.x, p.y, p.z - cz);
            for (uu, row_a, c1, c2) in [
                (n.x, a.x - n.x * a.z, r1.x - n.x * r1.z, r2.x - n.x * r2.z),
                (n.y, a.y - n.y * a.z, r1.y - n.y * r1.z, r2.y - n.y * r2.z),
            ] {
                let _ = uu;
                let row = nalgebra::Vector2::new(c1, c2);
                ata += row * row.transpose();
                atb += row * row_a;
            }
        }
        let cxy = ata.try_inverse()? * atb;
        // map_from_camera = map_from_base * base_from_camera: c = t + Rz(yaw) b.
        let x = cxy.x - (c * b.x - s * b.y);
        let y = cxy.y - (s * b.x + c * b.y);
        (x.is_finite() && y.is_finite()).then(|| Se2::new(x, y, yaw))
    }
}
