//! Kernels compiled for the widest vectors of the CPU they run on, in one
//! binary.
//!
//! [`dispatch`] runs a [`Kernel`] inside a function compiled with AVX-512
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
/// baseline. For the kernels whose AVX-512 code is slower here: the swirl's
/// block of sines and cosines (the rotate deflector and the swirl, 10–20 %
/// slower under AVX-512 on the AMD EPYC here, `spacewarp bench --recipe`).
#[inline(always)]
pub(crate) fn dispatch_avx2<K: Kernel>(kernel: K) -> K::Output {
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

/// Whether [`dispatch`] runs vector code wider than the baseline's here.
#[must_use]
pub fn wide() -> bool {
    width() != "baseline"
}

/// The instruction set that [`dispatch`] compiles kernels for on this CPU:
/// `"avx512"`, `"avx2"` or `"baseline"`.
#[must_use]
pub fn width() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if pulp::x86::V4::try_new().is_some() {
            return "avx512";
        }
        if pulp::x86::V3::try_new().is_some() {
            return "avx2";
        }
    }
    "baseline"
}
