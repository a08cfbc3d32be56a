//! Plane-to-image homographies from four point correspondences (direct linear solve), the
//! one solver the detector, the per-tag pose and the geometric camera share.
//!
//! With `H = [[h0 h1 h2] [h3 h4 h5] [h6 h7 1]]`, each correspondence `(x, y) -> (u, v)`
//! gives the two linear equations
//! `h0 x + h1 y + h2 - u h6 x - u h7 y = u` and `h3 x + h4 y + h5 - v h6 x - v h7 y = v`;
//! four correspondences give an 8x8 system. A tag's homography maps its border square
//! [`UNIT_SQUARE`] (`+-1`, y up, detection order) onto its four image corners.
//!
//! The system is solved two ways, which agree to about `1e-15` relative but not bit for bit:
//! - [`from_correspondences`] / [`from_unit_square`]: Gauss-Jordan elimination with partial
//!   pivoting, AprilTag 3's order of operations. The detector decodes with it, so its
//!   sampling points (and so its detections) match the reference's.
//! - [`from_unit_square_lu`]: an LU solve of the same system (nalgebra). The per-tag pose and
//!   the simulator's geometric camera use it; the recorded figures (the golden record,
//!   `tagnav/tests/golden/`) depend on those bits, so the two are kept rather than one
//!   changing every pose's last digits.
//!
//! Degenerate quads (collinear or coincident points) give `None` in both.

use nalgebra::{Matrix3, SMatrix, SVector};

/// The tag's border square in its own coordinates (`+-1`, y up), in detection order: the
/// tag's bottom-left, bottom-right, top-right, top-left corners.
pub const UNIT_SQUARE: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];

/// Pivots smaller than this in magnitude mean the four points are degenerate (collinear
/// or coincident): no homography.
const MIN_PIVOT: f64 = 1e-12;

/// The homography mapping each `src[i]` to `dst[i]`, scaled so that `h33 = 1`; `None` when
/// the points are degenerate or the result is not finite.
// Index loops read like the elimination on the augmented matrix `[A | b]`.
#[allow(clippy::needless_range_loop)]
pub fn from_correspondences(src: &[[f64; 2]; 4], dst: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let mut a = [[0.0f64; 9]; 8];
    for i in 0..4 {
        let [x, y] = src[i];
        let [u, v] = dst[i];
        a[2 * i] = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, u];
        a[2 * i + 1] = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, v];
    }
    for col in 0..8 {
        let piv = (col..8).max_by(|&r, &s| a[r][col].abs().total_cmp(&a[s][col].abs()))?;
        if a[piv][col].abs() < MIN_PIVOT {
            return None;
        }
        a.swap(col, piv);
        for r in 0..8 {
            if r != col {
                let f = a[r][col] / a[col][col];
                if f != 0.0 {
                    for c in col..9 {
                        a[r][c] -= f * a[col][c];
                    }
                }
            }
        }
    }
    let h: [f64; 8] = std::array::from_fn(|r| a[r][8] / a[r][r]);
    let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    m.iter().all(|v| v.is_finite()).then_some(m)
}

/// The homography mapping [`UNIT_SQUARE`] onto the four image points `dst` (a tag's
/// corners in detection order).
pub fn from_unit_square(dst: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    from_correspondences(&UNIT_SQUARE, dst)
}

/// The homography mapping [`UNIT_SQUARE`] onto `dst`, by an LU solve of the 8x8 system
/// (see the module docs for why there are two solves); `None` when degenerate.
pub fn from_unit_square_lu(dst: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for (i, (&[x, y], &[u, v])) in UNIT_SQUARE.iter().zip(dst).enumerate() {
        let r = 2 * i;
        a.set_row(
            r,
            &SMatrix::<f64, 1, 8>::from_row_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]),
        );
        b[r] = u;
        a.set_row(
            r + 1,
            &SMatrix::<f64, 1, 8>::from_row_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]),
        );
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
    m.iter().all(|v| v.is_finite()).then_some(m)
}

/// Applies `h` to `(x, y)`.
#[inline]
pub fn project(h: &Matrix3<f64>, x: f64, y: f64) -> [f64; 2] {
    let w = h[(2, 0)] * x + h[(2, 1)] * y + h[(2, 2)];
    [
        (h[(0, 0)] * x + h[(0, 1)] * y + h[(0, 2)]) / w,
        (h[(1, 0)] * x + h[(1, 1)] * y + h[(1, 2)]) / w,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_the_four_points() {
        let dst = [[10.0, 20.0], [50.0, 22.0], [47.0, 70.0], [12.0, 60.0]];
        let h = from_unit_square(&dst).unwrap();
        for i in 0..4 {
            let p = project(&h, UNIT_SQUARE[i][0], UNIT_SQUARE[i][1]);
            assert!((p[0] - dst[i][0]).abs() < 1e-9 && (p[1] - dst[i][1]).abs() < 1e-9);
        }
        let lu = from_unit_square_lu(&dst).unwrap();
        assert!((lu - h).abs().max() < 1e-9, "the two solves agree");
        let flat = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]];
        assert!(from_unit_square(&flat).is_none());
        assert!(from_unit_square_lu(&flat).is_none());
        assert!(from_unit_square(&[[f64::NAN, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).is_none());
    }
}
