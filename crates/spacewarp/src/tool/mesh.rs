//! A triangle mesh as a sweeper's tool: the signed distance to a closed mesh
//! (survey §2.5.6: "more generic mesh tools").
//!
//! The closest point on the surface comes from an R-tree of the triangles
//! (`rstar`) and the closest-point-on-triangle construction by regions (the
//! Voronoi regions of its vertices, edges and face). The sign is that of
//! (p − q)·N with N the angle-weighted pseudo-normal of the closest feature
//! (Bærentzen and Aanæs, 2005): the face normal, the sum of an edge's two face
//! normals, or the angle-weighted sum of a vertex's face normals, which decides
//! inside and outside correctly for closed, consistently oriented meshes.
//! ‖∇d‖ = 1 wherever d is differentiable.

use crate::math::{closest_on_triangle, Feature};
use crate::{Aabb, ParamError};
use glam::DVec3;
use rstar::{PointDistance, RTree, RTreeObject, AABB};
use std::collections::HashMap;

/// A triangle in an R-tree: its index and corners.
#[derive(Clone, Debug)]
pub(crate) struct Tri {
    pub(crate) id: u32,
    pub(crate) p: [DVec3; 3],
}

impl RTreeObject for Tri {
    type Envelope = AABB<[f64; 3]>;
    fn envelope(&self) -> Self::Envelope {
        let lo = self.p[0].min(self.p[1]).min(self.p[2]);
        let hi = self.p[0].max(self.p[1]).max(self.p[2]);
        AABB::from_corners(lo.to_array(), hi.to_array())
    }
}

impl PointDistance for Tri {
    fn distance_2(&self, point: &[f64; 3]) -> f64 {
        let p = DVec3::from_array(*point);
        (closest_on_triangle(p, self.p).0 - p).length_squared()
    }
}

/// A validated mesh tool.
#[derive(Debug)]
pub struct MeshTool {
    vertices: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    face_normals: Vec<DVec3>,
    vertex_normals: Vec<DVec3>,
    edge_normals: HashMap<(u32, u32), DVec3>,
    tree: RTree<Tri>,
    bbox: Aabb,
}

impl MeshTool {
    /// The tool bounded by the closed, outward-oriented triangle mesh (`vertices`, `faces`).
    ///
    /// # Errors
    /// No face, a coordinate that is not finite, an index out of range, a
    /// degenerate face, or an edge not shared by exactly two faces (the mesh is
    /// not closed, so inside and outside are undefined).
    pub fn new(vertices: Vec<DVec3>, faces: Vec<[u32; 3]>) -> Result<Self, ParamError> {
        if faces.is_empty() {
            return Err(ParamError::invalid("faces", "a mesh tool needs at least one face"));
        }
        if let Some(i) = vertices.iter().position(|v| !v.is_finite()) {
            return Err(ParamError::invalid(&format!("vertices[{i}]"), "must be finite"));
        }
        let n = vertices.len();
        let mut face_normals = Vec::with_capacity(faces.len());
        let mut vertex_normals = vec![DVec3::ZERO; n];
        let mut edge_normals: HashMap<(u32, u32), DVec3> = HashMap::new();
        let mut edge_count: HashMap<(u32, u32), u32> = HashMap::new();
        for (fi, f) in faces.iter().enumerate() {
            if f.iter().any(|&i| i as usize >= n) {
                return Err(ParamError::invalid(
                    &format!("faces[{fi}]"),
                    format!("refers to a vertex beyond the {n} given"),
                ));
            }
            let p = f.map(|i| vertices[i as usize]);
            let normal = (p[1] - p[0]).cross(p[2] - p[0]);
            let Some(normal) = normal.try_normalize().filter(|_| normal.length() > 1e-300) else {
                return Err(ParamError::invalid(&format!("faces[{fi}]"), "is degenerate (zero area)"));
            };
            face_normals.push(normal);
            for k in 0..3 {
                let (a, b) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
                vertex_normals[f[k] as usize] += normal * a.angle_between(b);
                let (i, j) = (f[k], f[(k + 1) % 3]);
                let key = (i.min(j), i.max(j));
                *edge_normals.entry(key).or_default() += normal;
                *edge_count.entry(key).or_default() += 1;
            }
        }
        if let Some((e, c)) = edge_count.iter().find(|(_, &c)| c != 2) {
            return Err(ParamError::invalid(
                "faces",
                format!(
                    "edge ({}, {}) has {c} faces: a mesh tool must be closed (every edge shared by two faces)",
                    e.0, e.1
                ),
            ));
        }
        let tris: Vec<Tri> =
            faces.iter().enumerate().map(|(i, f)| Tri { id: i as u32, p: f.map(|k| vertices[k as usize]) }).collect();
        let bbox = Aabb::from_points(vertices.iter().copied()).unwrap_or(Aabb::new(DVec3::ZERO, DVec3::ZERO));
        Ok(Self { vertices, faces, face_normals, vertex_normals, edge_normals, tree: RTree::bulk_load(tris), bbox })
    }

    /// The signed distance (negative inside) and its gradient.
    #[must_use]
    pub fn distance(&self, p: DVec3) -> (f64, DVec3) {
        let Some(tri) = self.tree.nearest_neighbor(&p.to_array()) else {
            return (f64::INFINITY, DVec3::ZERO);
        };
        let (q, feature) = closest_on_triangle(p, tri.p);
        let f = self.faces[tri.id as usize];
        let pseudo = match feature {
            Feature::Face => self.face_normals[tri.id as usize],
            Feature::Vertex(k) => self.vertex_normals[f[k] as usize],
            Feature::Edge(k) => {
                let (i, j) = (f[k], f[(k + 1) % 3]);
                self.edge_normals.get(&(i.min(j), i.max(j))).copied().unwrap_or(self.face_normals[tri.id as usize])
            }
        };
        let v = p - q;
        let d = v.length();
        let sign = if v.dot(pseudo) >= 0.0 { 1.0 } else { -1.0 };
        let grad = if d > 0.0 { v * (sign / d) } else { pseudo.normalize_or_zero() };
        (sign * d, grad)
    }

    /// The bounding box of the vertices.
    #[must_use]
    pub fn aabb(&self) -> Aabb {
        self.bbox
    }

    /// The mesh mirrored by the plane through `point` with unit `normal` (faces reversed).
    ///
    /// # Errors
    /// Never for a valid tool; the signature follows [`MeshTool::new`].
    pub fn mirrored(&self, point: DVec3, normal: DVec3) -> Result<Self, ParamError> {
        let v = self.vertices.iter().map(|p| *p - 2.0 * (*p - point).dot(normal) * normal).collect();
        let f = self.faces.iter().map(|t| [t[0], t[2], t[1]]).collect();
        Self::new(v, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> MeshTool {
        let v: Vec<DVec3> =
            (0..8).map(|i| DVec3::new(f64::from(i & 1), f64::from((i >> 1) & 1), f64::from((i >> 2) & 1))).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let f = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        MeshTool::new(v, f).unwrap()
    }

    #[test]
    fn signed_distance_to_a_cube() {
        let c = cube();
        let (d, g) = c.distance(DVec3::new(0.5, 0.5, 1.5));
        assert!((d - 0.5).abs() < 1e-15 && (g - DVec3::Z).length() < 1e-15);
        assert!((c.distance(DVec3::new(0.5, 0.5, 0.6)).0 + 0.4).abs() < 1e-15);
        // Beyond an edge and a corner: the pseudo-normals get the sign right.
        assert!((c.distance(DVec3::new(1.5, 0.5, 1.5)).0 - 0.5f64.hypot(0.5)).abs() < 1e-15);
        assert!((c.distance(DVec3::new(2.0, 2.0, 2.0)).0 - 3f64.sqrt()).abs() < 1e-14);
        assert!(c.distance(DVec3::new(0.99, 0.99, 0.99)).0 < 0.0);
        assert!(c.distance(DVec3::new(0.01, 0.5, 0.99)).0 < 0.0);
    }

    #[test]
    fn open_or_broken_meshes_are_rejected() {
        let v = vec![DVec3::ZERO, DVec3::X, DVec3::Y];
        assert!(MeshTool::new(v.clone(), vec![[0, 1, 2]]).is_err());
        assert!(MeshTool::new(v.clone(), vec![[0, 1, 5]]).is_err());
        assert!(MeshTool::new(v, vec![]).is_err());
        let m = cube().mirrored(DVec3::ZERO, DVec3::X).unwrap();
        assert!(m.distance(DVec3::new(-0.5, 0.5, 0.5)).0 < 0.0);
    }
}
