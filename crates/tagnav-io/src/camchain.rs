//! Kalibr camera chains (`camchain.yaml`, `camchain-imucam.yaml`): a rig of cameras.
//!
//! The format is the one Kalibr's `kalibr_calibrate_cameras` and
//! `kalibr_calibrate_imu_camera` write (Kalibr wiki, "Yaml formats"): one mapping per
//! camera, named `cam0`, `cam1`, ... in order:
//!
//! ```yaml
//! cam0:
//!   camera_model: pinhole              # the only projection tagnav reads
//!   distortion_model: equidistant      # radtan (k1 k2 p1 p2) | equidistant (k1 k2 k3 k4)
//!   distortion_coeffs: [-0.013, 0.021, -0.012, 0.0025]
//!   intrinsics: [285.7, 285.9, 319.3, 239.6]   # fu fv pu pv (px)
//!   resolution: [640, 480]                     # width height (px)
//!   T_cam_imu:                         # optional: camera_from_body (4x4, row-major rows)
//!   - [0.0, -1.0, 0.0, 0.02]
//!   - [0.0, 0.0, -1.0, 0.0]
//!   - [1.0, 0.0, 0.0, -0.01]
//!   - [0.0, 0.0, 0.0, 1.0]
//!   cam_overlaps: [1]                  # optional, not used
//!   rostopic: /cam0/image_raw          # optional, not used
//!   timeshift_cam_imu: 0.0             # optional, not used
//! cam1:
//!   T_cn_cnm1: [...]                   # optional: cam1_from_cam0 (4x4)
//!   ...
//! ```
//!
//! `distortion_model` also takes `plumb_bob` (= radtan), `fisheye` and `equi` (=
//! equidistant) and `none` (no coefficients). Other `camera_model`s (`omni`, `ds`, `eucm`)
//! are refused with an error naming the camera and field.
//!
//! **Mounts** (`body_from_camera` of each [`RigCamera`]): a camera with `T_cam_imu` is
//! mounted at its inverse (the body is Kalibr's IMU frame). A camera without it but with
//! `T_cn_cnm1` is chained from the camera before it:
//! `cam_n_from_body = T_cn_cnm1 * cam_{n-1}_from_body`. When no camera has `T_cam_imu`,
//! **the body is cam0** (`body_from_cam0` = identity) and every later camera needs
//! `T_cn_cnm1`. When a camera has both, `T_cam_imu` is used. A transform must have a last
//! row `0 0 0 1` and an orthonormal rotation with determinant 1 (to [`ROTATION_TOLERANCE`]).
//!
//! **Pixels**: Kalibr's principal point is in the convention where pixel centres are
//! integers (as OpenCV's and ROS'); tagnav puts `(0,0)` at the top-left pixel's corner, so
//! **0.5 is added to `pu` and `pv`** (as [`crate::camera`] does).
//!
//! Example: `examples/config/camchain.yaml` (two fisheye cameras).

use crate::yaml::{get, key_line, line_of, read, Ctx, Entries, Node, Value};
use crate::IoError;
use nalgebra::{Matrix3, Vector3};
use std::path::Path;
use tagnav_core::{
    CameraModel, CameraRig, CoreError, Distortion, FisheyeDistortion, RigCamera, Se3,
};

/// Largest deviation of a transform's `R^T R` from the identity (and of `det R` from 1):
/// Kalibr prints 16 digits, hand-edited files round to about 6.
pub const ROTATION_TOLERANCE: f64 = 1e-5;

/// The keys of one camera's mapping.
const CAMERA_KEYS: [&str; 10] = [
    "camera_model",
    "distortion_model",
    "distortion_coeffs",
    "intrinsics",
    "resolution",
    "T_cam_imu",
    "T_cn_cnm1",
    "cam_overlaps",
    "rostopic",
    "timeshift_cam_imu",
];

/// Reads a Kalibr `camchain.yaml` as a [`CameraRig`] (see the module docs for the rules).
pub fn read_camchain(path: &Path) -> Result<CameraRig, IoError> {
    let (text, file) = read(path)?;
    parse_camchain(&text, &file)
}

/// Parses Kalibr camchain text; `file` names it in errors.
pub fn parse_camchain(text: &str, file: &str) -> Result<CameraRig, IoError> {
    Ctx::read(file, text, rig_from_tree)
}

/// One camera as read, before its mount is resolved.
struct Parsed {
    name: String,
    model: CameraModel,
    cam_from_body: Option<Se3>,
    cam_from_prev: Option<Se3>,
    line: Option<usize>,
}

fn rig_from_tree(cx: &mut Ctx, root: &Node) -> Option<CameraRig> {
    let m = cx.map(root, "(root)")?;
    if m.is_empty() {
        cx.push(
            line_of(root),
            "(root)",
            "no cameras (expected cam0, cam1, ...)",
        );
        return None;
    }
    let mut parsed = Vec::new();
    let mut ok = true;
    for (i, (key, node)) in m.iter().enumerate() {
        let name = key.value.clone();
        let line = (key.referenced.line() > 0).then_some(key.referenced.line() as usize);
        if name != format!("cam{i}") {
            cx.push(
                line,
                &name,
                format!("expected camera cam{i} here (cameras are cam0, cam1, ... in order)"),
            );
            ok = false;
            continue;
        }
        match camera(cx, &name, node) {
            Some(p) => parsed.push(Parsed { line, ..p }),
            None => ok = false,
        }
    }
    if !ok {
        return None;
    }
    mounts(cx, parsed)
}

/// Resolves every camera's `body_from_camera` (module docs: "Mounts").
fn mounts(cx: &mut Ctx, parsed: Vec<Parsed>) -> Option<CameraRig> {
    let any_imu = parsed.iter().any(|p| p.cam_from_body.is_some());
    let mut cameras = Vec::with_capacity(parsed.len());
    let mut prev: Option<Se3> = None;
    for (i, p) in parsed.into_iter().enumerate() {
        let cam_from_body = match (p.cam_from_body, p.cam_from_prev, prev) {
            (Some(t), _, _) => t,
            (None, _, None) if i == 0 && !any_imu => Se3::identity(),
            (None, Some(t), Some(pr)) => t * pr,
            (None, _, _) => {
                let why = if i == 0 {
                    "missing T_cam_imu (other cameras have one, so the body is the IMU)"
                } else if any_imu {
                    "missing: give T_cam_imu or T_cn_cnm1"
                } else {
                    "missing T_cn_cnm1 (no camera has T_cam_imu: the body is cam0)"
                };
                let field = if i == 0 || any_imu {
                    format!("{}.T_cam_imu", p.name)
                } else {
                    format!("{}.T_cn_cnm1", p.name)
                };
                cx.push(p.line, &field, why);
                return None;
            }
        };
        prev = Some(cam_from_body);
        cameras.push(RigCamera {
            name: p.name,
            model: p.model,
            body_from_camera: cam_from_body.inverse(),
        });
    }
    Some(CameraRig { cameras })
}

/// One camera's mapping.
fn camera(cx: &mut Ctx, name: &str, node: &Node) -> Option<Parsed> {
    let m = cx.map(node, name)?;
    cx.check_keys(m, &CAMERA_KEYS, name);
    let field = |k: &str| format!("{name}.{k}");
    let before = cx.errors.len();
    match get(m, "camera_model").map(|n| (n, &n.value)) {
        Some((_, Value::Str(s))) if s == "pinhole" => {}
        Some((n, Value::Str(s))) => cx.push(
            line_of(n),
            &field("camera_model"),
            format!("camera model {s:?} is not supported (pinhole is, with radtan or equidistant distortion)"),
        ),
        Some((n, _)) => cx.push(line_of(n), &field("camera_model"), "expected a string"),
        None => cx.push(line_of(node), &field("camera_model"), "missing"),
    }
    let intr = req_numbers(cx, m, node, name, "intrinsics", Some(&[4]));
    let res = req_numbers(cx, m, node, name, "resolution", Some(&[2]));
    let coeffs = match get(m, "distortion_coeffs") {
        Some(n) => cx.numbers(n, &field("distortion_coeffs"), None),
        None => Some(Vec::new()),
    };
    let model = match get(m, "distortion_model").map(|n| (n, &n.value)) {
        Some((_, Value::Str(s))) => Some(s.as_str()),
        Some((n, _)) => {
            cx.push(line_of(n), &field("distortion_model"), "expected a string");
            None
        }
        None => {
            cx.push(line_of(node), &field("distortion_model"), "missing");
            None
        }
    };
    let mut transform_of =
        |key: &str| get(m, key).and_then(|n| transform(cx, n, &field(key), key_line(m, key)));
    let cam_from_body = transform_of("T_cam_imu");
    let cam_from_prev = transform_of("T_cn_cnm1");
    if cx.errors.len() > before {
        return None;
    }
    let (intr, res, coeffs, model) = (intr?, res?, coeffs?, model?);
    let mut size = [0u32; 2];
    for (k, v) in res.iter().enumerate() {
        if !(*v >= 1.0 && v.fract() == 0.0 && *v <= u32::MAX as f64) {
            cx.push(
                key_line(m, "resolution"),
                &format!("{name}.resolution[{k}]"),
                format!("expected a positive integer, got {v}"),
            );
            return None;
        }
        size[k] = *v as u32;
    }
    let cline = key_line(m, "distortion_coeffs").or(key_line(m, "distortion_model"));
    let wrong_count = |cx: &mut Ctx, n: usize| {
        cx.push(
            cline,
            &field("distortion_coeffs"),
            format!("{model} takes {n} coefficients, {} given", coeffs.len()),
        );
    };
    let (w, h) = (size[0], size[1]);
    // Kalibr: (0,0) at the centre of the top-left pixel; tagnav: at its corner.
    let (fu, fv, pu, pv) = (intr[0], intr[1], intr[2] + 0.5, intr[3] + 0.5);
    let built = match model {
        "radtan" | "plumb_bob" => {
            if coeffs.len() != 4 {
                wrong_count(cx, 4);
                return None;
            }
            let d = Distortion {
                k1: coeffs[0],
                k2: coeffs[1],
                p1: coeffs[2],
                p2: coeffs[3],
                k3: 0.0,
            };
            CameraModel::new(w, h, fu, fv, pu, pv, d)
        }
        "equidistant" | "equi" | "fisheye" => {
            let Ok(k) = <[f64; 4]>::try_from(coeffs.as_slice()) else {
                wrong_count(cx, 4);
                return None;
            };
            CameraModel::equidistant(
                w,
                h,
                fu,
                fv,
                pu,
                pv,
                FisheyeDistortion::from_coefficients(k),
            )
        }
        "none" => {
            if !coeffs.is_empty() {
                wrong_count(cx, 0);
                return None;
            }
            CameraModel::new(w, h, fu, fv, pu, pv, Distortion::default())
        }
        other => {
            cx.push(
                key_line(m, "distortion_model"),
                &field("distortion_model"),
                format!(
                    "distortion model {other:?} is not supported (radtan, equidistant, none are)"
                ),
            );
            return None;
        }
    };
    match built {
        Ok(model) => Some(Parsed {
            name: name.to_string(),
            model,
            cam_from_body,
            cam_from_prev,
            line: None,
        }),
        Err(CoreError::InvalidParameter {
            name: param,
            value,
            reason,
        }) => {
            let key = match param {
                "fx" | "fy" | "cx" | "cy" => "intrinsics",
                "width*height" => "resolution",
                _ => "distortion_coeffs",
            };
            cx.push(
                key_line(m, key),
                &format!("{name}.{key} ({param})"),
                format!("{value}: {reason}"),
            );
            None
        }
        Err(e) => {
            cx.push(line_of(node), name, e.to_string());
            None
        }
    }
}

/// A required list of numbers `name.key`.
fn req_numbers(
    cx: &mut Ctx,
    m: &Entries,
    parent: &Node,
    name: &str,
    key: &str,
    len: Option<&[usize]>,
) -> Option<Vec<f64>> {
    let field = format!("{name}.{key}");
    match get(m, key) {
        Some(n) => cx.numbers(n, &field, len),
        None => {
            cx.push(line_of(parent), &field, "missing");
            None
        }
    }
}

/// A 4x4 rigid transform given as four rows; `line` is its key's.
fn transform(cx: &mut Ctx, n: &Node, field: &str, line: Option<usize>) -> Option<Se3> {
    let Value::Seq(rows) = &n.value else {
        cx.push(
            line_of(n),
            field,
            "expected a 4x4 matrix (four rows of four numbers)",
        );
        return None;
    };
    if rows.len() != 4 {
        cx.push(
            line,
            field,
            format!("expected 4 rows of a 4x4 matrix, got {}", rows.len()),
        );
        return None;
    }
    let mut a = [[0.0; 4]; 4];
    for (i, row) in rows.iter().enumerate() {
        let v = cx.numbers(row, &format!("{field}[{i}]"), Some(&[4]))?;
        for (j, x) in v.into_iter().enumerate() {
            a[i][j] = x;
        }
    }
    let last = a[3];
    if last != [0.0, 0.0, 0.0, 1.0] {
        cx.push(
            line,
            &format!("{field}[3]"),
            format!("the last row of a rigid transform is [0, 0, 0, 1], got {last:?}"),
        );
        return None;
    }
    let r = Matrix3::from_fn(|i, j| a[i][j]);
    let off = (r.transpose() * r - Matrix3::identity()).abs().max();
    let det = r.determinant();
    if off > ROTATION_TOLERANCE || (det - 1.0).abs() > ROTATION_TOLERANCE {
        cx.push(
            line,
            field,
            format!(
                "the rotation is not orthonormal with determinant 1 (|R^T R - I| = {off:.2e}, det = {det})"
            ),
        );
        return None;
    }
    let t = Vector3::new(a[0][3], a[1][3], a[2][3]);
    Some(Se3::from_rt(&r, &t))
}

/// The Kalibr `camchain.yaml` text of a rig (`camchain-imucam` form: every camera with its
/// `T_cam_imu` = camera_from_body, so the body is the rig's), the inverse of
/// [`read_camchain`]: principal points shifted back by 0.5 px to Kalibr's convention.
/// `file` names the output in the error for a radtan camera with a `k3` (Kalibr's radtan
/// has four coefficients).
pub fn camchain_yaml(rig: &CameraRig, file: &Path) -> Result<String, IoError> {
    use std::fmt::Write as _;
    let mut s = String::from(
        "# Kalibr camera chain (camchain-imucam form): T_cam_imu = camera_from_body.\n",
    );
    for c in &rig.cameras {
        let m = &c.model;
        let (model, coeffs) = match m.lens {
            tagnav_core::Lens::Equidistant(f) => ("equidistant", f.coefficients().to_vec()),
            tagnav_core::Lens::Pinhole => {
                let d = m.distortion;
                if d.k3 != 0.0 {
                    return Err(IoError::Field {
                        file: file.to_path_buf(),
                        line: None,
                        field: format!("{}.distortion_coeffs", c.name),
                        message: format!(
                            "k3 = {} has no place in Kalibr's radtan (k1 k2 p1 p2)",
                            d.k3
                        ),
                    });
                }
                if d.is_zero() {
                    ("none", Vec::new())
                } else {
                    ("radtan", vec![d.k1, d.k2, d.p1, d.p2])
                }
            }
        };
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let camera_from_body = c.body_from_camera.inverse().matrix();
        let _ = writeln!(s, "{}:", c.name);
        let _ = writeln!(s, "  camera_model: pinhole");
        let _ = writeln!(s, "  distortion_model: {model}");
        let _ = writeln!(s, "  distortion_coeffs: [{}]", list(&coeffs));
        let _ = writeln!(
            s,
            "  intrinsics: [{}]",
            list(&[m.fx, m.fy, m.cx - 0.5, m.cy - 0.5])
        );
        let _ = writeln!(s, "  resolution: [{}, {}]", m.width, m.height);
        let _ = writeln!(s, "  T_cam_imu:");
        for r in 0..4 {
            let row: Vec<f64> = (0..4).map(|k| camera_from_body[(r, k)]).collect();
            let _ = writeln!(s, "  - [{}]", list(&row));
        }
        let _ = writeln!(s, "  rostopic: /{}/image_raw", c.name);
        let _ = writeln!(s, "  timeshift_cam_imu: 0.0");
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::Lens;

    fn example() -> String {
        std::fs::read_to_string(crate::example_config("camchain.yaml")).unwrap()
    }

    #[test]
    fn the_example_reads_as_two_fisheye_cameras() {
        let rig = read_camchain(&crate::example_config("camchain.yaml")).unwrap();
        assert_eq!(rig.names().collect::<Vec<_>>(), ["cam0", "cam1"]);
        let c0 = rig.get("cam0").unwrap();
        assert_eq!((c0.model.width, c0.model.height), (640, 480));
        assert_eq!((c0.model.fx, c0.model.fy), (285.72, 285.91));
        // the principal point moves to tagnav's pixel convention
        assert_eq!((c0.model.cx, c0.model.cy), (319.82, 240.11));
        assert_eq!(
            c0.model.lens,
            Lens::Equidistant(FisheyeDistortion::from_coefficients([
                -0.013, 0.021, -0.012, 0.0025
            ]))
        );
        // cam0 looks along the body's x axis from (0.05, 0.03, 0)
        let z = c0.body_from_camera.transform_vector(&Vector3::z());
        assert!((z - Vector3::x()).norm() < 1e-12, "{z:?}");
        let t = c0.body_from_camera.translation;
        assert!((t - Vector3::new(0.05, 0.03, 0.0)).norm() < 1e-12, "{t:?}");
        let c1 = rig.get("cam1").unwrap();
        let t = c1.body_from_camera.translation;
        assert!((t - Vector3::new(0.05, -0.03, 0.0)).norm() < 1e-12, "{t:?}");
        assert!(rig.get("cam2").is_none());
    }

    #[test]
    fn without_t_cam_imu_the_body_is_cam0_and_the_chain_follows_t_cn_cnm1() {
        let text: String = example()
            .split_inclusive('\n')
            .scan(0usize, |skip, l| {
                if l.trim_start().starts_with("T_cam_imu:") {
                    *skip = 4;
                    return Some(String::new());
                }
                if *skip > 0 {
                    *skip -= 1;
                    return Some(String::new());
                }
                Some(l.to_string())
            })
            .collect();
        let rig = parse_camchain(&text, "chain.yaml").unwrap();
        assert_eq!(rig.cameras[0].body_from_camera, Se3::identity());
        // cam1 sits 6 cm to the right of cam0 (its +x), same orientation
        let b1 = rig.cameras[1].body_from_camera;
        assert!((b1.translation - Vector3::new(0.06, 0.0, 0.0)).norm() < 1e-12);
        assert!(b1.rotation.angle() < 1e-12);
        // the same relative mount as with T_cam_imu
        let full = parse_camchain(&example(), "full.yaml").unwrap();
        let rel = full.cameras[0].body_from_camera.inverse() * full.cameras[1].body_from_camera;
        assert!((rel.translation - b1.translation).norm() < 1e-12);
        // a radtan camera with the chain only
        let radtan = text.replacen("equidistant", "radtan", 1).replacen(
            "[-0.013, 0.021, -0.012, 0.0025]",
            "[-0.28, 0.07, 0.001, -0.002]",
            1,
        );
        let rig = parse_camchain(&radtan, "chain.yaml").unwrap();
        let m = rig.cameras[0].model;
        assert_eq!(m.lens, Lens::Pinhole);
        assert_eq!(
            (m.distortion.k1, m.distortion.p2, m.distortion.k3),
            (-0.28, -0.002, 0.0)
        );
        // a missing link of the chain names the camera and field
        let cut = text.replace("  T_cn_cnm1:", "  T_cn_cnm1_:");
        let errs = parse_camchain(&cut, "chain.yaml")
            .unwrap_err()
            .field_errors();
        assert!(errs.iter().any(|(_, f)| f == "cam1.T_cn_cnm1_"), "{errs:?}");
        assert!(errs.iter().any(|(_, f)| f == "cam1.T_cn_cnm1"), "{errs:?}");
    }

    #[test]
    fn bad_cameras_name_the_camera_and_field() {
        let cases: [(&str, &str, &str); 9] = [
            (
                "camera_model: pinhole",
                "camera_model: omni",
                "cam0.camera_model",
            ),
            (
                "[-0.013, 0.021, -0.012, 0.0025]",
                "[-0.013, 0.021, -0.012]",
                "cam0.distortion_coeffs",
            ),
            (
                "[285.72, 285.91, 319.32, 239.61]",
                "[285.72, 285.91, 319.32]",
                "cam0.intrinsics",
            ),
            ("[285.72, 285.91", "[.nan, 285.91", "cam0.intrinsics[0]"),
            (
                "[285.72, 285.91",
                "[-285.72, 285.91",
                "cam0.intrinsics (fx)",
            ),
            (
                "resolution: [640, 480]",
                "resolution: [640.5, 480]",
                "cam0.resolution[0]",
            ),
            (
                "  - [0.0, -1.0, 0.0, 0.03]",
                "  - [0.1, -1.0, 0.0, 0.03]",
                "cam0.T_cam_imu",
            ),
            (
                "  - [0.0, 0.0, 0.0, 1.0]",
                "  - [0.0, 0.0, 0.0, 2.0]",
                "cam0.T_cam_imu[3]",
            ),
            (
                "distortion_model: equidistant",
                "distortion_model: fov",
                "cam0.distortion_model",
            ),
        ];
        for (from, to, field) in cases {
            let bad = example().replacen(from, to, 1);
            assert_ne!(bad, example(), "{from}");
            let e = parse_camchain(&bad, "camchain.yaml").unwrap_err();
            let errs = e.field_errors();
            assert!(
                errs.iter().any(|(_, f)| f == field),
                "{field}: {errs:?} ({e})"
            );
        }
        // a transform of three rows
        let bad = example().replacen("  - [0.0, 0.0, 0.0, 1.0]\n", "", 1);
        let errs = parse_camchain(&bad, "c.yaml").unwrap_err().field_errors();
        assert_eq!(errs, vec![(Some(10), "cam0.T_cam_imu".to_string())]);
        // cameras out of order, unknown keys, an empty file
        let bad = example().replace("cam1:", "cam2:");
        let errs = parse_camchain(&bad, "c.yaml").unwrap_err().field_errors();
        assert_eq!(errs, vec![(Some(18), "cam2".to_string())]);
        let bad = example().replace("rostopic: /cam0", "rostopik: /cam0");
        let errs = parse_camchain(&bad, "c.yaml").unwrap_err().field_errors();
        assert_eq!(errs, vec![(Some(16), "cam0.rostopik".to_string())]);
        assert!(matches!(
            parse_camchain("{}", "c.yaml"),
            Err(IoError::Field { .. })
        ));
        assert!(parse_camchain("cam0: [1, 2", "c.yaml").is_err());
    }
    #[test]
    fn a_written_camchain_reads_back_as_the_same_rig() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../examples/config/camchain.yaml"
        ))
        .unwrap();
        let rig = parse_camchain(&text, "camchain.yaml").unwrap();
        let written = camchain_yaml(&rig, Path::new("out.yaml")).unwrap();
        let back = parse_camchain(&written, "out.yaml").unwrap();
        assert_eq!(back.cameras.len(), rig.cameras.len());
        for (a, b) in rig.cameras.iter().zip(&back.cameras) {
            assert_eq!(a.name, b.name);
            assert!(
                (a.model.cx - b.model.cx).abs() < 1e-12 && (a.model.fy - b.model.fy).abs() < 1e-12
            );
            assert_eq!(a.model.lens, b.model.lens);
            let d = a.body_from_camera.inverse() * b.body_from_camera;
            assert!(
                d.translation.norm() < 1e-12 && d.rotation.angle() < 1e-9,
                "{d:?}"
            );
        }
    }
}
