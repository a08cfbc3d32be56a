//! Edge refinement on the full-resolution image (AprilTag 3's `refine_edges`).
//!
//! Quads found on a decimated image are only as precise as its pixels. Each edge
//! `a -> b` (length `L`) is re-estimated from `m = max(16, L / 8)` samples
//! `x_s = a + t_s (b - a)`, `t_s = (s + 1) / (m + 1)` (the corners themselves, the least
//! reliable points, are avoided). Along the edge normal `n` (pointing to the white side)
//! the search offsets `k in [-r, r]`, `r = decimate + 1`, step 1/4, are scored by the
//! intensity difference `d_k = I(x_s + (k + 1) n) - I(x_s + (k - 1) n)` (nearest pixel);
//! offsets with `d_k < 0` (the wrong direction) are skipped, the rest vote with weight
//! `d_k^2`, and the edge point is `x_s + (sum w_k k / sum w_k) n`. The edge is the
//! least-squares line through its edge points (normal = eigenvector of the smallest
//! eigenvalue of their covariance) and each corner is the intersection of its two edges.

use crate::quads::{intersect, Line};

/// Marks a sample outside the image.
const NO_PIXEL: i32 = i32::MIN;

/// Refines the corners `p` (full-resolution pixel-corner coordinates, clockwise on screen)
/// in place on `img` (`w` x `h`). With `fast_path`, runs the x86-64-v3 build where the CPU
/// has it ([`tagnav_core::simd`]): the same arithmetic, so the same corners bit for bit.
pub fn refine_edges(
    p: &mut [[f64; 2]; 4],
    reversed_border: bool,
    img: &[u8],
    w: usize,
    h: usize,
    decimate: f64,
    fast_path: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if fast_path && tagnav_core::simd::has_x86_64_v3() {
        // SAFETY: the CPU has the x86-64-v3 features `refine_v3` is compiled for (checked
        // above).
        #[allow(unsafe_code)]
        return unsafe { refine_v3(p, reversed_border, img, w, h, decimate) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = fast_path;
    refine(p, reversed_border, img, w, h, decimate);
}

tagnav_core::x86_64_v3! {
    /// [`refine_edges`] compiled for x86-64-v3.
    unsafe fn refine_v3(
        p: &mut [[f64; 2]; 4],
        reversed_border: bool,
        img: &[u8],
        w: usize,
        h: usize,
        decimate: f64,
    ) {
        refine(p, reversed_border, img, w, h, decimate);
    }
}

/// The refinement itself (inlined into both builds).
#[inline(always)]
fn refine(
    p: &mut [[f64; 2]; 4],
    reversed_border: bool,
    img: &[u8],
    w: usize,
    h: usize,
    decimate: f64,
) {
    let mut lines = [Line::ZERO; 4];
    // Intensities along one sample's normal (`NO_PIXEL` outside the image), written
    // before they are read at every sample, so set up once per quad.
    let mut vals = [NO_PIXEL; 4 * (crate::config::MAX_DECIMATE as usize + 1) * 2 + 9];
    for edge in 0..4 {
        let a = p[edge];
        let b = p[(edge + 1) % 4];
        let mut nx = b[1] - a[1];
        let mut ny = a[0] - b[0];
        let len = (nx * nx + ny * ny).sqrt();
        if len.is_nan() || len <= 0.0 {
            return;
        }
        nx /= len;
        ny /= len;
        if reversed_border {
            nx = -nx;
            ny = -ny;
        }
        let m = ((len / 8.0) as usize).max(16);
        let range = decimate + 1.0;
        let (mut sx, mut sy, mut sxx, mut sxy, mut syy, mut cnt) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        // Nearest pixel (floor) of `(x, y)`, or NO_PIXEL off the image. The range test
        // in floats comes first (`floor(x) < w` exactly when `x < w` for `x >= 0`), so the
        // conversions need no saturation, and go through `i64` (one instruction; `as usize`
        // is a longer unsigned sequence), the same value.
        let (wf, hf) = (w as f64, h as f64);
        let pixel = |x: f64, y: f64| -> i32 {
            if x >= 0.0 && y >= 0.0 && x < wf && y < hf {
                img[(y as i64 as usize) * w + x as i64 as usize] as i32
            } else {
                NO_PIXEL
            }
        };
        for s in 0..m {
            let t = (s + 1) as f64 / (m + 1) as f64;
            let x0 = t * a[0] + (1.0 - t) * b[0];
            let y0 = t * a[1] + (1.0 - t) * b[1];
            let (mut mn, mut mw) = (0.0, 0.0);
            // Intensities at the offsets -r-1 .. r+1 in quarter pixels (each is used by
            // two differences: as the outer sample of one offset and the inner of another).
            let steps = (range * 4.0) as i32;
            let taps = (2 * steps + 9) as usize;
            for (t, v) in vals.iter_mut().take(taps).enumerate() {
                let off = (t as i32 - steps - 4) as f64 * 0.25;
                *v = pixel(x0 + off * nx, y0 + off * ny);
            }
            for k in -steps..=steps {
                let off = k as f64 * 0.25;
                let base = (k + steps + 4) as usize;
                let (g1, g2) = (vals[base + 4], vals[base - 4]);
                if g1 == NO_PIXEL || g2 == NO_PIXEL || g1 < g2 {
                    continue;
                }
                let wgt = ((g1 - g2) * (g1 - g2)) as f64;
                mn += wgt * off;
                mw += wgt;
            }
            if mw == 0.0 {
                continue;
            }
            let off = mn / mw;
            let (bx, by) = (x0 + off * nx, y0 + off * ny);
            sx += bx;
            sy += by;
            sxx += bx * bx;
            sxy += bx * by;
            syy += by * by;
            cnt += 1.0;
        }
        if cnt < 2.0 {
            return;
        }
        let (ex, ey) = (sx / cnt, sy / cnt);
        let cxx = sxx / cnt - ex * ex;
        let cxy = sxy / cnt - ex * ey;
        let cyy = syy / cnt - ey * ey;
        // Normal angle: the direction minimising the spread.
        let theta = 0.5 * (-2.0 * cxy).atan2(cyy - cxx);
        lines[edge] = Line {
            px: ex,
            py: ey,
            nx: theta.cos(),
            ny: theta.sin(),
        };
    }
    // Corner i joins edge i-1 (p[i-1] -> p[i]) and edge i (p[i] -> p[i+1]).
    let old = *p;
    for i in 0..4 {
        match intersect(&lines[(i + 3) % 4], &lines[i]) {
            Some(c) => p[i] = c,
            None => p[i] = old[i],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snaps_a_rough_quad_to_the_true_edges() {
        // A black square [20, 60) x [25, 65) on white, blurred a little by a linear ramp.
        let (w, h) = (90, 90);
        let img: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                let d = (x - 20.0).min(60.0 - x).min(y - 25.0).min(65.0 - y);
                (128.0 - 100.0 * d.clamp(-1.0, 1.0)) as u8
            })
            .collect();
        let rough = [[21.0, 24.2], [59.2, 25.8], [60.8, 64.0], [19.3, 65.7]];
        let mut p = rough;
        refine_edges(&mut p, false, &img, w, h, 2.0, false);
        // The x86-64-v3 build (where this CPU has it) gives the same corners, bit for bit.
        let mut fast = rough;
        refine_edges(&mut fast, false, &img, w, h, 2.0, true);
        assert_eq!(
            p.map(|c| c.map(f64::to_bits)),
            fast.map(|c| c.map(f64::to_bits))
        );
        let want = [[20.0, 25.0], [60.0, 25.0], [60.0, 65.0], [20.0, 65.0]];
        for i in 0..4 {
            let d = ((p[i][0] - want[i][0]).powi(2) + (p[i][1] - want[i][1]).powi(2)).sqrt();
            assert!(d < 0.3, "corner {i}: {:?} vs {:?}", p[i], want[i]);
        }
    }
}
