//! Validation of a parsed world document, one step per part of the file: the robot, the
//! solids (walls and obstacles), their faces, the tags, the places, the light and the tour.
//! Every refusal names the file, the entry and the field (`SimError::World`).

use super::doc::{PolygonDoc, TagDoc, WorldDoc};
use super::lines::Lines;
use super::{
    printed_width, tag_on_face, Face, Lamp, Light, World, DEFAULT_AMBIENT, TAG_FACE_TOLERANCE,
    TAG_FACING_MIN_COS,
};
use crate::geom::{point_in_polygon, point_segment_distance, self_intersection, signed_area2};
use crate::robot::RobotSpec;
use crate::SimError;
use nalgebra::{Point2, Point3, Vector2, Vector3};
use std::collections::{BTreeMap, HashSet};
use tagnav_core::{MappedTag, Se2, Se3, TagFamilyKind};

/// Builds a refusal of `field` of `entry` with `message`.
type ErrFn<'a> = &'a dyn Fn(String, &str, String) -> SimError;

/// A polygon's corners.
type Polygon = Vec<Point2<f64>>;

impl World {
    /// Validates a parsed document.
    pub fn from_doc(doc: WorldDoc, file: &str) -> Result<World, SimError> {
        World::from_doc_at(doc, file, &Lines::default())
    }

    /// Validates a parsed document whose entries are at `lines` of `file`.
    pub(crate) fn from_doc_at(doc: WorldDoc, file: &str, lines: &Lines) -> Result<World, SimError> {
        let err = |entry: String, field: &str, message: String| SimError::World {
            file: file.to_string(),
            line: None,
            entry,
            field: field.to_string(),
            message,
        };
        let robot = check_robot(&doc, &err)?;
        let (walls, obstacles) = check_solids(&doc, &err)?;
        let faces = build_faces(&doc, &walls, &obstacles);
        let tags = check_tags(&doc, &faces, &err)?;
        let places = check_places(&doc, &walls, &obstacles, &err)?;
        let light = check_light(&doc, &err)?;
        check_tour(&doc, &walls, &obstacles, lines, &err)?;
        if doc.tags.is_empty() {
            // The detector's families come from the map: a world without tags cannot be
            // localized in (`tagnav sim` would stop at "no tag family given").
            return Err(at_line(
                err(
                    "world".into(),
                    "tags",
                    "empty (or missing): a world needs at least one tag to localize in".into(),
                ),
                lines.tags,
            ));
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
}

/// The robot: named, and known.
fn check_robot(doc: &WorldDoc, err: ErrFn) -> Result<String, SimError> {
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
    Ok(robot)
}

/// The walls and the obstacles: valid polygons, obstacles inside the walls with distinct
/// names.
fn check_solids(doc: &WorldDoc, err: ErrFn) -> Result<(Polygon, Vec<Polygon>), SimError> {
    let walls = check_polygon(&doc.walls, "walls", err)?;
    let mut obstacles = Vec::new();
    let mut names = HashSet::new();
    for (i, o) in doc.obstacles.iter().enumerate() {
        let entry = entry_name("obstacles", i, &o.name);
        let pts = check_polygon(o, &entry, err)?;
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
    Ok((walls, obstacles))
}

/// Every vertical face: the walls' free side is inside, the obstacles' outside.
fn build_faces(doc: &WorldDoc, walls: &Polygon, obstacles: &[Polygon]) -> Vec<Face> {
    let mut faces = Vec::new();
    let polys = std::iter::once((walls, &doc.walls, true)).chain(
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
    faces
}

/// The tags: known families and ids, sane sizes, no duplicates, each on a face.
fn check_tags(doc: &WorldDoc, faces: &[Face], err: ErrFn) -> Result<Vec<MappedTag>, SimError> {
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
        let map_from_tag = tag_pose(doc, t, &entry, faces, err)?;
        check_tag_on_face(&map_from_tag, half, faces)
            .map_err(|(field, m)| err(entry.clone(), field, m))?;
        tags.push(MappedTag {
            family,
            id: t.id,
            size: t.size,
            map_from_tag,
            position_sigma: None,
        });
    }
    Ok(tags)
}

/// A tag's `map_from_tag`: its explicit pose, or upright on the face it names.
fn tag_pose(
    doc: &WorldDoc,
    t: &TagDoc,
    entry: &str,
    faces: &[Face],
    err: ErrFn,
) -> Result<Se3, SimError> {
    Ok(match (&t.pose, &t.on) {
        (Some(_), Some(_)) => {
            return Err(err(
                entry.into(),
                "pose",
                "give either `pose` or `on`, not both".into(),
            ))
        }
        (None, None) => {
            return Err(err(
                entry.into(),
                "pose",
                "missing: give `pose` or `on`".into(),
            ))
        }
        (Some(p), None) => {
            let v = [p.x, p.y, p.z, p.roll, p.pitch, p.yaw];
            if v.iter().any(|v| !v.is_finite()) {
                return Err(err(entry.into(), "pose", "not finite".into()));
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
                                entry.into(),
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
                        entry.into(),
                        "on.edge",
                        format!("edge {} does not exist", on.edge),
                    )
                })?;
            if !(on.along.is_finite() && on.z.is_finite()) {
                return Err(err(entry.into(), "on", "not finite".into()));
            }
            let c = face.a + face.direction() * on.along;
            tag_on_face(face, Point3::new(c.x, c.y, on.z))
        }
    })
}

/// The places: finite, in free space, `start` among them.
fn check_places(
    doc: &WorldDoc,
    walls: &Polygon,
    obstacles: &[Polygon],
    err: ErrFn,
) -> Result<BTreeMap<String, Se2>, SimError> {
    let mut places = BTreeMap::new();
    for (name, p) in &doc.places {
        let entry = format!("places.{name}");
        if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
            return Err(err(entry, "x/y/theta", "not finite".into()));
        }
        let pt = Point2::new(p.x, p.y);
        if !point_in_polygon(&pt, walls) || obstacles.iter().any(|o| point_in_polygon(&pt, o)) {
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
    Ok(places)
}

/// The light: a non-negative ambient level, finite lamps of non-negative power.
fn check_light(doc: &WorldDoc, err: ErrFn) -> Result<Light, SimError> {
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
    Ok(light)
}

/// The tour's stops: finite, pauses not negative.
fn check_tour(
    doc: &WorldDoc,
    walls: &Polygon,
    obstacles: &[Polygon],
    lines: &Lines,
    err: ErrFn,
) -> Result<(), SimError> {
    for (i, t) in doc.tour.iter().enumerate() {
        let line = lines.tour.get(i).copied();
        let entry = format!("tour[{i}]");
        if ![t.x, t.y, t.pause, t.spin].iter().all(|v| v.is_finite()) || t.pause < 0.0 {
            return Err(at_line(
                err(entry, "x/y/pause/spin", "must be finite, pause >= 0".into()),
                line,
            ));
        }
        check_free(t.x, t.y, walls, obstacles).map_err(|m| at_line(err(entry, "x/y", m), line))?;
    }
    for (i, &[x, y]) in doc.waypoints.iter().enumerate() {
        let line = lines.waypoints.get(i).copied();
        let entry = format!("waypoints[{i}]");
        if !(x.is_finite() && y.is_finite()) {
            return Err(at_line(err(entry, "x/y", "not finite".into()), line));
        }
        check_free(x, y, walls, obstacles).map_err(|m| at_line(err(entry, "x/y", m), line))?;
    }
    Ok(())
}

/// A point the robot is to drive to: inside the walls, outside every obstacle (else the
/// driver steers into a wall and the run sees nothing).
fn check_free(x: f64, y: f64, walls: &Polygon, obstacles: &[Polygon]) -> Result<(), String> {
    let pt = Point2::new(x, y);
    if !point_in_polygon(&pt, walls) {
        return Err(format!("({x}, {y}) is outside the walls"));
    }
    if let Some(k) = obstacles.iter().position(|o| point_in_polygon(&pt, o)) {
        return Err(format!("({x}, {y}) is inside obstacles[{k}]"));
    }
    Ok(())
}

/// A refusal at `line` of the file (where known).
fn at_line(e: SimError, at: Option<u64>) -> SimError {
    match e {
        SimError::World {
            file,
            line,
            entry,
            field,
            message,
        } => SimError::World {
            file,
            line: line.or(at),
            entry,
            field,
            message,
        },
        other => other,
    }
}

/// The name of entry `i` of `list` in refusals.
fn entry_name(list: &str, i: usize, name: &str) -> String {
    if name.is_empty() {
        format!("{list}[{i}]")
    } else {
        format!("{list}[{i}] ({name})")
    }
}

/// A polygon: positive height, albedo in `0..1`, at least 3 finite distinct points, no
/// self-intersection, some area.
fn check_polygon(p: &PolygonDoc, entry: &str, err: ErrFn) -> Result<Vec<Point2<f64>>, SimError> {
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

/// A solid's name in refusals.
fn solid_name(solid: usize) -> String {
    if solid == 0 {
        "the walls".into()
    } else {
        format!("obstacle {}", solid - 1)
    }
}
