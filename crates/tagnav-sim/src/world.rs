//! Worlds: the room, its obstacles, the tags on their faces, named places, the robot, the
//! light. Loaded from YAML (the built-in worlds are YAML files under `worlds/`, compiled in).
//!
//! ## File format
//! ```yaml
//! name: small-arena
//! description: free text
//! robot: turtlebot2            # turtlebot2 | burger
//! texture_seed: 7              # seeds the procedural wall and floor textures
//! walls:                       # the room: free space is INSIDE this polygon
//!   height: 0.5                # m
//!   points: [[0, 0], [2, 0], [2, 2], [0, 2]]
//! obstacles:                   # solid prisms: free space is OUTSIDE each polygon
//!   - name: box
//!     height: 0.4
//!     points: [[1, 1], [1.3, 1], [1.3, 1.3], [1, 1.3]]
//! tags:
//!   - id: 0                    # explicit pose of the tag frame in the map (radians)
//!     family: tag36h11
//!     size: 0.14               # edge of the black border square (m)
//!     pose: {x: 1.0, y: 0.0, z: 0.25, roll: 1.5708, pitch: 0.0, yaw: 3.1416}  # faces +y
//!   - id: 1                    # or on a face: edge i runs from point i to point i+1
//!     family: tag36h11
//!     size: 0.14
//!     on: {edge: 1, along: 0.5, z: 0.25}            # `obstacle: box` for an obstacle face
//! places:                      # x, y (m), theta (rad)
//!   start: {x: 1.5, y: 1.0, theta: 1.5708}
//!   A: {x: 0.5, y: 0.5}
//! light:                       # optional; irradiance = ambient + lamps (inverse square, cosine)
//!   ambient: 0.55
//!   lamps: [{x: 1, y: 1, z: 2.5, power: 2.0}]
//! tour: [{x: 1, y: 1, pause: 2.0}, {x: 2, y: 1, spin: 3.14}]   # optional, for the `tour` driver
//! waypoints: [[1, 1], [2, 2]]  # optional, for the `waypoints` driver (else places A, B, C)
//! ```
//! A tag's frame has x right, y up and z out of its printed face (see tagnav-core). A tag
//! `on` a face is upright with z along the face's free-side normal. Validation refuses:
//! self-intersecting or degenerate polygons, obstacles outside the room, tags not within
//! [`TAG_FACE_TOLERANCE`] of a face (or facing away from free space, or sticking out of it),
//! unknown families or ids, duplicate tags, a missing or unknown robot, a missing `start`.

use crate::geom::{point_in_polygon, point_segment_distance, self_intersection, signed_area2};
use crate::robot::RobotSpec;
use crate::SimError;
use nalgebra::{Matrix3, Point2, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::path::Path;
use tagnav_core::{MappedTag, Se2, Se3, So3, TagFamilyKind, TagMap};

/// How far (m) a tag's centre may sit from the plane of the face it is stuck on: paper,
/// tape and survey error.
pub const TAG_FACE_TOLERANCE: f64 = 0.03;
/// Smallest cosine between a tag's face normal and the face's free-side normal: a tag
/// tilted by more than about 45 degrees from its face is refused as not stuck on it.
pub const TAG_FACING_MIN_COS: f64 = 0.7;
/// Default light level when a world gives none (fraction of full scale on white paper).
pub const DEFAULT_AMBIENT: f64 = 0.75;

/// The built-in worlds, as shipped under `worlds/`.
const BUILTIN: [(&str, &str); 3] = [
    (
        "small-arena",
        include_str!("../../../worlds/small-arena.yaml"),
    ),
    (
        "large-arena",
        include_str!("../../../worlds/large-arena.yaml"),
    ),
    (
        "obstacle-course",
        include_str!("../../../worlds/obstacle-course.yaml"),
    ),
];
const BUILTIN_NAMES: [&str; 3] = ["small-arena", "large-arena", "obstacle-course"];

// ---------------------------------------------------------------------------------------
// File schema
// ---------------------------------------------------------------------------------------

/// The YAML document of a world, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldDoc {
    pub name: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    #[serde(default)]
    pub robot: Option<String>,
    #[serde(default = "default_texture_seed")]
    pub texture_seed: u64,
    pub walls: PolygonDoc,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<PolygonDoc>,
    #[serde(default)]
    pub tags: Vec<TagDoc>,
    #[serde(default)]
    pub places: BTreeMap<String, PlaceDoc>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light: Option<LightDoc>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tour: Vec<TourDoc>,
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
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    pub height: f64,
    pub points: Vec<[f64; 2]>,
    /// Surface brightness (albedo, 0..1); default 0.6 for walls and 0.45 for obstacles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub albedo: Option<f64>,
}

/// One tag: explicit `pose` or `on` a face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagDoc {
    pub id: u32,
    pub family: String,
    pub size: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseDoc>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub on: Option<OnFaceDoc>,
}

/// `map_from_tag` as x, y, z (m) and roll, pitch, yaw (rad, `So3::from_rpy`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseDoc {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    #[serde(default)]
    pub roll: f64,
    #[serde(default)]
    pub pitch: f64,
    #[serde(default)]
    pub yaw: f64,
}

/// A tag stuck upright on a face: `edge` of the walls (or of `obstacle`), centre `along`
/// metres from the edge's first point, at height `z`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnFaceDoc {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle: Option<String>,
    pub edge: usize,
    pub along: f64,
    pub z: f64,
}

/// A named pose on the floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaceDoc {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub theta: f64,
}

/// Light: ambient level plus point lamps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightDoc {
    pub ambient: f64,
    #[serde(default)]
    pub lamps: Vec<LampDoc>,
}

/// A point lamp; irradiance `power * cos / d^2` added to the ambient level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LampDoc {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub power: f64,
}

/// A stop of the `tour` driver: drive to (x, y), then wait `pause` s, then turn in place by
/// `spin` rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TourDoc {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub pause: f64,
    #[serde(default)]
    pub spin: f64,
}

// ---------------------------------------------------------------------------------------
// Validated world
// ---------------------------------------------------------------------------------------

/// One vertical face of a wall or an obstacle, from `a` to `b`, `height` tall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Face {
    pub a: Point2<f64>,
    pub b: Point2<f64>,
    pub height: f64,
    /// Unit normal pointing into free space.
    pub normal: Vector2<f64>,
    /// Surface brightness.
    pub albedo: f64,
    /// Index of the solid: 0 = the walls, `1 + i` = obstacle `i`.
    pub solid: usize,
    /// Edge index within its polygon.
    pub edge: usize,
    /// Distance along the perimeter of the face's start (m), for continuous textures.
    pub perimeter_offset: f64,
}

impl Face {
    /// Length (m).
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }
    /// Unit direction from `a` to `b`.
    pub fn direction(&self) -> Vector2<f64> {
        (self.b - self.a) / self.length().max(1e-12)
    }
}

/// A point lamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lamp {
    pub position: Point3<f64>,
    pub power: f64,
}

/// The world's light.
#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    pub ambient: f64,
    pub lamps: Vec<Lamp>,
}

impl Light {
    /// Irradiance (relative) at `p` on a surface of unit normal `n`.
    pub fn irradiance(&self, p: &Point3<f64>, n: &Vector3<f64>) -> f64 {
        let mut e = self.ambient;
        for l in &self.lamps {
            let d = l.position - p;
            let d2 = d.norm_squared().max(0.01);
            let c = n.dot(&d) / d2.sqrt();
            if c > 0.0 {
                e += l.power * c / d2;
            }
        }
        e
    }
}

/// A validated world.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    doc: WorldDoc,
    file: String,
    walls: Vec<Point2<f64>>,
    obstacles: Vec<Vec<Point2<f64>>>,
    faces: Vec<Face>,
    tags: Vec<MappedTag>,
    places: BTreeMap<String, Se2>,
    light: Light,
    robot: String,
}

impl World {
    /// A built-in world: "small-arena", "large-arena", "obstacle-course".
    pub fn builtin(name: &str) -> Result<World, SimError> {
        let (_, text) = BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| SimError::UnknownWorld(name.to_string()))?;
        World::from_yaml(text, &format!("worlds/{name}.yaml"))
    }

    /// Names of the built-in worlds.
    pub fn builtin_names() -> &'static [&'static str] {
        &BUILTIN_NAMES
    }

    /// The YAML text a built-in world is loaded from.
    pub fn builtin_yaml(name: &str) -> Option<&'static str> {
        BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }

    /// Loads and validates a world file.
    pub fn load(path: &Path) -> Result<World, SimError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
        World::from_yaml(&text, &file)
    }

    /// Parses and validates a world from YAML text; `file` names it in errors.
    pub fn from_yaml(text: &str, file: &str) -> Result<World, SimError> {
        let doc: WorldDoc = serde_saphyr::from_str(text).map_err(|e| SimError::Yaml {
            file: file.to_string(),
            line: e.location().map(|l| l.line()),
            message: e.to_string(),
        })?;
        World::from_doc(doc, file)
    }

    /// Validates a parsed document.
    pub fn from_doc(doc: WorldDoc, file: &str) -> Result<World, SimError> {
        let err = |entry: String, field: &str, message: String| SimError::World {
            file: file.to_string(),
            entry,
            field: field.to_string(),
            message,
        };
        // Robot.
        let robot = doc.robot.clone().ok_or_else(|| {
            err(
                "world".into(),
                "robot",
                "missing: name the robot to use (turtlebot2 or burger)".into(),
            )
        })?;
        if RobotSpec::by_name(&robot).is_err() {
            return Err(err(
                "world".into(),
                "robot",
                format!("unknown robot '{robot}' (known: turtlebot2, burger)"),
            ));
        }
        // Polygons.
        let walls = check_polygon(&doc.walls, "walls", &err)?;
        let mut obstacles = Vec::new();
        let mut names = HashSet::new();
        for (i, o) in doc.obstacles.iter().enumerate() {
            let entry = entry_name("obstacles", i, &o.name);
            let pts = check_polygon(o, &entry, &err)?;
            if !o.name.is_empty() && !names.insert(o.name.clone()) {
                return Err(err(entry, "name", "duplicate obstacle name".into()));
            }
            if let Some(p) = pts.iter().find(|p| !point_in_polygon(p, &walls)) {
                return Err(err(
                    entry,
                    "points",
                    format!("point ({}, {}) lies outside the walls", p.x, p.y),
                ));
            }
            obstacles.push(pts);
        }
        // Faces: walls' free side is inside, obstacles' outside.
        let mut faces = Vec::new();
        let polys = std::iter::once((&walls, &doc.walls, true)).chain(
            obstacles
                .iter()
                .zip(&doc.obstacles)
                .map(|(p, d)| (p, d, false)),
        );
        for (solid, (pts, pd, inside)) in polys.enumerate() {
            let ccw = signed_area2(pts) > 0.0;
            let albedo = pd.albedo.unwrap_or(if inside { 0.6 } else { 0.45 });
            let mut perim = 0.0;
            for e in 0..pts.len() {
                let (a, b) = (pts[e], pts[(e + 1) % pts.len()]);
                let d = (b - a).normalize();
                let left = Vector2::new(-d.y, d.x);
                // Inside of a CCW polygon is to the left of its edges.
                let normal = if ccw == inside { left } else { -left };
                faces.push(Face {
                    a,
                    b,
                    height: pd.height,
                    normal,
                    albedo,
                    solid,
                    edge: e,
                    perimeter_offset: perim,
                });
                perim += (b - a).norm();
            }
        }
        // Tags.
        let mut tags = Vec::new();
        let mut seen = HashSet::new();
        for (i, t) in doc.tags.iter().enumerate() {
            let entry = format!("tags[{i}] (id {})", t.id);
            let family: TagFamilyKind = t
                .family
                .parse()
                .map_err(|e: tagnav_core::CoreError| err(entry.clone(), "family", e.to_string()))?;
            let fam = family.family();
            if t.id as usize >= fam.ncodes() {
                return Err(err(
                    entry,
                    "id",
                    format!("{family} has ids 0..{}", fam.ncodes() - 1),
                ));
            }
            if !(t.size.is_finite() && t.size > 0.0 && t.size < 5.0) {
                return Err(err(
                    entry,
                    "size",
                    format!("{} m: must be positive and below 5 m", t.size),
                ));
            }
            if !seen.insert((family, t.id)) {
                return Err(err(
                    entry,
                    "id",
                    format!("duplicate tag: {family} id {} appears twice", t.id),
                ));
            }
            let half = 0.5 * printed_width(family, t.size);
            let map_from_tag = match (&t.pose, &t.on) {
                (Some(_), Some(_)) => {
                    return Err(err(
                        entry,
                        "pose",
                        "give either `pose` or `on`, not both".into(),
                    ))
                }
                (None, None) => {
                    return Err(err(entry, "pose", "missing: give `pose` or `on`".into()))
                }
                (Some(p), None) => {
                    let v = [p.x, p.y, p.z, p.roll, p.pitch, p.yaw];
                    if v.iter().any(|v| !v.is_finite()) {
                        return Err(err(entry, "pose", "not finite".into()));
                    }
                    Se3::from_xyz_rpy(p.x, p.y, p.z, p.roll, p.pitch, p.yaw)
                }
                (None, Some(on)) => {
                    let solid = match &on.obstacle {
                        None => 0,
                        Some(name) => {
                            1 + doc
                                .obstacles
                                .iter()
                                .position(|o| &o.name == name)
                                .ok_or_else(|| {
                                    err(
                                        entry.clone(),
                                        "on.obstacle",
                                        format!("no obstacle named '{name}'"),
                                    )
                                })?
                        }
                    };
                    let face = faces
                        .iter()
                        .find(|f| f.solid == solid && f.edge == on.edge)
                        .ok_or_else(|| {
                            err(
                                entry.clone(),
                                "on.edge",
                                format!("edge {} does not exist", on.edge),
                            )
                        })?;
                    if !(on.along.is_finite() && on.z.is_finite()) {
                        return Err(err(entry, "on", "not finite".into()));
                    }
                    let c = face.a + face.direction() * on.along;
                    tag_on_face(face, Point3::new(c.x, c.y, on.z))
                }
            };
            check_tag_on_face(&map_from_tag, half, &faces)
                .map_err(|(field, m)| err(entry.clone(), field, m))?;
            tags.push(MappedTag {
                family,
                id: t.id,
                size: t.size,
                map_from_tag,
                position_sigma: None,
            });
        }
        // Places.
        let mut places = BTreeMap::new();
        for (name, p) in &doc.places {
            let entry = format!("places.{name}");
            if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
                return Err(err(entry, "x/y/theta", "not finite".into()));
            }
            let pt = Point2::new(p.x, p.y);
            if !point_in_polygon(&pt, &walls) || obstacles.iter().any(|o| point_in_polygon(&pt, o))
            {
                return Err(err(
                    entry,
                    "x/y",
                    format!("({}, {}) is not in free space", p.x, p.y),
                ));
            }
            places.insert(name.clone(), Se2::new(p.x, p.y, p.theta));
        }
        if !places.contains_key("start") {
            return Err(err(
                "places".into(),
                "start",
                "missing: every world needs a start".into(),
            ));
        }
        // Light.
        let light = match &doc.light {
            None => Light {
                ambient: DEFAULT_AMBIENT,
                lamps: Vec::new(),
            },
            Some(l) => {
                if !(l.ambient.is_finite() && l.ambient >= 0.0) {
                    return Err(err(
                        "light".into(),
                        "ambient",
                        format!("{}: must be >= 0", l.ambient),
                    ));
                }
                let mut lamps = Vec::new();
                for (i, lamp) in l.lamps.iter().enumerate() {
                    if ![lamp.x, lamp.y, lamp.z, lamp.power]
                        .iter()
                        .all(|v| v.is_finite())
                        || lamp.power < 0.0
                    {
                        return Err(err(
                            format!("light.lamps[{i}]"),
                            "x/y/z/power",
                            "must be finite, power >= 0".into(),
                        ));
                    }
                    lamps.push(Lamp {
                        position: Point3::new(lamp.x, lamp.y, lamp.z),
                        power: lamp.power,
                    });
                }
                Light {
                    ambient: l.ambient,
                    lamps,
                }
            }
        };
        for (i, t) in doc.tour.iter().enumerate() {
            if ![t.x, t.y, t.pause, t.spin].iter().all(|v| v.is_finite()) || t.pause < 0.0 {
                return Err(err(
                    format!("tour[{i}]"),
                    "x/y/pause/spin",
                    "must be finite, pause >= 0".into(),
                ));
            }
        }
        Ok(World {
            file: file.to_string(),
            walls,
            obstacles,
            faces,
            tags,
            places,
            light,
            robot,
            doc,
        })
    }

    /// The world as YAML (the document it was loaded from, normalized).
    pub fn to_yaml(&self) -> String {
        serde_saphyr::to_string(&self.doc).unwrap_or_else(|e| format!("# cannot serialize: {e}\n"))
    }

    /// The map as surveyed: what the robot software is given. (The `moved-tag` fault moves
    /// a tag in the simulator's truth only, never here.)
    pub fn tag_map(&self) -> TagMap {
        TagMap::new(self.tags.clone()).unwrap_or_default()
    }

    /// The tags, in file order.
    pub fn tags(&self) -> &[MappedTag] {
        &self.tags
    }

    /// A named place ("start", "A", "B", "C", ...).
    pub fn place(&self, name: &str) -> Option<Se2> {
        self.places.get(name).copied()
    }

    /// All places.
    pub fn places(&self) -> &BTreeMap<String, Se2> {
        &self.places
    }

    /// The robot to use.
    pub fn robot_name(&self) -> &str {
        &self.robot
    }

    /// The world's name.
    pub fn name(&self) -> &str {
        &self.doc.name
    }

    /// The file it came from (or `worlds/NAME.yaml` for built-ins).
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The parsed document.
    pub fn doc(&self) -> &WorldDoc {
        &self.doc
    }

    /// The walls polygon (free space inside).
    pub fn walls(&self) -> &[Point2<f64>] {
        &self.walls
    }

    /// The obstacle polygons.
    pub fn obstacles(&self) -> &[Vec<Point2<f64>>] {
        &self.obstacles
    }

    /// Every vertical face.
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// The light.
    pub fn light(&self) -> &Light {
        &self.light
    }

    /// Seed of the procedural textures.
    pub fn texture_seed(&self) -> u64 {
        self.doc.texture_seed
    }

    /// Axis-aligned bounds of the walls: (min, max).
    pub fn bounds(&self) -> (Point2<f64>, Point2<f64>) {
        let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in &self.walls {
            lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        (lo, hi)
    }

    /// Whether a floor point is in free space (inside the walls, outside every obstacle).
    pub fn is_free(&self, p: &Point2<f64>) -> bool {
        point_in_polygon(p, &self.walls) && !self.obstacles.iter().any(|o| point_in_polygon(p, o))
    }

    /// A human-readable summary (for `tagnav world show`).
    pub fn summary(&self) -> String {
        use std::fmt::Write;
        let (lo, hi) = self.bounds();
        let mut s = String::new();
        let _ = writeln!(s, "world {} ({})", self.name(), self.file);
        if !self.doc.description.is_empty() {
            let _ = writeln!(s, "  {}", self.doc.description.trim());
        }
        let _ = writeln!(
            s,
            "  robot {}; room {:.2} m x {:.2} m, walls {:.2} m high; {} obstacles; {} tags",
            self.robot,
            hi.x - lo.x,
            hi.y - lo.y,
            self.doc.walls.height,
            self.obstacles.len(),
            self.tags.len()
        );
        for t in &self.tags {
            let p = t.map_from_tag.translation;
            let n = t.map_from_tag.rotation.rotate(&Vector3::z());
            let _ = writeln!(
                s,
                "  tag {} {} size {:.3} m at ({:.3}, {:.3}, {:.3}) facing ({:+.2}, {:+.2}, {:+.2})",
                t.family, t.id, t.size, p.x, p.y, p.z, n.x, n.y, n.z
            );
        }
        for (name, p) in &self.places {
            let _ = writeln!(
                s,
                "  place {name}: ({:.3}, {:.3}, {:.3} rad)",
                p.x, p.y, p.theta
            );
        }
        s
    }
}

fn entry_name(list: &str, i: usize, name: &str) -> String {
    if name.is_empty() {
        format!("{list}[{i}]")
    } else {
        format!("{list}[{i}] ({name})")
    }
}

fn check_polygon(
    p: &PolygonDoc,
    entry: &str,
    err: &dyn Fn(String, &str, String) -> SimError,
) -> Result<Vec<Point2<f64>>, SimError> {
    if !(p.height.is_finite() && p.height > 0.0) {
        return Err(err(
            entry.into(),
            "height",
            format!("{}: must be positive", p.height),
        ));
    }
    if let Some(a) = p.albedo {
        if !(a.is_finite() && (0.0..=1.0).contains(&a)) {
            return Err(err(entry.into(), "albedo", format!("{a}: must be in 0..1")));
        }
    }
    if p.points.len() < 3 {
        return Err(err(
            entry.into(),
            "points",
            format!("{} points: a polygon needs at least 3", p.points.len()),
        ));
    }
    let pts: Vec<Point2<f64>> = p.points.iter().map(|q| Point2::new(q[0], q[1])).collect();
    if pts.iter().any(|q| !(q.x.is_finite() && q.y.is_finite())) {
        return Err(err(entry.into(), "points", "not finite".into()));
    }
    for i in 0..pts.len() {
        if (pts[(i + 1) % pts.len()] - pts[i]).norm() < 1e-6 {
            return Err(err(
                entry.into(),
                "points",
                format!("points {i} and {} coincide", (i + 1) % pts.len()),
            ));
        }
    }
    if let Some((i, j)) = self_intersection(&pts) {
        return Err(err(
            entry.into(),
            "points",
            format!("self-intersecting polygon: edge {i} crosses edge {j}"),
        ));
    }
    if signed_area2(&pts).abs() < 1e-9 {
        return Err(err(entry.into(), "points", "polygon has no area".into()));
    }
    Ok(pts)
}

/// Printed edge of a tag (m): the border square `size` times `total_width / width_at_border`.
pub fn printed_width(family: TagFamilyKind, size: f64) -> f64 {
    let f = family.family();
    size * f.total_width as f64 / f.width_at_border as f64
}

/// `map_from_tag` of an upright tag centred at `c` on `face`, z along the face's normal.
pub fn tag_on_face(face: &Face, c: Point3<f64>) -> Se3 {
    let n = Vector3::new(face.normal.x, face.normal.y, 0.0);
    let y = Vector3::z();
    let x = y.cross(&n);
    Se3::new(
        So3::from_matrix(&Matrix3::from_columns(&[x, y, n])),
        c.coords,
    )
}

/// Whether a tag (printed half-width `half`) sits on some face: centre within
/// [`TAG_FACE_TOLERANCE`] of its plane and inside its extent, facing into free space.
fn check_tag_on_face(
    map_from_tag: &Se3,
    half: f64,
    faces: &[Face],
) -> Result<(), (&'static str, String)> {
    let c = map_from_tag.translation;
    let c2 = Point2::new(c.x, c.y);
    let n = map_from_tag.rotation.rotate(&Vector3::z());
    let mut nearest = (f64::INFINITY, 0usize);
    for (k, f) in faces.iter().enumerate() {
        let (d, s) = point_segment_distance(&c2, &f.a, &f.b);
        if d < nearest.0 {
            nearest = (d, k);
        }
        let len = f.length();
        let along = s * len;
        let plane = (c2 - f.a).dot(&f.normal);
        if plane.abs() > TAG_FACE_TOLERANCE || d > TAG_FACE_TOLERANCE {
            continue;
        }
        let facing = n.x * f.normal.x + n.y * f.normal.y;
        if facing < TAG_FACING_MIN_COS {
            return Err((
                "pose",
                format!(
                    "tag on face {} of {} does not face into free space (cos {:.2} with the face normal)",
                    f.edge,
                    solid_name(f.solid),
                    facing
                ),
            ));
        }
        if along < half - 1e-6 || along > len - half + 1e-6 {
            return Err((
                "pose",
                format!(
                    "tag ({:.3} m printed) sticks out past the end of face {} of {} ({:.3} m along a {:.3} m face)",
                    2.0 * half, f.edge, solid_name(f.solid), along, len
                ),
            ));
        }
        if c.z < half - 1e-6 || c.z > f.height - half + 1e-6 {
            return Err((
                "pose",
                format!(
                    "tag at z = {:.3} m ({:.3} m printed) does not fit on face {} of {} ({:.3} m high)",
                    c.z, 2.0 * half, f.edge, solid_name(f.solid), f.height
                ),
            ));
        }
        return Ok(());
    }
    let f = &faces[nearest.1];
    Err((
        "pose",
        format!(
            "tag off any wall: centre ({:.3}, {:.3}, {:.3}) is {:.3} m from the nearest face (face {} of {}), more than {} m",
            c.x, c.y, c.z, nearest.0, f.edge, solid_name(f.solid), TAG_FACE_TOLERANCE
        ),
    ))
}

fn solid_name(solid: usize) -> String {
    if solid == 0 {
        "the walls".into()
    } else {
        format!("obstacle {}", solid - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "name: t\nrobot: turtlebot2\nwalls: {height: 0.5, points: [[0, 0], [2, 0], [2, 2], [0, 2]]}\nplaces: {start: {x: 1, y: 1}}\n";

    fn with(extra: &str) -> Result<World, SimError> {
        World::from_yaml(&format!("{BASE}{extra}"), "test.yaml")
    }

    #[test]
    fn builtins_load() {
        for n in World::builtin_names() {
            let w = World::builtin(n).unwrap();
            assert_eq!(w.name(), *n);
            assert!(w.place("start").is_some());
            // Round trip through YAML.
            let again = World::from_yaml(&w.to_yaml(), "again").unwrap();
            assert_eq!(again.tags(), w.tags());
        }
    }

    #[test]
    fn tag_on_face_faces_inward_and_passes() {
        let w = with(
            "tags: [{id: 3, family: tag36h11, size: 0.14, on: {edge: 0, along: 1.0, z: 0.25}}]\n",
        )
        .unwrap();
        let t = &w.tags()[0];
        let n = t.map_from_tag.rotation.rotate(&Vector3::z());
        assert!((n - Vector3::y()).norm() < 1e-12, "{n:?}");
        // The same tag as an explicit pose validates too.
        let (r, p, y) = t.map_from_tag.rotation.to_rpy();
        let tr = t.map_from_tag.translation;
        let w2 = with(&format!(
            "tags: [{{id: 3, family: tag36h11, size: 0.14, pose: {{x: {}, y: {}, z: {}, roll: {r}, pitch: {p}, yaw: {y}}}}}]\n",
            tr.x, tr.y + 0.01, tr.z
        ));
        assert!(w2.is_ok(), "{w2:?}");
    }

    fn field_of(r: Result<World, SimError>) -> (String, String, String) {
        match r {
            Err(SimError::World {
                entry,
                field,
                message,
                ..
            }) => (entry, field, message),
            other => panic!("expected a world error, got {other:?}"),
        }
    }

    #[test]
    fn refuses_bad_worlds_naming_entry_and_field() {
        let bow = World::from_yaml(
            "name: t\nrobot: burger\nwalls: {height: 0.5, points: [[0, 0], [2, 2], [2, 0], [0, 2]]}\nplaces: {start: {x: 1, y: 0.5}}\n",
            "bow.yaml",
        );
        let (e, f, m) = field_of(bow);
        assert_eq!((e.as_str(), f.as_str()), ("walls", "points"));
        assert!(m.contains("self-intersecting"), "{m}");

        let (e, f, m) = field_of(with(
            "tags: [{id: 1, family: tag36h11, size: 0.14, pose: {x: 1, y: 1, z: 0.25}}]\n",
        ));
        assert_eq!((e.as_str(), f.as_str()), ("tags[0] (id 1)", "pose"));
        assert!(m.contains("off any wall"), "{m}");

        let (e, f, m) = field_of(with(
            "tags: [{id: 1, family: tag99h1, size: 0.14, on: {edge: 0, along: 1, z: 0.25}}]\n",
        ));
        assert_eq!((e.as_str(), f.as_str()), ("tags[0] (id 1)", "family"));
        assert!(m.contains("tag99h1"), "{m}");

        let (e, f, _) = field_of(with(
            "tags: [{id: 1, family: tag36h11, size: 0.14, on: {edge: 0, along: 1, z: 0.25}}, {id: 1, family: tag36h11, size: 0.14, on: {edge: 1, along: 1, z: 0.25}}]\n",
        ));
        assert_eq!((e.as_str(), f.as_str()), ("tags[1] (id 1)", "id"));

        // Facing the wall instead of the room.
        let (_, _, m) = field_of(with(
            "tags: [{id: 1, family: tag36h11, size: 0.14, pose: {x: 1, y: 0.0, z: 0.25, roll: 1.5708}}]\n",
        ));
        assert!(m.contains("free space"), "{m}");

        let no_robot = World::from_yaml(
            "name: t\nwalls: {height: 0.5, points: [[0, 0], [2, 0], [2, 2], [0, 2]]}\nplaces: {start: {x: 1, y: 1}}\n",
            "r.yaml",
        );
        let (_, f, m) = field_of(no_robot);
        assert_eq!(f, "robot");
        assert!(m.contains("missing"));
        let bad_robot = World::from_yaml(
            "name: t\nrobot: roomba\nwalls: {height: 0.5, points: [[0, 0], [2, 0], [2, 2], [0, 2]]}\nplaces: {start: {x: 1, y: 1}}\n",
            "r.yaml",
        );
        let (_, f, m) = field_of(bad_robot);
        assert_eq!(f, "robot");
        assert!(m.contains("roomba"));

        match World::from_yaml("name: t\nrobot: [", "broken.yaml") {
            Err(SimError::Yaml { file, .. }) => assert_eq!(file, "broken.yaml"),
            other => panic!("{other:?}"),
        }
    }
}
