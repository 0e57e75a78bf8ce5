//! The Delaunay tetrahedralisation of points inside a box whose 8 corners are
//! among them (Bowyer–Watson, with Shewchuk's exact predicates from the
//! `robust` crate). DFFD (survey §2.5.3) reads its natural-neighbour
//! coordinates from it. Written here because Rust's maintained Delaunay crates
//! are planar (spade, delaunator).
//!
//! The box's corners are triangulated first (six tetrahedra around one
//! diagonal: the corners are cospherical, so any triangulation is Delaunay);
//! every other point lies strictly inside the box and is inserted by removing
//! the tetrahedra whose circumsphere holds it *strictly* (its cavity) and
//! joining it to the cavity's boundary. The strict cavity is star-shaped from
//! the point with no boundary face in the point's plane (were the point in the
//! plane of a boundary face, inside its circle, it would be strictly inside
//! the sphere across the face too), so no flat tetrahedron is made, even on
//! grids and spheres of cospherical points, where the Delaunay
//! tetrahedralisation is not unique and one of them is built.

use glam::DVec3;
use robust::{insphere, orient3d, Coord3D};
use rustc_hash::FxHashMap;

/// No tetrahedron: across a face of the box.
pub(crate) const NONE: u32 = u32::MAX;

/// A Delaunay tetrahedralisation.
#[derive(Clone, Debug)]
pub(crate) struct Tetrahedra {
    /// Vertex indices, each positively oriented (`orient3d(a, b, c, d) > 0`,
    /// Shewchuk's sign: d below the plane of a, b, c seen counter-clockwise).
    pub(crate) tets: Vec<[u32; 4]>,
    /// Per tetrahedron and vertex k, the tetrahedron across the face opposite k.
    pub(crate) adjacent: Vec<[u32; 4]>,
}

/// A point as the predicates take it.
pub(crate) fn coord(p: DVec3) -> Coord3D<f64> {
    Coord3D { x: p.x, y: p.y, z: p.z }
}

fn orient(p: &[DVec3], t: [u32; 4]) -> f64 {
    orient3d(coord(p[t[0] as usize]), coord(p[t[1] as usize]), coord(p[t[2] as usize]), coord(p[t[3] as usize]))
}

impl Tetrahedra {
    /// The tetrahedralisation of `points`, whose indices `corners..corners + 8`
    /// are the corners of a box holding every other point strictly inside.
    /// `None` where that does not hold, or where a point repeats another (or
    /// the walk that locates a point fails, which exact predicates rule out).
    pub(crate) fn in_box(points: &[DVec3], corners: usize) -> Option<Self> {
        let box_corners = points.get(corners..corners + 8)?;
        let (lo, hi) =
            box_corners.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(a, b), p| (a.min(*p), b.max(*p)));
        // Corner index by its bits (x, y, z above the middle), checking it is a box.
        let mid = 0.5 * (lo + hi);
        let mut by_bits = [NONE; 8];
        for (k, p) in box_corners.iter().enumerate() {
            let on = |v: f64, a: f64, b: f64| v == a || v == b;
            if !(on(p.x, lo.x, hi.x) && on(p.y, lo.y, hi.y) && on(p.z, lo.z, hi.z)) {
                return None;
            }
            let bits = usize::from(p.x > mid.x) | usize::from(p.y > mid.y) << 1 | usize::from(p.z > mid.z) << 2;
            by_bits[bits] = (corners + k) as u32;
        }
        if by_bits.contains(&NONE) || !(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z) {
            return None;
        }
        let mut tets = Vec::new();
        for (a, b) in [(1, 2), (1, 4), (2, 1), (2, 4), (4, 1), (4, 2)] {
            let mut t = [by_bits[0], by_bits[a], by_bits[a | b], by_bits[7]];
            if orient(points, t) < 0.0 {
                t.swap(0, 1);
            }
            tets.push(t);
        }
        let mut out = Self { adjacent: link(&tets), tets };
        let mut inserter = Inserter::default();
        let mut hint = 0;
        for (i, p) in points.iter().enumerate() {
            if (corners..corners + 8).contains(&i) {
                continue;
            }
            if !(p.cmpgt(lo).all() && p.cmplt(hi).all()) {
                return None;
            }
            hint = inserter.insert(&mut out, points, i as u32, hint)?;
        }
        out.drop_slots(&inserter.free);
        // Every tetrahedron positive: what the insertion guarantees, checked once.
        out.tets.iter().all(|&t| orient(points, t) > 0.0).then_some(out)
    }

    /// Removes the slots left free where a cavity had more tetrahedra than
    /// boundary faces (no live tetrahedron points to them).
    fn drop_slots(&mut self, free: &[u32]) {
        if free.is_empty() {
            return;
        }
        let mut index = vec![0_u32; self.tets.len()];
        for &t in free {
            index[t as usize] = NONE;
        }
        let mut next = 0;
        for i in &mut index {
            if *i != NONE {
                *i = next;
                next += 1;
            }
        }
        let keep = |t: usize| index[t] != NONE;
        self.tets = (0..self.tets.len()).filter(|&t| keep(t)).map(|t| self.tets[t]).collect();
        self.adjacent = (0..self.adjacent.len())
            .filter(|&t| keep(t))
            .map(|t| self.adjacent[t].map(|u| if u == NONE { NONE } else { index[u as usize] }))
            .collect();
    }

    /// The tetrahedron holding `p` (on its boundary or inside), by a walk from `start`.
    pub(crate) fn locate(&self, points: &[DVec3], p: DVec3, start: u32) -> Option<u32> {
        let mut t = start;
        let mut turn = 0_usize;
        for _ in 0..(4 * self.tets.len() + 64) {
            let tet = self.tets[t as usize];
            turn = turn.wrapping_add(1);
            let mut moved = false;
            for j in 0..4 {
                // Faces in a rotating order: a walk in a Delaunay tetrahedralisation cannot cycle.
                let k = (j + turn) % 4;
                let mut q = tet.map(|v| coord(points[v as usize]));
                q[k] = coord(p);
                if orient3d(q[0], q[1], q[2], q[3]) < 0.0 {
                    let next = self.adjacent[t as usize][k];
                    if next == NONE {
                        return None;
                    }
                    t = next;
                    moved = true;
                    break;
                }
            }
            if !moved {
                return Some(t);
            }
        }
        // A walk that does not end: look at every tetrahedron.
        (0..self.tets.len() as u32).find(|&t| {
            let tet = self.tets[t as usize];
            (0..4).all(|k| {
                let mut q = tet.map(|v| coord(points[v as usize]));
                q[k] = coord(p);
                orient3d(q[0], q[1], q[2], q[3]) >= 0.0
            })
        })
    }
}

/// The adjacency of tetrahedra given as vertex quadruples, matched by faces.
fn link(tets: &[[u32; 4]]) -> Vec<[u32; 4]> {
    let mut adjacent = vec![[NONE; 4]; tets.len()];
    let mut open: FxHashMap<[u32; 3], (u32, usize)> = FxHashMap::default();
    for (t, tet) in tets.iter().enumerate() {
        for k in 0..4 {
            let mut face = [tet[(k + 1) % 4], tet[(k + 2) % 4], tet[(k + 3) % 4]];
            face.sort_unstable();
            if let Some((u, j)) = open.remove(&face) {
                adjacent[t][k] = u;
                adjacent[u as usize][j] = t as u32;
            } else {
                open.insert(face, (t as u32, k));
            }
        }
    }
    adjacent
}

/// Work space of the insertions.
#[derive(Default)]
struct Inserter {
    /// Per tetrahedron: 2·generation if in the cavity, 2·generation + 1 if tested and not.
    mark: Vec<u32>,
    generation: u32,
    cavity: Vec<u32>,
    stack: Vec<u32>,
    /// Boundary faces: the new tetrahedron's vertices, the one outside and its slot pointing in.
    boundary: Vec<([u32; 4], usize, u32, usize)>,
    edges: FxHashMap<(u32, u32), (u32, usize)>,
    free: Vec<u32>,
}

impl Inserter {
    /// Inserts point `i`; returns a tetrahedron next to it (the next walk's start).
    fn insert(&mut self, d: &mut Tetrahedra, points: &[DVec3], i: u32, hint: u32) -> Option<u32> {
        let p = points[i as usize];
        let start = d.locate(points, p, hint)?;
        if d.tets[start as usize].iter().any(|&v| points[v as usize] == p) {
            return None;
        }
        self.mark.resize(d.tets.len(), 0);
        self.generation += 1;
        let (inside, outside) = (2 * self.generation, 2 * self.generation + 1);
        self.cavity.clear();
        self.boundary.clear();
        self.stack.clear();
        self.stack.push(start);
        self.mark[start as usize] = inside;
        while let Some(t) = self.stack.pop() {
            self.cavity.push(t);
            let tet = d.tets[t as usize];
            for k in 0..4 {
                let u = d.adjacent[t as usize][k];
                let in_cavity = u != NONE
                    && (self.mark[u as usize] == inside
                        || (self.mark[u as usize] != outside && {
                            let q = d.tets[u as usize].map(|v| coord(points[v as usize]));
                            let conflict = insphere(q[0], q[1], q[2], q[3], coord(p)) > 0.0;
                            self.mark[u as usize] = if conflict { inside } else { outside };
                            if conflict {
                                self.stack.push(u);
                            }
                            conflict
                        }));
                if !in_cavity {
                    let slot = if u == NONE { 0 } else { d.adjacent[u as usize].iter().position(|&x| x == t)? };
                    let mut new = tet;
                    new[k] = i;
                    self.boundary.push((new, k, u, slot));
                }
            }
        }
        self.free.extend_from_slice(&self.cavity);
        self.edges.clear();
        let mut last = start;
        for b in 0..self.boundary.len() {
            let (tet, k, u, slot) = self.boundary[b];
            let t = match self.free.pop() {
                Some(t) => {
                    d.tets[t as usize] = tet;
                    t
                }
                None => {
                    d.tets.push(tet);
                    d.adjacent.push([NONE; 4]);
                    (d.tets.len() - 1) as u32
                }
            };
            d.adjacent[t as usize] = [NONE; 4];
            d.adjacent[t as usize][k] = u;
            if u != NONE {
                d.adjacent[u as usize][slot] = t;
            }
            // The faces through the new point: keyed by the edge of the boundary face they hold.
            for j in (0..4).filter(|&j| j != k) {
                let others: Vec<u32> = (0..4).filter(|&m| m != j && m != k).map(|m| tet[m]).collect();
                let key = (others[0].min(others[1]), others[0].max(others[1]));
                if let Some((s, sj)) = self.edges.remove(&key) {
                    d.adjacent[t as usize][j] = s;
                    d.adjacent[s as usize][sj] = t;
                } else {
                    self.edges.insert(key, (t, j));
                }
            }
            last = t;
        }
        // Every new face through the point found its twin.
        self.edges.is_empty().then_some(last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::cloud;
    use crate::Aabb;

    fn check(points: &[DVec3], d: &Tetrahedra) {
        let frame = Aabb::from_points(points.iter().copied()).unwrap();
        // Positive, covering the box exactly.
        let volume: f64 = d
            .tets
            .iter()
            .map(|t| {
                let [a, b, c, e] = t.map(|v| points[v as usize]);
                (a - e).dot((b - e).cross(c - e)) / 6.0
            })
            .sum();
        let v = frame.size().x * frame.size().y * frame.size().z;
        assert!((volume - v).abs() < 1e-9 * v, "{volume} against {v}");
        // Empty spheres (no point strictly inside), and adjacency both ways across shared faces.
        for (t, tet) in d.tets.iter().enumerate() {
            assert!(orient(points, *tet) > 0.0);
            let q = tet.map(|v| coord(points[v as usize]));
            for (i, p) in points.iter().enumerate() {
                if !tet.contains(&(i as u32)) {
                    assert!(
                        insphere(q[0], q[1], q[2], q[3], coord(*p)) <= 0.0,
                        "point {i} inside tetrahedron {t}'s sphere"
                    );
                }
            }
            for k in 0..4 {
                let u = d.adjacent[t][k];
                let face: Vec<u32> = (0..4).filter(|&m| m != k).map(|m| tet[m]).collect();
                if u == NONE {
                    // A face of the box: its three corners share a coordinate.
                    let f: Vec<DVec3> = face.iter().map(|&v| points[v as usize]).collect();
                    assert!((0..3).any(|a| f[0][a] == f[1][a] && f[1][a] == f[2][a]), "inner face without a neighbour");
                } else {
                    assert!(d.adjacent[u as usize].contains(&(t as u32)));
                    assert!(face.iter().all(|v| d.tets[u as usize].contains(v)));
                }
            }
        }
    }

    fn with_box(mut inner: Vec<DVec3>, frame: Aabb) -> Vec<DVec3> {
        inner.extend(frame.corners());
        inner
    }

    #[test]
    fn scattered_points_give_a_delaunay_tetrahedralisation_of_the_box() {
        let pts = with_box(cloud(300, DVec3::ZERO, 1.0), Aabb::cube(DVec3::ZERO, 1.3));
        let d = Tetrahedra::in_box(&pts, 300).unwrap();
        check(&pts, &d);
    }

    #[test]
    fn cospherical_and_coplanar_points_give_one_of_their_tetrahedralisations() {
        let mut grid = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..4 {
                    grid.push(DVec3::new(f64::from(i), f64::from(j), f64::from(k)) / 3.0 - DVec3::splat(0.5));
                }
            }
        }
        let n = grid.len();
        let pts = with_box(grid, Aabb::cube(DVec3::ZERO, 1.0));
        check(&pts, &Tetrahedra::in_box(&pts, n).unwrap());
        let plane: Vec<DVec3> = (0..25)
            .map(|i| DVec3::new(f64::from(i % 5), f64::from(i / 5), 0.0) / 4.0 - DVec3::new(0.5, 0.5, 0.0))
            .collect();
        let pts = with_box(plane, Aabb::cube(DVec3::ZERO, 1.0));
        check(&pts, &Tetrahedra::in_box(&pts, 25).unwrap());
    }

    #[test]
    fn points_on_or_outside_the_box_or_repeated_are_refused() {
        let frame = Aabb::cube(DVec3::ZERO, 1.0);
        assert!(Tetrahedra::in_box(&with_box(vec![DVec3::new(1.0, 0.0, 0.0)], frame), 1).is_none());
        assert!(Tetrahedra::in_box(&with_box(vec![DVec3::new(2.0, 0.0, 0.0)], frame), 1).is_none());
        assert!(Tetrahedra::in_box(&with_box(vec![DVec3::splat(0.1), DVec3::splat(0.1)], frame), 2).is_none());
    }
}
