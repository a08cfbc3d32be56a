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

use crate::pipeline::{detector_config_for, Estimator, RunLog};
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

/// Runs a recording's events through vision and estimation; `progress(frames done)` after
/// every frame.
pub fn localize(
    setup: &RecordingSetup,
    source: &mut dyn RecordingSource,
    mut progress: impl FnMut(usize),
) -> Result<LocalizedRecording, ScenarioError> {
    let started = Instant::now();
    let detector = detector_config_for(&setup.map);
    let max_pixels = detector.max_pixels;
    let mut detector = Some(detector);
    let mut est: Option<Estimator> = None;
    let mut log = RunLog::default();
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
                    log.record_step(t, e);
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
        close_step_before(&mut open_step, arrival, &mut log, e);
        let img = image.as_ref().map(|i| i.load(max_pixels)).transpose()?;
        let r = e.frame(stamp, img.as_deref(), detections.as_deref())?;
        log.record_frame(&r);
        frame_done(&mut log, e, &mut span, stamp, readings);
        frames += 1;
        progress(frames);
    }
    let est = match est {
        Some(e) => e,
        None => new_estimator(detector.take(), None)?,
    };
    if let Some(t) = open_step {
        log.record_step(t, &est);
    }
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
fn close_step_before(open_step: &mut Option<f64>, arrival: f64, log: &mut RunLog, est: &Estimator) {
    if let Some(t) = open_step.filter(|t| arrival > *t) {
        log.record_step(t, est);
        *open_step = None;
    }
}

/// After a frame: its stamp extends the span; without odometry so far, the step is logged
/// at the frame.
fn frame_done(log: &mut RunLog, est: &Estimator, span: &mut Span, stamp: f64, readings: usize) {
    span.first_frame.get_or_insert(stamp);
    span.last_frame = Some(stamp);
    if readings == 0 {
        log.record_step(stamp, est);
    }
}
