//! The one-dimensional bases of tensor-product lattices (survey §2.4.1).
//!
//! * **Bernstein** (Sederberg–Parry, eq. 22): with n control points along an
//!   axis, the n polynomials B_i^{n−1}(u) = C(n−1, i) uⁱ (1−u)^{n−1−i} on [0, 1].
//!   Every control vector reaches the whole lattice.
//! * **Uniform B-splines** of degree d (Griessmair–Purgathofer): n ≥ d + 1
//!   control points, clamped uniform knots (d + 1 zeros, the n − d spans of
//!   [0, 1] of equal length, d + 1 ones). Control point i reaches only
//!   [t_i, t_{i+d+1}]: at most d + 1 spans. With n = d + 1 the basis is the
//!   Bernstein basis of degree d.
//!
//! Both are non-negative partitions of unity with linear precision: placing the
//! control points at the Greville abscissae ξ_i = (t_{i+1} + … + t_{i+d}) / d
//! (for Bernstein ξ_i = i / (n − 1)) reproduces the identity, which is what the
//! "move the control points" interface needs. Their derivative is a
//! non-negative combination of the differences of consecutive coefficients,
//! which the foldover test of [`super::foldover`] relies on.

use crate::math::real::powi;
use crate::ParamError;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The most control points a lattice may have (2^22, about 100 MB of vectors):
/// larger ones are refused rather than exhausting memory.
pub const MAX_CONTROL_POINTS: usize = 1 << 22;

/// The number of control points of a lattice of `counts`, if at most
/// [`MAX_CONTROL_POINTS`].
pub(crate) fn checked_total([a, b, c]: [usize; 3]) -> Result<usize, ParamError> {
    a.checked_mul(b).and_then(|x| x.checked_mul(c)).filter(|&n| n <= MAX_CONTROL_POINTS).ok_or_else(|| {
        ParamError::invalid(
            "control_points",
            format!("a lattice of {a}×{b}×{c} control points is too large (at most {MAX_CONTROL_POINTS})"),
        )
    })
}

/// The largest number of basis functions non-zero at a point (degree + 1).
pub const MAX_ORDER: usize = 16;

/// The basis of a lattice, along all three axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Basis {
    /// Bernstein polynomials of degree (control points − 1), eq. 22.
    Bernstein,
    /// Clamped uniform B-splines of this degree (≥ 1).
    BSpline {
        /// The polynomial degree of every span.
        degree: usize,
    },
}

impl Basis {
    /// The three axis bases of a lattice with `counts` control points.
    ///
    /// # Errors
    /// Too few or too many control points for the basis, or a degree out of range;
    /// the field is `control_points[axis]` or `degree`. A lattice of more than
    /// [`MAX_CONTROL_POINTS`] in all is refused (field
    /// `control_points`) before any axis's knots are made.
    pub fn axes(self, counts: [usize; 3]) -> Result<[AxisBasis; 3], ParamError> {
        checked_total(counts)?;
        let make = |axis: usize| {
            match self {
                Self::Bernstein => AxisBasis::bernstein(counts[axis]),
                Self::BSpline { degree } => AxisBasis::bspline(counts[axis], degree),
            }
            .map_err(|e| e.at(&format!("control_points[{axis}]")))
        };
        Ok([make(0)?, make(1)?, make(2)?])
    }
}

/// The basis functions along one axis.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisBasis {
    n: usize,
    degree: usize,
    /// Clamped uniform knots t_0 … t_{n+d}; empty for Bernstein.
    knots: Vec<f64>,
}

/// The basis functions that are non-zero at one parameter, and their slopes.
#[derive(Clone, Copy, Debug)]
pub struct Values {
    /// Index of the first non-zero function.
    pub first: usize,
    /// How many are non-zero (degree + 1).
    pub len: usize,
    /// Their values, `value[a]` for function `first + a`.
    pub value: [f64; MAX_ORDER],
    /// Their derivatives with respect to the parameter.
    pub slope: [f64; MAX_ORDER],
}

impl AxisBasis {
    /// Bernstein polynomials for `n` control points (1 ≤ n ≤ [`MAX_ORDER`]).
    ///
    /// # Errors
    /// `n` out of range.
    pub fn bernstein(n: usize) -> Result<Self, ParamError> {
        if !(1..=MAX_ORDER).contains(&n) {
            return Err(ParamError::out_of_range(
                "",
                n as f64,
                format!("1 to {MAX_ORDER} control points for the Bernstein basis (use B-splines for more)"),
            ));
        }
        Ok(Self { n, degree: n - 1, knots: Vec::new() })
    }

    /// Clamped uniform B-splines of `degree` for `n` control points.
    ///
    /// # Errors
    /// A degree of 0 or above [`MAX_ORDER`] − 1, or fewer than degree + 1 points.
    pub fn bspline(n: usize, degree: usize) -> Result<Self, ParamError> {
        if !(1..MAX_ORDER).contains(&degree) {
            return Err(ParamError::out_of_range("degree", degree as f64, format!("1 to {}", MAX_ORDER - 1)));
        }
        if n < degree + 1 {
            return Err(ParamError::out_of_range(
                "",
                n as f64,
                format!("at least degree + 1 = {} control points", degree + 1),
            ));
        }
        let spans = (n - degree) as f64;
        let knots = (0..=n + degree)
            .map(|i| {
                if i <= degree {
                    0.0
                } else if i >= n {
                    1.0
                } else {
                    (i - degree) as f64 / spans
                }
            })
            .collect();
        Ok(Self { n, degree, knots })
    }

    /// Number of control points.
    #[must_use]
    pub fn count(&self) -> usize {
        self.n
    }

    /// Polynomial degree.
    #[must_use]
    pub fn degree(&self) -> usize {
        self.degree
    }

    /// Whether this is the Bernstein basis.
    #[must_use]
    pub fn is_bernstein(&self) -> bool {
        self.knots.is_empty()
    }

    /// The parameter interval where function `i` is non-zero.
    #[must_use]
    pub fn support(&self, i: usize) -> (f64, f64) {
        if self.is_bernstein() {
            (0.0, 1.0)
        } else {
            (self.knots[i], self.knots[i + self.degree + 1])
        }
    }

    /// The Greville abscissa of control point `i`: where it sits at rest.
    #[must_use]
    pub fn greville(&self, i: usize) -> f64 {
        if self.degree == 0 {
            0.0
        } else if self.is_bernstein() {
            i as f64 / self.degree as f64
        } else {
            self.knots[i + 1..=i + self.degree].iter().sum::<f64>() / self.degree as f64
        }
    }

    /// Number of polynomial spans (1 for Bernstein).
    #[must_use]
    pub fn spans(&self) -> usize {
        self.n - self.degree
    }

    /// The first control point active in span `s` (the span has degree + 1).
    #[must_use]
    pub fn span_first(&self, s: usize) -> usize {
        if self.is_bernstein() {
            0
        } else {
            s
        }
    }

    /// The span that holds parameter `u` (clamped to [0, 1]).
    #[must_use]
    pub fn span_of(&self, u: f64) -> usize {
        if self.is_bernstein() {
            return 0;
        }
        let spans = self.spans();
        // Truncation towards zero is the floor for u >= 0.
        ((u.clamp(0.0, 1.0) * spans as f64) as usize).min(spans - 1)
    }

    /// The span that holds `u` and the parameter within it, σ ∈ [0, 1].
    #[inline]
    #[must_use]
    pub fn span_local(&self, u: f64) -> (usize, f64) {
        let s = self.span_of(u);
        (s, u * self.spans() as f64 - s as f64)
    }

    /// The active functions of span `s` in the power basis of σ, the
    /// parameter within the span: `m[a][e]` is the coefficient of σ^e in
    /// function `span_first(s) + a`, for e ≤ degree. Found by interpolation at
    /// degree + 1 equally spaced σ (exact up to rounding for polynomials).
    #[must_use]
    pub fn power_form(&self, s: usize) -> [[f64; MAX_ORDER]; MAX_ORDER] {
        let k = self.degree + 1;
        let h = 1.0 / self.spans() as f64;
        let mut out = [[0.0; MAX_ORDER]; MAX_ORDER];
        if k == 1 {
            out[0][0] = 1.0;
            return out;
        }
        // Vandermonde system A·M = V at σ_m = m / degree, solved by LU.
        let sigma = |m: usize| m as f64 / self.degree as f64;
        let a = nalgebra::DMatrix::from_fn(k, k, |m, e| powi(sigma(m), e as i32));
        let v = nalgebra::DMatrix::from_fn(k, k, |m, f| {
            let w = self.eval((s as f64 + sigma(m)) * h);
            // At the span's right end eval may report the next span: align by index.
            let idx = self.span_first(s) + f;
            if idx >= w.first && idx < w.first + w.len {
                w.value[idx - w.first]
            } else {
                0.0
            }
        });
        if let Some(m) = a.lu().solve(&v) {
            for (f, row) in out.iter_mut().enumerate().take(k) {
                for (e, c) in row.iter_mut().enumerate().take(k) {
                    *c = m[(e, f)];
                }
            }
        }
        out
    }

    /// The coefficient c_i > 0 with d/du Σ N_i q_i = Σ_{i ≥ 1} c_i N_{i,d−1}(u) (q_i − q_{i−1}):
    /// the derivative as a non-negative combination of differences.
    #[must_use]
    pub fn difference_weight(&self, i: usize) -> f64 {
        if self.is_bernstein() {
            self.degree as f64
        } else {
            self.degree as f64 / (self.knots[i + self.degree] - self.knots[i])
        }
    }

    /// The non-zero functions at `u` ∈ [0, 1] and their slopes.
    #[must_use]
    pub fn eval(&self, u: f64) -> Values {
        let mut out = Values { first: 0, len: self.degree + 1, value: [0.0; MAX_ORDER], slope: [0.0; MAX_ORDER] };
        if self.is_bernstein() {
            bernstein(self.degree, u, &mut out);
        } else {
            let s = self.degree + self.span_of(u);
            out.first = s - self.degree;
            self.cox_de_boor(s, u, &mut out);
        }
        out
    }

    /// Algorithm A2.2 of Piegl–Tiller with the first derivative from the
    /// degree d − 1 functions.
    fn cox_de_boor(&self, s: usize, u: f64, out: &mut Values) {
        let (d, t) = (self.degree, &self.knots);
        let mut left = [0.0; MAX_ORDER];
        let mut right = [0.0; MAX_ORDER];
        let n = &mut out.value;
        n[0] = 1.0;
        let mut lower = [0.0; MAX_ORDER];
        for j in 1..=d {
            if j == d {
                lower[..d].copy_from_slice(&n[..d]);
            }
            left[j] = u - t[s + 1 - j];
            right[j] = t[s + j] - u;
            let mut saved = 0.0;
            for r in 0..j {
                let temp = n[r] / (right[r + 1] + left[j - r]);
                n[r] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            n[j] = saved;
        }
        // N'_{i,d} = c_i N_{i,d−1} − c_{i+1} N_{i+1,d−1}; lower[r] is N_{s−d+1+r, d−1}.
        let first = s - d;
        for r in 0..=d {
            let i = first + r;
            let a = if r >= 1 { self.difference_weight(i) * lower[r - 1] } else { 0.0 };
            let b = if r < d { self.difference_weight(i + 1) * lower[r] } else { 0.0 };
            out.slope[r] = a - b;
        }
    }
}

/// Bernstein polynomials of `degree` at `u` by the de Casteljau recurrence
/// B_i^m = (1 − u) B_i^{m−1} + u B_{i−1}^{m−1}, slopes from degree − 1.
fn bernstein(degree: usize, u: f64, out: &mut Values) {
    let b = &mut out.value;
    b[0] = 1.0;
    let raise = |b: &mut [f64; MAX_ORDER], m: usize| {
        for i in (1..=m).rev() {
            b[i] = (1.0 - u) * b[i] + u * b[i - 1];
        }
        b[0] *= 1.0 - u;
    };
    for m in 1..degree {
        raise(b, m);
    }
    if degree >= 1 {
        let d = degree as f64;
        for i in 0..=degree {
            let a = if i >= 1 { b[i - 1] } else { 0.0 };
            let c = if i < degree { b[i] } else { 0.0 };
            out.slope[i] = d * (a - c);
        }
        raise(b, degree);
    }
}

/// The basis of a lattice, by name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BasisName {
    /// Bernstein polynomials (Sederberg–Parry, PyGeM): every control point reaches everywhere.
    #[default]
    Bernstein,
    /// Clamped uniform B-splines of `degree` (Griessmair–Purgathofer): local control.
    Bspline,
}

impl BasisName {
    /// The basis, with `degree` for B-splines.
    #[must_use]
    pub fn with_degree(self, degree: usize) -> Basis {
        match self {
            Self::Bernstein => Basis::Bernstein,
            Self::Bspline => Basis::BSpline { degree },
        }
    }
}

pub(crate) fn default_degree() -> usize {
    3
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binomial(n: usize, k: usize) -> f64 {
        (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
    }

    #[test]
    fn bernstein_matches_the_closed_form_and_its_derivative() {
        for n in 1..=8 {
            let b = AxisBasis::bernstein(n).unwrap();
            for k in 0..=20 {
                let u = f64::from(k) / 20.0;
                let v = b.eval(u);
                let d = n - 1;
                for i in 0..n {
                    let exact = binomial(d, i) * u.powi(i as i32) * (1.0 - u).powi((d - i) as i32);
                    assert!((v.value[i] - exact).abs() < 1e-14, "n {n} i {i} u {u}");
                    let h = 1e-6;
                    let f = |x: f64| binomial(d, i) * x.powi(i as i32) * (1.0 - x).powi((d - i) as i32);
                    let fd = (f(u + h) - f(u - h)) / (2.0 * h);
                    assert!((v.slope[i] - fd).abs() < 1e-6, "slope n {n} i {i} u {u}: {} vs {fd}", v.slope[i]);
                }
            }
        }
    }

    #[test]
    fn bsplines_partition_unity_and_differentiate() {
        for degree in 1..=5 {
            for n in degree + 1..degree + 6 {
                let b = AxisBasis::bspline(n, degree).unwrap();
                for k in 0..=97 {
                    let u = f64::from(k) / 97.0;
                    let v = b.eval(u);
                    let sum: f64 = v.value[..v.len].iter().sum();
                    assert!((sum - 1.0).abs() < 1e-13, "d {degree} n {n} u {u} sum {sum}");
                    assert!(v.value[..v.len].iter().all(|&x| x >= -1e-15));
                    // Linear precision at the Greville abscissae.
                    let x: f64 = (0..v.len).map(|a| v.value[a] * b.greville(v.first + a)).sum();
                    assert!((x - u).abs() < 1e-13, "linear precision d {degree} n {n} u {u}: {x}");
                    // Slopes against central differences of the full function values.
                    let h = 1e-6;
                    if u > h && u < 1.0 - h {
                        let full = |x: f64| {
                            let w = b.eval(x);
                            let mut all = vec![0.0; n];
                            for a in 0..w.len {
                                all[w.first + a] = w.value[a];
                            }
                            all
                        };
                        let (p, m) = (full(u + h), full(u - h));
                        for a in 0..v.len {
                            let i = v.first + a;
                            let fd = (p[i] - m[i]) / (2.0 * h);
                            assert!((v.slope[a] - fd).abs() < 1e-5 * (1.0 + fd.abs()), "d {degree} n {n} u {u} i {i}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_single_span_bspline_is_the_bernstein_basis() {
        for d in 1..=6 {
            let (s, b) = (AxisBasis::bspline(d + 1, d).unwrap(), AxisBasis::bernstein(d + 1).unwrap());
            for k in 0..=10 {
                let u = f64::from(k) / 10.0;
                let (x, y) = (s.eval(u), b.eval(u));
                for i in 0..=d {
                    assert!((x.value[i] - y.value[i]).abs() < 1e-14);
                    assert!((x.slope[i] - y.slope[i]).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn the_power_form_reproduces_the_functions() {
        for b in
            [AxisBasis::bernstein(4).unwrap(), AxisBasis::bspline(7, 3).unwrap(), AxisBasis::bspline(5, 2).unwrap()]
        {
            for s in 0..b.spans() {
                let m = b.power_form(s);
                for k in 0..=16 {
                    let sigma = f64::from(k) / 16.0;
                    let u = (s as f64 + sigma) / b.spans() as f64;
                    let (span, local) = b.span_local(u);
                    if span != s {
                        continue;
                    }
                    assert!((local - sigma).abs() < 1e-14);
                    let w = b.eval(u);
                    for (f, row) in m.iter().enumerate().take(b.degree() + 1) {
                        let poly: f64 = (0..=b.degree()).map(|e| row[e] * sigma.powi(e as i32)).sum();
                        assert!((poly - w.value[b.span_first(s) + f - w.first]).abs() < 1e-13);
                    }
                }
            }
        }
    }

    #[test]
    fn bad_sizes_are_refused() {
        assert!(AxisBasis::bernstein(0).is_err());
        assert!(AxisBasis::bernstein(MAX_ORDER + 1).is_err());
        assert!(AxisBasis::bspline(3, 3).is_err());
        assert!(AxisBasis::bspline(5, 0).is_err());
        assert!(Basis::BSpline { degree: 3 }.axes([4, 3, 4]).unwrap_err().field().starts_with("control_points[1]"));
    }
}
