//! Branch-free `f32` kernels that vectorise: `atan2`, `e^-x`, rounding, wrapping.
//!
//! Written here rather than taken from `libm` because the decoder needs them to auto-vectorise
//! inside `#[target_feature]` loops: `f32::atan2` is a scalar library call, and on the baseline
//! x86-64 target `f32::round` is too. Everything is plain IEEE arithmetic (no `mul_add`, no
//! fast-math), so the SIMD and portable builds of the same loop give bit-identical results.

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// `2π` as `f32`.
pub const TAU: f32 = std::f32::consts::TAU;

/// `tan(π/8)`: above it the argument is reduced with `atan(t) = π/4 + atan((t−1)/(t+1))`.
const TAN_PI_8: f32 = 0.414_213_57;

/// Four-quadrant arctangent of `y / x` in `(−π, π]`; `atan2(0, 0) = 0`.
///
/// Octant reduction to `|u| ≤ tan(π/8)`, then a degree-9 odd minimax polynomial (Cephes'
/// `atanf` coefficients). The measured maximum error against `f64::atan2` is below 4e-7 rad
/// (see the tests), far below the 1e-5 budget.
#[inline(always)]
pub fn atan2(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let ay = y.abs();
    let steep = ay > ax;
    let n = if steep { ax } else { ay };
    let d = if steep { ay } else { ax };
    let big = n > TAN_PI_8 * d;
    let num = if big { n - d } else { n };
    let den = if big { n + d } else { d };
    // n <= d, so den == 0 only when x == y == 0, where num == 0 too.
    let u = num / if den > 0.0 { den } else { 1.0 };
    let u2 = u * u;
    // Cephes' minimax coefficients for atan on [0, tan(π/8)] (relative error ~2e-7): two
    // terms fewer than the Taylor series for the same accuracy.
    let poly = 0.080_537_45;
    let poly = -0.138_776_86 + u2 * poly;
    let poly = 0.199_777_1 + u2 * poly;
    let poly = -0.333_329_5 + u2 * poly;
    let a = u + u * (u2 * poly);
    let a = if big { FRAC_PI_4 + a } else { a };
    let a = if steep { FRAC_PI_2 - a } else { a };
    let a = if x < 0.0 { PI - a } else { a };
    if y < 0.0 { -a } else { a }
}

/// Adding and subtracting `1.5 · 2^23` rounds to the nearest integer (ties to even) in the
/// current rounding mode, for `|x| < 2^22`; it vectorises on every x86-64 level.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// Rounds to the nearest integer, ties to even; exact for `|x| < 2^22` (fringe orders are tiny).
#[inline(always)]
pub fn round(x: f32) -> f32 {
    (x + ROUND_MAGIC) - ROUND_MAGIC
}

/// Maps `x ∈ (−2π, 2π)` into `[0, 2π)` with one conditional add (the paper's eqs. 16–18 cases).
#[inline(always)]
pub fn wrap_positive(x: f32) -> f32 {
    if x < 0.0 { x + TAU } else { x }
}

/// Largest `x` for which [`exp_neg`] is not flushed to 0 (`e^-87` is near the smallest normal
/// `f32`).
const EXP_NEG_MAX: f32 = 87.0;

/// `ln 2` in two parts (Cody–Waite): `n · LN2_HI` is exact for `n < 2^15`.
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;

/// `e^-x` for `x >= 0` (0 beyond 87; NaN stays NaN), relative error below 3e-7.
///
/// `x = n ln2 + r` with an integer `n` and `|r| ≤ ln2/2` (Cody–Waite reduction, so `r` keeps
/// its precision for large `x`); `e^−r` is a degree-6 Taylor polynomial and `2^−n` is built in
/// the exponent bits. Written here, like [`atan2`], because `f32::exp` is a scalar library call
/// that keeps loops scalar.
#[inline(always)]
pub fn exp_neg(x: f32) -> f32 {
    let big = x > EXP_NEG_MAX;
    let x = if big { EXP_NEG_MAX } else { x };
    let x = if x > 0.0 || x.is_nan() { x } else { 0.0 };
    let n = round(x * std::f32::consts::LOG2_E);
    let g = (n * LN2_HI - x) + n * LN2_LO;
    let p = 1.0 / 720.0;
    let p = 1.0 / 120.0 + g * p;
    let p = 1.0 / 24.0 + g * p;
    let p = 1.0 / 6.0 + g * p;
    let p = 0.5 + g * p;
    let p = 1.0 + g * p;
    let p = 1.0 + g * p;
    // n ∈ [0, 126]: 2^−n is a normal f32 (a NaN x gives n = NaN, cast to 0, and p = NaN).
    let scale = f32::from_bits(((127 - n as i32) as u32) << 23);
    if big { 0.0 } else { p * scale }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_error_is_tiny_everywhere() {
        let mut worst = 0.0f64;
        let n = 20_000;
        for i in 0..n {
            let t = (i as f64 + 0.5) / n as f64 * std::f64::consts::TAU - std::f64::consts::PI;
            for r in [1e-3f64, 0.7, 1.0, 37.0, 5e4] {
                let (y, x) = ((t.sin() * r) as f32, (t.cos() * r) as f32);
                let want = f64::from(y).atan2(f64::from(x));
                let got = f64::from(atan2(y, x));
                let mut err = (got - want).abs();
                // ±π is the same angle.
                if err > 6.0 {
                    err = (err - std::f64::consts::TAU).abs();
                }
                worst = worst.max(err);
            }
        }
        assert!(worst < 4e-7, "max atan2 error {worst}");
    }

    #[test]
    fn atan2_axes_and_origin() {
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert_eq!(atan2(0.0, 1.0), 0.0);
        assert!((atan2(1.0, 0.0) - FRAC_PI_2).abs() < 1e-7);
        assert!((atan2(-1.0, 0.0) + FRAC_PI_2).abs() < 1e-7);
        assert!((atan2(0.0, -1.0) - PI).abs() < 1e-7);
        assert!((atan2(1.0, 1.0) - FRAC_PI_4).abs() < 1e-7);
    }

    #[test]
    fn round_is_ties_to_even_and_matches_std() {
        for &x in &[0.5f32, 1.5, 2.5, -0.5, -1.5, 3.49, -3.51, 0.0, 72.999, -8.2] {
            assert_eq!(round(x), x.round_ties_even(), "{x}");
        }
    }

    #[test]
    fn wrap_positive_range() {
        assert_eq!(wrap_positive(-1.0), TAU - 1.0);
        assert_eq!(wrap_positive(1.0), 1.0);
    }

    #[test]
    fn exp_neg_matches_std() {
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let x = i as f32 * (87.0 / 200_000.0);
            let want = (-f64::from(x)).exp();
            let got = f64::from(exp_neg(x));
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 3e-7, "max relative error {worst}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(88.0), 0.0);
        assert_eq!(exp_neg(f32::INFINITY), 0.0);
        assert!(exp_neg(f32::NAN).is_nan());
    }
}
