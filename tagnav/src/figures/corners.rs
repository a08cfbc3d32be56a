//! The corner-accuracy benchmark (`tagnav bench --corners`): tagnav's corners, with and
//! without its photometric corner fit (`tagnav_vision::subpixel`), against AprilTag 3's on
//! the same frames with exact truth.
//!
//! Frames: [`tagnav_sim::tag_frames::FrameSet`], 640x480 with six tag36h11 tags each, sizes
//! log-uniform in 15-120 px, viewing angles up to 70 degrees, Gaussian blur 0.5, 0.8 or
//! 1.2 px and noise 1 or 3 grey levels in turn, a lighting ramp; seeded. Each frame is saved
//! as PNG for the reference tool, which runs once over all of them at its defaults (one
//! thread, decimate 2). A truth tag is found by a detection of its id whose corners' mean
//! lies within 3 px of the truth's; each truth corner's error is its distance to the
//! nearest corner of that detection (the tools order corners differently). Reported per
//! size bin and overall: found / placed, median and 95th percentile corner error (px).

use super::FiguresError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tagnav_sim::tag_frames::{FrameSet, PlacedTag};
use tagnav_vision::{Detector, DetectorConfig};

/// Size bins (px) of the report: the small tags of a far wall first.
pub const SIZE_BINS: [(f64, f64); 4] = [(15.0, 25.0), (25.0, 40.0), (40.0, 80.0), (80.0, 121.0)];
/// A detection belongs to a truth tag when their centres are this close (px).
const ASSOCIATION_PX: f64 = 3.0;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct CornerBenchConfig {
    /// Frames (six tags each).
    pub frames: usize,
    /// Seed of the frame set.
    pub seed: u64,
    /// The AprilTag 3 reference tool, if there is one.
    pub reference: Option<PathBuf>,
}

/// Corner errors of one detector in one bin.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CornerStats {
    /// Truth tags placed.
    pub placed: usize,
    /// Truth tags found.
    pub found: usize,
    /// Every corner error of the found tags (px), sorted.
    pub errors: Vec<f64>,
}

impl CornerStats {
    /// Median corner error (px); `None` without found tags.
    pub fn median(&self) -> Option<f64> {
        (!self.errors.is_empty()).then(|| self.errors[self.errors.len() / 2])
    }

    /// 95th percentile corner error (px); `None` without found tags.
    pub fn p95(&self) -> Option<f64> {
        (!self.errors.is_empty())
            .then(|| self.errors[(self.errors.len() * 95 / 100).min(self.errors.len() - 1)])
    }
}

/// The benchmark's result: per detector, per bin (the last entry: all sizes).
#[derive(Debug, Clone, PartialEq)]
pub struct CornerReport {
    /// Detector names, in column order.
    pub detectors: Vec<&'static str>,
    /// `stats[d][b]`: detector `d`, bin `b` (`SIZE_BINS` then all).
    pub stats: Vec<Vec<CornerStats>>,
    /// Frames measured.
    pub frames: usize,
}

/// One detection as the benchmark compares it.
struct Found {
    id: u32,
    corners: [[f64; 2]; 4],
}

/// Runs the benchmark.
pub fn corner_benchmark(
    config: &CornerBenchConfig,
    progress: &mut dyn FnMut(&str),
) -> Result<CornerReport, FiguresError> {
    let set = FrameSet {
        frames: config.frames,
        per_frame: 6,
        sizes_px: (SIZE_BINS[0].0, SIZE_BINS[3].1 - 1.0),
        max_tilt: 70f64.to_radians(),
        blurs_px: vec![0.5, 0.8, 1.2],
        noises: vec![1.0, 3.0],
        seed: config.seed,
    };
    let mut fit = Detector::new(DetectorConfig {
        refine_corners: true,
        ..DetectorConfig::default()
    })?;
    let mut plain = Detector::new(DetectorConfig {
        refine_corners: false,
        ..DetectorConfig::default()
    })?;
    let dir = std::env::temp_dir().join(format!("tagnav-corners-{}", std::process::id()));
    let io = |source| FiguresError::Io {
        path: dir.clone(),
        source,
    };
    std::fs::create_dir_all(&dir).map_err(io)?;
    let mut truth: Vec<Vec<PlacedTag>> = Vec::with_capacity(config.frames);
    let mut ours: [Vec<Vec<Found>>; 2] = [Vec::new(), Vec::new()];
    let mut files = Vec::with_capacity(config.frames);
    for i in 0..config.frames {
        if i % 10 == 0 {
            progress(&format!("corner frames {i}/{}", config.frames));
        }
        let (image, placed, _) = set.frame(i)?;
        for (k, det) in [&mut fit, &mut plain].into_iter().enumerate() {
            let found = det
                .detect(&image)?
                .iter()
                .map(|d| Found {
                    id: d.id,
                    corners: d.corners.map(|c| [c.x, c.y]),
                })
                .collect();
            ours[k].push(found);
        }
        if config.reference.is_some() {
            let p = dir.join(format!("frame_{i:04}.png"));
            tagnav_io::save_gray_png(&image, &p)?;
            files.push(p);
        }
        truth.push(placed);
    }
    let mut detectors = vec!["tagnav (corner fit)", "tagnav (edge refinement only)"];
    let [fit_found, plain_found] = ours;
    let mut all_found = vec![fit_found, plain_found];
    if let Some(tool) = &config.reference {
        progress("AprilTag 3 on the same frames");
        all_found.push(reference_detections(tool, &files)?);
        detectors.push("AprilTag 3");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let stats = all_found.iter().map(|found| score(&truth, found)).collect();
    Ok(CornerReport {
        detectors,
        stats,
        frames: config.frames,
    })
}

/// Scores one detector's detections (per frame) against the truth, per bin and overall.
fn score(truth: &[Vec<PlacedTag>], found: &[Vec<Found>]) -> Vec<CornerStats> {
    let mut bins = vec![CornerStats::default(); SIZE_BINS.len() + 1];
    for (tags, dets) in truth.iter().zip(found) {
        for t in tags {
            let bin = SIZE_BINS
                .iter()
                .position(|(lo, hi)| t.size_px >= *lo && t.size_px < *hi)
                .unwrap_or(SIZE_BINS.len() - 1);
            let centre = mean(&t.corners);
            let hit = dets.iter().find(|d| {
                let c = mean(&d.corners);
                d.id == t.id && (c[0] - centre[0]).hypot(c[1] - centre[1]) <= ASSOCIATION_PX
            });
            for b in [bin, SIZE_BINS.len()] {
                bins[b].placed += 1;
                if let Some(d) = hit {
                    bins[b].found += 1;
                    for c in &t.corners {
                        let e = d
                            .corners
                            .iter()
                            .map(|q| (q[0] - c[0]).hypot(q[1] - c[1]))
                            .fold(f64::INFINITY, f64::min);
                        bins[b].errors.push(e);
                    }
                }
            }
        }
    }
    for b in &mut bins {
        b.errors.sort_by(f64::total_cmp);
    }
    bins
}

fn mean(c: &[[f64; 2]; 4]) -> [f64; 2] {
    [
        c.iter().map(|p| p[0]).sum::<f64>() / 4.0,
        c.iter().map(|p| p[1]).sum::<f64>() / 4.0,
    ]
}

/// AprilTag 3's detections of `files` (its defaults), per file in order.
fn reference_detections(tool: &Path, files: &[PathBuf]) -> Result<Vec<Vec<Found>>, FiguresError> {
    let mut args: Vec<std::ffi::OsString> = vec!["-t".into(), "1".into()];
    args.extend(files.iter().map(|f| f.as_os_str().to_owned()));
    let stdout = super::reference::run(tool, args)?;
    let bad = |message: String| super::reference::bad_output(tool, message);
    let index: HashMap<String, usize> = files
        .iter()
        .enumerate()
        .map(|(i, f)| (f.display().to_string(), i))
        .collect();
    let mut per_file: Vec<Vec<Found>> = files.iter().map(|_| Vec::new()).collect();
    for line in stdout.lines() {
        let v: serde_json::Value = serde_json::from_str(line)
            .map_err(|e| bad(format!("not a JSON line ({e}): {line}")))?;
        if v["type"] != "detection" {
            continue;
        }
        let file = v["file"].as_str().unwrap_or_default();
        let Some(&i) = index.get(file) else {
            return Err(bad(format!("detection of an unknown file: {line}")));
        };
        let id = v["id"]
            .as_u64()
            .ok_or_else(|| bad(format!("no id in {line}")))? as u32;
        let mut corners = [[0.0; 2]; 4];
        for (k, c) in corners.iter_mut().enumerate() {
            for (j, x) in c.iter_mut().enumerate() {
                *x = v["corners"][k][j]
                    .as_f64()
                    .ok_or_else(|| bad(format!("corner {k} not a number in {line}")))?;
            }
        }
        per_file[i].push(Found { id, corners });
    }
    Ok(per_file)
}

impl CornerReport {
    /// The report as a Markdown table: one row per size bin and detector.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "Corner error against exact truth, {} frames of 6 tags (640x480, blur 0.5-1.2 px, \
             noise 1-3 grey levels, views up to 70 degrees; `tagnav bench --corners`):\n\n\
             | tag size | detector | found | median px | p95 px | median / AprilTag 3 | p95 / AprilTag 3 |\n\
             |---|---|---|---|---|---|---|\n",
            self.frames
        );
        let reference = self.detectors.iter().position(|d| *d == "AprilTag 3");
        let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
        for b in 0..=SIZE_BINS.len() {
            let label = SIZE_BINS.get(b).map_or("all".to_string(), |(lo, hi)| {
                format!("{lo:.0}-{:.0} px", hi - 1.0)
            });
            for (d, name) in self.detectors.iter().enumerate() {
                let st = &self.stats[d][b];
                let ratio = |f: fn(&CornerStats) -> Option<f64>| match reference {
                    Some(r) if r != d => match (f(st), f(&self.stats[r][b])) {
                        (Some(a), Some(r)) if r > 0.0 => format!("{:.2}x", a / r),
                        _ => "-".to_string(),
                    },
                    _ => "-".to_string(),
                };
                s += &format!(
                    "| {label} | {name} | {}/{} | {} | {} | {} | {} |\n",
                    st.found,
                    st.placed,
                    fmt(st.median()),
                    fmt(st.p95()),
                    ratio(CornerStats::median),
                    ratio(CornerStats::p95),
                );
            }
        }
        s
    }
}
