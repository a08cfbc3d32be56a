//! Plane (2-D) geometry shared by the simulator, the planners and the experiments: the
//! distance from a point to a segment, the proper crossing of two segments, and the
//! clearance of a robot's footprint from a set of segments.
//!
//! The nearest point of the segment `a + s (b - a)`, `s in [0, 1]`, to `p` has
//! `s = clamp(((p - a) . (b - a)) / |b - a|^2, 0, 1)` (`s = 0` for a segment of length 0);
//! two segments cross properly when each one's end points lie strictly on opposite sides
//! of the other's line, the side being the sign of `cross(q - p, r - p)`.

use crate::{Footprint, Se2};
use nalgebra::Point2;

/// A straight segment from `a` to `b` (a wall's or an obstacle's edge).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// One end.
    pub a: Point2<f64>,
    /// The other end.
    pub b: Point2<f64>,
}

/// The edges of a closed polygon, the last joining the last point to the first.
pub fn ring_edges(points: &[Point2<f64>]) -> impl Iterator<Item = Segment> + '_ {
    (0..points.len()).map(move |i| Segment {
        a: points[i],
        b: points[(i + 1) % points.len()],
    })
}

/// Distance from `p` to the segment `a b`, and the segment parameter `s` of the nearest
/// point `a + s (b - a)`.
#[inline]
pub fn point_segment_distance(p: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> (f64, f64) {
    let e = b - a;
    let l2 = e.norm_squared();
    let s = if l2 > 0.0 {
        ((p - a).dot(&e) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((a + e * s - p).norm(), s)
}

/// Whether the segments `a b` and `c d` cross properly: each one's end points strictly on
/// opposite sides of the other (touching, overlapping or sharing an end point does not
/// count).
#[inline]
pub fn segments_cross(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>, d: &Point2<f64>) -> bool {
    let orient = |p: &Point2<f64>, q: &Point2<f64>, r: &Point2<f64>| (q - p).perp(&(r - p));
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Smallest distance (m) between the footprint at `pose` (`map_from_base`) and the
/// segments; 0 when they touch or cross. A circle's is its centre's distance less the
/// radius; a rectangle's the least distance between its edges and the segments (0 when an
/// edge crosses a segment or a segment's end lies inside).
pub fn footprint_clearance(footprint: &Footprint, pose: &Se2, segments: &[Segment]) -> f64 {
    let c = Point2::new(pose.x, pose.y);
    match *footprint {
        Footprint::Circle { radius } => segments
            .iter()
            .map(|s| (point_segment_distance(&c, &s.a, &s.b).0 - radius).max(0.0))
            .fold(f64::INFINITY, f64::min),
        Footprint::Rectangle { length, width } => {
            let (hl, hw) = (0.5 * length, 0.5 * width);
            let corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
                .map(|(x, y)| pose.transform_point(&Point2::new(x, y)));
            let base_from_map = pose.inverse();
            let mut best = f64::INFINITY;
            for Segment { a, b } in segments {
                for i in 0..4 {
                    let (p, q) = (&corners[i], &corners[(i + 1) % 4]);
                    if segments_cross(p, q, a, b) {
                        return 0.0;
                    }
                    best = best
                        .min(point_segment_distance(p, a, b).0)
                        .min(point_segment_distance(a, p, q).0)
                        .min(point_segment_distance(b, p, q).0);
                }
                for e in [a, b] {
                    let l = base_from_map.transform_point(e);
                    if l.x.abs() <= hl && l.y.abs() <= hw {
                        return 0.0;
                    }
                }
            }
            best
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_a_segment_and_its_parameter() {
        let (a, b) = (Point2::new(0.0, 0.0), Point2::new(2.0, 0.0));
        assert_eq!(
            point_segment_distance(&Point2::new(1.0, 1.0), &a, &b),
            (1.0, 0.5)
        );
        assert_eq!(
            point_segment_distance(&Point2::new(3.0, 0.0), &a, &b),
            (1.0, 1.0)
        );
        assert_eq!(
            point_segment_distance(&Point2::new(0.0, 2.0), &a, &a),
            (2.0, 0.0)
        );
    }

    #[test]
    fn clearance_of_a_rectangle() {
        let segs = [Segment {
            a: Point2::new(1.0, -1.0),
            b: Point2::new(1.0, 1.0),
        }];
        let fp = Footprint::Rectangle {
            length: 0.2,
            width: 0.1,
        };
        let d = footprint_clearance(&fp, &Se2::new(0.0, 0.0, 0.0), &segs);
        assert!((d - 0.9).abs() < 1e-9);
        assert_eq!(
            footprint_clearance(&fp, &Se2::new(0.95, 0.0, 0.0), &segs),
            0.0
        );
        let disc = Footprint::Circle { radius: 0.25 };
        let d = footprint_clearance(&disc, &Se2::new(0.0, 0.0, 0.0), &segs);
        assert!((d - 0.75).abs() < 1e-12);
    }

    #[test]
    fn proper_crossings_only() {
        let (a, b) = (Point2::new(0.0, 0.0), Point2::new(2.0, 0.0));
        assert!(segments_cross(
            &a,
            &b,
            &Point2::new(1.0, -1.0),
            &Point2::new(1.0, 1.0)
        ));
        assert!(!segments_cross(
            &a,
            &b,
            &Point2::new(1.0, 0.0),
            &Point2::new(1.0, 1.0)
        ));
        assert!(!segments_cross(
            &a,
            &b,
            &Point2::new(3.0, -1.0),
            &Point2::new(3.0, 1.0)
        ));
    }
}
