//! The figures through plotters' SVG backend.

use super::figures::{draw_figure, Figure};
use super::model::RunPlot;
use super::PlotError;
use plotters::prelude::*;
use std::path::Path;

/// Draws one figure of `run` at `size` and writes it as SVG to `path`.
pub fn write_figure(
    run: &RunPlot,
    which: Figure,
    size: (u32, u32),
    path: &Path,
) -> Result<(), PlotError> {
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_figure(which, run, &area).map_err(|message| PlotError::Draw {
            file: path.to_path_buf(),
            message,
        })?;
        area.present().map_err(|e| PlotError::Draw {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
    }
    Ok(tagnav_io::write_atomic(path, svg.as_bytes())?)
}
