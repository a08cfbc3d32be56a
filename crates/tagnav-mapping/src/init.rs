//! The initial map: each chain segment's `map_from_odom` and each tag's `map_from_tag`,
//! grown outward from the anchor (or the first tag seen).
//!
//! Every observation gives two candidate poses (the planar ambiguity, `single_tag`).
//! Starting from the tags whose map pose is known (the anchor's; without an anchor the
//! first tag seen, at the identity), alternately:
//! - a segment with views of a known tag: each such view (up to `INIT_MAX_VIEWS`, evenly
//!   spread) and each of its two candidates give a `map_from_odom`; the one that reprojects
//!   the known tags best over all those views (a capped squared RMS, so one bad view cannot
//!   dominate) is kept;
//! - a tag seen from placed segments: each view's two candidates give a `map_from_tag`;
//!   the one whose corners reproject best over all its views is kept (this picks the
//!   ambiguity branch the other views agree with);
//!
//! until nothing changes. What stays unplaced is not connected to the anchor. In the planar
//! mode every `map_from_odom` is projected onto the plane (x, y, yaw of the plane frame).

use crate::config::INIT_MAX_VIEWS;
use crate::input::MapCamera;
use crate::keyframes::KeyframeSet;
use crate::single_tag::{reprojection_rms, tag_pose_candidates};
use tagnav_core::Se3;

/// Views reprojecting worse than this (px RMS) count as this in the initialization's
/// scores: an outlier view cannot outvote the others.
const SCORE_CAP_PX: f64 = 20.0;

/// The initial estimate.
#[derive(Debug, Clone)]
pub(crate) struct Initial {
    pub map_from_odom: Vec<Option<Se3>>,
    pub map_from_tag: Vec<Option<Se3>>,
    /// Per observation, its two `camera_from_tag` candidates (`None`: unusable corners).
    pub candidates: Vec<Option<[Se3; 2]>>,
    /// The plane of the planar mode (`map_from_plane`), when planar.
    pub plane: Option<Se3>,
    /// The tag defining the map frame when there is no anchor.
    pub origin: Option<usize>,
}

/// Evenly spread subset of at most `n` items.
fn spread(items: &[usize], n: usize) -> Vec<usize> {
    if items.len() <= n {
        return items.to_vec();
    }
    (0..n)
        .filter_map(|i| items.get(i * items.len() / n).copied())
        .collect()
}

fn planar_in(plane: &Se3, m: &Se3) -> Se3 {
    *plane * (plane.inverse() * *m).to_se2().to_se3()
}

/// Grows the initial map. `known[t]` is the anchor pose of tag `t`, if any; `sizes[t]` its
/// size.
pub(crate) fn initialize(
    set: &KeyframeSet,
    cameras: &[MapCamera],
    sizes: &[f64],
    known: &[Option<Se3>],
    planar: bool,
) -> Initial {
    let candidates: Vec<Option<[Se3; 2]>> = set
        .observations
        .iter()
        .map(|o| {
            let cam = cameras.get(o.camera)?;
            tag_pose_candidates(&cam.model, &o.corners, *sizes.get(o.tag)?)
        })
        .collect();
    let mut by_tag: Vec<Vec<usize>> = vec![Vec::new(); set.tags.len()];
    let mut by_segment: Vec<Vec<usize>> = vec![Vec::new(); set.segments];
    for (i, o) in set.observations.iter().enumerate() {
        if candidates.get(i).is_some_and(|c| c.is_some()) {
            let seg = set.keyframes.get(o.keyframe).map_or(0, |k| k.segment);
            if let (Some(t), Some(s)) = (by_tag.get_mut(o.tag), by_segment.get_mut(seg)) {
                t.push(i);
                s.push(i);
            }
        }
    }
    let mut map_from_tag: Vec<Option<Se3>> = known.to_vec();
    map_from_tag.resize(set.tags.len(), None);
    let any_known = map_from_tag.iter().any(|t| t.is_some());
    let mut origin = None;
    if !any_known {
        // the first tag seen (with usable corners) defines the map frame
        let first = (0..candidates.len()).find(|&i| candidates[i].is_some());
        if let Some(t) = first.and_then(|i| set.observations.get(i)).map(|o| o.tag) {
            if let Some(slot) = map_from_tag.get_mut(t) {
                *slot = Some(Se3::identity());
                origin = Some(t);
            }
        }
    }
    let mut plane = (planar && any_known).then(Se3::identity);
    let mut map_from_odom: Vec<Option<Se3>> = vec![None; set.segments];
    // the camera pose of observation i in the map, given its segment's map_from_odom
    let map_from_camera = |i: usize, m: &Se3| -> Option<Se3> {
        let o = set.observations.get(i)?;
        let kf = set.keyframes.get(o.keyframe)?;
        Some(*m * kf.odom_from_body * o.key_from_camera)
    };
    let score = |views: &[usize], tags: &[Option<Se3>], odoms: &[Option<Se3>]| -> f64 {
        let mut s = 0.0;
        for &i in views {
            let Some(o) = set.observations.get(i) else {
                continue;
            };
            let seg = set.keyframes.get(o.keyframe).map_or(0, |k| k.segment);
            let (Some(Some(t)), Some(Some(m)), Some(cam), Some(size)) = (
                tags.get(o.tag),
                odoms.get(seg),
                cameras.get(o.camera),
                sizes.get(o.tag),
            ) else {
                continue;
            };
            let rms = map_from_camera(i, m)
                .and_then(|mc| {
                    reprojection_rms(&cam.model, &(mc.inverse() * *t), &o.corners, *size)
                })
                .unwrap_or(SCORE_CAP_PX)
                .min(SCORE_CAP_PX);
            s += rms * rms;
        }
        s
    };
    loop {
        let mut changed = false;
        for seg in 0..set.segments {
            if map_from_odom[seg].is_some() {
                continue;
            }
            let views: Vec<usize> = by_segment[seg]
                .iter()
                .copied()
                .filter(|&i| {
                    set.observations
                        .get(i)
                        .is_some_and(|o| map_from_tag.get(o.tag).is_some_and(|t| t.is_some()))
                })
                .collect();
            let views = spread(&views, INIT_MAX_VIEWS);
            let mut best: Option<(f64, Se3)> = None;
            for &i in &views {
                let (Some(o), Some(Some(c))) = (set.observations.get(i), candidates.get(i)) else {
                    continue;
                };
                let (Some(Some(t)), Some(kf)) =
                    (map_from_tag.get(o.tag), set.keyframes.get(o.keyframe))
                else {
                    continue;
                };
                for cand in c {
                    let mut m = *t * (kf.odom_from_body * o.key_from_camera * *cand).inverse();
                    if let Some(p) = &plane {
                        m = planar_in(p, &m);
                    }
                    let mut trial = map_from_odom.clone();
                    trial[seg] = Some(m);
                    let s = score(&views, &map_from_tag, &trial);
                    if best.is_none_or(|(b, _)| s < b) {
                        best = Some((s, m));
                    }
                }
            }
            if let Some((_, m)) = best {
                map_from_odom[seg] = Some(m);
                if planar && plane.is_none() {
                    plane = Some(m);
                }
                changed = true;
            }
        }
        for t in 0..set.tags.len() {
            if map_from_tag[t].is_some() {
                continue;
            }
            let views: Vec<usize> = by_tag[t]
                .iter()
                .copied()
                .filter(|&i| {
                    set.observations.get(i).is_some_and(|o| {
                        set.keyframes.get(o.keyframe).is_some_and(|k| {
                            map_from_odom.get(k.segment).is_some_and(|m| m.is_some())
                        })
                    })
                })
                .collect();
            let views = spread(&views, INIT_MAX_VIEWS);
            let mut best: Option<(f64, Se3)> = None;
            for &i in &views {
                let (Some(o), Some(Some(c))) = (set.observations.get(i), candidates.get(i)) else {
                    continue;
                };
                let seg = set.keyframes.get(o.keyframe).map_or(0, |k| k.segment);
                let Some(mc) = map_from_odom
                    .get(seg)
                    .copied()
                    .flatten()
                    .and_then(|m| map_from_camera(i, &m))
                else {
                    continue;
                };
                for cand in c {
                    let tag = mc * *cand;
                    let mut trial = map_from_tag.clone();
                    trial[t] = Some(tag);
                    let s = score(&views, &trial, &map_from_odom);
                    if best.is_none_or(|(b, _)| s < b) {
                        best = Some((s, tag));
                    }
                }
            }
            if let Some((_, tag)) = best {
                map_from_tag[t] = Some(tag);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    Initial {
        map_from_odom,
        map_from_tag,
        candidates,
        plane,
        origin,
    }
}
