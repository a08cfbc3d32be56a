//! # tagnav-vision: a pure-Rust AprilTag detector
//!
//! The pipeline of AprilTag 2/3 (E. Olson, "AprilTag: A robust and flexible visual fiducial
//! system", ICRA 2011; J. Wang and E. Olson, "AprilTag 2: Efficient and robust fiducial
//! detection", IROS 2016; M. Krogius, A. Haggenmiller and E. Olson, "Flexible Tag Layouts
//! for the AprilTag Fiducial System", IROS 2019), written from the papers, with the output
//! conventions of libapriltag 3.3.0:
//!
//! 1. [`decimate`] / [`blur`]: optional down-sampling and Gaussian blur;
//! 2. [`threshold`]: adaptive black/white/unknown image from 4x4-tile extrema;
//! 3. [`components`]: union-find connected components of black and of white pixels;
//! 4. [`clusters`]: boundary points between every pair of large black/white components;
//! 5. [`quads`]: a quad fitted to each cluster (corner search + line fits);
//! 6. [`refine`]: quad edges re-fitted on the full-resolution image;
//! 7. [`decode`]: homography, bit sampling, sharpening, rotation and Hamming lookup;
//! 8. [`dedupe`]: overlapping detections of one tag reduced to the best.
//!
//! Corners come in the tag's own order (bottom-left, bottom-right, top-right, top-left),
//! with `(0,0)` the top-left corner of the top-left pixel; the homography maps tag
//! coordinates `(-1,-1), (1,-1), (1,1), (-1,1)` (y up) to those corners.

// Index loops read like the equations in the module docs; stage functions take the
// image planes and their sizes explicitly.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod blur;
pub mod clusters;
pub mod components;
pub mod config;
pub mod decimate;
pub mod decode;
pub mod dedupe;
pub mod error;
pub mod homography;
pub mod quads;
pub mod refine;
pub mod threshold;

pub use config::{DetectorConfig, QuadThresholds};
pub use error::VisionError;

use clusters::Clusters;
use components::Components;
use decode::{DecodeScratch, FamilyDecoder};
use nalgebra::{Matrix3, Point2};
use quads::{Quad, QuadParams, QuadScratch};
use tagnav_core::{Detection, GrayImage};
use threshold::ThresholdScratch;

/// Result type of this crate.
pub type Result<T, E = VisionError> = std::result::Result<T, E>;

/// An AprilTag detector. It owns its scratch buffers and reuses them from frame to frame,
/// so steady-state detection allocates only the returned detections.
#[derive(Debug)]
pub struct Detector {
    config: DetectorConfig,
    decoders: Vec<FamilyDecoder>,
    quad_params: QuadParams,
    pool: Option<rayon::ThreadPool>,
    bufs: Buffers,
}

/// Per-frame working memory, kept between calls.
#[derive(Debug, Default)]
struct Buffers {
    small: Vec<u8>,
    blur_tmp: Vec<u8>,
    thresh: Vec<u8>,
    thresh_scratch: ThresholdScratch,
    comps: Components,
    clusters: Clusters,
    quads: Vec<Quad>,
    quad_scratch: QuadScratch,
    decode_scratch: DecodeScratch,
}

impl Detector {
    /// Validates `config` and builds the decode tables of its families.
    pub fn new(config: DetectorConfig) -> Result<Detector> {
        config.validate()?;
        let decoders: Vec<FamilyDecoder> = config
            .families
            .iter()
            .map(|f| FamilyDecoder::new(f.family(), config.max_hamming))
            .collect();
        let min_width = decoders
            .iter()
            .map(|d| d.family.width_at_border)
            .min()
            .unwrap_or(3);
        let min_tag_width = ((min_width as f32 / config.decimate) as u32).max(3) as f64;
        let quad_params = QuadParams {
            min_cluster_pixels: config.quad.min_cluster_pixels,
            max_nmaxima: config.quad.max_nmaxima,
            cos_critical: config.quad.critical_angle_rad.cos(),
            max_line_fit_mse: config.quad.max_line_fit_mse,
            min_tag_width,
            normal_border: decoders.iter().any(|d| !d.family.reversed_border),
            reversed_border: decoders.iter().any(|d| d.family.reversed_border),
        };
        let pool = if config.threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(config.threads)
                    .build()
                    .map_err(|e| VisionError::ThreadPool {
                        threads: config.threads,
                        message: e.to_string(),
                    })?,
            )
        } else {
            None
        };
        Ok(Detector {
            config,
            decoders,
            quad_params,
            pool,
            bufs: Buffers::default(),
        })
    }

    /// The configuration this detector was built with.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// Bytes held by the decode tables of the configured families.
    pub fn decode_table_bytes(&self) -> usize {
        self.decoders.iter().map(|d| d.memory_bytes()).sum()
    }

    /// Detects every tag of the configured families in `image`.
    pub fn detect(&mut self, image: &GrayImage) -> Result<Vec<Detection>> {
        let (w, h) = (image.width(), image.height());
        check_size(w, h, self.config.max_pixels)?;
        let cfg = &self.config;
        let b = &mut self.bufs;
        let pool = self.pool.as_ref();

        // 1-2. Decimate and blur (into the detector's own buffer when either applies).
        let decimating = cfg.decimate > 1.0
            && (decimate::is_three_halves(cfg.decimate) || decimate::step(cfg.decimate) > 1);
        let (dw, dh) = if decimating {
            decimate::decimate(image.data(), w, h, cfg.decimate, &mut b.small)
        } else {
            if cfg.sigma != 0.0 {
                b.small.clear();
                b.small.extend_from_slice(image.data());
            }
            (w, h)
        };
        if cfg.sigma != 0.0 {
            blur::blur(&mut b.small, dw, dh, cfg.sigma, &mut b.blur_tmp);
        }
        let small: &[u8] = if decimating || cfg.sigma != 0.0 {
            &b.small
        } else {
            image.data()
        };

        // 3. Threshold.
        threshold::threshold(
            small,
            dw,
            dh,
            cfg.quad.min_white_black_diff,
            cfg.quad.deglitch,
            pool,
            &mut b.thresh_scratch,
            &mut b.thresh,
        );
        // 4. Connected components.
        b.comps.build(&b.thresh, dw, dh);
        // 5. Gradient clusters.
        b.clusters.build(&b.thresh, dw, dh, &mut b.comps);
        // 6. Quads.
        let max_points = 2 * (2 * dw + 2 * dh);
        let qp = self.quad_params;
        let usable = |c: &Vec<clusters::Point>| {
            c.len() >= qp.min_cluster_pixels.max(quads::MIN_POINTS) && c.len() <= max_points
        };
        b.quads.clear();
        match pool {
            Some(pool) => {
                use rayon::prelude::*;
                let clusters = b.clusters.as_mut_slice();
                let found: Vec<Quad> = pool.install(|| {
                    clusters
                        .par_iter_mut()
                        .with_min_len(8)
                        .filter(|c| usable(c))
                        .map_init(QuadScratch::default, |s, c| {
                            quads::fit_quad(c, small, dw, dh, &qp, s)
                        })
                        .flatten()
                        .collect()
                });
                b.quads.extend(found);
            }
            None => {
                for c in b.clusters.as_mut_slice() {
                    if usable(c) {
                        if let Some(q) = quads::fit_quad(c, small, dw, dh, &qp, &mut b.quad_scratch)
                        {
                            b.quads.push(q);
                        }
                    }
                }
            }
        }
        // 7. Back to full resolution, refine edges, decode.
        let full = image.data();
        let decoders = &self.decoders;
        let one = |q: &Quad, s: &mut DecodeScratch, out: &mut Vec<Detection>| {
            let mut p = q.p;
            if decimating {
                for c in &mut p {
                    c[0] = decimate::to_full_resolution(c[0], cfg.decimate);
                    c[1] = decimate::to_full_resolution(c[1], cfg.decimate);
                }
            }
            if cfg.refine_edges {
                refine::refine_edges(&mut p, q.reversed_border, full, w, h, cfg.decimate as f64);
            }
            for d in decoders {
                if d.family.reversed_border != q.reversed_border {
                    continue;
                }
                if let Some(dec) = d.decode(&p, full, w, h, cfg.sharpening, s) {
                    if let Some(det) = to_detection(d.family.kind, &dec) {
                        out.push(det);
                    }
                }
            }
        };
        let mut detections = Vec::new();
        match pool {
            Some(pool) => {
                use rayon::prelude::*;
                let quads = &b.quads;
                detections = pool.install(|| {
                    quads
                        .par_iter()
                        .with_min_len(4)
                        .map_init(DecodeScratch::default, |s, q| {
                            let mut v = Vec::new();
                            one(q, s, &mut v);
                            v
                        })
                        .flatten()
                        .collect()
                });
            }
            None => {
                for q in &b.quads {
                    one(q, &mut b.decode_scratch, &mut detections);
                }
            }
        }
        // 8. Duplicates.
        dedupe::dedupe(&mut detections);
        Ok(detections)
    }
}

/// Builds the public detection: homography in tag coordinates with y up, corners in the
/// tag's own order bottom-left, bottom-right, top-right, top-left.
fn to_detection(family: tagnav_core::TagFamilyKind, d: &decode::Decoded) -> Option<Detection> {
    let flip = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
    let hm = d.h * flip;
    let s = hm[(2, 2)];
    if !(s.is_finite() && s != 0.0) {
        return None;
    }
    let hm = hm / s;
    let pt = |x: f64, y: f64| {
        let [u, v] = homography::project(&hm, x, y);
        Point2::new(u, v)
    };
    let corners = [pt(-1.0, -1.0), pt(1.0, -1.0), pt(1.0, 1.0), pt(-1.0, 1.0)];
    let center = pt(0.0, 0.0);
    let finite = corners
        .iter()
        .chain([&center])
        .all(|c| c.x.is_finite() && c.y.is_finite());
    finite.then_some(Detection {
        family,
        id: d.id,
        hamming: d.hamming,
        decision_margin: d.decision_margin,
        corners,
        center,
        homography: hm,
    })
}

/// Refuses zero-size images and images past `max_pixels`, before any allocation.
fn check_size(width: usize, height: usize, max_pixels: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(VisionError::ZeroSizeImage { width, height });
    }
    match width.checked_mul(height) {
        Some(n) if n <= max_pixels => Ok(()),
        _ => Err(VisionError::ImageTooLarge {
            width,
            height,
            max_pixels,
        }),
    }
}
