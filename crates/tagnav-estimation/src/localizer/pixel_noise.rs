//! The running estimate of the corner noise from the solves' own residuals (module docs of
//! [`super`], "Corner noise").

use super::LocalizerConfig;
use crate::{EstimationError, Result};
use tagnav_core::PoseMeasurement;

/// Default memory of [`PixelNoise`] (frames): about 3 s at 30 Hz, long enough to pool a
/// few hundred degrees of freedom, short enough to follow blur and lighting changes.
pub const DEFAULT_PIXEL_NOISE_MEMORY: f64 = 100.0;
/// Default weight of the prior sigma in [`PixelNoise`] (degrees of freedom): one frame's
/// worth of two tags, so the first frames do not swing the estimate.
pub const DEFAULT_PIXEL_NOISE_PRIOR_DOF: f64 = 13.0;
/// A frame's variance factor is capped at this multiple of the current estimate (about the
/// 99.9 % point of chi-square(5)/5), so that one bad solve cannot inflate the pooled figure.
const PIXEL_NOISE_FRAME_CAP: f64 = 4.0;
/// Bounds of the estimated corner noise (px). The pooled figure comes mostly from near,
/// sharp tags, whose fitted corners are good to 0.01-0.02 px; a far or blurred tag's are
/// several times worse, and scaling its fix by the pooled figure made it overconfident:
/// on the large-arena tour (rendered camera), pairs of 3.5 m fixes 13-19 cm off were
/// rejected as far outside the filter's gate and re-initialised it (seeds 2 and 4: EKF RMSE
/// 1.25 / 1.59 -> 2.60 / 3.34 cm). A floor of 0.1 px (the corner fit's median error on
/// 15-24 px tags, `bench --corners`) keeps them inside it (1.21 / 1.60 cm); above 5 px
/// nothing is a tag.
const PIXEL_NOISE_BOUNDS: (f64, f64) = (0.1, 5.0);

/// Running estimate of the corner noise (px per axis) from the localizer's own residuals.
///
/// Each Tagnav solve over `n` corners leaves `2n - 3` degrees of freedom; its residuals
/// `r` give the a-posteriori variance factor `sum |r|^2 / (2n - 3)` (least squares'
/// unit-weight variance). These are pooled over the recent frames with exponential
/// forgetting (memory `m` frames: weights `w = (1 - 1/m)^age`), together with the configured
/// `pixel_sigma` as a prior of `prior_dof` degrees of freedom, forgotten in the same way:
///
/// `sigma^2 = (w_0 prior_dof sigma_0^2 + sum_f w_f min(S_f, c dof_f sigma^2)) / (w_0 prior_dof + sum_f w_f dof_f)`
///
/// (`S_f` a frame's residual sum of squares, capped at `c = 4` times what the current figure
/// expects). Feeding it back ([`Localizer::set_pixel_sigma`]) makes the measurement
/// covariance `(J^T J)^-1 sigma^2` and the per-tag chi-square tests follow the corner noise
/// of the images actually seen (sharp: a tenth of a pixel; blurred: more) instead of a fixed
/// guess.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelNoise {
    prior_variance: f64,
    /// Weight of the prior left (degrees of freedom).
    prior_dof: f64,
    keep: f64,
    sum_sq: f64,
    dof: f64,
}

impl PixelNoise {
    /// Starts at `prior_sigma` (px) with `prior_dof` degrees of freedom of weight, forgetting
    /// with a memory of `memory_frames` frames.
    pub fn new(prior_sigma: f64, prior_dof: f64, memory_frames: f64) -> Result<PixelNoise> {
        let check = |name: &'static str, v: f64, ok: bool| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(EstimationError::InvalidConfig {
                    name,
                    value: v,
                    reason: "must be finite and in range",
                })
            }
        };
        check("prior_sigma (> 0)", prior_sigma, prior_sigma > 0.0)?;
        check("prior_dof (> 0)", prior_dof, prior_dof > 0.0)?;
        check("memory_frames (>= 1)", memory_frames, memory_frames >= 1.0)?;
        Ok(PixelNoise {
            prior_variance: prior_sigma * prior_sigma,
            prior_dof,
            keep: 1.0 - 1.0 / memory_frames,
            sum_sq: 0.0,
            dof: 0.0,
        })
    }

    /// Defaults for a localizer configuration: its `pixel_sigma` as the prior.
    pub fn for_config(config: &LocalizerConfig) -> Result<PixelNoise> {
        PixelNoise::new(
            config.pixel_sigma,
            DEFAULT_PIXEL_NOISE_PRIOR_DOF,
            DEFAULT_PIXEL_NOISE_MEMORY,
        )
    }

    /// The current estimate (px per axis).
    pub fn sigma(&self) -> f64 {
        let v = (self.prior_dof * self.prior_variance + self.sum_sq) / (self.prior_dof + self.dof);
        v.sqrt().clamp(PIXEL_NOISE_BOUNDS.0, PIXEL_NOISE_BOUNDS.1)
    }

    /// Takes one frame's solve: `residual_rms_px` over the corners of `tags_used` (four
    /// each). Frames with fewer than two corners' worth of residuals, or non-finite figures,
    /// are ignored.
    pub fn add(&mut self, measurement: &PoseMeasurement) {
        let corners = 4 * measurement.tags_used.len();
        let rms = measurement.residual_rms_px;
        if corners < 2 || !rms.is_finite() {
            return;
        }
        let dof = (2 * corners - 3) as f64;
        let cap = PIXEL_NOISE_FRAME_CAP * dof * self.sigma().powi(2);
        let s = (rms * rms * corners as f64).min(cap);
        self.sum_sq = self.keep * self.sum_sq + s;
        self.dof = self.keep * self.dof + dof;
        self.prior_dof *= self.keep;
    }
}
