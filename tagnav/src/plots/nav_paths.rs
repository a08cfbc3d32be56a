//! The `nav` experiments' figure: the map (walls, obstacles, places), every run's true path
//! coloured by planner, collisions crossed, and the optimal paths dashed, as SVG.

use crate::nav::{OptimalRoute, RunRecord};
use crate::plots::colors;
use nalgebra::Point2;
use tagnav_sim::World;

/// The map (walls, obstacles, places), every run's true path coloured by planner, and the
/// optimal paths dashed, as SVG.
pub fn render_svg(
    world: &World,
    records: &[RunRecord],
    optimal: &[OptimalRoute],
) -> Result<String, String> {
    use plotters::prelude::*;
    let (lo, hi) = world.bounds();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 720)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .margin(15)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(lo.x - 0.1..hi.x + 0.1, lo.y - 0.1..hi.y + 0.1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .draw()
            .map_err(|e| e.to_string())?;
        let ring = |pts: &[Point2<f64>]| -> Vec<(f64, f64)> {
            let mut v: Vec<(f64, f64)> = pts.iter().map(|p| (p.x, p.y)).collect();
            if let Some(f) = v.first().copied() {
                v.push(f);
            }
            v
        };
        chart
            .draw_series(std::iter::once(PathElement::new(
                ring(world.walls()),
                BLACK.stroke_width(2),
            )))
            .map_err(|e| e.to_string())?;
        for o in world.obstacles() {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    ring(o),
                    RGBColor(150, 150, 150).filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        for route in optimal {
            let pts: Vec<(f64, f64)> = route.path.iter().map(|p| (p.x, p.y)).collect();
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, BLACK.stroke_width(1)))
                .map_err(|e| e.to_string())?;
        }
        let mut labelled: Vec<String> = Vec::new();
        for r in records {
            let colour = colors::planner(&r.planner);
            let pts: Vec<(f64, f64)> = r
                .truth
                .poses
                .iter()
                .map(|s| (s.value.x, s.value.y))
                .collect();
            let series = chart
                .draw_series(std::iter::once(PathElement::new(
                    pts,
                    colour.mix(0.6).stroke_width(1),
                )))
                .map_err(|e| e.to_string())?;
            if !labelled.contains(&r.planner) {
                labelled.push(r.planner.clone());
                series.label(r.planner.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
            }
            if r.collided {
                if let Some(p) = r.truth.poses.last().map(|s| s.value) {
                    chart
                        .draw_series(std::iter::once(Cross::new(
                            (p.x, p.y),
                            5,
                            RED.stroke_width(2),
                        )))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        for (name, p) in world.places() {
            chart
                .draw_series(std::iter::once(Circle::new((p.x, p.y), 4, BLACK.filled())))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    name.clone(),
                    (p.x + 0.06, p.y + 0.06),
                    ("sans-serif", 14),
                )))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}
