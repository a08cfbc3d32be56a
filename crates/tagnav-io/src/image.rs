//! Reading and writing grayscale images (PNG, JPEG, PGM/PPM) for the CLI and tools.
//!
//! [`load_gray`] reads the header first and refuses zero-size images and images past a
//! pixel limit **before** the pixel buffer is allocated, so that a forged header cannot
//! exhaust memory. Colour is converted to gray the way the AprilTag reference tool's stb
//! path does (`stbi_load(..., 1)`):
//!
//! ```text
//! y = (77 r + 150 g + 29 b) >> 8          (alpha ignored; gray+alpha keeps the gray)
//! ```
//!
//! 16-bit samples are converted with the same weights on the 16-bit values and then `>> 8`
//! (stb's order). The format is recognised from the file's content, not its name. Note the
//! reference tool reads `.pgm/.ppm` through libapriltag's PNM reader (`(r + 2g + b) / 4`)
//! and `.jpg` through its own baseline decoder (luma channel), so only gray files (every
//! shared data set is an 8-bit gray PNG) give bit-identical input to both tools.
//!
//! [`save_gray_png`] writes through [`crate::write_atomic`], so a crash never leaves a
//! half-written PNG.

use crate::IoError;
use image::{DynamicImage, ImageDecoder, ImageEncoder, ImageFormat, ImageReader, Limits};
use std::io::{self, Cursor, Read};
use std::path::Path;
use tagnav_core::GrayImage;

/// stb_image's luma weights (`stbi__compute_y`): `(77 r + 150 g + 29 b) >> 8`.
pub(crate) const STB_WEIGHTS: [u32; 3] = [77, 150, 29];

/// Bytes the decoder may allocate per allowed pixel (RGBA at 16 bits), plus fixed slack:
/// the decoder's own allocation limit, a second guard behind the explicit dimension check.
const ALLOC_BYTES_PER_PIXEL: u64 = 8;
/// Fixed slack of the decoder's allocation limit (headers, tables, row buffers).
const ALLOC_SLACK_BYTES: u64 = 16 << 20;

/// Reads `path` as an 8-bit grayscale image.
///
/// Errors (each naming the file): unreadable, not an image, truncated/corrupt, zero size,
/// or more than `max_pixels` pixels (checked from the header, before the pixels are
/// decoded or allocated).
pub fn load_gray(path: &Path, max_pixels: usize) -> Result<GrayImage, IoError> {
    let unreadable = |source| IoError::Read {
        file: path.to_path_buf(),
        source,
    };
    let (file, len) = crate::file::open_input(path)?;
    // The compressed file is never larger than its pixels at the decoder's limit.
    let cap = (max_pixels as u64)
        .saturating_mul(ALLOC_BYTES_PER_PIXEL)
        .saturating_add(ALLOC_SLACK_BYTES);
    if len > cap {
        return Err(IoError::FileTooLarge {
            file: path.to_path_buf(),
            limit_bytes: cap,
            raise: "an image's file is never larger than its pixels allow: raise --max-pixels",
        });
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(cap).read_to_end(&mut bytes).map_err(unreadable)?;
    let mut reader = ImageReader::new(Cursor::new(&bytes[..]))
        .with_guessed_format()
        .map_err(unreadable)?;
    let format = match reader.format() {
        Some(f @ (ImageFormat::Png | ImageFormat::Jpeg | ImageFormat::Pnm)) => f,
        _ => {
            return Err(IoError::NotAnImage {
                file: path.to_path_buf(),
            })
        }
    };
    if format == ImageFormat::Jpeg {
        check_jpeg_end(path, &bytes)?;
    }
    let corrupt = |e: image::ImageError| corrupt_error(path, format, e);
    let mut limits = Limits::default();
    limits.max_alloc = Some(
        (max_pixels as u64)
            .saturating_mul(ALLOC_BYTES_PER_PIXEL)
            .saturating_add(ALLOC_SLACK_BYTES),
    );
    // Header first, with no limit, so that the dimension check below gives the precise
    // error; the decoder's allocation limit is set before any pixel is decoded.
    reader.no_limits();
    let mut decoder = reader.into_decoder().map_err(corrupt)?;
    let (w, h) = decoder.dimensions();
    let (width, height) = (u64::from(w), u64::from(h));
    if width == 0 || height == 0 {
        return Err(IoError::ZeroSizeImage {
            file: path.to_path_buf(),
            width,
            height,
        });
    }
    let too_large = || IoError::ImageTooLarge {
        file: path.to_path_buf(),
        width,
        height,
        max_pixels,
    };
    let npix = width.checked_mul(height).ok_or_else(too_large)?;
    if npix > max_pixels as u64 {
        return Err(too_large());
    }
    decoder.set_limits(limits).map_err(corrupt)?;
    let (w, h) = (w as usize, h as usize);
    let data = if decoder.color_type() == image::ColorType::L8 {
        let mut buf = vec![0u8; w * h];
        decoder.read_image(&mut buf).map_err(corrupt)?;
        buf
    } else {
        to_gray_stb(DynamicImage::from_decoder(decoder).map_err(corrupt)?)
    };
    GrayImage::from_vec(w, h, data).map_err(|_| too_large())
}

/// JPEG markers (ITU-T T.81, table B.1): start of scan and end of image.
const JPEG_SOS: [u8; 2] = [0xFF, 0xDA];
/// End of image.
const JPEG_EOI: [u8; 2] = [0xFF, 0xD9];

/// A JPEG must end its last scan with the end-of-image marker: the decoder fills the
/// rows of a truncated file with grey and reports no error. The last start-of-scan marker
/// is found first (entropy-coded data cannot hold `FF DA` or `FF D9`: a data byte `FF` is
/// followed by `00`), so that the end marker of an embedded thumbnail does not count and
/// bytes after the end marker (a camera's trailer) are fine.
fn check_jpeg_end(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    match jpeg_end_problem(bytes) {
        Some(detail) => Err(IoError::TruncatedJpeg {
            file: path.to_path_buf(),
            detail,
        }),
        None => Ok(()),
    }
}

/// Why a JPEG's bytes do not end its last scan with the end-of-image marker, if they do
/// not (see [`check_jpeg_end`]).
pub(crate) fn jpeg_end_problem(bytes: &[u8]) -> Option<String> {
    let Some(last_sos) = bytes.windows(2).rposition(|w| w == JPEG_SOS) else {
        return Some(format!("no start-of-scan marker in {} bytes", bytes.len()));
    };
    let tail = bytes.get(last_sos + 2..).unwrap_or_default();
    (!tail.windows(2).any(|w| w == JPEG_EOI)).then(|| {
        format!(
            "the data ends after {} bytes without the end-of-image marker (FF D9)",
            bytes.len()
        )
    })
}

fn corrupt_error(path: &Path, format: ImageFormat, e: image::ImageError) -> IoError {
    match e {
        image::ImageError::Limits(source) => IoError::DecoderLimit {
            file: path.to_path_buf(),
            source,
        },
        image::ImageError::IoError(source) if source.kind() != io::ErrorKind::UnexpectedEof => {
            IoError::Read {
                file: path.to_path_buf(),
                source,
            }
        }
        source => IoError::CorruptImage {
            file: path.to_path_buf(),
            format: format!("{format:?}").to_uppercase(),
            source,
        },
    }
}

/// Gray conversion of any decoded image, stb's way (see the module docs).
pub(crate) fn to_gray_stb(img: DynamicImage) -> Vec<u8> {
    let y8 = |r: u8, g: u8, b: u8| {
        ((STB_WEIGHTS[0] * u32::from(r)
            + STB_WEIGHTS[1] * u32::from(g)
            + STB_WEIGHTS[2] * u32::from(b))
            >> 8) as u8
    };
    let y16 = |r: u16, g: u16, b: u16| {
        (((STB_WEIGHTS[0] * u32::from(r)
            + STB_WEIGHTS[1] * u32::from(g)
            + STB_WEIGHTS[2] * u32::from(b))
            >> 8)
            >> 8) as u8
    };
    match img {
        DynamicImage::ImageLuma8(i) => i.into_raw(),
        DynamicImage::ImageLumaA8(i) => i.pixels().map(|p| p.0[0]).collect(),
        DynamicImage::ImageRgb8(i) => i.pixels().map(|p| y8(p.0[0], p.0[1], p.0[2])).collect(),
        DynamicImage::ImageRgba8(i) => i.pixels().map(|p| y8(p.0[0], p.0[1], p.0[2])).collect(),
        DynamicImage::ImageLuma16(i) => i.pixels().map(|p| (p.0[0] >> 8) as u8).collect(),
        DynamicImage::ImageLumaA16(i) => i.pixels().map(|p| (p.0[0] >> 8) as u8).collect(),
        DynamicImage::ImageRgb16(i) => i.pixels().map(|p| y16(p.0[0], p.0[1], p.0[2])).collect(),
        DynamicImage::ImageRgba16(i) => i.pixels().map(|p| y16(p.0[0], p.0[1], p.0[2])).collect(),
        other => {
            // Float images (not produced by the PNG/JPEG/PNM decoders): via 8-bit RGB.
            let rgb = other.to_rgb8();
            rgb.pixels().map(|p| y8(p.0[0], p.0[1], p.0[2])).collect()
        }
    }
}

/// Writes `img` as an 8-bit gray PNG at `path`, atomically ([`crate::write_atomic`]).
pub fn save_gray_png(img: &GrayImage, path: &Path) -> Result<(), IoError> {
    crate::write_atomic(path, &gray_png(img, path)?)
}

/// `img` encoded as an 8-bit gray PNG; `path` names the file in errors.
pub fn gray_png(img: &GrayImage, path: &Path) -> Result<Vec<u8>, IoError> {
    let mut bytes = Vec::new();
    let (w, h) = (img.width() as u32, img.height() as u32);
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(img.data(), w, h, image::ExtendedColorType::L8)
        .map_err(|source| IoError::Encode {
            file: path.to_path_buf(),
            source,
        })?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("tagnav-image-io-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn png_round_trip_is_lossless() {
        let d = tmpdir("rt");
        let data: Vec<u8> = (0..37 * 23).map(|i| (i * 7 % 256) as u8).collect();
        let img = GrayImage::from_vec(37, 23, data).unwrap();
        let p = d.join("a.png");
        save_gray_png(&img, &p).unwrap();
        assert_eq!(load_gray(&p, 10_000).unwrap(), img);
        // no temporary file left behind
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.png")]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn colour_uses_stb_weights() {
        let d = tmpdir("rgb");
        // A 2x1 RGB PPM: (200, 100, 50) and (0, 255, 255).
        let mut bytes = b"P6\n2 1\n255\n".to_vec();
        bytes.extend_from_slice(&[200, 100, 50, 0, 255, 255]);
        let p = d.join("c.ppm");
        std::fs::write(&p, &bytes).unwrap();
        let g = load_gray(&p, 100).unwrap();
        // stb: (77*200 + 150*100 + 29*50) >> 8 = 31850 >> 8 = 124; (150*255 + 29*255) >> 8 = 178
        assert_eq!(g.data(), &[124, 178]);
        // the same pixels as an RGB PNG
        let png = d.join("c.png");
        image::RgbImage::from_raw(2, 1, vec![200, 100, 50, 0, 255, 255])
            .unwrap()
            .save(&png)
            .unwrap();
        assert_eq!(load_gray(&png, 100).unwrap().data(), &[124, 178]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn truncated_jpegs_and_pngs_are_errors() {
        let d = tmpdir("cut");
        let img =
            image::GrayImage::from_fn(64, 48, |x, y| image::Luma([((x * 5 + y * 3) % 256) as u8]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
            .encode_image(&img)
            .unwrap();
        let p = d.join("a.jpg");
        std::fs::write(&p, &jpeg).unwrap();
        assert_eq!(load_gray(&p, 10_000).unwrap().width(), 64);
        // bytes after the end marker (a camera's trailer) are fine
        let mut trailer = jpeg.clone();
        trailer.extend_from_slice(b"\0\0trailer");
        std::fs::write(&p, &trailer).unwrap();
        assert!(load_gray(&p, 10_000).is_ok());
        let png = gray_png(
            &GrayImage::from_vec(64, 48, img.as_raw().clone()).unwrap(),
            &d.join("a.png"),
        )
        .unwrap();
        for pct in [10, 50, 90, 99] {
            std::fs::write(&p, &jpeg[..jpeg.len() * pct / 100]).unwrap();
            let e = load_gray(&p, 10_000).unwrap_err();
            assert!(
                matches!(
                    e,
                    IoError::TruncatedJpeg { .. } | IoError::CorruptImage { .. }
                ),
                "{pct} %: {e}"
            );
            assert!(e.to_string().contains("a.jpg"), "{e}");
            let q = d.join("a.png");
            std::fs::write(&q, &png[..png.len() * pct / 100]).unwrap();
            let e = load_gray(&q, 10_000).unwrap_err();
            assert!(matches!(e, IoError::CorruptImage { .. }), "{pct} %: {e}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn bad_files_name_the_file() {
        let d = tmpdir("bad");
        let missing = d.join("missing.png");
        let e = load_gray(&missing, 100).unwrap_err();
        assert!(matches!(e, IoError::Read { .. }), "{e}");
        assert!(e.to_string().contains("missing.png"));

        let text = d.join("notes.png");
        std::fs::write(&text, b"hello, not an image").unwrap();
        let e = load_gray(&text, 100).unwrap_err();
        assert!(matches!(e, IoError::NotAnImage { .. }), "{e}");
        assert!(e.to_string().contains("notes.png"));

        // truncated PNG: a valid file cut in half
        let img =
            GrayImage::from_vec(64, 64, (0..4096).map(|i| (i * 31 % 251) as u8).collect()).unwrap();
        let full = d.join("full.png");
        save_gray_png(&img, &full).unwrap();
        let bytes = std::fs::read(&full).unwrap();
        let cut = d.join("cut.png");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let e = load_gray(&cut, 1 << 20).unwrap_err();
        assert!(matches!(e, IoError::CorruptImage { .. }), "{e}");
        assert!(e.to_string().contains("cut.png"));

        // too large, judged from the header only
        let e = load_gray(&full, 4095).unwrap_err();
        assert!(
            matches!(
                e,
                IoError::ImageTooLarge {
                    width: 64,
                    height: 64,
                    ..
                }
            ),
            "{e}"
        );

        // a PGM header claiming 100000 x 100000 with no pixels: refused before allocating
        let huge = d.join("huge.pgm");
        std::fs::write(&huge, b"P5\n100000 100000\n255\n").unwrap();
        let e = load_gray(&huge, 1 << 24).unwrap_err();
        assert!(
            matches!(e, IoError::ImageTooLarge { width: 100000, .. }),
            "{e}"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
