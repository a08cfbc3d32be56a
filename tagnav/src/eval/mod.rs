//! Evaluation against ground truth.
//!
//! Two kinds of figures:
//! - [`ape`]: the absolute pose error (translation part) of an estimated trajectory against a
//!   reference, computed exactly as evo's `evo_ape tum REF EST` does (and `-a`, Umeyama SE(3)
//!   alignment, with [`ApeOptions::align`]): timestamps associated as evo's
//!   `sync.associate_trajectories` (nearest stamp of the longer trajectory for each stamp of
//!   the shorter one, kept when within `max_diff` = 0.01 s), error `e_i = |t_est,i - t_ref,i|`,
//!   statistics rmse, mean, median, std (population), min, max, sse.
//! - [`PlanarMetrics`]: the per-axis figures the issue and the thesis use on planar poses:
//!   RMSE of x, y, position and yaw; mean absolute error of x and y and their mean
//!   `mae_xy_mean_m`, the thesis's "total average error" (sec. 3.2.5: 7.22 cm x, 3.47 cm y,
//!   5.34 cm total in the small arena); the largest position error.

pub mod series;

pub use series::{associated_pairs, planar_metrics, ErrorSeries};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{Se2, Se3, So3};
use thiserror::Error;

/// evo's default `max_diff` for timestamp association (s).
pub const EVO_MAX_DIFF_S: f64 = 0.01;

/// What can go wrong when evaluating.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EvalError {
    /// No pose of the estimate lies within `max_diff` of a reference pose.
    #[error("no matching timestamps between reference ({reference} poses) and estimate ({estimate} poses) within {max_diff} s")]
    NoMatches {
        /// Poses in the reference.
        reference: usize,
        /// Poses in the estimate.
        estimate: usize,
        /// The largest stamp difference allowed for a pair (s).
        max_diff: f64,
    },
    /// Umeyama alignment needs at least `needed` matched poses.
    #[error("alignment needs at least {needed} matched poses, got {got}")]
    TooFewForAlignment {
        /// Matched poses the alignment needs.
        needed: usize,
        /// Matched poses there are.
        got: usize,
    },
    /// Alignment is degenerate (all points on one spot).
    #[error("degenerate alignment: the estimated positions have zero spread")]
    DegenerateAlignment,
    /// The alignment's arithmetic overflowed (positions too large) or its SVD did not
    /// converge.
    #[error("alignment failed: the positions are too large for the arithmetic (a sum of squares overflows) or the SVD did not converge in {MAX_SVD_ITERATIONS} iterations")]
    AlignmentFailed,
    /// The errors overflowed (positions too large for their squares to be summed).
    #[error("the errors are not finite: the positions are too large for the arithmetic")]
    ErrorsNotFinite,
    /// A stamp or pose that is not a finite number.
    #[error("{what} pose {index} (t = {stamp}) is not finite")]
    NotFinite {
        /// Which trajectory (`reference` or `estimate`).
        what: &'static str,
        /// Index of the pose in it.
        index: usize,
        /// Its stamp (s).
        stamp: f64,
    },
}

/// Summary statistics of a list of errors, as evo's `APE.get_all_statistics()`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Number of errors.
    pub n: usize,
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median (mean of the two middle values for an even count, as numpy).
    pub median: f64,
    /// Population standard deviation (numpy's `std`, ddof = 0).
    pub std: f64,
    /// Smallest error.
    pub min: f64,
    /// Largest error.
    pub max: f64,
    /// Sum of squared errors.
    pub sse: f64,
}

impl Stats {
    /// Statistics of `errors`; `None` when empty.
    pub fn of(errors: &[f64]) -> Option<Stats> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len();
        let nf = n as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / nf;
        let var = errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / nf;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
        };
        Some(Stats {
            n,
            rmse: (sse / nf).sqrt(),
            mean,
            median,
            std: var.sqrt(),
            min: sorted[0],
            max: sorted[n - 1],
            sse,
        })
    }
}

/// Index pairs `(reference, estimate)` of associated poses, as evo's (1.38)
/// `sync.associate_trajectories(ref, est, max_diff)`: for each stamp of the shorter
/// trajectory (the estimate when both are as long), the nearest stamp of the longer one,
/// kept when at most `max_diff` away. With sorted stamps this is evo's binary search (a tie
/// goes to the earlier stamp); unsorted stamps fall back to evo's linear search (first
/// minimum). Pairs come in order of the shorter trajectory; an index of the longer may
/// repeat, as in evo.
pub fn associate(reference: &[f64], estimate: &[f64], max_diff: f64) -> Vec<(usize, usize)> {
    let est_longer = estimate.len() > reference.len();
    let (short, long) = if est_longer {
        (reference, estimate)
    } else {
        (estimate, reference)
    };
    let sorted = long.windows(2).all(|w| w[1] >= w[0]);
    let mut pairs = Vec::with_capacity(short.len());
    for (i_short, &ts) in short.iter().enumerate() {
        let found = if sorted {
            nearest_sorted(long, ts, max_diff)
        } else {
            nearest_linear(long, ts, max_diff)
        };
        if let Some(i_long) = found {
            pairs.push(if est_longer {
                (i_short, i_long)
            } else {
                (i_long, i_short)
            });
        }
    }
    pairs
}

/// [`associate`] on two stamped trajectories: the index pairs `(reference, estimate)`.
pub fn associate_stamped<A, B>(
    reference: &[(f64, A)],
    estimate: &[(f64, B)],
    max_diff: f64,
) -> Vec<(usize, usize)> {
    let t_ref: Vec<f64> = reference.iter().map(|p| p.0).collect();
    let t_est: Vec<f64> = estimate.iter().map(|p| p.0).collect();
    associate(&t_ref, &t_est, max_diff)
}

/// The error of one estimated pose against the ground truth at its time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSample {
    /// Stamp of the estimate (s).
    pub stamp: f64,
    /// `x_est - x_truth` (m).
    pub dx_m: f64,
    /// `y_est - y_truth` (m).
    pub dy_m: f64,
    /// `yaw_est - yaw_truth`, wrapped to `(-pi, pi]` (rad).
    pub dyaw_rad: f64,
    /// Position error `sqrt(dx^2 + dy^2)` (m).
    pub position_m: f64,
}

/// The errors of a planar estimate against the ground truth, poses paired as evo does
/// ([`associate`] with `max_diff`), in order of the estimate's stamps.
pub fn error_samples(
    truth: &[(f64, Se2)],
    estimate: &[(f64, Se2)],
    max_diff: f64,
) -> Vec<ErrorSample> {
    let mut out: Vec<ErrorSample> = associate_stamped(truth, estimate, max_diff)
        .into_iter()
        .map(|(i, j)| {
            let (g, e) = (truth[i].1, estimate[j].1);
            ErrorSample {
                stamp: estimate[j].0,
                dx_m: e.x - g.x,
                dy_m: e.y - g.y,
                dyaw_rad: wrap_angle(e.theta - g.theta),
                position_m: e.distance(&g),
            }
        })
        .collect();
    out.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
    out
}

/// evo's `matching_time_indices`, sorted branch.
fn nearest_sorted(long: &[f64], t: f64, max_diff: f64) -> Option<usize> {
    let (first, last) = (*long.first()?, *long.last()?);
    if t < first - max_diff || t > last + max_diff {
        return None;
    }
    // numpy's searchsorted(side="right"): first index whose stamp is > t.
    let upper = long.partition_point(|&x| x <= t).min(long.len() - 1);
    let diff_ub = long[upper] - t;
    let diff_lb = if upper > 0 {
        t - long[upper - 1]
    } else {
        f64::INFINITY
    };
    if diff_ub <= max_diff && diff_ub < diff_lb {
        Some(upper)
    } else if diff_lb <= max_diff && diff_lb <= diff_ub {
        Some(upper - 1)
    } else {
        None
    }
}

/// evo's `matching_time_indices`, unsorted branch (numpy `argmin`: first minimum).
fn nearest_linear(long: &[f64], t: f64, max_diff: f64) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, &x) in long.iter().enumerate() {
        let d = (x - t).abs();
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((i, d));
        }
    }
    best.filter(|&(_, d)| d <= max_diff).map(|(i, _)| i)
}

/// Iterations the SVD of the alignment may take: a 3x3 SVD converges in a few dozen, so
/// reaching this means the input is not a covariance of real data.
const MAX_SVD_ITERATIONS: usize = 10_000;

/// Umeyama's least-squares rigid alignment (Umeyama 1991, eq. 34-42, without scale):
/// the `Se3` `T` minimising `sum |dst_i - T src_i|^2`, as evo's `umeyama_alignment(src, dst)`.
pub fn umeyama(src: &[Vector3<f64>], dst: &[Vector3<f64>]) -> Result<Se3, EvalError> {
    let n = src.len().min(dst.len());
    if n < 2 {
        return Err(EvalError::TooFewForAlignment { needed: 2, got: n });
    }
    let nf = n as f64;
    let mean_src = src[..n].iter().sum::<Vector3<f64>>() / nf;
    let mean_dst = dst[..n].iter().sum::<Vector3<f64>>() / nf;
    let mut cov = Matrix3::zeros();
    let mut spread = 0.0;
    for (s, d) in src[..n].iter().zip(&dst[..n]) {
        let a = s - mean_src;
        let b = d - mean_dst;
        cov += b * a.transpose();
        spread += a.norm_squared();
    }
    cov /= nf;
    if spread / nf <= f64::EPSILON {
        return Err(EvalError::DegenerateAlignment);
    }
    // Sums of squares of huge coordinates overflow to infinity, and an SVD of a matrix
    // with a non-finite entry never converges: refuse it, and bound the iterations.
    if !cov.iter().all(|v| v.is_finite()) || !spread.is_finite() {
        return Err(EvalError::AlignmentFailed);
    }
    let Some(svd) = cov.try_svd(true, true, f64::EPSILON, MAX_SVD_ITERATIONS) else {
        return Err(EvalError::AlignmentFailed);
    };
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(EvalError::DegenerateAlignment);
    };
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    // nalgebra does not sort singular values; the sign flip belongs to the smallest.
    if s[(2, 2)] < 0.0 {
        let (imin, _) =
            svd.singular_values
                .iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (i, &x)| {
                        if x < acc.1 {
                            (i, x)
                        } else {
                            acc
                        }
                    },
                );
        s = Matrix3::identity();
        s[(imin, imin)] = -1.0;
    }
    let r = u * s * v_t;
    let t = mean_dst - r * mean_src;
    Ok(Se3::new(So3::from_matrix(&r), t))
}

/// Options of [`ape`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApeOptions {
    /// Umeyama SE(3) alignment of the estimate onto the reference first (`evo_ape -a`).
    pub align: bool,
    /// Timestamp association tolerance (s).
    pub max_diff: f64,
}

impl Default for ApeOptions {
    fn default() -> Self {
        Self {
            align: false,
            max_diff: EVO_MAX_DIFF_S,
        }
    }
}

/// Result of [`ape`].
#[derive(Debug, Clone, PartialEq)]
pub struct ApeResult {
    /// Statistics of the translation errors (m).
    pub stats: Stats,
    /// The alignment applied to the estimate (`reference_from_estimate`), when asked for.
    pub alignment: Option<Se3>,
    /// Reference stamp and error of each associated pose, in association order.
    pub errors: Vec<(f64, f64)>,
}

fn check_finite(what: &'static str, traj: &[(f64, Se3)]) -> Result<(), EvalError> {
    for (index, (stamp, pose)) in traj.iter().enumerate() {
        let q = pose.rotation.quaternion.coords;
        if !stamp.is_finite()
            || !pose.translation.iter().all(|v| v.is_finite())
            || !q.iter().all(|v| v.is_finite())
        {
            return Err(EvalError::NotFinite {
                what,
                index,
                stamp: *stamp,
            });
        }
    }
    Ok(())
}

/// Absolute pose error, translation part, of `estimate` against `reference` as
/// `evo_ape tum REF EST [-a]` computes it.
pub fn ape(
    reference: &[(f64, Se3)],
    estimate: &[(f64, Se3)],
    options: ApeOptions,
) -> Result<ApeResult, EvalError> {
    check_finite("reference", reference)?;
    check_finite("estimate", estimate)?;
    let pairs = associate_stamped(reference, estimate, options.max_diff);
    if pairs.is_empty() {
        return Err(EvalError::NoMatches {
            reference: reference.len(),
            estimate: estimate.len(),
            max_diff: options.max_diff,
        });
    }
    let p_ref: Vec<Vector3<f64>> = pairs
        .iter()
        .map(|&(i, _)| reference[i].1.translation)
        .collect();
    let mut p_est: Vec<Vector3<f64>> = pairs
        .iter()
        .map(|&(_, j)| estimate[j].1.translation)
        .collect();
    let alignment = if options.align {
        let t = umeyama(&p_est, &p_ref)?;
        for p in &mut p_est {
            *p = t.transform_vector(p) + t.translation;
        }
        Some(t)
    } else {
        None
    };
    let errors: Vec<(f64, f64)> = pairs
        .iter()
        .zip(p_ref.iter().zip(&p_est))
        .map(|(&(i, _), (r, e))| (reference[i].0, (e - r).norm()))
        .collect();
    let values: Vec<f64> = errors.iter().map(|e| e.1).collect();
    let stats = Stats::of(&values).ok_or(EvalError::NoMatches {
        reference: reference.len(),
        estimate: estimate.len(),
        max_diff: options.max_diff,
    })?;
    let s = &stats;
    if ![s.rmse, s.mean, s.median, s.std, s.min, s.max, s.sse]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(EvalError::ErrorsNotFinite);
    }
    Ok(ApeResult {
        stats,
        alignment,
        errors,
    })
}

/// Per-axis error figures of a planar estimate against ground truth (metres, degrees).
/// Field names are those of `metrics.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanarMetrics {
    /// Number of compared poses.
    pub n: usize,
    /// RMSE of x (m).
    pub rmse_x_m: f64,
    /// RMSE of y (m).
    pub rmse_y_m: f64,
    /// RMSE of the position, `sqrt(mean(dx^2 + dy^2))` (m): evo's APE rmse on planar poses.
    pub rmse_pos_m: f64,
    /// RMSE of the yaw, wrapped to (-180, 180] (deg).
    pub rmse_yaw_deg: f64,
    /// Mean absolute error of x (m).
    pub mae_x_m: f64,
    /// Mean absolute error of y (m).
    pub mae_y_m: f64,
    /// Mean of `mae_x_m` and `mae_y_m`: the thesis's "total average error" (m).
    pub mae_xy_mean_m: f64,
    /// Largest position error (m).
    pub max_pos_m: f64,
}

impl PlanarMetrics {
    /// Figures over `(truth, estimate)` pairs; `None` when there are none.
    pub fn from_pairs(pairs: &[(Se2, Se2)]) -> Option<PlanarMetrics> {
        Self::from_pair_iter(pairs.iter().copied())
    }

    /// [`PlanarMetrics::from_pairs`] on pairs given one by one (summed in their order).
    pub fn from_pair_iter(pairs: impl Iterator<Item = (Se2, Se2)>) -> Option<PlanarMetrics> {
        let mut n = 0usize;
        let (mut sx, mut sy, mut syaw, mut ax, mut ay, mut max_pos) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0f64);
        for (truth, est) in pairs {
            n += 1;
            let dx = est.x - truth.x;
            let dy = est.y - truth.y;
            let dyaw = wrap_angle(est.theta - truth.theta).to_degrees();
            sx += dx * dx;
            sy += dy * dy;
            syaw += dyaw * dyaw;
            ax += dx.abs();
            ay += dy.abs();
            max_pos = max_pos.max(dx.hypot(dy));
        }
        if n == 0 {
            return None;
        }
        let nf = n as f64;
        let mae_x_m = ax / nf;
        let mae_y_m = ay / nf;
        Some(PlanarMetrics {
            n,
            rmse_x_m: (sx / nf).sqrt(),
            rmse_y_m: (sy / nf).sqrt(),
            rmse_pos_m: ((sx + sy) / nf).sqrt(),
            rmse_yaw_deg: (syaw / nf).sqrt(),
            mae_x_m,
            mae_y_m,
            mae_xy_mean_m: 0.5 * (mae_x_m + mae_y_m),
            max_pos_m: max_pos,
        })
    }

    /// Figures of a stamped estimate against a stamped ground truth, poses associated by
    /// time as [`associate`] does with `max_diff`.
    pub fn from_trajectories(
        truth: &[(f64, Se2)],
        estimate: &[(f64, Se2)],
        max_diff: f64,
    ) -> Option<PlanarMetrics> {
        let pairs: Vec<(Se2, Se2)> = associate_stamped(truth, estimate, max_diff)
            .into_iter()
            .map(|(i, j)| (truth[i].1, estimate[j].1))
            .collect();
        Self::from_pairs(&pairs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_known_list() {
        let s = Stats::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(s.n, 4);
        assert!((s.mean - 2.5).abs() < 1e-12);
        assert!((s.median - 2.5).abs() < 1e-12);
        assert!((s.rmse - (7.5f64).sqrt()).abs() < 1e-12);
        assert!((s.std - (1.25f64).sqrt()).abs() < 1e-12);
        assert_eq!((s.min, s.max, s.sse), (1.0, 4.0, 30.0));
        assert!(Stats::of(&[]).is_none());
    }

    #[test]
    fn association_takes_nearest_of_longer_within_tolerance() {
        let reference = [0.0, 0.1, 0.2, 0.3, 0.4];
        let estimate = [0.005, 0.2, 0.35];
        // 0.35 is 0.05 from 0.3 and 0.4: outside 0.01, dropped.
        assert_eq!(associate(&reference, &estimate, 0.01), vec![(0, 0), (2, 1)]);
        // Longer estimate: loop over the reference.
        assert_eq!(associate(&estimate, &reference, 0.01), vec![(0, 0), (1, 2)]);
    }

    #[test]
    fn umeyama_recovers_a_known_transform() {
        let t = Se3::from_xyz_rpy(0.4, -1.2, 0.3, 0.1, -0.2, 1.1);
        let src: Vec<Vector3<f64>> = (0..20)
            .map(|i| {
                let a = i as f64 * 0.7;
                Vector3::new(a.cos() * 2.0, (1.3 * a).sin(), 0.1 * a)
            })
            .collect();
        let dst: Vec<Vector3<f64>> = src
            .iter()
            .map(|p| t.transform_vector(p) + t.translation)
            .collect();
        let est = umeyama(&src, &dst).unwrap();
        assert!((est.translation - t.translation).norm() < 1e-9);
        assert!((est.rotation.inverse() * t.rotation).angle() < 1e-9);
    }

    #[test]
    fn umeyama_refuses_overflowing_points_instead_of_spinning() {
        let src: Vec<Vector3<f64>> = (0..10)
            .map(|i| Vector3::new(f64::from(i) * 1e200, 1.0, 0.0))
            .collect();
        let dst = src.clone();
        assert!(matches!(
            umeyama(&src, &dst),
            Err(EvalError::AlignmentFailed)
        ));
    }

    #[test]
    fn umeyama_on_planar_points_stays_proper() {
        let t = Se2::new(1.0, 2.0, 2.5).to_se3();
        let src: Vec<Vector3<f64>> = (0..12)
            .map(|i| {
                let a = i as f64;
                Vector3::new(a.cos(), (2.0 * a).sin(), 0.0)
            })
            .collect();
        let dst: Vec<Vector3<f64>> = src
            .iter()
            .map(|p| t.transform_vector(p) + t.translation)
            .collect();
        let est = umeyama(&src, &dst).unwrap();
        assert!(est.rotation.matrix().determinant() > 0.0);
        assert!((est.to_se2().theta - 2.5).abs() < 1e-9);
        assert!((est.translation - t.translation).norm() < 1e-9);
    }

    #[test]
    fn planar_metrics_by_hand() {
        // Errors: (0.03, -0.04) -> 0.05 and (-0.06, 0.08) -> 0.10, yaw 2 deg and -4 deg.
        let truth = Se2::new(1.0, 1.0, 0.0);
        let pairs = [
            (truth, Se2::new(1.03, 0.96, 2f64.to_radians())),
            (truth, Se2::new(0.94, 1.08, -4f64.to_radians())),
        ];
        let m = PlanarMetrics::from_pairs(&pairs).unwrap();
        assert_eq!(m.n, 2);
        assert!((m.mae_x_m - 0.045).abs() < 1e-12);
        assert!((m.mae_y_m - 0.06).abs() < 1e-12);
        assert!((m.mae_xy_mean_m - 0.0525).abs() < 1e-12);
        assert!((m.rmse_x_m - ((0.0009 + 0.0036) / 2.0f64).sqrt()).abs() < 1e-12);
        assert!((m.rmse_pos_m - ((0.0025 + 0.01) / 2.0f64).sqrt()).abs() < 1e-12);
        assert!((m.rmse_yaw_deg - 10f64.sqrt()).abs() < 1e-9);
        assert!((m.max_pos_m - 0.1).abs() < 1e-12);
    }

    #[test]
    fn yaw_error_wraps() {
        let pairs = [(
            Se2::new(0.0, 0.0, 179f64.to_radians()),
            Se2::new(0.0, 0.0, -179f64.to_radians()),
        )];
        let m = PlanarMetrics::from_pairs(&pairs).unwrap();
        assert!((m.rmse_yaw_deg - 2.0).abs() < 1e-9);
    }
}
