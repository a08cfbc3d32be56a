//! Decimation of long series for drawing: a figure is a few thousand pixels wide, so a
//! series of millions of samples draws no more than a bounded number of them; the data
//! files (TUM) keep every sample.
//!
//! - **Time series** (`(t, value)` in time order): a series of at most
//!   [`MAX_DRAWN_POINTS`] points is drawn as it is (the figures of short runs are the same,
//!   byte for byte). A longer one is cut into [`TIME_BINS`] equal bins of time over the
//!   figure's time range, and each bin keeps its first, lowest, highest and last sample in
//!   time order: the line through them goes through every extreme of the bin, so peaks
//!   stay, and a bin is narrower than a pixel column.
//! - **Paths** (`(x, y)` in the XY figure): a path of at most [`MAX_DRAWN_POINTS`] points
//!   is drawn as it is; a longer one keeps a point when it leaves the grid cell
//!   ([`PATH_CELLS`] cells along the longer side of its extent, finer than a pixel) of the
//!   last point kept, and a step between two cells already drawn between is left out (the
//!   path is broken there and goes on from the next new step), so that a path driven many
//!   times over the same ground costs what the ground does, not what the time does. A path
//!   whose cells still give more than [`MAX_DRAWN_POINTS`] points (a noisy or drifting path
//!   that keeps finding new ground) is drawn on a grid half as fine, and so on down to
//!   [`MIN_PATH_CELLS`], so that its figure's size stays bounded however long the run;
//!   dots alike (a dot covers two cells of the coarsest grid).

use std::collections::HashSet;

/// Longest series drawn sample for sample (4 points per bin of [`TIME_BINS`]).
pub const MAX_DRAWN_POINTS: usize = 4 * TIME_BINS;

/// Time bins of a decimated series: more than the widest figure's pixel columns (1600).
pub const TIME_BINS: usize = 2048;

/// Cells along the longer side of a decimated path's extent: more than the XY figure's
/// pixels (1300).
pub const PATH_CELLS: f64 = 2048.0;

/// The coarsest grid a path or its dots is drawn on (cells along the longer side), when
/// the finer ones keep more than [`MAX_DRAWN_POINTS`] points: a cell of a 1300 px figure's
/// 256 is about 4 px, the size of a dot.
pub const MIN_PATH_CELLS: f64 = 256.0;

/// The grids a long path is tried on, finest first.
fn grid_sizes() -> impl Iterator<Item = f64> {
    std::iter::successors(Some(PATH_CELLS), |c| {
        let half = c / 2.0;
        (half >= MIN_PATH_CELLS).then_some(half)
    })
}

/// One bin of a decimated series: its first, lowest, highest and last sample.
#[derive(Clone, Copy)]
struct Bin {
    first: (f64, f64),
    low: (f64, f64),
    high: (f64, f64),
    last: (f64, f64),
    /// Order of low and high in time (true: low came first).
    low_first: bool,
}

/// The points of a time series to draw (see the module docs), over the figure's time range
/// `t0..t1`; `len` is the series' length (known before the points are made, so that a
/// short series is kept whole without a second pass).
pub fn time_series(
    points: impl Iterator<Item = (f64, f64)>,
    len: usize,
    (t0, t1): (f64, f64),
) -> Vec<(f64, f64)> {
    if len <= MAX_DRAWN_POINTS || t1.partial_cmp(&t0) != Some(std::cmp::Ordering::Greater) {
        return points.collect();
    }
    let width = (t1 - t0) / TIME_BINS as f64;
    let mut out = Vec::with_capacity(MAX_DRAWN_POINTS);
    let mut current: Option<(usize, Bin)> = None;
    for p in points {
        let k = (((p.0 - t0) / width).floor().max(0.0) as usize).min(TIME_BINS - 1);
        match &mut current {
            Some((bin, b)) if *bin == k => {
                if p.1 < b.low.1 {
                    b.low = p;
                    b.low_first = false;
                }
                if p.1 > b.high.1 {
                    b.high = p;
                    b.low_first = true;
                }
                b.last = p;
            }
            _ => {
                if let Some((_, b)) = current.take() {
                    flush(&b, &mut out);
                }
                current = Some((
                    k,
                    Bin {
                        first: p,
                        low: p,
                        high: p,
                        last: p,
                        low_first: true,
                    },
                ));
            }
        }
    }
    if let Some((_, b)) = current {
        flush(&b, &mut out);
    }
    out
}

/// A bin's points in time order, each once.
fn flush(b: &Bin, out: &mut Vec<(f64, f64)>) {
    let (a, c) = if b.low_first {
        (b.low, b.high)
    } else {
        (b.high, b.low)
    };
    for p in [b.first, a, c, b.last] {
        if out.last() != Some(&p) {
            out.push(p);
        }
    }
}

/// The extent of a path and the cell of a point in its grid (`cells` along the longer
/// side); `None` for an empty or degenerate path.
fn grid(
    points: impl Iterator<Item = (f64, f64)>,
    cells: f64,
) -> Option<impl Fn((f64, f64)) -> (i64, i64)> {
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for (x, y) in points {
        lo = (lo.0.min(x), lo.1.min(y));
        hi = (hi.0.max(x), hi.1.max(y));
    }
    let extent = (hi.0 - lo.0).max(hi.1 - lo.1);
    if !(extent.is_finite() && extent > 0.0) {
        return None;
    }
    let cell_size = extent / cells;
    Some(move |p: (f64, f64)| {
        (
            ((p.0 - lo.0) / cell_size).floor() as i64,
            ((p.1 - lo.1) / cell_size).floor() as i64,
        )
    })
}

/// The pieces of a path of `len` points to draw (see the module docs): one piece, the path
/// itself, when it is short. `points` is walked twice (extent, then cells).
pub fn path(points: impl Iterator<Item = (f64, f64)> + Clone, len: usize) -> Vec<Vec<(f64, f64)>> {
    if len <= MAX_DRAWN_POINTS {
        return vec![points.collect()];
    }
    // A grid that keeps too many points is left as soon as it does: the memory of the
    // pass (its points and cell steps) stays within the budget too.
    for cells in grid_sizes().filter(|&c| c > MIN_PATH_CELLS) {
        if let Some(pieces) = path_on_grid(points.clone(), cells, Some(MAX_DRAWN_POINTS)) {
            return pieces;
        }
    }
    path_on_grid(points, MIN_PATH_CELLS, None).unwrap_or_default()
}

/// [`path`] on a grid of `cells` along the longer side; `None` as soon as it keeps more
/// than `limit` points.
fn path_on_grid(
    points: impl Iterator<Item = (f64, f64)> + Clone,
    cells: f64,
    limit: Option<usize>,
) -> Option<Vec<Vec<(f64, f64)>>> {
    let Some(cell) = grid(points.clone(), cells) else {
        return Some(vec![points.take(1).collect()]);
    };
    // points in `pieces` and `piece`
    let mut kept = 0usize;
    let mut drawn: HashSet<((i64, i64), (i64, i64))> = HashSet::new();
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut piece: Vec<(f64, f64)> = Vec::new();
    let mut last: Option<((f64, f64), (i64, i64))> = None;
    for p in points {
        let c = cell(p);
        let Some((lp, lc)) = last else {
            last = Some((p, c));
            piece.push(p);
            continue;
        };
        if c == lc {
            continue;
        }
        let step = if lc <= c { (lc, c) } else { (c, lc) };
        if drawn.insert(step) {
            if piece.is_empty() {
                piece.push(lp);
                kept += 1;
            }
            piece.push(p);
            kept += 1;
            if limit.is_some_and(|l| kept > l) {
                return None;
            }
        } else if piece.len() > 1 {
            pieces.push(std::mem::take(&mut piece));
        } else {
            kept -= piece.len();
            piece.clear();
        }
        last = Some((p, c));
    }
    if piece.len() > 1 {
        pieces.push(piece);
    }
    Some(pieces)
}

/// The dots of `len` points to draw: all of them when few, else the first in each cell of
/// the grid of [`path`] (a dot covers several cells, so the figure looks the same).
pub fn dots(points: impl Iterator<Item = (f64, f64)> + Clone, len: usize) -> Vec<(f64, f64)> {
    if len <= MAX_DRAWN_POINTS {
        return points.collect();
    }
    let mut out = Vec::new();
    for cells in grid_sizes() {
        let Some(cell) = grid(points.clone(), cells) else {
            return points.take(1).collect();
        };
        // Left as soon as it keeps too many (but the coarsest grid is kept whole).
        let limit = (cells > MIN_PATH_CELLS).then_some(MAX_DRAWN_POINTS);
        let mut seen = HashSet::new();
        out.clear();
        for p in points.clone() {
            if seen.insert(cell(p)) {
                out.push(p);
                if limit.is_some_and(|l| out.len() > l) {
                    break;
                }
            }
        }
        if limit.is_none_or(|l| out.len() <= l) {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_series_are_drawn_whole() {
        let pts: Vec<(f64, f64)> = (0..MAX_DRAWN_POINTS)
            .map(|i| (i as f64, (i % 7) as f64))
            .collect();
        assert_eq!(time_series(pts.iter().copied(), pts.len(), (0.0, 1.0)), pts);
        assert_eq!(path(pts.iter().copied(), pts.len()), vec![pts.clone()]);
        assert_eq!(dots(pts.iter().copied(), pts.len()), pts);
    }

    #[test]
    fn long_series_are_bounded_and_keep_their_peaks() {
        let n = 1_000_000;
        let pts = (0..n).map(|i| {
            let t = i as f64 * 1e-3;
            // one spike of 10 in a sine of amplitude 1
            (t, if i == 123_457 { 10.0 } else { (t * 0.7).sin() })
        });
        let out = time_series(pts, n, (0.0, 1000.0));
        assert!(out.len() <= MAX_DRAWN_POINTS, "{}", out.len());
        assert!(out.iter().any(|p| p.1 == 10.0), "the spike stays");
        let low = out.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert!(low < -0.9999, "{low}");
        assert!(out.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
        assert_eq!(out.first().map(|p| p.0), Some(0.0));
        assert_eq!(out.last().map(|p| p.0), Some((n - 1) as f64 * 1e-3));
    }

    #[test]
    fn a_path_driven_many_times_costs_its_ground() {
        // 100 laps of the same circle, 10000 points each
        let pts: Vec<(f64, f64)> = (0..1_000_000)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 10_000.0;
                (a.cos(), a.sin())
            })
            .collect();
        let pieces = path(pts.iter().copied(), pts.len());
        let total: usize = pieces.iter().map(Vec::len).sum();
        // one lap at 2048 cells across is about 6400 cells
        assert!(total < 20_000, "{total}");
        assert!(total > 3_000, "{total}");
        let d = dots(pts.iter().copied(), pts.len());
        assert!(
            d.len() <= MAX_DRAWN_POINTS && d.len() > 3_000,
            "{}",
            d.len()
        );
    }

    #[test]
    fn a_path_that_keeps_finding_new_ground_stays_within_the_budget() {
        // 100 laps of a circle with 2 mm of noise: every lap on new cells of the fine
        // grid (1.1 mm), on the same ones of a coarse grid
        let mut rng = tagnav_core::Rng::new(3);
        let pts: Vec<(f64, f64)> = (0..400_000)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 4_000.0;
                let r = 1.0;
                (
                    r * a.cos() + 2e-3 * rng.normal(),
                    r * a.sin() + 2e-3 * rng.normal(),
                )
            })
            .collect();
        let fine = path_on_grid(pts.iter().copied(), PATH_CELLS, None).unwrap();
        assert!(fine.iter().map(Vec::len).sum::<usize>() > MAX_DRAWN_POINTS);
        assert!(path_on_grid(pts.iter().copied(), PATH_CELLS, Some(MAX_DRAWN_POINTS)).is_none());
        let pieces = path(pts.iter().copied(), pts.len());
        let total: usize = pieces.iter().map(Vec::len).sum();
        let fine_total: usize = fine.iter().map(Vec::len).sum();
        // within the budget, or (past it) the coarsest grid's pieces
        let coarsest = path_on_grid(pts.iter().copied(), MIN_PATH_CELLS, None).unwrap();
        assert!(total <= MAX_DRAWN_POINTS || pieces == coarsest, "{total}");
        assert!(
            total > 1000 && total < fine_total / 2,
            "{total} of {fine_total}"
        );
        let d = dots(pts.iter().copied(), pts.len());
        assert!(d.len() > 1000 && d.len() < fine_total / 2, "{}", d.len());
    }
}
