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

use crate::tag_pose::{estimate_tag_pose, ippe_candidates, project_with_jacobian};
use crate::{EstimationError, Result};
use nalgebra::{Matrix2x3, Matrix3, Point2, Point3, Vector3};
use tagnav_core::{CameraModel, Detection, PoseMeasurement, RobotConfig, Se2, Se3, TagMap};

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
/// Thesis baseline's fixed position standard deviation (m): the thesis's overall mean
/// absolute error in the small real arena, 5.34 cm (REFERENCE.md).
pub const THESIS_SIGMA_XY: f64 = 0.0534;
/// Thesis baseline's fixed yaw standard deviation (rad), about 5.7 degrees (the thesis
/// reports no yaw accuracy for the real robot; this is a round, generous figure).
pub const THESIS_SIGMA_YAW: f64 = 0.1;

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
            _ => Err(EstimationError::InvalidConfig {
                name: "method (thesis|tagnav)",
                value: f64::NAN,
                reason: "unknown localizer method",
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

/// Default memory of [`PixelNoise`] (frames): about 3 s at 30 Hz, long enough to pool a
/// few hundred degrees of freedom, short enough to follow blur and lighting changes.
pub const DEFAULT_PIXEL_NOISE_MEMORY: f64 = 100.0;
/// Default weight of the prior sigma in [`PixelNoise`] (degrees of freedom): one frame's
/// worth of two tags, so the first frames do not swing the estimate.
pub const DEFAULT_PIXEL_NOISE_PRIOR_DOF: f64 = 13.0;
/// A frame's variance factor is capped at this multiple of the current estimate (about the
/// 99.9 % point of chi-square(5)/5), so that one bad solve cannot inflate the pooled figure.
const PIXEL_NOISE_FRAME_CAP: f64 = 4.0;
/// Bounds of the estimated corner noise (px): below 0.02 px the figure would be rounding,
/// above 5 px nothing is a tag.
const PIXEL_NOISE_BOUNDS: (f64, f64) = (0.02, 5.0);

/// Running estimate of the corner noise (px per axis) from the localizer's own residuals.
///
/// Each Tagnav solve over `n` corners leaves `2n - 3` degrees of freedom; its residuals
/// `r` give the a-posteriori variance factor `sum |r|^2 / (2n - 3)` (least squares'
/// unit-weight variance). These are pooled over the recent frames with exponential
/// forgetting (memory `m` frames: weights `w = (1 - 1/m)^age`), together with the configured
/// `pixel_sigma` as a prior of `prior_dof` degrees of freedom, forgotten in the same way:
///
/// `sigma^2 = (w_0 prior_dof sigma_0^2 + sum_f w_f min(S_f, c dof_f sigma^2)) / (w_0 prior_dof + sum_f w_f dof_f)`
///
/// (`S_f` a frame's residual sum of squares, capped at `c = 4` times what the current figure
/// expects). Feeding it back ([`Localizer::set_pixel_sigma`]) makes the measurement
/// covariance `(J^T J)^-1 sigma^2` and the per-tag chi-square tests follow the corner noise
/// of the images actually seen (sharp: a tenth of a pixel; blurred: more) instead of a fixed
/// guess.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelNoise {
    prior_variance: f64,
    /// Weight of the prior left (degrees of freedom).
    prior_dof: f64,
    keep: f64,
    sum_sq: f64,
    dof: f64,
}

impl PixelNoise {
    /// Starts at `prior_sigma` (px) with `prior_dof` degrees of freedom of weight, forgetting
    /// with a memory of `memory_frames` frames.
    pub fn new(prior_sigma: f64, prior_dof: f64, memory_frames: f64) -> Result<PixelNoise> {
        let check = |name: &'static str, v: f64, ok: bool| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(EstimationError::InvalidConfig {
                    name,
                    value: v,
                    reason: "must be finite and in range",
                })
            }
        };
        check("prior_sigma (> 0)", prior_sigma, prior_sigma > 0.0)?;
        check("prior_dof (> 0)", prior_dof, prior_dof > 0.0)?;
        check("memory_frames (>= 1)", memory_frames, memory_frames >= 1.0)?;
        Ok(PixelNoise {
            prior_variance: prior_sigma * prior_sigma,
            prior_dof,
            keep: 1.0 - 1.0 / memory_frames,
            sum_sq: 0.0,
            dof: 0.0,
        })
    }

    /// Defaults for a localizer configuration: its `pixel_sigma` as the prior.
    pub fn for_config(config: &LocalizerConfig) -> Result<PixelNoise> {
        PixelNoise::new(
            config.pixel_sigma,
            DEFAULT_PIXEL_NOISE_PRIOR_DOF,
            DEFAULT_PIXEL_NOISE_MEMORY,
        )
    }

    /// The current estimate (px per axis).
    pub fn sigma(&self) -> f64 {
        let v = (self.prior_dof * self.prior_variance + self.sum_sq) / (self.prior_dof + self.dof);
        v.sqrt().clamp(PIXEL_NOISE_BOUNDS.0, PIXEL_NOISE_BOUNDS.1)
    }

    /// Takes one frame's solve: `residual_rms_px` over the corners of `tags_used` (four
    /// each). Frames with fewer than two corners' worth of residuals, or non-finite figures,
    /// are ignored.
    pub fn add(&mut self, measurement: &PoseMeasurement) {
        let corners = 4 * measurement.tags_used.len();
        let rms = measurement.residual_rms_px;
        if corners < 2 || !rms.is_finite() {
            return;
        }
        let dof = (2 * corners - 3) as f64;
        let cap = PIXEL_NOISE_FRAME_CAP * dof * self.sigma().powi(2);
        let s = (rms * rms * corners as f64).min(cap);
        self.sum_sq = self.keep * self.sum_sq + s;
        self.dof = self.keep * self.dof + dof;
        self.prior_dof *= self.keep;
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
    position_sigma: Option<f64>,
    candidates: [Option<Se2>; 2],
    best_rms: f64,
}

/// One local minimum of a single tag's planar fit.
struct SingleFit {
    pose: Se2,
    chi2: f64,
    cov: Matrix3<f64>,
}

fn pose_difference(a: &Se2, b: &Se2) -> Vector3<f64> {
    Vector3::new(
        a.x - b.x,
        a.y - b.y,
        tagnav_core::geometry::wrap_angle(a.theta - b.theta),
    )
}

/// Squared Mahalanobis distance between two independent planar estimates.
fn mahalanobis2(a: &SingleFit, b: &SingleFit) -> f64 {
    let d = pose_difference(&a.pose, &b.pose);
    match (a.cov + b.cov).cholesky() {
        Some(c) => d.dot(&c.solve(&d)),
        None => f64::INFINITY,
    }
}

/// Information-weighted mean of the single-tag minima (the one nearest `seed` per tag in
/// `set`), `(sum C_k^-1)^-1 sum C_k^-1 x_k`, with yaw differences taken about the seed's.
fn fused_start(seed: &SingleFit, fits: &[Vec<SingleFit>], set: &[bool]) -> Se2 {
    let mut info = Matrix3::zeros();
    let mut acc = Vector3::zeros();
    for (f, in_set) in fits.iter().zip(set) {
        if !*in_set {
            continue;
        }
        let Some(m) = f
            .iter()
            .min_by(|a, b| mahalanobis2(seed, a).total_cmp(&mahalanobis2(seed, b)))
        else {
            continue;
        };
        let Some(w) = m.cov.cholesky().map(|c| c.inverse()) else {
            continue;
        };
        info += w;
        acc += w * pose_difference(&m.pose, &seed.pose);
    }
    match info.cholesky() {
        Some(c) => {
            let d = c.solve(&acc);
            Se2::new(seed.pose.x + d.x, seed.pose.y + d.y, seed.pose.theta + d.z)
        }
        None => seed.pose,
    }
}

/// Two fits that converged to the same minimum (well inside one standard deviation).
fn same_minimum(a: &SingleFit, b: &SingleFit) -> bool {
    let d = pose_difference(&a.pose, &b.pose);
    a.cov.cholesky().is_some_and(|c| d.dot(&c.solve(&d)) < 1e-2)
}

/// Moment-matched covariance about `mean` of the mode at `mean` (covariance `cov`, residual
/// `chi2`) and the other single-tag minima, weighted by their likelihood `exp(-chi2/2)`.
fn mixture_covariance(
    mean: &Se2,
    cov: &Matrix3<f64>,
    modes: &[SingleFit],
    chi2: f64,
) -> Matrix3<f64> {
    let mut total = *cov;
    let mut wsum = 1.0;
    for m in modes {
        let d = pose_difference(&m.pose, mean);
        let dchi = m.chi2 - chi2;
        if dchi > MODE_CHI2_GAP || m.cov.cholesky().is_some_and(|c| d.dot(&c.solve(&d)) < 1.0) {
            continue; // negligible, or the same mode
        }
        let w = (-0.5 * dchi).exp();
        total += (m.cov + d * d.transpose()) * w;
        wsum += w;
    }
    total / wsum
}

/// Second-order term of a lone tag's uncertainty: the poses that fit are spread along an
/// arc about the tag (turning by `beta` about it at distance `d` moves the robot by
/// `d beta` sideways and `d beta^2 / 2` toward the tag), which the linearized covariance
/// misses. With `beta ~ N(0, sigma_yaw^2)` the radial second moment `3/4 d^2 sigma_yaw^4`
/// is added along the tag-to-robot direction.
fn banana_corrected(pose: &Se2, cov: &Matrix3<f64>, o: &TagObs) -> Matrix3<f64> {
    let centre = o
        .corners_map
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.coords / 4.0);
    let dx = pose.x - centre.x;
    let dy = pose.y - centre.y;
    let d2 = dx * dx + dy * dy;
    if d2 <= 0.0 {
        return *cov;
    }
    let d = d2.sqrt();
    let u = nalgebra::Vector2::new(dx / d, dy / d);
    let var_yaw = cov[(2, 2)];
    let extra = 0.75 * d2 * var_yaw * var_yaw;
    let mut out = *cov;
    for i in 0..2 {
        for j in 0..2 {
            out[(i, j)] += extra * u[i] * u[j];
        }
    }
    out
}

/// Largest covariance inflation of the yaw-profile probe of lone tags.
const PROFILE_MAX_INFLATION: f64 = 100.0;

/// Other minima more than this much chi-square above the best carry no weight.
const MODE_CHI2_GAP: f64 = 16.0;

/// Result of the planar solve on a set of tags.
struct PlanarFit {
    pose: Se2,
    info: Matrix3<f64>,
    sum_sq_px: f64,
    n_corners: usize,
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
        let mut unknown = 0usize;
        let mut rejected = Vec::new();
        let mut obs = Vec::with_capacity(detections.len());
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
                position_sigma: tag.position_sigma,
                candidates,
                best_rms,
            });
        }
        if obs.is_empty() {
            return None;
        }
        match self.config.method {
            LocalizerMethod::Thesis => Some(self.thesis(stamp, &obs, rejected, unknown)),
            LocalizerMethod::Tagnav => self.tagnav(stamp, &obs, rejected, unknown),
        }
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

    fn tagnav(
        &self,
        stamp: f64,
        obs: &[TagObs],
        mut rejected: Vec<u32>,
        unknown: usize,
    ) -> Option<PoseMeasurement> {
        let sigma = self.config.pixel_sigma;
        let thr = self.config.tag_chi2_threshold;
        // 1. Planar fits of every tag alone, 2. the one most other tags agree with
        //    (Mahalanobis distance of their single-tag poses below the chi-square(3) gate).
        let fits: Vec<Vec<SingleFit>> = (0..obs.len())
            .map(|k| self.single_tag_fits(obs, k))
            .collect();
        let agreement = |a: &SingleFit, fj: &[SingleFit]| -> f64 {
            fj.iter()
                .map(|b| mahalanobis2(a, b))
                .fold(f64::INFINITY, f64::min)
        };
        let mut ranked: Vec<(&SingleFit, Vec<bool>, usize, f64)> = Vec::new();
        for fi in &fits {
            for a in fi {
                let mut cost = 0.0;
                let set: Vec<bool> = fits
                    .iter()
                    .map(|fj| {
                        let d2 = agreement(a, fj);
                        cost += d2.min(SEED_AGREEMENT_CHI2);
                        d2 < SEED_AGREEMENT_CHI2
                    })
                    .collect();
                // The fit's own residual breaks ties between the modes of one tag.
                cost += a.chi2.min(thr);
                let agree = set.iter().filter(|x| **x).count();
                ranked.push((a, set, agree, cost));
            }
        }
        ranked.sort_by(|a, b| b.2.cmp(&a.2).then(a.3.total_cmp(&b.3)));
        // 3. Solve from the best hypothesis; if it rejects tags, also try the next few
        //    hypotheses with other agreement sets and keep the one using most tags.
        let mut tried: Vec<Vec<bool>> = Vec::new();
        let mut best: Option<(PlanarFit, Vec<bool>, usize, f64)> = None;
        for (seed, set, _, _) in &ranked {
            if tried.len() >= MAX_HYPOTHESES {
                break;
            }
            if tried.contains(set) {
                continue;
            }
            tried.push(set.clone());
            // Start from the information-weighted mean of the agreeing single-tag poses
            // (close to the joint optimum, so the joint solve needs few iterations).
            let start = fused_start(seed, &fits, set);
            let Some((fit, active)) = self.solve_hypothesis(obs, start, set.clone()) else {
                continue;
            };
            let n_used = active.iter().filter(|a| **a).count();
            let chi2: f64 = (0..obs.len())
                .filter(|k| active[*k])
                .map(|k| self.tag_chi2(&fit.pose, &obs[k], sigma))
                .sum();
            let all_used = n_used == obs.len();
            let better = match &best {
                None => true,
                Some((_, _, n, c)) => n_used > *n || (n_used == *n && chi2 < *c),
            };
            if better {
                best = Some((fit, active, n_used, chi2));
            }
            if all_used {
                break;
            }
        }
        let (fit, active, _, _) = best?;
        // 4. Covariance; a lone tag whose planar fit has a second minimum of similar
        //    residual (the planar ambiguity survives at camera height) gets the
        //    moment-matched covariance of both modes.
        let mut cov = self.covariance(obs, &active, &fit)?;
        let lone: Vec<usize> = (0..obs.len()).filter(|k| active[*k]).collect();
        if let [k] = lone[..] {
            cov = self.profile_inflated(&fit.pose, &cov, &obs[k]);
            cov = banana_corrected(&fit.pose, &cov, &obs[k]);
            cov = mixture_covariance(
                &fit.pose,
                &cov,
                &fits[k],
                self.tag_chi2(&fit.pose, &obs[k], sigma),
            );
        }
        let mut used = Vec::new();
        for (o, a) in obs.iter().zip(&active) {
            if *a {
                used.push(o.id);
            } else {
                rejected.push(o.id);
            }
        }
        Some(PoseMeasurement {
            stamp,
            map_from_base: fit.pose,
            covariance: cov,
            tags_used: used,
            tags_rejected: rejected,
            unknown_tags: unknown,
            residual_rms_px: (fit.sum_sq_px / fit.n_corners.max(1) as f64).sqrt(),
        })
    }

    /// Solves from `pose` on the tags in `active`, re-admits tags that fit until the set is
    /// stable, then rejects the worst tag while any exceeds the chi-square threshold.
    fn solve_hypothesis(
        &self,
        obs: &[TagObs],
        mut pose: Se2,
        mut active: Vec<bool>,
    ) -> Option<(PlanarFit, Vec<bool>)> {
        let sigma = self.config.pixel_sigma;
        let thr = self.config.tag_chi2_threshold;
        let mut last: Option<PlanarFit> = None;
        for _ in 0..4 {
            // Re-admit every tag that fits the current pose...
            let fit = self.solve_planar(obs, &active, pose)?;
            pose = fit.pose;
            let p = fit.info.cholesky()?.inverse();
            let next: Vec<bool> = (0..obs.len())
                .map(|k| {
                    if active[k] {
                        self.tag_chi2(&pose, &obs[k], sigma) < thr
                    } else {
                        self.innovation_chi2(&pose, &p, &obs[k]) < thr
                    }
                })
                .collect();
            if next.iter().any(|a| *a) {
                active = next;
            }
            // ... then reject the worst while any exceeds the threshold.
            let fit = loop {
                let fit = self.solve_planar(obs, &active, pose)?;
                pose = fit.pose;
                let worst = (0..obs.len())
                    .filter(|k| active[*k])
                    .map(|k| (k, self.tag_chi2(&pose, &obs[k], sigma)))
                    .max_by(|a, b| a.1.total_cmp(&b.1));
                let n_active = active.iter().filter(|a| **a).count();
                match worst {
                    Some((k, c)) if c > thr && n_active > 1 => active[k] = false,
                    _ => break fit,
                }
            };
            let p = fit.info.cholesky()?.inverse();
            let stable = (0..obs.len())
                .all(|k| active[k] || self.innovation_chi2(&pose, &p, &obs[k]) >= thr);
            last = Some(fit);
            if stable {
                break;
            }
        }
        last.map(|f| (f, active))
    }

    /// A lone tag's yaw can be far less curved than its Gauss-Newton information says (head-on
    /// and far, foreshortening is second order in the yaw). Probe the cost at `yaw +- 2 sigma`
    /// (translation re-solved for each yaw): where it rises by less than the quadratic
    /// model's 4, the covariance is scaled by `4 / rise`.
    fn profile_inflated(&self, pose: &Se2, cov: &Matrix3<f64>, o: &TagObs) -> Matrix3<f64> {
        let sigma = self.config.pixel_sigma;
        let sd = cov[(2, 2)].sqrt();
        let Some(base) = self.pose_given_yaw(o, pose.theta) else {
            return *cov;
        };
        let c0 = self.tag_chi2(&base, o, sigma);
        let mut rise = f64::INFINITY;
        for d in [2.0 * sd, -2.0 * sd] {
            if let Some(p) = self.pose_given_yaw(o, pose.theta + d) {
                rise = rise.min(self.tag_chi2(&p, o, sigma) - c0);
            }
        }
        if rise.is_finite() && rise < 4.0 {
            cov * (4.0 / rise.max(4.0 / PROFILE_MAX_INFLATION))
        } else {
            *cov
        }
    }

    /// The planar poses tag `k` alone gives (its local minima, best first): from the yaws
    /// of its two ambiguity solutions (translation solved linearly for each yaw, then a
    /// planar LM on its corners); if neither fits, from the best yaw of a coarse grid.
    fn single_tag_fits(&self, obs: &[TagObs], k: usize) -> Vec<SingleFit> {
        let thr = self.config.tag_chi2_threshold;
        let sigma = self.config.pixel_sigma;
        let mut active = vec![false; obs.len()];
        active[k] = true;
        let o = &obs[k];
        let mut out: Vec<SingleFit> = Vec::with_capacity(2);
        let try_seed = |start: Se2, out: &mut Vec<SingleFit>| {
            let Some(fit) = self.solve_planar_capped(obs, &active, start, SEED_MAX_ITERATIONS)
            else {
                return;
            };
            let chi2 = self.tag_chi2(&fit.pose, o, sigma);
            let Some(cov) = fit.info.cholesky().map(|c| c.inverse()) else {
                return;
            };
            let f = SingleFit {
                pose: fit.pose,
                chi2,
                cov,
            };
            if !out.iter().any(|g| same_minimum(g, &f)) {
                out.push(f);
            }
        };
        for cand in o.candidates.iter().flatten() {
            if let Some(p) = self.pose_given_yaw(o, cand.theta) {
                try_seed(p, &mut out);
            }
        }
        if out.iter().all(|f| f.chi2 > thr) {
            let mut grid_best: Option<(Se2, f64)> = None;
            for i in 0..SEED_YAW_GRID {
                let yaw = i as f64 * std::f64::consts::TAU / SEED_YAW_GRID as f64;
                if let Some(p) = self.pose_given_yaw(o, yaw) {
                    let c = self.tag_chi2(&p, o, sigma);
                    if grid_best.is_none_or(|b| c < b.1) {
                        grid_best = Some((p, c));
                    }
                }
            }
            if let Some((p, _)) = grid_best {
                try_seed(p, &mut out);
            }
        }
        out.sort_by(|a, b| a.chi2.total_cmp(&b.chi2));
        out
    }

    /// For a fixed yaw the camera centre `c` (height known) enters the projection
    /// constraints linearly: with `R = R_cb Rz(-yaw)`, `a = R (P - (0, 0, c_z))`,
    /// `a_x - u a_z = c_x (r1_x - u r1_z) + c_y (r2_x - u r2_z)` (same for y, v).
    fn pose_given_yaw(&self, o: &TagObs, yaw: f64) -> Option<Se2> {
        let (s, c) = yaw.sin_cos();
        let rz_t = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
        let r = self.camera_from_base_r * rz_t;
        let b = self.robot.base_from_camera.translation;
        let cz = b.z;
        let (r1, r2) = (r.column(0), r.column(1));
        let mut ata = nalgebra::Matrix2::zeros();
        let mut atb = nalgebra::Vector2::zeros();
        for (p, n) in o.corners_map.iter().zip(&o.normalized) {
            let a = r * Vector3::new(p.x, p.y, p.z - cz);
            for (uu, row_a, c1, c2) in [
                (n.x, a.x - n.x * a.z, r1.x - n.x * r1.z, r2.x - n.x * r2.z),
                (n.y, a.y - n.y * a.z, r1.y - n.y * r1.z, r2.y - n.y * r2.z),
            ] {
                let _ = uu;
                let row = nalgebra::Vector2::new(c1, c2);
                ata += row * row.transpose();
                atb += row * row_a;
            }
        }
        let cxy = ata.try_inverse()? * atb;
        // map_from_camera = map_from_base * base_from_camera: c = t + Rz(yaw) b.
        let x = cxy.x - (c * b.x - s * b.y);
        let y = cxy.y - (s * b.x + c * b.y);
        (x.is_finite() && y.is_finite()).then(|| Se2::new(x, y, yaw))
    }

    /// Camera-frame point of a map point for the planar pose, with `d p_c / d(x, y, yaw)`.
    fn camera_point(&self, pose: &Se2, p: &Point3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let (s, c) = pose.theta.sin_cos();
        let dx = p.x - pose.x;
        let dy = p.y - pose.y;
        let pb = Vector3::new(c * dx + s * dy, -s * dx + c * dy, p.z);
        let pc = self.camera_from_base_r * pb + self.camera_from_base_t;
        let dpb = Matrix3::new(-c, -s, pb.y, s, -c, -pb.x, 0.0, 0.0, 0.0);
        (pc, self.camera_from_base_r * dpb)
    }

    /// Chi-square of a tag not in the solve against the prediction of a pose with
    /// covariance `p`: `r^T (sigma^2 I + J P J^T)^-1 r` over its 8 residuals.
    fn innovation_chi2(&self, pose: &Se2, p: &Matrix3<f64>, o: &TagObs) -> f64 {
        let sigma2 = self.config.pixel_sigma.powi(2);
        let mut j = nalgebra::SMatrix::<f64, 8, 3>::zeros();
        let mut r = nalgebra::SVector::<f64, 8>::zeros();
        for (i, (pm, z)) in o.corners_map.iter().zip(&o.pixels).enumerate() {
            let (pc, dpc) = self.camera_point(pose, pm);
            let Some((px, dpx)) = project_with_jacobian(&self.camera, &pc) else {
                return f64::INFINITY;
            };
            j.fixed_view_mut::<2, 3>(2 * i, 0).copy_from(&(dpx * dpc));
            r[2 * i] = px.x - z.x;
            r[2 * i + 1] = px.y - z.y;
        }
        let s = nalgebra::SMatrix::<f64, 8, 8>::identity() * sigma2 + j * p * j.transpose();
        match s.cholesky() {
            Some(c) => r.dot(&c.solve(&r)),
            None => f64::INFINITY,
        }
    }

    /// Unweighted chi-square of one tag's corners at a pose (infinite if not projectable).
    fn tag_chi2(&self, pose: &Se2, o: &TagObs, sigma: f64) -> f64 {
        let mut c = 0.0;
        for (p, z) in o.corners_map.iter().zip(&o.pixels) {
            let (pc, _) = self.camera_point(pose, p);
            match project_with_jacobian(&self.camera, &pc) {
                Some((px, _)) => c += (px - z).norm_squared(),
                None => return f64::INFINITY,
            }
        }
        c / (sigma * sigma)
    }

    /// Robust cost, normal equations and per-tag chi-square at a pose.
    #[allow(clippy::type_complexity)]
    fn linearize(
        &self,
        obs: &[TagObs],
        active: &[bool],
        pose: &Se2,
    ) -> Option<(f64, Matrix3<f64>, Vector3<f64>, f64, usize)> {
        let sigma = self.config.pixel_sigma;
        let k = self.config.huber_k;
        let mut cost = 0.0;
        let mut h = Matrix3::zeros();
        let mut g = Vector3::zeros();
        let mut sum_sq = 0.0;
        let mut n = 0;
        for (i, o) in obs.iter().enumerate() {
            if !active[i] {
                continue;
            }
            for (p, z) in o.corners_map.iter().zip(&o.pixels) {
                let (pc, dpc) = self.camera_point(pose, p);
                let (px, dpx) = project_with_jacobian(&self.camera, &pc)?;
                let r = px - z;
                let r2 = r.norm_squared();
                sum_sq += r2;
                n += 1;
                let s = r2.sqrt() / sigma;
                let (rho, w) = if s <= k {
                    (s * s, 1.0)
                } else {
                    (2.0 * k * s - k * k, k / s)
                };
                cost += rho;
                let j = dpx * dpc; // 2x3
                let wj = w / (sigma * sigma);
                h += j.transpose() * j * wj;
                g += j.transpose() * r * wj;
            }
        }
        Some((cost, h, g, sum_sq, n))
    }

    fn solve_planar(&self, obs: &[TagObs], active: &[bool], start: Se2) -> Option<PlanarFit> {
        self.solve_planar_capped(obs, active, start, self.config.max_iterations)
    }

    /// Levenberg-Marquardt over `(x, y, yaw)` on the active tags' corners.
    fn solve_planar_capped(
        &self,
        obs: &[TagObs],
        active: &[bool],
        start: Se2,
        max_iterations: usize,
    ) -> Option<PlanarFit> {
        let mut pose = start;
        let (mut cost, mut h, mut g, mut sum_sq, mut n) = self.linearize(obs, active, &pose)?;
        let mut lambda = 1e-6;
        'outer: for _ in 0..max_iterations {
            let mut accepted = false;
            while lambda < 1e10 {
                let mut a = h;
                for d in 0..3 {
                    a[(d, d)] += lambda * h[(d, d)].max(1e-12);
                }
                let Some(delta) = a.cholesky().map(|c| -c.solve(&g)) else {
                    lambda *= 10.0;
                    continue;
                };
                if delta.norm() < PLANAR_STEP_TOLERANCE {
                    break 'outer; // at the optimum: no need to evaluate the step
                }
                let cand = Se2::new(pose.x + delta.x, pose.y + delta.y, pose.theta + delta.z);
                if let Some(lin) = self.linearize(obs, active, &cand) {
                    if lin.0 <= cost {
                        let small = cost - lin.0 <= PLANAR_COST_TOLERANCE * cost;
                        pose = cand;
                        (cost, h, g, sum_sq, n) = lin;
                        lambda = (lambda * 0.1).max(1e-12);
                        accepted = true;
                        if small {
                            break 'outer;
                        }
                        break;
                    }
                }
                lambda *= 10.0;
            }
            if !accepted {
                break;
            }
        }
        Some(PlanarFit {
            pose,
            info: h,
            sum_sq_px: sum_sq,
            n_corners: n,
        })
    }

    fn covariance(&self, obs: &[TagObs], active: &[bool], fit: &PlanarFit) -> Option<Matrix3<f64>> {
        let cov = fit.info.cholesky()?.inverse();
        if !obs
            .iter()
            .zip(active)
            .any(|(o, a)| *a && o.position_sigma.is_some_and(|s| s > 0.0))
        {
            return Some(cov);
        }
        let sigma = self.config.pixel_sigma;
        let k = self.config.huber_k;
        let mut extra = Matrix3::zeros();
        for (o, _) in obs
            .iter()
            .zip(active)
            .filter(|(o, a)| **a && o.position_sigma.is_some())
        {
            let ps = o.position_sigma.unwrap_or(0.0);
            // J_k^T W_k (d r_k / d t_k): 3x3. d p_c / d P_map = R_cb Rz(-yaw).
            let (s, c) = fit.pose.theta.sin_cos();
            let rz = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
            let dpc_dpm = self.camera_from_base_r * rz;
            let mut m = Matrix3::zeros();
            for (p, z) in o.corners_map.iter().zip(&o.pixels) {
                let (pc, dpc) = self.camera_point(&fit.pose, p);
                let (px, dpx): (Point2<f64>, Matrix2x3<f64>) =
                    project_with_jacobian(&self.camera, &pc)?;
                let sres = (px - z).norm() / sigma;
                let w = if sres <= k { 1.0 } else { k / sres };
                let j = dpx * dpc;
                let jm = dpx * dpc_dpm;
                m += j.transpose() * jm * (w / (sigma * sigma));
            }
            let sk = cov * m;
            extra += sk * sk.transpose() * (ps * ps);
        }
        Some(cov + extra)
    }
}
