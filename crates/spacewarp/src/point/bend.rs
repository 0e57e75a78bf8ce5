//! Barr bend: the axis is bent onto a circular arc (survey §2.1.1, figure 3).
//!
//! A. Barr, "Global and Local Deformations of Solid Primitives", 1984. The
//! survey's formula was an image; we reconstruct it with the conventions of
//! DESIGN.md. With z the axis, the bent part [z0, z1], ρ the signed radius of
//! curvature and ẑ = clamp(z, z0, z1), θ = (ẑ − z0)/ρ, e = z − ẑ:
//!
//! f(x, y, z) = (x cos θ + ρ(1 − cos θ) + e sin θ,  y,  z0 + (ρ − x) sin θ + e cos θ).
//!
//! Space bends about lines parallel to e_y: the part z < z0 is left alone, the
//! axis between z0 and z1 becomes an arc of radius |ρ| centred at (ρ, ·, z0) that
//! keeps arc length, and the part beyond z1 follows rigidly along the arc's end
//! tangent. A positive angle bends the axis towards +x. det J = 1 − x/ρ in the
//! bent part: the map folds where x/ρ > 1 (beyond the centre of curvature), the
//! singular set being the plane x = ρ; 1 elsewhere. It has no global inverse
//! (for angles past 180° the rigid part can overlap the untouched one).
//!
//! ```
//! use spacewarp::{Deformation, point::Bend};
//! use glam::DVec3;
//! let b = Bend::new(0.0, 1.0, std::f64::consts::PI)?; // a half circle of radius 1/π
//! let top = b.apply(DVec3::new(0.0, 0.0, 1.0));
//! assert!((top - DVec3::new(2.0 / std::f64::consts::PI, 0.0, 0.0)).length() < 1e-12);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::{finite, interval};
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::placement::{placed, Axis, PlacementParams};
use crate::spec::{axis_handles, default_range};
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated bend of the part [z0, z1] of the z axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bend {
    z0: f64,
    z1: f64,
    /// Signed radius of curvature; infinite for a zero angle.
    rho: f64,
}

impl Bend {
    /// Bends [z0, z1] by the total angle `angle` (radians): ρ = (z1 − z0)/angle.
    ///
    /// # Errors
    /// A value that is not finite, or z0 ≥ z1.
    pub fn new(z0: f64, z1: f64, angle: f64) -> Result<Self, ParamError> {
        crate::error::interval("range", [z0, z1])?;
        crate::error::finite("angle", angle)?;
        let rho = if angle == 0.0 { f64::INFINITY } else { (z1 - z0) / angle };
        Ok(Self { z0, z1, rho })
    }

    /// The signed radius of curvature ρ (infinite for no bend).
    #[must_use]
    pub fn rho(&self) -> f64 {
        self.rho
    }
}

/// The bend of one point, given θ and its sine and cosine.
#[inline(always)]
pub(crate) fn bend_point(p: DVec3, z0: f64, z1: f64, rho: f64, _theta: f64, s: f64, c: f64) -> DVec3 {
    let e = p.z - p.z.clamp(z0, z1);
    // 1 − cos θ without cancellation for small θ.
    let one_minus_c = if c > 0.0 { s * s / (1.0 + c) } else { 1.0 - c };
    DVec3::new(p.x * c + rho * one_minus_c + e * s, p.y, z0 + rho * s - p.x * s + e * c)
}

impl Deformation for Bend {
    #[inline]
    fn apply(&self, p: DVec3) -> DVec3 {
        if self.rho.is_infinite() {
            return p;
        }
        // As the batch kernel computes it, to agree with it bit for bit.
        let theta = (p.z.clamp(self.z0, self.z1) - self.z0) * (1.0 / self.rho);
        let (s, c) = crate::math::sincos::sin_cos(theta);
        bend_point(p, self.z0, self.z1, self.rho, theta, s, c)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        if self.rho.is_infinite() {
            return DMat3::IDENTITY;
        }
        let theta = (p.z.clamp(self.z0, self.z1) - self.z0) / self.rho;
        let (s, c) = crate::math::sincos::sin_cos(theta);
        let k = if (self.z0..=self.z1).contains(&p.z) { 1.0 - p.x / self.rho } else { 1.0 };
        DMat3::from_cols(DVec3::new(c, 0.0, -s), DVec3::Y, DVec3::new(k * s, 0.0, k * c))
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        if !self.rho.is_infinite() {
            crate::math::simd::dispatch(BendChunk { z: (self.z0, self.z1), rho: self.rho, points });
        }
    }
}

crate::math::simd::kernel!(
    /// [`bend_chunk`], compiled for the CPU.
    BendChunk<'a> { z: (f64, f64), rho: f64, points: &'a mut [DVec3] } => bend_chunk(z.0, z.1, rho, points)
);

/// Bends a chunk of points (see the module docs); `rho` the signed radius.
#[inline(always)]
fn bend_chunk(z0: f64, z1: f64, rho: f64, points: &mut [DVec3]) {
    let mut t = [0.0; crate::math::sincos::BLOCK];
    let mut s = [0.0; crate::math::sincos::BLOCK];
    let mut c = [0.0; crate::math::sincos::BLOCK];
    let inv_rho = 1.0 / rho;
    for block in points.chunks_mut(crate::math::sincos::BLOCK) {
        let n = block.len();
        for (ti, p) in t.iter_mut().zip(block.iter()) {
            *ti = (p.z.clamp(z0, z1) - z0) * inv_rho;
        }
        crate::math::sincos::sin_cos_block(&t[..n], &mut s[..n], &mut c[..n]);
        for (((p, &si), &ci), &th) in block.iter_mut().zip(&s).zip(&c).zip(&t) {
            *p = bend_point(*p, z0, z1, rho, th, si, ci);
        }
    }
}

/// Parameters of `kind = "bend"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BendSpec {
    /// The axis (default "z"); the bend turns it towards the first transverse axis.
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1]: the bent part; identity before z0, rigid beyond z1 (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// Total bend angle in degrees; the radius is ρ = (z1 − z0)/θ.
    pub angle_deg: f64,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl KindSpec for BendSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        let angle = finite("angle_deg", self.angle_deg)?.to_radians();
        placed(self.axis, self.placement.as_ref(), Box::new(Bend::new(z0, z1, angle)?))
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

    #[test]
    fn the_wide_kernel_gives_the_baselines_bits() {
        for angle in [1.3, -2.0] {
            crate::math::simd::check_same_bits(&Bend::new(-0.5, 0.8, angle).unwrap(), &cloud(4099, DVec3::ZERO, 1.5));
        }
    }

    proptest! {
        #[test]
        fn jacobian_and_normals(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -2.0f64..3.0,
                                a in -6.0f64..6.0, nx in -1.0f64..1.0, ny in -1.0f64..1.0) {
            prop_assume!(a.abs() > 1e-3 && z.abs() > 1e-4 && (z - 1.0).abs() > 1e-4);
            let b = Bend::new(0.0, 1.0, a).unwrap();
            let p = DVec3::new(x, y, z);
            prop_assume!((1.0 - x / b.rho()).abs() > 1e-2);
            check_jacobian(&b, p, 1e-6).map_err(TestCaseError::fail)?;
            check_normal(&b, p, DVec3::new(nx, ny, 0.5), 1e-4).map_err(TestCaseError::fail)?;
            if z < 0.0 { prop_assert_eq!(b.apply(p), p); }
        }

        #[test]
        fn axis_becomes_an_arc_of_radius_rho_with_its_length(a in 0.05f64..6.2, z0 in -1.0f64..1.0, len in 0.1f64..3.0) {
            let b = Bend::new(z0, z0 + len, a).unwrap();
            let centre = DVec3::new(b.rho(), 0.0, z0);
            let n = 2000;
            let mut arc = 0.0;
            let mut last = b.apply(DVec3::new(0.0, 0.0, z0));
            for i in 1..=n {
                let z = z0 + len * f64::from(i) / f64::from(n);
                let q = b.apply(DVec3::new(0.0, 0.0, z));
                prop_assert!(((q - centre).length() - b.rho().abs()).abs() < 1e-12);
                arc += (q - last).length();
                last = q;
            }
            prop_assert!((arc - len).abs() < 1e-6 * len, "arc {} vs {}", arc, len);
        }
    }

    #[test]
    fn beyond_the_range_is_rigid_and_batch_matches() {
        let b = Bend::new(0.0, 1.0, 2.0).unwrap();
        let j = b.jacobian(DVec3::new(0.3, 0.1, 1.7));
        assert!(crate::math::rotation::is_rotation(j, 1e-12));
        let pts: Vec<DVec3> = (0..5000)
            .map(|i| {
                let f = f64::from(i);
                DVec3::new((f * 0.37).sin(), (f * 0.11).cos(), (f * 0.013).sin() * 2.0)
            })
            .collect();
        for a in [1e-9, 0.5, -3.0, 9.0] {
            check_batch(&Bend::new(-0.2, 1.0, a).unwrap(), &pts, 1e-13).unwrap();
        }
        let straight = Bend::new(0.0, 1.0, 0.0).unwrap();
        assert_eq!(straight.apply(DVec3::ONE), DVec3::ONE);
    }

    #[test]
    fn invalid_parameters_are_errors() {
        assert!(Bend::new(1.0, 0.0, 1.0).is_err());
        assert!(Bend::new(0.0, 1.0, f64::INFINITY).is_err());
    }
}
