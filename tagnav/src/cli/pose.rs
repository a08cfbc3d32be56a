//! `tagnav pose`: every tag's 6-DOF pose `camera_from_tag` in images, both solutions of the
//! planar ambiguity, as JSON lines.
//!
//! One line per tag on stdout:
//! `{"type":"pose","file","family","id","hamming","decision_margin","frame",
//!   "translation":[x,y,z],"quaternion":[x,y,z,w],"reprojection_rms_px",
//!   "alternative":{"translation","quaternion","reprojection_rms_px"}|null,
//!   "covariance_diagonal":[6 values: variances of x, y, z (m^2) and of the rotation
//!   vector's x, y, z (rad^2), both in the camera frame, as ROS's PoseWithCovariance]}`
//! (`tagnav_estimation::tag_pose::reported_covariance`: from the corner fit's per-corner
//! covariances, `--pixel-sigma` where a detection has none; in either tag frame the same).
//! and one `{"type":"image","file","width","height","n_detections","n_poses"}` per image.
//! `frame` is `tagnav` (tag x right, y up, z out of the face) or, with `--apriltag3-frame`,
//! `apriltag3` (x right, y down, z into the tag: what AprilTag 3's `estimate_tag_pose` gives).
//! A file that cannot be read, or whose size differs from the calibration, gets an error on
//! stderr naming it and a `{"type":"error","file","error"}` line; the other files are
//! processed and the exit status is 1 at the end.

use anyhow::Context;
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tagnav::estimation::localizer::DEFAULT_PIXEL_SIGMA;
use tagnav::estimation::tag_pose::{estimate_tag_pose, TagPoseSolution};
use tagnav::vision::{Detector, DetectorConfig};
use tagnav_core::{CameraModel, GrayImage, Se3, TagFamilyKind};
use tagnav_io::load_gray;

/// Smallest tag (m): 1 mm, about the smallest that can be printed.
const MIN_TAG_SIZE_M: f64 = 1e-3;
/// Largest tag (m): 10 m.
const MAX_TAG_SIZE_M: f64 = 10.0;
/// Smallest corner noise (px): a thousandth of a pixel, far below any detector's.
pub(crate) const MIN_PIXEL_SIGMA: f64 = 1e-3;
/// Largest corner noise (px): a hundred pixels, past which no pose means anything.
pub(crate) const MAX_PIXEL_SIGMA: f64 = 100.0;

/// Arguments of `tagnav pose`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Example (frames of a simulated run, 9 cm tags):\n  \
    cargo run --release -- sim --duration 2 --export-recording rec\n  \
    cargo run --release -- pose --camera rec/camera.yaml --size 0.09 rec/images/*.png\n\
    Each pose line's covariance_diagonal: variances of x, y, z (m^2) and of the rotation \
    vector (rad^2), camera frame, from the corner fit's covariances with the ambiguity in them.")]
pub struct Args {
    /// Camera calibration (ROS camera_info or OpenCV YAML).
    #[arg(long)]
    pub camera: PathBuf,
    /// Tag family (tag36h11, tagStandard41h12, ...).
    #[arg(long, default_value = "tag36h11")]
    pub family: String,
    /// Tag size: edge of the black border square (m).
    #[arg(long, allow_negative_numbers = true,
          value_parser = super::values::f64_in(MIN_TAG_SIZE_M, MAX_TAG_SIZE_M, " m"))]
    pub size: f64,
    /// Corner noise for the covariance (px per axis) of corners without one of their own
    /// (the corner fit gives each corner its covariance).
    #[arg(long = "pixel-sigma", default_value_t = DEFAULT_PIXEL_SIGMA, allow_negative_numbers = true,
          value_parser = super::values::f64_in(MIN_PIXEL_SIGMA, MAX_PIXEL_SIGMA, " px"))]
    pub pixel_sigma: f64,
    /// Report poses in AprilTag 3's tag frame (x right, y down, z into the tag).
    #[arg(long = "apriltag3-frame")]
    pub apriltag3_frame: bool,
    /// Images (PNG, JPEG, PGM).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

/// `[x, y, z]` and `[qx, qy, qz, qw]` of a pose.
pub(crate) fn pose_json(p: &Se3) -> (serde_json::Value, serde_json::Value) {
    let t = p.translation;
    let q = p.rotation.quaternion;
    (json!([t.x, t.y, t.z]), json!([q.i, q.j, q.k, q.w]))
}

/// Loads an image and checks it against the calibration.
pub(crate) fn load_checked(
    path: &Path,
    camera: &CameraModel,
    max_pixels: usize,
) -> anyhow::Result<GrayImage> {
    let img = load_gray(path, max_pixels)?;
    if img.width() != camera.width as usize || img.height() != camera.height as usize {
        anyhow::bail!(
            "{}: image is {}x{} but the camera calibration is {}x{}",
            path.display(),
            img.width(),
            img.height(),
            camera.width,
            camera.height
        );
    }
    Ok(img)
}

/// Loads an image (checked against the calibration) and detects its tags.
pub(crate) fn load_and_detect(
    path: &Path,
    camera: &CameraModel,
    max_pixels: usize,
    detector: &mut Detector,
) -> anyhow::Result<(GrayImage, Vec<tagnav_core::Detection>)> {
    let img = load_checked(path, camera, max_pixels)?;
    let detections = detector
        .detect(&img)
        .with_context(|| format!("{}: detection failed", path.display()))?;
    Ok((img, detections))
}

/// Reports a file that could not be read or detected: on stderr, and as a `type: error`
/// JSON line on `out`.
pub(crate) fn report_failed(
    out: &mut impl Write,
    file: &str,
    e: &anyhow::Error,
) -> std::io::Result<()> {
    let message = super::error_message(e);
    eprintln!("error: {message}");
    writeln!(
        out,
        "{}",
        json!({"type": "error", "file": file, "error": message})
    )
}

/// Runs `tagnav pose`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let camera = tagnav_io::load_camera(&args.camera)?;
    let family: TagFamilyKind = args
        .family
        .parse()
        .with_context(|| format!("--family {}", args.family))?;
    if !(args.size.is_finite() && args.size > 0.0) {
        anyhow::bail!(
            "--size must be a positive length in metres, got {}",
            args.size
        );
    }
    if !(args.pixel_sigma.is_finite() && args.pixel_sigma > 0.0) {
        anyhow::bail!("--pixel-sigma must be positive, got {}", args.pixel_sigma);
    }
    let config = DetectorConfig {
        families: vec![family],
        ..DetectorConfig::default()
    };
    let max_pixels = config.max_pixels;
    let mut detector = Detector::new(config)?;
    let frame = if args.apriltag3_frame {
        "apriltag3"
    } else {
        "tagnav"
    };
    let pose_of = |s: &TagPoseSolution| {
        if args.apriltag3_frame {
            s.camera_from_tag_apriltag3()
        } else {
            s.camera_from_tag
        }
    };
    let mut out = super::out::Console::new();
    let mut failed = 0usize;
    for path in &args.images {
        let file = path.display().to_string();
        let (img, detections) = match load_and_detect(path, &camera, max_pixels, &mut detector) {
            Ok(v) => v,
            Err(e) => {
                failed += 1;
                report_failed(&mut out, &file, &e)?;
                continue;
            }
        };
        let mut n_poses = 0;
        for d in &detections {
            match estimate_tag_pose(d, args.size, &camera, args.pixel_sigma) {
                Ok(tp) => {
                    n_poses += 1;
                    let (t, q) = pose_json(&pose_of(&tp.best));
                    let alternative = tp.alternative.map(|a| {
                        let (t, q) = pose_json(&pose_of(&a));
                        json!({"translation": t, "quaternion": q, "reprojection_rms_px": a.reprojection_rms_px})
                    });
                    // The covariance tagnav reports (position, rotation vector; camera
                    // frame): the corner fit's covariances, checked against the residuals,
                    // with the ambiguity's other solution in it.
                    let cov = tagnav_estimation::tag_pose::reported_covariance(
                        &tp,
                        &d.corners,
                        tagnav_estimation::tag_pose::CornerCovariance::of(d),
                        args.size,
                        &camera,
                        args.pixel_sigma,
                    )
                    .unwrap_or_else(|_| {
                        tagnav_estimation::tag_pose::position_rotation_covariance(
                            &tp.best.camera_from_tag,
                            &tp.covariance,
                        )
                    });
                    let diag: Vec<f64> = cov.diagonal().iter().copied().collect();
                    writeln!(
                        out,
                        "{}",
                        json!({
                            "type": "pose", "file": file, "family": d.family.name(), "id": d.id,
                            "hamming": d.hamming, "decision_margin": d.decision_margin,
                            "frame": frame, "translation": t, "quaternion": q,
                            "reprojection_rms_px": tp.best.reprojection_rms_px,
                            "alternative": alternative, "covariance_diagonal": diag,
                        })
                    )?;
                }
                Err(e) => {
                    eprintln!("warning: {file}: tag {} {}: no pose: {e}", d.family, d.id);
                }
            }
        }
        writeln!(
            out,
            "{}",
            json!({"type": "image", "file": file, "width": img.width(), "height": img.height(),
                   "n_detections": detections.len(), "n_poses": n_poses})
        )?;
        out.flush()?;
    }
    out.flush()?;
    Ok(if failed > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
