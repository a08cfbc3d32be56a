//! Localizing a recording (`tagnav localize`): its sensor events through the [`Estimator`].
//!
//! Any [`RecordingSource`] (a folder, a ROS 2 bag) feeds the same loop, event by event in
//! the order the source gives:
//! - an odometry reading propagates the filters and opens a step at its stamp `t_k`;
//! - a frame's image is read, the tags detected, both methods localize and fuse;
//! - detections made elsewhere skip the detector.
//!
//! A step is logged (the estimates at `t_k`) once everything that arrived by `t_k` is
//! processed: at the next reading, or before the first frame that arrived after `t_k`.
//!
//! A recording without odometry logs a step after every frame instead. So a recording that
//! `tagnav sim --export-recording` wrote gives the figures of the run itself.

use crate::pipeline::{detector_config_for, Estimator, FrameResult, RunLog, RunObserver};
use crate::scenarios::{metrics_of, Metrics, MetricsHead, ScenarioError};
use std::time::Instant;
use tagnav_core::{Se2, Trajectory};
use tagnav_io::{RecordingSetup, RecordingSource, SensorEvent};

/// A localized recording.
pub struct LocalizedRecording {
    /// What was recorded (truth = the recording's ground truth, or empty).
    pub log: RunLog,
    /// Figures (against the ground truth, when given).
    pub metrics: Metrics,
    /// Number of odometry readings replayed.
    pub odometry_readings: usize,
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

/// The log, and whoever else watches the run (a results bag).
struct Recorder<'a> {
    log: RunLog,
    observer: Option<&'a mut dyn RunObserver>,
}

impl Recorder<'_> {
    /// Logs the estimates of a step.
    fn step(&mut self, time: f64, est: &Estimator) -> Result<(), ScenarioError> {
        self.log.record_step(time, est);
        if let Some(o) = self.observer.as_mut() {
            o.step(time, est)?;
        }
        Ok(())
    }

    /// Logs a frame's results.
    fn frame(
        &mut self,
        image: Option<&tagnav_core::GrayImage>,
        result: &FrameResult,
    ) -> Result<(), ScenarioError> {
        self.log.record_frame(result);
        if let Some(o) = self.observer.as_mut() {
            o.frame(image, result)?;
        }
        Ok(())
    }
}

/// Runs a recording's events through vision and estimation; `progress(frames done)` after
/// every frame; `observer` (a results bag) sees every frame and step as it is logged.
pub fn localize(
    setup: &RecordingSetup,
    source: &mut dyn RecordingSource,
    observer: Option<&mut dyn RunObserver>,
    mut progress: impl FnMut(usize),
) -> Result<LocalizedRecording, ScenarioError> {
    let started = Instant::now();
    let detector = detector_config_for(&setup.map);
    let max_pixels = detector.max_pixels;
    let mut detector = Some(detector);
    let mut est: Option<Estimator> = None;
    let mut rec = Recorder {
        log: RunLog::default(),
        observer,
    };
    let mut span = Span::default();
    let (mut frames, mut readings) = (0, 0);
    // The reading whose step is open (logged when the next reading or the end comes).
    let mut open_step: Option<f64> = None;
    // Both methods on the recording's setup, started from the true pose at the first
    // odometry reading (for the odometry-only trajectory).
    let new_estimator = |detector, first_odometry| {
        Estimator::new(
            setup.map.clone(),
            setup.camera,
            setup.robot,
            detector,
            start_pose(setup.truth.as_ref(), first_odometry),
        )
    };
    while let Some(event) = source.next_event() {
        let event = event?;
        // The estimator starts at the first event, from the first reading's true pose.
        let first_odometry = match &event {
            SensorEvent::Odometry(o) => Some(o.stamp),
            _ => None,
        };
        let e = match est.as_mut() {
            Some(e) => e,
            None => est.insert(new_estimator(detector.take(), first_odometry)?),
        };
        // Odometry steps the filters; a camera frame (an image to detect in, or the
        // detections themselves) is fused.
        let (stamp, arrival, image, detections) = match event {
            SensorEvent::Odometry(o) => {
                if let Some(t) = open_step.replace(o.stamp) {
                    rec.step(t, e)?;
                }
                e.odometry(&o)?;
                span.first_odometry.get_or_insert(o.stamp);
                span.last_odometry = Some(o.stamp);
                readings += 1;
                continue;
            }
            SensorEvent::Frame(f) => (f.stamp, f.arrival, Some(f.image), None),
            SensorEvent::Detections(d) => (d.stamp, d.stamp, None, Some(d.value)),
        };
        close_step_before(&mut open_step, arrival, &mut rec, e)?;
        let img = image.as_ref().map(|i| i.load(max_pixels)).transpose()?;
        let r = e.frame(stamp, img.as_deref(), detections.as_deref())?;
        rec.frame(img.as_deref(), &r)?;
        frame_done(&mut rec, e, &mut span, stamp, readings)?;
        frames += 1;
        progress(frames);
    }
    let est = match est {
        Some(e) => e,
        None => new_estimator(detector.take(), None)?,
    };
    if let Some(t) = open_step {
        rec.step(t, &est)?;
    }
    let mut log = rec.log;
    if readings == 0 {
        log.odometry.clear();
    }
    log.truth = setup
        .truth
        .as_ref()
        .map(Trajectory::to_pairs)
        .unwrap_or_default();
    let metrics = metrics_of(
        &log,
        MetricsHead {
            world: source.describe().name,
            driver: "recording".to_string(),
            seed: 0,
            duration_s: span.seconds(),
            wall_s: started.elapsed().as_secs_f64(),
            camera: "recording".to_string(),
            faults: Vec::new(),
            timing: est.times,
        },
    );
    Ok(LocalizedRecording {
        log,
        metrics,
        odometry_readings: readings,
    })
}

/// Logs the open step when a frame arrived after it (`arrival` > the step's stamp).
fn close_step_before(
    open_step: &mut Option<f64>,
    arrival: f64,
    rec: &mut Recorder<'_>,
    est: &Estimator,
) -> Result<(), ScenarioError> {
    if let Some(t) = open_step.filter(|t| arrival > *t) {
        rec.step(t, est)?;
        *open_step = None;
    }
    Ok(())
}

/// After a frame: its stamp extends the span; without odometry so far, the step is logged
/// at the frame.
fn frame_done(
    rec: &mut Recorder<'_>,
    est: &Estimator,
    span: &mut Span,
    stamp: f64,
    readings: usize,
) -> Result<(), ScenarioError> {
    span.first_frame.get_or_insert(stamp);
    span.last_frame = Some(stamp);
    if readings == 0 {
        rec.step(stamp, est)?;
    }
    Ok(())
}
