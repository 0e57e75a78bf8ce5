//! Falloff functions used across the survey, of the normalised distance x = d/r.
//!
//! | falloff | formula for 0 ≤ x < 1 | beyond | where |
//! |---|---|---|---|
//! | [`Falloff::Cos2`] | cos²(πx/2) | 0 | eq. 12 (Twister) |
//! | [`Falloff::Poly`] | (1 − x²)^k | 0 | eq. 7–9 (ray deflectors, k = 2 and 4) |
//! | [`Falloff::Smooth`] | 1 − 10x³ + 15x⁴ − 6x⁵ | 0 | eq. 46 (sweepers' μ_λ; 1 for x ≤ 0) |
//! | [`Falloff::InversePower`] | 1 / (1 + x^l) | same | eq. 20 (SOFFD weights) |
//!
//! Each is 1 at x = 0 and decreasing. Eq. 46 as printed, 1 + x³(x(15 − 6x) − 10),
//! is the polynomial above; it is C² at both ends, and we define it as 1 for
//! x ≤ 0 (inside a tool), as the survey's text requires.

use crate::math::real::{cos, powf, powi, sin};

/// A falloff of the normalised distance x = d/r.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Falloff {
    /// cos²(πx/2) for x < 1, eq. 12.
    Cos2,
    /// (1 − x²)^k for x < 1, eq. 7–9.
    Poly {
        /// The exponent k (≥ 1).
        exponent: f64,
    },
    /// μ(x) = 1 − 10x³ + 15x⁴ − 6x⁵ for 0 < x < 1, 1 for x ≤ 0: eq. 46, C².
    Smooth,
    /// 1 / (1 + x^l), eq. 20; not compactly supported.
    InversePower {
        /// The exponent l (> 0).
        exponent: f64,
    },
}

impl Falloff {
    /// Checks the exponent.
    ///
    /// # Errors
    /// An exponent that is not finite, below 1 for `poly` or not positive for
    /// `inverse_power`.
    pub fn validate(&self) -> Result<(), crate::ParamError> {
        match *self {
            Self::Poly { exponent } if !(exponent.is_finite() && exponent >= 1.0) => {
                Err(crate::ParamError::out_of_range("exponent", exponent, "a finite number >= 1"))
            }
            Self::InversePower { exponent } if !(exponent.is_finite() && exponent > 0.0) => {
                Err(crate::ParamError::out_of_range("exponent", exponent, "a finite number > 0"))
            }
            _ => Ok(()),
        }
    }

    /// Whether the falloff is 0 for x ≥ 1.
    #[must_use]
    pub fn is_compact(&self) -> bool {
        !matches!(self, Self::InversePower { .. })
    }

    /// The value at x.
    #[inline(always)]
    #[must_use]
    pub fn value(&self, x: f64) -> f64 {
        match *self {
            Self::Cos2 => cos2(x),
            Self::Poly { exponent } => poly(x, exponent),
            Self::Smooth => mu(x),
            Self::InversePower { exponent } => 1.0 / (1.0 + powf(x.abs(), exponent)),
        }
    }

    /// The value at each entry of `x`, in place: [`Falloff::value`]'s bits,
    /// with the falloff chosen once for the block and a polynomial falloff's
    /// whole power taken by the same square-and-multiply steps as `powi`,
    /// each step across every lane, so that the loops vectorise.
    #[inline(always)]
    pub(crate) fn values(&self, x: &mut [f64]) {
        match *self {
            Self::Smooth => x.iter_mut().for_each(|v| *v = mu(*v)),
            Self::Poly { exponent } if exponent.fract() == 0.0 && (0.0..=16.0).contains(&exponent) => {
                const LANES: usize = 64;
                for block in x.chunks_mut(LANES) {
                    let mut base = [0.0; LANES];
                    for (b, v) in base.iter_mut().zip(block.iter()) {
                        *b = 1.0 - v * v;
                    }
                    let s = base;
                    let mut r = [1.0; LANES];
                    // powi's steps, `exponent` being the same for every lane.
                    let mut e = exponent as u32;
                    while e > 0 {
                        if e & 1 == 1 {
                            r.iter_mut().zip(&base).for_each(|(r, b)| *r *= b);
                        }
                        e >>= 1;
                        if e > 0 {
                            base.iter_mut().for_each(|b| *b *= *b);
                        }
                    }
                    for ((v, &sk), &rk) in block.iter_mut().zip(&s).zip(&r) {
                        *v = if sk <= 0.0 { 0.0 } else { rk };
                    }
                }
            }
            f => x.iter_mut().for_each(|v| *v = f.value(*v)),
        }
    }

    /// The derivative with respect to x.
    #[inline]
    #[must_use]
    pub fn derivative(&self, x: f64) -> f64 {
        match *self {
            Self::Cos2 => cos2_derivative(x),
            Self::Poly { exponent } => poly_derivative(x, exponent),
            Self::Smooth => mu_derivative(x),
            Self::InversePower { exponent } => {
                let a = x.abs();
                if a == 0.0 {
                    return 0.0;
                }
                let xl = powf(a, exponent);
                -exponent * xl / a / powi(1.0 + xl, 2) * x.signum()
            }
        }
    }
}

/// cos²(πx/2) for |x| < 1, 0 beyond (eq. 12).
#[inline]
#[must_use]
pub fn cos2(x: f64) -> f64 {
    if x.abs() >= 1.0 {
        0.0
    } else {
        let c = cos(std::f64::consts::FRAC_PI_2 * x);
        c * c
    }
}

/// d/dx cos²(πx/2) = −(π/2) sin(πx) for |x| < 1.
#[inline]
#[must_use]
pub fn cos2_derivative(x: f64) -> f64 {
    if x.abs() >= 1.0 {
        0.0
    } else {
        -std::f64::consts::FRAC_PI_2 * sin(std::f64::consts::PI * x)
    }
}

/// s^k, by multiplications when k is a small integer.
#[inline(always)]
fn pow(s: f64, k: f64) -> f64 {
    if k.fract() == 0.0 && (0.0..=16.0).contains(&k) {
        powi(s, k as i32)
    } else {
        powf(s, k)
    }
}

/// (1 − x²)^k for |x| < 1, 0 beyond (eq. 7–9).
#[inline(always)]
#[must_use]
pub fn poly(x: f64, k: f64) -> f64 {
    let s = 1.0 - x * x;
    if s <= 0.0 {
        0.0
    } else {
        pow(s, k)
    }
}

/// d/dx (1 − x²)^k = −2kx(1 − x²)^{k−1} for |x| < 1.
#[inline]
#[must_use]
pub fn poly_derivative(x: f64, k: f64) -> f64 {
    let s = 1.0 - x * x;
    if s <= 0.0 {
        0.0
    } else {
        -2.0 * k * x * pow(s, k - 1.0)
    }
}

/// μ of eq. 46: 1 for x ≤ 0, 1 − 10x³ + 15x⁴ − 6x⁵ for 0 < x < 1, 0 for x ≥ 1.
#[inline(always)]
#[must_use]
pub fn mu(x: f64) -> f64 {
    if x <= 0.0 {
        1.0
    } else if x >= 1.0 {
        0.0
    } else {
        1.0 + x * x * x * (x * (15.0 - 6.0 * x) - 10.0)
    }
}

/// dμ/dx = −30x²(1 − x)² for 0 < x < 1, 0 elsewhere.
#[inline]
#[must_use]
pub fn mu_derivative(x: f64) -> f64 {
    if x <= 0.0 || x >= 1.0 {
        0.0
    } else {
        let y = x * (1.0 - x);
        -30.0 * y * y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const ALL: [Falloff; 5] = [
        Falloff::Cos2,
        Falloff::Poly { exponent: 2.0 },
        Falloff::Poly { exponent: 4.0 },
        Falloff::Smooth,
        Falloff::InversePower { exponent: 3.0 },
    ];

    #[test]
    fn one_at_zero_and_zero_at_one_when_compact() {
        for f in ALL {
            assert!((f.value(0.0) - 1.0).abs() < 1e-15, "{f:?}");
            if f.is_compact() {
                assert_eq!(f.value(1.0), 0.0, "{f:?}");
                assert_eq!(f.value(1.5), 0.0, "{f:?}");
            }
        }
        assert!((Falloff::InversePower { exponent: 3.0 }.value(1.0) - 0.5).abs() < 1e-15);
    }

    /// The block values are `value`'s bits, for every falloff, whole and
    /// fractional exponents among them, inside, on and beyond the support,
    /// at block lengths that are and are not a multiple of the lanes.
    #[test]
    fn block_values_are_the_bits_of_value() {
        let falloffs = ALL.into_iter().chain([
            Falloff::Poly { exponent: 1.0 },
            Falloff::Poly { exponent: 7.0 },
            Falloff::Poly { exponent: 16.0 },
            Falloff::Poly { exponent: 2.5 },
            Falloff::Poly { exponent: 17.0 },
        ]);
        let xs: Vec<f64> =
            (0..301).map(|i| f64::from(i) * 0.004_1 - 0.1).chain([1.0, -1.0, 0.0, f64::NAN, 1e300]).collect();
        for f in falloffs {
            for len in [1, 63, 64, 65, xs.len()] {
                let mut v = xs[..len].to_vec();
                f.values(&mut v);
                for (x, v) in xs.iter().zip(&v) {
                    assert_eq!(v.to_bits(), f.value(*x).to_bits(), "{f:?} at {x}");
                }
            }
        }
    }

    #[test]
    fn mu_is_one_inside_and_antisymmetric_about_half() {
        assert_eq!(mu(-3.0), 1.0);
        for i in 0..=100 {
            let x = f64::from(i) / 100.0;
            assert!((mu(x) + mu(1.0 - x) - 1.0).abs() < 1e-14, "x = {x}");
        }
    }

    #[test]
    fn mu_is_c2_at_both_ends() {
        let h = 1e-4;
        for x in [0.0, 1.0] {
            let second = (mu(x + h) - 2.0 * mu(x) + mu(x - h)) / (h * h);
            assert!(second.abs() < 1e-2, "second derivative at {x}: {second}");
            assert!(mu_derivative(x + h).abs() < 1e-6);
        }
    }

    proptest! {
        #[test]
        fn derivative_matches_finite_difference(x in 0.01f64..0.99) {
            for f in ALL {
                let h = 1e-6;
                let fd = (f.value(x + h) - f.value(x - h)) / (2.0 * h);
                prop_assert!((f.derivative(x) - fd).abs() < 1e-6, "{:?} at {}", f, x);
            }
        }

        #[test]
        fn decreasing_and_in_unit_interval(a in 0.0f64..1.2, b in 0.0f64..1.2) {
            let (a, b) = (a.min(b), a.max(b));
            for f in ALL {
                prop_assert!(f.value(a) >= f.value(b) - 1e-15);
                prop_assert!((0.0..=1.0).contains(&f.value(a)));
            }
        }
    }
}
