//! The YAML layer under the camera, tag map and robot readers: a YAML tree with a line for
//! every node, and a context that collects every error of one file.
//!
//! Every reader reports errors as [`IoError::Field`] naming the file, the line (1-based)
//! and the field (`tags[3].size`); when a file has several bad entries, each is reported
//! ([`IoError::Fields`]). Unknown fields are errors (typos must not pass silently), except
//! in OpenCV files, which carry many tool-specific extras.

use crate::IoError;
use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_saphyr::Spanned;
use std::fmt;
use std::path::{Path, PathBuf};
use tagnav_core::Se3;

/// Reads a YAML file's text; the error names the file.
pub(crate) fn read(path: &Path) -> Result<(String, String), IoError> {
    let text = crate::file::read_text(path, crate::file::TextKind::Config)?;
    Ok((text, path.display().to_string()))
}

/// A YAML value; numbers as `f64` (integers too), booleans without their value (no
/// field of ours is a boolean).
#[derive(Debug, Clone)]
pub(crate) enum Value {
    /// `~`, `null` or nothing.
    Null,
    /// `true` or `false`.
    Bool,
    /// A number.
    Num(f64),
    /// A string.
    Str(String),
    /// A sequence.
    Seq(Vec<Node>),
    /// A mapping, keys with their lines.
    Map(Vec<(Spanned<String>, Node)>),
}

/// A value with its place in the text.
pub(crate) type Node = Spanned<Value>;

/// The entries of a mapping.
pub(crate) type Entries = [(Spanned<String>, Node)];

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

/// The line of a node (1-based), when known.
pub(crate) fn line_of(n: &Node) -> Option<usize> {
    let l = n.referenced.line() as usize;
    (l > 0).then_some(l)
}

/// Collects errors of one file.
pub(crate) struct Ctx<'a> {
    file: &'a str,
    pub(crate) errors: Vec<IoError>,
}

impl<'a> Ctx<'a> {
    pub(crate) fn new(file: &'a str) -> Self {
        Self {
            file,
            errors: Vec::new(),
        }
    }
    fn error(&self, line: Option<usize>, field: &str, message: impl Into<String>) -> IoError {
        IoError::Field {
            file: PathBuf::from(self.file),
            line,
            field: field.to_string(),
            message: message.into(),
        }
    }
    pub(crate) fn push(&mut self, line: Option<usize>, field: &str, message: impl Into<String>) {
        let e = self.error(line, field, message);
        self.errors.push(e);
    }
    pub(crate) fn finish<T>(self, value: Option<T>) -> Result<T, IoError> {
        let mut errors = self.errors;
        match (errors.len(), value) {
            (0, Some(v)) => Ok(v),
            (0, None) => Err(IoError::Field {
                file: PathBuf::from(self.file),
                line: None,
                field: "(file)".into(),
                message: "invalid".into(),
            }),
            (1, _) => Err(errors.remove(0)),
            _ => Err(IoError::Fields {
                file: PathBuf::from(self.file),
                errors,
            }),
        }
    }
    /// Parses `text` of `file` and builds a value from its tree with `build`, reporting
    /// every error the parse and the build found (the one entry of each YAML reader).
    pub(crate) fn read<T>(
        file: &str,
        text: &str,
        build: impl FnOnce(&mut Ctx, &Node) -> Option<T>,
    ) -> Result<T, IoError> {
        let mut cx = Ctx::new(file);
        let Some(root) = cx.parse(text) else {
            return cx.finish(None);
        };
        let value = build(&mut cx, &root);
        cx.finish(value)
    }
    pub(crate) fn parse(&mut self, text: &str) -> Option<Node> {
        // NaN/inf reach the visitor so that they are reported per field, not per file.
        let mut options = serde_saphyr::Options::default();
        options.non_finite_float_policy = serde_saphyr::NonFiniteFloatPolicy::PassThrough;
        match serde_saphyr::from_str_with_options::<Node>(text, options) {
            Ok(n) => Some(n),
            Err(e) => {
                let line = e.location().map(|l| l.line() as usize).filter(|l| *l > 0);
                self.errors.push(IoError::Yaml {
                    file: PathBuf::from(self.file),
                    line,
                    source: Box::new(e),
                });
                None
            }
        }
    }
    /// The node as a mapping; records an error otherwise.
    pub(crate) fn map<'n>(&mut self, n: &'n Node, field: &str) -> Option<&'n Entries> {
        match &n.value {
            Value::Map(m) => Some(m),
            _ => {
                self.push(line_of(n), field, "expected a mapping");
                None
            }
        }
    }
    /// Records an error for every key not in `allowed`.
    pub(crate) fn check_keys(&mut self, m: &Entries, allowed: &[&str], path: &str) {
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
    pub(crate) fn num(&mut self, n: &Node, field: &str) -> Option<f64> {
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
    pub(crate) fn req_num(
        &mut self,
        m: &Entries,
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
    pub(crate) fn req_positive(
        &mut self,
        m: &Entries,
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
    pub(crate) fn uint(&mut self, n: &Node, field: &str, max: f64) -> Option<u64> {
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
    pub(crate) fn numbers(
        &mut self,
        n: &Node,
        field: &str,
        len: Option<&[usize]>,
    ) -> Option<Vec<f64>> {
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
    pub(crate) fn xyz_rpy(&mut self, n: &Node, path: &str) -> Option<Se3> {
        let m = self.map(n, path)?;
        let keys = ["x", "y", "z", "roll", "pitch", "yaw"];
        self.check_keys(m, &keys, path);
        let vals: Vec<Option<f64>> = keys.iter().map(|k| self.req_num(m, n, k, path)).collect();
        let v: Vec<f64> = vals.into_iter().collect::<Option<Vec<f64>>>()?;
        Some(Se3::from_xyz_rpy(v[0], v[1], v[2], v[3], v[4], v[5]))
    }
}

/// The value of `key` in a mapping.
pub(crate) fn get<'n>(m: &'n Entries, key: &str) -> Option<&'n Node> {
    m.iter().find(|(k, _)| k.value == key).map(|(_, n)| n)
}

/// The line of a key in a mapping.
pub(crate) fn key_line(m: &Entries, key: &str) -> Option<usize> {
    m.iter()
        .find(|(k, _)| k.value == key)
        .map(|(k, _)| k.referenced.line() as usize)
        .filter(|l| *l > 0)
}

/// `path.key` (or `key` at the root).
pub(crate) fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}
