#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Parity with the C reference (libapriltag 3.3.0 through `shared/tools/apriltag-ref`), in
//! the manner of kornia-apriltag's tests: run the detector with the reference's settings on
//! the shared data sets and compare with the reference's own detections under named
//! tolerances.
//!
//! | data set | truth | settings |
//! | --- | --- | --- |
//! | `real-tags` (32 photos) | `reference.jsonl` / `reference_decimate1.jsonl` | library defaults, decimate 2 / 1, the image's own family |
//! | `apriltag-test` (3 photos) | same | same |
//! | `synthetic` (3 renders) | same, and the exact `gt.jsonl` | same |
//! | `no-tags` (11 photos) | zero tags | every family |
//!
//! Per reference detection with a decision margin of at least [`MIN_COUNTED_MARGIN`] (the
//! reference's tag16h5 hamming-2 lines below that are its false positives): found when a
//! detection of the same family and id has its centre within [`ASSOCIATION_PX`] and all four
//! corners (same order) within [`CORNER_MATCH_PX`]. Asserted: recall at least
//! [`MIN_RECALL`], median corner error under [`MAX_MEDIAN_CORNER_PX`], no detection whose
//! centre lies inside a counted reference tag with another family or id. Extras (detections
//! the reference does not have) are printed, not asserted.

use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tagnav_core::{Detection, GrayImage, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

/// Reference detections with a smaller decision margin are not counted for recall
/// (issue 2: AprilTag 3's tag16h5 false positives have margins below 10).
const MIN_COUNTED_MARGIN: f64 = 20.0;
/// Required share of counted reference detections found (issue 2).
const MIN_RECALL: f64 = 0.99;
/// A found tag has every corner within this distance of the reference's (px, issue 2).
const CORNER_MATCH_PX: f64 = 1.0;
/// Median over all corners of found tags must stay under this (px, issue 2).
const MAX_MEDIAN_CORNER_PX: f64 = 0.3;
/// With the corner fit, median corner error on exact truth at most this fraction of
/// AprilTag 3's on the same frames (issue 23).
const MAX_MEDIAN_RATIO: f64 = 0.7;
/// With the corner fit, 95th percentile at most this fraction of AprilTag 3's (issue 23).
const MAX_P95_RATIO: f64 = 0.8;
/// Centre distance (px) within which a detection is associated with a reference tag
/// (the value `compare_detections.py` uses).
const ASSOCIATION_PX: f64 = 3.0;

#[derive(Debug, Clone)]
struct Tag {
    family: String,
    id: u32,
    hamming: u32,
    margin: f64,
    center: [f64; 2],
    corners: [[f64; 2]; 4],
}

fn xy(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn tag_of(v: &Value) -> Tag {
    let c = v["corners"].as_array().unwrap();
    Tag {
        family: v["family"].as_str().unwrap().to_string(),
        id: v["id"].as_u64().unwrap() as u32,
        hamming: v["hamming"].as_u64().unwrap_or(0) as u32,
        // ground truth lines have no margin: always counted
        margin: v["decision_margin"].as_f64().unwrap_or(f64::INFINITY),
        center: xy(&v["center"]),
        corners: [xy(&c[0]), xy(&c[1]), xy(&c[2]), xy(&c[3])],
    }
}

fn from_detection(d: &Detection) -> Tag {
    Tag {
        family: d.family.name().to_string(),
        id: d.id,
        hamming: d.hamming,
        margin: f64::from(d.decision_margin),
        center: [d.center.x, d.center.y],
        corners: d.corners.map(|p| [p.x, p.y]),
    }
}

fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Reference tags per file (`type` detection or ground_truth).
fn read_truth(path: &Path) -> HashMap<String, Vec<Tag>> {
    let mut m: HashMap<String, Vec<Tag>> = HashMap::new();
    for v in read_jsonl(path) {
        if v["type"] == "detection" || v["type"] == "ground_truth" {
            m.entry(v["file"].as_str().unwrap().to_string())
                .or_default()
                .push(tag_of(&v));
        }
    }
    m
}

fn load_png(path: &Path) -> GrayImage {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_luma8();
    let (w, h) = img.dimensions();
    GrayImage::from_vec(w as usize, h as usize, img.into_raw()).unwrap()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Whether `p` lies inside the quad (convex or not, by ray crossing).
fn inside(p: [f64; 2], quad: &[[f64; 2]; 4]) -> bool {
    let mut inside = false;
    for i in 0..4 {
        let (a, b) = (quad[i], quad[(i + 1) % 4]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

#[derive(Default)]
struct Score {
    counted: usize,
    found: usize,
    corner_errors: Vec<f64>,
    misses: Vec<String>,
    wrong: Vec<String>,
    extras: Vec<String>,
}

impl Score {
    fn add(&mut self, file: &str, truth: &[Tag], found: &[Tag]) {
        for r in truth.iter().filter(|r| r.margin >= MIN_COUNTED_MARGIN) {
            self.counted += 1;
            let best = found
                .iter()
                .filter(|c| {
                    c.family == r.family
                        && c.id == r.id
                        && dist(c.center, r.center) <= ASSOCIATION_PX
                })
                .map(|c| {
                    (
                        c,
                        (0..4)
                            .map(|k| dist(c.corners[k], r.corners[k]))
                            .fold(0.0, f64::max),
                    )
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((c, worst)) if worst <= CORNER_MATCH_PX => {
                    self.found += 1;
                    self.corner_errors
                        .extend((0..4).map(|k| dist(c.corners[k], r.corners[k])));
                }
                Some((_, worst)) => self.misses.push(format!(
                    "{file} {} {}: corners off by up to {worst:.2} px (margin {:.1})",
                    r.family, r.id, r.margin
                )),
                None => self.misses.push(format!(
                    "{file} {} {}: not found (margin {:.1})",
                    r.family, r.id, r.margin
                )),
            }
        }
        for c in found {
            let place = truth
                .iter()
                .find(|r| r.margin >= MIN_COUNTED_MARGIN && inside(c.center, &r.corners));
            if let Some(r) = place {
                if r.family != c.family || r.id != c.id {
                    self.wrong.push(format!(
                        "{file}: {} {} (margin {:.1}) inside reference {} {}",
                        c.family, c.id, c.margin, r.family, r.id
                    ));
                }
            }
            let known = truth.iter().any(|r| {
                r.family == c.family && r.id == c.id && dist(c.center, r.center) <= ASSOCIATION_PX
            });
            if !known {
                self.extras.push(format!(
                    "{file}: {} {} hamming {} margin {:.1} at ({:.1}, {:.1})",
                    c.family, c.id, c.hamming, c.margin, c.center[0], c.center[1]
                ));
            }
        }
    }

    /// Median and 95th percentile of the corner errors.
    fn median_p95(&self) -> (f64, f64) {
        let mut e = self.corner_errors.clone();
        e.sort_by(f64::total_cmp);
        if e.is_empty() {
            return (0.0, 0.0);
        }
        (e[e.len() / 2], e[(e.len() * 95 / 100).min(e.len() - 1)])
    }

    fn report_and_check(&self, label: &str) {
        let mut e = self.corner_errors.clone();
        e.sort_by(f64::total_cmp);
        let median = if e.is_empty() { 0.0 } else { e[e.len() / 2] };
        let p95 = if e.is_empty() {
            0.0
        } else {
            e[(e.len() * 95 / 100).min(e.len() - 1)]
        };
        let recall = if self.counted == 0 {
            1.0
        } else {
            self.found as f64 / self.counted as f64
        };
        println!(
            "{label}: counted {} found {} recall {:.4}; corner error median {median:.3} p95 {p95:.3} max {:.3} px; wrong ids {}; extras {}",
            self.counted,
            self.found,
            recall,
            e.last().copied().unwrap_or(0.0),
            self.wrong.len(),
            self.extras.len()
        );
        for m in &self.misses {
            println!("  miss: {m}");
        }
        for x in &self.extras {
            println!("  extra: {x}");
        }
        for w in &self.wrong {
            println!("  WRONG: {w}");
        }
        assert!(self.counted > 0, "{label}: nothing counted");
        assert!(
            recall >= MIN_RECALL,
            "{label}: recall {recall:.4} < {MIN_RECALL}"
        );
        assert!(
            median < MAX_MEDIAN_CORNER_PX,
            "{label}: median corner error {median:.3} px"
        );
        assert!(
            self.wrong.is_empty(),
            "{label}: {} wrong ids",
            self.wrong.len()
        );
    }
}

struct Runner {
    detectors: HashMap<(TagFamilyKind, u32, bool), Detector>,
}

impl Runner {
    fn new() -> Self {
        Self {
            detectors: HashMap::new(),
        }
    }

    /// The reference's settings: library defaults, one family, the given decimation; with
    /// `refine_corners`, tagnav's photometric corner fit after decoding (not in AprilTag 3).
    fn detect(
        &mut self,
        family: TagFamilyKind,
        decimate: f32,
        refine_corners: bool,
        image: &GrayImage,
    ) -> Vec<Tag> {
        let det = self
            .detectors
            .entry((family, decimate.to_bits(), refine_corners))
            .or_insert_with(|| {
                Detector::new(DetectorConfig {
                    families: vec![family],
                    decimate,
                    refine_corners,
                    ..DetectorConfig::default()
                })
                .unwrap()
            });
        det.detect(image)
            .unwrap()
            .iter()
            .map(from_detection)
            .collect()
    }
}

fn shared() -> Option<PathBuf> {
    let d = tagnav_testdata::shared_data(env!("CARGO_MANIFEST_DIR"));
    if d.is_none() {
        println!("SKIP parity: shared/data not found (set TAGNAV_SHARED_DATA)");
    }
    d
}

/// Runs one data set at both decimations against its reference files (and `gt.jsonl`
/// where present).
fn check_set(name: &str) {
    let Some(data) = shared() else { return };
    let dir = data.join(name);
    if !dir.join("manifest.jsonl").is_file() {
        println!("SKIP parity {name}: {} missing", dir.display());
        return;
    }
    let manifest = read_jsonl(&dir.join("manifest.jsonl"));
    let images: Vec<(String, TagFamilyKind, GrayImage)> = manifest
        .iter()
        .map(|m| {
            let file = m["file"].as_str().unwrap().to_string();
            let family = m["family"].as_str().unwrap_or("tag36h11").parse().unwrap();
            let img = load_png(&dir.join(&file));
            (file, family, img)
        })
        .collect();
    let mut runner = Runner::new();
    for (decimate, ref_name) in [
        (2.0f32, "reference.jsonl"),
        (1.0, "reference_decimate1.jsonl"),
    ] {
        let reference = read_truth(&dir.join(ref_name));
        let gt = dir.join("gt.jsonl");
        let gt = gt.is_file().then(|| read_truth(&gt));
        let mut vs_ref = Score::default();
        let mut vs_gt = Score::default();
        let mut refined_vs_gt = Score::default();
        let mut reference_vs_gt = Score::default();
        let (mut found_plain, mut found_refined) = (0usize, 0usize);
        for (file, family, img) in &images {
            let found = runner.detect(*family, decimate, false, img);
            let refined = runner.detect(*family, decimate, true, img);
            let truth = reference.get(file).map_or(&[][..], |v| v);
            vs_ref.add(file, truth, &found);
            found_plain += associated(truth, &found);
            found_refined += associated(truth, &refined);
            if let Some(gt) = &gt {
                let exact = gt.get(file).map_or(&[][..], |v| v);
                vs_gt.add(file, exact, &found);
                refined_vs_gt.add(file, exact, &refined);
                reference_vs_gt.add(file, exact, truth);
            }
        }
        let label = format!("{name} decimate {decimate}");
        vs_ref.report_and_check(&format!("{label} vs {ref_name}"));
        // The corner fit changes corners only: every reference tag found without it is
        // found with it (recall unchanged).
        println!(
            "{label}: reference tags found {found_plain}, with the corner fit {found_refined}"
        );
        assert_eq!(
            found_refined, found_plain,
            "{label}: recall changed by the corner fit"
        );
        if gt.is_some() {
            vs_gt.report_and_check(&format!("{label} vs gt.jsonl"));
            refined_vs_gt.report_and_check(&format!("{label} corner fit vs gt.jsonl"));
            reference_vs_gt.report_and_check(&format!("{label} AprilTag 3 vs gt.jsonl"));
            let (m, p) = refined_vs_gt.median_p95();
            let (rm, rp) = reference_vs_gt.median_p95();
            println!(
                "{label}: corner fit / AprilTag 3 on exact truth: median {:.2}x, p95 {:.2}x",
                m / rm,
                p / rp
            );
            assert!(
                m <= MAX_MEDIAN_RATIO * rm,
                "{label}: median {m:.3} vs AprilTag 3 {rm:.3} px"
            );
            assert!(
                p <= MAX_P95_RATIO * rp,
                "{label}: p95 {p:.3} vs AprilTag 3 {rp:.3} px"
            );
        }
    }
}

/// Reference tags (counted ones) with a detection of the same family and id near their
/// centre, whatever its corners.
fn associated(truth: &[Tag], found: &[Tag]) -> usize {
    truth
        .iter()
        .filter(|r| r.margin >= MIN_COUNTED_MARGIN)
        .filter(|r| {
            found.iter().any(|c| {
                c.family == r.family && c.id == r.id && dist(c.center, r.center) <= ASSOCIATION_PX
            })
        })
        .count()
}

#[test]
fn parity_real_tags() {
    check_set("real-tags");
}

#[test]
fn parity_apriltag_test() {
    check_set("apriltag-test");
}

#[test]
fn parity_synthetic() {
    check_set("synthetic");
}

/// No tags in the `no-tags` photos: zero detections for every family with the library
/// defaults at decimate 2, and at decimate 1. Exceptions, measured with the reference in
/// the same way (`apriltag_ref -f F [-x 1] images/*.png`), are the two families whose codes
/// are too short to correct 2 bits safely on natural texture: tag16h5 (reference: 21 false
/// tags at decimate 2, 26 at 1; 5 at max hamming 1 and decimate 1) is checked at max
/// hamming 0, and so is tagCircle21h7 at decimate 1 (reference: 2 at max hamming 2, 1 at
/// max hamming 1). Their default-setting counts are printed.
#[test]
fn no_tags_gives_zero_detections() {
    let Some(data) = shared() else { return };
    let dir = data.join("no-tags");
    if !dir.join("manifest.jsonl").is_file() {
        println!("SKIP no-tags: {} missing", dir.display());
        return;
    }
    let images: Vec<(String, GrayImage)> = read_jsonl(&dir.join("manifest.jsonl"))
        .iter()
        .map(|m| {
            let file = m["file"].as_str().unwrap().to_string();
            let img = load_png(&dir.join(&file));
            (file, img)
        })
        .collect();
    let strict: Vec<TagFamilyKind> = TagFamilyKind::ALL
        .into_iter()
        .filter(|f| *f != TagFamilyKind::Tag16h5)
        .collect();
    let mut failures = Vec::new();
    for decimate in [2.0f32, 1.0] {
        let families: Vec<_> = strict
            .iter()
            .copied()
            .filter(|f| decimate == 2.0 || *f != TagFamilyKind::TagCircle21h7)
            .collect();
        let mut configs = vec![(families, DetectorConfig::default().max_hamming)];
        configs.push((vec![TagFamilyKind::Tag16h5], 0));
        if decimate == 1.0 {
            configs.push((vec![TagFamilyKind::TagCircle21h7], 0));
        }
        for (families, max_hamming) in configs {
            let mut det = Detector::new(DetectorConfig {
                families: families.clone(),
                decimate,
                max_hamming,
                ..DetectorConfig::default()
            })
            .unwrap();
            for (file, img) in &images {
                for d in det.detect(img).unwrap() {
                    failures.push(format!(
                        "{file} decimate {decimate} max_hamming {max_hamming}: {} {} hamming {} margin {:.1}",
                        d.family, d.id, d.hamming, d.decision_margin
                    ));
                }
            }
        }
        // printed only: the weak families at the library defaults
        for family in [TagFamilyKind::Tag16h5, TagFamilyKind::TagCircle21h7] {
            let mut det = Detector::new(DetectorConfig {
                families: vec![family],
                decimate,
                ..DetectorConfig::default()
            })
            .unwrap();
            let n: usize = images
                .iter()
                .map(|(_, img)| det.detect(img).unwrap().len())
                .sum();
            println!("no-tags decimate {decimate}, {family} at max hamming 2 (printed, not asserted): {n} detections");
        }
    }
    for f in &failures {
        println!("  FALSE: {f}");
    }
    assert!(
        failures.is_empty(),
        "{} false detections on no-tags",
        failures.len()
    );
}
