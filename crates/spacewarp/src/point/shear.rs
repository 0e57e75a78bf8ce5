//! Blanc shear: a translation of x by a function of z (survey §2.1.2, figure 6).
//!
//! C. Blanc, 1994. The survey's formula was an image; with s(z) a profile from
//! 0 below z0 to the offset δ above z1: f(x, y, z) = (x + s(z), y, z).
//! det J = 1 (volume is preserved) and the inverse is the shear by −δ.
//!
//! ```
//! use spacewarp::{Deformation, point::Shear, math::profile::ProfileShape};
//! use glam::DVec3;
//! let s = Shear::new(0.0, 1.0, 0.5, ProfileShape::Linear)?;
//! assert_eq!(s.apply(DVec3::new(0.0, 0.0, 2.0)), DVec3::new(0.5, 0.0, 2.0));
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

/// A validated shear of x along z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shear {
    s: Profile,
}

impl Shear {
    /// x moves by s(z), from 0 at `z0` to `offset` at `z1`.
    ///
    /// # Errors
    /// A value that is not finite, or z0 ≥ z1.
    pub fn new(z0: f64, z1: f64, offset: f64, shape: ProfileShape) -> Result<Self, ParamError> {
        crate::error::interval("range", [z0, z1])?;
        crate::error::finite("offset", offset)?;
        Ok(Self { s: Profile::new(z0, z1, 0.0, offset, shape) })
    }
}

impl Deformation for Shear {
    #[inline]
    fn apply(&self, p: DVec3) -> DVec3 {
        DVec3::new(p.x + self.s.value(p.z), p.y, p.z)
    }
    fn jacobian(&self, p: DVec3) -> DMat3 {
        DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::new(self.s.derivative(p.z), 0.0, 1.0))
    }
    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { s: self.s.scaled(-1.0) }))
    }
}

/// Parameters of `kind = "shear"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ShearSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1] along the axis (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// The translation of the first transverse axis above z1 (length).
    pub offset: f64,
    /// "linear" (default) or "smooth".
    #[serde(default)]
    pub profile: ProfileShape,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl KindSpec for ShearSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        placed(self.axis, self.placement.as_ref(), Box::new(Shear::new(z0, z1, self.offset, self.profile)?))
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

    proptest! {
        #[test]
        fn properties(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0, d in -3.0f64..3.0, smooth: bool) {
            prop_assume!(z.abs() > 1e-4 && (z - 1.0).abs() > 1e-4);
            let s = Shear::new(0.0, 1.0, d, if smooth { ProfileShape::Smooth } else { ProfileShape::Linear }).unwrap();
            let p = DVec3::new(x, y, z);
            check_jacobian(&s, p, 1e-6).map_err(TestCaseError::fail)?;
            check_inverse(&s, p, 1e-12).map_err(TestCaseError::fail)?;
            check_normal(&s, p, DVec3::new(0.2, 0.9, -0.3), 1e-4).map_err(TestCaseError::fail)?;
            prop_assert!((s.jacobian(p).determinant() - 1.0).abs() < 1e-15);
            if z < 0.0 { prop_assert_eq!(s.apply(p), p); }
        }
    }
}
