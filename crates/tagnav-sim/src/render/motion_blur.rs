//! Motion blur: the sharp image averaged along each pixel's streak over the exposure.
//!
//! The sharp image is rendered at the mid-exposure pose. Each pixel's hit point (at its
//! depth, at most 50 m) is projected with the start and end poses of the exposure; the
//! difference is the pixel's streak `m`, and the blurred value is the mean of the sharp
//! image along `p + s m, s in [-1/2, 1/2]`, taken exactly for the image whose pixels are
//! constant squares: the segment is cut where it crosses rows, and each piece is
//! integrated along its row through the row's prefix sums (cost grows with the rows
//! crossed, not the length). With `y(s) = v + s m_y`, the piece in row `r` spans
//! `s in [s_a, s_b]` and contributes `(R_r(u + s_b m_x) - R_r(u + s_a m_x)) / m_x` (`R_r`
//! the row integral), or `(s_b - s_a) I(r, floor(u))` when the streak is vertical.
//!
//! The streak is the pinhole's `f (b_xy / b_z - a_xy / a_z)` for a pinhole camera (its
//! plumb_bob distortion changes it little), and through the lens model for a fisheye.
//!
//! The streak is computed once per block of [`MOTION_BLOCK`] pixels of a row, and streaks
//! under 0.3 px (or over 200 px) leave the pixel sharp.

use super::fast_math::ffloor;
use super::Renderer;
use nalgebra::{Matrix3, Point3, Vector3};
use tagnav_core::{Lens, Se3};

/// The streak is computed once per this many pixels of a row (it varies slowly: rotation
/// dominates, translation enters only through the depth), or per half as many when it is
/// longer than [`LONG_BLOCK_MAX_STREAK`]. The streak stays centred on its pixel, so sharing
/// it changes the blur's width a little and not where an edge's 50 % level falls. Each
/// block's setup costs about 300 instructions (16 px blocks everywhere: 8 M per frame).
/// Against 32 px blocks (16 px for long streaks), 64 px change 0.7 % of the pixels of a
/// 3 s small-arena circle (95 % of them by one gray level, the read noise alone being 1.5;
/// at most by 6) and 0.002 % of a 3 s large-arena tour's (by one), and save 1.4 M
/// instructions per frame.
pub(super) const MOTION_BLOCK: usize = 64;
/// Longest streak (px) whose block spans all of [`MOTION_BLOCK`] (the circle drives' are
/// 4-7 px; camera shake's are longer and keep 32 px blocks).
pub(super) const LONG_BLOCK_MAX_STREAK: f64 = 8.0;

/// The exposure's start and end cameras seen from its middle one: a mid-camera point
/// `t (x_n, y_n, 1)` moves to `r q + t` in the start / end camera.
pub(super) struct Motion {
    pub(super) r0: Matrix3<f32>,
    pub(super) t0: Vector3<f32>,
    pub(super) r2: Matrix3<f32>,
    pub(super) t2: Vector3<f32>,
    fx: f32,
    fy: f32,
}

impl Motion {
    /// The motion over an exposure from `map_from_camera[0]` to `[2]` (middle `[1]`) of a
    /// camera with focal lengths `fx`, `fy` (px).
    pub(super) fn new(map_from_camera: &[Se3; 3], fx: f64, fy: f64) -> Self {
        let rel = |m: &Se3| {
            let x = m.inverse() * map_from_camera[1];
            let r = x.rotation.matrix().cast::<f32>();
            (r, x.translation.cast::<f32>())
        };
        let (r0, t0) = rel(&map_from_camera[0]);
        let (r2, t2) = rel(&map_from_camera[2]);
        Self {
            r0,
            t0,
            r2,
            t2,
            fx: fx as f32,
            fy: fy as f32,
        }
    }
}

impl Motion {
    /// A mid-camera point `q` seen from the start and the end camera.
    #[inline(always)]
    pub(super) fn start_end(&self, q: &Vector3<f32>) -> (Vector3<f32>, Vector3<f32>) {
        (self.r0 * q + self.t0, self.r2 * q + self.t2)
    }

    /// The focal lengths `(fx, fy)` (px).
    #[inline(always)]
    pub(super) fn focal(&self) -> (f32, f32) {
        (self.fx, self.fy)
    }
}

impl Renderer {
    /// The streak of pixel `(i, j)` whose hit lies at depth `depth`: its hit point seen
    /// from the start and end cameras.
    #[inline(always)]
    fn streak(&self, m: &Motion, (i, j): (usize, usize), depth: f32) -> Option<(f32, f32)> {
        let n = self.normalized(i as f64 + 0.5, j as f64 + 0.5);
        let t = if depth.is_finite() {
            depth.min(50.0)
        } else {
            50.0
        };
        let q = Vector3::new(n.x as f32 * t, n.y as f32 * t, t);
        let a = m.r0 * q + m.t0;
        let b = m.r2 * q + m.t2;
        if let Lens::Equidistant(_) = self.camera.lens {
            // A fisheye compresses the periphery: the streak through the lens model.
            let p = |q: &Vector3<f32>| {
                self.camera
                    .project(&Point3::new(q.x as f64, q.y as f64, q.z as f64))
            };
            let (pa, pb) = (p(&a)?, p(&b)?);
            return Some(((pb.x - pa.x) as f32, (pb.y - pa.y) as f32));
        }
        // Pinhole streak (plumb_bob distortion changes it little).
        (a.z > 1e-3 && b.z > 1e-3).then(|| {
            (
                m.fx * (b.x / b.z - a.x / a.z),
                m.fy * (b.y / b.z - a.y / a.z),
            )
        })
    }

    /// Row `j` of the blurred image into `blurred` (`w` long) from the sharp image `rad`,
    /// its depths `dep` and row prefix sums `pre`; the sharp row where `moving` is false.
    /// `POOL` false: the inlined block means.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn blur_row<const POOL: bool>(
        &self,
        m: &Motion,
        moving: bool,
        (rad, dep, pre): (&[f32], &[f32], &[f64]),
        j: usize,
        blurred: &mut [f32],
    ) {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let mut streak = StreakPieces::default();
        let mut vals = [0.0f64; MOTION_BLOCK];
        let rad_row = &rad[j * w..(j + 1) * w];
        // Sets `streak` to the streak of the pixel at `centre` of this row; false
        // where there is no blur.
        let streak_at = |streak: &mut StreakPieces, centre: usize| {
            moving
                && self
                    .streak(m, (centre.min(w - 1), j), dep[j * w + centre.min(w - 1)])
                    .is_some_and(|(mx, my)| {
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
    }
}

/// Prefix sums of one row: `p[0] = 0`, `p[i + 1] = p[i] + row[i]`.
///
/// The sums are exact in f64 whatever their order for f32 levels of at least 2^-12 (every
/// lit surface's are; every partial sum below 2^18 is then a multiple of the f64 unit
/// there), so the
/// row is summed as four independent quarters, which pipeline, and the quarters' totals
/// are then added on: the same bits as one running sum, a quarter of its latency chain.
pub(super) fn row_prefix(row: &[f32], p: &mut [f64]) {
    row_prefix_inline(row, p);
}

/// [`row_prefix`], inlined (into the renderer's x86-64-v3 build, where it then runs with
/// the wider vectors).
#[inline(always)]
pub(super) fn row_prefix_inline(row: &[f32], p: &mut [f64]) {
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

#[cfg(test)]
mod tests {
    use super::*;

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
