//! What a plot shows, independent of how it is drawn: the run (ground truth, the estimated
//! traces, the map), and the colours of the trace kinds.

use crate::pipeline::Series;
use std::borrow::Cow;
use tagnav_core::TagMap;

/// A colour, 8 bits per channel (red, green, blue).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

/// The colours of the trace kinds.
pub mod colors {
    use super::Rgb;
    /// Ground truth.
    pub const TRUTH: Rgb = Rgb(0, 0, 0);
    /// Wheel odometry alone.
    pub const ODOMETRY: Rgb = Rgb(150, 150, 150);
    /// Thesis method, EKF.
    pub const THESIS_EKF: Rgb = Rgb(213, 94, 0);
    /// Thesis method, tag-only poses.
    pub const THESIS_TAG: Rgb = Rgb(240, 175, 120);
    /// tagnav, EKF.
    pub const TAGNAV_EKF: Rgb = Rgb(0, 90, 181);
    /// tagnav, tag-only poses.
    pub const TAGNAV_TAG: Rgb = Rgb(110, 175, 235);
    /// Walls and obstacles.
    pub const WALL: Rgb = Rgb(90, 90, 90);
    /// Obstacle fill.
    pub const OBSTACLE: Rgb = Rgb(215, 215, 215);
    /// Tags on the map.
    pub const TAG: Rgb = Rgb(0, 150, 70);
    /// Colour of a planner's paths in the `nav` figure.
    pub fn planner(name: &str) -> Rgb {
        match name {
            "bug0" => Rgb(214, 39, 40),
            "bug1" => Rgb(255, 127, 14),
            "bug2" => Rgb(44, 160, 44),
            "dwa" => Rgb(31, 119, 180),
            _ => Rgb(120, 120, 120),
        }
    }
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

/// One estimated trajectory to draw (its poses borrowed from the run's log, or owned).
#[derive(Debug, Clone)]
pub struct Trace<'a> {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: Rgb,
    /// Line or dots.
    pub style: TraceStyle,
    /// Stamped poses (a run's log, perhaps spilled to disk, is read in passes).
    pub poses: Cow<'a, Series>,
}

/// Everything the plots of one run show.
#[derive(Debug, Clone)]
pub struct RunPlot<'a> {
    /// Title line (world, driver, seed...).
    pub title: String,
    /// Ground truth, stamped (every simulator step, or the recording's gt.tum).
    pub truth: Cow<'a, Series>,
    /// Estimates, drawn in this order (last on top).
    pub traces: Vec<Trace<'a>>,
    /// The map, when known.
    pub map: Option<MapSketch>,
}
