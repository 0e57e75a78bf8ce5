//! Measures of a mesh: area, enclosed volume, edge lengths, self-intersections,
//! and a fingerprint that tells meshes equal bit for bit.

use crate::Mesh;
use glam::DVec3;
use rayon::prelude::*;
use robust::{orient3d, Coord3D};
use rstar::{RTree, RTreeObject, AABB};

/// Total area of the faces.
#[must_use]
pub fn area(mesh: &Mesh) -> f64 {
    (0..mesh.faces().len())
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            0.5 * (b - a).cross(c - a).length()
        })
        .sum()
}

/// Signed enclosed volume (divergence theorem): positive for a closed mesh whose
/// faces turn counter-clockwise seen from outside.
#[must_use]
pub fn volume(mesh: &Mesh) -> f64 {
    // Relative to the centroid of the box, which keeps the sum well conditioned.
    let o = mesh.bounding_box().map_or(DVec3::ZERO, |b| b.center());
    (0..mesh.faces().len())
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            (a - o).dot((b - o).cross(c - o)) / 6.0
        })
        .sum()
}

/// Minimum, mean and maximum length of the undirected edges; `None` without edges.
#[must_use]
pub fn edge_lengths(mesh: &Mesh) -> Option<(f64, f64, f64)> {
    let lengths = edge_length_list(mesh);
    if lengths.is_empty() {
        return None;
    }
    let min = lengths.iter().copied().fold(f64::INFINITY, f64::min);
    let max = lengths.iter().copied().fold(0.0, f64::max);
    Some((min, lengths.iter().sum::<f64>() / lengths.len() as f64, max))
}

/// The length of every undirected edge, each once.
#[must_use]
pub fn edge_length_list(mesh: &Mesh) -> Vec<f64> {
    let mut edges: Vec<(u32, u32)> = mesh
        .faces()
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    edges.par_sort_unstable();
    edges.dedup();
    let p = mesh.positions();
    edges.par_iter().map(|&(a, b)| (p[a as usize] - p[b as usize]).length()).collect()
}

/// A 64-bit FNV-1a hash of the vertex positions' bits (x y z per vertex,
/// little-endian) and the triangles' indices: meshes with different
/// fingerprints differ; equal fingerprints mean the same mesh bit for bit,
/// but for a collision (one in 2⁶⁴). The browser modeler's test compares the
/// page's mesh with the native replay by it.
#[must_use]
pub fn fingerprint(mesh: &Mesh) -> u64 {
    let mut h = Fnv1a::default();
    for p in mesh.positions() {
        for c in p.to_array() {
            h.eat(&c.to_bits().to_le_bytes());
        }
    }
    for f in mesh.faces() {
        for i in f {
            h.eat(&i.to_le_bytes());
        }
    }
    h.finish()
}

/// The 64-bit FNV-1a hash, the same on every machine: [`fingerprint`]'s,
/// and the modeler's checkpoints'. Written by hand: eight lines, and a
/// crate's hash may change between its versions.
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    /// Adds bytes.
    pub fn eat(&mut self, bytes: &[u8]) {
        const PRIME: u64 = 0x0000_0100_0000_01b3;
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(PRIME);
        }
    }

    /// The hash of the bytes so far.
    #[must_use]
    pub fn finish(self) -> u64 {
        self.0
    }
}

struct Tri {
    id: u32,
    lo: [f64; 3],
    hi: [f64; 3],
}

impl RTreeObject for Tri {
    type Envelope = AABB<[f64; 3]>;
    fn envelope(&self) -> Self::Envelope {
        AABB::from_corners(self.lo, self.hi)
    }
}

/// Number of pairs of faces that meet where they should not: faces sharing
/// no vertex that intersect (touching counts), faces sharing one vertex that
/// meet anywhere else ([`triangles_meet_beyond_vertex`]), and faces sharing
/// an edge folded flat onto each other ([`triangles_fold_onto_edge`]).
///
/// Candidate pairs come from an R-tree of the faces' boxes; each pair is decided
/// with exact orientation predicates (Shewchuk's, from the `robust` crate), so the
/// count does not depend on rounding.
#[must_use]
pub fn self_intersections(mesh: &Mesh) -> usize {
    let tris: Vec<Tri> = (0..mesh.faces().len())
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            Tri { id: f as u32, lo: a.min(b).min(c).to_array(), hi: a.max(b).max(c).to_array() }
        })
        .collect();
    let envelopes: Vec<AABB<[f64; 3]>> = tris.iter().map(RTreeObject::envelope).collect();
    let tree = RTree::bulk_load(tris);
    envelopes
        .par_iter()
        .enumerate()
        .map(|(f, env)| {
            let fa = mesh.faces()[f];
            let ta = mesh.triangle(f);
            tree.locate_in_envelope_intersecting(env)
                .filter(|g| (g.id as usize) > f)
                .filter(|g| faces_meet(fa, ta, mesh.faces()[g.id as usize], mesh.triangle(g.id as usize)))
                .count()
        })
        .sum()
}

/// Whether faces `fa` and `fb` (vertex indices) with corners `ta` and `tb`
/// meet where they should not, by the vertices they share.
#[must_use]
pub fn faces_meet(fa: [u32; 3], ta: [DVec3; 3], fb: [u32; 3], tb: [DVec3; 3]) -> bool {
    // Per corner of fa, its corner in fb.
    let at = fa.map(|v| fb.iter().position(|&w| w == v));
    match at.iter().filter(|x| x.is_some()).count() {
        0 => triangles_intersect(ta, tb),
        1 => (0..3).any(|i| {
            at[i].is_some_and(|j| {
                triangles_meet_beyond_vertex(
                    [ta[i], ta[(i + 1) % 3], ta[(i + 2) % 3]],
                    [tb[j], tb[(j + 1) % 3], tb[(j + 2) % 3]],
                )
            })
        }),
        2 => {
            // The shared edge and the corner each face has off it.
            let Some(i) = at.iter().position(Option::is_none) else { return false };
            let Some(m) = (0..3).find(|&m| !fa.contains(&fb[m])) else { return false };
            triangles_fold_onto_edge(ta[(i + 1) % 3], ta[(i + 2) % 3], ta[i], tb[m])
        }
        _ => false,
    }
}

/// Whether two closed triangles (v, a, b) and (v, c, d), which share the
/// vertex v, have any other point in common, decided exactly.
///
/// Near v each triangle is its wedge at v, and two convex sets that both hold
/// v share a point q ≠ v only if they share the segment vq, so they meet
/// beyond v exactly when the wedges share a direction. When the triangles are
/// not coplanar, the wedges meet only on the line where the planes cross, and
/// then the shorter of the two segments there ends on the other triangle: on
/// ab in t's case or cd in u's. Coplanar, each wedge is tested for a boundary
/// ray of the other (two convex wedges that overlap hold one).
#[must_use]
pub fn triangles_meet_beyond_vertex(t: [DVec3; 3], u: [DVec3; 3]) -> bool {
    let [v, a, b] = t;
    let [_, c, d] = u;
    let (sc, sd) = (orient(v, a, b, c), orient(v, a, b, d));
    if sc != 0 || sd != 0 {
        // Strictly on one side of the other's plane but at v: nothing else in common.
        if sc * sd > 0 {
            return false;
        }
        let (sa, sb) = (orient(v, c, d, a), orient(v, c, d, b));
        if sa * sb > 0 {
            return false;
        }
        return segment_hits_triangle(a, b, u) || segment_hits_triangle(c, d, t);
    }
    let proj = projector(t);
    let [pv, pa, pb, pc, pd] = [v, a, b, c, d].map(proj);
    let in_wedge = |p: [f64; 2], q: [f64; 2], x: [f64; 2]| {
        let s = o2(pv, p, q);
        s != 0 && o2(pv, p, x) * s >= 0 && o2(pv, x, q) * s >= 0
    };
    in_wedge(pa, pb, pc) || in_wedge(pa, pb, pd) || in_wedge(pc, pd, pa) || in_wedge(pc, pd, pb)
}

/// Whether triangles (v, w, a) and (w, v, c), which share the edge vw, are
/// folded flat onto each other: c in a's plane, on a's side of the edge.
#[must_use]
pub fn triangles_fold_onto_edge(v: DVec3, w: DVec3, a: DVec3, c: DVec3) -> bool {
    if orient(v, w, a, c) != 0 {
        return false;
    }
    let [pv, pw, pa, pc] = [v, w, a, c].map(projector([v, w, a]));
    let (sa, sc) = (o2(pv, pw, pa), o2(pv, pw, pc));
    sa != 0 && sa == sc
}

/// The projection on the coordinate plane that the normal of triangle `t` is
/// most across: it keeps the orientation of any three points of t's plane
/// (up to one sign for all), exactly, since it only drops a coordinate.
fn projector(t: [DVec3; 3]) -> fn(DVec3) -> [f64; 2] {
    let n = (t[1] - t[0]).cross(t[2] - t[0]).abs();
    if n.x >= n.y && n.x >= n.z {
        |p| [p.y, p.z]
    } else if n.y >= n.z {
        |p| [p.z, p.x]
    } else {
        |p| [p.x, p.y]
    }
}

/// The sign of the exact orientation of the 2D points (p, q, r).
fn o2(p: [f64; 2], q: [f64; 2], r: [f64; 2]) -> i8 {
    let v = robust::orient2d(
        robust::Coord { x: p[0], y: p[1] },
        robust::Coord { x: q[0], y: q[1] },
        robust::Coord { x: r[0], y: r[1] },
    );
    v.partial_cmp(&0.0).map_or(0, |o| o as i8)
}

fn c3(p: DVec3) -> Coord3D<f64> {
    Coord3D { x: p.x, y: p.y, z: p.z }
}

/// The sign of the exact orientation of (a, b, c, d).
fn orient(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> i8 {
    let o = orient3d(c3(a), c3(b), c3(c), c3(d));
    if o > 0.0 {
        1
    } else if o < 0.0 {
        -1
    } else {
        0
    }
}

/// Whether two closed triangles share a point, decided exactly.
#[must_use]
pub fn triangles_intersect(t: [DVec3; 3], u: [DVec3; 3]) -> bool {
    let su = u.map(|p| orient(t[0], t[1], t[2], p));
    if su.iter().all(|&s| s > 0) || su.iter().all(|&s| s < 0) {
        return false;
    }
    let st = t.map(|p| orient(u[0], u[1], u[2], p));
    if st.iter().all(|&s| s > 0) || st.iter().all(|&s| s < 0) {
        return false;
    }
    if su.iter().all(|&s| s == 0) {
        return coplanar_intersect(t, u);
    }
    // Not coplanar: they meet iff an edge of one crosses the other (closed).
    (0..3).any(|k| segment_hits_triangle(u[k], u[(k + 1) % 3], t))
        || (0..3).any(|k| segment_hits_triangle(t[k], t[(k + 1) % 3], u))
}

/// Whether the closed segment pq meets the closed triangle t, when p, q and t are
/// not all coplanar.
fn segment_hits_triangle(p: DVec3, q: DVec3, t: [DVec3; 3]) -> bool {
    let sp = orient(t[0], t[1], t[2], p);
    let sq = orient(t[0], t[1], t[2], q);
    if sp == sq && sp != 0 {
        return false;
    }
    if sp == 0 && sq == 0 {
        return false; // handled by the coplanar test of the other pairing
    }
    let s = [orient(p, q, t[0], t[1]), orient(p, q, t[1], t[2]), orient(p, q, t[2], t[0])];
    !(s.iter().any(|&x| x > 0) && s.iter().any(|&x| x < 0))
}

/// Whether two coplanar triangles overlap, by projecting on the dominant plane.
fn coplanar_intersect(t: [DVec3; 3], u: [DVec3; 3]) -> bool {
    let proj = projector(t);
    let a = t.map(proj);
    let b = u.map(proj);
    let seg = |p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2]| {
        let (d1, d2, d3, d4) = (o2(p, q, r), o2(p, q, s), o2(r, s, p), o2(r, s, q));
        if d1 * d2 < 0 && d3 * d4 < 0 {
            return true;
        }
        let on = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
            c[0] >= a[0].min(b[0]) && c[0] <= a[0].max(b[0]) && c[1] >= a[1].min(b[1]) && c[1] <= a[1].max(b[1])
        };
        (d1 == 0 && on(p, q, r)) || (d2 == 0 && on(p, q, s)) || (d3 == 0 && on(r, s, p)) || (d4 == 0 && on(r, s, q))
    };
    let inside = |tri: [[f64; 2]; 3], p: [f64; 2]| {
        let s = [o2(tri[0], tri[1], p), o2(tri[1], tri[2], p), o2(tri[2], tri[0], p)];
        !(s.iter().any(|&x| x > 0) && s.iter().any(|&x| x < 0))
    };
    (0..3).any(|i| (0..3).any(|j| seg(a[i], a[(i + 1) % 3], b[j], b[(j + 1) % 3])))
        || inside(a, b[0])
        || inside(b, a[0])
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_fingerprint_is_fnv_1a_and_sees_one_bit() {
        use crate::Mesh;
        // FNV-1a 64 of no bytes is its offset basis; of the eight zero bytes of
        // 0.0, the basis multiplied by the prime eight times (xor with 0 is a no-op).
        let empty = Mesh::new(Vec::new(), Vec::new()).unwrap();
        assert_eq!(super::fingerprint(&empty), 0xcbf2_9ce4_8422_2325);
        let zero = Mesh::new(vec![glam::DVec3::ZERO], Vec::new()).unwrap();
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for _ in 0..24 {
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        assert_eq!(super::fingerprint(&zero), h);
        let next = Mesh::new(vec![glam::DVec3::new(f64::from_bits(1), 0.0, 0.0)], Vec::new()).unwrap();
        assert_ne!(super::fingerprint(&next), h);
    }

    use super::*;
    use crate::primitives;

    #[test]
    fn triangle_tests_cover_the_cases() {
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        // Piercing.
        assert!(triangles_intersect(
            t,
            [DVec3::new(0.2, 0.2, -1.0), DVec3::new(0.2, 0.2, 1.0), DVec3::new(0.3, 0.9, 1.0)]
        ));
        // Above.
        assert!(!triangles_intersect(
            t,
            [DVec3::new(0.2, 0.2, 0.1), DVec3::new(0.2, 0.6, 1.0), DVec3::new(0.3, 0.9, 1.0)]
        ));
        // Coplanar overlap and coplanar apart.
        assert!(triangles_intersect(
            t,
            [DVec3::new(0.2, 0.2, 0.0), DVec3::new(2.0, 0.2, 0.0), DVec3::new(0.2, 2.0, 0.0)]
        ));
        assert!(!triangles_intersect(
            t,
            [DVec3::new(2.0, 2.0, 0.0), DVec3::new(3.0, 2.0, 0.0), DVec3::new(2.0, 3.0, 0.0)]
        ));
        // Touching at a point.
        assert!(triangles_intersect(
            t,
            [DVec3::new(0.5, 0.5, 0.0), DVec3::new(1.0, 1.0, 1.0), DVec3::new(1.0, 0.5, 1.0)]
        ));
    }

    #[test]
    fn faces_around_one_vertex_meet_only_where_their_wedges_do() {
        let v = DVec3::ZERO;
        let t = [v, DVec3::X, DVec3::Y];
        let p = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        let meet = |c: DVec3, d: DVec3| triangles_meet_beyond_vertex(t, [v, c, d]);
        // Non-coplanar: apart, through t's interior, and the planes' line in both wedges (same way / opposite).
        assert!(!meet(p(-1.0, 0.0, 1.0), p(0.0, -1.0, 1.0)));
        assert!(meet(p(0.3, 0.3, -1.0), p(0.3, 0.3, 1.0)));
        assert!(meet(p(1.0, 1.0, 1.0), p(1.0, 1.0, -1.0)));
        assert!(!meet(p(-1.0, -1.0, 1.0), p(-1.0, -1.0, -1.0)));
        // Coplanar: overlapping wedges, wedges that only touch at v, and wedges sharing a ray.
        assert!(meet(p(1.0, 1.0, 0.0), p(2.0, 0.5, 0.0)));
        assert!(!meet(p(-1.0, 0.0, 0.0), p(0.0, -1.0, 0.0)));
        assert!(meet(p(2.0, 0.0, 0.0), p(1.0, -1.0, 0.0)));
        // An edge of one lying on the other (a fold along half an edge).
        assert!(meet(p(0.5, 0.0, 0.0), p(0.0, 0.0, 1.0)));
        assert!(!meet(p(-0.5, 0.0, 0.0), p(0.0, 0.0, 1.0)));
    }

    #[test]
    fn faces_across_an_edge_fold_only_when_flat_on_one_side() {
        let (v, w, a) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        assert!(triangles_fold_onto_edge(v, w, a, DVec3::new(0.5, 0.5, 0.0)));
        assert!(!triangles_fold_onto_edge(v, w, a, DVec3::new(0.5, -0.5, 0.0)));
        assert!(!triangles_fold_onto_edge(v, w, a, DVec3::new(0.5, 0.5, 1e-300)));
        // Through the faces' indices: the same pairs, any rotation of either face.
        let (fa, ta) = ([0, 1, 2], [v, w, a]);
        let folded = [DVec3::new(0.5, 0.5, 0.0), v, w];
        assert!(faces_meet(fa, ta, [3, 0, 1], folded));
        assert!(faces_meet([2, 0, 1], [a, v, w], [1, 3, 0], [w, folded[0], v]));
        assert!(!faces_meet(fa, ta, [3, 0, 1], [DVec3::new(0.5, -0.5, 0.0), v, w]));
        assert!(faces_meet(fa, ta, [0, 4, 5], [v, DVec3::new(0.3, 0.3, -1.0), DVec3::new(0.3, 0.3, 1.0)]));
        assert!(!faces_meet(fa, ta, [0, 4, 5], [v, DVec3::new(-1.0, 0.0, 1.0), DVec3::new(0.0, -1.0, 1.0)]));
    }

    #[test]
    fn a_tetrahedron_flattened_onto_its_base_counts_its_three_folds() {
        // Every pair of a tetrahedron's faces shares an edge, so a count of pairs sharing no vertex
        // sees nothing whatever the apex does. Flattened onto the base's interior, the three side
        // faces lie folded on the base; two side faces still lie on either side of their edge.
        let base = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let faces = vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]];
        let tetra = |apex: DVec3| Mesh::new([&base[..], &[apex]].concat(), faces.clone()).unwrap();
        assert_eq!(self_intersections(&tetra(DVec3::new(0.25, 0.25, 1.0))), 0);
        assert_eq!(self_intersections(&tetra(DVec3::new(0.25, 0.25, -1.0))), 0, "inverted, not folded");
        assert_eq!(self_intersections(&tetra(DVec3::new(0.25, 0.25, 0.0))), 3);
    }

    #[test]
    fn clean_primitives_have_none_and_a_crossing_has_some() {
        assert_eq!(self_intersections(&primitives::icosphere(1.0, 3)), 0);
        assert_eq!(self_intersections(&primitives::u_shape(8)), 0);
        let a = primitives::icosphere(1.0, 2);
        let b = primitives::icosphere(1.0, 2);
        let (pa, _, fa) = a.into_parts();
        let (pb, _, fb) = b.into_parts();
        let pb: Vec<DVec3> = pb.into_iter().map(|p| p + DVec3::X).collect();
        let off = pa.len() as u32;
        let positions = [pa, pb].concat();
        let faces = fa.into_iter().chain(fb.into_iter().map(|f| f.map(|i| i + off))).collect();
        let both = Mesh::new(positions, faces).unwrap();
        assert!(self_intersections(&both) > 0);
    }
}
