//! The initial map: each keyframe's `map_from_body` and each tag's `map_from_tag`, by dead
//! reckoning on the odometry with relocalization on placed tags (so odometry drift does not
//! accumulate across tag sightings).
//!
//! Every view gives two candidate poses (the planar ambiguity, `single_tag`). The placed
//! tags are the anchor's (without an anchor: the first tag seen, at the identity).
//! 1. **Forward pass**, keyframes in time order. The prediction is the previous
//!    keyframe's pose moved by the odometry between the two (none at a segment's start).
//!    A keyframe seeing placed tags takes, among the body poses their candidates give, the
//!    one that reprojects all those views best (capped squared RMS), plus a penalty on its
//!    distance from the prediction (`PRIOR_POSITION_M`, `PRIOR_ANGLE_RAD` cost as much as
//!    1 px of RMS): the prediction breaks the ambiguity of a lone small tag. Without placed
//!    tags in view it takes the prediction. A keyframe without a prediction (the first of
//!    its segment to see a placed tag) takes the candidate that the keyframes of the next
//!    metre of odometry agree with (each candidate carried along the odometry and scored
//!    over their views of placed tags): one far view cannot tell the branches apart, and
//!    a wrong first branch turns the whole chain about that tag. A tag first seen from a placed keyframe is
//!    placed by its candidate that reprojects better.
//! 2. **Backward pass** over keyframes left unplaced (before a segment's first placed tag),
//!    predicting from the next keyframe; tags seen there are placed as in 1.
//! 3. **Tag check**: each placed free tag takes, among the candidates of 12 of its first
//!    `INIT_MAX_VIEWS` views, the pose that reprojects best over those views (the ambiguity
//!    branch the other views agree with).
//! 4. A second forward and backward pass places the keyframes on the checked tags.
//!
//! In the planar mode every body pose is projected onto the plane (the map's floor with an
//! anchor; else the first placed body's). What stays unplaced is not connected.

use crate::config::INIT_MAX_VIEWS;
use crate::input::MapCamera;
use crate::keyframes::KeyframeSet;
use crate::single_tag::{reprojection_rms, tag_pose_candidates};
use tagnav_core::Se3;

/// Views reprojecting worse than this (px RMS) count as this in the scores: an outlier
/// view cannot outvote the others.
const SCORE_CAP_PX: f64 = 20.0;
/// A body pose this far (m) from the odometry's prediction costs as much as 1 px RMS.
const PRIOR_POSITION_M: f64 = 0.2;
/// A body pose turned this much (rad, 10 degrees) from the prediction costs 1 px RMS.
const PRIOR_ANGLE_RAD: f64 = 0.1745;

/// Travel (m) along the odometry over which the keyframes after the first placed one of a
/// segment score its candidates ([`Ctx::place_first`]): far enough to see the placed tags
/// from other places, near enough for the odometry's drift to stay well under a view's
/// disagreement between the two ambiguity branches.
const LOOKAHEAD_M: f64 = 1.0;
/// Two candidate body poses this far apart in rotation (rad, 10 degrees) are two branches
/// of the ambiguity (the branches of a view differ by twice its obliqueness).
const BRANCH_APART_RAD: f64 = 0.1745;
/// The first placement is ambiguous when its other branch scores below this multiple of
/// the best: the mapper then also solves from the other branch and keeps the cheaper.
const AMBIGUOUS_RATIO: f64 = 2.0;

/// A tag's pose candidates in the tag check come from this many of its first views (spread
/// over them); each is scored over all `INIT_MAX_VIEWS`.
const TAG_CANDIDATE_VIEWS: usize = 12;

/// The initial estimate.
#[derive(Debug, Clone)]
pub(crate) struct Initial {
    /// Per keyframe, its body pose (`None`: not connected).
    pub map_from_body: Vec<Option<Se3>>,
    pub map_from_tag: Vec<Option<Se3>>,
    /// Per observation, its two `camera_from_tag` candidates (`None`: unusable corners).
    pub candidates: Vec<Option<[Se3; 2]>>,
    /// The plane of the planar mode (`map_from_plane`), when planar.
    pub plane: Option<Se3>,
    /// The tag defining the map frame when there is no anchor.
    pub origin: Option<usize>,
    /// The first keyframe placed without a prediction had two branches scoring alike
    /// ([`AMBIGUOUS_RATIO`]): the other one is worth a solve of its own.
    pub ambiguous_start: bool,
}

fn planar_in(plane: &Se3, m: &Se3) -> Se3 {
    *plane * (plane.inverse() * *m).to_se2().to_se3()
}

struct Ctx<'a> {
    set: &'a KeyframeSet,
    cameras: &'a [MapCamera],
    sizes: &'a [f64],
    candidates: Vec<Option<[Se3; 2]>>,
    by_keyframe: Vec<Vec<usize>>,
    by_tag: Vec<Vec<usize>>,
    fixed: Vec<bool>,
    planar: bool,
    /// Place the first keyframe without a prediction on its other ambiguity branch
    /// (when that branch scores within [`AMBIGUOUS_RATIO`] of the best).
    alternative: bool,
    /// Set by the first [`Ctx::place_first`]: whether its other branch scored within
    /// [`AMBIGUOUS_RATIO`] of the best.
    first: std::cell::Cell<Option<bool>>,
}

impl Ctx<'_> {
    /// Capped RMS of view `i` with the body at `b` and its tag at `t`.
    fn view_rms(&self, i: usize, b: &Se3, t: &Se3) -> f64 {
        let Some(o) = self.set.observations.get(i) else {
            return SCORE_CAP_PX;
        };
        let (Some(cam), Some(size)) = (self.cameras.get(o.camera), self.sizes.get(o.tag)) else {
            return SCORE_CAP_PX;
        };
        let camera_from_tag = (*b * o.key_from_camera).inverse() * *t;
        reprojection_rms(&cam.model, &camera_from_tag, &o.corners, *size)
            .unwrap_or(SCORE_CAP_PX)
            .min(SCORE_CAP_PX)
    }

    /// Places keyframe `k` from its views of placed tags and the prediction.
    fn place_body(
        &self,
        k: usize,
        predicted: Option<Se3>,
        tags: &[Option<Se3>],
        plane: Option<&Se3>,
    ) -> Option<Se3> {
        let views: Vec<usize> = self
            .by_keyframe
            .get(k)?
            .iter()
            .copied()
            .filter(|&i| {
                let t = self.set.observations.get(i).map(|o| o.tag);
                t.and_then(|t| tags.get(t)).is_some_and(|p| p.is_some())
            })
            .collect();
        let mut best: Option<(f64, Se3)> = None;
        for &i in &views {
            let (Some(o), Some(Some(c))) = (self.set.observations.get(i), self.candidates.get(i))
            else {
                continue;
            };
            let Some(Some(t)) = tags.get(o.tag) else {
                continue;
            };
            for cand in c {
                let mut b = *t * (o.key_from_camera * *cand).inverse();
                if self.planar {
                    if let Some(p) = plane {
                        b = planar_in(p, &b);
                    }
                }
                let mut s = 0.0;
                if let Some(p) = &predicted {
                    let d = p.inverse() * b;
                    s += (d.translation.norm() / PRIOR_POSITION_M).powi(2)
                        + (d.rotation.angle() / PRIOR_ANGLE_RAD).powi(2);
                }
                let bound = best.map_or(f64::INFINITY, |(bs, _)| bs);
                s = bounded_sum(
                    s,
                    views.iter().filter_map(|&j| {
                        let tj = self.set.observations.get(j).and_then(|o| tags.get(o.tag))?;
                        tj.as_ref().map(|tj| self.view_rms(j, &b, tj).powi(2))
                    }),
                    bound,
                );
                if best.is_none_or(|(bs, _)| s < bs) {
                    best = Some((s, b));
                }
            }
        }
        best.map(|(_, b)| b).or(predicted)
    }

    /// Places keyframe `k`, which has no prediction (the first of its segment to see a
    /// placed tag), by the candidate of its views that the following keyframes agree with:
    /// each candidate body pose is carried along the odometry to the keyframes of the next
    /// [`LOOKAHEAD_M`] of travel and scored over their views of placed tags. One view of
    /// a small or far tag reprojects almost as well on either ambiguity branch; the views
    /// that follow, seen from elsewhere along the path, tell the branches apart (a wrong
    /// first branch turns the whole chain, and with it the map, about that tag).
    fn place_first(&self, k: usize, tags: &[Option<Se3>], plane: Option<&Se3>) -> Option<Se3> {
        let kf = self.set.keyframes.get(k)?;
        let sees_placed = |kk: usize| -> Vec<usize> {
            self.by_keyframe.get(kk).map_or(Vec::new(), |v| {
                v.iter()
                    .copied()
                    .filter(|&i| {
                        let t = self.set.observations.get(i).map(|o| o.tag);
                        t.and_then(|t| tags.get(t)).is_some_and(|p| p.is_some())
                    })
                    .collect()
            })
        };
        let own = sees_placed(k);
        if own.is_empty() {
            return None;
        }
        // the keyframes ahead (same segment, within LOOKAHEAD_M of odometry travel) with
        // views of placed tags, each with its motion from `k`
        let mut ahead: Vec<(Se3, Vec<usize>)> = vec![(Se3::identity(), own.clone())];
        let mut travelled = 0.0;
        let mut last = kf.odom_from_body;
        for kk in k + 1..self.set.keyframes.len() {
            let Some(next) = self.set.keyframes.get(kk) else {
                break;
            };
            if next.segment != kf.segment {
                break;
            }
            travelled += (next.odom_from_body.translation - last.translation).norm();
            last = next.odom_from_body;
            if travelled > LOOKAHEAD_M {
                break;
            }
            let views = sees_placed(kk);
            if !views.is_empty() {
                ahead.push((kf.odom_from_body.inverse() * next.odom_from_body, views));
            }
        }
        // every candidate with its score (an exact score only for the best so far)
        let mut scored: Vec<(f64, Se3)> = Vec::new();
        for &i in &own {
            let (Some(o), Some(Some(c))) = (self.set.observations.get(i), self.candidates.get(i))
            else {
                continue;
            };
            let Some(Some(t)) = tags.get(o.tag) else {
                continue;
            };
            for cand in c {
                let mut b = *t * (o.key_from_camera * *cand).inverse();
                if self.planar {
                    if let Some(p) = plane {
                        b = planar_in(p, &b);
                    }
                }
                // candidates above twice the best need no exact score
                let bound =
                    scored.iter().map(|x| x.0).fold(f64::INFINITY, f64::min) * AMBIGUOUS_RATIO;
                let terms = ahead.iter().flat_map(|(motion, views)| {
                    let mut bk = b * *motion;
                    if self.planar {
                        if let Some(p) = plane {
                            bk = planar_in(p, &bk);
                        }
                    }
                    views.iter().filter_map(move |&j| {
                        let tj = self.set.observations.get(j).and_then(|o| tags.get(o.tag))?;
                        tj.as_ref().map(|tj| self.view_rms(j, &bk, tj).powi(2))
                    })
                });
                let s = bounded_sum(0.0, terms, bound);
                scored.push((s, b));
            }
        }
        scored.sort_by(|x, y| x.0.total_cmp(&y.0));
        let (best_score, best) = *scored.first()?;
        // the best candidate of the other branch: turned clearly away from the best
        let other = scored
            .iter()
            .find(|(_, b)| (best.inverse() * *b).rotation.angle() > BRANCH_APART_RAD)
            .copied();
        let first = self.first.get();
        if first.is_none() {
            let ambiguous = other.filter(|(s, _)| *s < AMBIGUOUS_RATIO * best_score.max(1e-9));
            self.first.set(Some(ambiguous.is_some()));
            if self.alternative {
                if let Some((_, b)) = ambiguous {
                    return Some(b);
                }
            }
        }
        Some(best)
    }

    /// Places the unplaced tags keyframe `k` sees from its body pose `b`.
    fn place_tags(&self, k: usize, b: &Se3, tags: &mut [Option<Se3>]) {
        for &i in self.by_keyframe.get(k).map_or(&[][..], |v| v.as_slice()) {
            let (Some(o), Some(Some(c))) = (self.set.observations.get(i), self.candidates.get(i))
            else {
                continue;
            };
            if tags.get(o.tag).is_none_or(|t| t.is_some()) {
                continue;
            }
            let best = c
                .iter()
                .map(|cand| *b * o.key_from_camera * *cand)
                .map(|t| (self.view_rms(i, b, &t), t))
                .min_by(|x, y| x.0.total_cmp(&y.0));
            if let (Some((_, t)), Some(slot)) = (best, tags.get_mut(o.tag)) {
                *slot = Some(t);
            }
        }
    }

    /// One forward (or backward) pass over the keyframes still unplaced.
    fn pass(
        &self,
        forward: bool,
        bodies: &mut [Option<Se3>],
        tags: &mut [Option<Se3>],
        plane: &mut Option<Se3>,
        add_tags: bool,
    ) {
        let n = bodies.len();
        let order: Vec<usize> = if forward {
            (0..n).collect()
        } else {
            (0..n).rev().collect()
        };
        let mut prev: Option<usize> = None;
        for k in order {
            let Some(kf) = self.set.keyframes.get(k) else {
                continue;
            };
            let predicted = prev.and_then(|p| {
                let pk = self.set.keyframes.get(p)?;
                if pk.segment != kf.segment {
                    return None;
                }
                let b = bodies.get(p).copied().flatten()?;
                Some(b * pk.odom_from_body.inverse() * kf.odom_from_body)
            });
            if bodies.get(k).is_some_and(|b| b.is_none()) || forward {
                let placed = match predicted {
                    Some(_) => self.place_body(k, predicted, tags, plane.as_ref()),
                    None => self.place_first(k, tags, plane.as_ref()),
                };
                if let (Some(b), Some(slot)) = (placed, bodies.get_mut(k)) {
                    if slot.is_none() || forward {
                        *slot = Some(b);
                    }
                }
            }
            if let Some(Some(b)) = bodies.get(k).copied() {
                if self.planar && plane.is_none() {
                    *plane = Some(b);
                }
                if add_tags {
                    self.place_tags(k, &b, tags);
                }
            }
            prev = Some(k);
        }
    }

    /// Step 3: each free tag's candidate that its first views agree with best.
    fn check_tags(&self, bodies: &[Option<Se3>], tags: &mut [Option<Se3>]) {
        for (t, slot) in tags.iter_mut().enumerate() {
            if self.fixed.get(t).copied().unwrap_or(true) || slot.is_none() {
                continue;
            }
            let views: Vec<(usize, Se3)> = self
                .by_tag
                .get(t)
                .map_or(&[][..], |v| v.as_slice())
                .iter()
                .filter_map(|&i| {
                    let o = self.set.observations.get(i)?;
                    Some((i, bodies.get(o.keyframe).copied().flatten()?))
                })
                .take(INIT_MAX_VIEWS)
                .collect();
            let mut best: Option<(f64, Se3)> = None;
            let step = views.len().div_ceil(TAG_CANDIDATE_VIEWS).max(1);
            for (i, b) in views.iter().step_by(step) {
                let (Some(o), Some(Some(c))) =
                    (self.set.observations.get(*i), self.candidates.get(*i))
                else {
                    continue;
                };
                for cand in c {
                    let tag = *b * o.key_from_camera * *cand;
                    let bound = best.map_or(f64::INFINITY, |(bs, _)| bs);
                    let s = bounded_sum(
                        0.0,
                        views
                            .iter()
                            .map(|(j, bj)| self.view_rms(*j, bj, &tag).powi(2)),
                        bound,
                    );
                    if best.is_none_or(|(bs, _)| s < bs) {
                        best = Some((s, tag));
                    }
                }
            }
            if let Some((_, tag)) = best {
                *slot = Some(tag);
            }
        }
    }
}

/// `start` plus the terms (each non-negative), stopping once the sum reaches `bound`: a
/// candidate scoring `bound` or more loses anyway, so the rest need not be computed.
pub(crate) fn bounded_sum(start: f64, terms: impl Iterator<Item = f64>, bound: f64) -> f64 {
    let mut s = start;
    for t in terms {
        if s >= bound {
            break;
        }
        s += t;
    }
    s
}

/// Builds the initial estimate. `known[t]` is the anchor pose of tag `t`, if any (held
/// fixed); `starts[t]` a prior map's pose (placed there, free); `sizes[t]` its size.
pub(crate) fn initialize(
    set: &KeyframeSet,
    cameras: &[MapCamera],
    sizes: &[f64],
    known: &[Option<Se3>],
    starts: &[Option<Se3>],
    planar: bool,
    alternative: bool,
) -> Initial {
    let candidates: Vec<Option<[Se3; 2]>> = set
        .observations
        .iter()
        .map(|o| {
            let cam = cameras.get(o.camera)?;
            tag_pose_candidates(&cam.model, &o.corners, *sizes.get(o.tag)?)
        })
        .collect();
    let mut by_keyframe: Vec<Vec<usize>> = vec![Vec::new(); set.keyframes.len()];
    let mut by_tag: Vec<Vec<usize>> = vec![Vec::new(); set.tags.len()];
    for (i, o) in set.observations.iter().enumerate() {
        if candidates.get(i).is_some_and(|c| c.is_some()) {
            if let (Some(k), Some(t)) = (by_keyframe.get_mut(o.keyframe), by_tag.get_mut(o.tag)) {
                k.push(i);
                t.push(i);
            }
        }
    }
    let mut tags: Vec<Option<Se3>> = (0..set.tags.len())
        .map(|t| {
            known
                .get(t)
                .copied()
                .flatten()
                .or(starts.get(t).copied().flatten())
        })
        .collect();
    let any_known = tags.iter().any(|t| t.is_some());
    let mut origin = None;
    if !any_known {
        // the first tag seen (with usable corners) defines the map frame
        let first = (0..candidates.len()).find(|&i| candidates[i].is_some());
        if let Some(t) = first.and_then(|i| set.observations.get(i)).map(|o| o.tag) {
            if let Some(slot) = tags.get_mut(t) {
                *slot = Some(Se3::identity());
                origin = Some(t);
            }
        }
    }
    let fixed: Vec<bool> = (0..set.tags.len())
        .map(|t| known.get(t).is_some_and(|k| k.is_some()) || Some(t) == origin)
        .collect();
    let ctx = Ctx {
        set,
        cameras,
        sizes,
        candidates,
        by_keyframe,
        by_tag,
        fixed,
        planar,
        alternative,
        first: std::cell::Cell::new(None),
    };
    let mut plane = (planar && any_known).then(Se3::identity);
    let mut bodies: Vec<Option<Se3>> = vec![None; set.keyframes.len()];
    ctx.pass(true, &mut bodies, &mut tags, &mut plane, true);
    ctx.pass(false, &mut bodies, &mut tags, &mut plane, true);
    ctx.check_tags(&bodies, &mut tags);
    let mut bodies2: Vec<Option<Se3>> = vec![None; set.keyframes.len()];
    ctx.pass(true, &mut bodies2, &mut tags, &mut plane, false);
    ctx.pass(false, &mut bodies2, &mut tags, &mut plane, false);
    Initial {
        map_from_body: bodies2,
        map_from_tag: tags,
        plane,
        origin,
        ambiguous_start: ctx.first.get().unwrap_or(false),
        candidates: ctx.candidates,
    }
}
