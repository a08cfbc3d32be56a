//! The camera model: a pinhole lens with radial-tangential ("plumb_bob") distortion, or an
//! equidistant fisheye lens ([`crate::fisheye`]).
//!
//! ## Pinhole ([`Lens::Pinhole`], the default)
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
//!
//! ## Equidistant fisheye ([`Lens::Equidistant`])
//! `theta = atan2(sqrt(X^2 + Y^2), Z)`, `theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)`,
//! `(xd, yd) = theta_d (X, Y) / sqrt(X^2 + Y^2)`, then the same intrinsics (formula and
//! domain in [`crate::fisheye`]). Points behind the camera plane (`Z <= 0`) project when
//! the lens sees them (`theta < max_theta`); "normalized coordinates" `(X/Z, Y/Z)` and
//! [`CameraModel::unproject`] exist only in front of it, [`CameraModel::pixel_to_ray`]
//! everywhere in the field of view.
//!
//! The lens is a field beside `distortion` rather than a variant of it so that the
//! radial-tangential coefficients keep their meaning and every `distortion: Distortion {..}`
//! in the workspace keeps compiling; a fisheye camera's `distortion` must be zero
//! ([`CameraModel::validate`]).

use crate::fisheye::FisheyeDistortion;
use crate::{CoreError, Result};
use nalgebra::{Matrix2, Matrix2x3, Point2, Point3, Vector2, Vector3};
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

/// The lens model of a [`CameraModel`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Lens {
    /// Perspective projection `(X/Z, Y/Z)`, distorted by the camera's radial-tangential
    /// `distortion` (ROS `plumb_bob`, Kalibr `radtan`).
    #[default]
    Pinhole,
    /// Equidistant fisheye (Kannala-Brandt; OpenCV `cv::fisheye`, ROS and Kalibr
    /// `equidistant`) with its four coefficients; the camera's `distortion` is zero.
    Equidistant(FisheyeDistortion),
}

/// Fisheye coefficients that fold (`theta_d` stops increasing) closer than this to the
/// optical axis (rad, 20 degrees) are a broken calibration, not a lens.
const MIN_FISHEYE_FIELD: f64 = 0.35;
/// Below this distance from the optical axis (in units of the depth) a fisheye projection
/// takes its pinhole limit (exact to the last bit at this size).
const FISHEYE_AXIS_EPSILON: f64 = 1e-12;

/// A calibrated camera: image size, intrinsics, lens and distortion.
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
    /// Radial-tangential lens distortion of a pinhole lens (zero for a fisheye).
    pub distortion: Distortion,
    /// The lens model ([`Lens::Pinhole`] unless a calibration file says otherwise).
    #[serde(default)]
    pub lens: Lens,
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
            lens: Lens::Pinhole,
        };
        cam.validate()?;
        Ok(cam)
    }

    /// A validated equidistant (fisheye) camera: as [`CameraModel::new`], and coefficients
    /// that keep `theta_d` increasing at least 20 degrees off the axis.
    pub fn equidistant(
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        fisheye: FisheyeDistortion,
    ) -> Result<Self> {
        let cam = Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion: Distortion::default(),
            lens: Lens::Equidistant(fisheye),
        };
        cam.validate()?;
        Ok(cam)
    }

    /// True for a pinhole lens without distortion (`pixel = K (X/Z, Y/Z, 1)`): callers may
    /// take the linear shortcuts (homographies, `K^-1`).
    pub fn is_ideal_pinhole(&self) -> bool {
        matches!(self.lens, Lens::Pinhole) && self.distortion.is_zero()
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
            lens: Lens::Pinhole,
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
        if let Lens::Equidistant(f) = self.lens {
            for (name, v) in [("k1", f.k1), ("k2", f.k2), ("k3", f.k3), ("k4", f.k4)] {
                if !v.is_finite() {
                    return bad(name, v, "fisheye coefficient must be finite");
                }
            }
            if !d.is_zero() {
                return bad(
                    "distortion",
                    d.k1,
                    "a fisheye lens takes no radial-tangential coefficients",
                );
            }
            let max = f.max_theta();
            if max < MIN_FISHEYE_FIELD {
                return bad(
                    "k1",
                    max,
                    "fisheye coefficients fold (theta_d stops increasing) within 20 degrees of the axis",
                );
            }
        }
        Ok(())
    }

    /// Projects a point of the camera frame to a pixel; `None` behind the camera (pinhole)
    /// or outside the lens' field (fisheye: `theta >= max_theta`, see the module docs).
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        match self.lens {
            Lens::Pinhole => {
                if p.z <= 1e-9 {
                    return None;
                }
                let n = Vector2::new(p.x / p.z, p.y / p.z);
                Some(self.normalized_to_pixel(&n))
            }
            Lens::Equidistant(f) => {
                let d = fisheye_distorted(&f, &p.coords)?;
                Some(Point2::new(
                    self.fx * d.x + self.cx,
                    self.fy * d.y + self.cy,
                ))
            }
        }
    }

    /// Projects a camera-frame point to a pixel with the 2x3 Jacobian `d pixel / d point`;
    /// `None` where [`CameraModel::project`] is `None`.
    pub fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        let k = Matrix2::new(self.fx, 0.0, 0.0, self.fy);
        match self.lens {
            Lens::Pinhole => {
                if p.z <= 1e-9 {
                    return None;
                }
                let iz = 1.0 / p.z;
                let n = Vector2::new(p.x * iz, p.y * iz);
                let dn_dp = Matrix2x3::new(iz, 0.0, -n.x * iz, 0.0, iz, -n.y * iz);
                let (pix, dd) = if self.distortion.is_zero() {
                    (n, Matrix2::identity())
                } else {
                    (self.distortion.distort(&n), self.distortion.jacobian(&n))
                };
                let px = Point2::new(self.fx * pix.x + self.cx, self.fy * pix.y + self.cy);
                Some((px, k * dd * dn_dp))
            }
            Lens::Equidistant(f) => {
                let d = fisheye_distorted(&f, p)?;
                let px = Point2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy);
                Some((px, k * fisheye_jacobian(&f, p)))
            }
        }
    }

    /// Normalized (undistorted) coordinates `(X/Z, Y/Z)` to a pixel: distort, then apply
    /// intrinsics.
    pub fn normalized_to_pixel(&self, n: &Vector2<f64>) -> Point2<f64> {
        let d = match self.lens {
            Lens::Pinhole => self.distortion.distort(n),
            Lens::Equidistant(f) => f.distort(n),
        };
        Point2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy)
    }

    /// A pixel to undistorted normalized coordinates `(X/Z, Y/Z)`; `None` if the distortion
    /// cannot be inverted there (or, fisheye, the ray is 90 degrees or more off the axis).
    pub fn pixel_to_normalized(&self, px: &Point2<f64>) -> Option<Vector2<f64>> {
        let d = Vector2::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy);
        match self.lens {
            Lens::Pinhole => self.distortion.undistort(&d),
            Lens::Equidistant(f) => f.undistort(&d),
        }
    }

    /// A pixel to the unit ray through it (camera frame), for any direction the lens sees
    /// (a fisheye's rays may point behind the camera plane).
    pub fn pixel_to_ray(&self, px: &Point2<f64>) -> Option<Vector3<f64>> {
        let d = Vector2::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy);
        match self.lens {
            Lens::Pinhole => self
                .distortion
                .undistort(&d)
                .map(|n| Vector3::new(n.x, n.y, 1.0).normalize()),
            Lens::Equidistant(f) => f.ray(&d),
        }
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

/// The fisheye's `(xd, yd)` of a camera-frame point; `None` outside the lens' field.
fn fisheye_distorted(f: &FisheyeDistortion, p: &Vector3<f64>) -> Option<Vector2<f64>> {
    let r = p.x.hypot(p.y);
    if r <= FISHEYE_AXIS_EPSILON * p.z.abs() {
        // On the axis: in front, the pinhole limit theta_d / r -> 1 / Z; behind (or at the
        // centre), no pixel.
        return (p.z > 0.0).then(|| Vector2::new(p.x / p.z, p.y / p.z));
    }
    let theta = r.atan2(p.z);
    if !f.accepts(theta) {
        return None;
    }
    let s = f.theta_d(theta) / r;
    Some(Vector2::new(p.x * s, p.y * s))
}

/// `d (xd, yd) / d P` of [`fisheye_distorted`], with `s = theta_d / r`, `rho^2 = r^2 + Z^2`:
/// `d/d(X,Y) = s I + (X,Y) ds/d(X,Y)`, `ds/dr = (theta_d' Z / rho^2 - s) / r`,
/// `ds/dZ = -theta_d' / rho^2`.
fn fisheye_jacobian(f: &FisheyeDistortion, p: &Vector3<f64>) -> Matrix2x3<f64> {
    let r = p.x.hypot(p.y);
    if r <= FISHEYE_AXIS_EPSILON * p.z.abs() {
        // Only reached in front of the camera (behind, `fisheye_distorted` is `None`).
        let iz = 1.0 / p.z;
        return Matrix2x3::new(iz, 0.0, -p.x * iz * iz, 0.0, iz, -p.y * iz * iz);
    }
    let theta = r.atan2(p.z);
    let rho2 = r * r + p.z * p.z;
    let s = f.theta_d(theta) / r;
    let dtd = f.theta_d_derivative(theta);
    let ds_dr = (dtd * p.z / rho2 - s) / r;
    let ds_dz = -dtd / rho2;
    let (ux, uy) = (p.x / r, p.y / r);
    Matrix2x3::new(
        s + p.x * ds_dr * ux,
        p.x * ds_dr * uy,
        p.x * ds_dz,
        p.y * ds_dr * ux,
        s + p.y * ds_dr * uy,
        p.y * ds_dz,
    )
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

    /// A 640x480 fisheye of about 190 degrees diagonal (a real equidistant calibration's
    /// order of magnitude).
    fn fisheye() -> CameraModel {
        let f = FisheyeDistortion::from_coefficients([-0.013, 0.021, -0.012, 0.0025]);
        CameraModel::equidistant(640, 480, 200.0, 201.0, 321.3, 238.7, f).unwrap()
    }

    #[test]
    fn fisheye_project_unproject_round_trips_over_the_field_of_view() {
        let cam = fisheye();
        let max = match cam.lens {
            Lens::Equidistant(f) => f.max_theta(),
            Lens::Pinhole => 0.0,
        };
        assert!(max > 1.9, "{max}");
        let mut behind = 0;
        for i in 0..40 {
            // up to 108 degrees off the axis: points behind the camera plane too
            let theta = i as f64 * 0.0475;
            for k in 0..12 {
                let phi = k as f64 * std::f64::consts::PI / 6.0 + 0.1;
                let dir = Vector3::new(
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    theta.cos(),
                );
                let p = Point3::from(dir * 2.5);
                let px = cam.project(&p).unwrap_or_else(|| panic!("{theta} {phi}"));
                let ray = cam.pixel_to_ray(&px).unwrap_or_default();
                assert!((ray - dir).norm() < 1e-9, "{theta} {phi}: {ray:?} {dir:?}");
                if p.z > 1e-3 {
                    let n = cam.pixel_to_normalized(&px).unwrap_or_default();
                    assert!(
                        (n - Vector2::new(p.x / p.z, p.y / p.z)).norm() < 1e-8 * (1.0 + n.norm())
                    );
                    let ray = cam.unproject(&px).unwrap_or_default();
                    assert!((ray * p.z - p.coords).norm() < 1e-8 * p.z * (1.0 + n.norm()));
                    // normalized_to_pixel is project through X/Z
                    assert!((cam.normalized_to_pixel(&n) - px).norm() < 1e-9);
                } else {
                    behind += 1;
                    assert!(cam.unproject(&px).is_none());
                }
            }
        }
        assert!(behind > 0);
        // the backward axis and points past the fold have no pixel
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        assert!(cam.project(&Point3::new(0.0, 0.0, 0.0)).is_none());
        // a lens whose theta_d folds at 1.8 rad sees up to there
        let fold = FisheyeDistortion::from_coefficients([-1.0 / (3.0 * 1.8 * 1.8), 0.0, 0.0, 0.0]);
        let folding = CameraModel {
            lens: Lens::Equidistant(fold),
            ..cam
        };
        let at = |t: f64| Point3::new(t.sin(), 0.0, t.cos());
        assert!(folding.project(&at(1.75)).is_some());
        assert!(folding.project(&at(1.85)).is_none());
        // the optical axis lands on the principal point
        let c = cam.project(&Point3::new(0.0, 0.0, 3.0)).unwrap_or_default();
        assert_eq!((c.x, c.y), (cam.cx, cam.cy));
    }

    #[test]
    fn fisheye_jacobian_matches_finite_differences() {
        let cam = fisheye();
        for p in [
            Vector3::new(0.3, -0.2, 1.0),
            Vector3::new(-1.5, 2.0, 0.7),
            Vector3::new(1.0, 0.5, -0.2),
            Vector3::new(1e-14, 0.0, 2.0),
        ] {
            let (px, j) = cam
                .project_with_jacobian(&p)
                .unwrap_or_else(|| panic!("{p:?}"));
            assert_eq!(Some(px), cam.project(&Point3::from(p)));
            let h = 1e-6;
            for k in 0..3 {
                let mut dp = Vector3::zeros();
                dp[k] = h;
                let (a, b) = (
                    cam.project(&Point3::from(p + dp)).unwrap_or_default(),
                    cam.project(&Point3::from(p - dp)).unwrap_or_default(),
                );
                let fd = (a - b) / (2.0 * h);
                assert!((fd - j.column(k)).norm() < 1e-4, "{p:?} {k}: {fd:?} {j:?}");
            }
        }
    }

    #[test]
    fn pinhole_jacobian_matches_finite_differences() {
        let cam = distorted();
        let p = Vector3::new(0.3, -0.2, 1.4);
        let (px, j) = cam.project_with_jacobian(&p).unwrap_or_else(|| panic!());
        assert!((px - cam.project(&Point3::from(p)).unwrap_or_default()).norm() < 1e-12);
        let h = 1e-6;
        for k in 0..3 {
            let mut dp = Vector3::zeros();
            dp[k] = h;
            let a = cam.project(&Point3::from(p + dp)).unwrap_or_default();
            let b = cam.project(&Point3::from(p - dp)).unwrap_or_default();
            assert!(((a - b) / (2.0 * h) - j.column(k)).norm() < 1e-4);
        }
    }

    #[test]
    fn an_undistorted_fisheye_pixel_is_the_ideal_pinhole_pixel() {
        // Removing the fisheye's distortion gives the pixel of a pinhole camera with no
        // distortion and the same intrinsics, and near the axis the two lenses agree.
        let cam = fisheye();
        let pinhole = CameraModel::new(
            640,
            480,
            cam.fx,
            cam.fy,
            cam.cx,
            cam.cy,
            Distortion::default(),
        )
        .unwrap();
        for &(x, y, z) in &[
            (0.1, -0.2, 1.0),
            (-0.9, 0.6, 1.0),
            (2.0, 1.5, 1.0),
            (0.0, 0.0, 1.0),
        ] {
            let p = Point3::new(x, y, z);
            let fish = cam.project(&p).unwrap_or_default();
            let ideal = pinhole.project(&p).unwrap_or_default();
            let u = cam.undistort_pixel(&fish).unwrap_or_default();
            assert!(
                (u - ideal).norm() < 1e-7 * (1.0 + (ideal - Point2::new(cam.cx, cam.cy)).norm()),
                "{u:?} {ideal:?}"
            );
            assert!((cam.distort_pixel(&ideal) - fish).norm() < 1e-9);
        }
        let near = Point3::new(1e-4, -2e-4, 1.0);
        let d = cam.project(&near).unwrap_or_default() - pinhole.project(&near).unwrap_or_default();
        assert!(d.norm() < 1e-8, "{d:?}");
        assert!(!cam.is_ideal_pinhole() && pinhole.is_ideal_pinhole());
    }

    #[test]
    fn fisheye_validation_names_the_field() {
        let mut c = fisheye();
        c.lens = Lens::Equidistant(FisheyeDistortion::from_coefficients([
            0.0,
            f64::NAN,
            0.0,
            0.0,
        ]));
        assert!(matches!(
            c.validate(),
            Err(CoreError::InvalidParameter { name: "k2", .. })
        ));
        let mut c = fisheye();
        c.distortion.k1 = 0.1;
        assert!(matches!(
            c.validate(),
            Err(CoreError::InvalidParameter {
                name: "distortion",
                ..
            })
        ));
        // theta_d folds at 0.2 rad: not a lens
        let f = FisheyeDistortion::from_coefficients([-1.0 / 0.12, 0.0, 0.0, 0.0]);
        let r = CameraModel::equidistant(640, 480, 200.0, 200.0, 320.0, 240.0, f);
        assert!(matches!(
            r,
            Err(CoreError::InvalidParameter { name: "k1", .. })
        ));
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
