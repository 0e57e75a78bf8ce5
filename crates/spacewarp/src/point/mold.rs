//! Blanc mold: a radial scale by a function of the angle about the axis
//! (survey §2.1.2, figure 5).
//!
//! C. Blanc, 1994. The survey's formula was an image; the mold scales the
//! distance to the axis by a shape function of the polar angle φ = atan2(y, x).
//! We use the periodic shape function m(φ) = 1 + a cos(k(φ − φ0)) with k lobes:
//!
//! f(x, y, z) = (m(φ) x, m(φ) y, z).
//!
//! φ is preserved, det J = m(φ)² > 0 for |a| < 1, and the inverse divides by
//! m(φ). The Jacobian is undefined on the axis itself (x = y = 0), where f is
//! continuous but not differentiable.
//!
//! ```
//! use spacewarp::{Deformation, point::Mold};
//! use glam::DVec3;
//! let m = Mold::new(4, 0.5, 0.0)?;
//! assert!((m.apply(DVec3::new(1.0, 0.0, 0.0)) - DVec3::new(1.5, 0.0, 0.0)).length() < 1e-15);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::finite;
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::math::real::{atan2, sin_cos};
use crate::placement::{placed, Axis, PlacementParams};
use crate::spec::axis_handles;
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated mold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mold {
    lobes: f64,
    amplitude: f64,
    phase: f64,
    inverted: bool,
}

impl Mold {
    /// m(φ) = 1 + `amplitude`·cos(`lobes`·(φ − `phase`)), phase in radians.
    ///
    /// # Errors
    /// `lobes` = 0, |amplitude| ≥ 1 (m would vanish: a foldover) or a value that is not finite.
    pub fn new(lobes: u32, amplitude: f64, phase: f64) -> Result<Self, ParamError> {
        if lobes == 0 {
            return Err(ParamError::out_of_range("lobes", 0.0, "an integer >= 1"));
        }
        crate::error::finite("amplitude", amplitude)?;
        crate::error::finite("phase", phase)?;
        if amplitude.abs() >= 1.0 {
            return Err(ParamError::out_of_range("amplitude", amplitude, "-1 < amplitude < 1"));
        }
        Ok(Self { lobes: f64::from(lobes), amplitude, phase, inverted: false })
    }

    /// The factor k(φ) and dk/dφ: m and m′, or 1/m and −m′/m² for the inverse.
    #[inline]
    fn factor(&self, phi: f64) -> (f64, f64) {
        let (s, c) = sin_cos(self.lobes * (phi - self.phase));
        let m = 1.0 + self.amplitude * c;
        let dm = -self.amplitude * self.lobes * s;
        if self.inverted {
            (1.0 / m, -dm / (m * m))
        } else {
            (m, dm)
        }
    }
}

impl Deformation for Mold {
    fn apply(&self, p: DVec3) -> DVec3 {
        let (k, _) = self.factor(atan2(p.y, p.x));
        DVec3::new(k * p.x, k * p.y, p.z)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let rho2 = p.x * p.x + p.y * p.y;
        let (k, dk) = self.factor(atan2(p.y, p.x));
        if rho2 == 0.0 {
            return DMat3::from_diagonal(DVec3::new(k, k, 1.0));
        }
        let (kx, ky) = (-dk * p.y / rho2, dk * p.x / rho2);
        DMat3::from_cols(DVec3::new(k + p.x * kx, p.y * kx, 0.0), DVec3::new(p.x * ky, k + p.y * ky, 0.0), DVec3::Z)
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { inverted: !self.inverted, ..*self }))
    }
}

/// Parameters of `kind = "mold"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MoldSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// Number of lobes k ≥ 1 of the shape function.
    pub lobes: u32,
    /// Amplitude a, with |a| < 1 (unitless).
    pub amplitude: f64,
    /// Phase φ0 of the first lobe, in degrees (default 0).
    #[serde(default)]
    pub phase_deg: f64,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl KindSpec for MoldSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let phase = finite("phase_deg", self.phase_deg)?.to_radians();
        placed(self.axis, self.placement.as_ref(), Box::new(Mold::new(self.lobes, self.amplitude, phase)?))
    }
    fn handles(&self) -> Vec<Handle> {
        axis_handles(self.axis, self.placement.as_ref(), [-1.2, 1.2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn properties(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0,
                      k in 1u32..8, a in -0.95f64..0.95, ph in -3.0f64..3.0) {
            prop_assume!(x.hypot(y) > 1e-3);
            let m = Mold::new(k, a, ph).unwrap();
            let p = DVec3::new(x, y, z);
            check_jacobian(&m, p, 1e-6).map_err(TestCaseError::fail)?;
            check_inverse(&m, p, 1e-12).map_err(TestCaseError::fail)?;
            check_normal(&m, p, DVec3::new(0.2, 0.9, -0.3), 1e-4).map_err(TestCaseError::fail)?;
            let q = m.apply(p);
            let turn = (q.y.atan2(q.x) - y.atan2(x)).abs();
            prop_assert!(turn < 1e-12 || (turn - std::f64::consts::TAU).abs() < 1e-12);
            let (mm, _) = m.factor(y.atan2(x));
            prop_assert!((m.jacobian(p).determinant() - mm * mm).abs() < 1e-9);
        }
    }

    #[test]
    fn invalid_parameters_are_errors() {
        assert!(Mold::new(0, 0.2, 0.0).is_err());
        assert!(Mold::new(3, 1.0, 0.0).is_err());
        assert!(Mold::new(3, f64::NAN, 0.0).is_err());
    }
}
