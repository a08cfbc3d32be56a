//! Localizing a recording (`tagnav localize`): its sensor events through the [`Estimator`].
//!
//! Any [`RecordingSource`] (a folder, a ROS 2 bag) feeds the same loop, event by event in
//! the order the source gives:
//! - an odometry reading propagates the filters and opens a step at its stamp `t_k`;
//! - a frame's image is read, the tags detected, both methods localize and fuse;
//! - detections made elsewhere skip the detector;
//! - a prior (a live node's `/initialpose`) sets every method's filter at that pose.
//!
//! A step is logged (the estimates at `t_k`) once everything that arrived by `t_k` is
//! processed: at the next reading, or before the first frame that arrived after `t_k`.
//!
//! A recording without odometry logs a step after every frame instead. So a recording that
//! `tagnav sim --export-recording` wrote gives the figures of the run itself.
//!
//! ## What is skipped, and what ends the run
//! Partial data is not lost: what cannot be used is reported (a warning, and counts in
//! [`Metrics`]) and the run goes on with the rest.
//! - **An odometry gap**: two readings more than [`ODOMETRY_GAP_S`] apart, or frames more
//!   than that past the last reading. Over the gap the frames are localized with tags
//!   alone: before each of them every filter restarts ([`Estimator::odometry_gap`]:
//!   unlocalized, re-initialised by the frame's measurement when it is precise enough), so
//!   no filter propagates over the gap with odometry that does not cover it, and the step is
//!   logged at the frame. The reading that ends the gap restarts the filters once more
//!   (the motion between the last frame of the gap and it is unknown) and is their new
//!   odometry reference. The odometry-only trajectory holds its pose over the gap. A
//!   reading that ends a hole is held back until the frames that arrived before it (the
//!   frames inside the hole, which a folder recording gives after it) are done. Frames up
//!   to [`ODOMETRY_GAP_S`] past the last reading are fused as the filter fuses any frame
//!   ahead of its odometry. Each gap is in [`Metrics::gaps`].
//! - **A bad frame**: an image that cannot be read or decoded, or whose size differs from
//!   the camera file's, is skipped; [`Metrics::skipped_frames`] counts them by reason.
//! - **A bad event**: an `Err` from [`RecordingSource::next_event`] is one event lost (see
//!   the trait's docs on how sources classify errors); it is reported and counted like a
//!   bad frame, and the stream goes on.
//! - The run fails (an error) only when it cannot do its job: a filter error, or no frame
//!   at all could be used although the recording had some.

use crate::pipeline::{detector_config_for, Estimator, RunLog, RunObserver};
use crate::scenarios::{metrics_of, Metrics, MetricsHead, ScenarioError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;
use tagnav_core::{Detection, Odometry, Se2, Trajectory};
use tagnav_estimation::ekf::DEFAULT_HISTORY_SECONDS;
use tagnav_io::{ImageSource, RecordingSetup, RecordingSource, SensorEvent};
use tagnav_vision::DetectorConfig;

/// The longest time (s) between two odometry readings, or from the last reading to a
/// frame, that the filters bridge: the filter's default history, since a frame further
/// ahead of the odometry is refused by the filter (its clock seems to disagree), and a late
/// frame cannot wait longer for the reading that covers it.
pub const ODOMETRY_GAP_S: f64 = DEFAULT_HISTORY_SECONDS;

/// Most warnings a replay keeps (the rest are counted in the metrics; a recording with
/// every frame bad would otherwise keep one line per frame).
pub const MAX_WARNINGS: usize = 50;

/// Reason of a frame whose image could not be read or decoded.
pub const SKIP_UNREADABLE: &str = "unreadable image";
/// Reason of a frame whose size differs from the camera file's.
pub const SKIP_SIZE: &str = "image size differs from the camera";
/// Reason of an event the source could not give.
pub const SKIP_EVENT: &str = "unreadable event";

/// A gap in the odometry, bridged with tags alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OdometryGap {
    /// Stamp of the last reading before the gap (s).
    pub from: f64,
    /// Stamp of the first reading after it, or of the last frame when the odometry ended
    /// before the frames (s).
    pub to: f64,
    /// The odometry's source (its file name).
    pub source: String,
    /// Frames localized with tags only inside the gap.
    pub frames: usize,
}

/// A localized recording.
pub struct LocalizedRecording {
    /// What was recorded (truth = the recording's ground truth, or empty).
    pub log: RunLog,
    /// Figures (against the ground truth, when given).
    pub metrics: Metrics,
    /// Number of odometry readings replayed.
    pub odometry_readings: usize,
    /// What was skipped or bridged, one line each (at most [`MAX_WARNINGS`], then a line
    /// saying how many more).
    pub warnings: Vec<String>,
}

/// The first and last stamps of a recording, for its duration: the odometry's span when it
/// has odometry, else the frames'; the last frame's stamp extends it.
#[derive(Default)]
struct Span {
    first_odometry: Option<f64>,
    last_odometry: Option<f64>,
    first_frame: Option<f64>,
    last_frame: Option<f64>,
}

impl Span {
    fn seconds(&self) -> f64 {
        let first = self.first_odometry.or(self.first_frame).unwrap_or(0.0);
        let last = self
            .last_odometry
            .into_iter()
            .chain(self.last_frame)
            .fold(first, f64::max);
        last - first
    }
}

/// The pose the odometry-only trajectory starts from: the true pose at the first odometry
/// reading when a ground truth is known (the first true pose for a recording that starts
/// with a frame), else the origin.
fn start_pose(truth: Option<&Trajectory>, first_odometry: Option<f64>) -> Se2 {
    let Some(gt) = truth.filter(|t| !t.is_empty()) else {
        return Se2::identity();
    };
    let i = match first_odometry {
        Some(t0) => gt.poses.partition_point(|p| p.stamp < t0).min(gt.len() - 1),
        None => 0,
    };
    gt.poses[i].value
}

/// An odometry gap not yet closed.
struct OpenGap {
    /// The last reading before it.
    from: f64,
    /// The reading that ends it, held back while the frames inside the gap come.
    pending: Option<Odometry>,
    /// Frames localized inside it.
    frames: usize,
}

/// The replay's state between events.
struct Replay<'a> {
    setup: &'a RecordingSetup,
    methods: crate::pipeline::EstimatorConfig,
    detector: Option<DetectorConfig>,
    max_pixels: usize,
    est: Option<Estimator>,
    log: RunLog,
    span: Span,
    frames: usize,
    readings: usize,
    /// The reading whose step is open (logged when the next reading or the end comes).
    open_step: Option<f64>,
    last_reading: Option<f64>,
    gap: Option<OpenGap>,
    gaps: Vec<OdometryGap>,
    odometry_source: String,
    skipped: BTreeMap<String, usize>,
    warnings: Vec<String>,
    warnings_dropped: usize,
    /// Whoever else watches the run (a results bag).
    observer: Option<&'a mut dyn RunObserver>,
}

/// Runs a recording's events through vision and estimation; `progress(frames done)` after
/// every frame (skipped ones included); `observer` (a results bag) sees every frame and
/// step as it is logged. See the module docs for what is skipped.
pub fn localize<'a>(
    setup: &'a RecordingSetup,
    source: &mut dyn RecordingSource,
    observer: Option<&'a mut dyn RunObserver>,
    progress: impl FnMut(usize),
) -> Result<LocalizedRecording, ScenarioError> {
    localize_spilling(setup, source, observer, None, progress)
}

/// [`localize`], the log's trajectories spilling to temporary files in `spill_dir` (the
/// output folder; see [`RunLog::spill_to`]) so that a long recording's memory does not
/// grow with its length.
pub fn localize_spilling<'a>(
    setup: &'a RecordingSetup,
    source: &mut dyn RecordingSource,
    observer: Option<&'a mut dyn RunObserver>,
    spill_dir: Option<&std::path::Path>,
    progress: impl FnMut(usize),
) -> Result<LocalizedRecording, ScenarioError> {
    localize_with(
        setup,
        source,
        observer,
        spill_dir,
        &crate::pipeline::EstimatorConfig::comparison(),
        progress,
    )
}

/// [`localize_spilling`] with the methods `methods` names (the comparison with the tagnav
/// method refining its map, say: `localize --refine-map`).
pub fn localize_with<'a>(
    setup: &'a RecordingSetup,
    source: &mut dyn RecordingSource,
    observer: Option<&'a mut dyn RunObserver>,
    spill_dir: Option<&std::path::Path>,
    methods: &crate::pipeline::EstimatorConfig,
    mut progress: impl FnMut(usize),
) -> Result<LocalizedRecording, ScenarioError> {
    let started = Instant::now();
    let detector = detector_config_for(&setup.map);
    let mut r = Replay {
        setup,
        methods: methods.clone(),
        max_pixels: detector.max_pixels,
        detector: Some(detector),
        est: None,
        log: RunLog::default(),
        span: Span::default(),
        frames: 0,
        readings: 0,
        open_step: None,
        last_reading: None,
        gap: None,
        gaps: Vec::new(),
        odometry_source: source.odometry_source(),
        skipped: BTreeMap::new(),
        warnings: Vec::new(),
        warnings_dropped: 0,
        observer,
    };
    if let Some(dir) = spill_dir {
        tagnav_io::create_dir(dir)?;
        r.log.spill_to(dir);
    }
    let mut seen = 0;
    while let Some(event) = source.next_event() {
        match event {
            Err(e) => {
                r.skip(SKIP_EVENT, format!("skipped an event: {e}"));
                continue;
            }
            Ok(SensorEvent::Odometry(o)) => r.reading(o)?,
            Ok(SensorEvent::Frame(f)) => {
                r.frame(f.camera, f.stamp, f.arrival, Some(&f.image), None)?
            }
            Ok(SensorEvent::Detections(d)) => r.frame(0, d.stamp, d.stamp, None, Some(&d.value))?,
            Ok(SensorEvent::Prior(p)) => r.prior(&p)?,
        }
        if r.frames + r.skipped_frames() > seen {
            seen = r.frames + r.skipped_frames();
            progress(seen);
        }
    }
    // what the source itself skipped (a bag's undecodable messages, where it was cut)
    for w in source.take_warnings() {
        r.warn(w);
    }
    r.finish(source.describe().name, started)
}

impl Replay<'_> {
    /// Builds the estimator at the first event (from the first reading's true pose).
    fn ensure_estimator(&mut self, first_odometry: Option<f64>) -> Result<(), ScenarioError> {
        if self.est.is_none() {
            let mut est = Estimator::with_config(
                self.setup.map.clone(),
                self.setup.camera,
                self.setup.robot,
                self.detector.take(),
                start_pose(self.setup.truth.as_ref(), first_odometry),
                &self.methods,
            )?;
            for (camera, base_from_camera) in &self.setup.more_cameras {
                est.add_camera(
                    *camera,
                    tagnav_core::RobotConfig {
                        base_from_camera: *base_from_camera,
                        ..self.setup.robot
                    },
                )?;
            }
            self.est = Some(est);
        }
        Ok(())
    }

    /// The estimator (built if no event came yet).
    fn estimator(&mut self) -> Result<&mut Estimator, ScenarioError> {
        self.ensure_estimator(None)?;
        self.est
            .as_mut()
            .ok_or_else(|| ScenarioError::Invalid("no estimator".to_string()))
    }

    /// Logs the estimates at `t`.
    fn record_step(&mut self, t: f64) -> Result<(), ScenarioError> {
        self.ensure_estimator(None)?;
        if let Some(e) = &self.est {
            self.log.record_step(t, e);
            if let Some(o) = self.observer.as_mut() {
                o.step(t, e)?;
            }
        }
        Ok(())
    }

    fn skipped_frames(&self) -> usize {
        self.skipped.values().sum()
    }

    fn warn(&mut self, message: String) {
        if self.warnings.len() < MAX_WARNINGS {
            self.warnings.push(message);
        } else {
            self.warnings_dropped += 1;
        }
    }

    fn skip(&mut self, reason: &str, message: String) {
        *self.skipped.entry(reason.to_string()).or_insert(0) += 1;
        self.warn(message);
    }

    /// An odometry reading: closes a gap, opens one (a hole seen at its end), or steps the
    /// filters.
    fn reading(&mut self, o: Odometry) -> Result<(), ScenarioError> {
        if self.gap.is_some() {
            self.close_gap(o.stamp)?;
            return self.feed(o);
        }
        if let Some(t) = self.last_reading.filter(|t| o.stamp - t > ODOMETRY_GAP_S) {
            // The frames inside the hole arrived before this reading and come after it.
            self.ensure_estimator(Some(o.stamp))?;
            if let Some(step) = self.open_step.take() {
                self.record_step(step)?;
            }
            self.gap = Some(OpenGap {
                from: t,
                pending: Some(o),
                frames: 0,
            });
            return Ok(());
        }
        self.feed(o)
    }

    /// A pose given from outside (a user's "2D Pose Estimate"): every method's filter is
    /// set there ([`Estimator::set_pose`]); the next step logs it.
    fn prior(&mut self, p: &tagnav_io::PosePrior) -> Result<(), ScenarioError> {
        self.estimator()?
            .set_pose(p.stamp, p.map_from_base, p.covariance)?;
        if let (Some(o), Some(e)) = (self.observer.as_mut(), &self.est) {
            o.prior(p, e)?;
        }
        Ok(())
    }

    /// Steps the filters with a reading.
    fn feed(&mut self, o: Odometry) -> Result<(), ScenarioError> {
        self.ensure_estimator(Some(o.stamp))?;
        if let Some(t) = self.open_step.replace(o.stamp) {
            self.record_step(t)?;
        }
        self.estimator()?.odometry(&o)?;
        self.span.first_odometry.get_or_insert(o.stamp);
        self.span.last_odometry = Some(o.stamp);
        self.last_reading = Some(o.stamp);
        self.readings += 1;
        Ok(())
    }

    /// Ends the open gap at `to` (a reading's stamp): the filters restart there, and the
    /// held-back reading (if any) becomes their reference.
    fn close_gap(&mut self, to: f64) -> Result<(), ScenarioError> {
        let Some(gap) = self.gap.take() else {
            return Ok(());
        };
        let to = gap.pending.as_ref().map_or(to, |p| p.stamp);
        self.estimator()?.odometry_gap(to)?;
        self.record_gap(gap.from, to, gap.frames);
        match gap.pending {
            Some(p) => self.feed(p),
            None => Ok(()),
        }
    }

    fn record_gap(&mut self, from: f64, to: f64, frames: usize) {
        self.warn(format!(
            "{}: no odometry from {from:.3} s to {to:.3} s ({:.3} s, more than {ODOMETRY_GAP_S} s): \
             {frames} frames localized with tags alone",
            self.odometry_source,
            to - from
        ));
        self.gaps.push(OdometryGap {
            from,
            to,
            source: self.odometry_source.clone(),
            frames,
        });
    }

    /// A camera frame (an image to detect in, or detections made elsewhere).
    fn frame(
        &mut self,
        camera_index: usize,
        stamp: f64,
        arrival: f64,
        image: Option<&ImageSource>,
        detections: Option<&[Detection]>,
    ) -> Result<(), ScenarioError> {
        // A frame at or after the reading that ends a hole is past the hole.
        let past_hole = self
            .gap
            .as_ref()
            .and_then(|g| g.pending.as_ref())
            .is_some_and(|p| stamp >= p.stamp);
        if past_hole {
            self.close_gap(stamp)?;
        }
        // Frames too far past the last reading open a gap.
        if let Some(t) = self.last_reading.filter(|t| stamp > t + ODOMETRY_GAP_S) {
            if self.gap.is_none() {
                self.gap = Some(OpenGap {
                    from: t,
                    pending: None,
                    frames: 0,
                });
            }
        }
        self.ensure_estimator(None)?;
        if let Some(t) = self.open_step.filter(|t| arrival > *t) {
            self.record_step(t)?;
            self.open_step = None;
        }
        let img = match image.map(|i| i.load(self.max_pixels)).transpose() {
            Ok(img) => img,
            Err(err) => {
                self.skip(SKIP_UNREADABLE, format!("skipped a frame: {err}"));
                return Ok(());
            }
        };
        let Some(camera) = camera_index
            .checked_sub(1)
            .map_or(Some(self.setup.camera), |k| {
                self.setup.more_cameras.get(k).map(|c| c.0)
            })
        else {
            self.skip(
                SKIP_EVENT,
                format!("skipped a frame at {stamp:.3} s of camera {camera_index}, which the setup does not have"),
            );
            return Ok(());
        };
        if let Some(i) = img.as_deref() {
            if i.width() != camera.width as usize || i.height() != camera.height as usize {
                let name = match image {
                    Some(ImageSource::File(p)) => p.display().to_string(),
                    _ => format!("frame at {stamp:.3} s"),
                };
                self.skip(
                    SKIP_SIZE,
                    format!(
                        "{name}: skipped: image is {}x{}, the camera file says {}x{}",
                        i.width(),
                        i.height(),
                        camera.width,
                        camera.height
                    ),
                );
                return Ok(());
            }
        }
        let in_gap = self.gap.is_some();
        let e = self.estimator()?;
        if in_gap {
            // Tags alone: no filter carries anything over the gap to this frame.
            e.odometry_gap(stamp)?;
        }
        let result = e.frame_from(camera_index, stamp, img.as_deref(), detections)?;
        self.log.record_frame(&result);
        if let Some(o) = self.observer.as_mut() {
            o.frame(img.as_deref(), &result)?;
            if let Some(e) = &self.est {
                o.fused(&result, e)?;
            }
        }
        self.span.first_frame.get_or_insert(stamp);
        self.span.last_frame = Some(stamp);
        if self.readings == 0 || in_gap {
            self.record_step(stamp)?;
        }
        if let Some(g) = &mut self.gap {
            g.frames += 1;
        }
        self.frames += 1;
        Ok(())
    }

    /// The end of the stream: the open gap and step are closed, the figures computed.
    fn finish(
        mut self,
        name: String,
        started: Instant,
    ) -> Result<LocalizedRecording, ScenarioError> {
        if let Some(gap) = self.gap.take() {
            match gap.pending {
                Some(_) => {
                    self.gap = Some(gap);
                    self.close_gap(f64::NAN)?;
                }
                None => {
                    let to = self.span.last_frame.unwrap_or(gap.from);
                    self.record_gap(gap.from, to, gap.frames);
                }
            }
        }
        let skipped = self.skipped_frames();
        if self.frames == 0 && skipped > 0 {
            let first = self.warnings.first().cloned().unwrap_or_default();
            return Err(ScenarioError::Invalid(format!(
                "no frame of the recording could be used ({skipped} skipped; the first: {first})"
            )));
        }
        if let Some(t) = self.open_step.take() {
            self.record_step(t)?;
        }
        let timing = self.estimator()?.times;
        let calibration = self
            .estimator()?
            .calibration_reports(&crate::calibration::CalibrationTruth::default());
        // a recording has no true tags: what the refinements did, and the tags flagged
        let map_refinement = self.estimator()?.map_refinement_reports(None);
        if self.readings == 0 {
            self.log.odometry.clear();
        }
        self.log.truth = self
            .setup
            .truth
            .as_ref()
            .map(Trajectory::to_pairs)
            .unwrap_or_default()
            .into();
        let mut metrics = metrics_of(
            &self.log,
            MetricsHead {
                world: name,
                driver: "recording".to_string(),
                seed: 0,
                duration_s: self.span.seconds(),
                wall_s: started.elapsed().as_secs_f64(),
                camera: "recording".to_string(),
                faults: Vec::new(),
                timing,
            },
        );
        metrics.gaps = self.gaps;
        metrics.calibration = calibration;
        metrics.map_refinement = map_refinement;
        metrics.skipped_frames = self.skipped;
        if self.warnings_dropped > 0 {
            self.warnings.push(format!(
                "... and {} more warnings (counted in metrics.json)",
                self.warnings_dropped
            ));
        }
        Ok(LocalizedRecording {
            log: self.log,
            metrics,
            odometry_readings: self.readings,
            warnings: self.warnings,
        })
    }
}
