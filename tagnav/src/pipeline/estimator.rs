//! Vision and estimation without a simulator: the [`Estimator`] takes odometry readings and
//! camera frames (an image and/or detections) and keeps one localizer and filter per
//! configured method ([`MethodSpec`]), plus, if asked, a filter without measurements that
//! dead-reckons the odometry-only trajectory from the known start.

use std::time::Instant;
use tagnav_core::{
    Belief, CameraModel, Detection, GrayImage, Odometry, PoseMeasurement, RobotConfig, Se2,
    TagFamilyKind, TagMap,
};
use tagnav_estimation::ekf::{Calibration, Ekf, EkfConfig, EkfStats, UpdateOutcome};

use crate::calibration::{CalibrationReport, CalibrationTruth};
use tagnav_estimation::localizer::{Localizer, LocalizerConfig, LocalizerMethod, PixelNoise};
use tagnav_vision::{Detector, DetectorConfig, VisionError};

use super::refine::{MapRefinementReport, MethodRefiner};
use super::{PipelineError, METHODS};
use tagnav_mapping::RefinerConfig;

/// One estimation method: which localizer, which filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodSpec {
    /// Name in reports and file names (`thesis`, `tagnav`, ...).
    pub name: &'static str,
    /// The localizer turning a frame's tags into a robot pose.
    pub localizer: LocalizerConfig,
    /// The filter fusing those poses with the odometry.
    pub ekf: EkfConfig,
    /// Weight the corners with the corner noise the solve's own residuals show over the
    /// recent frames ([`PixelNoise`], started at the localizer's `pixel_sigma`) instead of
    /// the fixed `pixel_sigma`.
    pub adapt_pixel_noise: bool,
    /// Localize on the corner fit's corners ([`tagnav_vision::fit_detection_corners`])
    /// instead of the detector's (AprilTag 3's line-fit corners).
    pub corner_fit: bool,
    /// Let the filter's belief rank the tags' planar minima
    /// ([`Localizer::localize_near`]).
    pub prior_ranking: bool,
    /// Refine the tag map while localizing, the given map as the prior
    /// ([`tagnav_mapping::refine`], [`super::refine`]); `None`: the given map throughout.
    pub map_refiner: Option<RefinerConfig>,
}

impl MethodSpec {
    /// `thesis`: the thesis's localizer (per-tag poses, mean x and y, first tag's yaw) with
    /// the thesis's filter (fixed noise, no gating).
    pub fn thesis() -> MethodSpec {
        MethodSpec {
            name: METHODS[0],
            localizer: LocalizerConfig {
                method: LocalizerMethod::Thesis,
                ..LocalizerConfig::thesis()
            },
            ekf: EkfConfig::thesis(),
            adapt_pixel_noise: false,
            corner_fit: false,
            prior_ranking: false,
            map_refiner: None,
        }
    }

    /// `tagnav`: the joint robust solve with the default filter (measurement covariances,
    /// chi-square gating, kidnap recovery), on the corner fit's corners, weighted with the
    /// adapted pixel noise.
    pub fn tagnav() -> MethodSpec {
        MethodSpec {
            name: METHODS[1],
            localizer: LocalizerConfig {
                // A real robot's calibration is never exact (see `CalibrationDoubt`).
                calibration_doubt: Some(tagnav_estimation::localizer::DEFAULT_CALIBRATION_DOUBT),
                ..LocalizerConfig::default()
            },
            ekf: EkfConfig::default(),
            adapt_pixel_noise: true,
            corner_fit: true,
            prior_ranking: true,
            map_refiner: None,
        }
    }
}

/// Which methods and filters an [`Estimator`] runs.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    /// The methods, each on the same detections and odometry, in this order everywhere.
    pub methods: Vec<MethodSpec>,
    /// Also dead-reckon the odometry from the known start (the odometry-only trajectory).
    pub odometry_only: bool,
}

impl EstimatorConfig {
    /// The comparison every `sim`, `demo` and `localize` run makes: [`METHODS`] (`thesis`,
    /// `tagnav`) and odometry alone.
    pub fn comparison() -> EstimatorConfig {
        EstimatorConfig {
            methods: vec![MethodSpec::thesis(), MethodSpec::tagnav()],
            odometry_only: true,
        }
    }

    /// The same methods, the tagnav method refining its map with `refiner` (`None`: on the
    /// given map), as `--refine-map` asks.
    pub fn with_map_refiner(mut self, refiner: Option<RefinerConfig>) -> EstimatorConfig {
        for m in &mut self.methods {
            if m.name == METHODS[1] {
                m.map_refiner = refiner;
            }
        }
        self
    }

    /// No estimation at all (a run on the ground truth).
    pub fn none() -> EstimatorConfig {
        EstimatorConfig {
            methods: Vec::new(),
            odometry_only: false,
        }
    }
}

/// One method at work: a localizer and its filter, and (if adapted) the running
/// corner-noise estimate the localizer weights with.
struct Method {
    name: &'static str,
    localizer: Localizer,
    /// The localizers of the further cameras ([`Estimator::add_camera`]), in order.
    more_localizers: Vec<Localizer>,
    ekf: Ekf,
    pixel_noise: Option<PixelNoise>,
    corner_fit: bool,
    prior_ranking: bool,
    /// The map refiner of the method's own camera, if configured.
    refiner: Option<MethodRefiner>,
}

/// One frame's tags: as the detector found them (with the injected ones), and, when a
/// method localizes on fitted corners, the same tags after the corner fit.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameTags {
    /// The detector's detections, then the injected ones.
    pub found: Vec<Detection>,
    /// `found` with each detected tag's corners fitted (a tag whose fit fails, and an
    /// injected one, as found); `None` when no method asked for it.
    pub fitted: Option<Vec<Detection>>,
}

/// What one camera frame gave one method.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodFrame {
    /// The tag-only pose of this frame, if the localizer found one.
    pub measurement: Option<PoseMeasurement>,
    /// For a method whose filter's belief ranks the tags' minima (`prior_ranking`), the
    /// same tags' pose given the filter's heading before this frame
    /// ([`Localizer::localize_with_heading`]): a figure of what one far tag gives with a
    /// known heading, never fed to the filter (its heading is the filter's own).
    pub heading_aided: Option<PoseMeasurement>,
    /// What the filter made of it.
    pub outcome: Option<UpdateOutcome>,
}

/// What one camera frame gave.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameResult {
    /// Stamp of the frame (s).
    pub stamp: f64,
    /// Tags detected (plus injected ones).
    pub detections: Vec<Detection>,
    /// Per method, in the configured order.
    pub methods: Vec<MethodFrame>,
    /// The camera that took the frame (0: the estimator's; `k`: the `k`-th added with
    /// [`Estimator::add_camera`]).
    pub camera: usize,
}

/// Wall time spent per stage (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageTimes {
    /// Simulator steps (physics, rendering, laser).
    pub sim_s: f64,
    /// Tag detection.
    pub detect_s: f64,
    /// Localizers and filters.
    pub estimate_s: f64,
    /// Map refinements (absent when none ran).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub refine_s: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Vision + estimation for the configured methods, fed with odometry and camera frames.
pub struct Estimator {
    pub(super) detector: Option<Detector>,
    /// Whether a method localizes on fitted corners (the frame's tags are then fitted).
    pub(super) fit_corners: bool,
    methods: Vec<Method>,
    odometry_only: Option<Ekf>,
    /// Wall time spent so far in detection and in estimation (s).
    pub times: StageTimes,
}

/// Most detector threads the pipeline asks for (the detector's parallel stages gain little
/// past a few threads at 640x480).
const PIPELINE_DETECTOR_THREADS: usize = 4;

/// The detector configuration for a map: AprilTag 3's defaults with the map's families, on
/// as many threads as the machine has (up to [`PIPELINE_DETECTOR_THREADS`]; the detections
/// do not depend on the thread count), without the corner fit: the thesis method keeps
/// AprilTag 3's corners, and the tagnav method's fit runs on the found tags
/// ([`tagnav_vision::fit_detection_corners`]).
pub fn detector_config_for(map: &TagMap) -> DetectorConfig {
    let mut families: Vec<TagFamilyKind> = Vec::new();
    for t in map.tags() {
        if !families.contains(&t.family) {
            families.push(t.family);
        }
    }
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, PIPELINE_DETECTOR_THREADS);
    DetectorConfig {
        families,
        threads,
        refine_corners: false,
        ..DetectorConfig::default()
    }
}

impl Estimator {
    /// Builds the comparison ([`EstimatorConfig::comparison`]) for a map, camera and robot.
    /// `start` is the known initial pose, used only by the odometry-only trajectory (the
    /// filters localize globally). `detector`: `None` for a camera that delivers
    /// detections (geometric).
    pub fn new(
        map: TagMap,
        camera: CameraModel,
        robot: RobotConfig,
        detector: Option<DetectorConfig>,
        start: Se2,
    ) -> Result<Estimator, PipelineError> {
        Estimator::with_config(
            map,
            camera,
            robot,
            detector,
            start,
            &EstimatorConfig::comparison(),
        )
    }

    /// Builds the methods and filters `config` names (see [`Estimator::new`]).
    pub fn with_config(
        map: TagMap,
        camera: CameraModel,
        robot: RobotConfig,
        detector: Option<DetectorConfig>,
        start: Se2,
        config: &EstimatorConfig,
    ) -> Result<Estimator, PipelineError> {
        let methods = config
            .methods
            .iter()
            .map(|m| -> Result<Method, PipelineError> {
                Ok(Method {
                    name: m.name,
                    localizer: Localizer::new(map.clone(), camera, robot, m.localizer)?,
                    more_localizers: Vec::new(),
                    ekf: Ekf::new(m.ekf, robot)?,
                    pixel_noise: m
                        .adapt_pixel_noise
                        .then(|| PixelNoise::for_config(&m.localizer))
                        .transpose()?,
                    corner_fit: m.corner_fit,
                    prior_ranking: m.prior_ranking,
                    refiner: m
                        .map_refiner
                        .map(|c| MethodRefiner::new(c, &map, camera, &robot))
                        .transpose()?,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let odometry_only = if config.odometry_only {
            let mut ekf = Ekf::new(EkfConfig::thesis(), robot)?;
            ekf.set_pose(0.0, start, nalgebra::Matrix3::identity() * 1e-9)?;
            Some(ekf)
        } else {
            None
        };
        let detector = detector.map(Detector::new).transpose()?;
        let fit_corners = methods.iter().any(|m| m.corner_fit);
        Ok(Estimator {
            detector,
            fit_corners,
            methods,
            odometry_only,
            times: StageTimes::default(),
        })
    }

    /// Every filter predicts with one odometry reading.
    pub fn odometry(&mut self, odometry: &Odometry) -> Result<(), PipelineError> {
        let started = Instant::now();
        for m in &mut self.methods {
            m.ekf.predict(odometry)?;
            if let Some(r) = &mut m.refiner {
                r.odometry(odometry);
            }
        }
        if let Some(ekf) = &mut self.odometry_only {
            ekf.predict(odometry)?;
        }
        self.times.estimate_s += started.elapsed().as_secs_f64();
        Ok(())
    }

    /// A known pose (a user's "2D Pose Estimate"): every method's filter is set there with
    /// `covariance` ([`Ekf::set_pose`]: localized, history dropped, odometry going on from
    /// its last reading); the odometry-only trajectory is not moved.
    pub fn set_pose(
        &mut self,
        stamp: f64,
        map_from_base: Se2,
        covariance: nalgebra::Matrix3<f64>,
    ) -> Result<(), PipelineError> {
        for m in &mut self.methods {
            m.ekf.set_pose(stamp, map_from_base, covariance)?;
        }
        Ok(())
    }

    /// A gap in the odometry, from `stamp` on: every method's filter restarts
    /// ([`Ekf::restart`]: unlocalized, re-initialised from the next measurement that may
    /// start it, its next reading only a reference) and the odometry-only trajectory holds
    /// its pose ([`Ekf::forget_odometry`]): neither propagates over the gap with odometry
    /// that does not cover it.
    pub fn odometry_gap(&mut self, stamp: f64) -> Result<(), PipelineError> {
        for m in &mut self.methods {
            m.ekf.restart(stamp)?;
            if let Some(r) = &mut m.refiner {
                r.gap();
            }
        }
        if let Some(ekf) = &mut self.odometry_only {
            ekf.forget_odometry();
        }
        Ok(())
    }

    /// One camera frame: detect the tags in `image` (and add `injected` detections: a
    /// geometric camera's, or the false-tags fault's), localize with every method, fuse.
    pub fn frame(
        &mut self,
        stamp: f64,
        image: Option<&GrayImage>,
        injected: Option<&[Detection]>,
    ) -> Result<FrameResult, PipelineError> {
        // vision
        let started = Instant::now();
        let tags = detect_frame(self.detector.as_mut(), image, injected, self.fit_corners)?;
        self.times.detect_s += started.elapsed().as_secs_f64();
        // estimation
        self.fuse(stamp, tags)
    }

    /// Estimation for one frame's tags: every method localizes on the same detections
    /// (the fitted ones for a method with `corner_fit`) and fuses.
    pub(super) fn fuse(
        &mut self,
        stamp: f64,
        tags: FrameTags,
    ) -> Result<FrameResult, PipelineError> {
        self.fuse_from(0, stamp, tags)
    }

    /// [`Estimator::fuse`] for camera `camera`'s frame (its calibration and mount).
    fn fuse_from(
        &mut self,
        camera: usize,
        stamp: f64,
        tags: FrameTags,
    ) -> Result<FrameResult, PipelineError> {
        let detected = Instant::now();
        let mut refine_s = 0.0;
        let mut out = Vec::with_capacity(self.methods.len());
        for m in &mut self.methods {
            let localizer = match camera.checked_sub(1) {
                None => &mut m.localizer,
                Some(k) => m
                    .more_localizers
                    .get_mut(k)
                    .ok_or(PipelineError::NoSuchCamera { camera })?,
            };
            if let Some(noise) = &m.pixel_noise {
                localizer.set_pixel_sigma(noise.sigma())?;
            }
            let detections = match (&tags.fitted, m.corner_fit) {
                (Some(fitted), true) => fitted,
                _ => &tags.found,
            };
            let prior = m.ekf.belief();
            let prior = m.prior_ranking.then_some(&prior);
            let measurement = localizer.localize_near(stamp, detections, prior);
            let heading_aided = match (&measurement, prior) {
                (Some(z), Some(b)) => localizer.localize_with_heading(z, detections, b),
                _ => None,
            };
            let mut outcome = None;
            if let Some(z) = &measurement {
                if let Some(noise) = &mut m.pixel_noise {
                    noise.add(z);
                }
                // the filter's mount and time states are the robot's own camera's
                outcome = Some(if camera == 0 {
                    m.ekf.update(z)?
                } else {
                    m.ekf.update_other_camera(z)?
                });
            }
            // the map refined on the data so far, for the next frame on
            if let (Some(r), 0) = (&mut m.refiner, camera) {
                let started = Instant::now();
                if let Some(map) = r.frame(stamp, detections) {
                    m.localizer.set_map(map);
                    if m.ekf.belief().status == tagnav_core::LocalizationStatus::Unlocalized {
                        if let Some((at, pose, cov)) = r.start() {
                            m.ekf.set_pose(at, pose, cov)?;
                            r.started_filter();
                        }
                    }
                }
                refine_s += started.elapsed().as_secs_f64();
            }
            out.push(MethodFrame {
                measurement,
                heading_aided,
                outcome,
            });
        }
        self.times.estimate_s += detected.elapsed().as_secs_f64() - refine_s;
        self.times.refine_s += refine_s;
        Ok(FrameResult {
            stamp,
            detections: tags.found,
            methods: out,
            camera,
        })
    }

    /// Adds a camera of the same robot (a multi-camera rig): its calibration and the
    /// robot with its mount (`base_from_camera`); its frames ([`Estimator::frame_from`])
    /// are localized with them and fused into the same filters. Returns its index (1 for
    /// the first added).
    pub fn add_camera(
        &mut self,
        camera: CameraModel,
        robot: RobotConfig,
    ) -> Result<usize, PipelineError> {
        for m in &mut self.methods {
            let l = Localizer::new(
                m.localizer.map().clone(),
                camera,
                robot,
                *m.localizer.config(),
            )?;
            m.more_localizers.push(l);
        }
        Ok(self.methods.first().map_or(0, |m| m.more_localizers.len()))
    }

    /// [`Estimator::frame`] for a frame of camera `camera` (0: the estimator's own; `k`:
    /// the `k`-th [`Estimator::add_camera`]).
    pub fn frame_from(
        &mut self,
        camera: usize,
        stamp: f64,
        image: Option<&GrayImage>,
        injected: Option<&[Detection]>,
    ) -> Result<FrameResult, PipelineError> {
        let started = Instant::now();
        let tags = detect_frame(self.detector.as_mut(), image, injected, self.fit_corners)?;
        self.times.detect_s += started.elapsed().as_secs_f64();
        self.fuse_from(camera, stamp, tags)
    }

    /// How many methods run.
    pub fn method_count(&self) -> usize {
        self.methods.len()
    }

    /// Method `k`'s belief (configured order), `None` past the last method.
    pub fn belief(&self, k: usize) -> Option<Belief> {
        self.methods.get(k).map(|m| m.ekf.belief())
    }

    /// The filters' beliefs, in the configured order.
    pub fn beliefs(&self) -> impl Iterator<Item = Belief> + '_ {
        self.methods.iter().map(|m| m.ekf.belief())
    }

    /// The odometry-only pose (dead reckoning from the start), if configured.
    pub fn odometry_pose(&self) -> Option<Se2> {
        self.odometry_only
            .as_ref()
            .map(|e| e.belief().map_from_base)
    }

    /// Method `k`'s estimated calibration (configured order), `None` past the last method.
    pub fn calibration(&self, k: usize) -> Option<Calibration> {
        self.methods.get(k).map(|m| m.ekf.calibration())
    }

    /// Per method name, the calibration its filter estimated so far with the true values
    /// beside it (methods that estimate none left out).
    pub fn calibration_reports(
        &self,
        truth: &CalibrationTruth,
    ) -> std::collections::BTreeMap<String, CalibrationReport> {
        self.methods
            .iter()
            .filter_map(|m| {
                CalibrationReport::new(&m.ekf.calibration(), truth).map(|r| (m.name.to_string(), r))
            })
            .collect()
    }

    /// Per method with a map refiner (configured order): its name and refiner (what its
    /// refinements did, the last one that gave a map, the given map).
    pub fn refinements(&self) -> Vec<(&'static str, &MethodRefiner)> {
        self.methods
            .iter()
            .filter_map(|m| Some((m.name, m.refiner.as_ref()?)))
            .collect()
    }

    /// Per method with a map refiner, its `metrics.json` report, the maps compared with the
    /// true tags `truth` when known (a simulation).
    pub fn map_refinement_reports(
        &self,
        truth: Option<&TagMap>,
    ) -> std::collections::BTreeMap<String, MapRefinementReport> {
        self.refinements()
            .into_iter()
            .map(|(name, r)| {
                let report = MapRefinementReport::new(r.summary(), r.last(), r.prior(), truth);
                (name.to_string(), report)
            })
            .collect()
    }

    /// The filters' counters, in the configured order.
    pub fn ekf_stats(&self) -> Vec<EkfStats> {
        self.methods.iter().map(|m| m.ekf.stats()).collect()
    }
}

/// Vision: the tags the detector finds in `image` (none without a detector or an image),
/// then the `injected` ones (a geometric camera's, or the false-tags fault's); with `fit`,
/// also the detected tags after the corner fit (the fit runs only on found tags, so its
/// cost scales with tags, not pixels; injected ones have no image to be fitted to).
pub(super) fn detect_frame(
    detector: Option<&mut Detector>,
    image: Option<&GrayImage>,
    injected: Option<&[Detection]>,
    fit: bool,
) -> Result<FrameTags, VisionError> {
    let mut found = match (image, detector) {
        (Some(img), Some(det)) => det.detect(img)?,
        _ => Vec::new(),
    };
    let fitted = match image {
        Some(img) if fit => Some(
            found
                .iter()
                .map(|d| match d.corner_covariance {
                    // already fitted by the detector (`refine_corners: true`)
                    Some(_) => d.clone(),
                    None => {
                        tagnav_vision::fit_detection_corners(d, img).unwrap_or_else(|| d.clone())
                    }
                })
                .collect::<Vec<_>>(),
        ),
        _ => None,
    };
    let injected = injected.unwrap_or_default();
    found.extend(injected.iter().cloned());
    let fitted = fitted.map(|mut f| {
        f.extend(injected.iter().cloned());
        f
    });
    Ok(FrameTags { found, fitted })
}
