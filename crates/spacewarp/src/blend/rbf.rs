//! Radial basis function interpolation of control points (the global relative
//! of scodef, survey §2.5.2; the RBF morphing of PyGeM and of CFD mesh
//! morphing).
//!
//! Control points X_i move to Y_i. The map is
//!
//! f(x) = Σ_i W_i φ(‖x − X_i‖) + c + Qᵀ x
//!
//! with the kernel weights W_i, the constant c and the linear part Q solved from
//! the (n + 4)-square system
//!
//! ```text
//! [ Φ   1  X ] [ W  ]   [ Y ]
//! [ 1ᵀ  0  0 ] [ c  ] = [ 0 ]
//! [ Xᵀ  0  0 ] [ Qᵀ ]   [ 0 ]
//! ```
//!
//! Φ_ab = φ(‖X_a − X_b‖), so f(X_i) = Y_i exactly and an affine motion of the
//! control points is reproduced exactly by the affine part. This is PyGeM's
//! `RBF` (positions in, positions out), solved by LU with partial pivoting as
//! numpy's `solve` is; unlike scodef, f is not the identity anywhere in
//! general, so it has no support.
//!
//! The six kernels are PyGeM's, with the same names, radius r and exponent k
//! (`extra_parameter`). The Jacobian is analytic: J = Σ_i W_i ∇φ_iᵀ + Qᵀ.

use crate::error::points;
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::outer;
use crate::math::real::{exp, ln, powf, powi};
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The most control points an RBF takes: the solve is cubic in their number.
pub const MAX_RBF_POINTS: usize = 4000;

/// A radial kernel φ(d), by PyGeM's names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RbfKernel {
    /// exp(−d²/r²).
    Gaussian,
    /// √(d² + r²).
    MultiQuadratic,
    /// 1 / √(d² + r²).
    InverseMultiQuadratic,
    /// (d/r)^k ln(d/r), 0 at d = 0.
    ThinPlate {
        /// The exponent k (PyGeM's default 2).
        k: f64,
    },
    /// max(1 − d/r, 0)⁴ (4d/r + 1), compactly supported and C².
    BeckertWendland,
    /// (d/r)^k for odd k, (d/r)^k ln(d/r) for even k (0 at d = 0).
    Polyharmonic {
        /// The exponent k, a positive integer (PyGeM's default 2).
        k: u32,
    },
}

impl RbfKernel {
    /// φ(d) and φ′(d) for the radius r.
    #[inline]
    #[must_use]
    pub fn eval(self, d: f64, r: f64) -> (f64, f64) {
        match self {
            Self::Gaussian => {
                let v = exp(-(d * d) / (r * r));
                (v, -2.0 * d / (r * r) * v)
            }
            Self::MultiQuadratic => {
                let v = (d * d + r * r).sqrt();
                (v, d / v)
            }
            Self::InverseMultiQuadratic => {
                let s = d * d + r * r;
                let v = 1.0 / s.sqrt();
                (v, -d * v / s)
            }
            Self::ThinPlate { k } => log_power(d / r, k, r),
            Self::BeckertWendland => {
                let a = d / r;
                if a >= 1.0 {
                    (0.0, 0.0)
                } else {
                    let m = 1.0 - a;
                    let m3 = m * m * m;
                    (m3 * m * (4.0 * a + 1.0), -20.0 * a * m3 / r)
                }
            }
            Self::Polyharmonic { k } => {
                let a = d / r;
                if k % 2 == 1 {
                    let p = powi(a, k as i32 - 1);
                    (p * a, f64::from(k) * p / r)
                } else {
                    log_power(a, f64::from(k), r)
                }
            }
        }
    }
}

/// a^k ln a and its derivative in d = a r, both 0 at a = 0.
fn log_power(a: f64, k: f64, r: f64) -> (f64, f64) {
    if a <= 0.0 {
        return (0.0, 0.0);
    }
    let p = powf(a, k - 1.0);
    let l = ln(a);
    (p * a * l, p * (k * l + 1.0) / r)
}

/// Control points and their images: at least one, as many images as points,
/// at most `max`, all finite (fields `original`, `deformed`, `original[i]`, …).
pub(crate) fn check_pairs(original: &[DVec3], deformed: &[DVec3], max: usize, why: &str) -> Result<(), ParamError> {
    let n = original.len();
    if n == 0 {
        return Err(ParamError::invalid("original", "needs at least one control point"));
    }
    if deformed.len() != n {
        return Err(ParamError::invalid(
            "deformed",
            format!("{} deformed points for {n} original ones: give one per control point", deformed.len()),
        ));
    }
    if n > max {
        return Err(ParamError::out_of_range("original", n as f64, format!("at most {max} control points: {why}")));
    }
    for (i, (x, y)) in original.iter().zip(deformed).enumerate() {
        crate::error::finite3(&format!("original[{i}]"), x.to_array())?;
        crate::error::finite3(&format!("deformed[{i}]"), y.to_array())?;
    }
    Ok(())
}

/// A validated RBF interpolation.
#[derive(Clone, Debug, PartialEq)]
pub struct Rbf {
    centers: Vec<DVec3>,
    weights: Vec<DVec3>,
    constant: DVec3,
    /// f's linear part: f = … + linear · x.
    linear: DMat3,
    kernel: RbfKernel,
    radius: f64,
    /// A⁻¹'s first n columns, (n + 4) × n column-major, made on the first
    /// sensitivity query.
    inverse: Lazy,
}

/// A value computed once when first asked for; equal whatever it holds (it is
/// a function of the rest of the struct).
#[derive(Clone, Debug, Default)]
struct Lazy(std::sync::OnceLock<Vec<f64>>);

impl PartialEq for Lazy {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Rbf {
    /// The RBF moving `original[i]` to `deformed[i]`.
    ///
    /// # Errors
    /// No control point, lists of different lengths, a value that is not finite
    /// (`original[i]`, `deformed[i]`), a radius ≤ 0, too many points, or a
    /// singular system (coincident points, or points all in one plane with a
    /// kernel that cannot fit them).
    pub fn new(original: &[DVec3], deformed: &[DVec3], kernel: RbfKernel, radius: f64) -> Result<Self, ParamError> {
        check_pairs(original, deformed, MAX_RBF_POINTS, "the solve is cubic in their number")?;
        let n = original.len();
        crate::error::positive("radius", radius)?;
        let m = n + 4;
        let mut a = nalgebra::DMatrix::<f64>::zeros(m, m);
        let mut b = nalgebra::DMatrix::<f64>::zeros(m, 3);
        for (i, xi) in original.iter().enumerate() {
            for (j, xj) in original.iter().enumerate() {
                a[(i, j)] = kernel.eval(xi.distance(*xj), radius).0;
            }
            a[(i, n)] = 1.0;
            a[(n, i)] = 1.0;
            for c in 0..3 {
                a[(i, n + 1 + c)] = xi[c];
                a[(n + 1 + c, i)] = xi[c];
                b[(i, c)] = deformed[i][c];
            }
        }
        let lu = a.lu();
        let singular = || {
            ParamError::invalid(
                "original",
                "the interpolation system is singular: control points coincide, or too few of them span space for the affine part",
            )
        };
        let w = lu.solve(&b).ok_or_else(singular)?;
        if w.iter().any(|v| !v.is_finite()) {
            return Err(singular());
        }
        let row = |i: usize| DVec3::new(w[(i, 0)], w[(i, 1)], w[(i, 2)]);
        // Row n + 1 + d holds ∂f/∂x_d: column d of the linear part.
        let linear = DMat3::from_cols(row(n + 1), row(n + 2), row(n + 3));
        Ok(Self {
            centers: original.to_vec(),
            weights: (0..n).map(row).collect(),
            constant: row(n),
            linear,
            kernel,
            radius,
            inverse: Lazy::default(),
        })
    }

    /// The interpolation matrix A (see the module) for these centres.
    fn system(&self) -> nalgebra::DMatrix<f64> {
        let n = self.centers.len();
        let mut a = nalgebra::DMatrix::<f64>::zeros(n + 4, n + 4);
        for (i, xi) in self.centers.iter().enumerate() {
            for (j, xj) in self.centers.iter().enumerate() {
                a[(i, j)] = self.kernel.eval(xi.distance(*xj), self.radius).0;
            }
            a[(i, n)] = 1.0;
            a[(n, i)] = 1.0;
            for c in 0..3 {
                a[(i, n + 1 + c)] = xi[c];
                a[(n + 1 + c, i)] = xi[c];
            }
        }
        a
    }

    /// A⁻¹[:, ..n], solved once (the system was solvable when built, so the
    /// LU solves again; a failure leaves it empty and the weights zero).
    fn inverse_columns(&self) -> &[f64] {
        self.inverse.0.get_or_init(|| {
            let n = self.centers.len();
            let mut rhs = nalgebra::DMatrix::<f64>::zeros(n + 4, n);
            for i in 0..n {
                rhs[(i, i)] = 1.0;
            }
            self.system().lu().solve(&rhs).map(|m| m.as_slice().to_vec()).unwrap_or_default()
        })
    }

    /// The kernel weights W_i, one per control point.
    #[must_use]
    pub fn weights(&self) -> &[DVec3] {
        &self.weights
    }

    /// The affine part: the constant c and the matrix whose column d is ∂f/∂x_d.
    #[must_use]
    pub fn affine(&self) -> (DVec3, DMat3) {
        (self.constant, self.linear)
    }
}

/// Points per block of the batch kernel under AVX-512: one vector, so that a
/// block's coordinates and sums stay in its 32 registers over all the control
/// points (13.0 → 10.6 ms for 50 gaussian centres on 10⁵ points, one thread).
/// With 16 registers (AVX2, the baseline) they would spill: blocks of
/// [`BLOCK`] there. Every loop over a block has a constant length (a short
/// last block is padded, its padding never written back), and the block size
/// changes no bit: each point's sums run in the same order.
const BLOCK_AVX512: usize = 8;

/// Points per block of the batch kernel without AVX-512.
const BLOCK: usize = 64;

/// Linear in the deformed control points Y_j: f(x) = Σ_j g_j(x) Y_j with
/// g(x) = (A⁻¹[:, ..n])ᵀ b(x), b(x) = (φ(‖x − X_i‖)_i, 1, x), A the
/// interpolation matrix. The first query solves A for n right-hand sides
/// (cubic in n); each point then costs (n + 4)·n products.
impl crate::Linear for Rbf {
    fn parameter_count(&self) -> usize {
        self.centers.len()
    }

    fn weights(&self, x: DVec3, out: &mut Vec<(u32, f64)>) {
        let n = self.centers.len();
        let c = self.inverse_columns();
        if c.len() != (n + 4) * n {
            return;
        }
        let mut b: Vec<f64> = self.centers.iter().map(|xi| self.kernel.eval(x.distance(*xi), self.radius).0).collect();
        b.extend([1.0, x.x, x.y, x.z]);
        for j in 0..n {
            let column = &c[j * (n + 4)..(j + 1) * (n + 4)];
            out.push((j as u32, column.iter().zip(&b).map(|(a, v)| a * v).sum()));
        }
    }
}

impl Deformation for Rbf {
    fn as_linear(&self) -> Option<&dyn crate::Linear> {
        Some(self)
    }

    /// By the batch kernel, so that one point and a batch agree bit for bit.
    fn apply(&self, p: DVec3) -> DVec3 {
        let mut one = [p];
        self.apply_chunk(&mut one);
        one[0]
    }

    /// A block of points against each control point in turn: squared
    /// distances, the kernel on the block, the weighted sum; compiled for the
    /// CPU's widest vectors (the same bits at every width).
    fn apply_chunk(&self, points: &mut [DVec3]) {
        if crate::math::simd::avx512() {
            crate::math::simd::dispatch(RbfChunk8 { rbf: self, points });
        } else {
            crate::math::simd::dispatch(RbfChunk { rbf: self, points });
        }
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let mut j = self.linear;
        for (x, w) in self.centers.iter().zip(&self.weights) {
            let u = p - *x;
            let d = u.length();
            if d > 0.0 {
                j += outer(*w, u * (self.kernel.eval(d, self.radius).1 / d));
            }
        }
        j
    }
}

crate::math::simd::kernel!(
    /// [`rbf_chunk`], compiled for the CPU.
    RbfChunk<'a> { rbf: &'a Rbf, points: &'a mut [DVec3] } => rbf_chunk::<BLOCK>(rbf, points)
);

crate::math::simd::kernel!(
    /// [`rbf_chunk`] in blocks of [`BLOCK_AVX512`], compiled for the CPU.
    RbfChunk8<'a> { rbf: &'a Rbf, points: &'a mut [DVec3] } => rbf_chunk::<BLOCK_AVX512>(rbf, points)
);

/// Adds w φ(‖p_k − x‖) to the accumulators of the points of a block, φ
/// given as an expression of the squared distance `d2`: one loop of the
/// distance, the kernel and the sum, which the compiler vectorises.
macro_rules! add_center {
    ($m:expr, $p:expr, $x:expr, $w:expr, $acc:expr, |$d2:ident| $phi:expr) => {
        for k in 0..$m {
            let (dx, dy, dz) = ($p[0][k] - $x.x, $p[1][k] - $x.y, $p[2][k] - $x.z);
            let $d2 = (dx * dx + dy * dy) + dz * dz;
            let f = $phi;
            $acc[0][k] += $w.x * f;
            $acc[1][k] += $w.y * f;
            $acc[2][k] += $w.z * f;
        }
    };
}

/// f of a chunk of points, a block at a time in structure-of-arrays form (one
/// array per coordinate), each control point's term in one vector loop.
#[inline(always)]
fn rbf_chunk<const B: usize>(rbf: &Rbf, points: &mut [DVec3]) {
    use crate::math::explog::{exp_lane, exp_lane_nonpositive, ln_lane};
    let (c, l) = (rbf.constant, rbf.linear);
    let r = rbf.radius;
    let (r2, inv_r2) = (r * r, 1.0 / (r * r));
    for block in points.chunks_mut(B) {
        // The lanes computed: a whole vector block (constant, so that its values stay in registers), or
        // just the block's points in a large block (a lone point is not computed 64 times).
        let m = if B <= BLOCK_AVX512 { B } else { block.len().min(B) };
        let mut p = [[0.0; B]; 3];
        for (k, q) in block.iter().enumerate() {
            p[0][k] = q.x;
            p[1][k] = q.y;
            p[2][k] = q.z;
        }
        // The affine part, c + L p, with glam's order of operations.
        let mut acc = [[0.0; B]; 3];
        for (a, axis) in acc.iter_mut().enumerate() {
            let (cx, cy, cz) = (l.x_axis[a], l.y_axis[a], l.z_axis[a]);
            for k in 0..m {
                axis[k] = c[a] + ((cx * p[0][k] + cy * p[1][k]) + cz * p[2][k]);
            }
        }
        for (x, w) in rbf.centers.iter().zip(&rbf.weights) {
            match rbf.kernel {
                RbfKernel::Gaussian => add_center!(m, p, x, w, acc, |d2| exp_lane_nonpositive(-d2 * inv_r2)),
                RbfKernel::MultiQuadratic => add_center!(m, p, x, w, acc, |d2| (d2 + r2).sqrt()),
                RbfKernel::InverseMultiQuadratic => add_center!(m, p, x, w, acc, |d2| 1.0 / (d2 + r2).sqrt()),
                RbfKernel::BeckertWendland => add_center!(m, p, x, w, acc, |d2| {
                    let a = d2.sqrt() / r;
                    let m = (1.0 - a).max(0.0);
                    m * m * m * m * (4.0 * a + 1.0)
                }),
                RbfKernel::Polyharmonic { k } if k % 2 == 1 => {
                    add_center!(m, p, x, w, acc, |d2| powi(d2.sqrt() / r, k as i32));
                }
                RbfKernel::ThinPlate { .. } | RbfKernel::Polyharmonic { .. } => {
                    // a^k ln a = (a²)^(k/2) · ½ ln a², 0 at a = 0.
                    let half_k = match rbf.kernel {
                        RbfKernel::ThinPlate { k } => 0.5 * k,
                        RbfKernel::Polyharmonic { k } => 0.5 * f64::from(k),
                        _ => 1.0,
                    };
                    if half_k == 1.0 {
                        add_center!(m, p, x, w, acc, |d2| {
                            let a2 = d2 * inv_r2;
                            let ln_a2 = ln_lane(a2);
                            if a2 > 0.0 {
                                a2 * 0.5 * ln_a2
                            } else {
                                0.0
                            }
                        });
                    } else {
                        add_center!(m, p, x, w, acc, |d2| {
                            let a2 = d2 * inv_r2;
                            let ln_a2 = ln_lane(a2);
                            let power = exp_lane(half_k * ln_a2);
                            if a2 > 0.0 {
                                power * 0.5 * ln_a2
                            } else {
                                0.0
                            }
                        });
                    }
                }
            }
        }
        for (k, q) in block.iter_mut().enumerate() {
            *q = DVec3::new(acc[0][k], acc[1][k], acc[2][k]);
        }
    }
}

/// An RBF kernel by PyGeM's name (`func`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum KernelName {
    /// exp(−d²/r²).
    #[default]
    GaussianSpline,
    /// √(d² + r²).
    MultiQuadraticBiharmonicSpline,
    /// 1 / √(d² + r²).
    InvMultiQuadraticBiharmonicSpline,
    /// (d/r)^k ln(d/r), k = `extra_parameter` (default 2).
    ThinPlateSpline,
    /// max(1 − d/r, 0)⁴ (4d/r + 1).
    BeckertWendlandC2Basis,
    /// (d/r)^k for odd k, (d/r)^k ln(d/r) for even k; k = `extra_parameter` (default 2).
    PolyharmonicSpline,
}

impl KernelName {
    /// The kernel, with the exponent k where it takes one.
    ///
    /// # Errors
    /// An exponent out of range (`extra_parameter`).
    pub fn with_exponent(self, k: Option<f64>) -> Result<RbfKernel, ParamError> {
        let field = "extra_parameter";
        Ok(match self {
            Self::GaussianSpline => RbfKernel::Gaussian,
            Self::MultiQuadraticBiharmonicSpline => RbfKernel::MultiQuadratic,
            Self::InvMultiQuadraticBiharmonicSpline => RbfKernel::InverseMultiQuadratic,
            Self::BeckertWendlandC2Basis => RbfKernel::BeckertWendland,
            Self::ThinPlateSpline => {
                let k = k.unwrap_or(2.0);
                if !(k.is_finite() && (1.0..=64.0).contains(&k)) {
                    return Err(ParamError::out_of_range(field, k, "an exponent from 1 to 64"));
                }
                RbfKernel::ThinPlate { k }
            }
            Self::PolyharmonicSpline => {
                let k = k.unwrap_or(2.0);
                if !((1.0..=64.0).contains(&k) && k.fract() == 0.0) {
                    return Err(ParamError::out_of_range(field, k, "an integer exponent from 1 to 64"));
                }
                RbfKernel::Polyharmonic { k: k as u32 }
            }
        })
    }
}

/// The moved control points of an RBF or IDW: their images (`deformed`) or
/// their displacements, exactly one of the two.
pub(crate) fn moved_points(
    original: &[DVec3],
    deformed: Option<&[[f64; 3]]>,
    displacements: Option<&[[f64; 3]]>,
) -> Result<Vec<DVec3>, ParamError> {
    match (deformed, displacements) {
        (Some(d), None) => points("deformed", d),
        (None, Some(v)) => {
            if v.len() != original.len() {
                return Err(ParamError::invalid(
                    "displacements",
                    format!(
                        "{} displacements for {} original points: give one per control point",
                        v.len(),
                        original.len()
                    ),
                ));
            }
            Ok(points("displacements", v)?.iter().zip(original).map(|(v, x)| *x + *v).collect())
        }
        (Some(_), Some(_)) => Err(ParamError::invalid("deformed", "give `deformed` or `displacements`, not both")),
        (None, None) => {
            Err(ParamError::invalid("deformed", "give the control points' images `deformed` or their `displacements`"))
        }
    }
}

fn default_rbf_radius() -> f64 {
    0.5
}

/// Parameters of `kind = "rbf"`: radial basis function interpolation with an
/// affine part, PyGeM's `RBF` (positions in, positions out).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RbfSpec {
    /// The control points X_i before the deformation.
    pub original: Vec<[f64; 3]>,
    /// Where they go, Y_i (absolute positions, as PyGeM's `deformed_control_points`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformed: Option<Vec<[f64; 3]>>,
    /// Or their displacements Y_i − X_i.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacements: Option<Vec<[f64; 3]>>,
    /// The kernel φ (default "gaussian_spline").
    #[serde(default)]
    pub kernel: KernelName,
    /// The kernel's radius r (length, > 0; default 0.5).
    #[serde(default = "default_rbf_radius")]
    pub radius: f64,
    /// The exponent k of the thin plate and polyharmonic kernels (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra_parameter: Option<f64>,
}

impl RbfSpec {
    /// The validated RBF.
    ///
    /// # Errors
    /// The first invalid field, or a singular system.
    pub fn technique(&self) -> Result<Rbf, ParamError> {
        let x = points("original", &self.original)?;
        let y = moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref())?;
        Rbf::new(&x, &y, self.kernel.with_exponent(self.extra_parameter)?, self.radius)
    }
}

/// Handles of point-to-point interpolations: the control points and their arrows.
pub(crate) fn control_point_handles(original: &[[f64; 3]], moved: Result<Vec<DVec3>, ParamError>) -> Vec<Handle> {
    let x: Vec<DVec3> = original.iter().map(|p| DVec3::from_array(*p)).collect();
    let mut h: Vec<Handle> = x
        .iter()
        .enumerate()
        .map(|(i, p)| Handle::new(Role::Reference, Shape::Point(*p), format!("original[{i}]")))
        .collect();
    if let Ok(y) = moved {
        h.extend(x.iter().zip(&y).enumerate().filter(|(_, (a, b))| a != b).map(|(i, (a, b))| {
            Handle::new(Role::Deformed, Shape::Arrow { from: *a, to: *b }, format!("deformed[{i}]"))
        }));
    }
    h
}

impl KindSpec for RbfSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let x: Vec<DVec3> = self.original.iter().map(|p| DVec3::from_array(*p)).collect();
        control_point_handles(&self.original, moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::check_jacobian;

    fn cloud() -> (Vec<DVec3>, Vec<DVec3>) {
        let x: Vec<DVec3> = (0..12)
            .map(|i| {
                let t = f64::from(i);
                DVec3::new((t * 1.3).sin(), (t * 0.7).cos(), (t * 2.1).sin() * 0.8)
            })
            .collect();
        let y = x.iter().map(|p| *p + DVec3::new(0.1 * p.y, -0.05, 0.2 * p.x * p.z)).collect();
        (x, y)
    }

    fn kernels() -> Vec<RbfKernel> {
        use RbfKernel::*;
        vec![
            Gaussian,
            MultiQuadratic,
            InverseMultiQuadratic,
            ThinPlate { k: 2.0 },
            ThinPlate { k: 3.5 },
            BeckertWendland,
            Polyharmonic { k: 2 },
            Polyharmonic { k: 3 },
        ]
    }

    #[test]
    fn interpolates_the_control_points_with_every_kernel() {
        let (x, y) = cloud();
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.9).unwrap();
            for (a, b) in x.iter().zip(&y) {
                assert!((f.apply(*a) - *b).length() < 1e-9, "{k:?}");
            }
        }
    }

    #[test]
    fn the_wide_kernel_gives_the_baselines_bits() {
        let (x, y) = cloud();
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.9).unwrap();
            crate::math::simd::check_same_bits(&f, &crate::testing::cloud(4099, DVec3::ZERO, 1.5));
        }
    }

    /// Both block sizes (AVX-512's and the others') give the same bits, on
    /// chunks of every remainder and on a lone point.
    #[test]
    fn both_block_sizes_give_the_same_bits() {
        let (x, y) = cloud();
        let points = crate::testing::cloud(1000, DVec3::ZERO, 1.5);
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.9).unwrap();
            for n in [1, 7, 8, 9, 63, 64, 65, 1000] {
                let (mut a, mut b) = (points[..n].to_vec(), points[..n].to_vec());
                rbf_chunk::<BLOCK_AVX512>(&f, &mut a);
                rbf_chunk::<BLOCK>(&f, &mut b);
                for (p, q) in a.iter().zip(&b) {
                    assert_eq!(p.to_array().map(f64::to_bits), q.to_array().map(f64::to_bits), "{k:?}, {n} points");
                }
                assert_ne!(a[0], points[0], "{k:?}: the points moved");
            }
        }
    }

    #[test]
    fn reproduces_an_affine_motion_exactly() {
        // The affine part carries affine motions: W = 0 and f = A x + t everywhere.
        let (x, _) = cloud();
        let a = DMat3::from_cols_array(&[1.1, 0.2, 0.0, -0.1, 0.9, 0.3, 0.0, 0.05, 1.2]);
        let t = DVec3::new(0.3, -0.2, 0.5);
        let y: Vec<DVec3> = x.iter().map(|p| a * *p + t).collect();
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.7).unwrap();
            let q = DVec3::new(2.5, -1.0, 0.4);
            assert!((f.apply(q) - (a * q + t)).length() < 1e-8, "{k:?}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let (x, y) = cloud();
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.9).unwrap();
            for p in [DVec3::new(0.2, 0.1, -0.3), DVec3::new(-0.6, 0.4, 0.5), DVec3::new(1.5, 1.0, 0.2)] {
                check_jacobian(&f, p, 1e-6).unwrap();
            }
        }
    }

    #[test]
    fn kernel_derivatives_match_finite_differences() {
        for k in kernels() {
            for d in [0.1, 0.45, 0.8, 1.7] {
                let h = 1e-6;
                let fd = (k.eval(d + h, 0.9).0 - k.eval(d - h, 0.9).0) / (2.0 * h);
                assert!((fd - k.eval(d, 0.9).1).abs() < 1e-6 * (1.0 + fd.abs()), "{k:?} at {d}");
            }
        }
    }

    #[test]
    fn bad_input_is_refused_with_its_field() {
        let (x, y) = cloud();
        let g = RbfKernel::Gaussian;
        assert_eq!(Rbf::new(&[], &[], g, 1.0).unwrap_err().field(), "original");
        assert_eq!(Rbf::new(&x, &y[..3], g, 1.0).unwrap_err().field(), "deformed");
        assert_eq!(Rbf::new(&x, &y, g, 0.0).unwrap_err().field(), "radius");
        let mut bad = y.clone();
        bad[4].x = f64::NAN;
        assert_eq!(Rbf::new(&x, &bad, g, 1.0).unwrap_err().field(), "deformed[4][0]");
        // Four points in a plane cannot fix the affine part's normal direction.
        let flat = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::ONE.with_z(0.0)];
        assert!(Rbf::new(&flat, &flat, g, 1.0).is_err());
    }
}
