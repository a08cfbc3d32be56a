//! The sensor model: exposure, noise and quantization.
//!
//! Radiance (`albedo * irradiance`) is scaled by `exposure * gain / nominal exposure` to
//! `0..255`. Auto-exposure ([`ExposureState`]) steers the next frame's exposure and gain
//! toward a target mean level: darker views get longer exposures (more blur), then more
//! gain (more noise). Noise: Gaussian with variance `read^2 gain^2 + shot * level * gain`
//! (read noise plus shot noise), from a table of standard normals at a random offset per
//! row (seeded by the frame's seed and the row). The noisy level is clamped to `0..255`
//! and rounded to nearest (ties to even).

use super::motion_blur::Motion;
use super::Renderer;
use crate::config::CameraSensor;
use rayon::prelude::*;

/// Entries of the noise table (a power of two).
pub(super) const NOISE_TABLE: usize = 1 << 16;

/// Auto-exposure state: the product of exposure time and gain relative to nominal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExposureState {
    level: f64,
    nominal: f64,
    max_exposure: f64,
}

impl ExposureState {
    /// Nominal exposure, unit gain.
    pub fn new(sensor: &CameraSensor) -> Self {
        Self {
            level: 1.0,
            nominal: sensor.exposure,
            max_exposure: sensor.max_exposure,
        }
    }
    /// Exposure time (s).
    pub fn exposure(&self) -> f64 {
        (self.nominal * self.level).min(self.max_exposure)
    }
    /// Analog gain (above 1 once the exposure is at its longest).
    pub fn gain(&self) -> f64 {
        self.nominal * self.level / self.exposure()
    }
    /// Moves toward the target level given the last frame's mean (half the log error per
    /// frame, as a damped auto-exposure loop).
    pub fn update(&mut self, mean: f64, sensor: &CameraSensor) {
        if mean.is_finite() && mean > 1.0 {
            self.level = (self.level * (sensor.target_level / mean).powf(0.5)).clamp(0.05, 20.0);
        }
    }
}

/// A table of [`NOISE_TABLE`] standard normals (seeded by `seed`), followed by its first
/// `w` entries again, so that a row's entries `offset..offset + w` (indices mod the table
/// size) are one slice.
pub(super) fn noise_table(seed: u64, w: usize) -> Vec<f32> {
    let mut rng = tagnav_core::Rng::new(0x006e_6f69_7365 ^ seed);
    let mut noise: Vec<f32> = (0..NOISE_TABLE).map(|_| rng.normal() as f32).collect();
    let wrap: Vec<f32> = (0..w).map(|k| noise[k % NOISE_TABLE]).collect();
    noise.extend_from_slice(&wrap);
    noise
}

impl Renderer {
    /// Pass 3: each row of `out` from the supersampled image `rad` (its depths `dep`, row
    /// prefix sums `pre`): motion blur where `moving`, then noise (at `gain`, seeded by
    /// `seed`) and quantization. `POOL` false: one thread.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn expose<const POOL: bool>(
        &self,
        motion: &Motion,
        moving: bool,
        images: (&[f32], &[f32], &[f64]),
        gain: f64,
        seed: u64,
        out: &mut [u8],
    ) {
        let w = self.camera.width as usize;
        let read2 = (self.sensor.read_noise * gain).powi(2) as f32;
        let shot = (self.sensor.shot_noise * gain) as f32;
        let finish = |blurred: &mut Vec<f32>, (j, ro): (usize, &mut [u8])| {
            let mut rng =
                tagnav_core::Rng::new(seed ^ (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let offset = rng.below(NOISE_TABLE as u64) as usize;
            blurred.resize(w, 0.0);
            self.blur_row::<POOL>(motion, moving, images, j, blurred);
            // Sensor noise and quantization, a loop the compiler vectorizes.
            let noise = &self.noise[offset..offset + w];
            for ((o, &val), &z) in ro.iter_mut().zip(blurred.iter()).zip(noise) {
                let sigma = (read2 + shot * val.max(0.0)).sqrt();
                let val = val + sigma * z;
                // Round to nearest: in `[2^23, 2^23 + 255]` an f32's unit is 1, so the
                // sum's low mantissa byte is the rounded level (ties to even), in
                // three vector instructions where `as u8` needs a saturating sequence.
                *o = (val.clamp(0.0, 255.0) + 8_388_608.0).to_bits() as u8;
            }
        };
        if !POOL || self.sensor.threads == 1 {
            let mut blurred = Vec::new();
            out.chunks_mut(w)
                .enumerate()
                .for_each(|r| finish(&mut blurred, r));
        } else {
            out.par_chunks_mut(w)
                .enumerate()
                .for_each_init(Vec::new, finish);
        }
    }
}
