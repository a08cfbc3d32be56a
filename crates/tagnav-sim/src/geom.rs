//! Plane geometry the world, the laser and the collision check share: segments, polygons,
//! ray casts.
//!
//! A 2D ray `o + t d` meets the segment `a + s (b - a)`, `s in [0, 1]`, where
//! `t = cross(a - o, e) / cross(d, e)` and `s = cross(a - o, d) / cross(d, e)` with
//! `e = b - a` and `cross(u, v) = u.x v.y - u.y v.x`.

use nalgebra::{Point2, Vector2};

/// `u.x v.y - u.y v.x`.
#[inline]
pub fn cross(u: &Vector2<f64>, v: &Vector2<f64>) -> f64 {
    u.x * v.y - u.y * v.x
}

/// Twice the signed area of a polygon (positive when counter-clockwise).
pub fn signed_area2(points: &[Point2<f64>]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum()
}

/// Whether the closed segments `a0 a1` and `b0 b1` intersect (touching counts).
pub fn segments_intersect(
    a0: &Point2<f64>,
    a1: &Point2<f64>,
    b0: &Point2<f64>,
    b1: &Point2<f64>,
) -> bool {
    let d1 = cross(&(a1 - a0), &(b0 - a0));
    let d2 = cross(&(a1 - a0), &(b1 - a0));
    let d3 = cross(&(b1 - b0), &(a0 - b0));
    let d4 = cross(&(b1 - b0), &(a1 - b0));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: &Point2<f64>, q: &Point2<f64>, r: &Point2<f64>, d: f64| {
        d == 0.0
            && r.x >= p.x.min(q.x)
            && r.x <= p.x.max(q.x)
            && r.y >= p.y.min(q.y)
            && r.y <= p.y.max(q.y)
    };
    on(a0, a1, b0, d1) || on(a0, a1, b1, d2) || on(b0, b1, a0, d3) || on(b0, b1, a1, d4)
}

/// The first pair of non-adjacent edges `(i, j)` of a closed polygon that cross, if any
/// (edge `i` runs from vertex `i` to vertex `i + 1`).
pub fn self_intersection(points: &[Point2<f64>]) -> Option<(usize, usize)> {
    let n = points.len();
    for i in 0..n {
        for j in i + 1..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                continue;
            }
            let (a0, a1) = (points[i], points[(i + 1) % n]);
            let (b0, b1) = (points[j], points[(j + 1) % n]);
            if segments_intersect(&a0, &a1, &b0, &b1) {
                return Some((i, j));
            }
        }
    }
    None
}

/// Point-in-polygon by the crossing rule.
pub fn point_in_polygon(p: &Point2<f64>, points: &[Point2<f64>]) -> bool {
    let n = points.len();
    let mut inside = false;
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (points[i], points[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Distance from `p` to the segment `a b` and the segment parameter of the nearest point
/// (one definition for every crate, in the core).
pub use tagnav_core::plane::point_segment_distance;

/// Ray `o + t d` against segment `a b`: the ray parameter `t > 0` of the hit, if any.
#[inline]
pub fn ray_segment(
    o: &Point2<f64>,
    d: &Vector2<f64>,
    a: &Point2<f64>,
    b: &Point2<f64>,
) -> Option<f64> {
    let e = b - a;
    let den = cross(d, &e);
    if den.abs() < 1e-15 {
        return None;
    }
    let ao = a - o;
    let t = cross(&ao, &e) / den;
    let s = cross(&ao, d) / den;
    (t > 1e-12 && (0.0..=1.0).contains(&s)).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_bow_tie_is_found_and_square_is_clean() {
        let sq = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(0.0, 1.0),
        ];
        assert_eq!(self_intersection(&sq), None);
        assert!(signed_area2(&sq) > 0.0);
        let bow = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(1.0, 0.0),
            Point2::new(0.0, 1.0),
        ];
        assert_eq!(self_intersection(&bow), Some((0, 2)));
        assert!(point_in_polygon(&Point2::new(0.5, 0.5), &sq));
        assert!(!point_in_polygon(&Point2::new(1.5, 0.5), &sq));
    }

    #[test]
    fn ray_hits_segment_at_analytic_distance() {
        let t = ray_segment(
            &Point2::new(0.0, 0.0),
            &Vector2::new(1.0, 0.0),
            &Point2::new(2.0, -1.0),
            &Point2::new(2.0, 1.0),
        );
        assert_eq!(t, Some(2.0));
        let miss = ray_segment(
            &Point2::new(0.0, 0.0),
            &Vector2::new(-1.0, 0.0),
            &Point2::new(2.0, -1.0),
            &Point2::new(2.0, 1.0),
        );
        assert_eq!(miss, None);
    }
}
