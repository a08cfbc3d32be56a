//! The equidistant ("fisheye", Kannala-Brandt) lens: OpenCV's `cv::fisheye` model, ROS'
//! `equidistant` and Kalibr's `equidistant` distortion model.
//!
//! The formula is the one of OpenCV's fisheye module documentation ("Fisheye camera model",
//! `modules/calib3d/include/opencv2/calib3d.hpp`, namespace `cv::fisheye`): for a point
//! `P = (X, Y, Z)` of the camera optical frame,
//!
//! ```text
//! a = X/Z, b = Y/Z, r = sqrt(a^2 + b^2), theta = atan(r)
//! theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
//! x' = (theta_d / r) a, y' = (theta_d / r) b
//! (u, v) = (fx x' + cx, fy y' + cy)
//! ```
//!
//! `theta` is the angle between the ray and the optical axis. tagnav computes it as
//! `theta = atan2(sqrt(X^2 + Y^2), Z)`, which equals `atan(r)` in front of the camera and
//! extends the model to rays at 90 degrees and more off the axis (a lens that sees more
//! than a hemisphere): [`FisheyeDistortion::max_theta`] bounds the angles the model
//! accepts, the first angle where `theta_d` stops increasing (or pi). On the axis
//! (`r -> 0`) `theta_d / r -> 1 / Z`, the pinhole limit.
//!
//! The inverse (pixel to ray) solves `theta_d(theta) = |(x', y')|` for `theta` by Newton's
//! method from `theta = theta_d`, inside `[0, max_theta)`.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// Newton iterations of the inverse (it converges in 3-6 for real lenses).
const NEWTON_MAX_ITERATIONS: usize = 50;
/// The inverse is done when `theta_d` is matched to this (rad).
const NEWTON_TOLERANCE: f64 = 1e-14;
/// Below this distance from the optical axis (normalized units, rad) the pinhole limit of
/// the model is used: `theta_d / r = 1 + O(r^2)`, exact to the last bit at this size.
const AXIS_EPSILON: f64 = 1e-12;
/// Steps of the scan for the first stationary point of `theta_d` over `[0, pi]`.
const MONOTONIC_SCAN_STEPS: usize = 64;

/// Equidistant distortion coefficients `k1..k4` (OpenCV's `D` of `cv::fisheye`, ROS'
/// `equidistant` `D`, Kalibr's `distortion_coeffs`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FisheyeDistortion {
    /// `theta^3` coefficient.
    pub k1: f64,
    /// `theta^5` coefficient.
    pub k2: f64,
    /// `theta^7` coefficient.
    pub k3: f64,
    /// `theta^9` coefficient.
    pub k4: f64,
}

impl FisheyeDistortion {
    /// The coefficients in order.
    pub fn coefficients(&self) -> [f64; 4] {
        [self.k1, self.k2, self.k3, self.k4]
    }

    /// From `[k1, k2, k3, k4]`.
    pub fn from_coefficients(k: [f64; 4]) -> Self {
        Self {
            k1: k[0],
            k2: k[1],
            k3: k[2],
            k4: k[3],
        }
    }

    /// `theta_d(theta)`.
    #[inline]
    pub fn theta_d(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        theta * (1.0 + t2 * (self.k1 + t2 * (self.k2 + t2 * (self.k3 + t2 * self.k4))))
    }

    /// `d theta_d / d theta`.
    #[inline]
    pub fn theta_d_derivative(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        1.0 + t2
            * (3.0 * self.k1 + t2 * (5.0 * self.k2 + t2 * (7.0 * self.k3 + t2 * 9.0 * self.k4)))
    }

    /// The largest angle off the optical axis (rad) the model accepts: the first `theta`
    /// in `(0, pi]` where `theta_d` stops increasing, else `pi` (exclusive: the backward
    /// axis projects to a circle, not a point). Beyond it two angles would share a pixel.
    pub fn max_theta(&self) -> f64 {
        let pi = std::f64::consts::PI;
        if self.k1 >= 0.0 && self.k2 >= 0.0 && self.k3 >= 0.0 && self.k4 >= 0.0 {
            return pi;
        }
        let step = pi / MONOTONIC_SCAN_STEPS as f64;
        let mut lo = 0.0;
        for i in 1..=MONOTONIC_SCAN_STEPS {
            let hi = step * i as f64;
            if self.theta_d_derivative(hi) <= 0.0 {
                // Bisect the sign change of the derivative in [lo, hi].
                let (mut a, mut b) = (lo, hi);
                for _ in 0..60 {
                    let m = 0.5 * (a + b);
                    if self.theta_d_derivative(m) > 0.0 {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                return a;
            }
            lo = hi;
        }
        pi
    }

    /// Whether the model accepts a ray at `theta` off the axis (`theta < max_theta`). Cheap
    /// for the angles real lenses see: when `sum |c_i| theta^2i < 1` for the derivative's
    /// coefficients `c_i`, `theta_d` increases on `[0, theta]` without a scan.
    #[inline]
    pub fn accepts(&self, theta: f64) -> bool {
        if !(theta.is_finite() && (0.0..std::f64::consts::PI).contains(&theta)) {
            return false;
        }
        let u = theta * theta;
        let bound = u
            * (3.0 * self.k1.abs()
                + u * (5.0 * self.k2.abs() + u * (7.0 * self.k3.abs() + u * 9.0 * self.k4.abs())));
        bound < 1.0 || theta < self.max_theta()
    }

    /// Newton's method on `theta_d(theta) = td` from `start`, kept in `[0, hi]`.
    fn newton(&self, td: f64, start: f64, hi: f64) -> Option<f64> {
        let mut theta = start;
        for _ in 0..NEWTON_MAX_ITERATIONS {
            let err = self.theta_d(theta) - td;
            if err.abs() < NEWTON_TOLERANCE {
                break;
            }
            let d = self.theta_d_derivative(theta);
            if d.is_nan() || d <= 0.0 {
                return None;
            }
            theta = (theta - err / d).clamp(0.0, hi);
        }
        ((self.theta_d(theta) - td).abs() < 1e-10).then_some(theta)
    }

    /// Solves `theta_d(theta) = td` for `theta` in `[0, max_theta)`; `None` outside the
    /// model's image or when Newton's method does not converge. A root `theta` with
    /// [`FisheyeDistortion::accepts`] is the only one there (`theta_d` increases up to it).
    pub fn theta_from_theta_d(&self, td: f64) -> Option<f64> {
        if !(td.is_finite() && td >= 0.0) {
            return None;
        }
        let pi = std::f64::consts::PI;
        if let Some(theta) = self.newton(td, td.min(pi), pi) {
            if self.accepts(theta) {
                return Some(theta);
            }
        }
        // Past a fold: search the increasing branch only.
        let max = self.max_theta();
        if td >= self.theta_d(max) {
            return None;
        }
        self.newton(td, td.min(max * 0.5), max).filter(|t| *t < max)
    }

    /// Distorts normalized coordinates `(X/Z, Y/Z)` (a point in front of the camera) to
    /// `(x', y')`.
    pub fn distort(&self, n: &Vector2<f64>) -> Vector2<f64> {
        let r = n.norm();
        if r < AXIS_EPSILON {
            return *n;
        }
        let theta = r.atan();
        n * (self.theta_d(theta) / r)
    }

    /// Jacobian of [`FisheyeDistortion::distort`] with respect to `(a, b)`.
    pub fn jacobian(&self, n: &Vector2<f64>) -> Matrix2<f64> {
        let r = n.norm();
        if r < AXIS_EPSILON {
            return Matrix2::identity();
        }
        let theta = r.atan();
        let s = self.theta_d(theta) / r;
        // ds/dr = (theta_d'(theta) / (1 + r^2) - s) / r
        let ds_dr = (self.theta_d_derivative(theta) / (1.0 + r * r) - s) / r;
        let u = n / r;
        Matrix2::identity() * s + n * u.transpose() * ds_dr
    }

    /// Inverts [`FisheyeDistortion::distort`]: `(x', y')` to `(X/Z, Y/Z)`; `None` for rays at
    /// 90 degrees or more off the axis (no finite `X/Z`) or outside the model.
    pub fn undistort(&self, d: &Vector2<f64>) -> Option<Vector2<f64>> {
        let td = d.norm();
        if td < AXIS_EPSILON {
            return Some(*d);
        }
        let theta = self.theta_from_theta_d(td)?;
        if theta >= std::f64::consts::FRAC_PI_2 {
            return None;
        }
        Some(d * (theta.tan() / td))
    }

    /// `(x', y')` to the unit ray of the camera frame (any angle inside the model).
    pub fn ray(&self, d: &Vector2<f64>) -> Option<nalgebra::Vector3<f64>> {
        let td = d.norm();
        if td < AXIS_EPSILON {
            return Some(nalgebra::Vector3::new(d.x, d.y, 1.0).normalize());
        }
        let theta = self.theta_from_theta_d(td)?;
        let (s, c) = theta.sin_cos();
        Some(nalgebra::Vector3::new(d.x / td * s, d.y / td * s, c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A real equidistant calibration's order of magnitude (a 160-degree lens).
    fn lens() -> FisheyeDistortion {
        FisheyeDistortion::from_coefficients([-0.013, 0.021, -0.012, 0.0025])
    }

    #[test]
    fn theta_inverse_round_trips_over_the_field() {
        let l = lens();
        for i in 0..150 {
            let theta = i as f64 * 0.02;
            if theta >= l.max_theta() {
                break;
            }
            let back = l.theta_from_theta_d(l.theta_d(theta));
            assert!(
                back.is_some_and(|b| (b - theta).abs() < 1e-10),
                "{theta} {back:?}"
            );
        }
    }

    #[test]
    fn max_theta_finds_the_fold() {
        // theta_d = theta - theta^3 / 3 stops increasing at theta = 1.
        let l = FisheyeDistortion::from_coefficients([-1.0 / 3.0, 0.0, 0.0, 0.0]);
        assert!((l.max_theta() - 1.0).abs() < 1e-9, "{}", l.max_theta());
        assert!(l.theta_from_theta_d(l.theta_d(1.0) + 1e-3).is_none());
        assert_eq!(
            FisheyeDistortion::default().max_theta(),
            std::f64::consts::PI
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let l = lens();
        for n in [
            Vector2::new(0.3, -0.2),
            Vector2::new(-1.5, 2.0),
            Vector2::new(1e-5, 0.0),
        ] {
            let j = l.jacobian(&n);
            let h = 1e-7;
            for k in 0..2 {
                let mut dn = Vector2::zeros();
                dn[k] = h;
                let fd = (l.distort(&(n + dn)) - l.distort(&(n - dn))) / (2.0 * h);
                assert!((fd - j.column(k)).norm() < 1e-6, "{n:?} {fd:?} {j:?}");
            }
        }
    }
}
