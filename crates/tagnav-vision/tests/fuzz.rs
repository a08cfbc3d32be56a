#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! No panic on any image: random sizes (down to 1x1), random content (noise, blocks,
//! rectangles, corrupted tag renders), every family and a spread of configurations.
//! Detections that do come out must be finite and carry valid ids.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use tagnav_core::{GrayImage, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig, VisionError};

/// Random cases per configuration (kept small: the suite must stay fast in the dev profile).
const CASES: u32 = 128;

fn configs() -> Vec<DetectorConfig> {
    let all = TagFamilyKind::ALL.to_vec();
    vec![
        DetectorConfig {
            families: all.clone(),
            ..DetectorConfig::default()
        },
        DetectorConfig {
            families: all.clone(),
            decimate: 1.0,
            refine_edges: false,
            max_hamming: 1,
            ..DetectorConfig::default()
        },
        DetectorConfig {
            families: vec![TagFamilyKind::Tag16h5, TagFamilyKind::Tag36h11],
            decimate: 1.5,
            sigma: 0.8,
            threads: 2,
            max_hamming: 3,
            ..DetectorConfig::default()
        },
        DetectorConfig {
            families: vec![TagFamilyKind::Tag25h9],
            decimate: 3.0,
            sigma: -0.5,
            sharpening: 0.0,
            ..DetectorConfig::default()
        },
    ]
}

/// A random image: (width, height, pixels) built by one of several generators.
fn image_strategy() -> impl Strategy<Value = GrayImage> {
    let size = (1usize..96, 1usize..96);
    (size, 0u8..4, any::<u64>()).prop_map(|((w, h), kind, seed)| {
        let mut rng = tagnav_core::Rng::new(seed);
        let mut data = vec![0u8; w * h];
        match kind {
            0 => data.iter_mut().for_each(|p| *p = rng.below(256) as u8),
            1 => {
                // blocks of random size and value
                let b = 1 + rng.below(12) as usize;
                let vals: Vec<u8> = (0..(w / b + 1) * (h / b + 1))
                    .map(|_| if rng.chance(0.5) { 10 } else { 240 })
                    .collect();
                for y in 0..h {
                    for x in 0..w {
                        data[y * w + x] = vals[(y / b) * (w / b + 1) + x / b];
                    }
                }
            }
            2 => {
                // a corrupted tag render, scaled to fill the image
                let fam = TagFamilyKind::ALL[rng.below(7) as usize].family();
                let bm = fam.render(rng.below(fam.ncodes() as u64) as u32).unwrap();
                for y in 0..h {
                    for x in 0..w {
                        let (cx, cy) = (x * bm.size / w, y * bm.size / h);
                        data[y * w + x] = if bm.is_white(cx, cy) { 230 } else { 20 };
                        if rng.chance(0.05) {
                            data[y * w + x] = rng.below(256) as u8;
                        }
                    }
                }
            }
            _ => {
                // flat with a few extreme rectangles
                data.iter_mut().for_each(|p| *p = 128);
                for _ in 0..rng.below(6) {
                    let (x0, y0) = (rng.below(w as u64) as usize, rng.below(h as u64) as usize);
                    let (x1, y1) = (
                        (x0 + 1 + rng.below(40) as usize).min(w),
                        (y0 + 1 + rng.below(40) as usize).min(h),
                    );
                    let v = if rng.chance(0.5) { 0 } else { 255 };
                    for y in y0..y1 {
                        for x in x0..x1 {
                            data[y * w + x] = v;
                        }
                    }
                }
            }
        }
        GrayImage::from_vec(w, h, data).unwrap()
    })
}

#[test]
fn random_images_never_panic() {
    for config in configs() {
        let det = std::cell::RefCell::new(Detector::new(config.clone()).unwrap());
        let mut runner = TestRunner::new(Config {
            cases: CASES,
            failure_persistence: None,
            ..Config::default()
        });
        runner
            .run(&image_strategy(), |img| {
                let dets = det
                    .borrow_mut()
                    .detect(&img)
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                for d in dets {
                    prop_assert!(config.families.contains(&d.family));
                    prop_assert!((d.id as usize) < d.family.family().ncodes());
                    prop_assert!(d.hamming <= config.max_hamming);
                    prop_assert!(d.decision_margin.is_finite());
                    prop_assert!(d.corners.iter().all(|c| c.x.is_finite() && c.y.is_finite()));
                    prop_assert!(d.center.x.is_finite() && d.center.y.is_finite());
                }
                Ok(())
            })
            .unwrap();
    }
}

#[test]
fn degenerate_shapes_and_limits() {
    let mut det = Detector::new(DetectorConfig {
        families: TagFamilyKind::ALL.to_vec(),
        ..DetectorConfig::default()
    })
    .unwrap();
    for (w, h) in [(1, 1), (1, 500), (500, 1), (2, 2), (3, 7), (7, 3)] {
        for v in [0u8, 255, 128] {
            let img = GrayImage::filled(w, h, v).unwrap();
            assert!(det.detect(&img).unwrap().is_empty(), "{w}x{h}");
        }
    }
    // past the configured pixel limit: an error, not a panic or an allocation
    let mut small = Detector::new(DetectorConfig {
        max_pixels: 100,
        ..DetectorConfig::default()
    })
    .unwrap();
    assert!(matches!(
        small.detect(&GrayImage::filled(11, 10, 0).unwrap()),
        Err(VisionError::ImageTooLarge {
            width: 11,
            height: 10,
            max_pixels: 100
        })
    ));
    assert!(small.detect(&GrayImage::filled(10, 10, 0).unwrap()).is_ok());
}
