//! The scale deflector, a magnifying glass (survey §2.1.4, eq. 9).
//!
//! Ray map (eq. 9): g(p) = p − (p − c)(1 − ρ²/r²)⁴ s inside the ball, a radial
//! map ρ ↦ h(ρ) = ρ(1 − s(1 − x)⁴), x = ρ²/r². Its derivative
//! h′ = 1 − s(1 − x)³(1 − 9x) is positive for −27/16 < s ≤ 1 (see the module
//! [`super`]), and the shape map f = g⁻¹ solves h(ρ) = ‖q − c‖ for ρ ∈ [0, r] by a
//! safeguarded Newton iteration, f(q) = c + (q − c)ρ/‖q − c‖. With s > 0 the
//! shape map magnifies the middle of the ball by up to 1/(1 − s).
//!
//! ```
//! use spacewarp::{Deformation, point::ScaleDeflector};
//! use glam::DVec3;
//! let f = ScaleDeflector::new([0.0; 3], 1.0, 0.5)?;
//! // Near the centre, the shape map scales by 1/(1 − s) = 2.
//! assert!((f.apply(DVec3::new(1e-4, 0.0, 0.0)).x - 2e-4).abs() < 1e-10);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use super::Ball;
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::math::outer;
use crate::math::solve::monotone_root_from;
use crate::placement::{placed, placed_handles, Axis, PlacementParams};
use crate::point::deflector::DeflectorMap;
use crate::spec::ball;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The smallest scale factor (excluded): −27/16.
pub const MIN_SCALE: f64 = -27.0 / 16.0;

/// A validated scale deflector: the shape map, or with `ray` the ray map (eq. 9).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleDeflector {
    ball: Ball,
    s: f64,
    ray: bool,
}

impl ScaleDeflector {
    /// The shape map of the deflector of ball (`center`, `radius`) and factor `s`.
    ///
    /// # Errors
    /// An invalid ball, or s outside (−27/16, 1].
    pub fn new(center: [f64; 3], radius: f64, s: f64) -> Result<Self, ParamError> {
        let ball = Ball::new(center, radius)?;
        crate::error::finite("scale", s)?;
        if !(s > MIN_SCALE && s <= 1.0) {
            return Err(ParamError::out_of_range("scale", s, "-27/16 < scale <= 1 keeps the deflector foldover-free"));
        }
        Ok(Self { ball, s, ray: false })
    }

    /// The map applied to rays: eq. 9 as printed.
    ///
    /// # Errors
    /// As [`ScaleDeflector::new`].
    pub fn ray_map(center: [f64; 3], radius: f64, s: f64) -> Result<Self, ParamError> {
        Ok(Self { ray: true, ..Self::new(center, radius, s)? })
    }

    /// h(ρ) and h′(ρ) of the radial ray map.
    #[inline(always)]
    fn radial(&self, rho: f64) -> (f64, f64) {
        let x = rho * rho / (self.ball.radius * self.ball.radius);
        if x >= 1.0 {
            return (rho, 1.0);
        }
        let a = 1.0 - x;
        let a3 = a * a * a;
        (rho * (1.0 - self.s * a3 * a), 1.0 - self.s * a3 * (1.0 - 9.0 * x))
    }

    /// The ρ with h(ρ) = `rho_image`, for `rho_image` < r.
    fn radial_inverse(&self, rho_image: f64) -> f64 {
        // One fixed-point step from ρ′ as the first guess.
        let (h, _) = self.radial(rho_image);
        let guess = rho_image * rho_image / h.max(f64::MIN_POSITIVE);
        monotone_root_from(
            |rho| {
                let (h, dh) = self.radial(rho);
                (h - rho_image, dh)
            },
            0.0,
            self.ball.radius,
            guess,
            1e-15 * self.ball.radius,
        )
    }
}

impl Deformation for ScaleDeflector {
    fn apply(&self, p: DVec3) -> DVec3 {
        let u = p - self.ball.center;
        let rho = u.length();
        if rho >= self.ball.radius || rho == 0.0 {
            return p;
        }
        let target = if self.ray { self.radial(rho).0 } else { self.radial_inverse(rho) };
        self.ball.center + u * (target / rho)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let u = p - self.ball.center;
        let rho = u.length();
        if rho >= self.ball.radius {
            return DMat3::IDENTITY;
        }
        if rho == 0.0 {
            let k = if self.ray { 1.0 - self.s } else { 1.0 / (1.0 - self.s) };
            return DMat3::from_diagonal(DVec3::splat(k));
        }
        let n = u / rho;
        let (ratio, radial_derivative) = if self.ray {
            let (h, dh) = self.radial(rho);
            (h / rho, dh)
        } else {
            let r = self.radial_inverse(rho);
            (r / rho, 1.0 / self.radial(r).1)
        };
        DMat3::from_diagonal(DVec3::splat(ratio)) + outer(n, n) * (radial_derivative - ratio)
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.ball.aabb())
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { ray: !self.ray, ..*self }))
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        crate::math::simd::dispatch(ScaleChunk { f: self, points });
    }
}

/// Points solved together by [`scale_chunk`]: four AVX-512 vectors, whose
/// Newton steps (a division each) overlap where one vector's would wait on
/// its own (16 were 10–30 % slower here, 64 no faster).
const BLOCK: usize = 32;

crate::math::simd::kernel!(
    /// [`scale_chunk`], compiled for the CPU.
    ScaleChunk<'a> { f: &'a ScaleDeflector, points: &'a mut [DVec3] } => scale_chunk(f, points)
);

/// The deflector on a chunk: the distances to the centre a block at a time;
/// the ray map's h in closed form; for the shape map, the points inside the
/// ball gathered [`BLOCK`] at a time and the root of h(ρ) = ρ′ solved for them
/// together ([`crate::math::solve::monotone_roots`], each lane with the
/// scalar iteration's bits), so that no lane iterates for a point outside.
/// The bits of [`ScaleDeflector::apply`].
#[inline(always)]
fn scale_chunk(f: &ScaleDeflector, points: &mut [DVec3]) {
    const SCAN: usize = 64;
    let (c, r) = (f.ball.center, f.ball.radius);
    // The inside points waiting for a solve: their indices in `points` and their ρ′.
    let (mut waiting, mut rho_of, mut m) = ([0usize; BLOCK], [r; BLOCK], 0);
    let len = points.len();
    for start in (0..len).step_by(SCAN) {
        let block = &mut points[start..(start + SCAN).min(len)];
        let mut rho = [r; SCAN];
        for (rk, p) in rho.iter_mut().zip(block.iter()) {
            *rk = (*p - c).length_squared().sqrt();
        }
        if f.ray {
            for (p, &rk) in block.iter_mut().zip(&rho) {
                if rk < r && rk != 0.0 {
                    *p = c + (*p - c) * (f.radial(rk).0 / rk);
                }
            }
            continue;
        }
        // Without a branch on whether a point is inside (any share of them may be, in any order): each
        // point is written at the end of the list, which grows only by the inside ones.
        for (k, &rk) in rho.iter().enumerate().take(block.len()) {
            (waiting[m], rho_of[m]) = (start + k, rk);
            m += usize::from(rk < r && rk != 0.0);
            if m == BLOCK {
                solve_block(f, points, &waiting, &rho_of, m);
                m = 0;
            }
        }
    }
    if m > 0 {
        solve_block(f, points, &waiting, &rho_of, m);
    }
}

/// The shape map at the first `m` of the gathered points `points[at[k]]`,
/// whose distances to the centre are `rho` (inside the ball, not 0):
/// `radial_inverse`'s first guess and iteration, lane by lane.
#[inline(always)]
fn solve_block(f: &ScaleDeflector, points: &mut [DVec3], at: &[usize; BLOCK], rho: &[f64; BLOCK], m: usize) {
    let (c, r) = (f.ball.center, f.ball.radius);
    let active: [bool; BLOCK] = std::array::from_fn(|k| k < m);
    let mut target = [0.0; BLOCK];
    for (t, &rk) in target.iter_mut().zip(rho) {
        let (h, _) = f.radial(rk);
        *t = rk * rk / h.max(f64::MIN_POSITIVE);
    }
    let residual = |x: f64, k: usize| {
        let (h, dh) = f.radial(x);
        (h - rho[k], dh)
    };
    crate::math::solve::monotone_roots(residual, [0.0; BLOCK], [r; BLOCK], &mut target, active, 1e-15 * r);
    for k in 0..m {
        if let Some(p) = points.get_mut(at[k]) {
            *p = c + (*p - c) * (target[k] / rho[k]);
        }
    }
}

/// Parameters of `kind = "scale_deflector"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScaleDeflectorSpec {
    /// Centre c of the ball.
    pub center: [f64; 3],
    /// Radius r of the ball (> 0).
    pub radius: f64,
    /// The factor s of eq. 9, −27/16 < s ≤ 1; s > 0 magnifies the middle by up to 1/(1 − s).
    pub scale: f64,
    /// "shape" (default) or "ray".
    #[serde(default)]
    pub map: DeflectorMap,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl KindSpec for ScaleDeflectorSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let f = match self.map {
            DeflectorMap::Shape => ScaleDeflector::new(self.center, self.radius, self.scale)?,
            DeflectorMap::Ray => ScaleDeflector::ray_map(self.center, self.radius, self.scale)?,
        };
        placed(Axis::Z, self.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        placed_handles(Axis::Z, self.placement.as_ref(), vec![ball(self.center, self.radius)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn round_trips_and_positive_determinant(
            x in -1.5f64..1.5, y in -1.5f64..1.5, z in -1.5f64..1.5, s in -1.68f64..1.0) {
            let f = ScaleDeflector::new([0.0, 0.2, 0.1], 1.3, s).unwrap();
            let g = ScaleDeflector::ray_map([0.0, 0.2, 0.1], 1.3, s).unwrap();
            let p = DVec3::new(x, y, z);
            check_inverse(&f, p, 1e-9).map_err(TestCaseError::fail)?;
            check_inverse(&g, p, 1e-9).map_err(TestCaseError::fail)?;
            prop_assert!(f.jacobian(p).determinant() > 0.0);
            prop_assert!(g.jacobian(p).determinant() > 0.0);
            check_identity_outside(&f, p).map_err(TestCaseError::fail)?;
            let x2 = f.ball.x(p);
            if (x2 - 1.0).abs() > 1e-3 && x2 > 1e-4 {
                check_jacobian(&f, p, 1e-5).map_err(TestCaseError::fail)?;
                check_jacobian(&g, p, 1e-6).map_err(TestCaseError::fail)?;
                check_normal(&g, p, DVec3::new(0.4, -0.7, 0.2), 1e-4).map_err(TestCaseError::fail)?;
            }
        }
    }

    #[test]
    fn bounds_are_enforced() {
        assert!(ScaleDeflector::new([0.0; 3], 1.0, 1.0).is_ok());
        assert!(ScaleDeflector::new([0.0; 3], 1.0, 1.0001).is_err());
        assert!(ScaleDeflector::new([0.0; 3], 1.0, MIN_SCALE).is_err());
        assert!(ScaleDeflector::new([0.0; 3], 1.0, -1.5).is_ok());
    }

    /// The block kernel gives the bits of one point at a time, for the shape
    /// map (a root per point) and the ray map, at the centre and on the ball,
    /// and the same bits on every SIMD path.
    #[test]
    fn the_block_kernel_gives_the_bits_of_apply() {
        let c = [0.1, -0.2, 0.05];
        let mut points = crate::testing::cloud(4099, DVec3::ZERO, 1.2);
        points.extend([DVec3::from_array(c), DVec3::from_array(c) + DVec3::X * 0.8, DVec3::from_array(c) + 1e-9]);
        for s in [0.6, -1.2, 1.0] {
            for f in [ScaleDeflector::new(c, 0.8, s).unwrap(), ScaleDeflector::ray_map(c, 0.8, s).unwrap()] {
                crate::math::simd::check_chunk_is_apply(&f, &points);
            }
        }
    }
}
