//! The transcendental functions of the library: one portable implementation
//! on every target, so that a deformation gives the same bits natively and in
//! a browser (WebAssembly).
//!
//! The standard library's `f64::sin`, `exp`, `ln`, `powf`, … call the
//! platform's C library (glibc on Linux, the system's on macOS and Windows) and
//! on `wasm32` a Rust port of musl's: each is accurate to about an ulp, but
//! they round differently now and then. One ulp matters here: the adaptive
//! surface (§3.2) splits and collapses edges by comparing lengths and angles
//! with thresholds, so one different bit can give a different mesh. These
//! functions are the `libm` crate's (the port of musl's that Rust's own
//! `compiler-builtins` uses), pure arithmetic on every target; glam and
//! nalgebra are built to use it too (their `libm` and `libm-force`
//! features). `clippy.toml` forbids the standard library's versions in the
//! project's code. `sqrt`, `abs`, `floor` and the like stay the standard
//! library's: IEEE 754 rounds them exactly everywhere.
//!
//! What it costs natively: `cargo bench -p spacewarp --bench real` compares
//! each function with the standard library's on this machine.

/// sin x.
#[inline]
#[must_use]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// cos x.
#[inline]
#[must_use]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// (sin x, cos x).
#[inline]
#[must_use]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// tan x.
#[inline]
#[must_use]
pub fn tan(x: f64) -> f64 {
    libm::tan(x)
}

/// arcsin x, in [−π/2, π/2].
#[inline]
#[must_use]
pub fn asin(x: f64) -> f64 {
    libm::asin(x)
}

/// arccos x, in [0, π].
#[inline]
#[must_use]
pub fn acos(x: f64) -> f64 {
    libm::acos(x)
}

/// arctan x, in [−π/2, π/2].
#[inline]
#[must_use]
pub fn atan(x: f64) -> f64 {
    libm::atan(x)
}

/// The angle of the point (x, y), in [−π, π] (the argument order of `f64::atan2`'s `y.atan2(x)`).
#[inline]
#[must_use]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// eˣ.
#[inline]
#[must_use]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// 2ˣ.
#[inline]
#[must_use]
pub fn exp2(x: f64) -> f64 {
    libm::exp2(x)
}

/// eˣ − 1, accurate near 0.
#[inline]
#[must_use]
pub fn exp_m1(x: f64) -> f64 {
    libm::expm1(x)
}

/// The natural logarithm.
#[inline]
#[must_use]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// ln(1 + x), accurate near 0.
#[inline]
#[must_use]
pub fn ln_1p(x: f64) -> f64 {
    libm::log1p(x)
}

/// log₂ x.
#[inline]
#[must_use]
pub fn log2(x: f64) -> f64 {
    libm::log2(x)
}

/// log₁₀ x.
#[inline]
#[must_use]
pub fn log10(x: f64) -> f64 {
    libm::log10(x)
}

/// xʸ.
#[inline]
#[must_use]
pub fn powf(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// xⁿ by repeated squaring: the same products in the same order on every
/// target (the standard library's `powi` is an LLVM intrinsic whose expansion
/// is the backend's choice).
#[inline(always)]
#[must_use]
pub fn powi(x: f64, n: i32) -> f64 {
    let mut base = x;
    let mut e = n.unsigned_abs();
    let mut r = 1.0;
    while e > 0 {
        if e & 1 == 1 {
            r *= base;
        }
        e >>= 1;
        if e > 0 {
            base *= base;
        }
    }
    if n < 0 {
        1.0 / r
    } else {
        r
    }
}

/// ∛x.
#[inline]
#[must_use]
pub fn cbrt(x: f64) -> f64 {
    libm::cbrt(x)
}

/// √(x² + y²) without overflow or underflow on the way.
#[inline]
#[must_use]
pub fn hypot(x: f64, y: f64) -> f64 {
    libm::hypot(x, y)
}

/// sinh x.
#[inline]
#[must_use]
pub fn sinh(x: f64) -> f64 {
    libm::sinh(x)
}

/// cosh x.
#[inline]
#[must_use]
pub fn cosh(x: f64) -> f64 {
    libm::cosh(x)
}

/// tanh x.
#[inline]
#[must_use]
pub fn tanh(x: f64) -> f64 {
    libm::tanh(x)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    /// Units in the last place between a and b.
    fn ulps(a: f64, b: f64) -> u64 {
        let key = |x: f64| {
            let i = x.to_bits() as i64;
            if i < 0 {
                i64::MIN - i
            } else {
                i
            }
        };
        key(a).abs_diff(key(b))
    }

    #[test]
    fn each_function_is_within_an_ulp_or_two_of_the_platforms() {
        // The platform's libm is an independent implementation: the two agree
        // to an ulp or two over a sweep of each domain.
        let mut worst = [0u64; 22];
        for i in 0..20_000 {
            let t = f64::from(i) / 20_000.0;
            let x = -50.0 + 100.0 * t;
            let pairs = [
                (sin(x), x.sin()),
                (cos(x), x.cos()),
                (sin_cos(x).0, x.sin()),
                (sin_cos(x).1, x.cos()),
                (tan(x * 0.03), (x * 0.03).tan()),
                (asin(2.0 * t - 1.0), (2.0 * t - 1.0).asin()),
                (acos(2.0 * t - 1.0), (2.0 * t - 1.0).acos()),
                (atan(x), x.atan()),
                (atan2(x, 3.0 - x), x.atan2(3.0 - x)),
                (exp(x * 0.1), (x * 0.1).exp()),
                (exp2(x * 0.1), (x * 0.1).exp2()),
                (exp_m1(x * 1e-3), (x * 1e-3).exp_m1()),
                (ln(t + 1e-9), (t + 1e-9).ln()),
                (ln_1p(t), t.ln_1p()),
                (log2(t + 1e-9), (t + 1e-9).log2()),
                (log10(t + 1e-9), (t + 1e-9).log10()),
                (powf(t * 4.0, x * 0.05), (t * 4.0).powf(x * 0.05)),
                (cbrt(x), x.cbrt()),
                (hypot(x, 1.0 - x), x.hypot(1.0 - x)),
                (sinh(x * 0.1), (x * 0.1).sinh()),
                (cosh(x * 0.1), (x * 0.1).cosh()),
                (tanh(x * 0.1), (x * 0.1).tanh()),
            ];
            for (k, (a, b)) in pairs.into_iter().enumerate() {
                worst[k] = worst[k].max(ulps(a, b));
            }
        }
        // log10, sinh and tanh are documented to about 2 ulps in both libraries.
        let mut bound = [1u64; 22];
        for k in [15, 19, 21] {
            bound[k] = 2;
        }
        assert!(worst.iter().zip(bound).all(|(&u, b)| u <= b), "worst ulps per function: {worst:?}");
    }

    #[test]
    fn powi_is_exact_where_the_products_are_and_inverts_for_negative_powers() {
        assert_eq!(powi(3.0, 0), 1.0);
        assert_eq!(powi(3.0, 5), 243.0);
        assert_eq!(powi(-2.0, 11), -2048.0);
        assert_eq!(powi(2.0, -3), 0.125);
        assert_eq!(powi(1.5, 2), 2.25);
        for n in -8..=8 {
            let x = 1.234_567;
            let r = powi(x, n);
            assert!((r - x.powf(f64::from(n))).abs() <= 4.0 * f64::EPSILON * r.abs(), "n = {n}");
        }
    }
}
