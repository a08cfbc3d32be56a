//! A built map against a reference (the simulator's true map, a survey): per-tag position
//! and rotation errors as they stand (the anchor's frame) and after the best rigid
//! alignment (Kabsch on the tag positions: the map's shape alone).

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use tagnav_core::{MappedTag, Se3, TagMap};

/// Summary of a map's errors against a reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MapComparison {
    /// Tags in both maps.
    pub tags: usize,
    /// Median position error (m), as mapped.
    pub median_m: f64,
    /// Largest position error (m), as mapped.
    pub max_m: f64,
    /// Largest rotation error (deg), as mapped.
    pub max_rotation_deg: f64,
    /// Largest yaw (heading about the map's z) error (deg), as mapped.
    pub max_yaw_deg: f64,
    /// Median position error (m) after the best rigid alignment.
    pub aligned_median_m: f64,
    /// Largest position error (m) after the best rigid alignment.
    pub aligned_max_m: f64,
}

fn median_max(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let med = v.get(v.len() / 2).copied().unwrap_or(f64::NAN);
    (med, v.last().copied().unwrap_or(f64::NAN))
}

/// Compares `map` with `truth`; `None` when they share no tag.
pub fn compare_maps(map: &TagMap, truth: &TagMap) -> Option<MapComparison> {
    let e = map_errors(map, truth);
    if e.is_empty() {
        return None;
    }
    let (median_m, max_m) = median_max(e.iter().map(|e| e.1).collect());
    let max_rotation_deg = e.iter().map(|e| e.2).fold(0.0, f64::max).to_degrees();
    let max_yaw_deg = map
        .tags()
        .iter()
        .filter_map(|t| {
            let g = truth.get(t.family, t.id)?;
            let z = |p: &Se3| p.rotation.rotate(&Vector3::z());
            let (a, b) = (z(&t.map_from_tag), z(&g.map_from_tag));
            let d = a.y.atan2(a.x) - b.y.atan2(b.x);
            Some(tagnav_core::geometry::wrap_angle(d).abs())
        })
        .fold(0.0, f64::max)
        .to_degrees();
    let (aligned_median_m, aligned_max_m) = match best_alignment(map, truth) {
        Some(al) => median_max(
            aligned_map_errors(map, truth, &al)
                .iter()
                .map(|e| e.1)
                .collect(),
        ),
        None => (f64::NAN, f64::NAN),
    };
    Some(MapComparison {
        tags: e.len(),
        median_m,
        max_m,
        max_rotation_deg,
        max_yaw_deg,
        aligned_median_m,
        aligned_max_m,
    })
}

/// Position (m) and rotation (rad) errors of a map's tags against the truth, for the tags
/// both have.
pub fn map_errors(map: &TagMap, truth: &TagMap) -> Vec<(u32, f64, f64)> {
    map.tags()
        .iter()
        .filter_map(|t| {
            let g = truth.get(t.family, t.id)?;
            let d = g.map_from_tag.inverse() * t.map_from_tag;
            Some((
                t.id,
                (t.map_from_tag.translation - g.map_from_tag.translation).norm(),
                d.rotation.angle(),
            ))
        })
        .collect()
}

/// The rigid transform `truth_from_map` that best fits the map's tag positions onto the
/// truth's (least squares, Kabsch), over the tags both have; `None` with fewer than three.
pub fn best_alignment(map: &TagMap, truth: &TagMap) -> Option<Se3> {
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = map
        .tags()
        .iter()
        .filter_map(|t| {
            let g = truth.get(t.family, t.id)?;
            Some((t.map_from_tag.translation, g.map_from_tag.translation))
        })
        .collect();
    if pairs.len() < 3 {
        return None;
    }
    let n = pairs.len() as f64;
    let ca = pairs.iter().map(|p| p.0).sum::<Vector3<f64>>() / n;
    let cb = pairs.iter().map(|p| p.1).sum::<Vector3<f64>>() / n;
    let h: Matrix3<f64> = pairs
        .iter()
        .map(|(a, b)| (a - ca) * (b - cb).transpose())
        .sum();
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    Some(Se3::from_rt(&r, &(cb - r * ca)))
}

/// [`map_errors`] after moving the map by `truth_from_map` (the shape's errors alone).
pub fn aligned_map_errors(
    map: &TagMap,
    truth: &TagMap,
    truth_from_map: &Se3,
) -> Vec<(u32, f64, f64)> {
    let moved: Vec<MappedTag> = map
        .tags()
        .iter()
        .map(|t| MappedTag {
            map_from_tag: *truth_from_map * t.map_from_tag,
            ..*t
        })
        .collect();
    TagMap::new(moved).map_or_else(|_| Vec::new(), |m| map_errors(&m, truth))
}
