//! Per-corner weights of the Tagnav solve from the corner fit's covariances (module docs of
//! [`super`], "Corner weights").
//!
//! The detector's corner fit gives each corner a 2x2 covariance `C_ij` (px^2). Its absolute
//! scale is the fit's own and may be off by a common factor, so only its shape and its size
//! relative to the frame's other corners are used: with the frame's reference variance
//! `s^2 = median_ij (trace C_ij / 2)`, a corner's relative covariance is `S_ij = C_ij / s^2`,
//! its eigenvalues clamped to `[1 / c^2, c^2]` ([`MAX_RELATIVE_SIGMA`] `= c`), and its
//! residual enters the solve whitened, `r~_ij = A_ij r_ij` with `A_ij = S_ij^(-1/2)`. The
//! solve's `pixel_sigma` (the pooled residual figure, [`super::PixelNoise`]) then scales the
//! whitened residuals exactly as it scaled the raw ones: a corner's covariance in the solve
//! is `pixel_sigma^2 S_ij`, and a common factor on every `C_ij` changes nothing. A corner
//! without a covariance (the detector's own corners, an injected tag) has `S = I`.

use nalgebra::Matrix2;
use tagnav_core::Detection;

/// Largest ratio (either way) of a corner's standard deviation to the frame's median one:
/// the fit's covariances follow the true corner error from 0.01 px to about 0.5 px (40x);
/// above that a corner's figure says "poor", not how poor, and a corner weighted 100x more
/// than the rest would decide a pose alone.
pub const MAX_RELATIVE_SIGMA: f64 = 10.0;

/// The whitening `A = S^(-1/2)` of each corner of each detection (see the module docs),
/// `s^2` taken over the corners of `detections`; identity for corners without covariance
/// or with a non-finite or non-positive one.
pub(super) fn whitening(detections: &[&Detection]) -> Vec<[Matrix2<f64>; 4]> {
    let mut scales: Vec<f64> = detections
        .iter()
        .filter_map(|d| d.corner_covariance.as_ref())
        .flat_map(|c| c.iter().map(|m| 0.5 * m.trace()))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    scales.sort_by(f64::total_cmp);
    let Some(reference) = scales.get(scales.len() / 2).copied() else {
        return vec![[Matrix2::identity(); 4]; detections.len()];
    };
    detections
        .iter()
        .map(|d| match &d.corner_covariance {
            Some(c) => c.map(|m| inverse_sqrt(&(m / reference)).unwrap_or(Matrix2::identity())),
            None => [Matrix2::identity(); 4],
        })
        .collect()
}

/// `S^(-1/2)` of a symmetric 2x2 matrix, its eigenvalues clamped to
/// `[1 / c^2, c^2]`; `None` when it is not finite or not positive definite.
fn inverse_sqrt(s: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    if !s.iter().all(|v| v.is_finite()) {
        return None;
    }
    let sym = (s + s.transpose()) * 0.5;
    let eig = sym.symmetric_eigen();
    if eig.eigenvalues.iter().any(|l| *l <= 0.0) {
        return None;
    }
    let c2 = MAX_RELATIVE_SIGMA * MAX_RELATIVE_SIGMA;
    let d = eig.eigenvalues.map(|l| 1.0 / l.clamp(1.0 / c2, c2).sqrt());
    Some(eig.eigenvectors * Matrix2::from_diagonal(&d) * eig.eigenvectors.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Point2};
    use tagnav_core::TagFamilyKind;

    fn detection(cov: Option<[Matrix2<f64>; 4]>) -> Detection {
        Detection {
            family: TagFamilyKind::Tag36h11,
            id: 0,
            hamming: 0,
            decision_margin: 50.0,
            corners: [Point2::new(0.0, 0.0); 4],
            center: Point2::new(0.0, 0.0),
            homography: Matrix3::identity(),
            corner_covariance: cov,
            corner_cross_covariance: None,
        }
    }

    #[test]
    fn whitening_is_relative_to_the_frame_and_blind_to_a_common_scale() {
        let iso = |s: f64| Matrix2::identity() * (s * s);
        let a = detection(Some([iso(0.02), iso(0.02), iso(0.02), iso(0.2)]));
        let b = detection(None);
        for scale in [1.0, 7.0] {
            let scaled = detection(a.corner_covariance.map(|c| c.map(|m| m * scale)));
            let w = whitening(&[&scaled, &b]);
            // the median corner is whitened by 1, the 10x noisier one by 1/10
            assert!((w[0][0] - Matrix2::identity()).norm() < 1e-9, "{}", w[0][0]);
            assert!(
                (w[0][3] - Matrix2::identity() * 0.1).norm() < 1e-9,
                "{}",
                w[0][3]
            );
            assert_eq!(w[1], [Matrix2::identity(); 4]);
        }
    }

    #[test]
    fn whitening_follows_the_shape_and_clamps_the_ratio() {
        // Elongated along x: x residuals weigh less than y ones.
        let m = Matrix2::new(0.04, 0.0, 0.0, 0.0001);
        let big = Matrix2::identity() * 1e6;
        let d = detection(Some([m, m, Matrix2::identity() * 0.01, big]));
        let w = whitening(&[&d]);
        assert!(w[0][0][(0, 0)] < w[0][0][(1, 1)]);
        // a corner a million times the median variance is clamped at MAX_RELATIVE_SIGMA
        let expect = 1.0 / MAX_RELATIVE_SIGMA;
        assert!((w[0][3][(0, 0)] - expect).abs() < 1e-12, "{}", w[0][3]);
        // a broken covariance weighs like a plain corner
        let bad = detection(Some([Matrix2::new(f64::NAN, 0.0, 0.0, 1.0), m, m, m]));
        assert_eq!(whitening(&[&bad])[0][0], Matrix2::identity());
    }
}
