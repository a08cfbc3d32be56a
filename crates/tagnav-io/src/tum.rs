//! TUM trajectory files, the format `evo` reads: one pose per line,
//! `timestamp tx ty tz qx qy qz qw` (seconds, metres, unit quaternion), `#` starts a comment
//! line (Sturm et al., "A Benchmark for the Evaluation of RGB-D SLAM Systems", IROS 2012,
//! the TUM RGB-D benchmark's file format page).
//!
//! Planar poses are written with `z = 0` and the yaw as a rotation about z:
//! `q = (0, 0, sin(yaw/2), cos(yaw/2))`. Files are written through
//! [`crate::write_atomic`], so a reader never sees half a file.

use std::fmt::Write as _;
use std::path::Path;

use crate::csv::{bounded_number, MAX_ABS_POSITION_M, MAX_ABS_STAMP_S};
use crate::IoError;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use tagnav_core::{Se2, Se3, So3, Stamped, Trajectory};

/// Decimal places written for the stamp (1 ns) and the pose values (1 nm, 1e-9 of a
/// quaternion component): finer than any sensor, round-trips to 1e-9.
const DIGITS: usize = 9;

/// The names of a TUM line's eight fields, for messages.
const TUM_FIELDS: [&str; 8] = ["t", "tx", "ty", "tz", "qx", "qy", "qz", "qw"];

/// Writes planar poses as a TUM trajectory (`z = 0`, yaw about z).
pub fn write_tum(path: &Path, poses: &Trajectory<Se2>) -> Result<(), IoError> {
    write_tum_se3(path, &poses.to_se3())
}

/// Writes 3D poses as a TUM trajectory.
pub fn write_tum_se3(path: &Path, poses: &Trajectory<Se3>) -> Result<(), IoError> {
    crate::write_atomic(path, tum_text(poses).as_bytes())
}

/// The text of a TUM trajectory.
pub fn tum_text(poses: &Trajectory<Se3>) -> String {
    let mut text = String::with_capacity(poses.len() * 96 + 32);
    text.push_str(TUM_HEADER);
    for Stamped { stamp, value } in &poses.poses {
        let _ = writeln!(text, "{}", Row(*stamp, value));
    }
    text
}

/// Writes stamped planar poses as a TUM trajectory, row by row as they come (the same
/// bytes as [`write_tum`] of their trajectory, without a copy of it in memory).
pub fn write_tum_pairs(path: &Path, poses: &[(f64, Se2)]) -> Result<(), IoError> {
    write_tum_stream(path, poses.iter().copied())
}

/// [`write_tum_pairs`] on poses given one by one (a trajectory read back from disk).
pub fn write_tum_stream(
    path: &Path,
    poses: impl Iterator<Item = (f64, Se2)>,
) -> Result<(), IoError> {
    crate::atomic::write_atomic_with(path, |w| {
        w.write_all(TUM_HEADER.as_bytes())?;
        for (t, p) in poses {
            writeln!(w, "{}", Row(t, &p.to_se3()))?;
        }
        Ok(())
    })
}

/// The comment line every TUM file tagnav writes starts with.
const TUM_HEADER: &str = "# timestamp tx ty tz qx qy qz qw\n";

/// One TUM row (without its newline).
struct Row<'a>(f64, &'a Se3);

impl std::fmt::Display for Row<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (t, pose) = (self.0, self.1);
        let tr = pose.translation;
        let q = pose.rotation.quaternion;
        // w >= 0 keeps one of the two equivalent signs, so files diff cleanly.
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        write!(
            f,
            "{t:.d$} {:.d$} {:.d$} {:.d$} {:.d$} {:.d$} {:.d$} {:.d$}",
            tr.x,
            tr.y,
            tr.z,
            s * q.i,
            s * q.j,
            s * q.k,
            s * q.w,
            d = DIGITS
        )
    }
}

/// Reads a TUM trajectory. Blank lines and lines starting with `#` are skipped; every other
/// line must hold eight finite numbers with a non-zero quaternion (normalised on reading),
/// the stamp within ±[`crate::csv::MAX_ABS_STAMP_S`], the others within
/// ±[`crate::csv::MAX_ABS_POSITION_M`].
/// The file's order is kept.
pub fn read_tum(path: &Path) -> Result<Trajectory<Se3>, IoError> {
    parse_tum(&crate::atomic::read_text(path)?, path)
}

/// Parses the text of a TUM trajectory; `file` names it in errors.
pub fn parse_tum(text: &str, file: &Path) -> Result<Trajectory<Se3>, IoError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err = |message: String| IoError::Line {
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
            let bound = match n {
                0 => MAX_ABS_STAMP_S,
                _ => MAX_ABS_POSITION_M,
            };
            v[n] = bounded_number(TUM_FIELDS[n], field, bound)
                .map_err(|m| err(format!("field {} ({m})", n + 1)))?;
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
        out.push(Stamped::new(
            v[0],
            Se3::new(rotation, Vector3::new(v[1], v[2], v[3])),
        ));
    }
    Ok(Trajectory::new(out))
}
