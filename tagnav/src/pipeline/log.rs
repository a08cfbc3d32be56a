//! What a run produced, kept for the figures: the ground truth, the odometry-only
//! trajectory and, per method, the tag-only poses, the filter's poses and statuses.
//!
//! Each trajectory is a [`Series`]: in memory by default; with a spill folder
//! ([`RunLog::spill_to`], the run's output folder) the per-step series are streamed to
//! temporary files there as the run goes, so a long run's memory does not grow with its
//! length (see [`super::series`]).

use std::path::Path;
use tagnav_core::{LocalizationStatus, Se2};
use tagnav_estimation::ekf::UpdateOutcome;

use super::series::Series;
use super::{Estimator, FrameResult};

/// Most steps [`RunLog::reserve`] reserves room for: 4 M steps (7.7 h at 150 Hz, about
/// 130 MB per series); longer runs grow their series as they go. A spilling log reserves
/// no more than a series' tail.
pub const MAX_RESERVED_STEPS: usize = 1 << 22;

/// One method's recorded outputs.
#[derive(Debug, Clone, Default)]
pub struct MethodLog {
    /// Tag-only poses, at their frames' stamps.
    pub tag_only: Series,
    /// Filter beliefs after each odometry step, once localized.
    pub ekf: Series,
    /// The filter's status at the first step and at each step where it changed (a run of
    /// hours keeps a handful of entries, not one per step).
    pub status: Vec<(f64, LocalizationStatus)>,
    /// Measurements rejected by the filter's gate.
    pub rejected: usize,
    /// Re-initialisations (kidnap recoveries).
    pub reinitialized: usize,
}

/// Everything a run produced. Figures are computed from these trajectories against the
/// ground truth by timestamp association, as `tagnav eval` (evo) does on the TUM files.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// Ground truth: the pose after each step and at each frame's stamp, in time order,
    /// one per stamp.
    pub truth: Series,
    /// Odometry-only pose after each odometry step (empty when not configured).
    pub odometry: Series,
    /// Per method, in the estimator's order ([`super::METHODS`] for the comparison).
    pub methods: Vec<MethodLog>,
    /// Camera frames processed.
    pub frames: usize,
    /// Frames in which at least one tag was detected.
    pub frames_with_tags: usize,
    /// Steps on which the robot touched something.
    pub collisions: usize,
    /// Where the series spill (see [`RunLog::spill_to`]).
    spill_dir: Option<std::path::PathBuf>,
}

impl RunLog {
    /// An empty log for an estimator's methods.
    pub fn for_estimator(estimator: &Estimator) -> RunLog {
        let mut log = RunLog::default();
        log.ensure_methods(estimator.method_count());
        log
    }

    /// Streams the series to temporary files in `dir` (removed when the log is dropped)
    /// once they are longer than a few seconds of a run, instead of holding them whole.
    pub fn spill_to(&mut self, dir: &Path) {
        self.spill_dir = Some(dir.to_path_buf());
        for s in self.series_mut() {
            s.spill_to(dir);
        }
    }

    fn series_mut(&mut self) -> impl Iterator<Item = &mut Series> {
        [&mut self.truth, &mut self.odometry].into_iter().chain(
            self.methods
                .iter_mut()
                .flat_map(|m| [&mut m.tag_only, &mut m.ekf]),
        )
    }

    /// Every series of the log, in the order truth, odometry, each method's tag-only and
    /// filtered poses.
    pub fn series(&self) -> impl Iterator<Item = &Series> {
        [&self.truth, &self.odometry]
            .into_iter()
            .chain(self.methods.iter().flat_map(|m| [&m.tag_only, &m.ekf]))
    }

    /// Every read of a spilled series succeeded (call before the figures are final); else
    /// the first error.
    pub fn check(&self) -> std::io::Result<()> {
        self.series().try_for_each(Series::check)
    }

    /// Why a series stopped spilling (its folder could not be written), if one did.
    pub fn spill_note(&self) -> Option<&str> {
        self.series().find_map(Series::spill_note)
    }

    /// One [`MethodLog`] per method, at least `n` (a default log grows on first use).
    fn ensure_methods(&mut self, n: usize) {
        if self.methods.len() < n {
            let dir = self.spill_dir.clone();
            self.methods.resize_with(n, || {
                let mut m = MethodLog::default();
                if let Some(d) = &dir {
                    m.tag_only.spill_to(d);
                    m.ekf.spill_to(d);
                }
                m
            });
        }
    }

    /// Records one frame's results.
    pub fn record_frame(&mut self, frame: &FrameResult) {
        self.ensure_methods(frame.methods.len());
        self.frames += 1;
        if !frame.detections.is_empty() {
            self.frames_with_tags += 1;
        }
        for (log, m) in self.methods.iter_mut().zip(&frame.methods) {
            if let Some(z) = &m.measurement {
                log.tag_only.push(frame.stamp, z.map_from_base);
            }
            match m.outcome {
                Some(UpdateOutcome::Rejected { .. }) => log.rejected += 1,
                Some(UpdateOutcome::Reinitialized) => log.reinitialized += 1,
                _ => {}
            }
        }
    }

    /// Records the estimates after one odometry step.
    pub fn record_step(&mut self, time: f64, estimator: &Estimator) {
        self.ensure_methods(estimator.method_count());
        if let Some(pose) = estimator.odometry_pose() {
            self.odometry.push(time, pose);
        }
        for (log, b) in self.methods.iter_mut().zip(estimator.beliefs()) {
            if log.status.last().map(|s| s.1) != Some(b.status) {
                log.status.push((time, b.status));
            }
            if b.status != LocalizationStatus::Unlocalized {
                log.ekf.push(time, b.map_from_base);
            }
        }
    }

    /// Reserves room for `steps` more steps and `frames` more frames (a simulated run knows
    /// its length), so the per-step series do not grow by doubling past what they hold;
    /// at most [`MAX_RESERVED_STEPS`] steps are reserved.
    pub fn reserve(&mut self, steps: usize, frames: usize) {
        let steps = steps.min(MAX_RESERVED_STEPS);
        let frames = frames.min(steps);
        self.truth.reserve(steps + frames);
        self.odometry.reserve(steps);
        for m in &mut self.methods {
            m.ekf.reserve(steps);
            m.tag_only.reserve(frames);
        }
    }

    /// Records a ground-truth pose (kept in time order, one per stamp: a frame stamped at
    /// its step's time, as the geometric camera's are, is that step's truth, not a second
    /// row).
    pub fn record_truth(&mut self, time: f64, pose: Se2) {
        self.truth.insert_in_order(time, pose);
    }
}
