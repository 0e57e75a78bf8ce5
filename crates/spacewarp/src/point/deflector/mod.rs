//! Kurzion–Yagel ray deflectors (survey §2.1.4, eq. 6–10; Y. Kurzion and
//! R. Yagel, "Interactive Space Deformation with Hardware Assisted Rendering",
//! IEEE CG&A 1997).
//!
//! A deflector acts in the ball of radius r about c, with ρ = ‖p − c‖ (eq. 6).
//! The survey's equations are the maps applied to *rays*, the inverse of what the
//! artist sees on the shape. Each deflector here offers both: `ray_map` builds
//! the equation as printed, in closed form; `new` builds the shape map, its
//! inverse. The two are each other's [`inverse`](crate::Deformation::inverse).
//!
//! | deflector | ray map | shape map | parameters that keep it invertible |
//! |---|---|---|---|
//! | translate | eq. 7 | safeguarded Newton on one scalar | ‖t‖ ≤ 3√3 r/8 |
//! | rotate | eq. 8 | closed form (rotation by −θ′) | any θ |
//! | scale | eq. 9 | safeguarded Newton on the radius | −27/16 < s ≤ 1 |
//! | discontinuous | eq. 10 | translate's, per half-ball | ‖t‖ ≤ 3√3 r/8 |
//!
//! The survey prints the translate bound under eq. 8 and "θ ∈ R" under eq. 7
//! and 10: the bound belongs to the translations. The rotate deflector turns
//! each sphere about c rigidly, so it is a bijection for any angle. For the scale
//! deflector the survey gives s ∈ [−1, 1]; the radial map ρ ↦ ρ(1 − s(1 − ρ²/r²)⁴)
//! has derivative 1 − s(1 − x)³(1 − 9x), x = ρ²/r², whose factor ranges over
//! [−16/27, 1], so the exact bound is −27/16 < s ≤ 1 (at s = 1 the centre is a
//! singular point of the ray map, and the shape map has an infinite derivative there).

pub(crate) mod discontinuous;
pub use discontinuous::{DiscontinuousDeflector, DiscontinuousDeflectorSpec};
pub(crate) mod rotate;
pub use rotate::{RotateDeflector, RotateDeflectorSpec};
pub(crate) mod scale;
pub use scale::{ScaleDeflector, ScaleDeflectorSpec, MIN_SCALE};
pub(crate) mod translate;
pub use translate::{TranslateDeflector, TranslateDeflectorSpec};

use crate::error::{finite3, positive};
use crate::{Aabb, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The ball of a deflector: a finite centre and a positive radius (its
/// fields are private, so a ball is always one [`Ball::new`] accepted).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ball {
    /// Centre c.
    pub(crate) center: DVec3,
    /// Radius r > 0.
    pub(crate) radius: f64,
}

impl Ball {
    /// A validated ball.
    ///
    /// # Errors
    /// A centre that is not finite or a radius that is not positive.
    pub fn new(center: [f64; 3], radius: f64) -> Result<Self, ParamError> {
        Ok(Self { center: finite3("center", center)?, radius: positive("radius", radius)? })
    }

    /// The centre c.
    #[must_use]
    pub fn center(&self) -> DVec3 {
        self.center
    }

    /// The radius r > 0.
    #[must_use]
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The box around the ball: outside it every deflector is the identity.
    #[must_use]
    pub fn aabb(&self) -> Aabb {
        Aabb::cube(self.center, self.radius)
    }

    /// x = ρ²/r² of `p`.
    #[inline]
    #[must_use]
    pub fn x(&self, p: DVec3) -> f64 {
        (p - self.center).length_squared() / (self.radius * self.radius)
    }
}

/// The largest translation a translate or discontinuous deflector of radius r
/// accepts: 3√3 r / 8, where det J of eq. 7 first reaches 0.
#[must_use]
pub fn max_translation(radius: f64) -> f64 {
    3.0 * 3f64.sqrt() * radius / 8.0
}

/// Which direction of a ray deflector to apply.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DeflectorMap {
    /// What the artist sees: the inverse of the survey's equation.
    #[default]
    Shape,
    /// The survey's equation as printed: the map applied to rays.
    Ray,
}
