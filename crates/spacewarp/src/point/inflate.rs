//! Decaudin inflation: blowing a star-convex tool up inside space (survey
//! §2.1.3, eq. 4–5; P. Decaudin, "Geometric Deformation by Merging a 3D Object
//! with a Simple Shape", Graphics Interface 1996).
//!
//! With u = p − c, ρ = ‖u‖, n = u/ρ and r(p) the distance from c to the tool's
//! surface along the half-line (c, u):
//!
//! f(p) = c + ∛(ρ³ + r³) n   (eq. 4),      f⁻¹(p) = c + ∛(ρ³ − r³) n   (eq. 5).
//!
//! Every tool here is described by its gauge γ(u), positively homogeneous of
//! degree 1 and equal to 1 on the tool's surface, so r = ρ/γ(u) and eq. 4 reads
//! f(p) = c + u·∛(1 + γ(u)⁻³). Then det J = s³ − γ⁻³ = 1 with s = ∛(1 + γ⁻³):
//! the map preserves volume everywhere but at c, which is why the tool's volume
//! is added to a shape that contains it and a shape outside keeps its volume.
//! The inverse (eq. 5) is exact outside the tool; a point inside the tool has no
//! preimage but c, where we send it. f is singular at c only (f(c) = c by
//! convention); the box tool's gauge has kinks, so the Jacobian is
//! discontinuous across the planes through c and the box's edges.
//!
//! ```
//! use spacewarp::{Deformation, point::{Inflate, InflateTool}};
//! use glam::DVec3;
//! let f = Inflate::new(DVec3::ZERO, InflateTool::Sphere { radius: 1.0 })?;
//! // A point at distance 1 goes to distance ∛2.
//! assert!((f.apply(DVec3::X).length() - 2f64.cbrt()).abs() < 1e-15);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::finite3;
use crate::error::{finite, positive};
use crate::handle::{samples, Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::real::{cbrt, powf};
use crate::math::real::{cos, sin};
use crate::placement::{placed, placed_handles, Axis, PlacementParams};
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A star-convex tool centred at the inflation's centre, axis-aligned.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
#[schemars(rename = "Tool")]
pub enum InflateTool {
    /// A ball.
    Sphere {
        /// Radius (> 0).
        radius: f64,
    },
    /// An ellipsoid (x/a)² + (y/b)² + (z/c)² ≤ 1.
    Ellipsoid {
        /// Semi-axes [a, b, c] (> 0).
        radii: [f64; 3],
    },
    /// A box |x| ≤ h_x, |y| ≤ h_y, |z| ≤ h_z.
    Box {
        /// Half-extents (> 0).
        half_extents: [f64; 3],
    },
    /// Barr's superellipsoid (|x/a|^{2/e2} + |y/b|^{2/e2})^{e2/e1} + |z/c|^{2/e1} ≤ 1.
    Superellipsoid {
        /// Semi-axes [a, b, c] (> 0).
        radii: [f64; 3],
        /// [e1, e2] in (0, 2]: the convex superellipsoids.
        exponents: [f64; 2],
    },
}

impl InflateTool {
    /// Checks the dimensions.
    ///
    /// # Errors
    /// A dimension that is not positive and finite, or an exponent outside (0, 2].
    pub fn validate(&self) -> Result<(), ParamError> {
        let check3 = |field: &str, v: [f64; 3]| -> Result<(), ParamError> {
            for (i, x) in v.iter().enumerate() {
                positive(&format!("{field}[{i}]"), *x)?;
            }
            Ok(())
        };
        match *self {
            Self::Sphere { radius } => positive("radius", radius).map(|_| ()),
            Self::Ellipsoid { radii } => check3("radii", radii),
            Self::Box { half_extents } => check3("half_extents", half_extents),
            Self::Superellipsoid { radii, exponents } => {
                check3("radii", radii)?;
                for (i, e) in exponents.iter().enumerate() {
                    let field = format!("exponents[{i}]");
                    finite(&field, *e)?;
                    if !(*e > 0.0 && *e <= 2.0) {
                        return Err(ParamError::out_of_range(&field, *e, "0 < e <= 2 (convex tools)"));
                    }
                }
                Ok(())
            }
        }
    }

    /// The gauge γ(u) (1 on the surface, homogeneous of degree 1) and its gradient.
    #[must_use]
    pub fn gauge(&self, u: DVec3) -> (f64, DVec3) {
        match *self {
            Self::Sphere { radius } => {
                let l = u.length();
                (l / radius, if l > 0.0 { u / (l * radius) } else { DVec3::ZERO })
            }
            Self::Ellipsoid { radii } => {
                let a = DVec3::from_array(radii);
                let v = u / a;
                let g = v.length();
                (g, if g > 0.0 { v / (a * g) } else { DVec3::ZERO })
            }
            Self::Box { half_extents } => {
                let v = u / DVec3::from_array(half_extents);
                let a = v.abs();
                let k = if a.x >= a.y && a.x >= a.z {
                    0
                } else if a.y >= a.z {
                    1
                } else {
                    2
                };
                let mut grad = DVec3::ZERO;
                grad[k] = v[k].signum() / half_extents[k];
                (a[k], if a[k] > 0.0 { grad } else { DVec3::ZERO })
            }
            Self::Superellipsoid { radii, exponents: [e1, e2] } => {
                let r = DVec3::from_array(radii);
                let v = (u / r).abs();
                let (px, pz) = (2.0 / e2, 2.0 / e1);
                let a = powf(v.x, px) + powf(v.y, px);
                let f = powf(a, e2 / e1) + powf(v.z, pz);
                if f == 0.0 {
                    return (0.0, DVec3::ZERO);
                }
                let g = powf(f, 0.5 * e1);
                // dF/dv_x = (2/e1) A^{e2/e1 − 1} v_x^{2/e2 − 1}; dF/dv_z = (2/e1) v_z^{2/e1 − 1}.
                let pow_or_zero = |x: f64, p: f64| if x > 0.0 { powf(x, p) } else { 0.0 };
                let ca = if a > 0.0 { (2.0 / e1) * powf(a, e2 / e1 - 1.0) } else { 0.0 };
                let df = DVec3::new(
                    ca * pow_or_zero(v.x, px - 1.0),
                    ca * pow_or_zero(v.y, px - 1.0),
                    (2.0 / e1) * pow_or_zero(v.z, pz - 1.0),
                );
                let sign = DVec3::new(sgn(u.x), sgn(u.y), sgn(u.z));
                let grad = 0.5 * e1 * g / f * df * sign / r;
                (g, grad)
            }
        }
    }
}

fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// A validated inflation (or its inverse).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inflate {
    center: DVec3,
    tool: InflateTool,
    /// +1 for eq. 4, −1 for eq. 5.
    sigma: f64,
}

impl Inflate {
    /// Blows `tool` up at `center`.
    ///
    /// # Errors
    /// A centre that is not finite, or an invalid tool.
    pub fn new(center: DVec3, tool: InflateTool) -> Result<Self, ParamError> {
        if !center.is_finite() {
            return Err(ParamError::invalid("center", "must be finite"));
        }
        tool.validate().map_err(|e| e.at("tool"))?;
        Ok(Self { center, tool, sigma: 1.0 })
    }

    /// The scale s = ∛(1 + σγ⁻³) along u, and γ with its gradient; `None` where
    /// f sends u to the centre (u = 0, or inside the tool for the inverse).
    #[inline]
    fn scale(&self, u: DVec3) -> Option<(f64, f64, DVec3)> {
        let (g, grad) = self.tool.gauge(u);
        if g == 0.0 {
            return None;
        }
        let t = 1.0 + self.sigma / (g * g * g);
        (t > 0.0).then(|| (cbrt(t), g, grad))
    }
}

impl Deformation for Inflate {
    /// Eq. 4 (or eq. 5 for the inverse).
    fn apply(&self, p: DVec3) -> DVec3 {
        let u = p - self.center;
        match self.scale(u) {
            Some((s, _, _)) => self.center + s * u,
            None => self.center,
        }
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let u = p - self.center;
        match self.scale(u) {
            Some((s, g, grad)) => {
                let ds = grad * (-self.sigma / (g * g * g * g * s * s));
                DMat3::from_diagonal(DVec3::splat(s)) + crate::math::outer(u, ds)
            }
            None => DMat3::ZERO,
        }
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { sigma: -self.sigma, ..*self }))
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        crate::math::simd::dispatch(InflateChunk { f: self, points });
    }
}

crate::math::simd::kernel!(
    /// [`inflate_chunk`], compiled for the CPU.
    InflateChunk<'a> { f: &'a Inflate, points: &'a mut [DVec3] } => inflate_chunk(f, points)
);

/// Eq. 4 (or 5) on a chunk of points, a block at a time: the gauges, then
/// the block's cube roots ([`crate::math::wide::cbrt_block`]), then the map;
/// the bits of [`Inflate::apply`]. The superellipsoid's gauge (powers) goes
/// a point at a time.
#[inline(always)]
fn inflate_chunk(f: &Inflate, points: &mut [DVec3]) {
    match f.tool {
        InflateTool::Sphere { radius } => inflate_blocks(f, points, |u| u.length_squared().sqrt() / radius),
        InflateTool::Ellipsoid { radii } => {
            let a = DVec3::from_array(radii);
            inflate_blocks(f, points, |u| (u / a).length_squared().sqrt());
        }
        InflateTool::Box { half_extents } => {
            let h = DVec3::from_array(half_extents);
            inflate_blocks(f, points, |u| {
                // The gauge's largest |v_k|, chosen as `InflateTool::gauge` chooses it.
                let a = (u / h).abs();
                if a.x >= a.y && a.x >= a.z {
                    a.x
                } else if a.y >= a.z {
                    a.y
                } else {
                    a.z
                }
            });
        }
        InflateTool::Superellipsoid { .. } => points.iter_mut().for_each(|p| *p = f.apply(*p)),
    }
}

#[inline(always)]
fn inflate_blocks(f: &Inflate, points: &mut [DVec3], gauge: impl Fn(DVec3) -> f64) {
    use crate::math::wide::{cbrt_block, BLOCK};
    let (mut t, mut s) = ([0.0; BLOCK], [0.0; BLOCK]);
    for block in points.chunks_mut(BLOCK) {
        let n = block.len();
        for (ti, p) in t.iter_mut().zip(block.iter()) {
            let g = gauge(*p - f.center);
            // Where `Inflate::scale` gives no scale (γ = 0, or 1 + σγ⁻³ ≤ 0), t is not positive.
            *ti = if g == 0.0 { -1.0 } else { 1.0 + f.sigma / (g * g * g) };
        }
        cbrt_block(&t[..n], &mut s[..n]);
        for ((p, &ti), &si) in block.iter_mut().zip(&t).zip(&s) {
            *p = if ti > 0.0 { f.center + si * (*p - f.center) } else { f.center };
        }
    }
}

/// Parameters of `kind = "inflate"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InflateSpec {
    /// The centre c of the tool (a point of the canonical frame).
    pub center: [f64; 3],
    /// The tool: `{ shape = "sphere", radius }`, `{ shape = "ellipsoid", radii }`,
    /// `{ shape = "box", half_extents }` or `{ shape = "superellipsoid", radii, exponents }`.
    pub tool: InflateTool,
    /// Apply eq. 5 (the inverse, deflating) instead of eq. 4 (default false).
    #[serde(default)]
    pub inverse: bool,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl KindSpec for InflateSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let f = Inflate::new(finite3("center", self.center)?, self.tool)?;
        let f: Box<dyn Deformation> = if self.inverse {
            f.inverse().ok_or_else(|| ParamError::invalid("inverse", "no inverse"))?
        } else {
            Box::new(f)
        };
        placed(Axis::Z, self.placement.as_ref(), f)
    }
    fn handles(&self) -> Vec<Handle> {
        // The tool's surface, by its gauge along three great circles, and its centre.
        let c = DVec3::from_array(self.center);
        let loops = [(DVec3::X, DVec3::Y), (DVec3::Y, DVec3::Z), (DVec3::Z, DVec3::X)].map(|(a, b)| {
            let pts = samples(96, |t| {
                let t = std::f64::consts::TAU * t;
                let dir = cos(t) * a + sin(t) * b;
                let (g, _) = self.tool.gauge(dir);
                c + dir / g.max(1e-12)
            });
            Handle::new(Role::Anchor, Shape::Polyline(pts), "tool")
        });
        let mut h = loops.to_vec();
        h.push(Handle::new(Role::Anchor, Shape::Point(c), "center"));
        placed_handles(Axis::Z, self.placement.as_ref(), h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    fn tools() -> Vec<InflateTool> {
        vec![
            InflateTool::Sphere { radius: 0.7 },
            InflateTool::Ellipsoid { radii: [0.5, 1.0, 0.3] },
            InflateTool::Box { half_extents: [0.4, 0.6, 0.5] },
            InflateTool::Superellipsoid { radii: [0.5, 0.6, 0.4], exponents: [0.4, 1.3] },
            InflateTool::Superellipsoid { radii: [0.5, 0.6, 0.4], exponents: [2.0, 2.0] },
        ]
    }

    proptest! {
        #[test]
        fn unit_determinant_exact_inverse_and_jacobian(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
            let c = DVec3::new(0.1, -0.2, 0.3);
            let p = DVec3::new(x, y, z);
            prop_assume!((p - c).length() > 1e-2);
            for tool in tools() {
                let f = Inflate::new(c, tool).unwrap();
                prop_assert!((f.jacobian(p).determinant() - 1.0).abs() < 1e-9, "{:?}", tool);
                check_inverse(&f, p, 1e-9).map_err(TestCaseError::fail)?;
                // r(p) is the distance to the surface: the image lies on γ = ∛(γ³ + 1).
                let (g, _) = tool.gauge(p - c);
                let (g2, _) = tool.gauge(f.apply(p) - c);
                prop_assert!((g2.powi(3) - g.powi(3) - 1.0).abs() < 1e-9 * (1.0 + g.powi(3)));
                // A superellipsoid's gauge has terms |u_i|^(2/e) with 2/e < 2 for e > 1:
                // C¹ but not C² on the planes u_i = 0, where a central difference over
                // h ≈ 1e-6 is not accurate to 1e-6. Those points are left to the others.
                let on_plane = (p - c).abs().min_element() < 1e-3;
                let rough = matches!(tool, InflateTool::Superellipsoid { .. }) && on_plane;
                if !matches!(tool, InflateTool::Box { .. }) && !rough {
                    check_jacobian(&f, p, 1e-6).map_err(TestCaseError::fail)?;
                    check_normal(&f, p, DVec3::new(0.3, 0.2, 1.0), 1e-4).map_err(TestCaseError::fail)?;
                }
            }
        }
    }

    #[test]
    fn box_jacobian_away_from_kinks_and_inverse_inside_tool() {
        let f = Inflate::new(DVec3::ZERO, InflateTool::Box { half_extents: [1.0, 1.0, 1.0] }).unwrap();
        check_jacobian(&f, DVec3::new(1.5, 0.2, -0.4), 1e-6).unwrap();
        let inv = f.inverse().unwrap();
        assert_eq!(inv.apply(DVec3::new(0.5, 0.5, 0.5)), DVec3::ZERO);
        assert_eq!(f.apply(DVec3::ZERO), DVec3::ZERO);
    }

    #[test]
    fn sphere_gauge_matches_the_formula_of_eq_4() {
        let r = 0.8;
        let f = Inflate::new(DVec3::ZERO, InflateTool::Sphere { radius: r }).unwrap();
        let p = DVec3::new(0.3, 0.4, 1.2);
        let rho = p.length();
        let expect = (rho.powi(3) + r * r * r).cbrt() * p / rho;
        assert!((f.apply(p) - expect).length() < 1e-15);
    }

    #[test]
    fn invalid_tools_are_errors() {
        let c = DVec3::ZERO;
        assert!(matches!(Inflate::new(c, InflateTool::Sphere { radius: -1.0 }), Err(ParamError::OutOfRange { .. })));
        let e = Inflate::new(c, InflateTool::Superellipsoid { radii: [1.0; 3], exponents: [3.0, 1.0] }).unwrap_err();
        assert_eq!(e.field(), "tool.exponents[0]");
        assert!(Inflate::new(DVec3::NAN, InflateTool::Sphere { radius: 1.0 }).is_err());
        assert!(Inflate::new(c, InflateTool::Box { half_extents: [1.0, 0.0, 1.0] }).is_err());
    }

    /// The block kernel gives the bits of one point at a time, for every
    /// tool, inflating and deflating (inside the tool, at the centre), and
    /// the same bits on every SIMD path.
    #[test]
    fn the_block_kernel_gives_the_bits_of_apply() {
        let c = DVec3::new(0.1, -0.2, 0.3);
        let mut points = cloud(4099, DVec3::ZERO, 1.5);
        points.extend([c, c + DVec3::new(1e-300, 0.0, 0.0), c + DVec3::X * 0.2]);
        for tool in tools() {
            for f in [Inflate::new(c, tool).unwrap(), Inflate { sigma: -1.0, ..Inflate::new(c, tool).unwrap() }] {
                crate::math::simd::check_chunk_is_apply(&f, &points);
            }
        }
    }
}
