//! Barr taper: scaling across the axis by a function of the position along it.
//!
//! Survey §2.1.1, figure 1; A. Barr, 1984. With z the axis and r(z) a profile
//! from r0 below z0 to r1 above z1: f(x, y, z) = (r(z) x, r(z) y, z).
//!
//! det J = r(z)²; with r0, r1 > 0 the map is a bijection and its inverse is
//! (x / r(z), y / r(z), z). A scale of 0 collapses space onto the axis (allowed,
//! without inverse).
//!
//! ```
//! use spacewarp::{Deformation, point::Taper, math::profile::ProfileShape};
//! use glam::DVec3;
//! let t = Taper::new(0.0, 1.0, 1.0, 0.5, ProfileShape::Linear)?;
//! assert_eq!(t.apply(DVec3::new(2.0, 2.0, 1.0)), DVec3::new(1.0, 1.0, 1.0));
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::interval;
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::math::profile::{Profile, ProfileShape};
use crate::placement::{placed, Axis, PlacementParams};
use crate::spec::{axis_handles, default_range};
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated taper (or, with one axis, Blanc's pinch).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Taper {
    r: Profile,
    /// Whether y is scaled too (taper) or only x (pinch).
    both: bool,
    /// Whether this is the inverse map (division by r).
    inverted: bool,
}

impl Taper {
    /// r grows monotonically from `r0` at `z0` to `r1` at `z1`.
    ///
    /// # Errors
    /// A value that is not finite, a negative scale, or z0 ≥ z1.
    pub fn new(z0: f64, z1: f64, r0: f64, r1: f64, shape: ProfileShape) -> Result<Self, ParamError> {
        Self::with_axes(z0, z1, r0, r1, shape, true)
    }

    pub(crate) fn with_axes(
        z0: f64,
        z1: f64,
        r0: f64,
        r1: f64,
        shape: ProfileShape,
        both: bool,
    ) -> Result<Self, ParamError> {
        crate::error::interval("range", [z0, z1])?;
        for (i, r) in [r0, r1].into_iter().enumerate() {
            let field = format!("scale[{i}]");
            crate::error::finite(&field, r)?;
            if r < 0.0 {
                return Err(ParamError::out_of_range(&field, r, "a scale >= 0 (negative scales mirror space)"));
            }
        }
        Ok(Self { r: Profile::new(z0, z1, r0, r1, shape), both, inverted: false })
    }

    /// k(z) and k'(z): r and r′, or 1/r and −r′/r² for the inverse.
    #[inline]
    fn factor(&self, z: f64) -> (f64, f64) {
        let r = self.r.value(z);
        let dr = self.r.derivative(z);
        if self.inverted {
            (1.0 / r, -dr / (r * r))
        } else {
            (r, dr)
        }
    }
}

impl Deformation for Taper {
    #[inline]
    fn apply(&self, p: DVec3) -> DVec3 {
        let r = self.r.value(p.z);
        let k = if self.inverted { 1.0 / r } else { r };
        DVec3::new(k * p.x, if self.both { k * p.y } else { p.y }, p.z)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let (k, dk) = self.factor(p.z);
        let (ky, dky) = if self.both { (k, dk) } else { (1.0, 0.0) };
        DMat3::from_cols(DVec3::new(k, 0.0, 0.0), DVec3::new(0.0, ky, 0.0), DVec3::new(dk * p.x, dky * p.y, 1.0))
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        (self.r.start() > 0.0 && self.r.end() > 0.0)
            .then(|| Box::new(Self { inverted: !self.inverted, ..*self }) as Box<dyn Deformation>)
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        if self.inverted || !self.r.is_linear() {
            for p in points {
                *p = self.apply(*p);
            }
            return;
        }
        // The linear profile inlined so that the loop vectorises.
        let (z0, inv, v0, dv) = self.r.coefficients();
        let ky = if self.both { 1.0 } else { 0.0 };
        crate::math::simd::dispatch(LinearTaper { coefficients: [z0, inv, v0, dv, ky], points });
    }
}

crate::math::simd::kernel!(
    /// The linear taper of a chunk: k(z) = v0 + dv·clamp((z − z0)·inv), x·k
    /// and y·(1 + ky·(k − 1)), compiled for the CPU.
    LinearTaper<'a> { coefficients: [f64; 5], points: &'a mut [DVec3] } => {
        let [z0, inv, v0, dv, ky] = coefficients;
        for p in points {
            let t = ((p.z - z0) * inv).clamp(0.0, 1.0);
            let k = v0 + dv * t;
            p.x *= k;
            p.y *= 1.0 + ky * (k - 1.0);
        }
    }
);

/// Parameters of `kind = "taper"` and `kind = "pinch"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaperSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1] along the axis (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// [r0, r1]: the scale below z0 and above z1, monotonic between (≥ 0, unitless).
    pub scale: [f64; 2],
    /// "linear" (default) or "smooth".
    #[serde(default)]
    pub profile: ProfileShape,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl KindSpec for TaperSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        let t = Taper::new(z0, z1, self.scale[0], self.scale[1], self.profile)?;
        placed(self.axis, self.placement.as_ref(), Box::new(t))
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
        let t = Taper::new(-0.7, 0.9, 0.4, 1.7, ProfileShape::Linear).unwrap();
        crate::math::simd::check_same_bits(&t, &cloud(4099, DVec3::ZERO, 1.5));
    }

    proptest! {
        #[test]
        fn properties(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0,
                      r0 in 0.1f64..3.0, r1 in 0.1f64..3.0, smooth: bool, both: bool) {
            prop_assume!((z + 1.0).abs() > 1e-4 && (z - 1.0).abs() > 1e-4);
            let shape = if smooth { ProfileShape::Smooth } else { ProfileShape::Linear };
            let t = Taper::with_axes(-1.0, 1.0, r0, r1, shape, both).unwrap();
            let p = DVec3::new(x, y, z);
            check_jacobian(&t, p, 1e-6).map_err(TestCaseError::fail)?;
            check_inverse(&t, p, 1e-12).map_err(TestCaseError::fail)?;
            check_jacobian(&*t.inverse().unwrap(), p, 1e-6).map_err(TestCaseError::fail)?;
            check_normal(&t, p, DVec3::new(0.3, -0.5, 0.8), 1e-4).map_err(TestCaseError::fail)?;
            let (r, _) = t.factor(z);
            let expected = if both { r * r } else { r };
            prop_assert!((t.jacobian(p).determinant() - expected).abs() < 1e-9);
        }
    }

    #[test]
    fn batch_matches_single_and_errors_are_typed() {
        let pts: Vec<DVec3> = (0..5000)
            .map(|i| {
                let f = f64::from(i);
                DVec3::new((f * 0.37).sin(), (f * 0.11).cos(), (f * 0.013).sin() * 2.0)
            })
            .collect();
        for both in [true, false] {
            check_batch(&Taper::with_axes(-0.5, 1.0, 1.0, 0.2, ProfileShape::Linear, both).unwrap(), &pts, 1e-15)
                .unwrap();
        }
        assert!(matches!(Taper::new(0.0, 1.0, -1.0, 1.0, ProfileShape::Linear), Err(ParamError::OutOfRange { .. })));
        assert!(Taper::new(0.0, 1.0, 0.0, 1.0, ProfileShape::Linear).unwrap().inverse().is_none());
        assert!(Taper::new(0.0, 1.0, 1.0, f64::NAN, ProfileShape::Linear).is_err());
    }
}
