//! Rigid transforms: SO(3), SE(3) and SE(2), with exp/log, compose, inverse, interpolation.
//!
//! Names follow `a_from_b` (see the crate docs): `a_from_b * b_from_c = a_from_c`.
//!
//! Tangent vectors are ordered translation first, then rotation:
//! SE(3) `xi = (rho, phi)` with `rho, phi` in R^3, SE(2) `xi = (rho_x, rho_y, theta)`.
//!
//! Equations (Barfoot, *State Estimation for Robotics*, sec. 7.1; Sola et al., *A micro Lie
//! theory*, app. A-B):
//! - SO(3): `exp(phi) = I + sin(t)/t [phi]x + (1-cos t)/t^2 [phi]x^2`, `t = |phi|`
//!   (done through the unit quaternion `(cos t/2, sin(t/2) phi/t)`).
//! - SE(3): `exp(rho, phi) = (exp(phi), V(phi) rho)` with
//!   `V = I + (1-cos t)/t^2 [phi]x + (t - sin t)/t^3 [phi]x^2`.
//! - SE(2): `exp(rho, th) = (R(th), V(th) rho)` with
//!   `V = 1/th [[sin th, -(1-cos th)], [1-cos th, sin th]]`.

use nalgebra::{
    Isometry3, Matrix2, Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector2, Vector3,
    Vector6,
};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::ops::Mul;

/// Below this angle (rad) the series expansions replace the closed forms.
const SMALL_ANGLE: f64 = 1e-6;

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = (a + PI).rem_euclid(2.0 * PI) - PI;
    if r <= -PI {
        r += 2.0 * PI;
    }
    r
}

/// Skew-symmetric matrix `[v]x`, so that `[v]x w = v x w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// A 3D rotation, stored as a unit quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct So3 {
    /// The rotation as a unit quaternion.
    pub quaternion: UnitQuaternion<f64>,
}

impl Default for So3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl So3 {
    /// No rotation.
    pub fn identity() -> Self {
        Self {
            quaternion: UnitQuaternion::identity(),
        }
    }
    /// From a unit quaternion.
    pub fn from_quaternion(quaternion: UnitQuaternion<f64>) -> Self {
        Self { quaternion }
    }
    /// From a rotation matrix, re-orthonormalised to the nearest rotation (Frobenius norm):
    /// `R = U diag(1, 1, det(U V^T)) V^T` from the SVD `m = U S V^T`. (nalgebra's
    /// iterative `Rotation3::from_matrix` starts from the identity and stops short of
    /// rotations near a half turn, such as a face-on tag's `camera_from_tag`.)
    pub fn from_matrix(m: &Matrix3<f64>) -> Self {
        let svd = m.svd(true, true);
        let nearest = match (svd.u, svd.v_t) {
            (Some(u), Some(v_t)) => {
                let mut d = Matrix3::identity();
                if (u * v_t).determinant() < 0.0 {
                    d[(2, 2)] = -1.0;
                }
                u * d * v_t
            }
            _ => *m,
        };
        let rot = nalgebra::Rotation3::from_matrix_unchecked(nearest);
        Self {
            quaternion: UnitQuaternion::from_rotation_matrix(&rot),
        }
    }
    /// From roll, pitch, yaw (rad): `R = Rz(yaw) Ry(pitch) Rx(roll)` (ROS / the thesis).
    pub fn from_rpy(roll: f64, pitch: f64, yaw: f64) -> Self {
        Self {
            quaternion: UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        }
    }
    /// Roll, pitch, yaw (rad) with `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn to_rpy(&self) -> (f64, f64, f64) {
        self.quaternion.euler_angles()
    }
    /// The exponential map: rotation vector (axis * angle) to rotation.
    pub fn exp(phi: &Vector3<f64>) -> Self {
        Self {
            quaternion: UnitQuaternion::from_scaled_axis(*phi),
        }
    }
    /// The logarithm: rotation to rotation vector, angle in `[0, pi]`.
    pub fn log(&self) -> Vector3<f64> {
        self.quaternion.scaled_axis()
    }
    /// The 3x3 rotation matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        self.quaternion.to_rotation_matrix().into_inner()
    }
    /// The inverse rotation.
    pub fn inverse(&self) -> Self {
        Self {
            quaternion: self.quaternion.inverse(),
        }
    }
    /// Rotates a vector.
    pub fn rotate(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.quaternion * v
    }
    /// Geodesic interpolation: `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn interpolate(&self, other: &Self, t: f64) -> Self {
        let delta = (self.inverse() * *other).log();
        *self * Self::exp(&(delta * t))
    }
    /// Rotation angle in `[0, pi]`.
    pub fn angle(&self) -> f64 {
        self.quaternion.angle()
    }
}

impl Mul for So3 {
    type Output = So3;
    fn mul(self, rhs: So3) -> So3 {
        So3 {
            quaternion: self.quaternion * rhs.quaternion,
        }
    }
}

/// A rigid 3D transform `a_from_b`: `p_a = R p_b + t`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Se3 {
    /// Rotation part.
    pub rotation: So3,
    /// Translation part: the origin of `b` expressed in `a`.
    pub translation: Vector3<f64>,
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rotation: So3::identity(),
            translation: Vector3::zeros(),
        }
    }
    /// From rotation and translation.
    pub fn new(rotation: So3, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }
    /// From x, y, z (m) and roll, pitch, yaw (rad), the thesis's tag-map form.
    pub fn from_xyz_rpy(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Self {
        Self::new(So3::from_rpy(roll, pitch, yaw), Vector3::new(x, y, z))
    }
    /// From a rotation matrix and translation.
    pub fn from_rt(r: &Matrix3<f64>, t: &Vector3<f64>) -> Self {
        Self::new(So3::from_matrix(r), *t)
    }
    /// The exponential map of `xi = (rho, phi)`.
    pub fn exp(xi: &Vector6<f64>) -> Self {
        let rho = Vector3::new(xi[0], xi[1], xi[2]);
        let phi = Vector3::new(xi[3], xi[4], xi[5]);
        Self::new(So3::exp(&phi), so3_left_jacobian(&phi) * rho)
    }
    /// The logarithm, inverse of [`Se3::exp`].
    pub fn log(&self) -> Vector6<f64> {
        let phi = self.rotation.log();
        let v = so3_left_jacobian(&phi);
        // V is invertible for |phi| < 2 pi; log returns |phi| <= pi.
        let rho = v
            .try_inverse()
            .map(|vi| vi * self.translation)
            .unwrap_or(self.translation);
        Vector6::new(rho.x, rho.y, rho.z, phi.x, phi.y, phi.z)
    }
    /// The inverse transform `b_from_a`.
    pub fn inverse(&self) -> Self {
        let r_inv = self.rotation.inverse();
        Self::new(r_inv, -r_inv.rotate(&self.translation))
    }
    /// Maps a point of frame `b` into frame `a`.
    pub fn transform_point(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.rotation.rotate(&p.coords) + self.translation)
    }
    /// Rotates a direction (no translation).
    pub fn transform_vector(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.rotate(v)
    }
    /// Geodesic interpolation on SE(3): `self * exp(t log(self^-1 other))`.
    pub fn interpolate(&self, other: &Self, t: f64) -> Self {
        let delta = (self.inverse() * *other).log();
        *self * Self::exp(&(delta * t))
    }
    /// 4x4 homogeneous matrix.
    pub fn matrix(&self) -> nalgebra::Matrix4<f64> {
        self.to_isometry().to_homogeneous()
    }
    /// As a nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.translation),
            self.rotation.quaternion,
        )
    }
    /// Drops z, roll and pitch: the planar pose (x, y, yaw) of this transform, where yaw is
    /// the heading of the transformed x axis in the xy plane.
    pub fn to_se2(&self) -> Se2 {
        let x_axis = self.rotation.rotate(&Vector3::x());
        Se2::new(
            self.translation.x,
            self.translation.y,
            x_axis.y.atan2(x_axis.x),
        )
    }
}

impl Mul for Se3 {
    type Output = Se3;
    fn mul(self, rhs: Se3) -> Se3 {
        Se3::new(
            self.rotation * rhs.rotation,
            self.rotation.rotate(&rhs.translation) + self.translation,
        )
    }
}

/// The left Jacobian `V(phi)` of SO(3), used by SE(3) exp/log.
pub fn so3_left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let k = skew(phi);
    if t < SMALL_ANGLE {
        return Matrix3::identity() + 0.5 * k + k * k / 6.0;
    }
    let t2 = t * t;
    Matrix3::identity() + (1.0 - t.cos()) / t2 * k + (t - t.sin()) / (t2 * t) * k * k
}

/// A planar rigid transform `a_from_b`: translation `(x, y)` and rotation `theta` (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Se2 {
    /// x of `b`'s origin in `a` (m).
    pub x: f64,
    /// y of `b`'s origin in `a` (m).
    pub y: f64,
    /// Heading of `b`'s x axis in `a` (rad), kept in `(-pi, pi]`.
    pub theta: f64,
}

impl Se2 {
    /// A new pose; `theta` is wrapped to `(-pi, pi]`.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self {
            x,
            y,
            theta: wrap_angle(theta),
        }
    }
    /// The identity.
    pub fn identity() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }
    /// `(x, y, theta)` as a vector.
    pub fn to_vector(&self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.x, self.y, self.theta)
    }
    /// From `(x, y, theta)`.
    pub fn from_vector(v: &nalgebra::Vector3<f64>) -> Self {
        Self::new(v[0], v[1], v[2])
    }
    /// The translation part.
    pub fn translation(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }
    /// The 2x2 rotation matrix.
    pub fn rotation_matrix(&self) -> Matrix2<f64> {
        let (s, c) = self.theta.sin_cos();
        Matrix2::new(c, -s, s, c)
    }
    /// The exponential map of `(rho_x, rho_y, theta)`.
    pub fn exp(xi: &nalgebra::Vector3<f64>) -> Self {
        let th = xi[2];
        let (a, b) = if th.abs() < SMALL_ANGLE {
            (1.0 - th * th / 6.0, th / 2.0)
        } else {
            (th.sin() / th, (1.0 - th.cos()) / th)
        };
        Self::new(a * xi[0] - b * xi[1], b * xi[0] + a * xi[1], th)
    }
    /// The logarithm, inverse of [`Se2::exp`].
    pub fn log(&self) -> nalgebra::Vector3<f64> {
        let th = self.theta;
        let (a, b) = if th.abs() < SMALL_ANGLE {
            (1.0 - th * th / 6.0, th / 2.0)
        } else {
            (th.sin() / th, (1.0 - th.cos()) / th)
        };
        // V = [[a, -b], [b, a]], V^-1 = 1/(a^2+b^2) [[a, b], [-b, a]]
        let d = a * a + b * b;
        nalgebra::Vector3::new(
            (a * self.x + b * self.y) / d,
            (-b * self.x + a * self.y) / d,
            th,
        )
    }
    /// The inverse `b_from_a`.
    pub fn inverse(&self) -> Self {
        let (s, c) = self.theta.sin_cos();
        Self::new(
            -(c * self.x + s * self.y),
            s * self.x - c * self.y,
            -self.theta,
        )
    }
    /// Maps a point of frame `b` into frame `a`.
    pub fn transform_point(&self, p: &Point2<f64>) -> Point2<f64> {
        let (s, c) = self.theta.sin_cos();
        Point2::new(c * p.x - s * p.y + self.x, s * p.x + c * p.y + self.y)
    }
    /// Geodesic interpolation.
    pub fn interpolate(&self, other: &Self, t: f64) -> Self {
        let delta = (self.inverse() * *other).log();
        *self * Self::exp(&(delta * t))
    }
    /// As a 3D transform in the plane z = 0 (rotation about z).
    pub fn to_se3(&self) -> Se3 {
        Se3::new(
            So3::from_rpy(0.0, 0.0, self.theta),
            Vector3::new(self.x, self.y, 0.0),
        )
    }
    /// 3x3 homogeneous matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        let (s, c) = self.theta.sin_cos();
        Matrix3::new(c, -s, self.x, s, c, self.y, 0.0, 0.0, 1.0)
    }
    /// Distance between the two translations (m).
    pub fn distance(&self, other: &Self) -> f64 {
        ((self.x - other.x).powi(2) + (self.y - other.y).powi(2)).sqrt()
    }
}

impl Mul for Se2 {
    type Output = Se2;
    fn mul(self, rhs: Se2) -> Se2 {
        let (s, c) = self.theta.sin_cos();
        Se2::new(
            c * rhs.x - s * rhs.y + self.x,
            s * rhs.x + c * rhs.y + self.y,
            self.theta + rhs.theta,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn from_matrix_keeps_rotations_near_a_half_turn() {
        // A face-on tag's camera_from_tag is a half turn about x, give or take a degree.
        for (roll, pitch, yaw) in [
            (PI, 0.0, 0.7),
            (PI, 0.02, 0.0),
            (PI - 1e-3, 0.0, 0.01),
            (0.3, PI, -0.2),
        ] {
            let r = So3::from_rpy(roll, pitch, yaw);
            let back = So3::from_matrix(&r.matrix());
            assert!((back.inverse() * r).angle() < 1e-12, "{roll} {pitch} {yaw}");
        }
        // A slightly scaled matrix comes back as its rotation.
        for (roll, pitch, yaw) in [(0.1, -0.2, 2.5), (PI, 0.02, 0.0), (PI - 1e-3, 0.0, 0.01)] {
            let r = So3::from_rpy(roll, pitch, yaw);
            let mut m = r.matrix() * 1.001;
            m[(0, 1)] += 1e-4;
            let back = So3::from_matrix(&m);
            assert!((back.inverse() * r).angle() < 1e-3, "{roll} {pitch} {yaw}");
        }
    }

    const TOL: f64 = 1e-9;

    fn se3_close(a: &Se3, b: &Se3) -> bool {
        (a.translation - b.translation).norm() < TOL
            && (a.rotation.inverse() * b.rotation).angle() < TOL
    }
    fn se2_close(a: &Se2, b: &Se2) -> bool {
        (a.x - b.x).abs() < TOL
            && (a.y - b.y).abs() < TOL
            && wrap_angle(a.theta - b.theta).abs() < TOL
    }
    fn arb_se3() -> impl Strategy<Value = Se3> {
        (prop::array::uniform6(-3.0f64..3.0)).prop_map(|v| {
            let phi = Vector3::new(v[3], v[4], v[5]);
            // keep rotation angles below pi so log is unique
            let phi = if phi.norm() > 3.0 {
                phi * (3.0 / phi.norm())
            } else {
                phi
            };
            Se3::exp(&Vector6::new(v[0], v[1], v[2], phi.x, phi.y, phi.z))
        })
    }
    fn arb_se2() -> impl Strategy<Value = Se2> {
        (-5.0f64..5.0, -5.0f64..5.0, -3.1f64..3.1).prop_map(|(x, y, t)| Se2::new(x, y, t))
    }

    proptest! {
        #[test]
        fn se3_group_laws(a in arb_se3(), b in arb_se3(), c in arb_se3()) {
            prop_assert!(se3_close(&((a * b) * c), &(a * (b * c))));
            prop_assert!(se3_close(&(a * a.inverse()), &Se3::identity()));
            prop_assert!(se3_close(&(a * Se3::identity()), &a));
            prop_assert!(se3_close(&(a * b).inverse(), &(b.inverse() * a.inverse())));
        }
        #[test]
        fn se3_exp_log_round_trip(a in arb_se3()) {
            prop_assert!(se3_close(&Se3::exp(&a.log()), &a));
        }
        #[test]
        fn se3_action_matches_matrix(a in arb_se3(), x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
            let p = Point3::new(x, y, z);
            let m = a.matrix() * nalgebra::Vector4::new(x, y, z, 1.0);
            let q = a.transform_point(&p);
            prop_assert!((q.coords - m.xyz()).norm() < TOL);
        }
        #[test]
        fn se3_interpolation_ends(a in arb_se3(), b in arb_se3()) {
            prop_assert!(se3_close(&a.interpolate(&b, 0.0), &a));
            prop_assert!(se3_close(&a.interpolate(&b, 1.0), &b));
        }
        #[test]
        fn so3_rpy_round_trip(r in -3.0f64..3.0, p in -1.5f64..1.5, y in -3.0f64..3.0) {
            let q = So3::from_rpy(r, p, y);
            let (r2, p2, y2) = q.to_rpy();
            prop_assert!((So3::from_rpy(r2, p2, y2).inverse() * q).angle() < TOL);
            // R = Rz Ry Rx
            let m = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), y)
                * nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), p)
                * nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), r);
            prop_assert!((m.into_inner() - q.matrix()).norm() < TOL);
        }
        #[test]
        fn se2_group_laws(a in arb_se2(), b in arb_se2(), c in arb_se2()) {
            prop_assert!(se2_close(&((a * b) * c), &(a * (b * c))));
            prop_assert!(se2_close(&(a * a.inverse()), &Se2::identity()));
            prop_assert!(se2_close(&(a * b).inverse(), &(b.inverse() * a.inverse())));
        }
        #[test]
        fn se2_exp_log_round_trip(a in arb_se2()) {
            prop_assert!(se2_close(&Se2::exp(&a.log()), &a));
        }
        #[test]
        fn se2_agrees_with_se3(a in arb_se2(), b in arb_se2()) {
            prop_assert!(se3_close(&(a * b).to_se3(), &(a.to_se3() * b.to_se3())));
            prop_assert!(se2_close(&a.to_se3().to_se2(), &a));
            let p = Point2::new(0.3, -1.2);
            let q = a.transform_point(&p);
            let m = a.matrix() * Vector3::new(p.x, p.y, 1.0);
            prop_assert!((q.x - m.x).abs() < TOL && (q.y - m.y).abs() < TOL);
        }
    }

    #[test]
    fn wrap_angle_range() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
    }

    #[test]
    fn se2_small_angle_exp_is_continuous() {
        let a = Se2::exp(&nalgebra::Vector3::new(1.0, 2.0, 1e-8));
        let b = Se2::exp(&nalgebra::Vector3::new(1.0, 2.0, 1e-5));
        assert!(a.distance(&b) < 1e-4);
    }
}
