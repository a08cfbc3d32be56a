//! The frames of a recording's images folder and their stamps: `times.csv`, or stamps
//! as file names; reader and writer.
//!
//! `file,t` or `file,t,arrival`: the image file name, the stamp (s, middle of the
//! exposure) and optionally when the frame reached the computer (s; default: `t`), which
//! orders frames against odometry as they arrived. Without `times.csv`, each image's stamp
//! is its file name, e.g. `1699999999.123456.png`.

use crate::csv::csv_lines;
use crate::IoError;
use std::path::{Path, PathBuf};

/// One image of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameEntry {
    /// Image file.
    pub path: PathBuf,
    /// Stamp (s).
    pub stamp: f64,
    /// Arrival time (s), orders the frame against odometry.
    pub arrival: f64,
}

/// Parses `times.csv` of the images folder `dir`.
pub fn parse_times_csv(text: &str, file: &Path, dir: &Path) -> Result<Vec<FrameEntry>, IoError> {
    let err = |line: usize, message: String| IoError::Line {
        file: file.to_path_buf(),
        line,
        message,
    };
    let mut lines = csv_lines(text);
    let (hline, header) = lines
        .next()
        .ok_or_else(|| err(1, "empty file: expected a header `file,t`".into()))?;
    let names: Vec<String> = header.iter().map(|h| h.to_ascii_lowercase()).collect();
    let (Some(cf), Some(ct)) = (
        names.iter().position(|n| n == "file"),
        names.iter().position(|n| n == "t"),
    ) else {
        return Err(err(
            hline,
            format!(
                "header {:?} must name the columns `file` and `t` (optional `arrival`)",
                header.join(",")
            ),
        ));
    };
    let ca = names.iter().position(|n| n == "arrival");
    let mut out = Vec::new();
    for (line, fields) in lines {
        if fields.len() != names.len() {
            return Err(err(
                line,
                format!("{} fields, the header has {}", fields.len(), names.len()),
            ));
        }
        let num = |k: usize, what: &str| -> Result<f64, IoError> {
            crate::csv::bounded_number(what, fields[k], crate::csv::MAX_ABS_STAMP_S)
                .map_err(|m| err(line, m))
        };
        let stamp = num(ct, "t")?;
        let arrival = match ca {
            Some(k) => num(k, "arrival")?,
            None => stamp,
        };
        let path = dir.join(fields[cf]);
        match std::fs::metadata(&path) {
            Ok(m) if m.is_file() => {}
            Ok(m) => {
                return Err(err(
                    line,
                    format!(
                        "image {} is {}, not a regular file",
                        path.display(),
                        crate::file::file_type_name(&m)
                    ),
                ))
            }
            Err(e) => {
                return Err(err(
                    line,
                    format!("image {}: {}", path.display(), crate::file::os_reason(&e)),
                ))
            }
        }
        out.push(FrameEntry {
            path,
            stamp,
            arrival,
        });
    }
    out.sort_by(|a, b| {
        a.arrival
            .total_cmp(&b.arrival)
            .then(a.stamp.total_cmp(&b.stamp))
    });
    Ok(out)
}

/// The stamp in an image file name: the stem as seconds, e.g. `1699999999.123456.png`.
pub fn stamp_from_file_name(path: &Path) -> Option<f64> {
    let stem = path.file_stem()?.to_str()?;
    stem.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// The images of a folder with their stamps: from `times.csv` when present, else from the
/// file names (`.png`, `.jpg`, `.jpeg`, `.pgm`).
pub fn list_frames(dir: &Path) -> Result<Vec<FrameEntry>, IoError> {
    let times = dir.join("times.csv");
    // Any kind of node named times.csv is meant as the stamps: read_text refuses a
    // folder or a pipe by that name instead of falling back to the file names.
    if std::fs::symlink_metadata(&times).is_ok() {
        return parse_times_csv(&crate::atomic::read_text(&times)?, &times, dir);
    }
    let io = |source| IoError::Read {
        file: dir.to_path_buf(),
        source,
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        if !["png", "jpg", "jpeg", "pgm"].contains(&ext.as_str()) {
            continue;
        }
        let stamp = stamp_from_file_name(&path).ok_or_else(|| IoError::File {
            file: path.clone(),
            message: "no times.csv, and the file name is not a stamp in seconds (e.g. 1699999999.123456.png)".into(),
        })?;
        out.push(FrameEntry {
            path,
            stamp,
            arrival: stamp,
        });
    }
    out.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
    Ok(out)
}

/// `times.csv` text of `frames`, each `path` written as given (relative to the images
/// folder: the file name).
pub fn times_csv(frames: &[FrameEntry]) -> String {
    let mut s = String::from("file,t,arrival\n");
    for f in frames {
        s.push_str(&format!(
            "{},{:.9},{:.9}\n",
            f.path.display(),
            f.stamp,
            f.arrival
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_from_file_names() {
        assert_eq!(
            stamp_from_file_name(Path::new("a/1699999999.123456.png")),
            Some(1699999999.123456)
        );
        assert_eq!(stamp_from_file_name(Path::new("frame_01.png")), None);
    }
}
