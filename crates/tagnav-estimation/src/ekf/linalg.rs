//! Small closed-form matrix helpers of the filter (3x3 SPD inverse, the motion sandwich).

use nalgebra::Matrix3;

/// True when every value is finite: NaN and infinities propagate through the sum, which is
/// cheaper than testing each value (a sum overflowing near 1e308 also counts as not finite,
/// far beyond any pose or covariance).
pub(super) fn all_finite(values: &[f64]) -> bool {
    values.iter().sum::<f64>().is_finite()
}

/// The inverse of a symmetric positive-definite 3x3 matrix through its Cholesky factor
/// `S = L L^T` (`S^-1 = L^-T L^-1`); `None` when a pivot is not positive (not PD).
pub(super) fn spd_inverse(s: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let d0 = s[(0, 0)];
    if d0.is_nan() || d0 <= 0.0 {
        return None;
    }
    let l00 = d0.sqrt();
    let l10 = s[(1, 0)] / l00;
    let l20 = s[(2, 0)] / l00;
    let d1 = s[(1, 1)] - l10 * l10;
    if d1.is_nan() || d1 <= 0.0 {
        return None;
    }
    let l11 = d1.sqrt();
    let l21 = (s[(2, 1)] - l20 * l10) / l11;
    let d2 = s[(2, 2)] - l20 * l20 - l21 * l21;
    if d2.is_nan() || d2 <= 0.0 {
        return None;
    }
    let l22 = d2.sqrt();
    // M = L^-1 (lower triangular)
    let m00 = 1.0 / l00;
    let m11 = 1.0 / l11;
    let m22 = 1.0 / l22;
    let m10 = -l10 * m00 * m11;
    let m21 = -l21 * m11 * m22;
    let m20 = -(l20 * m00 + l21 * m10) * m22;
    // S^-1 = M^T M
    let a00 = m00 * m00 + m10 * m10 + m20 * m20;
    let a01 = m10 * m11 + m20 * m21;
    let a02 = m20 * m22;
    let a11 = m11 * m11 + m21 * m21;
    let a12 = m21 * m22;
    let a22 = m22 * m22;
    let inv = Matrix3::new(a00, a01, a02, a01, a11, a12, a02, a12, a22);
    all_finite(inv.as_slice()).then_some(inv)
}

/// `F P F^T` for the motion Jacobian `F = [[1, 0, a], [0, 1, b], [0, 0, 1]]`, symmetric by
/// construction.
pub(super) fn sandwich(f: &Matrix3<f64>, p: &Matrix3<f64>) -> Matrix3<f64> {
    let (a, b) = (f[(0, 2)], f[(1, 2)]);
    let p02 = p[(0, 2)] + a * p[(2, 2)];
    let p12 = p[(1, 2)] + b * p[(2, 2)];
    let p00 = p[(0, 0)] + 2.0 * a * p[(0, 2)] + a * a * p[(2, 2)];
    let p11 = p[(1, 1)] + 2.0 * b * p[(1, 2)] + b * b * p[(2, 2)];
    let p01 = p[(0, 1)] + a * p[(1, 2)] + b * p[(0, 2)] + a * b * p[(2, 2)];
    Matrix3::new(p00, p01, p02, p01, p11, p12, p02, p12, p[(2, 2)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spd_inverse_inverts_and_refuses_indefinite() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 2.0);
        let inv = spd_inverse(&a).unwrap();
        assert!((inv * a - Matrix3::identity()).norm() < 1e-12);
        assert!(spd_inverse(&Matrix3::zeros()).is_none());
        assert!(spd_inverse(&Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0)).is_none());
        let mut n = a;
        n[(2, 2)] = f64::NAN;
        assert!(spd_inverse(&n).is_none());
    }
}
