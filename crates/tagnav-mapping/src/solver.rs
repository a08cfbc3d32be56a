//! The global solve: Levenberg-Marquardt on the normal equations, solved by a Schur
//! complement onto the tags.
//!
//! With pose unknowns `p` (6 per keyframe) and tag unknowns `t` (6 per free tag), the
//! damped normal equations are `[[A, B], [B^T, C]] [dp; dt] = -[gp; gt]`:
//! - `A` is block-tridiagonal: a keyframe's own corner and planar terms on the diagonal,
//!   odometry factors between consecutive keyframes beside it. Its block Cholesky
//!   `A = L L^T` has the same two bands (no fill), `O(K)` for `K` keyframes.
//! - `C` is block-diagonal (a tag's own corner terms).
//! - `B` has one 6x6 block per (keyframe, tag) pair seen together.
//!
//! Eliminating the poses gives the tags' Schur complement `S = C - B^T A^-1 B`, dense
//! `6m x 6m` for `m` free tags: `A^-1 B` is taken one tag's six columns at a time (two
//! sweeps along the band, starting at the tag's first keyframe), then multiplied by the
//! sparse `B^T` (the blocks on and below the diagonal only: `S` is symmetric). Then `S dt = -gt + B^T A^-1 gp` (dense Cholesky), and
//! `dp = -A^-1 (gp + B dt)`. The cost is `O(m K)` per iteration plus `O(m^3)`: linear in
//! the keyframes for a given number of tags. `S^-1` at the solution, without damping, is
//! the tags' marginal covariance (in the right-perturbation tangent of each tag).
//!
//! Damping: `A` and `C`'s diagonals are scaled by `1 + lambda`; a step that lowers the
//! robust cost is kept and `lambda` shrinks by 3, else `lambda` grows by 4 and the step is
//! taken again.

use crate::factors::{
    corner_error, corner_term, huber, odometry_residual, odometry_term, planar_residual,
    planar_term, tag_prior_residual, tag_prior_term, CALIBRATION_PARAMETERS,
};
use crate::input::MapCamera;
use crate::MapError;
use nalgebra::{Cholesky, DMatrix, DVector, Matrix6, Point2, Vector3, Vector6};
use tagnav_core::tag_map::tag_corners;
use tagnav_core::Se3;

/// Initial damping.
const INITIAL_LAMBDA: f64 = 1e-4;
/// Damping beyond which the solve gives up on a step.
const MAX_LAMBDA: f64 = 1e10;
/// Converged when a step lowers the cost by less than this fraction (the final solve:
/// far below what moves a tag by a micrometre).
pub(crate) const COST_TOLERANCE: f64 = 1e-7;
/// The first solve stops at this fraction: the ambiguity branches are re-checked after it,
/// and the solve that follows converges tightly; its tail would be wasted on a tag left on
/// the wrong branch, which creeps toward its local minimum (20-30 iterations of ~1e-4).
pub(crate) const COARSE_COST_TOLERANCE: f64 = 1e-3;
/// Converged when a step's largest component is below this (m or rad).
const STEP_TOLERANCE: f64 = 1e-9;
/// Added to every diagonal so that an unobserved direction cannot stop a factorization.
const DIAGONAL_FLOOR: f64 = 1e-9;

/// One corner-reprojection group: the four corners of a tag in one camera view.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ViewFactor {
    pub pose: usize,
    pub tag: usize,
    pub camera: usize,
    pub key_from_camera: Se3,
    pub corners: [Point2<f64>; 4],
}

/// An odometry factor between poses `i` and `i + 1`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct OdometryFactor {
    pub i: usize,
    pub z: Se3,
    /// The odometry frame's z (vertical) in the body frame of pose `i`.
    pub up: Vector3<f64>,
    pub w: Vector6<f64>,
}

/// The least-squares problem.
#[derive(Debug, Clone)]
pub(crate) struct Problem<'a> {
    pub cameras: &'a [MapCamera],
    pub poses: Vec<Se3>,
    pub tags: Vec<Se3>,
    pub sizes: Vec<f64>,
    /// Free index of each tag (`None`: held fixed, an anchor).
    pub free: Vec<Option<usize>>,
    pub views: Vec<ViewFactor>,
    pub odometry: Vec<OdometryFactor>,
    /// `plane^-1` and sigma of the planar constraint on every pose.
    pub planar: Option<(Se3, f64)>,
    pub pixel_sigma: f64,
    pub huber_k: f64,
    /// The odometry calibration (`factors::calibrated`) when it is estimated: its current
    /// value and the whitening `1 / sigma` of its prior at zero. It is the last block of the
    /// tag unknowns (it couples to every keyframe with odometry, as a tag seen from all).
    pub calibration: Option<(Vector6<f64>, Vector6<f64>)>,
    /// Per tag, a prior pose (a survey) and its whitening `1 / sigma`.
    pub tag_priors: Vec<Option<(Se3, Vector6<f64>)>>,
}

/// The normal equations at one linearization point.
struct Normal {
    d: Vec<Matrix6<f64>>,
    o: Vec<Matrix6<f64>>,
    gp: Vec<Vector6<f64>>,
    c: Vec<Matrix6<f64>>,
    gt: Vec<Vector6<f64>>,
    b: Vec<Matrix6<f64>>,
}

/// The (keyframe, free tag) pairs of `B`, fixed for the problem.
struct Pairs {
    of_view: Vec<Option<usize>>,
    /// Per pose, its pair with the calibration block.
    calibration_pair: Vec<Option<usize>>,
    list: Vec<(usize, usize)>,
    by_tag: Vec<Vec<usize>>,
}

/// What a solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SolveStats {
    pub iterations: usize,
    pub initial_cost: f64,
    pub final_cost: f64,
}

impl Problem<'_> {
    fn free_count(&self) -> usize {
        self.free.iter().filter(|f| f.is_some()).count()
    }

    /// Blocks of the Schur side: the free tags, then the calibration when estimated.
    fn blocks(&self) -> usize {
        self.free_count() + usize::from(self.calibration.is_some())
    }

    /// The current calibration (zero when not estimated).
    pub fn calibration_value(&self) -> Vector6<f64> {
        self.calibration.map_or_else(Vector6::zeros, |c| c.0)
    }

    fn pairs(&self) -> Pairs {
        let m = self.blocks();
        let mut index = std::collections::HashMap::new();
        let mut list = Vec::new();
        let mut by_tag = vec![Vec::new(); m];
        let of_view = self
            .views
            .iter()
            .map(|v| {
                let f = self.free.get(v.tag).copied().flatten()?;
                Some(*index.entry((v.pose, f)).or_insert_with(|| {
                    list.push((v.pose, f));
                    if let Some(t) = by_tag.get_mut(f) {
                        t.push(list.len() - 1);
                    }
                    list.len() - 1
                }))
            })
            .collect();
        let mut calibration_pair = vec![None; self.poses.len()];
        if self.calibration.is_some() {
            let c = self.free_count();
            for f in &self.odometry {
                for pose in [f.i, f.i + 1] {
                    if let Some(slot) = calibration_pair.get_mut(pose) {
                        if slot.is_none() {
                            list.push((pose, c));
                            *slot = Some(list.len() - 1);
                            if let Some(t) = by_tag.get_mut(c) {
                                t.push(list.len() - 1);
                            }
                        }
                    }
                }
            }
        }
        Pairs {
            of_view,
            calibration_pair,
            list,
            by_tag,
        }
    }

    /// The robust cost at the given poses, tags and calibration.
    pub fn cost(&self, poses: &[Se3], tags: &[Se3], calibration: &Vector6<f64>) -> f64 {
        let mut cost = 0.0;
        for v in &self.views {
            let (Some(b), Some(t), Some(cam), Some(size)) = (
                poses.get(v.pose),
                tags.get(v.tag),
                self.cameras.get(v.camera),
                self.sizes.get(v.tag),
            ) else {
                continue;
            };
            for (p, z) in tag_corners(*size).iter().zip(&v.corners) {
                let e = corner_error(&cam.model, b, t, &v.key_from_camera, p, z)
                    .map_or(f64::INFINITY, |e| e.norm() / self.pixel_sigma);
                cost += huber(e, self.huber_k).0;
            }
        }
        for f in &self.odometry {
            if let (Some(bi), Some(bj)) = (poses.get(f.i), poses.get(f.i + 1)) {
                cost += odometry_residual(bi, bj, &f.z, &f.up, &f.w, calibration).norm_squared();
            }
        }
        if let Some((_, w)) = &self.calibration {
            cost += calibration.component_mul(w).norm_squared();
        }
        for (t, prior) in tags.iter().zip(&self.tag_priors) {
            if let Some((p, w)) = prior {
                cost += tag_prior_residual(t, p, w).norm_squared();
            }
        }
        if let Some((plane_inv, sigma)) = &self.planar {
            for b in poses {
                cost += planar_residual(plane_inv, b, *sigma).norm_squared();
            }
        }
        cost
    }

    fn linearize(&self, pairs: &Pairs) -> Normal {
        let k = self.poses.len();
        let m = self.blocks();
        let mut n = Normal {
            d: vec![Matrix6::zeros(); k],
            o: vec![Matrix6::zeros(); k.saturating_sub(1)],
            gp: vec![Vector6::zeros(); k],
            c: vec![Matrix6::zeros(); m],
            gt: vec![Vector6::zeros(); m],
            b: vec![Matrix6::zeros(); pairs.list.len()],
        };
        for (vi, v) in self.views.iter().enumerate() {
            let (Some(b), Some(t), Some(cam), Some(size)) = (
                self.poses.get(v.pose),
                self.tags.get(v.tag),
                self.cameras.get(v.camera),
                self.sizes.get(v.tag),
            ) else {
                continue;
            };
            let free = self.free.get(v.tag).copied().flatten();
            let pair = pairs.of_view.get(vi).copied().flatten();
            for (p, z) in tag_corners(*size).iter().zip(&v.corners) {
                let Some(term) = corner_term(
                    &cam.model,
                    b,
                    t,
                    &v.key_from_camera,
                    p,
                    z,
                    self.pixel_sigma,
                    self.huber_k,
                ) else {
                    continue;
                };
                if let (Some(d), Some(g)) = (n.d.get_mut(v.pose), n.gp.get_mut(v.pose)) {
                    *d += term.jb.transpose() * term.jb;
                    *g += term.jb.transpose() * term.r;
                }
                if let Some(f) = free {
                    if let (Some(c), Some(g)) = (n.c.get_mut(f), n.gt.get_mut(f)) {
                        *c += term.jt.transpose() * term.jt;
                        *g += term.jt.transpose() * term.r;
                    }
                    if let Some(bb) = pair.and_then(|p| n.b.get_mut(p)) {
                        *bb += term.jb.transpose() * term.jt;
                    }
                }
            }
        }
        for f in &self.odometry {
            let (Some(bi), Some(bj)) = (self.poses.get(f.i), self.poses.get(f.i + 1)) else {
                continue;
            };
            let calibration = self.calibration_value();
            let term = odometry_term(bi, bj, &f.z, &f.up, &f.w, &calibration);
            let (r, ji, jj) = (term.r, term.ji, term.jj);
            if self.calibration.is_some() {
                let c = self.free_count();
                let jc = term.jc;
                if let (Some(cc), Some(g)) = (n.c.get_mut(c), n.gt.get_mut(c)) {
                    *cc += jc.transpose() * jc;
                    *g += jc.transpose() * r;
                }
                for (pose, j) in [(f.i, &ji), (f.i + 1, &jj)] {
                    if let Some(&p) = pairs.calibration_pair.get(pose).and_then(|p| p.as_ref()) {
                        if let Some(bb) = n.b.get_mut(p) {
                            *bb += j.transpose() * jc;
                        }
                    }
                }
            }
            if let Some(d) = n.d.get_mut(f.i) {
                *d += ji.transpose() * ji;
            }
            if let Some(d) = n.d.get_mut(f.i + 1) {
                *d += jj.transpose() * jj;
            }
            if let Some(o) = n.o.get_mut(f.i) {
                *o += ji.transpose() * jj;
            }
            if let Some(g) = n.gp.get_mut(f.i) {
                *g += ji.transpose() * r;
            }
            if let Some(g) = n.gp.get_mut(f.i + 1) {
                *g += jj.transpose() * r;
            }
        }
        if let Some((plane_inv, sigma)) = &self.planar {
            for (i, b) in self.poses.iter().enumerate() {
                let (r, j) = planar_term(plane_inv, b, *sigma);
                if let (Some(d), Some(g)) = (n.d.get_mut(i), n.gp.get_mut(i)) {
                    *d += j.transpose() * j;
                    *g += j.transpose() * r;
                }
            }
        }
        if let Some((value, w)) = &self.calibration {
            let c = self.free_count();
            if let (Some(cc), Some(g)) = (n.c.get_mut(c), n.gt.get_mut(c)) {
                for k in 0..6 {
                    // the unused parameters of the block are pinned at zero
                    let wk = if k < CALIBRATION_PARAMETERS {
                        w[k]
                    } else {
                        1.0
                    };
                    cc[(k, k)] += wk * wk;
                    g[k] += wk * wk * value[k];
                }
            }
        }
        for ((t, prior), free) in self.tags.iter().zip(&self.tag_priors).zip(&self.free) {
            let (Some((p, w)), Some(f)) = (prior, free) else {
                continue;
            };
            let (r, j) = tag_prior_term(t, p, w);
            if let (Some(c), Some(g)) = (n.c.get_mut(*f), n.gt.get_mut(*f)) {
                *c += j.transpose() * j;
                *g += j.transpose() * r;
            }
        }
        n
    }

    /// Levenberg-Marquardt until a step lowers the cost by less than `cost_tolerance`
    /// (fraction) or moves nothing; the poses and tags are updated in place.
    pub fn solve(
        &mut self,
        max_iterations: usize,
        cost_tolerance: f64,
    ) -> Result<SolveStats, MapError> {
        let pairs = self.pairs();
        let initial_cost = self.cost(&self.poses, &self.tags, &self.calibration_value());
        let mut cost = initial_cost;
        let mut lambda = INITIAL_LAMBDA;
        let mut iterations = 0;
        while iterations < max_iterations {
            iterations += 1;
            let normal = self.linearize(&pairs);
            let mut accepted = false;
            while lambda < MAX_LAMBDA {
                let Some((dp, dt)) =
                    solve_normal(&normal, &pairs, lambda, false).map(|s| (s.dp, s.dt))
                else {
                    lambda *= 4.0;
                    continue;
                };
                let poses: Vec<Se3> = self
                    .poses
                    .iter()
                    .zip(&dp)
                    .map(|(b, d)| *b * Se3::exp(d))
                    .collect();
                let tags: Vec<Se3> = self
                    .tags
                    .iter()
                    .zip(&self.free)
                    .map(|(t, f)| match f.and_then(|f| dt.get(f)) {
                        Some(d) => *t * Se3::exp(d),
                        None => *t,
                    })
                    .collect();
                let free = self.free_count();
                let calibration =
                    self.calibration_value() + dt.get(free).copied().unwrap_or_default();
                let new_cost = self.cost(&poses, &tags, &calibration);
                if new_cost.is_finite() && new_cost <= cost {
                    let step = dp
                        .iter()
                        .chain(dt.iter())
                        .map(|d| d.amax())
                        .fold(0.0, f64::max);
                    let decrease = (cost - new_cost) / cost.max(f64::MIN_POSITIVE);
                    self.poses = poses;
                    self.tags = tags;
                    if let Some(c) = &mut self.calibration {
                        c.0 = calibration;
                    }
                    cost = new_cost;
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = true;
                    if decrease < cost_tolerance || step < STEP_TOLERANCE {
                        return Ok(SolveStats {
                            iterations,
                            initial_cost,
                            final_cost: cost,
                        });
                    }
                    break;
                }
                lambda *= 4.0;
            }
            if !accepted {
                break;
            }
        }
        Ok(SolveStats {
            iterations,
            initial_cost,
            final_cost: cost,
        })
    }

    /// The free tags' marginal covariances (6x6, right-perturbation tangent), undamped.
    pub fn tag_covariances(&self) -> Result<Vec<Matrix6<f64>>, MapError> {
        let pairs = self.pairs();
        let normal = self.linearize(&pairs);
        let s = solve_normal(&normal, &pairs, 0.0, true).ok_or(MapError::SolveFailed {
            what: "the information matrix at the solution",
        })?;
        Ok(s.covariances)
    }
}

/// A solve's step, and the tag covariances when asked.
struct Step {
    dp: Vec<Vector6<f64>>,
    dt: Vec<Vector6<f64>>,
    covariances: Vec<Matrix6<f64>>,
}

/// The block Cholesky factor of the block-tridiagonal `A`.
struct BandFactor {
    diag: Vec<Matrix6<f64>>,
    /// `L_(i+1, i)`.
    off: Vec<Matrix6<f64>>,
}

fn damp(m: &Matrix6<f64>, lambda: f64) -> Matrix6<f64> {
    let mut out = *m;
    for i in 0..6 {
        out[(i, i)] += lambda * m[(i, i)] + DIAGONAL_FLOOR;
    }
    out
}

impl BandFactor {
    fn new(d: &[Matrix6<f64>], o: &[Matrix6<f64>], lambda: f64) -> Option<Self> {
        let mut diag = Vec::with_capacity(d.len());
        let mut off: Vec<Matrix6<f64>> = Vec::with_capacity(o.len());
        for (i, di) in d.iter().enumerate() {
            let mut m = damp(di, lambda);
            if let Some(prev) = i.checked_sub(1).and_then(|p| off.get(p)) {
                m -= prev * prev.transpose();
            }
            let l = Cholesky::new(m)?.l();
            if let Some(oi) = o.get(i) {
                // L_(i+1,i) = A_(i+1,i) L_ii^-T, i.e. its transpose is L_ii^-1 A_(i,i+1)
                let x = l.solve_lower_triangular(oi)?;
                off.push(x.transpose());
            }
            diag.push(l);
        }
        Some(Self { diag, off })
    }

    /// Solves `A x = r` in place for a block column of `C` columns, whose blocks before
    /// `first` are zero.
    fn solve<const C: usize>(
        &self,
        r: &mut [nalgebra::SMatrix<f64, 6, C>],
        first: usize,
    ) -> Option<()> {
        let k = self.diag.len();
        for i in first..k {
            let mut y = *r.get(i)?;
            if i > first {
                y -= self.off.get(i - 1)? * r.get(i - 1)?;
            }
            if !self.diag.get(i)?.solve_lower_triangular_mut(&mut y) {
                return None;
            }
            *r.get_mut(i)? = y;
        }
        for i in (0..k).rev() {
            let mut x = *r.get(i)?;
            if i + 1 < k {
                x -= self.off.get(i)?.transpose() * r.get(i + 1)?;
            }
            if !self.diag.get(i)?.tr_solve_lower_triangular_mut(&mut x) {
                return None;
            }
            *r.get_mut(i)? = x;
        }
        Some(())
    }
}

/// Solves the damped normal equations (module docs).
fn solve_normal(n: &Normal, pairs: &Pairs, lambda: f64, covariance: bool) -> Option<Step> {
    let k = n.d.len();
    let m = n.c.len();
    let a = BandFactor::new(&n.d, &n.o, lambda)?;
    // u = A^-1 gp
    let mut u = n.gp.clone();
    a.solve::<1>(&mut u, 0)?;
    let mut s = DMatrix::<f64>::zeros(6 * m, 6 * m);
    let mut rhs = DVector::<f64>::zeros(6 * m);
    for (f, c) in n.c.iter().enumerate() {
        s.fixed_view_mut::<6, 6>(6 * f, 6 * f)
            .copy_from(&damp(c, lambda));
        rhs.fixed_rows_mut::<6>(6 * f).copy_from(&(-*n.gt.get(f)?));
    }
    for (p, &(pose, f)) in pairs.list.iter().enumerate() {
        // rhs_t = -gt + B^T A^-1 gp
        let bt_u = n.b.get(p)?.transpose() * u.get(pose)?;
        let mut v = rhs.fixed_rows_mut::<6>(6 * f);
        v += bt_u;
    }
    let mut x = vec![Matrix6::<f64>::zeros(); k];
    for (f, list) in pairs.by_tag.iter().enumerate() {
        let Some(first) = list
            .iter()
            .filter_map(|&p| pairs.list.get(p))
            .map(|e| e.0)
            .min()
        else {
            continue;
        };
        x.iter_mut().for_each(|b| *b = Matrix6::zeros());
        for &p in list {
            let pose = pairs.list.get(p)?.0;
            *x.get_mut(pose)? = *n.b.get(p)?;
        }
        a.solve::<6>(&mut x, first)?;
        // S is symmetric: the blocks (g, f) with g >= f, mirrored below
        for (g, list_g) in pairs.by_tag.iter().enumerate().skip(f) {
            let mut block = Matrix6::<f64>::zeros();
            for &p in list_g {
                let pose = pairs.list.get(p)?.0;
                block += n.b.get(p)?.transpose() * x.get(pose)?;
            }
            let mut sv = s.fixed_view_mut::<6, 6>(6 * g, 6 * f);
            sv -= block;
        }
    }
    for f in 0..m {
        for g in f + 1..m {
            let lower = s.fixed_view::<6, 6>(6 * g, 6 * f).transpose();
            s.fixed_view_mut::<6, 6>(6 * f, 6 * g).copy_from(&lower);
        }
    }
    let chol = Cholesky::new(s)?;
    let dt_flat = chol.solve(&rhs);
    let dt: Vec<Vector6<f64>> = (0..m)
        .map(|f| dt_flat.fixed_rows::<6>(6 * f).into_owned())
        .collect();
    let covariances = if covariance {
        let inv = chol.inverse();
        (0..m)
            .map(|f| inv.fixed_view::<6, 6>(6 * f, 6 * f).into_owned())
            .collect()
    } else {
        Vec::new()
    };
    // dp = -A^-1 (gp + B dt)
    let mut r = n.gp.clone();
    for (p, &(pose, f)) in pairs.list.iter().enumerate() {
        *r.get_mut(pose)? += n.b.get(p)? * dt.get(f)?;
    }
    a.solve::<1>(&mut r, 0)?;
    let dp = r.iter().map(|v| -v).collect();
    Some(Step {
        dp,
        dt,
        covariances,
    })
}
