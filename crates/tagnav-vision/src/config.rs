//! Detector configuration: every knob of AprilTag 3's `apriltag_detector_t` that changes
//! the result, each defaulting to the library's own default (libapriltag 3.3.0,
//! `apriltag_detector_create`).

use crate::VisionError;
use tagnav_core::TagFamilyKind;

/// Default `quad_decimate`: detect quads on an image decimated 2x (AprilTag 3 default).
pub const DEFAULT_DECIMATE: f32 = 2.0;
/// Default `quad_sigma`: no Gaussian blur before thresholding (AprilTag 3 default).
pub const DEFAULT_SIGMA: f32 = 0.0;
/// Default `refine_edges`: snap quad edges to the full-resolution gradients (AprilTag 3 default).
pub const DEFAULT_REFINE_EDGES: bool = true;
/// Default `refine_corners`: on, because the fit ([`crate::subpixel`]) cuts the median
/// corner error to about a quarter of AprilTag 3's for about 10-45 % more detector time per frame
/// (small-arena frames); off gives AprilTag 3's corners exactly.
pub const DEFAULT_REFINE_CORNERS: bool = true;
/// Default `decode_sharpening`: Laplacian sharpening weight on the sampled bits (AprilTag 3 default).
pub const DEFAULT_SHARPENING: f64 = 0.25;
/// Default maximum number of corrected bits (AprilTag 3's `apriltag_detector_add_family` default).
pub const DEFAULT_MAX_HAMMING: u32 = 2;
/// Default worker threads (AprilTag 3's `nthreads` default).
pub const DEFAULT_THREADS: usize = 1;
/// Default image size limit, refused before allocating (tagnav's choice, about 100 MP).
pub const DEFAULT_MAX_PIXELS: usize = tagnav_core::image::DEFAULT_MAX_PIXELS;
/// Default `qtp.min_cluster_pixels`: boundary clusters smaller than this are ignored (AprilTag 3 default).
pub const DEFAULT_MIN_CLUSTER_PIXELS: usize = 5;
/// Default `qtp.max_nmaxima`: corner candidates kept per cluster (AprilTag 3 default).
pub const DEFAULT_MAX_NMAXIMA: usize = 10;
/// Default `qtp.critical_rad`: corners sharper/flatter than 10 degrees from straight are rejected (AprilTag 3 default).
pub const DEFAULT_CRITICAL_ANGLE_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// Default `qtp.max_line_fit_mse`: mean squared line-fit residual allowed per edge, px^2 (AprilTag 3 default).
pub const DEFAULT_MAX_LINE_FIT_MSE: f64 = 10.0;
/// Default `qtp.min_white_black_diff`: tiles with less contrast are left unclassified (AprilTag 3 default).
pub const DEFAULT_MIN_WHITE_BLACK_DIFF: u8 = 5;
/// Default `qtp.deglitch`: no morphological close of the thresholded image (AprilTag 3 default).
pub const DEFAULT_DEGLITCH: bool = false;
/// Largest supported `max_hamming` (AprilTag 3 refuses more than 3 as well).
pub const MAX_MAX_HAMMING: u32 = 3;
/// Largest supported decimation factor.
pub const MAX_DECIMATE: f32 = 64.0;
/// Largest supported blur sigma (px).
pub const MAX_SIGMA: f32 = 32.0;
/// Largest supported number of threads.
pub const MAX_THREADS: usize = 256;

/// The quad-fitting thresholds (AprilTag 3's `apriltag_quad_thresh_params`).
#[derive(Debug, Clone, PartialEq)]
pub struct QuadThresholds {
    /// Boundary clusters with fewer points are not fitted.
    pub min_cluster_pixels: usize,
    /// Number of corner candidates (error maxima) kept per cluster.
    pub max_nmaxima: usize,
    /// Corners whose edge directions are within this angle (rad) of parallel are rejected.
    pub critical_angle_rad: f64,
    /// Largest mean squared line-fit error of an edge (decimated px^2).
    pub max_line_fit_mse: f64,
    /// Minimum max-min contrast of a tile neighbourhood to threshold it.
    pub min_white_black_diff: u8,
    /// Close the thresholded image with a 3x3 max then min filter.
    pub deglitch: bool,
}

impl Default for QuadThresholds {
    fn default() -> Self {
        Self {
            min_cluster_pixels: DEFAULT_MIN_CLUSTER_PIXELS,
            max_nmaxima: DEFAULT_MAX_NMAXIMA,
            critical_angle_rad: DEFAULT_CRITICAL_ANGLE_RAD,
            max_line_fit_mse: DEFAULT_MAX_LINE_FIT_MSE,
            min_white_black_diff: DEFAULT_MIN_WHITE_BLACK_DIFF,
            deglitch: DEFAULT_DEGLITCH,
        }
    }
}

/// Detector configuration; [`Default`] is AprilTag 3's defaults with tag36h11.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorConfig {
    /// Families searched for, all at once (at least one, no duplicates).
    pub families: Vec<TagFamilyKind>,
    /// Quad detection runs on the image decimated by this factor (>= 1; 1.5 averages 3x3
    /// blocks into 2x2, other values are truncated to an integer sampling step).
    pub decimate: f32,
    /// Gaussian blur sigma (px of the decimated image) before thresholding; negative values
    /// sharpen (unsharp mask); 0 disables.
    pub sigma: f32,
    /// Refine each quad edge on the full-resolution image.
    pub refine_edges: bool,
    /// After decoding, fit each tag's four border edges with a blurred-step model
    /// ([`crate::subpixel`]) for sub-pixel corners and their covariance (tagnav's own step,
    /// not in AprilTag 3).
    pub refine_corners: bool,
    /// Weight of the Laplacian sharpening of the sampled bit values.
    pub sharpening: f64,
    /// Maximum number of bit errors corrected (0..=3).
    pub max_hamming: u32,
    /// Worker threads for the parallel stages (1 = run on the calling thread).
    pub threads: usize,
    /// Images with more pixels are refused before any allocation.
    pub max_pixels: usize,
    /// Quad-fitting thresholds.
    pub quad: QuadThresholds,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            families: vec![TagFamilyKind::Tag36h11],
            decimate: DEFAULT_DECIMATE,
            sigma: DEFAULT_SIGMA,
            refine_edges: DEFAULT_REFINE_EDGES,
            refine_corners: DEFAULT_REFINE_CORNERS,
            sharpening: DEFAULT_SHARPENING,
            max_hamming: DEFAULT_MAX_HAMMING,
            threads: DEFAULT_THREADS,
            max_pixels: DEFAULT_MAX_PIXELS,
            quad: QuadThresholds::default(),
        }
    }
}

fn invalid(name: &'static str, value: f64, reason: &'static str) -> VisionError {
    VisionError::InvalidConfig {
        name,
        value,
        reason,
    }
}

impl DetectorConfig {
    /// Checks every field; the error names the field and carries its value.
    pub fn validate(&self) -> Result<(), VisionError> {
        if self.families.is_empty() {
            return Err(VisionError::NoFamilies);
        }
        for (i, f) in self.families.iter().enumerate() {
            if self.families[..i].contains(f) {
                return Err(VisionError::DuplicateFamily(*f));
            }
        }
        if !(self.decimate.is_finite() && (1.0..=MAX_DECIMATE).contains(&self.decimate)) {
            return Err(invalid(
                "decimate",
                self.decimate as f64,
                "must be in [1, 64]",
            ));
        }
        if !(self.sigma.is_finite() && self.sigma.abs() <= MAX_SIGMA) {
            return Err(invalid("sigma", self.sigma as f64, "must be in [-32, 32]"));
        }
        if !(self.sharpening.is_finite() && (0.0..=100.0).contains(&self.sharpening)) {
            return Err(invalid(
                "sharpening",
                self.sharpening,
                "must be in [0, 100]",
            ));
        }
        if self.max_hamming > MAX_MAX_HAMMING {
            return Err(invalid(
                "max_hamming",
                self.max_hamming as f64,
                "must be at most 3",
            ));
        }
        if self.threads == 0 || self.threads > MAX_THREADS {
            return Err(invalid(
                "threads",
                self.threads as f64,
                "must be in [1, 256]",
            ));
        }
        if self.max_pixels == 0 {
            return Err(invalid("max_pixels", 0.0, "must be positive"));
        }
        let q = &self.quad;
        if q.max_nmaxima < 4 || q.max_nmaxima > 100 {
            return Err(invalid(
                "quad.max_nmaxima",
                q.max_nmaxima as f64,
                "must be in [4, 100]",
            ));
        }
        if !(q.critical_angle_rad.is_finite()
            && (0.0..std::f64::consts::FRAC_PI_2).contains(&q.critical_angle_rad))
        {
            return Err(invalid(
                "quad.critical_angle_rad",
                q.critical_angle_rad,
                "must be in [0, pi/2)",
            ));
        }
        if !(q.max_line_fit_mse.is_finite() && q.max_line_fit_mse > 0.0) {
            return Err(invalid(
                "quad.max_line_fit_mse",
                q.max_line_fit_mse,
                "must be positive",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert!(DetectorConfig::default().validate().is_ok());
        let bad = DetectorConfig {
            decimate: 0.5,
            ..DetectorConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(VisionError::InvalidConfig { name: "decimate", value, .. }) if value == 0.5
        ));
        let bad = DetectorConfig {
            families: vec![],
            ..DetectorConfig::default()
        };
        assert!(matches!(bad.validate(), Err(VisionError::NoFamilies)));
        let bad = DetectorConfig {
            threads: 0,
            ..DetectorConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(VisionError::InvalidConfig {
                name: "threads",
                ..
            })
        ));
    }
}
