//! Sweepers' tools and their fields φ(p) = μ_λ(d(p)) (survey §2.5.6, eq. 46).
//!
//! d is the distance to the tool (negative inside), λ the thickness of the
//! coating over which φ falls from 1 to 0. For the ball d is the exact signed
//! distance; for the ellipsoid it is the radial distance to the surface seen
//! from the centre, d = ‖u‖(1 − 1/γ(u)) with γ the ellipsoid's gauge, which is
//! exact on the axes, ≥ the true distance elsewhere, smooth away from the
//! centre, and whose gradient is bounded by 1 + a_max/a_min (used in the
//! bounds on the number of steps). For a mesh it is the signed distance to the
//! surface ([`crate::tool::mesh`]).

pub mod mesh;

use crate::error::{finite3, positive};
use crate::math::falloff::{cos2, cos2_derivative, mu, mu_derivative, poly, poly_derivative};
use crate::tool::mesh::MeshTool;
use crate::{Aabb, ParamError};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The largest |dμ/dx| of eq. 46, reached at x = 1/2.
pub const MU_SLOPE: f64 = 15.0 / 8.0;

/// How a tool's field falls across its coating: φ = 1 inside the tool, then
/// profile(d/λ) to 0 at d = λ — constant, then smooth. Each is 1 with zero
/// slope at x = 0 and 0 with zero slope at x = 1 (C¹ at both ends at least),
/// so the field is C¹; its largest slope enters the sweepers' bound on the
/// number of steps (eq. 49) through [`Field::gradient_bound`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// μ of eq. 46, 1 − 10x³ + 15x⁴ − 6x⁵: C², slope at most 15/8.
    #[default]
    Smooth,
    /// cos²(πx/2), the Twister's (eq. 12): C¹, slope at most π/2.
    Cos2,
    /// (1 − x²)², the ray deflectors' (eq. 7): C¹, slope at most 8/(3√3).
    Poly2,
    /// (1 − x²)⁴ (eq. 9): falls early, then long; C³ at x = 1.
    Poly4,
}

impl Profile {
    /// Every profile, in the menus' order.
    pub const ALL: [Profile; 4] = [Profile::Smooth, Profile::Cos2, Profile::Poly2, Profile::Poly4];

    /// The name a recipe writes.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Smooth => "smooth",
            Self::Cos2 => "cos2",
            Self::Poly2 => "poly2",
            Self::Poly4 => "poly4",
        }
    }

    /// The value and the derivative at x (1 and 0 for x ≤ 0, 0 and 0 for x ≥ 1).
    #[inline]
    #[must_use]
    pub fn value_derivative(self, x: f64) -> (f64, f64) {
        if x <= 0.0 {
            return (1.0, 0.0);
        }
        match self {
            Self::Smooth => (mu(x), mu_derivative(x)),
            Self::Cos2 => (cos2(x), cos2_derivative(x)),
            Self::Poly2 => (poly(x, 2.0), poly_derivative(x, 2.0)),
            Self::Poly4 => (poly(x, 4.0), poly_derivative(x, 4.0)),
        }
    }

    /// The largest |d profile/dx| on [0, 1]: 15/8 at x = 1/2 for μ, π/2 at
    /// x = 1/2 for cos², and 2k·x*(1 − x*²)^{k−1} at x* = 1/√(2k − 1) for
    /// (1 − x²)^k (where the second derivative vanishes).
    #[must_use]
    pub fn max_slope(self) -> f64 {
        let poly = |k: f64| {
            let x = 1.0 / (2.0 * k - 1.0).sqrt();
            -poly_derivative(x, k)
        };
        match self {
            Self::Smooth => MU_SLOPE,
            Self::Cos2 => std::f64::consts::FRAC_PI_2,
            Self::Poly2 => poly(2.0),
            Self::Poly4 => poly(4.0),
        }
    }
}

/// A tool as written in a recipe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum ToolSpec {
    /// A ball.
    Ball {
        /// Centre.
        center: [f64; 3],
        /// Radius (> 0).
        radius: f64,
    },
    /// A filled, axis-aligned ellipsoid.
    Ellipsoid {
        /// Centre.
        center: [f64; 3],
        /// Semi-axes (> 0).
        radii: [f64; 3],
    },
    /// The inside of a closed, outward-oriented triangle mesh: given inline by
    /// `vertices` and `faces`, or by `file` (any mesh format, relative to the
    /// recipe), which the command line loads.
    Mesh {
        /// A mesh file, read by the caller (see `Recipe::load_mesh_tools`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        file: Option<String>,
        /// Vertex positions.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        vertices: Vec<[f64; 3]>,
        /// Triangles as vertex indices, counter-clockwise seen from outside.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        faces: Vec<[u32; 3]>,
    },
}

/// A validated tool: a ball, an axis-aligned ellipsoid or a closed triangle
/// mesh, built by [`Tool::ball`], [`Tool::ellipsoid`], [`Tool::mesh`] or from
/// a recipe's [`ToolSpec`].
#[derive(Clone, Debug, PartialEq)]
pub struct Tool(ToolShape);

/// The shapes of a tool.
#[derive(Clone, Debug)]
pub(crate) enum ToolShape {
    /// A ball.
    Ball {
        /// Centre.
        center: DVec3,
        /// Radius.
        radius: f64,
    },
    /// An axis-aligned ellipsoid.
    Ellipsoid {
        /// Centre.
        center: DVec3,
        /// Semi-axes.
        radii: DVec3,
    },
    /// A closed triangle mesh.
    Mesh(Arc<MeshTool>),
}

impl PartialEq for ToolShape {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Self::Ball { center: a, radius: r }, Self::Ball { center: b, radius: s }) => a == b && r == s,
            (Self::Ellipsoid { center: a, radii: r }, Self::Ellipsoid { center: b, radii: s }) => a == b && r == s,
            (Self::Mesh(a), Self::Mesh(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}

impl TryFrom<&ToolSpec> for Tool {
    type Error = ParamError;
    fn try_from(s: &ToolSpec) -> Result<Self, ParamError> {
        Ok(match *s {
            ToolSpec::Ball { center, radius } => Self::ball(finite3("center", center)?, radius)?,
            ToolSpec::Ellipsoid { center, radii } => {
                Self::ellipsoid(finite3("center", center)?, DVec3::from_array(radii))?
            }
            ToolSpec::Mesh { ref file, ref vertices, ref faces } => {
                if vertices.is_empty() {
                    let why = match file {
                        Some(f) => format!(
                            "the mesh file `{f}` was not loaded: read it and give `vertices` and `faces` (the command line does)"
                        ),
                        None => "give `vertices` and `faces`, or a `file`".to_string(),
                    };
                    return Err(ParamError::invalid("vertices", why));
                }
                let v = vertices.iter().map(|p| DVec3::from_array(*p)).collect();
                Self::mesh(MeshTool::new(v, faces.clone())?)
            }
        })
    }
}

impl Tool {
    /// A ball of `radius` (> 0) about `center`.
    ///
    /// # Errors
    /// A centre that is not finite or a radius that is not positive.
    pub fn ball(center: DVec3, radius: f64) -> Result<Self, ParamError> {
        finite3("center", center.to_array())?;
        Ok(Self(ToolShape::Ball { center, radius: positive("radius", radius)? }))
    }

    /// An axis-aligned ellipsoid of semi-axes `radii` (each > 0) about `center`.
    ///
    /// # Errors
    /// A centre that is not finite or a semi-axis that is not positive (`radii[i]`).
    pub fn ellipsoid(center: DVec3, radii: DVec3) -> Result<Self, ParamError> {
        finite3("center", center.to_array())?;
        for (i, r) in radii.to_array().iter().enumerate() {
            positive(&format!("radii[{i}]"), *r)?;
        }
        Ok(Self(ToolShape::Ellipsoid { center, radii }))
    }

    /// The inside of a closed triangle mesh.
    #[must_use]
    pub fn mesh(mesh: MeshTool) -> Self {
        Self(ToolShape::Mesh(Arc::new(mesh)))
    }

    /// The signed distance d(p) (negative inside) and its gradient.
    #[inline]
    #[must_use]
    pub fn distance(&self, p: DVec3) -> (f64, DVec3) {
        match self.0 {
            ToolShape::Mesh(ref m) => m.distance(p),
            ToolShape::Ball { center, radius } => {
                let u = p - center;
                let l = u.length();
                (l - radius, if l > 0.0 { u / l } else { DVec3::ZERO })
            }
            ToolShape::Ellipsoid { center, radii } => {
                let u = p - center;
                let l = u.length();
                let v = u / radii;
                let g = v.length();
                if g == 0.0 {
                    return (-radii.min_element(), DVec3::ZERO);
                }
                let grad_g = v / (radii * g);
                // d = l − l/γ; ∇d = û(1 − 1/γ) + l ∇γ/γ².
                (l - l / g, u / l * (1.0 - 1.0 / g) + grad_g * (l / (g * g)))
            }
        }
    }

    /// A bound on ‖∇d‖.
    #[must_use]
    pub fn gradient_bound(&self) -> f64 {
        match self.0 {
            ToolShape::Ball { .. } => 1.0,
            ToolShape::Ellipsoid { radii, .. } => 1.0 + radii.max_element() / radii.min_element(),
            ToolShape::Mesh(_) => 1.0,
        }
    }

    /// The box of the tool grown by `margin`.
    #[must_use]
    pub fn aabb(&self, margin: f64) -> Aabb {
        match self.0 {
            ToolShape::Ball { center, radius } => Aabb::cube(center, radius + margin),
            ToolShape::Ellipsoid { center, radii } => {
                Aabb::new(center - radii - DVec3::splat(margin), center + radii + DVec3::splat(margin))
            }
            ToolShape::Mesh(ref m) => m.aabb().expanded(margin),
        }
    }

    /// The centre.
    #[must_use]
    pub fn center(&self) -> DVec3 {
        match &self.0 {
            ToolShape::Ball { center, .. } | ToolShape::Ellipsoid { center, .. } => *center,
            ToolShape::Mesh(m) => m.aabb().center(),
        }
    }

    /// The tool mirrored by the plane through `point` with unit `normal`.
    ///
    /// # Errors
    /// An ellipsoid whose mirror is not axis-aligned (the plane's normal is not an axis).
    pub fn mirrored(&self, point: DVec3, normal: DVec3) -> Result<Self, ParamError> {
        let reflect = |p: DVec3| p - 2.0 * (p - point).dot(normal) * normal;
        Ok(match self.0 {
            ToolShape::Ball { center, radius } => Self(ToolShape::Ball { center: reflect(center), radius }),
            ToolShape::Ellipsoid { center, radii } => {
                let axis_aligned = normal.abs().max_element() > 1.0 - 1e-12;
                if !axis_aligned && (radii.max_element() - radii.min_element()) > 0.0 {
                    return Err(ParamError::invalid(
                        "mirror.normal",
                        "an ellipsoid tool can be mirrored only by a plane normal to an axis",
                    ));
                }
                Self(ToolShape::Ellipsoid { center: reflect(center), radii })
            }
            ToolShape::Mesh(ref m) => Self(ToolShape::Mesh(Arc::new(m.mirrored(point, normal)?))),
        })
    }
}

/// A tool's field φ = μ(d/λ) (eq. 46): 1 inside, 0 beyond λ, C² between;
/// or another [`Profile`] across the coating.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// The tool.
    pub(crate) tool: Tool,
    /// The coating thickness λ (> 0).
    pub(crate) lambda: f64,
    /// The profile across the coating (eq. 46's μ by default).
    pub(crate) profile: Profile,
}

impl Field {
    /// The field of `tool` with a coating of thickness `lambda` (> 0).
    ///
    /// # Errors
    /// `lambda` not positive and finite.
    pub fn new(tool: Tool, lambda: f64) -> Result<Self, ParamError> {
        Ok(Self { tool, lambda: positive("lambda", lambda)?, profile: Profile::Smooth })
    }

    /// The same field with another profile across its coating.
    #[must_use]
    pub fn with_profile(self, profile: Profile) -> Self {
        Self { profile, ..self }
    }

    /// The profile across the coating.
    #[must_use]
    pub fn profile(&self) -> Profile {
        self.profile
    }

    /// The tool.
    #[must_use]
    pub fn tool(&self) -> &Tool {
        &self.tool
    }

    /// The coating thickness λ.
    #[must_use]
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// φ(p).
    #[inline]
    #[must_use]
    pub fn value(&self, p: DVec3) -> f64 {
        let x = self.tool.distance(p).0 / self.lambda;
        match self.profile {
            Profile::Smooth => mu(x),
            other => other.value_derivative(x).0,
        }
    }

    /// φ(p) and ∇φ(p).
    #[inline]
    #[must_use]
    pub fn value_gradient(&self, p: DVec3) -> (f64, DVec3) {
        let (d, g) = self.tool.distance(p);
        let x = d / self.lambda;
        let (v, dv) = match self.profile {
            Profile::Smooth => (mu(x), mu_derivative(x)),
            other => other.value_derivative(x),
        };
        (v, g * (dv / self.lambda))
    }

    /// A bound on ‖∇φ‖: the profile's largest slope ((15/8) for μ) over λ,
    /// times the bound on ‖∇d‖.
    #[must_use]
    pub fn gradient_bound(&self) -> f64 {
        self.profile.max_slope() / self.lambda * self.tool.gradient_bound()
    }

    /// The box outside which φ = 0.
    #[must_use]
    pub fn aabb(&self) -> Aabb {
        self.tool.aabb(self.lambda)
    }
}

impl ToolSpec {
    /// The tool as a handle's shape (a mesh tool not yet loaded draws nothing).
    #[must_use]
    pub fn shape(&self) -> crate::handle::Shape {
        use crate::handle::Shape;
        match self {
            Self::Ball { center, radius } => Shape::Ball { center: DVec3::from_array(*center), radius: *radius },
            Self::Ellipsoid { center, radii } => Shape::Ellipsoid {
                center: DVec3::from_array(*center),
                axes: [DVec3::X * radii[0], DVec3::Y * radii[1], DVec3::Z * radii[2]],
            },
            Self::Mesh { vertices, faces, .. } => {
                Shape::Mesh { vertices: vertices.iter().map(|v| DVec3::from_array(*v)).collect(), faces: faces.clone() }
            }
        }
    }

    /// The tool's centre: the ellipsoid's or ball's, a mesh's bounding box centre.
    #[must_use]
    pub fn center(&self) -> DVec3 {
        match self {
            Self::Ball { center, .. } | Self::Ellipsoid { center, .. } => DVec3::from_array(*center),
            Self::Mesh { vertices, .. } => {
                Aabb::from_points(vertices.iter().map(|v| DVec3::from_array(*v))).map_or(DVec3::ZERO, |b| b.center())
            }
        }
    }

    /// Reads a mesh tool given by `file` (once: a tool already loaded is kept).
    ///
    /// # Errors
    /// The file cannot be read, naming it.
    pub fn load_files(&mut self, files: &mut dyn crate::kind::Files) -> Result<(), String> {
        if let Self::Mesh { file: Some(f), vertices, faces } = self {
            if vertices.is_empty() {
                let (v, t) = files.mesh(f)?;
                *vertices = v;
                *faces = t;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Each profile is 1 with zero slope at 0 and 0 with zero slope at 1, its
    /// derivative agrees with finite differences, and its largest slope
    /// (the closed forms of [`Profile::max_slope`]) is what a fine sampling finds.
    #[test]
    fn the_profiles_join_smoothly_and_their_slopes_are_bounded_as_stated() {
        for p in Profile::ALL {
            assert_eq!(p.value_derivative(0.0), (1.0, 0.0), "{p:?}");
            assert_eq!(p.value_derivative(-0.3), (1.0, 0.0), "{p:?}");
            assert_eq!(p.value_derivative(1.0), (0.0, 0.0), "{p:?}");
            let (v, d) = p.value_derivative(1.0 - 1e-7);
            assert!(v < 1e-12 && d.abs() < 1e-5, "{p:?} at 1: {v} {d}");
            let mut sampled: f64 = 0.0;
            for i in 1..100_000 {
                let x = f64::from(i) / 100_000.0;
                let (_, d) = p.value_derivative(x);
                sampled = sampled.max(-d);
                let h = 1e-6;
                let fd = (p.value_derivative(x + h).0 - p.value_derivative(x - h).0) / (2.0 * h);
                if x > 2.0 * h && x < 1.0 - 2.0 * h {
                    assert!((fd - d).abs() < 1e-6, "{p:?} at {x}: {d} vs {fd}");
                }
            }
            assert!(
                p.max_slope() >= sampled && p.max_slope() - sampled < 1e-8,
                "{p:?}: {} vs sampled {sampled}",
                p.max_slope()
            );
        }
        assert!((Profile::Poly2.max_slope() - 8.0 / (3.0 * 3f64.sqrt())).abs() < 1e-15);
        let f = Field::new(Tool::ball(DVec3::ZERO, 0.5).unwrap(), 0.4).unwrap().with_profile(Profile::Cos2);
        assert_eq!(f.value(DVec3::new(0.3, 0.0, 0.0)), 1.0, "1 inside the tool");
        assert!((f.value(DVec3::new(0.7, 0.0, 0.0)) - 0.5).abs() < 1e-12, "cos²(π/4) halfway across");
        assert_eq!(f.value(DVec3::new(0.95, 0.0, 0.0)), 0.0);
    }

    proptest! {
        #[test]
        fn gradients_match_and_stay_within_their_bounds(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
            let tools = [
                Tool::ball(DVec3::new(0.1, 0.2, 0.0), 0.5).unwrap(),
                Tool::ellipsoid(DVec3::new(0.1, 0.2, 0.0), DVec3::new(0.3, 0.6, 0.9)).unwrap(),
            ];
            let p = DVec3::new(x, y, z);
            for tool in tools {
                let f = Field::new(tool.clone(), 0.7).unwrap();
                let (_, g) = f.value_gradient(p);
                let h = 1e-6;
                let fd = DVec3::new(
                    (f.value(p + h * DVec3::X) - f.value(p - h * DVec3::X)) / (2.0 * h),
                    (f.value(p + h * DVec3::Y) - f.value(p - h * DVec3::Y)) / (2.0 * h),
                    (f.value(p + h * DVec3::Z) - f.value(p - h * DVec3::Z)) / (2.0 * h),
                );
                prop_assert!((g - fd).length() < 1e-6 * (1.0 + fd.length()), "{:?}: {:?} vs {:?}", tool, g, fd);
                prop_assert!(g.length() <= f.gradient_bound() + 1e-12);
                if !f.aabb().contains(p) { prop_assert_eq!(f.value(p), 0.0); }
            }
        }
    }

    #[test]
    fn one_inside_zero_beyond_lambda() {
        let f = Field::new(Tool::ball(DVec3::ZERO, 1.0).unwrap(), 0.5).unwrap();
        assert_eq!(f.value(DVec3::new(0.9, 0.0, 0.0)), 1.0);
        assert_eq!(f.value(DVec3::new(1.5, 0.0, 0.0)), 0.0);
        assert!((f.value(DVec3::new(1.25, 0.0, 0.0)) - 0.5).abs() < 1e-15);
    }
}
