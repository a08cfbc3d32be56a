//! The bias a step-edge fit takes from the border's finite width, and its correction.
//!
//! The corner fit ([`super`]) models an outer border edge as one blurred step between two
//! levels. The border is one cell wide: one cell inside the edge the first ring of data
//! bits begins, and (for a tag printed with a one-cell margin) one cell outside it the
//! margin ends. Once the blur reaches a good part of a cell (a small tag, a smeared
//! frame), light from white bits bleeds into the dark side of the band, the fitted dark
//! level rises, and the fitted edge moves towards the light side: outward by up to a
//! tenth of a pixel at 2-3 cell-pixel cells and a 4 px smear, several times the fit's own
//! uncertainty there. Across the edge (`d` px towards the outer level, the edge at 0, the
//! cell `c` px deep), the image is
//!
//! ```text
//! I(d) = I_in + (A - I_in) C(d + c) + (B - A) C(d) + (I_out - B) C(d - c)
//! ```
//!
//! with `A`, `B` the border's and the margin's levels, `I_in`, `I_out` the mean levels of
//! the data ring and of what lies beyond the margin (measured one and a half cells off the
//! edge), and `C` the blurred pixel-wide step of [`super::pixel_step`]. Fitting the single
//! step `a + b C(d - r; s')` to it over the band `|d| <= w` gives the bias `r`. The
//! profile's own `A`, `B`, `s` are found so that the step fit reproduces the levels and
//! blur the image's fit found (a fixed point, a few rounds). A data ring whose level
//! changes along the edge gives a bias that changes along it, `dr/db` (`b` the place along
//! the edge). The blur is taken as Gaussian; a box smear of the same width does not reach
//! as far, and biases the fit less, so the corner fit corrects half of `r` and takes the
//! other half as uncertainty.

use super::pixel_step;
use nalgebra::{Matrix4, Vector4};

/// Samples of the profile across the band: enough for a smooth 4-parameter fit.
const PROFILE_SAMPLES: usize = 48;
/// Gauss-Newton iterations of the 1-D step fit (it starts at the truth's levels and moves
/// by hundredths of a pixel).
const STEP_FIT_ITERATIONS: usize = 8;
/// Fixed-point rounds matching the profile's levels and blur to the image fit's.
const MATCH_ROUNDS: usize = 4;
/// A neighbouring level this many blur widths beyond the band does not reach it: no bias.
const NEGLIGIBLE_REACH: f64 = 5.0;

/// What the image's fit found of one edge and what lies a cell beyond it on either side.
#[derive(Debug, Clone, Copy)]
pub(super) struct BorderProfile {
    /// The cell's depth across the edge (px).
    pub cell: f64,
    /// Band half-width of the fit (px).
    pub half_width: f64,
    /// The fit's optics blur (px).
    pub blur: f64,
    /// The fit's level on the border's side (`A`).
    pub border_level: f64,
    /// The fit's level on the margin's side (`A + B`).
    pub margin_level: f64,
    /// Mean level of the data ring (one and a half cells inside).
    pub interior: f64,
    /// Mean level one and a half cells outside.
    pub exterior: f64,
}

impl BorderProfile {
    /// Whether the neighbouring rings are too far from the band to bias the fit.
    pub fn negligible(&self) -> bool {
        let width = (self.blur * self.blur + 1.0 / 12.0).sqrt();
        self.cell - self.half_width > NEGLIGIBLE_REACH * width
    }

    /// The bias `r` (px, towards the margin) of the step fit on this profile (module docs),
    /// or `None` when the fit of the profile does not settle.
    pub fn bias(&self) -> Option<f64> {
        // The profile's true levels and blur: those for which the step fit returns the
        // image fit's (a fixed point from the image fit's own values).
        let (mut border, mut margin, mut blur) = (self.border_level, self.margin_level, self.blur);
        let mut fit = StepFit::default();
        for _ in 0..MATCH_ROUNDS {
            fit = self.fit_step(border, margin, blur)?;
            border += self.border_level - fit.low;
            margin += self.margin_level - (fit.low + fit.contrast);
            blur = (blur * self.blur / fit.blur.max(1e-6)).max(1e-3);
        }
        Some(fit.offset)
    }

    /// Least-squares fit of one blurred step to the profile of the given true levels.
    fn fit_step(&self, border: f64, margin: f64, blur: f64) -> Option<StepFit> {
        let w = self.half_width;
        let c = self.cell;
        let inv = 1.0 / blur;
        let observed: Vec<(f64, f64)> = (0..PROFILE_SAMPLES)
            .map(|k| {
                let d = -w + 2.0 * w * (k as f64 + 0.5) / PROFILE_SAMPLES as f64;
                let value = self.interior
                    + (border - self.interior) * pixel_step(d + c, blur, inv).0
                    + (margin - border) * pixel_step(d, blur, inv).0
                    + (self.exterior - margin) * pixel_step(d - c, blur, inv).0;
                (d, value)
            })
            .collect();
        let mut fit = StepFit {
            low: border,
            contrast: margin - border,
            offset: 0.0,
            blur,
        };
        for _ in 0..STEP_FIT_ITERATIONS {
            let s = fit.blur.max(1e-3);
            let inv_s = 1.0 / s;
            let mut jtj = Matrix4::zeros();
            let mut jtr = Vector4::zeros();
            for &(d, value) in &observed {
                let (cover, dcover_dd, dcover_dlns) = pixel_step(d - fit.offset, s, inv_s);
                let r = value - (fit.low + fit.contrast * cover);
                let g = Vector4::new(
                    1.0,
                    cover,
                    -fit.contrast * dcover_dd,
                    fit.contrast * dcover_dlns,
                );
                jtj += g * g.transpose();
                jtr += g * r;
            }
            for k in 0..4 {
                jtj[(k, k)] += 1e-9 * jtj[(k, k)].max(1e-12);
            }
            let step = jtj.cholesky()?.solve(&jtr);
            fit.low += step[0];
            fit.contrast += step[1];
            fit.offset += step[2];
            fit.blur = (s * step[3].clamp(-1.0, 1.0).exp()).max(1e-3);
            if step[2].abs() < 1e-7 && step[3].abs() < 1e-7 {
                break;
            }
        }
        (fit.offset.is_finite() && fit.offset.abs() < self.half_width).then_some(fit)
    }
}

/// A step fitted to a profile: level, contrast, position and blur.
#[derive(Debug, Clone, Copy, Default)]
struct StepFit {
    low: f64,
    contrast: f64,
    offset: f64,
    blur: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile(cell: f64, half_width: f64, blur: f64, interior: f64) -> BorderProfile {
        BorderProfile {
            cell,
            half_width,
            blur,
            border_level: 20.0,
            margin_level: 200.0,
            interior,
            exterior: 200.0,
        }
    }

    #[test]
    fn a_dark_interior_and_a_wide_margin_leave_no_bias() {
        // The data ring as dark as the border and the margin as light beyond the band:
        // the profile is one step, and the fit finds it where it is.
        let b = profile(2.5, 1.5, 1.0, 20.0).bias().unwrap();
        assert!(b.abs() < 1e-6, "{b}");
    }

    #[test]
    fn white_bits_pull_the_edge_outward_more_as_the_blur_grows() {
        let sharp = profile(2.5, 1.5, 0.3, 200.0).bias().unwrap();
        let soft = profile(2.5, 1.5, 1.0, 200.0).bias().unwrap();
        assert!(sharp > 0.0 && soft > 3.0 * sharp, "{sharp} {soft}");
        // A cell of 2.5 px under a 1 px blur: a tenth of a pixel or more.
        assert!(soft > 0.1 && soft < 1.0, "{soft}");
        // Far from the band (a 12 px cell), nothing.
        let big = profile(12.0, 3.0, 1.0, 200.0);
        assert!(big.negligible());
        assert!(big.bias().unwrap().abs() < 1e-4);
    }
}
