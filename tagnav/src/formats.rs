//! The text formats of a recording (see [`crate::recording`]): odometry CSV, `times.csv`,
//! stamps in image file names, and writers of the map, camera and robot YAML files that
//! `tagnav_core::files` reads.
//!
//! ## Odometry CSV (`odom.csv`)
//! A header line names the columns (any order, `#` lines are comments); the form is
//! detected from it:
//! - `t,left_ticks,right_ticks`: cumulative wheel-encoder ticks (integers);
//! - `t,v,w`: body twist, forward speed (m/s) and yaw rate (rad/s), held since the previous line;
//! - `t,x,y,yaw`: an integrated odometry pose `odom_from_base` (m, rad).
//!
//! `t` is in seconds on the camera's clock. Lines must come in time order.
//!
//! ## `times.csv` (in the images folder)
//! `file,t` or `file,t,arrival`: the image file name, the stamp (s, middle of the
//! exposure) and optionally when the frame reached the computer (s; default: `t`), which
//! orders frames against odometry as they arrived. Without `times.csv`, each image's stamp
//! is its file name, e.g. `1699999999.123456.png`.

use std::path::{Path, PathBuf};
use tagnav_core::{CameraModel, Odometry, OdometryReading, RobotConfig, Se2, TagMap};
use thiserror::Error;

/// What can go wrong reading a recording's text files.
#[derive(Debug, Error)]
pub enum FormatError {
    /// A file could not be read.
    #[error("{file}: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A bad line (1-based).
    #[error("{file}:{line}: {message}")]
    Line {
        file: PathBuf,
        line: usize,
        message: String,
    },
}

/// Reads a text file.
pub fn read_text(path: &Path) -> Result<String, FormatError> {
    std::fs::read_to_string(path).map_err(|source| FormatError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// The odometry forms of a CSV file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OdometryCsvForm {
    /// `t,left_ticks,right_ticks`.
    Ticks,
    /// `t,v,w`.
    Twist,
    /// `t,x,y,yaw`.
    Pose,
}

/// Data lines of a CSV text: `(1-based line number, fields)`, comments and blanks skipped.
fn csv_lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter_map(|(i, l)| {
        let l = l.trim();
        (!l.is_empty() && !l.starts_with('#'))
            .then(|| (i + 1, l.split(',').map(str::trim).collect()))
    })
}

/// Parses an odometry CSV; `file` names it in errors.
pub fn parse_odometry_csv(
    text: &str,
    file: &Path,
) -> Result<(OdometryCsvForm, Vec<Odometry>), FormatError> {
    let err = |line: usize, message: String| FormatError::Line {
        file: file.to_path_buf(),
        line,
        message,
    };
    let mut lines = csv_lines(text);
    let (hline, header) = lines.next().ok_or_else(|| {
        err(
            1,
            "empty file: expected a header `t,left_ticks,right_ticks`, `t,v,w` or `t,x,y,yaw`"
                .into(),
        )
    })?;
    let names: Vec<String> = header.iter().map(|h| h.to_ascii_lowercase()).collect();
    let col = |n: &str| names.iter().position(|h| h == n);
    let has = |ns: &[&str]| ns.iter().all(|n| col(n).is_some()) && names.len() == ns.len();
    let (form, cols): (OdometryCsvForm, Vec<usize>) = if has(&["t", "left_ticks", "right_ticks"]) {
        (
            OdometryCsvForm::Ticks,
            ["t", "left_ticks", "right_ticks"]
                .iter()
                .filter_map(|n| col(n))
                .collect(),
        )
    } else if has(&["t", "v", "w"]) {
        (
            OdometryCsvForm::Twist,
            ["t", "v", "w"].iter().filter_map(|n| col(n)).collect(),
        )
    } else if has(&["t", "x", "y", "yaw"]) {
        (
            OdometryCsvForm::Pose,
            ["t", "x", "y", "yaw"]
                .iter()
                .filter_map(|n| col(n))
                .collect(),
        )
    } else {
        return Err(err(
            hline,
            format!(
                "header {:?} is none of `t,left_ticks,right_ticks`, `t,v,w`, `t,x,y,yaw`",
                header.join(",")
            ),
        ));
    };
    let mut out: Vec<Odometry> = Vec::new();
    for (line, fields) in lines {
        if fields.len() != names.len() {
            return Err(err(
                line,
                format!("{} fields, the header has {}", fields.len(), names.len()),
            ));
        }
        let num = |k: usize| -> Result<f64, FormatError> {
            let f = fields[cols[k]];
            let v: f64 = f
                .parse()
                .map_err(|_| err(line, format!("{} = {f:?} is not a number", names[cols[k]])))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(
                    line,
                    format!("{} = {f:?} is not finite", names[cols[k]]),
                ))
            }
        };
        let stamp = num(0)?;
        if let Some(prev) = out.last() {
            if stamp < prev.stamp {
                return Err(err(
                    line,
                    format!(
                        "t = {stamp} goes back in time (previous line: {})",
                        prev.stamp
                    ),
                ));
            }
        }
        let reading = match form {
            OdometryCsvForm::Ticks => {
                let tick = |k: usize| -> Result<i64, FormatError> {
                    let f = fields[cols[k]];
                    f.parse::<i64>().map_err(|_| {
                        err(
                            line,
                            format!("{} = {f:?} is not an integer tick count", names[cols[k]]),
                        )
                    })
                };
                OdometryReading::Ticks {
                    left: tick(1)?,
                    right: tick(2)?,
                }
            }
            OdometryCsvForm::Twist => OdometryReading::Twist {
                v: num(1)?,
                w: num(2)?,
            },
            OdometryCsvForm::Pose => OdometryReading::Pose(Se2::new(num(1)?, num(2)?, num(3)?)),
        };
        out.push(Odometry { stamp, reading });
    }
    Ok((form, out))
}

/// Reads an odometry CSV file.
pub fn read_odometry_csv(path: &Path) -> Result<(OdometryCsvForm, Vec<Odometry>), FormatError> {
    parse_odometry_csv(&read_text(path)?, path)
}

/// Odometry as CSV text in its own form (all readings must share one form).
pub fn odometry_csv(readings: &[Odometry]) -> String {
    let mut s = String::new();
    match readings.first().map(|o| o.reading) {
        Some(OdometryReading::Twist { .. }) => s.push_str("t,v,w\n"),
        Some(OdometryReading::Pose(_)) => s.push_str("t,x,y,yaw\n"),
        _ => s.push_str("t,left_ticks,right_ticks\n"),
    }
    for o in readings {
        match o.reading {
            OdometryReading::Ticks { left, right } => {
                s.push_str(&format!("{:.9},{left},{right}\n", o.stamp))
            }
            OdometryReading::Twist { v, w } => s.push_str(&format!("{:.9},{v},{w}\n", o.stamp)),
            OdometryReading::Pose(p) => {
                s.push_str(&format!("{:.9},{},{},{}\n", o.stamp, p.x, p.y, p.theta))
            }
            OdometryReading::WheelSpeeds { .. } => {}
        }
    }
    s
}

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
pub fn parse_times_csv(
    text: &str,
    file: &Path,
    dir: &Path,
) -> Result<Vec<FrameEntry>, FormatError> {
    let err = |line: usize, message: String| FormatError::Line {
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
        let num = |k: usize, what: &str| -> Result<f64, FormatError> {
            let f = fields[k];
            match f.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(err(line, format!("{what} = {f:?} is not a finite number"))),
            }
        };
        let stamp = num(ct, "t")?;
        let arrival = match ca {
            Some(k) => num(k, "arrival")?,
            None => stamp,
        };
        let path = dir.join(fields[cf]);
        if !path.is_file() {
            return Err(err(
                line,
                format!("image {} does not exist", path.display()),
            ));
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
pub fn list_frames(dir: &Path) -> Result<Vec<FrameEntry>, FormatError> {
    let times = dir.join("times.csv");
    if times.is_file() {
        return parse_times_csv(&read_text(&times)?, &times, dir);
    }
    let io = |source| FormatError::Io {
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
        let stamp = stamp_from_file_name(&path).ok_or_else(|| FormatError::Line {
            file: path.clone(),
            line: 0,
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

/// `times.csv` text.
pub fn times_csv(frames: &[(String, f64, f64)]) -> String {
    let mut s = String::from("file,t,arrival\n");
    for (f, t, a) in frames {
        s.push_str(&format!("{f},{t:.9},{a:.9}\n"));
    }
    s
}

/// A camera as ROS `camera_info` YAML (principal point back to the pixel-centre convention).
pub fn camera_yaml(c: &CameraModel) -> String {
    let d = c.distortion;
    format!(
        "# written by tagnav (ROS camera_info form)\nimage_width: {}\nimage_height: {}\ncamera_name: tagnav\n\
         camera_matrix: {{rows: 3, cols: 3, data: [{:?}, 0.0, {:?}, 0.0, {:?}, {:?}, 0.0, 0.0, 1.0]}}\n\
         distortion_model: plumb_bob\ndistortion_coefficients: {{rows: 1, cols: 5, data: [{:?}, {:?}, {:?}, {:?}, {:?}]}}\n",
        c.width,
        c.height,
        c.fx,
        c.cx - 0.5,
        c.fy,
        c.cy - 0.5,
        d.k1,
        d.k2,
        d.p1,
        d.p2,
        d.k3
    )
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

/// A robot as YAML.
pub fn robot_yaml(r: &RobotConfig) -> String {
    let t = r.base_from_camera.translation;
    let (roll, pitch, yaw) = r.base_from_camera.rotation.to_rpy();
    format!(
        "# written by tagnav: pose of the camera's optical frame in the base frame (m, rad)\n\
         base_from_camera: {{x: {:?}, y: {:?}, z: {:?}, roll: {roll:?}, pitch: {pitch:?}, yaw: {yaw:?}}}\n\
         wheel_radius: {:?}\nwheel_separation: {:?}\nticks_per_revolution: {:?}\n",
        t.x, t.y, t.z, r.wheel_radius, r.wheel_separation, r.ticks_per_revolution
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_forms_are_detected_from_the_header() {
        let f = Path::new("odom.csv");
        let (form, v) =
            parse_odometry_csv("# ticks\nt,left_ticks,right_ticks\n0.0,0,0\n0.1,10,12\n", f)
                .unwrap();
        assert_eq!(form, OdometryCsvForm::Ticks);
        assert_eq!(
            v[1].reading,
            OdometryReading::Ticks {
                left: 10,
                right: 12
            }
        );
        let (form, v) = parse_odometry_csv("t,v,w\n0.5,0.2,-0.1\n", f).unwrap();
        assert_eq!(form, OdometryCsvForm::Twist);
        assert_eq!(v[0].reading, OdometryReading::Twist { v: 0.2, w: -0.1 });
        let (form, v) = parse_odometry_csv("yaw,t,x,y\n0.3,1.0,2.0,3.0\n", f).unwrap();
        assert_eq!(form, OdometryCsvForm::Pose);
        assert_eq!(v[0].stamp, 1.0);
        assert_eq!(v[0].reading, OdometryReading::Pose(Se2::new(2.0, 3.0, 0.3)));
    }

    #[test]
    fn bad_odometry_lines_are_named() {
        let f = Path::new("odom.csv");
        let e = parse_odometry_csv("t,v,w\n0.0,0.1,0.0\n0.1,zero,0.0\n", f)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("odom.csv:3:") && e.contains("\"zero\""),
            "{e}"
        );
        let e = parse_odometry_csv("t,v,w\n0.2,0.1,0.0\n0.1,0.1,0.0\n", f)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("odom.csv:3:") && e.contains("back in time"),
            "{e}"
        );
        let e = parse_odometry_csv("t,left_ticks,right_ticks\n0.1,1.5,2\n", f)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("odom.csv:2:"), "{e}");
        let e = parse_odometry_csv("time,a,b\n", f).unwrap_err().to_string();
        assert!(e.starts_with("odom.csv:1:") && e.contains("header"), "{e}");
        let e = parse_odometry_csv("t,v,w\n0.1,0.1\n", f)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("odom.csv:2:") && e.contains("2 fields"),
            "{e}"
        );
        let e = parse_odometry_csv("t,v,w\n0.1,NaN,0\n", f)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("odom.csv:2:") && e.contains("not finite"),
            "{e}"
        );
    }

    #[test]
    fn stamps_from_file_names() {
        assert_eq!(
            stamp_from_file_name(Path::new("a/1699999999.123456.png")),
            Some(1699999999.123456)
        );
        assert_eq!(stamp_from_file_name(Path::new("frame_01.png")), None);
    }

    #[test]
    fn yaml_writers_round_trip_through_the_core_loaders() {
        let cam = CameraModel::d435_640x480();
        let back = tagnav_core::files::parse_camera(&camera_yaml(&cam), "camera.yaml").unwrap();
        assert_eq!(back, cam);
        let robot = RobotConfig::turtlebot2();
        let back = tagnav_core::files::parse_robot(&robot_yaml(&robot), "robot.yaml").unwrap();
        assert!(
            (back.base_from_camera.translation - robot.base_from_camera.translation).norm() < 1e-12
        );
        assert!(
            (back.base_from_camera.rotation.inverse() * robot.base_from_camera.rotation).angle()
                < 1e-12
        );
        assert_eq!(back.wheel_radius, robot.wheel_radius);
        assert_eq!(back.ticks_per_revolution, robot.ticks_per_revolution);
    }
}
