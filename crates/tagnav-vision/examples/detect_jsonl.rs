//! Dev tool: runs the detector on images and prints the reference harness's JSON lines
//! (`shared/tools/apriltag-ref`), so `compare_detections.py` and `bench.py` work on it.
//!
//! `cargo run --release -p tagnav-vision --example detect_jsonl -- [--family F[,F]]
//!  [--decimate D] [--sigma S] [--threads N] [--refine-edges 0|1] [--sharpening X]
//!  [--max-hamming N] [--repeat N] [--warmup N] [--no-detections] IMAGE...`
//! (`TAGNAV_THREADS` sets the default thread count.)
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Instant;
use tagnav_core::{GrayImage, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

fn main() {
    let mut cfg = DetectorConfig::default();
    if let Ok(t) = std::env::var("TAGNAV_THREADS") {
        cfg.threads = t.parse().expect("TAGNAV_THREADS");
    }
    let mut families: Vec<TagFamilyKind> = Vec::new();
    let (mut repeat, mut warmup, mut no_dets) = (1usize, 0usize, false);
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().expect("missing option value");
        match a.as_str() {
            "-f" | "--family" => {
                for f in val().split(',') {
                    families.push(f.parse().expect("family"));
                }
            }
            "-x" | "--decimate" => cfg.decimate = val().parse().unwrap(),
            "-b" | "--sigma" => cfg.sigma = val().parse().unwrap(),
            "-t" | "--threads" => cfg.threads = val().parse().unwrap(),
            "-e" | "--refine-edges" => cfg.refine_edges = val() != "0",
            "-s" | "--sharpening" => cfg.sharpening = val().parse().unwrap(),
            "-m" | "--max-hamming" => cfg.max_hamming = val().parse().unwrap(),
            "-r" | "--repeat" => repeat = val().parse().unwrap(),
            "--warmup" => warmup = val().parse().unwrap(),
            "--no-detections" => no_dets = true,
            "--sort" => {}
            _ => files.push(a),
        }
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
    let mut det = Detector::new(cfg.clone()).expect("config");
    for file in files {
        let img = image::open(&file).expect("image").to_luma8();
        let (w, h) = (img.width() as usize, img.height() as usize);
        let g = GrayImage::from_vec(w, h, img.into_raw()).unwrap();
        for _ in 0..warmup {
            det.detect(&g).unwrap();
        }
        let mut times = Vec::new();
        let mut dets = Vec::new();
        for _ in 0..repeat.max(1) {
            let t = Instant::now();
            dets = det.detect(&g).unwrap();
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        let name = std::path::Path::new(&file)
            .file_name()
            .unwrap()
            .to_string_lossy()
            .to_string();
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
        println!(
            "{}",
            serde_json::json!({"type":"image","file":name,"width":w,"height":h,"decoder":"image-rs",
                "families":fams,"decimate":cfg.decimate,"sigma":cfg.sigma,"threads":cfg.threads,
                "refine_edges":cfg.refine_edges as u8,"max_hamming":cfg.max_hamming,
                "n_detections":dets.len(),"repeat":times.len(),"median_ms":times[times.len()/2],
                "min_ms":times[0],"max_ms":times[times.len()-1]})
        );
    }
}
