//! Perspective, tag size, blur, noise and lighting.

use super::checks::*;
use super::scene::*;
use super::*;
use tagnav_core::{Rng, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

#[test]
fn perspective_up_to_70_degrees() {
    let mut rng = Rng::new(7);
    let mut det = detector(&[TagFamilyKind::Tag36h11], 2.0);
    let mut moderate = Vec::new();
    let mut all = Vec::new();
    for (k, deg) in [0.0f64, 20.0, 40.0, 50.0, 60.0, 70.0]
        .into_iter()
        .enumerate()
    {
        for axis in 0..3 {
            let t = deg.to_radians();
            let (tx, ty) = match axis {
                0 => (t, 0.0),
                1 => (0.0, t),
                _ => (
                    t * std::f64::consts::FRAC_1_SQRT_2,
                    t * std::f64::consts::FRAC_1_SQRT_2,
                ), // about a diagonal: the tag normal is ~deg off axis
            };
            let roll = rng.range(-3.1, 3.1);
            let id = (k * 3 + axis) as u32;
            let tag = Placed {
                family: TagFamilyKind::Tag36h11,
                id,
                homography: pose_homography(
                    110.0,
                    tx,
                    ty,
                    roll,
                    320.0 + rng.range(-40.0, 40.0),
                    240.0 + rng.range(-30.0, 30.0),
                ),
            };
            let mut c = Canvas::new(W, H, 140.0);
            c.draw_tag(&tag, 20.0, 235.0);
            c.blur(0.6);
            c.noise(&mut rng, 2.0);
            let dets = det.detect(&c.to_image()).unwrap();
            assert_no_wrong_ids(&dets, std::slice::from_ref(&tag), "perspective");
            let errs = match_tag(&dets, &tag)
                .unwrap_or_else(|| panic!("not detected at {deg} deg axis {axis}"));
            let worst = errs.iter().copied().fold(0.0, f64::max);
            println!("tilt {deg:>4} deg axis {axis}: corner errors {errs:.3?}");
            let bound = if deg >= 60.0 {
                CORNER_MAX_STEEP_PX
            } else {
                CORNER_MAX_PX
            };
            assert!(
                worst < bound,
                "tilt {deg} axis {axis}: corner error {worst:.3} px"
            );
            if deg < 60.0 {
                moderate.extend(errs);
            }
            all.extend(errs);
        }
    }
    let m = median(&mut moderate);
    println!(
        "median corner error up to 50 deg {m:.3} px, all {:.3} px",
        median(&mut all)
    );
    assert!(m < CORNER_MEDIAN_PX);
    assert!(median(&mut all) < CORNER_MEDIAN_PX);
}

#[test]
fn small_tags_down_to_12_px() {
    // Border square 12..32 px across (1.5..4 px per cell for tag36h11; 2..5.3 for tag16h5).
    let mut rng = Rng::new(12);
    for (family, decimate, sizes) in [
        (
            TagFamilyKind::Tag36h11,
            1.0f32,
            [12.0, 14.0, 16.0, 20.0, 24.0, 32.0],
        ),
        (
            TagFamilyKind::Tag16h5,
            1.0,
            [12.0, 14.0, 16.0, 20.0, 24.0, 32.0],
        ),
        (
            TagFamilyKind::Tag36h11,
            2.0,
            [20.0, 22.0, 24.0, 28.0, 32.0, 40.0],
        ),
    ] {
        // tag16h5 at max hamming 2 decodes noise between small tags (so does AprilTag 3):
        // at most 1 corrected bit for it.
        let mut det = Detector::new(DetectorConfig {
            families: vec![family],
            decimate,
            max_hamming: if family == TagFamilyKind::Tag16h5 {
                1
            } else {
                2
            },
            ..DetectorConfig::default()
        })
        .unwrap();
        let mut errs_all = Vec::new();
        let mut found = Vec::new();
        for (i, size) in sizes.into_iter().enumerate() {
            let mut c = Canvas::new(W, H, 150.0);
            let mut tags = Vec::new();
            // four copies at mild random poses
            for q in 0..4 {
                let tag = Placed {
                    family,
                    id: (i * 4 + q) as u32 % family.family().ncodes() as u32,
                    homography: pose_homography(
                        size,
                        rng.range(-0.3, 0.3),
                        rng.range(-0.3, 0.3),
                        rng.range(-3.1, 3.1),
                        100.0 + 140.0 * q as f64,
                        240.0,
                    ),
                };
                c.draw_tag(&tag, 25.0, 230.0);
                tags.push(tag);
            }
            c.blur(0.5);
            c.noise(&mut rng, 1.5);
            let img = c.to_image();
            if let Some(dir) = std::env::var_os("TAGNAV_DUMP") {
                let p = std::path::Path::new(&dir)
                    .join(format!("small_{family}_{decimate}_{size}.pgm"));
                let mut b = format!("P5\n{W} {H}\n255\n").into_bytes();
                b.extend_from_slice(img.data());
                std::fs::write(p, b).unwrap();
            }
            let dets = det.detect(&img).unwrap();
            assert_no_wrong_ids(&dets, &tags, "small tags");
            let n = tags
                .iter()
                .filter_map(|t| match_tag(&dets, t))
                .inspect(|e| {
                    println!("  {size} px: corner errors {e:.3?}");
                    let worst = e.iter().copied().fold(0.0, f64::max);
                    let bound = if decimate > 1.0 && size < DEC2_ACCURATE_FROM_PX {
                        TINY_DEC2_CORNER_MAX_PX
                    } else {
                        CORNER_MAX_PX
                    };
                    assert!(
                        worst < bound,
                        "{family} dec {decimate} {size} px: corner error {worst:.3}"
                    );
                    errs_all.extend(e)
                })
                .count();
            found.push((size, n));
        }
        println!("{family} decimate {decimate}: found of 4 per size {found:?}");
        // The smallest size must be found at least once; from the third size on, all of them.
        assert!(
            found[0].1 >= 1,
            "{family} dec {decimate}: no tag of {} px",
            found[0].0
        );
        for &(size, n) in &found[2..] {
            assert_eq!(n, 4, "{family} dec {decimate}: {n}/4 tags of {size} px");
        }
        let worst = errs_all.iter().copied().fold(0.0, f64::max);
        let m = median(&mut errs_all);
        println!("  median corner error {m:.3} px, max {worst:.3}");
        assert!(
            m < CORNER_MEDIAN_PX,
            "{family} dec {decimate}: median {m:.3}"
        );
    }
}

#[test]
fn blur_noise_and_lighting_gradients() {
    let mut rng = Rng::new(3);
    let mut det = detector(
        &[TagFamilyKind::Tag36h11, TagFamilyKind::TagStandard41h12],
        2.0,
    );
    let mut errs_all = Vec::new();
    for (blur, noise, left, right) in [
        (0.0, 0.0, 1.0, 1.0),
        (1.0, 4.0, 1.0, 1.0),
        (1.5, 2.0, 1.0, 1.0),
        (0.8, 8.0, 1.0, 1.0),
        (0.8, 3.0, 0.25, 1.0), // 4:1 illumination ramp across the frame
        (0.8, 3.0, 1.1, 0.35),
        (2.0, 6.0, 0.4, 1.0),
    ] {
        let mut c = Canvas::new(W, H, 128.0);
        let tags = [
            Placed {
                family: TagFamilyKind::Tag36h11,
                id: 42,
                homography: pose_homography(90.0, 0.4, -0.2, 0.3, 170.0, 240.0),
            },
            Placed {
                family: TagFamilyKind::TagStandard41h12,
                id: 1234,
                homography: pose_homography(90.0, -0.3, 0.5, -2.0, 470.0, 240.0),
            },
        ];
        for t in &tags {
            c.draw_tag(t, 20.0, 235.0);
        }
        c.blur(blur);
        c.light_ramp(left, right);
        c.noise(&mut rng, noise);
        let dets = det.detect(&c.to_image()).unwrap();
        assert_no_wrong_ids(&dets, &tags, "blur/noise/light");
        for t in &tags {
            let e = match_tag(&dets, t).unwrap_or_else(|| {
                panic!(
                    "{} {} missed: blur {blur} noise {noise} light {left}..{right}",
                    t.family, t.id
                )
            });
            println!(
                "blur {blur} noise {noise} light {left}..{right}: {} {} corner errors {e:.3?}",
                t.family, t.id
            );
            let worst = e.iter().copied().fold(0.0, f64::max);
            assert!(worst < CORNER_MAX_PX, "corner error {worst:.3}");
            errs_all.extend(e);
        }
    }
    let m = median(&mut errs_all);
    println!("median corner error {m:.3} px");
    assert!(m < CORNER_MEDIAN_PX);
}
