//! Plots of a run, as SVG and PNG: the figures of the thesis's chapter 3, for every method.
//!
//! - `xy`: the XY trajectories over the map's walls, obstacles and tags (thesis Fig. 3.26,
//!   3.29-3.31);
//! - `pose_time`: x, y and yaw against time (Fig. 3.19-3.21);
//! - `error_time`: x, y, yaw and position error against time (Fig. 3.22-3.24, 3.32).
//!
//! Colours are fixed per trace kind ([`colors`]) so every figure of every run reads alike:
//! ground truth black, odometry grey, the thesis method in orange/red, tagnav in blue;
//! tag-only estimates are dots in the light shade, filtered (EKF) estimates lines in the
//! dark shade.
//!
//! The module tree, so that another backend or figure goes beside the others:
//! - [`model`]: what a plot shows, independent of any backend: the run ([`RunPlot`]: truth,
//!   traces, map sketch), colours ([`colors`], [`Rgb`]);
//! - [`figures`]: each figure drawn on any plotters drawing area (`xy`, `pose_time`,
//!   `error_time`), the errors coming from [`crate::eval::error_samples`] (evo's pairing);
//! - [`legend`]: the title and the legend strip every figure shares;
//! - [`png`]: [`PngBackend`], a small plotters backend drawing into an RGB buffer with the
//!   public-domain `font8x8` glyphs for text, so no system font is needed; the buffer is
//!   encoded by the `image` crate;
//! - [`svg`]: the same figures through plotters' SVG backend;
//! - [`nav_paths`]: the map with every `nav` run's path and the optimal paths (SVG);
//! - [`decimate`]: long series thinned for drawing (min/max per time bin, paths per grid
//!   cell), so a figure's size and its drawing's memory do not grow with the run; short
//!   series are drawn whole.
//!
//! Both files of a figure are written to a temporary name and renamed.

pub mod decimate;
pub mod figures;
pub mod legend;
pub mod map_plot;
pub mod model;
pub mod nav_paths;
pub mod png;
pub mod svg;

pub use figures::Figure;
pub use model::{colors, MapSketch, Rgb, RunPlot, TagMark, Trace, TraceStyle};
pub use png::PngBackend;

use std::path::{Path, PathBuf};
use thiserror::Error;

/// What can go wrong while plotting.
#[derive(Debug, Error)]
pub enum PlotError {
    /// Drawing failed (plotters).
    #[error("plot {file}: {message}")]
    Draw {
        /// The figure's file.
        file: PathBuf,
        /// plotters' message.
        message: String,
    },
    /// Writing the file failed.
    #[error(transparent)]
    Io(#[from] tagnav_io::IoError),
}

/// Size of the XY plot (px).
pub const XY_SIZE: (u32, u32) = (1300, 1300);
/// Size of the stacked time plots (px).
pub const TIME_SIZE: (u32, u32) = (1600, 1500);

/// Writes `xy`, `pose_time` and `error_time` as `.svg` and `.png` into `dir`; returns the
/// paths written.
pub fn write_run_plots(run: &RunPlot, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    use rayon::prelude::*;
    // The three figures are independent: drawn on the pool, listed in this order.
    let figures = [
        (Figure::Xy, "xy", XY_SIZE),
        (Figure::PoseTime, "pose_time", TIME_SIZE),
        (Figure::ErrorTime, "error_time", TIME_SIZE),
    ];
    let written: Vec<[PathBuf; 2]> = figures
        .par_iter()
        .map(|&(which, name, size)| write_figure(run, dir, which, name, size))
        .collect::<Result<_, _>>()?;
    Ok(written.into_iter().flatten().collect())
}

/// One figure as `.svg` and `.png` in `dir`.
fn write_figure(
    run: &RunPlot,
    dir: &Path,
    which: Figure,
    name: &str,
    size: (u32, u32),
) -> Result<[PathBuf; 2], PlotError> {
    let svg_path = dir.join(format!("{name}.svg"));
    svg::write_figure(run, which, size, &svg_path)?;
    let png_path = dir.join(format!("{name}.png"));
    png::write_figure(run, which, size, &png_path)?;
    Ok([svg_path, png_path])
}
