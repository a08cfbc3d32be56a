#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `tagnav_io::load_gray` never panics: random bytes, and valid PNG / JPEG / PGM
//! files truncated, bit-flipped or with forged header dimensions. Every success stays
//! within the pixel limit; every failure names the file.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::path::{Path, PathBuf};
use tagnav_core::GrayImage;
use tagnav_io::{load_gray, save_gray_png};

/// Pixel limit used by the fuzz loads.
const MAX_PIXELS: usize = 1 << 20;
/// Random cases per test.
const CASES: u32 = 200;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-fuzz-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn check(path: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    std::fs::write(path, bytes).unwrap();
    match load_gray(path, MAX_PIXELS) {
        Ok(img) => prop_assert!(img.width() * img.height() <= MAX_PIXELS),
        Err(e) => {
            let name = path.file_name().unwrap().to_str().unwrap();
            prop_assert!(e.to_string().contains(name), "{e}");
        }
    }
    Ok(())
}

fn samples(dir: &Path) -> Vec<Vec<u8>> {
    let img =
        GrayImage::from_vec(40, 30, (0..1200).map(|i| (i * 37 % 256) as u8).collect()).unwrap();
    let png = dir.join("s.png");
    save_gray_png(&img, &png).unwrap();
    let rgb = image::RgbImage::from_fn(20, 10, |x, y| image::Rgb([x as u8 * 10, y as u8 * 20, 77]));
    let jpg = dir.join("s.jpg");
    rgb.save(&jpg).unwrap();
    let rgb_png = dir.join("rgb.png");
    rgb.save(&rgb_png).unwrap();
    let mut pgm = b"P5\n40 30\n255\n".to_vec();
    pgm.extend_from_slice(img.data());
    let mut ppm = b"P6\n4 2\n255\n".to_vec();
    ppm.extend((0..24).map(|i| i as u8 * 9));
    vec![
        std::fs::read(&png).unwrap(),
        std::fs::read(&jpg).unwrap(),
        std::fs::read(&rgb_png).unwrap(),
        pgm,
        ppm,
        b"P2\n3 2\n255\n0 1 2\n3 4 5\n".to_vec(),
    ]
}

#[test]
fn random_bytes_never_panic() {
    let d = scratch("bytes");
    let path = d.join("random.png");
    let mut runner = TestRunner::new(Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&proptest::collection::vec(any::<u8>(), 0..2048), |bytes| {
            check(&path, &bytes)
        })
        .unwrap();
    // random bytes behind each format's magic number
    for magic in [
        &b"\x89PNG\r\n\x1a\n"[..],
        b"\xff\xd8\xff",
        b"P5\n",
        b"P6\n",
        b"P2\n",
    ] {
        runner
            .run(&proptest::collection::vec(any::<u8>(), 0..512), |tail| {
                let mut b = magic.to_vec();
                b.extend(tail);
                check(&path, &b)
            })
            .unwrap();
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn damaged_valid_files_never_panic() {
    let d = scratch("damaged");
    let originals = samples(&d);
    let path = d.join("damaged.img");
    for original in &originals {
        // every original loads
        check(&path, original).unwrap();
        let n = original.len();
        let mut runner = TestRunner::new(Config {
            cases: CASES / 2,
            failure_persistence: None,
            ..Config::default()
        });
        runner
            .run(
                &(0..n, proptest::collection::vec((0..n, any::<u8>()), 0..8)),
                |(cut, flips)| {
                    check(&path, &original[..cut])?;
                    let mut b = original.clone();
                    for (i, v) in flips {
                        b[i] = v;
                    }
                    check(&path, &b)
                },
            )
            .unwrap();
    }
    // forged dimensions: refused from the header, before allocating
    for header in [
        &b"P5\n4000000000 4000000000\n255\n"[..],
        b"P5\n1025 1025\n255\n",
        b"P5\n0 10\n255\n",
    ] {
        std::fs::write(&path, header).unwrap();
        assert!(load_gray(&path, MAX_PIXELS).is_err());
    }
    let mut png = originals[0].clone();
    // IHDR width/height at bytes 16..24: claim 65535 x 65535
    png[16..24].copy_from_slice(&[0, 0, 0xff, 0xff, 0, 0, 0xff, 0xff]);
    std::fs::write(&path, &png).unwrap();
    assert!(load_gray(&path, MAX_PIXELS).is_err());
    std::fs::remove_dir_all(&d).unwrap();
}
