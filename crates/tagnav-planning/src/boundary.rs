//! Boundary following on the laser: keep the nearest obstacle point at a set distance on
//! one side and move along its tangent.
//!
//! With `p` the nearest scan point (base frame), `n = p / |p|` points at the obstacle and the
//! tangent `t` is `n` turned by +90 deg (obstacle on the right) or -90 deg (on the left).
//! The robot steers toward `t + k (|p| - d) n`, which bends toward the wall when too far and
//! away when too close; the forward speed falls with the heading error and is capped so the
//! footprint can stop before whatever is straight ahead. Convex corners are rounded at
//! distance `d` because the nearest point becomes the corner; concave corners turn the
//! robot because the wall ahead becomes the nearest point.

use crate::shape::Shape;
use nalgebra::{Point2, Vector2};
use tagnav_core::{MotionLimits, VelocityCommand};

/// Which side of the robot the followed obstacle is kept on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Obstacle on the left: the robot goes clockwise around it.
    Left,
    /// Obstacle on the right: the robot goes counter-clockwise around it.
    Right,
}

impl Side {
    /// The other side.
    pub fn flipped(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
    /// +1 for Left, -1 for Right (the sign of a turn toward the obstacle).
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
}

/// Gain from distance error (m) to heading offset along the obstacle normal (1/m).
const DISTANCE_GAIN: f64 = 4.0;
/// Gain from heading error (rad) to yaw rate (1/s).
const HEADING_GAIN: f64 = 2.5;
/// How far (rad) past straight ahead toward the free side points still count as the
/// followed boundary.
const FRONT_SECTOR: f64 = 0.6;
/// Scan points farther than this from the robot are ignored (m).
const FOLLOW_RANGE: f64 = 1.2;

/// A boundary follower for one robot.
#[derive(Debug, Clone, Copy)]
pub struct WallFollower {
    /// Side the obstacle is kept on.
    pub side: Side,
    /// Distance kept from the base origin to the nearest scan point (m).
    pub distance: f64,
    /// Distance the outline keeps from points straight ahead when stopping (m).
    pub margin: f64,
    shape: Shape,
    limits: MotionLimits,
}

impl WallFollower {
    /// A follower keeping `distance` from the wall on `side`.
    pub fn new(side: Side, distance: f64, margin: f64, shape: Shape, limits: MotionLimits) -> Self {
        Self {
            side,
            distance,
            margin,
            shape,
            limits,
        }
    }

    /// The nearest point within the follow range, if any.
    pub fn nearest(points: &[Point2<f64>]) -> Option<Point2<f64>> {
        points
            .iter()
            .filter(|p| p.coords.norm() < FOLLOW_RANGE)
            .min_by(|a, b| a.coords.norm().total_cmp(&b.coords.norm()))
            .copied()
    }

    /// The nearest point on the followed side (or in a narrow sector ahead), so that an
    /// obstacle on the other side of a gap does not take over.
    pub fn nearest_on_side(&self, points: &[Point2<f64>]) -> Option<Point2<f64>> {
        let sign = self.side.sign();
        points
            .iter()
            .filter(|p| p.coords.norm() < FOLLOW_RANGE && sign * p.y.atan2(p.x) > -FRONT_SECTOR)
            .min_by(|a, b| a.coords.norm().total_cmp(&b.coords.norm()))
            .copied()
    }

    /// The command for this scan (points in the base frame). `speed_cap` (m/s) lowers the
    /// top speed.
    pub fn command(&self, points: &[Point2<f64>], speed_cap: f64) -> VelocityCommand {
        let max_v = self.limits.max_v.min(speed_cap);
        let sign = self.side.sign();
        let Some(p) = self.nearest_on_side(points) else {
            // Lost the wall: arc toward the side it was on.
            let v = 0.6 * max_v;
            return VelocityCommand::new(v, sign * v / self.distance.max(0.05));
        };
        let r = p.coords.norm().max(1e-6);
        let n = p.coords / r;
        let t = match self.side {
            Side::Right => Vector2::new(-n.y, n.x),
            Side::Left => Vector2::new(n.y, -n.x),
        };
        let e = ((r - self.distance) * DISTANCE_GAIN).clamp(-1.5, 1.5);
        let dir = t + e * n;
        let alpha = dir.y.atan2(dir.x);
        let w = (HEADING_GAIN * alpha).clamp(-self.limits.max_w, self.limits.max_w);
        let free = self.shape.free_distance(points, 0.0, self.margin);
        let v_free = stopping_speed(free, self.limits.max_acc_v);
        let c = alpha.cos().max(0.0);
        let v = (max_v * c * c).min(v_free).min(2.0 * free);
        VelocityCommand::new(v.max(0.0), w)
    }
}

/// Fastest speed from which a robot braking at `acc` stops within `dist` (Fox et al.'s
/// admissibility bound sqrt(2 dist acc)).
pub fn stopping_speed(dist: f64, acc: f64) -> f64 {
    (2.0 * dist.max(0.0) * acc).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::Footprint;

    fn wall_on_right(y: f64) -> Vec<Point2<f64>> {
        (-40..=40)
            .map(|k| Point2::new(0.05 * k as f64, y))
            .collect()
    }

    #[test]
    fn keeps_distance_along_a_straight_wall() {
        let f = WallFollower::new(
            Side::Right,
            0.25,
            0.03,
            Shape::new(Footprint::burger()),
            MotionLimits::burger(),
        );
        let at = f.command(&wall_on_right(-0.25), 1.0);
        assert!(at.v > 0.2 && at.w.abs() < 0.05, "{at:?}");
        let far = f.command(&wall_on_right(-0.5), 1.0);
        assert!(
            far.w < -0.1,
            "too far from a right wall turns right: {far:?}"
        );
        let near = f.command(&wall_on_right(-0.15), 1.0);
        assert!(near.w > 0.1, "too close turns away: {near:?}");
    }
}
