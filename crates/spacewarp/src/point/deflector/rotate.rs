//! The rotate deflector (survey §2.1.4, eq. 8).
//!
//! Ray map (eq. 8): p ↦ R(θ′, n, c)·p with θ′ = −θ(1 − ρ²/r²)⁴ inside the ball.
//! A rotation about an axis through c keeps ρ, hence θ′: every sphere about c
//! turns rigidly, the map is a bijection for any θ with det J = 1, and the shape
//! map is the same formula with +θ, in closed form. Its Jacobian is
//! R + (n × R u) ∇φᵀ with φ(ρ) = θ(1 − ρ²/r²)⁴ and u = p − c. It is a swirl
//! ([`crate::math::swirl`]) with this falloff.
//!
//! ```
//! use spacewarp::{Deformation, point::RotateDeflector};
//! use glam::DVec3;
//! let f = RotateDeflector::new([0.0; 3], 1.0, [0.0, 0.0, 1.0], 1.0)?;
//! let p = DVec3::new(0.5, 0.0, 0.0);
//! assert!((f.apply(p).length() - 0.5).abs() < 1e-15); // spheres about c are kept
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use super::Ball;
use crate::error::finite;
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::falloff::Falloff;
use crate::math::swirl::Swirl;
use crate::placement::{placed, placed_handles, Axis, PlacementParams};
use crate::point::deflector::DeflectorMap;
use crate::spec::ball;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated rotate deflector; the shape map turns the centre by +θ.
///
/// It is a [`Swirl`] with the falloff (1 − ρ²/r²)⁴ of eq. 8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotateDeflector {
    swirl: Swirl,
}

impl RotateDeflector {
    /// The shape map: rotation by θ(1 − ρ²/r²)⁴ (radians) about `axis` through `center`.
    ///
    /// # Errors
    /// An invalid ball, a zero axis or an angle that is not finite.
    pub fn new(center: [f64; 3], radius: f64, axis: [f64; 3], theta: f64) -> Result<Self, ParamError> {
        let ball = Ball::new(center, radius)?;
        let axis = crate::error::direction("axis", axis)?;
        crate::error::finite("theta", theta)?;
        Ok(Self { swirl: Swirl::with_falloff(ball.center, axis, theta, ball.radius, Falloff::Poly { exponent: 4.0 })? })
    }

    /// The map applied to rays: eq. 8 as printed (the rotation by −θ′).
    ///
    /// # Errors
    /// As [`RotateDeflector::new`].
    pub fn ray_map(center: [f64; 3], radius: f64, axis: [f64; 3], theta: f64) -> Result<Self, ParamError> {
        Self::new(center, radius, axis, -theta)
    }
}

impl Deformation for RotateDeflector {
    fn apply(&self, p: DVec3) -> DVec3 {
        self.swirl.apply(p)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        self.swirl.jacobian(p)
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        self.swirl.apply_chunk(points);
    }

    fn support(&self) -> Option<Aabb> {
        self.swirl.support()
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { swirl: self.swirl.scaled(-1.0) }))
    }
}

/// Parameters of `kind = "rotate_deflector"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RotateDeflectorSpec {
    /// Centre c of the ball.
    pub center: [f64; 3],
    /// Radius r of the ball (> 0).
    pub radius: f64,
    /// The rotation axis n through c (non-zero).
    #[serde(default = "default_z")]
    pub axis: [f64; 3],
    /// The rotation of the centre, θ, in degrees (any value).
    pub angle_deg: f64,
    /// "shape" (default) or "ray".
    #[serde(default)]
    pub map: DeflectorMap,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

fn default_z() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl KindSpec for RotateDeflectorSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let theta = finite("angle_deg", self.angle_deg)?.to_radians();
        let f = match self.map {
            DeflectorMap::Shape => RotateDeflector::new(self.center, self.radius, self.axis, theta)?,
            DeflectorMap::Ray => RotateDeflector::ray_map(self.center, self.radius, self.axis, theta)?,
        };
        placed(Axis::Z, self.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        let c = DVec3::from_array(self.center);
        let n = DVec3::from_array(self.axis).normalize_or_zero() * self.radius;
        let axis = Handle::new(Role::Anchor, Shape::Polyline(vec![c - n, c + n]), "axis");
        placed_handles(Axis::Z, self.placement.as_ref(), vec![ball(self.center, self.radius), axis])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    /// The chunk kernel (which gathers the points that turn) gives each point
    /// `apply`'s bits, wide and at the baseline, for the shape and ray maps:
    /// the centre, points on the sphere of radius r and outside it included.
    #[test]
    fn the_chunk_kernel_gives_the_bits_of_apply() {
        let mut points = cloud(4099, DVec3::ZERO, 1.2);
        let c = DVec3::new(0.1, 0.0, -0.2);
        points.extend([c, c + DVec3::new(0.9, 0.0, 0.0), c + DVec3::new(0.0, 0.0, -0.9), c + DVec3::splat(1e-300)]);
        let shape = RotateDeflector::new(c.to_array(), 0.9, [1.0, 2.0, 2.0], 2.1).unwrap();
        let ray = RotateDeflector::ray_map(c.to_array(), 0.9, [1.0, 2.0, 2.0], 2.1).unwrap();
        for d in [&shape, &ray] {
            crate::math::simd::check_chunk_is_apply(d, &points);
        }
    }

    proptest! {
        #[test]
        fn any_angle_is_a_volume_preserving_bijection(
            x in -1.5f64..1.5, y in -1.5f64..1.5, z in -1.5f64..1.5, theta in -20.0f64..20.0,
            ax in -1.0f64..1.0, ay in -1.0f64..1.0) {
            let f = RotateDeflector::new([0.2, 0.1, 0.0], 1.1, [ax, ay, 0.5], theta).unwrap();
            let p = DVec3::new(x, y, z);
            check_inverse(&f, p, 1e-12).map_err(TestCaseError::fail)?;
            check_jacobian(&f, p, 1e-5).map_err(TestCaseError::fail)?;
            check_identity_outside(&f, p).map_err(TestCaseError::fail)?;
            check_normal(&f, p, DVec3::new(0.4, -0.7, 0.2), 1e-4).map_err(TestCaseError::fail)?;
            prop_assert!((f.jacobian(p).determinant() - 1.0).abs() < 1e-9);
            let g = RotateDeflector::ray_map([0.2, 0.1, 0.0], 1.1, [ax, ay, 0.5], theta).unwrap();
            prop_assert!((g.apply(f.apply(p)) - p).length() < 1e-12);
        }
    }

    #[test]
    fn invalid_parameters_are_errors() {
        assert!(RotateDeflector::new([0.0; 3], 1.0, [0.0; 3], 1.0).is_err());
        assert!(RotateDeflector::new([0.0; 3], 0.0, [0.0, 0.0, 1.0], 1.0).is_err());
        assert!(RotateDeflector::new([0.0; 3], 1.0, [0.0, 0.0, 1.0], f64::NAN).is_err());
    }
}
