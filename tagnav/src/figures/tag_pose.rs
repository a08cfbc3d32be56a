//! The single-tag pose benchmark (`tagnav bench --tag-pose`): tagnav's `camera_from_tag`
//! (its corners and its pose estimator) against AprilTag 3's `estimate_tag_pose` on the
//! same frames with exact truth.
//!
//! Frames ([`tagnav_sim::tag_frames`], 640x480, focal 554 px, no lens distortion): one
//! tag36h11 tag of 9 or 14 cm at 0.5, 1, ..., 4 m, its normal 0, 20, 40, 55 or 70 degrees
//! off the line of sight (random direction, any roll, centre within 100 px of the image
//! centre), under two conditions: sharp (blur 0.5 px, noise 1 grey level) and degraded
//! (blur 0.9 px, a 4 px motion smear, noise 3 grey levels); two seeded repeats of each. Per
//! found tag: position error `|t - t_true|` (cm) and rotation error (the angle of
//! `R^T R_true`, degrees). tagnav's pose is `tagnav_estimation::estimate_tag_pose` (both
//! ambiguity branches, refined, the better one), on its corners with and without the corner
//! fit; AprilTag 3's is `apriltag_ref --pose` (its `estimate_tag_pose`, converted to tagnav's
//! tag frame).
//!
//! Consistency: per found tag (corner fit), the NEES `e^T P^-1 e` of the error
//! `e = (t_true - t, log(R_true R^T))` (position and rotation vector, camera frame) with
//! the covariance tagnav reports, `tagnav_estimation::tag_pose::reported_covariance`, and,
//! beside it, with the plain least-squares covariance of a fixed 0.1 px corner noise.

use super::FiguresError;
use nalgebra::Matrix6;
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tagnav_core::{CameraModel, Distortion, Rng, Se3, TagFamilyKind};
use tagnav_sim::tag_frames::{render_frame, FrameSpec, TagView, FOCAL_PX};
use tagnav_vision::{Detector, DetectorConfig};

/// Distances (m) of the benchmark.
pub const DISTANCES_M: [f64; 8] = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0];
/// Tag border edges (m): the thesis's small and large tags.
pub const TAG_SIZES_M: [f64; 2] = [0.09, 0.14];
/// Viewing angles (degrees between the tag's normal and the line of sight).
pub const VIEW_ANGLES_DEG: [f64; 5] = [0.0, 20.0, 40.0, 55.0, 70.0];
/// Pixel noise used for tagnav's covariance (px, the corner fit's typical error).
const PIXEL_SIGMA: f64 = 0.1;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseBenchConfig {
    /// Seeded repeats of each configuration.
    pub repeats: usize,
    /// Seed.
    pub seed: u64,
    /// The AprilTag 3 reference tool, if there is one.
    pub reference: Option<PathBuf>,
}

/// One frame's truth.
struct Case {
    distance_m: f64,
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
}

/// Errors of one estimator on one case; `None` when the tag was not found.
type Errors = Option<(f64, f64)>;

/// The benchmark's result.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseReport {
    /// Estimator names, in column order.
    pub estimators: Vec<&'static str>,
    /// Per estimator, per distance (`DISTANCES_M`): position errors (cm), sorted.
    pub position_cm: Vec<Vec<Vec<f64>>>,
    /// Per estimator, per distance: rotation errors (degrees), sorted.
    pub rotation_deg: Vec<Vec<Vec<f64>>>,
    /// Cases per distance.
    pub cases_per_distance: usize,
    /// NEES (6-DoF, position and rotation vector) of tagnav's pose (corner fit) with the
    /// least-squares covariance of a fixed 0.1 px corner noise, per found tag.
    pub nees_fixed: Vec<f64>,
    /// The same with the covariance tagnav reports (`reported_covariance`).
    pub nees_fit: Vec<f64>,
}

/// Runs the benchmark.
pub fn pose_benchmark(
    config: &PoseBenchConfig,
    progress: &mut dyn FnMut(&str),
) -> Result<PoseReport, FiguresError> {
    let (w, h) = (640usize, 480usize);
    let camera = CameraModel::new(
        w as u32,
        h as u32,
        FOCAL_PX,
        FOCAL_PX,
        w as f64 / 2.0,
        h as f64 / 2.0,
        Distortion::default(),
    )
    .map_err(|e| FiguresError::Reference {
        tool: PathBuf::from("camera"),
        message: e.to_string(),
    })?;
    let mut fit = Detector::new(DetectorConfig {
        refine_corners: true,
        ..DetectorConfig::default()
    })?;
    let mut plain = Detector::new(DetectorConfig {
        refine_corners: false,
        ..DetectorConfig::default()
    })?;
    let dir = std::env::temp_dir().join(format!("tagnav-tag-pose-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|source| FiguresError::Io {
        path: dir.clone(),
        source,
    })?;
    let mut rng = Rng::new(config.seed);
    let mut cases = Vec::new();
    let mut ours: [Vec<Errors>; 2] = [Vec::new(), Vec::new()];
    let (mut nees_fixed, mut nees_fit) = (Vec::new(), Vec::new());
    let mut files: HashMap<u64, Vec<(PathBuf, usize)>> = HashMap::new();
    let conditions = [(0.5, 0.0, 1.0), (0.9, 4.0, 3.0)];
    let total = TAG_SIZES_M.len()
        * DISTANCES_M.len()
        * VIEW_ANGLES_DEG.len()
        * conditions.len()
        * config.repeats;
    for &size_m in &TAG_SIZES_M {
        for &distance_m in &DISTANCES_M {
            for &angle in &VIEW_ANGLES_DEG {
                for &(blur_px, motion_px, noise) in &conditions {
                    for _ in 0..config.repeats {
                        let index = cases.len();
                        if index % 50 == 0 {
                            progress(&format!("pose frames {index}/{total}"));
                        }
                        let dir_angle = rng.range(0.0, std::f64::consts::TAU);
                        let tilt = angle.to_radians();
                        let view = TagView {
                            // Face-on size at this distance; the homography then places the
                            // tag at exactly `distance_m` along the optical axis.
                            size_px: FOCAL_PX * size_m / distance_m,
                            tilt_x: tilt * dir_angle.cos(),
                            tilt_y: tilt * dir_angle.sin(),
                            roll: rng.range(0.0, std::f64::consts::TAU),
                            centre: [
                                w as f64 / 2.0 + rng.range(-100.0, 100.0),
                                h as f64 / 2.0 + rng.range(-100.0, 100.0),
                            ],
                        };
                        let spec = FrameSpec {
                            width: w,
                            height: h,
                            blur_px,
                            noise,
                            light: (rng.range(0.85, 1.0), rng.range(0.9, 1.1)),
                            motion_px,
                            motion_angle: rng.range(0.0, std::f64::consts::PI),
                        };
                        let id = (index % 500) as u32;
                        let (image, placed) =
                            render_frame(&spec, &[(TagFamilyKind::Tag36h11, id, view)], &mut rng)?;
                        let t = &placed[0];
                        let case = Case {
                            distance_m,
                            rotation: t.camera_from_tag_rotation,
                            translation: t.camera_from_tag_translation_per_m * size_m,
                        };
                        for (k, det) in [&mut fit, &mut plain].into_iter().enumerate() {
                            let found = det.detect(&image)?;
                            let e = found.iter().find(|d| d.id == id).and_then(|d| {
                                let p = tagnav_estimation::tag_pose::estimate_tag_pose(
                                    d,
                                    size_m,
                                    &camera,
                                    PIXEL_SIGMA,
                                )
                                .ok()?;
                                let pose = p.best.camera_from_tag;
                                if k == 0 {
                                    let truth = Se3::from_rt(&case.rotation, &case.translation);
                                    // The error as a user measures it: position, then
                                    // rotation vector, both in the camera frame.
                                    let dt = case.translation - pose.translation;
                                    let dr = (truth.rotation * pose.rotation.inverse()).log();
                                    let xi = nalgebra::Vector6::new(dt.x, dt.y, dt.z, dr.x, dr.y, dr.z);
                                    let nees_of = |c: &Matrix6<f64>| {
                                        c.cholesky().map(|c| (xi.transpose() * c.solve(&xi))[0])
                                    };
                                    let nees = |c: &Matrix6<f64>| {
                                        nees_of(&tagnav_estimation::tag_pose::position_rotation_covariance(&pose, c))
                                    };
                                    if let Some(n) = nees(&p.covariance) {
                                        nees_fixed.push(n);
                                    }
                                    let from_fit = tagnav_estimation::tag_pose::CornerCovariance::of(d)
                                        .and_then(|cc| {
                                            tagnav_estimation::tag_pose::reported_covariance(
                                                &p, &d.corners, Some(cc), size_m, &camera, PIXEL_SIGMA,
                                            )
                                            .ok()
                                        });
                                    if let Some(n) = from_fit.as_ref().and_then(nees_of) {
                                        nees_fit.push(n);
                                    }
                                }
                                Some(errors(&case, &pose.rotation.matrix(), &pose.translation))
                            });
                            ours[k].push(e);
                        }
                        if config.reference.is_some() {
                            let p = dir.join(format!("pose_{index:05}.png"));
                            tagnav_io::save_gray_png(&image, &p)?;
                            files.entry(size_m.to_bits()).or_default().push((p, index));
                        }
                        cases.push(case);
                    }
                }
            }
        }
    }
    let mut estimators = vec!["tagnav (corner fit)", "tagnav (edge refinement only)"];
    let [a, b] = ours;
    let mut all = vec![a, b];
    if let Some(tool) = &config.reference {
        progress("AprilTag 3's estimate_tag_pose on the same frames");
        let mut at3: Vec<Errors> = vec![None; cases.len()];
        for (&size_bits, list) in &files {
            let size_m = f64::from_bits(size_bits);
            let poses = reference_poses(tool, list, size_m, w, h)?;
            for (index, pose) in poses {
                if let Some((r, t)) = pose {
                    at3[index] = Some(errors(&cases[index], &r, &t));
                }
            }
        }
        all.push(at3);
        estimators.push("AprilTag 3");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let mut position_cm = Vec::new();
    let mut rotation_deg = Vec::new();
    for est in &all {
        let mut pos = vec![Vec::new(); DISTANCES_M.len()];
        let mut rot = vec![Vec::new(); DISTANCES_M.len()];
        for (case, e) in cases.iter().zip(est) {
            let Some((p, r)) = e else { continue };
            let Some(bin) = DISTANCES_M.iter().position(|d| *d == case.distance_m) else {
                continue;
            };
            pos[bin].push(p * 100.0);
            rot[bin].push(r.to_degrees());
        }
        for v in pos.iter_mut().chain(rot.iter_mut()) {
            v.sort_by(f64::total_cmp);
        }
        position_cm.push(pos);
        rotation_deg.push(rot);
    }
    Ok(PoseReport {
        estimators,
        position_cm,
        rotation_deg,
        cases_per_distance: cases.len() / DISTANCES_M.len(),
        nees_fixed,
        nees_fit,
    })
}

/// Position error (m) and rotation error (rad) of an estimate against the case's truth.
fn errors(case: &Case, rotation: &Matrix3<f64>, translation: &Vector3<f64>) -> (f64, f64) {
    let dp = (translation - case.translation).norm();
    let rel = rotation.transpose() * case.rotation;
    let cos = ((rel.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    (dp, cos.acos())
}

/// A pose: rotation and translation of `camera_from_tag`.
type Pose = (Matrix3<f64>, Vector3<f64>);

/// AprilTag 3's pose of each file's tag (`None` when it found none), in tagnav's tag frame.
fn reference_poses(
    tool: &Path,
    files: &[(PathBuf, usize)],
    size_m: f64,
    w: usize,
    h: usize,
) -> Result<Vec<(usize, Option<Pose>)>, FiguresError> {
    let pose_arg = format!(
        "{FOCAL_PX},{FOCAL_PX},{},{},{size_m}",
        w as f64 / 2.0,
        h as f64 / 2.0
    );
    let mut args: Vec<std::ffi::OsString> = vec!["-t".into(), "1".into(), "--pose".into()];
    args.push(pose_arg.into());
    args.extend(files.iter().map(|(p, _)| p.as_os_str().to_owned()));
    let stdout = super::reference::run(tool, args)?;
    let bad = |message: String| super::reference::bad_output(tool, message);
    let index: HashMap<String, usize> = files
        .iter()
        .map(|(p, i)| (p.display().to_string(), *i))
        .collect();
    let mut found: HashMap<usize, Pose> = HashMap::new();
    // AprilTag 3's tag frame is tagnav's turned half a turn about x (y down, z into the tag).
    let flip = tagnav_estimation::tag_pose::tagnav_from_apriltag3()
        .rotation
        .matrix();
    for line in stdout.lines() {
        let v: serde_json::Value = serde_json::from_str(line)
            .map_err(|e| bad(format!("not a JSON line ({e}): {line}")))?;
        if v["type"] != "pose" {
            continue;
        }
        let file = v["file"].as_str().unwrap_or_default();
        let Some(&i) = index.get(file) else {
            return Err(bad(format!("pose of an unknown file: {line}")));
        };
        let num = |k: &str, j: usize| {
            v[k][j]
                .as_f64()
                .ok_or_else(|| bad(format!("{k}[{j}] not a number in {line}")))
        };
        let mut r = Matrix3::zeros();
        for j in 0..9 {
            r[(j / 3, j % 3)] = num("R", j)?;
        }
        let t = Vector3::new(num("t", 0)?, num("t", 1)?, num("t", 2)?);
        found.entry(i).or_insert((r * flip, t));
    }
    Ok(files.iter().map(|(_, i)| (*i, found.remove(i))).collect())
}

fn median(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v[v.len() / 2])
}

impl PoseReport {
    /// Median position and rotation error of estimator `e` over the distances in `range`.
    pub fn median_over(&self, e: usize, range: (f64, f64)) -> (Option<f64>, Option<f64>) {
        let pick = |table: &Vec<Vec<Vec<f64>>>| {
            let mut v: Vec<f64> = DISTANCES_M
                .iter()
                .zip(&table[e])
                .filter(|(d, _)| **d >= range.0 && **d <= range.1)
                .flat_map(|(_, v)| v.iter().copied())
                .collect();
            v.sort_by(f64::total_cmp);
            median(&v)
        };
        (pick(&self.position_cm), pick(&self.rotation_deg))
    }

    /// The report as Markdown: median errors per distance, then the 2-4 m summary.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "Single-tag pose against exact truth: tag36h11 of 9 and 14 cm, views 0-70 degrees, \
             sharp and degraded (blur, 4 px smear, noise) frames, {} per distance \
             (`tagnav bench --tag-pose`). Median position error (cm) / rotation error (deg), \
             found:\n\n| distance |",
            self.cases_per_distance
        );
        for e in &self.estimators {
            s += &format!(" {e} |");
        }
        s += "\n|---|";
        for _ in &self.estimators {
            s += "---|";
        }
        s += "\n";
        let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        for (b, d) in DISTANCES_M.iter().enumerate() {
            s += &format!("| {d:.1} m |");
            for e in 0..self.estimators.len() {
                s += &format!(
                    " {} / {} ({}) |",
                    fmt(median(&self.position_cm[e][b])),
                    fmt(median(&self.rotation_deg[e][b])),
                    self.position_cm[e][b].len()
                );
            }
            s += "\n";
        }
        s += "| 2-4 m |";
        for e in 0..self.estimators.len() {
            let (p, r) = self.median_over(e, (2.0, 4.0));
            s += &format!(" {} / {} |", fmt(p), fmt(r));
        }
        s += "\n";
        // Chi-square with 6 degrees of freedom: 95 % of draws below 12.59; the mean of n
        // draws lies in 6 +- 1.96 sqrt(12 / n) (normal approximation).
        for (what, v) in [
            ("a fixed 0.1 px corner noise (least squares)", &self.nees_fixed),
            ("the reported covariance (the corner fit's corner covariances, checked against the residuals, with the ambiguity)", &self.nees_fit),
        ] {
            if v.is_empty() {
                continue;
            }
            let n = v.len() as f64;
            let mean = v.iter().sum::<f64>() / n;
            let inside = v.iter().filter(|x| **x <= 12.59).count() as f64 / n;
            let band = 1.96 * (12.0 / n).sqrt();
            s += &format!(
                "\ntagnav (corner fit) pose covariance from {what}: mean NEES {mean:.1} over {} \
                 tags (consistent: 6 +- {band:.1}), {:.0} % below the 95 % bound 12.59.\n",
                v.len(),
                100.0 * inside
            );
        }
        if let Some(r) = self.estimators.iter().position(|e| *e == "AprilTag 3") {
            let (rp, rr) = self.median_over(r, (2.0, 4.0));
            if let (Some((Some(p), Some(q))), Some(rp), Some(rr)) =
                (Some(self.median_over(0, (2.0, 4.0))), rp, rr)
            {
                s += &format!(
                    "\nAt 2-4 m, tagnav (corner fit) / AprilTag 3: position {:.2}x, rotation {:.2}x.\n",
                    p / rp,
                    q / rr
                );
            }
        }
        s
    }
}
