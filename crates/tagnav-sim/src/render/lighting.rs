//! Lighting across the arena: a smooth, seeded variation of the illumination over the
//! floor plan (`CameraSensor::light_variation` = `A`).
//!
//! The world's irradiance at a point `(x, y, z)` is multiplied by `1 + A f(x, y)`, with
//!
//! `f(x, y) = sum_k w_k cos(2 pi (d_k . (x, y)) / lambda_k + phi_k)`,
//!
//! three plane waves of seeded unit directions `d_k`, wavelengths `lambda_k` in
//! [`MIN_WAVELENGTH`]..[`MAX_WAVELENGTH`] and phases `phi_k`, weights `w_k` summing to 1
//! (so `|f| <= 1`): the floor, the walls and the tags (at their centres) in one part of
//! the room are darker than in another. The factor is baked into the floor and wall
//! textures and the tags' irradiance when the renderer is made: no cost per frame.

use std::f64::consts::TAU;

/// Shortest wavelength (m) of the light field: lamps over a lab sit 2-3 m apart, so
/// the light varies over metres, not centimetres.
pub(super) const MIN_WAVELENGTH: f64 = 3.0;
/// Longest wavelength (m): a room-scale gradient (a window, one lamp row off).
pub(super) const MAX_WAVELENGTH: f64 = 6.0;
/// Plane waves summed.
const WAVES: usize = 3;

/// The seeded light field.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct LightField {
    amplitude: f64,
    /// Per wave: wavenumber vector `2 pi d / lambda` (rad/m), phase, weight.
    waves: [(f64, f64, f64, f64); WAVES],
}

impl LightField {
    /// The field of relative amplitude `amplitude` seeded by `seed`; `None` for no
    /// variation.
    pub(super) fn new(amplitude: f64, seed: u64) -> Option<Self> {
        if amplitude.is_nan() || amplitude <= 0.0 {
            return None;
        }
        let mut rng = tagnav_core::Rng::new(0x006c_6967_6874 ^ seed);
        let mut waves = [(0.0, 0.0, 0.0, 0.0); WAVES];
        let mut total = 0.0;
        for w in &mut waves {
            let dir = rng.range(0.0, TAU);
            let lambda = rng.range(MIN_WAVELENGTH, MAX_WAVELENGTH);
            let k = TAU / lambda;
            let weight = rng.range(0.5, 1.0);
            *w = (k * dir.cos(), k * dir.sin(), rng.range(0.0, TAU), weight);
            total += weight;
        }
        for w in &mut waves {
            w.3 /= total;
        }
        Some(Self { amplitude, waves })
    }

    /// `f(x, y)` in `[-1, 1]`.
    pub(super) fn shape(&self, x: f64, y: f64) -> f64 {
        self.waves
            .iter()
            .map(|&(kx, ky, phi, w)| w * (kx * x + ky * y + phi).cos())
            .sum()
    }

    /// The irradiance factor `1 + A f(x, y)` at floor-plan point `(x, y)`.
    pub(super) fn factor(&self, x: f64, y: f64) -> f64 {
        1.0 + self.amplitude * self.shape(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_field_is_bounded_smooth_seeded_and_varies_by_its_amplitude() {
        let a = 0.25;
        let f = LightField::new(a, 7).unwrap();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut max_step: f64 = 0.0;
        // A 4 x 4 m room on a 5 cm grid.
        for i in 0..=80 {
            for j in 0..=80 {
                let (x, y) = (i as f64 * 0.05, j as f64 * 0.05);
                let v = f.factor(x, y);
                lo = lo.min(v);
                hi = hi.max(v);
                max_step = max_step.max((f.factor(x + 0.05, y) - v).abs());
            }
        }
        assert!(lo >= 1.0 - a - 1e-12 && hi <= 1.0 + a + 1e-12, "{lo}..{hi}");
        // Over a room the light spans a good part of +-A (a wave of at most 6 m has at
        // least 2/3 of a period in 4 m).
        assert!(hi - lo > 0.5 * a, "spread {}", hi - lo);
        // Smooth: over 5 cm at most 2 pi 5 cm / 3 m of the amplitude.
        assert!(
            max_step <= a * TAU * 0.05 / MIN_WAVELENGTH + 1e-12,
            "{max_step}"
        );
        // Seeded: the same seed the same field, another seed another.
        assert_eq!(LightField::new(a, 7), Some(f.clone()));
        assert_ne!(LightField::new(a, 8), Some(f));
        assert!(LightField::new(0.0, 7).is_none());
    }
}
