//! Transcendental functions a block at a time, with the bits of the scalar
//! functions of [`super::real`]: each lane performs exactly the operations of
//! the scalar function's common path, written without branches so that the
//! compiler vectorises the loop (eight lanes under AVX-512, four under AVX2,
//! two at the x86-64 and wasm32 baselines); the lanes that need one of the
//! function's rare paths (zeros, infinities, NaNs, subnormals, the few
//! arguments whose rounding needs more precision) are then recomputed by the
//! scalar function. The results are the scalar function's, bit for bit, on
//! every target (tested against it).
//!
//! A length in these kernels is `length_squared().sqrt()`: glam's `length`
//! calls `libm`'s square root (glam's `libm` feature), out of line, which
//! keeps a loop from vectorising; the standard library's `sqrt` is one
//! instruction, and both are correctly rounded, so the bits are the same.
//!
//! Fused multiply-adds (`mul_add`) are correctly rounded everywhere: one
//! instruction under AVX2 and AVX-512, a correctly rounded software routine
//! at the baselines, so they round alike on every path.

use super::real;

/// Entries per block of the kernels that call these.
pub(crate) const BLOCK: usize = 64;

/// ∛x of every entry of `x`, into `out`: [`real::cbrt`]'s bits.
///
/// [`real::cbrt`] is the `libm` crate's port of CORE-MATH's correctly
/// rounded cube root (Sibidanov, 2021): a cubic guess on [1, 2], a cubic
/// Newton step, then a linear one in double-double arithmetic, rounded with
/// a test for the hard cases. Its common path is transcribed here operation
/// for operation; where it takes a rare path the lane is recomputed by it.
#[inline(always)]
#[allow(clippy::unreadable_literal)]
pub(crate) fn cbrt_block(x: &[f64], out: &mut [f64]) {
    // 2^(1/3), 2^(2/3).
    const ESCALE: [u64; 3] = [0x3ff0000000000000, 0x3ff428a2f98d728b, 0x3ff965fea53d6e3d];
    // c0 + c1 z + c2 z² + c3 z³ ≈ z^(1/3) on [1, 2].
    const C0: f64 = f64::from_bits(0x3fe1b0babccfef9c);
    const C1: f64 = f64::from_bits(0x3fe2c9a3e94d1da5);
    const C2: f64 = f64::from_bits(0xbfc4dc30b1a1ddba);
    const C3: f64 = f64::from_bits(0x3f97a8d3e4ec9b07);
    const U0: f64 = f64::from_bits(0x3fd5555555555555);
    const U1: f64 = f64::from_bits(0x3fcc71c71c71c71c);
    const SIG_MASK: u64 = (1 << 52) - 1;
    let mut rare = [false; BLOCK];
    for (x, out) in x.chunks(BLOCK).zip(out.chunks_mut(BLOCK)) {
        for ((&v, o), r) in x.iter().zip(out.iter_mut()).zip(rare.iter_mut()) {
            let hx = v.to_bits();
            let mant = hx & SIG_MASK;
            let sign = hx >> 63;
            let e0 = ((hx >> 52) & 0x7ff) as u32;
            // 0, ±∞, NaN and subnormals take the scalar path.
            let special = ((e0 + 1) & 0x7ff) < 2;
            let e = e0.wrapping_add(3072);
            let cvt1 = mant | (0x3ff << 52);
            let et = e / 3;
            let it = e % 3;
            let zz = f64::from_bits((cvt1 + (u64::from(it) << 52)) | (sign << 63));
            let escale = if it == 0 {
                ESCALE[0]
            } else if it == 1 {
                ESCALE[1]
            } else {
                ESCALE[2]
            };
            let isc = f64::from_bits(escale | (sign << 63));
            let z = f64::from_bits(cvt1);
            let rsc = if it == 0 {
                1.0
            } else if it == 1 {
                0.5
            } else {
                0.25
            };
            let rsc = if sign == 1 { -rsc } else { rsc };
            let rinv = 1.0 / z;
            let rr = rinv * rsc;
            let z2 = z * z;
            let c0 = C0 + z * C1;
            let c2 = C2 + z * C3;
            let mut y = c0 + z2 * c2;
            let y2 = y * y;
            let h = y2 * (y * rinv) - 1.0;
            y -= (h * y) * (U0 - U1 * h);
            y *= isc;
            let y2 = y * y;
            let y2l = y.mul_add(y, -y2);
            let y3 = y2 * y;
            let y3l = y.mul_add(y2, -y3) + y * y2l;
            let h = ((y3 - zz) + y3l) * rr;
            let dy = h * (y * U0);
            let y1 = y - dy;
            let dy = (y - y1) - dy;
            let ady = dy.abs();
            let ady0 = (ady - f64::from_bits(0x3ca0000000000000)).abs();
            let ady1 = (ady - (f64::from_bits(0x3cb0000000000000) + f64::from_bits(0x3ca0000000000000))).abs();
            let hard = ady0 < f64::from_bits(0x3b40000000000000) || ady1 < f64::from_bits(0x3b40000000000000);
            let cvt3 = y1.to_bits().wrapping_add(u64::from(et.wrapping_sub(342).wrapping_sub(1023)) << 52);
            let m0 = cvt3 << 30;
            let m1 = m0 >> 63;
            let tie = (m0 ^ m1) <= (1 << 30);
            *r = special | hard | tie;
            *o = f64::from_bits(cvt3);
        }
        for ((&v, o), &r) in x.iter().zip(out.iter_mut()).zip(&rare) {
            if r {
                *o = real::cbrt(v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Arguments of every kind: ordinary ones over many binades and both
    /// signs, perfect cubes, the hard cases' neighbourhoods, zeros,
    /// subnormals, infinities and NaN.
    fn arguments() -> Vec<f64> {
        let mut v = vec![0.0, -0.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, f64::MIN_POSITIVE, -f64::MAX, 1e-310];
        v.extend([f64::from_bits(0x4009b78223aa307c), f64::from_bits(0x401a202bfc89ddff), 1.0, -1.0, 8.0, 27.0]);
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..200_000 {
            // xorshift64*: random bit patterns, then random values of moderate size.
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            let r = state.wrapping_mul(0x2545_f491_4f6c_dd1d);
            v.push(f64::from_bits(r));
            v.push((r >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0);
            v.push(1.0 + (r >> 11) as f64 / (1u64 << 53) as f64 * 1e-3);
        }
        for k in -40..40 {
            let c = f64::from(k) * 0.25;
            v.push(c * c * c);
        }
        v
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    crate::math::simd::kernel!(
        /// [`cbrt_block`] compiled for the CPU.
        CbrtKernel<'a> { x: &'a [f64], out: &'a mut [f64] } => cbrt_block(x, out)
    );

    #[test]
    fn cbrt_block_has_the_bits_of_cbrt_on_every_path() {
        let x = arguments();
        let scalar: Vec<f64> = x.iter().map(|&v| real::cbrt(v)).collect();
        let mut wide = vec![0.0; x.len()];
        crate::math::simd::dispatch(CbrtKernel { x: &x, out: &mut wide });
        let mut base = vec![0.0; x.len()];
        crate::math::simd::at_baseline(|| crate::math::simd::dispatch(CbrtKernel { x: &x, out: &mut base }));
        let (s, w, b) = (bits(&scalar), bits(&wide), bits(&base));
        for i in 0..x.len() {
            assert_eq!(w[i], s[i], "cbrt({:e}) wide ({})", x[i], crate::math::simd::width());
            assert_eq!(b[i], s[i], "cbrt({:e}) at the baseline", x[i]);
        }
    }
}
