//! Decimation: quad detection runs on a smaller image (`quad_decimate`).
//!
//! For an integer factor `f` the decimated image keeps every `f`-th pixel of every `f`-th
//! row (point sampling, as AprilTag 3 does):
//!
//! `D(i, j) = I(f i, f j)`,  `W' = 1 + (W - 1) / f`,  `H' = 1 + (H - 1) / f`.
//!
//! Decimated pixel `i` is full-resolution pixel `f i`, so with pixel centres at `+0.5` a
//! decimated coordinate `u` maps back to `f (u - 0.5) + 0.5` ([`to_full_resolution`]).
//!
//! The factor 1.5 is special (as in AprilTag 3): each 3x3 block becomes 2x2 with the
//! weights `(4 a + 2 b + 2 d + e) / 9` for the top-left output (the corner pixel `a`, its
//! two edge neighbours `b`, `d` and the block centre `e`), and the mirrored weights for the
//! other three; coordinates scale by 1.5. Any other non-integer factor is truncated.

/// Integer step used for a decimation factor (1 for no decimation).
pub fn step(factor: f32) -> usize {
    (factor as usize).max(1)
}

/// Whether `factor` uses the 3-into-2 averaging.
pub fn is_three_halves(factor: f32) -> bool {
    factor == 1.5
}

/// Size of the decimated image.
pub fn decimated_size(width: usize, height: usize, factor: f32) -> (usize, usize) {
    if is_three_halves(factor) {
        (width / 3 * 2, height / 3 * 2)
    } else {
        let f = step(factor);
        (1 + (width - 1) / f, 1 + (height - 1) / f)
    }
}

/// Decimates `src` (`width` x `height`, row-major) into `dst` (resized, no reallocation
/// once large enough). Returns the decimated size.
pub fn decimate(
    src: &[u8],
    width: usize,
    height: usize,
    factor: f32,
    dst: &mut Vec<u8>,
) -> (usize, usize) {
    let (w, h) = decimated_size(width, height, factor);
    dst.resize(w * h, 0);
    if is_three_halves(factor) {
        for by in 0..h / 2 {
            for bx in 0..w / 2 {
                let (sx, sy) = (3 * bx, 3 * by);
                let p = |dx: usize, dy: usize| src[(sy + dy) * width + sx + dx] as u32;
                let (a, b, c) = (p(0, 0), p(1, 0), p(2, 0));
                let (d, e, f) = (p(0, 1), p(1, 1), p(2, 1));
                let (g, hh, i) = (p(0, 2), p(1, 2), p(2, 2));
                let o = 2 * by * w + 2 * bx;
                dst[o] = ((4 * a + 2 * b + 2 * d + e) / 9) as u8;
                dst[o + 1] = ((4 * c + 2 * b + 2 * f + e) / 9) as u8;
                dst[o + w] = ((4 * g + 2 * d + 2 * hh + e) / 9) as u8;
                dst[o + w + 1] = ((4 * i + 2 * f + 2 * hh + e) / 9) as u8;
            }
        }
    } else {
        let f = step(factor);
        for (y, row) in dst.chunks_exact_mut(w).enumerate() {
            let srow = &src[y * f * width..(y * f + 1) * width];
            if f == 2 {
                // The default factor: the first pixel of each source pair.
                let (pairs, last) = srow.split_at(width / 2 * 2);
                // Sixteen source bytes at a time: the even bytes of two words.
                let npairs = pairs.len() / 2;
                let groups = npairs / 8;
                for (out, src) in row[..8 * groups]
                    .chunks_exact_mut(8)
                    .zip(pairs.chunks_exact(16))
                {
                    let lo = even_bytes(crate::clusters::load8(src, 0));
                    let hi = even_bytes(crate::clusters::load8(src, 8));
                    out.copy_from_slice(&(lo | hi << 32).to_le_bytes());
                }
                for i in 8 * groups..npairs {
                    row[i] = pairs[2 * i];
                }
                if let (Some(out), Some(&v)) = (row.get_mut(width / 2), last.first()) {
                    *out = v;
                }
            } else {
                for (out, &v) in row.iter_mut().zip(srow.iter().step_by(f)) {
                    *out = v;
                }
            }
        }
    }
    (w, h)
}

/// Bytes 0, 2, 4, 6 of `x` (little-endian) packed into the low four bytes.
#[inline(always)]
fn even_bytes(x: u64) -> u64 {
    let x = x & 0x00ff_00ff_00ff_00ff;
    let x = (x | x >> 8) & 0x0000_ffff_0000_ffff;
    (x | x >> 16) & 0x0000_0000_ffff_ffff
}

/// Maps a decimated-image coordinate (pixel-corner convention) back to the full image.
pub fn to_full_resolution(u: f64, factor: f32) -> f64 {
    if is_three_halves(factor) {
        u * 1.5
    } else {
        let f = step(factor) as f64;
        f * (u - 0.5) + 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_sampling_keeps_every_second_pixel() {
        let src: Vec<u8> = (0..25).collect();
        let mut dst = Vec::new();
        assert_eq!(decimate(&src, 5, 5, 2.0, &mut dst), (3, 3));
        assert_eq!(dst, vec![0, 2, 4, 10, 12, 14, 20, 22, 24]);
        // Every width, against the definition D(i, j) = I(2 i, 2 j).
        for width in 1..60 {
            let src: Vec<u8> = (0..width * 3).map(|i| (i * 7 % 251) as u8).collect();
            let (w, h) = decimate(&src, width, 3, 2.0, &mut dst);
            assert_eq!((w, h), (1 + (width - 1) / 2, 2));
            for j in 0..h {
                for i in 0..w {
                    assert_eq!(
                        dst[j * w + i],
                        src[2 * j * width + 2 * i],
                        "{width}: {i},{j}"
                    );
                }
            }
        }
        // Centre of decimated pixel 1 is the centre of full pixel 2.
        assert_eq!(to_full_resolution(1.5, 2.0), 2.5);
    }

    #[test]
    fn three_halves_averages_blocks() {
        let src = vec![90u8; 36];
        let mut dst = Vec::new();
        assert_eq!(decimate(&src, 6, 6, 1.5, &mut dst), (4, 4));
        assert!(dst.iter().all(|&v| v == 90));
    }
}
