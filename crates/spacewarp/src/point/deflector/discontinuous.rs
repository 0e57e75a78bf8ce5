//! The discontinuous deflector: space cut in two (survey §2.1.4, eq. 10).
//!
//! The ball is split by the plane through c perpendicular to t. Ray map (eq. 10):
//! p − t w in the half that t points to, p + t w in the other, w = (1 − ρ²/r²)².
//! The shape map is the translate deflector's shape map with +t in the first half
//! and −t in the second (each half stays in its half, so a gap opens along the
//! disk: the cut). The ray map is its left inverse: ray(shape(p)) = p for every p,
//! while ray points inside the gap come from no point of the shape. On the disk
//! itself both maps are the identity; the Jacobian jumps across it.
//!
//! ```
//! use spacewarp::{Deformation, point::DiscontinuousDeflector};
//! use glam::DVec3;
//! let f = DiscontinuousDeflector::new([0.0; 3], 1.0, [0.0, 0.0, 0.3])?;
//! assert!(f.apply(DVec3::new(0.0, 0.0, 1e-9)).z > 0.2);
//! assert!(f.apply(DVec3::new(0.0, 0.0, -1e-9)).z < -0.2);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use super::translate::TranslateDeflector;
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::placement::{placed, Axis};
use crate::point::deflector::translate::{translate_handles, TranslateDeflectorSpec};
use crate::point::deflector::DeflectorMap;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated discontinuous deflector: the shape map, or with `ray` eq. 10.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscontinuousDeflector {
    half: TranslateDeflector,
    ray: bool,
}

impl DiscontinuousDeflector {
    /// The shape map of the deflector of ball (`center`, `radius`) and translation `t`.
    ///
    /// # Errors
    /// As the translate deflector's: ‖t‖ ≤ 3√3 r/8.
    pub fn new(center: [f64; 3], radius: f64, t: [f64; 3]) -> Result<Self, ParamError> {
        Ok(Self { half: TranslateDeflector::new(center, radius, t)?, ray: false })
    }

    /// The map applied to rays: eq. 10 as printed.
    ///
    /// # Errors
    /// As [`DiscontinuousDeflector::new`].
    pub fn ray_map(center: [f64; 3], radius: f64, t: [f64; 3]) -> Result<Self, ParamError> {
        Ok(Self { ray: true, ..Self::new(center, radius, t)? })
    }

    /// The translate deflector of the half of `p`, `None` on the cutting plane.
    #[inline]
    fn side(&self, p: DVec3) -> Option<TranslateDeflector> {
        let d = (p - self.half.ball().center).dot(self.half.translation());
        if d > 0.0 {
            Some(self.half)
        } else if d < 0.0 {
            Some(self.half.with_sign(-1.0))
        } else {
            None
        }
    }
}

impl Deformation for DiscontinuousDeflector {
    fn apply(&self, p: DVec3) -> DVec3 {
        match self.side(p) {
            Some(h) if self.ray => h.ray_point(p),
            Some(_) => {
                // The batch kernel, so that one point and a batch agree bit for bit.
                let mut one = [p];
                self.apply_chunk(&mut one);
                one[0]
            }
            None => p,
        }
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        match self.side(p) {
            Some(h) if self.ray => h.ray_jacobian(p),
            Some(h) => h.shape_jacobian(p),
            None => DMat3::IDENTITY,
        }
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.half.ball().aabb())
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        if self.ray {
            for p in points {
                *p = self.apply(*p);
            }
            return;
        }
        let t = self.half.translation();
        self.half.shape_chunk_sided(points, |u| {
            let d = u.dot(t);
            if d > 0.0 {
                1.0
            } else if d < 0.0 {
                -1.0
            } else {
                0.0
            }
        });
    }

    /// The ray map of a shape map (a left inverse), and back.
    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { ray: !self.ray, ..*self }))
    }
}

/// Parameters of `kind = "discontinuous_deflector"`: those of the translate deflector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(transparent)]
pub struct DiscontinuousDeflectorSpec(pub TranslateDeflectorSpec);

impl KindSpec for DiscontinuousDeflectorSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let s = &self.0;
        let f = match s.map {
            DeflectorMap::Shape => DiscontinuousDeflector::new(s.center, s.radius, s.translation)?,
            DeflectorMap::Ray => DiscontinuousDeflector::ray_map(s.center, s.radius, s.translation)?,
        };
        placed(Axis::Z, s.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        translate_handles(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn shape_then_ray_is_the_identity(x in -1.5f64..1.5, y in -1.5f64..1.5, z in -1.5f64..1.5, frac in 0.0f64..1.0) {
            let t = [0.3, -0.2, 0.4];
            let len = DVec3::from_array(t).length();
            let scale = frac * crate::point::deflector::max_translation(1.0) / len;
            let t = [t[0] * scale, t[1] * scale, t[2] * scale];
            let f = DiscontinuousDeflector::new([0.0; 3], 1.0, t).unwrap();
            let p = DVec3::new(x, y, z);
            check_inverse(&f, p, 1e-9).map_err(TestCaseError::fail)?;
            prop_assert!(f.jacobian(p).determinant() > 0.0);
            check_identity_outside(&f, p).map_err(TestCaseError::fail)?;
            // Each half stays in its half.
            let side = |q: DVec3| q.dot(DVec3::from_array(t)).signum();
            prop_assert_eq!(side(f.apply(p)), side(p));
        }
    }

    #[test]
    fn batch_agrees_with_single_points() {
        let mut pts = cloud(20_000, DVec3::ZERO, 1.0);
        pts.extend([DVec3::ZERO, DVec3::new(0.3, 0.2, 0.0)]);
        let f = DiscontinuousDeflector::new([0.0; 3], 0.9, [0.0, 0.1, 0.3]).unwrap();
        check_batch(&f, &pts, 1e-14).unwrap();
        crate::math::simd::check_chunk_is_apply(&f, &pts);
    }

    #[test]
    fn the_cut_opens_a_gap() {
        let f = DiscontinuousDeflector::new([0.0; 3], 1.0, [0.0, 0.0, 0.3]).unwrap();
        let up = f.apply(DVec3::new(0.0, 0.0, 1e-12));
        let down = f.apply(DVec3::new(0.0, 0.0, -1e-12));
        assert!(up.z - down.z > 0.4);
    }
}
