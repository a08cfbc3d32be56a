//! The lens: softness (defocus) and vignetting, applied to the exposed image before noise.
//!
//! Defocus (`CameraSensor::defocus_sigma_px`): the image is convolved with a Gaussian of
//! standard deviation `sigma` px, separable (a row pass then a column pass), its kernel cut
//! at `ceil(3 sigma)` taps each side and normalized to sum 1, the image extended by its
//! border pixels. It is applied after the motion blur and the rolling shutter (the three
//! are convolutions and shifts that commute to first order).
//!
//! Vignetting (`CameraSensor::vignetting` = `V`): pixel `p` gets
//! `g(p) = 1 - V (1 - cos^4 theta) / (1 - cos^4 theta_c)` of its light, `theta` the angle
//! of its ray off the optical axis (`cos^2 theta = 1 / (1 + x_n^2 + y_n^2)`, `(x_n, y_n)`
//! its normalized coordinates) and `theta_c` the largest over the image (a corner's): the
//! centre keeps all of it, the corner `1 - V`. The gains are a table built once.

use super::Renderer;

/// Defocus kernel half-width in standard deviations.
const KERNEL_SIGMAS: f64 = 3.0;

/// The normalized Gaussian taps `k[0..=r]` (`k[d]` the weight at offset `+-d`) of
/// standard deviation `sigma` (px), `r = ceil(3 sigma)`: a sampled Gaussian whose width is
/// set (by bisection) so that the taps' own variance is `sigma^2` (a Gaussian sampled at
/// its nominal width has less below a pixel: 0.46^2 for 0.5 px).
pub(super) fn gaussian_taps(sigma: f64) -> Vec<f32> {
    if sigma.is_nan() || sigma <= 0.0 {
        return vec![1.0];
    }
    let r = (KERNEL_SIGMAS * sigma).ceil() as usize;
    let taps = |s: f64| -> Vec<f64> {
        let raw: Vec<f64> = (0..=r)
            .map(|d| (-0.5 * (d as f64 / s).powi(2)).exp())
            .collect();
        let total = raw[0] + 2.0 * raw[1..].iter().sum::<f64>();
        raw.iter().map(|&v| v / total).collect()
    };
    let var = |k: &[f64]| {
        2.0 * k
            .iter()
            .enumerate()
            .map(|(d, &v)| (d * d) as f64 * v)
            .sum::<f64>()
    };
    // The taps' variance grows with the width, from 0 to the flat kernel's r (r + 1) / 3,
    // which exceeds sigma^2 for r >= 3 sigma.
    let (mut lo, mut hi) = (1e-3, 4.0 * sigma + 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if var(&taps(mid)) < sigma * sigma {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    taps(0.5 * (lo + hi)).iter().map(|&v| v as f32).collect()
}

/// Convolves row `src` with the symmetric taps `k` into `dst` (both `w` long), extending
/// the row by its end pixels. The interior is summed tap by tap over the whole row (loops
/// the compiler vectorizes), the `r` pixels at each end with clamped indices.
#[inline(always)]
pub(super) fn blur_line(src: &[f32], k: &[f32], dst: &mut [f32]) {
    let w = src.len().min(dst.len());
    let r = k.len() - 1;
    let (src, dst) = (&src[..w], &mut dst[..w]);
    if w > 2 * r {
        let n = w - 2 * r;
        let inner = &mut dst[r..r + n];
        for (d, &v) in inner.iter_mut().zip(&src[r..r + n]) {
            *d = k[0] * v;
        }
        for (t, &kt) in k.iter().enumerate().skip(1) {
            let (left, right) = (&src[r - t..r - t + n], &src[r + t..r + t + n]);
            for ((d, &a), &b) in inner.iter_mut().zip(left).zip(right) {
                *d += kt * (a + b);
            }
        }
    }
    for i in (0..w).filter(|&i| i < r || i + r >= w) {
        let mut acc = k[0] * src[i];
        for (t, &kt) in k.iter().enumerate().skip(1) {
            acc += kt * (src[i.saturating_sub(t)] + src[(i + t).min(w - 1)]);
        }
        dst[i] = acc;
    }
}

/// Row `j` of the column pass: `img` (`w x h`) convolved down its columns with taps `k`
/// into `dst` (`w` long), extended by the top and bottom rows.
#[inline(always)]
pub(super) fn blur_column_row(
    img: &[f32],
    w: usize,
    h: usize,
    k: &[f32],
    j: usize,
    dst: &mut [f32],
) {
    let row = |r: usize| &img[r * w..(r + 1) * w];
    for (d, &v) in dst.iter_mut().zip(row(j)) {
        *d = k[0] * v;
    }
    for (t, &kt) in k.iter().enumerate().skip(1) {
        let (a, b) = (row(j.saturating_sub(t)), row((j + t).min(h - 1)));
        for ((d, &x), &y) in dst.iter_mut().zip(a).zip(b) {
            *d += kt * (x + y);
        }
    }
}

impl Renderer {
    /// The vignetting gains of every pixel (`w x h`), or `None` when there is none.
    pub(super) fn vignetting_table(&self) -> Option<Vec<f32>> {
        let v = self.sensor.vignetting;
        if v.is_nan() || v <= 0.0 {
            return None;
        }
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        // cos^4 theta = 1 / (1 + r^2)^2 from the normalized coordinates.
        let cos4: Vec<f64> = (0..h)
            .flat_map(|j| (0..w).map(move |i| (i, j)))
            .map(|(i, j)| {
                let n = self.normalized(i as f64 + 0.5, j as f64 + 0.5);
                let c2 = 1.0 / (1.0 + n.norm_squared());
                c2 * c2
            })
            .collect();
        let min = cos4.iter().copied().fold(1.0f64, f64::min);
        let span = (1.0 - min).max(1e-12);
        Some(
            cos4.iter()
                .map(|&c| (1.0 - v * (1.0 - c) / span) as f32)
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_taps_sum_to_one_and_have_the_asked_variance() {
        for sigma in [0.3, 0.5, 0.7, 1.0, 2.5] {
            let k = gaussian_taps(sigma);
            let sum = k[0] as f64 + 2.0 * k[1..].iter().map(|&v| v as f64).sum::<f64>();
            let var = 2.0
                * k.iter()
                    .enumerate()
                    .map(|(d, &v)| (d * d) as f64 * v as f64)
                    .sum::<f64>();
            assert!((sum - 1.0).abs() < 1e-6, "sigma {sigma}: sum {sum}");
            // The sampled Gaussian's variance is sigma^2 (within the cut's and the
            // sampling's error, which grow as sigma shrinks below a pixel).
            assert!(
                (var.sqrt() - sigma).abs() < 0.03 * sigma + 0.02,
                "sigma {sigma}: {}",
                var.sqrt()
            );
        }
        assert_eq!(gaussian_taps(0.0), vec![1.0]);
    }

    #[test]
    fn a_blurred_step_rises_over_the_width_a_gaussian_of_sigma_gives() {
        // A step edge from 0 to 100 blurred with sigma 1 px: the 10-90 % rise of a Gaussian
        // edge is 2.563 sigma; its 50 % point stays at the edge.
        let sigma = 1.0;
        let w = 64;
        let src: Vec<f32> = (0..w).map(|i| if i < 32 { 0.0 } else { 100.0 }).collect();
        let mut dst = vec![0.0; w];
        blur_line(&src, &gaussian_taps(sigma), &mut dst);
        // Pixel i covers [i, i + 1): the edge lies at 32; interpolate the crossings.
        let cross = |level: f32| {
            let i = dst.iter().position(|&v| v >= level).unwrap();
            let (a, b) = (dst[i - 1], dst[i]);
            (i - 1) as f64 + 0.5 + ((level - a) / (b - a)) as f64
        };
        let rise = cross(90.0) - cross(10.0);
        assert!(
            (rise - 2.563 * sigma).abs() < 0.15,
            "10-90 % rise {rise} px"
        );
        assert!((cross(50.0) - 32.0).abs() < 0.05, "50 % at {}", cross(50.0));
        // The column pass is the same filter down the columns.
        let (cw, ch) = (3, 64);
        let img: Vec<f32> = (0..cw * ch).map(|p| src[p / cw]).collect();
        let mut row = vec![0.0; cw];
        for (j, &want) in dst.iter().enumerate() {
            blur_column_row(&img, cw, ch, &gaussian_taps(sigma), j, &mut row);
            assert!(row.iter().all(|&v| (v - want).abs() < 1e-4), "row {j}");
        }
    }
}
