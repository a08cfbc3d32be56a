//! The robot description the software needs: camera mount and wheel geometry.

use crate::geometry::Se3;
use crate::{CoreError, Result};

/// Default encoder resolution: the Kobuki base's 2578.33 ticks per wheel revolution
/// (Kobuki protocol documentation: 11.7 ticks/mm at 35 mm radius).
pub const DEFAULT_TICKS_PER_REVOLUTION: f64 = 2578.33;

/// Camera mount and wheels of a differential-drive robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotConfig {
    /// Pose of the camera optical frame in the base frame.
    pub base_from_camera: Se3,
    /// Wheel radius (m).
    pub wheel_radius: f64,
    /// Distance between the wheel contact points (m).
    pub wheel_separation: f64,
    /// Encoder ticks per wheel revolution.
    pub ticks_per_revolution: f64,
}

impl RobotConfig {
    /// A validated robot description.
    pub fn new(
        base_from_camera: Se3,
        wheel_radius: f64,
        wheel_separation: f64,
        ticks_per_revolution: f64,
    ) -> Result<Self> {
        let r = Self {
            base_from_camera,
            wheel_radius,
            wheel_separation,
            ticks_per_revolution,
        };
        r.validate()?;
        Ok(r)
    }

    /// Positive finite wheel figures and a finite mount.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("wheel_radius", self.wheel_radius),
            ("wheel_separation", self.wheel_separation),
            ("ticks_per_revolution", self.ticks_per_revolution),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CoreError::InvalidParameter {
                    name,
                    value: v,
                    reason: "must be positive and finite",
                });
            }
        }
        let t = self.base_from_camera.translation;
        if !(t.x.is_finite() && t.y.is_finite() && t.z.is_finite()) {
            return Err(CoreError::InvalidParameter {
                name: "base_from_camera",
                value: f64::NAN,
                reason: "translation must be finite",
            });
        }
        Ok(())
    }

    /// The optical frame of a forward-looking camera at `(x, y, z)` on the base: camera z
    /// along base x, camera x along base -y, camera y along base -z.
    pub fn forward_camera(x: f64, y: f64, z: f64) -> Se3 {
        // columns: camera x, y, z axes expressed in base
        let r = nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        Se3::from_rt(&r, &nalgebra::Vector3::new(x, y, z))
    }

    /// TurtleBot 2 (Kobuki base: wheel radius 0.035 m, separation 0.230 m) with the camera
    /// 0.1 m ahead of the base centre at 0.25 m height, looking forward.
    pub fn turtlebot2() -> Self {
        Self {
            base_from_camera: Self::forward_camera(0.1, 0.0, 0.25),
            wheel_radius: 0.035,
            wheel_separation: 0.230,
            ticks_per_revolution: DEFAULT_TICKS_PER_REVOLUTION,
        }
    }

    /// TurtleBot 3 Burger (wheel radius 0.033 m, separation 0.160 m; 4096-tick Dynamixel
    /// encoders) with a forward camera at 0.15 m height.
    pub fn burger() -> Self {
        Self {
            base_from_camera: Self::forward_camera(0.05, 0.0, 0.15),
            wheel_radius: 0.033,
            wheel_separation: 0.160,
            ticks_per_revolution: 4096.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    #[test]
    fn forward_camera_looks_along_base_x() {
        let m = RobotConfig::forward_camera(0.0, 0.0, 0.3);
        // A point 1 m straight ahead of the camera (camera z) is 1 m ahead of the base.
        let p = m.transform_point(&Point3::new(0.0, 0.0, 1.0));
        assert!((p.coords - Vector3::new(1.0, 0.0, 0.3)).norm() < 1e-12);
        // Image right (camera x) is base -y; image down (camera y) is base -z.
        assert!((m.transform_vector(&Vector3::x()) - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((m.transform_vector(&Vector3::y()) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn refuses_bad_wheels() {
        let mut r = RobotConfig::turtlebot2();
        r.wheel_radius = 0.0;
        assert!(r.validate().is_err());
        r.wheel_radius = f64::NAN;
        assert!(r.validate().is_err());
    }
}

/// Speed and acceleration limits of a differential-drive base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    /// Top forward speed (m/s).
    pub max_v: f64,
    /// Top yaw rate (rad/s).
    pub max_w: f64,
    /// Forward acceleration limit (m/s^2).
    pub max_acc_v: f64,
    /// Yaw acceleration limit (rad/s^2).
    pub max_acc_w: f64,
}

impl MotionLimits {
    /// TurtleBot 2: 0.65 m/s, 3.14 rad/s (the thesis's figure, not pi) (REFERENCE.md); accelerations of the Kobuki
    /// velocity smoother defaults (0.8 m/s^2, 5.0 rad/s^2).
    #[allow(clippy::approx_constant)]
    pub fn turtlebot2() -> Self {
        Self {
            max_v: 0.65,
            max_w: 3.14,
            max_acc_v: 0.8,
            max_acc_w: 5.0,
        }
    }
    /// TurtleBot 3 Burger: 0.22 m/s, 2.84 rad/s (REFERENCE.md); accelerations of the
    /// turtlebot3_navigation DWA defaults (2.5 m/s^2, 3.2 rad/s^2).
    pub fn burger() -> Self {
        Self {
            max_v: 0.22,
            max_w: 2.84,
            max_acc_v: 2.5,
            max_acc_w: 3.2,
        }
    }
}

/// The robot's outline on the floor, centred on the base origin (x forward).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Footprint {
    /// A disc of this radius (m).
    Circle {
        /// Radius (m).
        radius: f64,
    },
    /// A rectangle `length` (along x) by `width` (along y), metres.
    Rectangle {
        /// Length along x (m).
        length: f64,
        /// Width along y (m).
        width: f64,
    },
}

impl Footprint {
    /// TurtleBot 2: round, 354 mm across.
    pub fn turtlebot2() -> Self {
        Footprint::Circle { radius: 0.177 }
    }
    /// TurtleBot 3 Burger: 138 mm long, 178 mm wide.
    pub fn burger() -> Self {
        Footprint::Rectangle {
            length: 0.138,
            width: 0.178,
        }
    }
    /// Radius of the smallest disc around the base origin that holds the footprint (m).
    pub fn circumscribed_radius(&self) -> f64 {
        match *self {
            Footprint::Circle { radius } => radius,
            Footprint::Rectangle { length, width } => {
                0.5 * (length * length + width * width).sqrt()
            }
        }
    }
    /// Half the width swept when driving straight (m): the clearance the base origin needs
    /// from a wall it drives along.
    pub fn half_width(&self) -> f64 {
        match *self {
            Footprint::Circle { radius } => radius,
            Footprint::Rectangle { width, .. } => 0.5 * width,
        }
    }
}
