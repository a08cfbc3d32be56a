//! Pinhole camera with radial-tangential ("plumb_bob") distortion.
//!
//! A point `P = (X, Y, Z)` of the camera optical frame (z forward, x right, y down) projects
//! to normalized coordinates `(x, y) = (X/Z, Y/Z)`, is distorted (Brown-Conrady, OpenCV's
//! and ROS' `plumb_bob`):
//!
//! ```text
//! r2 = x^2 + y^2
//! radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//! xd = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//! yd = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
//! ```
//!
//! and lands on pixel `(u, v) = (fx xd + cx, fy yd + cy)` in tagnav's pixel convention
//! (`(0,0)` is the top-left corner of the top-left pixel, see the crate docs).

use crate::{CoreError, Result};
use nalgebra::{Matrix2, Point2, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Radial-tangential distortion coefficients in OpenCV's order.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    /// First radial coefficient (`r^2` term).
    pub k1: f64,
    /// Second radial coefficient (`r^4` term).
    pub k2: f64,
    /// First tangential coefficient.
    pub p1: f64,
    /// Second tangential coefficient.
    pub p2: f64,
    /// Third radial coefficient (`r^6` term).
    pub k3: f64,
}

impl Distortion {
    /// True when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.k1 == 0.0 && self.k2 == 0.0 && self.p1 == 0.0 && self.p2 == 0.0 && self.k3 == 0.0
    }
    /// Distorts normalized coordinates.
    pub fn distort(&self, p: &Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }
    /// Jacobian of [`Distortion::distort`] with respect to `(x, y)`.
    pub fn jacobian(&self, p: &Vector2<f64>) -> Matrix2<f64> {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let dradial_dr2 = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let dxd_dx = radial + x * dradial_dr2 * 2.0 * x + 2.0 * self.p1 * y + self.p2 * 6.0 * x;
        let dxd_dy = x * dradial_dr2 * 2.0 * y + 2.0 * self.p1 * x + self.p2 * 2.0 * y;
        let dyd_dx = y * dradial_dr2 * 2.0 * x + self.p1 * 2.0 * x + 2.0 * self.p2 * y;
        let dyd_dy = radial + y * dradial_dr2 * 2.0 * y + self.p1 * 6.0 * y + 2.0 * self.p2 * x;
        Matrix2::new(dxd_dx, dxd_dy, dyd_dx, dyd_dy)
    }
    /// Inverts [`Distortion::distort`] by Newton's method; `None` if it does not converge.
    pub fn undistort(&self, pd: &Vector2<f64>) -> Option<Vector2<f64>> {
        if self.is_zero() {
            return Some(*pd);
        }
        let mut p = *pd;
        for _ in 0..50 {
            let err = self.distort(&p) - pd;
            if err.norm() < 1e-14 {
                return Some(p);
            }
            let step = self.jacobian(&p).try_inverse()? * err;
            p -= step;
            if !p.x.is_finite() || !p.y.is_finite() {
                return None;
            }
        }
        ((self.distort(&p) - pd).norm() < 1e-10).then_some(p)
    }
}

/// A calibrated camera: image size, intrinsics, distortion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point x (px, tagnav convention).
    pub cx: f64,
    /// Principal point y (px, tagnav convention).
    pub cy: f64,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl CameraModel {
    /// A validated camera: positive focal lengths, principal point inside the image.
    pub fn new(
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        distortion: Distortion,
    ) -> Result<Self> {
        let cam = Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion,
        };
        cam.validate()?;
        Ok(cam)
    }

    /// The thesis's default: RealSense D435 colour stream at 640x480, fx = fy = 615,
    /// principal point at the image centre, no distortion (`shared/REFERENCE.md`).
    pub fn d435_640x480() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 615.0,
            cx: 320.0,
            cy: 240.0,
            distortion: Distortion::default(),
        }
    }

    /// Checks the invariants of [`CameraModel::new`].
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value, reason| {
            Err(CoreError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if self.width == 0 || self.height == 0 {
            return bad(
                "width*height",
                (self.width * self.height) as f64,
                "must be positive",
            );
        }
        if !(self.fx.is_finite() && self.fx > 0.0) {
            return bad("fx", self.fx, "focal length must be positive and finite");
        }
        if !(self.fy.is_finite() && self.fy > 0.0) {
            return bad("fy", self.fy, "focal length must be positive and finite");
        }
        if !(self.cx.is_finite() && self.cx >= 0.0 && self.cx <= self.width as f64) {
            return bad("cx", self.cx, "principal point must lie inside the image");
        }
        if !(self.cy.is_finite() && self.cy >= 0.0 && self.cy <= self.height as f64) {
            return bad("cy", self.cy, "principal point must lie inside the image");
        }
        let d = self.distortion;
        for (name, v) in [
            ("k1", d.k1),
            ("k2", d.k2),
            ("p1", d.p1),
            ("p2", d.p2),
            ("k3", d.k3),
        ] {
            if !v.is_finite() {
                return bad(name, v, "distortion coefficient must be finite");
            }
        }
        Ok(())
    }

    /// Projects a point of the camera frame to a pixel; `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        if p.z <= 1e-9 {
            return None;
        }
        let n = Vector2::new(p.x / p.z, p.y / p.z);
        Some(self.normalized_to_pixel(&n))
    }

    /// Normalized (undistorted) coordinates to a pixel: distort, then apply intrinsics.
    pub fn normalized_to_pixel(&self, n: &Vector2<f64>) -> Point2<f64> {
        let d = self.distortion.distort(n);
        Point2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy)
    }

    /// A pixel to undistorted normalized coordinates `(X/Z, Y/Z)`; `None` if the distortion
    /// cannot be inverted there.
    pub fn pixel_to_normalized(&self, px: &Point2<f64>) -> Option<Vector2<f64>> {
        let d = Vector2::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy);
        self.distortion.undistort(&d)
    }

    /// A pixel to the ray through it, as `(x, y, 1)` in the camera frame.
    pub fn unproject(&self, px: &Point2<f64>) -> Option<Vector3<f64>> {
        self.pixel_to_normalized(px)
            .map(|n| Vector3::new(n.x, n.y, 1.0))
    }

    /// Removes lens distortion from a pixel: the pixel an ideal pinhole camera with the same
    /// intrinsics would see.
    pub fn undistort_pixel(&self, px: &Point2<f64>) -> Option<Point2<f64>> {
        self.pixel_to_normalized(px)
            .map(|n| Point2::new(self.fx * n.x + self.cx, self.fy * n.y + self.cy))
    }

    /// Adds lens distortion to an ideal pinhole pixel.
    pub fn distort_pixel(&self, px: &Point2<f64>) -> Point2<f64> {
        let n = Vector2::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy);
        self.normalized_to_pixel(&n)
    }

    /// True when the pixel lies inside the image.
    pub fn contains(&self, px: &Point2<f64>) -> bool {
        px.x >= 0.0 && px.y >= 0.0 && px.x < self.width as f64 && px.y < self.height as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distorted() -> CameraModel {
        CameraModel {
            distortion: Distortion {
                k1: -0.28,
                k2: 0.07,
                p1: 0.0012,
                p2: -0.0008,
                k3: -0.005,
            },
            ..CameraModel::d435_640x480()
        }
    }

    #[test]
    fn project_unproject_round_trip() {
        let cam = distorted();
        for &(x, y, z) in &[
            (0.1, -0.2, 1.0),
            (-0.5, 0.3, 2.0),
            (0.0, 0.0, 0.5),
            (0.4, 0.35, 1.2),
        ] {
            let p = Point3::new(x, y, z);
            let px = cam
                .project(&p)
                .unwrap_or_else(|| Point2::new(f64::NAN, f64::NAN));
            let ray = cam.unproject(&px).unwrap_or_default();
            assert!(
                (ray * z - p.coords).norm() < 1e-9,
                "{p:?} -> {px:?} -> {ray:?}"
            );
        }
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn distort_undistort_round_trip() {
        let cam = distorted();
        for i in 0..20 {
            for j in 0..15 {
                let px = Point2::new(i as f64 * 32.0 + 3.0, j as f64 * 32.0 + 5.0);
                let u = cam
                    .undistort_pixel(&px)
                    .unwrap_or(Point2::new(f64::NAN, 0.0));
                let back = cam.distort_pixel(&u);
                assert!((back - px).norm() < 1e-9, "{px:?} {back:?}");
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let d = distorted().distortion;
        let p = Vector2::new(0.3, -0.2);
        let j = d.jacobian(&p);
        let h = 1e-7;
        for k in 0..2 {
            let mut dp = Vector2::zeros();
            dp[k] = h;
            let fd = (d.distort(&(p + dp)) - d.distort(&(p - dp))) / (2.0 * h);
            assert!((fd - j.column(k)).norm() < 1e-6);
        }
    }

    #[test]
    fn validation_names_the_field() {
        let mut c = CameraModel::d435_640x480();
        c.fx = -1.0;
        assert!(matches!(
            c.validate(),
            Err(CoreError::InvalidParameter { name: "fx", .. })
        ));
        let mut c = CameraModel::d435_640x480();
        c.cx = 900.0;
        assert!(matches!(
            c.validate(),
            Err(CoreError::InvalidParameter { name: "cx", .. })
        ));
    }
}
