//! The robot's outline for collision checks, and the laser-scan helpers every planner shares.

use nalgebra::{Point2, Vector2};
use tagnav_core::{Footprint, LaserScan, Se2};

/// The footprint, prepared for fast distance queries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A disc of this radius (m).
    Circle {
        /// Radius (m).
        radius: f64,
    },
    /// A rectangle centred on the base origin.
    Rectangle {
        /// Half the length along x (m).
        half_length: f64,
        /// Half the width along y (m).
        half_width: f64,
    },
}

impl Shape {
    /// The shape of a footprint.
    pub fn new(footprint: Footprint) -> Self {
        match footprint {
            Footprint::Circle { radius } => Shape::Circle { radius },
            Footprint::Rectangle { length, width } => Shape::Rectangle {
                half_length: 0.5 * length,
                half_width: 0.5 * width,
            },
        }
    }

    /// Signed distance (m) from the outline to a point given in the robot frame: negative
    /// inside.
    #[inline]
    pub fn distance(&self, x: f64, y: f64) -> f64 {
        match *self {
            Shape::Circle { radius } => (x * x + y * y).sqrt() - radius,
            Shape::Rectangle {
                half_length,
                half_width,
            } => {
                let dx = x.abs() - half_length;
                let dy = y.abs() - half_width;
                if dx <= 0.0 && dy <= 0.0 {
                    dx.max(dy)
                } else {
                    let ex = dx.max(0.0);
                    let ey = dy.max(0.0);
                    (ex * ex + ey * ey).sqrt()
                }
            }
        }
    }

    /// Radius of the smallest disc around the base origin holding the outline (m).
    pub fn circumscribed_radius(&self) -> f64 {
        match *self {
            Shape::Circle { radius } => radius,
            Shape::Rectangle {
                half_length,
                half_width,
            } => half_length.hypot(half_width),
        }
    }

    /// Half the width swept when driving straight (m).
    pub fn half_width(&self) -> f64 {
        match *self {
            Shape::Circle { radius } => radius,
            Shape::Rectangle { half_width, .. } => half_width,
        }
    }

    /// Extent ahead of the base origin (m).
    pub fn half_length(&self) -> f64 {
        match *self {
            Shape::Circle { radius } => radius,
            Shape::Rectangle { half_length, .. } => half_length,
        }
    }

    /// Free distance (m) the robot can drive straight along `direction` (rad, robot frame;
    /// after turning on the spot to face it) before its outline comes within `margin` of a
    /// point. `f64::INFINITY` when nothing is in the way.
    pub fn free_distance(&self, points: &[Point2<f64>], direction: f64, margin: f64) -> f64 {
        let (s, c) = direction.sin_cos();
        let hw = self.half_width() + margin;
        let hl = self.half_length() + margin;
        let mut free = f64::INFINITY;
        for p in points {
            // rotate into the frame facing `direction`
            let x = c * p.x + s * p.y;
            let y = -s * p.x + c * p.y;
            if y.abs() < hw && x > 0.0 {
                // how far the front edge can advance before touching the point's cross-section
                let reach = match *self {
                    Shape::Circle { radius } => {
                        let r = radius + margin;
                        x - (r * r - y * y).max(0.0).sqrt()
                    }
                    Shape::Rectangle { .. } => x - hl,
                };
                free = free.min(reach.max(0.0));
            }
        }
        free
    }

    /// Smallest signed distance from the outline to any of `points` (robot frame).
    pub fn clearance(&self, points: &[Point2<f64>]) -> f64 {
        points
            .iter()
            .map(|p| self.distance(p.x, p.y))
            .fold(f64::INFINITY, f64::min)
    }
}

/// The scan's valid hit points in the base frame (finite, within `[range_min, range_max]`).
pub fn scan_points(scan: &LaserScan) -> Vec<Point2<f64>> {
    let mut out = Vec::with_capacity(scan.ranges.len());
    for (i, r) in scan.ranges.iter().enumerate() {
        if let Some(r) = *r {
            if r.is_finite() && r >= scan.range_min && r <= scan.range_max {
                let a = scan.angle(i);
                if a.is_finite() {
                    out.push(Point2::new(r * a.cos(), r * a.sin()));
                }
            }
        }
    }
    out
}

/// The goal in the base frame of `map_from_base`.
pub fn goal_in_base(map_from_base: &Se2, goal: Point2<f64>) -> Point2<f64> {
    map_from_base.inverse().transform_point(&goal)
}

/// Angle of a vector (rad).
pub fn bearing(v: Vector2<f64>) -> f64 {
    v.y.atan2(v.x)
}

/// Whether every number of a belief's mean is finite.
pub fn pose_is_finite(p: &Se2) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_distance_inside_edge_corner() {
        let s = Shape::new(Footprint::Rectangle {
            length: 0.2,
            width: 0.1,
        });
        assert!((s.distance(0.0, 0.0) + 0.05).abs() < 1e-12);
        assert!((s.distance(0.3, 0.0) - 0.2).abs() < 1e-12);
        assert!((s.distance(0.0, -0.15) - 0.1).abs() < 1e-12);
        assert!((s.distance(0.13, 0.09) - 0.05).abs() < 1e-12); // 3-4-5 off the corner
    }

    #[test]
    fn free_distance_sees_only_the_swept_corridor() {
        let s = Shape::new(Footprint::burger());
        let pts = [Point2::new(1.0, 0.0), Point2::new(0.5, 0.3)];
        let f = s.free_distance(&pts, 0.0, 0.0);
        assert!((f - (1.0 - 0.069)).abs() < 1e-9, "{f}");
        // facing left, the point at y=0.3 is ahead, x=0.5 is outside the corridor
        assert!(s
            .free_distance(&pts, std::f64::consts::FRAC_PI_2, 0.0)
            .is_infinite());
    }
}

/// Recent poses, to re-express a scan taken a moment ago in the current base frame (the
/// laser runs slower than the control loop).
#[derive(Debug, Clone, Default)]
pub struct PoseHistory {
    poses: std::collections::VecDeque<(f64, Se2)>,
}

/// Seconds of poses kept.
const POSE_HISTORY_SPAN: f64 = 1.0;

impl PoseHistory {
    /// Records `map_from_base` at `stamp`.
    pub fn push(&mut self, stamp: f64, pose: Se2) {
        if self.poses.back().is_some_and(|(t, _)| stamp < *t) {
            self.poses.clear();
        }
        self.poses.push_back((stamp, pose));
        while self
            .poses
            .front()
            .is_some_and(|(t, _)| stamp - t > POSE_HISTORY_SPAN)
        {
            self.poses.pop_front();
        }
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.poses.clear();
    }

    /// The pose at `stamp`, interpolated; `None` outside the kept span.
    pub fn at(&self, stamp: f64) -> Option<Se2> {
        let mut prev: Option<&(f64, Se2)> = None;
        for cur in &self.poses {
            if (cur.0 - stamp).abs() < 1e-9 {
                return Some(cur.1);
            }
            if cur.0 > stamp {
                let (t0, p0) = prev?;
                let f = (stamp - t0) / (cur.0 - t0);
                return Some(p0.interpolate(&cur.1, f));
            }
            prev = Some(cur);
        }
        None
    }

    /// The scan's hit points in the base frame of `now` (`map_from_base` at the current
    /// time), and the pose the scan was taken from (`now` when unknown).
    pub fn scan_points_now(&self, scan: &LaserScan, now: &Se2) -> (Vec<Point2<f64>>, Se2) {
        let pts = scan_points(scan);
        match self.at(scan.stamp) {
            Some(then) => {
                let now_from_then = now.inverse() * then;
                (
                    pts.iter()
                        .map(|p| now_from_then.transform_point(p))
                        .collect(),
                    then,
                )
            }
            None => (pts, *now),
        }
    }
}
