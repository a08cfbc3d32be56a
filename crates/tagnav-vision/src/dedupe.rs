//! Removal of duplicate detections (AprilTag 3's reconciliation step).
//!
//! Two detections of the same family and id whose corner quadrilaterals overlap (an edge
//! of one crosses an edge of the other, or a corner of one lies inside the other) are the
//! same tag seen twice (e.g. from the inner and outer boundary of its border); the one
//! with the smaller Hamming distance is kept, then the larger decision margin, then the
//! smaller corner coordinates (a deterministic tie-break). Non-overlapping detections of
//! one id are all kept.

use std::cmp::Ordering;
use tagnav_core::Detection;

/// Removes overlapping duplicates in place, keeping the order of the survivors.
pub fn dedupe(dets: &mut Vec<Detection>) {
    let mut keep = vec![true; dets.len()];
    for i in 0..dets.len() {
        if !keep[i] {
            continue;
        }
        for j in i + 1..dets.len() {
            if !keep[j] || !keep[i] {
                continue;
            }
            let (a, b) = (&dets[i], &dets[j]);
            if a.id != b.id || a.family != b.family {
                continue;
            }
            let pa = corners(a);
            let pb = corners(b);
            if overlaps(&pa, &pb) {
                if prefer(a, b) == Ordering::Greater {
                    keep[i] = false;
                } else {
                    keep[j] = false;
                }
            }
        }
    }
    let mut it = keep.iter();
    dets.retain(|_| *it.next().unwrap_or(&false));
}

fn corners(d: &Detection) -> [[f64; 2]; 4] {
    std::array::from_fn(|k| [d.corners[k].x, d.corners[k].y])
}

/// `Less` when `a` is the better detection.
fn prefer(a: &Detection, b: &Detection) -> Ordering {
    a.hamming
        .cmp(&b.hamming)
        .then(b.decision_margin.total_cmp(&a.decision_margin))
        .then_with(|| {
            for k in 0..4 {
                let o = a.corners[k]
                    .x
                    .total_cmp(&b.corners[k].x)
                    .then(a.corners[k].y.total_cmp(&b.corners[k].y));
                if o != Ordering::Equal {
                    return o;
                }
            }
            Ordering::Equal
        })
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn segments_cross(p1: [f64; 2], p2: [f64; 2], q1: [f64; 2], q2: [f64; 2]) -> bool {
    let d1 = cross(q1, q2, p1);
    let d2 = cross(q1, q2, p2);
    let d3 = cross(p1, p2, q1);
    let d4 = cross(p1, p2, q2);
    ((d1 > 0.0) != (d2 > 0.0)) && ((d3 > 0.0) != (d4 > 0.0))
}

/// Point in polygon by the even-odd rule.
fn inside(p: [f64; 2], poly: &[[f64; 2]; 4]) -> bool {
    let mut c = false;
    for i in 0..4 {
        let a = poly[i];
        let b = poly[(i + 1) % 4];
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                c = !c;
            }
        }
    }
    c
}

/// Whether two quadrilaterals overlap.
pub fn overlaps(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> bool {
    for i in 0..4 {
        for j in 0..4 {
            if segments_cross(a[i], a[(i + 1) % 4], b[j], b[(j + 1) % 4]) {
                return true;
            }
        }
    }
    inside(a[0], b) || inside(b[0], a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Point2};
    use tagnav_core::TagFamilyKind;

    fn det(id: u32, x0: f64, size: f64, hamming: u32, margin: f32) -> Detection {
        let c = [[x0, 0.0], [x0 + size, 0.0], [x0 + size, size], [x0, size]];
        Detection {
            family: TagFamilyKind::Tag36h11,
            id,
            hamming,
            decision_margin: margin,
            corners: c.map(|p| Point2::new(p[0], p[1])),
            center: Point2::new(x0 + size / 2.0, size / 2.0),
            homography: Matrix3::identity(),
            corner_covariance: None,
            corner_cross_covariance: None,
        }
    }

    #[test]
    fn keeps_the_best_of_overlapping_twins_only() {
        let mut d = vec![
            det(1, 0.0, 10.0, 1, 50.0),
            det(1, 1.0, 8.0, 0, 40.0), // inside the first: duplicate, better hamming
            det(1, 50.0, 10.0, 2, 10.0), // same id elsewhere: kept
            det(2, 0.5, 9.0, 0, 90.0), // other id: kept
        ];
        dedupe(&mut d);
        assert_eq!(d.len(), 3);
        assert_eq!((d[0].id, d[0].hamming), (1, 0));
        assert!(d.iter().any(|x| x.id == 1 && x.hamming == 2));
        assert!(d.iter().any(|x| x.id == 2));
    }
}
