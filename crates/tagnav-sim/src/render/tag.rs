//! Tag shading: where a ray meets a tag, and the tag's box-filtered printed bitmap there.
//!
//! A tag is a planar square in front of its face. For an undistorted camera a tag's plane
//! is reached through a homography from the pixel (`TagHomography`, see `view`), and a tag
//! can be hit only inside its projected box (clipped at the near plane).
//!
//! Tags are box-filtered analytically: the pixel's footprint on the tag plane (from the
//! rays through the neighbouring pixels, or the homography's Jacobian) is taken as a box in
//! cell units, and the bitmap is integrated over it exactly through its summed-area table
//! (the integral of a piecewise-constant cell image is bilinear inside each cell). The box
//! is symmetric about the pixel's centre ray, so a straight edge's 50 % level falls exactly
//! on the edge: the corners sit where the camera model projects them. A tag's outline is
//! blended with the surface behind it by the box's coverage:
//! `radiance = (black cover + (white - black) whiteness) irradiance + (1 - cover) base`.

use super::fast_math::ffloor;
use super::shade::Sample;
use super::surface::SurfaceId;
use super::view::View;
use super::Renderer;
use crate::world::{printed_width, Light};
use crate::SimError;
use nalgebra::{Matrix3, Point3, Vector3};
use tagnav_core::MappedTag;

/// Albedo of a tag's white cells (matte paper).
pub const TAG_WHITE: f64 = 0.85;
/// Albedo of a tag's black cells (laser toner).
pub const TAG_BLACK: f64 = 0.06;

/// A tag prepared for rendering.
pub(super) struct RTag {
    pub(super) tag_from_map_r: Matrix3<f64>,
    pub(super) tag_from_map_t: Vector3<f64>,
    /// Plane normal (map) and a point on it.
    pub(super) normal: Vector3<f64>,
    pub(super) origin: Point3<f64>,
    /// Half the printed width (m).
    pub(super) half: f64,
    /// Cell edge (m).
    pub(super) cell: f64,
    /// Cells across.
    pub(super) n: usize,
    /// Summed-area table of white fraction, `(n+1) x (n+1)`.
    pub(super) sat: Vec<f64>,
    /// Each cell's whiteness (0 or 1), `n x n`.
    pub(super) cells: Vec<f64>,
    pub(super) printed_corners: [Point3<f64>; 4],
    pub(super) irradiance: f64,
}

impl RTag {
    /// Prepares tag `t` (its bitmap's summed-area table, its plane, its printed corners)
    /// under the world's `light`.
    pub(super) fn new(t: &MappedTag, light: &Light) -> Result<Self, SimError> {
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
        Ok(RTag {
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
        })
    }

    /// Integral of whiteness over `[0,x] x [0,y]` (cell units, clamped).
    pub(super) fn s(&self, x: f64, y: f64) -> f64 {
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
    pub(super) fn white_sat(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        self.s(x1, y1) - self.s(x0, y1) - self.s(x1, y0) + self.s(x0, y0)
    }
    /// Mean whiteness and tag coverage over the box centred at cell coords `(x, y)` with
    /// half-extents `(hx, hy)`.
    pub(super) fn box_filter(&self, x: f64, y: f64, hx: f64, hy: f64) -> (f64, f64) {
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
    pub(super) fn cell_coords(&self, p: &Point3<f64>) -> (f64, f64) {
        let l = self.tag_from_map_r * p.coords + self.tag_from_map_t;
        ((l.x + self.half) / self.cell, (self.half - l.y) / self.cell)
    }
    /// Ray parameter of the hit with the tag plane (front side only).
    #[inline]
    pub(super) fn plane_t(&self, c: &Point3<f64>, d: &Vector3<f64>) -> Option<f64> {
        let den = self.normal.dot(d);
        if den >= -1e-12 {
            return None;
        }
        let t = self.normal.dot(&(self.origin - c)) / den;
        (t > 0.0).then_some(t)
    }
}

impl Renderer {
    /// Per tag, the bits of a pixel's level (radiance times `scale`) wholly inside one
    /// black and one white cell, as [`Renderer::tag_over`] computes it (coverage 1).
    pub(super) fn pure_cell_bits(&self, scale: f32) -> Vec<[u32; 2]> {
        self.tags
            .iter()
            .map(|t| {
                [0.0, 1.0].map(|white: f64| {
                    let albedo_sum = TAG_BLACK * 1.0 + (TAG_WHITE - TAG_BLACK) * white;
                    ((albedo_sum * t.irradiance) as f32 * scale).to_bits()
                })
            })
            .collect()
    }

    /// Where the ray of pixel `(u, v)` meets tag `k`'s plane from its front side: the ray
    /// parameter and the cell coordinates (through the tag's homography for an
    /// undistorted camera, else by intersecting the ray with the plane).
    #[inline]
    pub(super) fn tag_hit_at(
        &self,
        view: &View,
        k: usize,
        u: f64,
        v: f64,
    ) -> Option<(f64, f64, f64)> {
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
    pub(super) fn tag_cell_at(&self, view: &View, k: usize, u: f64, v: f64) -> Option<(f64, f64)> {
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
    pub(super) fn tag_over(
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
    pub(super) fn tag_over_inline(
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
            id: SurfaceId::tag(k),
            radiance,
            t,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::config::CameraSensor;
    use crate::render::Renderer;
    use crate::World;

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
}
