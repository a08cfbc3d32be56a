//! YAML files a user writes: camera calibration (ROS `camera_info`, OpenCV), tag map,
//! robot description.
//!
//! Every loader reports errors as [`CoreError::File`] naming the file, the line (1-based)
//! and the field (`tags[3].size`); when a file has several bad entries, each is reported
//! ([`CoreError::FileErrors`]). Unknown fields are errors (typos must not pass silently),
//! except in OpenCV files, which carry many tool-specific extras.
//! Example files: `examples/config/` at the repository root.
//!
//! ## Camera: ROS `camera_info` YAML (what `camera_calibration` writes)
//! ```yaml
//! image_width: 640
//! image_height: 480
//! camera_name: d435_color          # optional
//! camera_matrix: {rows: 3, cols: 3, data: [615, 0, 319.5, 0, 615, 239.5, 0, 0, 1]}
//! distortion_model: plumb_bob      # the only model supported (k1 k2 p1 p2 k3)
//! distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
//! rectification_matrix: {...}      # optional, ignored
//! projection_matrix: {...}         # optional, ignored
//! ```
//! ## Camera: OpenCV calibration YAML (what `cv::FileStorage` / the calibration sample writes)
//! ```yaml
//! %YAML:1.0
//! ---
//! image_width: 640
//! image_height: 480
//! camera_matrix: !!opencv-matrix
//!    rows: 3
//!    cols: 3
//!    dt: d
//!    data: [ 615., 0., 319.5, 0., 615., 239.5, 0., 0., 1. ]
//! distortion_coefficients: !!opencv-matrix
//!    rows: 5
//!    cols: 1
//!    dt: d
//!    data: [ 0., 0., 0., 0., 0. ]
//! ```
//! The `%YAML:1.0` directive (not valid YAML 1.2) and the `!!opencv-matrix` tags are blanked
//! before parsing, keeping line numbers. Both forms put pixel `(0,0)` at the centre of the
//! top-left pixel; tagnav puts it at the pixel's corner, so **0.5 is added to `cx` and `cy`**.
//! The camera matrix must have zero skew and last row `0 0 1`; 4, 5 or more distortion
//! coefficients are accepted (k1 k2 p1 p2, optionally k3; higher OpenCV terms must be zero).
//!
//! ## Tag map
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
//! ```
//! The pose is `map_from_tag` of tagnav's tag frame (x right, y up, z out of the printed
//! face; `R = Rz(yaw) Ry(pitch) Rx(roll)`). A tag on a wall facing +x of the map:
//! `roll = pi/2, pitch = 0, yaw = pi/2`. Errors: duplicate (family, id), size <= 0,
//! non-unit quaternion (|q| off 1 by more than 1e-3), NaN or infinite numbers, unknown
//! family, id beyond the family's code list, both or neither of `pose` and
//! `position` + `quaternion`, unknown fields.
//!
//! ## Robot
//! ```yaml
//! base_from_camera: {x: 0.1, y: 0.0, z: 0.25, roll: -1.5708, pitch: 0, yaw: -1.5708}
//! wheel_radius: 0.035
//! wheel_separation: 0.230
//! ticks_per_revolution: 2578.33   # optional (default: the Kobuki's)
//! ```
//! `base_from_camera` is the pose of the camera's **optical** frame (z forward, x right,
//! y down) in the base frame; the example is a level camera looking along the base's x.

use crate::geometry::{Se3, So3};
use crate::robot::DEFAULT_TICKS_PER_REVOLUTION;
use crate::tag_map::{MappedTag, TagMap};
use crate::{CameraModel, CoreError, Distortion, RobotConfig, TagFamilyKind};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_saphyr::Spanned;
use std::fmt;
use std::path::Path;

/// Largest accepted deviation of a map quaternion's norm from 1.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Loads a camera from a ROS `camera_info` or OpenCV calibration YAML file.
pub fn load_camera(path: &Path) -> Result<CameraModel, CoreError> {
    let (text, file) = read(path)?;
    parse_camera(&text, &file)
}

/// Loads a tag map YAML file.
pub fn load_tag_map(path: &Path) -> Result<TagMap, CoreError> {
    let (text, file) = read(path)?;
    parse_tag_map(&text, &file)
}

/// Loads a robot description YAML file.
pub fn load_robot(path: &Path) -> Result<RobotConfig, CoreError> {
    let (text, file) = read(path)?;
    parse_robot(&text, &file)
}

fn read(path: &Path) -> Result<(String, String), CoreError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(t) => Ok((t, file)),
        Err(e) => Err(CoreError::File {
            file,
            line: None,
            field: "(file)".into(),
            message: format!("cannot read: {e}"),
        }),
    }
}

// ---------------------------------------------------------------------------------------
// A YAML tree with a line for every node.

#[derive(Debug, Clone)]
enum Value {
    Null,
    Bool,
    Num(f64),
    Str(String),
    Seq(Vec<Node>),
    Map(Vec<(Spanned<String>, Node)>),
}

type Node = Spanned<Value>;

impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Value;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("any YAML value")
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<Value, E> {
                let _ = v;
                Ok(Value::Bool)
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Value, E> {
                Ok(Value::Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Value, E> {
                Ok(Value::Num(v as f64))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Value, E> {
                Ok(Value::Num(v))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Value, E> {
                Ok(Value::Str(v.to_string()))
            }
            fn visit_string<E: de::Error>(self, v: String) -> Result<Value, E> {
                Ok(Value::Str(v))
            }
            fn visit_unit<E: de::Error>(self) -> Result<Value, E> {
                Ok(Value::Null)
            }
            fn visit_none<E: de::Error>(self) -> Result<Value, E> {
                Ok(Value::Null)
            }
            fn visit_some<D2: Deserializer<'de>>(self, d: D2) -> Result<Value, D2::Error> {
                Value::deserialize(d)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
                let mut v = Vec::new();
                while let Some(n) = seq.next_element::<Node>()? {
                    v.push(n);
                }
                Ok(Value::Seq(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
                let mut v = Vec::new();
                while let Some((k, n)) = map.next_entry::<Spanned<String>, Node>()? {
                    v.push((k, n));
                }
                Ok(Value::Map(v))
            }
        }
        d.deserialize_any(V)
    }
}

fn line_of(n: &Node) -> Option<usize> {
    let l = n.referenced.line() as usize;
    (l > 0).then_some(l)
}

/// Collects errors of one file.
struct Ctx<'a> {
    file: &'a str,
    errors: Vec<CoreError>,
}

impl<'a> Ctx<'a> {
    fn new(file: &'a str) -> Self {
        Self {
            file,
            errors: Vec::new(),
        }
    }
    fn error(&self, line: Option<usize>, field: &str, message: impl Into<String>) -> CoreError {
        CoreError::File {
            file: self.file.to_string(),
            line,
            field: field.to_string(),
            message: message.into(),
        }
    }
    fn push(&mut self, line: Option<usize>, field: &str, message: impl Into<String>) {
        let e = self.error(line, field, message);
        self.errors.push(e);
    }
    fn finish<T>(self, value: Option<T>) -> Result<T, CoreError> {
        let mut errors = self.errors;
        match (errors.len(), value) {
            (0, Some(v)) => Ok(v),
            (0, None) => Err(CoreError::File {
                file: self.file.to_string(),
                line: None,
                field: "(file)".into(),
                message: "invalid".into(),
            }),
            (1, _) => Err(errors.remove(0)),
            _ => Err(CoreError::FileErrors {
                file: self.file.to_string(),
                errors,
            }),
        }
    }
    fn parse(&mut self, text: &str) -> Option<Node> {
        // NaN/inf reach the visitor so that they are reported per field, not per file.
        let mut options = serde_saphyr::Options::default();
        options.non_finite_float_policy = serde_saphyr::NonFiniteFloatPolicy::PassThrough;
        match serde_saphyr::from_str_with_options::<Node>(text, options) {
            Ok(n) => Some(n),
            Err(e) => {
                let line = e.location().map(|l| l.line() as usize).filter(|l| *l > 0);
                self.push(line, "(yaml)", e.to_string());
                None
            }
        }
    }
    /// The node as a mapping; records an error otherwise.
    fn map<'n>(&mut self, n: &'n Node, field: &str) -> Option<&'n [(Spanned<String>, Node)]> {
        match &n.value {
            Value::Map(m) => Some(m),
            _ => {
                self.push(line_of(n), field, "expected a mapping");
                None
            }
        }
    }
    /// Records an error for every key not in `allowed`.
    fn check_keys(&mut self, m: &[(Spanned<String>, Node)], allowed: &[&str], path: &str) {
        for (k, _) in m {
            if !allowed.contains(&k.value.as_str()) {
                let l = k.referenced.line() as usize;
                self.push(
                    (l > 0).then_some(l),
                    &join(path, &k.value),
                    format!("unknown field (expected one of: {})", allowed.join(", ")),
                );
            }
        }
    }
    /// A finite number.
    fn num(&mut self, n: &Node, field: &str) -> Option<f64> {
        match n.value {
            Value::Num(v) if v.is_finite() => Some(v),
            Value::Num(v) => {
                self.push(line_of(n), field, format!("must be finite, got {v}"));
                None
            }
            _ => {
                self.push(line_of(n), field, "expected a number");
                None
            }
        }
    }
    /// A required finite number field of a mapping.
    fn req_num(
        &mut self,
        m: &[(Spanned<String>, Node)],
        parent: &Node,
        key: &str,
        path: &str,
    ) -> Option<f64> {
        match get(m, key) {
            Some(n) => self.num(n, &join(path, key)),
            None => {
                self.push(line_of(parent), &join(path, key), "missing");
                None
            }
        }
    }
    /// A required positive finite number field.
    fn req_positive(
        &mut self,
        m: &[(Spanned<String>, Node)],
        parent: &Node,
        key: &str,
        path: &str,
    ) -> Option<f64> {
        let v = self.req_num(m, parent, key, path)?;
        if v > 0.0 {
            Some(v)
        } else {
            let line = get(m, key).and_then(line_of);
            self.push(line, &join(path, key), format!("must be > 0, got {v}"));
            None
        }
    }
    /// A non-negative integer.
    fn uint(&mut self, n: &Node, field: &str, max: f64) -> Option<u64> {
        let v = self.num(n, field)?;
        if v >= 0.0 && v.fract() == 0.0 && v <= max {
            Some(v as u64)
        } else {
            self.push(
                line_of(n),
                field,
                format!("expected a non-negative integer, got {v}"),
            );
            None
        }
    }
    /// A sequence of `len` finite numbers (`len` = None: any length).
    fn numbers(&mut self, n: &Node, field: &str, len: Option<&[usize]>) -> Option<Vec<f64>> {
        let Value::Seq(items) = &n.value else {
            self.push(line_of(n), field, "expected a list of numbers");
            return None;
        };
        if let Some(lens) = len {
            if !lens.contains(&items.len()) {
                self.push(
                    line_of(n),
                    field,
                    format!("expected {:?} numbers, got {}", lens, items.len()),
                );
                return None;
            }
        }
        let before = self.errors.len();
        let v: Vec<f64> = items
            .iter()
            .enumerate()
            .filter_map(|(i, x)| self.num(x, &format!("{field}[{i}]")))
            .collect();
        (self.errors.len() == before).then_some(v)
    }
    /// `{x, y, z, roll, pitch, yaw}` as an `Se3`.
    fn xyz_rpy(&mut self, n: &Node, path: &str) -> Option<Se3> {
        let m = self.map(n, path)?;
        let keys = ["x", "y", "z", "roll", "pitch", "yaw"];
        self.check_keys(m, &keys, path);
        let vals: Vec<Option<f64>> = keys.iter().map(|k| self.req_num(m, n, k, path)).collect();
        let v: Vec<f64> = vals.into_iter().collect::<Option<Vec<f64>>>()?;
        Some(Se3::from_xyz_rpy(v[0], v[1], v[2], v[3], v[4], v[5]))
    }
}

fn get<'n>(m: &'n [(Spanned<String>, Node)], key: &str) -> Option<&'n Node> {
    m.iter().find(|(k, _)| k.value == key).map(|(_, n)| n)
}

/// The line of a key in a mapping.
fn key_line(m: &[(Spanned<String>, Node)], key: &str) -> Option<usize> {
    m.iter()
        .find(|(k, _)| k.value == key)
        .map(|(k, _)| k.referenced.line() as usize)
        .filter(|l| *l > 0)
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

// ---------------------------------------------------------------------------------------
// Camera

/// Blanks OpenCV's `%YAML:1.0` directive and `!!opencv-matrix` tags (same length, so
/// lines and columns stay). Returns the text and whether it looked like OpenCV output.
fn strip_opencv(text: &str) -> (String, bool) {
    let mut opencv = false;
    let mut out = String::with_capacity(text.len());
    for (i, line) in text.split_inclusive('\n').enumerate() {
        if i == 0 && line.trim_start().starts_with("%YAML:") {
            opencv = true;
            let end = line.len() - line.trim_end_matches(['\n', '\r']).len();
            out.push_str(&" ".repeat(line.len() - end));
            out.push_str(&line[line.len() - end..]);
            continue;
        }
        if line.contains("!!opencv-matrix") {
            opencv = true;
            out.push_str(&line.replace("!!opencv-matrix", "               "));
        } else {
            out.push_str(line);
        }
    }
    (out, opencv)
}

const ROS_CAMERA_KEYS: [&str; 8] = [
    "image_width",
    "image_height",
    "camera_name",
    "camera_matrix",
    "distortion_model",
    "distortion_coefficients",
    "rectification_matrix",
    "projection_matrix",
];

/// Parses a camera from ROS `camera_info` or OpenCV YAML text; `file` names it in errors.
pub fn parse_camera(text: &str, file: &str) -> Result<CameraModel, CoreError> {
    let mut cx = Ctx::new(file);
    let (text, opencv) = strip_opencv(text);
    let Some(root) = cx.parse(&text) else {
        return cx.finish(None);
    };
    let cam = camera_from_tree(&mut cx, &root, opencv);
    cx.finish(cam)
}

fn camera_from_tree(cx: &mut Ctx, root: &Node, opencv: bool) -> Option<CameraModel> {
    let m = cx.map(root, "(root)")?;
    if !opencv {
        cx.check_keys(m, &ROS_CAMERA_KEYS, "");
    }
    let dim = |cx: &mut Ctx, key: &str| -> Option<u32> {
        match get(m, key) {
            Some(n) => {
                let v = cx.uint(n, key, u32::MAX as f64)?;
                if v == 0 {
                    cx.push(line_of(n), key, "must be > 0");
                    return None;
                }
                Some(v as u32)
            }
            None => {
                cx.push(line_of(root), key, "missing");
                None
            }
        }
    };
    let width = dim(cx, "image_width");
    let height = dim(cx, "image_height");
    let k = matrix(cx, m, root, "camera_matrix", opencv, Some(&[9]));
    if let Some(n) = get(m, "distortion_model") {
        match &n.value {
            Value::Str(s) if s == "plumb_bob" || s == "radtan" => {}
            _ => cx.push(
                line_of(n),
                "distortion_model",
                "only plumb_bob (k1 k2 p1 p2 k3) is supported",
            ),
        }
    }
    let dist = match get(m, "distortion_coefficients") {
        Some(_) => matrix(cx, m, root, "distortion_coefficients", opencv, None),
        None => Some(vec![0.0; 5]),
    };
    let dist = dist.and_then(|d| {
        let line = key_line(m, "distortion_coefficients");
        if d.len() < 4 {
            cx.push(
                line,
                "distortion_coefficients.data",
                format!("expected 4 or 5 coefficients, got {}", d.len()),
            );
            return None;
        }
        if d.iter().skip(5).any(|v| *v != 0.0) {
            cx.push(
                line,
                "distortion_coefficients.data",
                "coefficients beyond k3 (rational/thin-prism models) are not supported",
            );
            return None;
        }
        Some(Distortion {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d.get(4).copied().unwrap_or(0.0),
        })
    });
    let (width, height, k, dist) = (width?, height?, k?, dist?);
    let kline = key_line(m, "camera_matrix");
    let field = "camera_matrix.data";
    if k[1].abs() > 1e-9 * k[0].abs().max(1.0) {
        cx.push(kline, field, format!("skew {} is not supported", k[1]));
        return None;
    }
    if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        cx.push(
            kline,
            field,
            "expected [fx 0 cx; 0 fy cy; 0 0 1] (row-major)",
        );
        return None;
    }
    // ROS and OpenCV: (0,0) at the centre of the top-left pixel; tagnav: at its corner.
    match CameraModel::new(width, height, k[0], k[4], k[2] + 0.5, k[5] + 0.5, dist) {
        Ok(c) => Some(c),
        Err(CoreError::InvalidParameter {
            name,
            value,
            reason,
        }) => {
            let line = if ["k1", "k2", "p1", "p2", "k3"].contains(&name) {
                key_line(m, "distortion_coefficients")
            } else {
                kline
            };
            cx.push(
                line,
                &format!("camera_matrix ({name})"),
                format!("{value}: {reason}"),
            );
            None
        }
        Err(e) => {
            cx.push(kline, "camera_matrix", e.to_string());
            None
        }
    }
}

/// A `{rows, cols, [dt], data}` matrix field (ROS and OpenCV form) as its data.
fn matrix(
    cx: &mut Ctx,
    m: &[(Spanned<String>, Node)],
    parent: &Node,
    key: &str,
    opencv: bool,
    len: Option<&[usize]>,
) -> Option<Vec<f64>> {
    let Some(n) = get(m, key) else {
        cx.push(line_of(parent), key, "missing");
        return None;
    };
    let mm = cx.map(n, key)?;
    let allowed: &[&str] = if opencv {
        &["rows", "cols", "dt", "data"]
    } else {
        &["rows", "cols", "data"]
    };
    cx.check_keys(mm, allowed, key);
    let data_field = format!("{key}.data");
    let Some(dn) = get(mm, "data") else {
        cx.push(line_of(n), &data_field, "missing");
        return None;
    };
    let data = cx.numbers(dn, &data_field, len)?;
    let rows = get(mm, "rows").and_then(|r| cx.uint(r, &format!("{key}.rows"), 1e6));
    let cols = get(mm, "cols").and_then(|c| cx.uint(c, &format!("{key}.cols"), 1e6));
    if let (Some(r), Some(c)) = (rows, cols) {
        if (r * c) as usize != data.len() {
            cx.push(
                line_of(dn),
                &data_field,
                format!("{} numbers for a {r}x{c} matrix", data.len()),
            );
            return None;
        }
    }
    Some(data)
}

// ---------------------------------------------------------------------------------------
// Tag map

const TAG_KEYS: [&str; 7] = [
    "id",
    "family",
    "size",
    "pose",
    "position",
    "quaternion",
    "position_sigma",
];

/// Parses a tag map from YAML text; `file` names it in errors. Every bad entry is reported.
pub fn parse_tag_map(text: &str, file: &str) -> Result<TagMap, CoreError> {
    let mut cx = Ctx::new(file);
    let Some(root) = cx.parse(text) else {
        return cx.finish(None);
    };
    let map = tag_map_from_tree(&mut cx, &root);
    cx.finish(map)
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

// ---------------------------------------------------------------------------------------
// Robot

/// Parses a robot description from YAML text; `file` names it in errors.
pub fn parse_robot(text: &str, file: &str) -> Result<RobotConfig, CoreError> {
    let mut cx = Ctx::new(file);
    let Some(root) = cx.parse(text) else {
        return cx.finish(None);
    };
    let robot = robot_from_tree(&mut cx, &root);
    cx.finish(robot)
}

fn robot_from_tree(cx: &mut Ctx, root: &Node) -> Option<RobotConfig> {
    let m = cx.map(root, "(root)")?;
    cx.check_keys(
        m,
        &[
            "base_from_camera",
            "wheel_radius",
            "wheel_separation",
            "ticks_per_revolution",
        ],
        "",
    );
    let mount = match get(m, "base_from_camera") {
        Some(n) => cx.xyz_rpy(n, "base_from_camera"),
        None => {
            cx.push(line_of(root), "base_from_camera", "missing");
            None
        }
    };
    let r = cx.req_positive(m, root, "wheel_radius", "");
    let s = cx.req_positive(m, root, "wheel_separation", "");
    let ticks = match get(m, "ticks_per_revolution") {
        Some(_) => cx.req_positive(m, root, "ticks_per_revolution", ""),
        None => Some(DEFAULT_TICKS_PER_REVOLUTION),
    };
    match RobotConfig::new(mount?, r?, s?, ticks?) {
        Ok(r) => Some(r),
        Err(e) => {
            cx.push(line_of(root), "(robot)", e.to_string());
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file_errors(e: &CoreError) -> Vec<(Option<usize>, String)> {
        match e {
            CoreError::File { line, field, .. } => vec![(*line, field.clone())],
            CoreError::FileErrors { errors, .. } => errors.iter().flat_map(file_errors).collect(),
            _ => vec![],
        }
    }

    const ROS: &str = "image_width: 640
image_height: 480
camera_name: d435
camera_matrix:
  rows: 3
  cols: 3
  data: [615.0, 0.0, 319.5, 0.0, 616.0, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.1, 0.02, 0.001, -0.002, 0.003]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [615.0, 0.0, 319.5, 0.0, 0.0, 616.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
";

    const OPENCV: &str = "%YAML:1.0
---
calibration_time: \"Thu 01 Jan 2026\"
image_width: 640
image_height: 480
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 615., 0., 319.5, 0., 616., 239.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.1, 0.02, 0.001, -0.002, 0.003 ]
avg_reprojection_error: 0.21
";

    #[test]
    fn ros_and_opencv_cameras_agree_and_shift_the_principal_point() {
        for (text, name) in [(ROS, "ros.yaml"), (OPENCV, "cv.yaml")] {
            let c = parse_camera(text, name).unwrap();
            assert_eq!((c.width, c.height), (640, 480));
            assert_eq!((c.fx, c.fy), (615.0, 616.0));
            assert_eq!((c.cx, c.cy), (320.0, 240.0), "{name}");
            assert_eq!(c.distortion.k1, -0.1);
            assert_eq!(c.distortion.p2, -0.002);
            assert_eq!(c.distortion.k3, 0.003);
        }
    }

    #[test]
    fn camera_errors_name_line_and_field() {
        let bad = ROS.replace("616.0, 239.5", "-616.0, 239.5");
        let e = parse_camera(&bad, "cam.yaml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("cam.yaml:4: camera_matrix (fy)"), "{msg}");
        let bad = ROS.replace("plumb_bob", "equidistant");
        let errs = file_errors(&parse_camera(&bad, "cam.yaml").unwrap_err());
        assert_eq!(errs, vec![(Some(8), "distortion_model".to_string())]);
        let bad = ROS.replace("camera_name: d435", "camera_nmae: d435");
        let errs = file_errors(&parse_camera(&bad, "cam.yaml").unwrap_err());
        assert_eq!(errs, vec![(Some(3), "camera_nmae".to_string())]);
        let bad = ROS.replace(
            "[615.0, 0.0, 319.5, 0.0, 616.0, 239.5, 0.0, 0.0, 1.0]",
            "[615.0, 0.0]",
        );
        let errs = file_errors(&parse_camera(&bad, "cam.yaml").unwrap_err());
        assert_eq!(errs, vec![(Some(7), "camera_matrix.data".to_string())]);
        let bad = ROS.replace("image_width: 640", "image_width: .nan");
        let errs = file_errors(&parse_camera(&bad, "cam.yaml").unwrap_err());
        assert_eq!(errs, vec![(Some(1), "image_width".to_string())]);
        // principal point outside the image
        let bad = OPENCV.replace("319.5", "900.0");
        let e = parse_camera(&bad, "cv.yaml").unwrap_err().to_string();
        assert!(e.contains("cv.yaml:7: camera_matrix (cx)"), "{e}");
        // not YAML at all
        let e = parse_camera("a: [1, 2\nb: {", "x.yaml").unwrap_err();
        assert!(e.to_string().starts_with("x.yaml"), "{e}");
    }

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
        let errs = file_errors(&e);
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
    fn robot_file() {
        let text = "base_from_camera: {x: 0.1, y: 0.0, z: 0.25, roll: -1.5707963267948966, pitch: 0, yaw: -1.5707963267948966}
wheel_radius: 0.035
wheel_separation: 0.230
";
        let r = parse_robot(text, "robot.yaml").unwrap();
        let expect = RobotConfig::forward_camera(0.1, 0.0, 0.25);
        assert!((r.base_from_camera.translation - expect.translation).norm() < 1e-12);
        assert!((r.base_from_camera.rotation.inverse() * expect.rotation).angle() < 1e-12);
        assert_eq!(r.ticks_per_revolution, DEFAULT_TICKS_PER_REVOLUTION);
        let bad = text
            .replace("0.035", "-1")
            .replace("wheel_separation", "wheel_sep");
        let mut errs = file_errors(&parse_robot(&bad, "robot.yaml").unwrap_err());
        errs.sort();
        assert_eq!(
            errs,
            vec![
                (Some(1), "wheel_separation".to_string()),
                (Some(2), "wheel_radius".to_string()),
                (Some(3), "wheel_sep".to_string())
            ]
        );
    }

    #[test]
    fn missing_file_is_named() {
        let e = load_robot(Path::new("/nonexistent/robot.yaml")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/robot.yaml"));
    }
}

#[cfg(test)]
mod example_files {
    use super::*;

    fn example(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../examples/config")
            .join(name)
    }

    #[test]
    fn the_example_files_load() {
        let a = load_camera(&example("camera.yaml")).unwrap();
        let b = load_camera(&example("camera_opencv.yaml")).unwrap();
        assert_eq!(a, b);
        assert_eq!(a, CameraModel::d435_640x480());
        let m = load_tag_map(&example("map.yaml")).unwrap();
        assert_eq!(m.len(), 5);
        let t0 = m.get(TagFamilyKind::Tag36h11, 0).unwrap().map_from_tag;
        let t4 = m.get(TagFamilyKind::Tag36h11, 4).unwrap().map_from_tag;
        assert!((t0.rotation.inverse() * t4.rotation).angle() < 1e-6);
        let r = load_robot(&example("robot.yaml")).unwrap();
        let t = RobotConfig::turtlebot2();
        assert!(
            (r.base_from_camera.rotation.inverse() * t.base_from_camera.rotation).angle() < 1e-6
        );
        assert_eq!(r.wheel_radius, t.wheel_radius);
    }
}
