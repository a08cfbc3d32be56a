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
//! 7. [`decode`]: homography ([`tagnav_core::homography`]), bit sampling, sharpening, rotation and Hamming lookup;
//! 8. [`dedupe`]: overlapping detections of one tag reduced to the best.
//!
//! Corners come in the tag's own order (bottom-left, bottom-right, top-right, top-left),
//! with `(0,0)` the top-left corner of the top-left pixel; the homography maps tag
//! coordinates `(-1,-1), (1,-1), (1,1), (-1,1)` (y up) to those corners.
//!
//! ## Where tagnav departs from libapriltag 3.3.0
//! * Quads below one pixel per cell are not decoded ([`decode::MIN_PIXELS_PER_CELL`]):
//!   the reference reports noise there (its tag16h5/tagCircle21h7 false positives).
//! * Decode lookup uses a pigeonhole chunk index (2.3 MB for tagStandard52h13 at
//!   `max_hamming` 2, built in milliseconds) instead of a table of every word within the
//!   distance (6 GB, 20 s).
//! * A boundary point reached by both diagonals of a 2x2 block is stored once (the quad
//!   fit deduplicates it anyway).
//! * Images whose decimated side exceeds [`clusters::MAX_SIDE`] are refused with an error.
//!
//! ## Threads and memory
//! With `threads > 1` a rayon pool owned by the detector runs the threshold rows, the
//! cluster scan (in row bands, merged in order), the quad fits and the refine/decode of
//! each quad in parallel; the result is identical to one thread. Union-find stays
//! sequential. Every buffer lives in the [`Detector`] and is reused: after the first
//! frames a 1280x720 frame at decimate 2 allocates nothing that outlives the call
//! (about 2.5 MB of buffers, measured by `tests/memory.rs`).

// Index loops read like the equations in the module docs; stage functions take the
// image planes and their sizes explicitly.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]
#![warn(missing_docs)]

pub mod blur;
pub mod clusters;
pub mod components;
pub mod config;
pub mod decimate;
pub mod decode;
pub mod dedupe;
pub mod error;
pub mod quads;
pub mod refine;
pub mod subpixel;
pub mod threshold;

pub use config::{DetectorConfig, QuadThresholds};
pub use error::VisionError;

use clusters::Clusters;
use components::Components;
use decode::{DecodeScratch, FamilyDecoder};
use nalgebra::{Matrix3, Point2};
use quads::{Quad, QuadParams, QuadScratch};
use tagnav_core::homography;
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
            fast_path: true,
        };
        let pool = if config.threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(config.threads)
                    .build()
                    .map_err(|e| VisionError::ThreadPool {
                        threads: config.threads,
                        source: std::sync::Arc::new(e),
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

    /// Whether the quad fit runs its x86-64-v3 build where the CPU has it
    /// ([`tagnav_core::simd`]; on by default, and `TAGNAV_NO_SIMD` turns it off for the
    /// whole process). Either way the detections are the same, bit for bit.
    pub fn set_fast_path(&mut self, on: bool) {
        self.quad_params.fast_path = on;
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

        if dw == 0 || dh == 0 {
            // Smaller than one decimation block: nothing to find.
            return Ok(Vec::new());
        }
        if dw > clusters::MAX_SIDE || dh > clusters::MAX_SIDE {
            return Err(VisionError::DecimatedTooLarge {
                width: dw,
                height: dh,
                max_side: clusters::MAX_SIDE,
            });
        }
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
        b.comps.build(&b.thresh, dw, dh, pool);
        // 5. Gradient clusters.
        b.clusters.build(&b.thresh, dw, dh, &mut b.comps, pool);
        // 6. Quads.
        let qp = self.quad_params;
        find_quads(
            &mut b.clusters,
            small,
            dw,
            dh,
            &qp,
            pool,
            &mut b.quads,
            &mut b.quad_scratch,
        );
        // 7. Back to full resolution, refine edges, decode.
        let mut detections = decode_quads(
            &b.quads,
            image,
            cfg,
            &self.decoders,
            qp.fast_path,
            decimating,
            pool,
            &mut b.decode_scratch,
        );
        // 8. Duplicates.
        dedupe::dedupe(&mut detections);
        Ok(detections)
    }
}

/// Step 6: a quad fitted to every usable cluster (in parallel on `pool`), into `quads`.
fn find_quads(
    clusters: &mut Clusters,
    small: &[u8],
    dw: usize,
    dh: usize,
    qp: &QuadParams,
    pool: Option<&rayon::ThreadPool>,
    out: &mut Vec<Quad>,
    scratch: &mut QuadScratch,
) {
    let max_points = 2 * (2 * dw + 2 * dh);
    let usable = |c: &Vec<clusters::Point>| {
        c.len() >= qp.min_cluster_pixels.max(quads::MIN_POINTS) && c.len() <= max_points
    };
    out.clear();
    match pool {
        Some(pool) => {
            use rayon::prelude::*;
            let clusters = clusters.as_mut_slice();
            let found: Vec<Quad> = pool.install(|| {
                clusters
                    .par_iter()
                    .with_min_len(8)
                    .filter(|c| usable(c))
                    .map_init(QuadScratch::default, |s, c| {
                        quads::fit_quad(c, small, dw, dh, qp, s)
                    })
                    .flatten()
                    .collect()
            });
            out.extend(found);
        }
        None => {
            for c in clusters.as_mut_slice() {
                if usable(c) {
                    if let Some(q) = quads::fit_quad(c, small, dw, dh, qp, scratch) {
                        out.push(q);
                    }
                }
            }
        }
    }
}

/// Step 7: every quad back at full resolution, its edges refined, decoded against each
/// family of its border polarity (in parallel on `pool`).
fn decode_quads(
    quads: &[Quad],
    image: &GrayImage,
    cfg: &DetectorConfig,
    decoders: &[FamilyDecoder],
    fast_path: bool,
    decimating: bool,
    pool: Option<&rayon::ThreadPool>,
    scratch: &mut DecodeScratch,
) -> Vec<Detection> {
    let (w, h) = (image.width(), image.height());
    let full = image.data();
    let one = |q: &Quad, s: &mut DecodeScratch, out: &mut Vec<Detection>| {
        let mut p = q.p;
        if decimating {
            for c in &mut p {
                c[0] = decimate::to_full_resolution(c[0], cfg.decimate);
                c[1] = decimate::to_full_resolution(c[1], cfg.decimate);
            }
        }
        if cfg.refine_edges {
            refine::refine_edges(
                &mut p,
                q.reversed_border,
                full,
                w,
                h,
                cfg.decimate as f64,
                fast_path,
            );
        }
        for d in decoders {
            if d.family.reversed_border != q.reversed_border {
                continue;
            }
            if let Some(mut dec) = d.decode(&p, full, w, h, cfg.sharpening, s) {
                let mut refined = None;
                if cfg.refine_corners {
                    let fit = subpixel::refine_corners(
                        &p,
                        full,
                        w,
                        h,
                        d.family.width_at_border,
                        q.reversed_border,
                        fast_path,
                    );
                    if let Some((fit, hq)) =
                        fit.and_then(|r| homography::from_unit_square(&r.corners).map(|hq| (r, hq)))
                    {
                        dec.h = hq * dec.rotation;
                        refined = Some(fit);
                    }
                }
                if let Some(det) = to_detection(d.family.kind, &dec, refined.as_ref()) {
                    out.push(det);
                }
            }
        }
    };
    let mut detections = Vec::new();
    match pool {
        Some(pool) => {
            use rayon::prelude::*;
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
            for q in quads {
                one(q, scratch, &mut detections);
            }
        }
    }
    detections
}

/// Builds the public detection: homography in tag coordinates with y up, corners in the
/// tag's own order bottom-left, bottom-right, top-right, top-left.
///
/// With the corner fit's result `refined`, each corner takes the covariance of the fitted
/// corner it is (the same point, in the tag's order instead of the quad's).
fn to_detection(
    family: tagnav_core::TagFamilyKind,
    d: &decode::Decoded,
    refined: Option<&subpixel::RefinedCorners>,
) -> Option<Detection> {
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
    // The refined corner of each tag corner (the tag's order is the quad's, turned and
    // perhaps reversed).
    let quad: Option<[usize; 4]> = refined.map(|r| corners.map(|c| nearest_refined(r, &c)));
    finite.then_some(Detection {
        family,
        id: d.id,
        hamming: d.hamming,
        decision_margin: d.decision_margin,
        corners,
        center,
        homography: hm,
        corner_covariance: refined.zip(quad).map(|(r, quad)| {
            quad.map(|k| {
                let m = r.covariance[k];
                nalgebra::Matrix2::new(m[0][0], m[0][1], m[1][0], m[1][1])
            })
        }),
        corner_cross_covariance: refined
            .zip(quad)
            .and_then(|(r, quad)| tag_order_cross_covariance(r, &quad)),
    })
}

/// The refined corner nearest to `c`.
fn nearest_refined(r: &subpixel::RefinedCorners, c: &Point2<f64>) -> usize {
    (0..4)
        .min_by(|&a, &b| {
            let da = (r.corners[a][0] - c.x).hypot(r.corners[a][1] - c.y);
            let db = (r.corners[b][0] - c.x).hypot(r.corners[b][1] - c.y);
            da.total_cmp(&db)
        })
        .unwrap_or(0)
}

/// The cross covariances of neighbouring corners in the tag's order, `quad[j]` the refined
/// corner of tag corner `j`; `None` when two tag neighbours are not quad neighbours.
fn tag_order_cross_covariance(
    r: &subpixel::RefinedCorners,
    quad: &[usize; 4],
) -> Option<[nalgebra::Matrix2<f64>; 4]> {
    let mut out = [nalgebra::Matrix2::zeros(); 4];
    for (j, slot) in out.iter_mut().enumerate() {
        let (a, b) = (quad[j], quad[(j + 1) % 4]);
        let m = |k: usize| {
            let c = r.cross_covariance[k];
            nalgebra::Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1])
        };
        // `cross_covariance[k]` is Cov(quad k, quad k+1).
        *slot = if b == (a + 1) % 4 {
            m(a)
        } else if a == (b + 1) % 4 {
            m(b).transpose()
        } else {
            return None;
        };
    }
    Some(out)
}

/// The corner fit ([`subpixel`]) on a tag found without it (`refine_corners: false`): the
/// same detection with the fitted corners, their covariances, and the homography and
/// centre through them, as the detector gives with `refine_corners: true`. So one
/// detection pass can serve both a consumer of AprilTag 3's corners and one of the fitted
/// corners. `None` when no edge of the tag fits (keep the detection as it is), e.g. in an
/// image other than the one it was found in.
pub fn fit_detection_corners(detection: &Detection, image: &GrayImage) -> Option<Detection> {
    let family = detection.family.family();
    let p = detection.corners.map(|c| [c.x, c.y]);
    let fit = subpixel::refine_corners(
        &p,
        image.data(),
        image.width(),
        image.height(),
        family.width_at_border,
        family.reversed_border,
        true,
    )?;
    let hm = homography::from_unit_square(&fit.corners)?;
    let [cx, cy] = homography::project(&hm, 0.0, 0.0);
    let center = Point2::new(cx, cy);
    (center.x.is_finite() && center.y.is_finite()).then(|| Detection {
        corners: fit.corners.map(|c| Point2::new(c[0], c[1])),
        center,
        homography: hm,
        corner_covariance: Some(
            fit.covariance
                .map(|m| nalgebra::Matrix2::new(m[0][0], m[0][1], m[1][0], m[1][1])),
        ),
        corner_cross_covariance: tag_order_cross_covariance(&fit, &[0, 1, 2, 3]),
        ..detection.clone()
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use tagnav_core::TagFamilyKind;

    /// Renders tag `id` with `cell` px per cell, centred at `(cx, cy)`, turned by `theta`
    /// (counter-clockwise on screen), on a `w` x `h` grey background, 4x4 supersampled.
    /// Returns the image and the true border-square corners in detection order.
    fn render(
        kind: TagFamilyKind,
        id: u32,
        cell: f64,
        (cx, cy): (f64, f64),
        theta: f64,
        (w, h): (usize, usize),
    ) -> (GrayImage, [[f64; 2]; 4]) {
        let fam = kind.family();
        let bmp = fam.render(id).unwrap();
        let tw = fam.total_width as f64;
        let (c, s) = (theta.cos(), theta.sin());
        // Screen y points down: a counter-clockwise turn on screen is (x, y) -> (x c + y s, -x s + y c).
        let to_img = |u: f64, v: f64| {
            let (x, y) = ((u - tw / 2.0) * cell, (v - tw / 2.0) * cell);
            [cx + x * c + y * s, cy - x * s + y * c]
        };
        let mut img = GrayImage::filled(w, h, 170).unwrap();
        for py in 0..h {
            for px in 0..w {
                let mut acc = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let x = px as f64 + (sx as f64 + 0.5) / 4.0 - cx;
                        let y = py as f64 + (sy as f64 + 0.5) / 4.0 - cy;
                        // Inverse turn, back to cell units.
                        let u = (x * c - y * s) / cell + tw / 2.0;
                        let v = (x * s + y * c) / cell + tw / 2.0;
                        acc += if u >= 0.0 && v >= 0.0 && u < tw && v < tw {
                            if bmp.is_white(u as usize, v as usize) {
                                230.0
                            } else {
                                25.0
                            }
                        } else {
                            170.0
                        };
                    }
                }
                img.set(px, py, (acc / 16.0) as u8);
            }
        }
        let o = fam.border_offset() as f64;
        let e = o + fam.width_at_border as f64;
        (
            img,
            [to_img(o, e), to_img(e, e), to_img(e, o), to_img(o, o)],
        )
    }

    #[test]
    fn the_corner_fit_after_detection_gives_what_the_detector_gives_with_it() {
        let (img, truth) = render(
            TagFamilyKind::Tag36h11,
            5,
            6.0,
            (81.3, 72.4),
            0.4,
            (170, 150),
        );
        let config = |refine_corners| DetectorConfig {
            families: vec![TagFamilyKind::Tag36h11],
            refine_corners,
            ..DetectorConfig::default()
        };
        let plain = Detector::new(config(false)).unwrap().detect(&img).unwrap();
        let with = Detector::new(config(true)).unwrap().detect(&img).unwrap();
        assert_eq!((plain.len(), with.len()), (1, 1));
        assert!(plain[0].corner_covariance.is_none());
        let after = fit_detection_corners(&plain[0], &img).unwrap();
        let cov = after.corner_covariance.unwrap();
        let error = |d: &Detection| -> f64 {
            (0..4)
                .map(|k| (d.corners[k].x - truth[k][0]).hypot(d.corners[k].y - truth[k][1]))
                .sum::<f64>()
        };
        for k in 0..4 {
            assert!(
                (after.corners[k] - with[0].corners[k]).norm() < 1e-9,
                "corner {k}"
            );
            assert!((cov[k] - with[0].corner_covariance.unwrap()[k]).norm() < 1e-12);
        }
        assert!((after.homography - with[0].homography).norm() < 1e-9);
        assert!(
            error(&after) < error(&plain[0]),
            "the fit moves the corners to the truth"
        );
        // On an image without the tag nothing fits: the detection is kept as it was.
        let blank = GrayImage::filled(170, 150, 170).unwrap();
        assert!(fit_detection_corners(&plain[0], &blank).is_none());
    }

    fn check(kind: TagFamilyKind, id: u32, theta_deg: f64, decimate: f32) {
        let (img, truth) = render(
            kind,
            id,
            9.0,
            (80.3, 70.6),
            theta_deg.to_radians(),
            (170, 150),
        );
        let mut det = Detector::new(DetectorConfig {
            families: vec![kind],
            decimate,
            ..DetectorConfig::default()
        })
        .unwrap();
        let dets = det.detect(&img).unwrap();
        assert_eq!(dets.len(), 1, "{kind} {theta_deg}: {dets:?}");
        let d = &dets[0];
        assert_eq!((d.id, d.hamming), (id, 0));
        assert!(d.decision_margin > 50.0);
        for k in 0..4 {
            let err = ((d.corners[k].x - truth[k][0]).powi(2)
                + (d.corners[k].y - truth[k][1]).powi(2))
            .sqrt();
            assert!(
                err < 0.35,
                "{kind} {theta_deg} corner {k}: {:?} vs {:?}",
                d.corners[k],
                truth[k]
            );
        }
        // The homography maps tag (-1,-1) (y up) to the first corner and 0 to the centre.
        let p = homography::project(&d.homography, -1.0, -1.0);
        assert!((p[0] - d.corners[0].x).abs() < 1e-6 && (p[1] - d.corners[0].y).abs() < 1e-6);
        assert!((d.center.x - 80.3).abs() < 0.3 && (d.center.y - 70.6).abs() < 0.3);
    }

    #[test]
    fn decodes_rendered_tags_at_any_rotation() {
        for theta in [0.0, 90.0, 180.0, 270.0, 33.0, -118.0] {
            check(TagFamilyKind::Tag36h11, 7, theta, 2.0);
        }
        check(TagFamilyKind::Tag36h11, 300, 12.0, 1.0);
        check(TagFamilyKind::TagStandard41h12, 123, 20.0, 2.0);
        check(TagFamilyKind::Tag16h5, 3, -70.0, 1.0);
        check(TagFamilyKind::Tag25h9, 30, 200.0, 2.0);
        check(TagFamilyKind::Tag36h10, 2000, 5.0, 2.0);
        check(TagFamilyKind::TagCircle21h7, 37, -20.0, 1.0);
        check(TagFamilyKind::TagStandard52h13, 48000, 95.0, 1.0);
    }

    #[test]
    fn corrects_flipped_bits_and_reports_them() {
        let kind = TagFamilyKind::Tag36h11;
        let (mut img, _) = render(kind, 5, 9.0, (80.3, 70.6), 0.0, (170, 150));
        // Paint one payload cell the other colour: a one-bit error.
        let fam = kind.family();
        let (bx, by) = fam.bit_cell(0).unwrap();
        let bmp = fam.render(5).unwrap();
        let v = if bmp.is_white(bx, by) { 25 } else { 230 };
        let x0 = 80.3 - 45.0 + bx as f64 * 9.0;
        let y0 = 70.6 - 45.0 + by as f64 * 9.0;
        for y in (y0 as usize + 1)..(y0 as usize + 9) {
            for x in (x0 as usize + 1)..(x0 as usize + 9) {
                img.set(x, y, v);
            }
        }
        let mut det = Detector::new(DetectorConfig::default()).unwrap();
        let dets = det.detect(&img).unwrap();
        assert_eq!(dets.len(), 1);
        assert_eq!((dets[0].id, dets[0].hamming), (5, 1));
        let mut strict = Detector::new(DetectorConfig {
            max_hamming: 0,
            ..DetectorConfig::default()
        })
        .unwrap();
        assert!(strict.detect(&img).unwrap().is_empty());
    }

    #[test]
    fn refuses_images_past_the_limit_and_handles_tiny_ones() {
        let mut det = Detector::new(DetectorConfig {
            max_pixels: 100,
            ..DetectorConfig::default()
        })
        .unwrap();
        let img = GrayImage::filled(20, 10, 0).unwrap();
        assert!(matches!(
            det.detect(&img),
            Err(VisionError::ImageTooLarge {
                width: 20,
                height: 10,
                max_pixels: 100
            })
        ));
        for (w, h) in [(1, 1), (1, 9), (9, 1), (3, 3), (7, 5)] {
            let img = GrayImage::filled(w, h, 9).unwrap();
            assert!(det.detect(&img).unwrap().is_empty());
        }
    }

    #[test]
    fn flat_and_textured_images_give_nothing_and_threads_agree() {
        let mut rng = tagnav_core::Rng::new(3);
        let (w, h) = (160, 120);
        let data: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let stripes = if (x / 7 + y / 11) % 2 == 0 {
                    60.0
                } else {
                    190.0
                };
                (stripes + rng.gaussian(0.0, 20.0)).clamp(0.0, 255.0) as u8
            })
            .collect();
        let img = GrayImage::from_vec(w, h, data).unwrap();
        let mut one = Detector::new(DetectorConfig::default()).unwrap();
        assert!(one.detect(&img).unwrap().is_empty());
        let (tag, _) = render(
            TagFamilyKind::Tag36h11,
            11,
            9.0,
            (80.3, 70.6),
            0.4,
            (170, 150),
        );
        let mut two = Detector::new(DetectorConfig {
            threads: 2,
            ..DetectorConfig::default()
        })
        .unwrap();
        assert_eq!(one.detect(&tag).unwrap(), two.detect(&tag).unwrap());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn detect_never_panics(
            w in 1usize..90,
            h in 1usize..90,
            seed in any::<u64>(),
            blocky in any::<bool>(),
            decimate in prop::sample::select(vec![1.0f32, 1.5, 2.0, 3.0]),
            sigma in prop::sample::select(vec![0.0f32, 0.8, -0.8]),
        ) {
            let mut rng = tagnav_core::Rng::new(seed);
            let data: Vec<u8> = if blocky {
                let cells: Vec<u8> = (0..64).map(|_| if rng.chance(0.5) { 20 } else { 235 }).collect();
                (0..w * h).map(|i| cells[((i % w) / 6 % 8) + 8 * ((i / w) / 6 % 8)]).collect()
            } else {
                (0..w * h).map(|_| rng.next_u64() as u8).collect()
            };
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let mut det = Detector::new(DetectorConfig {
                families: vec![TagFamilyKind::Tag16h5, TagFamilyKind::TagStandard41h12],
                decimate,
                sigma,
                max_hamming: 3,
                ..DetectorConfig::default()
            }).unwrap();
            let dets = det.detect(&img).unwrap();
            for d in dets {
                prop_assert!(d.corners.iter().all(|c| c.x.is_finite() && c.y.is_finite()));
            }
        }
    }
}
