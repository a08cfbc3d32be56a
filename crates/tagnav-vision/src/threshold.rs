//! Adaptive threshold (AprilTag 2, section III-A).
//!
//! The image is cut into 4x4-pixel tiles; each tile `t` gets its extrema
//! `max_t = max I`, `min_t = min I` over its 16 pixels, which are then dilated/eroded over
//! the 3x3 tile neighbourhood (`Max_t = max_{t' in N(t)} max_t'`,
//! `Min_t = min_{t' in N(t)} min_t'`) so that neighbouring tiles agree near edges. Pixel
//! `p` of tile `t` becomes
//!
//! * unknown (127) when `Max_t - Min_t < min_white_black_diff` (too little contrast),
//! * white (255) when `I(p) > Min_t + (Max_t - Min_t) / 2` (integer division),
//! * black (0) otherwise.
//!
//! Pixels right of / below the last whole tile use the nearest tile. With `deglitch`, the
//! result is closed with a 3x3 max filter followed by a 3x3 min filter.

/// Unknown (low-contrast) pixel.
pub const UNKNOWN: u8 = 127;
/// White pixel.
pub const WHITE: u8 = 255;
/// Black pixel.
pub const BLACK: u8 = 0;
/// Tile edge in pixels.
pub const TILE: usize = 4;

/// Reusable buffers of the threshold stage.
#[derive(Debug, Default)]
pub struct ThresholdScratch {
    tile_min: Vec<u8>,
    tile_max: Vec<u8>,
    min3: Vec<u8>,
    max3: Vec<u8>,
    tmp: Vec<u8>,
}

/// Thresholds `img` (`w` x `h`) into `out` (resized to `w * h`).
pub fn threshold(
    img: &[u8],
    w: usize,
    h: usize,
    min_white_black_diff: u8,
    deglitch: bool,
    pool: Option<&rayon::ThreadPool>,
    scratch: &mut ThresholdScratch,
    out: &mut Vec<u8>,
) {
    out.resize(w * h, UNKNOWN);
    let tw = w / TILE;
    let th = h / TILE;
    if tw == 0 || th == 0 {
        out.fill(UNKNOWN);
        return;
    }
    let s = scratch;
    tile_extrema(img, w, tw, th, &mut s.tile_min, &mut s.tile_max);
    neighbourhood(&s.tile_min, &s.tile_max, tw, th, &mut s.min3, &mut s.max3);
    let (min3, max3) = (&s.min3[..], &s.max3[..]);
    let diff = min_white_black_diff as i32;
    // Per tile row, the threshold and the unknown mask of every column; then one
    // branch-free pass per pixel row.
    let classify_rows = |y0: usize, rows: &mut [u8]| {
        let mut thr = vec![0u8; w];
        let mut unk = vec![0u8; w];
        let mut last_ty = usize::MAX;
        for (dy, orow) in rows.chunks_exact_mut(w).enumerate() {
            let y = y0 + dy;
            let ty = (y / TILE).min(th - 1);
            if ty != last_ty {
                last_ty = ty;
                for tx in 0..tw {
                    let lo = min3[ty * tw + tx] as i32;
                    let hi = max3[ty * tw + tx] as i32;
                    let x0 = tx * TILE;
                    let x1 = if tx + 1 == tw { w } else { x0 + TILE };
                    let (t, u) = if hi - lo < diff {
                        (255u8, 0xFFu8)
                    } else {
                        ((lo + (hi - lo) / 2) as u8, 0u8)
                    };
                    // (A whole tile as one 4-byte store each: `fill` of a runtime length
                    // is a library call.)
                    if x1 - x0 == TILE {
                        thr[x0..x0 + TILE].copy_from_slice(&[t; TILE]);
                        unk[x0..x0 + TILE].copy_from_slice(&[u; TILE]);
                    } else {
                        thr[x0..x1].fill(t);
                        unk[x0..x1].fill(u);
                    }
                }
            }
            let irow = &img[y * w..(y + 1) * w];
            for (((o, &i), &t), &u) in orow.iter_mut().zip(irow).zip(&thr).zip(&unk) {
                let white = ((i > t) as u8).wrapping_neg();
                *o = (white & !u) | (UNKNOWN & u);
            }
        }
    };
    match pool {
        Some(pool) => {
            let band = (h / (4 * pool.current_num_threads().max(1))).max(TILE) / TILE * TILE;
            pool.install(|| {
                use rayon::prelude::*;
                out.par_chunks_mut(band * w)
                    .enumerate()
                    .for_each(|(i, rows)| classify_rows(i * band, rows));
            });
        }
        None => classify_rows(0, out),
    }
    if deglitch {
        close3x3(out, w, h, &mut s.tmp);
    }
}

fn tile_extrema(
    img: &[u8],
    w: usize,
    tw: usize,
    th: usize,
    tmin: &mut Vec<u8>,
    tmax: &mut Vec<u8>,
) {
    tmin.clear();
    tmin.resize(tw * th, 255);
    tmax.clear();
    tmax.resize(tw * th, 0);
    let n = tw * TILE;
    let mut cmin = vec![0u8; n];
    let mut cmax = vec![0u8; n];
    for ty in 0..th {
        // Column extrema over the tile's four rows (element-wise, vectorises), then the
        // extrema of each group of four columns.
        let r0 = &img[(ty * TILE) * w..][..n];
        cmin.copy_from_slice(r0);
        cmax.copy_from_slice(r0);
        for dy in 1..TILE {
            let r = &img[(ty * TILE + dy) * w..][..n];
            for ((lo, hi), &v) in cmin.iter_mut().zip(cmax.iter_mut()).zip(r) {
                *lo = (*lo).min(v);
                *hi = (*hi).max(v);
            }
        }
        let mins = &mut tmin[ty * tw..(ty + 1) * tw];
        let maxs = &mut tmax[ty * tw..(ty + 1) * tw];
        for (((lo, hi), a), b) in mins
            .iter_mut()
            .zip(maxs.iter_mut())
            .zip(cmin.chunks_exact(TILE))
            .zip(cmax.chunks_exact(TILE))
        {
            *lo = a[0].min(a[1]).min(a[2].min(a[3]));
            *hi = b[0].max(b[1]).max(b[2].max(b[3]));
        }
    }
}

fn neighbourhood(
    tmin: &[u8],
    tmax: &[u8],
    tw: usize,
    th: usize,
    min3: &mut Vec<u8>,
    max3: &mut Vec<u8>,
) {
    min3.clear();
    min3.resize(tw * th, 255);
    max3.clear();
    max3.resize(tw * th, 0);
    for ty in 0..th {
        let y0 = ty.saturating_sub(1);
        let y1 = (ty + 1).min(th - 1);
        for tx in 0..tw {
            let x0 = tx.saturating_sub(1);
            let x1 = (tx + 1).min(tw - 1);
            let (mut lo, mut hi) = (255u8, 0u8);
            for yy in y0..=y1 {
                for xx in x0..=x1 {
                    lo = lo.min(tmin[yy * tw + xx]);
                    hi = hi.max(tmax[yy * tw + xx]);
                }
            }
            min3[ty * tw + tx] = lo;
            max3[ty * tw + tx] = hi;
        }
    }
}

/// 3x3 max filter then 3x3 min filter on the interior pixels.
fn close3x3(img: &mut [u8], w: usize, h: usize, tmp: &mut Vec<u8>) {
    if w < 3 || h < 3 {
        return;
    }
    tmp.clear();
    tmp.extend_from_slice(img);
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let mut m = 0;
            for yy in y - 1..=y + 1 {
                for xx in x - 1..=x + 1 {
                    m = m.max(img[yy * w + xx]);
                }
            }
            tmp[y * w + x] = m;
        }
    }
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let mut m = 255;
            for yy in y - 1..=y + 1 {
                for xx in x - 1..=x + 1 {
                    m = m.min(tmp[yy * w + xx]);
                }
            }
            img[y * w + x] = m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_a_step_and_leaves_flat_areas_unknown() {
        let (w, h) = (32, 8);
        // Flat grey on the left, a black/white step on the right.
        let img: Vec<u8> = (0..w * h)
            .map(|i| match i % w {
                x if x < 12 => 100,
                x if x < 22 => 20,
                _ => 230,
            })
            .collect();
        let mut out = Vec::new();
        let mut s = ThresholdScratch::default();
        threshold(&img, w, h, 5, false, None, &mut s, &mut out);
        assert_eq!(out[0], UNKNOWN);
        assert_eq!(out[3 * w + 18], BLACK);
        assert_eq!(out[3 * w + 25], WHITE);
        // Next to the dark band the flat grey is classified against its neighbourhood's
        // extrema (20..100, threshold 60): white.
        assert_eq!(out[3 * w + 9], WHITE);
        let mut par = Vec::new();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        threshold(&img, w, h, 5, false, Some(&pool), &mut s, &mut par);
        assert_eq!(par, out);
    }
}
