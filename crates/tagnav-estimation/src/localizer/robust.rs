//! Steps 2-4 of the Tagnav solve (module docs of [`super`]): consensus over the single-tag
//! hypotheses, the joint robust solve with tag rejection and re-admission, and the
//! covariance corrections of lone tags (mixture of minima, yaw profile, radial arc term).

use super::planar::{PlanarFit, LEVEL};
use super::seeds::{fused_start, mahalanobis2, pose_difference, SingleFit};
use super::{Localizer, TagObs, MAX_HYPOTHESES, SEED_AGREEMENT_CHI2};
use nalgebra::{Matrix3, Vector3};
use tagnav_core::{Belief, PoseMeasurement, Se2};

/// Moment-matched covariance about `mean` of the mode at `mean` (covariance `cov`, residual
/// `chi2`) and the other single-tag minima, weighted by their likelihood `exp(-chi2/2)`.
pub(super) fn mixture_covariance(
    mean: &Se2,
    cov: &Matrix3<f64>,
    modes: &[SingleFit],
    chi2: f64,
) -> Matrix3<f64> {
    let mut total = *cov;
    let mut wsum = 1.0;
    for m in modes {
        let d = pose_difference(&m.pose, mean);
        let dchi = m.chi2 - chi2;
        if dchi > MODE_CHI2_GAP || m.cov.cholesky().is_some_and(|c| d.dot(&c.solve(&d)) < 1.0) {
            continue; // negligible, or the same mode
        }
        let w = (-0.5 * dchi).exp();
        total += (m.cov + d * d.transpose()) * w;
        wsum += w;
    }
    total / wsum
}

/// Second-order term of a lone tag's uncertainty: the poses that fit are spread along an
/// arc about the tag (turning by `beta` about it at distance `d` moves the robot by
/// `d beta` sideways and `d beta^2 / 2` toward the tag), which the linearized covariance
/// misses. With `beta ~ N(0, sigma_yaw^2)` the radial second moment `3/4 d^2 sigma_yaw^4`
/// is added along the tag-to-robot direction.
pub(super) fn banana_corrected(pose: &Se2, cov: &Matrix3<f64>, o: &TagObs) -> Matrix3<f64> {
    let centre = o
        .corners_map
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.coords / 4.0);
    let dx = pose.x - centre.x;
    let dy = pose.y - centre.y;
    let d2 = dx * dx + dy * dy;
    if d2 <= 0.0 {
        return *cov;
    }
    let d = d2.sqrt();
    let u = nalgebra::Vector2::new(dx / d, dy / d);
    let var_yaw = cov[(2, 2)];
    let extra = 0.75 * d2 * var_yaw * var_yaw;
    let mut out = *cov;
    for i in 0..2 {
        for j in 0..2 {
            out[(i, j)] += extra * u[i] * u[j];
        }
    }
    out
}

/// Largest covariance inflation of the yaw-profile probe of lone tags.
pub(super) const PROFILE_MAX_INFLATION: f64 = 100.0;

/// Other minima more than this much chi-square above the best carry no weight.
pub(super) const MODE_CHI2_GAP: f64 = 16.0;

impl Localizer {
    pub(super) fn tagnav(
        &self,
        stamp: f64,
        obs: &[TagObs],
        mut rejected: Vec<u32>,
        unknown: usize,
        prior: Option<&Belief>,
    ) -> Option<PoseMeasurement> {
        let sigma = self.config.pixel_sigma;
        let thr = self.config.tag_chi2_threshold;
        // 1. Planar fits of every tag alone, 2. the one most other tags agree with
        //    (Mahalanobis distance of their single-tag poses below the chi-square(3) gate).
        let fits: Vec<Vec<SingleFit>> = (0..obs.len())
            .map(|k| self.single_tag_fits(obs, k))
            .collect();
        let agreement = |a: &SingleFit, fj: &[SingleFit]| -> f64 {
            fj.iter()
                .map(|b| mahalanobis2(a, b))
                .fold(f64::INFINITY, f64::min)
        };
        // With the filter's belief, a minimum within its gate outranks one outside it
        // among hypotheses of equal agreement (see `Localizer::localize_near`).
        let near_prior = |a: &SingleFit| -> bool {
            prior.is_none_or(|b| {
                let d = pose_difference(&a.pose, &b.map_from_base);
                (b.covariance + a.cov)
                    .cholesky()
                    .is_some_and(|c| d.dot(&c.solve(&d)) < SEED_AGREEMENT_CHI2)
            })
        };
        let mut ranked: Vec<(&SingleFit, Vec<bool>, usize, f64)> = Vec::new();
        for fi in &fits {
            for a in fi {
                let mut cost = 0.0;
                let set: Vec<bool> = fits
                    .iter()
                    .map(|fj| {
                        let d2 = agreement(a, fj);
                        cost += d2.min(SEED_AGREEMENT_CHI2);
                        d2 < SEED_AGREEMENT_CHI2
                    })
                    .collect();
                // The fit's own residual breaks ties between the modes of one tag.
                cost += a.chi2.min(thr);
                let agree = set.iter().filter(|x| **x).count();
                ranked.push((a, set, agree, cost));
            }
        }
        let near: Vec<bool> = ranked.iter().map(|r| near_prior(r.0)).collect();
        let mut order: Vec<usize> = (0..ranked.len()).collect();
        order.sort_by(|&i, &j| {
            let (a, b) = (&ranked[i], &ranked[j]);
            b.2.cmp(&a.2)
                .then(near[j].cmp(&near[i]))
                .then(a.3.total_cmp(&b.3))
        });
        let ranked: Vec<_> = order.into_iter().map(|i| ranked[i].clone()).collect();
        // 3. Solve from the best hypothesis; if it rejects tags, also try the next few
        //    hypotheses with other agreement sets and keep the one using most tags.
        let mut tried: Vec<Vec<bool>> = Vec::new();
        let mut best: Option<(PlanarFit, Vec<bool>, usize, f64)> = None;
        for (seed, set, _, _) in &ranked {
            if tried.len() >= MAX_HYPOTHESES {
                break;
            }
            if tried.contains(set) {
                continue;
            }
            tried.push(set.clone());
            // Start from the information-weighted mean of the agreeing single-tag poses
            // (close to the joint optimum, so the joint solve needs few iterations).
            let start = fused_start(seed, &fits, set);
            let Some((fit, active)) = self.solve_hypothesis(obs, start, set.clone()) else {
                continue;
            };
            let n_used = active.iter().filter(|a| **a).count();
            let chi2: f64 = (0..obs.len())
                .filter(|k| active[*k])
                .map(|k| self.tag_chi2(&fit.pose, &fit.tilt, &obs[k], sigma))
                .sum();
            let all_used = n_used == obs.len();
            let better = match &best {
                None => true,
                Some((_, _, n, c)) => n_used > *n || (n_used == *n && chi2 < *c),
            };
            if better {
                best = Some((fit, active, n_used, chi2));
            }
            if all_used {
                break;
            }
        }
        let (fit, active, _, _) = best?;
        // 4. Covariance; a lone tag whose planar fit has a second minimum of similar
        //    residual (the planar ambiguity survives at camera height) gets the
        //    moment-matched covariance of both modes.
        let mut cov = self.covariance(obs, &active, &fit)?;
        let lone: Vec<usize> = (0..obs.len()).filter(|k| active[*k]).collect();
        if let [k] = lone[..] {
            cov = self.profile_inflated(&fit.pose, &cov, &obs[k]);
            cov = banana_corrected(&fit.pose, &cov, &obs[k]);
            cov = mixture_covariance(
                &fit.pose,
                &cov,
                &fits[k],
                self.tag_chi2(&fit.pose, &fit.tilt, &obs[k], sigma),
            );
        }
        let mut used = Vec::new();
        for (o, a) in obs.iter().zip(&active) {
            if *a {
                used.push(o.id);
            } else {
                rejected.push(o.id);
            }
        }
        Some(PoseMeasurement {
            stamp,
            map_from_base: fit.pose,
            covariance: cov,
            tags_used: used,
            tags_rejected: rejected,
            unknown_tags: unknown,
            residual_rms_px: (fit.sum_sq_px / fit.n_corners.max(1) as f64).sqrt(),
        })
    }

    /// Solves from `pose` on the tags in `active`, re-admits tags that fit until the set is
    /// stable, then rejects the worst tag while any exceeds the chi-square threshold.
    pub(super) fn solve_hypothesis(
        &self,
        obs: &[TagObs],
        mut pose: Se2,
        mut active: Vec<bool>,
    ) -> Option<(PlanarFit, Vec<bool>)> {
        let sigma = self.config.pixel_sigma;
        let thr = self.config.tag_chi2_threshold;
        let mut last: Option<PlanarFit> = None;
        for _ in 0..4 {
            // Re-admit every tag that fits the current pose...
            let fit = self.solve_planar(obs, &active, pose)?;
            pose = fit.pose;
            let p = fit.info.cholesky()?.inverse();
            let next: Vec<bool> = (0..obs.len())
                .map(|k| {
                    if active[k] {
                        self.tag_chi2(&pose, &fit.tilt, &obs[k], sigma) < thr
                    } else {
                        self.innovation_chi2(&pose, &fit.tilt, &p, &obs[k]) < thr
                    }
                })
                .collect();
            if next.iter().any(|a| *a) {
                active = next;
            }
            // ... then reject the worst while any exceeds the threshold.
            let fit = loop {
                let fit = self.solve_planar(obs, &active, pose)?;
                pose = fit.pose;
                let worst = (0..obs.len())
                    .filter(|k| active[*k])
                    .map(|k| (k, self.tag_chi2(&pose, &fit.tilt, &obs[k], sigma)))
                    .max_by(|a, b| a.1.total_cmp(&b.1));
                let n_active = active.iter().filter(|a| **a).count();
                match worst {
                    Some((k, c)) if c > thr && n_active > 1 => active[k] = false,
                    _ => break fit,
                }
            };
            let p = fit.info.cholesky()?.inverse();
            let stable = (0..obs.len())
                .all(|k| active[k] || self.innovation_chi2(&pose, &fit.tilt, &p, &obs[k]) >= thr);
            last = Some(fit);
            if stable {
                break;
            }
        }
        last.map(|f| (f, active))
    }

    /// A lone tag's yaw can be far less curved than its Gauss-Newton information says (head-on
    /// and far, foreshortening is second order in the yaw). Probe the cost at `yaw +- 2 sigma`
    /// (translation re-solved for each yaw): where it rises by less than the quadratic
    /// model's 4, the covariance is scaled by `4 / rise`.
    pub(super) fn profile_inflated(
        &self,
        pose: &Se2,
        cov: &Matrix3<f64>,
        o: &TagObs,
    ) -> Matrix3<f64> {
        let sigma = self.config.pixel_sigma;
        let sd = cov[(2, 2)].sqrt();
        let Some(base) = self.pose_given_yaw(o, pose.theta) else {
            return *cov;
        };
        let c0 = self.tag_chi2(&base, &LEVEL, o, sigma);
        let mut rise = f64::INFINITY;
        for d in [2.0 * sd, -2.0 * sd] {
            if let Some(p) = self.pose_given_yaw(o, pose.theta + d) {
                rise = rise.min(self.tag_chi2(&p, &LEVEL, o, sigma) - c0);
            }
        }
        if rise.is_finite() && rise < 4.0 {
            cov * (4.0 / rise.max(4.0 / PROFILE_MAX_INFLATION))
        } else {
            *cov
        }
    }
}
