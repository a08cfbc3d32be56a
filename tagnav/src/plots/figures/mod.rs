//! The figures of a run, each drawn on any plotters drawing area (so on every backend):
//! - `xy`: the XY trajectories over the map's walls, obstacles and tags;
//! - `pose_time`: x, y and yaw against time;
//! - `error_time`: x, y, yaw and position error against time, the errors from
//!   [`crate::eval::error_samples`].

mod time;
mod xy;

use super::model::{Rgb, RunPlot};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::BackendColor;

/// The model's colours as plotters draws them: opaque.
impl Color for Rgb {
    fn to_backend_color(&self) -> BackendColor {
        BackendColor {
            alpha: 1.0,
            rgb: (self.0, self.1, self.2),
        }
    }
}

/// The figures of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// XY trajectories over the map.
    Xy,
    /// Pose components against time.
    PoseTime,
    /// Errors against the ground truth, against time.
    ErrorTime,
}

/// Draws one figure of `run` on `area`.
pub fn draw_figure<DB: DrawingBackend>(
    which: Figure,
    run: &RunPlot,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    match which {
        Figure::Xy => xy::draw_xy(run, area),
        Figure::PoseTime => time::draw_pose_time(run, area),
        Figure::ErrorTime => time::draw_error_time(run, area),
    }
}

/// A drawing error as text.
pub(crate) fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}
