//! Blanc pinch: a taper of one transverse axis (survey §2.1.2, figure 4).
//!
//! C. Blanc, "A Generic Implementation of Axial Procedural Deformation
//! Techniques", Graphics Gems V, 1994. The survey's formula was an image; Blanc's
//! pinch scales x alone by a shape function of z: f(x, y, z) = (r(z) x, y, z),
//! so a superellipsoid is squeezed flat towards one end. det J = r(z).
//!
//! ```
//! use spacewarp::{Deformation, point::Pinch, math::profile::ProfileShape};
//! use glam::DVec3;
//! let p = Pinch::new(0.0, 1.0, 1.0, 0.0, ProfileShape::Linear)?;
//! assert_eq!(p.apply(DVec3::new(2.0, 2.0, 1.0)), DVec3::new(0.0, 2.0, 1.0));
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::interval;
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::math::profile::ProfileShape;
use crate::placement::placed;
use crate::point::taper::Taper;
use crate::point::taper::TaperSpec;
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated pinch of x along z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinch(Taper);

impl Pinch {
    /// x is scaled by r, monotonic from `r0` at `z0` to `r1` at `z1`.
    ///
    /// # Errors
    /// A value that is not finite, a negative scale, or z0 ≥ z1.
    pub fn new(z0: f64, z1: f64, r0: f64, r1: f64, shape: ProfileShape) -> Result<Self, ParamError> {
        Taper::with_axes(z0, z1, r0, r1, shape, false).map(Self)
    }
}

impl Deformation for Pinch {
    fn apply(&self, p: DVec3) -> DVec3 {
        self.0.apply(p)
    }
    fn jacobian(&self, p: DVec3) -> DMat3 {
        self.0.jacobian(p)
    }
    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        self.0.inverse()
    }
    fn apply_chunk(&self, points: &mut [DVec3]) {
        self.0.apply_chunk(points);
    }
}

/// Parameters of `kind = "pinch"`: those of a taper, applied to the first transverse axis only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(transparent)]
pub struct PinchSpec(pub TaperSpec);

impl KindSpec for PinchSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let s = &self.0;
        let (z0, z1) = interval("range", s.range)?;
        let t = Pinch::new(z0, z1, s.scale[0], s.scale[1], s.profile)?;
        placed(s.axis, s.placement.as_ref(), Box::new(t))
    }
    fn handles(&self) -> Vec<Handle> {
        self.0.handles()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;

    #[test]
    fn pinches_x_only() {
        let p = Pinch::new(-1.0, 1.0, 1.0, 0.25, ProfileShape::Smooth).unwrap();
        let q = DVec3::new(0.7, -0.4, 0.3);
        assert_eq!(p.apply(q).y, q.y);
        assert_eq!(p.apply(q).z, q.z);
        check_jacobian(&p, q, 1e-6).unwrap();
        check_inverse(&p, q, 1e-12).unwrap();
        assert_eq!(p.apply(DVec3::new(0.7, -0.4, -3.0)), DVec3::new(0.7, -0.4, -3.0));
    }
}
