//! Undo and redo as compact differences between meshes.
//!
//! A gesture moves a few percent of the surface, and the adaptive surface
//! splits and collapses edges there; the rest of the mesh keeps its values
//! and its order (survivors keep their order when the surface is compacted,
//! new vertices and faces come last). So a mesh is stored as the runs it
//! copies from its neighbour in the history and the few values it does not,
//! and is restored from them bit for bit. Faces are compared after renaming
//! the neighbour's vertex indices back through the matched vertices.

use glam::DVec3;
use rustc_hash::FxHashMap;
use spacewarp_mesh::adaptive::Slots;
use spacewarp_mesh::Mesh;
use std::hash::Hash;

/// One run of a sequence rebuilt from another.
#[derive(Clone, Debug, PartialEq)]
enum Op<T> {
    /// Copy `len` items of the other sequence from `from`.
    Copy { from: u32, len: u32 },
    /// These items, literally.
    Lit(Vec<T>),
}

/// `target` as runs of `base` and literals.
fn encode<T: Copy + Eq + Hash>(target: &[T], base: &[T]) -> Vec<Op<T>> {
    let mut at: FxHashMap<T, u32> = FxHashMap::default();
    at.reserve(base.len());
    for (i, x) in base.iter().enumerate().rev() {
        at.insert(*x, i as u32);
    }
    let mut ops: Vec<Op<T>> = Vec::new();
    let mut m = 0usize;
    let mut k = 0usize;
    while k < target.len() {
        let from =
            if m < base.len() && base[m] == target[k] { Some(m) } else { at.get(&target[k]).map(|&i| i as usize) };
        match from {
            Some(from) => {
                let mut len = 0;
                while k + len < target.len() && from + len < base.len() && base[from + len] == target[k + len] {
                    len += 1;
                }
                ops.push(Op::Copy { from: from as u32, len: len as u32 });
                k += len;
                m = from + len;
            }
            None => {
                match ops.last_mut() {
                    Some(Op::Lit(v)) => v.push(target[k]),
                    _ => ops.push(Op::Lit(vec![target[k]])),
                }
                k += 1;
                m += 1;
            }
        }
    }
    ops
}

fn decode<T: Copy>(ops: &[Op<T>], base: &[T]) -> Option<Vec<T>> {
    let mut out = Vec::new();
    for op in ops {
        match op {
            Op::Copy { from, len } => out.extend_from_slice(base.get(*from as usize..(*from + *len) as usize)?),
            Op::Lit(v) => out.extend_from_slice(v),
        }
    }
    Some(out)
}

/// A vertex as bits: position and normal (bit patterns compare exactly, NaN included).
type VertexBits = [u64; 6];

/// Vertex `v` of `mesh` as bits (a zero normal where it has none).
fn bits_of(mesh: &Mesh, v: usize) -> VertexBits {
    let p = mesh.positions()[v];
    let n = mesh.normals().and_then(|n| n.get(v)).copied().unwrap_or(DVec3::ZERO);
    [p.x.to_bits(), p.y.to_bits(), p.z.to_bits(), n.x.to_bits(), n.y.to_bits(), n.z.to_bits()]
}

fn vertex_bits(mesh: &Mesh) -> Vec<VertexBits> {
    (0..mesh.vertex_count()).map(|v| bits_of(mesh, v)).collect()
}

/// The base's faces renamed into the target's vertex indices, through the
/// runs that copy vertices (`u32::MAX` for vertices the target does not copy).
fn renamed_faces(vertex_ops: &[Op<VertexBits>], base: &Mesh) -> Vec<[u32; 3]> {
    let mut to_target = vec![u32::MAX; base.vertex_count()];
    let mut k = 0u32;
    for op in vertex_ops {
        match op {
            Op::Copy { from, len } => {
                for i in 0..*len {
                    to_target[(from + i) as usize] = k + i;
                }
                k += len;
            }
            Op::Lit(v) => k += v.len() as u32,
        }
    }
    base.faces().iter().map(|f| f.map(|v| to_target[v as usize])).collect()
}

/// A mesh stored as its difference from another.
#[derive(Clone, Debug)]
pub struct MeshDelta {
    vertices: Vec<Op<VertexBits>>,
    faces: Vec<Op<[u32; 3]>>,
    has_normals: bool,
}

impl MeshDelta {
    /// `target` as a difference from `base`.
    #[must_use]
    pub fn new(target: &Mesh, base: &Mesh) -> Self {
        let vertices = encode(&vertex_bits(target), &vertex_bits(base));
        let faces = encode(target.faces(), &renamed_faces(&vertices, base));
        Self { vertices, faces, has_normals: target.normals().is_some() }
    }

    /// The mesh before a drag on the adaptive surface, as a difference from
    /// the mesh after it, from what the drag knows: `before` is the mesh the
    /// drag's surface was made from (its slot i is `before`'s vertex i and
    /// face i), `slots` the surface at the end (whose live slots, in order,
    /// are the mesh after it, [`spacewarp_mesh::adaptive::AdaptiveMesh::to_mesh`]),
    /// and `changed` the vertex and face slots that any frame of the drag
    /// changed ([`spacewarp_mesh::adaptive::AdaptiveMesh::changed_since_made`];
    /// a slot past the end of a list is unchanged). A live vertex that no frame
    /// changed is copied from the mesh after, and so is a live face that no
    /// frame changed with its three corners copied: runs, found without
    /// comparing or hashing a single value, in a pass over the slots'
    /// flags. The rest is kept as it was. It rebuilds `before` bit for bit
    /// by [`Self::apply`] on the mesh after, as [`Self::new`]'s does.
    #[must_use]
    pub fn of_stroke(before: &Mesh, slots: &Slots<'_>, changed: [&[bool]; 2]) -> Self {
        let unchanged = |list: &[bool], i: usize| !list.get(i).copied().unwrap_or(false);
        let ranks = |alive: &[bool], n: usize| {
            let mut rank = Vec::with_capacity(n);
            let mut r = 0u32;
            for &a in &alive[..n.min(alive.len())] {
                rank.push(if a { r } else { u32::MAX });
                r += u32::from(a);
            }
            rank
        };
        fn push<T: Copy>(ops: &mut Vec<Op<T>>, from: Option<u32>, value: T) {
            match (from, ops.last_mut()) {
                (Some(f), Some(Op::Copy { from, len })) if *from + *len == f => *len += 1,
                (Some(f), _) => ops.push(Op::Copy { from: f, len: 1 }),
                (None, Some(Op::Lit(v))) => v.push(value),
                (None, _) => ops.push(Op::Lit(vec![value])),
            }
        }
        let (n, f) = (before.vertex_count(), before.faces().len());
        let vertex_rank = ranks(slots.vertex_alive, n);
        let copied = |v: usize| vertex_rank.get(v).is_some_and(|&r| r != u32::MAX) && unchanged(changed[0], v);
        let mut vertices = Vec::new();
        for v in 0..n {
            let copy = copied(v).then(|| vertex_rank.get(v).copied()).flatten();
            let value = if copy.is_some() { [0; 6] } else { bits_of(before, v) };
            push(&mut vertices, copy, value);
        }
        let face_rank = ranks(slots.face_alive, f);
        let mut faces = Vec::new();
        for (g, t) in before.faces().iter().enumerate() {
            let copy = face_rank.get(g).is_some_and(|&r| r != u32::MAX)
                && unchanged(changed[1], g)
                && t.iter().all(|&v| copied(v as usize));
            push(&mut faces, copy.then(|| face_rank[g]), *t);
        }
        Self { vertices, faces, has_normals: before.normals().is_some() }
    }

    /// The target mesh, rebuilt from `base` (the mesh it was made against).
    ///
    /// # Errors
    /// A delta applied to another base than its own (a bug): the message says so.
    pub fn apply(&self, base: &Mesh) -> Result<Mesh, String> {
        let broken = || "the undo history does not match the mesh".to_string();
        let vertices = decode(&self.vertices, &vertex_bits(base)).ok_or_else(broken)?;
        let faces = decode(&self.faces, &renamed_faces(&self.vertices, base)).ok_or_else(broken)?;
        let f = |b: u64| f64::from_bits(b);
        let positions = vertices.iter().map(|v| DVec3::new(f(v[0]), f(v[1]), f(v[2]))).collect();
        let mesh = Mesh::new(positions, faces).map_err(|e| e.to_string())?;
        if self.has_normals {
            let normals = vertices.iter().map(|v| DVec3::new(f(v[3]), f(v[4]), f(v[5]))).collect();
            mesh.with_normals(normals).map_err(|e| e.to_string())
        } else {
            Ok(mesh)
        }
    }

    /// The bytes it holds (the memory one step of history costs).
    #[must_use]
    pub fn bytes(&self) -> usize {
        fn ops<T>(o: &[Op<T>]) -> usize {
            o.iter()
                .map(|op| {
                    std::mem::size_of::<Op<T>>()
                        + match op {
                            Op::Lit(v) => v.len() * std::mem::size_of::<T>(),
                            Op::Copy { .. } => 0,
                        }
                })
                .sum()
        }
        ops(&self.vertices) + ops(&self.faces)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use spacewarp_mesh::primitives::icosphere;

    #[test]
    fn a_delta_rebuilds_the_target_bit_for_bit() {
        let base = icosphere(1.0, 3);
        let mut target = base.clone();
        // Move some vertices, then drop one vertex's faces' worth of change: a different mesh.
        let mut positions = target.positions().to_vec();
        for p in positions.iter_mut().step_by(7) {
            *p *= 1.1;
        }
        let faces: Vec<[u32; 3]> = target.faces().iter().rev().copied().collect();
        target = Mesh::new(positions, faces).unwrap();
        let d = MeshDelta::new(&target, &base);
        let back = d.apply(&base).unwrap();
        assert_eq!(back.positions(), target.positions());
        assert_eq!(back.faces(), target.faces());
        // Equal meshes cost a few runs, not a copy.
        let same = MeshDelta::new(&base, &base);
        assert!(same.bytes() < 200, "{}", same.bytes());
        assert_eq!(same.apply(&base).unwrap().positions(), base.positions());
    }

    #[test]
    fn renumbered_vertices_are_matched_by_value() {
        let base = icosphere(1.0, 2);
        // Drop vertex 0 (and its faces): every later index shifts by one.
        let keep: Vec<[u32; 3]> = base.faces().iter().filter(|f| !f.contains(&0)).map(|f| f.map(|v| v - 1)).collect();
        let mut target = Mesh::new(base.positions()[1..].to_vec(), keep).unwrap();
        if let Some(n) = base.normals() {
            target = target.with_normals(n[1..].to_vec()).unwrap();
        }
        let d = MeshDelta::new(&target, &base);
        let back = d.apply(&base).unwrap();
        assert_eq!(back.faces(), target.faces());
        assert!(d.bytes() < 2000, "{}", d.bytes());
    }

    /// The difference a drag records from its slots rebuilds the mesh before
    /// it bit for bit, from the mesh after it, and holds no more than the
    /// one found by comparing the meshes (twice that, at most).
    #[test]
    fn a_strokes_difference_rebuilds_the_mesh_before_it() {
        use spacewarp::blend::Sweeper;
        use spacewarp::math::screw::AffineLog;
        use spacewarp::tool::{Field, Tool};
        use spacewarp_mesh::adaptive::{AdaptiveMesh, AdaptiveParams};
        let mut before = icosphere(1.0, 4);
        before.recompute_normals();
        for h in [DVec3::new(0.3, -0.5, 0.8), DVec3::X, DVec3::new(0.25, -0.45, 0.85)] {
            let h = h.normalize();
            let mut surface = AdaptiveMesh::new(&before, AdaptiveParams::new(0.06)).unwrap();
            let field = Field::new(Tool::ball(h, 0.05).unwrap(), 0.1).unwrap();
            let f = Sweeper::new(field, AffineLog::translation(h * 0.2), None, false).unwrap();
            for step in f.steps() {
                surface.step(step);
                // What the modeler's display takes each frame; the record of the whole gesture stays.
                let _ = surface.take_changes();
            }
            let after = surface.to_mesh();
            let d = MeshDelta::of_stroke(&before, &surface.slots(), surface.changed_since_made());
            let back = d.apply(&after).unwrap();
            assert_eq!(back.positions(), before.positions());
            assert_eq!(back.normals(), before.normals());
            assert_eq!(back.faces(), before.faces());
            let compared = MeshDelta::new(&before, &after);
            assert!(d.bytes() <= 2 * compared.bytes(), "{} against {}", d.bytes(), compared.bytes());
            assert!(d.bytes() * 2 < 48 * before.vertex_count(), "less than half the mesh: {}", d.bytes());
            before = after;
        }
    }
}
