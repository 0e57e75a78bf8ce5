//! Sines and cosines of a block of angles in a branch-free polynomial that the
//! compiler vectorises: the batch kernels of the twist and the bend compute
//! their angles per block of points, then these, then the map.
//!
//! The sine and cosine are fdlibm's kernels (minimax polynomials on
//! [−π/4, π/4], error below 1 ulp there) after a three-part Cody–Waite
//! reduction by π/2, accurate to a few ulps for |θ| < 10⁶; larger angles go
//! through `f64::sin_cos`. They are written here because the standard library's
//! `sin_cos` is a scalar call that the compiler cannot vectorise.

use crate::math::real;

/// Points per block of the batch kernels that use [`sin_cos_block`].
pub(crate) const BLOCK: usize = 64;

/// sin and cos of every entry of `theta`, written into `s` and `c`.
#[inline(always)]
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
pub(crate) fn sin_cos_block(theta: &[f64], s: &mut [f64], c: &mut [f64]) {
    const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17;
    const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
    const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
    const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    const C1: f64 = 4.166_666_666_666_660_190_37e-02;
    const C2: f64 = -1.388_888_888_887_410_957_49e-03;
    const C3: f64 = 2.480_158_728_947_672_941_78e-05;
    const C4: f64 = -2.755_731_435_139_066_330_35e-07;
    const C5: f64 = 2.087_572_321_298_174_827_90e-09;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    for ((&x, so), co) in theta.iter().zip(s.iter_mut()).zip(c.iter_mut()) {
        let q = (x * FRAC_2_PI).round();
        let r = ((x - q * PIO2_1) - q * PIO2_2) - q * PIO2_3;
        let z = r * r;
        let sr = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
        let cr = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
        // The quadrant q mod 4, as a float to keep the loop in one lane type.
        let n = q - 4.0 * (q * 0.25).floor();
        let odd = n == 1.0 || n == 3.0;
        let (a, b) = if odd { (cr, sr) } else { (sr, cr) };
        let sign_s = if n >= 2.0 { -1.0 } else { 1.0 };
        let sign_c = if n == 1.0 || n == 2.0 { -1.0 } else { 1.0 };
        *so = a * sign_s;
        *co = b * sign_c;
    }
    for ((&x, so), co) in theta.iter().zip(s.iter_mut()).zip(c.iter_mut()) {
        if x.is_nan() || x.abs() >= 1e6 {
            (*so, *co) = real::sin_cos(x);
        }
    }
}

/// sin and cos of one angle by the same arithmetic as [`sin_cos_block`], so
/// that a technique's single-point and batch paths agree bit for bit.
#[inline]
pub(crate) fn sin_cos(theta: f64) -> (f64, f64) {
    let (mut s, mut c) = ([0.0], [0.0]);
    sin_cos_block(&[theta], &mut s, &mut c);
    (s[0], c[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_matches_the_standard_library() {
        let xs: Vec<f64> = (-20_000..20_000)
            .map(|i| f64::from(i) * 0.013_7)
            .chain([0.0, -0.0, 1e7, -3e9, std::f64::consts::PI])
            .collect();
        let mut s = vec![0.0; xs.len()];
        let mut c = vec![0.0; xs.len()];
        sin_cos_block(&xs, &mut s, &mut c);
        for ((x, s), c) in xs.iter().zip(&s).zip(&c) {
            let (es, ec) = x.sin_cos();
            assert!((s - es).abs() < 4e-16 * (1.0 + x.abs() * 1e-3), "sin {x}: {s} vs {es}");
            assert!((c - ec).abs() < 4e-16 * (1.0 + x.abs() * 1e-3), "cos {x}: {c} vs {ec}");
        }
    }
}
