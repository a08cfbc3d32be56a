//! The world file's schema: the YAML document as written (see the parent module for the
//! format), before validation.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The YAML document of a world, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldDoc {
    /// The world's name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// The robot to use (`turtlebot2` or `burger`); required.
    #[serde(default)]
    pub robot: Option<String>,
    /// Seeds the procedural wall and floor textures (default 1).
    #[serde(default = "default_texture_seed")]
    pub texture_seed: u64,
    /// The room: free space is inside this polygon.
    pub walls: PolygonDoc,
    /// Solid prisms: free space is outside each polygon.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<PolygonDoc>,
    /// The tags, each with an explicit pose or on a face.
    #[serde(default)]
    pub tags: Vec<TagDoc>,
    /// Named poses on the floor; `start` is required.
    #[serde(default)]
    pub places: BTreeMap<String, PlaceDoc>,
    /// Ambient level and lamps (default: [`DEFAULT_AMBIENT`](super::DEFAULT_AMBIENT), no lamps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light: Option<LightDoc>,
    /// Stops of the `tour` driver.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tour: Vec<TourDoc>,
    /// Points (m) of the `waypoints` driver (else places A, B, C).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub waypoints: Vec<[f64; 2]>,
}

fn default_texture_seed() -> u64 {
    1
}

/// A prism: a polygon on the floor extruded to `height`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolygonDoc {
    /// Name (obstacles; tags on an obstacle name it).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    /// Height (m).
    pub height: f64,
    /// Corners `[x, y]` (m); edge `i` runs from point `i` to point `i + 1`.
    pub points: Vec<[f64; 2]>,
    /// Surface brightness (albedo, 0..1); default 0.6 for walls and 0.45 for obstacles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub albedo: Option<f64>,
}

/// One tag: explicit `pose` or `on` a face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagDoc {
    /// Id within its family.
    pub id: u32,
    /// Family name, e.g. `tag36h11`.
    pub family: String,
    /// Edge of the black border square (m).
    pub size: f64,
    /// Explicit `map_from_tag`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseDoc>,
    /// Or stuck upright on a face.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub on: Option<OnFaceDoc>,
}

/// `map_from_tag` as x, y, z (m) and roll, pitch, yaw (rad, `So3::from_rpy`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseDoc {
    /// Position (m).
    pub x: f64,
    /// Position (m).
    pub y: f64,
    /// Position (m).
    pub z: f64,
    /// Orientation (rad).
    #[serde(default)]
    pub roll: f64,
    /// Orientation (rad).
    #[serde(default)]
    pub pitch: f64,
    /// Orientation (rad).
    #[serde(default)]
    pub yaw: f64,
}

/// A tag stuck upright on a face: `edge` of the walls (or of `obstacle`), centre `along`
/// metres from the edge's first point, at height `z`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnFaceDoc {
    /// The obstacle named so (else the walls).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle: Option<String>,
    /// Edge index of the polygon.
    pub edge: usize,
    /// Centre's distance from the edge's first point (m).
    pub along: f64,
    /// Centre's height (m).
    pub z: f64,
}

/// A named pose on the floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaceDoc {
    /// Position (m).
    pub x: f64,
    /// Position (m).
    pub y: f64,
    /// Heading (rad).
    #[serde(default)]
    pub theta: f64,
}

/// Light: ambient level plus point lamps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightDoc {
    /// Ambient irradiance (fraction of full scale on white paper).
    pub ambient: f64,
    /// Point lamps.
    #[serde(default)]
    pub lamps: Vec<LampDoc>,
}

/// A point lamp; irradiance `power * cos / d^2` added to the ambient level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LampDoc {
    /// Position (m).
    pub x: f64,
    /// Position (m).
    pub y: f64,
    /// Position (m).
    pub z: f64,
    /// Power: irradiance `power * cos / d^2`.
    pub power: f64,
}

/// A stop of the `tour` driver: drive to (x, y), then wait `pause` s, then turn in place by
/// `spin` rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TourDoc {
    /// Where to drive to (m).
    pub x: f64,
    /// Position (m).
    pub y: f64,
    /// Wait there (s).
    #[serde(default)]
    pub pause: f64,
    /// Then turn in place by this (rad).
    #[serde(default)]
    pub spin: f64,
}
