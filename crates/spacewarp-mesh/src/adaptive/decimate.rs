//! Decimation: the collapses of a step (survey §3.2), and what beyond the
//! survey takes away the tiny edges a collapse cannot.
//!
//! * **Collapse** an edge below L_min whose normals and curve agree (the
//!   criteria of `geometry.rs`), or, regardless, one shorter than L_min/20
//!   (then even with both ends outside the step's support, where a split's
//!   new vertex outside the support box can make one). The survivor is
//!   placed on the pre-step fictitious curve and deformed by f_k. A collapse
//!   that would break the link condition, tilt a face by more than 60°, make
//!   an edge longer than L_max, or make a face cross a neighbouring one or
//!   another moved face (exact predicates on the faces the index finds
//!   nearby) is not made.
//! * **Collapse**, regardless of the normals, the shortest edge of a
//!   degenerate face (its height over its longest edge below L_min/20: a
//!   needle, or a cap whose third vertex lies on its longest edge), with the
//!   same checks: the smooth map of the next step can turn such a face over.
//! * **Unlink** an edge below L_min/20 whose ends share a third neighbour w
//!   besides the two vertices opposite it (the link condition refuses its
//!   collapse): the edge from an end to w is flipped, where the flip keeps
//!   the surface valid, and the collapse is tried again.
//! * **Remove an end** of such an edge where no flip could unlink it: the
//!   vertex goes and its ring is filled with the fan of faces from one of
//!   its neighbours that leaves every vertex three neighbours or more, its
//!   new edges within [L_min/20, L_max], the removed vertex within L_max/20
//!   of the new faces and every face clear of the others (a vertex removal
//!   keeps the link condition where the collapse cannot).
//! * A vertex of valence 3 beside a tiny edge, lying within L_max/20 of its
//!   neighbours' plane, is collapsed into a neighbour first.
//!
//! * A vertex the step keeps on purpose ([`Deformation::keeps`]: under a
//!   mask) is never moved or removed: a collapse of its edge leaves the
//!   survivor where it is, an edge between two such vertices stays, and the
//!   fallbacks above (which move or remove an end) are not tried for its
//!   edges, so a tiny edge beside a masked vertex may stay.
//!
//! All but the first are beyond the survey, each found by the soak test
//! (the last by the modeler's masked-gesture test).

use super::*;

impl AdaptiveMesh {
    /// Collapses the too-short edges around `vs`; the ends of the edges below
    /// L_min/20 whose collapse every check refused go to `refused`, for
    /// another try once flips have reshaped their neighbourhood. Adds the
    /// edges it flipped to let a tiny edge go ([`Self::unlink`]) to `flips`;
    /// the number of collapses, the vertices removed ([`Self::remove_end`])
    /// among them.
    pub(super) fn decimate(
        &mut self,
        f: &dyn Deformation,
        vs: &[u32],
        refused: &mut Vec<u32>,
        flips: &mut usize,
    ) -> usize {
        let support = f.support();
        let mut queue = self.edges_around(vs);
        let (mut collapses, mut unlinks) = (0, 0);
        let limit = 4 * (queue.len() + 16);
        while let Some(c) = queue.pop() {
            if !self.face_alive[(c / 3) as usize] {
                continue;
            }
            let (a, b) = self.edge(c);
            let (a_, b_) = (a as usize, b as usize);
            // An edge below L_min/20, or the shortest edge of a degenerate
            // face, must go regardless, even with both ends outside the
            // step's support: a split or flip around a moved vertex can make
            // one there (found by the soak test).
            let degenerate = self.shortest_of_a_degenerate_face(c);
            let tiny = degenerate || (self.pos[a_] - self.pos[b_]).length() < self.params.edge_min / 20.0;
            let wanted = tiny || (self.in_support(support.as_ref(), a, b) && self.should_collapse(a_, b_));
            if !wanted {
                continue;
            }
            // The survivor goes on the fictitious curve; a tiny edge may
            // instead keep one of its ends (on a sharp crease the curve's
            // middle would tilt the faces around it). An end the step keeps
            // on purpose (under a mask) is the survivor, where it is; an
            // edge with both ends kept stays.
            let kept = [f.keeps(self.prev_pos[a_]), f.keeps(self.prev_pos[b_])];
            if kept == [true, true] {
                continue;
            }
            let ends = [
                (self.prev_pos[a_], self.prev_nrm[a_], self.pos[a_], self.nrm[a_]),
                (self.prev_pos[b_], self.prev_nrm[b_], self.pos[b_], self.nrm[b_]),
            ];
            let fits = |s: &(DVec3, DVec3, DVec3, DVec3)| self.can_collapse(c, s.2, COLLAPSE_TILT);
            let found = if kept[0] || kept[1] {
                Some(ends[usize::from(kept[1])]).filter(fits)
            } else {
                let on_curve = self.new_vertex(f, a_, b_);
                std::iter::once(on_curve).chain(ends.into_iter().filter(|_| tiny)).find(fits)
            };
            let Some((pre, pre_n, post, post_n)) = found else {
                if kept.contains(&true) {
                    // The fallbacks below move or remove an end.
                    if tiny {
                        refused.extend([a, b]);
                    }
                    continue;
                }
                // A vertex of valence 3 beside a tiny edge breaks the link
                // condition; once it is gone the edge can go.
                if tiny && self.clear_valence3(c) {
                    collapses += 1;
                    self.for_each_outgoing(a, |e| queue.push(e));
                    self.for_each_outgoing(b, |e| queue.push(e));
                } else if tiny && unlinks < limit && self.unlink(c) {
                    // A third neighbour of both ends broke the link
                    // condition; the flip took it out of one end's ring
                    // (and left the faces of c alone): the edge again.
                    unlinks += 1;
                    queue.push(c);
                } else if tiny && self.remove_end(c) {
                    // Like a collapse: one vertex fewer, its faces refilled.
                    collapses += 1;
                    self.for_each_outgoing(a, |e| queue.push(e));
                    self.for_each_outgoing(b, |e| queue.push(e));
                } else if tiny {
                    refused.extend([a, b]);
                }
                continue;
            };
            if self.is_held(a_) || self.is_held(b_) {
                self.held.insert(a);
            }
            self.collapse(c, pre, pre_n, post, post_n);
            collapses += 1;
            if collapses > limit {
                break;
            }
            self.for_each_outgoing(a, |e| queue.push(e));
        }
        *flips += unlinks;
        collapses
    }

    /// Whether the edge of corner `c` is the shortest edge of one of its two
    /// faces, and that face degenerate: its height over its longest edge
    /// below L_min/20 (a needle, or a cap whose apex lies on its longest
    /// edge). The smooth map of a step can turn such a face over; its
    /// shortest edge goes whatever the normals say (found by the soak test).
    pub(super) fn shortest_of_a_degenerate_face(&self, c: u32) -> bool {
        let t = self.twin[c as usize];
        [c, t].into_iter().filter(|&e| e != NONE).any(|e| {
            let face = self.faces[(e / 3) as usize].map(|v| self.pos[v as usize]);
            let k = (e % 3) as usize;
            let len = |i: usize| (face[(i + 1) % 3] - face[i]).length();
            let l = len(k);
            l <= len((k + 1) % 3) && l <= len((k + 2) % 3) && self.degenerate(face)
        })
    }

    /// Collapses a vertex of valence 3 opposite the edge of corner `c` into
    /// one of its neighbours (which keeps its place): its three faces become
    /// one. Where the vertex lies within L_max/20 of its neighbours' plane
    /// (the tolerance of the flips and of the splits before a move), the new
    /// face may turn by up to 90°, not 60°: a low tent of three small faces
    /// beside a tiny edge tilts its flattened face steeply while the surface
    /// moves by less than that (found by the soak test). Returns whether one
    /// was removed.
    pub(super) fn clear_valence3(&mut self, c: u32) -> bool {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let opposite = [self.faces[f][(k + 2) % 3], self.faces[(g / 3) as usize][(g % 3 + 2) as usize % 3]];
        for v in opposite {
            let ring = self.ring(v);
            if ring.len() != 3 {
                continue;
            }
            let [p0, p1, p2] = [ring[0], ring[1], ring[2]].map(|x| self.pos[x as usize]);
            let low = (p1 - p0)
                .cross(p2 - p0)
                .try_normalize()
                .is_some_and(|n| (self.pos[v as usize] - p0).dot(n).abs() < self.params.edge_max / 20.0);
            let tilt = if low { 0.0 } else { COLLAPSE_TILT };
            for n in ring {
                let mut corner = None;
                self.for_each_outgoing(n, |e| {
                    if self.edge(e).1 == v {
                        corner = Some(e);
                    }
                });
                let i = n as usize;
                if let Some(e) = corner.filter(|&e| self.can_collapse(e, self.pos[i], tilt)) {
                    self.collapse(e, self.prev_pos[i], self.prev_nrm[i], self.pos[i], self.nrm[i]);
                    return true;
                }
            }
        }
        false
    }

    /// Whether collapsing the edge of corner `c` into one vertex at `at` keeps
    /// the mesh manifold (link condition), turns no face's normal to a cosine
    /// of `tilt` or less and makes no edge longer than L_max.
    pub(super) fn can_collapse(&self, c: u32, at: DVec3, tilt: f64) -> bool {
        let (a, b) = self.edge(c);
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let opp1 = self.faces[f][(k + 2) % 3];
        let opp2 = self.faces[(g / 3) as usize][(g % 3 + 2) as usize % 3];
        let ra = self.ring(a);
        let rb = self.ring(b);
        // Link condition: the rings share exactly the two opposite vertices.
        let shared = ra.iter().filter(|v| rb.contains(v)).count();
        if shared != 2 || !ra.contains(&opp1) || !ra.contains(&opp2) || ra.len() + rb.len() <= 6 {
            return false;
        }
        // No vertex of valence 3 next to the edge (it would become valence 2).
        if self.ring(opp1).len() <= 3 || self.ring(opp2).len() <= 3 {
            return false;
        }
        let removed = [f as u32, g / 3];
        for v in [a, b] {
            let mut ok = true;
            self.for_each_outgoing(v, |e| {
                let face = e / 3;
                if !ok || removed.contains(&face) {
                    return;
                }
                let t = self.faces[face as usize];
                let moved = t.map(|x| if x == a || x == b { at } else { self.pos[x as usize] });
                if self.turns(t.map(|x| self.pos[x as usize]), moved, tilt) {
                    ok = false;
                }
                for &x in &t {
                    if x != a && x != b && (self.pos[x as usize] - at).length() > self.params.edge_max {
                        ok = false;
                    }
                }
            });
            if !ok {
                return false;
            }
        }
        !self.collapse_intersects(a, b, removed, at)
    }

    /// For a tiny edge (a, b) whose collapse the link condition refuses
    /// because its ends share a neighbour w besides the two vertices
    /// opposite it (a–b, b–w and w–a then bound no face: the surface folds
    /// around a small cap there), flips the edge from a or b to such a w,
    /// which takes w out of that end's ring, where the flip keeps the
    /// surface valid ([`Self::flip_keeps_the_surface`]) and its new edge
    /// within [L_min/20, L_max]. Whether one was flipped. Beyond the survey
    /// (found by the soak test, fine seed 8, gesture 77: a cluster of
    /// vertices within 0.01 of each other, where no move along the surface
    /// lengthened the edge either). Where every such flip would fold the
    /// surface, an end of the edge is removed instead ([`Self::remove_end`]).
    /// Splitting the edge to w at its middle instead made collapses and
    /// splits undo each other.
    pub(super) fn unlink(&mut self, c: u32) -> bool {
        let (a, b) = self.edge(c);
        let tiny = self.params.edge_min / 20.0;
        for w in self.third_neighbours(c) {
            for v in [a, b] {
                let mut corner = None;
                self.for_each_outgoing(v, |e| {
                    if self.edge(e).1 == w {
                        corner = Some(e);
                    }
                });
                let Some((e, quad)) = corner.and_then(|e| Some((e, self.quad(e)?))) else { continue };
                let diagonal = (self.pos[quad[2] as usize] - self.pos[quad[3] as usize]).length();
                if (tiny..=self.params.edge_max).contains(&diagonal) && self.flip_keeps_the_surface(e, quad) {
                    self.flip(e);
                    return true;
                }
            }
        }
        false
    }

    /// For an edge (a, b) below L_min/20, or the shortest of a degenerate
    /// face, whose ends share a neighbour besides the two vertices opposite
    /// it (the link condition refuses its collapse), where no flip takes
    /// that neighbour away ([`Self::unlink`]): removes one of its ends and
    /// fills the polygon of its neighbours with a fan of faces from one of
    /// them (a vertex removal, which keeps the link condition where the
    /// collapse cannot: the fan's apex is a vertex whose diagonals do not
    /// exist yet). A fan is made where its diagonals
    /// lie within [L_min/20, L_max], every vertex keeps three neighbours or
    /// more, no new face has no area, the removed vertex lies within
    /// L_max/20 of the new faces (the surface moves by little more) and no
    /// new face meets another where it should not (exact predicates); of
    /// the valid fans, the one whose smallest angle is largest. The faces'
    /// turning is not checked: where this is needed the faces around are
    /// degenerate and their normals mean nothing. Whether one was removed.
    /// Beyond the survey (found by the soak test, fine seed 8, gesture 95: a
    /// swirl had crushed a cluster of vertices nearly onto a line). Where
    /// the link condition holds this is not tried: where an earlier version
    /// made removals there too, vertices of valence 20 and more stood
    /// around the refused edges, and fine seed 6 failed at its gesture 71.
    pub(super) fn remove_end(&mut self, c: u32) -> bool {
        let (a, b) = self.edge(c);
        !self.third_neighbours(c).is_empty() && [a, b].into_iter().any(|v| self.remove_vertex(v))
    }

    /// Removes vertex `v` and fills its ring with the best valid fan, as
    /// [`Self::remove_end`] describes; whether it did.
    pub(super) fn remove_vertex(&mut self, v: u32) -> bool {
        // Around v, face i is (v, ring[i], ring[i + 1]): around[i] holds
        // ring[i], that face, and the twin of its corner from ring[i] to
        // ring[i + 1] (in the face outside the polygon).
        let mut around: Vec<(u32, u32, u32)> = Vec::new();
        self.for_each_outgoing(v, |e| {
            let next = 3 * (e / 3) + (e % 3 + 1) % 3;
            around.push((self.edge(e).1, e / 3, self.twin[next as usize]));
        });
        let n = around.len();
        if n < 4 || around.iter().any(|&(_, _, o)| o == NONE) {
            return false;
        }
        let ring: Vec<u32> = around.iter().map(|r| r.0).collect();
        let valence: Vec<usize> = ring.iter().map(|&r| self.ring(r).len()).collect();
        let (tiny, pv) = (self.params.edge_min / 20.0, self.pos[v as usize]);
        let p = |r: u32| self.pos[r as usize];
        let mut fans: Vec<(f64, Vec<[u32; 3]>)> = Vec::new();
        for j in 0..n {
            let apex = ring[j];
            let apex_ring = self.ring(apex);
            let diagonals_ok = (2..n - 1).map(|k| ring[(j + k) % n]).all(|r| {
                let l = (p(r) - p(apex)).length();
                !apex_ring.contains(&r) && (tiny..=self.params.edge_max).contains(&l)
            });
            // The apex's neighbours in the polygon lose v and gain nothing.
            let ends_ok = valence[(j + 1) % n] > 3 && valence[(j + n - 1) % n] > 3;
            if !diagonals_ok || !ends_ok {
                continue;
            }
            let tris: Vec<[u32; 3]> = (1..n - 1).map(|k| [apex, ring[(j + k) % n], ring[(j + k + 1) % n]]).collect();
            if tris.iter().any(|t| self.tri_normal(t.map(p)).length() == 0.0) {
                continue;
            }
            let near = tris
                .iter()
                .map(|t| (spacewarp::math::closest_on_triangle(pv, t.map(p)).0 - pv).length())
                .fold(f64::INFINITY, f64::min);
            // (NaN, from a triangle of almost no area, fails too.)
            if near.is_nan() || near > self.params.edge_max / 20.0 {
                continue;
            }
            let quality = tris.iter().map(|t| min_angle(t.map(p))).fold(f64::INFINITY, f64::min);
            fans.push((quality, tris));
        }
        fans.sort_by(|x, y| y.0.total_cmp(&x.0));
        let ids: Vec<u32> = around.iter().map(|r| r.1).collect();
        let Some((_, tris)) = fans.into_iter().find(|(_, tris)| {
            let new: Vec<(u32, [u32; 3], [DVec3; 3])> =
                tris.iter().zip(&ids).map(|(t, &id)| (id, *t, t.map(|r| self.pos[r as usize]))).collect();
            !self.faces_intersect(&new, &ids[n - 2..], (NONE, NONE))
        }) else {
            return false;
        };
        for &id in &ids[n - 2..] {
            self.face_alive[id as usize] = false;
        }
        self.live_faces -= 2;
        let mut half: FxHashMap<(u32, u32), u32> = FxHashMap::default();
        for (t, &id) in tris.iter().zip(&ids) {
            self.faces[id as usize] = *t;
            for k in 0..3 {
                half.insert((t[k], t[(k + 1) % 3]), 3 * id + k as u32);
                self.vertex_face[t[k] as usize] = id;
            }
        }
        // Each new edge's twin: the other new face's corner, or, on the
        // polygon, the face outside it.
        for (&(from, to), &e) in &half {
            let t = match half.get(&(to, from)) {
                Some(&t) => t,
                None => ring.iter().position(|&r| r == from).map_or(NONE, |i| around[i].2),
            };
            self.twin[e as usize] = t;
            if t != NONE {
                self.twin[t as usize] = e;
            }
        }
        self.vertex_alive[v as usize] = false;
        self.live_vertices -= 1;
        self.vertex_face[v as usize] = NONE;
        self.grid.remove(v, pv);
        for &id in &ids {
            self.reindex(id);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::super::*;
    use crate::{measure, primitives};
    use spacewarp::blend::Sweeper;
    use spacewarp::math::screw::AffineLog;
    use spacewarp::tool::{Field, Tool};

    /// A tiny edge (below L_min/20) beside a vertex of valence 3 breaks the
    /// link condition; the vertex is collapsed into a neighbour first, and
    /// then the edge goes (found by the soak test, level 4, gesture 44).
    #[test]
    fn a_tiny_edge_beside_a_valence_3_vertex_is_still_collapsed() {
        let sphere = primitives::icosphere(1.0, 2);
        let mut pos = sphere.positions().to_vec();
        let mut faces = sphere.faces().to_vec();
        let [a, b, c] = faces[0];
        pos[b as usize] = pos[a as usize] + (pos[b as usize] - pos[a as usize]) * 0.01;
        let v = pos.len() as u32;
        pos.push((pos[a as usize] + pos[b as usize] + pos[c as usize]) / 3.0);
        faces[0] = [a, b, v];
        faces.push([b, c, v]);
        faces.push([c, a, v]);
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        let params = AdaptiveParams::new(0.5);
        let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
        let short = |s: &AdaptiveMesh| s.edge_lengths(None).into_iter().fold(f64::INFINITY, f64::min);
        assert!(short(&surface) < params.edge_min / 20.0);
        surface.step(&Still(Aabb::cube(DVec3::ZERO, 2.0)));
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert!(short(&surface) >= params.edge_min / 20.0, "{}", short(&surface));
    }

    /// A level-2 icosphere whose first face (a, b, w) holds a cap of seven
    /// faces, its three inner vertices `up` above the face, with b moved to
    /// `gap` from a: the tiny edge a–b, whose ends share w besides the two
    /// vertices opposite it. Its surface and a, b.
    pub(super) fn capped_icosphere(up: f64, gap: f64, params: AdaptiveParams) -> (AdaptiveMesh, u32, u32) {
        let sphere = primitives::icosphere(1.0, 2);
        let mut pos = sphere.positions().to_vec();
        let mut faces = sphere.faces().to_vec();
        let [a, b, w] = faces[0];
        let [pa, pb, pw] = [a, b, w].map(|v| pos[v as usize]);
        let lift = (pb - pa).cross(pw - pa).normalize() * up;
        pos[b as usize] = pa + (pb - pa).normalize() * gap;
        // The cap's vertices above the face, placed by the face before b moved.
        let at = |k: [f64; 3]| k[0] * pa + k[1] * pb + k[2] * pw + lift;
        let n = pos.len() as u32;
        let (c1, c2, c3) = (n, n + 1, n + 2);
        let inner = [at([0.4, 0.4, 0.2]), at([0.2, 0.4, 0.4]), at([0.4, 0.2, 0.4])];
        pos.extend(inner);
        faces[0] = [a, b, c1];
        faces.extend([[b, c2, c1], [b, w, c2], [w, c3, c2], [w, a, c3], [a, c1, c3], [c1, c2, c3]]);
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        let surface = AdaptiveMesh::new(&mesh, params).unwrap();
        let shared = surface.ring(a).into_iter().filter(|v| surface.ring(b).contains(v)).count();
        assert!((surface.pos[a as usize] - surface.pos[b as usize]).length() < params.edge_min / 20.0);
        assert_eq!(shared, 3, "w besides the two opposite vertices");
        (surface, a, b)
    }

    /// Decimates around a and b with a support on the far side (only the tiny
    /// edge is wanted) and checks that the edge went and the surface is a
    /// closed manifold with no crossing and no edge below L_min/20: the
    /// collapses and flips made.
    pub(super) fn decimate_the_tiny_edge(surface: &mut AdaptiveMesh, a: u32, b: u32) -> (usize, usize) {
        let far = Still(Aabb::cube(-surface.pos[a as usize], 0.2));
        let (mut refused, mut flips) = (Vec::new(), 0);
        let collapses = surface.decimate(&far, &[a, b], &mut refused, &mut flips);
        assert!(refused.is_empty());
        assert!(!(surface.vertex_alive[a as usize] && surface.vertex_alive[b as usize]));
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0);
        let tiny = surface.params.edge_min / 20.0;
        assert!(surface.edge_lengths(None).into_iter().all(|l| l >= tiny));
        (collapses, flips)
    }

    /// A tiny edge whose ends share a third neighbour w (the edges between
    /// the three bound no face: a small cap of seven faces inside them)
    /// breaks the link condition; an edge from an end to w is flipped, and
    /// then the tiny edge goes (found by the soak test, fine seed 8,
    /// gesture 77).
    #[test]
    fn a_tiny_edge_whose_ends_share_a_third_neighbour_is_still_collapsed() {
        let (mut surface, a, b) = capped_icosphere(0.05, 0.02, AdaptiveParams::new(1.0));
        assert_eq!(decimate_the_tiny_edge(&mut surface, a, b), (1, 1));
    }

    /// Where no flip from an end of such an edge to w passes its checks (here
    /// the cap stands 0.4 high over a face of edges near 0.3), an end of the
    /// tiny edge is removed and its ring filled with a fan of faces (found by
    /// the soak test, fine seed 8, gesture 95).
    #[test]
    fn a_tiny_edge_that_no_flip_unlinks_loses_an_end() {
        let (mut surface, a, b) = capped_icosphere(0.4, 0.005, AdaptiveParams::new(1.0));
        let mut c = None;
        surface.for_each_outgoing(a, |e| {
            if surface.edge(e).1 == b {
                c = Some(e);
            }
        });
        assert!(!surface.clone().unlink(c.unwrap()), "no unlinking flip");
        let (faces, vertices) = (surface.face_count(), surface.vertex_alive.iter().filter(|&&v| v).count());
        assert_eq!(decimate_the_tiny_edge(&mut surface, a, b), (1, 0));
        assert_eq!(surface.face_count(), faces - 2);
        assert_eq!(surface.vertex_alive.iter().filter(|&&v| v).count(), vertices - 1);
    }

    /// A tiny edge around a vertex of the step's work (a split's new vertex
    /// may lie outside the support) goes even when both its ends lie outside
    /// the step's support (found by the soak test, coarse seed 3, gesture 32).
    #[test]
    fn a_tiny_edge_outside_the_support_is_collapsed_when_it_is_reached() {
        let sphere = primitives::icosphere(1.0, 2);
        let mut pos = sphere.positions().to_vec();
        let [a, b, _] = sphere.faces()[0];
        let (mid, half) = ((pos[a as usize] + pos[b as usize]) / 2.0, (pos[b as usize] - pos[a as usize]) * 0.005);
        (pos[a as usize], pos[b as usize]) = (mid - half, mid + half);
        let mut mesh = Mesh::new(pos, sphere.faces().to_vec()).unwrap();
        mesh.recompute_normals();
        let params = AdaptiveParams::new(0.5);
        let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
        let short = |s: &AdaptiveMesh| s.edge_lengths(None).into_iter().fold(f64::INFINITY, f64::min);
        assert!(short(&surface) < params.edge_min / 20.0);
        // A support on the far side of the sphere.
        let far = Still(Aabb::cube(-surface.pos[a as usize], 0.2));
        assert!(!far.support().unwrap().contains(surface.pos[a as usize]));
        let mut refused = Vec::new();
        assert_eq!(surface.decimate(&far, &[a], &mut refused, &mut 0), 1);
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert!(short(&surface) >= params.edge_min / 20.0, "{}", short(&surface));
        assert!(refused.is_empty());
    }

    /// A degenerate face, its third vertex 0.002 from its longest edge (a
    /// cap, which the next move could turn over), in the flat top of a box:
    /// a step that moves nothing removes it, by a flip or a collapse, and
    /// leaves the surface where it was (found by the soak test).
    #[test]
    fn a_cap_in_a_flat_region_is_removed_without_moving_the_surface() {
        let cube = primitives::cuboid([1.0, 1.0, 1.0], 8);
        let mut pos = cube.positions().to_vec();
        let faces = cube.faces().to_vec();
        let top = |t: &[u32; 3], pos: &[DVec3]| t.iter().all(|&v| (pos[v as usize].z - 1.0).abs() < 1e-12);
        let centroid = |t: &[u32; 3], pos: &[DVec3]| t.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / 3.0;
        let f0 = (0..faces.len())
            .filter(|&f| top(&faces[f], &pos))
            .min_by(|&f, &g| {
                let d = |f: usize| centroid(&faces[f], &pos).truncate().length();
                d(f).total_cmp(&d(g))
            })
            .unwrap();
        let t = faces[f0];
        let len = |k: usize| (pos[t[(k + 1) % 3] as usize] - pos[t[k] as usize]).length();
        let k = (0..3).max_by(|&i, &j| len(i).total_cmp(&len(j))).unwrap();
        let (a, b, x) = (t[k] as usize, t[(k + 1) % 3] as usize, t[(k + 2) % 3] as usize);
        let mid = 0.5 * (pos[a] + pos[b]);
        pos[x] = mid + (pos[x] - mid).normalize() * 0.002;
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        let params = AdaptiveParams::new(0.4);
        let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
        let worst_height = |m: &Mesh| {
            (0..m.faces().len())
                .filter(|&f| m.triangle(f).iter().all(|p| (p.z - 1.0).abs() < 1e-12))
                .map(|f| {
                    let [p, q, r] = m.triangle(f);
                    let longest = (q - p).length().max((r - q).length()).max((p - r).length());
                    (q - p).cross(r - p).length() / longest
                })
                .fold(f64::INFINITY, f64::min)
        };
        assert!(worst_height(&mesh) < 0.0021);
        let stats = surface.step(&Still(Aabb::new(DVec3::new(-0.5, -0.5, 0.9), DVec3::new(0.5, 0.5, 1.1))));
        let out = surface.to_mesh();
        assert!(stats.flips + stats.collapses > 0, "{stats:?}");
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(crate::measure::self_intersections(&out), 0);
        assert!(worst_height(&out) >= params.edge_min / 20.0, "{} {stats:?}", worst_height(&out));
        // Nothing left the box's faces: flips and collapses within the flat top keep it flat.
        for p in out.positions() {
            assert!(p.abs().max_element() > 1.0 - 1e-12, "{p} is inside the box");
        }
        assert!((crate::measure::volume(&out) - 8.0).abs() < 1e-12, "{}", crate::measure::volume(&out));
    }

    /// Survey §3.2, figure 36: a small punch leaves fine triangles in its dent; a
    /// wide punch pressed onto the same place flattens the dent against its tool,
    /// and the decimation that comes with it coarsens those triangles again.
    #[test]
    fn a_second_punch_coarsens_the_first_ones_fine_triangles() {
        let sphere = primitives::icosphere(1.0, 5);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.08)).unwrap();
        let punch = |center: f64, radius: f64, lambda: f64, depth: f64| {
            let field = Field::new(Tool::ball(DVec3::new(0.0, 0.0, center), radius).unwrap(), lambda).unwrap();
            Sweeper::new(field, AffineLog::translation(DVec3::new(0.0, 0.0, -depth)), None, false).unwrap()
        };
        // The faces over the first dent: within 0.25 of the z axis, upper half.
        let dent = |am: &AdaptiveMesh| {
            let m = am.to_mesh();
            let p = m.positions();
            let inside = |f: &[u32; 3]| {
                let c = (p[f[0] as usize] + p[f[1] as usize] + p[f[2] as usize]) / 3.0;
                c.truncate().length() < 0.25 && c.z > 0.0
            };
            let faces: Vec<_> = m.faces().iter().filter(|f| inside(f)).collect();
            let shortest = faces
                .iter()
                .flat_map(|f| (0..3).map(move |k| p[f[k] as usize].distance(p[f[(k + 1) % 3] as usize])))
                .fold(f64::INFINITY, f64::min);
            (faces.len(), shortest)
        };
        let (faces0, _) = dent(&am);
        am.deform(&punch(1.13, 0.1, 0.15, 0.3));
        let (faces1, shortest1) = dent(&am);
        invariants(&am, None).unwrap();
        am.deform(&punch(1.55, 0.5, 0.3, 0.45));
        let (faces2, shortest2) = dent(&am);
        invariants(&am, None).unwrap();
        assert!(faces1 > faces0 * 3 / 2, "the first punch refines its dent: {faces0} → {faces1} faces");
        assert!(faces2 * 2 < faces1, "the second punch coarsens it: {faces1} → {faces2} faces");
        assert!(shortest2 > shortest1 * 2.0, "shortest edge {shortest1} → {shortest2}");
    }
}
