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
//! and two corners on one line share its error: for corner `x` (lines 1, 2) and the next
//! corner `y` along line 2 (lines 2, 3), `Cov(x, y) = N_x^-1 [[0, 0], [c, 0]] N_y^-T`,
//! `c = g_x2^T S_2 g_y2` (`g` of line 2 at each corner).
//!
//! The solver is built for speed, without changing what it converges to: each trial's pass
//! over the band gives its cost and the normal equations at once (an accepted trial's pass
//! is the next iteration's linearisation, the last one the covariance's `J^T J`), so an
//! iteration costs one pass; a step below the convergence criterion is taken without a
//! pass of its own; `Phi` and `phi` come from one exponential per evaluation point, two
//! per sample (an `erfc` of the form `poly(t) e^(-x^2)`, `normal_cdf_pdf`, and an inline
//! `e^(-y)`, `exp_neg`); the
//! 28 sums of the symmetric `J^T J` (three of them constant per band) run in lanes of four
//! samples, vector arithmetic in the x86-64-v3 build, with the same bits as the portable
//! one; only the `(theta, rho)` columns of `(J^T J)^-1` are solved for.
//!
//! An edge whose fit does not converge, moves by more than [`MAX_SHIFT_PX`], finds the
//! wrong polarity, too little contrast or a blur too wide even for the widest band keeps the line
//! through its two corners (with a fixed uncertainty); when no edge fits, the quad keeps
//! its corners.

mod border;

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// Largest move of an edge (px) accepted from the fit: beyond it the fit has locked onto
/// something else (a neighbouring edge, a bit) than the border it started from.
pub const MAX_SHIFT_PX: f64 = 1.5;
/// Corner uncertainty (px, one sigma across the edge) of an edge left as the gradient
/// refinement placed it: about its median error on exact truth at 15-120 px tags.
const UNFITTED_SIGMA_PX: f64 = 0.15;
/// Corner uncertainty of an edge left unfitted for a blur too wide, as a share of the
/// blur's width (one sigma): the refined line's bias from the border's finite width (its
/// data ring and margin a cell away) grows with the blur as the fit's does (`border`).
const UNFITTED_BLUR_SHARE: f64 = 0.3;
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
/// Smallest optics blur (px) the model evaluates: sharper is the same pixel ramp.
const MIN_MODEL_BLUR_PX: f64 = 1e-3;
/// Largest blur sigma as a fraction of the band half-width: a step blurred wider than
/// this shows no level on either side within the band, and its position trades off
/// against the levels (small tags in soft images): the fit is then not used.
const MAX_BLUR_BAND: f64 = 0.6;
/// Levenberg-Marquardt iterations per edge (it converges in 4-8 on sharp edges).
const MAX_ITERATIONS: usize = 20;
/// A step smaller than these in `rho` (px) and `theta` (rad) ends the fit: the line has
/// settled far below its uncertainty (about 0.01 px).
const CONVERGED_RHO_PX: f64 = 1e-5;
const CONVERGED_THETA_RAD: f64 = 1e-7;

/// Four refined corners and each corner's 2x2 covariance (px^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefinedCorners {
    /// Corners in the order given.
    pub corners: [[f64; 2]; 4],
    /// Covariance of each corner (px^2), rows `[xx, xy], [yx, yy]`.
    pub covariance: [[[f64; 2]; 2]; 4],
    /// `cross_covariance[i] = Cov(corner i, corner i+1)` (px^2; rows: corner i's x, y):
    /// the two share edge `i`. Corners that share no edge are uncorrelated.
    pub cross_covariance: [[[f64; 2]; 2]; 4],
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
/// With `fast_path`, the fit's passes run their x86-64-v3 build where the CPU has it
/// ([`tagnav_core::simd`]): the same arithmetic, so the same corners bit for bit.
pub fn refine_corners(
    p: &[[f64; 2]; 4],
    img: &[u8],
    w: usize,
    h: usize,
    cells: u32,
    reversed_border: bool,
    fast_path: bool,
) -> Option<RefinedCorners> {
    let centroid = p
        .iter()
        .fold(Vector2::zeros(), |s, c| s + Vector2::new(c[0], c[1]))
        / 4.0;
    let mut edges = [None; 4];
    let mut fitted = 0;
    let mut band = Band::default();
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
        let fit = fit_edge(
            a,
            b,
            centroid,
            cell,
            img,
            w,
            h,
            reversed_border,
            fast_path,
            &mut band,
        );
        fitted += usize::from(fit.is_ok());
        // An edge whose fit fails keeps the line through its two corners, with the
        // uncertainty the edge refinement leaves (`UNFITTED_SIGMA_PX` at either end), or a
        // share of the blur's width where the fit failed for a blur too wide: the gradient
        // refinement's line then takes the bias of the border's width in full.
        *slot = match fit {
            Ok(e) => Some(e),
            Err(blur) => given_edge(a, b, UNFITTED_SIGMA_PX.max(UNFITTED_BLUR_SHARE * blur)),
        };
    }
    if fitted == 0 {
        return None;
    }
    let mut out = RefinedCorners {
        corners: *p,
        covariance: [[[0.0; 2]; 2]; 4],
        cross_covariance: [[[0.0; 2]; 2]; 4],
    };
    // Corner i joins edge i-1 (ending at it) and edge i (starting from it).
    let mut joins = [None; 4];
    for (i, join) in joins.iter_mut().enumerate() {
        let e1 = edges[(i + 3) % 4]?;
        let e2 = edges[i]?;
        let j = intersect(&e1, &e2)?;
        let moved = (j.x - Vector2::new(p[i][0], p[i][1])).norm();
        if moved.is_nan() || moved > 2.0 * MAX_SHIFT_PX {
            return None;
        }
        out.corners[i] = [j.x.x, j.x.y];
        out.covariance[i] = to_rows(&j.cov);
        *join = Some(j);
    }
    // Corners i and i+1 share edge i (module docs): edge i is corner i's second line and
    // corner i+1's first.
    for i in 0..4 {
        let (a, b) = (joins[i]?, joins[(i + 1) % 4]?);
        let shared = edges[i]?.cov;
        let c = (a.g2.transpose() * shared * b.g1)[(0, 0)];
        let cross = a.n_inv * Matrix2::new(0.0, 0.0, c, 0.0) * b.n_inv.transpose();
        if !cross.iter().all(|v| v.is_finite()) {
            return None;
        }
        out.cross_covariance[i] = to_rows(&cross);
    }
    Some(out)
}

fn to_rows(m: &Matrix2<f64>) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

/// The line through `a` and `b` as an edge whose ends are each uncertain by `sigma` (px)
/// across it: `var(rho) = sigma^2 / 2`, `var(theta) = 2 sigma^2 / L^2`.
fn given_edge(a: Vector2<f64>, b: Vector2<f64>, sigma: f64) -> Option<FittedEdge> {
    let len = (b - a).norm();
    if !(len.is_finite() && len > 0.0) {
        return None;
    }
    let e = (b - a) / len;
    let normal = Vector2::new(-e.y, e.x);
    let mid = (a + b) / 2.0;
    let var = sigma * sigma;
    Some(FittedEdge {
        normal,
        offset: normal.dot(&mid),
        mid,
        cov: Matrix2::new(2.0 * var / (len * len), 0.0, 0.0, var / 2.0),
    })
}

/// Two fitted edges' intersection `x`, its covariance, and what the covariance is made of
/// (`N^-1` and each line's `g`, module docs), for the covariance of two corners on a line.
#[derive(Debug, Clone, Copy)]
struct Join {
    x: Vector2<f64>,
    cov: Matrix2<f64>,
    n_inv: Matrix2<f64>,
    g1: Vector2<f64>,
    g2: Vector2<f64>,
}

/// The intersection of two fitted edges and its covariance (module docs).
fn intersect(e1: &FittedEdge, e2: &FittedEdge) -> Option<Join> {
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
    (x.iter().all(|v| v.is_finite()) && cov.iter().all(|v| v.is_finite())).then_some(Join {
        x,
        cov,
        n_inv,
        g1,
        g2,
    })
}

/// An edge's band pixels, one array per quantity (the fit's passes stream through them):
/// for sample `k`, `a[k] = n0 . q`, `b[k] = n0' . q` (`q = c - m`, `n0' = R(90 deg) n0`),
/// `u[k]` its place along the edge in `[-1/2, 1/2]` and `v[k]` its grey value; and the sums
/// of `u` and `u^2`, which the normal equations need at every pass.
#[derive(Debug, Default)]
struct Band {
    a: Vec<f64>,
    b: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    sum_u: f64,
    sum_uu: f64,
}

impl Band {
    fn clear(&mut self) {
        self.a.clear();
        self.b.clear();
        self.u.clear();
        self.v.clear();
        self.sum_u = 0.0;
        self.sum_uu = 0.0;
    }

    fn len(&self) -> usize {
        self.v.len()
    }
}

type Params = SVector<f64, 7>;
type Normal7 = SMatrix<f64, 7, 7>;

/// Fits the edge from `a` to `b`, whose cells are `cell` px deep across it (module docs);
/// `Err(blur)` when the fit fails a check, `blur` the edge's width (one sigma, px) when the
/// check it failed was a blur too wide for the widest band, else 0. `band` is scratch
/// space for the band's pixels.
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
    fast_path: bool,
    band: &mut Band,
) -> Result<FittedEdge, f64> {
    let len = (b - a).norm();
    if !(len.is_finite() && len > 0.0) {
        return Err(0.0);
    }
    let e0 = (b - a) / len;
    let mid = (a + b) / 2.0;
    let mut n0 = Vector2::new(-e0.y, e0.x);
    if n0.dot(&(mid - centroid)) < 0.0 {
        n0 = -n0;
    }
    if !(cell.is_finite() && cell > 0.0) {
        return Err(0.0);
    }
    // A blur too wide for the usual band (motion smears edges across the motion by
    // pixels) is fitted again in a band wide enough for it, up to the cell's own depth.
    let widest = (BAND_CELLS * cell).clamp(BAND_MIN_PX, BAND_BLURRED_MAX_PX);
    let mut half_width = (BAND_CELLS * cell).clamp(BAND_MIN_PX, BAND_MAX_PX);
    loop {
        let edge = EdgeBand {
            mid,
            e0,
            n0,
            len,
            half_width,
            cell,
        };
        match fit_in_band(&edge, img, w, h, reversed_border, fast_path, band).ok_or(0.0)? {
            BandFit::Edge(e) => return Ok(e),
            BandFit::TooBlurred(needed) if half_width < widest => {
                half_width = (needed * BLURRED_BAND_MARGIN)
                    .max(half_width + 1.0)
                    .min(widest);
            }
            BandFit::TooBlurred(needed) => return Err(needed * MAX_BLUR_BAND),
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
    half_width: f64,
    /// The cell's depth across the edge (px).
    cell: f64,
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
    fast_path: bool,
    band: &mut Band,
) -> Option<BandFit> {
    let EdgeBand {
        mid,
        e0,
        n0,
        len,
        half_width,
        ..
    } = *edge;
    let half_run = len / 2.0 - (half_width + 0.5);
    if half_run <= 1.0 {
        return None;
    }
    band_samples(band, mid, e0, n0, len, half_width, half_run, img, w, h);
    if band.len() < MIN_SAMPLES {
        return None;
    }

    // Start: the line as given, a blur of 0.8 px, the four levels by linear least squares.
    let mut x = Params::zeros();
    x[2] = 0.8f64.ln();
    solve_levels(&mut x, band)?;
    // Each pass gives the cost and the normal equations at once: an accepted trial's pass
    // is the next iteration's linearisation, and the last one gives the covariance.
    let mut at = evaluate(&x, band, fast_path);
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let mut damped = at.jtj;
        for k in 0..7 {
            damped[(k, k)] += lambda * at.jtj[(k, k)].max(1e-9);
        }
        let step = damped.cholesky()?.solve(&at.jtr);
        let trial = x + step;
        if step[1].abs() < CONVERGED_RHO_PX && step[0].abs() < CONVERGED_THETA_RAD {
            // Converged: the step is taken without a pass of its own (it moves the line by
            // less than the criterion; the covariance is that of the point before it).
            x = trial;
            break;
        }
        let next = evaluate(&trial, band, fast_path);
        if next.cost.is_finite() && next.cost <= at.cost {
            x = trial;
            at = next;
            lambda = (lambda * 0.3).max(1e-9);
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                break;
            }
        }
    }
    // The loop ends converged, at the iteration limit or stuck in damping; a fit that ends
    // far from a usable edge is caught by the checks below.
    let (theta, rho, s, contrast) = (x[0], x[1], x[2].exp(), x[5]);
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
    // The band must hold the blur's width on both sides.
    let needed = effective_blur(x[2]) / MAX_BLUR_BAND;
    if needed > half_width {
        return Some(BandFit::TooBlurred(needed));
    }
    // Only the (theta, rho) block of (J^T J)^-1 is needed: its two columns. A perfectly
    // sharp edge leaves the blur's column zero (the pixel ramp does not change with it); a
    // ridge far below every other pivot keeps the line's block invertible.
    let mut cov = theta_rho_covariance(&at.jtj, at.cost, band.len())?;
    // The border's finite width biases the step towards the lighter neighbour ring by up
    // to `dr` (a Gaussian blur's bias, `border`); a box smear, which does not reach past
    // its length, biases it less. The line is moved back by half of it and turned by half
    // the bias's change along the edge, and the other half is taken as uncertainty.
    let (rho, theta) = match border_correction(edge, &x, half_run, img, w, h) {
        Some((dr, dtheta)) => {
            let k = BORDER_CORRECTION_SHARE;
            cov[(0, 0)] += (k * dtheta).powi(2);
            cov[(1, 1)] += (k * dr).powi(2);
            (rho - k * dr, theta + k * dtheta)
        }
        None => (rho, theta),
    };
    let normal = rotate(n0, theta);
    Some(BandFit::Edge(FittedEdge {
        normal,
        offset: rho + normal.dot(&mid),
        mid,
        cov,
    }))
}

/// Share of the Gaussian model's border bias that is corrected, and its one-sigma
/// uncertainty: the bias lies between none (a box smear) and all of it (a Gaussian blur).
const BORDER_CORRECTION_SHARE: f64 = 0.5;
/// Rings this many cells off the edge are measured for the border's bias (the middle of
/// the data ring inside, of what lies beyond a one-cell margin outside).
const NEIGHBOUR_RING_CELLS: f64 = 1.5;

/// The shift `dr` (px, along the fitted normal) and turn `dtheta` (rad) that the border's
/// finite width gives the fitted line `x` of `edge` ([`border`]); `None` when the
/// neighbouring rings are too far to matter or cannot be measured.
fn border_correction(
    edge: &EdgeBand,
    x: &Params,
    half_run: f64,
    img: &[u8],
    w: usize,
    h: usize,
) -> Option<(f64, f64)> {
    let (theta, rho) = (x[0], x[1]);
    let profile = border::BorderProfile {
        cell: edge.cell,
        half_width: edge.half_width,
        blur: x[2].exp(),
        border_level: x[3],
        margin_level: x[3] + x[5],
        interior: 0.0,
        exterior: 0.0,
    };
    if profile.negligible() {
        return None;
    }
    let p0 = Vector2::new(-edge.n0.y, edge.n0.x);
    // Mean and slope along the edge (`b`, px) of the level `across` px off the fitted line.
    let ring = |across: f64| -> Option<(f64, f64)> {
        let (mut n, mut sb, mut sbb, mut sv, mut sbv) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let steps = half_run.floor() as i64;
        for k in -steps..=steps {
            let b = k as f64;
            let q = edge.mid + edge.n0 * (rho - theta * b + across) + p0 * b;
            let v = crate::decode::bilinear(img, w, h, q.x, q.y)?;
            n += 1.0;
            sb += b;
            sbb += b * b;
            sv += v;
            sbv += b * v;
        }
        let det = n * sbb - sb * sb;
        (n >= 3.0 && det > 0.0).then(|| ((sbb * sv - sb * sbv) / det, (n * sbv - sb * sv) / det))
    };
    let reach = NEIGHBOUR_RING_CELLS * edge.cell;
    let (inner, inner_slope) = ring(-reach)?;
    let (outer, outer_slope) = ring(reach)?;
    let at = |b: f64| {
        border::BorderProfile {
            interior: inner + inner_slope * b,
            exterior: outer + outer_slope * b,
            ..profile
        }
        .bias()
    };
    let end = half_run.max(1.0);
    let (lo, mid, hi) = (at(-end)?, at(0.0)?, at(end)?);
    // The line's place across at `b` is `rho - theta b`; removing a bias `mid + g b` there
    // moves `rho` by `mid` and `theta` by `g`.
    Some((mid, (hi - lo) / (2.0 * end)))
}

/// The `(theta, rho)` block of `sigma_r^2 (J^T J)^-1` (`sigma_r^2` the residual variance
/// over `n` samples, 7 parameters), through a ridge of [`COVARIANCE_RIDGE`] on the diagonal.
fn theta_rho_covariance(jtj: &Normal7, cost: f64, n: usize) -> Option<Matrix2<f64>> {
    let var = cost / n.saturating_sub(7).max(1) as f64;
    let mut ridged = *jtj;
    for k in 0..7 {
        ridged[(k, k)] += COVARIANCE_RIDGE * jtj[(k, k)].max(1.0);
    }
    let chol = ridged.cholesky()?;
    let unit = |i: usize| Params::from_fn(|k, _| if k == i { 1.0 } else { 0.0 });
    let (c0, c1) = (chol.solve(&unit(0)), chol.solve(&unit(1)));
    Some(Matrix2::new(c0[0], c1[0], c0[1], c1[1]) * var)
}

/// Fills `band` with the pixels whose centres lie within `half_width` of the edge and
/// within `half_run` of its midpoint along it (pixel centres at `+0.5`, the crate's pixel
/// convention).
#[allow(clippy::too_many_arguments)]
fn band_samples(
    band: &mut Band,
    mid: Vector2<f64>,
    e0: Vector2<f64>,
    n0: Vector2<f64>,
    len: f64,
    half_width: f64,
    half_run: f64,
    img: &[u8],
    w: usize,
    h: usize,
) {
    band.clear();
    let corners = [
        mid + e0 * half_run + n0 * half_width,
        mid + e0 * half_run - n0 * half_width,
        mid - e0 * half_run + n0 * half_width,
        mid - e0 * half_run - n0 * half_width,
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
    if w == 0 || h == 0 || x0 > x1 || y0 > y1 {
        return;
    }
    let p0 = Vector2::new(-n0.y, n0.x);
    // The columns of row `y` that can pass `|dir . q| <= limit` (`q = c - mid`), one pixel
    // wider than the exact interval; the test itself decides.
    let columns = |dir: Vector2<f64>, limit: f64, qy: f64| -> (f64, f64) {
        if dir.x.abs() < 1e-12 {
            return if (dir.y * qy).abs() <= limit {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                (f64::INFINITY, f64::NEG_INFINITY)
            };
        }
        let (p, q) = ((-limit - dir.y * qy) / dir.x, (limit - dir.y * qy) / dir.x);
        let (lo, hi) = (p.min(q), p.max(q));
        (lo + mid.x - 1.5, hi + mid.x + 0.5)
    };
    for y in y0..=y1 {
        let qy = y as f64 + 0.5 - mid.y;
        let (a_lo, a_hi) = columns(e0, half_run, qy);
        let (b_lo, b_hi) = columns(n0, half_width, qy);
        let (lo, hi) = (a_lo.max(b_lo).max(x0 as f64), a_hi.min(b_hi).min(x1 as f64));
        if lo > hi {
            continue;
        }
        let row = img.get(y * w..(y + 1) * w).unwrap_or(&[]);
        for x in lo.ceil() as usize..=hi.floor() as usize {
            let q = Vector2::new(x as f64 + 0.5, y as f64 + 0.5) - mid;
            let along = e0.dot(&q);
            let across = n0.dot(&q);
            if along.abs() <= half_run && across.abs() <= half_width {
                if let Some(&value) = row.get(x) {
                    band.a.push(across);
                    band.b.push(p0.dot(&q));
                    let u = along / len;
                    band.u.push(u);
                    band.v.push(f64::from(value));
                    band.sum_u += u;
                    band.sum_uu += u * u;
                }
            }
        }
    }
}

fn rotate(n0: Vector2<f64>, theta: f64) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c * n0.x - s * n0.y, s * n0.x + c * n0.y)
}

/// The cost `sum r^2` and the normal equations `J^T J`, `J^T r` at one parameter vector.
struct Pass {
    cost: f64,
    jtj: Normal7,
    jtr: Params,
}

/// Samples a pass works on at once, each into sums of its own (lane `k % LANES` takes
/// sample `k`), added lane after lane at the end: a fixed order in every build.
const LANES: usize = 4;
/// The sums of one pass: 28 of the upper triangle of `J^T J`, 7 of `J^T r`, the cost.
const SUMS: usize = 36;
/// One value per lane.
type Lanes = [f64; LANES];

/// The parameters of a pass as its per-sample arithmetic uses them.
#[derive(Clone, Copy)]
struct Coeffs {
    cos: f64,
    sin: f64,
    rho: f64,
    s: f64,
    inv_s: f64,
    levels: [f64; 4],
}

/// One pass over the band (module docs; see [`accumulate`]): in the x86-64-v3 build where
/// the CPU has it and `fast_path` allows ([`tagnav_core::simd`]), the same arithmetic in
/// the same order, so the same fit bit for bit.
fn evaluate(x: &Params, band: &Band, fast_path: bool) -> Pass {
    let (sin, cos) = x[0].sin_cos();
    let s = model_blur(x[2]);
    let c = Coeffs {
        cos,
        sin,
        rho: x[1],
        s,
        inv_s: 1.0 / s,
        levels: [x[3], x[4], x[5], x[6]],
    };
    #[cfg(target_arch = "x86_64")]
    if fast_path && tagnav_core::simd::has_x86_64_v3() {
        // SAFETY: the CPU has the x86-64-v3 features `sums_v3` is compiled for (checked
        // above).
        #[allow(unsafe_code)]
        let acc = unsafe { sums_v3(&c, band) };
        return to_pass(&acc, band);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = fast_path;
    to_pass(&sums(&c, band), band)
}

tagnav_core::x86_64_v3! {
    /// [`sums`] compiled for x86-64-v3.
    unsafe fn sums_v3(c: &Coeffs, band: &Band) -> [Lanes; SUMS] {
        sums(c, band)
    }
}

/// The per-lane sums of one pass (inlined into both builds).
#[inline(always)]
fn sums(c: &Coeffs, band: &Band) -> [Lanes; SUMS] {
    let mut acc = [[0.0f64; LANES]; SUMS];
    let n = band.len();
    let (a, b, u, v) = (&band.a[..n], &band.b[..n], &band.u[..n], &band.v[..n]);
    let whole = n - n % LANES;
    let chunk = |s: &[f64], k: usize, used: usize| -> Lanes {
        // Lanes past the band's end repeat its first sample; `used` keeps them out.
        let mut out = [0.0; LANES];
        for (l, o) in out.iter_mut().enumerate() {
            *o = if l < used { s[k + l] } else { s[0] };
        }
        out
    };
    for k in (0..whole).step_by(LANES) {
        let at = |s: &[f64]| chunk(s, k, LANES);
        accumulate(&mut acc, LANES, c, &at(a), &at(b), &at(u), &at(v));
    }
    if whole < n {
        let used = n - whole;
        let at = |s: &[f64]| chunk(s, whole, used);
        accumulate(&mut acc, used, c, &at(a), &at(b), &at(u), &at(v));
    }
    acc
}

/// Adds `used` samples (lanes of `a = n0 . q`, `b = n0' . q`, place `u`, value `v`), one to
/// each lane of the sums: the model (module docs), its residual and its derivatives by the
/// seven parameters,
///
/// ```text
/// d = cos(theta) a + sin(theta) b - rho,   z+- = (d +- 1/2) / s,   step = B + B_u u
/// C = (d + 1/2) Phi(z+) + s phi(z+) - (d - 1/2) Phi(z-) - s phi(z-)      ([`pixel_step`])
/// dI/dtheta = step (Phi(z+) - Phi(z-)) (cos(theta) b - sin(theta) a),   dI/drho = -step (Phi(z+) - Phi(z-))
/// dI/d ln s = step s (phi(z+) - phi(z-)),   dI/d(A, A_u, B, B_u) = (1, u, C, u C)
/// ```
#[inline(always)]
// Indexed lanes (one loop per step) are what the compiler turns into vector arithmetic.
#[allow(clippy::needless_range_loop)]
fn accumulate(
    acc: &mut [Lanes; SUMS],
    used: usize,
    c: &Coeffs,
    a: &Lanes,
    b: &Lanes,
    u: &Lanes,
    v: &Lanes,
) {
    let [la, lau, lb, lbu] = c.levels;
    let mut g = [[0.0f64; LANES]; 7];
    let mut r = [0.0f64; LANES];
    for l in 0..LANES {
        let d = c.cos * a[l] + c.sin * b[l] - c.rho;
        let (cover, dcover_dd, dcover_dlns) = pixel_step(d, c.s, c.inv_s);
        let step = lb + lbu * u[l];
        r[l] = v[l] - (la + lau * u[l] + step * cover);
        let dd = step * dcover_dd;
        g[0][l] = dd * (c.cos * b[l] - c.sin * a[l]);
        g[1][l] = -dd;
        g[2][l] = step * dcover_dlns;
        g[3][l] = 1.0;
        g[4][l] = u[l];
        g[5][l] = cover;
        g[6][l] = u[l] * cover;
    }
    let mut i = 0;
    for row in 0..7 {
        for l in 0..used {
            acc[28 + row][l] += g[row][l] * r[l];
        }
        for col in row..7 {
            // (1, 1), (1, u), (u, u) do not change with the parameters ([`Band`] holds
            // them), and (1, u Phi) is (u, Phi).
            if !matches!((row, col), (3, 3) | (3, 4) | (4, 4) | (3, 6)) {
                for l in 0..used {
                    acc[i][l] += g[row][l] * g[col][l];
                }
            }
            i += 1;
        }
    }
    for l in 0..used {
        acc[35][l] += r[l] * r[l];
    }
}

/// The pass from its per-lane sums, added lane after lane, and the band's constant sums.
fn to_pass(acc: &[Lanes; SUMS], band: &Band) -> Pass {
    let total = |k: usize| acc[k].iter().fold(0.0, |s, x| s + x);
    let mut jtj = Normal7::zeros();
    let mut i = 0;
    for row in 0..7 {
        for col in row..7 {
            let m = match (row, col) {
                (3, 3) => band.len() as f64,
                (3, 4) => band.sum_u,
                (4, 4) => band.sum_uu,
                // (1, u Phi) is (u, Phi), the next sum.
                (3, 6) => total(23),
                _ => total(i),
            };
            jtj[(row, col)] = m;
            jtj[(col, row)] = m;
            i += 1;
        }
    }
    Pass {
        cost: total(35),
        jtj,
        jtr: Params::from_fn(|k, _| total(28 + k)),
    }
}

/// Sets the four linear parameters `(A, A_u, B, B_u)` to their least-squares values for the
/// line and blur in `x`.
fn solve_levels(x: &mut Params, band: &Band) -> Option<()> {
    let (sin, cos) = x[0].sin_cos();
    let s = model_blur(x[2]);
    let inv_s = 1.0 / s;
    let mut ata = SMatrix::<f64, 4, 4>::zeros();
    let mut atb = SVector::<f64, 4>::zeros();
    for k in 0..band.len() {
        let (a, b, u) = (band.a[k], band.b[k], band.u[k]);
        let (cover, ..) = pixel_step(cos * a + sin * b - x[1], s, inv_s);
        let row = SVector::<f64, 4>::new(1.0, u, cover, u * cover);
        ata += row * row.transpose();
        atb += row * band.v[k];
    }
    let levels = ata.cholesky()?.solve(&atb);
    for k in 0..4 {
        x[3 + k] = levels[k];
    }
    Some(())
}

/// The width (one sigma, px) an edge of optics blur `exp(ln_s)` shows across it, the
/// pixel's own area included: `sqrt(s^2 + PIXEL_AREA_VARIANCE)`.
fn effective_blur(ln_s: f64) -> f64 {
    ((2.0 * ln_s).exp() + PIXEL_AREA_VARIANCE).sqrt()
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
///
/// `inv_s` is `1 / s`, computed once per pass. Inlined into the pass's lanes.
#[inline(always)]
fn pixel_step(d: f64, s: f64, inv_s: f64) -> (f64, f64, f64) {
    let (cp, pp) = normal_cdf_pdf((d + 0.5) * inv_s);
    let (cm, pm) = normal_cdf_pdf((d - 0.5) * inv_s);
    let cover = (d + 0.5) * cp + s * pp - ((d - 0.5) * cm + s * pm);
    (cover, cp - cm, s * (pp - pm))
}

/// `e^(-y)` for `y >= 0` (inputs past 700 give `e^(-700)`, a density of zero to a grey
/// level), with no call and no branch so that a pass's lanes run side by side:
/// `n` the nearest integer to `-y / ln 2`, `r = -y - n ln 2` (`|r| <= ln 2 / 2`),
/// `e^(-y) = 2^n e^r`, `e^r` by its Taylor series to `r^8` (relative error below 3e-10),
/// `2^n` written into the exponent bits. `ln 2` is split into a part with trailing zero
/// bits and the rest (Cody and Waite's range reduction; the split is fdlibm's `e_exp.c`
/// `ln2HI`/`ln2LO`), so that `n ln 2` is exact.
#[inline(always)]
fn exp_neg(y: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5 * 2^52: adding it rounds to an integer held in the low mantissa bits.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    // 1 / k! for k = 0..=8.
    const TAYLOR: [f64; 9] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5_040.0,
        1.0 / 40_320.0,
    ];
    let y = y.min(700.0);
    let shifted = -y * std::f64::consts::LOG2_E + ROUND;
    let n = shifted - ROUND;
    let r = (-y - n * LN2_HI) - n * LN2_LO;
    let mut p = TAYLOR[8];
    for k in (0..8).rev() {
        p = p * r + TAYLOR[k];
    }
    // `shifted`'s low bits hold `2^51 + n`: its low 12 bits plus 1023 are `n + 1023`, the
    // biased exponent of `2^n`.
    p * f64::from_bits(shifted.to_bits().wrapping_add(1023) << 52)
}

/// `1 / sqrt(2 pi)`, the standard normal density at 0.
const FRAC_1_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// The standard normal CDF `Phi(z)` and density `phi(z)` from one exponential: `erfc` by
/// Abramowitz and Stegun 7.1.26, `erfc(x) = t (a1 + t (a2 + t (a3 + t (a4 + t a5)))) e^(-x^2)`,
/// `t = 1 / (1 + p x)` for `x >= 0` (absolute error below 1.5e-7, so below 1e-7 in `Phi`,
/// far below a grey level), whose `e^(-x^2)` at `x = |z| / sqrt 2` is `sqrt(2 pi) phi(z)`.
#[inline(always)]
fn normal_cdf_pdf(z: f64) -> (f64, f64) {
    // Abramowitz & Stegun, Handbook of Mathematical Functions, 7.1.26.
    const P: f64 = 0.327_591_1;
    const A: [f64; 5] = [
        0.254_829_592,
        -0.284_496_736,
        1.421_413_741,
        -1.453_152_027,
        1.061_405_429,
    ];
    let x = z.abs() * std::f64::consts::FRAC_1_SQRT_2;
    let t = 1.0 / (1.0 + P * x);
    let e = exp_neg(0.5 * z * z);
    let tail = 0.5 * t * (A[0] + t * (A[1] + t * (A[2] + t * (A[3] + t * A[4])))) * e;
    let cdf = if z > 0.0 { 1.0 - tail } else { tail };
    (cdf, e * FRAC_1_SQRT_2PI)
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
        let r = refine_corners(&start, &img, 80, 80, 8, false, true).expect("the fit converges");
        for (got, want) in r.corners.iter().zip(&truth) {
            let err = ((got[0] - want[0]).powi(2) + (got[1] - want[1]).powi(2)).sqrt();
            assert!(err < 0.03, "corner {got:?} vs {want:?}: {err:.4} px");
        }
        for cov in &r.covariance {
            assert!(cov[0][0] > 0.0 && cov[1][1] > 0.0);
            assert!(cov[0][0] * cov[1][1] > cov[0][1] * cov[1][0]);
        }
    }

    #[test]
    fn neighbouring_corners_share_their_edge_error_as_predicted() {
        // 400 noisy copies (3 grey levels) of a turned 30 px square: the errors of corners
        // 0 and 1 across their shared edge 0 correlate as `cross_covariance[0]` says, and
        // their spread is the fit's.
        let (base, truth) = square_image(64, 64, 30.0, 32.3, 31.7, 0.3);
        let start = truth.map(|c| [c[0] + 0.2, c[1] - 0.15]);
        let mut rng = tagnav_core::Rng::new(5);
        let (e0, e1) = (
            Vector2::new(truth[0][0], truth[0][1]),
            Vector2::new(truth[1][0], truth[1][1]),
        );
        let along = (e1 - e0).normalize();
        let n = Vector2::new(-along.y, along.x);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut predicted = (0.0, 0.0, 0.0);
        for _ in 0..400 {
            let img: Vec<u8> = base
                .iter()
                .map(|&v| {
                    (f64::from(v) + rng.gaussian(0.0, 3.0))
                        .round()
                        .clamp(0.0, 255.0) as u8
                })
                .collect();
            let r =
                refine_corners(&start, &img, 64, 64, 8, false, true).expect("the fit converges");
            let d = |k: usize| {
                Vector2::new(r.corners[k][0] - truth[k][0], r.corners[k][1] - truth[k][1])
            };
            a.push(n.dot(&d(0)));
            b.push(n.dot(&d(1)));
            let m = |c: [[f64; 2]; 2]| Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1]);
            predicted.0 += (n.transpose() * m(r.covariance[0]) * n)[(0, 0)] / 400.0;
            predicted.1 += (n.transpose() * m(r.covariance[1]) * n)[(0, 0)] / 400.0;
            predicted.2 += (n.transpose() * m(r.cross_covariance[0]) * n)[(0, 0)] / 400.0;
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (ma, mb) = (mean(&a), mean(&b));
        let cov = |x: &[f64], mx: f64, y: &[f64], my: f64| {
            x.iter()
                .zip(y)
                .map(|(p, q)| (p - mx) * (q - my))
                .sum::<f64>()
                / (x.len() - 1) as f64
        };
        let (va, vb, cab) = (
            cov(&a, ma, &a, ma),
            cov(&b, mb, &b, mb),
            cov(&a, ma, &b, mb),
        );
        let corr = cab / (va * vb).sqrt();
        let corr_predicted = predicted.2 / (predicted.0 * predicted.1).sqrt();
        println!(
            "across edge 0: corr {corr:.3}, predicted {corr_predicted:.3}; var {va:.2e} / {:.2e}",
            predicted.0
        );
        assert!(corr_predicted.abs() > 0.3, "{corr_predicted}");
        assert!(
            (corr - corr_predicted).abs() < 0.15,
            "{corr} vs {corr_predicted}"
        );
        assert!(
            va / predicted.0 > 0.5 && va / predicted.0 < 2.0,
            "{va} vs {}",
            predicted.0
        );
    }

    #[test]
    fn both_builds_give_the_same_fit_bit_for_bit() {
        // A side of 37.3 px puts a partial chunk of lanes at the end of some edges.
        let (img, truth) = square_image(80, 80, 37.3, 40.3, 39.7, 0.45);
        let start = truth.map(|c| [c[0] - 0.2, c[1] + 0.3]);
        let fast = refine_corners(&start, &img, 80, 80, 8, false, true).expect("fits");
        let portable = refine_corners(&start, &img, 80, 80, 8, false, false).expect("fits");
        // `Debug` prints every float in its shortest round-trip form: equal strings are
        // equal bits.
        assert_eq!(format!("{fast:?}"), format!("{portable:?}"));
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

    /// A tag's border alone: a dark ring one cell (`side / 8`) wide around a light interior
    /// (the worst case: white data bits all along it) on a light background, turned by
    /// `angle`, smeared along x by `smear` px (8x8 supersampling, 12 smear taps). Returns
    /// the image and the ring's outer corners.
    fn ring_image(
        w: usize,
        side: f64,
        (cx, cy): (f64, f64),
        angle: f64,
        smear: f64,
    ) -> (Vec<u8>, [[f64; 2]; 4]) {
        let (s, c) = angle.sin_cos();
        let (hs, hi) = (side / 2.0, side / 2.0 - side / 8.0);
        let corner = |dx: f64, dy: f64| [cx + c * dx - s * dy, cy + s * dx + c * dy];
        let corners = [
            corner(-hs, -hs),
            corner(hs, -hs),
            corner(hs, hs),
            corner(-hs, hs),
        ];
        let (n, taps) = (8, 12);
        let mut img = vec![0u8; w * w];
        for y in 0..w {
            for x in 0..w {
                let mut dark = 0usize;
                for k in 0..taps {
                    let shift = ((k as f64 + 0.5) / taps as f64 - 0.5) * smear;
                    for j in 0..n {
                        for i in 0..n {
                            let px = x as f64 + (i as f64 + 0.5) / n as f64 - cx + shift;
                            let py = y as f64 + (j as f64 + 0.5) / n as f64 - cy;
                            let (u, v) = ((c * px + s * py).abs(), (-s * px + c * py).abs());
                            dark += usize::from(u.max(v) < hs && u.max(v) >= hi);
                        }
                    }
                }
                let share = dark as f64 / (n * n * taps) as f64;
                img[y * w + x] = (220.0 - 190.0 * share).round() as u8;
            }
        }
        (img, corners)
    }

    #[test]
    fn white_bits_next_to_a_smeared_border_do_not_pull_its_corners_out() {
        // A 20 px tag (2.5 px cells) turned by 0.5 rad and smeared by 2 px, white all along
        // the inside of its border: the worst case for the border's correction, which
        // assumes a Gaussian blur, while a box smear does not reach the light ring. Half of
        // the Gaussian model's bias keeps the corners within 0.05 px (all of it: 0.06).
        let (img, truth) = ring_image(48, 20.0, (24.2, 23.7), 0.5, 2.0);
        let start = truth.map(|c| [c[0] + 0.2, c[1] - 0.15]);
        let r = refine_corners(&start, &img, 48, 48, 8, false, true).expect("the fit converges");
        let error = r
            .corners
            .iter()
            .zip(&truth)
            .map(|(g, t)| ((g[0] - t[0]).powi(2) + (g[1] - t[1]).powi(2)).sqrt())
            .fold(0.0, f64::max);
        assert!(error < 0.05, "worst corner error {error} px");
    }

    /// The largest distance of the corners refined on an upright square (`w` x `w` image,
    /// see `upright_square_image`) from the true ones (px), started a third of a pixel off
    /// as the line fit leaves corners.
    fn upright_fit_error(w: usize, side: f64, centre: (f64, f64), smear: f64) -> f64 {
        let (img, truth) = upright_square_image(w, w, side, centre, smear);
        let start = truth.map(|c| [c[0] + 0.3, c[1] - 0.25]);
        let r = refine_corners(&start, &img, w, w, 8, false, true).expect("the fit converges");
        r.corners
            .iter()
            .zip(&truth)
            .map(|(g, t)| ((g[0] - t[0]).powi(2) + (g[1] - t[1]).powi(2)).sqrt())
            .fold(0.0, f64::max)
    }

    #[test]
    fn an_edge_too_blurred_to_fit_is_as_uncertain_as_its_blur_is_wide() {
        // A 30 px tag turned by 0.5 rad and smeared by 5 px along x: its edges are blurred
        // past the widest band (0.6 cell, 2.3 px) and keep the line they started on; their
        // corners' uncertainty then follows the blur instead of the 0.15 px of a sharp
        // unfitted edge, and covers the corners' error.
        let (img, truth) = ring_image(64, 30.0, (32.2, 31.7), 0.5, 5.0);
        let start = truth.map(|c| [c[0] + 0.2, c[1] - 0.15]);
        let r = refine_corners(&start, &img, 64, 64, 8, false, true).expect("some edge fits");
        for (k, (got, want)) in r.corners.iter().zip(&truth).enumerate() {
            let c = r.covariance[k];
            let sd = (c[0][0] + c[1][1]).sqrt();
            let err = ((got[0] - want[0]).powi(2) + (got[1] - want[1]).powi(2)).sqrt();
            println!("corner {k}: error {err:.3} px, sigma {sd:.3} px");
            assert!(sd > 0.3, "corner {k}: sigma {sd}");
            assert!(err < 3.0 * sd, "corner {k}: error {err} against sigma {sd}");
        }
    }

    #[test]
    fn fits_a_sharp_square_upright_on_the_pixel_grid() {
        // An upright sharp square (a tag seen face-on by a still camera): its edges are
        // pixel-wide ramps, which a blurred step cannot fit; the pixel's own width can.
        let err = upright_fit_error(80, 40.0, (40.3, 39.7), 0.0);
        assert!(err < 0.02, "worst corner error {err:.4} px");
    }

    #[test]
    fn fits_a_square_smeared_by_motion_in_a_wider_band() {
        // Smeared by 5 px along x: the vertical edges' blur is too wide for the usual 3 px
        // band, and the fit takes a wider one instead of keeping the start's lines.
        let err = upright_fit_error(100, 60.0, (50.3, 49.6), 5.0);
        assert!(err < 0.05, "worst corner error {err:.4} px");
    }

    #[test]
    fn refuses_the_wrong_polarity() {
        let (img, truth) = square_image(80, 80, 40.0, 40.0, 40.0, 0.2);
        // A dark square is a normal border; asking for a reversed one (light inside) fails.
        assert!(refine_corners(&truth, &img, 80, 80, 8, true, true).is_none());
    }

    #[test]
    fn a_flat_image_gives_no_corners() {
        let img = vec![128u8; 80 * 80];
        let quad = [[20.0, 20.0], [60.0, 20.0], [60.0, 60.0], [20.0, 60.0]];
        assert!(refine_corners(&quad, &img, 80, 80, 8, false, true).is_none());
    }

    #[test]
    fn exp_neg_matches_the_library_exponential() {
        for k in 0..=7000 {
            let y = k as f64 * 0.1;
            let (got, want) = (exp_neg(y), (-y).exp());
            assert!(
                ((got - want) / want).abs() < 1e-9,
                "e^-{y}: {got:e} vs {want:e}"
            );
        }
        assert_eq!(exp_neg(1e6), exp_neg(700.0));
    }

    #[test]
    fn normal_cdf_and_pdf_match_known_values() {
        // Phi and phi at z = 0, 1, -2, 3.5 (tables of the standard normal distribution).
        let known = [
            (0.0, 0.5, 0.398_942_280),
            (1.0, 0.841_344_746, 0.241_970_725),
            (-2.0, 0.022_750_132, 0.053_990_967),
            (3.5, 0.999_767_371, 0.000_872_683),
        ];
        for (z, cdf, pdf) in known {
            let (c, p) = normal_cdf_pdf(z);
            assert!((c - cdf).abs() < 1e-7, "Phi({z}) = {c}, want {cdf}");
            assert!((p - pdf).abs() < 1e-9, "phi({z}) = {p}, want {pdf}");
        }
    }
}
