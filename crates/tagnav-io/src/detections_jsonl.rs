//! Tag detections as JSON lines: precomputed detections (another detector's, a bag's) for
//! `tagnav map`; reader and writer.
//!
//! One detection per line, a JSON object:
//!
//! ```text
//! {"t": 12.033, "camera": "cam0", "family": "tag36h11", "id": 7,
//!  "corners": [[311.2, 240.8], [352.9, 241.3], [352.4, 199.7], [310.8, 199.1]], "size": 0.16}
//! ```
//! (on one line), with
//! - `t`: the frame's stamp (s), on the odometry's clock; detections of one frame share it;
//! - `camera`: the camera's name in the rig (`cam0`, ...), as the camera files name it;
//! - `family`, `id`: the tag (family names as `tagnav tags list` prints them);
//! - `corners`: four `[x, y]` in raw (distorted) pixels, in the order `tagnav detect` prints
//!   them: the tag's bottom-left, bottom-right, top-right, top-left corner (the tag's own
//!   orientation: counter-clockwise as seen in the image, AprilTag 3's order), in tagnav's
//!   pixel convention, `(0,0)` the top-left corner of the top-left pixel (a detector that
//!   puts `(0,0)` at the centre of that pixel, as OpenCV does, is 0.5 px off: add 0.5);
//! - `size` (optional): the tag's black border edge (m); else the map command's `--size`
//!   or the anchor map's.
//!
//! Other fields (`hamming`, `decision_margin`, ...) are allowed and ignored; blank lines
//! and lines starting with `#` are skipped.
//!
//! Errors name the file and line: not JSON or a missing/mistyped field, an unknown family,
//! an id beyond its family, a camera the rig does not have, a stamp or corner that is not
//! finite (JSON has no NaN: `NaN` or `null` is a parse error), a size that is not positive.
//! **Stamps must not decrease** from one line to the next: the file is not sorted
//! silently, a decrease is an error naming both lines' stamps (sort the file by `t`
//! first if your tool writes out of order).

use crate::IoError;
use nalgebra::Point2;
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::Path;
use tagnav_core::TagFamilyKind;

/// One detection line.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionRecord {
    /// Frame stamp (s).
    pub stamp: f64,
    /// Index of the camera in the camera list given to the reader.
    pub camera: usize,
    /// Family.
    pub family: TagFamilyKind,
    /// Id.
    pub id: u32,
    /// Raw pixel corners, detection order.
    pub corners: [Point2<f64>; 4],
    /// Black border edge (m), when given.
    pub size: Option<f64>,
}

#[derive(Deserialize)]
struct Line {
    t: f64,
    camera: String,
    family: String,
    id: u32,
    corners: [[f64; 2]; 4],
    #[serde(default)]
    size: Option<f64>,
}

/// Reads a detections file; `cameras` are the rig's camera names (index = position).
pub fn read_detections_jsonl(
    path: &Path,
    cameras: &[&str],
) -> Result<Vec<DetectionRecord>, IoError> {
    let text = crate::file::read_text(path, crate::file::TextKind::Table)?;
    parse_detections_jsonl(&text, path, cameras)
}

/// Parses the text of a detections file; `file` names it in errors.
pub fn parse_detections_jsonl(
    text: &str,
    file: &Path,
    cameras: &[&str],
) -> Result<Vec<DetectionRecord>, IoError> {
    let err = |line: usize, message: String| IoError::Line {
        file: file.to_path_buf(),
        line,
        message,
    };
    let mut out = Vec::new();
    let mut previous: Option<(f64, usize)> = None;
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let s = raw.trim();
        if s.is_empty() || s.starts_with('#') {
            continue;
        }
        let l: Line = serde_json::from_str(s).map_err(|e| {
            err(
                n,
                format!("not a detection (JSON object with t, camera, family, id, corners): {e}"),
            )
        })?;
        if !l.t.is_finite() {
            return Err(err(n, format!("t = {} is not finite", l.t)));
        }
        if let Some((t0, l0)) = previous {
            if l.t < t0 {
                return Err(err(
                    n,
                    format!("t = {} s is before line {l0}'s t = {t0} s: detections must be in time order (sort the file by t)", l.t),
                ));
            }
        }
        previous = Some((l.t, n));
        let camera = cameras.iter().position(|c| *c == l.camera).ok_or_else(|| {
            err(
                n,
                format!(
                    "camera '{}' is not in the rig (cameras: {})",
                    l.camera,
                    cameras.join(", ")
                ),
            )
        })?;
        let family: TagFamilyKind = l
            .family
            .parse()
            .map_err(|e: tagnav_core::CoreError| err(n, format!("family: {e}")))?;
        family
            .family()
            .code(l.id)
            .map_err(|e| err(n, format!("id: {e}")))?;
        if let Some(k) = l.corners.iter().flatten().position(|v| !v.is_finite()) {
            return Err(err(n, format!("corners[{}] is not finite", k / 2)));
        }
        if let Some(sz) = l.size {
            if !(sz.is_finite() && sz > 0.0) {
                return Err(err(n, format!("size = {sz} must be positive (m)")));
            }
        }
        out.push(DetectionRecord {
            stamp: l.t,
            camera,
            family,
            id: l.id,
            corners: l.corners.map(|[x, y]| Point2::new(x, y)),
            size: l.size,
        });
    }
    Ok(out)
}

/// The text of a detections file (`cameras` names the records' camera indices).
pub fn detections_jsonl(records: &[DetectionRecord], cameras: &[&str]) -> String {
    let mut s = String::with_capacity(records.len() * 160);
    for r in records {
        let name = cameras.get(r.camera).copied().unwrap_or("cam?");
        let c = &r.corners;
        let _ = write!(
            s,
            "{{\"t\":{:?},\"camera\":{},\"family\":\"{}\",\"id\":{},\"corners\":[[{:?},{:?}],[{:?},{:?}],[{:?},{:?}],[{:?},{:?}]]",
            r.stamp,
            serde_json::to_string(name).unwrap_or_else(|_| "\"\"".into()),
            r.family,
            r.id,
            c[0].x, c[0].y, c[1].x, c[1].y, c[2].x, c[2].y, c[3].x, c[3].y
        );
        if let Some(sz) = r.size {
            let _ = write!(s, ",\"size\":{sz:?}");
        }
        s.push_str("}\n");
    }
    s
}

/// Writes a detections file (atomically).
pub fn write_detections_jsonl(
    path: &Path,
    records: &[DetectionRecord],
    cameras: &[&str],
) -> Result<(), IoError> {
    crate::write_atomic(path, detections_jsonl(records, cameras).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAMS: [&str; 2] = ["cam0", "cam1"];

    fn parse(text: &str) -> Result<Vec<DetectionRecord>, IoError> {
        parse_detections_jsonl(text, Path::new("d.jsonl"), &CAMS)
    }

    fn line_err(r: Result<Vec<DetectionRecord>, IoError>) -> (usize, String) {
        match r {
            Err(IoError::Line { line, message, .. }) => (line, message),
            other => panic!("expected a line error, got {other:?}"),
        }
    }

    const GOOD: &str = r#"# a comment
{"t": 1.5, "camera": "cam0", "family": "tag36h11", "id": 7, "corners": [[1,2],[3,4],[5,6],[7,8]], "size": 0.16, "hamming": 0}

{"t": 1.5, "camera": "cam1", "family": "tag36h11", "id": 8, "corners": [[1,2],[3,4],[5,6],[7,8.5]]}
"#;

    #[test]
    fn reads_and_round_trips() {
        let r = parse(GOOD).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!((r[0].camera, r[0].id, r[0].size), (0, 7, Some(0.16)));
        assert_eq!((r[1].camera, r[1].size), (1, None));
        assert_eq!(r[1].corners[3], Point2::new(7.0, 8.5));
        let back = parse(&detections_jsonl(&r, &CAMS)).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn bad_lines_are_named() {
        let base = r#"{"t": 1.0, "camera": "cam0", "family": "tag36h11", "id": 7, "corners": [[1,2],[3,4],[5,6],[7,8]]}"#;
        let (l, m) = line_err(parse(&format!("{base}\n{}", base.replace("cam0", "cam9"))));
        assert_eq!(l, 2);
        assert!(m.contains("camera 'cam9' is not in the rig"), "{m}");
        let (l, m) = line_err(parse(&format!("{base}\n{}", base.replace("1.0", "0.5"))));
        assert_eq!(l, 2);
        assert!(m.contains("before line 1"), "{m}");
        let (l, m) = line_err(parse(&base.replace("[5,6]", "[NaN,6]")));
        assert_eq!(l, 1);
        assert!(m.contains("not a detection"), "{m}");
        let (_, m) = line_err(parse(&base.replace("[5,6]", "[null,6]")));
        assert!(m.contains("not a detection"), "{m}");
        let (_, m) = line_err(parse(&base.replace("[5,6]", "[1e999,6]")));
        assert!(
            m.contains("corners[2] is not finite") || m.contains("not a detection"),
            "{m}"
        );
        let (_, m) = line_err(parse(&base.replace("tag36h11", "tag99h9")));
        assert!(m.contains("family"), "{m}");
        let (_, m) = line_err(parse(&base.replace("\"id\": 7", "\"id\": 9999")));
        assert!(m.contains("id"), "{m}");
        let (_, m) = line_err(parse(&base.replace("}", ", \"size\": -1}")));
        assert!(m.contains("size"), "{m}");
        let (_, m) = line_err(parse(&base.replace("[7,8]", "")));
        assert!(m.contains("not a detection"), "{m}");
    }
}
