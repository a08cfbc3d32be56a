//! The figure of a built tag map (`tagnav map`): the map seen from above, each tag as a
//! short segment along its x axis with its id, its position covariance as an ellipse
//! (magnified so that millimetres show at the scale of a room), the anchor tags marked,
//! the body's trajectory, and, when a reference map is given, each tag's true position.
//!
//! **Ellipses**: the 2x2 horizontal block `C` of a tag's position covariance (map frame)
//! has eigenvalues `l1 >= l2` and eigenvectors `e1, e2`; the ellipse of `k` sigma is
//! `c + k (sqrt(l1) cos(a) e1 + sqrt(l2) sin(a) e2)`, drawn with `k` = 3 times a
//! magnification (at most [`ELLIPSE_SCALE`], less when the largest ellipse would exceed
//! [`ELLIPSE_MAX_M`]; stated in the legend).

use super::model::{colors, Rgb};
use super::png::PngBackend;
use super::PlotError;
use nalgebra::Matrix2;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Largest magnification of the covariance ellipses: 3 sigma of a few millimetres drawn as
/// a few centimetres.
pub const ELLIPSE_SCALE: f64 = 10.0;
/// The largest ellipse is drawn at most this big (m, semi-axis): the magnification is the
/// largest of 10, 5, 2, 1, 0.5, ... that keeps it so.
pub const ELLIPSE_MAX_M: f64 = 0.4;
/// Sigmas of the ellipses.
pub const ELLIPSE_SIGMAS: f64 = 3.0;
/// Size of the map figure (px).
pub const MAP_SIZE: (u32, u32) = (1200, 1000);

/// One tag of the figure.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotTag {
    /// Id (drawn beside it).
    pub id: u32,
    /// Centre (m, map frame).
    pub center: (f64, f64),
    /// Unit vector of its x axis in the map's xy plane.
    pub along: (f64, f64),
    /// Edge (m).
    pub size: f64,
    /// Horizontal position covariance (m^2), when estimated.
    pub covariance: Option<Matrix2<f64>>,
    /// An anchor (held at a given pose).
    pub anchor: bool,
    /// Its position in the reference map, when one is given.
    pub reference: Option<(f64, f64)>,
}

/// What the map figure shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapPlot {
    /// Title line.
    pub title: String,
    /// The tags.
    pub tags: Vec<PlotTag>,
    /// The body's path in the map frame (m).
    pub trajectory: Vec<(f64, f64)>,
}

impl MapPlot {
    /// The figure of a mapper's result: its tags with their covariances (anchors are the
    /// fixed tags), its keyframe trajectory, and each tag's position in `reference`.
    pub fn from_result(
        title: String,
        result: &tagnav_mapping::MapResult,
        reference: Option<&tagnav_core::TagMap>,
    ) -> MapPlot {
        let tags = result
            .map
            .tags()
            .iter()
            .map(|t| {
                let x_axis = t.map_from_tag.rotation.rotate(&nalgebra::Vector3::x());
                let n = x_axis.x.hypot(x_axis.y).max(1e-9);
                let stats = result
                    .report
                    .tags
                    .iter()
                    .find(|s| s.family == t.family && s.id == t.id);
                let p = t.map_from_tag.translation;
                PlotTag {
                    id: t.id,
                    center: (p.x, p.y),
                    along: (x_axis.x / n, x_axis.y / n),
                    size: t.size,
                    covariance: stats
                        .filter(|s| !s.fixed)
                        .map(|s| s.covariance.fixed_view::<2, 2>(0, 0).into_owned()),
                    anchor: stats.is_some_and(|s| s.fixed),
                    reference: reference
                        .and_then(|r| r.get(t.family, t.id))
                        .map(|r| (r.map_from_tag.translation.x, r.map_from_tag.translation.y)),
                }
            })
            .collect();
        MapPlot {
            title,
            tags,
            trajectory: result
                .trajectory
                .poses
                .iter()
                .map(|s| (s.value.translation.x, s.value.translation.y))
                .collect(),
        }
    }
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

/// The ellipse's outline (see the module docs), `n` points.
pub fn ellipse(center: (f64, f64), c: &Matrix2<f64>, k: f64, n: usize) -> Option<Vec<(f64, f64)>> {
    let eig = nalgebra::SymmetricEigen::new(*c);
    if eig.eigenvalues.iter().any(|l| !l.is_finite() || *l < 0.0) {
        return None;
    }
    let (a, b) = (eig.eigenvalues[0].sqrt(), eig.eigenvalues[1].sqrt());
    let (e1, e2) = (eig.eigenvectors.column(0), eig.eigenvectors.column(1));
    Some(
        (0..=n)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / n as f64;
                let (ct, st) = (k * a * t.cos(), k * b * t.sin());
                (
                    center.0 + ct * e1[0] + st * e2[0],
                    center.1 + ct * e1[1] + st * e2[1],
                )
            })
            .collect(),
    )
}

/// Draws the figure on any plotters area.
pub fn draw_map<DB: DrawingBackend>(
    plot: &MapPlot,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    area.fill(&WHITE).map_err(err)?;
    let mut xs: Vec<f64> = plot.tags.iter().map(|t| t.center.0).collect();
    let mut ys: Vec<f64> = plot.tags.iter().map(|t| t.center.1).collect();
    xs.extend(plot.trajectory.iter().map(|p| p.0));
    ys.extend(plot.trajectory.iter().map(|p| p.1));
    let lo_hi = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if lo.is_finite() && hi.is_finite() {
            (lo, hi)
        } else {
            (-1.0, 1.0)
        }
    };
    let (mut x0, mut x1) = lo_hi(&xs);
    let (mut y0, mut y1) = lo_hi(&ys);
    // equal scales on both axes, half a metre of margin
    let (w, h) = area.dim_in_pixel();
    let span = ((x1 - x0) / f64::from(w.max(1))).max((y1 - y0) / f64::from(h.max(1))) + 1e-9;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    x0 = cx - 0.5 * span * f64::from(w) - 0.5;
    x1 = cx + 0.5 * span * f64::from(w) + 0.5;
    y0 = cy - 0.5 * span * f64::from(h) - 0.5;
    y1 = cy + 0.5 * span * f64::from(h) + 0.5;
    let mut chart = ChartBuilder::on(area)
        .caption(&plot.title, ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .draw()
        .map_err(err)?;
    if !plot.trajectory.is_empty() {
        chart
            .draw_series(std::iter::once(PathElement::new(
                plot.trajectory.clone(),
                rgb(colors::TAGNAV_EKF).stroke_width(1),
            )))
            .map_err(err)?
            .label("trajectory")
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 18, y)],
                    rgb(colors::TAGNAV_EKF).stroke_width(2),
                )
            });
    }
    let largest = plot
        .tags
        .iter()
        .filter_map(|t| t.covariance.as_ref())
        .map(|c| ELLIPSE_SIGMAS * c.trace().max(0.0).sqrt())
        .fold(0.0, f64::max);
    let mut scale = ELLIPSE_SCALE;
    for step in [5.0, 2.0, 1.0, 0.5, 0.2, 0.1] {
        if largest * scale <= ELLIPSE_MAX_M {
            break;
        }
        scale = step;
    }
    let tag_colour = rgb(colors::TAG);
    let anchor_colour = rgb(colors::THESIS_EKF);
    let mut first_ellipse = true;
    let mut first_reference = true;
    for t in &plot.tags {
        let colour = if t.anchor { anchor_colour } else { tag_colour };
        let h = 0.5 * t.size.max(0.1);
        let seg = vec![
            (t.center.0 - h * t.along.0, t.center.1 - h * t.along.1),
            (t.center.0 + h * t.along.0, t.center.1 + h * t.along.1),
        ];
        chart
            .draw_series(std::iter::once(PathElement::new(
                seg,
                colour.stroke_width(3),
            )))
            .map_err(err)?;
        if t.anchor {
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    t.center,
                    8,
                    anchor_colour.filled(),
                )))
                .map_err(err)?;
        }
        if let Some(c) = &t.covariance {
            if let Some(pts) = ellipse(t.center, c, ELLIPSE_SIGMAS * scale, 48) {
                let s = chart
                    .draw_series(std::iter::once(PathElement::new(
                        pts,
                        RGBColor(120, 0, 160).stroke_width(1),
                    )))
                    .map_err(err)?;
                if first_ellipse {
                    first_ellipse = false;
                    s.label(format!(
                        "{ELLIPSE_SIGMAS:.0} sigma position, x{ELLIPSE_SCALE:.0}"
                    ))
                    .legend(|(x, y)| {
                        Circle::new((x + 9, y), 5, RGBColor(120, 0, 160).stroke_width(1))
                    });
                }
            }
        }
        if let Some(r) = t.reference {
            let s = chart
                .draw_series(std::iter::once(Cross::new(r, 4, BLACK.stroke_width(1))))
                .map_err(err)?;
            if first_reference {
                first_reference = false;
                s.label("reference position")
                    .legend(|(x, y)| Cross::new((x + 9, y), 4, BLACK.stroke_width(1)));
            }
        }
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{}{}", t.id, if t.anchor { " (anchor)" } else { "" }),
                (t.center.0 + 0.08, t.center.1 + 0.08),
                ("sans-serif", 13),
            )))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    area.present().map_err(err)?;
    Ok(())
}

/// Writes the figure as `STEM.svg` and `STEM.png` (each written whole, then renamed).
pub fn write_map_plot(plot: &MapPlot, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let with = |ext: &str| {
        let mut p = stem.as_os_str().to_owned();
        p.push(ext);
        PathBuf::from(p)
    };
    let (svg_path, png_path) = (with(".svg"), with(".png"));
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, MAP_SIZE).into_drawing_area();
        draw_map(plot, &area).map_err(|message| PlotError::Draw {
            file: svg_path.clone(),
            message,
        })?;
    }
    let mut backend = PngBackend::new(MAP_SIZE.0, MAP_SIZE.1);
    {
        let area = (&mut backend).into_drawing_area();
        draw_map(plot, &area).map_err(|message| PlotError::Draw {
            file: png_path.clone(),
            message,
        })?;
    }
    // both drawn before either is written
    tagnav_io::write_atomic(&svg_path, svg.as_bytes())?;
    backend.save(&png_path)?;
    Ok([svg_path, png_path])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ellipse_has_the_covariance_axes() {
        // sigma 2 along x, 1 along y
        let c = Matrix2::new(4.0, 0.0, 0.0, 1.0);
        let pts = ellipse((1.0, 1.0), &c, 1.0, 4).unwrap();
        let max_dx = pts.iter().map(|p| (p.0 - 1.0).abs()).fold(0.0, f64::max);
        let max_dy = pts.iter().map(|p| (p.1 - 1.0).abs()).fold(0.0, f64::max);
        assert!(
            (max_dx - 2.0).abs() < 1e-9 && (max_dy - 1.0).abs() < 1e-9,
            "{max_dx} {max_dy}"
        );
        assert!(ellipse((0.0, 0.0), &Matrix2::new(-1.0, 0.0, 0.0, 1.0), 1.0, 4).is_none());
    }
}
