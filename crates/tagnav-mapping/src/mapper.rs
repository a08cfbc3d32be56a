//! `build_map`: the stages in order: check, keyframes, initialization, solve, rejection of
//! tags whose views disagree, solve again, statistics.

use crate::config::{
    DEFAULT_CALIBRATION_SCALE_SIGMA, DEFAULT_CALIBRATION_YAW_PER_M_SIGMA,
    DEFAULT_CALIBRATION_YAW_PER_RAD_SIGMA,
};
use crate::factors::{corner_error, odometry_weights};
use crate::init::{initialize, Initial};
use crate::input::{check_observations, check_odometry, MapCamera, OdometryPoses, TagObservation};
use crate::keyframes::{select_keyframes, KeyframeSet};
use crate::report::{MapReport, MapResult, RejectedTag, StageSeconds, TagStats};
use crate::single_tag::reprojection_rms;
use crate::solver::{OdometryFactor, Problem, ViewFactor};
use crate::{MapError, MapperConfig};
use nalgebra::{Matrix3, Matrix6, Vector6};
use std::collections::HashMap;
use tagnav_core::tag_map::tag_corners;
use tagnav_core::{MappedTag, Se3, Stamped, TagFamilyKind, TagMap, Trajectory};

/// Builds the tag map from observations and odometry.
///
/// `anchor`: tags with known map poses, held fixed (they define the map frame); without
/// it the first tag seen is the map frame's origin. Every anchor tag must be seen.
pub fn build_map(
    cameras: &[MapCamera],
    observations: &[TagObservation],
    odometry: &OdometryPoses,
    anchor: Option<&TagMap>,
    config: &MapperConfig,
) -> Result<MapResult, MapError> {
    build_map_with_prior(cameras, observations, odometry, anchor, None, config)
}

/// [`build_map`] refining a given (surveyed) map: each tag of `prior` starts at its pose
/// and is held to it by a prior factor, with its `position_sigma` (else
/// `config.prior_position_sigma`) and `config.prior_angle_sigma`, so that the solve
/// corrects the survey where the views disagree with it. The prior map's frame is the
/// map frame (no tag is made the origin); anchor tags stay fixed. Prior tags never seen
/// are left out of the result.
pub fn build_map_with_prior(
    cameras: &[MapCamera],
    observations: &[TagObservation],
    odometry: &OdometryPoses,
    anchor: Option<&TagMap>,
    prior: Option<&TagMap>,
    config: &MapperConfig,
) -> Result<MapResult, MapError> {
    let mut seconds = StageSeconds::default();
    let mut lap = {
        let mut last = std::time::Instant::now();
        move || {
            let now = std::time::Instant::now();
            let d = now.duration_since(last).as_secs_f64();
            last = now;
            d
        }
    };
    config.validate()?;
    check_observations(observations, cameras.len())?;
    check_odometry(odometry)?;
    if let Some(a) = anchor {
        for t in a.tags() {
            if !observations
                .iter()
                .any(|o| o.family == t.family && o.id == t.id)
            {
                return Err(MapError::AnchorNotSeen {
                    family: t.family,
                    id: t.id,
                });
            }
        }
    }
    let sizes_by_tag = tag_sizes(observations, anchor, prior, config)?;
    // The initialization and the first solves run on coarse keyframes (relocalizing a
    // keyframe on several frames' views breaks a lone tag's ambiguity); the last solves
    // on the keyframes asked for (every moving frame by default), started from them.
    let coarse_config = MapperConfig {
        keyframe_distance: config.keyframe_distance.max(INIT_KEYFRAME_DISTANCE),
        keyframe_angle: config.keyframe_angle.max(INIT_KEYFRAME_ANGLE),
        ..*config
    };
    let set = select_keyframes(observations, cameras, odometry, &coarse_config);
    let fine_set = select_keyframes(observations, cameras, odometry, config);
    if set.observations.is_empty() {
        return Err(MapError::NothingToMap {
            reason: format!(
                "none of the {} frames lies within the odometry ({:.3} s to {:.3} s)",
                set.frames,
                odometry.poses.first().map_or(0.0, |p| p.stamp),
                odometry.poses.last().map_or(0.0, |p| p.stamp)
            ),
        });
    }
    let sizes: Vec<f64> = set
        .tags
        .iter()
        .map(|k| sizes_by_tag.get(k).copied().unwrap_or(f64::NAN))
        .collect();
    let known: Vec<Option<Se3>> = set
        .tags
        .iter()
        .map(|&(f, id)| anchor.and_then(|a| a.get(f, id)).map(|t| t.map_from_tag))
        .collect();
    seconds.keyframes = lap();
    let priors: Vec<Option<(Se3, Vector6<f64>)>> = set
        .tags
        .iter()
        .map(|&(f, id)| {
            let t = prior.and_then(|p| p.get(f, id))?;
            let sp = t.position_sigma.unwrap_or(config.prior_position_sigma);
            let sr = config.prior_angle_sigma;
            Some((
                t.map_from_tag,
                Vector6::new(1.0 / sp, 1.0 / sp, 1.0 / sp, 1.0 / sr, 1.0 / sr, 1.0 / sr),
            ))
        })
        .collect();
    let starts: Vec<Option<Se3>> = priors.iter().map(|p| p.map(|p| p.0)).collect();
    let init = initialize(&set, cameras, &sizes, &known, &starts, config.planar, false);
    seconds.initialization = lap();
    let mut warnings = set.warnings.clone();
    let unseen: Vec<String> = prior
        .iter()
        .flat_map(|p| p.tags())
        .filter(|t| !set.tags.contains(&(t.family, t.id)))
        .map(|t| format!("{} {}", t.family, t.id))
        .collect();
    if !unseen.is_empty() {
        warnings.push(format!(
            "{} tags of the prior map are never seen and are left out of the map: {}",
            unseen.len(),
            unseen.join(", ")
        ));
    }
    let unusable = init.candidates.iter().filter(|c| c.is_none()).count();
    if unusable > 0 {
        warnings.push(format!(
            "{unusable} views have corners that cannot be undistorted or are degenerate: left out"
        ));
    }
    let mut rejected: Vec<RejectedTag> = Vec::new();
    // tag `t` left out of the map, with its views and the reason
    let reject = |t: usize, reason: String| {
        let (family, id) = set
            .tags
            .get(t)
            .copied()
            .unwrap_or((TagFamilyKind::Tag36h11, 0));
        RejectedTag {
            family,
            id,
            views: set.observations.iter().filter(|o| o.tag == t).count(),
            reason,
        }
    };
    for (t, pose) in init.map_from_tag.iter().enumerate() {
        if pose.is_none() {
            rejected.push(reject(t, "not connected to the anchor (never seen from a segment of the odometry chain that sees a placed tag)".into()));
        }
    }
    let mut excluded = vec![false; set.tags.len()];
    let coarse = crate::solver::COARSE_COST_TOLERANCE;
    let tight = crate::solver::COST_TOLERANCE;
    // The first solves and the branch re-check weight the corners as at least
    // COARSE_PIXEL_SIGMA: with the views weighted far above the odometry from the start, a
    // tag initialized on its wrong branch bends the keyframes that see it toward itself,
    // and the re-check then finds no better branch from them (the large-arena recording
    // at --pixel-sigma 0.3: one tag 125 degrees off). The last solves use the sigma asked.
    let coarse_config = MapperConfig {
        pixel_sigma: config.pixel_sigma.max(COARSE_PIXEL_SIGMA),
        ..*config
    };
    let mut first = solve_once(
        cameras,
        &set,
        &init,
        &sizes,
        &known,
        &excluded,
        &priors,
        &coarse_config,
        coarse,
    )?;
    // The chain's first placement on the placed tags (a far, small view of the anchor)
    // could not tell the two ambiguity branches apart: a wrong one turns the whole map
    // about the anchor (by twice the view's obliqueness, tens of degrees). Its other
    // branch is solved too and the cheaper solve kept.
    let mut init = init;
    if init.ambiguous_start {
        let other = initialize(&set, cameras, &sizes, &known, &starts, config.planar, true);
        // its cost at the start first: a start that puts a view behind its camera is
        // not worth a solve
        let start_only = MapperConfig {
            max_iterations: 0,
            ..coarse_config
        };
        let again = solve_once(
            cameras,
            &set,
            &other,
            &sizes,
            &known,
            &excluded,
            &priors,
            &start_only,
            coarse,
        )?;
        if again.stats.initial_cost.is_finite() {
            let again = refine_to(again, &coarse_config, &sizes, coarse)?;
            if again.stats.final_cost < first.stats.final_cost {
                first = again;
                init = other;
            }
        }
    }
    let initial_cost = first.stats.initial_cost;
    seconds.solves = lap();
    // A tag left on the wrong branch of its planar ambiguity by the initialization can sit
    // in a local minimum of the solve; its other branch, seen from the solved keyframes,
    // is tried and kept only when the whole solve ends cheaper. The first solve stops
    // early (coarse tolerance); the one kept is taken to the tight tolerance.
    let mut iterations = first.stats.iterations;
    let mut solved = match recheck_branches(cameras, &set, &init, &first, &sizes) {
        Some(flipped) => {
            let again = solve_once(
                cameras,
                &set,
                &flipped,
                &sizes,
                &known,
                &excluded,
                &priors,
                &coarse_config,
                tight,
            )?;
            iterations += again.stats.iterations;
            if again.stats.final_cost < first.stats.final_cost {
                again
            } else {
                let coarse_iterations = first.stats.iterations;
                let first = refine(first, &coarse_config, &sizes)?;
                iterations += first.stats.iterations - coarse_iterations;
                if again.stats.final_cost < first.stats.final_cost {
                    again
                } else {
                    first
                }
            }
        }
        None => {
            let first_iterations = first.stats.iterations;
            let refined = refine(first, &coarse_config, &sizes)?;
            iterations += refined.stats.iterations - first_iterations;
            refined
        }
    };
    seconds.recheck = lap();
    let (set, init) = if fine_set.keyframes.len() > set.keyframes.len() {
        let from = on_finer_keyframes(&set, &fine_set, &init, &solved, cameras, &sizes);
        solved = solve_once(
            cameras, &fine_set, &from, &sizes, &known, &excluded, &priors, config, tight,
        )?;
        iterations += solved.stats.iterations;
        seconds.solves += lap();
        (&fine_set, from)
    } else {
        if coarse_config.pixel_sigma != config.pixel_sigma {
            solved.problem.pixel_sigma = config.pixel_sigma;
            let before = solved.stats.iterations;
            solved = refine(solved, config, &sizes)?;
            iterations += solved.stats.iterations - before;
            seconds.solves += lap();
        }
        (&set, init)
    };
    let bad: Vec<usize> = solved
        .tag_rms
        .iter()
        .enumerate()
        .filter(|(t, r)| {
            r.is_some_and(|r| r > config.max_tag_rms_px)
                && known.get(*t).is_some_and(|k| k.is_none())
                && Some(*t) != solved.origin_tag
        })
        .map(|(t, _)| t)
        .collect();
    if !bad.is_empty() {
        for &t in &bad {
            rejected.push(reject(
                t,
                format!(
                    "its views disagree (moved, or two tags with one id): {:.2} px RMS after the solve, above {:.2} px",
                    solved.tag_rms.get(t).copied().flatten().unwrap_or(f64::NAN),
                    config.max_tag_rms_px
                ),
            ));
            if let Some(e) = excluded.get_mut(t) {
                *e = true;
            }
        }
        let from = resume(&init, &solved, set.keyframes.len());
        solved = solve_once(
            cameras, set, &from, &sizes, &known, &excluded, &priors, config, tight,
        )?;
        iterations += solved.stats.iterations;
        seconds.solves += lap();
    }
    finish(
        set,
        &sizes,
        solved,
        seconds,
        rejected,
        warnings,
        iterations,
        initial_cost,
    )
}

/// Corner sigma floor (px) of the first solves and the branch re-check (the default
/// sigma): see `build_map_with_prior`.
const COARSE_PIXEL_SIGMA: f64 = crate::config::DEFAULT_PIXEL_SIGMA;
/// Keyframe spacing (m) of the initialization and the first solves.
const INIT_KEYFRAME_DISTANCE: f64 = 0.05;
/// Keyframe spacing (rad, 5 degrees) of the initialization and the first solves.
const INIT_KEYFRAME_ANGLE: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// The start of a solve on `fine` keyframes from a solve on `coarse` ones (the same frames
/// and tags, so the same tag indices): each fine keyframe is the solved coarse keyframe at
/// or before it (same segment) moved by the odometry between the two; tags as solved.
fn on_finer_keyframes(
    coarse: &KeyframeSet,
    fine: &KeyframeSet,
    init: &Initial,
    solved: &Solved,
    cameras: &[MapCamera],
    sizes: &[f64],
) -> Initial {
    let mut body: Vec<Option<Se3>> = vec![None; coarse.keyframes.len()];
    for &(k, p) in &solved.poses {
        if let Some(b) = body.get_mut(k) {
            *b = Some(p);
        }
    }
    let mut c = 0usize;
    let mut last: Option<(usize, Se3)> = None;
    let map_from_body = fine
        .keyframes
        .iter()
        .map(|kf| {
            while let Some(ck) = coarse.keyframes.get(c) {
                if ck.stamp > kf.stamp {
                    break;
                }
                if let Some(Some(b)) = body.get(c) {
                    last = Some((c, *b));
                }
                c += 1;
            }
            let (ci, b) = last?;
            let ck = coarse.keyframes.get(ci)?;
            (ck.segment == kf.segment)
                .then(|| b * (ck.odom_from_body.inverse() * kf.odom_from_body))
        })
        .collect();
    let candidates = fine
        .observations
        .iter()
        .map(|o| {
            let cam = cameras.get(o.camera)?;
            crate::single_tag::tag_pose_candidates(&cam.model, &o.corners, *sizes.get(o.tag)?)
        })
        .collect();
    let map_from_tag = init
        .map_from_tag
        .iter()
        .enumerate()
        .map(|(t, i)| solved.tags.get(t).copied().flatten().or(*i))
        .collect();
    Initial {
        map_from_body,
        map_from_tag,
        candidates,
        plane: init.plane,
        origin: init.origin,
        ambiguous_start: init.ambiguous_start,
    }
}

/// Views of a tag whose candidates are tried as its pose in [`recheck_branches`] (spread
/// over the run): enough to meet both branches, few enough to stay linear in the views.
const RECHECK_VIEWS: usize = 16;
/// Views a candidate pose is scored over in [`recheck_branches`] (spread over the run):
/// a wrong branch is off by many pixels in most views, so a sample tells it.
const RECHECK_SCORE_VIEWS: usize = 64;
/// A candidate must score below this fraction of the tag's solved pose to be tried.
const RECHECK_GAIN: f64 = 0.9;

/// After a solve: for each free tag, the candidate poses of some of its views (both
/// ambiguity branches, placed by the solved keyframes), scored by the capped squared
/// reprojection error over all its views. `Some(initial)` (solved keyframes, tags moved to
/// their better candidates) when some tag has a candidate clearly better than its pose.
fn recheck_branches(
    cameras: &[MapCamera],
    set: &KeyframeSet,
    init: &Initial,
    solved: &Solved,
    sizes: &[f64],
) -> Option<Initial> {
    const CAP_PX: f64 = 20.0;
    let mut body: Vec<Option<Se3>> = vec![None; set.keyframes.len()];
    for &(k, p) in &solved.poses {
        if let Some(b) = body.get_mut(k) {
            *b = Some(p);
        }
    }
    let mut views_of: Vec<Vec<usize>> = vec![Vec::new(); set.tags.len()];
    for (i, o) in set.observations.iter().enumerate() {
        let usable = body.get(o.keyframe).is_some_and(|b| b.is_some())
            && init.candidates.get(i).is_some_and(|c| c.is_some());
        if usable {
            if let Some(v) = views_of.get_mut(o.tag) {
                v.push(i);
            }
        }
    }
    let score = |views: &[usize], map_from_tag: &Se3, bound: f64| -> f64 {
        let mut sum = 0.0;
        for &i in views {
            if sum >= bound {
                break;
            }
            let Some(o) = set.observations.get(i) else {
                continue;
            };
            let (Some(Some(b)), Some(cam), Some(size)) = (
                body.get(o.keyframe),
                cameras.get(o.camera),
                sizes.get(o.tag),
            ) else {
                continue;
            };
            let camera_from_tag = (*b * o.key_from_camera).inverse() * *map_from_tag;
            let r = reprojection_rms(&cam.model, &camera_from_tag, &o.corners, *size)
                .unwrap_or(CAP_PX)
                .min(CAP_PX);
            sum += r * r;
        }
        sum
    };
    // every tag restarts from its solved pose (the initial one where it was not solved)
    let mut tags: Vec<Option<Se3>> = init
        .map_from_tag
        .iter()
        .enumerate()
        .map(|(t, i)| solved.tags.get(t).copied().flatten().or(*i))
        .collect();
    let mut changed = false;
    for (t, views) in views_of.iter().enumerate() {
        let free = !solved.fixed.get(t).copied().unwrap_or(true);
        let Some(Some(current)) = solved.tags.get(t) else {
            continue;
        };
        if !free || views.is_empty() {
            continue;
        }
        // scored over views spread over the run (all of them up to RECHECK_SCORE_VIEWS)
        let scored: Vec<usize> = views
            .iter()
            .step_by(views.len().div_ceil(RECHECK_SCORE_VIEWS).max(1))
            .copied()
            .collect();
        let current_score = score(&scored, current, f64::INFINITY);
        let step = (views.len() / RECHECK_VIEWS).max(1);
        let mut best: Option<(f64, Se3)> = None;
        for &i in views.iter().step_by(step) {
            let (Some(o), Some(Some(pair))) = (set.observations.get(i), init.candidates.get(i))
            else {
                continue;
            };
            let Some(Some(b)) = body.get(o.keyframe) else {
                continue;
            };
            for camera_from_tag in pair {
                let candidate = *b * o.key_from_camera * *camera_from_tag;
                let bound = best.map_or(RECHECK_GAIN * current_score, |(s, _)| {
                    s.min(RECHECK_GAIN * current_score)
                });
                let sc = score(&scored, &candidate, bound);
                if best.is_none_or(|(s, _)| sc < s) {
                    best = Some((sc, candidate));
                }
            }
        }
        if let Some((sc, candidate)) = best {
            if sc < RECHECK_GAIN * current_score {
                if let Some(slot) = tags.get_mut(t) {
                    *slot = Some(candidate);
                    changed = true;
                }
            }
        }
    }
    if !changed {
        return None;
    }
    let mut from = resume(init, solved, set.keyframes.len());
    from.map_from_tag = tags;
    Some(from)
}

/// A solve's result as the start of another: solved keyframes and tags, the initial ones
/// where the solve had none.
fn resume(init: &Initial, solved: &Solved, keyframes: usize) -> Initial {
    let mut map_from_body = init.map_from_body.clone();
    map_from_body.resize(keyframes, None);
    for &(k, p) in &solved.poses {
        if let Some(slot) = map_from_body.get_mut(k) {
            *slot = Some(p);
        }
    }
    let map_from_tag = init
        .map_from_tag
        .iter()
        .enumerate()
        .map(|(t, i)| solved.tags.get(t).copied().flatten().or(*i))
        .collect();
    Initial {
        map_from_body,
        map_from_tag,
        candidates: init.candidates.clone(),
        plane: init.plane,
        origin: init.origin,
        ambiguous_start: init.ambiguous_start,
    }
}

/// Each tag's size: the observations', else the anchor's (or the prior map's), else the
/// default.
fn tag_sizes(
    observations: &[TagObservation],
    anchor: Option<&TagMap>,
    prior: Option<&TagMap>,
    config: &MapperConfig,
) -> Result<HashMap<(TagFamilyKind, u32), f64>, MapError> {
    let mut sizes: HashMap<(TagFamilyKind, u32), f64> = HashMap::new();
    for t in prior.iter().chain(anchor.iter()).flat_map(|m| m.tags()) {
        sizes.insert((t.family, t.id), t.size);
    }
    let given: HashMap<(TagFamilyKind, u32), f64> = sizes.clone();
    let mut from_obs: HashMap<(TagFamilyKind, u32), f64> = HashMap::new();
    for o in observations {
        let key = (o.family, o.id);
        if let Some(s) = o.size {
            let first = *from_obs.entry(key).or_insert(s);
            let anchor_size = given.get(&key).copied().unwrap_or(s);
            for other in [first, anchor_size] {
                if (other - s).abs() > 1e-9 * s.max(other) {
                    return Err(MapError::ConflictingTagSize {
                        family: o.family,
                        id: o.id,
                        first: other,
                        second: s,
                    });
                }
            }
            sizes.insert(key, s);
        } else if let std::collections::hash_map::Entry::Vacant(e) = sizes.entry(key) {
            let s = config.default_tag_size.ok_or(MapError::MissingTagSize {
                family: o.family,
                id: o.id,
            })?;
            e.insert(s);
        }
    }
    Ok(sizes)
}

/// One solve's result.
struct Solved<'a> {
    /// The solved problem (for the covariances, taken once at the end).
    problem: Problem<'a>,
    tags: Vec<Option<Se3>>,
    /// Keyframe index and its solved pose.
    poses: Vec<(usize, Se3)>,
    stats: crate::solver::SolveStats,
    /// Per tag: views in the solve, RMS (px).
    tag_views: Vec<usize>,
    tag_rms: Vec<Option<f64>>,
    rms_px: f64,
    views: usize,
    fixed: Vec<bool>,
    origin_tag: Option<usize>,
}

#[allow(clippy::too_many_arguments)]
fn solve_once<'a>(
    cameras: &'a [MapCamera],
    set: &KeyframeSet,
    init: &Initial,
    sizes: &[f64],
    known: &[Option<Se3>],
    excluded: &[bool],
    priors: &[Option<(Se3, Vector6<f64>)>],
    config: &MapperConfig,
    cost_tolerance: f64,
) -> Result<Solved<'a>, MapError> {
    let placed = |t: usize| {
        init.map_from_tag.get(t).is_some_and(|p| p.is_some())
            && !excluded.get(t).copied().unwrap_or(true)
    };
    // keyframes of placed segments that keep at least one usable view, and views
    let mut pose_of_kf: Vec<Option<usize>> = vec![None; set.keyframes.len()];
    let mut has_view = vec![false; set.keyframes.len()];
    for (i, o) in set.observations.iter().enumerate() {
        if placed(o.tag) && init.candidates.get(i).is_some_and(|c| c.is_some()) {
            if let Some(h) = has_view.get_mut(o.keyframe) {
                *h = true;
            }
        }
    }
    let mut poses = Vec::new();
    let mut stamps = Vec::new();
    for (k, slot) in pose_of_kf.iter_mut().enumerate() {
        let Some(Some(b)) = init.map_from_body.get(k) else {
            continue;
        };
        if !has_view.get(k).copied().unwrap_or(false) {
            continue;
        }
        *slot = Some(poses.len());
        poses.push(*b);
        stamps.push(k);
    }
    let mut views = Vec::new();
    for (i, o) in set.observations.iter().enumerate() {
        let Some(Some(pose)) = pose_of_kf.get(o.keyframe) else {
            continue;
        };
        if placed(o.tag) && init.candidates.get(i).is_some_and(|c| c.is_some()) {
            views.push(ViewFactor {
                pose: *pose,
                tag: o.tag,
                camera: o.camera,
                key_from_camera: o.key_from_camera,
                corners: o.corners,
            });
        }
    }
    let mut odometry = Vec::new();
    for i in 0..poses.len().saturating_sub(1) {
        let (Some(&ka), Some(&kb)) = (stamps.get(i), stamps.get(i + 1)) else {
            continue;
        };
        let (Some(a), Some(b)) = (set.keyframes.get(ka), set.keyframes.get(kb)) else {
            continue;
        };
        if a.segment == b.segment {
            let z = a.odom_from_body.inverse() * b.odom_from_body;
            odometry.push(OdometryFactor {
                i,
                z,
                up: a
                    .odom_from_body
                    .rotation
                    .inverse()
                    .rotate(&nalgebra::Vector3::z()),
                w: odometry_weights(&z, config),
            });
        }
    }
    let origin_tag = init.origin;
    let fixed: Vec<bool> = (0..set.tags.len())
        .map(|t| known.get(t).is_some_and(|k| k.is_some()) || Some(t) == origin_tag)
        .collect();
    let mut next = 0;
    let free: Vec<Option<usize>> = (0..set.tags.len())
        .map(|t| {
            (placed(t) && !fixed[t]).then(|| {
                next += 1;
                next - 1
            })
        })
        .collect();
    let tags: Vec<Se3> = init
        .map_from_tag
        .iter()
        .map(|t| t.unwrap_or_else(Se3::identity))
        .collect();
    let calibration_sigma = Vector6::new(
        DEFAULT_CALIBRATION_SCALE_SIGMA,
        DEFAULT_CALIBRATION_YAW_PER_M_SIGMA,
        DEFAULT_CALIBRATION_YAW_PER_RAD_SIGMA,
        1.0,
        1.0,
        1.0,
    );
    let mut problem = Problem {
        calibration: (config.odometry_calibration && !odometry.is_empty())
            .then(|| (Vector6::zeros(), calibration_sigma.map(|s| 1.0 / s))),
        tag_priors: (0..set.tags.len())
            .map(|t| {
                let free = free.get(t).copied().flatten().is_some();
                priors.get(t).copied().flatten().filter(|_| free)
            })
            .collect(),
        cameras,
        poses,
        tags,
        sizes: sizes.to_vec(),
        free: free.clone(),
        views,
        odometry,
        planar: if config.planar {
            init.plane.map(|p| (p.inverse(), config.planar_sigma))
        } else {
            None
        },
        pixel_sigma: config.pixel_sigma,
        huber_k: config.huber_k,
    };
    let stats = problem.solve(config.max_iterations, cost_tolerance)?;
    let placed: Vec<bool> = (0..set.tags.len()).map(placed).collect();
    Ok(summarize(
        problem, stats, stamps, placed, fixed, origin_tag, sizes,
    ))
}

/// A solve continued to the tight tolerance (after a coarse one); its iterations add up.
fn refine<'a>(
    solved: Solved<'a>,
    config: &MapperConfig,
    sizes: &[f64],
) -> Result<Solved<'a>, MapError> {
    refine_to(solved, config, sizes, crate::solver::COST_TOLERANCE)
}

/// A solve continued to `cost_tolerance`; its iterations add up.
fn refine_to<'a>(
    mut solved: Solved<'a>,
    config: &MapperConfig,
    sizes: &[f64],
    cost_tolerance: f64,
) -> Result<Solved<'a>, MapError> {
    let before = solved.stats;
    let more = solved
        .problem
        .solve(config.max_iterations, cost_tolerance)?;
    let stats = crate::solver::SolveStats {
        iterations: before.iterations + more.iterations,
        initial_cost: before.initial_cost,
        final_cost: more.final_cost,
    };
    let stamps = solved.poses.iter().map(|&(k, _)| k).collect();
    let placed = solved.tags.iter().map(|t| t.is_some()).collect();
    Ok(summarize(
        solved.problem,
        stats,
        stamps,
        placed,
        solved.fixed,
        solved.origin_tag,
        sizes,
    ))
}

/// Per-tag statistics of a solved problem.
fn summarize<'a>(
    problem: Problem<'a>,
    stats: crate::solver::SolveStats,
    stamps: Vec<usize>,
    placed: Vec<bool>,
    fixed: Vec<bool>,
    origin_tag: Option<usize>,
    sizes: &[f64],
) -> Solved<'a> {
    let cameras = problem.cameras;
    let n = placed.len();
    let mut sq = vec![0.0; n];
    let mut count = vec![0usize; n];
    let mut total = 0.0;
    let mut corners = 0usize;
    for v in &problem.views {
        let (Some(b), Some(t), Some(cam), Some(size)) = (
            problem.poses.get(v.pose),
            problem.tags.get(v.tag),
            cameras.get(v.camera),
            sizes.get(v.tag),
        ) else {
            continue;
        };
        for (p, z) in tag_corners(*size).iter().zip(&v.corners) {
            if let Some(e) = corner_error(&cam.model, b, t, &v.key_from_camera, p, z) {
                if let Some(s) = sq.get_mut(v.tag) {
                    *s += e.norm_squared();
                }
                total += e.norm_squared();
                corners += 1;
            }
        }
        if let Some(c) = count.get_mut(v.tag) {
            *c += 1;
        }
    }
    let tag_rms = (0..n)
        .map(|t| (count[t] > 0).then(|| (sq[t] / (4.0 * count[t] as f64)).sqrt()))
        .collect();
    let tags_out = (0..n)
        .map(|t| {
            placed
                .get(t)
                .copied()
                .unwrap_or(false)
                .then(|| problem.tags.get(t).copied())
                .flatten()
        })
        .collect();
    let poses_out = stamps
        .iter()
        .zip(&problem.poses)
        .map(|(&k, p)| (k, *p))
        .collect();
    Solved {
        tags: tags_out,
        poses: poses_out,
        stats,
        tag_views: count,
        tag_rms,
        rms_px: if corners > 0 {
            (total / corners as f64).sqrt()
        } else {
            0.0
        },
        views: problem.views.len(),
        fixed,
        origin_tag,
        problem,
    }
}

/// Each tag's marginal covariance in the map frame (`None`: held fixed or not placed).
fn tag_covariances(solved: &Solved) -> Result<Vec<Option<Matrix6<f64>>>, MapError> {
    let problem = &solved.problem;
    let cov = problem.tag_covariances()?;
    let free = &problem.free;
    let n = free.len();
    Ok((0..n)
        .map(|t| {
            let rot = problem.tags.get(t)?.rotation.matrix();
            let c = cov.get(free.get(t).copied().flatten()?)?;
            // right perturbation (tag frame) to the map frame: blockdiag(R, R)
            let mut j = Matrix6::zeros();
            j.fixed_view_mut::<3, 3>(0, 0).copy_from(&rot);
            j.fixed_view_mut::<3, 3>(3, 3).copy_from(&rot);
            Some(j * c * j.transpose())
        })
        .collect())
}

#[allow(clippy::too_many_arguments)]
fn finish(
    set: &KeyframeSet,
    sizes: &[f64],
    solved: Solved,
    mut seconds: StageSeconds,
    rejected: Vec<RejectedTag>,
    warnings: Vec<String>,
    iterations: usize,
    initial_cost: f64,
) -> Result<MapResult, MapError> {
    let before = std::time::Instant::now();
    let covariances = tag_covariances(&solved)?;
    let mut mapped = Vec::new();
    let mut stats = Vec::new();
    for (t, &(family, id)) in set.tags.iter().enumerate() {
        let Some(Some(pose)) = solved.tags.get(t) else {
            continue;
        };
        let size = sizes.get(t).copied().unwrap_or(f64::NAN);
        let covariance = covariances
            .get(t)
            .copied()
            .flatten()
            .unwrap_or_else(Matrix6::zeros);
        let pos: Matrix3<f64> = covariance.fixed_view::<3, 3>(0, 0).into_owned();
        let position_sigma = (pos.trace().max(0.0) / 3.0).sqrt();
        let fixed = solved.fixed.get(t).copied().unwrap_or(false);
        mapped.push(MappedTag {
            family,
            id,
            size,
            map_from_tag: *pose,
            position_sigma: (!fixed).then_some(position_sigma),
        });
        stats.push(TagStats {
            family,
            id,
            size,
            views: solved.tag_views.get(t).copied().unwrap_or(0),
            rms_px: solved.tag_rms.get(t).copied().flatten().unwrap_or(0.0),
            fixed,
            position_sigma,
            covariance,
        });
    }
    let map = TagMap::new(mapped)?;
    let trajectory = Trajectory::new(
        solved
            .poses
            .iter()
            .filter_map(|&(k, p)| set.keyframes.get(k).map(|kf| Stamped::new(kf.stamp, p)))
            .collect(),
    );
    Ok(MapResult {
        map,
        trajectory,
        report: MapReport {
            frames: set.frames,
            frames_dropped: set.frames_dropped,
            keyframes: solved.poses.len(),
            views: solved.views,
            segments: set.segments,
            iterations,
            initial_cost,
            final_cost: solved.stats.final_cost,
            rms_px: solved.rms_px,
            tags: stats,
            rejected,
            warnings,
            odometry_calibration: solved.problem.calibration.map(|(c, _)| [c[0], c[1], c[2]]),
            stage_seconds: {
                seconds.covariances = before.elapsed().as_secs_f64();
                seconds
            },
        },
    })
}
