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

mod doc;
mod lines;
mod validate;

pub use doc::{
    LampDoc, LightDoc, OnFaceDoc, PlaceDoc, PolygonDoc, PoseDoc, TagDoc, TourDoc, WorldDoc,
};

use crate::geom::point_in_polygon;
use crate::SimError;
use nalgebra::{Matrix3, Point2, Point3, Vector2, Vector3};
use std::collections::BTreeMap;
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
const BUILTIN: [(&str, &str); 4] = [
    (
        "small-arena",
        include_str!("../../../../worlds/small-arena.yaml"),
    ),
    (
        "large-arena",
        include_str!("../../../../worlds/large-arena.yaml"),
    ),
    (
        "obstacle-course",
        include_str!("../../../../worlds/obstacle-course.yaml"),
    ),
    ("hall", include_str!("../../../../worlds/hall.yaml")),
];
const BUILTIN_NAMES: [&str; 4] = ["small-arena", "large-arena", "obstacle-course", "hall"];

/// One vertical face of a wall or an obstacle, from `a` to `b`, `height` tall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Face {
    /// First corner (m, map).
    pub a: Point2<f64>,
    /// Second corner (m, map).
    pub b: Point2<f64>,
    /// Height (m).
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
    /// Position (m, map).
    pub position: Point3<f64>,
    /// Power: irradiance `power * cos / d^2`.
    pub power: f64,
}

/// The world's light.
#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    /// Ambient irradiance (fraction of full scale on white paper).
    pub ambient: f64,
    /// Point lamps.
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
    /// A built-in world: "small-arena", "large-arena", "obstacle-course", "hall".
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
        // Regular files only, size-capped, never blocking (tagnav_io's one reader).
        let text = tagnav_io::read_text(path, tagnav_io::TextKind::Config)
            .map_err(|e| SimError::Read(e.to_string()))?;
        World::from_yaml(&text, &path.display().to_string())
    }

    /// Parses and validates a world from YAML text; `file` names it in errors.
    pub fn from_yaml(text: &str, file: &str) -> Result<World, SimError> {
        let doc: WorldDoc = serde_saphyr::from_str(text).map_err(|e| SimError::Yaml {
            file: file.to_string(),
            line: e.location().map(|l| l.line()),
            message: e.to_string(),
        })?;
        World::from_doc_at(doc, file, &lines::Lines::of(text))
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

#[cfg(test)]
mod drive_and_tag_tests {
    use super::*;

    const ROOM: &str = "name: t\nrobot: turtlebot2\nwalls: {height: 0.5, points: [[0, 0], [2, 0], [2, 2], [0, 2]]}\nobstacles: [{height: 0.3, points: [[1.2, 1.2], [1.6, 1.2], [1.6, 1.6], [1.2, 1.6]]}]\nplaces: {start: {x: 0.5, y: 0.5}}\n";
    const TAG: &str =
        "tags: [{id: 3, family: tag36h11, size: 0.14, on: {edge: 0, along: 1.0, z: 0.25}}]\n";

    fn refusal(text: &str) -> (Option<u64>, String, String, String) {
        match World::from_yaml(text, "w.yaml") {
            Err(e @ SimError::World { .. }) => {
                let shown = e.to_string();
                let SimError::World {
                    line, entry, field, ..
                } = e
                else {
                    unreachable!()
                };
                (line, entry, field, shown)
            }
            other => panic!("expected a world error, got {other:?}"),
        }
    }

    #[test]
    fn a_world_without_tags_is_refused_at_its_line() {
        let (line, entry, field, shown) = refusal(&format!("{ROOM}tags: []\n"));
        assert_eq!(
            (line, entry.as_str(), field.as_str()),
            (Some(6), "world", "tags")
        );
        assert!(shown.starts_with("w.yaml:6: world: tags: empty"), "{shown}");
        // missing altogether: no line to name
        let (line, _, field, _) = refusal(ROOM);
        assert_eq!((line, field.as_str()), (None, "tags"));
        assert!(World::from_yaml(&format!("{ROOM}{TAG}"), "w.yaml").is_ok());
    }

    #[test]
    fn tour_stops_and_waypoints_must_be_in_free_space() {
        let t = format!("{ROOM}{TAG}tour:\n  - {{x: 1, y: 0.5}}\n  - {{x: 300, y: 0.5}}\n");
        let (line, entry, field, shown) = refusal(&t);
        assert_eq!(
            (line, entry.as_str(), field.as_str()),
            (Some(9), "tour[1]", "x/y")
        );
        assert!(shown.contains("outside the walls"), "{shown}");
        let t = format!("{ROOM}{TAG}tour: [{{x: 1.4, y: 1.4}}]\n");
        let (line, entry, _, shown) = refusal(&t);
        assert_eq!((line, entry.as_str()), (Some(7), "tour[0]"));
        assert!(shown.contains("inside obstacles[0]"), "{shown}");
        let t = format!("{ROOM}{TAG}waypoints:\n  - [1, 1]\n  - [-1, 1]\n");
        let (line, entry, _, _) = refusal(&t);
        assert_eq!((line, entry.as_str()), (Some(9), "waypoints[1]"));
        let ok = format!("{ROOM}{TAG}tour: [{{x: 1, y: 0.5}}]\nwaypoints: [[1, 1], [0.5, 1.5]]\n");
        assert!(World::from_yaml(&ok, "w.yaml").is_ok());
    }
}
