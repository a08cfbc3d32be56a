//! Wheel odometry as CSV (`odom.csv`): reader and writer.
//!
//! A header line names the columns (any order, `#` lines are comments); the form is
//! detected from it:
//! - `t,left_ticks,right_ticks`: cumulative wheel-encoder ticks (integers);
//! - `t,v,w`: body twist, forward speed (m/s) and yaw rate (rad/s), held since the previous line;
//! - `t,x,y,yaw`: an integrated odometry pose `odom_from_base` (m, rad).
//!
//! `t` is in seconds on the camera's clock. Lines must come in time order.
//!

use crate::csv::{
    bounded_number, csv_lines, MAX_ABS_POSITION_M, MAX_ABS_RATE, MAX_ABS_STAMP_S, MAX_ABS_TICKS,
};
use crate::IoError;
use std::path::Path;
use tagnav_core::{Odometry, OdometryReading, Se2};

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

/// Parses an odometry CSV; `file` names it in errors.
pub fn parse_odometry_csv(
    text: &str,
    file: &Path,
) -> Result<(OdometryCsvForm, Vec<Odometry>), IoError> {
    let err = |line: usize, message: String| IoError::Line {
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
        let num = |k: usize| -> Result<f64, IoError> {
            let bound = if k == 0 {
                MAX_ABS_STAMP_S
            } else if form == OdometryCsvForm::Pose && k < 3 {
                MAX_ABS_POSITION_M
            } else {
                MAX_ABS_RATE
            };
            bounded_number(&names[cols[k]], fields[cols[k]], bound).map_err(|m| err(line, m))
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
                let tick = |k: usize| -> Result<i64, IoError> {
                    let f = fields[cols[k]];
                    match f.parse::<i64>() {
                        Ok(v) if v.abs() <= MAX_ABS_TICKS => Ok(v),
                        Ok(_) => Err(err(
                            line,
                            format!(
                                "{} = {f} is outside the range -{MAX_ABS_TICKS}..={MAX_ABS_TICKS} (2^53)",
                                names[cols[k]]
                            ),
                        )),
                        Err(_) => Err(err(
                            line,
                            format!("{} = {f:?} is not an integer tick count", names[cols[k]]),
                        )),
                    }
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
pub fn read_odometry_csv(path: &Path) -> Result<(OdometryCsvForm, Vec<Odometry>), IoError> {
    parse_odometry_csv(&crate::atomic::read_text(path)?, path)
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
            OdometryReading::WheelSpeeds { .. } | OdometryReading::WheelAngles { .. } => {}
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_byte_order_mark_and_bounds() {
        let f = Path::new("odom.csv");
        let (form, r) = parse_odometry_csv("\u{feff}t,v,w\n0,0.1,0\n", f).unwrap();
        assert_eq!((form, r.len()), (OdometryCsvForm::Twist, 1));
        let e = parse_odometry_csv("t,x,y,yaw\n0,1e200,0,0\n", f).unwrap_err();
        assert!(matches!(e, IoError::Line { line: 2, .. }), "{e}");
        assert!(e.to_string().contains("x = \"1e200\" is outside"), "{e}");
        let e = parse_odometry_csv("t,left_ticks,right_ticks\n0,9223372036854775807,0\n", f)
            .unwrap_err();
        assert!(e.to_string().contains("2^53"), "{e}");
    }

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
    fn the_writer_round_trips_through_the_reader() {
        let f = Path::new("odom.csv");
        let readings = vec![
            Odometry {
                stamp: 0.0,
                reading: OdometryReading::Ticks { left: 0, right: 0 },
            },
            Odometry {
                stamp: 0.05,
                reading: OdometryReading::Ticks {
                    left: 11,
                    right: -3,
                },
            },
        ];
        let (form, back) = parse_odometry_csv(&odometry_csv(&readings), f).unwrap();
        assert_eq!(form, OdometryCsvForm::Ticks);
        assert_eq!(back, readings);
    }
}
