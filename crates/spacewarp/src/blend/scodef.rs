//! Simple constrained deformations (scodef, survey §2.5.2, eq. 39–42; Borrel
//! and Rappoport 1994).
//!
//! The artist gives constraint triplets (p_i, v_i, r_i): move p_i by v_i, with
//! an influence of radius r_i. Each constraint carries the compactly supported
//! radial function φ_i(p) = φ(‖p − p_i‖ / r_i), and space moves by
//!
//! v(p) = Σ_i w_i φ_i(p)   (eq. 40)
//!
//! with the vectors w_i chosen so that v(p_i) = v_i: Φ W = V with
//! Φ_ki = φ_i(p_k) (eq. 42), solved by the pseudo-inverse of Φ (an SVD,
//! nalgebra), which stays finite when constraints coincide or their functions
//! are dependent — Φ is then singular and the constraints are met in least
//! squares with the minimum-norm w. f is the identity outside the union of the
//! spheres (p_i, r_i).
//!
//! φ is the uniform cubic B-spline scaled to [0, 1]: φ(x) = (3/2) N(2x) with
//! N(u) = 2/3 − u² + u³/2 on [0, 1] and (2 − u)³/6 on [1, 2], so that φ(0) = 1,
//! φ(1) = 0, and φ is C² with φ′ = φ″ = 0 at x = 1 (the reconstruction of
//! Borrel and Rappoport's "local B-spline basis function centred at the
//! constraint point"; the survey does not give it).

use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// φ(x) and φ′(x), x ≥ 0.
#[inline]
#[must_use]
pub fn phi(x: f64) -> (f64, f64) {
    let u = 2.0 * x;
    if u >= 2.0 {
        (0.0, 0.0)
    } else if u >= 1.0 {
        let t = 2.0 - u;
        (0.25 * t * t * t, -1.5 * t * t)
    } else {
        (1.0 - 1.5 * u * u + 0.75 * u * u * u, -6.0 * u + 4.5 * u * u)
    }
}

/// The most constraints a scodef takes.
pub const MAX_CONSTRAINTS: usize = 2000;

/// Relative size below which a singular value of Φ counts as zero.
const RANK_TOLERANCE: f64 = 1e-12;

/// A validated scodef.
#[derive(Clone, Debug, PartialEq)]
pub struct Scodef {
    centers: Vec<DVec3>,
    inv_radii: Vec<f64>,
    weights: Vec<DVec3>,
    support: Option<Aabb>,
}

impl Scodef {
    /// The scodef meeting the constraints (p_i, v_i, r_i).
    ///
    /// # Errors
    /// A non-finite value or a radius ≤ 0 (`constraints[i]`).
    pub fn new(constraints: &[(DVec3, DVec3, f64)]) -> Result<Self, ParamError> {
        for (i, (p, v, r)) in constraints.iter().enumerate() {
            let field = format!("constraints[{i}]");
            crate::error::finite3(&field, p.to_array())?;
            crate::error::finite3(&field, v.to_array())?;
            crate::error::positive(&format!("{field}.radius"), *r)?;
        }
        let n = constraints.len();
        if n > MAX_CONSTRAINTS {
            return Err(ParamError::out_of_range(
                "constraints",
                n as f64,
                format!("at most {MAX_CONSTRAINTS} constraints: the solve of eq. 42 is cubic in their number"),
            ));
        }
        let centers: Vec<DVec3> = constraints.iter().map(|c| c.0).collect();
        let inv_radii: Vec<f64> = constraints.iter().map(|c| 1.0 / c.2).collect();
        let mut weights = vec![DVec3::ZERO; n];
        if n > 0 {
            let phi_matrix =
                nalgebra::DMatrix::from_fn(n, n, |k, i| phi((constraints[k].0 - centers[i]).length() * inv_radii[i]).0);
            let rhs: Vec<DVec3> = constraints.iter().map(|c| c.1).collect();
            weights = crate::math::solve::min_norm_solve(phi_matrix, &rhs, RANK_TOLERANCE)
                .map_err(|e| ParamError::invalid("constraints", format!("the solve of eq. 42 failed: {e}")))?;
        }
        let support = constraints
            .iter()
            .zip(&weights)
            .filter(|(_, w)| **w != DVec3::ZERO)
            .map(|(c, _)| Aabb::cube(c.0, c.2))
            .reduce(|a, b| a.union(&b));
        Ok(Self { centers, inv_radii, weights, support })
    }

    /// The vectors w_i of eq. 40.
    #[must_use]
    pub fn weights(&self) -> &[DVec3] {
        &self.weights
    }

    /// v(p) of eq. 40 and its gradient (columns ∂v/∂x, ∂v/∂y, ∂v/∂z).
    #[inline]
    fn field(&self, p: DVec3, gradient: bool) -> (DVec3, DMat3) {
        let mut v = DVec3::ZERO;
        let mut g = DMat3::ZERO;
        for ((c, inv_r), w) in self.centers.iter().zip(&self.inv_radii).zip(&self.weights) {
            let d = p - *c;
            let d2 = d.length_squared() * inv_r * inv_r;
            if d2 >= 1.0 {
                continue;
            }
            let x = d2.sqrt();
            let (f, df) = phi(x);
            v += *w * f;
            if gradient && x > 0.0 {
                // ∇φ_i = φ′(x) (p − p_i) / (x r_i²).
                let grad = d * (df * inv_r * inv_r / x);
                g += DMat3::from_cols(*w * grad.x, *w * grad.y, *w * grad.z);
            }
        }
        (v, g)
    }
}

impl Deformation for Scodef {
    fn apply(&self, p: DVec3) -> DVec3 {
        if !self.support.is_some_and(|s| s.contains(p)) {
            return p;
        }
        // The batch kernel, so that one point and a batch agree bit for bit.
        let mut one = [p];
        self.apply_chunk(&mut one);
        one[0]
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        if !self.support.is_some_and(|s| s.contains(p)) {
            return DMat3::IDENTITY;
        }
        DMat3::IDENTITY + self.field(p, true).1
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support.unwrap_or(Aabb::new(DVec3::ZERO, DVec3::ZERO)))
    }

    /// Blocks of 16 points against every constraint, skipping a constraint
    /// whose sphere holds none of them; φ is evaluated branch-free on clamped
    /// distances, in a form the compiler vectorises, compiled for the CPU
    /// ([`crate::math::simd`]).
    fn apply_chunk(&self, points: &mut [DVec3]) {
        crate::math::simd::dispatch(ScodefChunk { f: self, points });
    }
}

crate::math::simd::kernel!(
    /// [`scodef_chunk`], compiled for the CPU.
    ScodefChunk<'a> { f: &'a Scodef, points: &'a mut [DVec3] } => scodef_chunk(f, points)
);

/// Eq. 40 on a chunk of points, 16 at a time (fewer leave the vector units idle on the
/// constraint loop's overhead, more spill registers: 16 was fastest here).
#[inline(always)]
fn scodef_chunk(f: &Scodef, points: &mut [DVec3]) {
    const L: usize = 16;
    for block in points.chunks_mut(L) {
        let (mut px, mut py, mut pz) = ([0.0; L], [0.0; L], [0.0; L]);
        for (l, p) in block.iter().enumerate() {
            (px[l], py[l], pz[l]) = (p.x, p.y, p.z);
        }
        let (mut ax, mut ay, mut az) = ([0.0; L], [0.0; L], [0.0; L]);
        for ((c, inv_r), w) in f.centers.iter().zip(&f.inv_radii).zip(&f.weights) {
            // u² = 4‖p − p_i‖²/r_i²: φ vanishes from u = 2.
            let k = 4.0 * inv_r * inv_r;
            let mut u2 = [0.0; L];
            let mut any = false;
            for l in 0..L {
                let (dx, dy, dz) = (px[l] - c.x, py[l] - c.y, pz[l] - c.z);
                u2[l] = (dx * dx + dy * dy + dz * dz) * k;
                any |= u2[l] < 4.0;
            }
            if !any {
                continue;
            }
            for l in 0..L {
                let u = u2[l].min(4.0).sqrt();
                let t = 2.0 - u;
                let inner = 1.0 - 1.5 * u * u + 0.75 * u * u * u;
                let f = if u < 1.0 { inner } else { 0.25 * t * t * t };
                ax[l] += w.x * f;
                ay[l] += w.y * f;
                az[l] += w.z * f;
            }
        }
        for (l, p) in block.iter_mut().enumerate() {
            *p += DVec3::new(ax[l], ay[l], az[l]);
        }
    }
}

/// Parameters of `kind = "scodef"` (survey §2.5.2, eq. 39–42; Borrel and
/// Rappoport 1994): point constraints with radii of influence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScodefSpec {
    /// `[x, y, z, dx, dy, dz, r]`: move the point (x, y, z) by (dx, dy, dz), influencing space within r (> 0) of it.
    pub constraints: Vec<[f64; 7]>,
}

impl ScodefSpec {
    /// The validated scodef.
    ///
    /// # Errors
    /// The first invalid constraint.
    pub fn technique(&self) -> Result<crate::blend::scodef::Scodef, ParamError> {
        let c: Vec<(DVec3, DVec3, f64)> = self
            .constraints
            .iter()
            .map(|c| (DVec3::new(c[0], c[1], c[2]), DVec3::new(c[3], c[4], c[5]), c[6]))
            .collect();
        crate::blend::scodef::Scodef::new(&c)
    }
}

impl KindSpec for ScodefSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        self.constraints
            .iter()
            .enumerate()
            .flat_map(|(i, c)| {
                let (p, v) = (DVec3::new(c[0], c[1], c[2]), DVec3::new(c[3], c[4], c[5]));
                [
                    Handle::new(Role::Anchor, Shape::Ball { center: p, radius: c[6] }, format!("constraints[{i}]")),
                    Handle::new(Role::Anchor, Shape::Arrow { from: p, to: p + v }, format!("constraints[{i}]")),
                ]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{check_identity_outside, check_jacobian, cloud};
    use proptest::prelude::*;

    fn constraints(n: usize, seed: f64) -> Vec<(DVec3, DVec3, f64)> {
        (0..n)
            .map(|i| {
                let t = i as f64 + seed;
                (
                    DVec3::new((t * 1.3).sin(), (t * 0.7).cos(), (t * 2.1).sin()) * 0.8,
                    DVec3::new((t * 0.5).cos(), (t * 1.9).sin(), (t * 0.3).cos()) * 0.1,
                    0.4 + 0.3 * (t * 0.9).sin().abs(),
                )
            })
            .collect()
    }

    #[test]
    fn phi_is_a_smooth_bump() {
        assert_eq!(phi(0.0), (1.0, 0.0));
        assert_eq!(phi(1.0), (0.0, 0.0));
        // Continuity of φ, φ′ and φ″ at the knot x = 1/2 and at x = 1.
        for x in [0.5, 1.0] {
            let h = 1e-7;
            let ((a, da), (b, db)) = (phi(x - h), phi(x + h));
            assert!((a - b).abs() < 1e-6 && (da - db).abs() < 1e-5, "x = {x}");
        }
        for k in 0..100 {
            let x = f64::from(k) / 100.0;
            let h = 1e-6;
            let fd = (phi(x + h).0 - phi((x - h).max(0.0)).0) / (x + h - (x - h).max(0.0));
            assert!((phi(x).1 - fd).abs() < 1e-5, "x = {x}");
            assert!(phi(x).0 >= 0.0 && phi(x).0 <= 1.0);
        }
    }

    #[test]
    fn distinct_constraints_are_met_exactly() {
        let c = constraints(12, 0.0);
        let f = Scodef::new(&c).unwrap();
        for (p, v, _) in &c {
            assert!((f.apply(*p) - (*p + *v)).length() < 1e-12, "{p:?}");
        }
    }

    #[test]
    fn space_outside_the_spheres_does_not_move() {
        let c = constraints(6, 0.3);
        let f = Scodef::new(&c).unwrap();
        for p in cloud(5000, DVec3::ZERO, 2.0) {
            if c.iter().all(|(q, _, r)| (p - *q).length() >= *r) {
                assert_eq!(f.apply(p), p);
            }
            check_identity_outside(&f, p).unwrap();
        }
    }

    #[test]
    fn coincident_constraints_give_a_finite_least_squares_answer() {
        let p = DVec3::new(0.1, 0.2, 0.3);
        let (a, b) = (DVec3::new(0.2, 0.0, 0.0), DVec3::new(0.0, -0.2, 0.0));
        let f = Scodef::new(&[(p, a, 0.5), (p, b, 0.5)]).unwrap();
        assert!(f.weights().iter().all(|w| w.is_finite()));
        assert!((f.apply(p) - (p + 0.5 * (a + b))).length() < 1e-12);
    }

    #[test]
    fn the_wide_kernel_gives_the_baselines_bits() {
        let f = Scodef::new(&constraints(20, 0.7)).unwrap();
        crate::math::simd::check_same_bits(&f, &cloud(4099, DVec3::ZERO, 1.2));
    }

    #[test]
    fn the_batch_kernel_agrees_with_single_points() {
        let f = Scodef::new(&constraints(20, 1.7)).unwrap();
        crate::testing::check_batch(&f, &cloud(5000, DVec3::ZERO, 1.5), 1e-14).unwrap();
    }

    #[test]
    fn bad_constraints_are_refused() {
        assert_eq!(Scodef::new(&[(DVec3::ZERO, DVec3::X, 0.0)]).unwrap_err().field(), "constraints[0].radius");
        assert!(Scodef::new(&[(DVec3::NAN, DVec3::X, 1.0)]).is_err());
        let none = Scodef::new(&[]).unwrap();
        assert_eq!(none.apply(DVec3::ONE), DVec3::ONE);
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(seed in 0.0f64..100.0, x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0) {
            let f = Scodef::new(&constraints(8, seed)).unwrap();
            check_jacobian(&f, DVec3::new(x, y, z), 1e-5).map_err(TestCaseError::fail)?;
        }
    }
}
