//! Sub-pixel corners by a photometric step-edge fit of the tag's outer border.
//!
//! [`crate::refine`] moves each edge to the intensity-weighted mean of the gradient along
//! its normal, nearest pixel at quarter-pixel steps: precise to about a tenth of a pixel.
//! After a quad has decoded (so its cost scales with tags, not pixels), each of the four
//! outer edges of the border square is fitted instead by a model of what a camera sees of
//! an ideal dark/light boundary: a step blurred by a Gaussian (optics, defocus) and averaged
//! over the pixel's own width, on a background whose two levels may change linearly along
//! the edge (lighting). For a pixel centre `c`, with the edge's midpoint `m`, its initial
//! direction `e0` and outward normal `n0`:
//!
//! ```text
//! u = e0 . (c - m) / L                       along the edge, in [-1/2, 1/2]
//! d = n(theta) . (c - m) - rho               signed distance to the line, n(theta) = R(theta) n0
//! I(c) = A + A_u u + (B + B_u u) C(d)
//! C(d) = int_{d-1/2}^{d+1/2} Phi(t / s) dt    Phi = standard normal CDF, s = optics blur sigma
//! ```
//!
//! `C` is the light share of a pixel one pixel wide across the edge (exact for an edge
//! along a pixel row or column; for other directions the pixel's width across the edge
//! varies, and a unit box keeps its variance, 1/12 px^2). A perfectly sharp image
//! (`s = 0`) is then a pixel-wide linear ramp. A Gaussian step alone cannot take that shape:
//! on sharp frames its fit drove `s` to zero, and its position then depended on where the
//! edge crossed the pixels.
//!
//! A camera panning over the exposure smears an edge across the motion by a box of width
//! `b`: on an edge whose blur is wider than `SMEAR_MIN_BLUR_PX` (0.7 px) the fit is repeated with
//! that box as an eighth parameter (`C` averaged over it, `smeared_step`), and the smear
//! is kept when it lowers the cost by more than `SMEAR_MIN_GAIN` (16) residual variances (a
//! Gaussian blur gains nothing from it).
//!
//! The seven parameters `(theta, rho, ln s, A, A_u, B, B_u)` are found by Levenberg-Marquardt
//! on the pixels within a band of half-width `w` about the edge, `w = 0.6` cell (the cell's
//! depth across that edge, clamped to 1-3 px) so that the data bits one cell inside do not
//! enter, and at least `w + 0.5` px from either corner along the edge, where the
//! neighbouring edge would. An edge blurred too wide for that band (a camera panning over
//! the exposure smears edges across the motion by several pixels) is fitted again in a band
//! wide enough for its blur, up to the cell's depth. The corner is the
//! intersection of its two fitted lines. The fit's covariance `sigma_r^2 (J^T J)^-1`
//! (`sigma_r^2` the residual variance) gives each line's `(theta, rho)` covariance `S_i`;
//! the corner `x` solves `n_i . (x - m_i) = rho_i` for both lines, so
//!
//! ```text
//! N dx = [g_1 . (dtheta_1, drho_1), g_2 . (dtheta_2, drho_2)],   N = [n_1^T; n_2^T],
//! g_i = (-n_i' . (x - m_i), 1),   n_i' = dn_i / dtheta
//! Cov(x) = N^-1 diag(g_1^T S_1 g_1, g_2^T S_2 g_2) N^-T
//! ```
//!
//! An edge whose fit does not converge, moves by more than [`MAX_SHIFT_PX`], finds the
//! wrong polarity, too little contrast or a blur too wide even for the widest band keeps the line
//! through its two corners (with a fixed uncertainty); when no edge fits, the quad keeps
//! its corners.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// Largest move of an edge (px) accepted from the fit: beyond it the fit has locked onto
/// something else (a neighbouring edge, a bit) than the border it started from.
pub const MAX_SHIFT_PX: f64 = 1.5;
/// Corner uncertainty (px, one sigma across the edge) of an edge left as the gradient
/// refinement placed it: about its median error on exact truth at 15-120 px tags.
const UNFITTED_SIGMA_PX: f64 = 0.15;
/// Largest rotation of an edge (rad) accepted from the fit, for the same reason.
const MAX_TURN_RAD: f64 = 0.1;
/// Band half-width as a fraction of one tag cell: the data bits begin one cell inside the
/// border, and a blur of about a pixel must not reach them.
const BAND_CELLS: f64 = 0.6;
/// Band half-width limits (px): below 1 px too few pixels see both sides; past 3 px the
/// extra pixels add little and cost time.
const BAND_MIN_PX: f64 = 1.0;
const BAND_MAX_PX: f64 = 3.0;
/// Widest band half-width (px) for an edge too blurred for [`BAND_MAX_PX`]: a motion smear
/// of several pixels needs its levels on both sides; past 8 px the edge is too soft to fit.
const BAND_BLURRED_MAX_PX: f64 = 8.0;
/// The wider band's room around a blurred edge: `band = margin * needed`.
const BLURRED_BAND_MARGIN: f64 = 1.25;
/// Fewest pixels an edge's fit needs (7 parameters).
const MIN_SAMPLES: usize = 16;
/// Least step contrast (grey levels) of a usable edge.
const MIN_CONTRAST: f64 = 8.0;
/// Largest optics blur sigma (px) of a converged fit.
const MAX_BLUR_PX: f64 = 4.0;
/// Variance (px^2) a pixel's own square area adds across an edge of any direction: a unit
/// box seen along the unit normal `n` has variance `(n_x^2 + n_y^2) / 12 = 1/12`. It makes
/// the blur width that the band must hold ([`MAX_BLUR_BAND`]).
const PIXEL_AREA_VARIANCE: f64 = 1.0 / 12.0;
/// Relative ridge on the normal equations' diagonal when they are inverted for the
/// covariance (see `fit_in_band`).
const COVARIANCE_RIDGE: f64 = 1e-9;
/// Share of the band half-width a smeared edge's ramp may reach (`(1 + b)/2 + 2 s` from
/// the edge): beyond, one level is no longer seen flat.
const SMEAR_REACH_BAND: f64 = 0.85;
/// Cost decrease (in units of the residual variance) a smear must bring to be kept: on
/// Gaussian-blurred frames (`bench --corners`) the extra parameter gains 0 in the median
/// and 5 at the 95th percentile; on the small-arena circle's smeared frames 32 at the 25th
/// percentile and 100 in the median.
const SMEAR_MIN_GAIN: f64 = 16.0;
/// Narrowest motion smear (px) the model evaluates.
const MIN_MODEL_SMEAR_PX: f64 = 1e-3;
/// Blur width (px, effective sigma) past which an edge is also fitted with a motion smear:
/// sharper edges (optics and pixel alone) gain nothing from it.
const SMEAR_MIN_BLUR_PX: f64 = 0.7;
/// The smear fit's start: this share of the Gaussian fit's sigma stays optics blur...
const SMEAR_START_BLUR_SHARE: f64 = 0.5;
/// ... and a smear box of this many Gaussian sigmas (a box of width `sqrt(12) s` has the
/// Gaussian's variance) makes up the rest.
const SMEAR_START_WIDTH_PER_SIGMA: f64 = 3.0;
/// Smallest optics blur (px) the model evaluates: sharper is the same pixel ramp.
const MIN_MODEL_BLUR_PX: f64 = 1e-3;
/// Largest blur sigma as a fraction of the band half-width: a step blurred wider than
/// this shows no level on either side within the band, and its position trades off
/// against the levels (small tags in soft images): the fit is then not used.
const MAX_BLUR_BAND: f64 = 0.6;
/// Levenberg-Marquardt iterations per edge (it converges in 4-8 on sharp edges).
const MAX_ITERATIONS: usize = 20;

/// Four refined corners and each corner's 2x2 covariance (px^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefinedCorners {
    /// Corners in the order given.
    pub corners: [[f64; 2]; 4],
    /// Covariance of each corner (px^2), rows `[xx, xy], [yx, yy]`.
    pub covariance: [[[f64; 2]; 2]; 4],
}

/// One fitted edge: a point on it (`n . x = offset`), its normal, and the covariance of
/// `(theta, rho)` about the midpoint `m`.
#[derive(Debug, Clone, Copy)]
struct FittedEdge {
    normal: Vector2<f64>,
    offset: f64,
    mid: Vector2<f64>,
    cov: Matrix2<f64>,
}

/// Refines the corners `p` of a decoded quad (full-resolution pixel coordinates, in order
/// around the quad) on `img` (`w` x `h`, row-major). `cells` is the family's width at the
/// border in cells. Returns `None` (keep the corners as they are) when any edge's fit fails.
pub fn refine_corners(
    p: &[[f64; 2]; 4],
    img: &[u8],
    w: usize,
    h: usize,
    cells: u32,
    reversed_border: bool,
) -> Option<RefinedCorners> {
    let centroid = p
        .iter()
        .fold(Vector2::zeros(), |s, c| s + Vector2::new(c[0], c[1]))
        / 4.0;
    let mut edges = [None; 4];
    let mut fitted = 0;
    for (i, slot) in edges.iter_mut().enumerate() {
        let a = Vector2::new(p[i][0], p[i][1]);
        let b = Vector2::new(p[(i + 1) % 4][0], p[(i + 1) % 4][1]);
        // The tag's depth across this edge: the nearer of the two opposite corners' distances
        // to its line (a foreshortened tag's cells are short across its long edges).
        let along = (b - a).normalize();
        let depth = [p[(i + 2) % 4], p[(i + 3) % 4]]
            .iter()
            .map(|c| {
                let q = Vector2::new(c[0], c[1]) - a;
                (q.x * along.y - q.y * along.x).abs()
            })
            .fold(f64::INFINITY, f64::min);
        let cell = depth / f64::from(cells.max(1));
        let fit = fit_edge(a, b, centroid, cell, img, w, h, reversed_border);
        fitted += usize::from(fit.is_some());
        // An edge whose fit fails keeps the line through its two corners, with the
        // uncertainty the edge refinement leaves (`UNFITTED_SIGMA_PX` at either end).
        *slot = fit.or_else(|| given_edge(a, b));
    }
    if fitted == 0 {
        return None;
    }
    let mut out = RefinedCorners {
        corners: *p,
        covariance: [[[0.0; 2]; 2]; 4],
    };
    // Corner i joins edge i-1 (ending at it) and edge i (starting from it).
    for i in 0..4 {
        let e1 = edges[(i + 3) % 4]?;
        let e2 = edges[i]?;
        let (x, cov) = intersect(&e1, &e2)?;
        let moved = (x - Vector2::new(p[i][0], p[i][1])).norm();
        if moved.is_nan() || moved > 2.0 * MAX_SHIFT_PX {
            return None;
        }
        out.corners[i] = [x.x, x.y];
        out.covariance[i] = [[cov[(0, 0)], cov[(0, 1)]], [cov[(1, 0)], cov[(1, 1)]]];
    }
    Some(out)
}

/// The line through `a` and `b` as an edge whose ends are each uncertain by
/// [`UNFITTED_SIGMA_PX`] across it: `var(rho) = sigma^2 / 2`, `var(theta) = 2 sigma^2 / L^2`.
fn given_edge(a: Vector2<f64>, b: Vector2<f64>) -> Option<FittedEdge> {
    let len = (b - a).norm();
    if !(len.is_finite() && len > 0.0) {
        return None;
    }
    let e = (b - a) / len;
    let normal = Vector2::new(-e.y, e.x);
    let mid = (a + b) / 2.0;
    let var = UNFITTED_SIGMA_PX * UNFITTED_SIGMA_PX;
    Some(FittedEdge {
        normal,
        offset: normal.dot(&mid),
        mid,
        cov: Matrix2::new(2.0 * var / (len * len), 0.0, 0.0, var / 2.0),
    })
}

/// The intersection of two fitted edges and its covariance (module docs).
fn intersect(e1: &FittedEdge, e2: &FittedEdge) -> Option<(Vector2<f64>, Matrix2<f64>)> {
    let n = Matrix2::new(e1.normal.x, e1.normal.y, e2.normal.x, e2.normal.y);
    let n_inv = n.try_inverse()?;
    let x = n_inv * Vector2::new(e1.offset, e2.offset);
    let g = |e: &FittedEdge| {
        let dn = Vector2::new(-e.normal.y, e.normal.x);
        Vector2::new(-dn.dot(&(x - e.mid)), 1.0)
    };
    let (g1, g2) = (g(e1), g(e2));
    let v1 = (g1.transpose() * e1.cov * g1)[(0, 0)];
    let v2 = (g2.transpose() * e2.cov * g2)[(0, 0)];
    let cov = n_inv * Matrix2::new(v1, 0.0, 0.0, v2) * n_inv.transpose();
    (x.iter().all(|v| v.is_finite()) && cov.iter().all(|v| v.is_finite())).then_some((x, cov))
}

/// One pixel of an edge's band: its offset from the midpoint and its value.
#[derive(Debug, Clone, Copy)]
struct Sample {
    q: Vector2<f64>,
    u: f64,
    value: f64,
}

/// `(theta, rho, ln s, A, A_u, B, B_u, ln b)`: the line, the optics blur, the levels, and
/// the motion smear across the edge (fitted only on blurred edges, see [`fit_in_band`]).
type Params = SVector<f64, 8>;

/// Fits the edge from `a` to `b`, whose cells are `cell` px deep across it (module docs);
/// `None` when the fit fails a check.
#[allow(clippy::too_many_arguments)]
fn fit_edge(
    a: Vector2<f64>,
    b: Vector2<f64>,
    centroid: Vector2<f64>,
    cell: f64,
    img: &[u8],
    w: usize,
    h: usize,
    reversed_border: bool,
) -> Option<FittedEdge> {
    let len = (b - a).norm();
    if !(len.is_finite() && len > 0.0) {
        return None;
    }
    let e0 = (b - a) / len;
    let mid = (a + b) / 2.0;
    let mut n0 = Vector2::new(-e0.y, e0.x);
    if n0.dot(&(mid - centroid)) < 0.0 {
        n0 = -n0;
    }
    if !(cell.is_finite() && cell > 0.0) {
        return None;
    }
    // A blur too wide for the usual band (motion smears edges across the motion by
    // pixels) is fitted again in a band wide enough for it, up to the cell's own depth.
    let widest = (BAND_CELLS * cell).clamp(BAND_MIN_PX, BAND_BLURRED_MAX_PX);
    let mut band = (BAND_CELLS * cell).clamp(BAND_MIN_PX, BAND_MAX_PX);
    loop {
        let edge = EdgeBand {
            mid,
            e0,
            n0,
            len,
            band,
        };
        match fit_in_band(&edge, img, w, h, reversed_border)? {
            BandFit::Edge(e) => return Some(e),
            BandFit::TooBlurred(needed) if band < widest => {
                band = (needed * BLURRED_BAND_MARGIN).max(band + 1.0).min(widest);
            }
            BandFit::TooBlurred(_) => return None,
        }
    }
}

/// The edge's frame for one band: its midpoint, direction, outward normal, length and
/// band half-width (px).
struct EdgeBand {
    mid: Vector2<f64>,
    e0: Vector2<f64>,
    n0: Vector2<f64>,
    len: f64,
    band: f64,
}

/// A fit in one band: the edge, or a converged fit whose blur is too wide for the band
/// (with the band half-width it needs, px).
enum BandFit {
    Edge(FittedEdge),
    TooBlurred(f64),
}

/// The fit of [`fit_edge`] on the pixels of one band; `None` when it fails a check other
/// than the blur's width.
fn fit_in_band(
    edge: &EdgeBand,
    img: &[u8],
    w: usize,
    h: usize,
    reversed_border: bool,
) -> Option<BandFit> {
    let EdgeBand {
        mid,
        e0,
        n0,
        len,
        band,
    } = *edge;
    let half_run = len / 2.0 - (band + 0.5);
    if half_run <= 1.0 {
        return None;
    }
    let samples = band_samples(mid, e0, n0, len, band, half_run, img, w, h);
    if samples.len() < MIN_SAMPLES {
        return None;
    }

    // Start: the line as given, a blur of 0.8 px, the four levels by linear least squares.
    let mut x = Params::zeros();
    x[2] = 0.8f64.ln();
    solve_levels(&mut x, n0, &samples, false)?;
    let (mut x, mut cost) = levenberg_marquardt(x, n0, &samples, false)?;
    let mut smeared = false;
    // A blurred edge is fitted again with a motion smear across it (a box of width `b`
    // under the Gaussian), started from a smear of the Gaussian fit's width.
    if effective_blur(x[2], None) > SMEAR_MIN_BLUR_PX {
        let s0 = x[2].exp();
        let mut start = x;
        start[2] = (SMEAR_START_BLUR_SHARE * s0).max(MIN_MODEL_BLUR_PX).ln();
        start[7] = (SMEAR_START_WIDTH_PER_SIGMA * s0).ln();
        solve_levels(&mut start, n0, &samples, true)?;
        if let Some((xs, cs)) = levenberg_marquardt(start, n0, &samples, true) {
            // The smear adds a parameter, so it always fits a little better: it is kept
            // only when it explains the residuals by much more than a parameter's worth.
            let variance = cost / samples.len().max(1) as f64;
            if cost - cs > SMEAR_MIN_GAIN * variance {
                (x, cost, smeared) = (xs, cs, true);
            }
        }
    }
    // The loop ends converged, at the iteration limit or stuck in damping; a fit that ends
    // far from a usable edge is caught by the checks below.
    let (theta, rho, s) = (x[0], x[1], x[2].exp());
    let s_eff = effective_blur(x[2], smeared.then_some(x[7]));
    let contrast = x[5];
    let polarity_ok = if reversed_border {
        contrast < 0.0
    } else {
        contrast > 0.0
    };
    if !(theta.abs() <= MAX_TURN_RAD
        && rho.abs() <= MAX_SHIFT_PX
        && s <= MAX_BLUR_PX
        && contrast.abs() >= MIN_CONTRAST
        && polarity_ok)
    {
        return None;
    }
    // The band must hold the blur's width, and a smear's flat ends, on both sides.
    let needed = if smeared {
        let reach = (1.0 + x[7].exp()) / 2.0 + 2.0 * s;
        (s_eff / MAX_BLUR_BAND).max(reach / SMEAR_REACH_BAND)
    } else {
        s_eff / MAX_BLUR_BAND
    };
    if needed > band {
        return Some(BandFit::TooBlurred(needed));
    }
    let (jtj, _) = normal_equations(&x, n0, &samples, smeared);
    let dof = samples
        .len()
        .saturating_sub(7 + usize::from(smeared))
        .max(1) as f64;
    let var = cost / dof;
    // A perfectly sharp edge leaves the blur's column zero (the pixel ramp does not change
    // with it); a ridge far below every other pivot keeps the line's block invertible.
    let mut ridged = jtj;
    for k in 0..8 {
        ridged[(k, k)] += COVARIANCE_RIDGE * jtj[(k, k)].max(1.0);
    }
    let cov = ridged.cholesky()?.inverse() * var;
    let normal = rotate(n0, theta);
    Some(BandFit::Edge(FittedEdge {
        normal,
        offset: rho + normal.dot(&mid),
        mid,
        cov: Matrix2::new(cov[(0, 0)], cov[(0, 1)], cov[(1, 0)], cov[(1, 1)]),
    }))
}

/// Levenberg-Marquardt on the edge model from `x` (with the smear parameter when
/// `smeared`, else held at none): the parameters and their cost, `None` when a step's
/// system cannot be solved.
fn levenberg_marquardt(
    mut x: Params,
    n0: Vector2<f64>,
    samples: &[Sample],
    smeared: bool,
) -> Option<(Params, f64)> {
    let mut cost = sum_sq(&x, n0, samples, smeared);
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let (jtj, jtr) = normal_equations(&x, n0, samples, smeared);
        let mut damped = jtj;
        for k in 0..8 {
            damped[(k, k)] += lambda * jtj[(k, k)].max(1e-9);
        }
        let step = damped.cholesky()?.solve(&jtr);
        let trial = x + step;
        let trial_cost = sum_sq(&trial, n0, samples, smeared);
        if trial_cost.is_finite() && trial_cost <= cost {
            x = trial;
            cost = trial_cost;
            lambda = (lambda * 0.3).max(1e-9);
            if step[1].abs() < 1e-5 && step[0].abs() < 1e-7 {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                break;
            }
        }
    }
    Some((x, cost))
}

/// The pixels whose centres lie within `band` of the edge and within `half_run` of its
/// midpoint along it (pixel centres at `+0.5`, the crate's pixel convention).
#[allow(clippy::too_many_arguments)]
fn band_samples(
    mid: Vector2<f64>,
    e0: Vector2<f64>,
    n0: Vector2<f64>,
    len: f64,
    band: f64,
    half_run: f64,
    img: &[u8],
    w: usize,
    h: usize,
) -> Vec<Sample> {
    let corners = [
        mid + e0 * half_run + n0 * band,
        mid + e0 * half_run - n0 * band,
        mid - e0 * half_run + n0 * band,
        mid - e0 * half_run - n0 * band,
    ];
    let lo = |k: usize| corners.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| {
        corners
            .iter()
            .map(|c| c[k])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let x0 = (lo(0) - 0.5).floor().max(0.0) as usize;
    let y0 = (lo(1) - 0.5).floor().max(0.0) as usize;
    let x1 = ((hi(0) - 0.5).ceil().max(0.0) as usize).min(w.saturating_sub(1));
    let y1 = ((hi(1) - 0.5).ceil().max(0.0) as usize).min(h.saturating_sub(1));
    let mut out = Vec::new();
    if w == 0 || h == 0 || x0 > x1 || y0 > y1 {
        return out;
    }
    for y in y0..=y1 {
        for x in x0..=x1 {
            let q = Vector2::new(x as f64 + 0.5, y as f64 + 0.5) - mid;
            let along = e0.dot(&q);
            let across = n0.dot(&q);
            if along.abs() <= half_run && across.abs() <= band {
                out.push(Sample {
                    q,
                    u: along / len,
                    value: f64::from(img[y * w + x]),
                });
            }
        }
    }
    out
}

/// The width (one sigma, px) an edge of optics blur `exp(ln_s)` (and motion smear
/// `exp(ln_b)`) shows across it, the pixel's own area included:
/// `sqrt(s^2 + PIXEL_AREA_VARIANCE + b^2 / 12)`.
fn effective_blur(ln_s: f64, ln_b: Option<f64>) -> f64 {
    let smear2 = ln_b.map_or(0.0, |lb| (2.0 * lb).exp() / 12.0);
    ((2.0 * ln_s).exp() + PIXEL_AREA_VARIANCE + smear2).sqrt()
}

/// The light share of a pixel at `d` under the model of `g` and its derivatives by `d`,
/// `ln s` and `ln b` ([`pixel_step`], or [`smeared_step`] where the smear is fitted).
fn cover(d: f64, g: &Geometry) -> (f64, f64, f64, f64) {
    match g.smear {
        None => {
            let (c, dd, ds) = pixel_step(d, g.s);
            (c, dd, ds, 0.0)
        }
        Some(b) => smeared_step(d, g.s, b),
    }
}

/// [`pixel_step`] averaged over a motion smear of width `b` across the edge as well (a
/// box of width 1 and one of width `b` under the Gaussian), with its derivatives by `d`,
/// `ln s` and `ln b`:
///
/// ```text
/// c(d) = [H(p1) - H(p2) - H(p3) + H(p4)] / b,   p1,4 = d +- (1 + b)/2,  p2,3 = d +- (1 - b)/2
/// H(x) = (x^2 + s^2)/2 Phi(x/s) + x s/2 phi(x/s)        (H' = G, dH/ds = s Phi(x/s))
/// dc/dd = [G(p1) - G(p2) - G(p3) + G(p4)] / b
/// dc/d ln s = s^2 [Phi(p1/s) - Phi(p2/s) - Phi(p3/s) + Phi(p4/s)] / b
/// dc/d ln b = [G(p1) + G(p2) - G(p3) - G(p4)] / 2 - c
/// ```
fn smeared_step(d: f64, s: f64, b: f64) -> (f64, f64, f64, f64) {
    let p = [
        d + (1.0 + b) / 2.0,
        d + (1.0 - b) / 2.0,
        d - (1.0 - b) / 2.0,
        d - (1.0 + b) / 2.0,
    ];
    let sign = [1.0, -1.0, -1.0, 1.0];
    let (mut hs, mut gs, mut cs, mut gb) = (0.0, 0.0, 0.0, 0.0);
    for (k, x) in p.iter().enumerate() {
        let z = x / s;
        let (cdf, pdf) = (normal_cdf(z), normal_pdf(z));
        let g = x * cdf + s * pdf;
        hs += sign[k] * (0.5 * (x * x + s * s) * cdf + 0.5 * x * s * pdf);
        gs += sign[k] * g;
        cs += sign[k] * cdf;
        gb += [1.0, 1.0, -1.0, -1.0][k] * g;
    }
    let c = hs / b;
    (c, gs / b, s * s * cs / b, 0.5 * gb - c)
}

/// The optics blur of parameter `ln_s`, kept off zero (where `d / s` is undefined).
fn model_blur(ln_s: f64) -> f64 {
    ln_s.exp().max(MIN_MODEL_BLUR_PX)
}

/// What a pixel whose centre lies `d` px on the light side of the edge sees of the light
/// side: the step blurred by the optics (`s`) and averaged over the pixel's width across
/// the edge (module docs), with its derivatives by `d` and by `ln s`:
///
/// ```text
/// c(d) = G(d + 1/2) - G(d - 1/2),   G(x) = x Phi(x / s) + s phi(x / s)   (G' = Phi)
/// dc/dd = Phi((d + 1/2) / s) - Phi((d - 1/2) / s)
/// dc/d ln s = s (phi((d + 1/2) / s) - phi((d - 1/2) / s))                 (dG/ds = phi)
/// ```
fn pixel_step(d: f64, s: f64) -> (f64, f64, f64) {
    let (zp, zm) = ((d + 0.5) / s, (d - 0.5) / s);
    let (cp, cm) = (normal_cdf(zp), normal_cdf(zm));
    let (pp, pm) = (normal_pdf(zp), normal_pdf(zm));
    let cover = (d + 0.5) * cp + s * pp - ((d - 0.5) * cm + s * pm);
    (cover, cp - cm, s * (pp - pm))
}

fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

fn rotate(n0: Vector2<f64>, theta: f64) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c * n0.x - s * n0.y, s * n0.x + c * n0.y)
}

/// The line and blur of parameters `x`, computed once per pass over the samples.
struct Geometry {
    normal: Vector2<f64>,
    dnormal: Vector2<f64>,
    /// The optics' blur sigma (px), at least [`MIN_MODEL_BLUR_PX`].
    s: f64,
    /// The motion smear's width across the edge (px), where it is fitted.
    smear: Option<f64>,
}

impl Geometry {
    fn new(x: &Params, n0: Vector2<f64>, smeared: bool) -> Self {
        let normal = rotate(n0, x[0]);
        Self {
            normal,
            dnormal: Vector2::new(-normal.y, normal.x),
            s: model_blur(x[2]),
            smear: smeared.then(|| x[7].exp().max(MIN_MODEL_SMEAR_PX)),
        }
    }
}

/// The model's value at one sample and its derivatives by the seven parameters.
fn model(x: &Params, g: &Geometry, sm: &Sample) -> (f64, Params) {
    let d = g.normal.dot(&sm.q) - x[1];
    let (cover, dcover_dd, dcover_dlns, dcover_dlnb) = cover(d, g);
    let step = x[5] + x[6] * sm.u;
    let value = x[3] + x[4] * sm.u + step * cover;
    let dd = step * dcover_dd; // d value / d d
    let grad = Params::from_column_slice(&[
        dd * g.dnormal.dot(&sm.q),
        -dd,
        step * dcover_dlns,
        1.0,
        sm.u,
        cover,
        sm.u * cover,
        step * dcover_dlnb,
    ]);
    (value, grad)
}

/// The model's value alone (the cost needs no derivatives).
fn value(x: &Params, g: &Geometry, sm: &Sample) -> f64 {
    let (cover, ..) = cover(g.normal.dot(&sm.q) - x[1], g);
    x[3] + x[4] * sm.u + (x[5] + x[6] * sm.u) * cover
}

fn sum_sq(x: &Params, n0: Vector2<f64>, samples: &[Sample], smeared: bool) -> f64 {
    let g = Geometry::new(x, n0, smeared);
    samples
        .iter()
        .map(|sm| {
            let r = sm.value - value(x, &g, sm);
            r * r
        })
        .sum()
}

fn normal_equations(
    x: &Params,
    n0: Vector2<f64>,
    samples: &[Sample],
    smeared: bool,
) -> (SMatrix<f64, 8, 8>, Params) {
    let mut jtj = SMatrix::<f64, 8, 8>::zeros();
    let mut jtr = Params::zeros();
    let geometry = Geometry::new(x, n0, smeared);
    for sm in samples {
        let (v, g) = model(x, &geometry, sm);
        let r = sm.value - v;
        jtj += g * g.transpose();
        jtr += g * r;
    }
    (jtj, jtr)
}

/// Sets the four linear parameters `(A, A_u, B, B_u)` to their least-squares values for the
/// line and blur in `x`.
fn solve_levels(x: &mut Params, n0: Vector2<f64>, samples: &[Sample], smeared: bool) -> Option<()> {
    let g = Geometry::new(x, n0, smeared);
    let mut ata = SMatrix::<f64, 4, 4>::zeros();
    let mut atb = SVector::<f64, 4>::zeros();
    for sm in samples {
        let (cover, ..) = cover(g.normal.dot(&sm.q) - x[1], &g);
        let row = SVector::<f64, 4>::new(1.0, sm.u, cover, sm.u * cover);
        ata += row * row.transpose();
        atb += row * sm.value;
    }
    let levels = ata.cholesky()?.solve(&atb);
    for k in 0..4 {
        x[3 + k] = levels[k];
    }
    Some(())
}

/// The standard normal CDF through `erfc` (Numerical Recipes' Chebyshev fit, relative
/// error below 1.2e-7 everywhere, which is far below a grey level).
fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark square of side `side` px centred at `(cx, cy)` on a light background, rotated
    /// by `angle`, drawn with 8x8 supersampling and blurred by a box-approximated Gaussian
    /// through the supersampling itself (the pixel area), plus an optional extra blur.
    fn square_image(
        w: usize,
        h: usize,
        side: f64,
        cx: f64,
        cy: f64,
        angle: f64,
    ) -> (Vec<u8>, [[f64; 2]; 4]) {
        let (s, c) = angle.sin_cos();
        let corner = |dx: f64, dy: f64| [cx + c * dx - s * dy, cy + s * dx + c * dy];
        let hs = side / 2.0;
        let corners = [
            corner(-hs, -hs),
            corner(hs, -hs),
            corner(hs, hs),
            corner(-hs, hs),
        ];
        let mut img = vec![0u8; w * h];
        let n = 8;
        for y in 0..h {
            for x in 0..w {
                let mut sum = 0.0;
                for j in 0..n {
                    for i in 0..n {
                        let px = x as f64 + (i as f64 + 0.5) / n as f64 - cx;
                        let py = y as f64 + (j as f64 + 0.5) / n as f64 - cy;
                        let u = c * px + s * py;
                        let v = -s * px + c * py;
                        sum += if u.abs() < hs && v.abs() < hs {
                            30.0
                        } else {
                            220.0
                        };
                    }
                }
                img[y * w + x] = (sum / (n * n) as f64).round() as u8;
            }
        }
        (img, corners)
    }

    #[test]
    fn finds_the_corners_of_a_sharp_square_to_a_few_hundredths_of_a_pixel() {
        let (img, truth) = square_image(80, 80, 40.0, 40.3, 39.7, 0.3);
        // Start a third of a pixel off, as the line fit leaves corners.
        let start = truth.map(|c| [c[0] + 0.3, c[1] - 0.25]);
        let r = refine_corners(&start, &img, 80, 80, 8, false).expect("the fit converges");
        for (got, want) in r.corners.iter().zip(&truth) {
            let err = ((got[0] - want[0]).powi(2) + (got[1] - want[1]).powi(2)).sqrt();
            assert!(err < 0.03, "corner {got:?} vs {want:?}: {err:.4} px");
        }
        for cov in &r.covariance {
            assert!(cov[0][0] > 0.0 && cov[1][1] > 0.0);
            assert!(cov[0][0] * cov[1][1] > cov[0][1] * cov[1][0]);
        }
    }

    /// An upright dark square of side `side` px centred at `(cx, cy)`, each pixel the exact
    /// mean over its area (no supersampling grid to quantize a straight edge), smeared
    /// along x by `smear` px (a camera panning over the exposure; 0 for a still one).
    fn upright_square_image(
        w: usize,
        h: usize,
        side: f64,
        (cx, cy): (f64, f64),
        smear: f64,
    ) -> (Vec<u8>, [[f64; 2]; 4]) {
        let hs = side / 2.0;
        let overlap = |p: f64, c: f64| (p + 1.0).min(c + hs) - p.max(c - hs);
        let taps = 64;
        let mut img = vec![0u8; w * h];
        for y in 0..h {
            let oy = overlap(y as f64, cy).max(0.0);
            for x in 0..w {
                let dark = (0..taps)
                    .map(|k| {
                        let shift = if smear > 0.0 {
                            ((k as f64 + 0.5) / taps as f64 - 0.5) * smear
                        } else {
                            0.0
                        };
                        overlap(x as f64 + shift, cx).max(0.0) * oy
                    })
                    .sum::<f64>()
                    / taps as f64;
                img[y * w + x] = (220.0 - 190.0 * dark).round() as u8;
            }
        }
        let corners = [
            [cx - hs, cy - hs],
            [cx + hs, cy - hs],
            [cx + hs, cy + hs],
            [cx - hs, cy + hs],
        ];
        (img, corners)
    }

    /// The largest distance of the refined corners from the true ones (px).
    fn worst_error(r: &RefinedCorners, truth: &[[f64; 2]; 4]) -> f64 {
        r.corners
            .iter()
            .zip(truth)
            .map(|(g, t)| ((g[0] - t[0]).powi(2) + (g[1] - t[1]).powi(2)).sqrt())
            .fold(0.0, f64::max)
    }

    #[test]
    fn fits_a_sharp_square_upright_on_the_pixel_grid() {
        // An upright sharp square (a tag seen face-on by a still camera): its edges are
        // pixel-wide ramps, which a blurred step cannot fit; the pixel's own width can.
        let (img, truth) = upright_square_image(80, 80, 40.0, (40.3, 39.7), 0.0);
        let start = truth.map(|c| [c[0] + 0.3, c[1] - 0.25]);
        let r = refine_corners(&start, &img, 80, 80, 8, false).expect("the fit converges");
        let err = worst_error(&r, &truth);
        assert!(err < 0.02, "worst corner error {err:.4} px");
    }

    #[test]
    fn fits_a_square_smeared_by_motion_in_a_wider_band() {
        // Smeared by 5 px along x: the vertical edges' blur is too wide for the usual 3 px
        // band, and the fit takes a wider one instead of keeping the start's lines.
        let (img, truth) = upright_square_image(100, 100, 60.0, (50.3, 49.6), 5.0);
        let start = truth.map(|c| [c[0] + 0.3, c[1] - 0.25]);
        let r = refine_corners(&start, &img, 100, 100, 8, false).expect("the fit converges");
        let err = worst_error(&r, &truth);
        assert!(err < 0.05, "worst corner error {err:.4} px");
    }

    #[test]
    fn refuses_the_wrong_polarity() {
        let (img, truth) = square_image(80, 80, 40.0, 40.0, 40.0, 0.2);
        // A dark square is a normal border; asking for a reversed one (light inside) fails.
        assert!(refine_corners(&truth, &img, 80, 80, 8, true).is_none());
    }

    #[test]
    fn a_flat_image_gives_no_corners() {
        let img = vec![128u8; 80 * 80];
        let quad = [[20.0, 20.0], [60.0, 20.0], [60.0, 60.0], [20.0, 60.0]];
        assert!(refine_corners(&quad, &img, 80, 80, 8, false).is_none());
    }

    #[test]
    fn the_smeared_step_is_the_pixel_step_without_smear_and_its_derivatives_hold() {
        for &(d, s) in &[(-0.7, 0.3), (0.1, 0.05), (0.4, 1.2), (1.6, 0.8)] {
            let (c0, dd0, ds0) = pixel_step(d, s);
            let (c, dd, ds, _) = smeared_step(d, s, 1e-3);
            assert!((c - c0).abs() < 1e-6 && (dd - dd0).abs() < 1e-5, "{d} {s}");
            assert!((ds - ds0).abs() < 1e-5, "{d} {s}: {ds} vs {ds0}");
            // Finite differences of the smeared profile by d, ln s and ln b.
            let b = 2.5;
            let (c, dd, ds, db) = smeared_step(d, s, b);
            let h = 1e-6;
            let fd = |f: &dyn Fn(f64) -> f64| (f(h) - f(-h)) / (2.0 * h);
            let by_d = fd(&|e| smeared_step(d + e, s, b).0);
            let by_s = fd(&|e| smeared_step(d, s * e.exp(), b).0);
            let by_b = fd(&|e| smeared_step(d, s, b * e.exp()).0);
            assert!((0.0..=1.0).contains(&c));
            assert!((dd - by_d).abs() < 1e-6, "d: {dd} vs {by_d}");
            assert!((ds - by_s).abs() < 1e-6, "ln s: {ds} vs {by_s}");
            assert!((db - by_b).abs() < 1e-6, "ln b: {db} vs {by_b}");
        }
    }

    #[test]
    fn normal_cdf_matches_known_values() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((normal_cdf(1.0) - 0.841_344_746).abs() < 1e-6);
        assert!((normal_cdf(-2.0) - 0.022_750_132).abs() < 1e-6);
    }
}
