#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Detector speed: `Detector::detect` on 640x480 and 1280x720 frames, decimate 2 (AprilTag
//! 3's defaults, tag36h11), 1 and 2 threads. Frames: real photos and the synthetic frames
//! from `shared/data` when present, else a synthetic frame rendered here.
//!
//! The corner fit alone: `corner_fit`, per edge (its throughput is in edges).
//!
//! `cargo bench -p tagnav-vision --bench detect`
//! The side-by-side run with libapriltag on the same images is
//! `python3 shared/tools/apriltag-ref/bench.py` (see the crate's README / the report).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::path::Path;
use std::time::Duration;
use tagnav_core::{GrayImage, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

/// Frames from `shared/data`: (label, path relative to the data folder).
const FRAMES: [(&str, &str); 4] = [
    (
        "640x480 real",
        "real-tags/images/pupillabs__test_image_multiple_07.png",
    ),
    ("640x480 synthetic", "synthetic/synthetic_640x480.png"),
    (
        "1280x720 real",
        "real-tags/images/photonvision__GeneralField2.png",
    ),
    ("1280x720 synthetic", "synthetic/synthetic_1280x720.png"),
];

fn load(path: &Path) -> Option<GrayImage> {
    let img = image::open(path).ok()?.to_luma8();
    let (w, h) = img.dimensions();
    GrayImage::from_vec(w as usize, h as usize, img.into_raw()).ok()
}

/// A synthetic frame: a grid of upright tag36h11 tags on a gradient, nearest-neighbour
/// scaled (used only when the shared data is absent).
fn synthetic(w: usize, h: usize) -> GrayImage {
    let fam = TagFamilyKind::Tag36h11.family();
    let cell = (h / 40).max(2);
    let tag_px = cell * fam.total_width as usize;
    let mut data: Vec<u8> = (0..w * h).map(|i| (60 + (i % w) * 120 / w) as u8).collect();
    let mut id = 0;
    let mut y0 = cell;
    while y0 + tag_px < h {
        let mut x0 = cell;
        while x0 + tag_px < w {
            let bm = fam.render(id).unwrap();
            for y in 0..tag_px {
                for x in 0..tag_px {
                    data[(y0 + y) * w + x0 + x] = if bm.is_white(x / cell, y / cell) {
                        230
                    } else {
                        25
                    };
                }
            }
            id += 1;
            x0 += tag_px * 2;
        }
        y0 += tag_px * 2;
    }
    GrayImage::from_vec(w, h, data).unwrap()
}

fn frames() -> Vec<(String, GrayImage)> {
    if let Some(data) = tagnav_testdata::find_shared_data(env!("CARGO_MANIFEST_DIR")) {
        let v: Vec<_> = FRAMES
            .iter()
            .filter_map(|(l, p)| load(&data.join(p)).map(|i| (l.to_string(), i)))
            .collect();
        if !v.is_empty() {
            return v;
        }
    }
    eprintln!("shared/data not found: benchmarking synthetic frames made here");
    vec![
        ("640x480 generated".into(), synthetic(640, 480)),
        ("1280x720 generated".into(), synthetic(1280, 720)),
    ]
}

fn bench_detect(c: &mut Criterion) {
    let frames = frames();
    let mut group = c.benchmark_group("detect");
    group
        .sample_size(30)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for threads in [1usize, 2] {
        let mut det = Detector::new(DetectorConfig {
            threads,
            ..DetectorConfig::default()
        })
        .unwrap();
        for (label, img) in &frames {
            group.bench_with_input(
                BenchmarkId::new(format!("{threads} thread(s)"), label),
                img,
                |b, img| b.iter(|| det.detect(img).unwrap()),
            );
        }
    }
    group.finish();
}

/// The corner fit alone ([`tagnav_vision::fit_detection_corners`]) on each frame's tags as
/// found without it; the throughput is in edges (four per tag).
fn bench_corner_fit(c: &mut Criterion) {
    let frames = frames();
    let mut group = c.benchmark_group("corner_fit");
    group
        .sample_size(30)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    let mut det = Detector::new(DetectorConfig {
        refine_corners: false,
        ..DetectorConfig::default()
    })
    .unwrap();
    for (label, img) in &frames {
        let found = det.detect(img).unwrap();
        if found.is_empty() {
            continue;
        }
        group.throughput(Throughput::Elements(4 * found.len() as u64));
        group.bench_with_input(
            BenchmarkId::new(format!("{} tags", found.len()), label),
            img,
            |b, img| {
                b.iter(|| {
                    found
                        .iter()
                        .filter_map(|d| tagnav_vision::fit_detection_corners(d, img))
                        .count()
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench_detect, bench_corner_fit);
criterion_main!(benches);
