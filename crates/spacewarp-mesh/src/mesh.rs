//! The indexed triangle mesh (and point set: a mesh without faces).

use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use spacewarp::{Aabb, Deformation, SurfaceView};

/// Why a mesh could not be built from its parts.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// A coordinate is NaN or infinite.
    #[error("vertex {vertex} has a coordinate that is not finite: {value:?}")]
    NotFinite {
        /// The vertex index.
        vertex: usize,
        /// Its coordinates.
        value: [f64; 3],
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but there are {vertices} vertices")]
    IndexOutOfRange {
        /// The face index.
        face: usize,
        /// The offending vertex index.
        index: u64,
        /// The number of vertices.
        vertices: usize,
    },
    /// Normals and positions differ in number.
    #[error("{normals} normals for {vertices} vertices: give one normal per vertex")]
    NormalCount {
        /// Number of normals.
        normals: usize,
        /// Number of vertices.
        vertices: usize,
    },
    /// Too many vertices for 32-bit indices.
    #[error("{0} vertices: at most 2^32 - 1 are supported")]
    TooLarge(usize),
}

/// An indexed triangle mesh with f64 positions and optional unit vertex normals.
///
/// Faces are counter-clockwise seen from outside. A mesh without faces is a
/// point set. The invariants (finite coordinates, indices in range, one normal
/// per vertex) hold from construction on.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    positions: Vec<DVec3>,
    normals: Option<Vec<DVec3>>,
    faces: Vec<[u32; 3]>,
}

/// Vertices moved by a deformation, not yet written ([`Mesh::try_deform`]).
struct Moved {
    /// The vertices moved (in the support), or all.
    inside: Option<Vec<u32>>,
    positions: Vec<DVec3>,
    normals: Option<Vec<DVec3>>,
}

/// What a call to [`Mesh::deform`] touched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeformStats {
    /// Vertices that were evaluated (those inside the support).
    pub touched: usize,
    /// All vertices.
    pub total: usize,
}

impl Mesh {
    /// A mesh from positions and triangles.
    ///
    /// # Errors
    /// A coordinate that is not finite, or an index out of range.
    pub fn new(positions: Vec<DVec3>, faces: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        if u32::try_from(positions.len()).is_err() {
            return Err(MeshError::TooLarge(positions.len()));
        }
        if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(MeshError::NotFinite { vertex: i, value: p.to_array() });
        }
        let n = positions.len();
        for (f, tri) in faces.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(MeshError::IndexOutOfRange { face: f, index: u64::from(i), vertices: n });
            }
        }
        Ok(Self { positions, normals: None, faces })
    }

    /// A mesh from parts that a deformation made of a valid mesh: indices in
    /// range and as many normals as positions, but coordinates that may have
    /// stopped being finite (a map undefined somewhere), kept as they are, as
    /// [`Self::deform`] keeps them.
    pub(crate) fn from_deformed_parts(positions: Vec<DVec3>, normals: Vec<DVec3>, faces: Vec<[u32; 3]>) -> Self {
        debug_assert_eq!(positions.len(), normals.len());
        Self { positions, normals: Some(normals), faces }
    }

    /// A point set.
    ///
    /// # Errors
    /// A coordinate that is not finite.
    pub fn points(positions: Vec<DVec3>) -> Result<Self, MeshError> {
        Self::new(positions, Vec::new())
    }

    /// The same mesh with vertex normals (normalised here unless already unit
    /// to rounding, so that normals read back from a file keep their bits;
    /// zero normals stay zero).
    ///
    /// # Errors
    /// A count that differs from the vertices', or a normal that is not finite.
    pub fn with_normals(mut self, normals: Vec<DVec3>) -> Result<Self, MeshError> {
        if normals.len() != self.positions.len() {
            return Err(MeshError::NormalCount { normals: normals.len(), vertices: self.positions.len() });
        }
        if let Some((i, n)) = normals.iter().enumerate().find(|(_, n)| !n.is_finite()) {
            return Err(MeshError::NotFinite { vertex: i, value: n.to_array() });
        }
        let unit = |n: DVec3| (n.length_squared() - 1.0).abs() <= 4.0 * f64::EPSILON;
        self.normals = Some(normals.into_iter().map(|n| if unit(n) { n } else { n.normalize_or_zero() }).collect());
        Ok(self)
    }

    /// Vertex positions.
    #[must_use]
    pub fn positions(&self) -> &[DVec3] {
        &self.positions
    }

    /// Vertex normals, if the mesh has them.
    #[must_use]
    pub fn normals(&self) -> Option<&[DVec3]> {
        self.normals.as_deref()
    }

    /// Triangles, as vertex indices.
    #[must_use]
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// Number of vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Whether the mesh has no faces (a point set).
    #[must_use]
    pub fn is_point_set(&self) -> bool {
        self.faces.is_empty()
    }

    /// Drops the normals.
    pub fn clear_normals(&mut self) {
        self.normals = None;
    }

    /// The corners of triangle `f`.
    #[must_use]
    pub fn triangle(&self, f: usize) -> [DVec3; 3] {
        let [a, b, c] = self.faces[f];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }

    /// The bounding box, `None` for an empty mesh.
    #[must_use]
    pub fn bounding_box(&self) -> Option<Aabb> {
        Aabb::from_points(self.positions.iter().copied())
    }

    /// Sets the normals to the angle-weighted mean of the adjacent faces' normals.
    pub fn recompute_normals(&mut self) {
        let mut acc = vec![DVec3::ZERO; self.positions.len()];
        for f in 0..self.faces.len() {
            let t = self.triangle(f);
            let n = (t[1] - t[0]).cross(t[2] - t[0]);
            let Some(n) = n.try_normalize() else { continue };
            for k in 0..3 {
                let e1 = t[(k + 1) % 3] - t[k];
                let e2 = t[(k + 2) % 3] - t[k];
                acc[self.faces[f][k] as usize] += n * e1.angle_between(e2);
            }
        }
        self.normals = Some(acc.into_iter().map(DVec3::normalize_or_zero).collect());
    }

    /// Deforms the mesh by a technique that needs the surface (SFD, §2.4.5):
    /// it moves the vertices, knowing their neighbours. Normals, if any, are
    /// recomputed from the faces (such techniques have no Jacobian).
    ///
    /// # Errors
    /// A technique that wrote the wrong number of positions.
    pub fn deform_surface(&mut self, d: &dyn spacewarp::SurfaceDeformation) -> Result<(), spacewarp::LengthMismatch> {
        self.deform_surface_with(d, &neighbours(self))
    }

    /// As [`Mesh::deform_surface`], with the mesh's [`neighbours`] known.
    ///
    /// # Errors
    /// As [`Mesh::deform_surface`].
    pub fn deform_surface_with(
        &mut self,
        d: &dyn spacewarp::SurfaceDeformation,
        neighbours: &[Vec<u32>],
    ) -> Result<(), spacewarp::LengthMismatch> {
        let mut out = vec![DVec3::ZERO; self.positions.len()];
        d.deform_vertices(&Surface::with_neighbours(self, neighbours), &mut out)?;
        self.positions = out;
        if self.normals.is_some() {
            self.recompute_normals();
        }
        Ok(())
    }

    /// Deforms the mesh: positions by f, normals by the co-matrix of J (eq. 2).
    ///
    /// Only the vertices inside the deformation's support are evaluated; the
    /// others cannot move. Normals are not recomputed from faces. A vertex
    /// sent to a non-finite position is kept there ([`Mesh::try_deform`]
    /// refuses it instead).
    pub fn deform(&mut self, d: &dyn Deformation) -> DeformStats {
        let moved = self.moved(d);
        self.put(moved)
    }

    /// As [`Mesh::deform`], every result checked: a vertex sent to a
    /// non-finite position is an error naming it, and the mesh is left as it
    /// was (the policy of every front end, [`spacewarp::NonFinite`]).
    ///
    /// # Errors
    /// [`spacewarp::NonFinite`], for the first such vertex.
    pub fn try_deform(&mut self, d: &dyn Deformation) -> Result<DeformStats, spacewarp::NonFinite> {
        let moved = self.moved(d);
        if let Some(k) = spacewarp::first_non_finite(&moved.positions) {
            let index = moved.inside.as_ref().map_or(k, |inside| inside[k] as usize);
            return Err(spacewarp::NonFinite { index, input: self.positions[index], output: moved.positions[k] });
        }
        Ok(self.put(moved))
    }

    /// The new positions (and normals) of the vertices in `d`'s support, or of
    /// all without one.
    fn moved(&self, d: &dyn Deformation) -> Moved {
        let inside: Option<Vec<u32>> = d.support().map(|support| {
            self.positions
                .par_iter()
                .enumerate()
                .filter(|(_, p)| support.contains(**p))
                .map(|(i, _)| i as u32)
                .collect()
        });
        let pick = |values: &[DVec3]| match &inside {
            Some(inside) => inside.iter().map(|&i| values[i as usize]).collect(),
            None => values.to_vec(),
        };
        let mut positions: Vec<DVec3> = pick(&self.positions);
        let mut normals: Option<Vec<DVec3>> = self.normals.as_deref().map(pick);
        match &mut normals {
            // Lengths are equal by construction.
            Some(ns) => {
                let _ = d.apply_slice_with_normals(&mut positions, ns);
            }
            None => d.apply_slice(&mut positions),
        }
        Moved { inside, positions, normals }
    }

    /// Writes what [`Mesh::moved`] computed.
    fn put(&mut self, moved: Moved) -> DeformStats {
        let total = self.positions.len();
        match moved.inside {
            None => {
                self.positions = moved.positions;
                if moved.normals.is_some() {
                    self.normals = moved.normals;
                }
                DeformStats { touched: total, total }
            }
            Some(inside) => {
                for (&i, p) in inside.iter().zip(&moved.positions) {
                    self.positions[i as usize] = *p;
                }
                if let (Some(normals), Some(ns)) = (&mut self.normals, &moved.normals) {
                    for (&i, n) in inside.iter().zip(ns) {
                        normals[i as usize] = *n;
                    }
                }
                DeformStats { touched: inside.len(), total }
            }
        }
    }

    /// The edge–face adjacency.
    #[must_use]
    pub fn topology(&self) -> Topology {
        Topology::new(self)
    }

    /// Splits into parts (for writers and tests).
    #[must_use]
    pub fn into_parts(self) -> (Vec<DVec3>, Option<Vec<DVec3>>, Vec<[u32; 3]>) {
        (self.positions, self.normals, self.faces)
    }

    /// Merges vertices with bit-identical positions (as read from STL or GLB
    /// files that repeat them per face), dropping the normals.
    #[must_use]
    pub fn welded(self) -> Self {
        let mut map: FxHashMap<[u64; 3], u32> = FxHashMap::default();
        map.reserve(self.positions.len() / 4);
        let mut positions = Vec::with_capacity(self.positions.len() / 4);
        let remap: Vec<u32> = self
            .positions
            .iter()
            .map(|p| {
                let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
                *map.entry(key).or_insert_with(|| {
                    positions.push(*p);
                    (positions.len() - 1) as u32
                })
            })
            .collect();
        let faces = self.faces.iter().map(|f| f.map(|i| remap[i as usize])).collect();
        Self { positions, normals: None, faces }
    }
}

/// Undirected edges with the faces on each side, and vertex neighbourhoods.
///
/// Built once from the faces; the adaptive surface (§3.2) keeps its own
/// dynamic version up to date under splits and collapses.
#[derive(Clone, Debug)]
pub struct Topology {
    /// For each undirected edge (lower index first), the faces that use it and
    /// whether they run it from the lower to the higher index.
    edges: FxHashMap<(u32, u32), Vec<(u32, bool)>>,
    /// For each vertex, the faces around it.
    vertex_faces: Vec<Vec<u32>>,
}

impl Topology {
    fn new(mesh: &Mesh) -> Self {
        let mut edges: FxHashMap<(u32, u32), Vec<(u32, bool)>> = FxHashMap::default();
        edges.reserve(mesh.faces.len() * 3 / 2);
        let mut vertex_faces = vec![Vec::new(); mesh.positions.len()];
        for (f, tri) in mesh.faces.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                edges.entry((a.min(b), a.max(b))).or_default().push((f as u32, a < b));
                vertex_faces[a as usize].push(f as u32);
            }
        }
        Self { edges, vertex_faces }
    }

    /// Number of undirected edges.
    #[must_use]
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    /// The undirected edges.
    pub fn edges(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.edges.keys().copied()
    }

    /// The faces around vertex `v`.
    #[must_use]
    pub fn vertex_faces(&self, v: usize) -> &[u32] {
        self.vertex_faces.get(v).map_or(&[], Vec::as_slice)
    }

    /// Whether every edge has exactly two faces (no boundary).
    #[must_use]
    pub fn is_closed(&self) -> bool {
        self.edges.values().all(|f| f.len() == 2)
    }

    /// Whether every edge has at most two faces, run in opposite directions, and
    /// the faces around every vertex form a single fan (edge-connected).
    #[must_use]
    pub fn is_manifold(&self, mesh: &Mesh) -> bool {
        let edges_ok = self.edges.values().all(|f| f.len() == 1 || (f.len() == 2 && f[0].1 != f[1].1));
        edges_ok && (0..self.vertex_faces.len()).all(|v| self.single_fan(mesh, v as u32))
    }

    /// Whether the faces around `v` are connected through edges at `v`.
    fn single_fan(&self, mesh: &Mesh, v: u32) -> bool {
        let faces = &self.vertex_faces[v as usize];
        if faces.len() <= 1 {
            return true;
        }
        let mut seen = vec![false; faces.len()];
        let mut stack = vec![0usize];
        seen[0] = true;
        while let Some(i) = stack.pop() {
            let tri = mesh.faces[faces[i] as usize];
            for &w in tri.iter().filter(|&&w| w != v) {
                if let Some(adj) = self.edges.get(&(v.min(w), v.max(w))) {
                    for (g, _) in adj {
                        if let Some(j) = faces.iter().position(|x| x == g) {
                            if !seen[j] {
                                seen[j] = true;
                                stack.push(j);
                            }
                        }
                    }
                }
            }
        }
        seen.iter().all(|&s| s)
    }
}

/// A mesh and its topology, seen as a surface by surface-aware deformations.
#[derive(Debug)]
pub struct Surface<'a> {
    mesh: &'a Mesh,
    neighbours: std::borrow::Cow<'a, [Vec<u32>]>,
}

impl<'a> Surface<'a> {
    /// The surface of `mesh`.
    #[must_use]
    pub fn new(mesh: &'a Mesh) -> Self {
        Self { mesh, neighbours: std::borrow::Cow::Owned(neighbours(mesh)) }
    }

    /// The surface of `mesh` with its [`neighbours`] known (a stroke of
    /// surface deformations reuses them: they change only with the faces).
    #[must_use]
    pub fn with_neighbours(mesh: &'a Mesh, neighbours: &'a [Vec<u32>]) -> Self {
        Self { mesh, neighbours: std::borrow::Cow::Borrowed(neighbours) }
    }
}

/// The vertices each vertex of `mesh` shares an edge with, in increasing order.
#[must_use]
pub fn neighbours(mesh: &Mesh) -> Vec<Vec<u32>> {
    let mut neighbours = vec![Vec::new(); mesh.vertex_count()];
    for tri in mesh.faces() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            neighbours[a as usize].push(b);
            neighbours[b as usize].push(a);
        }
    }
    for n in &mut neighbours {
        n.sort_unstable();
        n.dedup();
    }
    neighbours
}

impl SurfaceView for Surface<'_> {
    fn vertex_count(&self) -> usize {
        self.mesh.vertex_count()
    }
    fn position(&self, i: usize) -> DVec3 {
        self.mesh.positions()[i]
    }
    fn for_each_neighbour(&self, i: usize, f: &mut dyn FnMut(usize)) {
        for &j in self.neighbours.get(i).map_or(&[][..], Vec::as_slice) {
            f(j as usize);
        }
    }
}

#[cfg(test)]
mod try_deform_tests {
    use super::*;

    /// Moves x > 0.5 to NaN and the rest up by x; its support is `support`.
    #[derive(Debug)]
    struct Astray(Option<Aabb>);
    impl Deformation for Astray {
        fn apply(&self, p: DVec3) -> DVec3 {
            if p.x > 0.5 {
                DVec3::NAN
            } else {
                p + DVec3::Z * p.x
            }
        }
        fn support(&self) -> Option<Aabb> {
            self.0
        }
    }

    #[test]
    fn a_vertex_sent_astray_is_named_and_the_mesh_is_kept() {
        let sphere = crate::primitives::icosphere(1.0, 2);
        let first = sphere.positions().iter().position(|p| p.x > 0.5).unwrap();
        for support in [None, Some(Aabb::new(DVec3::splat(-2.0), DVec3::splat(2.0)))] {
            let mut m = sphere.clone();
            let e = m.try_deform(&Astray(support)).unwrap_err();
            assert_eq!((e.index, e.input), (first, sphere.positions()[first]));
            assert!(e.output.is_nan());
            assert_eq!(m.positions(), sphere.positions(), "the mesh was changed");
            // The unchecked path keeps the NaN; a deformation that stays finite passes.
            let mut m = sphere.clone();
            m.deform(&Astray(support));
            assert!(!m.positions()[first].is_finite());
            let shift = crate::primitives::icosphere(0.4, 2);
            let mut small = shift.clone();
            let stats = small.try_deform(&Astray(support)).unwrap();
            assert_eq!(stats.total, shift.positions().len());
            assert!(small.positions().iter().zip(shift.positions()).all(|(a, b)| *a == *b + DVec3::Z * b.x));
        }
    }
}
