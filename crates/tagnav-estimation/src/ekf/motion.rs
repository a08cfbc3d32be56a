//! Wheel odometry to body motion, and the motion model with its noise.
//!
//! ## Differential drive (thesis eq. 3.17-3.19)
//! With wheel radius `r`, wheel separation `d` and wheel travel `dl = r phi_l`,
//! `dr = r phi_r` over one interval, the base moves `ds = (dr + dl) / 2` along its path and
//! turns `dth = (dr - dl) / d` (eq. 3.17-3.18 integrated over the interval). Eq. 3.19 steps
//! the position along the heading `theta + dth`; tagnav integrates the arc exactly instead:
//! constant wheel speeds over the interval give a constant-curvature arc, which is the SE(2)
//! exponential of the body twist `xi = (ds, 0, dth)`:
//!
//! `x' = x + ds sinc(dth/2) cos(theta + dth/2)`, `y' = y + ds sinc(dth/2) sin(theta + dth/2)`,
//! `theta' = theta + dth`, whose straight-line limit (`dth -> 0`) is `x' = x + ds cos theta`.
//!
//! An odometry pose reading gives the relative motion `delta = odom_from_prev^-1 odom_from_cur`
//! directly; its twist is `log(delta)` (a lateral component allowed).
//!
//! ## Noise (Thrun, Burgard, Fox, *Probabilistic Robotics*, table 5.6, `sample_motion_model_odometry`)
//! The relative motion is decomposed into `rot1` (turn toward the chord), `trans` (chord
//! length, signed: negative when driving backwards) and `rot2` (the rest of the turn), each
//! with an independent zero-mean error of variance
//! `var(rot1) = a1 rot1^2 + a2 trans^2`, `var(trans) = a3 trans^2 + a4 (rot1^2 + rot2^2)`,
//! `var(rot2) = a1 rot2^2 + a2 trans^2`, propagated to the state by the Jacobian `V` of
//! `g = (x + trans cos(theta + rot1), y + trans sin(theta + rot1), theta + rot1 + rot2)`
//! with respect to `(rot1, trans, rot2)`. A time-proportional floor (`per_second`, body frame)
//! covers slip when the wheels do not turn.
//!
//! ## Wheel random walk (Siegwart, Nourbakhsh, Scaramuzza, *Introduction to Autonomous Mobile
//! Robots*, 2nd ed., eq. 5.9)
//! Each wheel's travel error is a random walk in the distance that wheel rolls:
//! `var(dl) = k |dl|`, `var(dr) = k |dr|`, independent (`k = wheel_walk`, m^2 per metre).
//! Unlike the alpha model this does not depend on the odometry rate: splitting a motion into
//! more intervals adds the same variance. With `ds = (dr + dl) / 2`, `dth = (dr - dl) / d`:
//! `var(ds) = (vl + vr) / 4`, `var(dth) = (vl + vr) / d^2`, `cov(ds, dth) = (vr - vl) / (2 d)`,
//! and to first order `rot1 = rot2 = dth / 2`, `trans = ds`, so it enters the same `V` as a
//! full covariance of `(rot1, trans, rot2)`. Twists and pose readings are turned into wheel
//! travel with the robot's wheel separation.

use nalgebra::{Matrix3, Vector3};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{Odometry, OdometryReading, RobotConfig, Se2};

use crate::EstimationError;

/// Motion of the base over one odometry interval `[t_start, t_end]`, as a constant body
/// twist integrated over the interval (`delta = exp(xi)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Increment {
    pub t_start: f64,
    pub t_end: f64,
    /// Body twist integrated over the interval `(rho_x, rho_y, theta)`.
    pub xi: Vector3<f64>,
    /// `exp(xi)`, the whole relative motion.
    pub whole: Se2,
    /// `(sin, cos)` of `rot1` of the whole motion.
    pub rot1_sc: (f64, f64),
    /// Signed `trans` of the whole motion.
    pub trans: f64,
    /// Covariance of `(rot1, trans, rot2)` of the whole motion (alpha model and wheel
    /// random walk).
    pub m: Matrix3<f64>,
    /// Step the position along the final heading (thesis eq. 3.19 as printed) instead of
    /// the exact arc; only for wheel motion (`xi = (ds, 0, dth)`).
    pub thesis_step: bool,
}

/// How wheel motion over one interval moves the base.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionModel {
    /// Exact constant-curvature arc, `exp(ds, 0, dth)` (tagnav).
    ExactArc,
    /// Thesis eq. 3.19 as printed: `x += ds cos(theta + dth)`, `y += ds sin(theta + dth)`,
    /// `theta += dth` (a first-order step along the final heading).
    ThesisEq319,
}

impl Increment {
    /// Precomputes the whole motion and its alpha-model variances.
    pub fn new(
        t_start: f64,
        t_end: f64,
        xi: Vector3<f64>,
        noise: &ProcessNoise,
        separation: f64,
        thesis_step: bool,
    ) -> Self {
        let whole = if thesis_step {
            thesis_delta(xi[0], xi[2])
        } else {
            exp_unwrapped(&xi)
        };
        let [a1, a2, a3, a4] = noise.alpha;
        let (rot1, trans, rot2) = rot_trans_rot(&whole);
        let mut m = Matrix3::from_diagonal(&Vector3::new(
            a1 * rot1 * rot1 + a2 * trans * trans,
            a3 * trans * trans + a4 * (rot1 * rot1 + rot2 * rot2),
            a1 * rot2 * rot2 + a2 * trans * trans,
        ));
        if noise.wheel_walk > 0.0 && separation > 0.0 {
            m += wheel_walk_covariance(xi[0], xi[2], noise.wheel_walk, separation);
        }
        Self {
            t_start,
            t_end,
            xi,
            whole,
            rot1_sc: rot1.sin_cos(),
            trans,
            m,
            thesis_step,
        }
    }

    /// The relative motion of the fraction `fraction` of the interval.
    pub fn delta(&self, fraction: f64) -> Se2 {
        if fraction == 1.0 {
            self.whole
        } else if self.thesis_step {
            thesis_delta(self.xi[0] * fraction, self.xi[2] * fraction)
        } else {
            exp_unwrapped(&(self.xi * fraction))
        }
    }
}

/// Covariance of `(rot1, trans, rot2)` from the wheel random walk `k` over a motion of
/// `ds` along the path and `dth` in heading, wheel separation `d` (module docs).
fn wheel_walk_covariance(ds: f64, dth: f64, k: f64, d: f64) -> Matrix3<f64> {
    let vl = k * (ds - 0.5 * d * dth).abs();
    let vr = k * (ds + 0.5 * d * dth).abs();
    let var_ds = 0.25 * (vl + vr);
    let var_dth = (vl + vr) / (d * d);
    let cov = (vr - vl) / (2.0 * d);
    // (rot1, trans, rot2) = (dth / 2, ds, dth / 2)
    let q = 0.25 * var_dth;
    let c = 0.5 * cov;
    Matrix3::new(q, c, q, c, var_ds, c, q, c, q)
}

/// Thesis eq. 3.19 in the body frame: `(ds cos dth, ds sin dth, dth)`.
fn thesis_delta(ds: f64, dth: f64) -> Se2 {
    let (s, c) = dth.sin_cos();
    Se2 {
        x: ds * c,
        y: ds * s,
        theta: dth,
    }
}

/// `exp(xi)` of SE(2) without wrapping the angle (the twists of one interval are small;
/// the composed heading is wrapped by [`compose`]).
pub(crate) fn exp_unwrapped(xi: &Vector3<f64>) -> Se2 {
    let th = xi[2];
    let (a, b) = if th.abs() < 1e-6 {
        (1.0 - th * th / 6.0, th / 2.0)
    } else {
        let (s, c) = th.sin_cos();
        (s / th, (1.0 - c) / th)
    };
    Se2 {
        x: a * xi[0] - b * xi[1],
        y: b * xi[0] + a * xi[1],
        theta: th,
    }
}

/// Turns a stream of odometry readings into increments; remembers the previous reading.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct OdometryTracker {
    last_stamp: Option<f64>,
    last_ticks: Option<(i64, i64)>,
    last_angles: Option<(f64, f64)>,
    last_pose: Option<Se2>,
}

fn finite(v: f64, what: &'static str) -> Result<f64, EstimationError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(EstimationError::NonFinite { what })
    }
}

/// Body twist of a differential drive from left and right wheel travel (m), eq. 3.17-3.18.
fn wheel_twist(dl: f64, dr: f64, separation: f64) -> Vector3<f64> {
    Vector3::new(0.5 * (dr + dl), 0.0, (dr - dl) / separation)
}

impl OdometryTracker {
    /// Stamp of the latest reading taken.
    pub fn last_stamp(&self) -> Option<f64> {
        self.last_stamp
    }

    /// The increment from the previous reading to `odometry`, and the tracker after it.
    /// The tracker itself is unchanged (commit the returned one on success).
    pub fn next(
        &self,
        odometry: &Odometry,
        robot: &RobotConfig,
        noise: &ProcessNoise,
        model: MotionModel,
    ) -> Result<(Increment, OdometryTracker), EstimationError> {
        let stamp = finite(odometry.stamp, "odometry stamp")?;
        let t_start = match self.last_stamp {
            Some(prev) if stamp < prev => {
                return Err(EstimationError::OdometryOutOfOrder {
                    stamp,
                    previous: prev,
                })
            }
            Some(prev) => prev,
            None => stamp,
        };
        let dt = stamp - t_start;
        let r = robot.wheel_radius;
        let d = robot.wheel_separation;
        let mut next = *self;
        next.last_stamp = Some(stamp);
        let wheels = !matches!(odometry.reading, OdometryReading::Pose(_));
        let xi = match odometry.reading {
            OdometryReading::Ticks { left, right } => {
                let xi = match self.last_ticks {
                    Some((l0, r0)) => {
                        let per_tick = 2.0 * std::f64::consts::PI * r / robot.ticks_per_revolution;
                        // i128: cumulative counters near the i64 limits must not overflow.
                        let dl = (left as i128 - l0 as i128) as f64 * per_tick;
                        let dr = (right as i128 - r0 as i128) as f64 * per_tick;
                        wheel_twist(dl, dr, d)
                    }
                    None => Vector3::zeros(),
                };
                next.last_ticks = Some((left, right));
                xi
            }
            OdometryReading::WheelAngles { left, right } => {
                let left = finite(left, "odometry left wheel angle")?;
                let right = finite(right, "odometry right wheel angle")?;
                let xi = match self.last_angles {
                    Some((l0, r0)) => wheel_twist((left - l0) * r, (right - r0) * r, d),
                    None => Vector3::zeros(),
                };
                next.last_angles = Some((left, right));
                xi
            }
            OdometryReading::WheelSpeeds { left, right } => {
                let left = finite(left, "odometry left wheel speed")?;
                let right = finite(right, "odometry right wheel speed")?;
                wheel_twist(left * r * dt, right * r * dt, d)
            }
            OdometryReading::Twist { v, w } => {
                let v = finite(v, "odometry twist v")?;
                let w = finite(w, "odometry twist w")?;
                Vector3::new(v * dt, 0.0, w * dt)
            }
            OdometryReading::Pose(pose) => {
                finite(pose.x, "odometry pose x")?;
                finite(pose.y, "odometry pose y")?;
                finite(pose.theta, "odometry pose theta")?;
                let xi = match self.last_pose {
                    Some(prev) => (prev.inverse() * pose).log(),
                    None => Vector3::zeros(),
                };
                next.last_pose = Some(pose);
                xi
            }
        };
        if !(xi[0].is_finite() && xi[1].is_finite() && xi[2].is_finite()) {
            return Err(EstimationError::NonFinite {
                what: "odometry increment",
            });
        }
        let thesis_step = wheels && model == MotionModel::ThesisEq319;
        Ok((
            Increment::new(t_start, stamp, xi, noise, d, thesis_step),
            next,
        ))
    }
}

/// The motion model's noise parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessNoise {
    /// `alpha1..alpha4` of *Probabilistic Robotics* (table 5.6): rotation error from
    /// rotation (rad^2/rad^2), rotation error from translation (rad^2/m^2), translation error
    /// from translation (m^2/m^2), translation error from rotation (m^2/rad^2).
    pub alpha: [f64; 4],
    /// Time-proportional variance rates in the body frame (m^2/s along, m^2/s across,
    /// rad^2/s): slip and unmodelled motion even when the wheels stand still.
    pub per_second: Vector3<f64>,
    /// Random walk of each wheel's travel: variance per metre that wheel rolls (m^2/m);
    /// independent of the odometry rate (module docs).
    pub wheel_walk: f64,
}

/// `(rot1, trans, rot2)` of a relative motion, `trans` signed (negative backwards), so that
/// `g` above reproduces `delta` exactly.
pub(crate) fn rot_trans_rot(delta: &Se2) -> (f64, f64, f64) {
    let chord = delta.x.hypot(delta.y);
    if chord < 1e-12 {
        return (0.0, 0.0, delta.theta);
    }
    let (rot1, trans) = if delta.x < 0.0 {
        (wrap_angle((-delta.y).atan2(-delta.x)), -chord)
    } else {
        (delta.y.atan2(delta.x), chord)
    };
    (rot1, trans, wrap_angle(delta.theta - rot1))
}

/// Mean and Jacobian of `pose * delta` with respect to `(x, y, theta)`; `(s, c)` are the
/// sine and cosine of the pose's heading.
pub(crate) fn compose(
    mean: &Vector3<f64>,
    delta: &Se2,
    (s, c): (f64, f64),
) -> (Vector3<f64>, Matrix3<f64>) {
    let dx = c * delta.x - s * delta.y;
    let dy = s * delta.x + c * delta.y;
    let new = Vector3::new(mean[0] + dx, mean[1] + dy, wrap(mean[2] + delta.theta));
    let f = Matrix3::new(1.0, 0.0, -dy, 0.0, 1.0, dx, 0.0, 0.0, 1.0);
    (new, f)
}

/// Wraps to `(-pi, pi]`; fast for the angles of one filter step (within one turn).
pub(crate) fn wrap(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        a
    } else if a > PI && a <= PI + TAU {
        a - TAU
    } else if a <= -PI && a > -PI - TAU {
        a + TAU
    } else {
        wrap_angle(a)
    }
}

/// Covariance added when a fraction `fraction` of the increment `inc` (lasting `dt_part`
/// seconds) is applied at a heading of sine and cosine `(s, c)`. The alpha model is
/// evaluated on the whole increment and shared out in proportion, so splitting an increment
/// at a measurement's time adds the same noise as applying it at once.
pub(crate) fn motion_noise(
    noise: &ProcessNoise,
    inc: &Increment,
    fraction: f64,
    dt_part: f64,
    (s, c): (f64, f64),
) -> Matrix3<f64> {
    let (s1, c1) = inc.rot1_sc;
    // sin and cos of theta + rot1
    let (sp, cp) = (s * c1 + c * s1, c * c1 - s * s1);
    let t = inc.trans;
    // V M V^T with V = [[-t sp, cp, 0], [t cp, sp, 0], [1, 0, 1]]
    let v = Matrix3::new(-t * sp, cp, 0.0, t * cp, sp, 0.0, 1.0, 0.0, 1.0);
    let mut q = (v * inc.m * v.transpose() * fraction).symmetric_part();
    if dt_part > 0.0 {
        // G diag(per_second dt) G^T, G the heading rotation
        let p = noise.per_second * dt_part;
        let (a, b) = (p[0], p[1]);
        q[(0, 0)] += c * c * a + s * s * b;
        q[(1, 1)] += s * s * a + c * c * b;
        let off = s * c * (a - b);
        q[(0, 1)] += off;
        q[(1, 0)] += off;
        q[(2, 2)] += p[2];
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rot_trans_rot_reproduces_the_motion() {
        for delta in [
            Se2::new(0.3, 0.05, 0.2),
            Se2::new(-0.3, 0.05, -0.2),
            Se2::new(0.0, 0.0, 1.0),
            Se2::new(0.0, 0.2, 0.0),
        ] {
            let (r1, t, r2) = rot_trans_rot(&delta);
            let g = Se2::new(t * r1.cos(), t * r1.sin(), r1 + r2);
            assert!(g.distance(&delta) < 1e-12 && wrap_angle(g.theta - delta.theta).abs() < 1e-12);
            // backwards motion stays a small turn, not a half turn
            if delta.x.abs() > delta.y.abs() {
                assert!(r1.abs() < 1.0, "{delta:?} -> rot1 {r1}");
            }
        }
    }

    #[test]
    fn noise_matches_the_jacobian_form() {
        let noise = ProcessNoise {
            alpha: [0.02, 0.03, 0.05, 0.007],
            per_second: Vector3::new(1e-3, 2e-3, 3e-3),
            wheel_walk: 0.0,
        };
        let inc = Increment::new(0.0, 0.1, Vector3::new(0.3, 0.02, 0.4), &noise, 0.23, false);
        let theta: f64 = 2.2;
        let (r1, t, _) = rot_trans_rot(&inc.whole);
        let v = Matrix3::new(
            -t * (theta + r1).sin(),
            (theta + r1).cos(),
            0.0,
            t * (theta + r1).cos(),
            (theta + r1).sin(),
            0.0,
            1.0,
            0.0,
            1.0,
        );
        let g = Matrix3::new(
            theta.cos(),
            -theta.sin(),
            0.0,
            theta.sin(),
            theta.cos(),
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let want = v * inc.m * v.transpose() * 0.4
            + g * Matrix3::from_diagonal(&(noise.per_second * 0.04)) * g.transpose();
        let got = motion_noise(&noise, &inc, 0.4, 0.04, theta.sin_cos());
        assert!((want - got).norm() < 1e-15, "{want} vs {got}");
        for a in [-10.0, -4.0, -3.2, -1.0, 0.0, 3.0, 3.3, 7.0, 100.0] {
            assert!((wrap(a) - wrap_angle(a)).abs() < 1e-12);
        }
    }

    #[test]
    fn thesis_step_follows_eq_3_19() {
        let noise = ProcessNoise {
            alpha: [0.0; 4],
            per_second: Vector3::zeros(),
            wheel_walk: 0.0,
        };
        let inc = Increment::new(0.0, 1.0, Vector3::new(0.5, 0.0, 0.2), &noise, 0.23, true);
        let theta: f64 = 0.7;
        let mean = Vector3::new(1.0, 2.0, theta);
        let (next, _) = compose(&mean, &inc.delta(1.0), theta.sin_cos());
        assert!((next[0] - (1.0 + 0.5 * (theta + 0.2).cos())).abs() < 1e-15);
        assert!((next[1] - (2.0 + 0.5 * (theta + 0.2).sin())).abs() < 1e-15);
        assert!((next[2] - (theta + 0.2)).abs() < 1e-15);
        let half = inc.delta(0.5);
        assert!((half.x - 0.25 * 0.1f64.cos()).abs() < 1e-15);
    }

    #[test]
    fn wheel_angles_give_the_increment_of_the_same_ticks() {
        let robot = RobotConfig::turtlebot2();
        let noise = ProcessNoise {
            alpha: [0.0; 4],
            per_second: Vector3::zeros(),
            wheel_walk: 0.0,
        };
        let rad_per_tick = 2.0 * std::f64::consts::PI / robot.ticks_per_revolution;
        let reading = |t: f64, l: i64, r: i64, angles: bool| Odometry {
            stamp: t,
            reading: if angles {
                OdometryReading::WheelAngles {
                    left: l as f64 * rad_per_tick,
                    right: r as f64 * rad_per_tick,
                }
            } else {
                OdometryReading::Ticks { left: l, right: r }
            },
        };
        let step = |angles: bool| {
            let t0 = OdometryTracker::default();
            let (_, t1) = t0
                .next(
                    &reading(0.0, 100, 200, angles),
                    &robot,
                    &noise,
                    MotionModel::ThesisEq319,
                )
                .unwrap();
            let (inc, _) = t1
                .next(
                    &reading(0.1, 400, 650, angles),
                    &robot,
                    &noise,
                    MotionModel::ThesisEq319,
                )
                .unwrap();
            inc.delta(1.0)
        };
        let (a, t) = (step(true), step(false));
        assert!(a.distance(&t) < 1e-12 && (a.theta - t.theta).abs() < 1e-12);
        assert!(t.x > 0.01, "the wheels moved: {t:?}");
        // a NaN angle is refused, not integrated
        let bad = Odometry {
            stamp: 0.2,
            reading: OdometryReading::WheelAngles {
                left: f64::NAN,
                right: 0.0,
            },
        };
        assert!(OdometryTracker::default()
            .next(&bad, &robot, &noise, MotionModel::ThesisEq319)
            .is_err());
    }

    #[test]
    fn arc_is_exact_and_straight_line_limit() {
        // A quarter circle of radius 1 m: ds = pi/2, dth = pi/2 ends at (1, 1).
        let xi = Vector3::new(
            std::f64::consts::FRAC_PI_2,
            0.0,
            std::f64::consts::FRAC_PI_2,
        );
        let p = Se2::exp(&xi);
        assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 1.0).abs() < 1e-12);
        let p = Se2::exp(&Vector3::new(0.5, 0.0, 1e-9));
        assert!((p.x - 0.5).abs() < 1e-12 && p.y.abs() < 1e-9);
    }

    #[test]
    fn compose_jacobian_matches_finite_differences() {
        let mean = Vector3::new(0.4, -0.2, 0.7);
        let delta = Se2::new(0.2, 0.03, 0.1);
        let sc = |m: &Vector3<f64>| m[2].sin_cos();
        let (_, f) = compose(&mean, &delta, sc(&mean));
        for j in 0..3 {
            let mut a = mean;
            let mut b = mean;
            a[j] += 1e-6;
            b[j] -= 1e-6;
            let col = (compose(&a, &delta, sc(&a)).0 - compose(&b, &delta, sc(&b)).0) / 2e-6;
            assert!((col - f.column(j)).norm() < 1e-6);
        }
    }

    #[test]
    fn exp_unwrapped_matches_se2_exp() {
        for xi in [Vector3::new(0.3, 0.1, 0.5), Vector3::new(-0.2, 0.0, 1e-8)] {
            let a = exp_unwrapped(&xi);
            let b = Se2::exp(&xi);
            assert!(a.distance(&b) < 1e-15 && (a.theta - b.theta).abs() < 1e-15);
        }
    }
}
