//! The tag map refined while localizing: a [`MapRefiner`] collects a run's tag
//! observations and odometry as they come and, now and then, re-solves the map with
//! [`build_map_with_prior`], the given (surveyed) map as the prior.
//!
//! ## The solve
//! Each refinement is the mapper's global solve (keyframe body poses and tag poses, corner
//! reprojection factors, odometry between-factors; by default without the planar
//! constraint, see [`RefinerConfig::default`]) over every observation so far, each prior
//! tag `k` held to its surveyed pose by
//!
//! ```text
//! r_k = diag(1/sigma_p, 1/sigma_p, 1/sigma_p, 1/sigma_r, 1/sigma_r, 1/sigma_r) log(prior_k^-1 T_k)
//! ```
//!
//! (`sigma_p` the tag's `position_sigma`, else [`RefinerConfig::prior_position_sigma`];
//! `sigma_r` [`RefinerConfig::prior_angle_sigma`]). The map frame is the prior's: no tag
//! is fixed, the priors hold the map in place. Only data up to the refinement's stamp is
//! used (no look-ahead).
//!
//! ## When
//! A refinement runs at the first frame at least [`RefinerConfig::interval_s`] after the
//! previous one, and only once the data (seconds since the first observation) has grown
//! by [`RefinerConfig::growth`] since then: each solve is linear in the keyframes, so the
//! solves' total over a run of length `T` is `O(T)` (a geometric series), not `O(T^2)`.
//!
//! ## Moved tags
//! A tag seen in at least [`RefinerConfig::min_views`] views is flagged as moved when
//! its refined pose is further from its prior than [`RefinerConfig::moved_sigmas`] of
//! the prior's sigmas: `|t_refined - t_prior| > k sigma_p` (position) or
//! `|log(R_prior^T R_refined)_z| > k sigma_r` (turned on the wall, about its normal). The
//! tilt out of the wall is left out of the test: seen by a robot's camera at one height,
//! it is the least observed part of a tag's pose, and a calibration error turns it by
//! degrees (measured: 4-9 degrees under home-made). With the views far outweighing
//! the prior, a moved tag's refined pose is where its views put it, so the test compares
//! that with the survey. A flagged tag's prior is let go (position sigma
//! [`FREED_POSITION_SIGMA`]) and the solve runs again (at most three solves), so
//! that a moved tag pulls neither the keyframes nor its neighbours; it stays free while it
//! is flagged, at the next refinements too. A tag the mapper rejects (its views disagree
//! with each other: moved during the run) is flagged too and keeps its prior pose.
//!
//! ## The smoother's pose
//! The solve's last keyframe pose ([`Refinement::map_from_body`]) is the best estimate of
//! where the robot was at that frame, from every view and the odometry; a caller may start
//! a filter from it ([`MapRefiner::odom_from_body_at`] carries it to now).

use crate::mapper::build_map_with_prior;
use crate::{MapCamera, MapError, MapperConfig, TagObservation};
use serde::Serialize;
use tagnav_core::{MappedTag, Se3, Stamped, TagFamilyKind, TagMap, Trajectory};

/// Seconds between refinements (of data, at least): a solve every 10 s costs a few per
/// cent of the run (ARCHITECTURE.md has the figure) and follows the map within a lap.
pub const DEFAULT_REFINE_INTERVAL_S: f64 = 10.0;
/// Growth of the data (fraction) between refinements: keeps the solves' total linear in
/// the run's length.
pub const DEFAULT_REFINE_GROWTH: f64 = 0.25;
/// Prior position sigma (m) of tags whose map gives none: a tape-measure survey.
pub const DEFAULT_REFINE_POSITION_SIGMA: f64 = crate::config::DEFAULT_PRIOR_POSITION_SIGMA;
/// Prior orientation sigma (rad, 3 degrees): a tag stuck by eye.
pub const DEFAULT_REFINE_ANGLE_SIGMA: f64 = crate::config::DEFAULT_PRIOR_ANGLE_SIGMA;
/// A tag further than this many prior sigmas from its survey is flagged as moved (3: about
/// one false flag in 400 tags of a 3-D Gaussian survey at the assumed sigma).
pub const DEFAULT_MOVED_SIGMAS: f64 = 3.0;
/// Views a tag needs before it may be flagged (a few far views cannot outweigh a survey).
pub const DEFAULT_MIN_VIEWS: usize = 10;
/// Keyframe spacing (m) of the refinement's solve: 5 cm, the mapper's coarse spacing; every
/// frame a keyframe would cost several times more for millimetres.
pub const DEFAULT_REFINE_KEYFRAME_DISTANCE: f64 = 0.05;
/// Keyframe spacing (rad, 5 degrees) of the refinement's solve.
pub const DEFAULT_REFINE_KEYFRAME_ANGLE: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Corner noise (px) of the refinement's solve: a robot's calibration is never exact, and
/// its intrinsics and mount errors leave 3-4 px RMS of residual no map can absorb (the
/// home-made profile's draw); weighting the corners at the 1 px of a sharp detection would
/// over-trust them against the odometry and the survey.
pub const DEFAULT_REFINE_PIXEL_SIGMA: f64 = 3.0;
/// Views of a tag reprojecting worse than this (px RMS) disagree (moved during the run):
/// above the residual a calibration error leaves (see [`DEFAULT_REFINE_PIXEL_SIGMA`]).
pub const DEFAULT_REFINE_MAX_TAG_RMS_PX: f64 = 10.0;

/// Prior position sigma (m) of a tag flagged as moved: its survey no longer holds it.
pub const FREED_POSITION_SIGMA: f64 = 10.0;
/// Solves of one refinement at most: the first, and again for each round of newly
/// flagged tags.
const MAX_PASSES: usize = 3;

/// Settings of a [`MapRefiner`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RefinerConfig {
    /// Least seconds between two refinements.
    pub interval_s: f64,
    /// Least growth of the data (fraction of the seconds observed at the last refinement).
    pub growth: f64,
    /// Prior position sigma (m) of map tags without a `position_sigma`.
    pub prior_position_sigma: f64,
    /// Prior orientation sigma (rad) of every map tag.
    pub prior_angle_sigma: f64,
    /// Moved-tag threshold in prior sigmas.
    pub moved_sigmas: f64,
    /// Views a tag needs to be flagged as moved.
    pub min_views: usize,
    /// The mapper's settings (its `prior_*_sigma` are replaced by the two above).
    pub mapper: MapperConfig,
}

impl Default for RefinerConfig {
    fn default() -> Self {
        Self {
            interval_s: DEFAULT_REFINE_INTERVAL_S,
            growth: DEFAULT_REFINE_GROWTH,
            prior_position_sigma: DEFAULT_REFINE_POSITION_SIGMA,
            prior_angle_sigma: DEFAULT_REFINE_ANGLE_SIGMA,
            moved_sigmas: DEFAULT_MOVED_SIGMAS,
            min_views: DEFAULT_MIN_VIEWS,
            mapper: MapperConfig {
                // The body's tilt and height free (held by the odometry between-factors):
                // a camera tilted on its mount, or by an uneven floor, then tilts the
                // keyframes instead of turning the tags (measured: planar, home-made, the
                // refined tags 3.5-3.9 cm off, worse than the survey's 2.8; free, 1.0).
                planar: false,
                pixel_sigma: DEFAULT_REFINE_PIXEL_SIGMA,
                max_tag_rms_px: DEFAULT_REFINE_MAX_TAG_RMS_PX,
                keyframe_distance: DEFAULT_REFINE_KEYFRAME_DISTANCE,
                keyframe_angle: DEFAULT_REFINE_KEYFRAME_ANGLE,
                ..MapperConfig::default()
            },
        }
    }
}

impl RefinerConfig {
    /// Checks every value's range (and the mapper's).
    pub fn validate(&self) -> Result<(), MapError> {
        let positive = [
            ("interval_s", self.interval_s),
            ("prior_position_sigma", self.prior_position_sigma),
            ("prior_angle_sigma", self.prior_angle_sigma),
            ("moved_sigmas", self.moved_sigmas),
        ];
        crate::config::check_positive(&positive)?;
        if !(self.growth.is_finite() && self.growth >= 0.0) {
            return Err(MapError::InvalidConfig {
                name: "growth",
                value: self.growth,
                reason: "must be non-negative and finite",
            });
        }
        self.mapper_config().validate()
    }

    /// The mapper's settings with this config's prior sigmas.
    fn mapper_config(&self) -> MapperConfig {
        MapperConfig {
            prior_position_sigma: self.prior_position_sigma,
            prior_angle_sigma: self.prior_angle_sigma,
            ..self.mapper
        }
    }
}

/// One tag after a refinement, against its prior.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TagRefinement {
    /// Family.
    #[serde(serialize_with = "serialize_family")]
    pub family: TagFamilyKind,
    /// Id.
    pub id: u32,
    /// Views of the tag in the solve (0: rejected or never seen).
    pub views: usize,
    /// Distance of the refined position from the prior's (m).
    pub position_change_m: f64,
    /// Angle the refined tag is turned against the prior about its normal (rad).
    pub angle_change_rad: f64,
    /// Flagged as moved (see the module docs).
    pub moved: bool,
    /// The mapper rejected the tag: its views disagree with each other.
    pub rejected: bool,
}

fn serialize_family<S: serde::Serializer>(f: &TagFamilyKind, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(f)
}

/// The result of one refinement.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    /// Stamp of the last observation it used (s).
    pub stamp: f64,
    /// The map to localize on: each prior tag at its refined pose (with the solve's
    /// marginal `position_sigma`) where the solve placed it, else at its prior pose.
    pub map: TagMap,
    /// Per prior tag seen so far, in the prior map's order.
    pub tags: Vec<TagRefinement>,
    /// The body's pose `map_from_body` at the solve's last keyframe (the smoother's
    /// latest pose), if it has one.
    pub map_from_body: Option<Stamped<Se3>>,
    /// Wall time of the solve (s).
    pub seconds: f64,
}

impl Refinement {
    /// The tags flagged as moved.
    pub fn moved(&self) -> impl Iterator<Item = &TagRefinement> + '_ {
        self.tags.iter().filter(|t| t.moved)
    }
}

/// Collects a run's observations and odometry and refines its map from them.
#[derive(Debug, Clone)]
pub struct MapRefiner {
    config: RefinerConfig,
    mapper: MapperConfig,
    cameras: Vec<MapCamera>,
    prior: TagMap,
    observations: Vec<TagObservation>,
    odometry: Vec<Stamped<Se3>>,
    last: Option<(f64, f64)>,
    /// Tags the last refinement flagged as moved (not rejected): freed from their priors.
    flagged: Vec<(TagFamilyKind, u32)>,
}

impl MapRefiner {
    /// A refiner of `prior` for one camera (`body_from_camera` its mount on the base).
    pub fn new(
        config: RefinerConfig,
        camera: MapCamera,
        prior: TagMap,
    ) -> Result<MapRefiner, MapError> {
        config.validate()?;
        camera.model.validate()?;
        Ok(MapRefiner {
            mapper: config.mapper_config(),
            config,
            cameras: vec![camera],
            prior,
            observations: Vec::new(),
            odometry: Vec::new(),
            last: None,
            flagged: Vec::new(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &RefinerConfig {
        &self.config
    }

    /// The prior map.
    pub fn prior(&self) -> &TagMap {
        &self.prior
    }

    /// Observations kept so far.
    pub fn observation_count(&self) -> usize {
        self.observations.len()
    }

    /// One odometry pose `odom_from_body` at `stamp`; poses not after the last one, or not
    /// finite, are skipped (the mapper needs them strictly in time order).
    pub fn add_odometry(&mut self, stamp: f64, odom_from_body: Se3) {
        let finite = stamp.is_finite()
            && odom_from_body.translation.iter().all(|v| v.is_finite())
            && odom_from_body
                .rotation
                .quaternion
                .coords
                .iter()
                .all(|v| v.is_finite());
        if finite && self.odometry.last().is_none_or(|l| stamp > l.stamp) {
            self.odometry.push(Stamped::new(stamp, odom_from_body));
        }
    }

    /// One frame's detections (family, id, raw corners) at `stamp`. Tags not in the prior
    /// map are left out (the map refined is the given one; a false tag is not mapped), and
    /// so are non-finite corners. A late frame is put in its stamp's place.
    pub fn add_frame<'a>(
        &mut self,
        stamp: f64,
        detections: impl IntoIterator<Item = &'a tagnav_core::Detection>,
    ) {
        if !stamp.is_finite() {
            return;
        }
        let at = self.observations.partition_point(|o| o.stamp <= stamp);
        let new: Vec<TagObservation> = detections
            .into_iter()
            .filter(|d| self.prior.get(d.family, d.id).is_some())
            .filter(|d| d.corners.iter().all(|c| c.x.is_finite() && c.y.is_finite()))
            .map(|d| TagObservation::from_detection(stamp, 0, d))
            .collect();
        self.observations.splice(at..at, new);
    }

    /// The odometry's `odom_from_body` at `stamp`, interpolated; `None` outside it.
    pub fn odom_from_body_at(&self, stamp: f64) -> Option<Se3> {
        let i = self.odometry.partition_point(|p| p.stamp < stamp);
        let b = self.odometry.get(i)?;
        if b.stamp == stamp {
            return Some(b.value);
        }
        let a = self.odometry.get(i.checked_sub(1)?)?;
        let t = (stamp - a.stamp) / (b.stamp - a.stamp);
        Some(a.value.interpolate(&b.value, t))
    }

    /// The latest odometry pose `odom_from_body`, with its stamp.
    pub fn latest_odometry(&self) -> Option<Stamped<Se3>> {
        self.odometry.last().copied()
    }

    /// Seconds of data: from the first observation to the last.
    fn span(&self) -> f64 {
        match (self.observations.first(), self.observations.last()) {
            (Some(a), Some(b)) => b.stamp - a.stamp,
            _ => 0.0,
        }
    }

    /// Whether a refinement is due at `stamp` (see the module docs).
    pub fn due(&self, stamp: f64) -> bool {
        let span = self.span();
        match self.last {
            None => span >= self.config.interval_s,
            Some((at, span_then)) => {
                stamp - at >= self.config.interval_s
                    && span >= (1.0 + self.config.growth) * span_then
            }
        }
    }

    /// Refines the map on everything so far, stamped `stamp` (the next refinement is timed
    /// from it, failed or not).
    pub fn refine(&mut self, stamp: f64) -> Result<Refinement, MapError> {
        let started = std::time::Instant::now();
        self.last = Some((stamp, self.span()));
        let odometry = Trajectory::new(self.odometry.clone());
        // Tags flagged before start freed from their priors; a solve that flags more frees
        // them too and runs again (a moved tag's prior pulls the keyframes that see it, and
        // through them its neighbours).
        let mut freed = self.flagged.clone();
        let mut passes = 0;
        let (tags, merged, map_from_body) = loop {
            passes += 1;
            let prior = self.prior_freeing(&freed)?;
            let result = build_map_with_prior(
                &self.cameras,
                &self.observations,
                &odometry,
                None,
                Some(&prior),
                &self.mapper,
            )?;
            let (tags, merged) = self.against_prior(&result);
            let more: Vec<(TagFamilyKind, u32)> = tags
                .iter()
                .filter(|t| t.moved && !t.rejected && !freed.contains(&(t.family, t.id)))
                .map(|t| (t.family, t.id))
                .collect();
            if more.is_empty() || passes >= MAX_PASSES {
                break (tags, merged, result.trajectory.poses.last().copied());
            }
            freed.extend(more);
        };
        self.flagged = tags
            .iter()
            .filter(|t| t.moved && !t.rejected)
            .map(|t| (t.family, t.id))
            .collect();
        Ok(Refinement {
            stamp,
            map: TagMap::new(merged)?,
            tags,
            map_from_body,
            seconds: started.elapsed().as_secs_f64(),
        })
    }

    /// The prior map with the `freed` tags' positions let go ([`FREED_POSITION_SIGMA`]).
    fn prior_freeing(&self, freed: &[(TagFamilyKind, u32)]) -> Result<TagMap, MapError> {
        if freed.is_empty() {
            return Ok(self.prior.clone());
        }
        let tags = self
            .prior
            .tags()
            .iter()
            .map(|t| MappedTag {
                position_sigma: if freed.contains(&(t.family, t.id)) {
                    Some(FREED_POSITION_SIGMA)
                } else {
                    t.position_sigma
                },
                ..*t
            })
            .collect();
        Ok(TagMap::new(tags)?)
    }

    /// Each prior tag of a solve against its prior, and the merged map's tags.
    fn against_prior(&self, result: &crate::MapResult) -> (Vec<TagRefinement>, Vec<MappedTag>) {
        let mut tags = Vec::new();
        let mut merged = Vec::with_capacity(self.prior.len());
        for p in self.prior.tags() {
            let stats = result
                .report
                .tags
                .iter()
                .find(|s| s.family == p.family && s.id == p.id);
            let rejected = result
                .report
                .rejected
                .iter()
                .any(|r| r.family == p.family && r.id == p.id && r.views > 0);
            let refined = result.map.get(p.family, p.id).filter(|_| !rejected);
            match refined {
                Some(r) => {
                    let views = stats.map_or(0, |s| s.views);
                    let (dp, da) = change(&p.map_from_tag, &r.map_from_tag);
                    let sigma_p = p.position_sigma.unwrap_or(self.config.prior_position_sigma);
                    let k = self.config.moved_sigmas;
                    let moved = views >= self.config.min_views
                        && (dp > k * sigma_p || da > k * self.config.prior_angle_sigma);
                    tags.push(TagRefinement {
                        family: p.family,
                        id: p.id,
                        views,
                        position_change_m: dp,
                        angle_change_rad: da,
                        moved,
                        rejected: false,
                    });
                    merged.push(MappedTag {
                        map_from_tag: r.map_from_tag,
                        position_sigma: r.position_sigma,
                        ..*p
                    });
                }
                None => {
                    if rejected {
                        tags.push(TagRefinement {
                            family: p.family,
                            id: p.id,
                            views: 0,
                            position_change_m: 0.0,
                            angle_change_rad: 0.0,
                            moved: true,
                            rejected: true,
                        });
                    }
                    merged.push(*p);
                }
            }
        }
        (tags, merged)
    }
}

/// Position distance (m) of `b` from `a`, and the angle (rad) `b` is turned against `a`
/// about the tag's normal (its z: the turn on the wall).
fn change(a: &Se3, b: &Se3) -> (f64, f64) {
    let dp = (b.translation - a.translation).norm();
    let da = (a.rotation.inverse() * b.rotation).log().z.abs();
    (dp, da)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bad(config: RefinerConfig, name: &str) {
        match config.validate() {
            Err(MapError::InvalidConfig { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: expected InvalidConfig, got {other:?}"),
        }
    }

    #[test]
    fn default_config_is_valid() {
        assert_eq!(RefinerConfig::default().validate(), Ok(()));
    }

    #[test]
    fn bad_values_are_named() {
        let d = RefinerConfig::default();
        bad(
            RefinerConfig {
                interval_s: 0.0,
                ..d
            },
            "interval_s",
        );
        bad(
            RefinerConfig {
                interval_s: f64::NAN,
                ..d
            },
            "interval_s",
        );
        bad(RefinerConfig { growth: -0.1, ..d }, "growth");
        bad(
            RefinerConfig {
                prior_position_sigma: -1.0,
                ..d
            },
            "prior_position_sigma",
        );
        bad(
            RefinerConfig {
                prior_angle_sigma: f64::INFINITY,
                ..d
            },
            "prior_angle_sigma",
        );
        bad(
            RefinerConfig {
                moved_sigmas: 0.0,
                ..d
            },
            "moved_sigmas",
        );
        bad(
            RefinerConfig {
                mapper: MapperConfig {
                    pixel_sigma: 0.0,
                    ..d.mapper
                },
                ..d
            },
            "pixel_sigma",
        );
    }

    #[test]
    fn new_rejects_a_bad_config() {
        let camera = MapCamera {
            name: "cam0".into(),
            model: tagnav_core::CameraModel::d435_640x480(),
            body_from_camera: Se3::identity(),
        };
        let r = MapRefiner::new(
            RefinerConfig {
                growth: f64::NAN,
                ..RefinerConfig::default()
            },
            camera,
            TagMap::new(Vec::new()).unwrap(),
        );
        assert!(matches!(
            r,
            Err(MapError::InvalidConfig { name: "growth", .. })
        ));
    }

    #[test]
    fn due_waits_for_the_interval_and_the_growth() {
        let camera = MapCamera {
            name: "cam0".into(),
            model: tagnav_core::CameraModel::d435_640x480(),
            body_from_camera: Se3::identity(),
        };
        let mut r = MapRefiner::new(
            RefinerConfig::default(),
            camera,
            TagMap::new(Vec::new()).unwrap(),
        )
        .unwrap();
        r.observations.push(TagObservation {
            stamp: 0.0,
            camera: 0,
            family: TagFamilyKind::Tag36h11,
            id: 0,
            corners: [nalgebra::Point2::origin(); 4],
            size: None,
        });
        let at = |r: &mut MapRefiner, t: f64| {
            let mut o = r.observations[0];
            o.stamp = t;
            r.observations.push(o);
        };
        at(&mut r, 9.0);
        assert!(!r.due(9.0));
        at(&mut r, 10.0);
        assert!(r.due(10.0));
        r.last = Some((10.0, 10.0));
        at(&mut r, 12.4);
        assert!(!r.due(20.0), "interval not reached");
        at(&mut r, 20.0);
        assert!(r.due(20.0));
        r.last = Some((20.0, 40.0));
        assert!(!r.due(30.0), "data grew by less than a quarter");
    }
}
