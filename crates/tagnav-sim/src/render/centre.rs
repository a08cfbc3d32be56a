//! Pass 1: the centre sample of every pixel, row by row.
//!
//! Each pixel gets the radiance (gray levels, before noise), surface id and depth of the
//! ray through its centre. A level undistorted camera shades it from its column's
//! [`LevelColumn`] and the row's [`LevelRow`] (`level`), testing the tags only where one of
//! the tag boxes spanning the row covers the column ([`RowSpans`]); any other camera casts
//! and shades each ray (`shade`). With half-rate shading the level camera's odd columns
//! and every other row come from their exact neighbours where those agree (`half_rate`).

use super::level::{Columns, LevelColumn, LevelRow};
use super::shade::store;
use super::surface::SurfaceId;
use super::view::View;
use super::Renderer;
use rayon::prelude::*;

/// Most tag boxes one row keeps apart in [`RowSpans`].
const MAX_ROW_SPANS: usize = 16;

/// The pixel spans `[x0, x1]` of the tag boxes that contain one image row, without an
/// allocation; past [`MAX_ROW_SPANS`] they become one span over the whole row (every
/// pixel of it then takes the per-column tag test: slower, the same image).
#[derive(Clone, Copy)]
pub(super) struct RowSpans {
    n: usize,
    /// Per box: the first and last column whose centre lies in its `[x0, x1]`.
    s: [(i64, i64); MAX_ROW_SPANS],
}

impl RowSpans {
    /// The spans found.
    pub(super) fn as_slice(&self) -> &[(i64, i64)] {
        &self.s[..self.n]
    }
}

/// One row of the first pass's buffers: index, radiance, surface ids, depth.
pub(super) type RowBuffers<'a> = (usize, ((&'a mut [f32], &'a mut [SurfaceId]), &'a mut [f32]));

/// One row's radiance, ids and depths.
pub(super) type Row<'a> = (&'a mut [f32], &'a mut [SurfaceId], &'a mut [f32]);

/// One pixel's radiance, id and depth.
pub(super) type Pixel<'a> = (&'a mut f32, &'a mut SurfaceId, &'a mut f32);

/// A row's radiance, ids and depths cut to exactly `w` entries (`None` if one is shorter):
/// per-pixel loops over them then need no index tests beyond their own bounds.
#[inline(always)]
pub(super) fn row_of_width<'a>(
    w: usize,
    rr: &'a mut [f32],
    ri: &'a mut [SurfaceId],
    rd: &'a mut [f32],
) -> Option<Row<'a>> {
    Some((rr.get_mut(..w)?, ri.get_mut(..w)?, rd.get_mut(..w)?))
}

/// Whether column `i` lies in one of a row's tag spans.
#[inline(always)]
pub(super) fn tag_rows(spans: &[(i64, i64)], i: usize) -> bool {
    !spans.is_empty() && {
        let i = i as i64;
        spans.iter().any(|&(lo, hi)| i >= lo && i <= hi)
    }
}

/// What pass 1 needs of a frame. `POOL` false: one thread, with the tag shading inlined
/// (the renderer's x86-64-v3 build).
pub(super) struct CentrePass<'a, const POOL: bool> {
    /// The renderer.
    pub(super) r: &'a Renderer,
    /// The frame's view.
    pub(super) view: &'a View,
    /// The column tables of a level undistorted camera.
    pub(super) columns: Option<Columns<'a>>,
    /// Radiance to gray levels.
    pub(super) scale: f32,
    /// Per tag, the bits of a pixel wholly inside one black or one white cell, as
    /// `tag_over` computes it (coverage 1).
    pub(super) pure: Vec<[u32; 2]>,
    /// Half-rate shading is on (a level camera).
    pub(super) half: bool,
    /// Image width and height.
    pub(super) w: usize,
    pub(super) h: usize,
}

impl<'a, const POOL: bool> CentrePass<'a, POOL> {
    /// The pass over the frame's buffers (`w * h` each).
    #[inline(always)]
    pub(super) fn run(
        &self,
        radiance: &mut [f32],
        ids: &mut [SurfaceId],
        depth: &mut [f32],
        one_thread: bool,
    ) {
        let w = self.w;
        if one_thread {
            // (A loop calling the inlined method, not a closure: a closure would be
            // compiled apart from the x86-64-v3 build, without its features.)
            let it = radiance
                .chunks_mut(w)
                .zip(ids.chunks_mut(w))
                .zip(depth.chunks_mut(w));
            for r in it.enumerate() {
                self.row(r);
            }
        } else {
            radiance
                .par_chunks_mut(w)
                .zip(ids.par_chunks_mut(w))
                .zip(depth.par_chunks_mut(w))
                .enumerate()
                .for_each(|r| self.row(r));
        }
        if let (true, Some(columns)) = (self.half, self.columns) {
            self.second_rows(columns.cols, radiance, ids, depth, one_thread);
        }
    }

    /// The spans of the tag boxes that contain row `v`. A tag may be hit only inside one of
    /// column i's tag boxes: with the spans `[x0, x1]` of the boxes that contain row v
    /// (found once per row), where column i's centre lies in one of them (the columns'
    /// candidate test, row by row).
    #[inline(always)]
    pub(super) fn tag_spans(&self, v: f64) -> RowSpans {
        let mut spans = RowSpans {
            n: 0,
            s: [(0, 0); MAX_ROW_SPANS],
        };
        for &(x0, y0, x1, y1) in self.view.tag_boxes.iter().flatten() {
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
                spans.s[spans.n] = (
                    super::fast_math::ceil_sat(x0 - 0.5),
                    super::fast_math::floor_sat(x1 - 0.5),
                );
                spans.n += 1;
            }
        }
        spans
    }

    /// Pixel i of a level camera's row at v: radiance (gray levels), id, depth. Each
    /// branch stores its own sample's fields (moving a `Sample` or a tuple through one
    /// variable made the compiler copy it via the stack: a store-forwarding stall per
    /// pixel).
    #[inline(always)]
    pub(super) fn exact(
        &self,
        i: usize,
        v: f64,
        lrow: &LevelRow,
        spans: &[(i64, i64)],
        cols: &[LevelColumn],
        (r, id, d): Pixel<'_>,
    ) {
        let col = &cols[i];
        let base = self.r.shade_level(&self.view.c, col, lrow, 1.0);
        if let (true, Some(columns)) = (tag_rows(spans, i), self.columns) {
            let dn = (col.dxy2 + lrow.dz2).sqrt();
            let cand = columns.cands(i);
            let u = i as f64 + 0.5;
            let s = if POOL {
                self.r.tag_over(self.view, u, v, 1.0, dn, cand, base)
            } else {
                self.r.tag_over_inline(self.view, u, v, 1.0, dn, cand, base)
            };
            store(s, self.scale, (r, id, d));
        } else {
            store(base, self.scale, (r, id, d));
        }
    }

    /// Pixel i shaded exactly where a tag box spans it, else from the level tables alone.
    #[inline(always)]
    pub(super) fn shade_pixel(
        &self,
        i: usize,
        v: f64,
        lrow: &LevelRow,
        spans: &[(i64, i64)],
        cols: &[LevelColumn],
        px: Pixel<'_>,
    ) {
        if tag_rows(spans, i) {
            self.exact(i, v, lrow, spans, cols, px);
        } else {
            store(
                self.r.shade_level(&self.view.c, &cols[i], lrow, 1.0),
                self.scale,
                px,
            );
        }
    }

    /// Row `j` (but the second rows of half-rate shading, which come after all others).
    #[inline(always)]
    fn row(&self, (j, ((rr, ri), rd)): RowBuffers<'_>) {
        let (w, view, r) = (self.w, self.view, self.r);
        let v = j as f64 + 0.5;
        let Some(columns) = self.columns else {
            for i in 0..w {
                let s = r.shade(view, i as f64 + 0.5, v, 1.0, None);
                rr[i] = s.radiance as f32 * self.scale;
                ri[i] = s.id;
                rd[i] = s.t as f32;
            }
            return;
        };
        if self.second(j) {
            return;
        }
        let (Some((rr, ri, rd)), Some(cols)) = (row_of_width(w, rr, ri, rd), columns.cols.get(..w))
        else {
            return;
        };
        let lrow = r.level_row(view, v);
        let spans = self.tag_spans(v);
        let spans = spans.as_slice();
        if !self.half {
            for i in 0..w {
                self.exact(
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
            self.shade_pixel(
                i,
                v,
                &lrow,
                spans,
                cols,
                (&mut rr[i], &mut ri[i], &mut rd[i]),
            );
        }
        if w % 2 == 0 {
            self.exact(
                w - 1,
                v,
                &lrow,
                spans,
                cols,
                (&mut rr[w - 1], &mut ri[w - 1], &mut rd[w - 1]),
            );
        }
        self.fill_odd((rr, ri, rd), v, &lrow, spans, cols, false);
    }
}
