//! Tag map files: every tag's family, id, size and pose in the map; reader and writer.
//!
//! ```yaml
//! tags:
//!   - id: 0
//!     family: tag36h11
//!     size: 0.14                 # black border edge (m)
//!     pose: {x: 1.0, y: 0.0, z: 0.3, roll: 1.5708, pitch: 0, yaw: 1.5708}   # m, rad
//!   - id: 1
//!     family: tag36h11
//!     size: 0.14
//!     position: {x: 0.0, y: 1.0, z: 0.3}
//!     quaternion: {x: 0.5, y: 0.5, z: 0.5, w: 0.5}   # unit, map_from_tag rotation
//!     position_sigma: 0.01       # optional: survey accuracy of the position (m)
//!     views: 412                 # optional (tagnav map): views the pose was built from
//!     covariance: [...]          # optional (tagnav map): 36 numbers, see below
//! ```
//! The pose is `map_from_tag` of tagnav's tag frame (x right, y up, z out of the printed
//! face; `R = Rz(yaw) Ry(pitch) Rx(roll)`). A tag on a wall facing +x of the map:
//! `roll = pi/2, pitch = 0, yaw = pi/2`. Errors: duplicate (family, id), size <= 0,
//! non-unit quaternion (|q| off 1 by more than 1e-3), NaN or infinite numbers, unknown
//! family, id beyond the family's code list, both or neither of `pose` and
//! `position` + `quaternion`, unknown fields.
//!
//! `tagnav map` writes two more fields per tag: `views`, the number of views (one tag in one
//! camera frame) its pose comes from, and `covariance`, the 6x6 covariance of
//! `(x, y, z, rx, ry, rz)` row by row (36 numbers: the position in metres and a small
//! rotation vector in radians, both in the map frame). Readers check them (a count; 36
//! finite numbers) and keep the pose; `position_sigma` is the summary the localizers use.

use crate::yaml::{get, join, line_of, read, Ctx, Node, Value};
use crate::IoError;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::path::Path;
use tagnav_core::{MappedTag, Se3, So3, TagFamilyKind, TagMap};

/// Largest accepted deviation of a map quaternion's norm from 1.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Loads a tag map YAML file.
pub fn load_tag_map(path: &Path) -> Result<TagMap, IoError> {
    let (text, file) = read(path)?;
    parse_tag_map(&text, &file)
}

const TAG_KEYS: [&str; 9] = [
    "id",
    "family",
    "size",
    "pose",
    "position",
    "quaternion",
    "position_sigma",
    "views",
    "covariance",
];

/// Parses a tag map from YAML text; `file` names it in errors. Every bad entry is reported.
pub fn parse_tag_map(text: &str, file: &str) -> Result<TagMap, IoError> {
    Ctx::read(file, text, tag_map_from_tree)
}

fn tag_map_from_tree(cx: &mut Ctx, root: &Node) -> Option<TagMap> {
    let m = cx.map(root, "(root)")?;
    cx.check_keys(m, &["tags"], "");
    let Some(tags_node) = get(m, "tags") else {
        cx.push(line_of(root), "tags", "missing");
        return None;
    };
    let Value::Seq(entries) = &tags_node.value else {
        cx.push(line_of(tags_node), "tags", "expected a list of tags");
        return None;
    };
    let mut tags: Vec<MappedTag> = Vec::new();
    let mut lines: Vec<Option<usize>> = Vec::new();
    let mut all_ok = true;
    for (i, e) in entries.iter().enumerate() {
        let path = format!("tags[{i}]");
        let before = cx.errors.len();
        let t = tag_entry(cx, e, &path);
        match t {
            Some(t) if cx.errors.len() == before => {
                if let Some(j) = tags
                    .iter()
                    .position(|o| o.family == t.family && o.id == t.id)
                {
                    let first = lines[j]
                        .map(|l| format!(" (first at line {l})"))
                        .unwrap_or_default();
                    cx.push(
                        line_of(e),
                        &format!("{path}.id"),
                        format!("duplicate tag {} id {}{first}", t.family, t.id),
                    );
                    all_ok = false;
                } else {
                    tags.push(t);
                    lines.push(line_of(e));
                }
            }
            _ => all_ok = false,
        }
    }
    if !all_ok {
        return None;
    }
    match TagMap::new(tags) {
        Ok(m) => Some(m),
        Err(e) => {
            cx.push(line_of(tags_node), "tags", e.to_string());
            None
        }
    }
}

fn tag_entry(cx: &mut Ctx, e: &Node, path: &str) -> Option<MappedTag> {
    let m = cx.map(e, path)?;
    cx.check_keys(m, &TAG_KEYS, path);
    let family = match get(m, "family") {
        Some(n) => match &n.value {
            Value::Str(s) => match s.parse::<TagFamilyKind>() {
                Ok(f) => Some(f),
                Err(err) => {
                    cx.push(line_of(n), &join(path, "family"), err.to_string());
                    None
                }
            },
            _ => {
                cx.push(line_of(n), &join(path, "family"), "expected a family name");
                None
            }
        },
        None => {
            cx.push(line_of(e), &join(path, "family"), "missing");
            None
        }
    };
    let id = match get(m, "id") {
        Some(n) => cx
            .uint(n, &join(path, "id"), u32::MAX as f64)
            .map(|v| v as u32),
        None => {
            cx.push(line_of(e), &join(path, "id"), "missing");
            None
        }
    };
    if let (Some(f), Some(id)) = (family, id) {
        if let Err(err) = f.family().code(id) {
            cx.push(
                get(m, "id").and_then(line_of),
                &join(path, "id"),
                err.to_string(),
            );
        }
    }
    let size = cx.req_positive(m, e, "size", path);
    if let Some(n) = get(m, "views") {
        cx.uint(n, &join(path, "views"), u32::MAX as f64);
    }
    if let Some(n) = get(m, "covariance") {
        cx.numbers(n, &join(path, "covariance"), Some(&[36]));
    }
    let sigma = match get(m, "position_sigma") {
        Some(n) => match cx.num(n, &join(path, "position_sigma")) {
            Some(v) if v >= 0.0 => Some(Some(v)),
            Some(v) => {
                cx.push(
                    line_of(n),
                    &join(path, "position_sigma"),
                    format!("must be >= 0, got {v}"),
                );
                None
            }
            None => None,
        },
        None => Some(None),
    };
    let pose = match (get(m, "pose"), get(m, "position"), get(m, "quaternion")) {
        (Some(p), None, None) => cx.xyz_rpy(p, &join(path, "pose")),
        (None, Some(p), Some(q)) => position_quaternion(cx, p, q, path),
        (Some(_), _, _) => {
            cx.push(
                line_of(e),
                &join(path, "pose"),
                "give either pose (x y z roll pitch yaw) or position + quaternion, not both",
            );
            None
        }
        _ => {
            cx.push(
                line_of(e),
                &join(path, "pose"),
                "missing: give pose (x y z roll pitch yaw) or position + quaternion",
            );
            None
        }
    };
    Some(MappedTag {
        family: family?,
        id: id?,
        size: size?,
        map_from_tag: pose?,
        position_sigma: sigma?,
    })
}

fn position_quaternion(cx: &mut Ctx, p: &Node, q: &Node, path: &str) -> Option<Se3> {
    let pp = join(path, "position");
    let qp = join(path, "quaternion");
    let position = {
        let m = cx.map(p, &pp)?;
        cx.check_keys(m, &["x", "y", "z"], &pp);
        let x = cx.req_num(m, p, "x", &pp);
        let y = cx.req_num(m, p, "y", &pp);
        let z = cx.req_num(m, p, "z", &pp);
        Vector3::new(x?, y?, z?)
    };
    let m = cx.map(q, &qp)?;
    cx.check_keys(m, &["x", "y", "z", "w"], &qp);
    let x = cx.req_num(m, q, "x", &qp);
    let y = cx.req_num(m, q, "y", &qp);
    let z = cx.req_num(m, q, "z", &qp);
    let w = cx.req_num(m, q, "w", &qp);
    let quat = Quaternion::new(w?, x?, y?, z?);
    let norm = quat.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        cx.push(
            line_of(q),
            &qp,
            format!("not a unit quaternion (norm {norm:.6})"),
        );
        return None;
    }
    Some(Se3::new(
        So3::from_quaternion(UnitQuaternion::from_quaternion(quat)),
        position,
    ))
}

/// A tag map as YAML (positions and quaternions, exact).
pub fn tag_map_yaml(map: &TagMap) -> String {
    let mut s = String::from(
        "# written by tagnav: map_from_tag of each tag (x right, y up, z out of the face)\ntags:\n",
    );
    for t in map.tags() {
        let p = t.map_from_tag.translation;
        let q = t.map_from_tag.rotation.quaternion;
        s.push_str(&format!(
            "  - id: {}\n    family: {}\n    size: {:?}\n    position: {{x: {:?}, y: {:?}, z: {:?}}}\n    quaternion: {{x: {:?}, y: {:?}, z: {:?}, w: {:?}}}\n",
            t.id, t.family, t.size, p.x, p.y, p.z, q.i, q.j, q.k, q.w
        ));
        if let Some(sigma) = t.position_sigma {
            s.push_str(&format!("    position_sigma: {sigma:?}\n"));
        }
    }
    s
}

/// What `tagnav map` adds to a tag's entry: its view count and covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagMapStats {
    /// Views the pose was built from.
    pub views: usize,
    /// Covariance of `(x, y, z, rx, ry, rz)` in the map frame, row-major (module docs).
    pub covariance: [f64; 36],
}

/// A built map as YAML: [`tag_map_yaml`]'s fields, plus `views` and `covariance` for each
/// tag `stats` gives them for.
pub fn built_tag_map_yaml(
    map: &TagMap,
    stats: impl Fn(&MappedTag) -> Option<TagMapStats>,
) -> String {
    let mut s = String::from(
        "# written by tagnav map: map_from_tag of each tag (x right, y up, z out of the face),\n# views and the 6x6 covariance of (x y z rx ry rz) in the map frame, row-major\ntags:\n",
    );
    for t in map.tags() {
        s.push_str(&tag_entry_yaml(t));
        if let Some(st) = stats(t) {
            s.push_str(&format!("    views: {}\n    covariance: [", st.views));
            for (i, v) in st.covariance.iter().enumerate() {
                if i > 0 {
                    s.push_str(", ");
                }
                s.push_str(&format!("{v:.6e}"));
            }
            s.push_str("]\n");
        }
    }
    s
}

fn tag_entry_yaml(t: &MappedTag) -> String {
    let p = t.map_from_tag.translation;
    let q = t.map_from_tag.rotation.quaternion;
    let mut s = format!(
        "  - id: {}\n    family: {}\n    size: {:?}\n    position: {{x: {:?}, y: {:?}, z: {:?}}}\n    quaternion: {{x: {:?}, y: {:?}, z: {:?}, w: {:?}}}\n",
        t.id, t.family, t.size, p.x, p.y, p.z, q.i, q.j, q.k, q.w
    );
    if let Some(sigma) = t.position_sigma {
        s.push_str(&format!("    position_sigma: {sigma:?}\n"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAP: &str = "tags:
  - id: 0
    family: tag36h11
    size: 0.14
    pose: {x: 1.0, y: 0.0, z: 0.3, roll: 1.5707963267948966, pitch: 0, yaw: 1.5707963267948966}
  - id: 1
    family: tag36h11
    size: 0.14
    position: {x: 0.0, y: 1.0, z: 0.3}
    quaternion: {x: 0.5, y: 0.5, z: 0.5, w: 0.5}
    position_sigma: 0.01
";

    #[test]
    fn tag_map_both_pose_forms() {
        let m = parse_tag_map(MAP, "map.yaml").unwrap();
        assert_eq!(m.len(), 2);
        let t0 = m.get(TagFamilyKind::Tag36h11, 0).unwrap();
        // roll = yaw = pi/2: the tag faces +x of the map (z out of the face along +x),
        // its y axis (up on the tag) is the map's z.
        let z = t0.map_from_tag.transform_vector(&Vector3::z());
        let y = t0.map_from_tag.transform_vector(&Vector3::y());
        assert!((z - Vector3::x()).norm() < 1e-12, "{z:?}");
        assert!((y - Vector3::z()).norm() < 1e-12, "{y:?}");
        let t1 = m.get(TagFamilyKind::Tag36h11, 1).unwrap();
        assert_eq!(t1.position_sigma, Some(0.01));
        assert!((t1.map_from_tag.translation - Vector3::new(0.0, 1.0, 0.3)).norm() < 1e-12);
        assert_eq!(t0.position_sigma, None);
    }

    #[test]
    fn every_bad_map_entry_is_reported() {
        let text = "tags:
  - id: 0
    family: tag36h11
    size: 0.14
    pose: {x: 1, y: 0, z: 0.3, roll: 0, pitch: 0, yaw: 0}
  - id: 0
    family: tag36h11
    size: 0.14
    pose: {x: 2, y: 0, z: 0.3, roll: 0, pitch: 0, yaw: 0}
  - id: 2
    family: tag36h11
    size: 0
    pose: {x: 3, y: 0, z: 0.3, roll: 0, pitch: 0, yaw: 0}
  - id: 3
    family: tag36h11
    size: 0.1
    position: {x: 0, y: 0, z: 0}
    quaternion: {x: 0, y: 0, z: 0, w: 2}
  - id: 4
    family: tag36h11
    size: 0.1
    pose: {x: .nan, y: 0, z: 0.3, roll: 0, pitch: 0, yaw: 0}
  - id: 5
    family: tag99h9
    size: 0.1
    pose: {x: 3, y: 0, z: 0.3, roll: 0, pitch: 0, yaw: 0}
  - id: 6
    family: tag36h11
    size: 0.1
    colour: red
    pose: {x: 3, y: 0, z: 0.3, roll: 0, pitch: 0, yaw: 0}
  - id: 7
    family: tag36h11
    size: 0.1
  - id: 9999
    family: tag36h11
    size: 0.1
    pose: {x: 3, y: 0, z: 0.3, roll: 0, pitch: 0, yaw: 0}
";
        let e = parse_tag_map(text, "map.yaml").unwrap_err();
        let errs = e.field_errors();
        let expect: Vec<(Option<usize>, String)> = vec![
            (Some(6), "tags[1].id".into()),
            (Some(12), "tags[2].size".into()),
            (Some(18), "tags[3].quaternion".into()),
            (Some(22), "tags[4].pose.x".into()),
            (Some(24), "tags[5].family".into()),
            (Some(30), "tags[6].colour".into()),
            (Some(32), "tags[7].pose".into()),
            (Some(35), "tags[8].id".into()),
        ];
        let mut got = errs.clone();
        got.sort();
        assert_eq!(got, expect, "{e}");
        // The message reads well: file:line: field: reason, one per line.
        let msg = e.to_string();
        assert!(
            msg.contains("map.yaml:6: tags[1].id: duplicate tag tag36h11 id 0 (first at line 2)"),
            "{msg}"
        );
        assert!(
            msg.contains("map.yaml:12: tags[2].size: must be > 0"),
            "{msg}"
        );
    }

    #[test]
    fn the_writer_round_trips_through_the_reader() {
        let m = parse_tag_map(MAP, "map.yaml").unwrap();
        let back = parse_tag_map(&tag_map_yaml(&m), "map.yaml").unwrap();
        assert_eq!(back.len(), m.len());
        for (a, b) in m.tags().iter().zip(back.tags()) {
            assert_eq!(
                (a.family, a.id, a.size, a.position_sigma),
                (b.family, b.id, b.size, b.position_sigma)
            );
            assert!((a.map_from_tag.translation - b.map_from_tag.translation).norm() < 1e-12);
            assert!((a.map_from_tag.rotation.inverse() * b.map_from_tag.rotation).angle() < 1e-9);
        }
    }

    #[test]
    fn a_built_map_with_stats_reads_back() {
        let m = parse_tag_map(MAP, "map.yaml").unwrap();
        let mut cov = [0.0; 36];
        cov[0] = 1e-6;
        cov[35] = 4e-6;
        let text = built_tag_map_yaml(&m, |t| {
            (t.id == 1).then_some(TagMapStats {
                views: 12,
                covariance: cov,
            })
        });
        assert!(text.contains("views: 12"), "{text}");
        let back = parse_tag_map(&text, "built.yaml").unwrap();
        assert_eq!(back.len(), 2);
        let bad = text.replace("views: 12", "views: -3");
        assert!(parse_tag_map(&bad, "built.yaml").is_err());
        let short = text.replace("[1.000000e-6, ", "[");
        let e = parse_tag_map(&short, "built.yaml").unwrap_err().to_string();
        assert!(e.contains("covariance"), "{e}");
    }

    #[test]
    fn the_example_file_loads() {
        let m = load_tag_map(&crate::example_config("map.yaml")).unwrap();
        assert_eq!(m.len(), 5);
        let t0 = m.get(TagFamilyKind::Tag36h11, 0).unwrap().map_from_tag;
        let t4 = m.get(TagFamilyKind::Tag36h11, 4).unwrap().map_from_tag;
        assert!((t0.rotation.inverse() * t4.rotation).angle() < 1e-6);
    }
}
