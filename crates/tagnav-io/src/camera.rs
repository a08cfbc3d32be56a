//! Camera calibration files: reading ROS `camera_info` and OpenCV calibration YAML, and
//! writing the ROS form. Errors name the file, line and field (see [`crate::yaml`]'s rules).
//! Example files: `examples/config/` at the repository root.
//!
//! ## ROS `camera_info` YAML (what `camera_calibration` writes)
//! ```yaml
//! image_width: 640
//! image_height: 480
//! camera_name: d435_color          # optional
//! camera_matrix: {rows: 3, cols: 3, data: [615, 0, 319.5, 0, 615, 239.5, 0, 0, 1]}
//! distortion_model: plumb_bob      # plumb_bob (k1 k2 p1 p2 k3) or equidistant (k1 k2 k3 k4)
//! distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
//! rectification_matrix: {...}      # optional, ignored
//! projection_matrix: {...}         # optional, ignored
//! ```
//! ## OpenCV calibration YAML (what `cv::FileStorage` / the calibration sample writes)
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
//! **Fisheye**: `distortion_model: equidistant` (or `fisheye`) selects the equidistant lens
//! (`tagnav_core::fisheye`; OpenCV `cv::fisheye`, ROS `equidistant`) with exactly 4
//! coefficients `k1 k2 k3 k4`. OpenCV's own fisheye files do not say their model (their `D`
//! has 4 numbers, like a plumb_bob without k3), so an OpenCV file of a fisheye lens needs the
//! line `distortion_model: equidistant` added. The writer writes it.

use crate::yaml::{get, key_line, line_of, read, Ctx, Entries, Node, Value};
use crate::IoError;
use std::path::Path;
use tagnav_core::{CameraModel, CoreError, Distortion, FisheyeDistortion, Lens};

/// Loads a camera from a ROS `camera_info` or OpenCV calibration YAML file.
pub fn load_camera(path: &Path) -> Result<CameraModel, IoError> {
    let (text, file) = read(path)?;
    parse_camera(&text, &file)
}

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
pub fn parse_camera(text: &str, file: &str) -> Result<CameraModel, IoError> {
    let (text, opencv) = strip_opencv(text);
    Ctx::read(file, &text, |cx, root| camera_from_tree(cx, root, opencv))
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
    let mut fisheye = false;
    if let Some(n) = get(m, "distortion_model") {
        match &n.value {
            Value::Str(s) if s == "plumb_bob" || s == "radtan" => {}
            Value::Str(s) if s == "equidistant" || s == "fisheye" => fisheye = true,
            _ => cx.push(
                line_of(n),
                "distortion_model",
                "only plumb_bob (k1 k2 p1 p2 k3) and equidistant (k1 k2 k3 k4) are supported",
            ),
        }
    }
    let dist = match get(m, "distortion_coefficients") {
        Some(_) => matrix(cx, m, root, "distortion_coefficients", opencv, None),
        None => Some(vec![0.0; if fisheye { 4 } else { 5 }]),
    };
    let lens = if fisheye {
        dist.clone()
            .and_then(|d| match <[f64; 4]>::try_from(d.as_slice()) {
                Ok(k) => Some(Lens::Equidistant(FisheyeDistortion::from_coefficients(k))),
                Err(_) => {
                    cx.push(
                        key_line(m, "distortion_coefficients"),
                        "distortion_coefficients.data",
                        format!("equidistant takes 4 coefficients, got {}", d.len()),
                    );
                    None
                }
            })
    } else {
        Some(Lens::Pinhole)
    };
    let dist = if fisheye {
        dist.map(|_| Distortion::default())
    } else {
        dist.and_then(|d| pinhole_distortion(cx, m, &d))
    };
    let (width, height, k, dist, lens) = (width?, height?, k?, dist?, lens?);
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
    let (fx, fy, px, py) = (k[0], k[4], k[2] + 0.5, k[5] + 0.5);
    let built = match lens {
        Lens::Pinhole => CameraModel::new(width, height, fx, fy, px, py, dist),
        Lens::Equidistant(f) => CameraModel::equidistant(width, height, fx, fy, px, py, f),
    };
    match built {
        Ok(c) => Some(c),
        Err(CoreError::InvalidParameter {
            name,
            value,
            reason,
        }) => {
            let line = if ["k1", "k2", "p1", "p2", "k3", "k4"].contains(&name) {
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

/// The plumb_bob coefficients `k1 k2 p1 p2 [k3]` of `distortion_coefficients.data`.
fn pinhole_distortion(cx: &mut Ctx, m: &Entries, d: &[f64]) -> Option<Distortion> {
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
}

/// A `{rows, cols, [dt], data}` matrix field (ROS and OpenCV form) as its data.
fn matrix(
    cx: &mut Ctx,
    m: &Entries,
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

/// A camera as ROS `camera_info` YAML (principal point back to the pixel-centre convention).
pub fn camera_yaml(c: &CameraModel) -> String {
    if let Lens::Equidistant(f) = c.lens {
        return format!(
            "# written by tagnav (ROS camera_info form)\nimage_width: {}\nimage_height: {}\ncamera_name: tagnav\n\
             camera_matrix: {{rows: 3, cols: 3, data: [{:?}, 0.0, {:?}, 0.0, {:?}, {:?}, 0.0, 0.0, 1.0]}}\n\
             distortion_model: equidistant\ndistortion_coefficients: {{rows: 1, cols: 4, data: [{:?}, {:?}, {:?}, {:?}]}}\n",
            c.width,
            c.height,
            c.fx,
            c.cx - 0.5,
            c.fy,
            c.cy - 0.5,
            f.k1,
            f.k2,
            f.k3,
            f.k4
        );
    }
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

#[cfg(test)]
mod tests {
    use super::*;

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
        let bad = ROS.replace("plumb_bob", "rational_polynomial");
        let errs = parse_camera(&bad, "cam.yaml").unwrap_err().field_errors();
        assert_eq!(errs, vec![(Some(8), "distortion_model".to_string())]);
        // equidistant takes exactly 4 coefficients
        let bad = ROS.replace("plumb_bob", "equidistant");
        let errs = parse_camera(&bad, "cam.yaml").unwrap_err().field_errors();
        assert_eq!(
            errs,
            vec![(Some(9), "distortion_coefficients.data".to_string())]
        );
        let bad = ROS.replace("camera_name: d435", "camera_nmae: d435");
        let errs = parse_camera(&bad, "cam.yaml").unwrap_err().field_errors();
        assert_eq!(errs, vec![(Some(3), "camera_nmae".to_string())]);
        let bad = ROS.replace(
            "[615.0, 0.0, 319.5, 0.0, 616.0, 239.5, 0.0, 0.0, 1.0]",
            "[615.0, 0.0]",
        );
        let errs = parse_camera(&bad, "cam.yaml").unwrap_err().field_errors();
        assert_eq!(errs, vec![(Some(7), "camera_matrix.data".to_string())]);
        let bad = ROS.replace("image_width: 640", "image_width: .nan");
        let errs = parse_camera(&bad, "cam.yaml").unwrap_err().field_errors();
        assert_eq!(errs, vec![(Some(1), "image_width".to_string())]);
        // principal point outside the image
        let bad = OPENCV.replace("319.5", "900.0");
        let e = parse_camera(&bad, "cv.yaml").unwrap_err().to_string();
        assert!(e.contains("cv.yaml:7: camera_matrix (cx)"), "{e}");
        // not YAML at all
        let e = parse_camera("a: [1, 2\nb: {", "x.yaml").unwrap_err();
        assert!(e.to_string().starts_with("x.yaml"), "{e}");
    }

    #[test]
    fn the_writer_round_trips_through_the_reader() {
        let cam = CameraModel::d435_640x480();
        let back = parse_camera(&camera_yaml(&cam), "camera.yaml").unwrap();
        assert_eq!(back, cam);
    }

    #[test]
    fn fisheye_cameras_read_in_both_forms_and_round_trip() {
        let ros = ROS.replace("plumb_bob", "equidistant").replace(
            "cols: 5\n  data: [-0.1, 0.02, 0.001, -0.002, 0.003]",
            "cols: 4\n  data: [-0.01, 0.02, -0.003, 0.0004]",
        );
        let cv = OPENCV
            .replace("flags: 0", "distortion_model: fisheye")
            .replace("rows: 5", "rows: 4")
            .replace(
                "[ -0.1, 0.02, 0.001, -0.002, 0.003 ]",
                "[ -0.01, 0.02, -0.003, 0.0004 ]",
            );
        let want = Lens::Equidistant(FisheyeDistortion::from_coefficients([
            -0.01, 0.02, -0.003, 0.0004,
        ]));
        for (text, name) in [(ros, "ros.yaml"), (cv, "cv.yaml")] {
            let c = parse_camera(&text, name).unwrap();
            assert_eq!(c.lens, want, "{name}");
            assert!(c.distortion.is_zero());
            assert_eq!((c.cx, c.cy), (320.0, 240.0), "{name}");
            let back = parse_camera(&camera_yaml(&c), "written.yaml").unwrap();
            assert_eq!(back, c);
        }
        // NaN coefficients name the field
        let bad = ROS.replace("plumb_bob", "equidistant").replace(
            "cols: 5\n  data: [-0.1, 0.02, 0.001, -0.002, 0.003]",
            "cols: 4\n  data: [-0.01, .nan, -0.003, 0.0004]",
        );
        let errs = parse_camera(&bad, "cam.yaml").unwrap_err().field_errors();
        assert_eq!(
            errs,
            vec![(Some(12), "distortion_coefficients.data[1]".to_string())]
        );
    }

    #[test]
    fn the_example_files_load() {
        let a = load_camera(&crate::example_config("camera.yaml")).unwrap();
        let b = load_camera(&crate::example_config("camera_opencv.yaml")).unwrap();
        assert_eq!(a, b);
        assert_eq!(a, CameraModel::d435_640x480());
    }
}
