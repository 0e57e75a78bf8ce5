//! What the viewport shows, kept by slot so that a frame sends the GPU what
//! the frame changed and nothing else.
//!
//! The display holds the vertex array (f32 position and normal) and the
//! triangle array that the GPU's buffers mirror, and the slots written
//! since the GPU last read them ([`Display::take_dirty`]). During a drag on
//! the adaptive surface it follows the surface's own slots: the slots that
//! [`spacewarp_mesh::adaptive::AdaptiveMesh::take_changes`] lists are
//! written, a new vertex or face takes a free slot (one left by an earlier
//! gesture's collapse) or a new one at the end, a removed face becomes an
//! empty triangle. At the release, the session's mesh is the surface
//! compacted ([`spacewarp_mesh::adaptive::AdaptiveMesh::to_mesh`]), and the
//! display only renumbers its map from the mesh's indices to its slots (a
//! pass over integers) and frees the slots of the removed vertices and
//! faces: nothing is sent. When the free slots pass a quarter of the
//! arrays, the display is built again from the mesh, and everything is sent.
//!
//! Without the adaptive surface, a frame moves every vertex of the mesh
//! (the deformation is applied to all of them), and all are sent.
//!
//! The volume is kept as a sum over the faces, each face's term updated
//! when the face or one of its corners changes; the bounding box grows
//! with the vertices that move, and is made tight again when the display
//! is built afresh.

use glam::DVec3;
use spacewarp::Aabb;
use spacewarp_mesh::adaptive::{AdaptiveMesh, Changes};
use spacewarp_mesh::Mesh;

/// A vertex as the GPU reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position.
    pub pos: [f32; 3],
    /// Normal.
    pub normal: [f32; 3],
}

/// An empty triangle: the slot of a removed face (it draws nothing).
const EMPTY: [u32; 3] = [0, 0, 0];
const NONE: u32 = u32::MAX;

/// The slots written since the GPU last read them, as sorted ranges.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Dirty {
    /// Everything must be sent (the display was built afresh).
    pub all: bool,
    /// Vertex slots, as half-open ranges.
    pub vertices: Vec<std::ops::Range<u32>>,
    /// Triangle slots, as half-open ranges.
    pub triangles: Vec<std::ops::Range<u32>>,
}

impl Dirty {
    /// The bytes these ranges take (vertices and triangles; the wireframe's
    /// indices come on top while it is shown), for `display`'s sizes.
    #[must_use]
    pub fn bytes(&self, display: &Display) -> usize {
        let (v, t) = if self.all {
            (display.vertices.len(), display.triangles.len())
        } else {
            let count = |r: &[std::ops::Range<u32>]| r.iter().map(|r| (r.end - r.start) as usize).sum::<usize>();
            (count(&self.vertices), count(&self.triangles))
        };
        v * std::mem::size_of::<Vertex>() + t * std::mem::size_of::<[u32; 3]>()
    }
}

/// The viewport's mesh by slot, and what changed in it.
#[derive(Clone, Debug, Default)]
pub struct Display {
    vertices: Vec<Vertex>,
    triangles: Vec<[u32; 3]>,
    /// Six times each triangle slot's signed volume term, about `origin`.
    terms: Vec<f64>,
    origin: DVec3,
    volume6: f64,
    bounds: Option<Aabb>,
    /// The slot of each vertex of the source (the session's mesh, or the
    /// drag's surface), and of each face.
    vertex_slot: Vec<u32>,
    face_slot: Vec<u32>,
    free_vertices: Vec<u32>,
    free_triangles: Vec<u32>,
    live: [usize; 2],
    all: bool,
    dirty_vertices: Vec<u32>,
    dirty_triangles: Vec<u32>,
}

fn f32x3(p: DVec3) -> [f32; 3] {
    p.as_vec3().to_array()
}

fn grow(bounds: &mut Option<Aabb>, p: DVec3) {
    if !p.is_finite() {
        return;
    }
    *bounds = Some(match *bounds {
        Some(b) => Aabb::new(b.min().min(p), b.max().max(p)),
        None => Aabb::new(p, p),
    });
}

/// Sorted slots as half-open ranges, neighbours merged.
fn ranges(mut slots: Vec<u32>) -> Vec<std::ops::Range<u32>> {
    slots.sort_unstable();
    slots.dedup();
    let mut out: Vec<std::ops::Range<u32>> = Vec::new();
    for s in slots {
        match out.last_mut() {
            Some(r) if r.end == s => r.end = s + 1,
            _ => out.push(s..s + 1),
        }
    }
    out
}

impl Display {
    /// The display of a compact mesh: slot i holds vertex i and face i.
    #[must_use]
    pub fn new(mesh: &Mesh) -> Self {
        let normals = mesh.normals();
        let vertices = mesh
            .positions()
            .iter()
            .enumerate()
            .map(|(i, p)| Vertex {
                pos: f32x3(*p),
                normal: f32x3(normals.and_then(|n| n.get(i)).copied().unwrap_or(DVec3::Z)),
            })
            .collect();
        let origin = mesh.bounding_box().map_or(DVec3::ZERO, |b| b.center());
        let positions = mesh.positions();
        let terms: Vec<f64> = mesh.faces().iter().map(|t| term(origin, t.map(|v| positions[v as usize]))).collect();
        Self {
            vertices,
            triangles: mesh.faces().to_vec(),
            volume6: terms.iter().sum(),
            terms,
            origin,
            bounds: mesh.bounding_box(),
            vertex_slot: (0..mesh.vertex_count() as u32).collect(),
            face_slot: (0..mesh.faces().len() as u32).collect(),
            free_vertices: Vec::new(),
            free_triangles: Vec::new(),
            live: [mesh.vertex_count(), mesh.faces().len()],
            all: true,
            dirty_vertices: Vec::new(),
            dirty_triangles: Vec::new(),
        }
    }

    /// The vertex array, by slot.
    #[must_use]
    pub fn vertices(&self) -> &[Vertex] {
        &self.vertices
    }

    /// The distance from `p` to the nearest vertex of a shown triangle
    /// (infinite when none is shown), from the f32 positions.
    #[must_use]
    pub fn nearest(&self, p: DVec3) -> f64 {
        let mut best = f64::INFINITY;
        for t in &self.triangles {
            if *t == EMPTY {
                continue;
            }
            for &v in t {
                let q = self.vertices[v as usize].pos;
                let d = (DVec3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2])) - p).length_squared();
                best = best.min(d);
            }
        }
        best.sqrt()
    }

    /// The triangle array, by slot (removed faces empty: `[0, 0, 0]`).
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Live vertices and faces.
    #[must_use]
    pub fn counts(&self) -> [usize; 2] {
        self.live
    }

    /// The enclosed volume (signed; the sum over the faces as
    /// [`spacewarp_mesh::measure::volume`] takes it).
    #[must_use]
    pub fn volume(&self) -> f64 {
        self.volume6 / 6.0
    }

    /// A box around the shown vertices: tight when the display was built,
    /// grown since by the vertices that moved (it does not shrink).
    #[must_use]
    pub fn bounds(&self) -> Option<Aabb> {
        self.bounds
    }

    /// The slots to send since the last call, which starts the list afresh.
    pub fn take_dirty(&mut self) -> Dirty {
        let all = std::mem::take(&mut self.all);
        let (v, t) = (std::mem::take(&mut self.dirty_vertices), std::mem::take(&mut self.dirty_triangles));
        if all {
            return Dirty { all, vertices: Vec::new(), triangles: Vec::new() };
        }
        Dirty { all, vertices: ranges(v), triangles: ranges(t) }
    }

    /// A slot for a new vertex (or face) of the source: a free one, or one at the end.
    fn slot(map: &mut Vec<u32>, free: &mut Vec<u32>, len: usize, source: u32) -> (u32, bool) {
        let s = source as usize;
        if s >= map.len() {
            map.resize(s + 1, NONE);
        }
        if map[s] != NONE {
            return (map[s], false);
        }
        let slot = free.pop().unwrap_or(len as u32);
        map[s] = slot;
        (slot, slot as usize == len)
    }

    /// Follows the adaptive surface of a drag: writes the slots `changes`
    /// lists (the surface's own numbering; the display's map was made for
    /// the mesh the surface was made from, whose numbering it starts with).
    pub fn follow(&mut self, surface: &AdaptiveMesh, changes: &Changes) {
        let s = surface.slots();
        for &v in &changes.vertices {
            let (slot, new) = Self::slot(&mut self.vertex_slot, &mut self.free_vertices, self.vertices.len(), v);
            let vertex = Vertex { pos: f32x3(s.positions[v as usize]), normal: f32x3(s.normals[v as usize]) };
            if new {
                self.vertices.push(vertex);
            } else {
                self.vertices[slot as usize] = vertex;
            }
            grow(&mut self.bounds, s.positions[v as usize]);
            self.dirty_vertices.push(slot);
        }
        for &f in &changes.faces {
            let (slot, new) = Self::slot(&mut self.face_slot, &mut self.free_triangles, self.triangles.len(), f);
            let alive = s.face_alive[f as usize];
            let corners = s.faces[f as usize];
            let (triangle, t) = if alive {
                let mut tri = EMPTY;
                for (k, &c) in corners.iter().enumerate() {
                    // Every corner of a live face is a vertex the display holds:
                    // one of the source mesh, or one listed as made.
                    tri[k] = self.vertex_slot.get(c as usize).copied().unwrap_or(0);
                }
                (tri, term(self.origin, corners.map(|c| s.positions[c as usize])))
            } else {
                (EMPTY, 0.0)
            };
            if new {
                self.triangles.push(triangle);
                self.terms.push(t);
                self.volume6 += t;
            } else {
                let i = slot as usize;
                self.volume6 += t - self.terms[i];
                self.terms[i] = t;
                if self.triangles[i] == triangle {
                    continue;
                }
                self.triangles[i] = triangle;
            }
            self.dirty_triangles.push(slot);
        }
        self.live = [surface.vertex_count(), surface.face_count()];
    }

    /// Follows a drag without the adaptive surface: every vertex of `mesh`
    /// (the display's source, moved) is written.
    pub fn follow_all(&mut self, mesh: &Mesh) {
        let normals = mesh.normals();
        let positions = mesh.positions();
        for (i, p) in positions.iter().enumerate() {
            let Some(&slot) = self.vertex_slot.get(i) else { continue };
            let normal = normals.and_then(|n| n.get(i)).copied().unwrap_or(DVec3::Z);
            self.vertices[slot as usize] = Vertex { pos: f32x3(*p), normal: f32x3(normal) };
            grow(&mut self.bounds, *p);
        }
        self.volume6 = 0.0;
        for (f, t) in mesh.faces().iter().enumerate() {
            let Some(&slot) = self.face_slot.get(f) else { continue };
            let x = term(self.origin, t.map(|v| positions[v as usize]));
            self.terms[slot as usize] = x;
            self.volume6 += x;
        }
        self.dirty_vertices.extend(self.vertex_slot.iter().copied());
    }

    /// The drag's surface becomes the session's mesh (its live slots in
    /// order, [`AdaptiveMesh::to_mesh`]): the map now numbers as the mesh
    /// does, and the slots of removed vertices and faces are free. Nothing
    /// is sent. Returns whether the free slots pass a quarter of the arrays:
    /// then the display is best built afresh from the mesh ([`Self::new`]).
    #[must_use]
    pub fn settle(&mut self, surface: &AdaptiveMesh) -> bool {
        let s = surface.slots();
        let renumber = |map: &mut Vec<u32>, free: &mut Vec<u32>, alive: &[bool]| {
            let mut kept = Vec::with_capacity(alive.len());
            for (i, &a) in alive.iter().enumerate() {
                let slot = map.get(i).copied().unwrap_or(NONE);
                if a {
                    kept.push(slot);
                } else if slot != NONE {
                    free.push(slot);
                }
            }
            *map = kept;
        };
        renumber(&mut self.vertex_slot, &mut self.free_vertices, s.vertex_alive);
        renumber(&mut self.face_slot, &mut self.free_triangles, s.face_alive);
        let holes = self.free_vertices.len() + self.free_triangles.len();
        holes > 1024 && 4 * holes > self.vertices.len() + self.triangles.len()
    }
}

/// Six times the signed volume of the tetrahedron of a face and `o`.
fn term(o: DVec3, [a, b, c]: [DVec3; 3]) -> f64 {
    (a - o).dot((b - o).cross(c - o))
}

#[cfg(test)]
mod tests {
    use super::*;
    use spacewarp_mesh::adaptive::AdaptiveParams;

    /// The display shown as a compact mesh: each live face's corners by
    /// position, in some order.
    fn shown(d: &Display) -> Vec<[[u32; 3]; 3]> {
        let mut out: Vec<[[u32; 3]; 3]> = d
            .triangles
            .iter()
            .filter(|t| **t != EMPTY)
            .map(|t| t.map(|v| d.vertices[v as usize].pos.map(f32::to_bits)))
            .collect();
        out.sort_unstable();
        out
    }

    fn of_mesh(m: &Mesh) -> Vec<[[u32; 3]; 3]> {
        shown(&Display::new(m))
    }

    /// Gestures on the adaptive surface, followed slot by slot and settled
    /// after each, show exactly the faces of the compacted surface (the
    /// session's mesh), with a volume and a box that agree with the mesh's;
    /// a frame sends a small part of the arrays.
    #[test]
    fn following_the_changes_shows_the_surface_the_release_makes() {
        use spacewarp::blend::Sweeper;
        use spacewarp::math::screw::AffineLog;
        use spacewarp::tool::{Field, Tool};
        let mut mesh = spacewarp_mesh::primitives::icosphere(1.0, 4);
        let mut display = Display::new(&mesh);
        assert!(display.take_dirty().all);
        let params = AdaptiveParams::new(0.06);
        for (g, h) in [DVec3::new(0.3, -0.5, 0.8), DVec3::new(0.2, -0.4, 0.9), DVec3::X].iter().enumerate() {
            let h = h.normalize();
            let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
            let field = Field::new(Tool::ball(h, 0.05).unwrap(), 0.1).unwrap();
            let pull = if g == 1 { -0.15 } else { 0.2 };
            let f = Sweeper::new(field, AffineLog::translation(h * pull), None, false).unwrap();
            for step in f.steps() {
                surface.step(step);
                let changes = surface.take_changes();
                display.follow(&surface, &changes);
                let dirty = display.take_dirty();
                assert!(!dirty.all);
                let bytes = dirty.bytes(&display);
                let whole = display.vertices.len() * 24 + display.triangles.len() * 12;
                assert!(bytes * 10 < whole, "gesture {g}: a frame sends {bytes} of {whole} bytes");
            }
            let after = surface.to_mesh();
            assert!(!display.settle(&surface), "few holes: no rebuild");
            mesh = after;
            assert_eq!(shown(&display), of_mesh(&mesh), "gesture {g}");
            assert_eq!(display.counts(), [mesh.vertex_count(), mesh.faces().len()]);
            let v = spacewarp_mesh::measure::volume(&mesh);
            assert!((display.volume() - v).abs() <= 1e-10 * v.abs(), "{} against {v}", display.volume());
            let (b, tight) = (display.bounds().unwrap(), mesh.bounding_box().unwrap());
            assert!(b.min().cmple(tight.min()).all() && b.max().cmpge(tight.max()).all(), "{b:?} holds {tight:?}");
            // The next gesture starts from the mesh: the display's map numbers as it does.
            for (i, p) in mesh.positions().iter().enumerate() {
                assert_eq!(display.vertices[display.vertex_slot[i] as usize].pos, f32x3(*p));
            }
            for (f, t) in mesh.faces().iter().enumerate() {
                assert_eq!(
                    display.triangles[display.face_slot[f] as usize],
                    t.map(|v| display.vertex_slot[v as usize])
                );
            }
        }
        assert!(!display.free_triangles.is_empty(), "collapses left slots that later faces may take");
    }

    #[test]
    fn ranges_merge_neighbours() {
        assert_eq!(ranges(vec![5, 1, 2, 3, 9, 2]), vec![1..4, 5..6, 9..10]);
        assert_eq!(ranges(Vec::new()), Vec::<std::ops::Range<u32>>::new());
    }
}
