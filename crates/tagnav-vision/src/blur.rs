//! Gaussian blur (`quad_sigma`) of the decimated image before thresholding.
//!
//! Separable kernel of `k = floor(4 sigma)` taps (made odd), weights
//! `g_i = exp(-x_i^2 / (2 sigma^2))`, `x_i = i - k/2`, normalised to sum 1 and quantised
//! to 8 bits (`q_i = floor(255 g_i)`), applied to rows then columns as
//! `y = (sum_i q_i x_i) >> 8`; the `k/2` pixels at each end of a line are kept.
//! A negative sigma sharpens instead: `y = clamp(2 x - blur_|sigma|(x), 0, 255)`.
//! Kernels of one tap (|sigma| < 0.5) do nothing.

/// Blurs (or, for `sigma < 0`, sharpens) `img` in place; `tmp` is scratch.
pub fn blur(img: &mut [u8], width: usize, height: usize, sigma: f32, tmp: &mut Vec<u8>) {
    let s = sigma.abs() as f64;
    let mut k = (4.0 * s) as usize;
    if k.is_multiple_of(2) {
        k += 1;
    }
    if k <= 1 || s == 0.0 {
        return;
    }
    let g: Vec<f64> = (0..k)
        .map(|i| {
            let x = i as f64 - (k / 2) as f64;
            (-0.5 * (x / s) * (x / s)).exp()
        })
        .collect();
    let sum: f64 = g.iter().sum();
    let q: Vec<u32> = g.iter().map(|v| (v / sum * 255.0) as u32).collect();
    tmp.clear();
    tmp.extend_from_slice(img);
    let mut line = vec![0u8; width.max(height)];
    let mut out = vec![0u8; width.max(height)];
    // Rows.
    for y in 0..height {
        let row = &mut tmp[y * width..(y + 1) * width];
        convolve(row, &q, &mut out[..width]);
        row.copy_from_slice(&out[..width]);
    }
    // Columns.
    for x in 0..width {
        for y in 0..height {
            line[y] = tmp[y * width + x];
        }
        convolve(&line[..height], &q, &mut out[..height]);
        for y in 0..height {
            tmp[y * width + x] = out[y];
        }
    }
    if sigma > 0.0 {
        img.copy_from_slice(tmp);
    } else {
        for (v, b) in img.iter_mut().zip(tmp.iter()) {
            *v = (2 * *v as i32 - *b as i32).clamp(0, 255) as u8;
        }
    }
}

fn convolve(x: &[u8], q: &[u32], y: &mut [u8]) {
    let k = q.len();
    let n = x.len();
    y.copy_from_slice(x);
    if n < k {
        return;
    }
    for i in 0..=n - k {
        let acc: u32 = q.iter().zip(&x[i..i + k]).map(|(a, b)| a * *b as u32).sum();
        y[i + k / 2] = (acc >> 8).min(255) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_smooths_a_step_and_sharpen_steepens_it() {
        let (w, h) = (16, 4);
        let step: Vec<u8> = (0..w * h)
            .map(|i| if i % w < 8 { 50 } else { 200 })
            .collect();
        let mut b = step.clone();
        let mut tmp = Vec::new();
        blur(&mut b, w, h, 1.0, &mut tmp);
        // Far from the edge the value stays (up to 8-bit quantisation), at the edge it mixes.
        assert!((b[w + 2] as i32 - 50).abs() <= 3);
        assert!(b[w + 7] > 60 && b[w + 7] < 190);
        let mut s = step.clone();
        blur(&mut s, w, h, -1.0, &mut tmp);
        assert!(s[w + 7] <= 50 && s[w + 8] >= 200);
    }
}
