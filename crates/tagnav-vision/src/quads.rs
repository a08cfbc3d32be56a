//! Quad fitting (AprilTag 2, section III-C): a cluster of boundary points becomes four
//! lines and their four intersections.
//!
//! 1. **Order.** Points are sorted by their angle about the centre `c` of their bounding
//!    box (a monotone pseudo-angle, no trigonometry), duplicates dropped. The sign of
//!    `sum_i (p_i - c) . g_i` says whether white lies outside (a normal border) or inside
//!    (a reversed border).
//! 2. **Weighted moments.** Each point gets the weight `w_i = |grad I(p_i)| + 1` (central
//!    differences on the decimated image) and cumulative sums
//!    `W, Sx, Sy, Sxx, Sxy, Syy` over the sorted order, so that the line fit of any cyclic
//!    range `[i0, i1]` costs O(1): with `E = S / W` and the weighted covariance
//!    `C = [[Sxx/W - Ex^2, Sxy/W - Ex Ey], [., Syy/W - Ey^2]]`, the line passes through `E`
//!    with normal = the eigenvector of the smallest eigenvalue
//!    `l_min = (Cxx + Cyy - sqrt((Cxx - Cyy)^2 + 4 Cxy^2)) / 2`; its mean squared error is
//!    `mse = l_min` and its error `err = N l_min` (`N` points).
//! 3. **Corner candidates.** With `k = min(20, n / 12)`, every point `i` gets the error of
//!    the line through `[i - k, i + k]`, smoothed by the kernel `exp(-j^2 / 2)`,
//!    `|j| <= 3`; its strict local maxima are the candidate corners, of which the
//!    `max_nmaxima` largest are kept.
//! 4. **Best partition.** Over all 4-subsets of candidates, the four lines between
//!    consecutive candidates must each have `mse <= max_line_fit_mse`, the first two must
//!    not be within the critical angle of parallel (`|n01 . n12| <= cos(critical)`), and
//!    the subset with the least total error wins; the quad is kept if
//!    `err / n < max_line_fit_mse`.
//! 5. **Corners** are the intersections of consecutive lines; the quad is refused when two
//!    lines are near parallel, its area is below `0.95 t^2` (`t` = smallest tag width in
//!    decimated pixels), a corner is within the critical angle of straight or folded, or
//!    the corners do not turn consistently (clockwise on screen).

use crate::clusters::Point;

/// A quad candidate in the decimated image (pixel-corner coordinates), corners clockwise
/// on screen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quad {
    /// Corners.
    pub p: [[f64; 2]; 4],
    /// White inside the quad's outline (standard/circle layouts).
    pub reversed_border: bool,
}

/// Settings of the quad fit (derived from the config once).
#[derive(Debug, Clone, Copy)]
pub struct QuadParams {
    /// Fewest boundary points of a cluster.
    pub min_cluster_pixels: usize,
    /// Corner candidates kept.
    pub max_nmaxima: usize,
    /// `cos(critical_angle_rad)`.
    pub cos_critical: f64,
    /// Largest mean squared line-fit error.
    pub max_line_fit_mse: f64,
    /// Smallest tag width in decimated pixels (at least 3).
    pub min_tag_width: f64,
    /// Accept quads with black outside / white inside.
    pub normal_border: bool,
    /// Accept quads with white outside / black inside.
    pub reversed_border: bool,
    /// Run the fit's x86-64-v3 build where the CPU has it ([`tagnav_core::simd`]): the
    /// same arithmetic (no fused multiply-adds, the same order of every sum), so the same
    /// quads bit for bit.
    pub fast_path: bool,
}

/// Fewest points a cluster needs after deduplication (AprilTag 3's 24).
pub const MIN_POINTS: usize = 24;

/// Cumulative weighted moments up to a point.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    w: f64,
    x: f64,
    y: f64,
    xx: f64,
    xy: f64,
    yy: f64,
}

impl Moments {
    /// `self - other`, term by term (the moments of the points between two prefixes).
    #[inline]
    fn minus(&self, other: &Moments) -> Moments {
        Moments {
            w: self.w - other.w,
            x: self.x - other.x,
            y: self.y - other.y,
            xx: self.xx - other.xx,
            xy: self.xy - other.xy,
            yy: self.yy - other.yy,
        }
    }
}

/// Reusable per-cluster buffers.
#[derive(Debug, Default)]
pub struct QuadScratch {
    /// Points as `angle bits << 32 | x << 16 | y` (the pseudo-angle is a non-negative
    /// float, so its bit pattern sorts like its value).
    sorted: Vec<u64>,
    cum: Vec<Moments>,
    errs: Vec<f64>,
    smooth: Vec<f64>,
    maxima: Vec<usize>,
    maxima_errs: Vec<f64>,
    /// Memo of the edge fits between corner candidates (`nm x nm`).
    fits: Vec<Option<EdgeFit>>,
}

/// The line fit of one edge between two corner candidates.
#[derive(Debug, Clone, Copy)]
struct EdgeFit {
    line: Line,
    /// `N l_min`.
    err: f64,
    /// `l_min`.
    mse: f64,
}

/// A fitted line: a point on it and its unit normal.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Line {
    pub px: f64,
    pub py: f64,
    pub nx: f64,
    pub ny: f64,
}

impl Line {
    /// All zeros: the value of a line not fitted yet.
    pub const ZERO: Line = Line {
        px: 0.0,
        py: 0.0,
        nx: 0.0,
        ny: 0.0,
    };
}

/// Pseudo-angle of `(dx, dy)` in `[0, 4)`, increasing with `atan2(dy, dx)` from `-pi/2`.
#[inline]
fn pseudo_angle(dx: f32, dy: f32) -> f32 {
    let s = dx.abs() + dy.abs();
    if s == 0.0 {
        return 0.0;
    }
    let r = dy / s;
    if dx >= 0.0 {
        1.0 + r
    } else {
        3.0 - r
    }
}

/// Fits a quad to `pts` (doubled coordinates); `img` is the decimated image (`w` x `h`)
/// used for the point weights.
pub fn fit_quad(
    pts: &[Point],
    img: &[u8],
    w: usize,
    h: usize,
    params: &QuadParams,
    s: &mut QuadScratch,
) -> Option<Quad> {
    #[cfg(target_arch = "x86_64")]
    if params.fast_path && tagnav_core::simd::has_x86_64_v3() {
        // SAFETY: the CPU has the x86-64-v3 features `fit_quad_v3` is compiled for
        // (checked above).
        #[allow(unsafe_code)]
        return unsafe { fit_quad_v3(pts, img, w, h, params, s) };
    }
    fit(pts, img, w, h, params, s)
}

tagnav_core::x86_64_v3! {
    /// [`fit_quad`] compiled for x86-64-v3.
    unsafe fn fit_quad_v3(
        pts: &[Point],
        img: &[u8],
        w: usize,
        h: usize,
        params: &QuadParams,
        s: &mut QuadScratch,
    ) -> Option<Quad> {
        fit(pts, img, w, h, params, s)
    }
}

/// The fit itself (inlined into both builds, with the steps it calls once).
#[inline(always)]
fn fit(
    pts: &[Point],
    img: &[u8],
    w: usize,
    h: usize,
    params: &QuadParams,
    s: &mut QuadScratch,
) -> Option<Quad> {
    if pts.len() < MIN_POINTS {
        return None;
    }
    // In the points' own u16 (which vectorises better); `pts` is not empty.
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (u16::MAX, 0u16, u16::MAX, 0u16);
    for p in pts.iter() {
        xmin = xmin.min(p.x);
        xmax = xmax.max(p.x);
        ymin = ymin.min(p.y);
        ymax = ymax.max(p.y);
    }
    let (xmin, xmax, ymin, ymax) = (xmin as i32, xmax as i32, ymin as i32, ymax as i32);
    if (((xmax - xmin) as i64) * ((ymax - ymin) as i64)) < params.min_tag_width as i64 {
        return None;
    }
    // Centre, nudged off the lattice so that no point sits exactly on it or on a ray
    // through two lattice points (offsets as in AprilTag 3's quad fit).
    let cx = (xmin + xmax) as f32 * 0.5 + 0.05118;
    let cy = (ymin + ymax) as f32 * 0.5 - 0.028581;
    let mut dot = 0.0f64;
    s.sorted.clear();
    for p in pts {
        let dx = p.x as f32 - cx;
        let dy = p.y as f32 - cy;
        dot += (dx * p.gx as f32 + dy * p.gy as f32) as f64;
        let key = pseudo_angle(dx, dy).to_bits() as u64;
        s.sorted
            .push((key << 32) | ((p.x as u64) << 16) | p.y as u64);
    }
    let reversed = dot < 0.0;
    if (reversed && !params.reversed_border) || (!reversed && !params.normal_border) {
        return None;
    }
    // Ties in angle sort by position, so duplicates of a point are adjacent.
    s.sorted.sort_unstable();
    s.sorted.dedup();
    let n = s.sorted.len();
    if n < MIN_POINTS {
        return None;
    }
    cumulative_moments(&s.sorted, img, w, h, &mut s.cum);
    let idx = segment(params, s)?;
    let mut lines = [Line::ZERO; 4];
    for i in 0..4 {
        let (line, _, mse) = fit_line(&s.cum, idx[i], idx[(i + 1) % 4]);
        if mse > params.max_line_fit_mse {
            return None;
        }
        lines[i] = line;
    }
    let mut q = [[0.0; 2]; 4];
    for i in 0..4 {
        q[i] = intersect(&lines[i], &lines[(i + 1) % 4])?;
    }
    let quad = Quad {
        p: q,
        reversed_border: reversed,
    };
    check_shape(
        &quad.p,
        0.95 * params.min_tag_width * params.min_tag_width,
        params.cos_critical,
    )
    .then_some(quad)
}

/// Area, angle and winding checks of a quad (step 5).
pub(crate) fn check_shape(p: &[[f64; 2]; 4], min_area: f64, cos_critical: f64) -> bool {
    let mut area2 = 0.0;
    for i in 0..4 {
        let a = p[i];
        let b = p[(i + 1) % 4];
        area2 += a[0] * b[1] - b[0] * a[1];
    }
    if area2.abs() * 0.5 < min_area {
        return false;
    }
    for i in 0..4 {
        let (a, b, c) = (p[i], p[(i + 1) % 4], p[(i + 2) % 4]);
        let (dx1, dy1) = (b[0] - a[0], b[1] - a[1]);
        let (dx2, dy2) = (c[0] - b[0], c[1] - b[1]);
        let norm = ((dx1 * dx1 + dy1 * dy1) * (dx2 * dx2 + dy2 * dy2)).sqrt();
        if norm.is_nan() || norm == 0.0 {
            return false;
        }
        let cos = (dx1 * dx2 + dy1 * dy2) / norm;
        if cos.abs() > cos_critical || dx1 * dy2 < dy1 * dx2 || cos.is_nan() {
            return false;
        }
    }
    true
}

/// Intersection of two lines given by point and normal; `None` when near parallel.
pub(crate) fn intersect(a: &Line, b: &Line) -> Option<[f64; 2]> {
    // n_a . x = n_a . p_a, n_b . x = n_b . p_b
    let det = a.nx * b.ny - a.ny * b.nx;
    if det.abs() < 0.001 || !det.is_finite() {
        return None;
    }
    let ca = a.nx * a.px + a.ny * a.py;
    let cb = b.nx * b.px + b.ny * b.py;
    Some([(ca * b.ny - a.ny * cb) / det, (a.nx * cb - ca * b.nx) / det])
}

#[inline(always)]
fn cumulative_moments(pts: &[u64], img: &[u8], w: usize, h: usize, cum: &mut Vec<Moments>) {
    cum.clear();
    let mut m = Moments::default();
    for &p in pts {
        // Back from doubled coordinates to pixel-corner coordinates.
        let (dx, dy) = (((p >> 16) & 0xffff) as usize, (p & 0xffff) as usize);
        let x = dx as f64 * 0.5 + 0.5;
        let y = dy as f64 * 0.5 + 0.5;
        // floor(d / 2 + 1 / 2) in integers (no float-to-int conversion).
        let (ix, iy) = ((dx + 1) >> 1, (dy + 1) >> 1);
        let mut wt = 1.0;
        if ix > 0 && ix + 1 < w && iy > 0 && iy + 1 < h {
            let gx = img[iy * w + ix + 1] as f64 - img[iy * w + ix - 1] as f64;
            let gy = img[(iy + 1) * w + ix] as f64 - img[(iy - 1) * w + ix] as f64;
            wt = (gx * gx + gy * gy).sqrt() + 1.0;
        }
        m.w += wt;
        m.x += wt * x;
        m.y += wt * y;
        m.xx += wt * x * x;
        m.xy += wt * x * y;
        m.yy += wt * y * y;
        cum.push(m);
    }
}

/// Moments and point count of the cyclic range `[i0, i1]`.
#[inline]
fn range_moments(cum: &[Moments], i0: usize, i1: usize) -> (Moments, usize) {
    let n = cum.len();
    if i0 <= i1 {
        let m = if i0 > 0 {
            cum[i1].minus(&cum[i0 - 1])
        } else {
            cum[i1]
        };
        (m, i1 - i0 + 1)
    } else {
        let tail = cum[n - 1].minus(&cum[i0 - 1]);
        let head = cum[i1];
        (
            Moments {
                w: tail.w + head.w,
                x: tail.x + head.x,
                y: tail.y + head.y,
                xx: tail.xx + head.xx,
                xy: tail.xy + head.xy,
                yy: tail.yy + head.yy,
            },
            n - i0 + i1 + 1,
        )
    }
}

/// Weighted covariance `(cxx, cxy, cyy)`, mean, and the smallest eigenvalue.
#[inline]
fn covariance(m: &Moments) -> (f64, f64, f64, f64, f64, f64) {
    let ex = m.x / m.w;
    let ey = m.y / m.w;
    let cxx = m.xx / m.w - ex * ex;
    let cxy = m.xy / m.w - ex * ey;
    let cyy = m.yy / m.w - ey * ey;
    (ex, ey, cxx, cxy, cyy, smallest_eigenvalue(cxx, cxy, cyy))
}

/// The smallest eigenvalue of the symmetric 2 x 2 matrix `[[cxx, cxy], [cxy, cyy]]`.
#[inline]
fn smallest_eigenvalue(cxx: f64, cxy: f64, cyy: f64) -> f64 {
    let root = ((cxx - cyy) * (cxx - cyy) + 4.0 * cxy * cxy).sqrt();
    0.5 * (cxx + cyy - root)
}

/// Only the errors of the line fit of `[i0, i1]`: `(err, mse)`.
#[inline]
fn line_err(cum: &[Moments], i0: usize, i1: usize) -> (f64, f64) {
    let (m, count) = range_moments(cum, i0, i1);
    line_err_of(&m, count)
}

/// [`line_err`] of the moments `m` of `count` points.
#[inline]
fn line_err_of(m: &Moments, count: usize) -> (f64, f64) {
    // `covariance` with one division (this runs once per point of every cluster).
    let inv = 1.0 / m.w;
    let (ex, ey) = (m.x * inv, m.y * inv);
    let cxx = m.xx * inv - ex * ex;
    let cxy = m.xy * inv - ex * ey;
    let cyy = m.yy * inv - ey * ey;
    let l_min = smallest_eigenvalue(cxx, cxy, cyy);
    (count as f64 * l_min, l_min)
}

/// Line fit of the cyclic range `[i0, i1]`: (line, err = N l_min, mse = l_min).
fn fit_line(cum: &[Moments], i0: usize, i1: usize) -> (Line, f64, f64) {
    let (m, count) = range_moments(cum, i0, i1);
    let (ex, ey, cxx, cxy, cyy, l_min) = covariance(&m);
    let l_max = cxx + cyy - l_min;
    // The normal is orthogonal to the major eigenvector; both rows of C - l_max I are
    // such normals, take the better conditioned.
    let (ax, ay) = (cxx - l_max, cxy);
    let (bx, by) = (cxy, cyy - l_max);
    let (nx, ny) = if ax * ax + ay * ay > bx * bx + by * by {
        (ax, ay)
    } else {
        (bx, by)
    };
    let len = (nx * nx + ny * ny).sqrt();
    let (nx, ny) = if len < 1e-12 {
        (0.0, 0.0)
    } else {
        (nx / len, ny / len)
    };
    (
        Line {
            px: ex,
            py: ey,
            nx,
            ny,
        },
        count as f64 * l_min,
        l_min,
    )
}

/// Steps 3-4: the indices of the four corners, or `None`.
#[inline(always)]
fn segment(params: &QuadParams, s: &mut QuadScratch) -> Option<[usize; 4]> {
    let n = s.cum.len();
    let k = (n / 12).min(20);
    if k < 2 {
        return None;
    }
    // Errors with three entries of cyclic padding on each side for the smoothing.
    s.errs.clear();
    let err_at = |i: usize| {
        let i0 = if i >= k { i - k } else { i + n - k };
        let i1 = if i + k < n { i + k } else { i + k - n };
        line_err(&s.cum, i0, i1).0
    };
    s.errs.extend((n - 3..n).map(err_at));
    // Where the window `[i - k, i + k]` does not wrap (`k < i`, `i + k < n`), the same
    // fit without the wrap tests.
    let inner0 = (k + 1).min(n);
    let inner1 = n.saturating_sub(k).max(inner0);
    s.errs.extend((0..inner0).map(err_at));
    // (One zip of two slices, so that `extend` knows its length: no capacity test per
    // point.)
    if inner1 > inner0 {
        let hi = &s.cum[inner0 + k..inner1 + k];
        let lo = &s.cum[inner0 - k - 1..inner1 - k - 1];
        s.errs.extend(
            hi.iter()
                .zip(lo)
                .map(|(h, l)| line_err_of(&h.minus(l), 2 * k + 1).0),
        );
    }
    s.errs.extend((inner1..n).map(err_at));
    s.errs.extend((0..3).map(err_at));
    // Low-pass: exp(-j^2 / 2), |j| <= 3 (sigma 1, taps down to 5 %).
    const KERNEL: [f64; 7] = [
        0.011_108_996_538_242_306,
        0.135_335_283_236_612_7,
        0.606_530_659_712_633_4,
        1.0,
        0.606_530_659_712_633_4,
        0.135_335_283_236_612_7,
        0.011_108_996_538_242_306,
    ];
    s.smooth.clear();
    s.smooth.extend(s.errs.windows(7).map(|win| {
        win.iter()
            .zip(KERNEL.iter())
            .map(|(a, b)| a * b)
            .sum::<f64>()
    }));
    let e = &s.smooth;
    s.maxima.clear();
    s.maxima_errs.clear();
    for i in 0..n {
        let next = if i + 1 == n { e[0] } else { e[i + 1] };
        let prev = if i == 0 { e[n - 1] } else { e[i - 1] };
        if e[i] > next && e[i] > prev {
            s.maxima.push(i);
            s.maxima_errs.push(e[i]);
        }
    }
    if s.maxima.len() < 4 {
        return None;
    }
    if s.maxima.len() > params.max_nmaxima {
        // Keep the maxima strictly above the (max_nmaxima + 1)-th largest.
        s.errs.clear();
        s.errs.extend_from_slice(&s.maxima_errs);
        let m = params.max_nmaxima;
        s.errs.select_nth_unstable_by(m, |a, b| b.total_cmp(a));
        let thresh = s.errs[m];
        let mut out = 0;
        for i in 0..s.maxima.len() {
            if s.maxima_errs[i] > thresh {
                s.maxima[out] = s.maxima[i];
                out += 1;
            }
        }
        s.maxima.truncate(out);
        if out < 4 {
            return None;
        }
    }
    let mx = &s.maxima;
    let nm = mx.len();
    let mut best = f64::INFINITY;
    let mut best_idx = [0usize; 4];
    let mse_max = params.max_line_fit_mse;
    // Line fits between two candidates `a -> b` (forward for a < b, around the end for
    // a > b), each computed once, on first use.
    let fits = &mut s.fits;
    fits.clear();
    fits.resize(nm * nm, None);
    let cum = &s.cum[..];
    let mut fit = |a: usize, b: usize| -> EdgeFit {
        *fits[a * nm + b].get_or_insert_with(|| {
            let (line, err, mse) = fit_line(cum, mx[a], mx[b]);
            EdgeFit { line, err, mse }
        })
    };
    for m0 in 0..nm - 3 {
        for m1 in m0 + 1..nm - 2 {
            let f01 = fit(m0, m1);
            if f01.mse > mse_max {
                continue;
            }
            for m2 in m1 + 1..nm - 1 {
                let f12 = fit(m1, m2);
                if f12.mse > mse_max {
                    continue;
                }
                let d = f01.line.nx * f12.line.nx + f01.line.ny * f12.line.ny;
                if d.abs() > params.cos_critical {
                    continue;
                }
                for m3 in m2 + 1..nm {
                    let f23 = fit(m2, m3);
                    if f23.mse > mse_max {
                        continue;
                    }
                    let f30 = fit(m3, m0);
                    if f30.mse > mse_max {
                        continue;
                    }
                    let err = f01.err + f12.err + f23.err + f30.err;
                    if err < best {
                        best = err;
                        best_idx = [mx[m0], mx[m1], mx[m2], mx[m3]];
                    }
                }
            }
        }
    }
    (best.is_finite() && best / (n as f64) < mse_max).then_some(best_idx)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> QuadParams {
        QuadParams {
            min_cluster_pixels: 5,
            max_nmaxima: 10,
            cos_critical: (10.0f64).to_radians().cos(),
            max_line_fit_mse: 10.0,
            min_tag_width: 3.0,
            normal_border: true,
            reversed_border: false,
            fast_path: false,
        }
    }

    #[test]
    fn fits_the_corners_of_a_black_square() {
        let (w, h) = (40, 40);
        let (t, _, mut cl) = crate::clusters::black_rectangle(w, h, 10..30, 12..28);
        assert_eq!(cl.len(), 1);
        let mut s = QuadScratch::default();
        let q = fit_quad(&cl.as_mut_slice()[0], &t, w, h, &params(), &mut s).unwrap();
        assert!(!q.reversed_border);
        let mut want = vec![[10.0, 12.0], [30.0, 12.0], [30.0, 28.0], [10.0, 28.0]];
        for p in q.p {
            let (i, d) = want
                .iter()
                .enumerate()
                .map(|(i, w)| (i, ((w[0] - p[0]).powi(2) + (w[1] - p[1]).powi(2)).sqrt()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            // The boundary points of a pixel-exact square sit on the pixel edges.
            assert!(d < 0.6, "corner {p:?} off by {d}");
            want.remove(i);
        }
        assert!(check_shape(&q.p, 1.0, 0.98));
    }

    #[test]
    fn pseudo_angle_is_monotone() {
        let mut last = -1.0;
        for k in 0..360 {
            let a = -std::f32::consts::FRAC_PI_2 + (k as f32 + 0.5).to_radians();
            let v = pseudo_angle(a.cos(), a.sin());
            assert!(v > last, "{k}");
            last = v;
        }
    }
}
