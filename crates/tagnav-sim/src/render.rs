//! The camera renderer: per-pixel ray casting of the room's planes.
//!
//! ## Geometry
//! The ray of pixel `(u, v)` is `D = R (x_n, y_n, 1)` from the camera centre `c`, with
//! `(x_n, y_n)` the undistorted normalized coordinates of `(u, v)` (a table at pixel
//! corners, interpolated bilinearly, so lens distortion is rendered exactly at the table
//! points). Surfaces: the floor `z = 0`, the vertical faces of walls and obstacles (a 2D ray
//! cast of the ray's horizontal part, then `z = c_z + t D_z` must lie within the face's
//! height), and the tags (planar squares in front of their face). For a level camera
//! without distortion every pixel of an image column shares the horizontal part of its
//! ray, so the 2D cast, the distance along each face met and its grazing angle are
//! computed once per column, and only `D_z` varies with the row. For an undistorted camera
//! a tag's plane is reached through a homography from the pixel (`TagHomography`), and
//! a tag can be hit only inside its projected box (clipped at the near plane).
//!
//! ## Anti-aliasing
//! Tags are box-filtered analytically: the pixel's footprint on the tag plane (from the
//! rays through the neighbouring pixels) is taken as a box in cell units, and the bitmap is
//! integrated over it exactly through its summed-area table (the integral of a
//! piecewise-constant cell image is bilinear inside each cell). The box is symmetric about
//! the pixel's centre ray, so a straight edge's 50 % level falls exactly on the edge: the
//! corners sit where the camera model projects them. Where the surface under a pixel
//! changes (silhouettes, the floor line, a tag's outline), the pixel is supersampled on an
//! `n x n` grid, unless the grid's samples all meet the centre's surface (the change is in
//! the neighbour: its centre sample stands, as inside any surface). Floor grout lines and
//! wall seams are box-filtered the same way in 1D; texture noise fades with the footprint.
//!
//! ## Half-rate shading
//! Walls and floor are baked radiance maps sampled bilinearly, mostly magnified (a texel
//! covers a few pixels), so the texture between two pixels two apart is close to their
//! mean. With `CameraSensor::half_rate_shading` a level camera shades the even columns of a
//! row and gives an odd pixel `(r_{i-1} + r_{i+1}) / 2` when both neighbours show the same
//! wall, floor or background, no tag box covers it, `|r_{i-1} - r_{i+1}| < 6` gray levels
//! (a step between them is shaded: an interpolated pixel is off by at most half a step) and
//! `|r_{i-3} - r_{i-1} - r_{i+1} + r_{i+3}| < 2` (a thin line between them shows in the
//! second difference); every other row of walls and background is then filled the same
//! way from the rows above and below (not the floor, whose grout lines at a grazing angle
//! are thinner than two rows), and what is left of such a row's odd columns along the row
//! as before. A tag pixel between two exact samples (along the row, or down the column in
//! the second rows) takes their value when both are bit for bit one whole cell's colour,
//! the tag's projected cells are at least `TAG_FILL_MIN_CELL_PX` wide (a cell of the other
//! colour would have to fit under one pixel between them) and no other tag's box spans the
//! column. Everything else is shaded exactly. (What half-rate shading cannot see is a
//! surface narrower than about two pixels standing between two samples of another: the
//! worlds' obstacles are centimetres wide, many pixels at the laser's range.)
//!
//! ## Light and sensor
//! Radiance is `albedo * irradiance` (ambient plus lamps, see `World::light`), scaled by
//! `exposure * gain / nominal exposure` to `0..255`. Auto-exposure ([`ExposureState`])
//! steers the next frame's exposure and gain toward a target mean level: darker views get
//! longer exposures (more blur), then more gain (more noise). Noise: Gaussian with variance
//! `read^2 gain^2 + shot * level * gain` (read noise plus shot noise), seeded per row.
//!
//! ## Motion blur
//! The sharp image is rendered at the mid-exposure pose. Each pixel's hit point is
//! projected with the start and end poses of the exposure; the difference is the pixel's
//! streak `m`, and the blurred value is the mean of the sharp image along
//! `p + s m, s in [-1/2, 1/2]`, taken exactly for the image whose pixels are constant
//! squares: the segment is cut where it crosses rows, and each piece is integrated along
//! its row through the row's prefix sums (cost grows with the rows crossed, not the length).

use crate::config::CameraSensor;
use crate::geom::ray_segment;
use crate::world::{printed_width, Face, Light};
use crate::{SimError, World};
use nalgebra::{Matrix3, Point2, Point3, Vector2, Vector3};
use rayon::prelude::*;
use std::sync::Mutex;
use tagnav_core::{CameraModel, GrayImage, MappedTag, Se3};

/// Albedo of a tag's white cells (matte paper).
pub const TAG_WHITE: f64 = 0.85;
/// Albedo of a tag's black cells (laser toner).
pub const TAG_BLACK: f64 = 0.06;
/// Floor tile edge (m).
const TILE: f64 = 0.30;
/// Floor grout line width (m).
const GROUT: f64 = 0.008;
/// Wall panel width (m) and seam width (m).
const PANEL: f64 = 1.2;
const SEAM: f64 = 0.006;
/// Skirting board height (m).
const SKIRTING: f64 = 0.05;
/// The streak is computed once per this many pixels of a row (it varies slowly: rotation
/// dominates, translation enters only through the depth), or per half as many when it is
/// longer than [`LONG_BLOCK_MAX_STREAK`]. The streak stays centred on its pixel, so sharing
/// it changes the blur's width a little and not where an edge's 50 % level falls. Each
/// block's setup costs about 300 instructions (16 px blocks everywhere: 8 M per frame).
/// Against 32 px blocks (16 px for long streaks), 64 px change 0.7 % of the pixels of a
/// 3 s small-arena circle (95 % of them by one gray level, the read noise alone being 1.5;
/// at most by 6) and 0.002 % of a 3 s large-arena tour's (by one), and save 1.4 M
/// instructions per frame.
const MOTION_BLOCK: usize = 64;
/// Longest streak (px) whose block spans all of [`MOTION_BLOCK`] (the circle drives' are
/// 4-7 px; camera shake's are longer and keep 32 px blocks).
const LONG_BLOCK_MAX_STREAK: f64 = 8.0;
/// Half-rate shading interpolates a pixel only where its two exact neighbours (two pixels
/// apart) differ by less than this (gray levels before noise; the read noise alone is
/// 1.5): a step in the texture between them (a tile's edge, the skirting board) is shaded
/// exactly, and an interpolated pixel is off by at most half of it.
const HALF_RATE_MAX_STEP: f32 = 6.0;
/// ... and where the second difference of the exact samples across the gap is below this:
/// a thin seam or grout line between them is shaded exactly.
const HALF_RATE_MAX_CURVATURE: f32 = 2.0;
/// Half-rate shading copies a tag pixel from its two exact neighbours (two pixels apart)
/// when both show the same whole cell colour and the tag's projected edges have at least
/// this many pixels per cell: a cell of the other colour between them would have to be
/// under a pixel wide, and foreshortening across a tag stays far below this factor of 3.
const TAG_FILL_MIN_CELL_PX: f64 = 3.0;
/// Most tag boxes one row keeps apart in [`RowSpans`].
const MAX_ROW_SPANS: usize = 16;
/// Placeholder id of a pixel that half-rate shading fills in a second sweep (no surface
/// has it: faces are `2..1000`, tags `1000..`, and no world has 64,000 tags).
const PENDING: u16 = u16::MAX;
/// Placeholder id of a second-row pixel that the vectorized first sweep leaves to the full
/// test (no surface has it, as for [`PENDING`]).
const UNDECIDED: u16 = u16::MAX - 1;
/// Entries of the noise table (a power of two).
const NOISE_TABLE: usize = 1 << 16;
/// Most faces one ray keeps hits of.
const MAX_HITS: usize = 8;

/// Auto-exposure state: the product of exposure time and gain relative to nominal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExposureState {
    level: f64,
    nominal: f64,
    max_exposure: f64,
}

impl ExposureState {
    /// Nominal exposure, unit gain.
    pub fn new(sensor: &CameraSensor) -> Self {
        Self {
            level: 1.0,
            nominal: sensor.exposure,
            max_exposure: sensor.max_exposure,
        }
    }
    /// Exposure time (s).
    pub fn exposure(&self) -> f64 {
        (self.nominal * self.level).min(self.max_exposure)
    }
    /// Analog gain (above 1 once the exposure is at its longest).
    pub fn gain(&self) -> f64 {
        self.nominal * self.level / self.exposure()
    }
    /// Moves toward the target level given the last frame's mean (half the log error per
    /// frame, as a damped auto-exposure loop).
    pub fn update(&mut self, mean: f64, sensor: &CameraSensor) {
        if mean.is_finite() && mean > 1.0 {
            self.level = (self.level * (sensor.target_level / mean).powf(0.5)).clamp(0.05, 20.0);
        }
    }
}

/// Floor texel (m) of the baked floor radiance.
const FLOOR_TEXEL: f64 = 0.01;
/// Wall texel (m) of the baked wall radiance.
const WALL_TEXEL: f64 = 0.005;
/// Texel (rad of azimuth, and of elevation slope) of the baked background: 1/32 of its
/// value noise's lattice (1/3), where bilinear interpolation of the smoothstep
/// interpolant is off by at most `(1/32)^2 / 8 * 6 * 0.08` = 6e-5 of radiance.
const SKY_TEXEL: f64 = 1.0 / 96.0;
/// Largest elevation slope (`D_z / |D_xy|`) of the baked background (about 56 deg).
const SKY_SLOPE_MAX: f64 = 1.5;

/// A baked radiance map (albedo times irradiance) with box-filtered mip levels.
struct Texture {
    /// Every level in one buffer, each padded with a copy of its last column and row so
    /// that a bilinear sample's four texels need no clamping.
    padded: Vec<f32>,
    /// Per level (level `k` has texels `2^k` times larger than level 0, the last is 1 x 1):
    /// start in `padded`, padded row length, texels per metre, `width - 1`, `height - 1`.
    consts: Vec<(usize, u32, f64, f64, f64)>,
    inv_texel: f64,
}

impl Texture {
    /// Bakes `f(x, y, texel)` over `[0, w*texel] x [0, h*texel]`.
    fn bake(w: usize, h: usize, texel: f64, f: impl Fn(f64, f64, f64) -> f64) -> Texture {
        let (w, h) = (w.max(1), h.max(1));
        let mut base = vec![0.0f32; w * h];
        for j in 0..h {
            for i in 0..w {
                base[j * w + i] =
                    f((i as f64 + 0.5) * texel, (j as f64 + 0.5) * texel, texel) as f32;
            }
        }
        let mut levels = vec![(w, h, base)];
        while let Some((pw, ph, prev)) = levels.last() {
            if *pw == 1 && *ph == 1 {
                break;
            }
            let (nw, nh) = (pw.div_ceil(2), ph.div_ceil(2));
            let mut next = vec![0.0f32; nw * nh];
            for j in 0..nh {
                for i in 0..nw {
                    let mut acc = 0.0;
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let (x, y) = ((2 * i + dx).min(pw - 1), (2 * j + dy).min(ph - 1));
                        acc += prev[y * pw + x];
                    }
                    next[j * nw + i] = 0.25 * acc;
                }
            }
            levels.push((nw, nh, next));
        }
        let inv_texel = 1.0 / texel;
        let mut padded = Vec::new();
        let mut consts = Vec::new();
        for (k, (w, h, t)) in levels.iter().enumerate() {
            consts.push((
                padded.len(),
                // (A row of 2^32 texels would be 16 GB; such a texture cannot be baked.)
                u32::try_from(w + 1).unwrap_or(u32::MAX),
                inv_texel / (1u64 << k) as f64,
                (w - 1) as f64,
                (h - 1) as f64,
            ));
            for j in 0..=*h {
                let row = &t[j.min(h - 1) * w..(j.min(h - 1) + 1) * w];
                padded.extend_from_slice(row);
                padded.push(row[w - 1]);
            }
        }
        Texture {
            padded,
            consts,
            inv_texel,
        }
    }
    /// Bilinear sample at `(x, y)` (m) on the mip level matching a footprint `foot` (m).
    #[inline(always)]
    fn sample(&self, x: f64, y: f64, foot: f64) -> f64 {
        let ratio = foot * self.inv_texel;
        let level = if ratio <= 1.0 {
            0
        } else {
            // floor(log2(ratio)) from the exponent bits (at least 1023 here, a NaN's 2047).
            let e = ((ratio.to_bits() >> 52) & 0x7ff) as usize;
            e.saturating_sub(1023)
                .min(self.consts.len().saturating_sub(1))
        };
        let Some(&(start, pw, scale, wm, hm)) = self.consts.get(level) else {
            return 0.0;
        };
        // Clamped to `[0, wm]`: written as comparisons (one `maxsd` and one `minsd` each,
        // where `f64::max` and `min` add NaN handling), a NaN coordinate becomes 0, never
        // an index out of range.
        let clamp = |v: f64, hi: f64| {
            let v = if v > 0.0 { v } else { 0.0 };
            if v < hi {
                v
            } else {
                hi
            }
        };
        let fx = clamp(x * scale - 0.5, wm);
        let fy = clamp(y * scale - 0.5, hm);
        let ((x0, x0f), (y0, y0f)) = (floor_small(fx), floor_small(fy));
        let (ax, ay) = ((fx - x0f) as f32, (fy - y0f) as f32);
        // The padding makes `x0 + 1` and `y0 + 1` the clamped neighbours; one bounds test
        // for the four texels.
        // (`y0` and `pw` are 32-bit: their product is one 32 x 32 -> 64 bit multiply.)
        let k = start + (y0 as u64 * pw as u64) as usize + x0;
        let pw = pw as usize;
        let quad = &self.padded[k..k + pw + 2];
        let (t00, t10) = (quad[0], quad[1]);
        let (t01, t11) = (quad[pw], quad[pw + 1]);
        let a = t00 + (t10 - t00) * ax;
        let b = t01 + (t11 - t01) * ax;
        (a + (b - a) * ay) as f64
    }
}

/// A tag prepared for rendering.
struct RTag {
    tag_from_map_r: Matrix3<f64>,
    tag_from_map_t: Vector3<f64>,
    /// Plane normal (map) and a point on it.
    normal: Vector3<f64>,
    origin: Point3<f64>,
    /// Half the printed width (m).
    half: f64,
    /// Cell edge (m).
    cell: f64,
    /// Cells across.
    n: usize,
    /// Summed-area table of white fraction, `(n+1) x (n+1)`.
    sat: Vec<f64>,
    /// Each cell's whiteness (0 or 1), `n x n`.
    cells: Vec<f64>,
    printed_corners: [Point3<f64>; 4],
    irradiance: f64,
}

impl RTag {
    /// Integral of whiteness over `[0,x] x [0,y]` (cell units, clamped).
    fn s(&self, x: f64, y: f64) -> f64 {
        let nf = self.n as f64;
        let x = x.clamp(0.0, nf);
        let y = y.clamp(0.0, nf);
        let i = (x as i64 as usize).min(self.n - 1);
        let j = (y as i64 as usize).min(self.n - 1);
        let (fx, fy) = (x - i as f64, y - j as f64);
        let w = self.n + 1;
        let s00 = self.sat[j * w + i];
        let s10 = self.sat[j * w + i + 1];
        let s01 = self.sat[(j + 1) * w + i];
        let s11 = self.sat[(j + 1) * w + i + 1];
        (s00 * (1.0 - fx) + s10 * fx) * (1.0 - fy) + (s01 * (1.0 - fx) + s11 * fx) * fy
    }
    /// The integral of whiteness over `[x0, x1] x [y0, y1]` (cell units) from the
    /// summed-area table.
    fn white_sat(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        self.s(x1, y1) - self.s(x0, y1) - self.s(x1, y0) + self.s(x0, y0)
    }
    /// Mean whiteness and tag coverage over the box centred at cell coords `(x, y)` with
    /// half-extents `(hx, hy)`.
    fn box_filter(&self, x: f64, y: f64, hx: f64, hy: f64) -> (f64, f64) {
        let (x0, x1, y0, y1) = (x - hx, x + hx, y - hy, y + hy);
        // Most of a near tag's pixels lie inside one cell: the mean is that cell's value
        // (what the integral below gives, without its rounding) and the coverage is whole.
        let (i, j) = (ffloor(x0), ffloor(y0));
        let (i1, j1) = (ffloor(x1), ffloor(y1));
        if i == i1 && j == j1 && i >= 0 && j >= 0 {
            let (i, j) = (i as usize, j as usize);
            if i < self.n && j < self.n {
                return (self.cells[j * self.n + i], 1.0);
            }
        }
        let nf = self.n as f64;
        let white = if i1 - i <= 1 && j1 - j <= 1 {
            // A box over at most 2 x 2 cells (a pixel's footprint on any tag whose cells
            // are over a pixel wide): the sum of the cells' whiteness times their
            // overlaps, cells outside the tag counting 0 (what the summed-area table's
            // clamping gives).
            let n = self.n as i64;
            let cell = |a: i64, b: i64| {
                if a >= 0 && a < n && b >= 0 && b < n {
                    self.cells[(b * n + a) as usize]
                } else {
                    0.0
                }
            };
            let split = |lo: f64, hi: f64, k: i64, k1: i64| {
                if k1 == k {
                    (hi - lo, 0.0)
                } else {
                    let m = (k + 1) as f64;
                    (m - lo, hi - m)
                }
            };
            let (wx0, wx1) = split(x0, x1, i, i1);
            let (wy0, wy1) = split(y0, y1, j, j1);
            wy0 * (wx0 * cell(i, j) + wx1 * cell(i + 1, j))
                + wy1 * (wx0 * cell(i, j + 1) + wx1 * cell(i + 1, j + 1))
        } else {
            self.white_sat(x0, x1, y0, y1)
        };
        let cx = (x1.min(nf) - x0.max(0.0)).max(0.0);
        let cy = (y1.min(nf) - y0.max(0.0)).max(0.0);
        let area = 4.0 * hx * hy;
        (white / area, cx * cy / area)
    }
    /// Map point -> cell coordinates (x right from the printed left edge, y down from the
    /// printed top edge).
    fn cell_coords(&self, p: &Point3<f64>) -> (f64, f64) {
        let l = self.tag_from_map_r * p.coords + self.tag_from_map_t;
        ((l.x + self.half) / self.cell, (self.half - l.y) / self.cell)
    }
    /// Ray parameter of the hit with the tag plane (front side only).
    #[inline]
    fn plane_t(&self, c: &Point3<f64>, d: &Vector3<f64>) -> Option<f64> {
        let den = self.normal.dot(d);
        if den >= -1e-12 {
            return None;
        }
        let t = self.normal.dot(&(self.origin - c)) / den;
        (t > 0.0).then_some(t)
    }
}

#[derive(Clone, Copy)]
struct Hits {
    n: usize,
    t: [f64; MAX_HITS],
    face: [u16; MAX_HITS],
}

impl Hits {
    fn new() -> Self {
        Self {
            n: 0,
            t: [0.0; MAX_HITS],
            face: [0; MAX_HITS],
        }
    }
    fn insert(&mut self, t: f64, face: u16) {
        let mut k = self.n.min(MAX_HITS - 1);
        if self.n == MAX_HITS && t >= self.t[MAX_HITS - 1] {
            return;
        }
        while k > 0 && self.t[k - 1] > t {
            self.t[k] = self.t[k - 1];
            self.face[k] = self.face[k - 1];
            k -= 1;
        }
        self.t[k] = t;
        self.face[k] = face;
        self.n = (self.n + 1).min(MAX_HITS);
    }
}

/// A column of a level undistorted camera: every ray of the column has the same
/// horizontal part `(dx, dy)`, so the faces it meets, where along each face and at what
/// grazing angle, are the column's; only `D_z` (a function of the row) varies.
#[derive(Clone, Copy)]
struct LevelColumn {
    hits: Hits,
    /// Per hit: the distance along the face (m) and `-n . (dx, dy)`.
    along: [f64; MAX_HITS],
    ndot: [f64; MAX_HITS],
    dx: f64,
    dy: f64,
    /// `dx^2 + dy^2`.
    dxy2: f64,
    /// `1 / sqrt(dx^2 + dy^2)`.
    inv_dxy: f64,
    /// Azimuth of the column's rays (rad), for the background.
    azimuth: f64,
}

/// A row of a level undistorted camera: `D_z`, its square, and the floor's ray parameter.
#[derive(Clone, Copy)]
struct LevelRow {
    dz: f64,
    dz2: f64,
    floor_t: f64,
}

/// The pixel spans `[x0, x1]` of the tag boxes that contain one image row, without an
/// allocation; past [`MAX_ROW_SPANS`] they become one span over the whole row (every
/// pixel of it then takes the per-column tag test: slower, the same image).
#[derive(Clone, Copy)]
struct RowSpans {
    n: usize,
    /// Per box: the first and last column whose centre lies in its `[x0, x1]`.
    s: [(i64, i64); MAX_ROW_SPANS],
}

impl RowSpans {
    fn as_slice(&self) -> &[(i64, i64)] {
        &self.s[..self.n]
    }
}

/// One row of the first pass's buffers: index, radiance, surface ids, depth.
type RowBuffers<'a> = (usize, ((&'a mut [f32], &'a mut [u16]), &'a mut [f32]));

/// A row's radiance, ids and depths cut to exactly `w` entries (`None` if one is shorter):
/// per-pixel loops over them then need no index tests beyond their own bounds.
#[inline(always)]
fn row_of_width<'a>(
    w: usize,
    rr: &'a mut [f32],
    ri: &'a mut [u16],
    rd: &'a mut [f32],
) -> Option<(&'a mut [f32], &'a mut [u16], &'a mut [f32])> {
    Some((rr.get_mut(..w)?, ri.get_mut(..w)?, rd.get_mut(..w)?))
}

/// What a sample hit.
#[derive(Clone, Copy)]
struct Sample {
    /// 0 background, 1 floor, 2 + face, 1000 + tag.
    id: u16,
    radiance: f64,
    /// Ray parameter (camera z depth for a ray with `D = R (x, y, 1)`), `INFINITY` for the
    /// background.
    t: f64,
}

/// Per-frame camera state.
struct View {
    c: Point3<f64>,
    r: Matrix3<f64>,
    /// Per-tag: visible this frame and its pixel bbox (x0, y0, x1, y1).
    tag_boxes: Vec<Option<(f64, f64, f64, f64)>>,
    /// Per-tag (undistorted cameras, tags with a box): pixel -> cell homography.
    tag_h: Vec<Option<TagHomography>>,
    /// Per tag: wholly in front of the camera with every projected edge at least
    /// [`TAG_FILL_MIN_CELL_PX`] pixels per cell (half-rate shading may copy its cells).
    tag_fill: Vec<bool>,
    level_columns: bool,
}

/// The map from a pixel `(u, v)` of an undistorted camera to where its ray meets a tag's
/// plane. With `G = tag_from_map_R R K^-1`, the ray's direction in the tag frame is
/// `e = G (u, v, 1)` and the camera centre is `q`; the hit is at ray parameter
/// `t = -q_z / e_z` (front side: `e_z < 0`), where the tag-frame point is
/// `(q_x e_z - q_z e_x, q_y e_z - q_z e_y) / e_z`; cell coordinates follow by a scale and
/// an offset, folded into `ax`, `ay`, `b`.
#[derive(Clone, Copy)]
struct TagHomography {
    g: Vector3<f64>,
    ax: Vector3<f64>,
    ay: Vector3<f64>,
    /// `half / cell`: the cell coordinate of the tag's centre.
    b: f64,
    /// `-q_z`.
    neg_qz: f64,
}

impl TagHomography {
    /// The denominator `e_z` at `(u, v, 1)`.
    #[inline]
    fn den(&self, p: &Vector3<f64>) -> f64 {
        self.g.dot(p)
    }
    /// Cell coordinates at `(u, v, 1)` with its denominator.
    #[inline]
    fn cell(&self, p: &Vector3<f64>, den: f64) -> (f64, f64) {
        let inv = 1.0 / den;
        (self.ax.dot(p) * inv + self.b, self.ay.dot(p) * inv + self.b)
    }
}

/// Renders frames of one world.
pub struct Renderer {
    camera: CameraModel,
    sensor: CameraSensor,
    faces: Vec<Face>,
    tags: Vec<RTag>,
    light: Light,
    texture_seed: u32,
    floor: Texture,
    floor_origin: Point2<f64>,
    walls: Vec<Texture>,
    /// The background's value noise baked over azimuth (+ pi) and elevation slope
    /// (+ [`SKY_SLOPE_MAX`]).
    sky: Texture,
    noise: Vec<f32>,
    /// `(1 / fx, 1 / fy)`.
    inv_f: Vector2<f64>,
    /// Undistorted normalized coordinates at pixel corners, `(W+1) x (H+1)`.
    corners_n: Vec<Vector2<f64>>,
    undistorted: bool,
    /// `0..tags.len()`.
    all_tags: Vec<u16>,
    /// Each face's [`Face::direction`].
    directions: Vec<Vector2<f64>>,
    /// Frame buffers for [`Renderer::render`], one set per frame being rendered at once
    /// (taken out for a frame, put back after: frames may render concurrently).
    scratch: Mutex<Vec<Scratch>>,
    /// Whether one-thread frames may take the x86-64-v3 build ([`Renderer::set_fast_path`]).
    fast_path: bool,
}

/// The buffers one frame is rendered in (refilled each frame, kept for the next).
#[derive(Default)]
struct Scratch {
    radiance: Vec<f32>,
    ids: Vec<u16>,
    depth: Vec<f32>,
    prefix: Vec<f64>,
    /// Per-frame column buffers of a level camera (see `render`).
    level_cols: Vec<LevelColumn>,
    /// The same at the edge supersampling's sub-columns, `w x n`.
    level_sub_cols: Vec<LevelColumn>,
    level_cands: Vec<u16>,
    level_starts: Vec<usize>,
}

impl Renderer {
    /// Prepares the ray table, the faces and the tags' bitmaps (at their true poses).
    pub fn new(
        world: &World,
        tags: &[MappedTag],
        camera: CameraModel,
        sensor: CameraSensor,
        seed: u64,
    ) -> Result<Self, SimError> {
        camera.validate()?;
        let (w, h) = (camera.width as usize, camera.height as usize);
        tagnav_core::image::check_dimensions(w, h, tagnav_core::image::DEFAULT_MAX_PIXELS)?;
        let mut corners_n = Vec::with_capacity((w + 1) * (h + 1));
        for j in 0..=h {
            for i in 0..=w {
                let px = Point2::new(i as f64, j as f64);
                let n = camera.pixel_to_normalized(&px).unwrap_or_else(|| {
                    Vector2::new(
                        (px.x - camera.cx) / camera.fx,
                        (px.y - camera.cy) / camera.fy,
                    )
                });
                corners_n.push(n);
            }
        }
        let light = world.light().clone();
        let mut rtags = Vec::with_capacity(tags.len());
        for t in tags {
            let fam = t.family.family();
            let bitmap = fam.render(t.id)?;
            let n = bitmap.size;
            let mut sat = vec![0.0; (n + 1) * (n + 1)];
            let mut cells = vec![0.0; n * n];
            for y in 0..n {
                for x in 0..n {
                    let v = if bitmap.is_white(x, y) { 1.0 } else { 0.0 };
                    cells[y * n + x] = v;
                    sat[(y + 1) * (n + 1) + x + 1] =
                        v + sat[y * (n + 1) + x + 1] + sat[(y + 1) * (n + 1) + x]
                            - sat[y * (n + 1) + x];
                }
            }
            let half = 0.5 * printed_width(t.family, t.size);
            let normal = t.map_from_tag.rotation.rotate(&Vector3::z());
            let origin = Point3::from(t.map_from_tag.translation);
            let printed_corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
                .map(|(x, y)| t.map_from_tag.transform_point(&Point3::new(x, y, 0.0)));
            let inv = t.map_from_tag.inverse();
            rtags.push(RTag {
                tag_from_map_r: inv.rotation.matrix(),
                tag_from_map_t: inv.translation,
                normal,
                origin,
                half,
                cell: t.size / fam.width_at_border as f64,
                n,
                sat,
                cells,
                printed_corners,
                irradiance: light.irradiance(&origin, &normal),
            });
        }
        let (lo, hi) = world.bounds();
        let mut this = Self {
            undistorted: camera.distortion.is_zero(),
            inv_f: Vector2::new(1.0 / camera.fx, 1.0 / camera.fy),
            camera,
            sensor,
            faces: world.faces().to_vec(),
            tags: rtags,
            light,
            texture_seed: (world.texture_seed() as u32) ^ 0x5bd1_e995,
            floor: Texture::bake(1, 1, 1.0, |_, _, _| 0.0),
            floor_origin: lo,
            walls: Vec::new(),
            sky: Texture::bake(1, 1, 1.0, |_, _, _| 0.0),
            noise: Vec::new(),
            corners_n,
            all_tags: (0..tags.len() as u16).collect(),
            directions: world.faces().iter().map(Face::direction).collect(),
            scratch: Mutex::new(Vec::new()),
            fast_path: true,
        };
        // Bake the floor and every face: albedo times irradiance.
        let fw = ((hi.x - lo.x) / FLOOR_TEXEL).ceil() as usize;
        let fh = ((hi.y - lo.y) / FLOOR_TEXEL).ceil() as usize;
        this.floor = Texture::bake(fw, fh, FLOOR_TEXEL, |x, y, foot| {
            let p = Point3::new(lo.x + x, lo.y + y, 0.0);
            this.floor_albedo(p.x, p.y, foot) * this.light.irradiance(&p, &Vector3::z())
        });
        let walls: Vec<Texture> = this
            .faces
            .iter()
            .map(|f| {
                let tw = (f.length() / WALL_TEXEL).ceil() as usize;
                let th = (f.height / WALL_TEXEL).ceil() as usize;
                let n3 = Vector3::new(f.normal.x, f.normal.y, 0.0);
                Texture::bake(tw, th, WALL_TEXEL, |s, z, foot| {
                    let q = f.a + f.direction() * s;
                    let p = Point3::new(q.x, q.y, z);
                    this.wall_albedo(f, f.perimeter_offset + s, z, foot)
                        * this.light.irradiance(&p, &n3)
                })
            })
            .collect();
        this.walls = walls;
        let sw = (2.0 * std::f64::consts::PI / SKY_TEXEL).ceil() as usize;
        let sh = (2.0 * SKY_SLOPE_MAX / SKY_TEXEL).ceil() as usize;
        this.sky = Texture::bake(sw, sh, SKY_TEXEL, |x, y, _| {
            this.background_exact(x - std::f64::consts::PI, y - SKY_SLOPE_MAX)
        });
        // A table of standard normals for the sensor noise (a random offset per row).
        let mut rng = tagnav_core::Rng::new(0x006e_6f69_7365 ^ seed);
        this.noise = (0..NOISE_TABLE).map(|_| rng.normal() as f32).collect();
        // The table's first row's worth again at its end, so that a row's entries
        // `offset..offset + w` (indices mod the table size) are one slice.
        let wrap: Vec<f32> = (0..this.camera.width as usize)
            .map(|k| this.noise[k % NOISE_TABLE])
            .collect();
        this.noise.extend_from_slice(&wrap);
        Ok(this)
    }

    /// The camera model.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// A set of frame buffers (`pixels` long) from the pool, or a new one.
    fn take_scratch(&self, pixels: usize) -> Scratch {
        // A poisoned lock only means another frame panicked mid-render; the buffers are
        // refilled before use either way.
        let mut pool = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        let mut s = pool.pop().unwrap_or_default();
        drop(pool);
        s.radiance.resize(pixels, 0.0);
        s.ids.resize(pixels, 0);
        s.depth.resize(pixels, 0.0);
        s
    }

    /// Returns a frame's buffers to the pool.
    fn put_scratch(&self, s: Scratch) {
        self.scratch
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(s);
    }

    /// Sets the number of render threads (0 = rayon's pool, 1 = this thread only).
    pub fn set_threads(&mut self, threads: usize) {
        self.sensor.threads = threads;
    }

    /// Sets whether one-thread frames take the renderer's x86-64-v3 build where the CPU
    /// has it (the default; `tagnav_core::simd`). The frames are the same bit for bit
    /// either way: off is for comparing the two.
    pub fn set_fast_path(&mut self, on: bool) {
        self.fast_path = on;
    }

    /// Sets whether motion blur is applied.
    pub fn set_blur(&mut self, blur: bool) {
        self.sensor.blur = blur;
    }

    /// Sets the read and shot noise (gray levels).
    pub fn set_noise(&mut self, read: f64, shot: f64) {
        self.sensor.read_noise = read;
        self.sensor.shot_noise = shot;
    }

    /// Normalized coordinates of a continuous pixel position (interpolated table).
    #[inline(always)]
    fn normalized(&self, u: f64, v: f64) -> Vector2<f64> {
        let w = self.camera.width as usize;
        if self.undistorted {
            return Vector2::new(
                (u - self.camera.cx) * self.inv_f.x,
                (v - self.camera.cy) * self.inv_f.y,
            );
        }
        let uc = u.clamp(0.0, w as f64 - 1e-9);
        let vc = v.clamp(0.0, self.camera.height as f64 - 1e-9);
        let (i, j) = (uc.floor() as i64 as usize, vc.floor() as i64 as usize);
        let (fx, fy) = (uc - i as f64, vc - j as f64);
        let k = j * (w + 1) + i;
        let a = self.corners_n[k] * (1.0 - fx) + self.corners_n[k + 1] * fx;
        let b = self.corners_n[k + w + 1] * (1.0 - fx) + self.corners_n[k + w + 2] * fx;
        // Outside the table (extrapolation past the border) fall back to the pinhole.
        let n = a * (1.0 - fy) + b * fy;
        n + Vector2::new(u - uc, v - vc)
            .component_div(&Vector2::new(self.camera.fx, self.camera.fy))
    }

    #[inline]
    fn ray(&self, view: &View, u: f64, v: f64) -> Vector3<f64> {
        let n = self.normalized(u, v);
        view.r * Vector3::new(n.x, n.y, 1.0)
    }

    fn cast_faces(&self, c: &Point3<f64>, d: &Vector3<f64>) -> Hits {
        let o = Point2::new(c.x, c.y);
        let d2 = Vector2::new(d.x, d.y);
        let mut hits = Hits::new();
        if d2.norm_squared() < 1e-18 {
            return hits;
        }
        for (k, f) in self.faces.iter().enumerate() {
            // Front side only: the ray must run against the free-side normal.
            if d2.dot(&f.normal) >= 0.0 {
                continue;
            }
            if let Some(t) = ray_segment(&o, &d2, &f.a, &f.b) {
                hits.insert(t, k as u16);
            }
        }
        hits
    }

    /// Shades one ray. `scale` is the sample's footprint in pixels (1 for a whole pixel).
    /// `column`: the column's shared face hits and the tags whose pixel box spans the
    /// column (level undistorted cameras), `None` to cast and test every tag.
    fn shade(
        &self,
        view: &View,
        u: f64,
        v: f64,
        scale: f64,
        column: Option<(&Hits, &[u16])>,
    ) -> Sample {
        let c = view.c;
        let d = self.ray(view, u, v);
        let own;
        let (hits, cands) = match column {
            Some((h, c)) => (Some(h), Some(c)),
            None => (None, None),
        };
        let hits = match hits {
            Some(h) => h,
            None => {
                own = self.cast_faces(&c, &d);
                &own
            }
        };
        // Nearest surface among faces and floor.
        let mut best = Sample {
            id: 0,
            radiance: 0.0,
            t: f64::INFINITY,
        };
        let mut face_hit = None;
        for k in 0..hits.n {
            let t = hits.t[k];
            let z = c.z + t * d.z;
            if z >= 0.0 && z <= self.faces[hits.face[k] as usize].height {
                face_hit = Some((t, hits.face[k] as usize));
                break;
            }
        }
        let floor_t = if d.z < 0.0 { -c.z / d.z } else { f64::INFINITY };
        let dn = d.norm();
        let pix = scale * self.inv_f.x;
        if let Some((t, k)) = face_hit {
            if t < floor_t {
                best = Sample {
                    id: 2 + k as u16,
                    radiance: 0.0,
                    t,
                };
            }
        }
        if best.id == 0 && floor_t.is_finite() {
            best = Sample {
                id: 1,
                radiance: 0.0,
                t: floor_t,
            };
        }
        // Base radiance of the surface.
        let s = &best;
        best.radiance = match s.id {
            0 => self.background(&d),
            1 => {
                let p = c + d * s.t;
                let cos = (-d.z / dn).max(0.05);
                let foot = s.t * dn * pix / cos;
                self.floor
                    .sample(p.x - self.floor_origin.x, p.y - self.floor_origin.y, foot)
            }
            _ => {
                let f = &self.faces[(s.id - 2) as usize];
                let p = c + d * s.t;
                let cos = (-(f.normal.x * d.x + f.normal.y * d.y) / dn).max(0.05);
                let foot = s.t * dn * pix / cos;
                let dir = self.directions[(s.id - 2) as usize];
                let along = (p.x - f.a.x) * dir.x + (p.y - f.a.y) * dir.y;
                self.walls[(s.id - 2) as usize].sample(along, p.z, foot)
            }
        };
        // Tags in front of (or on) the surface.
        self.tag_over(view, u, v, scale, dn, cands.unwrap_or(&self.all_tags), best)
    }

    /// Where the ray of pixel `(u, v)` meets tag `k`'s plane from its front side: the ray
    /// parameter and the cell coordinates (through the tag's homography for an
    /// undistorted camera, else by intersecting the ray with the plane).
    #[inline]
    fn tag_hit_at(&self, view: &View, k: usize, u: f64, v: f64) -> Option<(f64, f64, f64)> {
        if let Some(hm) = &view.tag_h[k] {
            let p = Vector3::new(u, v, 1.0);
            let den = hm.den(&p);
            if den >= -1e-12 {
                return None;
            }
            let t = hm.neg_qz / den;
            let (cx, cy) = hm.cell(&p, den);
            return (t > 0.0).then_some((t, cx, cy));
        }
        let tag = &self.tags[k];
        let d = self.ray(view, u, v);
        let t = tag.plane_t(&view.c, &d)?;
        let (cx, cy) = tag.cell_coords(&(view.c + d * t));
        Some((t, cx, cy))
    }

    /// The cell coordinates where the ray of `(u, v)` meets tag `k`'s plane on either side,
    /// `None` when the ray runs parallel to it.
    #[inline]
    fn tag_cell_at(&self, view: &View, k: usize, u: f64, v: f64) -> Option<(f64, f64)> {
        if let Some(hm) = &view.tag_h[k] {
            let p = Vector3::new(u, v, 1.0);
            let den = hm.den(&p);
            return (den.abs() >= 1e-12).then(|| hm.cell(&p, den));
        }
        let tag = &self.tags[k];
        let d = self.ray(view, u, v);
        let den = tag.normal.dot(&d);
        if den.abs() < 1e-12 {
            return None;
        }
        let t = tag.normal.dot(&(tag.origin - view.c)) / den;
        Some(tag.cell_coords(&(view.c + d * t)))
    }

    /// The tags in front of (or on) the surface sample `base` of pixel `(u, v)`: the
    /// nearest tag whose outline,
    /// widened by a footprint's margin, contains the ray, box-filtered over the sample's
    /// footprint and blended with `base` by its coverage. `dn` is `|D|` of the ray.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn tag_over(
        &self,
        view: &View,
        u: f64,
        v: f64,
        scale: f64,
        dn: f64,
        cands: &[u16],
        base: Sample,
    ) -> Sample {
        self.tag_over_inline(view, u, v, scale, dn, cands, base)
    }

    /// [`Renderer::tag_over`], inlined (into the renderer's x86-64-v3 build).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn tag_over_inline(
        &self,
        view: &View,
        u: f64,
        v: f64,
        scale: f64,
        dn: f64,
        cands: &[u16],
        base: Sample,
    ) -> Sample {
        let mut tag_hit: Option<(usize, f64, f64, f64)> = None;
        for &k in cands {
            let k = k as usize;
            let Some((x0, y0, x1, y1)) = view.tag_boxes[k] else {
                continue;
            };
            if u < x0 || u > x1 || v < y0 || v > y1 {
                continue;
            }
            let Some((t, cx, cy)) = self.tag_hit_at(view, k, u, v) else {
                continue;
            };
            let tag = &self.tags[k];
            let nf = tag.n as f64;
            // Include a footprint's margin so the outline gets its coverage blend.
            let m = 1.5 * scale * t * dn / self.camera.fx / tag.cell + 0.01;
            if cx > -m && cy > -m && cx < nf + m && cy < nf + m {
                let limit = base.t * (1.0 + 1e-6) + 2e-4;
                if t <= limit && tag_hit.is_none_or(|(_, bt, _, _)| t < bt) {
                    tag_hit = Some((k, t, cx, cy));
                }
            }
        }
        let Some((k, t, cx, cy)) = tag_hit else {
            return base;
        };
        let tag = &self.tags[k];
        // Footprint: where the rays half a sample away meet the tag plane. Through the
        // homography that is its Jacobian, `d(c)/du = (a_u - (c - b) g_u) / den` (and so for
        // v and cy); else the two rays are cast.
        let h = 0.5 * scale;
        let (hx, hy) = if let Some(hm) = &view.tag_h[k] {
            let inv = h / hm.den(&Vector3::new(u, v, 1.0));
            let (rx, ry) = (cx - hm.b, cy - hm.b);
            (
                (((hm.ax.x - rx * hm.g.x) * inv).abs() + ((hm.ax.y - rx * hm.g.y) * inv).abs())
                    .max(1e-4),
                (((hm.ay.x - ry * hm.g.x) * inv).abs() + ((hm.ay.y - ry * hm.g.y) * inv).abs())
                    .max(1e-4),
            )
        } else {
            let foot = |du: f64, dv: f64| -> (f64, f64) {
                self.tag_cell_at(view, k, u + du, v + dv)
                    .unwrap_or((cx, cy))
            };
            let (ax, ay) = foot(h, 0.0);
            let (bx, by) = foot(0.0, h);
            (
                ((ax - cx).abs() + (bx - cx).abs()).max(1e-4),
                ((ay - cy).abs() + (by - cy).abs()).max(1e-4),
            )
        };
        let (white, cover) = tag.box_filter(cx, cy, hx, hy);
        let albedo_sum = TAG_BLACK * cover + (TAG_WHITE - TAG_BLACK) * white;
        let tag_radiance = albedo_sum * tag.irradiance;
        let radiance = if cover >= 1.0 - 1e-9 {
            tag_radiance
        } else {
            tag_radiance + (1.0 - cover) * base.radiance
        };
        Sample {
            id: 1000 + k as u16,
            radiance,
            t,
        }
    }

    /// [`Renderer::shade`] of a whole-pixel sample of a level undistorted camera where no
    /// tag can be hit: the same surfaces and texture footprints, from the column's shared
    /// quantities and the row's `D_z`.
    ///
    /// With `dn = |D|`, a footprint `t dn pix / cos` and `cos = max(n_d / dn, 0.05)` (`n_d`
    /// the cosine numerator) is `t dn^2 pix / n_d` whenever `n_d^2 >= 0.05^2 dn^2`: no
    /// square root per pixel.
    #[inline(always)]
    fn shade_level(
        &self,
        c: &Point3<f64>,
        col: &LevelColumn,
        row: &LevelRow,
        scale: f64,
    ) -> Sample {
        let hits = &col.hits;
        let dz = row.dz;
        let dn2 = col.dxy2 + row.dz2;
        let pix = scale * self.inv_f.x;
        let foot = |t: f64, num: f64| {
            if num * num >= 0.0025 * dn2 {
                t * dn2 * pix / num
            } else {
                t * dn2.sqrt() * pix / 0.05
            }
        };
        for k in 0..hits.n {
            let t = hits.t[k];
            let z = c.z + t * dz;
            let face = hits.face[k] as usize;
            if z >= 0.0 && z <= self.faces[face].height {
                if t >= row.floor_t {
                    break;
                }
                return Sample {
                    id: 2 + face as u16,
                    radiance: self.walls[face].sample(col.along[k], z, foot(t, col.ndot[k])),
                    t,
                };
            }
        }
        if row.floor_t.is_finite() {
            let t = row.floor_t;
            let (x, y) = (c.x + t * col.dx, c.y + t * col.dy);
            return Sample {
                id: 1,
                radiance: self.floor.sample(
                    x - self.floor_origin.x,
                    y - self.floor_origin.y,
                    foot(t, -dz),
                ),
                t,
            };
        }
        Sample {
            id: 0,
            radiance: self.background_at(col.azimuth, dz * col.inv_dxy),
            t: f64::INFINITY,
        }
    }

    /// Pass 2 for row `j`: every pixel whose surface differs from a neighbour's (other
    /// than a tag's outline against its own face, already blended by its coverage) gets
    /// the mean of an `n x n` grid of samples (times `scale`), unless every sample of that
    /// grid meets the centre sample's surface (the edge is in the neighbour). `flags`:
    /// scratch.
    #[allow(clippy::too_many_arguments)]
    fn supersample_row(
        &self,
        view: &View,
        sub_cols: &[LevelColumn],
        ids: &[u16],
        j: usize,
        n: usize,
        scale: f32,
        rr: &mut [f32],
        flags: &mut Vec<u16>,
    ) {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let row = &ids[j * w..(j + 1) * w];
        let up = if j > 0 { &ids[(j - 1) * w..j * w] } else { row };
        let down = if j + 1 < h {
            &ids[(j + 1) * w..(j + 2) * w]
        } else {
            row
        };
        // Most pixels share their id with all four neighbours (a missing neighbour at the
        // border counts as the same): flag the others first, in a loop the compiler
        // vectorizes, then visit the flagged ones.
        flags.clear();
        flags.resize(w, 0);
        let same = |i: usize| {
            let (id, l, r) = (row[i], row[i.saturating_sub(1)], row[(i + 1).min(w - 1)]);
            (l ^ id) | (r ^ id) | (up[i] ^ id) | (down[i] ^ id)
        };
        flags[0] = same(0);
        flags[w - 1] = same(w - 1);
        if w > 2 {
            let it = flags[1..w - 1]
                .iter_mut()
                .zip(&row[..w - 2])
                .zip(&row[1..w - 1])
                .zip(&row[2..])
                .zip(&up[1..w - 1])
                .zip(&down[1..w - 1]);
            for (((((f, &l), &id), &r), &u), &d) in it {
                *f = (l ^ id) | (r ^ id) | (u ^ id) | (d ^ id);
            }
        }
        // Eight flags at a time: most runs of eight are all clear.
        let flagged = flags
            .chunks(8)
            .enumerate()
            .filter(|(_, c)| c.iter().fold(0, |a, &f| a | f) != 0)
            .flat_map(|(k, c)| {
                c.iter()
                    .enumerate()
                    .filter(|(_, &f)| f != 0)
                    .map(move |(q, _)| 8 * k + q)
            });
        for i in flagged {
            let id = row[i];
            let other = |o: u16| {
                o != id
                    && !(id >= 1000 && (2..1000).contains(&o))
                    && !(o >= 1000 && (2..1000).contains(&id))
            };
            let differs = (i > 0 && other(row[i - 1]))
                || (i + 1 < w && other(row[i + 1]))
                || (j > 0 && other(up[i]))
                || (j + 1 < h && other(down[i]));
            if differs && !self.sub_samples_see_only(view, sub_cols, i, j, n, id) {
                rr[i] = self.supersample(view, sub_cols, i, j, n) as f32 * scale;
            }
        }
    }

    /// Whether every sample of pixel `(i, j)`'s `n x n` grid of a level camera meets the
    /// surface `id` of its centre sample, no tag box reaching the pixel: then the edge
    /// that flagged it lies outside it (in its neighbour) and its centre sample stands, as
    /// for any pixel inside one surface. Only the surfaces are found, no shading.
    fn sub_samples_see_only(
        &self,
        view: &View,
        sub_cols: &[LevelColumn],
        i: usize,
        j: usize,
        n: usize,
        id: u16,
    ) -> bool {
        if !view.level_columns || id >= 1000 {
            return false;
        }
        let (x0p, x1p, y0p, y1p) = (i as f64, (i + 1) as f64, j as f64, (j + 1) as f64);
        let near_tag = view
            .tag_boxes
            .iter()
            .flatten()
            .any(|&(x0, y0, x1, y1)| x0 <= x1p && x1 >= x0p && y0 <= y1p && y1 >= y0p);
        if near_tag {
            return false;
        }
        let sub = 1.0 / n as f64;
        (0..n).all(|b| {
            let row = self.level_row(view, j as f64 + (b as f64 + 0.5) * sub);
            sub_cols[i * n..(i + 1) * n]
                .iter()
                .all(|col| self.surface_level(&view.c, col, &row) == id)
        })
    }

    /// The surface id [`Renderer::shade_level`] finds for a column and row, unshaded.
    #[inline]
    fn surface_level(&self, c: &Point3<f64>, col: &LevelColumn, row: &LevelRow) -> u16 {
        let hits = &col.hits;
        for k in 0..hits.n {
            let t = hits.t[k];
            let z = c.z + t * row.dz;
            let face = hits.face[k] as usize;
            if z >= 0.0 && z <= self.faces[face].height {
                if t >= row.floor_t {
                    break;
                }
                return 2 + face as u16;
            }
        }
        if row.floor_t.is_finite() {
            1
        } else {
            0
        }
    }

    /// The mean radiance of pixel `(i, j)` sampled on an `n x n` grid. Kept out of line so
    /// the edge scan that calls it for a few pixels stays a tight loop.
    #[inline(never)]
    fn supersample(
        &self,
        view: &View,
        sub_cols: &[LevelColumn],
        i: usize,
        j: usize,
        n: usize,
    ) -> f64 {
        let mut acc = 0.0;
        let sub = 1.0 / n as f64;
        if view.level_columns {
            // Sub-columns (from the frame's table, filled whenever `n > 1`) and sub-rows of
            // the level camera.
            // (The default 3 x 3 grid's rows fit a small array set up inline; only a grid
            // of more than 4 rows, up to the configured 16, takes the large one.)
            let sub_row = |b: usize| {
                let v = j as f64 + (b as f64 + 0.5) * sub;
                (v, self.level_row(view, v))
            };
            let fill = |rows: &mut [(f64, LevelRow)]| {
                for (b, r) in rows.iter_mut().enumerate().skip(1) {
                    *r = sub_row(b);
                }
            };
            let (mut few, mut many);
            let rows: &[(f64, LevelRow)] = if n <= 4 {
                few = [sub_row(0); 4];
                fill(&mut few[..n]);
                &few[..n]
            } else {
                many = [sub_row(0); 16];
                let n = n.min(many.len());
                fill(&mut many[..n]);
                &many[..n]
            };
            // Only the tags whose box meets the pixel's square can be hit by a sample
            // (the same test `tag_over` makes per sample, in the same order).
            let (x0p, x1p, y0p, y1p) = (i as f64, (i + 1) as f64, j as f64, (j + 1) as f64);
            let mut near = [0u16; 16];
            let mut m = 0;
            let mut cands: &[u16] = &self.all_tags;
            if self.all_tags.len() <= near.len() {
                for &k in &self.all_tags {
                    if let Some((x0, y0, x1, y1)) = view.tag_boxes[k as usize] {
                        if x0 <= x1p && x1 >= x0p && y0 <= y1p && y1 >= y0p {
                            near[m] = k;
                            m += 1;
                        }
                    }
                }
                cands = &near[..m];
            }
            for a in 0..n {
                let u = i as f64 + (a as f64 + 0.5) * sub;
                let col = &sub_cols[i * n + a];
                for (v, row) in rows {
                    let base = self.shade_level(&view.c, col, row, sub);
                    let dn = (col.dxy2 + row.dz2).sqrt();
                    acc += self.tag_over(view, u, *v, sub, dn, cands, base).radiance;
                }
            }
        } else {
            for b in 0..n {
                for a in 0..n {
                    let u = i as f64 + (a as f64 + 0.5) * sub;
                    let v = j as f64 + (b as f64 + 0.5) * sub;
                    acc += self.shade(view, u, v, sub, None).radiance;
                }
            }
        }
        acc / (n * n) as f64
    }

    /// The [`LevelColumn`] of the rays at image column `u` of a level undistorted camera.
    fn level_column(&self, view: &View, u: f64) -> LevelColumn {
        let d = self.ray(view, u, self.camera.cy);
        let hits = self.cast_faces(&view.c, &d);
        let mut along = [0.0; MAX_HITS];
        let mut ndot = [0.0; MAX_HITS];
        for k in 0..hits.n {
            let face = hits.face[k] as usize;
            let f = &self.faces[face];
            let dir = self.directions[face];
            let (px, py) = (view.c.x + hits.t[k] * d.x, view.c.y + hits.t[k] * d.y);
            along[k] = (px - f.a.x) * dir.x + (py - f.a.y) * dir.y;
            ndot[k] = -(f.normal.x * d.x + f.normal.y * d.y);
        }
        LevelColumn {
            hits,
            along,
            ndot,
            dx: d.x,
            dy: d.y,
            dxy2: d.x * d.x + d.y * d.y,
            inv_dxy: 1.0 / (d.x * d.x + d.y * d.y).sqrt().max(1e-9),
            azimuth: d.y.atan2(d.x),
        }
    }

    /// The [`LevelRow`] of image row `v` of a level undistorted camera.
    fn level_row(&self, view: &View, v: f64) -> LevelRow {
        let dz = self.ray(view, self.camera.cx, v).z;
        LevelRow {
            dz,
            dz2: dz * dz,
            floor_t: if dz < 0.0 {
                -view.c.z / dz
            } else {
                f64::INFINITY
            },
        }
    }

    fn background(&self, d: &Vector3<f64>) -> f64 {
        let az = d.y.atan2(d.x);
        let el = d.z / (d.x * d.x + d.y * d.y).sqrt().max(1e-9);
        self.background_at(az, el)
    }

    /// The background at azimuth `az` and elevation slope `el`: from the baked table
    /// (bilinear; it differs from [`Renderer::background_exact`] by less than 1e-4) up to
    /// slopes of [`SKY_SLOPE_MAX`], exact beyond.
    #[inline]
    fn background_at(&self, az: f64, el: f64) -> f64 {
        if el.abs() < SKY_SLOPE_MAX {
            self.sky
                .sample(az + std::f64::consts::PI, el + SKY_SLOPE_MAX, 0.0)
        } else {
            self.background_exact(az, el)
        }
    }

    /// The background at azimuth `az` and elevation slope `el`: the far room above the
    /// walls, a dim, slowly varying ceiling.
    fn background_exact(&self, az: f64, el: f64) -> f64 {
        0.35 + 0.08 * value_noise(az * 3.0, el * 3.0, self.texture_seed ^ 0xbeef)
    }

    fn floor_albedo(&self, x: f64, y: f64, foot: f64) -> f64 {
        let s = self.texture_seed;
        let (ix, iy) = (ffloor(x / TILE), ffloor(y / TILE));
        let tile = 0.42 + 0.08 * hash01(ix as i32, iy as i32, s ^ 0x7711);
        let gx = pulse_coverage(x, foot, TILE, GROUT);
        let gy = pulse_coverage(y, foot, TILE, GROUT);
        let g = gx + gy - gx * gy;
        let fade1 = (1.0 - foot / 0.04).clamp(0.0, 1.0);
        let fade2 = (1.0 - foot / 0.01).clamp(0.0, 1.0);
        let noise = 0.06 * fade1 * (value_noise(x / 0.05, y / 0.05, s) - 0.5)
            + 0.04 * fade2 * (value_noise(x / 0.012, y / 0.012, s ^ 0x33) - 0.5);
        (tile + noise) * (1.0 - g) + 0.2 * g
    }

    fn wall_albedo(&self, f: &Face, along: f64, z: f64, foot: f64) -> f64 {
        let s = self.texture_seed ^ (f.solid as u32).wrapping_mul(0x9e37_79b9);
        let fade1 = (1.0 - foot / 0.08).clamp(0.0, 1.0);
        let fade2 = (1.0 - foot / 0.02).clamp(0.0, 1.0);
        let blotch = 0.10 * (value_noise(along / 0.25, z / 0.25, s) - 0.5);
        let grain = 0.05 * fade1 * (value_noise(along / 0.03, z / 0.03, s ^ 0x51) - 0.5)
            + 0.03 * fade2 * (value_noise(along / 0.008, z / 0.008, s ^ 0x52) - 0.5);
        let seam = pulse_coverage(along, foot, PANEL, SEAM);
        // Skirting board: the band z in [0, SKIRTING], box-filtered in z.
        let sk = ((SKIRTING - (z - 0.5 * foot)).clamp(0.0, foot) / foot.max(1e-9)).clamp(0.0, 1.0);
        let base = f.albedo + blotch + grain;
        let v = base * (1.0 - seam) + 0.25 * seam;
        v * (1.0 - sk) + 0.3 * sk
    }

    fn prepare_view(&self, map_from_camera: &Se3) -> View {
        let r = map_from_camera.rotation.matrix();
        let c = Point3::from(map_from_camera.translation);
        let camera_from_map = map_from_camera.inverse();
        let (w, h) = (self.camera.width as f64, self.camera.height as f64);
        let tag_boxes: Vec<Option<(f64, f64, f64, f64)>> = self
            .tags
            .iter()
            .map(|t| {
                // Back-facing tags are invisible.
                if t.normal.dot(&(c - t.origin)) <= 0.0 {
                    return None;
                }
                let pts = t
                    .printed_corners
                    .map(|p| camera_from_map.transform_point(&p));
                if pts.iter().all(|p| p.z <= 0.0) {
                    return None;
                }
                if !self.undistorted {
                    // Distorted: test every pixel.
                    return Some((-1.0, -1.0, w + 1.0, h + 1.0));
                }
                // The bounding box of the part of the tag in front of the plane z = NEAR (a
                // convex polygon clipped by one plane), projected.
                const NEAR: f64 = 0.01;
                let (mut x0, mut y0) = (f64::INFINITY, f64::INFINITY);
                let (mut x1, mut y1) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
                let mut add = |p: Point3<f64>| {
                    let x = self.camera.fx * p.x / p.z + self.camera.cx;
                    let y = self.camera.fy * p.y / p.z + self.camera.cy;
                    (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
                };
                for k in 0..4 {
                    let (a, b) = (pts[k], pts[(k + 1) % 4]);
                    if a.z > NEAR {
                        add(a);
                    }
                    if (a.z > NEAR) != (b.z > NEAR) {
                        let s = (NEAR - a.z) / (b.z - a.z);
                        add(a + (b - a) * s);
                    }
                }
                if !x0.is_finite() {
                    return None;
                }
                let (x0, x1, y0, y1) = (x0 - 3.0, x1 + 3.0, y0 - 3.0, y1 + 3.0);
                (x1 >= 0.0 && y1 >= 0.0 && x0 <= w && y0 <= h).then_some((x0, y0, x1, y1))
            })
            .collect();
        let k_inv = Matrix3::new(
            1.0 / self.camera.fx,
            0.0,
            -self.camera.cx / self.camera.fx,
            0.0,
            1.0 / self.camera.fy,
            -self.camera.cy / self.camera.fy,
            0.0,
            0.0,
            1.0,
        );
        let tag_h = self
            .tags
            .iter()
            .zip(&tag_boxes)
            .map(|(t, b)| {
                (self.undistorted && b.is_some()).then(|| {
                    let g = t.tag_from_map_r * r * k_inv;
                    let q = t.tag_from_map_r * c.coords + t.tag_from_map_t;
                    let (g0, g1, g2) = (
                        g.row(0).transpose(),
                        g.row(1).transpose(),
                        g.row(2).transpose(),
                    );
                    TagHomography {
                        g: g2,
                        ax: (g2 * q.x - g0 * q.z) / t.cell,
                        ay: -(g2 * q.y - g1 * q.z) / t.cell,
                        b: t.half / t.cell,
                        neg_qz: -q.z,
                    }
                })
            })
            .collect();
        let tag_fill = self
            .tags
            .iter()
            .zip(&tag_boxes)
            .map(|(t, b)| {
                let pts = t
                    .printed_corners
                    .map(|p| camera_from_map.transform_point(&p));
                self.undistorted
                    && b.is_some()
                    && pts.iter().all(|p| p.z > 0.01)
                    && (0..4).all(|k| {
                        let (a, b) = (pts[k], pts[(k + 1) % 4]);
                        let dx = self.camera.fx * (a.x / a.z - b.x / b.z);
                        let dy = self.camera.fy * (a.y / a.z - b.y / b.z);
                        (dx * dx + dy * dy).sqrt() >= TAG_FILL_MIN_CELL_PX * t.n as f64
                    })
            })
            .collect();
        // Level: the camera's y axis points straight down.
        let level = (r.column(1) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9;
        View {
            c,
            r,
            tag_boxes,
            tag_h,
            tag_fill,
            level_columns: level && self.undistorted,
        }
    }

    /// Renders one frame exposed from `map_from_camera[0]` to `[2]` (middle `[1]`) with
    /// the given gain and exposure time (s); `seed` seeds the sensor noise. Returns the
    /// image and its mean level.
    pub fn render(
        &self,
        map_from_camera: &[Se3; 3],
        gain: f64,
        exposure: f64,
        seed: u64,
    ) -> Result<(GrayImage, f64), SimError> {
        #[cfg(target_arch = "x86_64")]
        if self.fast_path && self.sensor.threads == 1 && tagnav_core::simd::has_x86_64_v3() {
            // SAFETY: `render_v3` needs the x86-64-v3 features, which this CPU has (checked
            // above).
            return unsafe { self.render_v3(map_from_camera, gain, exposure, seed) };
        }
        self.render_with::<true>(map_from_camera, gain, exposure, seed)
    }

    /// [`Renderer::render`] on one thread, compiled for x86-64-v3 (AVX2, FMA, BMI, SSE4.2):
    /// the same arithmetic (Rust never fuses a multiply and an add by itself and keeps the
    /// order of every sum), so the same frame bit for bit. One-thread only, so that each
    /// pass's closure has one call site and is inlined here, where the features apply (a
    /// closure does not inherit them).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,bmi1,bmi2,fma,lzcnt,popcnt,sse3,ssse3,sse4.1,sse4.2")]
    unsafe fn render_v3(
        &self,
        map_from_camera: &[Se3; 3],
        gain: f64,
        exposure: f64,
        seed: u64,
    ) -> Result<(GrayImage, f64), SimError> {
        self.render_with::<false>(map_from_camera, gain, exposure, seed)
    }

    /// The renderer; `POOL` false leaves out the thread-pool paths (whatever
    /// `CameraSensor::threads` says).
    #[inline(always)]
    fn render_with<const POOL: bool>(
        &self,
        map_from_camera: &[Se3; 3],
        gain: f64,
        exposure: f64,
        seed: u64,
    ) -> Result<(GrayImage, f64), SimError> {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let view = self.prepare_view(&map_from_camera[1]);
        // Per column (level undistorted camera): the face hits and the tags whose pixel
        // box spans the column's centre (in index order), flattened.
        // (Buffers kept in the renderer, refilled each frame.)
        let mut scratch = self.take_scratch(w * h);
        let mut cols = std::mem::take(&mut scratch.level_cols);
        let mut sub_cols = std::mem::take(&mut scratch.level_sub_cols);
        let mut cands = std::mem::take(&mut scratch.level_cands);
        let mut starts = std::mem::take(&mut scratch.level_starts);
        cols.clear();
        sub_cols.clear();
        cands.clear();
        starts.clear();
        let n = self.sensor.edge_supersampling.max(1) as usize;
        if view.level_columns {
            starts.push(0);
            // Column i's centre and sub-columns (the middle sub-column of an odd `n` is the
            // centre column itself), on the pool: each is a 2D ray cast of its own.
            let sub = 1.0 / n as f64;
            let first = self.level_column(&view, 0.5);
            cols.resize(w, first);
            if n > 1 {
                sub_cols.resize(w * n, first);
            }
            let column = |(i, (centre, subs)): (usize, (&mut LevelColumn, &mut [LevelColumn]))| {
                *centre = self.level_column(&view, i as f64 + 0.5);
                for (a, c) in subs.iter_mut().enumerate() {
                    *c = if n % 2 == 1 && 2 * a + 1 == n {
                        *centre
                    } else {
                        self.level_column(&view, i as f64 + (a as f64 + 0.5) * sub)
                    };
                }
            };
            if n == 1 {
                for (i, c) in cols.iter_mut().enumerate() {
                    column((i, (c, &mut [])));
                }
            } else if !POOL || self.sensor.threads == 1 {
                cols.iter_mut()
                    .zip(sub_cols.chunks_mut(n))
                    .enumerate()
                    .for_each(column);
            } else {
                cols.par_iter_mut()
                    .zip(sub_cols.par_chunks_mut(n))
                    .enumerate()
                    .with_min_len(32)
                    .for_each(column);
            }
            for i in 0..w {
                let u = i as f64 + 0.5;
                for (k, b) in view.tag_boxes.iter().enumerate() {
                    if let Some((x0, _, x1, _)) = b {
                        if u >= *x0 && u <= *x1 {
                            cands.push(k as u16);
                        }
                    }
                }
                starts.push(cands.len());
            }
        }
        let columns = view.level_columns.then_some((&cols, &cands, &starts));
        let scale = (exposure * gain / self.sensor.exposure) as f32 * 255.0;
        let one_thread = !POOL || self.sensor.threads == 1;
        // Per tag, the bits of a pixel wholly inside one black or one white cell, as
        // `tag_over` and `exact` compute it (coverage 1).
        let pure: Vec<[u32; 2]> = self
            .tags
            .iter()
            .map(|t| {
                [0.0, 1.0].map(|white: f64| {
                    let albedo_sum = TAG_BLACK * 1.0 + (TAG_WHITE - TAG_BLACK) * white;
                    ((albedo_sum * t.irradiance) as f32 * scale).to_bits()
                })
            })
            .collect();
        // Pass 1: centre samples.
        let mut radiance = std::mem::take(&mut scratch.radiance);
        let mut ids = std::mem::take(&mut scratch.ids);
        let mut depth = std::mem::take(&mut scratch.depth);
        {
            // Half-rate shading (level cameras): rows 3, 5, .., h - 5 come second, from the
            // rows above and below them where those agree (see below), after the other
            // rows, whose odd columns come from their row neighbours where those agree.
            let half = self.sensor.half_rate_shading && columns.is_some();
            let second = |j: usize| half && j % 2 == 1 && j >= 3 && j + 3 < h;
            // A tag may be hit only inside one of column i's tag boxes: with the spans
            // `[x0, x1]` of the boxes that contain row v (found once per row), where column
            // i's centre lies in one of them (the columns' candidate test, row by row).
            let tag_spans = |v: f64| {
                let mut spans = RowSpans {
                    n: 0,
                    s: [(0, 0); MAX_ROW_SPANS],
                };
                for &(x0, y0, x1, y1) in view.tag_boxes.iter().flatten() {
                    if v >= y0 && v <= y1 {
                        if spans.n == MAX_ROW_SPANS {
                            spans.s[0] = (i64::MIN, i64::MAX);
                            spans.n = 1;
                            break;
                        }
                        // Column i's centre i + 1/2 is in [x0, x1] exactly when
                        // ceil(x0 - 1/2) <= i <= floor(x1 - 1/2) (the subtractions are exact
                        // at pixel scales; a NaN bound admits no column, as the float test).
                        if x0.is_nan() || x1.is_nan() {
                            continue;
                        }
                        spans.s[spans.n] = (ceil_sat(x0 - 0.5), floor_sat(x1 - 0.5));
                        spans.n += 1;
                    }
                }
                spans
            };
            let tag_rows = |spans: &[(i64, i64)], i: usize| {
                !spans.is_empty() && {
                    let i = i as i64;
                    spans.iter().any(|&(lo, hi)| i >= lo && i <= hi)
                }
            };
            // Pixel i of a level camera's row at v: radiance (gray levels), id, depth. Each
            // branch stores its own sample's fields (moving a `Sample` or a tuple through one
            // variable made the compiler copy it via the stack: a store-forwarding stall per
            // pixel).
            let exact = |i: usize,
                         v: f64,
                         lrow: &LevelRow,
                         spans: &[(i64, i64)],
                         cols: &[LevelColumn],
                         (r, id, d): (&mut f32, &mut u16, &mut f32)| {
                let col = &cols[i];
                let base = self.shade_level(&view.c, col, lrow, 1.0);
                if let (true, Some((_, cands, starts))) = (tag_rows(spans, i), columns) {
                    let dn = (col.dxy2 + lrow.dz2).sqrt();
                    let cand = &cands[starts[i]..starts[i + 1]];
                    let u = i as f64 + 0.5;
                    let s = if POOL {
                        self.tag_over(&view, u, v, 1.0, dn, cand, base)
                    } else {
                        self.tag_over_inline(&view, u, v, 1.0, dn, cand, base)
                    };
                    store(s, scale, (r, id, d));
                } else {
                    store(base, scale, (r, id, d));
                }
            };
            // A tag pixel between two exact samples `a`, `b` of tag `id` may take their value
            // when both are one whole cell's colour, the tag's cells are wide enough here
            // (`View::tag_fill`) and no other tag's box spans column i.
            let tag_copy = |i: usize, id: u16, a: f32, b: f32| {
                let k = usize::from(id.wrapping_sub(1000));
                a.to_bits() == b.to_bits()
                    && view.tag_fill.get(k).copied().unwrap_or(false)
                    && pure.get(k).is_some_and(|p| p.contains(&a.to_bits()))
                    && columns.is_some_and(|(_, _, starts)| starts[i + 1] - starts[i] == 1)
            };
            // The odd columns of row v once its even columns are final (all of them, or those
            // marked PENDING): a pixel between two samples of one wall, floor or background,
            // with no tag box over it, takes their mean where the texture is smooth there
            // (`half_rate_smooth`); the others are shaded.
            let fill_odd = |(rr, ri, rd): (&mut [f32], &mut [u16], &mut [f32]),
                            v: f64,
                            lrow: &LevelRow,
                            spans: &[(i64, i64)],
                            cols: &[LevelColumn],
                            pending_only: bool| {
                let Some((rr, ri, rd)) = row_of_width(w, rr, ri, rd) else {
                    return;
                };
                // Odd i = 2 k + 1 < w - 1 (a counted loop: `step_by` added its own tests).
                for k in 0..w.saturating_sub(1) / 2 {
                    let i = 2 * k + 1;
                    if pending_only && ri[i] != PENDING {
                        continue;
                    }
                    let id = ri[i - 1];
                    let smooth = i >= 3
                        && i + 3 < w
                        && half_rate_smooth(rr[i - 3], rr[i - 1], rr[i + 1], rr[i + 3]);
                    if smooth && id == ri[i + 1] && id < 1000 && !tag_rows(spans, i) {
                        rr[i] = 0.5 * (rr[i - 1] + rr[i + 1]);
                        ri[i] = id;
                        rd[i] = 0.5 * (rd[i - 1] + rd[i + 1]);
                    } else if id >= 1000
                        && id != PENDING
                        && id == ri[i + 1]
                        && tag_copy(i, id, rr[i - 1], rr[i + 1])
                    {
                        rr[i] = rr[i - 1];
                        ri[i] = id;
                        rd[i] = 0.5 * (rd[i - 1] + rd[i + 1]);
                    } else if tag_rows(spans, i) {
                        exact(
                            i,
                            v,
                            lrow,
                            spans,
                            cols,
                            (&mut rr[i], &mut ri[i], &mut rd[i]),
                        );
                    } else {
                        store(
                            self.shade_level(&view.c, &cols[i], lrow, 1.0),
                            scale,
                            (&mut rr[i], &mut ri[i], &mut rd[i]),
                        );
                    }
                }
            };
            let row = |(j, ((rr, ri), rd)): RowBuffers<'_>| {
                let v = j as f64 + 0.5;
                let Some((cols, _, _)) = columns else {
                    for i in 0..w {
                        let s = self.shade(&view, i as f64 + 0.5, v, 1.0, None);
                        rr[i] = s.radiance as f32 * scale;
                        ri[i] = s.id;
                        rd[i] = s.t as f32;
                    }
                    return;
                };
                if second(j) {
                    return;
                }
                let (Some((rr, ri, rd)), Some(cols)) = (row_of_width(w, rr, ri, rd), cols.get(..w))
                else {
                    return;
                };
                let lrow = self.level_row(&view, v);
                let spans = tag_spans(v);
                let spans = spans.as_slice();
                if !half {
                    for i in 0..w {
                        exact(
                            i,
                            v,
                            &lrow,
                            spans,
                            cols,
                            (&mut rr[i], &mut ri[i], &mut rd[i]),
                        );
                    }
                    return;
                }
                // Even columns (and the last) exactly, then the odd ones. Outside the tag
                // boxes the shading is inlined here (no call per pixel).
                for k in 0..w.div_ceil(2) {
                    let i = 2 * k;
                    if tag_rows(spans, i) {
                        exact(
                            i,
                            v,
                            &lrow,
                            spans,
                            cols,
                            (&mut rr[i], &mut ri[i], &mut rd[i]),
                        );
                    } else {
                        store(
                            self.shade_level(&view.c, &cols[i], &lrow, 1.0),
                            scale,
                            (&mut rr[i], &mut ri[i], &mut rd[i]),
                        );
                    }
                }
                if w % 2 == 0 {
                    exact(
                        w - 1,
                        v,
                        &lrow,
                        spans,
                        cols,
                        (&mut rr[w - 1], &mut ri[w - 1], &mut rd[w - 1]),
                    );
                }
                fill_odd((rr, ri, rd), v, &lrow, spans, cols, false);
            };
            let it = radiance
                .chunks_mut(w)
                .zip(ids.chunks_mut(w))
                .zip(depth.chunks_mut(w));
            if one_thread {
                it.enumerate().for_each(row);
            } else {
                radiance
                    .par_chunks_mut(w)
                    .zip(ids.par_chunks_mut(w))
                    .zip(depth.par_chunks_mut(w))
                    .enumerate()
                    .for_each(row);
            }
            // The second rows, the same way down the columns: the mean of the rows above
            // and below where they agree, else shaded. Walls and background only: the
            // floor's grout lines, seen at a grazing angle, are thinner than two rows.
            if let (true, Some((cols, _, _))) = (half, columns) {
                // The second rows are odd and read only even rows: each buffer is split
                // into its even rows (shared) and its odd rows (written in place).
                let (rad, mut odd_r) = split_rows(&mut radiance, w);
                let (idr, mut odd_i) = split_rows(&mut ids, w);
                let (dep, mut odd_d) = split_rows(&mut depth, w);
                let (rad, idr, dep) = (&rad, &idr, &dep);
                let odd = |(q, ((or, oi), od)): RowBuffers<'_>| {
                    let j = 2 * q + 3;
                    let v = j as f64 + 0.5;
                    let lrow = self.level_row(&view, v);
                    let spans = tag_spans(v);
                    let spans = spans.as_slice();
                    // Even row 2 m is `rad[m]`: rows j - 3, j - 1, j + 1, j + 3 are
                    // m = q .. q + 3.
                    let (up3, up, down, down3) = (rad[q], rad[q + 1], rad[q + 2], rad[q + 3]);
                    let (id_up, id_down) = (idr[q + 1], idr[q + 2]);
                    let (d_up, d_down) = (dep[q + 1], dep[q + 2]);
                    // (All of exactly `w`: the index tests follow from the loops'.)
                    let (Some((or, oi, od)), Some(cols)) =
                        (row_of_width(w, or, oi, od), cols.get(..w))
                    else {
                        return;
                    };
                    let (Some(up3), Some(up), Some(down), Some(down3)) =
                        (up3.get(..w), up.get(..w), down.get(..w), down3.get(..w))
                    else {
                        return;
                    };
                    let (Some(id_up), Some(id_down), Some(d_up), Some(d_down)) = (
                        id_up.get(..w),
                        id_down.get(..w),
                        d_up.get(..w),
                        d_down.get(..w),
                    ) else {
                        return;
                    };
                    // First, in a loop the compiler vectorizes: the mean wherever the rows
                    // above and below show one wall or the background smoothly; every other
                    // pixel, and every pixel under a tag box's span (a superset of the
                    // columns `tag_rows` admits), is marked UNDECIDED for the full test below.
                    let it = or
                        .iter_mut()
                        .zip(oi.iter_mut())
                        .zip(od.iter_mut())
                        .zip(up3.iter().zip(up).zip(down.iter().zip(down3)))
                        .zip(id_up.iter().zip(id_down).zip(d_up.iter().zip(d_down)));
                    for ((((r, id_out), d), ((&a3, &a), (&b, &b3))), ((&iu, &idn), (&du, &dd))) in
                        it
                    {
                        let ok = half_rate_smooth_mask(a3, a, b, b3)
                            & (iu == idn)
                            & (iu != 1)
                            & (iu < 1000);
                        *r = 0.5 * (a + b);
                        *d = 0.5 * (du + dd);
                        *id_out = if ok { iu } else { UNDECIDED };
                    }
                    for &(lo, hi) in spans {
                        let lo = lo.clamp(0, w as i64) as usize;
                        let hi = hi.saturating_add(1).clamp(0, w as i64) as usize;
                        if lo < hi {
                            oi[lo..hi].fill(UNDECIDED);
                        }
                    }
                    for i in 0..w {
                        if oi[i] != UNDECIDED {
                            continue;
                        }
                        let id = id_up[i];
                        let smooth = half_rate_smooth(up3[i], up[i], down[i], down3[i]);
                        if smooth && id == id_down[i] && id != 1 && id < 1000 && !tag_rows(spans, i)
                        {
                            or[i] = 0.5 * (up[i] + down[i]);
                            oi[i] = id;
                            od[i] = 0.5 * (d_up[i] + d_down[i]);
                        } else if id >= 1000 && id == id_down[i] && tag_copy(i, id, up[i], down[i])
                        {
                            or[i] = up[i];
                            oi[i] = id;
                            od[i] = 0.5 * (d_up[i] + d_down[i]);
                        } else if i % 2 == 1 && i + 1 < w {
                            // Left for `fill_odd` (its neighbours i +- 1, i +- 3 are even
                            // columns, final after this loop).
                            oi[i] = PENDING;
                        } else if tag_rows(spans, i) {
                            exact(
                                i,
                                v,
                                &lrow,
                                spans,
                                cols,
                                (&mut or[i], &mut oi[i], &mut od[i]),
                            );
                        } else {
                            store(
                                self.shade_level(&view.c, &cols[i], &lrow, 1.0),
                                scale,
                                (&mut or[i], &mut oi[i], &mut od[i]),
                            );
                        }
                    }
                    // The rest of the odd columns (the floor, mostly) as in the other rows.
                    fill_odd((or, oi, od), v, &lrow, spans, cols, true);
                };
                // Odd row 2 m + 1 is `odd_*[m]`: the second rows 2 q + 3 are m = 1 ..= rows.
                let rows = (3..h).filter(|&j| second(j)).count();
                let m = 1..rows + 1;
                if one_thread {
                    odd_r
                        .drain(m.clone())
                        .zip(odd_i.drain(m.clone()))
                        .zip(odd_d.drain(m))
                        .enumerate()
                        .for_each(odd);
                } else {
                    odd_r
                        .par_drain(m.clone())
                        .zip(odd_i.par_drain(m.clone()))
                        .zip(odd_d.par_drain(m))
                        .enumerate()
                        .for_each(odd);
                }
            }
        }
        let blur = self.sensor.blur;
        let moving = blur && (map_from_camera[0].log() - map_from_camera[2].log()).norm() > 1e-12;
        // Row prefix sums of the sharp image, `prefix[j (w+1) + i]` = sum of row j's first
        // i pixels (for the exact streak integrals), built row by row once a row is final.
        let mut prefix = std::mem::take(&mut scratch.prefix);
        prefix.resize(h * (w + 1), 0.0);
        // Pass 2: supersample pixels where the surface changes.
        {
            let ids_ref = &ids;
            let sub_cols = &sub_cols;
            // (Scratch rows per worker: `for_each_init`.)
            let fix = |flags: &mut Vec<u16>, (j, (rr, pp)): (usize, (&mut [f32], &mut [f64]))| {
                if n > 1 {
                    self.supersample_row(&view, sub_cols, ids_ref, j, n, scale, rr, flags);
                }
                if moving {
                    if POOL {
                        row_prefix(rr, pp);
                    } else {
                        row_prefix_inline(rr, pp);
                    }
                }
            };
            if one_thread {
                let mut flags = Vec::new();
                radiance
                    .chunks_mut(w)
                    .zip(prefix.chunks_mut(w + 1))
                    .enumerate()
                    .for_each(|r| fix(&mut flags, r));
            } else {
                radiance
                    .par_chunks_mut(w)
                    .zip(prefix.par_chunks_mut(w + 1))
                    .enumerate()
                    .for_each_init(Vec::new, fix);
            }
        }
        // Pass 3: motion blur, noise, quantization.
        let mut out = vec![0u8; w * h];
        // Start and end camera from the mid camera: a mid-camera point t (x_n, y_n, 1)
        // moves to `r q + t` in the start / end camera.
        let rel = |m: &Se3| {
            let x = m.inverse() * map_from_camera[1];
            let r = x.rotation.matrix().cast::<f32>();
            (r, x.translation.cast::<f32>())
        };
        let (r0, t0) = rel(&map_from_camera[0]);
        let (r2, t2) = rel(&map_from_camera[2]);
        let (fx, fy) = (self.camera.fx as f32, self.camera.fy as f32);
        let read2 = (self.sensor.read_noise * gain).powi(2) as f32;
        let shot = (self.sensor.shot_noise * gain) as f32;
        {
            let rad = &radiance;
            let dep = &depth;
            // A pixel's streak: its hit point seen from the start and end cameras.
            let motion = |(i, j): (usize, usize)| -> Option<(f32, f32)> {
                let k = j * w + i;
                let n = self.normalized(i as f64 + 0.5, j as f64 + 0.5);
                let t = if dep[k].is_finite() {
                    dep[k].min(50.0)
                } else {
                    50.0
                };
                let q = Vector3::new(n.x as f32 * t, n.y as f32 * t, t);
                let a = r0 * q + t0;
                let b = r2 * q + t2;
                // Pinhole streak (distortion changes it little).
                (a.z > 1e-3 && b.z > 1e-3)
                    .then(|| (fx * (b.x / b.z - a.x / a.z), fy * (b.y / b.z - a.y / a.z)))
            };
            let pre = &prefix;
            let finish = |blurred: &mut Vec<f32>, (j, ro): (usize, &mut [u8])| {
                let mut rng =
                    tagnav_core::Rng::new(seed ^ (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                let offset = rng.below(NOISE_TABLE as u64) as usize;
                let table = &self.noise;
                let mut streak = StreakPieces::default();
                let mut vals = [0.0f64; MOTION_BLOCK];
                blurred.resize(w, 0.0);
                let rad_row = &rad[j * w..(j + 1) * w];
                // Sets `streak` to the streak of the pixel at `centre` of this row; false
                // where there is no blur.
                let streak_at = |streak: &mut StreakPieces, centre: usize| {
                    moving
                        && motion((centre.min(w - 1), j)).is_some_and(|(mx, my)| {
                            let len = (mx * mx + my * my).sqrt();
                            let on = len > 0.3 && len < 200.0;
                            if on {
                                streak.set(j as f64 + 0.5, mx as f64, my as f64, h);
                            }
                            on
                        })
                };
                let mut i0 = 0;
                while i0 < w {
                    // One streak per block of pixels (it varies slowly along a row): a long
                    // block when its streak is short, else two short ones.
                    let mut i1 = (i0 + MOTION_BLOCK).min(w);
                    let mut on = streak_at(&mut streak, i0 + MOTION_BLOCK / 2);
                    if !(on && streak.len() <= LONG_BLOCK_MAX_STREAK) {
                        i1 = (i0 + MOTION_BLOCK / 2).min(w);
                        on = streak_at(&mut streak, i0 + MOTION_BLOCK / 4);
                    }
                    let block = &mut vals[..i1 - i0];
                    if on {
                        if POOL {
                            streak.block_means(pre, rad, w, h, i0, block);
                        } else {
                            streak.block_means_inline(pre, rad, w, h, i0, block);
                        }
                    } else {
                        for (b, &r) in block.iter_mut().zip(&rad_row[i0..i1]) {
                            *b = r as f64;
                        }
                    }
                    for (b, &val) in blurred[i0..i1].iter_mut().zip(block.iter()) {
                        *b = val as f32;
                    }
                    i0 = i1;
                }
                // Sensor noise and quantization, a loop the compiler vectorizes.
                let noise = &table[offset..offset + w];
                for ((o, &val), &z) in ro.iter_mut().zip(blurred.iter()).zip(noise) {
                    let sigma = (read2 + shot * val.max(0.0)).sqrt();
                    let val = val + sigma * z;
                    // Round to nearest: in `[2^23, 2^23 + 255]` an f32's unit is 1, so the
                    // sum's low mantissa byte is the rounded level (ties to even), in
                    // three vector instructions where `as u8` needs a saturating sequence.
                    *o = (val.clamp(0.0, 255.0) + 8_388_608.0).to_bits() as u8;
                }
            };
            if one_thread {
                let mut blurred = Vec::new();
                out.chunks_mut(w)
                    .enumerate()
                    .for_each(|r| finish(&mut blurred, r));
            } else {
                out.par_chunks_mut(w)
                    .enumerate()
                    .for_each_init(Vec::new, finish);
            }
        }
        let mean = out.iter().map(|&v| v as u64).sum::<u64>() as f64 / out.len() as f64;
        self.put_scratch(Scratch {
            radiance,
            ids,
            depth,
            prefix,
            level_cols: cols,
            level_sub_cols: sub_cols,
            level_cands: cands,
            level_starts: starts,
        });
        Ok((GrayImage::from_vec(w, h, out)?, mean))
    }
}

/// A frame buffer of rows of `w` split into its even rows (shared) and its odd rows
/// (mutable): even row `2 m` is `.0[m]`, odd row `2 m + 1` is `.1[m]`.
fn split_rows<T>(buf: &mut [T], w: usize) -> (Vec<&[T]>, Vec<&mut [T]>) {
    buf.chunks_mut(2 * w.max(1))
        .map(|pair| {
            let (even, odd) = pair.split_at_mut(w.min(pair.len()));
            (&*even, odd)
        })
        .unzip()
}

// Float-to-index conversions of values known to be non-negative go through `i64` (one
// instruction on x86-64; `as usize` needs a longer unsigned sequence), the same result.

/// Prefix sums of one row: `p[0] = 0`, `p[i + 1] = p[i] + row[i]`.
///
/// The sums are exact in f64 whatever their order for f32 levels of at least 2^-12 (every
/// lit surface's are; every partial sum below 2^18 is then a multiple of the f64 unit
/// there), so the
/// row is summed as four independent quarters, which pipeline, and the quarters' totals
/// are then added on: the same bits as one running sum, a quarter of its latency chain.
fn row_prefix(row: &[f32], p: &mut [f64]) {
    row_prefix_inline(row, p);
}

/// [`row_prefix`], inlined (into the renderer's x86-64-v3 build, where it then runs with
/// the wider vectors).
#[inline(always)]
fn row_prefix_inline(row: &[f32], p: &mut [f64]) {
    let n = row.len();
    // (Exactly `n + 1` sums: the index tests below follow from the loops'.)
    let Some(p) = p.get_mut(..n + 1) else {
        return;
    };
    p[0] = 0.0;
    let q = n / 4;
    if q == 0 {
        let mut acc = 0.0f64;
        for (&r, o) in row.iter().zip(&mut p[1..]) {
            acc += r as f64;
            *o = acc;
        }
        return;
    }
    let (mut a0, mut a1, mut a2, mut a3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..q {
        a0 += row[i] as f64;
        a1 += row[q + i] as f64;
        a2 += row[2 * q + i] as f64;
        a3 += row[3 * q + i] as f64;
        p[1 + i] = a0;
        p[1 + q + i] = a1;
        p[1 + 2 * q + i] = a2;
        p[1 + 3 * q + i] = a3;
    }
    let mut acc = a3;
    for i in 4 * q..n {
        acc += row[i] as f64;
        p[1 + i] = acc;
    }
    let (o1, o2) = (a0, a0 + a1);
    let o3 = o2 + a2;
    for v in &mut p[1 + q..1 + 2 * q] {
        *v += o1;
    }
    for v in &mut p[1 + 2 * q..1 + 3 * q] {
        *v += o2;
    }
    for v in &mut p[1 + 3 * q..1 + n] {
        *v += o3;
    }
}

/// Integral from 0 to `x` of a row whose pixel `i` is constant `row[i]` over `[i, i+1)`
/// (`prefix[i]` = sum of the first `i` pixels); the row is extended by its end pixels.
#[inline]
fn row_integral(prefix: &[f64], row: &[f32], x: f64) -> f64 {
    let w = row.len();
    if x <= 0.0 {
        return x * row[0] as f64;
    }
    let i = x as i64 as usize;
    if i >= w {
        return prefix[w] + (x - w as f64) * row[w - 1] as f64;
    }
    prefix[i] + (x - i as f64) * row[i] as f64
}

/// Mean of the sharp image along the streak `(u, v) + s (mx, my)`, `s in [-1/2, 1/2]`,
/// for the image whose pixel `(i, j)` is constant over `[i, i+1) x [j, j+1)` (extended by
/// its border pixels): exact, by splitting the segment where it crosses rows and
/// integrating each piece along its row through the row's prefix sums.
///
/// With `y(s) = v + s my`, the piece in row `r` spans `s in [s_a, s_b]` and contributes
/// `(R_r(u + s_b mx) - R_r(u + s_a mx)) / mx` (`R_r` the row integral), or
/// `(s_b - s_a) I(r, floor(u))` when the streak is vertical.
#[allow(clippy::too_many_arguments)]
fn streak_mean(
    prefix: &[f64],
    rad: &[f32],
    w: usize,
    h: usize,
    u: f64,
    v: f64,
    mx: f64,
    my: f64,
) -> f64 {
    let row_of = |r: i64| r.clamp(0, h as i64 - 1) as usize;
    let piece = |r: usize, sa: f64, sb: f64| -> f64 {
        let row = &rad[r * w..(r + 1) * w];
        if mx.abs() > 1e-6 {
            let p = &prefix[r * (w + 1)..(r + 1) * (w + 1)];
            (row_integral(p, row, u + sb * mx) - row_integral(p, row, u + sa * mx)) / mx
        } else {
            let i = (u.max(0.0) as i64 as usize).min(w - 1);
            (sb - sa) * row[i] as f64
        }
    };
    if my.abs() < 1e-9 {
        return piece(row_of(ffloor(v)), -0.5, 0.5);
    }
    let (y0, y1) = (v - 0.5 * my, v + 0.5 * my);
    let (lo, hi) = (ffloor(y0.min(y1)), ffloor(y0.max(y1)));
    let mut acc = 0.0;
    for r in lo..=hi {
        // s where y(s) crosses r and r + 1, ordered.
        let (a, b) = ((r as f64 - v) / my, ((r + 1) as f64 - v) / my);
        let sa = a.min(b).max(-0.5);
        let sb = a.max(b).min(0.5);
        if sb > sa {
            acc += piece(row_of(r), sa, sb);
        }
    }
    acc
}

/// Most row pieces a [`StreakPieces`] holds (longer vertical streaks use [`streak_mean`]).
const MAX_PIECES: usize = 12;

/// [`streak_mean`] for the pixels of one row that share a streak: the rows crossed and
/// the `s` range in each depend only on the row and the streak, so they are found once.
struct StreakPieces {
    mx: f64,
    inv_mx: f64,
    my: f64,
    v: f64,
    n: usize,
    /// Per piece: the (clamped) row and the offsets `s_a mx`, `s_b mx`, and `s_b - s_a`.
    pieces: [(usize, f64, f64, f64); MAX_PIECES],
}

impl Default for StreakPieces {
    fn default() -> Self {
        Self {
            mx: 0.0,
            inv_mx: 0.0,
            my: 0.0,
            v: 0.0,
            n: 0,
            pieces: [(0, 0.0, 0.0, 0.0); MAX_PIECES],
        }
    }
}

impl StreakPieces {
    #[cfg(test)]
    fn new(v: f64, mx: f64, my: f64, h: usize) -> Self {
        let mut this = Self::default();
        this.set(v, mx, my, h);
        this
    }

    /// The streak's length (px).
    fn len(&self) -> f64 {
        (self.mx * self.mx + self.my * self.my).sqrt()
    }

    /// Finds the pieces of the streak `(mx, my)` for the pixels of the row centred at `v`.
    #[inline(always)]
    fn set(&mut self, v: f64, mx: f64, my: f64, h: usize) {
        let row_of = |r: i64| r.clamp(0, h as i64 - 1) as usize;
        let this = self;
        this.mx = mx;
        this.inv_mx = if mx.abs() > 1e-6 { 1.0 / mx } else { 0.0 };
        this.my = my;
        this.v = v;
        this.n = 0;
        if my.abs() < 1e-9 {
            this.pieces[0] = (row_of(ffloor(v)), -0.5 * mx, 0.5 * mx, 1.0);
            this.n = 1;
            return;
        }
        let (y0, y1) = (v - 0.5 * my, v + 0.5 * my);
        let (lo, hi) = (ffloor(y0.min(y1)), ffloor(y0.max(y1)));
        if hi - lo + 1 > MAX_PIECES as i64 {
            this.n = usize::MAX;
            return;
        }
        for r in lo..=hi {
            let (a, b) = ((r as f64 - v) / my, ((r + 1) as f64 - v) / my);
            let sa = a.min(b).max(-0.5);
            let sb = a.max(b).min(0.5);
            if sb > sa {
                this.pieces[this.n] = (row_of(r), sa * mx, sb * mx, sb - sa);
                this.n += 1;
            }
        }
    }

    /// The streak's mean for the pixel centred at `(u, v)`.
    #[inline]
    fn mean(&self, prefix: &[f64], rad: &[f32], w: usize, h: usize, u: f64) -> f64 {
        if self.n > MAX_PIECES {
            return streak_mean(prefix, rad, w, h, u, self.v, self.mx, self.my);
        }
        let mut acc = 0.0;
        for &(r, xa, xb, ds) in &self.pieces[..self.n] {
            let row = &rad[r * w..(r + 1) * w];
            if self.inv_mx != 0.0 {
                let p = &prefix[r * (w + 1)..(r + 1) * (w + 1)];
                acc += (row_integral(p, row, u + xb) - row_integral(p, row, u + xa)) * self.inv_mx;
            } else {
                let i = (u.max(0.0) as i64 as usize).min(w - 1);
                acc += ds * row[i] as f64;
            }
        }
        acc
    }
}

impl StreakPieces {
    /// [`StreakPieces::mean`] for the pixels `i0..i0 + out.len()` of the row: along a
    /// piece, pixel `i0 + q`'s ends sit `q` pixels right of pixel `i0`'s, with the same
    /// fractions, so the row integrals are two loads and a multiply-add each.
    fn block_means(
        &self,
        prefix: &[f64],
        rad: &[f32],
        w: usize,
        h: usize,
        i0: usize,
        out: &mut [f64],
    ) {
        self.block_means_inline(prefix, rad, w, h, i0, out);
    }

    /// [`StreakPieces::block_means`], inlined (into the renderer's x86-64-v3 build).
    #[inline(always)]
    fn block_means_inline(
        &self,
        prefix: &[f64],
        rad: &[f32],
        w: usize,
        h: usize,
        i0: usize,
        out: &mut [f64],
    ) {
        let n = out.len();
        if self.n > MAX_PIECES {
            for (q, o) in out.iter_mut().enumerate() {
                *o = self.mean(prefix, rad, w, h, (i0 + q) as f64 + 0.5);
            }
            return;
        }
        if self.n == 0 {
            out.fill(0.0);
            return;
        }
        // The first piece's integrals are stored, the others added (`0 + x` is `x`, up
        // to the sign of a zero, which quantization does not see): no clearing of `out`
        // first, which was a library call per block.
        for (k, &(r, xa, xb, ds)) in self.pieces[..self.n].iter().enumerate() {
            let row = &rad[r * w..(r + 1) * w];
            let first = k == 0;
            if self.inv_mx == 0.0 {
                for (q, o) in out.iter_mut().enumerate() {
                    let v = ds * row[(i0 + q).min(w - 1)] as f64;
                    *o = if first { v } else { *o + v };
                }
                continue;
            }
            let p = &prefix[r * (w + 1)..(r + 1) * (w + 1)];
            let (xa0, xb0) = (i0 as f64 + 0.5 + xa, i0 as f64 + 0.5 + xb);
            let (fa, fb) = (ffloor(xa0), ffloor(xb0));
            let (ta, tb) = (xa0 - fa as f64, xb0 - fb as f64);
            if fa.min(fb) >= 0 && fa.max(fb) + (n as i64) <= w as i64 {
                let (fa, fb) = (fa as usize, fb as usize);
                let (pa, ra) = (&p[fa..fa + n], &row[fa..fa + n]);
                let (pb, rb) = (&p[fb..fb + n], &row[fb..fb + n]);
                for q in 0..n {
                    let a = pa[q] + ta * ra[q] as f64;
                    let b = pb[q] + tb * rb[q] as f64;
                    let v = (b - a) * self.inv_mx;
                    out[q] = if first { v } else { out[q] + v };
                }
            } else {
                // A block at the row's ends: the pixels whose streak stays inside the row as
                // above, the others through `row_integral` (which extends the row).
                let q_lo = (-fa.min(fb)).max(0);
                let q_hi = w as i64 - 1 - fa.max(fb);
                for (q, o) in out.iter_mut().enumerate() {
                    let qi = q as i64;
                    let v = if qi >= q_lo && qi <= q_hi {
                        let (ia, ib) = ((fa + qi) as usize, (fb + qi) as usize);
                        let a = p[ia] + ta * row[ia] as f64;
                        let b = p[ib] + tb * row[ib] as f64;
                        (b - a) * self.inv_mx
                    } else {
                        let u = (i0 + q) as f64 + 0.5;
                        (row_integral(p, row, u + xb) - row_integral(p, row, u + xa)) * self.inv_mx
                    };
                    *o = if first { v } else { *o + v };
                }
            }
        }
    }
}

/// Fraction of the window `[x - foot/2, x + foot/2]` covered by the periodic lines
/// `{x mod period < width}` (exact 1D box filter).
fn pulse_coverage(x: f64, foot: f64, period: f64, width: f64) -> f64 {
    let f = foot.max(1e-6);
    let cum = |x: f64| {
        let k = ffloor(x / period) as f64;
        k * width + (x - k * period).min(width)
    };
    ((cum(x + 0.5 * f) - cum(x - 0.5 * f)) / f).clamp(0.0, 1.0)
}

/// Writes sample `s` into a pixel's radiance (times `scale`), id and depth.
#[inline(always)]
fn store(s: Sample, scale: f32, (r, id, d): (&mut f32, &mut u16, &mut f32)) {
    *r = s.radiance as f32 * scale;
    *id = s.id;
    *d = s.t as f32;
}

/// Half-rate shading's test between exact samples `a` and `b` two pixels apart, `a3` and
/// `b3` the exact samples beyond them: no step between `a` and `b`, no thin line.
#[inline]
fn half_rate_smooth(a3: f32, a: f32, b: f32, b3: f32) -> bool {
    (a - b).abs() < HALF_RATE_MAX_STEP && (a3 - a - b + b3).abs() < HALF_RATE_MAX_CURVATURE
}

/// [`half_rate_smooth`] without short-circuit (both tests always made, so a loop of it
/// vectorizes); the same result.
#[inline(always)]
fn half_rate_smooth_mask(a3: f32, a: f32, b: f32, b3: f32) -> bool {
    ((a - b).abs() < HALF_RATE_MAX_STEP) & ((a3 - a - b + b3).abs() < HALF_RATE_MAX_CURVATURE)
}

/// `floor(x)` for `0 <= x < 2^31`, as an index and as a float, by the round-to-nearest of
/// adding `1.5 * 2^52` (whose unit is 1): `round(x - 1/2)`, which is `floor(x)` except at an
/// odd integer `x`, where it is `x - 1` (a bilinear sample then takes weight 1 on its
/// second texel, the same value up to rounding). Two instructions where `as i64` takes a
/// saturating sequence of seven.
#[inline(always)]
fn floor_small(x: f64) -> (usize, f64) {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let t = (x - 0.5) + MAGIC;
    (t.to_bits() as u32 as usize, t - MAGIC)
}

/// [`ffloor`], saturating at the ends of `i64` (infinities included): only `i64::MIN`
/// itself (where `ffloor` would step below it) needs the guard.
fn floor_sat(x: f64) -> i64 {
    if x <= i64::MIN as f64 {
        i64::MIN
    } else {
        ffloor(x)
    }
}

/// `ceil(x) = -floor(-x)` as an integer, saturating at the ends of `i64`.
fn ceil_sat(x: f64) -> i64 {
    floor_sat(-x).saturating_neg()
}

/// `floor` without a libm call (baseline x86-64 has no SSE4.1 `roundsd`).
#[inline]
fn ffloor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

/// A hash of a lattice point to `[0, 1)`.
#[inline]
fn hash01(x: i32, y: i32, seed: u32) -> f64 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h >> 8) as f64 * (1.0 / (1u32 << 24) as f64)
}

/// Value noise in `[0, 1)`: smoothly interpolated lattice hashes.
#[inline]
fn value_noise(x: f64, y: f64, seed: u32) -> f64 {
    let (ix, iy) = (ffloor(x) as i32, ffloor(y) as i32);
    let (xf, yf) = (ix as f64, iy as f64);
    let (fx, fy) = (x - xf, y - yf);
    let sx = fx * fx * (3.0 - 2.0 * fx);
    let sy = fy * fy * (3.0 - 2.0 * fy);
    let a = hash01(ix, iy, seed);
    let b = hash01(ix + 1, iy, seed);
    let c = hash01(ix, iy + 1, seed);
    let d = hash01(ix + 1, iy + 1, seed);
    (a + (b - a) * sx) * (1.0 - sy) + (c + (d - c) * sx) * sy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_small_is_floor_but_at_odd_integers() {
        for k in 0..40_000 {
            let x = k as f64 * 0.0625 + [0.0, 1e-9, 0.3][k % 3];
            let (i, f) = floor_small(x);
            assert_eq!(i as f64, f, "{x}");
            let at_odd = x.fract() == 0.0 && (x as u64) % 2 == 1;
            let want = if at_odd { x - 1.0 } else { x.floor() };
            assert_eq!(f, want, "{x}");
        }
    }

    #[test]
    fn integer_spans_admit_the_columns_the_float_test_does() {
        // Bounds at, near and between pixel centres, and the infinite ones.
        let mut bounds = vec![f64::NEG_INFINITY, f64::INFINITY, -1e30, 1e30];
        for k in -40..=40 {
            let x = k as f64 * 0.25;
            bounds.extend([x, x + 1e-9, x - 1e-9, x + 0.1234]);
        }
        for &x0 in &bounds {
            for &x1 in &bounds {
                let (lo, hi) = (ceil_sat(x0 - 0.5), floor_sat(x1 - 0.5));
                for i in -12i64..12 {
                    let u = i as f64 + 0.5;
                    assert_eq!(u >= x0 && u <= x1, i >= lo && i <= hi, "{x0} {x1} {i}");
                }
            }
        }
    }

    #[test]
    fn pulse_coverage_is_the_box_integral() {
        // A window wholly inside a line, wholly outside, and half over its edge.
        assert!((pulse_coverage(0.004, 0.002, 1.0, 0.01) - 1.0).abs() < 1e-12);
        assert!(pulse_coverage(0.5, 0.1, 1.0, 0.01).abs() < 1e-12);
        assert!((pulse_coverage(0.01, 0.004, 1.0, 0.01) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn box_filter_over_a_few_cells_is_the_summed_area_integral() {
        let world = World::builtin("small-arena").unwrap();
        let r = Renderer::new(
            &world,
            world.tags(),
            tagnav_core::CameraModel::d435_640x480(),
            CameraSensor::default(),
            1,
        )
        .unwrap();
        let tag = &r.tags[0];
        let nf = tag.n as f64;
        let mut rng = tagnav_core::Rng::new(9);
        let mut small = 0;
        for _ in 0..20_000 {
            let (x, y) = (
                rng.uniform() * (nf + 2.0) - 1.0,
                rng.uniform() * (nf + 2.0) - 1.0,
            );
            let (hx, hy) = (0.01 + rng.uniform() * 0.9, 0.01 + rng.uniform() * 0.9);
            let (white, cover) = tag.box_filter(x, y, hx, hy);
            let sat = tag.white_sat(x - hx, x + hx, y - hy, y + hy) / (4.0 * hx * hy);
            assert!(
                (white - sat).abs() < 1e-9,
                "({x}, {y}) +- ({hx}, {hy}): {white} vs {sat}"
            );
            assert!((0.0..=1.0 + 1e-12).contains(&cover));
            small += usize::from(hx < 0.5 && hy < 0.5);
        }
        assert!(small > 1000);
    }

    #[test]
    fn row_prefix_in_quarters_is_the_running_sum_bit_for_bit() {
        let mut rng = tagnav_core::Rng::new(5);
        for n in [1usize, 3, 4, 7, 640, 641, 643] {
            let row: Vec<f32> = (0..n)
                .map(|_| (0.01 + rng.uniform() * 255.0) as f32)
                .collect();
            let mut p = vec![f64::NAN; n + 1];
            row_prefix(&row, &mut p);
            let mut acc = 0.0f64;
            assert_eq!(p[0], 0.0);
            for i in 0..n {
                acc += row[i] as f64;
                assert_eq!(p[i + 1].to_bits(), acc.to_bits(), "n {n}, i {i}");
            }
        }
    }

    #[test]
    fn streak_mean_is_the_line_integral_of_the_pixel_box_image() {
        let (w, h) = (9usize, 7usize);
        let mut rng = tagnav_core::Rng::new(3);
        let rad: Vec<f32> = (0..w * h).map(|_| (rng.uniform() * 255.0) as f32).collect();
        let mut prefix = vec![0.0; h * (w + 1)];
        for (row, p) in rad.chunks(w).zip(prefix.chunks_mut(w + 1)) {
            row_prefix(row, p);
        }
        // Brute force: the mean of many point samples of the box image along the streak.
        let point = |x: f64, y: f64| {
            let i = (x.floor() as i64).clamp(0, w as i64 - 1) as usize;
            let j = (y.floor() as i64).clamp(0, h as i64 - 1) as usize;
            rad[j * w + i] as f64
        };
        for (u, v, mx, my) in [
            (4.5, 3.5, 3.0, 0.0),
            (4.5, 3.5, 2.7, 1.3),
            (2.2, 5.1, -4.0, -2.5),
            (4.5, 3.5, 0.0, 3.2),
            (0.5, 0.5, -3.0, 1.0),
            (8.5, 6.5, 6.0, 5.0),
        ] {
            let n = 200_000;
            let brute = (0..n)
                .map(|k| {
                    let s = (k as f64 + 0.5) / n as f64 - 0.5;
                    point(u + s * mx, v + s * my)
                })
                .sum::<f64>()
                / n as f64;
            let exact = streak_mean(&prefix, &rad, w, h, u, v, mx, my);
            let pieces = StreakPieces::new(v, mx, my, h).mean(&prefix, &rad, w, h, u);
            assert!((pieces - exact).abs() < 1e-9, "{pieces} vs {exact}");
            // The same streak over a block of pixels starting at this one.
            let sp = StreakPieces::new(v, mx, my, h);
            let i0 = u.floor() as usize;
            let mut block = [0.0; 3];
            let n = block.len().min(w - i0);
            sp.block_means(&prefix, &rad, w, h, i0, &mut block[..n]);
            for (q, b) in block[..n].iter().enumerate() {
                let one = sp.mean(&prefix, &rad, w, h, (i0 + q) as f64 + 0.5);
                assert!((b - one).abs() < 1e-9, "block pixel {q}: {b} vs {one}");
            }
            assert!(
                (exact - brute).abs() < 0.01,
                "streak ({u}, {v}) + s ({mx}, {my}): {exact} vs brute force {brute}"
            );
        }
    }
}
