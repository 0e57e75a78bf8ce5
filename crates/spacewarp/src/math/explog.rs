//! exp and ln in branch-free arithmetic that the compiler vectorises when
//! they are called in a loop, for the RBF kernels (their batch kernels
//! evaluate a kernel for a block of points at once).
//!
//! exp: x = k ln 2 + r with |r| ≤ ln 2 / 2 (a two-part Cody–Waite reduction),
//! e^r by its Taylor series to r¹³ (truncation below 2⁻⁶⁰ there), and 2^k put
//! into the exponent bits. ln: x = 2^e m with m in [√½, √2), ln m = 2 atanh s,
//! s = (m − 1)/(m + 1), by the odd series to s²³ (|s| < 0.172). Both are within
//! 2 ulp of the standard library's on the tested ranges (see the tests); exp
//! flushes results that would be subnormal to 0.
//! Written here because the standard library's `exp` and `ln` are scalar calls
//! the compiler cannot vectorise.

/// e^x of every entry of `x`, into `out` (see [`exp_lane`]).
#[cfg(test)]
fn exp_block(x: &[f64], out: &mut [f64]) {
    for (&v, o) in x.iter().zip(out.iter_mut()) {
        *o = exp_lane(v);
    }
}

/// ln x of every entry of `x`, into `out` (see [`ln_lane`]).
#[cfg(test)]
fn ln_block(x: &[f64], out: &mut [f64]) {
    for (&v, o) in x.iter().zip(out.iter_mut()) {
        *o = ln_lane(v);
    }
}

/// e^x in branch-free arithmetic, for loops the compiler vectorises: 0 below
/// ln of the smallest normal number (−708.39: results that would be
/// subnormal are flushed, an absolute error below 2.3e−308), +∞ above
/// 709.78, NaN for NaN.
#[inline(always)]
pub(crate) fn exp_lane(v: f64) -> f64 {
    // max/min rather than clamp: no NaN test on the way (NaN is given back
    // by the last select), so loops of it vectorise.
    #[allow(clippy::manual_clamp)]
    let (p, k, kf) = exp_parts(v.max(EXP_LOW).min(EXP_HIGH));
    // 2^k from k's bits, in 64-bit integer lanes: k + 1023 in the exponent
    // field (k in [−1022, 1024]; at 1024, where p < 1, as p · 2 · 2^1023).
    let top = kf > 1023.0;
    let kk = k.wrapping_sub(u64::from(top));
    let scale = f64::from_bits(kk.wrapping_add(1023) << 52);
    let y = p * scale * if top { 2.0 } else { 1.0 };
    if v.is_nan() {
        v
    } else if v < EXP_LOW {
        0.0
    } else if v > EXP_HIGH {
        f64::INFINITY
    } else {
        y
    }
}

/// Below this, e^x would be subnormal: exp gives 0.
#[allow(clippy::excessive_precision)]
const EXP_LOW: f64 = -708.396_418_532_264_1;
/// Above this, e^x overflows.
#[allow(clippy::excessive_precision)]
const EXP_HIGH: f64 = 709.782_712_893_383_9;

/// exp's reduction x = k ln 2 + r: ln 2 in two parts (Cody–Waite), 1/ln 2,
/// and 1.5 × 2^52, whose addition leaves k in the low mantissa bits.
#[allow(clippy::excessive_precision)]
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
#[allow(clippy::excessive_precision)]
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
const INV_LN2: f64 = std::f64::consts::LOG2_E;
const SHIFTER: f64 = 6_755_399_441_055_744.0;

/// exp's reduction and polynomial for x in [EXP_LOW, EXP_HIGH]: e^r, the
/// integer k (as the bits of its shifted form) and k as a float, with
/// e^x = e^r 2^k.
#[inline(always)]
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
fn exp_parts(xc: f64) -> (f64, u64, f64) {
    let shifted = xc * INV_LN2 + SHIFTER;
    let kf = shifted - SHIFTER;
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    // Horner by Estrin pairs: shorter dependency chains.
    let r2 = r * r;
    let r4 = r2 * r2;
    let a0 = 1.0 + r;
    let a1 = 0.5 + r * (1.0 / 6.0);
    let a2 = 1.0 / 24.0 + r * (1.0 / 120.0);
    let a3 = 1.0 / 720.0 + r * (1.0 / 5_040.0);
    let a4 = 1.0 / 40_320.0 + r * (1.0 / 362_880.0);
    let a5 = 1.0 / 3_628_800.0 + r * (1.0 / 39_916_800.0);
    let a6 = 1.0 / 479_001_600.0 + r * (1.0 / 6_227_020_800.0);
    let b0 = a0 + r2 * a1;
    let b1 = a2 + r2 * a3;
    let b2 = a4 + r2 * a5;
    let b3 = a6;
    let p = b0 + r4 * (b1 + r4 * (b2 + r4 * b3));
    (p, shifted.to_bits().wrapping_sub(SHIFTER.to_bits()), kf)
}

/// e^x for x ≤ 0 (not NaN), the Gaussian kernel's −d²/r²: [`exp_lane`]'s
/// reduction and polynomial with every product and sum fused (`mul_add`):
/// about half its operations and half its dependency chain where the CPU has
/// FMA, and the same bits on every target (`mul_add` is correctly rounded
/// everywhere: the hardware instruction, or a software one on the baseline
/// and wasm32, which is much slower there). Within 2 ulp of the standard
/// library's where the result is normal, as [`exp_lane`] (see the tests); 0
/// below ln of the smallest normal number.
///
/// A table of 2^(j/32) (a polynomial of degree 6 instead of 13) measured
/// slower here: its gather costs more than the multiplications it saves.
#[inline(always)]
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
pub(crate) fn exp_lane_nonpositive_fused(v: f64) -> f64 {
    let xc = v.max(EXP_LOW);
    let shifted = xc.mul_add(INV_LN2, SHIFTER);
    let kf = shifted - SHIFTER;
    let r = (-kf).mul_add(LN2_LO, (-kf).mul_add(LN2_HI, xc));
    // Horner by Estrin pairs, as exp_lane's.
    let r2 = r * r;
    let r4 = r2 * r2;
    let a0 = r + 1.0;
    let a1 = r.mul_add(1.0 / 6.0, 0.5);
    let a2 = r.mul_add(1.0 / 120.0, 1.0 / 24.0);
    let a3 = r.mul_add(1.0 / 5_040.0, 1.0 / 720.0);
    let a4 = r.mul_add(1.0 / 362_880.0, 1.0 / 40_320.0);
    let a5 = r.mul_add(1.0 / 39_916_800.0, 1.0 / 3_628_800.0);
    let a6 = r.mul_add(1.0 / 6_227_020_800.0, 1.0 / 479_001_600.0);
    let b0 = r2.mul_add(a1, a0);
    let b1 = r2.mul_add(a3, a2);
    let b2 = r2.mul_add(a5, a4);
    let p = r4.mul_add(r4.mul_add(r4.mul_add(a6, b2), b1), b0);
    // k ≤ 0 here: k + 1023 in the exponent field.
    let k = shifted.to_bits().wrapping_sub(SHIFTER.to_bits());
    let scale = f64::from_bits(k.wrapping_add(1023) << 52);
    if v < EXP_LOW {
        0.0
    } else {
        p * scale
    }
}

/// ln x in branch-free arithmetic, for loops the compiler vectorises: −∞ at
/// 0, NaN below 0 or for NaN, +∞ at +∞; subnormal inputs are scaled first.
#[inline(always)]
#[allow(clippy::unreadable_literal)]
pub(crate) fn ln_lane(v: f64) -> f64 {
    const LN2: f64 = std::f64::consts::LN_2;
    const TWO54: f64 = 18_014_398_509_481_984.0;
    // 2^52 as bits: or-ing a small integer into its mantissa makes 2^52 + n.
    const TWO52: f64 = 4_503_599_627_370_496.0;
    let tiny = v < f64::MIN_POSITIVE;
    let w = if tiny { v * TWO54 } else { v };
    let bits = w.to_bits();
    let biased = (bits >> 52) & 0x7ff;
    let m0 = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let big = m0 > std::f64::consts::SQRT_2;
    let m = if big { m0 * 0.5 } else { m0 };
    // The exponent as a float, through the mantissa of 2^52.
    let ef = (f64::from_bits(TWO52.to_bits() | biased) - TWO52) - 1023.0 + if big { 1.0 } else { 0.0 }
        - if tiny { 54.0 } else { 0.0 };
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    let mut p = 1.0 / 23.0;
    for c in [
        1.0 / 21.0,
        1.0 / 19.0,
        1.0 / 17.0,
        1.0 / 15.0,
        1.0 / 13.0,
        1.0 / 11.0,
        1.0 / 9.0,
        1.0 / 7.0,
        1.0 / 5.0,
        1.0 / 3.0,
        1.0,
    ] {
        p = p * z + c;
    }
    let y = ef * LN2 + 2.0 * s * p;
    if v.is_nan() || v < 0.0 {
        f64::NAN
    } else if v == 0.0 {
        f64::NEG_INFINITY
    } else if v.is_infinite() {
        f64::INFINITY
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        (a - b).abs() / (f64::EPSILON * b.abs().max(f64::MIN_POSITIVE))
    }

    #[test]
    fn exp_is_within_two_ulp_of_the_standard_library() {
        let xs: Vec<f64> = (-74_000..70_900)
            .map(|i| f64::from(i) * 0.01 + 0.003_7)
            .chain([0.0, -0.0, 1e-300, -1e-20, 709.78, 709.7, -708.39, -708.3])
            .collect();
        let mut out = vec![0.0; xs.len()];
        exp_block(&xs, &mut out);
        for (x, y) in xs.iter().zip(&out) {
            let e = x.exp();
            if e >= f64::MIN_POSITIVE {
                assert!(ulps(*y, e) <= 2.0, "exp({x}) = {y}, std {e}");
            } else {
                assert!((y - e).abs() <= 2.3e-308, "exp({x}) = {y}, std {e}");
            }
        }
        let mut edge = [0.0; 4];
        exp_block(&[-800.0, 800.0, f64::NAN, f64::NEG_INFINITY], &mut edge);
        assert_eq!(edge[0], 0.0);
        assert_eq!(edge[1], f64::INFINITY);
        assert!(edge[2].is_nan());
        assert_eq!(edge[3], 0.0);
    }

    #[test]
    fn the_fused_exp_is_within_two_ulp_of_the_standard_library() {
        let xs = (0..800_000).map(|i| -f64::from(i) * 0.000_9 - 1e-7 * f64::from(i % 7)).chain([
            0.0,
            -0.0,
            -1e-300,
            -1e-17,
            -0.346_573_590_279_972_6,
            -708.39,
            -708.396_418_532_264_1,
        ]);
        for x in xs {
            let (y, e) = (exp_lane_nonpositive_fused(x), x.exp());
            if e >= f64::MIN_POSITIVE {
                assert!(ulps(y, e) <= 2.0, "exp({x}) = {y}, std {e}");
            } else {
                assert!((y - e).abs() <= 2.3e-308, "exp({x}) = {y}, std {e}");
            }
        }
        for x in [-708.4, -1e6, f64::NEG_INFINITY] {
            assert_eq!(exp_lane_nonpositive_fused(x), 0.0, "exp({x})");
        }
    }

    #[test]
    fn ln_is_within_two_ulp_of_the_standard_library() {
        let xs: Vec<f64> = (1..200_000)
            .map(|i| f64::from(i) * 1e-3)
            .chain((-300..300).map(|e| 1.37 * 10f64.powi(e)))
            .chain([f64::MIN_POSITIVE, 1e-310, 5e-324, 1.0, f64::MAX])
            .collect();
        let mut out = vec![0.0; xs.len()];
        ln_block(&xs, &mut out);
        for (x, y) in xs.iter().zip(&out) {
            let e = x.ln();
            assert!(ulps(*y, e) <= 2.0 || (y - e).abs() < 4e-16, "ln({x}) = {y}, std {e}");
        }
        let mut edge = [0.0; 4];
        ln_block(&[0.0, -1.0, f64::INFINITY, f64::NAN], &mut edge);
        assert_eq!(edge[0], f64::NEG_INFINITY);
        assert!(edge[1].is_nan());
        assert_eq!(edge[2], f64::INFINITY);
        assert!(edge[3].is_nan());
    }
}
