//! Half-rate shading: a level camera's pixels between two agreeing exact samples.
//!
//! Walls and floor are baked radiance maps sampled bilinearly, mostly magnified (a texel
//! covers a few pixels), so the texture between two pixels two apart is close to their
//! mean. With `CameraSensor::half_rate_shading` a level camera shades the even columns of a
//! row and gives an odd pixel `(r_{i-1} + r_{i+1}) / 2` when both neighbours show the same
//! wall, floor or background, no tag box covers it, `|r_{i-1} - r_{i+1}| <`
//! [`HALF_RATE_MAX_STEP`] gray levels (a step between them is shaded: an interpolated pixel
//! is off by at most half a step) and `|r_{i-3} - r_{i-1} - r_{i+1} + r_{i+3}| <`
//! [`HALF_RATE_MAX_CURVATURE`] (a thin line between them shows in the second difference);
//! every other row (3, 5, .., h - 5) of walls and background is then filled the same way
//! from the rows above and below (not the floor, whose grout lines at a grazing angle are
//! thinner than two rows), and what is left of such a row's odd columns along the row as
//! before. A tag pixel between two exact samples (along the row, or down the column in the
//! second rows) takes their value when both are bit for bit one whole cell's colour, the
//! tag's projected cells are at least [`TAG_FILL_MIN_CELL_PX`] wide (a cell of the other
//! colour would have to fit under one pixel between them) and no other tag's box spans the
//! column. Everything else is shaded exactly. (What half-rate shading cannot see is a
//! surface narrower than about two pixels standing between two samples of another: the
//! worlds' obstacles are centimetres wide, many pixels at the laser's range.)

use super::centre::{row_of_width, tag_rows, CentrePass, Row, RowBuffers};
use super::level::{LevelColumn, LevelRow};
use super::surface::SurfaceId;
use rayon::prelude::*;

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
pub(super) const TAG_FILL_MIN_CELL_PX: f64 = 3.0;

/// The even rows of the frame's radiance, ids and depths (row `2 m` is entry `m`).
type EvenRows<'a> = (&'a [&'a [f32]], &'a [&'a [SurfaceId]], &'a [&'a [f32]]);

/// The rows above and below a second row (`j - 3`, `j - 1`, `j + 1`, `j + 3` for the
/// radiance, `j - 1` and `j + 1` for ids and depths), each exactly `w` long.
struct Neighbours<'a> {
    up3: &'a [f32],
    up: &'a [f32],
    down: &'a [f32],
    down3: &'a [f32],
    id_up: &'a [SurfaceId],
    id_down: &'a [SurfaceId],
    d_up: &'a [f32],
    d_down: &'a [f32],
}

impl<const POOL: bool> CentrePass<'_, POOL> {
    /// Whether row `j` is a second row (filled after the others, down the columns).
    #[inline(always)]
    pub(super) fn second(&self, j: usize) -> bool {
        self.half && j % 2 == 1 && j >= 3 && j + 3 < self.h
    }

    /// A tag pixel between two exact samples `a`, `b` of tag `id` may take their value
    /// when both are one whole cell's colour, the tag's cells are wide enough here
    /// (`View::tag_fill`) and no other tag's box spans column i.
    #[inline(always)]
    fn tag_copy(&self, i: usize, id: SurfaceId, a: f32, b: f32) -> bool {
        let k = id.tag_index();
        a.to_bits() == b.to_bits()
            && self.view.tag_fill.get(k).copied().unwrap_or(false)
            && self.pure.get(k).is_some_and(|p| p.contains(&a.to_bits()))
            && self.columns.is_some_and(|c| c.one_tag(i))
    }

    /// The odd columns of row v once its even columns are final (all of them, or those
    /// marked PENDING): a pixel between two samples of one wall, floor or background,
    /// with no tag box over it, takes their mean where the texture is smooth there
    /// (`half_rate_smooth`); the others are shaded.
    #[inline(always)]
    pub(super) fn fill_odd(
        &self,
        (rr, ri, rd): Row<'_>,
        v: f64,
        lrow: &LevelRow,
        spans: &[(i64, i64)],
        cols: &[LevelColumn],
        pending_only: bool,
    ) {
        let w = self.w;
        let Some((rr, ri, rd)) = row_of_width(w, rr, ri, rd) else {
            return;
        };
        // Odd i = 2 k + 1 < w - 1 (a counted loop: `step_by` added its own tests).
        for k in 0..w.saturating_sub(1) / 2 {
            let i = 2 * k + 1;
            if pending_only && ri[i] != SurfaceId::PENDING {
                continue;
            }
            let id = ri[i - 1];
            let smooth =
                i >= 3 && i + 3 < w && half_rate_smooth(rr[i - 3], rr[i - 1], rr[i + 1], rr[i + 3]);
            if smooth && id == ri[i + 1] && !id.is_tag() && !tag_rows(spans, i) {
                rr[i] = 0.5 * (rr[i - 1] + rr[i + 1]);
                ri[i] = id;
                rd[i] = 0.5 * (rd[i - 1] + rd[i + 1]);
            } else if id.is_tag()
                && id != SurfaceId::PENDING
                && id == ri[i + 1]
                && self.tag_copy(i, id, rr[i - 1], rr[i + 1])
            {
                rr[i] = rr[i - 1];
                ri[i] = id;
                rd[i] = 0.5 * (rd[i - 1] + rd[i + 1]);
            } else {
                self.shade_pixel(
                    i,
                    v,
                    lrow,
                    spans,
                    cols,
                    (&mut rr[i], &mut ri[i], &mut rd[i]),
                );
            }
        }
    }

    /// The second rows, the same way down the columns: the mean of the rows above and
    /// below where they agree, else shaded. Walls and background only: the floor's grout
    /// lines, seen at a grazing angle, are thinner than two rows.
    #[inline(always)]
    pub(super) fn second_rows(
        &self,
        cols: &[LevelColumn],
        radiance: &mut [f32],
        ids: &mut [SurfaceId],
        depth: &mut [f32],
        one_thread: bool,
    ) {
        let w = self.w;
        // The second rows are odd and read only even rows: each buffer is split
        // into its even rows (shared) and its odd rows (written in place).
        let (rad, mut odd_r) = split_rows(radiance, w);
        let (idr, mut odd_i) = split_rows(ids, w);
        let (dep, mut odd_d) = split_rows(depth, w);
        // Odd row 2 m + 1 is `odd_*[m]`: the second rows 2 q + 3 are m = 1 ..= rows.
        let rows = (3..self.h).filter(|&j| self.second(j)).count();
        let m = 1..rows + 1;
        let even = (&rad[..], &idr[..], &dep[..]);
        if one_thread {
            // (A loop, not a closure: see `CentrePass::run`.)
            let it = odd_r
                .drain(m.clone())
                .zip(odd_i.drain(m.clone()))
                .zip(odd_d.drain(m))
                .enumerate();
            for r in it {
                self.second_row_at(cols, even, r);
            }
        } else {
            odd_r
                .par_drain(m.clone())
                .zip(odd_i.par_drain(m.clone()))
                .zip(odd_d.par_drain(m))
                .enumerate()
                .for_each(|r| self.second_row_at(cols, even, r));
        }
    }

    /// Second row `2 q + 3` from the even rows `(rad, idr, dep)` (row `2 m` is entry `m`).
    #[inline(always)]
    fn second_row_at(
        &self,
        cols: &[LevelColumn],
        (rad, idr, dep): EvenRows<'_>,
        (q, ((or, oi), od)): RowBuffers<'_>,
    ) {
        let w = self.w;
        // Even row 2 m is `rad[m]`: rows j - 3, j - 1, j + 1, j + 3 are
        // m = q .. q + 3. (All of exactly `w`: the index tests follow from the loops'.)
        let (Some(up3), Some(up), Some(down), Some(down3)) = (
            rad[q].get(..w),
            rad[q + 1].get(..w),
            rad[q + 2].get(..w),
            rad[q + 3].get(..w),
        ) else {
            return;
        };
        let (Some(id_up), Some(id_down), Some(d_up), Some(d_down)) = (
            idr[q + 1].get(..w),
            idr[q + 2].get(..w),
            dep[q + 1].get(..w),
            dep[q + 2].get(..w),
        ) else {
            return;
        };
        let nb = Neighbours {
            up3,
            up,
            down,
            down3,
            id_up,
            id_down,
            d_up,
            d_down,
        };
        self.second_row(2 * q + 3, cols, (or, oi, od), &nb);
    }

    /// Second row `j` from its neighbour rows `nb`.
    #[inline(always)]
    fn second_row(&self, j: usize, cols: &[LevelColumn], (or, oi, od): Row<'_>, nb: &Neighbours) {
        let w = self.w;
        let v = j as f64 + 0.5;
        let lrow = self.r.level_row(self.view, v);
        let spans = self.tag_spans(v);
        let spans = spans.as_slice();
        let (Some((or, oi, od)), Some(cols)) = (row_of_width(w, or, oi, od), cols.get(..w)) else {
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
            .zip(nb.up3.iter().zip(nb.up).zip(nb.down.iter().zip(nb.down3)))
            .zip(
                nb.id_up
                    .iter()
                    .zip(nb.id_down)
                    .zip(nb.d_up.iter().zip(nb.d_down)),
            );
        for ((((r, id_out), d), ((&a3, &a), (&b, &b3))), ((&iu, &idn), (&du, &dd))) in it {
            let ok = half_rate_smooth_mask(a3, a, b, b3)
                & (iu == idn)
                & (iu != SurfaceId::FLOOR)
                & !iu.is_tag();
            *r = 0.5 * (a + b);
            *d = 0.5 * (du + dd);
            *id_out = if ok { iu } else { SurfaceId::UNDECIDED };
        }
        for &(lo, hi) in spans {
            let lo = lo.clamp(0, w as i64) as usize;
            let hi = hi.saturating_add(1).clamp(0, w as i64) as usize;
            if lo < hi {
                oi[lo..hi].fill(SurfaceId::UNDECIDED);
            }
        }
        for i in 0..w {
            if oi[i] != SurfaceId::UNDECIDED {
                continue;
            }
            let id = nb.id_up[i];
            let smooth = half_rate_smooth(nb.up3[i], nb.up[i], nb.down[i], nb.down3[i]);
            if smooth
                && id == nb.id_down[i]
                && id != SurfaceId::FLOOR
                && !id.is_tag()
                && !tag_rows(spans, i)
            {
                or[i] = 0.5 * (nb.up[i] + nb.down[i]);
                oi[i] = id;
                od[i] = 0.5 * (nb.d_up[i] + nb.d_down[i]);
            } else if id.is_tag()
                && id == nb.id_down[i]
                && self.tag_copy(i, id, nb.up[i], nb.down[i])
            {
                or[i] = nb.up[i];
                oi[i] = id;
                od[i] = 0.5 * (nb.d_up[i] + nb.d_down[i]);
            } else if i % 2 == 1 && i + 1 < w {
                // Left for `fill_odd` (its neighbours i +- 1, i +- 3 are even
                // columns, final after this loop).
                oi[i] = SurfaceId::PENDING;
            } else {
                self.shade_pixel(
                    i,
                    v,
                    &lrow,
                    spans,
                    cols,
                    (&mut or[i], &mut oi[i], &mut od[i]),
                );
            }
        }
        // The rest of the odd columns (the floor, mostly) as in the other rows.
        self.fill_odd((or, oi, od), v, &lrow, spans, cols, true);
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
