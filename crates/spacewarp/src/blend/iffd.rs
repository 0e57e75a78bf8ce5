//! Implicit free-form deformations (IFFD, survey §2.5.4, eq. 44–45; Crespin
//! 1999).
//!
//! A skeleton — a point, a segment or a polyline — generates a field
//! φ(p) = F(d(p)/R) ∈ [0, 1], F a falloff of the distance d to the skeleton
//! (1 on it, 0 beyond the radius R), which modulates a transformation M:
//!
//! f(p) = p + φ(p)(M p − p)   (eq. 44).
//!
//! Several IFFDs combine by one of the two blendings of figures 21 and 22.
//! The survey lost both formulas; reconstructed from its captions:
//!
//! * [`IffdBlending::Normalized`] (figure 21, "blending weights based on summed
//!   displacement magnitudes"): f(p) = Σ φ_i M_i p / Σ φ_i where σ = Σ φ_i > 0,
//!   p elsewhere — each point goes to the φ-weighted mean of its images. It is
//!   defined only where some φ_i > 0 and, as the caption says, discontinuous at
//!   the interface σ = 0: just inside, a point goes all the way to the mean
//!   image; just outside, it stays. Useful when the shape lies wholly inside
//!   the field. (Test `the_normalized_blending_jumps_at_the_field_boundary`.)
//! * [`IffdBlending::Profile`] (figure 22, eq. 45): the same mean displacement
//!   scaled by γ(σ) = 1 − (1 − σ²)² for σ ∈ [0, 1] and 1 beyond:
//!   f(p) = p + γ(σ) Σ φ_i (M_i p − p) / Σ φ_i. γ → 0 with σ, so the blend is
//!   continuous everywhere, and equals the normalised one where σ ≥ 1. (Test
//!   `the_profile_blending_is_continuous`.) The caption's discontinuity "near
//!   the intersection of segments" comes from the segments' distance fields,
//!   not from the blending.
//!
//! A single IFFD under either blending is not eq. 44 (its image is M p
//! wherever φ > 0 for the normalised one); [`Iffd::single`] is eq. 44.

use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::falloff::Falloff;
use crate::math::screw::{Affine, AffineLog};
use crate::motion::MotionSpec;
use crate::{Aabb, Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The skeleton of a field.
#[derive(Clone, Debug, PartialEq)]
pub enum Skeleton {
    /// A point.
    Point(DVec3),
    /// A segment.
    Segment(DVec3, DVec3),
    /// A polyline (a curve skeleton), at least two points.
    Polyline(Vec<DVec3>),
}

impl Skeleton {
    /// The distance from `p` to the skeleton.
    #[must_use]
    pub fn distance(&self, p: DVec3) -> f64 {
        let segment = |a: DVec3, b: DVec3| {
            let ab = b - a;
            let t =
                if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
            (p - (a + ab * t)).length()
        };
        match self {
            Self::Point(c) => (p - *c).length(),
            Self::Segment(a, b) => segment(*a, *b),
            Self::Polyline(v) => v.windows(2).map(|w| segment(w[0], w[1])).fold(f64::INFINITY, f64::min),
        }
    }

    fn bounds(&self) -> Option<Aabb> {
        match self {
            Self::Point(c) => Some(Aabb::new(*c, *c)),
            Self::Segment(a, b) => Some(Aabb::new(*a, *b)),
            Self::Polyline(v) => Aabb::from_points(v.iter().copied()),
        }
    }
}

/// One field and its transformation.
#[derive(Clone, Debug)]
pub struct IffdField {
    skeleton: Skeleton,
    radius: f64,
    falloff: Falloff,
    motion: Affine,
}

impl IffdField {
    /// A field of `radius` (> 0) around `skeleton` with a compact `falloff`,
    /// modulating the affine motion exp(`motion`).
    ///
    /// # Errors
    /// A non-finite point, a polyline of fewer than 2 points, a radius ≤ 0, or a
    /// falloff that is not compactly supported.
    pub fn new(skeleton: Skeleton, radius: f64, falloff: Falloff, motion: AffineLog) -> Result<Self, ParamError> {
        let points: Vec<DVec3> = match &skeleton {
            Skeleton::Point(c) => vec![*c],
            Skeleton::Segment(a, b) => vec![*a, *b],
            Skeleton::Polyline(v) => v.clone(),
        };
        if matches!(skeleton, Skeleton::Polyline(ref v) if v.len() < 2) {
            return Err(ParamError::invalid("skeleton", "a polyline needs at least 2 points"));
        }
        for (i, p) in points.iter().enumerate() {
            crate::error::finite3(&format!("skeleton[{i}]"), p.to_array())?;
        }
        crate::error::positive("radius", radius)?;
        falloff.validate()?;
        if !falloff.is_compact() {
            return Err(ParamError::invalid("falloff", "IFFD fields need a compactly supported falloff"));
        }
        Ok(Self { skeleton, radius, falloff, motion: motion.exp() })
    }

    /// φ(p).
    #[inline]
    #[must_use]
    pub fn phi(&self, p: DVec3) -> f64 {
        let x = self.skeleton.distance(p) / self.radius;
        if x >= 1.0 {
            0.0
        } else {
            self.falloff.value(x)
        }
    }

    fn bounds(&self) -> Option<Aabb> {
        self.skeleton.bounds().map(|b| b.expanded(self.radius))
    }
}

/// How several IFFDs combine (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum IffdBlending {
    /// Figure 21: the φ-weighted mean of the images; discontinuous where σ = 0.
    Normalized,
    /// Figure 22, eq. 45: the mean displacement scaled by γ(σ); continuous.
    #[default]
    Profile,
}

/// A validated IFFD: one field by eq. 44, or several blended.
#[derive(Clone, Debug)]
pub struct Iffd {
    fields: Vec<IffdField>,
    blending: Option<IffdBlending>,
    support: Option<Aabb>,
}

impl Iffd {
    /// One field by eq. 44.
    #[must_use]
    pub fn single(field: IffdField) -> Self {
        let support = field.bounds();
        Self { fields: vec![field], blending: None, support }
    }

    /// Several fields combined by `blending`.
    #[must_use]
    pub fn blended(fields: Vec<IffdField>, blending: IffdBlending) -> Self {
        let support = fields.iter().filter_map(IffdField::bounds).reduce(|a, b| a.union(&b));
        Self { fields, blending: Some(blending), support }
    }

    /// γ of eq. 45.
    #[must_use]
    pub fn gamma(sigma: f64) -> f64 {
        if (0.0..=1.0).contains(&sigma) {
            let s = 1.0 - sigma * sigma;
            1.0 - s * s
        } else {
            1.0
        }
    }
}

impl Deformation for Iffd {
    fn apply(&self, p: DVec3) -> DVec3 {
        if !self.support.is_some_and(|b| b.contains(p)) {
            return p;
        }
        let Some(blending) = self.blending else {
            let f = &self.fields[0];
            return p + (f.motion.apply(p) - p) * f.phi(p);
        };
        let mut sigma = 0.0;
        let mut sum = DVec3::ZERO;
        for f in &self.fields {
            let phi = f.phi(p);
            if phi > 0.0 {
                sigma += phi;
                sum += (f.motion.apply(p) - p) * phi;
            }
        }
        if sigma <= 0.0 {
            return p;
        }
        let mean = sum / sigma;
        match blending {
            IffdBlending::Normalized => p + mean,
            IffdBlending::Profile => p + mean * Self::gamma(sigma),
        }
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support.unwrap_or(Aabb::new(DVec3::ZERO, DVec3::ZERO)))
    }
}

/// A skeleton of an IFFD field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum SkeletonSpec {
    /// A point.
    Point([f64; 3]),
    /// A segment between two points.
    Segment([[f64; 3]; 2]),
    /// A polyline through the points (a curve skeleton).
    Polyline(Vec<[f64; 3]>),
}

fn default_iffd_exponent() -> f64 {
    3.0
}

/// One field of an IFFD.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IffdFieldSpec {
    /// `{ point = [x, y, z] }`, `{ segment = [[..], [..]] }` or `{ polyline = [[..], ...] }`.
    pub skeleton: SkeletonSpec,
    /// The radius R of the field (> 0).
    pub radius: f64,
    /// k of the falloff φ = (1 − (d/R)²)^k (≥ 1, default 3).
    #[serde(default = "default_iffd_exponent")]
    pub exponent: f64,
    /// The transformation M the field modulates, as for sweepers.
    pub motion: MotionSpec,
}

/// How the fields of an IFFD combine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum IffdBlendingName {
    /// Figure 22, eq. 45: continuous (default).
    #[default]
    Profile,
    /// Figure 21: the φ-weighted mean of the images, discontinuous where the fields end.
    Normalized,
    /// Eq. 44 for exactly one field.
    Single,
}

/// Parameters of `kind = "iffd"` (survey §2.5.4, eq. 44–45; Crespin 1999).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IffdSpec {
    /// The fields, each a skeleton, a radius and a transformation.
    pub fields: Vec<IffdFieldSpec>,
    /// "profile" (default), "normalized" or "single".
    #[serde(default)]
    pub blending: IffdBlendingName,
}

impl IffdSpec {
    /// The validated IFFD.
    ///
    /// # Errors
    /// The first invalid field, or `single` with other than one field.
    pub fn technique(&self) -> Result<crate::blend::iffd::Iffd, ParamError> {
        use crate::blend::iffd::{Iffd, IffdBlending, IffdField, Skeleton};
        let fields = self
            .fields
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let at = format!("fields[{i}]");
                let skeleton = match &f.skeleton {
                    SkeletonSpec::Point(p) => Skeleton::Point(DVec3::from_array(*p)),
                    SkeletonSpec::Segment([a, b]) => Skeleton::Segment(DVec3::from_array(*a), DVec3::from_array(*b)),
                    SkeletonSpec::Polyline(v) => Skeleton::Polyline(v.iter().map(|p| DVec3::from_array(*p)).collect()),
                };
                let motion = f.motion.log().map_err(|e| e.at(&format!("{at}.motion")))?;
                IffdField::new(skeleton, f.radius, crate::math::falloff::Falloff::Poly { exponent: f.exponent }, motion)
                    .map_err(|e| e.at(&at))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(match self.blending {
            IffdBlendingName::Single => match <[IffdField; 1]>::try_from(fields) {
                Ok([f]) => Iffd::single(f),
                Err(_) => return Err(ParamError::invalid("blending", "`single` (eq. 44) takes exactly one field")),
            },
            IffdBlendingName::Profile => Iffd::blended(fields, IffdBlending::Profile),
            IffdBlendingName::Normalized => Iffd::blended(fields, IffdBlending::Normalized),
        })
    }
}

impl KindSpec for IffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let mut h = Vec::new();
        for (i, f) in self.fields.iter().enumerate() {
            let pts: Vec<DVec3> = match &f.skeleton {
                SkeletonSpec::Point(p) => vec![DVec3::from_array(*p)],
                SkeletonSpec::Segment([a, b]) => vec![DVec3::from_array(*a), DVec3::from_array(*b)],
                SkeletonSpec::Polyline(p) => p.iter().map(|q| DVec3::from_array(*q)).collect(),
            };
            let at = format!("fields[{i}].skeleton");
            if let [p] = pts.as_slice() {
                h.push(Handle::new(Role::Anchor, Shape::Ball { center: *p, radius: f.radius }, at));
            } else {
                h.push(Handle::new(Role::Anchor, Shape::Polyline(pts), at));
            }
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::cloud;

    fn field(skeleton: Skeleton, t: DVec3) -> IffdField {
        IffdField::new(skeleton, 0.5, Falloff::Poly { exponent: 3.0 }, AffineLog::translation(t)).unwrap()
    }

    fn two() -> [IffdField; 2] {
        [
            field(Skeleton::Point(DVec3::new(-0.2, 0.0, 0.0)), DVec3::new(0.0, 0.0, 0.3)),
            field(Skeleton::Segment(DVec3::new(0.1, -0.3, 0.0), DVec3::new(0.1, 0.3, 0.0)), DVec3::new(0.2, 0.0, 0.0)),
        ]
    }

    #[test]
    fn eq_44_and_identity_where_every_field_vanishes() {
        let f = field(Skeleton::Point(DVec3::ZERO), DVec3::new(0.0, 0.0, 0.3));
        let single = Iffd::single(f.clone());
        for p in cloud(2000, DVec3::ZERO, 1.0) {
            let expected = p + DVec3::new(0.0, 0.0, 0.3) * f.phi(p);
            assert!((single.apply(p) - expected).length() < 1e-15);
        }
        for blending in [IffdBlending::Normalized, IffdBlending::Profile] {
            let g = Iffd::blended(two().to_vec(), blending);
            for p in cloud(3000, DVec3::ZERO, 1.2) {
                if two().iter().all(|f| f.phi(p) == 0.0) {
                    assert_eq!(g.apply(p), p);
                }
            }
        }
    }

    /// Largest change of f − id over a step of `h` among sample pairs.
    fn largest_jump(g: &Iffd, h: f64) -> f64 {
        cloud(20_000, DVec3::ZERO, 0.9)
            .into_iter()
            .map(|p| {
                let q = p + DVec3::new(h, 0.0, 0.0);
                ((g.apply(q) - q) - (g.apply(p) - p)).length()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_profile_blending_is_continuous() {
        let g = Iffd::blended(two().to_vec(), IffdBlending::Profile);
        let (a, b) = (largest_jump(&g, 1e-4), largest_jump(&g, 1e-6));
        // The change shrinks with the step: no jumps.
        assert!(b < a * 0.05 && b < 1e-4, "{a} {b}");
    }

    #[test]
    fn the_normalized_blending_jumps_at_the_field_boundary() {
        let g = Iffd::blended(two().to_vec(), IffdBlending::Normalized);
        // Just inside the point field's boundary, far from the segment: the full translation.
        let p = DVec3::new(-0.2 - 0.5 + 1e-9, 0.0, 0.0);
        assert!((g.apply(p) - (p + DVec3::new(0.0, 0.0, 0.3))).length() < 1e-9);
        let q = DVec3::new(-0.2 - 0.5 - 1e-9, 0.0, 0.0);
        assert_eq!(g.apply(q), q);
        // Sample pairs 1e-3 apart that straddle the interface jump by the full translation.
        assert!(largest_jump(&g, 1e-3) > 0.1);
        assert!(largest_jump(&Iffd::blended(two().to_vec(), IffdBlending::Profile), 1e-3) < 0.02);
    }

    #[test]
    fn gamma_matches_eq_45() {
        assert_eq!(Iffd::gamma(0.0), 0.0);
        assert_eq!(Iffd::gamma(1.0), 1.0);
        assert_eq!(Iffd::gamma(2.0), 1.0);
        assert!((Iffd::gamma(0.5) - (1.0 - 0.75f64 * 0.75)).abs() < 1e-15);
    }

    #[test]
    fn bad_fields_are_refused() {
        let t = AffineLog::translation(DVec3::X);
        let poly = Falloff::Poly { exponent: 2.0 };
        assert_eq!(IffdField::new(Skeleton::Point(DVec3::ZERO), 0.0, poly, t).unwrap_err().field(), "radius");
        assert!(IffdField::new(Skeleton::Polyline(vec![DVec3::ZERO]), 1.0, poly, t).is_err());
        assert!(IffdField::new(Skeleton::Point(DVec3::NAN), 1.0, poly, t).is_err());
        assert!(IffdField::new(Skeleton::Point(DVec3::ZERO), 1.0, Falloff::InversePower { exponent: 2.0 }, t).is_err());
    }
}
