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
use super::rolling_shutter::ReadoutMotion;
use super::{optics, Renderer};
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

/// Runs `$body` for each row `($j, $row)` (`$w` long) of `$buf`: on this thread a plain
/// loop (inlined into the renderer's x86-64-v3 build, where a closure would be compiled
/// apart, without its features), else on rayon's pool.
macro_rules! for_rows {
    ($buf:expr, $w:expr, $one_thread:expr, |$j:ident, $row:ident| $body:expr) => {
        if $one_thread {
            for ($j, $row) in $buf.chunks_mut($w).enumerate() {
                $body;
            }
        } else {
            $buf.par_chunks_mut($w)
                .enumerate()
                .for_each(|($j, $row)| $body);
        }
    };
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
            blurred.resize(w, 0.0);
            self.blur_row::<POOL>(motion, moving, images, j, blurred);
            self.noise_row(blurred, (read2, shot), seed, j, ro);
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
    /// Sensor noise (variances `read2 + shot * level`) and quantization of row `j`'s
    /// levels `vals` into `ro`; the row's noise offset is seeded by `seed` and `j`.
    #[inline(always)]
    fn noise_row(
        &self,
        vals: &[f32],
        (read2, shot): (f32, f32),
        seed: u64,
        j: usize,
        ro: &mut [u8],
    ) {
        let w = self.camera.width as usize;
        let mut rng = tagnav_core::Rng::new(seed ^ (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let offset = rng.below(NOISE_TABLE as u64) as usize;
        // Sensor noise and quantization, a loop the compiler vectorizes.
        let noise = &self.noise[offset..offset + w];
        for ((o, &val), &z) in ro.iter_mut().zip(vals.iter()).zip(noise) {
            let sigma = (read2 + shot * val.max(0.0)).sqrt();
            let val = val + sigma * z;
            // Round to nearest: in `[2^23, 2^23 + 255]` an f32's unit is 1, so the
            // sum's low mantissa byte is the rounded level (ties to even), in
            // three vector instructions where `as u8` needs a saturating sequence.
            *o = (val.clamp(0.0, 255.0) + 8_388_608.0).to_bits() as u8;
        }
    }

    /// Pass 3 with the lens and the rolling shutter, in whole-image passes: motion blur
    /// (as [`Renderer::expose`]), the rolling shutter's row shifts where `motions.1` (the
    /// readout's motion) is given, the defocus Gaussian, vignetting, then noise and
    /// quantization. `buffers`: two `w x h` images, refilled.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn expose_effects<const POOL: bool>(
        &self,
        (motion, readout): (&Motion, Option<&ReadoutMotion>),
        moving: bool,
        images: (&[f32], &[f32], &[f64]),
        gain: f64,
        seed: u64,
        buffers: &mut [Vec<f32>; 2],
        out: &mut [u8],
    ) {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let one_thread = !POOL || self.sensor.threads == 1;
        let [a, b] = buffers;
        a.resize(w * h, 0.0);
        b.resize(w * h, 0.0);
        // `cur` holds the image so far, `spare` takes the next pass.
        let (mut cur, mut spare) = (a, b);
        for_rows!(cur, w, one_thread, |j, row| {
            self.blur_row::<POOL>(motion, moving, images, j, row)
        });
        if let Some(rs) = readout {
            let (src, dep) = (&cur[..], images.1);
            for_rows!(spare, w, one_thread, |j, row| {
                self.rolling_row(rs, src, dep, j, row)
            });
            std::mem::swap(&mut cur, &mut spare);
        }
        if self.defocus.len() > 1 {
            let k = &self.defocus[..];
            {
                let src = &cur[..];
                for_rows!(spare, w, one_thread, |j, row| {
                    optics::blur_line(&src[j * w..(j + 1) * w], k, row)
                });
            }
            let src = &spare[..];
            for_rows!(cur, w, one_thread, |j, row| {
                optics::blur_column_row(src, w, h, k, j, row)
            });
        }
        let read2 = (self.sensor.read_noise * gain).powi(2) as f32;
        let shot = (self.sensor.shot_noise * gain) as f32;
        let img = &cur[..];
        let vig = self.vignette.as_deref();
        let mut vals = Vec::new();
        if one_thread {
            for (j, ro) in out.chunks_mut(w).enumerate() {
                self.vignetted_noise_row(img, vig, &mut vals, (read2, shot), seed, j, ro);
            }
        } else {
            out.par_chunks_mut(w)
                .enumerate()
                .for_each_init(Vec::new, |vals, (j, ro)| {
                    self.vignetted_noise_row(img, vig, vals, (read2, shot), seed, j, ro)
                });
        }
    }

    /// Row `j` of `img` times its vignetting gains `vig` (through the scratch row `vals`),
    /// then noise and quantization into `ro`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn vignetted_noise_row(
        &self,
        img: &[f32],
        vig: Option<&[f32]>,
        vals: &mut Vec<f32>,
        noise: (f32, f32),
        seed: u64,
        j: usize,
        ro: &mut [u8],
    ) {
        let w = self.camera.width as usize;
        let row = &img[j * w..(j + 1) * w];
        match vig {
            Some(g) => {
                vals.clear();
                vals.extend(row.iter().zip(&g[j * w..(j + 1) * w]).map(|(&v, &g)| v * g));
                self.noise_row(vals, noise, seed, j, ro);
            }
            None => self.noise_row(row, noise, seed, j, ro),
        }
    }
}
