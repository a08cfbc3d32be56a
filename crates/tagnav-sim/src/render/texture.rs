//! Textures: the floor's tiles, the walls' panels and the background, baked into radiance
//! maps with mip levels and sampled bilinearly.
//!
//! Albedo patterns are procedural: floor tiles of [`TILE`] with grout lines, wall panels of
//! [`PANEL`] with seams and a skirting board, value noise for grain and blotches. Grout
//! lines, seams and the skirting board are box-filtered in 1D over the sample's footprint
//! (`pulse_coverage`: the exact fraction of the window `[x - f/2, x + f/2]` covered by the
//! periodic lines), and texture noise fades out as the footprint grows past its scale.
//!
//! Radiance is `albedo * irradiance` (ambient plus lamps, see `World::light`). Each map is
//! baked once per renderer at a texel of a few millimetres ([`FLOOR_TEXEL`],
//! [`WALL_TEXEL`]), its mip level `k` the box-filtered `2^k` texel; a sample takes the level
//! whose texel is at most its footprint (`floor(log2(foot / texel))`, from the exponent
//! bits) and interpolates it bilinearly. The background (a dim, slowly varying ceiling) is
//! baked over azimuth and elevation slope ([`SKY_TEXEL`]).

use super::fast_math::{ffloor, floor_small};
use super::Renderer;
use crate::world::Face;
use nalgebra::{Point2, Point3, Vector3};

/// Floor tile edge (m).
const TILE: f64 = 0.30;
/// Floor grout line width (m).
const GROUT: f64 = 0.008;
/// Wall panel width (m) and seam width (m).
const PANEL: f64 = 1.2;
const SEAM: f64 = 0.006;
/// Skirting board height (m).
const SKIRTING: f64 = 0.05;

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
pub(super) struct Texture {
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
    pub(super) fn bake(
        w: usize,
        h: usize,
        texel: f64,
        f: impl Fn(f64, f64, f64) -> f64,
    ) -> Texture {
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
    pub(super) fn sample(&self, x: f64, y: f64, foot: f64) -> f64 {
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

impl Renderer {
    /// Bakes the floor (over the world's bounds `lo..hi`), every face and the background:
    /// albedo times irradiance.
    pub(super) fn bake_textures(&mut self, lo: Point2<f64>, hi: Point2<f64>) {
        let fw = ((hi.x - lo.x) / FLOOR_TEXEL).ceil() as usize;
        let fh = ((hi.y - lo.y) / FLOOR_TEXEL).ceil() as usize;
        self.floor = Texture::bake(fw, fh, FLOOR_TEXEL, |x, y, foot| {
            let p = Point3::new(lo.x + x, lo.y + y, 0.0);
            self.floor_albedo(p.x, p.y, foot) * self.irradiance(&p, &Vector3::z())
        });
        let walls: Vec<Texture> = self
            .faces
            .iter()
            .map(|f| {
                let tw = (f.length() / WALL_TEXEL).ceil() as usize;
                let th = (f.height / WALL_TEXEL).ceil() as usize;
                let n3 = Vector3::new(f.normal.x, f.normal.y, 0.0);
                Texture::bake(tw, th, WALL_TEXEL, |s, z, foot| {
                    let q = f.a + f.direction() * s;
                    let p = Point3::new(q.x, q.y, z);
                    self.wall_albedo(f, f.perimeter_offset + s, z, foot) * self.irradiance(&p, &n3)
                })
            })
            .collect();
        self.walls = walls;
        let sw = (2.0 * std::f64::consts::PI / SKY_TEXEL).ceil() as usize;
        let sh = (2.0 * SKY_SLOPE_MAX / SKY_TEXEL).ceil() as usize;
        self.sky = Texture::bake(sw, sh, SKY_TEXEL, |x, y, _| {
            self.background_exact(x - std::f64::consts::PI, y - SKY_SLOPE_MAX)
        });
    }

    /// The irradiance at `p` on a surface of normal `n`: the world's light, times the
    /// light field across the arena where there is one (`lighting`).
    pub(super) fn irradiance(&self, p: &Point3<f64>, n: &Vector3<f64>) -> f64 {
        let e = self.light.irradiance(p, n);
        match &self.light_field {
            Some(f) => e * f.factor(p.x, p.y),
            None => e,
        }
    }

    /// The background seen along direction `d`.
    pub(super) fn background(&self, d: &Vector3<f64>) -> f64 {
        let az = d.y.atan2(d.x);
        let el = d.z / (d.x * d.x + d.y * d.y).sqrt().max(1e-9);
        self.background_at(az, el)
    }

    /// The background at azimuth `az` and elevation slope `el`: from the baked table
    /// (bilinear; it differs from [`Renderer::background_exact`] by less than 1e-4) up to
    /// slopes of [`SKY_SLOPE_MAX`], exact beyond.
    #[inline]
    pub(super) fn background_at(&self, az: f64, el: f64) -> f64 {
        if el.abs() < SKY_SLOPE_MAX {
            self.sky
                .sample(az + std::f64::consts::PI, el + SKY_SLOPE_MAX, 0.0)
        } else {
            self.background_exact(az, el)
        }
    }

    /// The background at azimuth `az` and elevation slope `el`: the far room above the
    /// walls, a dim, slowly varying ceiling.
    pub(super) fn background_exact(&self, az: f64, el: f64) -> f64 {
        0.35 + 0.08 * value_noise(az * 3.0, el * 3.0, self.texture_seed ^ 0xbeef)
    }

    /// The floor's albedo at `(x, y)` (m) over a footprint `foot` (m): tiles, grout, grain.
    #[inline]
    pub(super) fn floor_albedo(&self, x: f64, y: f64, foot: f64) -> f64 {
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

    /// Face `f`'s albedo at `along` (m from the perimeter's start) and height `z` over a
    /// footprint `foot` (m): panels, seams, blotches, grain and the skirting board.
    #[inline]
    pub(super) fn wall_albedo(&self, f: &Face, along: f64, z: f64, foot: f64) -> f64 {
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
    fn pulse_coverage_is_the_box_integral() {
        // A window wholly inside a line, wholly outside, and half over its edge.
        assert!((pulse_coverage(0.004, 0.002, 1.0, 0.01) - 1.0).abs() < 1e-12);
        assert!(pulse_coverage(0.5, 0.1, 1.0, 0.01).abs() < 1e-12);
        assert!((pulse_coverage(0.01, 0.004, 1.0, 0.01) - 0.5).abs() < 1e-9);
    }
}
