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
use crate::math::falloff::{mu, mu_derivative};
use crate::tool::mesh::MeshTool;
use crate::{Aabb, ParamError};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The largest |dμ/dx| of eq. 46, reached at x = 1/2.
pub const MU_SLOPE: f64 = 15.0 / 8.0;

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

/// A tool's field φ = μ(d/λ) (eq. 46): 1 inside, 0 beyond λ, C² between.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// The tool.
    pub(crate) tool: Tool,
    /// The coating thickness λ (> 0).
    pub(crate) lambda: f64,
}

impl Field {
    /// The field of `tool` with a coating of thickness `lambda` (> 0).
    ///
    /// # Errors
    /// `lambda` not positive and finite.
    pub fn new(tool: Tool, lambda: f64) -> Result<Self, ParamError> {
        Ok(Self { tool, lambda: positive("lambda", lambda)? })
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
        mu(self.tool.distance(p).0 / self.lambda)
    }

    /// φ(p) and ∇φ(p).
    #[inline]
    #[must_use]
    pub fn value_gradient(&self, p: DVec3) -> (f64, DVec3) {
        let (d, g) = self.tool.distance(p);
        let x = d / self.lambda;
        (mu(x), g * (mu_derivative(x) / self.lambda))
    }

    /// A bound on ‖∇φ‖: (15/8)/λ times the bound on ‖∇d‖.
    #[must_use]
    pub fn gradient_bound(&self) -> f64 {
        MU_SLOPE / self.lambda * self.tool.gradient_bound()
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
