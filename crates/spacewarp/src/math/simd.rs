//! Kernels compiled for the widest vectors of the CPU they run on, in one
//! binary.
//!
//! The crate's `dispatch` runs a `Kernel` inside a function compiled with AVX-512
//! enabled (the `pulp` crate's `x86::V4`) where the CPU has it, else with
//! AVX2 and FMA (`x86::V3`), else as it is: chosen at run time by CPU
//! detection. The kernel's code (and every `#[inline(always)]` function it
//! calls) is then vectorised eight or four doubles wide instead of two, with
//! 32 vector registers under AVX-512 instead of 16 (the batch FFD's Horner
//! chains spill fewer: 1.2–1.6× faster than with AVX2 on the AMD EPYC here,
//! whose AVX-512 units are as wide as its AVX2 ones). Only the width changes, never the
//! arithmetic: Rust does not fuse a multiply and an add unless asked
//! (`mul_add`, which is correctly rounded everywhere), so a dispatched kernel
//! gives the same bits as the baseline one, and as the browser's wasm32 build
//! (tests compare them). `pulp` keeps the `unsafe` of target features inside
//! it, behind a safe API.
//!
//! Written with `pulp` rather than `std::arch` intrinsics: the kernels stay
//! plain Rust that LLVM vectorises, one source for every instruction set.

/// A kernel that [`dispatch`] compiles for the CPU: its `run` must be
/// `#[inline(always)]`, and so must what it calls, or that code runs at the
/// baseline. (A closure would not do: LLVM does not inline it into the
/// function with the wider target features.)
pub(crate) trait Kernel {
    /// What the kernel returns.
    type Output;
    /// The kernel's body.
    fn run(self) -> Self::Output;
}

#[cfg(target_arch = "x86_64")]
struct Wide<K>(K);

#[cfg(target_arch = "x86_64")]
impl<K: Kernel> pulp::WithSimd for Wide<K> {
    type Output = K::Output;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> K::Output {
        self.0.run()
    }
}

/// Runs `kernel` compiled for AVX-512, else AVX2 + FMA, where the CPU has
/// them (x86-64), else at the baseline.
#[inline(always)]
pub(crate) fn dispatch<K: Kernel>(kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if !forced_baseline() {
        if let Some(simd) = pulp::x86::V4::try_new() {
            return pulp::Simd::vectorize(simd, Wide(kernel));
        }
    }
    dispatch_avx2(kernel)
}

/// [`dispatch`] without AVX-512: AVX2 + FMA where the CPU has them, else the
/// baseline (the swirl took this path while its AVX-512 code was slower; it
/// gathers the points that turn now, and is faster under AVX-512).
#[inline(always)]
fn dispatch_avx2<K: Kernel>(kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if !forced_baseline() {
        if let Some(simd) = pulp::x86::V3::try_new() {
            return pulp::Simd::vectorize(simd, Wide(kernel));
        }
    }
    kernel.run()
}

/// Whether a test asked for the baseline on this thread ([`at_baseline`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn forced_baseline() -> bool {
    #[cfg(test)]
    {
        BASELINE.with(std::cell::Cell::get)
    }
    #[cfg(not(test))]
    {
        false
    }
}

#[cfg(test)]
thread_local! {
    static BASELINE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f` with [`dispatch`] at the baseline on this thread, whatever the
/// CPU: the reference that tests compare the wide kernels with.
#[cfg(test)]
pub(crate) fn at_baseline<R>(f: impl FnOnce() -> R) -> R {
    BASELINE.with(|b| b.set(true));
    let r = f();
    BASELINE.with(|b| b.set(false));
    r
}

/// Checks that `f`'s chunk kernel gives the same bits dispatched (wide where
/// the CPU has AVX2) and at the baseline, on `points`.
#[cfg(test)]
pub(crate) fn check_same_bits(f: &dyn crate::Deformation, points: &[glam::DVec3]) {
    let mut wide = points.to_vec();
    f.apply_chunk(&mut wide);
    let mut base = points.to_vec();
    at_baseline(|| f.apply_chunk(&mut base));
    let bits = |v: &[glam::DVec3]| v.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&wide), bits(&base), "{f:?}: the wide kernel differs from the baseline (wide: {})", self::width());
    assert_ne!(bits(&wide), bits(points), "{f:?} moved nothing: the check proves nothing");
}

/// Checks that `f`'s chunk kernel gives each point the bits of `apply`, and
/// the same bits on every SIMD path ([`check_same_bits`]).
#[cfg(test)]
pub(crate) fn check_chunk_is_apply(f: &dyn crate::Deformation, points: &[glam::DVec3]) {
    let mut chunk = points.to_vec();
    f.apply_chunk(&mut chunk);
    for (p, q) in points.iter().zip(&chunk) {
        let one = f.apply(*p);
        assert_eq!(one.to_array().map(f64::to_bits), q.to_array().map(f64::to_bits), "{f:?} at {p}");
    }
    check_same_bits(f, points);
}

/// Defines a [`Kernel`]: a struct of borrowed arguments and its body.
macro_rules! kernel {
    ($(#[$m:meta])* $name:ident<$lt:lifetime> { $($field:ident : $ty:ty),* $(,)? } => $body:expr) => {
        $(#[$m])*
        struct $name<$lt> { $($field: $ty),* }
        impl<$lt> $crate::math::simd::Kernel for $name<$lt> {
            type Output = ();
            #[inline(always)]
            fn run(self) {
                let Self { $($field),* } = self;
                $body
            }
        }
    };
}
pub(crate) use kernel;

/// Whether the crate's `dispatch` runs vector code wider than the baseline's here.
#[must_use]
pub fn wide() -> bool {
    width() != "baseline"
}

/// The instruction set that the crate's `dispatch` compiles kernels for on this CPU:
/// `"avx512"`, `"avx2"` or `"baseline"`.
#[must_use]
pub fn width() -> &'static str {
    if avx512() {
        return "avx512";
    }
    #[cfg(target_arch = "x86_64")]
    {
        if pulp::x86::V3::try_new().is_some() {
            return "avx2";
        }
    }
    "baseline"
}

/// Whether [`dispatch`] runs AVX-512 code here (a cached CPU check): for the
/// kernels whose block size depends on the register count.
#[must_use]
pub(crate) fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        pulp::x86::V4::try_new().is_some()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Copies `src` into `dst` (the shorter's length) bypassing the caches where
/// the CPU can (x86-64's non-temporal stores, SSE2's `movntpd`, which every
/// x86-64 CPU has), elsewhere by a plain copy: for an output written once and
/// not read again soon, such as a deformed copy of a large array. A plain
/// store first reads each cache line it writes; on a memory-bound kernel
/// that read is a third of the traffic of deforming into a new array.
///
/// The one `unsafe` of the crate (the workspace denies it elsewhere): raw
/// pointer loads and stores that `std::arch` offers no safe form of.
pub fn stream_copy(dst: &mut [f64], src: &[f64]) {
    let n = dst.len().min(src.len());
    let (dst, src) = (&mut dst[..n], &src[..n]);
    #[cfg(target_arch = "x86_64")]
    {
        use core::arch::x86_64::{_mm_loadu_pd, _mm_sfence, _mm_stream_pd};
        // movntpd needs 16-byte aligned addresses: the first value plainly when dst starts off them
        // (an f64 is 8-byte aligned, so one value reaches the boundary).
        let head = usize::from((dst.as_ptr() as usize) % 16 != 0).min(n);
        let (dst_head, dst_body) = dst.split_at_mut(head);
        let (src_head, src_body) = src.split_at(head);
        dst_head.copy_from_slice(src_head);
        if (dst_body.as_ptr() as usize) % 16 != 0 {
            dst_body.copy_from_slice(src_body);
            return;
        }
        let mut pairs = dst_body.chunks_exact_mut(2);
        let mut from = src_body.chunks_exact(2);
        for (d, s) in (&mut pairs).zip(&mut from) {
            #[allow(unsafe_code)]
            // SAFETY: `s` and `d` are slices of exactly 2 f64 (chunks_exact), so the 16-byte
            // unaligned load reads only `s` and the 16-byte store writes only `d`; `d` is 16-byte
            // aligned (dst_body starts at a 16-byte boundary, checked above, and every chunk is 16
            // bytes long).
            // SSE2 is part of the x86-64 baseline.
            unsafe {
                _mm_stream_pd(d.as_mut_ptr(), _mm_loadu_pd(s.as_ptr()));
            }
        }
        pairs.into_remainder().copy_from_slice(from.remainder());
        #[allow(unsafe_code)]
        // SAFETY: a store fence has no operands; SSE is part of the x86-64 baseline. Non-temporal
        // stores are weakly ordered: they are fenced before anything else reads the output.
        unsafe {
            _mm_sfence();
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    dst.copy_from_slice(src);
}

#[cfg(test)]
mod tests {
    /// The streamed copy writes exactly the source, at every start (aligned
    /// to 16 bytes or not) and every length (even, odd, none), and nothing
    /// past the shorter slice.
    #[test]
    fn a_streamed_copy_equals_a_plain_one() {
        let src: Vec<f64> = (0..1000).map(|i| f64::from(i) * 0.37 - 11.0).collect();
        for offset in 0..4 {
            for len in [0, 1, 2, 3, 7, 8, 64, 501, 996] {
                let mut dst = vec![f64::NAN; 1000];
                let (s, d) = (&src[offset..offset + len], &mut dst[offset..offset + len + 1]);
                super::stream_copy(d, s);
                for k in 0..len {
                    assert_eq!(dst[offset + k].to_bits(), src[offset + k].to_bits(), "offset {offset}, len {len}, {k}");
                }
                // The destination's extra value (past the source's length) is left alone.
                assert!(dst[offset + len].is_nan(), "offset {offset}, len {len}");
                assert!(dst[..offset].iter().all(|v| v.is_nan()));
            }
        }
    }
}
