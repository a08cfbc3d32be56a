//! The detector these tests build, and how detections are matched against the truth.

use super::scene::*;
use tagnav_core::{Detection, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

pub(crate) fn detector(families: &[TagFamilyKind], decimate: f32) -> Detector {
    Detector::new(DetectorConfig {
        families: families.to_vec(),
        decimate,
        ..DetectorConfig::default()
    })
    .unwrap()
}

pub(crate) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The detection of `tag` (same family and id, centre near the truth), if any, with its
/// four corner errors.
pub(crate) fn match_tag(dets: &[Detection], tag: &Placed) -> Option<[f64; 4]> {
    let truth = tag.truth_corners();
    let c = project(&tag.homography, 0.0, 0.0);
    dets.iter()
        .filter(|d| {
            d.family == tag.family && d.id == tag.id && dist([d.center.x, d.center.y], c) < 5.0
        })
        .map(|d| [0, 1, 2, 3].map(|k| dist([d.corners[k].x, d.corners[k].y], truth[k])))
        .min_by(|a, b| a.iter().sum::<f64>().total_cmp(&b.iter().sum::<f64>()))
}

/// Asserts every detection has the family and id of the one placed tag (wherever it is: an
/// occluded corner may move the fitted quad).
pub(crate) fn assert_only_id(dets: &[Detection], tag: &Placed, what: &str) {
    for d in dets {
        assert!(
            d.family == tag.family && d.id == tag.id,
            "{what}: wrong {} {} (tag is {} {}) margin {:.1} hamming {}",
            d.family,
            d.id,
            tag.family,
            tag.id,
            d.decision_margin,
            d.hamming
        );
    }
}

/// Asserts every detection is one of the placed tags (right family and id at its place).
pub(crate) fn assert_no_wrong_ids(dets: &[Detection], tags: &[Placed], what: &str) {
    for d in dets {
        let ok = tags.iter().any(|t| {
            let c = project(&t.homography, 0.0, 0.0);
            t.family == d.family && t.id == d.id && dist([d.center.x, d.center.y], c) < 5.0
        });
        assert!(
            ok,
            "{what}: unexpected {} {} at ({:.1},{:.1}) margin {:.1}",
            d.family, d.id, d.center.x, d.center.y, d.decision_margin
        );
    }
}

pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Image-space quad of the tag cells `[c0, c1) x [r0, r1)` (cell column/row counted from
/// the tag's top-left cell), slightly enlarged by `grow` cells.
pub(crate) fn cell_quad(
    tag: &Placed,
    c0: f64,
    r0: f64,
    c1: f64,
    r1: f64,
    grow: f64,
) -> [[f64; 2]; 4] {
    let fam = tag.family.family();
    let cell = 2.0 / f64::from(fam.width_at_border);
    let half = f64::from(fam.total_width) * cell / 2.0;
    let u = |c: f64| -half + c * cell;
    let v = |r: f64| half - r * cell;
    [
        (u(c0 - grow), v(r1 + grow)),
        (u(c1 + grow), v(r1 + grow)),
        (u(c1 + grow), v(r0 - grow)),
        (u(c0 - grow), v(r0 - grow)),
    ]
    .map(|(a, b)| project(&tag.homography, a, b))
}
