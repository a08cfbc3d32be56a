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
//! SVGs come from plotters' SVG backend. PNGs come from [`PngBackend`], a small plotters
//! backend drawing into an RGB buffer with the public-domain `font8x8` glyphs for text, so
//! no system font is needed; the buffer is encoded by the `image` crate. Both files are
//! written to a temporary name and renamed.

use crate::eval::associate;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::FontTransform;
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};
use std::path::{Path, PathBuf};
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{Se2, TagMap};
use thiserror::Error;

/// What can go wrong while plotting.
#[derive(Debug, Error)]
pub enum PlotError {
    /// Drawing failed (plotters).
    #[error("plot {file}: {message}")]
    Draw { file: PathBuf, message: String },
    /// Writing the file failed.
    #[error(transparent)]
    Io(#[from] tagnav_io::IoError),
}

/// The colours of the trace kinds.
pub mod colors {
    use plotters::style::RGBColor;
    /// Ground truth.
    pub const TRUTH: RGBColor = RGBColor(0, 0, 0);
    /// Wheel odometry alone.
    pub const ODOMETRY: RGBColor = RGBColor(150, 150, 150);
    /// Thesis method, EKF.
    pub const THESIS_EKF: RGBColor = RGBColor(213, 94, 0);
    /// Thesis method, tag-only poses.
    pub const THESIS_TAG: RGBColor = RGBColor(240, 175, 120);
    /// tagnav, EKF.
    pub const TAGNAV_EKF: RGBColor = RGBColor(0, 90, 181);
    /// tagnav, tag-only poses.
    pub const TAGNAV_TAG: RGBColor = RGBColor(110, 175, 235);
    /// Walls and obstacles.
    pub const WALL: RGBColor = RGBColor(90, 90, 90);
    /// Obstacle fill.
    pub const OBSTACLE: RGBColor = RGBColor(215, 215, 215);
    /// Tags on the map.
    pub const TAG: RGBColor = RGBColor(0, 150, 70);
}

/// A tag drawn on the map: its centre and its horizontal extent along the wall.
#[derive(Debug, Clone, PartialEq)]
pub struct TagMark {
    /// Tag id.
    pub id: u32,
    /// Centre in the map (m).
    pub center: (f64, f64),
    /// Unit vector of the tag's x axis in the map's xy plane.
    pub along: (f64, f64),
    /// Edge of the tag (m).
    pub size: f64,
}

/// The map under the XY plot: walls and obstacles as polygons (closed), tags as marks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapSketch {
    /// Wall outlines (each a closed polygon, or an open polyline).
    pub walls: Vec<Vec<(f64, f64)>>,
    /// Obstacle polygons (filled).
    pub obstacles: Vec<Vec<(f64, f64)>>,
    /// Tags.
    pub tags: Vec<TagMark>,
}

impl MapSketch {
    /// The tags of a map (no walls).
    pub fn from_tag_map(map: &TagMap) -> MapSketch {
        let tags = map
            .tags()
            .iter()
            .map(|t| {
                let x_axis = t.map_from_tag.rotation.rotate(&nalgebra::Vector3::x());
                let n = x_axis.x.hypot(x_axis.y).max(1e-9);
                TagMark {
                    id: t.id,
                    center: (t.map_from_tag.translation.x, t.map_from_tag.translation.y),
                    along: (x_axis.x / n, x_axis.y / n),
                    size: t.size,
                }
            })
            .collect();
        MapSketch {
            walls: Vec::new(),
            obstacles: Vec::new(),
            tags,
        }
    }
}

/// How a trace is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TraceStyle {
    /// A continuous line (filtered estimates, odometry, truth).
    Line,
    /// One dot per pose (tag-only estimates, which come and go).
    Dots,
}

/// One estimated trajectory to draw.
#[derive(Debug, Clone)]
pub struct Trace {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Line or dots.
    pub style: TraceStyle,
    /// Stamped poses.
    pub poses: Vec<(f64, Se2)>,
}

/// Everything the plots of one run show.
#[derive(Debug, Clone)]
pub struct RunPlot {
    /// Title line (world, driver, seed...).
    pub title: String,
    /// Ground truth, stamped (every simulator step, or the recording's gt.tum).
    pub truth: Vec<(f64, Se2)>,
    /// Estimates, drawn in this order (last on top).
    pub traces: Vec<Trace>,
    /// The map, when known.
    pub map: Option<MapSketch>,
}

/// Size of the XY plot (px).
const XY_SIZE: (u32, u32) = (1300, 1300);
/// Size of the stacked time plots (px).
const TIME_SIZE: (u32, u32) = (1600, 1500);
/// Time tolerance to pair an estimate with the ground truth for its error (s).
const ERROR_MAX_DIFF_S: f64 = 0.02;

/// A panel whose value range is at least this wide labels its ticks as whole numbers.
const WHOLE_TICKS_RANGE: f64 = 20.0;
/// Font sizes: plotters lays text out for `0.455 * size` px per character, which is exactly
/// the 8 px font8x8 glyph at scale 2 (35 px) and 3 (53 px), so PNG and SVG lay out alike.
const TITLE_PX: u32 = 53;
const LABEL_PX: u32 = 35;

/// The title's font size: large, unless the title would not fit the width.
fn title_px(title: &str, width: u32) -> u32 {
    let chars = title.chars().count() as u32;
    if chars * 24 + 40 <= width {
        TITLE_PX
    } else {
        LABEL_PX
    }
}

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
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_figure(which, run, &area).map_err(|message| PlotError::Draw {
            file: svg_path.clone(),
            message,
        })?;
        area.present().map_err(|e| PlotError::Draw {
            file: svg_path.clone(),
            message: e.to_string(),
        })?;
    }
    tagnav_io::write_atomic(&svg_path, svg.as_bytes())?;

    let png_path = dir.join(format!("{name}.png"));
    let mut backend = PngBackend::new(size.0, size.1);
    {
        let area = (&mut backend).into_drawing_area();
        draw_figure(which, run, &area).map_err(|message| PlotError::Draw {
            file: png_path.clone(),
            message,
        })?;
    }
    backend.save(&png_path)?;
    Ok([svg_path, png_path])
}

#[derive(Clone, Copy)]
enum Figure {
    Xy,
    PoseTime,
    ErrorTime,
}

fn draw_figure<DB: DrawingBackend>(
    which: Figure,
    run: &RunPlot,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    match which {
        Figure::Xy => draw_xy(run, area),
        Figure::PoseTime => draw_pose_time(run, area),
        Figure::ErrorTime => draw_error_time(run, area),
    }
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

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

fn draw_xy<DB: DrawingBackend>(run: &RunPlot, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let mut pts: Vec<(f64, f64)> = run.truth.iter().map(|(_, p)| (p.x, p.y)).collect();
    if let Some(map) = &run.map {
        pts.extend(map.walls.iter().flatten().copied());
        pts.extend(map.obstacles.iter().flatten().copied());
        pts.extend(map.tags.iter().map(|t| t.center));
    }
    if pts.is_empty() {
        pts.extend(
            run.traces
                .iter()
                .flat_map(|t| t.poses.iter().map(|(_, p)| (p.x, p.y))),
        );
    }
    let (mut x0, mut x1, mut y0, mut y1) =
        bounds(pts.into_iter(), 0.25).unwrap_or((-1.0, 1.0, -1.0, 1.0));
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
    for trace in &run.traces {
        let color = trace.color;
        let points = trace.poses.iter().map(|(_, p)| (p.x, p.y));
        match trace.style {
            TraceStyle::Dots => chart
                .draw_series(points.map(move |p| Circle::new(p, 2, color.filled())))
                .map_err(err)?,
            TraceStyle::Line => chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(err)?,
        };
    }
    chart
        .draw_series(LineSeries::new(
            run.truth.iter().map(|(_, p)| (p.x, p.y)),
            colors::TRUTH.stroke_width(2),
        ))
        .map_err(err)?;
    Ok(())
}

/// `p` moved by `d` towards `centre`.
fn label_spot(p: (f64, f64), centre: (f64, f64), d: f64) -> (f64, f64) {
    let (dx, dy) = (centre.0 - p.0, centre.1 - p.1);
    let n = dx.hypot(dy).max(1e-9);
    (p.0 + d * dx / n, p.1 + d * dy / n)
}

/// Splits a series at jumps larger than `max_jump` (wrapped angles), for lines.
fn split_at_jumps(points: Vec<(f64, f64)>, max_jump: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if let Some(last) = cur.last() {
            if (p.1 - last.1).abs() > max_jump {
                out.push(std::mem::take(&mut cur));
            }
        }
        cur.push(p);
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Label, colour, style and `(t, value)` points of one series in a panel.
type PanelSeries = (String, RGBColor, TraceStyle, Vec<(f64, f64)>);

/// `(t, dx, dy, dyaw_deg, dpos)`.
type ErrorSample = (f64, f64, f64, f64, f64);

/// One panel of a stacked time plot.
struct Panel {
    y_desc: &'static str,
    /// Value of a pose at a time (truth at that time, for error panels).
    series: Vec<PanelSeries>,
    /// Split lines at jumps larger than this (wrapped angles).
    wrap_jump: Option<f64>,
    /// Scale the axis to the estimates' bulk (99.5 % of |value| over the series other than
    /// odometry): a drifting odometry or one wild tag-only pose must not flatten the rest.
    robust_range: bool,
}

/// The 99.5 % quantile of |value| over the non-odometry series of a panel.
fn robust_extent(panel: &Panel) -> Option<(f64, bool)> {
    let mut v: Vec<f64> = panel
        .series
        .iter()
        .filter(|s| !s.0.starts_with("odometry"))
        .flat_map(|s| s.3.iter().map(|q| q.1))
        .filter(|v| v.is_finite())
        .collect();
    if v.is_empty() {
        return None;
    }
    let signed = v.iter().any(|&x| x < 0.0);
    let mut a: Vec<f64> = v.drain(..).map(f64::abs).collect();
    a.sort_by(f64::total_cmp);
    let q = a[((a.len() - 1) as f64 * 0.995).round() as usize];
    (q > 0.0).then_some((q, signed))
}

fn draw_panels<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let entries: Vec<LegendEntry<'_>> = panels
        .first()
        .map(|p| p.series.iter().map(|s| (s.0.as_str(), s.1, s.2)).collect())
        .unwrap_or_default();
    let area = titled_with_legend(area, title, &entries)?;
    let rows = area.split_evenly((panels.len(), 1));
    let t_range = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.3.iter().map(|q| q.0)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
    let (t0, t1) = if t_range.0.is_finite() && t_range.1 > t_range.0 {
        t_range
    } else {
        (0.0, 1.0)
    };
    for (i, (panel, row)) in panels.iter().zip(rows.iter()).enumerate() {
        let (v0, v1) = panel
            .series
            .iter()
            .flat_map(|s| s.3.iter().map(|q| q.1))
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let robust = if panel.robust_range {
            robust_extent(panel)
        } else {
            None
        };
        let (v0, v1) = if let Some(j) = panel.wrap_jump {
            // A wrapped angle: its whole range, no more.
            (-j, j)
        } else if let Some((q, signed)) = robust {
            (if signed { -1.15 * q } else { 0.0 }, 1.15 * q)
        } else if v0.is_finite() && v1 > v0 {
            let pad = 0.06 * (v1 - v0);
            (v0 - pad, v1 + pad)
        } else if v0.is_finite() {
            (v0 - 1.0, v0 + 1.0)
        } else {
            (-1.0, 1.0)
        };
        let last = i + 1 == panels.len();
        let mut chart = ChartBuilder::on(row)
            .margin(10)
            .margin_right(45)
            .x_label_area_size(if last { 85 } else { 40 })
            .y_label_area_size(150)
            .build_cartesian_2d(t0..t1, v0..v1)
            .map_err(err)?;
        // Ticks of a wide range are whole numbers: no "150.0".
        let whole = |v: &f64| format!("{v:.0}");
        let mut mesh = chart.configure_mesh();
        mesh.y_desc(panel.y_desc)
            .label_style(("sans-serif", LABEL_PX))
            .light_line_style(RGBColor(238, 238, 238));
        if v1 - v0 >= WHOLE_TICKS_RANGE {
            mesh.y_label_formatter(&whole);
        }
        if t1 - t0 >= WHOLE_TICKS_RANGE {
            mesh.x_label_formatter(&whole);
        }
        if last {
            mesh.x_desc("time (s)");
        }
        mesh.draw().map_err(err)?;
        for (_, color, style, pts) in &panel.series {
            let color = *color;
            match style {
                TraceStyle::Dots => {
                    chart
                        .draw_series(
                            pts.iter()
                                .filter(|p| p.1 >= v0 && p.1 <= v1)
                                .map(move |&p| Circle::new(p, 2, color.filled())),
                        )
                        .map_err(err)?;
                }
                TraceStyle::Line => {
                    let parts = match panel.wrap_jump {
                        Some(j) => split_at_jumps(pts.clone(), j),
                        None => vec![pts.clone()],
                    };
                    // Off the axis range: break the line rather than flatten it on the edge.
                    for part in parts {
                        for piece in part
                            .split(|p| p.1 < v0 || p.1 > v1)
                            .filter(|s| !s.is_empty())
                        {
                            chart
                                .draw_series(LineSeries::new(
                                    piece.iter().copied(),
                                    color.stroke_width(2),
                                ))
                                .map_err(err)?;
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// A legend entry: label, colour, how its trace is drawn.
type LegendEntry<'a> = (&'a str, RGBColor, TraceStyle);

/// Where the entries of a legend strip go: columns as wide as the longest entry, as many
/// as fit the width, filled row by row.
struct LegendLayout {
    columns: usize,
    rows: usize,
    column_px: i32,
}

/// Left edge of a legend strip's entries (px): the panels' y-label area and margin.
const LEGEND_LEFT_PX: i32 = 160;
/// Height of one row of a legend strip (px).
const LEGEND_ROW_PX: i32 = 46;
/// Space above a legend strip's first row (px).
const LEGEND_TOP_PX: i32 = 10;
/// Space below a legend strip's last row (px).
const LEGEND_BOTTOM_PX: i32 = 4;
/// Width of an entry's marker and the gap after it (px).
const LEGEND_MARKER_PX: i32 = 40;
/// Gap between a legend strip's columns (px).
const LEGEND_GAP_PX: i32 = 40;

/// Width (px) plotters lays out for `chars` characters of a label (see `LABEL_PX`).
fn label_text_px(chars: usize) -> i32 {
    (0.455 * LABEL_PX as f64 * chars as f64).ceil() as i32
}

impl LegendLayout {
    fn new(entries: &[LegendEntry<'_>], width: u32) -> Self {
        let longest = entries
            .iter()
            .map(|e| e.0.chars().count())
            .max()
            .unwrap_or(0);
        let column_px = LEGEND_MARKER_PX + label_text_px(longest) + LEGEND_GAP_PX;
        let usable = (width as i32 - LEGEND_LEFT_PX - 20).max(column_px);
        let columns = ((usable / column_px) as usize).clamp(1, entries.len().max(1));
        LegendLayout {
            columns,
            rows: entries.len().div_ceil(columns),
            column_px,
        }
    }
    /// Height of the strip (px); none without entries.
    fn height(&self) -> i32 {
        if self.rows == 0 {
            0
        } else {
            LEGEND_TOP_PX + self.rows as i32 * LEGEND_ROW_PX + LEGEND_BOTTOM_PX
        }
    }
    /// Left end of entry `k`'s marker and the centre line of its row (px in the strip).
    fn position(&self, k: usize) -> (i32, i32) {
        let (col, row) = ((k % self.columns) as i32, (k / self.columns) as i32);
        (
            LEGEND_LEFT_PX + col * self.column_px,
            LEGEND_TOP_PX + row * LEGEND_ROW_PX + LEGEND_ROW_PX / 2,
        )
    }
}

/// `area` titled, with a legend of `entries` in a strip of its own under the title (where
/// it hides no data); returns the area left below the strip.
fn titled_with_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    entries: &[LegendEntry<'_>],
) -> Result<DrawingArea<DB, Shift>, String> {
    let width = area.dim_in_pixel().0;
    let area = area
        .titled(title, ("sans-serif", title_px(title, width)))
        .map_err(err)?;
    let layout = LegendLayout::new(entries, width);
    let (strip, rest) = area.split_vertically(layout.height());
    let text = ("sans-serif", LABEL_PX).into_font().color(&BLACK).pos(
        plotters::style::text_anchor::Pos::new(HPos::Left, VPos::Center),
    );
    for (k, &(label, color, style)) in entries.iter().enumerate() {
        let (x, y) = layout.position(k);
        match style {
            TraceStyle::Dots => strip
                .draw(&Circle::new((x + 12, y), 5, color.filled()))
                .map_err(err)?,
            TraceStyle::Line => strip
                .draw(&PathElement::new(
                    vec![(x, y), (x + 26, y)],
                    color.stroke_width(4),
                ))
                .map_err(err)?,
        }
        strip
            .draw(&Text::new(
                label.to_string(),
                (x + LEGEND_MARKER_PX, y),
                text.clone(),
            ))
            .map_err(err)?;
    }
    Ok(rest)
}

fn draw_pose_time<DB: DrawingBackend>(
    run: &RunPlot,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    let mut panels: Vec<Panel> = [("x (m)", None), ("y (m)", None), ("yaw (deg)", Some(180.0))]
        .into_iter()
        .map(|(y_desc, wrap_jump)| Panel {
            y_desc,
            series: Vec::new(),
            wrap_jump,
            robust_range: false,
        })
        .collect();
    let mut add = |label: &str, color: RGBColor, style: TraceStyle, poses: &[(f64, Se2)]| {
        let comps: [fn(&Se2) -> f64; 3] = [|p| p.x, |p| p.y, |p| p.theta.to_degrees()];
        for (panel, f) in panels.iter_mut().zip(comps) {
            panel.series.push((
                label.to_string(),
                color,
                style,
                poses.iter().map(|(t, p)| (*t, f(p))).collect(),
            ));
        }
    };
    for t in &run.traces {
        add(&t.label, t.color, t.style, &t.poses);
    }
    add("ground truth", colors::TRUTH, TraceStyle::Line, &run.truth);
    draw_panels(area, &format!("Pose against time: {}", run.title), &panels)
}

/// Errors `(t, dx, dy, dyaw_deg, dpos)` of a trace against the truth.
pub fn errors_against_truth(truth: &[(f64, Se2)], poses: &[(f64, Se2)]) -> Vec<ErrorSample> {
    let tt: Vec<f64> = truth.iter().map(|p| p.0).collect();
    let te: Vec<f64> = poses.iter().map(|p| p.0).collect();
    let mut out: Vec<_> = associate(&tt, &te, ERROR_MAX_DIFF_S)
        .into_iter()
        .map(|(i, j)| {
            let (g, e) = (truth[i].1, poses[j].1);
            let (dx, dy) = (e.x - g.x, e.y - g.y);
            (
                poses[j].0,
                dx,
                dy,
                wrap_angle(e.theta - g.theta).to_degrees(),
                dx.hypot(dy),
            )
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// Decimals of centimetre that give the smallest of `lengths` (m) two significant digits
/// (at least one, at most four), so that one legend's errors share a unit and a format and
/// a 0.5 mm error does not read "0.0 cm".
fn cm_decimals(lengths: &[f64]) -> usize {
    let smallest = lengths
        .iter()
        .copied()
        .filter(|m| m.is_finite() && *m > 0.0)
        .fold(f64::INFINITY, f64::min);
    if smallest.is_finite() {
        (1.0 - (100.0 * smallest).log10().floor()).clamp(1.0, 4.0) as usize
    } else {
        1
    }
}

fn draw_error_time<DB: DrawingBackend>(
    run: &RunPlot,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    let mut panels: Vec<Panel> = [
        "x error (cm)",
        "y error (cm)",
        "yaw error (deg)",
        "position error (cm)",
    ]
    .into_iter()
    .map(|y_desc| Panel {
        y_desc,
        series: Vec::new(),
        wrap_jump: None,
        robust_range: true,
    })
    .collect();
    let errors: Vec<Vec<ErrorSample>> = run
        .traces
        .iter()
        .map(|t| errors_against_truth(&run.truth, &t.poses))
        .collect();
    let rmses: Vec<f64> = errors
        .iter()
        .map(|e| (e.iter().map(|q| q.4 * q.4).sum::<f64>() / e.len().max(1) as f64).sqrt())
        .collect();
    let decimals = cm_decimals(&rmses);
    for ((t, e), rmse) in run.traces.iter().zip(&errors).zip(&rmses) {
        let label = format!("{} (rmse {:.*} cm)", t.label, decimals, 100.0 * rmse);
        let comps: [fn(&ErrorSample) -> f64; 4] =
            [|q| 100.0 * q.1, |q| 100.0 * q.2, |q| q.3, |q| 100.0 * q.4];
        for (panel, f) in panels.iter_mut().zip(comps) {
            panel.series.push((
                label.clone(),
                t.color,
                t.style,
                e.iter().map(|q| (q.0, f(q))).collect(),
            ));
        }
    }
    draw_panels(
        area,
        &format!("Error against ground truth: {}", run.title),
        &panels,
    )
}

/// A plotters backend drawing into an RGB buffer, with the `font8x8` glyphs for text;
/// [`PngBackend::save`] encodes it as PNG.
pub struct PngBackend {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

/// Error type of [`PngBackend`] (drawing itself cannot fail).
#[derive(Debug, Error)]
#[error("png backend: {0}")]
pub struct PngBackendError(String);

impl PngBackend {
    /// A white canvas.
    pub fn new(width: u32, height: u32) -> PngBackend {
        PngBackend {
            width,
            height,
            rgb: vec![255; width as usize * height as usize * 3],
        }
    }

    /// Encodes the canvas as PNG to `path` (temporary file + rename).
    pub fn save(&self, path: &Path) -> Result<(), PlotError> {
        let mut bytes = Vec::new();
        let enc = image::codecs::png::PngEncoder::new(&mut bytes);
        image::ImageEncoder::write_image(
            enc,
            &self.rgb,
            self.width,
            self.height,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| PlotError::Draw {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(tagnav_io::write_atomic(path, &bytes)?)
    }

    fn glyph(c: char) -> [u8; 8] {
        let code = c as u32;
        if code < 128 {
            font8x8::legacy::BASIC_LEGACY[code as usize]
        } else if (0xA0..0x100).contains(&code) {
            font8x8::legacy::LATIN_LEGACY[(code - 0xA0) as usize]
        } else {
            font8x8::legacy::BASIC_LEGACY[b'?' as usize]
        }
    }

    /// Blends `color` over the pixel at byte offset `i` (opaque colours are copied).
    #[inline]
    fn blend(&mut self, i: usize, color: BackendColor) {
        let (r, g, b) = color.rgb;
        let px = &mut self.rgb[i..i + 3];
        if color.alpha >= 1.0 {
            px.copy_from_slice(&[r, g, b]);
            return;
        }
        let a = color.alpha.clamp(0.0, 1.0);
        for (old, c) in px.iter_mut().zip([r, g, b]) {
            // Rounds the non-negative blend to nearest (no libm call).
            *old = (*old as f64 * (1.0 - a) + c as f64 * a + 0.5) as u8;
        }
    }

    /// Integer glyph scale for a font size in pixels.
    fn scale(size: f64) -> i32 {
        ((size * 0.455 / 8.0).round() as i32).max(1)
    }
}

impl DrawingBackend for &mut PngBackend {
    type ErrorType = PngBackendError;

    fn get_size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<PngBackendError>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<PngBackendError>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<PngBackendError>> {
        let (x, y) = point;
        if x < 0 || y < 0 || x >= self.width as i32 || y >= self.height as i32 || color.alpha <= 0.0
        {
            return Ok(());
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        self.blend(i, color);
        Ok(())
    }

    /// Filled rectangles (backgrounds, panels) a row slice at a time; outlines as lines.
    fn draw_rect<S: plotters_backend::BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<PngBackendError>> {
        if !fill || style.stroke_width() > 1 {
            return plotters_backend::rasterizer::draw_rect(
                self,
                upper_left,
                bottom_right,
                style,
                fill,
            );
        }
        let color = style.color();
        if color.alpha <= 0.0 {
            return Ok(());
        }
        let (w, h) = (self.width as i32, self.height as i32);
        let (x0, x1) = (
            upper_left.0.min(bottom_right.0).max(0),
            upper_left.0.max(bottom_right.0).min(w - 1),
        );
        let (y0, y1) = (
            upper_left.1.min(bottom_right.1).max(0),
            upper_left.1.max(bottom_right.1).min(h - 1),
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                self.blend((y as usize * w as usize + x as usize) * 3, color);
            }
        }
        Ok(())
    }

    /// Polylines as separate segments: plotters' default joins thick segments with miters,
    /// which spike at the sharp turns of noisy estimates.
    fn draw_path<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<PngBackendError>> {
        let mut last: Option<BackendCoord> = None;
        for p in path {
            if let Some(q) = last {
                self.draw_line(q, p, style)?;
            }
            last = Some(p);
        }
        Ok(())
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<PngBackendError>> {
        let s = PngBackend::scale(style.size()) as u32;
        Ok((text.chars().count() as u32 * 8 * s, 8 * s))
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<PngBackendError>> {
        let color = style.color();
        let s = PngBackend::scale(style.size());
        let width = text.chars().count() as i32 * 8 * s;
        let height = 8 * s;
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let trans: FontTransform = style.transform();
        for (ci, c) in text.chars().enumerate() {
            let g = PngBackend::glyph(c);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) == 0 {
                        continue;
                    }
                    for sy in 0..s {
                        for sx in 0..s {
                            let x = ci as i32 * 8 * s + col * s + sx + dx;
                            let y = row as i32 * s + sy + dy;
                            let (x, y) = trans.transform(x, y);
                            self.draw_pixel((pos.0 + x, pos.1 + y), color)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legend_strip_fits_its_entries_in_the_width() {
        let long = "thesis tag-only (rmse 1.117 cm)";
        let entries: Vec<LegendEntry<'_>> = vec![(long, BLACK, TraceStyle::Dots); 5];
        let l = LegendLayout::new(&entries, TIME_SIZE.0);
        assert!(l.columns >= 2, "{} columns", l.columns);
        // Every entry's text ends inside the figure and its row inside the strip, and no
        // two entries share a place.
        let mut seen = Vec::new();
        for k in 0..entries.len() {
            let (x, y) = l.position(k);
            assert!(x + LEGEND_MARKER_PX + label_text_px(long.len()) <= TIME_SIZE.0 as i32);
            assert!(y - LEGEND_ROW_PX / 2 >= 0 && y + LEGEND_ROW_PX / 2 <= l.height());
            assert!(!seen.contains(&(x, y)), "entry {k} overlaps another");
            seen.push((x, y));
        }
        // No entries, no strip; one entry too wide for the figure still gets a row.
        assert_eq!(LegendLayout::new(&[], 800).height(), 0);
        assert_eq!(LegendLayout::new(&entries[..1], 100).rows, 1);
    }

    #[test]
    fn legend_errors_keep_two_significant_digits_of_the_smallest() {
        // The small arena's EKF error (about half a millimetre) must not read as zero.
        assert_eq!(cm_decimals(&[0.000475, 0.0112, 0.0062]), 3);
        assert_eq!(cm_decimals(&[0.0037, 0.0112]), 2);
        // Large errors keep one decimal; missing or zero errors do not decide.
        assert_eq!(cm_decimals(&[0.6512, 0.0117, f64::NAN, 0.0]), 1);
        assert_eq!(cm_decimals(&[0.6512, 0.0097]), 2);
        assert_eq!(cm_decimals(&[0.6512, 1.3]), 1);
        assert_eq!(cm_decimals(&[]), 1);
    }

    #[test]
    fn png_backend_draws_text_pixels() {
        let mut b = PngBackend::new(100, 40);
        {
            let area = (&mut b).into_drawing_area();
            area.draw(&Text::new(
                "Hi",
                (5, 5),
                ("sans-serif", 35).into_font().color(&BLACK),
            ))
            .unwrap();
        }
        let dark = b.rgb.chunks(3).filter(|p| p[0] < 128).count();
        // 'H' and 'i' of font8x8 at scale 2: some dozens of set cells, 4 px each.
        assert!(dark > 100, "{dark}");
        // All inside the 2 x 16 px x 16 px text box at (5,5).
        for (i, p) in b.rgb.chunks(3).enumerate() {
            if p[0] < 128 {
                let (x, y) = (i % 100, i / 100);
                assert!((5..37).contains(&x) && (5..21).contains(&y), "({x},{y})");
            }
        }
    }

    #[test]
    fn png_backend_fills_rectangles_as_its_pixels_blend() {
        // A translucent and an opaque filled rectangle, partly off the canvas, against
        // the same blends pixel by pixel.
        let (w, h) = (40u32, 30u32);
        let mut fast = PngBackend::new(w, h);
        let mut slow = PngBackend::new(w, h);
        let rects = [
            ((-5, 3), (20, 25), RGBColor(200, 30, 60).mix(0.4).filled()),
            ((10, -2), (45, 12), RGBColor(10, 90, 250).filled()),
        ];
        for (a, b, style) in rects {
            (&mut fast).draw_rect(a, b, &style, true).unwrap();
            for y in a.1..=b.1 {
                for x in a.0..=b.0 {
                    (&mut slow)
                        .draw_pixel((x, y), plotters_backend::BackendStyle::color(&style))
                        .unwrap();
                }
            }
        }
        assert!(fast.rgb == slow.rgb);
        assert!(fast.rgb.iter().any(|&v| v != 255));
        // An outline leaves the inside white.
        let mut outline = PngBackend::new(w, h);
        (&mut outline)
            .draw_rect((5, 5), (30, 20), &BLACK, false)
            .unwrap();
        let px = |b: &PngBackend, x: usize, y: usize| b.rgb[(y * w as usize + x) * 3];
        assert_eq!(px(&outline, 5, 10), 0);
        assert_eq!(px(&outline, 15, 10), 255);
    }

    #[test]
    fn splits_wrapped_angle_lines() {
        let parts = split_at_jumps(
            vec![(0.0, 170.0), (1.0, 179.0), (2.0, -178.0), (3.0, -170.0)],
            180.0,
        );
        assert_eq!(parts.len(), 2);
    }
}
