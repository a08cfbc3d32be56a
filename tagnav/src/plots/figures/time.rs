//! The stacked time figures: pose components (`pose_time`) and errors against the ground
//! truth (`error_time`), one panel per component, the errors paired with the truth by
//! [`crate::eval::error_samples`] (evo's association; [`ErrorSeries`] streams them from a
//! run's log).

use super::err;
use crate::eval::{ErrorSample, ErrorSeries};
use crate::pipeline::Series;
use crate::plots::decimate;
use crate::plots::legend::{titled_with_legend, LegendEntry, LABEL_PX};
use crate::plots::model::{colors, Rgb, RunPlot, TraceStyle};
use plotters::coord::Shift;
use plotters::prelude::*;
use tagnav_core::Se2;

/// Time tolerance to pair an estimate with the ground truth for its error (s).
const ERROR_MAX_DIFF_S: f64 = 0.02;
/// A panel whose value range is at least this wide labels its ticks as whole numbers.
const WHOLE_TICKS_RANGE: f64 = 20.0;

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
type PanelSeries = (String, Rgb, TraceStyle, Vec<(f64, f64)>);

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

/// The first and last of `stamps` (the figure's time range; long series are decimated
/// over it).
fn time_range(stamps: impl Iterator<Item = f64>) -> (f64, f64) {
    stamps.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
        (a.min(t), b.max(t))
    })
}

pub(super) fn draw_pose_time<DB: DrawingBackend>(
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
    let range = time_range(
        run.traces
            .iter()
            .map(|t| &*t.poses)
            .chain([&*run.truth])
            .flat_map(|s| s.iter().map(|q| q.0)),
    );
    let mut add = |label: &str, color: Rgb, style: TraceStyle, poses: &Series| {
        let comps: [fn(&Se2) -> f64; 3] = [|p| p.x, |p| p.y, |p| p.theta.to_degrees()];
        for (panel, f) in panels.iter_mut().zip(comps) {
            panel.series.push((
                label.to_string(),
                color,
                style,
                decimate::time_series(poses.iter().map(|(t, p)| (t, f(&p))), poses.len(), range),
            ));
        }
    };
    for t in &run.traces {
        add(&t.label, t.color, t.style, &t.poses);
    }
    add("ground truth", colors::TRUTH, TraceStyle::Line, &run.truth);
    draw_panels(area, &format!("Pose against time: {}", run.title), &panels)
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

pub(super) fn draw_error_time<DB: DrawingBackend>(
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
    // Each trace's errors are made, summed and decimated in turn: a long run's samples are
    // not all held at once. The time range is the traces' (the errors lie within it).
    let range = time_range(
        run.traces
            .iter()
            .map(|t| &*t.poses)
            .chain([&*run.truth])
            .flat_map(|s| s.iter().map(|q| q.0)),
    );
    let comps: [fn(&ErrorSample) -> f64; 4] = [
        |q| 100.0 * q.dx_m,
        |q| 100.0 * q.dy_m,
        |q| q.dyaw_rad.to_degrees(),
        |q| 100.0 * q.position_m,
    ];
    let mut rmses = Vec::with_capacity(run.traces.len());
    let mut drawn: Vec<[Vec<(f64, f64)>; 4]> = Vec::with_capacity(run.traces.len());
    for t in &run.traces {
        let e = ErrorSeries::new(&run.truth, &t.poses, ERROR_MAX_DIFF_S);
        rmses.push(
            (e.iter().map(|q| q.position_m * q.position_m).sum::<f64>() / e.len().max(1) as f64)
                .sqrt(),
        );
        drawn
            .push(comps.map(|f| {
                decimate::time_series(e.iter().map(|q| (q.stamp, f(&q))), e.len(), range)
            }));
    }
    let decimals = cm_decimals(&rmses);
    for ((t, series), rmse) in run.traces.iter().zip(drawn).zip(&rmses) {
        let label = format!("{} (rmse {:.*} cm)", t.label, decimals, 100.0 * rmse);
        for (panel, points) in panels.iter_mut().zip(series) {
            panel.series.push((label.clone(), t.color, t.style, points));
        }
    }
    draw_panels(
        area,
        &format!("Error against ground truth: {}", run.title),
        &panels,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn splits_wrapped_angle_lines() {
        let parts = split_at_jumps(
            vec![(0.0, 170.0), (1.0, 179.0), (2.0, -178.0), (3.0, -170.0)],
            180.0,
        );
        assert_eq!(parts.len(), 2);
    }
}
