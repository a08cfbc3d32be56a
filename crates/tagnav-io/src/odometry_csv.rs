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
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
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

/// The columns of an odometry CSV, from its header.
#[derive(Debug, Clone)]
struct Columns {
    form: OdometryCsvForm,
    /// Lower-case names of the header's fields.
    names: Vec<String>,
    /// Index of `t` and the form's other columns, in the form's order.
    cols: Vec<usize>,
}

fn line_error(file: &Path, line: usize, message: String) -> IoError {
    IoError::Line {
        file: file.to_path_buf(),
        line,
        message,
    }
}

impl Columns {
    /// The columns of header `header` (at line `hline`; `None`: the file has no line).
    fn of(header: Option<(usize, Vec<&str>)>, file: &Path) -> Result<Columns, IoError> {
        let (hline, header) = header.ok_or_else(|| {
            line_error(
                file,
                1,
                "empty file: expected a header `t,left_ticks,right_ticks`, `t,v,w` or `t,x,y,yaw`"
                    .into(),
            )
        })?;
        let names: Vec<String> = header.iter().map(|h| h.to_ascii_lowercase()).collect();
        let col = |n: &str| names.iter().position(|h| h == n);
        let has = |ns: &[&str]| ns.iter().all(|n| col(n).is_some()) && names.len() == ns.len();
        let forms: [(OdometryCsvForm, &[&str]); 3] = [
            (OdometryCsvForm::Ticks, &["t", "left_ticks", "right_ticks"]),
            (OdometryCsvForm::Twist, &["t", "v", "w"]),
            (OdometryCsvForm::Pose, &["t", "x", "y", "yaw"]),
        ];
        let Some((form, cols)) = forms.iter().find(|(_, ns)| has(ns)) else {
            return Err(line_error(
                file,
                hline,
                format!(
                    "header {:?} is none of `t,left_ticks,right_ticks`, `t,v,w`, `t,x,y,yaw`",
                    header.join(",")
                ),
            ));
        };
        let cols = cols.iter().filter_map(|n| col(n)).collect();
        Ok(Columns {
            form: *form,
            names,
            cols,
        })
    }

    /// The reading of data line `line` (`fields`), after a reading stamped `prev`.
    fn reading(
        &self,
        line: usize,
        fields: &[&str],
        prev: Option<f64>,
        file: &Path,
    ) -> Result<Odometry, IoError> {
        let (names, cols) = (&self.names, &self.cols);
        let err = |message: String| line_error(file, line, message);
        if fields.len() != names.len() {
            return Err(err(format!(
                "{} fields, the header has {}",
                fields.len(),
                names.len()
            )));
        }
        let field = |k: usize| -> (&str, &str) {
            let c = cols.get(k).copied().unwrap_or(0);
            (
                fields.get(c).copied().unwrap_or(""),
                names.get(c).map_or("", String::as_str),
            )
        };
        let num = |k: usize| -> Result<f64, IoError> {
            let bound = if k == 0 {
                MAX_ABS_STAMP_S
            } else if self.form == OdometryCsvForm::Pose && k < 3 {
                MAX_ABS_POSITION_M
            } else {
                MAX_ABS_RATE
            };
            let (f, name) = field(k);
            bounded_number(name, f, bound).map_err(err)
        };
        let stamp = num(0)?;
        if let Some(prev) = prev.filter(|p| stamp < *p) {
            return Err(err(format!(
                "t = {stamp} goes back in time (previous line: {prev})"
            )));
        }
        let reading = match self.form {
            OdometryCsvForm::Ticks => {
                let tick = |k: usize| -> Result<i64, IoError> {
                    let (f, name) = field(k);
                    match f.parse::<i64>() {
                        Ok(v) if v.abs() <= MAX_ABS_TICKS => Ok(v),
                        Ok(_) => Err(err(format!(
                            "{name} = {f} is outside the range -{MAX_ABS_TICKS}..={MAX_ABS_TICKS} (2^53)"
                        ))),
                        Err(_) => Err(err(format!("{name} = {f:?} is not an integer tick count"))),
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
        Ok(Odometry { stamp, reading })
    }
}

/// Parses an odometry CSV; `file` names it in errors.
pub fn parse_odometry_csv(
    text: &str,
    file: &Path,
) -> Result<(OdometryCsvForm, Vec<Odometry>), IoError> {
    let mut lines = csv_lines(text);
    let columns = Columns::of(lines.next(), file)?;
    let mut out: Vec<Odometry> = Vec::new();
    for (line, fields) in lines {
        out.push(columns.reading(line, &fields, out.last().map(|o| o.stamp), file)?);
    }
    Ok((columns.form, out))
}

/// Reads an odometry CSV file.
pub fn read_odometry_csv(path: &Path) -> Result<(OdometryCsvForm, Vec<Odometry>), IoError> {
    parse_odometry_csv(&crate::atomic::read_text(path)?, path)
}

/// An odometry CSV file read line by line: its readings in file order, without the file
/// or its readings in memory (a recording of hours at 100 Hz is millions of lines). The
/// same dialect and errors as [`parse_odometry_csv`]; after an error the stream goes on
/// with the next line (an error reading the file itself ends it).
#[derive(Debug)]
pub struct OdometryCsvStream {
    file: PathBuf,
    lines: std::io::Lines<BufReader<File>>,
    /// Number of the last line read (1-based).
    line: usize,
    columns: Columns,
    prev: Option<f64>,
    ended: bool,
}

impl OdometryCsvStream {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<OdometryCsvStream, IoError> {
        let f = File::open(path).map_err(|source| IoError::Read {
            file: path.to_path_buf(),
            source,
        })?;
        let mut s = OdometryCsvStream {
            file: path.to_path_buf(),
            lines: BufReader::new(f).lines(),
            line: 0,
            columns: Columns {
                form: OdometryCsvForm::Ticks,
                names: Vec::new(),
                cols: Vec::new(),
            },
            prev: None,
            ended: false,
        };
        let header = s.next_line().transpose()?;
        let fields = header.as_ref().map(|(n, l)| (*n, split_fields(l)));
        s.columns = Columns::of(fields, path)?;
        Ok(s)
    }

    /// The form the header names.
    pub fn form(&self) -> OdometryCsvForm {
        self.columns.form
    }

    /// The next data line (number, trimmed text), comments and blanks skipped; a leading
    /// UTF-8 byte-order mark is dropped.
    fn next_line(&mut self) -> Option<Result<(usize, String), IoError>> {
        while !self.ended {
            let Some(next) = self.lines.next() else {
                self.ended = true;
                return None;
            };
            self.line += 1;
            let text = match next {
                Ok(t) => t,
                Err(source) => {
                    self.ended = true;
                    return Some(Err(IoError::Read {
                        file: self.file.clone(),
                        source,
                    }));
                }
            };
            let t = text.trim_start_matches('\u{feff}').trim();
            if !t.is_empty() && !t.starts_with('#') {
                return Some(Ok((self.line, t.to_string())));
            }
        }
        None
    }
}

fn split_fields(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

impl Iterator for OdometryCsvStream {
    type Item = Result<Odometry, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        let (line, text) = match self.next_line()? {
            Ok(l) => l,
            Err(e) => return Some(Err(e)),
        };
        let r = self
            .columns
            .reading(line, &split_fields(&text), self.prev, &self.file);
        if let Ok(o) = &r {
            self.prev = Some(o.stamp);
        }
        Some(r)
    }
}

/// Checks an odometry CSV file line by line, keeping nothing: its form and number of
/// readings, or the first bad line's error.
pub fn check_odometry_csv(path: &Path) -> Result<(OdometryCsvForm, usize), IoError> {
    let mut s = OdometryCsvStream::open(path)?;
    let mut n = 0;
    for r in s.by_ref() {
        r?;
        n += 1;
    }
    Ok((s.form(), n))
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

    #[test]
    fn the_stream_reads_what_the_whole_file_parse_reads() {
        let dir = std::env::temp_dir().join(format!("tagnav-odom-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("odom.csv");
        let text = "\u{feff}# comment\nt,v,w\n0.0,0.1,0.0\n\n0.1,0.2,0.1\n0.2,oops,0\n0.05,0,0\n0.3,0.3,0\n";
        std::fs::write(&path, text).unwrap();
        let mut s = OdometryCsvStream::open(&path).unwrap();
        assert_eq!(s.form(), OdometryCsvForm::Twist);
        let got: Vec<Result<Odometry, IoError>> = s.by_ref().collect();
        assert_eq!(got.len(), 5);
        let (_, whole) = parse_odometry_csv("t,v,w\n0.0,0.1,0.0\n0.1,0.2,0.1\n", &path).unwrap();
        assert_eq!(got[0].as_ref().unwrap(), &whole[0]);
        assert_eq!(got[1].as_ref().unwrap(), &whole[1]);
        // a bad line, then one back in time: each an error naming its line; the stream goes on
        assert!(
            matches!(got[2], Err(IoError::Line { line: 6, .. })),
            "{:?}",
            got[2]
        );
        assert!(
            matches!(got[3], Err(IoError::Line { line: 7, .. })),
            "{:?}",
            got[3]
        );
        assert_eq!(got[4].as_ref().unwrap().stamp, 0.3);
        let e = check_odometry_csv(&path).unwrap_err();
        assert!(e.to_string().contains("odom.csv:6"), "{e}");
        std::fs::write(&path, "0.0,1,2\n").unwrap();
        assert!(matches!(
            OdometryCsvStream::open(&path),
            Err(IoError::Line { line: 1, .. })
        ));
        std::fs::write(&path, "t,left_ticks,right_ticks\n").unwrap();
        assert_eq!(
            check_odometry_csv(&path).unwrap(),
            (OdometryCsvForm::Ticks, 0)
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
