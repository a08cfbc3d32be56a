//! Edge supersampling: the pixels where the surface under them changes.
//!
//! Where the surface under a pixel changes (silhouettes, the floor line, a tag's outline
//! against another surface), the pixel is supersampled on an `n x n` grid
//! (`CameraSensor::edge_supersampling`), unless the grid's samples all meet the centre's
//! surface (the change is in the neighbour: its centre sample stands, as inside any
//! surface). A tag's outline against its own face is not resampled: the tag shading has
//! already blended it by its coverage.
//!
//! This pass also builds the row prefix sums the motion blur integrates (`motion_blur`),
//! each row's once it is final.

use super::level::{LevelColumn, LevelRow};
use super::motion_blur::{row_prefix, row_prefix_inline};
use super::surface::SurfaceId;
use super::view::View;
use super::Renderer;
use rayon::prelude::*;

impl Renderer {
    /// Pass 2: supersamples the rows of `radiance` (`n > 1`; `ids` the first pass's
    /// surfaces) and, when `moving`, fills each row's prefix sums in `prefix` (rows of
    /// `w + 1`) from the final row. `POOL` false: one thread, with the inlined prefix sums.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn supersample_pass<const POOL: bool>(
        &self,
        view: &View,
        sub_cols: &[LevelColumn],
        ids: &[SurfaceId],
        n: usize,
        scale: f32,
        moving: bool,
        radiance: &mut [f32],
        prefix: &mut [f64],
    ) {
        let w = self.camera.width as usize;
        // (Scratch rows per worker: `for_each_init`.)
        let fix = |flags: &mut Vec<u16>, (j, (rr, pp)): (usize, (&mut [f32], &mut [f64]))| {
            if n > 1 {
                self.supersample_row(view, sub_cols, ids, j, n, scale, rr, flags);
            }
            if moving {
                if POOL {
                    row_prefix(rr, pp);
                } else {
                    row_prefix_inline(rr, pp);
                }
            }
        };
        if !POOL || self.sensor.threads == 1 {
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

    /// Pass 2 for row `j`: every pixel whose surface differs from a neighbour's (other
    /// than a tag's outline against its own face, already blended by its coverage) gets
    /// the mean of an `n x n` grid of samples (times `scale`), unless every sample of that
    /// grid meets the centre sample's surface (the edge is in the neighbour). `flags`:
    /// scratch.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn supersample_row(
        &self,
        view: &View,
        sub_cols: &[LevelColumn],
        ids: &[SurfaceId],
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
            differs_from(id, [l, r, up[i], down[i]])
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
                *f = differs_from(id, [l, r, u, d]);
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
            let other = |o: SurfaceId| {
                o != id && !(id.is_tag() && o.is_face()) && !(o.is_tag() && id.is_face())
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
    pub(super) fn sub_samples_see_only(
        &self,
        view: &View,
        sub_cols: &[LevelColumn],
        i: usize,
        j: usize,
        n: usize,
        id: SurfaceId,
    ) -> bool {
        if !view.level_columns || id.is_tag() {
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

    /// The mean radiance of pixel `(i, j)` sampled on an `n x n` grid. Kept out of line so
    /// the edge scan that calls it for a few pixels stays a tight loop.
    #[inline(never)]
    pub(super) fn supersample(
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
}

/// Nonzero exactly when one of the neighbours `n` has another surface than `id` (bits, so
/// that a loop of it vectorizes).
#[inline(always)]
fn differs_from(id: SurfaceId, n: [SurfaceId; 4]) -> u16 {
    let id = id.bits();
    (n[0].bits() ^ id) | (n[1].bits() ^ id) | (n[2].bits() ^ id) | (n[3].bits() ^ id)
}
