//! The figures of a run's logged trajectories ([`Series`], perhaps spilled to disk), read in
//! streaming passes: the same pairs, errors and figures as [`associate_stamped`],
//! [`error_samples`] and [`PlanarMetrics::from_trajectories`] on the same poses in memory,
//! bit for bit, without holding the trajectories, their stamps or their pairs.
//!
//! evo's association takes, for each stamp of the shorter trajectory, the nearest stamp of
//! the longer by a binary search. When both trajectories are in stamp order (a run's log
//! always is), the stamps searched for only grow, so the search's answer only moves
//! forward: one merge-like pass over both, holding the last two poses of the longer one
//! read and the next, finds the same indices ([`Pairs`]). A trajectory out of order (or with
//! a NaN stamp) is associated in memory as [`associate_stamped`] does.

use super::{associate_stamped, ErrorSample, PlanarMetrics};
use crate::pipeline::{Series, SeriesIter, Stamped};
use tagnav_core::geometry::wrap_angle;

/// Whether a series' stamps never decrease (`t[i + 1] >= t[i]`, the test of
/// [`super::associate`]: a NaN stamp makes it false).
fn in_stamp_order(s: &Series) -> bool {
    let mut prev: Option<f64> = None;
    for (t, _) in s.iter() {
        // not `t >= p` (NaN on either side included)
        if prev.is_some_and(|p| t < p || t.is_nan() || p.is_nan()) {
            return false;
        }
        prev = Some(t);
    }
    true
}

/// The associated pairs `(reference pose, estimate pose)` of two series, in the order of
/// [`associate_stamped`] (see the module docs).
#[derive(Clone)]
pub struct Pairs<'a> {
    inner: PairsInner<'a>,
}

#[derive(Clone)]
enum PairsInner<'a> {
    /// Both in stamp order: one pass.
    Merge(Box<Merge<'a>>),
    /// Out of order: associated in memory.
    Kept(std::vec::IntoIter<(Stamped, Stamped)>),
}

/// The state of the one-pass association.
#[derive(Clone)]
struct Merge<'a> {
    short: SeriesIter<'a>,
    long: SeriesIter<'a>,
    /// The estimate is the longer (the reference is walked).
    est_longer: bool,
    n_long: usize,
    /// The first and last stamps of the longer.
    first: f64,
    last: f64,
    max_diff: f64,
    /// Entries of the longer with a stamp `<=` the current short stamp, read so far.
    consumed: usize,
    /// The longer's entries `consumed - 2`, `consumed - 1` and `consumed`.
    prev2: Option<Stamped>,
    prev: Option<Stamped>,
    next: Option<Stamped>,
}

impl Iterator for Merge<'_> {
    type Item = (Stamped, Stamped);

    fn next(&mut self) -> Option<(Stamped, Stamped)> {
        if self.n_long == 0 {
            return None;
        }
        let md = self.max_diff;
        loop {
            let s = self.short.next()?;
            let ts = s.0;
            if ts < self.first - md || ts > self.last + md {
                continue;
            }
            // numpy's searchsorted(side="right"): the entries with a stamp <= ts.
            while let Some(n) = self.next {
                if n.0 > ts {
                    break;
                }
                self.prev2 = self.prev;
                self.prev = Some(n);
                self.next = self.long.next();
                self.consumed += 1;
            }
            // upper = min(consumed, n - 1), and the entry before it
            let (upper, lower) = if self.consumed < self.n_long {
                (self.next, self.prev)
            } else {
                (self.prev, self.prev2)
            };
            let Some(upper) = upper else {
                continue;
            };
            let diff_ub = upper.0 - ts;
            let diff_lb = lower.map_or(f64::INFINITY, |l| ts - l.0);
            let found = if diff_ub <= md && diff_ub < diff_lb {
                Some(upper)
            } else if diff_lb <= md && diff_lb <= diff_ub {
                lower
            } else {
                None
            };
            if let Some(l) = found {
                return Some(if self.est_longer { (s, l) } else { (l, s) });
            }
        }
    }
}

impl Iterator for Pairs<'_> {
    type Item = (Stamped, Stamped);

    fn next(&mut self) -> Option<(Stamped, Stamped)> {
        match &mut self.inner {
            PairsInner::Merge(m) => m.next(),
            PairsInner::Kept(k) => k.next(),
        }
    }
}

/// The pairs of `reference` and `estimate` that evo's association makes with `max_diff`
/// (see [`Pairs`]).
pub fn associated_pairs<'a>(
    reference: &'a Series,
    estimate: &'a Series,
    max_diff: f64,
) -> Pairs<'a> {
    let est_longer = estimate.len() > reference.len();
    let (short, long) = if est_longer {
        (reference, estimate)
    } else {
        (estimate, reference)
    };
    if in_stamp_order(short) && in_stamp_order(long) {
        let mut long_iter = long.iter();
        let next = long_iter.next();
        let merge = Merge {
            short: short.iter(),
            long: long_iter,
            est_longer,
            n_long: long.len(),
            first: long.first().map_or(f64::NAN, |e| e.0),
            last: long.last().map_or(f64::NAN, |e| e.0),
            max_diff,
            consumed: 0,
            prev2: None,
            prev: None,
            next,
        };
        return Pairs {
            inner: PairsInner::Merge(Box::new(merge)),
        };
    }
    let (r, e) = (reference.to_vec(), estimate.to_vec());
    let kept: Vec<(Stamped, Stamped)> = associate_stamped(&r, &e, max_diff)
        .into_iter()
        .filter_map(|(i, j)| Some((*r.get(i)?, *e.get(j)?)))
        .collect();
    Pairs {
        inner: PairsInner::Kept(kept.into_iter()),
    }
}

/// The error of an estimated pose against the truth paired with it (as
/// [`super::error_samples`] makes it).
fn sample(truth: Stamped, estimate: Stamped) -> ErrorSample {
    let (g, e) = (truth.1, estimate.1);
    ErrorSample {
        stamp: estimate.0,
        dx_m: e.x - g.x,
        dy_m: e.y - g.y,
        dyaw_rad: wrap_angle(e.theta - g.theta),
        position_m: e.distance(&g),
    }
}

/// [`PlanarMetrics::from_trajectories`] on two series.
pub fn planar_metrics(truth: &Series, estimate: &Series, max_diff: f64) -> Option<PlanarMetrics> {
    PlanarMetrics::from_pair_iter(
        associated_pairs(truth, estimate, max_diff).map(|(g, e)| (g.1, e.1)),
    )
}

/// The errors of [`super::error_samples`] on two series, in stamp order: made as they are
/// read when the association gives them in stamp order (always, for a run's log), else
/// sorted once and kept.
#[derive(Clone)]
pub struct ErrorSeries<'a> {
    pairs: Pairs<'a>,
    len: usize,
    sorted: Option<Vec<ErrorSample>>,
}

impl<'a> ErrorSeries<'a> {
    /// The errors of `estimate` against `truth`, paired with `max_diff`.
    pub fn new(truth: &'a Series, estimate: &'a Series, max_diff: f64) -> ErrorSeries<'a> {
        let pairs = associated_pairs(truth, estimate, max_diff);
        let (mut len, mut in_order, mut prev) = (0usize, true, None::<f64>);
        for (_, e) in pairs.clone() {
            len += 1;
            if prev.is_some_and(|p| p.total_cmp(&e.0).is_gt()) {
                in_order = false;
            }
            prev = Some(e.0);
        }
        let sorted = (!in_order).then(|| {
            let mut v: Vec<ErrorSample> = pairs.clone().map(|(g, e)| sample(g, e)).collect();
            v.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
            v
        });
        ErrorSeries { pairs, len, sorted }
    }

    /// How many errors.
    pub fn len(&self) -> usize {
        self.len
    }

    /// No error at all (no pose paired).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The errors in stamp order.
    pub fn iter(&self) -> impl Iterator<Item = ErrorSample> + Clone + '_ {
        let streamed = match &self.sorted {
            None => Some(self.pairs.clone().map(|(g, e)| sample(g, e))),
            Some(_) => None,
        };
        let kept = self.sorted.iter().flatten().copied();
        streamed.into_iter().flatten().chain(kept)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{associate_stamped, error_samples};
    use super::*;
    use tagnav_core::Se2;

    fn stamped(rows: &[(f64, f64)]) -> Vec<Stamped> {
        rows.iter()
            .map(|&(t, x)| (t, Se2::new(x, 0.5 * x, 0.1 * x)))
            .collect()
    }

    /// The pairs of `associate_stamped` on vectors.
    fn slice_pairs(r: &[Stamped], e: &[Stamped], md: f64) -> Vec<(Stamped, Stamped)> {
        associate_stamped(r, e, md)
            .into_iter()
            .map(|(i, j)| (r[i], e[j]))
            .collect()
    }

    #[test]
    fn one_pass_pairs_equal_the_binary_search_pairs() {
        // Stamps with ties, gaps, repeats, exact halves between neighbours and ends
        // outside each other, against a regular reference.
        let reference: Vec<Stamped> = (0..400)
            .map(|i| (f64::from(i) * 0.01, Se2::new(f64::from(i), 0.0, 0.0)))
            .collect();
        let mut rng = tagnav_core::Rng::new(7);
        for _ in 0..200 {
            let n = 1 + (rng.next_u64() % 600) as usize;
            let mut t = -0.05;
            let est: Vec<Stamped> = (0..n)
                .map(|k| {
                    // steps of 0, 0.005 (a tie between two reference stamps) or random
                    t += match rng.next_u64() % 4 {
                        0 => 0.0,
                        1 => 0.005,
                        _ => (rng.next_u64() % 1000) as f64 * 2e-5,
                    };
                    (t, Se2::new(k as f64, 1.0, 0.0))
                })
                .collect();
            for md in [0.0, 0.004, 0.005, 0.01, 0.02] {
                let (sr, se) = (Series::from(reference.clone()), Series::from(est.clone()));
                for (a, b, sa, sb) in [(&reference, &est, &sr, &se), (&est, &reference, &se, &sr)] {
                    let want = slice_pairs(a, b, md);
                    let got: Vec<_> = associated_pairs(sa, sb, md).collect();
                    assert_eq!(got, want, "n {n}, max_diff {md}");
                }
            }
        }
    }

    #[test]
    fn out_of_order_series_pair_and_sort_as_in_memory() {
        let truth = stamped(&[(0.2, 2.0), (0.0, 0.0), (0.1, 1.0)]);
        let est = stamped(&[(0.0, 0.5), (0.1, 1.5), (0.2, 2.5), (0.3, 3.5)]);
        let short = stamped(&[(0.005, 0.1), (0.2, 2.5), (0.35, 9.0), (0.1, 3.0)]);
        let sorted_truth = stamped(&[(0.0, 0.0), (0.1, 1.0), (0.2, 2.0), (0.3, 3.0), (0.4, 4.0)]);
        for (t, e) in [
            (&truth, &est),
            (&sorted_truth, &short),
            (&sorted_truth, &est),
        ] {
            let (st, se) = (Series::from(t.clone()), Series::from(e.clone()));
            assert_eq!(
                associated_pairs(&st, &se, 0.01).collect::<Vec<_>>(),
                slice_pairs(t, e, 0.01)
            );
            let series = ErrorSeries::new(&st, &se, 0.01);
            let kept = error_samples(t, e, 0.01);
            assert!(!kept.is_empty());
            assert_eq!(series.len(), kept.len());
            assert_eq!(series.iter().collect::<Vec<_>>(), kept);
            assert_eq!(
                planar_metrics(&st, &se, 0.01),
                PlanarMetrics::from_trajectories(t, e, 0.01)
            );
        }
        let empty = Series::new();
        assert!(ErrorSeries::new(&Series::from(truth), &empty, 0.01).is_empty());
        assert_eq!(planar_metrics(&empty, &empty, 0.01), None);
    }
}
