//! Float-to-integer helpers that avoid libm calls and saturating conversion sequences.
//!
//! Float-to-index conversions of values known to be non-negative go through `i64` (one
//! instruction on x86-64; `as usize` needs a longer unsigned sequence), the same result.

/// `floor(x)` for `0 <= x < 2^31`, as an index and as a float, by the round-to-nearest of
/// adding `1.5 * 2^52` (whose unit is 1): `round(x - 1/2)`, which is `floor(x)` except at an
/// odd integer `x`, where it is `x - 1` (a bilinear sample then takes weight 1 on its
/// second texel, the same value up to rounding). Two instructions where `as i64` takes a
/// saturating sequence of seven.
#[inline(always)]
pub(super) fn floor_small(x: f64) -> (usize, f64) {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let t = (x - 0.5) + MAGIC;
    (t.to_bits() as u32 as usize, t - MAGIC)
}

/// [`ffloor`], saturating at the ends of `i64` (infinities included): only `i64::MIN`
/// itself (where `ffloor` would step below it) needs the guard.
pub(super) fn floor_sat(x: f64) -> i64 {
    if x <= i64::MIN as f64 {
        i64::MIN
    } else {
        ffloor(x)
    }
}

/// `ceil(x) = -floor(-x)` as an integer, saturating at the ends of `i64`.
pub(super) fn ceil_sat(x: f64) -> i64 {
    floor_sat(-x).saturating_neg()
}

/// `floor` without a libm call (baseline x86-64 has no SSE4.1 `roundsd`).
#[inline]
pub(super) fn ffloor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_small_is_floor_but_at_odd_integers() {
        for k in 0..40_000 {
            let x = k as f64 * 0.0625 + [0.0, 1e-9, 0.3][k % 3];
            let (i, f) = floor_small(x);
            assert_eq!(i as f64, f, "{x}");
            let at_odd = x.fract() == 0.0 && (x as u64) % 2 == 1;
            let want = if at_odd { x - 1.0 } else { x.floor() };
            assert_eq!(f, want, "{x}");
        }
    }

    #[test]
    fn integer_spans_admit_the_columns_the_float_test_does() {
        // Bounds at, near and between pixel centres, and the infinite ones.
        let mut bounds = vec![f64::NEG_INFINITY, f64::INFINITY, -1e30, 1e30];
        for k in -40..=40 {
            let x = k as f64 * 0.25;
            bounds.extend([x, x + 1e-9, x - 1e-9, x + 0.1234]);
        }
        for &x0 in &bounds {
            for &x1 in &bounds {
                let (lo, hi) = (ceil_sat(x0 - 0.5), floor_sat(x1 - 0.5));
                for i in -12i64..12 {
                    let u = i as f64 + 0.5;
                    assert_eq!(u >= x0 && u <= x1, i >= lo && i <= hi, "{x0} {x1} {i}");
                }
            }
        }
    }
}
