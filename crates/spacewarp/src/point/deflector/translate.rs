//! The translate deflector (survey §2.1.4, eq. 7): c moves to c + t.
//!
//! Ray map (eq. 7): g(p) = p − t w(ρ), w = (1 − ρ²/r²)² inside the ball.
//! det J_g = 1 − t·∇w ≥ 1 − ‖t‖ max‖∇w‖ = 1 − 8‖t‖/(3√3 r), so g is a bijection of
//! the ball for ‖t‖ ≤ 3√3 r/8 and rejected beyond. The shape map f = g⁻¹ moves q
//! to q + αt where α ∈ [0, 1] solves α = w(‖q − c + αt‖); the left side minus
//! the right is increasing in α (its derivative is det J_g > 0), so a safeguarded
//! Newton iteration on [0, 1] always converges, to 1e-15. J_f = J_g⁻¹ in closed
//! form by Sherman–Morrison: I + t aᵀ/(1 − a·t), a = ∇w at f(q).
//!
//! ```
//! use spacewarp::{Deformation, point::TranslateDeflector};
//! use glam::DVec3;
//! let f = TranslateDeflector::new([0.0; 3], 1.0, [0.5, 0.0, 0.0])?;
//! let c = f.apply(DVec3::ZERO); // c + w t with w = (1 − w²‖t‖²)²
//! let w = c.x / 0.5;
//! assert!((w - (1.0 - w * w * 0.25f64).powi(2)).abs() < 1e-12);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use super::{max_translation, Ball};
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::placement::{placed, placed_handles, Axis, PlacementParams};
use crate::point::deflector::DeflectorMap;
use crate::spec::ball;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated translate deflector: the shape map, or with `ray` the ray map (eq. 7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TranslateDeflector {
    ball: Ball,
    t: DVec3,
    ray: bool,
}

impl TranslateDeflector {
    /// The shape map of the deflector of ball (`center`, `radius`) and translation `t`.
    ///
    /// # Errors
    /// An invalid ball, a translation that is not finite or longer than 3√3 r/8.
    pub fn new(center: [f64; 3], radius: f64, t: [f64; 3]) -> Result<Self, ParamError> {
        let ball = Ball::new(center, radius)?;
        let t = crate::error::finite3("translation", t)?;
        let max = max_translation(radius);
        if t.length() > max * (1.0 + 1e-12) {
            return Err(ParamError::out_of_range(
                "translation",
                t.length(),
                format!("|translation| <= 3*sqrt(3)*radius/8 = {max} keeps the deflector foldover-free"),
            ));
        }
        Ok(Self { ball, t, ray: false })
    }

    /// The map applied to rays: eq. 7 as printed.
    ///
    /// # Errors
    /// As [`TranslateDeflector::new`].
    pub fn ray_map(center: [f64; 3], radius: f64, t: [f64; 3]) -> Result<Self, ParamError> {
        Ok(Self { ray: true, ..Self::new(center, radius, t)? })
    }

    pub(crate) fn with_sign(self, sign: f64) -> Self {
        Self { t: sign * self.t, ..self }
    }

    pub(crate) fn ball(&self) -> &Ball {
        &self.ball
    }

    pub(crate) fn translation(&self) -> DVec3 {
        self.t
    }

    /// w(ρ) = (1 − x)² and ∇w = −4(1 − x)u/r² at p.
    #[inline]
    fn weight(&self, p: DVec3) -> (f64, DVec3) {
        let x = self.ball.x(p);
        if x >= 1.0 {
            return (0.0, DVec3::ZERO);
        }
        let r2 = self.ball.radius * self.ball.radius;
        ((1.0 - x) * (1.0 - x), (p - self.ball.center) * (-4.0 * (1.0 - x) / r2))
    }

    /// The ray map g of eq. 7.
    #[inline]
    pub(crate) fn ray_point(&self, p: DVec3) -> DVec3 {
        p - self.t * self.weight(p).0
    }

    /// The shape map f = g⁻¹.
    ///
    /// With u = q − c, ρ²(α) = ‖u‖² + 2α u·t + α²‖t‖², so α − w is a quartic in α
    /// while ρ < r: Newton's method on it needs no square root. It starts from
    /// α = w(q), keeps a bracket of the root in [0, 1] (the function is
    /// increasing there) and bisects whenever a step would leave it.
    #[inline]
    pub(crate) fn shape_point(&self, q: DVec3) -> DVec3 {
        let u = q - self.ball.center;
        let inv_r2 = 1.0 / (self.ball.radius * self.ball.radius);
        let c = u.length_squared() * inv_r2;
        if c >= 1.0 {
            return q;
        }
        let b = u.dot(self.t) * inv_r2;
        let a = self.t.length_squared() * inv_r2;
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let mut alpha = (1.0 - c) * (1.0 - c);
        for _ in 0..100 {
            let s = 1.0 - (c + alpha * (2.0 * b + alpha * a));
            let (phi, dphi) = if s > 0.0 { (alpha - s * s, 1.0 + 4.0 * s * (b + alpha * a)) } else { (alpha, 1.0) };
            if phi == 0.0 {
                break;
            }
            if phi < 0.0 {
                lo = alpha;
            } else {
                hi = alpha;
            }
            let step = phi / dphi;
            // Newton converges quadratically: after a step of 1e-15 the error is far below an ulp.
            if step.abs() <= 1e-15 {
                alpha -= step;
                break;
            }
            let next = alpha - step;
            alpha = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
            if hi - lo <= 1e-15 {
                break;
            }
        }
        q + alpha * self.t
    }

    /// The shape map of many points: the points inside the ball are gathered in
    /// groups of 8 that iterate Newton's method side by side, without branches, so
    /// that their dependency chains overlap; a point whose last step is not below
    /// 1e-15 is solved again by [`Self::shape_point`], which is guaranteed.
    pub(crate) fn shape_chunk(&self, points: &mut [DVec3]) {
        self.shape_chunk_sided(points, |_| 1.0);
    }

    /// [`Self::shape_chunk`] where `side(u)` ∈ {−1, 0, 1} picks the sign of t for
    /// the point c + u (0: left alone); the discontinuous deflector's halves.
    pub(crate) fn shape_chunk_sided(&self, points: &mut [DVec3], side: impl Fn(DVec3) -> f64) {
        crate::math::simd::dispatch(ShapeChunk { f: self, points, side: &side });
    }

    /// [`Self::shape_chunk_sided`]'s body: the points inside the ball (and
    /// with a side) gathered without a branch, [`LANES`] at a time, then
    /// solved together.
    #[inline(always)]
    fn shape_scan(&self, points: &mut [DVec3], side: &impl Fn(DVec3) -> f64) {
        let mut lanes = [0usize; LANES];
        let mut signs = [0.0; LANES];
        let mut n = 0;
        let flush = |lanes: &[usize; LANES], signs: &[f64; LANES], n: usize, points: &mut [DVec3]| {
            // A partial block is padded with its first point: every lane is
            // computed alone, so a point's image does not depend on its block.
            let input: [DVec3; LANES] = std::array::from_fn(|k| points[lanes[if k < n { k } else { 0 }]]);
            let signs: [f64; LANES] = std::array::from_fn(|k| signs[if k < n { k } else { 0 }]);
            let out = self.shape_lanes(&input, &signs);
            for k in 0..n {
                points[lanes[k]] = out[k];
            }
        };
        let r2 = self.ball.radius * self.ball.radius;
        for i in 0..points.len() {
            let u = points[i] - self.ball.center;
            let sign = side(u);
            // Every point takes the next slot; only one inside keeps it.
            (lanes[n], signs[n]) = (i, sign);
            n += usize::from(sign != 0.0 && u.length_squared() < r2);
            if n == LANES {
                flush(&lanes, &signs, n, points);
                n = 0;
            }
        }
        if n > 0 {
            flush(&lanes, &signs, n, points);
        }
    }

    /// The images of `points`, all inside the ball: a fixed number of Newton
    /// steps per lane, then the scalar solve for a lane that has not converged.
    #[inline(always)]
    fn shape_lanes<const L: usize>(&self, points: &[DVec3; L], signs: &[f64; L]) -> [DVec3; L] {
        const STEPS: usize = 6;
        let inv_r2 = 1.0 / (self.ball.radius * self.ball.radius);
        let a = self.t.length_squared() * inv_r2;
        let mut c = [0.0; L];
        let mut b = [0.0; L];
        let mut alpha = [0.0; L];
        for k in 0..L {
            let u = points[k] - self.ball.center;
            c[k] = u.length_squared() * inv_r2;
            b[k] = signs[k] * u.dot(self.t) * inv_r2;
            alpha[k] = (1.0 - c[k]) * (1.0 - c[k]);
        }
        let mut step = [0.0; L];
        for _ in 0..=STEPS {
            for k in 0..L {
                let s = (1.0 - (c[k] + alpha[k] * (2.0 * b[k] + alpha[k] * a))).max(0.0);
                let phi = alpha[k] - s * s;
                let dphi = 1.0 + 4.0 * s * (b[k] + alpha[k] * a);
                step[k] = phi / dphi;
                alpha[k] = (alpha[k] - step[k]).clamp(0.0, 1.0);
            }
        }
        std::array::from_fn(|k| {
            let p = points[k];
            if step[k].abs() <= 1e-15 {
                p + (signs[k] * alpha[k]) * self.t
            } else {
                self.with_sign(signs[k]).shape_point(p)
            }
        })
    }

    pub(crate) fn ray_jacobian(&self, p: DVec3) -> DMat3 {
        DMat3::IDENTITY - crate::math::outer(self.t, self.weight(p).1)
    }

    pub(crate) fn shape_jacobian(&self, q: DVec3) -> DMat3 {
        self.shape_jacobian_at(self.shape_point(q))
    }

    /// J_f at q given its image p = f(q): J_g(p)⁻¹ by Sherman–Morrison.
    fn shape_jacobian_at(&self, p: DVec3) -> DMat3 {
        let a = self.weight(p).1;
        DMat3::IDENTITY + crate::math::outer(self.t, a) * (1.0 / (1.0 - a.dot(self.t)))
    }
}

/// Points solved together by the shape map's chunk kernel: four AVX-512
/// vectors, whose Newton steps (a division each) overlap where one vector's
/// would wait on its own (8 were about 25 % slower here).
const LANES: usize = 32;

/// [`TranslateDeflector::shape_scan`], compiled for the CPU.
struct ShapeChunk<'a, S> {
    f: &'a TranslateDeflector,
    points: &'a mut [DVec3],
    side: &'a S,
}

impl<S: Fn(DVec3) -> f64> crate::math::simd::Kernel for ShapeChunk<'_, S> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.f.shape_scan(self.points, self.side);
    }
}

impl Deformation for TranslateDeflector {
    fn apply(&self, p: DVec3) -> DVec3 {
        if self.ray {
            self.ray_point(p)
        } else {
            // The batch kernel, so that one point and a batch agree bit for bit.
            let mut one = [p];
            self.shape_chunk(&mut one);
            one[0]
        }
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        if self.ray {
            self.ray_jacobian(p)
        } else {
            self.shape_jacobian(p)
        }
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.ball.aabb())
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { ray: !self.ray, ..*self }))
    }

    fn apply_with_normal(&self, q: DVec3, n: DVec3) -> (DVec3, DVec3) {
        if self.ray {
            return (self.ray_point(q), crate::deform_normal(self.ray_jacobian(q), n));
        }
        let p = self.apply(q);
        (p, crate::deform_normal(self.shape_jacobian_at(p), n))
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        if self.ray {
            for p in points {
                *p = self.ray_point(*p);
            }
        } else {
            self.shape_chunk(points);
        }
    }
}

/// Parameters of `kind = "translate_deflector"` and `kind = "discontinuous_deflector"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TranslateDeflectorSpec {
    /// Centre c of the ball.
    pub center: [f64; 3],
    /// Radius r of the ball (> 0).
    pub radius: f64,
    /// The translation t of eq. 7, |t| ≤ 3√3 r/8.
    pub translation: [f64; 3],
    /// "shape" (default: what the artist sees) or "ray" (the equation as printed).
    #[serde(default)]
    pub map: DeflectorMap,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// The ball and the arrow of a translating deflector.
pub(crate) fn translate_handles(s: &TranslateDeflectorSpec) -> Vec<Handle> {
    let c = DVec3::from_array(s.center);
    let arrow = Shape::Arrow { from: c, to: c + DVec3::from_array(s.translation) };
    let h = vec![ball(s.center, s.radius), Handle::new(Role::Anchor, arrow, "translation")];
    placed_handles(Axis::Z, s.placement.as_ref(), h)
}

impl KindSpec for TranslateDeflectorSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let f = match self.map {
            DeflectorMap::Shape => TranslateDeflector::new(self.center, self.radius, self.translation)?,
            DeflectorMap::Ray => TranslateDeflector::ray_map(self.center, self.radius, self.translation)?,
        };
        placed(Axis::Z, self.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        translate_handles(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn round_trips_positive_determinant_and_identity_outside(
            x in -1.5f64..1.5, y in -1.5f64..1.5, z in -1.5f64..1.5,
            tx in -1.0f64..1.0, ty in -1.0f64..1.0, tz in -1.0f64..1.0, frac in 0.0f64..0.999) {
            let r = 1.2;
            let dir = DVec3::new(tx, ty, tz);
            prop_assume!(dir.length() > 1e-3);
            let t = dir.normalize() * frac * max_translation(r);
            let c = [0.1, 0.0, -0.1];
            let f = TranslateDeflector::new(c, r, t.to_array()).unwrap();
            let g = TranslateDeflector::ray_map(c, r, t.to_array()).unwrap();
            let p = DVec3::new(x, y, z);
            check_inverse(&f, p, 1e-9).map_err(TestCaseError::fail)?;
            check_inverse(&g, p, 1e-9).map_err(TestCaseError::fail)?;
            prop_assert!(f.jacobian(p).determinant() > 0.0);
            prop_assert!(g.jacobian(p).determinant() > 0.0);
            check_identity_outside(&f, p).map_err(TestCaseError::fail)?;
            if (f.ball.x(p) - 1.0).abs() > 1e-3 {
                check_jacobian(&f, p, 1e-5).map_err(TestCaseError::fail)?;
                check_jacobian(&g, p, 1e-6).map_err(TestCaseError::fail)?;
                check_normal(&f, p, DVec3::new(0.1, 0.7, 0.2), 1e-4).map_err(TestCaseError::fail)?;
            }
        }
    }

    #[test]
    fn batch_agrees_with_single_points_up_to_the_bound() {
        let pts = cloud(20_000, DVec3::ZERO, 1.0);
        for frac in [0.1, 0.7, 0.999] {
            let t = [0.0, 0.3, max_translation(0.8) * frac];
            let t = DVec3::from_array(t).normalize() * max_translation(0.8) * frac;
            let f = TranslateDeflector::new([0.1, 0.0, 0.0], 0.8, t.to_array()).unwrap();
            check_batch(&f, &pts, 1e-14).unwrap();
            // The gathered lanes give each point its own bits, wide and at the baseline.
            crate::math::simd::check_chunk_is_apply(&f, &pts);
        }
    }

    #[test]
    fn centre_moves_close_to_c_plus_t_and_bound_is_enforced() {
        let f = TranslateDeflector::new([0.0; 3], 1.0, [0.01, 0.0, 0.0]).unwrap();
        let c = f.apply(DVec3::ZERO);
        assert!((c.x - 0.01).abs() < 1e-5);
        let w = c.x / 0.01;
        assert!((w - (1.0 - w * w * 1e-4).powi(2)).abs() < 1e-12);
        let max = max_translation(1.0);
        assert!(TranslateDeflector::new([0.0; 3], 1.0, [max, 0.0, 0.0]).is_ok());
        let e = TranslateDeflector::new([0.0; 3], 1.0, [max * 1.01, 0.0, 0.0]).unwrap_err();
        assert!(matches!(e, ParamError::OutOfRange { .. }));
        assert!(TranslateDeflector::new([0.0; 3], -1.0, [0.1, 0.0, 0.0]).is_err());
        assert!(TranslateDeflector::new([f64::NAN, 0.0, 0.0], 1.0, [0.1, 0.0, 0.0]).is_err());
    }
}
