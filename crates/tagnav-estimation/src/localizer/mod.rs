//! The robot's planar pose `map_from_base` from all tags one camera frame sees.
//!
//! Two methods behind one API ([`Localizer::localize`]):
//!
//! ## `Thesis` (the baseline)
//! The thesis's method (eq. 3.11-3.16 and the text of sec. 3.2.3) exactly: for every mapped
//! tag, the per-tag pose AprilTag 3 would give (the ambiguity solution of lower reprojection
//! error, [`crate::tag_pose`]) is turned into
//! `map_from_base = map_from_tag * (base_from_camera * camera_from_tag)^-1`;
//! the x and y of these poses are averaged and the yaw is the first tag's. The thesis gives
//! no uncertainty; the measurement carries a fixed covariance
//! `diag(THESIS_SIGMA_XY^2, THESIS_SIGMA_XY^2, THESIS_SIGMA_YAW^2)`.
//!
//! ## `Tagnav` (default)
//! One robust least-squares solve for the planar pose `(x, y, yaw)` over all corners of all
//! mapped tags, with the camera's height and tilt fixed by `base_from_camera`:
//!
//! ```text
//! p_c(x, y, yaw) = camera_from_base * Rz(-yaw) (P_map - (x, y, 0))
//! r_ij = pi(p_c) - z_ij                      (pixels, plumb_bob distortion)
//! minimise  sum_ij rho_huber(|r_ij| / sigma_px)
//! ```
//!
//! 1. Seeds: for every tag alone, the yaws of its two IPPE solutions (dropped to the plane
//!    through `map_from_tag * (base_from_camera * camera_from_tag)^-1`) each give, with the
//!    camera centre solved linearly for that yaw, a start for a single-tag planar LM; its
//!    local minima (best first, with covariances) are that tag's planar hypotheses. If none
//!    fits, a 24-step yaw grid supplies the start. The wrong IPPE branch tilts the camera,
//!    which the known mount forbids, so it usually lands in the right minimum.
//! 2. Consensus: every hypothesis is scored by how many tags have a hypothesis within the
//!    chi-square(3, 99.9 %) Mahalanobis gate of it, ties broken by the summed (capped)
//!    distances and its own residual. The best starts the joint solve from the
//!    information-weighted mean of the agreeing single-tag poses; if that rejects tags, up
//!    to three more hypotheses with other agreement sets are tried and the one using most
//!    tags (then lowest chi-square) wins.
//! 3. Joint solve: Levenberg-Marquardt with Huber weights (`k = huber_k * sigma_px` on each
//!    corner's residual norm) and the analytic Jacobian
//!    `d r / d(x, y, yaw) = d pi/d p_c * R_cb * [-(c, -s, 0), -(s, c, 0), (p_b.y, -p_b.x, 0)]`.
//!    Tags outside the solve are re-admitted when their innovation chi-square
//!    `r^T (sigma^2 I + J P J^T)^-1 r` (8 residuals, `P` the pose covariance) is below
//!    `tag_chi2_threshold` (default: chi-square 8 dof at 99.9 %); then, while the worst
//!    active tag's `chi2_k = sum_j |r_kj|^2 / sigma_px^2` exceeds it and more than one tag
//!    remains, that tag is rejected and the solve repeats.
//! 4. Covariance `(J^T W J)^-1` with `W = w_ij / sigma_px^2` at the optimum, plus, for tags
//!    with a surveyed `position_sigma`, the propagated map error
//!    `sum_k S_k sigma_k^2 S_k^T`, `S_k = (J^T W J)^-1 J_k^T W_k (d r_k / d t_k)`. A lone
//!    tag whose planar fit has a second minimum of similar residual (the ambiguity survives
//!    for a tag at camera height, where tilt does not break it) gets the moment-matched
//!    covariance of both minima, weighted by `exp(-chi2 / 2)`. A lone tag's covariance is
//!    also scaled up where the cost, probed at `yaw +- 2 sigma`, rises less than the
//!    quadratic model says, and gets the second-order radial term `3/4 d^2 sigma_yaw^4` of
//!    the arc of poses about the tag (see `banana_corrected`).
//!
//! Detections whose (family, id) is not in the map are counted in `unknown_tags` and
//! skipped; detections with non-finite corners or no per-tag pose are rejected.
//!
//! ## Corner noise
//! `pixel_sigma` scales every covariance and chi-square test of the Tagnav solve. A fixed
//! guess is wrong by a large factor either way (edge-refined corners of sharp rendered
//! frames are good to about 0.15 px, blurred ones far worse), so [`PixelNoise`] estimates it
//! from the solves' own residuals over the recent frames (the a-posteriori unit-weight
//! variance, pooled) and [`Localizer::set_pixel_sigma`] feeds it back; the pipeline does this
//! for the tagnav method.
//!
//! ## Corner weights
//! With `corner_weights`, each corner's residual is whitened by its corner-fit covariance
//! relative to the frame's median corner (`corner_weights.rs`: `r~ = S^(-1/2) r`, blind to a
//! common scale of the covariances; `pixel_sigma` scales the whitened residuals). Off by
//! default: on the large-arena tour it puts more of the near fixes within 5 cm, but it also
//! makes more lone tags at 4-4.5 m pick a wrong pose, and the tag-only position RMSE, which
//! those few decide, grows by a sixth (see `docs/performance.md`).
//!
//! ## Heading-aided fix
//! A lone tag seen head-on from afar leaves the planar yaw, and with it the position along
//! the arc about the tag, poorly fixed (1.5-4 degrees, half a metre at 3 m for the large
//! arena's 9 cm tags): the tags-only optimum then fits the corners better than the true
//! pose does. [`Localizer::localize_with_heading`] re-solves a fix with the filter's yaw as
//! a prior term (`heading.rs`); it is not a tags-only pose and is never fed back to the
//! filter whose heading it used.

mod corner_weights;
mod heading;
mod pixel_noise;
mod planar;
mod robust;
mod seeds;

pub use corner_weights::MAX_RELATIVE_SIGMA;
pub use pixel_noise::*;

use crate::tag_pose::{estimate_tag_pose, ippe_candidates};
use crate::{EstimationError, Result};
use nalgebra::{Matrix2, Matrix3, Point2, Point3, Vector3};
use tagnav_core::{
    Belief, CameraModel, Detection, LocalizationStatus, PoseMeasurement, RobotConfig, Se2, Se3,
    TagMap,
};

/// Default corner noise (px, per axis): AprilTag 3's edge-refined corners are good to about
/// half a pixel in sharp images; one pixel leaves room for mild blur and rolling shutter.
pub const DEFAULT_PIXEL_SIGMA: f64 = 1.0;
/// Default Huber threshold in units of `pixel_sigma`: 3 sigma on the 2D residual norm
/// down-weights about 1 % of Gaussian corners (near-full efficiency), bounds the rest.
pub const DEFAULT_HUBER_K: f64 = 3.0;
/// Default per-tag rejection threshold: the 99.9 % point of chi-square with 8 dof
/// (four corners x two axes), so one good tag in a thousand is wrongly rejected.
pub const DEFAULT_TAG_CHI2_THRESHOLD: f64 = 26.12;
/// Default iteration cap of the planar solve (it converges in 3-6).
pub const DEFAULT_MAX_ITERATIONS: usize = 20;
/// Yaw samples of the fallback single-tag seed search (15 degree steps: the basin of the
/// planar solve is far wider).
const SEED_YAW_GRID: usize = 24;
/// Gate for two tags' single-tag poses to agree: the 99.9 % point of chi-square with 3 dof.
const SEED_AGREEMENT_CHI2: f64 = 16.27;
/// Iteration cap of single-tag seed fits (they only seed the joint solve).
const SEED_MAX_ITERATIONS: usize = 8;
/// The planar solve stops at steps below this (m and rad: far below any noise).
const PLANAR_STEP_TOLERANCE: f64 = 1e-9;
/// ... or when a step lowers the robust cost by less than this fraction.
const PLANAR_COST_TOLERANCE: f64 = 1e-9;
/// Hypotheses (distinct agreement sets) tried when the first one rejects tags.
const MAX_HYPOTHESES: usize = 4;
/// Default prior of the camera's tilt (rad, 0.5 degree): floor slopes, suspension bounce
/// and a mount's bracket tilt the camera by tenths of a degree, which moves a tag by pixels.
pub const DEFAULT_TILT_SIGMA: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// Thesis baseline's fixed position standard deviation (m): the thesis's overall mean
/// absolute error in the small real arena, 5.34 cm (REFERENCE.md).
pub const THESIS_SIGMA_XY: f64 = 0.0534;
/// Thesis baseline's fixed yaw standard deviation (rad), about 5.7 degrees (the thesis
/// reports no yaw accuracy for the real robot; this is a round, generous figure).
pub const THESIS_SIGMA_YAW: f64 = 0.1;

/// How far the robot's own calibration may be off, as it shows in a fix: the mount's
/// position (and the map's survey), its yaw, and a range error proportional to distance
/// (the focal length's). These errors are systematic, but a filter that is told a fix is
/// good to a millimetre rejects every fix whose bias changes with the tags in view; added
/// to the measurement's covariance they keep the gate sane (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationDoubt {
    /// Position standard deviation (m).
    pub position_m: f64,
    /// Yaw standard deviation (rad).
    pub yaw_rad: f64,
    /// Range error per metre of distance to the nearest tag (fraction).
    pub range_fraction: f64,
}

/// Default calibration doubt: a mount measured to 5 mm and 0.5 degree, a focal length to
/// 0.5 % (a good factory or checkerboard calibration).
pub const DEFAULT_CALIBRATION_DOUBT: CalibrationDoubt = CalibrationDoubt {
    position_m: 0.005,
    yaw_rad: 0.5 * std::f64::consts::PI / 180.0,
    range_fraction: 0.005,
};

/// Which estimator [`Localizer::localize`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LocalizerMethod {
    /// The thesis's per-tag average (baseline).
    Thesis,
    /// tagnav's joint robust solve over all corners (default).
    #[default]
    Tagnav,
}

impl std::str::FromStr for LocalizerMethod {
    type Err = EstimationError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "thesis" => Ok(Self::Thesis),
            "tagnav" => Ok(Self::Tagnav),
            _ => Err(EstimationError::UnknownMethod {
                name: s.to_string(),
            }),
        }
    }
}

/// Settings of the [`Localizer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizerConfig {
    /// Estimator.
    pub method: LocalizerMethod,
    /// Standard deviation of detected corners along each image axis (px).
    pub pixel_sigma: f64,
    /// Huber threshold in units of `pixel_sigma` (Tagnav).
    pub huber_k: f64,
    /// Per-tag chi-square (8 residuals, in `pixel_sigma` units) above which a tag is
    /// rejected as inconsistent (Tagnav).
    pub tag_chi2_threshold: f64,
    /// Iteration cap of the planar Levenberg-Marquardt solve (Tagnav).
    pub max_iterations: usize,
    /// Fixed position standard deviation reported by the Thesis method (m).
    pub thesis_sigma_xy: f64,
    /// Fixed yaw standard deviation reported by the Thesis method (rad).
    pub thesis_sigma_yaw: f64,
    /// Prior standard deviation of the camera's tilt (pitch and roll, rad) about the
    /// mount's nominal one, estimated in the planar solve (Tagnav; see `planar`); `None`
    /// holds the camera's tilt at the mount's.
    pub tilt_sigma: Option<f64>,
    /// What the calibration's errors add to each fix's covariance (Tagnav); `None`: the
    /// fix's covariance is its corners' alone.
    pub calibration_doubt: Option<CalibrationDoubt>,
    /// Weight each corner by its fit covariance (`Detection::corner_covariance`) relative
    /// to the frame's other corners (Tagnav; module docs, "Corner weights"); `false` (the
    /// default, see there): every corner alike.
    pub corner_weights: bool,
}

impl Default for LocalizerConfig {
    fn default() -> Self {
        Self {
            method: LocalizerMethod::Tagnav,
            pixel_sigma: DEFAULT_PIXEL_SIGMA,
            huber_k: DEFAULT_HUBER_K,
            tag_chi2_threshold: DEFAULT_TAG_CHI2_THRESHOLD,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            thesis_sigma_xy: THESIS_SIGMA_XY,
            thesis_sigma_yaw: THESIS_SIGMA_YAW,
            tilt_sigma: Some(DEFAULT_TILT_SIGMA),
            calibration_doubt: None,
            corner_weights: false,
        }
    }
}

impl LocalizerConfig {
    /// The thesis baseline with default noise figures.
    pub fn thesis() -> Self {
        Self {
            method: LocalizerMethod::Thesis,
            ..Self::default()
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(EstimationError::InvalidConfig {
                    name,
                    value: v,
                    reason: "must be positive and finite",
                })
            }
        };
        positive("pixel_sigma", self.pixel_sigma)?;
        positive("huber_k", self.huber_k)?;
        positive("tag_chi2_threshold", self.tag_chi2_threshold)?;
        positive("thesis_sigma_xy", self.thesis_sigma_xy)?;
        positive("thesis_sigma_yaw", self.thesis_sigma_yaw)?;
        if let Some(t) = self.tilt_sigma {
            positive("tilt_sigma", t)?;
        }
        if self.max_iterations == 0 {
            return Err(EstimationError::InvalidConfig {
                name: "max_iterations",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        Ok(())
    }
}

/// Robot pose from one frame's tag detections.
#[derive(Debug, Clone)]
pub struct Localizer {
    map: TagMap,
    camera: CameraModel,
    robot: RobotConfig,
    config: LocalizerConfig,
    camera_from_base_r: Matrix3<f64>,
    camera_from_base_t: Vector3<f64>,
}

/// One mapped, usable detection.
struct TagObs {
    id: u32,
    corners_map: [Point3<f64>; 4],
    pixels: [Point2<f64>; 4],
    normalized: [nalgebra::Vector2<f64>; 4],
    /// Each corner's residual whitening `A` (`corner_weights`; identity otherwise).
    whiten: [Matrix2<f64>; 4],
    position_sigma: Option<f64>,
    candidates: [Option<Se2>; 2],
    best_rms: f64,
}

impl Localizer {
    /// A localizer for this map, camera and robot. Validates camera, robot and config.
    pub fn new(
        map: TagMap,
        camera: CameraModel,
        robot: RobotConfig,
        config: LocalizerConfig,
    ) -> Result<Localizer> {
        camera.validate()?;
        robot.validate()?;
        config.validate()?;
        let cfb = robot.base_from_camera.inverse();
        Ok(Localizer {
            map,
            camera,
            robot,
            config,
            camera_from_base_r: cfb.rotation.matrix(),
            camera_from_base_t: cfb.translation,
        })
    }

    /// The settings.
    pub fn config(&self) -> &LocalizerConfig {
        &self.config
    }

    /// Changes the corner noise (px) the Tagnav solve weights, tests and reports with, e.g.
    /// to the running estimate of [`PixelNoise`].
    pub fn set_pixel_sigma(&mut self, pixel_sigma: f64) -> Result<()> {
        let config = LocalizerConfig {
            pixel_sigma,
            ..self.config
        };
        config.validate()?;
        self.config = config;
        Ok(())
    }
    /// The map.
    pub fn map(&self) -> &TagMap {
        &self.map
    }
    /// Localizes on `map` from now on (a refined map, say).
    pub fn set_map(&mut self, map: TagMap) {
        self.map = map;
    }
    /// The camera.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }
    /// The robot.
    pub fn robot(&self) -> &RobotConfig {
        &self.robot
    }

    /// The robot pose from one frame's detections; `None` when no mapped tag gives a pose.
    pub fn localize(&self, stamp: f64, detections: &[Detection]) -> Option<PoseMeasurement> {
        self.localize_near(stamp, detections, None)
    }

    /// [`Localizer::localize`] with the filter's belief `prior` (ignored while
    /// `Unlocalized`) choosing between hypotheses the tags alone cannot tell apart: among
    /// the single-tag minima with the most agreeing tags, those within the chi-square(3,
    /// 99.9 %) gate of the prior, `d^T (P_prior + C) d`, come first (the planar ambiguity
    /// of a lone far tag picks the mirror pose in about one frame in six otherwise). The pose
    /// and covariance are still the tags' own: the prior only ranks their minima, never
    /// enters the solve, and a prior no minimum agrees with (a kidnapped robot) changes
    /// nothing. The thesis method ignores it.
    pub fn localize_near(
        &self,
        stamp: f64,
        detections: &[Detection],
        prior: Option<&Belief>,
    ) -> Option<PoseMeasurement> {
        let prior = prior.filter(|b| b.status != LocalizationStatus::Unlocalized);
        let (obs, rejected, unknown) = self.observations(detections);
        if obs.is_empty() {
            return None;
        }
        match self.config.method {
            LocalizerMethod::Thesis => Some(self.thesis(stamp, &obs, rejected, unknown)),
            LocalizerMethod::Tagnav => self
                .tagnav(stamp, &obs, rejected, unknown, prior)
                .map(|m| self.with_calibration_doubt(m)),
        }
    }

    /// The mapped, usable detections (with their corner weights), the ids of the rejected
    /// ones and the count of unmapped ones.
    fn observations(&self, detections: &[Detection]) -> (Vec<TagObs>, Vec<u32>, usize) {
        let mut unknown = 0usize;
        let mut rejected = Vec::new();
        let mut obs = Vec::with_capacity(detections.len());
        let mut used_detections = Vec::with_capacity(detections.len());
        for d in detections {
            let Some(tag) = self.map.get(d.family, d.id) else {
                unknown += 1;
                continue;
            };
            let to_base = |camera_from_tag: &Se3| {
                (tag.map_from_tag * (self.robot.base_from_camera * *camera_from_tag).inverse())
                    .to_se2()
            };
            // The thesis uses the refined per-tag pose (AprilTag 3's); tagnav only needs the
            // two IPPE branches as seeds of its own planar refinement.
            let (candidates, best_rms) = match self.config.method {
                LocalizerMethod::Thesis => {
                    match estimate_tag_pose(d, tag.size, &self.camera, self.config.pixel_sigma) {
                        Ok(tp) => (
                            [
                                Some(to_base(&tp.best.camera_from_tag)),
                                tp.alternative.map(|a| to_base(&a.camera_from_tag)),
                            ],
                            tp.best.reprojection_rms_px,
                        ),
                        Err(_) => {
                            rejected.push(d.id);
                            continue;
                        }
                    }
                }
                LocalizerMethod::Tagnav => {
                    match ippe_candidates(&d.corners, tag.size, &self.camera) {
                        Ok([a, b]) => ([Some(to_base(&a)), Some(to_base(&b))], f64::NAN),
                        Err(_) => {
                            rejected.push(d.id);
                            continue;
                        }
                    }
                }
            };
            let mut normalized = [nalgebra::Vector2::zeros(); 4];
            let mut ok = true;
            for (n, c) in normalized.iter_mut().zip(&d.corners) {
                match self.camera.pixel_to_normalized(c) {
                    Some(v) => *n = v,
                    None => ok = false,
                }
            }
            if !ok {
                rejected.push(d.id);
                continue;
            }
            obs.push(TagObs {
                id: d.id,
                normalized,
                corners_map: tag.corners_in_map(),
                pixels: d.corners,
                whiten: [Matrix2::identity(); 4],
                position_sigma: tag.position_sigma,
                candidates,
                best_rms,
            });
            used_detections.push(d);
        }
        if self.config.corner_weights && self.config.method == LocalizerMethod::Tagnav {
            for (o, w) in obs
                .iter_mut()
                .zip(corner_weights::whitening(&used_detections))
            {
                o.whiten = w;
            }
        }
        (obs, rejected, unknown)
    }

    /// The measurement's covariance plus what the calibration's own errors add (see
    /// [`CalibrationDoubt`]): `diag(s_p^2 + (f d)^2, s_p^2 + (f d)^2, s_yaw^2)` with `d`
    /// the distance to the nearest tag used.
    fn with_calibration_doubt(&self, mut m: PoseMeasurement) -> PoseMeasurement {
        let Some(doubt) = self.config.calibration_doubt else {
            return m;
        };
        let base = m.map_from_base;
        let d = m
            .tags_used
            .iter()
            .filter_map(|id| self.map.tags().iter().find(|t| t.id == *id))
            .map(|t| {
                let p = t.map_from_tag.translation;
                (p.x - base.x).hypot(p.y - base.y)
            })
            .fold(f64::INFINITY, f64::min);
        let d = if d.is_finite() { d } else { 0.0 };
        let sp2 = doubt.position_m.powi(2) + (doubt.range_fraction * d).powi(2);
        m.covariance[(0, 0)] += sp2;
        m.covariance[(1, 1)] += sp2;
        m.covariance[(2, 2)] += doubt.yaw_rad.powi(2);
        m
    }

    fn thesis(
        &self,
        stamp: f64,
        obs: &[TagObs],
        rejected: Vec<u32>,
        unknown: usize,
    ) -> PoseMeasurement {
        let n = obs.len() as f64;
        let poses: Vec<Se2> = obs.iter().filter_map(|o| o.candidates[0]).collect();
        let x = poses.iter().map(|p| p.x).sum::<f64>() / n;
        let y = poses.iter().map(|p| p.y).sum::<f64>() / n;
        let yaw = poses.first().map(|p| p.theta).unwrap_or(0.0);
        let sxy = self.config.thesis_sigma_xy.powi(2);
        let syaw = self.config.thesis_sigma_yaw.powi(2);
        let rms = (obs.iter().map(|o| o.best_rms.powi(2)).sum::<f64>() / n).sqrt();
        PoseMeasurement {
            stamp,
            map_from_base: Se2::new(x, y, yaw),
            covariance: Matrix3::from_diagonal(&Vector3::new(sxy, sxy, syaw)),
            tags_used: obs.iter().map(|o| o.id).collect(),
            tags_rejected: rejected,
            unknown_tags: unknown,
            residual_rms_px: rms,
        }
    }
}
