//! The corner table and its operations. Faces are three vertex slots; for
//! corner 3f + k (the edge from faces[f][k] to faces[f][k+1]) `twin` holds
//! the corner of the same edge in the neighbouring face. The mesh must be
//! closed and manifold, one fan of faces around each vertex. Each operation
//! (split, collapse, flip) keeps the twins, the vertex grid, the face index
//! and the journal up to date for the faces it changed; deciding whether
//! it may be made is the passes' work.

use super::*;

/// For every corner 3f + k of `faces` (the edge from faces[f][k] to
/// faces[f][k+1]), the corner of the reverse edge; `None` when a directed
/// edge is in two faces or has no reverse (a boundary, or faces not
/// consistently oriented). The corners are sorted by the vertex they leave
/// (a counting sort), and each edge's reverse is looked for among those
/// leaving its end: no hashing, which made this most of the cost of
/// [`AdaptiveMesh::new`] on large meshes.
pub(super) fn twins(faces: &[[u32; 3]], vertices: usize) -> Option<Vec<u32>> {
    let end = |c: u32| faces[(c / 3) as usize][(c % 3 + 1) as usize % 3];
    let mut start = vec![0u32; vertices + 1];
    for t in faces {
        for &v in t {
            start[v as usize + 1] += 1;
        }
    }
    for v in 0..vertices {
        start[v + 1] += start[v];
    }
    let mut leaving = vec![0u32; 3 * faces.len()];
    let mut fill = start.clone();
    for (f, t) in faces.iter().enumerate() {
        for (k, &v) in t.iter().enumerate() {
            leaving[fill[v as usize] as usize] = (3 * f + k) as u32;
            fill[v as usize] += 1;
        }
    }
    let from = |v: u32| &leaving[start[v as usize] as usize..start[v as usize + 1] as usize];
    for v in 0..vertices as u32 {
        let out = from(v);
        for (i, &c) in out.iter().enumerate() {
            if out[i + 1..].iter().any(|&d| end(d) == end(c)) {
                return None;
            }
        }
    }
    let mut twin = vec![NONE; 3 * faces.len()];
    for (f, t) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            twin[3 * f + k] = *from(b).iter().find(|&&d| end(d) == a)?;
        }
    }
    Some(twin)
}

/// Whether the faces around every vertex form one fan: walking from a face
/// across the edge before the vertex's corner (to its twin) comes back after
/// visiting every face at the vertex.
pub(super) fn single_fans(faces: &[[u32; 3]], twin: &[u32], vertices: usize) -> bool {
    let mut corners = vec![0u32; vertices];
    let mut first = vec![NONE; vertices];
    for (f, t) in faces.iter().enumerate() {
        for (k, &v) in t.iter().enumerate() {
            corners[v as usize] += 1;
            if first[v as usize] == NONE {
                first[v as usize] = (3 * f + k) as u32;
            }
        }
    }
    (0..vertices).all(|v| {
        let start = first[v];
        if start == NONE {
            return true;
        }
        let mut c = start;
        let mut seen = 0u32;
        loop {
            seen += 1;
            if seen > corners[v] {
                return false;
            }
            // The edge into v in this face is the corner before c; its twin runs out of v in the next face.
            let (f, k) = (c / 3, c % 3);
            let into = 3 * f + (k + 2) % 3;
            c = twin[into as usize];
            if c == start {
                break;
            }
        }
        seen == corners[v]
    })
}

impl AdaptiveMesh {
    /// Brings the face's entry in the index up to date (out of it if it
    /// is no longer alive).
    pub(super) fn reindex(&mut self, face: u32) {
        self.journal.face(face);
        let f = face as usize;
        let corners = self.face_alive[f].then(|| self.faces[f].map(|v| self.pos[v as usize]));
        self.boxes.update(face, corners);
    }

    /// Brings the entries of the faces around `v` up to date.
    pub(super) fn reindex_around(&mut self, v: u32) {
        let f0 = self.vertex_face[v as usize];
        if f0 == NONE {
            return;
        }
        let mut around = [0u32; 16];
        let mut more = Vec::new();
        let mut n = 0;
        self.for_each_outgoing(v, |e| {
            if n < around.len() {
                around[n] = e / 3;
                n += 1;
            } else {
                more.push(e / 3);
            }
        });
        for &face in around[..n].iter().chain(&more) {
            self.reindex(face);
        }
    }

    #[inline]
    pub(super) fn edge(&self, c: u32) -> (u32, u32) {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        (self.faces[f][k], self.faces[f][(k + 1) % 3])
    }

    /// Calls `visit` with every corner whose edge leaves `v` (one per neighbour).
    pub(super) fn for_each_outgoing(&self, v: u32, mut visit: impl FnMut(u32)) {
        let f0 = self.vertex_face[v as usize];
        if f0 == NONE {
            return;
        }
        let Some(k0) = self.faces[f0 as usize].iter().position(|&x| x == v) else {
            return;
        };
        let start = 3 * f0 + k0 as u32;
        let mut c = start;
        for _ in 0..10_000 {
            visit(c);
            // The previous corner of the face ends at v; its twin leaves v.
            let prev = 3 * (c / 3) + (c % 3 + 2) % 3;
            c = self.twin[prev as usize];
            if c == start || c == NONE {
                return;
            }
        }
    }

    /// The neighbours of `v`.
    pub(super) fn ring(&self, v: u32) -> Vec<u32> {
        let mut r = Vec::with_capacity(8);
        self.for_each_outgoing(v, |c| r.push(self.edge(c).1));
        r
    }

    /// The corners of the edges around the live vertices `vs`, each edge once.
    pub(super) fn edges_around(&mut self, vs: &[u32]) -> Vec<u32> {
        // An edge between two of `vs` is listed from the one that comes
        // first: each live vertex's first position, in a flag array by slot
        // (no hashing: this runs several times a step over every vertex it
        // moved), cleared again before returning.
        let mut first = std::mem::take(&mut self.first_at);
        if first.len() < self.pos.len() {
            first.resize(self.pos.len(), NONE);
        }
        for (i, &v) in vs.iter().enumerate() {
            if self.vertex_alive[v as usize] && first[v as usize] == NONE {
                first[v as usize] = i as u32;
            }
        }
        let mut out = Vec::new();
        for (i, &v) in vs.iter().enumerate() {
            let i = i as u32;
            if first[v as usize] != i {
                continue;
            }
            self.for_each_outgoing(v, |c| {
                let j = first[self.edge(c).1 as usize];
                if j == NONE || j >= i {
                    out.push(c);
                }
            });
        }
        for &v in vs {
            first[v as usize] = NONE;
        }
        self.first_at = first;
        out
    }

    /// The neighbours that the ends of the edge of corner `c` share besides
    /// the two vertices opposite it (none where the link condition holds;
    /// none on a border edge).
    pub(super) fn third_neighbours(&self, c: u32) -> Vec<u32> {
        let (a, b) = self.edge(c);
        let Some([_, _, x, y]) = self.quad(c) else { return Vec::new() };
        let rb = self.ring(b);
        self.ring(a).into_iter().filter(|w| *w != x && *w != y && rb.contains(w)).collect()
    }

    /// The quad around the edge of corner `c`: its ends a, b, the vertex x
    /// opposite in c's face and y opposite in the twin's.
    pub(super) fn quad(&self, c: u32) -> Option<[u32; 4]> {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        if g == NONE {
            return None;
        }
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        Some([self.faces[f][k], self.faces[f][(k + 1) % 3], self.faces[f][(k + 2) % 3], self.faces[f2][(k2 + 2) % 3]])
    }

    pub(super) fn push_vertex(&mut self, pre: DVec3, pre_n: DVec3, post: DVec3, post_n: DVec3) -> u32 {
        let v = self.pos.len() as u32;
        self.pos.push(post);
        self.nrm.push(post_n);
        self.prev_pos.push(pre);
        self.prev_nrm.push(pre_n);
        self.vertex_alive.push(true);
        self.vertex_face.push(NONE);
        self.grid.insert(v, post);
        self.journal.vertex(v);
        self.live_vertices += 1;
        // The map is undefined there: the surface is only moved from now on.
        self.undefined |= !post.is_finite();
        v
    }

    /// Splits the edge of corner `c` at the new vertex `m`.
    pub(super) fn split(&mut self, c: u32, m: u32) {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        let [v0, v1, v2] = [self.faces[f][k], self.faces[f][(k + 1) % 3], self.faces[f][(k + 2) % 3]];
        let w = self.faces[f2][(k2 + 2) % 3];
        let out_v1v2 = self.twin[3 * f + (k + 1) % 3];
        let out_v2v0 = self.twin[3 * f + (k + 2) % 3];
        let out_v0w = self.twin[3 * f2 + (k2 + 1) % 3];
        let out_wv1 = self.twin[3 * f2 + (k2 + 2) % 3];
        let n1 = self.faces.len();
        let n2 = n1 + 1;
        // f = (v0, m, v2), n1 = (m, v1, v2), f2 = (v1, m, w), n2 = (m, v0, w).
        self.faces[f] = [v0, m, v2];
        self.faces[f2] = [v1, m, w];
        self.faces.push([m, v1, v2]);
        self.faces.push([m, v0, w]);
        self.live_faces += 2;
        self.made += 2;
        self.face_alive.extend([true, true]);
        self.twin.extend([NONE; 6]);
        let c3 = |face: usize, slot: usize| (3 * face + slot) as u32;
        let mut link = |a: u32, b: u32| {
            self.twin[a as usize] = b;
            self.twin[b as usize] = a;
        };
        link(c3(f, 0), c3(n2, 0));
        link(c3(f, 1), c3(n1, 2));
        link(c3(f, 2), out_v2v0);
        link(c3(n1, 0), c3(f2, 0));
        link(c3(n1, 1), out_v1v2);
        link(c3(f2, 1), c3(n2, 2));
        link(c3(f2, 2), out_wv1);
        link(c3(n2, 1), out_v0w);
        for (v, face) in [(v0, f), (v1, n1), (v2, f), (w, f2), (m, f)] {
            self.vertex_face[v as usize] = face as u32;
        }
        for face in [f, f2, n1, n2] {
            self.reindex(face as u32);
        }
    }

    /// Collapses the edge of corner `c`: its first vertex survives at the new state.
    pub(super) fn collapse(&mut self, c: u32, pre: DVec3, pre_n: DVec3, post: DVec3, post_n: DVec3) {
        let (a, b) = self.edge(c);
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        // Around b, every face will refer to a instead.
        let mut b_faces = Vec::new();
        self.for_each_outgoing(b, |e| b_faces.push(e / 3));
        // Stitch the outer edges of the two removed faces.
        let o1 = self.twin[3 * f + (k + 1) % 3];
        let o2 = self.twin[3 * f + (k + 2) % 3];
        let o3 = self.twin[3 * f2 + (k2 + 1) % 3];
        let o4 = self.twin[3 * f2 + (k2 + 2) % 3];
        self.twin[o1 as usize] = o2;
        self.twin[o2 as usize] = o1;
        self.twin[o3 as usize] = o4;
        self.twin[o4 as usize] = o3;
        let opp1 = self.faces[f][(k + 2) % 3];
        let opp2 = self.faces[f2][(k2 + 2) % 3];
        self.face_alive[f] = false;
        self.face_alive[f2] = false;
        self.live_faces -= 2;
        for face in b_faces {
            if self.face_alive[face as usize] {
                for x in &mut self.faces[face as usize] {
                    if *x == b {
                        *x = a;
                    }
                }
            }
        }
        self.vertex_face[a as usize] = o1 / 3;
        self.vertex_face[opp1 as usize] = o1 / 3;
        self.vertex_face[opp2 as usize] = o3 / 3;
        self.vertex_alive[b as usize] = false;
        self.vertex_face[b as usize] = NONE;
        self.grid.remove(b, self.pos[b as usize]);
        self.grid.moved(a, self.pos[a as usize], post);
        let ai = a as usize;
        self.pos[ai] = post;
        self.nrm[ai] = post_n;
        self.journal.vertex(a);
        self.live_vertices -= 1;
        self.prev_pos[ai] = pre;
        self.prev_nrm[ai] = pre_n;
        self.undefined |= !post.is_finite();
        self.dirty.push(a);
        self.reindex(f as u32);
        self.reindex(f2 as u32);
        self.reindex_around(a);
    }

    /// Flips the edge of corner `c`: faces (a, b, x) and (b, a, y) become
    /// (a, y, x) and (y, b, x).
    pub(super) fn flip(&mut self, c: u32) {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        let (a, b, x) = (self.faces[f][k], self.faces[f][(k + 1) % 3], self.faces[f][(k + 2) % 3]);
        let y = self.faces[f2][(k2 + 2) % 3];
        let out_bx = self.twin[3 * f + (k + 1) % 3];
        let out_xa = self.twin[3 * f + (k + 2) % 3];
        let out_ay = self.twin[3 * f2 + (k2 + 1) % 3];
        let out_yb = self.twin[3 * f2 + (k2 + 2) % 3];
        self.faces[f] = [a, y, x];
        self.faces[f2] = [y, b, x];
        let c3 = |face: usize, slot: usize| (3 * face + slot) as u32;
        let mut link = |p: u32, q: u32| {
            self.twin[p as usize] = q;
            self.twin[q as usize] = p;
        };
        link(c3(f, 0), out_ay);
        link(c3(f, 1), c3(f2, 2));
        link(c3(f, 2), out_xa);
        link(c3(f2, 0), out_yb);
        link(c3(f2, 1), out_bx);
        for (v, face) in [(a, f), (b, f2), (x, f), (y, f)] {
            self.vertex_face[v as usize] = face as u32;
        }
        self.reindex(f as u32);
        self.reindex(f2 as u32);
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::super::*;

    /// Only closed, manifold, consistently oriented meshes are taken; the
    /// half-edge checks agree with the mesh's topology.
    #[test]
    fn open_bowtie_and_misoriented_meshes_are_refused() {
        let params = AdaptiveParams::new(0.5);
        let (p, f) = tetrahedron(0.0, 0);
        let tet = Mesh::new(p.clone(), f.clone()).unwrap();
        assert!(AdaptiveMesh::new(&tet, params).is_ok());
        let open = Mesh::new(p.clone(), f[..3].to_vec()).unwrap();
        assert!(
            matches!(AdaptiveMesh::new(&open, params), Err(AdaptiveError::NotClosed(m)) if m.contains("closed: false"))
        );
        let mut flipped = f.clone();
        flipped[3] = [1, 3, 2];
        let flipped = Mesh::new(p.clone(), flipped).unwrap();
        assert!(AdaptiveMesh::new(&flipped, params).is_err());
        // Two tetrahedra sharing one vertex: closed, every edge in two faces, but the vertex has two fans.
        // The second is the first's point reflection through vertex 0 (at the origin), faces reversed.
        let mut all = p.clone();
        all.extend(p[1..].iter().map(|v| -*v));
        let mut faces = f.clone();
        faces.extend(f.iter().map(|t| {
            let m = t.map(|v| if v == 0 { 0 } else { v + 3 });
            [m[0], m[2], m[1]]
        }));
        let bowtie = Mesh::new(all, faces).unwrap();
        assert!(bowtie.topology().is_closed() && !bowtie.topology().is_manifold(&bowtie));
        assert!(
            matches!(AdaptiveMesh::new(&bowtie, params), Err(AdaptiveError::NotClosed(m)) if m.contains("manifold: false"))
        );
    }

    /// The corners' twins, found by sorting, are those a map of the directed
    /// edges gives; a repeated or unmatched edge is refused.
    #[test]
    fn twins_are_the_reverse_edges() {
        let m = crate::primitives::icosphere(1.0, 3);
        let faces = m.faces();
        let twin = twins(faces, m.vertex_count()).unwrap();
        let mut of: FxHashMap<(u32, u32), u32> = FxHashMap::default();
        for (f, t) in faces.iter().enumerate() {
            for k in 0..3 {
                of.insert((t[k], t[(k + 1) % 3]), (3 * f + k) as u32);
            }
        }
        for (f, t) in faces.iter().enumerate() {
            for k in 0..3 {
                assert_eq!(twin[3 * f + k], of[&(t[(k + 1) % 3], t[k])]);
            }
        }
        let mut open = faces.to_vec();
        open.pop();
        assert!(twins(&open, m.vertex_count()).is_none(), "a hole");
        let mut twice = faces.to_vec();
        twice.push(faces[0]);
        assert!(twins(&twice, m.vertex_count()).is_none(), "a face twice");
    }
}
