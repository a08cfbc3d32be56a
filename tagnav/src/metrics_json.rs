//! The JSON of a run's figures (`metrics.json`, `--json`) never holds `null` or `NaN`.
//!
//! serde_json writes a non-finite `f64` (NaN, ±inf) as `null`, and an `Option` that is
//! `None` as `null` too, so a reader cannot tell a figure that overflowed from one that
//! does not exist, nor why. The rule, for every figure type of `sim`, `localize` and
//! `demo` ([`crate::scenarios::Metrics`]):
//!
//! - a figure that cannot be computed (a method that never got a fix, an estimate with no
//!   pose paired with the ground truth, no ground truth at all) is **absent** from the JSON
//!   (`skip_serializing_if`), and the top-level object's [`MISSING_KEY`] member says why,
//!   keyed by the figure's dotted path: `"missing": {"methods.thesis.ekf": "..."}`;
//! - a number that is not finite is removed by [`finite_json`] the same way, with the
//!   reason [`NOT_FINITE`] (its path in `missing`), so no `null` is ever written silently.
//!
//! `missing` is absent when every figure is there (a normal run's JSON is unchanged).

use serde::Serialize;
use serde_json::{Map, Value};

/// The top-level member listing the absent figures and why.
pub const MISSING_KEY: &str = "missing";

/// Why a number was removed.
pub const NOT_FINITE: &str =
    "not a finite number (infinite or undefined: the values overflowed the arithmetic)";

/// `value` as JSON with every `null` (a non-finite number) removed and listed under
/// [`MISSING_KEY`] of the top-level object (see the module docs); a `null` inside an array
/// is replaced by the string [`NOT_FINITE`] (the array keeps its length).
pub fn finite_json<T: Serialize>(value: &T) -> Result<Value, serde_json::Error> {
    let mut v = serde_json::to_value(value)?;
    let mut removed: Vec<String> = Vec::new();
    strip_nulls(&mut v, "", &mut removed);
    if removed.is_empty() {
        return Ok(v);
    }
    let Value::Object(top) = &mut v else {
        return Ok(v);
    };
    let missing = top
        .entry(MISSING_KEY)
        .or_insert_with(|| Value::Object(Map::new()));
    if let Value::Object(m) = missing {
        for path in removed {
            m.insert(path, Value::String(NOT_FINITE.to_string()));
        }
    }
    Ok(v)
}

/// [`finite_json`] as pretty text (two-space indents, as `serde_json::to_string_pretty`):
/// the type's own JSON, members in its order, when it has no `null`; else the guarded
/// JSON, whose members come sorted by name (serde_json's map).
pub fn to_json_pretty<T: Serialize>(value: &T) -> Result<String, serde_json::Error> {
    if !has_null(&serde_json::to_value(value)?) {
        return serde_json::to_string_pretty(value);
    }
    serde_json::to_string_pretty(&finite_json(value)?)
}

/// Whether `v` holds a `null` anywhere.
fn has_null(v: &Value) -> bool {
    match v {
        Value::Null => true,
        Value::Object(map) => map.values().any(has_null),
        Value::Array(items) => items.iter().any(has_null),
        _ => false,
    }
}

fn strip_nulls(v: &mut Value, path: &str, removed: &mut Vec<String>) {
    let join = |key: &str| {
        if path.is_empty() {
            key.to_string()
        } else {
            format!("{path}.{key}")
        }
    };
    match v {
        Value::Object(map) => {
            let nulls: Vec<String> = map
                .iter()
                .filter(|(_, x)| x.is_null())
                .map(|(k, _)| k.clone())
                .collect();
            for k in nulls {
                map.remove(&k);
                removed.push(join(&k));
            }
            for (k, x) in map.iter_mut() {
                strip_nulls(x, &join(k), removed);
            }
        }
        Value::Array(items) => {
            for (i, x) in items.iter_mut().enumerate() {
                let p = format!("{path}[{i}]");
                if x.is_null() {
                    *x = Value::String(NOT_FINITE.to_string());
                    removed.push(p);
                } else {
                    strip_nulls(x, &p, removed);
                }
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Inner {
        a: f64,
        b: f64,
    }

    #[derive(Serialize)]
    struct Outer {
        x: f64,
        inner: Inner,
        list: Vec<f64>,
    }

    #[derive(Serialize)]
    struct Unsorted {
        zeta: f64,
        alpha: f64,
    }

    #[test]
    fn non_finite_numbers_are_removed_and_named() {
        let v = Outer {
            x: f64::NAN,
            inner: Inner {
                a: 1.5,
                b: f64::INFINITY,
            },
            list: vec![1.0, f64::NEG_INFINITY],
        };
        let text = to_json_pretty(&v).unwrap();
        assert!(!text.contains("null") && !text.contains("NaN"), "{text}");
        let j: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(j["inner"]["a"], 1.5);
        assert!(j.get("x").is_none() && j["inner"].get("b").is_none());
        for path in ["x", "inner.b", "list[1]"] {
            assert_eq!(j[MISSING_KEY][path], NOT_FINITE, "{path}: {text}");
        }
        assert_eq!(j["list"][1], NOT_FINITE);
    }

    #[test]
    fn finite_json_is_the_plain_json_when_everything_is_finite() {
        let v = Outer {
            x: 0.25,
            inner: Inner { a: 1.0, b: -2.0 },
            list: vec![3.0],
        };
        assert_eq!(
            to_json_pretty(&v).unwrap(),
            serde_json::to_string_pretty(&v).unwrap()
        );
        // members in the type's order, not sorted
        let u = Unsorted {
            zeta: 1.0,
            alpha: 2.0,
        };
        let text = to_json_pretty(&u).unwrap();
        assert!(text.find("zeta") < text.find("alpha"), "{text}");
    }
}
