//! The XY figure: trajectories over the map's walls, obstacles and tags, equal scale on
//! both axes.

use super::err;
use crate::plots::decimate;
use crate::plots::legend::{titled_with_legend, LegendEntry, LABEL_PX};
use crate::plots::model::{colors, RunPlot, TraceStyle};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Bounds `(xmin, xmax, ymin, ymax)` of points, padded by `pad`.
fn bounds(points: impl Iterator<Item = (f64, f64)>, pad: f64) -> Option<(f64, f64, f64, f64)> {
    let mut b: Option<(f64, f64, f64, f64)> = None;
    for (x, y) in points {
        if !x.is_finite() || !y.is_finite() {
            continue;
        }
        b = Some(match b {
            None => (x, x, y, y),
            Some((a, c, d, e)) => (a.min(x), c.max(x), d.min(y), e.max(y)),
        });
    }
    b.map(|(a, c, d, e)| (a - pad, c + pad, d - pad, e + pad))
}

pub(super) fn draw_xy<DB: DrawingBackend>(
    run: &RunPlot,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    // The bounds of the truth and the map (of the traces when there are neither), read in
    // place: a long run's path is not copied.
    let map_points = run.map.iter().flat_map(|map| {
        let walls = map.walls.iter().flatten().copied();
        let obstacles = map.obstacles.iter().flatten().copied();
        walls
            .chain(obstacles)
            .chain(map.tags.iter().map(|t| t.center))
    });
    let fixed = run.truth.iter().map(|(_, p)| (p.x, p.y)).chain(map_points);
    let b = if fixed.clone().next().is_some() {
        bounds(fixed, 0.25)
    } else {
        let traces = run.traces.iter();
        bounds(
            traces.flat_map(|t| t.poses.iter().map(|(_, p)| (p.x, p.y))),
            0.25,
        )
    };
    let (mut x0, mut x1, mut y0, mut y1) = b.unwrap_or((-1.0, 1.0, -1.0, 1.0));
    let mut entries: Vec<LegendEntry<'_>> = Vec::new();
    if run.map.as_ref().is_some_and(|m| !m.tags.is_empty()) {
        entries.push(("tag", colors::TAG, TraceStyle::Line));
    }
    entries.extend(
        run.traces
            .iter()
            .map(|t| (t.label.as_str(), t.color, t.style)),
    );
    entries.push(("ground truth", colors::TRUTH, TraceStyle::Line));
    let area = &titled_with_legend(area, &run.title, &entries)?;
    // Equal scale on both axes: widen the narrower range to the plot area's aspect.
    let (w, h) = area.dim_in_pixel();
    let aspect = (w as f64 - 160.0) / (h as f64 - 115.0);
    let (dx, dy) = (x1 - x0, y1 - y0);
    if dx / dy < aspect {
        let extra = (dy * aspect - dx) / 2.0;
        x0 -= extra;
        x1 += extra;
    } else {
        let extra = (dx / aspect - dy) / 2.0;
        y0 -= extra;
        y1 += extra;
    }
    let mut chart = ChartBuilder::on(area)
        .margin(15)
        .x_label_area_size(85)
        .y_label_area_size(130)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", LABEL_PX))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(err)?;
    if let Some(map) = &run.map {
        for poly in &map.obstacles {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly.clone(),
                    colors::OBSTACLE.filled(),
                )))
                .map_err(err)?;
        }
        for poly in map.walls.iter().chain(&map.obstacles) {
            let mut closed = poly.clone();
            if let Some(&first) = poly.first() {
                closed.push(first);
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    closed,
                    colors::WALL.stroke_width(3),
                )))
                .map_err(err)?;
        }
        let centre = {
            let pts: Vec<(f64, f64)> = map
                .walls
                .iter()
                .flatten()
                .copied()
                .chain(map.tags.iter().map(|t| t.center))
                .collect();
            let n = pts.len().max(1) as f64;
            (
                pts.iter().map(|p| p.0).sum::<f64>() / n,
                pts.iter().map(|p| p.1).sum::<f64>() / n,
            )
        };
        for t in &map.tags {
            let (hx, hy) = (t.along.0 * t.size / 2.0, t.along.1 * t.size / 2.0);
            let seg = vec![
                (t.center.0 - hx, t.center.1 - hy),
                (t.center.0 + hx, t.center.1 + hy),
            ];
            chart
                .draw_series(std::iter::once(PathElement::new(
                    seg,
                    colors::TAG.stroke_width(7),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{}", t.id),
                    // A little way towards the middle of the map, off the wall.
                    label_spot(t.center, centre, 0.03 * (x1 - x0)),
                    ("sans-serif", LABEL_PX).into_font().color(&colors::TAG),
                )))
                .map_err(err)?;
        }
    }
    // Long paths are decimated for drawing (`plots::decimate`; short ones drawn whole).
    for trace in &run.traces {
        let color = trace.color;
        let points = trace.poses.iter().map(|(_, p)| (p.x, p.y));
        match trace.style {
            TraceStyle::Dots => {
                let dots = decimate::dots(points, trace.poses.len());
                chart
                    .draw_series(
                        dots.into_iter()
                            .map(move |p| Circle::new(p, 2, color.filled())),
                    )
                    .map_err(err)?;
            }
            TraceStyle::Line => {
                for piece in decimate::path(points, trace.poses.len()) {
                    chart
                        .draw_series(LineSeries::new(piece, color.stroke_width(2)))
                        .map_err(err)?;
                }
            }
        };
    }
    let truth = run.truth.iter().map(|(_, p)| (p.x, p.y));
    for piece in decimate::path(truth, run.truth.len()) {
        chart
            .draw_series(LineSeries::new(piece, colors::TRUTH.stroke_width(2)))
            .map_err(err)?;
    }
    Ok(())
}

/// `p` moved by `d` towards `centre`.
fn label_spot(p: (f64, f64), centre: (f64, f64), d: f64) -> (f64, f64) {
    let (dx, dy) = (centre.0 - p.0, centre.1 - p.1);
    let n = dx.hypot(dy).max(1e-9);
    (p.0 + d * dx / n, p.1 + d * dy / n)
}
