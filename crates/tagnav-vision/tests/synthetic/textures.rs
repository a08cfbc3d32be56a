//! Tag-free textures must give no detection.

use super::checks::*;
use super::scene::*;
use super::*;
use tagnav_core::{Rng, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

/// Tag-free textures: no detection in any family except tag16h5 (whose 16-bit codes
/// AprilTag 3 itself matches on natural texture at max hamming 2; checked at max hamming 0).
#[test]
fn tag_free_textures_give_zero_detections() {
    let mut rng = Rng::new(2024);
    let strict: Vec<TagFamilyKind> = TagFamilyKind::ALL
        .into_iter()
        .filter(|f| *f != TagFamilyKind::Tag16h5)
        .collect();
    let mut dets_strict = [detector(&strict, 2.0), detector(&strict, 1.0)];
    let mut det_16h5 = Detector::new(DetectorConfig {
        families: vec![TagFamilyKind::Tag16h5],
        max_hamming: 0,
        ..DetectorConfig::default()
    })
    .unwrap();
    let mut textures: Vec<(String, Canvas)> = Vec::new();
    // uniform noise and blurred noise
    for blur in [0.0, 1.0, 3.0] {
        let mut c = Canvas::new(W, H, 0.0);
        for p in &mut c.px {
            *p = rng.range(0.0, 255.0);
        }
        c.blur(blur);
        textures.push((format!("noise blur {blur}"), c));
    }
    // checkerboards, axis-aligned and rotated, various square sizes
    for (sq, angle) in [
        (4.0, 0.0),
        (8.0, 0.3),
        (16.0, 0.0),
        (24.0, 0.7),
        (40.0, 0.2),
        (60.0, 0.0),
    ] {
        let mut c = Canvas::new(W, H, 0.0);
        let (s, co) = (f64::sin(angle), f64::cos(angle));
        for y in 0..H {
            for x in 0..W {
                let (u, v) = (co * x as f64 + s * y as f64, -s * x as f64 + co * y as f64);
                let k = ((u / sq).floor() as i64 + (v / sq).floor() as i64).rem_euclid(2);
                c.px[y * W + x] = if k == 0 { 30.0 } else { 225.0 };
            }
        }
        c.blur(0.7);
        c.noise(&mut rng, 2.0);
        textures.push((format!("checkerboard {sq} px at {angle} rad"), c));
    }
    // stripes and a grid of lines
    for (period, angle) in [(6.0, 0.0), (20.0, 1.0), (33.0, 0.4)] {
        let mut c = Canvas::new(W, H, 0.0);
        for y in 0..H {
            for x in 0..W {
                let u = f64::cos(angle) * x as f64 + f64::sin(angle) * y as f64;
                c.px[y * W + x] = if (u / period).floor() as i64 % 2 == 0 {
                    40.0
                } else {
                    220.0
                };
            }
        }
        c.noise(&mut rng, 2.0);
        textures.push((format!("stripes {period} px at {angle} rad"), c));
    }
    {
        let mut c = Canvas::new(W, H, 220.0);
        for y in 0..H {
            for x in 0..W {
                if x % 32 < 3 || y % 32 < 3 {
                    c.px[y * W + x] = 30.0;
                }
            }
        }
        textures.push(("grid of lines".to_string(), c));
    }
    // text-like blobs: rows of random glyphs made of 3x5 strokes
    for glyph_px in [3.0, 5.0] {
        let mut c = Canvas::new(W, H, 230.0);
        let mut y = 10.0;
        while y + 6.0 * glyph_px < H as f64 {
            let mut x = 10.0;
            while x + 4.0 * glyph_px < W as f64 {
                for gy in 0..5 {
                    for gx in 0..3 {
                        if rng.chance(0.55) {
                            let (x0, y0) = (x + gx as f64 * glyph_px, y + gy as f64 * glyph_px);
                            c.fill_quad(
                                [
                                    [x0, y0],
                                    [x0 + glyph_px, y0],
                                    [x0 + glyph_px, y0 + glyph_px],
                                    [x0, y0 + glyph_px],
                                ],
                                25.0,
                            );
                        }
                    }
                }
                x += 4.0 * glyph_px;
            }
            y += 7.0 * glyph_px;
        }
        c.blur(0.6);
        textures.push((format!("text-like glyphs {glyph_px} px strokes"), c));
    }
    // random black and white rectangles (clutter)
    {
        let mut c = Canvas::new(W, H, 128.0);
        for _ in 0..150 {
            let (x0, y0) = (rng.range(0.0, W as f64), rng.range(0.0, H as f64));
            let (w, h) = (rng.range(5.0, 80.0), rng.range(5.0, 80.0));
            let v = if rng.chance(0.5) { 20.0 } else { 235.0 };
            c.fill_quad([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]], v);
        }
        c.blur(0.8);
        c.noise(&mut rng, 2.0);
        textures.push(("random rectangles".to_string(), c));
    }
    let mut false_dets = Vec::new();
    for (name, c) in &textures {
        let img = c.to_image();
        for (k, det) in dets_strict.iter_mut().enumerate() {
            for d in det.detect(&img).unwrap() {
                false_dets.push(format!(
                    "{name} (decimate {}): {} {} hamming {} margin {:.1}",
                    2 - k,
                    d.family,
                    d.id,
                    d.hamming,
                    d.decision_margin
                ));
            }
        }
        for d in det_16h5.detect(&img).unwrap() {
            false_dets.push(format!(
                "{name} (tag16h5, max hamming 0): id {} margin {:.1}",
                d.id, d.decision_margin
            ));
        }
    }
    for f in &false_dets {
        println!("FALSE: {f}");
    }
    assert!(
        false_dets.is_empty(),
        "{} false detections on {} textures",
        false_dets.len(),
        textures.len()
    );
}
