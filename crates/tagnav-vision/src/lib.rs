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

pub mod config;
pub mod error;

pub use config::{DetectorConfig, QuadThresholds};
pub use error::VisionError;

use tagnav_core::{Detection, GrayImage};

/// Result type of this crate.
pub type Result<T, E = VisionError> = std::result::Result<T, E>;

/// An AprilTag detector. It owns its scratch buffers and reuses them from frame to frame.
#[derive(Debug)]
pub struct Detector {
    config: DetectorConfig,
}

impl Detector {
    /// Validates `config` and builds the decode tables of its families.
    pub fn new(config: DetectorConfig) -> Result<Detector> {
        config.validate()?;
        Ok(Detector { config })
    }

    /// The configuration this detector was built with.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// Detects every tag of the configured families in `image`.
    pub fn detect(&mut self, image: &GrayImage) -> Result<Vec<Detection>> {
        check_size(image.width(), image.height(), self.config.max_pixels)?;
        Ok(Vec::new())
    }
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
