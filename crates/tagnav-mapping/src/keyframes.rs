//! Frames to keyframes: each frame's body pose from the odometry, chain segments at
//! odometry gaps, keyframe selection, and every observation tied to its keyframe.
//!
//! A frame is the observations with one stamp (all cameras). Its body pose
//! `odom_from_body(t)` is the geodesic interpolation of the two odometry poses around `t`;
//! when those are more than `max_odom_gap` apart, or `t` lies outside the odometry, the
//! frame has no pose and is dropped (counted, and a warning names the gap). A gap also
//! starts a new chain segment: no odometry factor crosses it, and each segment gets its own
//! `map_from_odom` in the initialization.
//!
//! A frame becomes a keyframe when the body moved more than `keyframe_distance` or turned
//! more than `keyframe_angle` since the segment's last keyframe, or sees a tag that
//! keyframe has not seen; otherwise its observations join the last keyframe through the
//! odometry's relative pose, `key_from_camera = key_from_body * body_from_camera`. The
//! defaults (0 m, 0 rad) make every frame that moved a keyframe: wheel odometry's random
//! walk is a few mrad of heading over 5 cm, a pixel at 2 m, which a joined view would
//! carry into the solve (1.18 px RMS instead of 0.25 px on the simulator's large arena).

use crate::input::{MapCamera, OdometryPoses, TagObservation};
use crate::MapperConfig;
use nalgebra::Point2;
use std::collections::{HashMap, HashSet};
use tagnav_core::{Se3, TagFamilyKind};

/// A keyframe: a body pose the solve estimates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Keyframe {
    pub stamp: f64,
    pub segment: usize,
    pub odom_from_body: Se3,
}

/// One observation tied to its keyframe and tag.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KeyObservation {
    pub keyframe: usize,
    pub tag: usize,
    pub camera: usize,
    pub key_from_camera: Se3,
    pub corners: [Point2<f64>; 4],
}

/// Frames grouped into keyframes.
#[derive(Debug, Clone, Default)]
pub(crate) struct KeyframeSet {
    pub keyframes: Vec<Keyframe>,
    pub observations: Vec<KeyObservation>,
    /// Every tag seen, `(family, id)`, indexed by `KeyObservation::tag`.
    pub tags: Vec<(TagFamilyKind, u32)>,
    /// Number of chain segments.
    pub segments: usize,
    pub frames: usize,
    pub frames_dropped: usize,
    pub warnings: Vec<String>,
}

/// Odometry poses split at gaps.
struct Odometry<'a> {
    poses: &'a OdometryPoses,
    segment_of: Vec<usize>,
    max_gap: f64,
}

impl<'a> Odometry<'a> {
    fn new(poses: &'a OdometryPoses, max_gap: f64, warnings: &mut Vec<String>) -> Self {
        let mut segment_of = Vec::with_capacity(poses.len());
        let mut seg = 0;
        let mut prev: Option<f64> = None;
        for p in &poses.poses {
            if let Some(t0) = prev {
                if p.stamp - t0 > max_gap {
                    warnings.push(format!(
                        "odometry gap of {:.3} s between {t0:.3} s and {:.3} s: frames in it are dropped, a new chain segment starts",
                        p.stamp - t0,
                        p.stamp
                    ));
                    seg += 1;
                }
            }
            segment_of.push(seg);
            prev = Some(p.stamp);
        }
        Self {
            poses,
            segment_of,
            max_gap,
        }
    }

    /// The interpolated body pose at `t` and its segment; `None` outside the odometry or
    /// inside a gap.
    fn at(&self, t: f64) -> Option<(Se3, usize)> {
        let p = &self.poses.poses;
        let i = p.partition_point(|s| s.stamp <= t);
        if i == 0 {
            return None;
        }
        let a = p.get(i - 1)?;
        let seg = *self.segment_of.get(i - 1)?;
        if a.stamp == t {
            return Some((a.value, seg));
        }
        let b = p.get(i)?;
        let span = b.stamp - a.stamp;
        if span > self.max_gap {
            return None;
        }
        Some((a.value.interpolate(&b.value, (t - a.stamp) / span), seg))
    }
}

/// Groups checked, time-ordered observations into keyframes.
pub(crate) fn select_keyframes(
    obs: &[TagObservation],
    cameras: &[MapCamera],
    odometry: &OdometryPoses,
    config: &MapperConfig,
) -> KeyframeSet {
    let mut out = KeyframeSet::default();
    let odom = Odometry::new(odometry, config.max_odom_gap, &mut out.warnings);
    out.segments = odom.segment_of.last().map_or(0, |s| s + 1);
    let mut tag_index: HashMap<(TagFamilyKind, u32), usize> = HashMap::new();
    let mut current: Option<(usize, HashSet<usize>)> = None;
    let mut outside = (0usize, f64::NAN, f64::NAN);
    let mut start = 0;
    while start < obs.len() {
        let stamp = obs.get(start).map_or(0.0, |o| o.stamp);
        let end = start + obs[start..].partition_point(|o| o.stamp == stamp);
        let frame = &obs[start..end];
        start = end;
        out.frames += 1;
        let Some((odom_from_body, segment)) = odom.at(stamp) else {
            out.frames_dropped += 1;
            if outside.0 == 0 {
                outside.1 = stamp;
            }
            outside.0 += 1;
            outside.2 = stamp;
            continue;
        };
        let tags: Vec<usize> = frame
            .iter()
            .map(|o| {
                let n = tag_index.len();
                *tag_index.entry((o.family, o.id)).or_insert_with(|| {
                    out.tags.push((o.family, o.id));
                    n
                })
            })
            .collect();
        let key_from_body = match &current {
            Some((k, seen)) => out.keyframes.get(*k).and_then(|kf| {
                let d = kf.odom_from_body.inverse() * odom_from_body;
                let near = kf.segment == segment
                    && d.translation.norm() <= config.keyframe_distance
                    && d.rotation.angle() <= config.keyframe_angle
                    && tags.iter().all(|t| seen.contains(t));
                near.then_some((*k, d))
            }),
            None => None,
        };
        let (k, key_from_body) = match key_from_body {
            Some(kd) => kd,
            None => {
                out.keyframes.push(Keyframe {
                    stamp,
                    segment,
                    odom_from_body,
                });
                let k = out.keyframes.len() - 1;
                current = Some((k, HashSet::new()));
                (k, Se3::identity())
            }
        };
        if let Some((_, seen)) = &mut current {
            seen.extend(tags.iter().copied());
        }
        for (o, tag) in frame.iter().zip(tags) {
            let Some(cam) = cameras.get(o.camera) else {
                continue;
            };
            out.observations.push(KeyObservation {
                keyframe: k,
                tag,
                camera: o.camera,
                key_from_camera: key_from_body * cam.body_from_camera,
                corners: o.corners,
            });
        }
    }
    if outside.0 > 0 {
        out.warnings.push(format!(
            "{} frames between {:.3} s and {:.3} s have no odometry (outside it or in a gap): dropped",
            outside.0, outside.1, outside.2
        ));
    }
    out
}
