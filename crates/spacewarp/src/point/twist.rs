//! Barr twist: rotation about the axis by an angle that varies along it.
//!
//! Survey §2.1.1, figure 2; A. Barr, "Global and Local Deformations of Solid
//! Primitives", SIGGRAPH 1984. With z the axis and θ(z) a profile that grows
//! from 0 at z0 to θ at z1 and is constant outside:
//!
//! f(x, y, z) = (x cos θ(z) − y sin θ(z), x sin θ(z) + y cos θ(z), z).
//!
//! The twist preserves z and the distance to the axis; det J = 1 everywhere (it
//! preserves volume) and the inverse is the twist by −θ(z).
//!
//! ```
//! use spacewarp::{Deformation, point::Twist, math::profile::ProfileShape};
//! use glam::DVec3;
//! let t = Twist::new(0.0, 1.0, std::f64::consts::FRAC_PI_2, ProfileShape::Linear)?;
//! let p = t.apply(DVec3::new(1.0, 0.0, 1.0));
//! assert!((p - DVec3::new(0.0, 1.0, 1.0)).length() < 1e-15);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::{finite, interval};
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::math::profile::{Profile, ProfileShape};
use crate::placement::{placed, Axis, PlacementParams};
use crate::spec::{axis_handles, default_range};
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated twist about e_z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Twist {
    theta: Profile,
}

impl Twist {
    /// θ(z) grows from 0 at `z0` to `angle` (radians) at `z1`.
    ///
    /// # Errors
    /// A value that is not finite, or z0 ≥ z1.
    pub fn new(z0: f64, z1: f64, angle: f64, shape: ProfileShape) -> Result<Self, ParamError> {
        crate::error::interval("range", [z0, z1])?;
        crate::error::finite("angle", angle)?;
        Ok(Self { theta: Profile::new(z0, z1, 0.0, angle, shape) })
    }

    /// The angle profile θ(z).
    #[must_use]
    pub fn theta(&self) -> &Profile {
        &self.theta
    }
}

impl Deformation for Twist {
    #[inline]
    fn apply(&self, p: DVec3) -> DVec3 {
        let (s, c) = crate::math::sincos::sin_cos(self.theta.value(p.z));
        DVec3::new(p.x * c - p.y * s, p.x * s + p.y * c, p.z)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let (s, c) = crate::math::sincos::sin_cos(self.theta.value(p.z));
        let dt = self.theta.derivative(p.z);
        DMat3::from_cols(
            DVec3::new(c, s, 0.0),
            DVec3::new(-s, c, 0.0),
            DVec3::new(-dt * (p.x * s + p.y * c), dt * (p.x * c - p.y * s), 1.0),
        )
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { theta: self.theta.scaled(-1.0) }))
    }

    /// The twist by θ(z)/s: z is kept, so the substeps' angles add up. A
    /// point at distance r from the axis travels r |θ(z)| ≤ r |θ| along an
    /// arc, and r is largest at a corner of the region.
    fn substeps(&self, region: &Aabb, length: f64) -> Option<(usize, Box<dyn Deformation>)> {
        let r = region.corners().iter().map(|c| c.truncate().length()).fold(0.0, f64::max);
        let angle = self.theta.start().abs().max(self.theta.end().abs());
        let travel = r * angle;
        if !(travel.is_finite() && length > 0.0) {
            return None;
        }
        let s = (travel / length).ceil().max(1.0);
        let s = if s >= usize::MAX as f64 { usize::MAX } else { s as usize };
        Some((s, Box::new(Self { theta: self.theta.scaled(1.0 / s as f64) })))
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        crate::math::simd::dispatch(TwistChunk { theta: &self.theta, points });
    }
}

crate::math::simd::kernel!(
    /// [`twist_chunk`], compiled for the CPU.
    TwistChunk<'a> { theta: &'a crate::math::profile::Profile, points: &'a mut [DVec3] } => twist_chunk(theta, points)
);

/// Twists a chunk of points by the angle profile `theta` (eq. of figure 2).
#[inline(always)]
fn twist_chunk(theta: &crate::math::profile::Profile, points: &mut [DVec3]) {
    let mut t = [0.0; crate::math::sincos::BLOCK];
    let mut s = [0.0; crate::math::sincos::BLOCK];
    let mut c = [0.0; crate::math::sincos::BLOCK];
    for block in points.chunks_mut(crate::math::sincos::BLOCK) {
        let n = block.len();
        for (ti, p) in t.iter_mut().zip(block.iter()) {
            *ti = theta.value(p.z);
        }
        crate::math::sincos::sin_cos_block(&t[..n], &mut s[..n], &mut c[..n]);
        for ((p, &si), &ci) in block.iter_mut().zip(&s).zip(&c) {
            *p = DVec3::new(p.x * ci - p.y * si, p.x * si + p.y * ci, p.z);
        }
    }
}

/// Parameters of `kind = "twist"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TwistSpec {
    /// The axis of the twist (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1] along the axis: θ grows from 0 at z0 to `angle_deg` at z1, constant outside (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// θ(z1) − θ(z0) in degrees.
    pub angle_deg: f64,
    /// "linear" (default) or "smooth" (C¹ smoothstep) growth of θ.
    #[serde(default)]
    pub profile: ProfileShape,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl KindSpec for TwistSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        let angle = finite("angle_deg", self.angle_deg)?.to_radians();
        placed(self.axis, self.placement.as_ref(), Box::new(Twist::new(z0, z1, angle, self.profile)?))
    }
    fn handles(&self) -> Vec<Handle> {
        axis_handles(self.axis, self.placement.as_ref(), self.range)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    fn twist(angle: f64, shape: bool) -> Twist {
        Twist::new(-0.5, 1.0, angle, if shape { ProfileShape::Smooth } else { ProfileShape::Linear }).unwrap()
    }

    #[test]
    fn the_wide_kernel_gives_the_baselines_bits() {
        for shape in [false, true] {
            crate::math::simd::check_same_bits(&twist(2.5, shape), &cloud(4099, DVec3::ZERO, 1.5));
        }
    }

    /// §3.2's substeps: s twists by θ(z)/s make the twist by θ(z), and s is
    /// the fewest whose arcs stay within the length asked, at the region's
    /// farthest corner from the axis; placed along y, the same.
    #[test]
    fn its_substeps_compose_to_the_twist_and_are_as_few_as_the_length_allows() {
        let region = Aabb::new(DVec3::new(-1.0, -0.5, -1.0), DVec3::new(2.0, 1.0, 1.5));
        let r = 5f64.sqrt();
        for (angle, length) in
            [(std::f64::consts::TAU, 0.5), (-12.0, 0.3), (0.01, 1.0), (4.0 * std::f64::consts::PI, 2.0)]
        {
            for shape in [false, true] {
                let t = twist(angle, shape);
                let (s, g) = t.substeps(&region, length).unwrap();
                let travel = r * angle.abs();
                assert!(s >= 1 && s as f64 * length >= travel * (1.0 - 1e-12), "{angle} {length}: {s}");
                assert!(s == 1 || (s - 1) as f64 * length < travel, "{angle} {length}: {s} is not the fewest");
                for p in cloud(200, DVec3::new(0.5, 0.25, 0.25), 1.0) {
                    let q = (0..s).fold(p, |q, _| g.apply(q));
                    assert!((q - t.apply(p)).length() < 1e-12 * s as f64, "{angle}, {s} substeps, at {p:?}");
                }
            }
        }
        assert!(twist(f64::MAX, false).substeps(&region, 0.1).is_none_or(|(s, _)| s == usize::MAX));
        let spec = |angle_deg: f64| TwistSpec {
            axis: Axis::Y,
            range: [-1.0, 1.0],
            angle_deg,
            profile: ProfileShape::Linear,
            placement: None,
        };
        let (f, sphere) = (spec(720.0).build().unwrap(), Aabb::cube(DVec3::ZERO, 1.0));
        let (s, g) = f.substeps(&sphere, 0.5).unwrap();
        // About y, the box's corners are √2 from the axis.
        assert_eq!(s, (2f64.sqrt() * 4.0 * std::f64::consts::PI / 0.5).ceil() as usize);
        for p in cloud(200, DVec3::ZERO, 1.0) {
            let q = (0..s).fold(p, |q, _| g.apply(q));
            assert!((q - f.apply(p)).length() < 1e-12 * s as f64, "{p:?}");
        }
    }

    proptest! {
        #[test]
        fn preserves_z_and_distance_to_axis(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0,
                                            a in -10.0f64..10.0, s: bool) {
            let t = twist(a, s);
            let p = DVec3::new(x, y, z);
            let q = t.apply(p);
            prop_assert_eq!(q.z, p.z);
            prop_assert!((q.truncate().length() - p.truncate().length()).abs() < 1e-12);
            if z < -0.5 { prop_assert!((q - p).length() < 1e-15); }
        }

        #[test]
        fn jacobian_normals_inverse_volume(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0,
                                           a in -10.0f64..10.0, s: bool,
                                           nx in -1.0f64..1.0, ny in -1.0f64..1.0, nz in 0.1f64..1.0) {
            let t = twist(a, s);
            let p = DVec3::new(x, y, z);
            prop_assume!((z + 0.5).abs() > 1e-4 && (z - 1.0).abs() > 1e-4);
            check_jacobian(&t, p, 1e-6).map_err(TestCaseError::fail)?;
            check_inverse(&t, p, 1e-12).map_err(TestCaseError::fail)?;
            check_normal(&t, p, DVec3::new(nx, ny, nz), 1e-4).map_err(TestCaseError::fail)?;
            prop_assert!((t.jacobian(p).determinant() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn batch_matches_single() {
        let pts: Vec<DVec3> = (0..10_000)
            .map(|i| {
                let f = f64::from(i);
                DVec3::new((f * 0.37).sin() * 3.0, (f * 0.11).cos() * 2.0, (f * 0.013).sin() * 2.0)
            })
            .collect();
        for a in [0.3, -7.0, 40.0] {
            check_batch(&twist(a, false), &pts, 1e-14).unwrap();
            check_batch(&twist(a, true), &pts, 1e-14).unwrap();
        }
    }

    #[test]
    fn invalid_parameters_are_errors() {
        assert!(matches!(Twist::new(1.0, 1.0, 1.0, ProfileShape::Linear), Err(ParamError::Invalid { .. })));
        assert!(matches!(Twist::new(0.0, 1.0, f64::NAN, ProfileShape::Linear), Err(ParamError::NotFinite { .. })));
        assert!(Twist::new(f64::INFINITY, 1.0, 1.0, ProfileShape::Linear).is_err());
    }
}
