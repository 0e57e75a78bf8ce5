//! Axial deformation extended to a reference surface (survey §2.2.2, last
//! paragraph; Crespin 1999).
//!
//! As the axial deformation attaches a point to its closest point on a curve,
//! this attaches it to its closest point on a reference surface R — a
//! triangle mesh — and rebuilds it on the deformed surface D, the same mesh
//! with moved vertices. With q the closest point of R (barycentric β in its
//! triangle) and Q_i, per vertex, the linear map taking the vertex's reference
//! frame to its deformed frame,
//!
//! p′ = D(β) + (Σ_i β_i Q_i)(p − R(β)),
//!
//! and with a radius of influence the motion fades with the distance by the
//! falloff μ of eq. 46. A vertex frame is (t, n × t, n) scaled by the square
//! root of the area around the vertex: n the area-weighted normal, t the first
//! edge out of the vertex made orthogonal to n. The Q_i are blended with the
//! barycentric weights, so the map is continuous across the mesh's edges
//! (face frames would crease there), and it is exact for rigid motions and
//! uniform scalings of D (each Q_i is then that motion's linear part). The
//! closest point comes from an octree listing, per cell, the triangles that
//! can be nearest there ([`crate::math::triangles::NearestIndex`]); it jumps
//! across the medial axis of R, as the curve version's does.

use crate::handle::{Handle, Role};
use crate::kind::KindSpec;
use crate::math::falloff::mu;
use crate::math::triangles::NearestIndex;
use crate::spec::mesh;
use crate::surface::soffd::ControlSurface;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated surface-axial deformation.
#[derive(Debug)]
pub struct SurfaceAxial {
    reference: ControlSurface,
    deformed: Vec<DVec3>,
    maps: Vec<DMat3>,
    index: NearestIndex,
    radius: Option<f64>,
    support: Option<Aabb>,
}

/// Per-vertex frames of a surface with `vertices` (the reference's topology).
fn vertex_frames(surface: &ControlSurface, vertices: &[DVec3]) -> Vec<DMat3> {
    let n = vertices.len();
    let mut normals = vec![DVec3::ZERO; n];
    let mut areas = vec![0.0; n];
    let mut edge = vec![None; n];
    for f in surface.faces() {
        let [a, b, c] = f.map(|k| vertices[k as usize]);
        let cross = (b - a).cross(c - a);
        for (k, &v) in f.iter().enumerate() {
            normals[v as usize] += cross;
            areas[v as usize] += cross.length() / 6.0;
            if edge[v as usize].is_none() {
                edge[v as usize] = Some(f[(k + 1) % 3]);
            }
        }
    }
    (0..n)
        .map(|i| {
            let nrm = normals[i].normalize_or(DVec3::Z);
            let e = edge[i].map_or(nrm.any_orthonormal_vector(), |j| vertices[j as usize] - vertices[i]);
            let t = (e - nrm * e.dot(nrm)).normalize_or(nrm.any_orthonormal_vector());
            DMat3::from_cols(t, nrm.cross(t), nrm) * areas[i].max(0.0).sqrt()
        })
        .collect()
}

impl SurfaceAxial {
    /// The deformation of space attached to `reference`, whose vertices move to `deformed`.
    ///
    /// # Errors
    /// Another vertex count or bad vertices (`deformed…`), a radius ≤ 0, a
    /// vertex whose frame is degenerate (`reference`: an isolated vertex).
    pub fn new(reference: ControlSurface, deformed: Vec<DVec3>, radius: Option<f64>) -> Result<Self, ParamError> {
        let d = reference.with_vertices(deformed).map_err(|e| e.at("deformed"))?;
        if let Some(r) = radius {
            crate::error::positive("radius", r)?;
        }
        let (fr, fd) = (vertex_frames(&reference, reference.vertices()), vertex_frames(&reference, d.vertices()));
        let mut maps = Vec::with_capacity(fr.len());
        for (i, (r, dd)) in fr.iter().zip(&fd).enumerate() {
            if r.determinant().abs() < 1e-300 {
                return Err(ParamError::invalid("reference", format!("vertex {i} belongs to no triangle")));
            }
            maps.push(*dd * r.inverse());
        }
        let support =
            radius.and_then(|r| Aabb::from_points(reference.vertices().iter().copied()).map(|b| b.expanded(r)));
        let triangles = reference.faces().iter().map(|f| f.map(|k| reference.vertices()[k as usize])).collect();
        let index = NearestIndex::new(triangles, support);
        Ok(Self { deformed: d.vertices().to_vec(), reference, maps, index, radius, support })
    }
}

/// The barycentric coordinates of q in the triangle.
fn barycentric(q: DVec3, [a, b, c]: [DVec3; 3]) -> DVec3 {
    let (v0, v1, v2) = (b - a, c - a, q - a);
    let (d00, d01, d11) = (v0.dot(v0), v0.dot(v1), v1.dot(v1));
    let (d20, d21) = (v2.dot(v0), v2.dot(v1));
    let den = d00 * d11 - d01 * d01;
    let v = (d11 * d20 - d01 * d21) / den;
    let w = (d00 * d21 - d01 * d20) / den;
    DVec3::new(1.0 - v - w, v, w)
}

impl Deformation for SurfaceAxial {
    fn apply(&self, p: DVec3) -> DVec3 {
        if self.support.is_some_and(|s| !s.contains(p)) {
            return p;
        }
        let Some((id, q, _)) = self.index.nearest(p) else {
            return p;
        };
        let dist = (p - q).length();
        let fall = self.radius.map_or(1.0, |r| mu(dist / r));
        if fall == 0.0 {
            return p;
        }
        let f = self.reference.faces()[id as usize];
        let beta = barycentric(q, f.map(|k| self.reference.vertices()[k as usize]));
        let moved_q: DVec3 = (0..3).map(|k| self.deformed[f[k] as usize] * beta[k]).sum();
        let map: DMat3 = (0..3).map(|k| self.maps[f[k] as usize] * beta[k]).fold(DMat3::ZERO, |a, b| a + b);
        let moved = moved_q + map * (p - q);
        p + (moved - p) * fall
    }

    fn support(&self) -> Option<Aabb> {
        self.support
    }
}

/// Parameters of `kind = "surface_axial"` (survey §2.2.2, Crespin's extension of axial deformation to surfaces).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SurfaceAxialSpec {
    /// The reference surface's vertices.
    pub vertices: Vec<[f64; 3]>,
    /// Its triangles.
    pub faces: Vec<[u32; 3]>,
    /// Where its vertices go (same count).
    pub deformed: Vec<[f64; 3]>,
    /// A radius of influence around the reference surface, with a smooth falloff (default: all space follows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
}

impl SurfaceAxialSpec {
    /// The deformation.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::surface::axial_surface::SurfaceAxial, ParamError> {
        use crate::surface::soffd::ControlSurface;
        let v = self.vertices.iter().map(|p| DVec3::from_array(*p)).collect();
        let reference = ControlSurface::new(v, self.faces.clone())?;
        let d = self.deformed.iter().map(|p| DVec3::from_array(*p)).collect();
        crate::surface::axial_surface::SurfaceAxial::new(reference, d, self.radius)
    }
}

impl KindSpec for SurfaceAxialSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        vec![
            Handle::new(Role::Reference, mesh(&self.vertices, &self.faces), "vertices"),
            Handle::new(Role::Deformed, mesh(&self.deformed, &self.faces), "deformed"),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rotation::about_axis;
    use crate::testing::cloud;

    /// A bumpy open sheet over [−1, 1]², 8 × 8 quads.
    fn sheet() -> ControlSurface {
        let n = 8u32;
        let mut v = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (-1.0 + 2.0 * f64::from(i) / f64::from(n), -1.0 + 2.0 * f64::from(j) / f64::from(n));
                v.push(DVec3::new(x, y, 0.1 * (2.0 * x).sin() * y));
            }
        }
        let mut f = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let at = |i: u32, j: u32| j * (n + 1) + i;
                f.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                f.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        ControlSurface::new(v, f).unwrap()
    }

    #[test]
    fn an_unmoved_surface_is_the_identity_and_rigid_motions_are_rigid() {
        let s = sheet();
        let same = SurfaceAxial::new(s.clone(), s.vertices().to_vec(), None).unwrap();
        let r = about_axis(DVec3::new(0.2, -1.0, 0.4).normalize(), 0.9);
        let t = DVec3::new(0.3, 0.1, -0.5);
        let moved = SurfaceAxial::new(s.clone(), s.vertices().iter().map(|v| r * *v + t).collect(), None).unwrap();
        let scaled = SurfaceAxial::new(s.clone(), s.vertices().iter().map(|v| *v * 1.7).collect(), None).unwrap();
        for p in cloud(1000, DVec3::ZERO, 1.3) {
            assert!((same.apply(p) - p).length() < 1e-12);
            assert!((moved.apply(p) - (r * p + t)).length() < 1e-10, "{p:?}");
            assert!((scaled.apply(p) - p * 1.7).length() < 1e-10);
        }
    }

    #[test]
    fn the_map_is_continuous_across_the_mesh_edges() {
        let s = sheet();
        // Bend the sheet up along x.
        let bent: Vec<DVec3> = s.vertices().iter().map(|v| *v + DVec3::Z * (0.3 * v.x * v.x)).collect();
        let f = SurfaceAxial::new(s, bent, Some(0.5)).unwrap();
        // Points above the sheet (away from its medial axis), crossing every edge: small steps, small changes.
        let jump = |h: f64| {
            cloud(4000, DVec3::new(0.0, 0.0, 0.15), 0.8)
                .into_iter()
                .map(|p| {
                    let p = DVec3::new(p.x, p.y, 0.15);
                    let q = p + DVec3::new(h, 0.7 * h, 0.0);
                    ((f.apply(q) - q) - (f.apply(p) - p)).length()
                })
                .fold(0.0, f64::max)
        };
        let (coarse, fine) = (jump(1e-3), jump(1e-6));
        assert!(fine < 0.01 * coarse + 1e-8, "{coarse} then {fine}");
        // Beyond the radius nothing moves.
        assert_eq!(f.apply(DVec3::new(0.0, 0.0, 0.8)), DVec3::new(0.0, 0.0, 0.8));
    }

    #[test]
    fn bad_input_is_refused() {
        let s = sheet();
        assert_eq!(SurfaceAxial::new(s.clone(), vec![DVec3::ZERO], None).unwrap_err().field(), "deformed.vertices");
        assert_eq!(SurfaceAxial::new(s.clone(), s.vertices().to_vec(), Some(-1.0)).unwrap_err().field(), "radius");
    }
}
