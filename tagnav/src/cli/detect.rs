//! `tagnav detect`: detect AprilTags in images and print JSON lines exactly like the
//! AprilTag 3 reference tool (`shared/tools/apriltag-ref/apriltag_ref`), so that the two
//! outputs compare directly (`compare_detections.py`) and `bench.py --detector` can time
//! either. The options take the reference tool's spellings (`-f/--family` comma-separated
//! or repeated, `-x`, `-b`, `-t`, `-e`, `-s`, `-m`, `-r`, `--warmup`, `--sort`,
//! `--no-detections`).
//!
//! Output, one JSON object per line on stdout:
//! `{"type":"detection","file",...,"family","id","hamming","decision_margin","center","corners"}`
//! per tag and `{"type":"image","file","width","height","decoder","families","decimate",
//! "sigma","threads","refine_edges","max_hamming","n_detections","repeat","median_ms",
//! "min_ms","max_ms"}` per image; `median_ms` is the median over `--repeat` runs of the
//! `detect` call alone (not loading). A file that cannot be read gets an error on stderr
//! naming it and a `{"type":"error","file",...,"error"}` line on stdout (as the reference
//! tool does); the other files are processed and the exit status is 1 at the end.

use anyhow::Context;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use tagnav::vision::{Detector, DetectorConfig};
use tagnav_core::{Detection, TagFamilyKind};
use tagnav_io::load_gray;

use super::values;

/// Corner coordinate difference below which `--sort` treats two corners as equal (px), as
/// the reference tool's `--sort` (upstream test_detection's comparison).
const SORT_CORNER_TOLERANCE_PX: f64 = 0.1;

/// What the `decoder` field reports: the pure-Rust `image` crate decoded the file.
const DECODER_NAME: &str = "image-rs";

/// Most timed (or warm-up) runs per image: a million runs of the smallest image take
/// minutes; more is a typo.
const MAX_REPEAT: usize = 1_000_000;

/// Arguments of `tagnav detect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Tag families, comma-separated or repeated (tag36h11, tag36h10, tag25h9, tag16h5,
    /// tagCircle21h7, tagStandard41h12 = tag41h12, tagStandard52h13 = tag52h13).
    #[arg(
        short = 'f',
        long = "family",
        value_delimiter = ',',
        default_value = "tag36h11"
    )]
    pub family: Vec<String>,
    /// Quad decimation factor (quad_decimate).
    #[arg(short = 'x', long, default_value_t = tagnav::vision::config::DEFAULT_DECIMATE,
          allow_negative_numbers = true, value_parser = values::f32_in(1.0, tagnav::vision::config::MAX_DECIMATE, ""))]
    pub decimate: f32,
    /// Gaussian blur sigma before thresholding (quad_sigma; negative sharpens).
    #[arg(short = 'b', long, default_value_t = tagnav::vision::config::DEFAULT_SIGMA, allow_negative_numbers = true,
          value_parser = values::f32_in(-tagnav::vision::config::MAX_SIGMA, tagnav::vision::config::MAX_SIGMA, ""))]
    pub sigma: f32,
    /// Worker threads.
    #[arg(short = 't', long, default_value_t = tagnav::vision::config::DEFAULT_THREADS,
          allow_negative_numbers = true, value_parser = values::count_in(1, tagnav::vision::config::MAX_THREADS, ""))]
    pub threads: usize,
    /// Refine quad edges on the full-resolution image (1/true/yes/on or 0/false/no/off).
    #[arg(short = 'e', long = "refine-edges", default_value = "1", action = clap::ArgAction::Set, value_parser = values::strict_bool)]
    pub refine_edges: bool,
    /// Fit each decoded tag's border edges for sub-pixel corners (tagnav's step after
    /// AprilTag 3's pipeline, about a quarter of its corner error, on by default for 10-45 %
    /// more detector time; 0 gives AprilTag 3's corners exactly).
    #[arg(short = 'c', long = "refine-corners", default_value = "1", action = clap::ArgAction::Set, value_parser = values::strict_bool)]
    pub refine_corners: bool,
    /// Decode sharpening weight (decode_sharpening).
    #[arg(short = 's', long, default_value_t = tagnav::vision::config::DEFAULT_SHARPENING,
          allow_negative_numbers = true, value_parser = values::f64_in(0.0, 100.0, ""))]
    pub sharpening: f64,
    /// Maximum number of corrected bits (0..=3).
    #[arg(short = 'm', long = "max-hamming", default_value_t = tagnav::vision::config::DEFAULT_MAX_HAMMING,
          allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(0..=3))]
    pub max_hamming: u32,
    /// Run the detector N times per image and report median/min/max ms.
    #[arg(short = 'r', long, default_value_t = 1, allow_negative_numbers = true,
          value_parser = values::count_in(1, MAX_REPEAT, ""))]
    pub repeat: usize,
    /// Untimed runs per image before the timed ones.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true,
          value_parser = values::count_in(0, MAX_REPEAT, ""))]
    pub warmup: usize,
    /// Sort detections by (family, id, corners) before printing, like the reference's --sort.
    #[arg(long)]
    pub sort: bool,
    /// Print only the per-image lines.
    #[arg(long = "no-detections")]
    pub no_detections: bool,
    /// Images with more pixels are refused (from the header, before decoding).
    #[arg(long = "max-pixels", default_value_t = tagnav::vision::config::DEFAULT_MAX_PIXELS,
          allow_negative_numbers = true, value_parser = values::count_in(1, usize::MAX, ""))]
    pub max_pixels: usize,
    /// Images (PNG, JPEG, PGM/PPM; colour is converted to gray).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

/// Runs `tagnav detect`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut families = Vec::new();
    for name in &args.family {
        let kind: TagFamilyKind = name.parse().with_context(|| format!("--family {name}"))?;
        families.push(kind);
    }
    let config = DetectorConfig {
        families,
        decimate: args.decimate,
        sigma: args.sigma,
        refine_edges: args.refine_edges,
        refine_corners: args.refine_corners,
        sharpening: args.sharpening,
        max_hamming: args.max_hamming,
        threads: args.threads,
        max_pixels: args.max_pixels,
        ..DetectorConfig::default()
    };
    let mut detector = Detector::new(config).context("detector configuration")?;
    let families_field = args.family.join(",");
    let repeat = args.repeat;

    let mut out = super::out::Console::new();
    let mut failed = 0usize;
    for path in &args.images {
        if !detect_one(
            &args,
            &mut detector,
            &families_field,
            repeat,
            path,
            &mut out,
        )? {
            failed += 1;
        }
    }
    out.flush()?;
    if failed > 0 {
        eprintln!(
            "tagnav detect: {failed} of {} file(s) failed",
            args.images.len()
        );
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

/// Detects the tags of one image and prints its detection lines and its `image` line (or
/// an `error` line); `Ok(false)` when the image could not be read or detected.
fn detect_one(
    args: &Args,
    detector: &mut Detector,
    families_field: &str,
    repeat: usize,
    path: &std::path::Path,
    out: &mut impl Write,
) -> anyhow::Result<bool> {
    let file = path.to_string_lossy().into_owned();
    let image = match load_gray(path, args.max_pixels) {
        Ok(im) => im,
        Err(e) => {
            report_error(out, &file, &e.to_string())?;
            return Ok(false);
        }
    };
    let mut result = Ok(Vec::new());
    for _ in 0..args.warmup {
        result = detector.detect(&image);
    }
    let mut times = Vec::with_capacity(repeat);
    for _ in 0..repeat {
        let t0 = Instant::now();
        result = detector.detect(&image);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        if result.is_err() {
            break;
        }
    }
    let mut dets = match result {
        Ok(d) => d,
        Err(e) => {
            report_error(out, &file, &format!("{file}: {e}"))?;
            return Ok(false);
        }
    };
    if args.sort {
        dets.sort_by(compare_detections);
    }
    if !args.no_detections {
        for d in &dets {
            writeln!(out, "{}", detection_line(&file, d))?;
        }
    }
    times.sort_by(f64::total_cmp);
    let n = times.len();
    let median = if n % 2 == 1 {
        times[n / 2]
    } else {
        0.5 * (times[n / 2 - 1] + times[n / 2])
    };
    writeln!(
        out,
        "{{\"type\":\"image\",\"file\":{},\"width\":{},\"height\":{},\"decoder\":\"{}\",\
         \"families\":{},\"decimate\":{:.2},\"sigma\":{:.2},\"threads\":{},\"refine_edges\":{},\
         \"max_hamming\":{},\"n_detections\":{},\"repeat\":{},\"median_ms\":{:.3},\
         \"min_ms\":{:.3},\"max_ms\":{:.3}}}",
        json_str(&file),
        image.width(),
        image.height(),
        DECODER_NAME,
        json_str(families_field),
        args.decimate,
        args.sigma,
        args.threads,
        u8::from(args.refine_edges),
        args.max_hamming,
        dets.len(),
        repeat,
        median,
        times[0],
        times[n - 1],
    )?;
    out.flush()?;
    Ok(true)
}

fn report_error(out: &mut impl Write, file: &str, message: &str) -> anyhow::Result<()> {
    eprintln!("error: {message}");
    writeln!(
        out,
        "{{\"type\":\"error\",\"file\":{},\"error\":{}}}",
        json_str(file),
        json_str(message)
    )?;
    out.flush()?;
    Ok(())
}

fn json_str(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".to_string())
}

/// One detection line in the reference tool's format (`%.4f` numbers).
fn detection_line(file: &str, d: &Detection) -> String {
    let c = &d.corners;
    format!(
        "{{\"type\":\"detection\",\"file\":{},\"family\":\"{}\",\"id\":{},\"hamming\":{},\
         \"decision_margin\":{:.4},\"center\":[{:.4},{:.4}],\"corners\":[[{:.4},{:.4}],\
         [{:.4},{:.4}],[{:.4},{:.4}],[{:.4},{:.4}]]}}",
        json_str(file),
        d.family.name(),
        d.id,
        d.hamming,
        d.decision_margin,
        d.center.x,
        d.center.y,
        c[0].x,
        c[0].y,
        c[1].x,
        c[1].y,
        c[2].x,
        c[2].y,
        c[3].x,
        c[3].y
    )
}

/// The reference tool's `--sort` order: family name, id, then corner coordinates (x, y of
/// each corner in turn) with a tolerance.
fn compare_detections(a: &Detection, b: &Detection) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    a.family
        .name()
        .cmp(b.family.name())
        .then(a.id.cmp(&b.id))
        .then_with(|| {
            for k in 0..4 {
                for (pa, pb) in [
                    (a.corners[k].x, b.corners[k].x),
                    (a.corners[k].y, b.corners[k].y),
                ] {
                    let d = pa - pb;
                    if d.abs() > SORT_CORNER_TOLERANCE_PX {
                        return if d < 0.0 {
                            Ordering::Less
                        } else {
                            Ordering::Greater
                        };
                    }
                }
            }
            Ordering::Equal
        })
}
