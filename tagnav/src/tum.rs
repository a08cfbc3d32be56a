//! TUM trajectory files, the format `evo` reads: one pose per line,
//! `timestamp tx ty tz qx qy qz qw` (seconds, metres, unit quaternion), `#` starts a comment
//! line (Sturm et al., "A Benchmark for the Evaluation of RGB-D SLAM Systems", IROS 2012,
//! the TUM RGB-D benchmark's file format page).
//!
//! Planar poses are written with `z = 0` and the yaw as a rotation about z:
//! `q = (0, 0, sin(yaw/2), cos(yaw/2))`. Files are written to a temporary file in the same
//! directory and renamed over the target, so a reader never sees half a file.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use tagnav_core::{Se2, Se3, So3};
use thiserror::Error;

/// What can go wrong while reading a TUM file.
#[derive(Debug, Error)]
pub enum TumError {
    /// The file could not be read.
    #[error("{file}: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A line that is not `t x y z qx qy qz qw` with finite numbers and a non-zero quaternion.
    #[error("{file}:{line}: {message}")]
    Parse {
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        message: String,
    },
}

/// Decimal places written for the stamp (1 ns) and the pose values (1 nm, 1e-9 of a
/// quaternion component): finer than any sensor, round-trips to 1e-9.
const DIGITS: usize = 9;

/// Writes planar poses as a TUM trajectory (`z = 0`, yaw about z).
pub fn write_tum(path: &Path, poses: &[(f64, Se2)]) -> std::io::Result<()> {
    let se3: Vec<(f64, Se3)> = poses.iter().map(|(t, p)| (*t, p.to_se3())).collect();
    write_tum_se3(path, &se3)
}

/// Writes 3D poses as a TUM trajectory.
pub fn write_tum_se3(path: &Path, poses: &[(f64, Se3)]) -> std::io::Result<()> {
    let mut text = String::with_capacity(poses.len() * 96 + 32);
    text.push_str("# timestamp tx ty tz qx qy qz qw\n");
    for (t, pose) in poses {
        let tr = pose.translation;
        let q = pose.rotation.quaternion;
        // w >= 0 keeps one of the two equivalent signs, so files diff cleanly.
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        let _ = writeln!(
            text,
            "{t:.d$} {:.d$} {:.d$} {:.d$} {:.d$} {:.d$} {:.d$} {:.d$}",
            tr.x,
            tr.y,
            tr.z,
            s * q.i,
            s * q.j,
            s * q.k,
            s * q.w,
            d = DIGITS
        );
    }
    write_atomically(path, text.as_bytes())
}

/// Writes `bytes` to a temporary file beside `path`, then renames it over `path`.
fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "trajectory.tum".to_string());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Reads a TUM trajectory. Blank lines and lines starting with `#` are skipped; every other
/// line must hold eight finite numbers with a non-zero quaternion (normalised on reading).
pub fn read_tum(path: &Path) -> Result<Vec<(f64, Se3)>, TumError> {
    let text = std::fs::read_to_string(path).map_err(|source| TumError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    parse_tum(&text, path)
}

/// Parses the text of a TUM trajectory; `file` names it in errors.
pub fn parse_tum(text: &str, file: &Path) -> Result<Vec<(f64, Se3)>, TumError> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err = |message: String| TumError::Parse {
            file: file.to_path_buf(),
            line: i + 1,
            message,
        };
        let mut v = [0.0f64; 8];
        let mut n = 0;
        for field in line.split_whitespace() {
            if n == 8 {
                return Err(err(format!(
                    "more than 8 fields (expected `t x y z qx qy qz qw`): {line:?}"
                )));
            }
            v[n] = field
                .parse::<f64>()
                .map_err(|e| err(format!("field {} {field:?} is not a number: {e}", n + 1)))?;
            if !v[n].is_finite() {
                return Err(err(format!("field {} {field:?} is not finite", n + 1)));
            }
            n += 1;
        }
        if n != 8 {
            return Err(err(format!(
                "{n} fields, expected 8 (`t x y z qx qy qz qw`): {line:?}"
            )));
        }
        let q = Quaternion::new(v[7], v[4], v[5], v[6]);
        let norm = q.norm();
        if norm <= 1e-9 {
            return Err(err(format!("quaternion has zero norm: {line:?}")));
        }
        let rotation = So3::from_quaternion(UnitQuaternion::from_quaternion(q));
        out.push((v[0], Se3::new(rotation, Vector3::new(v[1], v[2], v[3]))));
    }
    Ok(out)
}
