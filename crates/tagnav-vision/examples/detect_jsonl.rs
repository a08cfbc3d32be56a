//! Dev tool: runs the detector on images and prints the reference harness's JSON lines
//! (`shared/tools/apriltag-ref`), so `compare_detections.py` and `bench.py` work on it.
//!
//! `cargo run --release -p tagnav-vision --example detect_jsonl -- [--family F[,F]]
//!  [--decimate D] [--sigma S] [--threads N] [--refine-edges 0|1] [--refine-corners 0|1]
//!  [--sharpening X] [--max-hamming N] [--repeat N] [--warmup N] [--no-detections] IMAGE...`
//! (`TAGNAV_THREADS` sets the default thread count; `--refine-corners` defaults to the
//! detector's, on: `0` gives AprilTag 3's corners.) Users want `tagnav detect`, which
//! prints the same lines; this example exists so the harness can time the detector alone.

use std::process::ExitCode;
use std::str::FromStr;
use std::time::Instant;
use tagnav_core::{GrayImage, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

const USAGE: &str = "usage: detect_jsonl [--family F[,F]] [--decimate D] [--sigma S] \
[--threads N] [--refine-edges 0|1] [--refine-corners 0|1] [--sharpening X] [--max-hamming N] \
[--repeat N] [--warmup N] [--no-detections] IMAGE...";

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("detect_jsonl: {msg}");
            ExitCode::from(2)
        }
    }
}

/// Parses `text` as the value of option `name`, or says which option was wrong.
fn parse<T: FromStr>(name: &str, text: &str) -> Result<T, String> {
    text.parse()
        .map_err(|_| format!("{name}: cannot parse {text:?}"))
}

fn run() -> Result<(), String> {
    let mut cfg = DetectorConfig::default();
    if let Ok(t) = std::env::var("TAGNAV_THREADS") {
        cfg.threads = parse("TAGNAV_THREADS", &t)?;
    }
    let mut families: Vec<TagFamilyKind> = Vec::new();
    let (mut repeat, mut warmup, mut no_dets) = (1usize, 0usize, false);
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "-h" || a == "--help" {
            println!("{USAGE}");
            return Ok(());
        }
        let mut val = || {
            args.next()
                .ok_or_else(|| format!("{a}: missing value\n{USAGE}"))
        };
        match a.as_str() {
            "-f" | "--family" => {
                for f in val()?.split(',') {
                    families.push(f.parse().map_err(|e| format!("--family: {e}"))?);
                }
            }
            "-x" | "--decimate" => cfg.decimate = parse(&a, &val()?)?,
            "-b" | "--sigma" => cfg.sigma = parse(&a, &val()?)?,
            "-t" | "--threads" => cfg.threads = parse(&a, &val()?)?,
            "-e" | "--refine-edges" => cfg.refine_edges = val()? != "0",
            "-c" | "--refine-corners" => cfg.refine_corners = val()? != "0",
            "-s" | "--sharpening" => cfg.sharpening = parse(&a, &val()?)?,
            "-m" | "--max-hamming" => cfg.max_hamming = parse(&a, &val()?)?,
            "-r" | "--repeat" => repeat = parse(&a, &val()?)?,
            "--warmup" => warmup = parse(&a, &val()?)?,
            "--no-detections" => no_dets = true,
            "--sort" => {}
            o if o.starts_with('-') && o.len() > 1 => {
                return Err(format!("unknown option {o}\n{USAGE}"))
            }
            _ => files.push(a),
        }
    }
    if files.is_empty() {
        return Err(format!("no images given\n{USAGE}"));
    }
    if !families.is_empty() {
        cfg.families = families;
    }
    let fams = cfg
        .families
        .iter()
        .map(|f| f.name())
        .collect::<Vec<_>>()
        .join(",");
    let mut det = Detector::new(cfg.clone()).map_err(|e| format!("configuration: {e}"))?;
    for file in files {
        let img = image::open(&file)
            .map_err(|e| format!("{file}: {e}"))?
            .to_luma8();
        let (w, h) = (img.width() as usize, img.height() as usize);
        let g = GrayImage::from_vec(w, h, img.into_raw()).map_err(|e| format!("{file}: {e}"))?;
        let detect = |det: &mut Detector| det.detect(&g).map_err(|e| format!("{file}: {e}"));
        for _ in 0..warmup {
            detect(&mut det)?;
        }
        let mut times = Vec::new();
        let mut dets = Vec::new();
        for _ in 0..repeat.max(1) {
            let t = Instant::now();
            dets = detect(&mut det)?;
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        let name = std::path::Path::new(&file)
            .file_name()
            .map_or_else(|| file.clone(), |n| n.to_string_lossy().to_string());
        if !no_dets {
            for d in &dets {
                let c: Vec<[f64; 2]> = d.corners.iter().map(|p| [p.x, p.y]).collect();
                println!(
                    "{}",
                    serde_json::json!({"type":"detection","file":name,"family":d.family.name(),
                        "id":d.id,"hamming":d.hamming,"decision_margin":d.decision_margin,
                        "center":[d.center.x,d.center.y],"corners":c})
                );
            }
        }
        let (min, median, max) = (times[0], times[times.len() / 2], times[times.len() - 1]);
        println!(
            "{}",
            serde_json::json!({"type":"image","file":name,"width":w,"height":h,"decoder":"image-rs",
                "families":fams,"decimate":cfg.decimate,"sigma":cfg.sigma,"threads":cfg.threads,
                "refine_edges":cfg.refine_edges as u8,"max_hamming":cfg.max_hamming,
                "n_detections":dets.len(),"repeat":times.len(),"median_ms":median,
                "min_ms":min,"max_ms":max})
        );
    }
    Ok(())
}
