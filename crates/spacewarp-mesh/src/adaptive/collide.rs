//! The move of a step and collision handling, both beyond the survey,
//! and the exact tests of faces meeting that every pass uses.
//!
//! * **Move again**: after a step's move, the pairs of faces around the
//!   moved vertices that now meet (exact predicates; candidates from the
//!   face index, pairs that the move left alike skipped, and apart pairs
//!   whose corners' shifts differ by less than their distance before it,
//!   which cannot have met) have the move undone, their longest edges split
//!   before it (Rivara's path, the same checks as any split), and the move
//!   made again, up to ten rounds. The smooth step does not fold; its flat
//!   image does where a face whose corners the step moves alike is bent
//!   through a sheet closer than its curved image would be (the soak's two
//!   coarse sessions each came to such a move, under a rotating ball where
//!   det J is 1.000 at the vertices).
//! * **Hold back** (collision handling): where faces still meet after those
//!   rounds (two sheets that a compressing step brings closer than faces at
//!   the refinement's floor can follow, or a map that does fold), the
//!   vertices of those faces and their neighbours stop part of the way
//!   (half, a quarter, … down to not moving at all, the hold widening to the
//!   faces that meet at each try) until no face meets another
//!   ([`AdaptiveStats::held`]). There the surface no longer follows the map;
//!   everywhere else it does, to the bit.
//!
//! "Meet" is decided exactly for every pair ([`crate::measure::faces_meet`]):
//! faces that share a vertex must not meet beyond it, faces that share an
//! edge must not lie folded flat on each other.

use super::index::floor_i64;
use super::*;

/// The faces of `pairs`, each once, sorted.
pub(super) fn faces_of(pairs: Vec<[u32; 2]>) -> Vec<u32> {
    let mut faces: Vec<u32> = pairs.into_iter().flatten().collect();
    faces.sort_unstable();
    faces.dedup();
    faces
}

impl AdaptiveMesh {
    /// Moves the `touched` vertices by `f`, keeping their places before it.
    pub(super) fn move_vertices(&mut self, f: &dyn Deformation, touched: &[u32]) {
        let moved: Vec<(DVec3, DVec3)> =
            touched.par_iter().map(|&v| f.apply_with_normal(self.pos[v as usize], self.nrm[v as usize])).collect();
        for (&v, (p, n)) in touched.iter().zip(moved) {
            let i = v as usize;
            self.prev_pos[i] = self.pos[i];
            self.prev_nrm[i] = self.nrm[i];
            if self.pos[i] != p || self.nrm[i] != n {
                // A vertex of the support box that the map leaves in place is not listed.
                self.journal.vertex(v);
            }
            self.grid.moved(v, self.pos[i], p);
            self.pos[i] = p;
            self.nrm[i] = n;
        }
        for &v in touched {
            self.reindex_around(v);
        }
    }

    /// Puts the `touched` vertices back where [`Self::move_vertices`] found them.
    pub(super) fn undo_move(&mut self, touched: &[u32]) {
        for &v in touched {
            let i = v as usize;
            self.grid.moved(v, self.pos[i], self.prev_pos[i]);
            self.pos[i] = self.prev_pos[i];
            self.nrm[i] = self.prev_nrm[i];
            self.journal.vertex(v);
        }
        for &v in touched {
            self.reindex_around(v);
        }
    }

    /// The faces of the pairs that [`Self::move_crossings`] finds, each once, sorted.
    pub(super) fn crossing_faces(&self, touched: &[u32]) -> Vec<u32> {
        faces_of(self.move_crossings(touched))
    }

    /// The pairs of faces that meet where they should not (as
    /// [`Self::faces_intersect`] tests: exact predicates) after the move of
    /// the `touched` vertices, one of each pair moved. Candidates are the
    /// faces near the moved ones (through the grid, and the long faces),
    /// paired by sweeping their boxes along the region's longest side, in
    /// columns across it.
    pub(super) fn move_crossings(&self, touched: &[u32]) -> Vec<[u32; 2]> {
        let shift = |v: u32| self.pos[v as usize] - self.prev_pos[v as usize];
        // The faces that the move changed: two faces that it left where they
        // were cannot have come to meet.
        let mut moved = Vec::new();
        for &v in touched {
            if self.vertex_alive[v as usize] && shift(v) != DVec3::ZERO {
                self.for_each_outgoing(v, |e| moved.push(e / 3));
            }
        }
        self.crossings_of(moved)
    }

    /// The pairs of faces that meet where they should not, one of each pair
    /// among the `moved` faces, each judged by its corners' shifts since the
    /// state before the step (as [`Self::move_crossings`] does).
    pub(super) fn crossings_of(&self, mut moved: Vec<u32>) -> Vec<[u32; 2]> {
        let shift = |v: u32| self.pos[v as usize] - self.prev_pos[v as usize];
        let corners = |face: u32| self.faces[face as usize].map(|x| self.pos[x as usize]);
        let bounds = |t: [DVec3; 3]| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
        let Some(region) = Aabb::from_points(moved.iter().flat_map(|&f| corners(f))) else { return Vec::new() };
        // The faces whose boxes meet the region with a margin of L_max (the
        // margin only sets the sweep's axis and columns below).
        let reach = region.expanded(self.params.edge_max);
        let mut faces: Vec<u32> = Vec::new();
        self.boxes.query(&reach, |f| faces.push(f));
        moved.sort_unstable();
        moved.dedup();
        struct Item {
            face: u32,
            moved: bool,
            ids: [u32; 3],
            at: [DVec3; 3],
            shifts: [DVec3; 3],
            /// The box after the move, its axes ordered for the sweep.
            lo: DVec3,
            hi: DVec3,
            /// The box before the move.
            was: (DVec3, DVec3),
        }
        // The sweep runs along the region's longest side, x after the swap
        // (a cap facing x would put every face in one slab of x).
        let size = reach.max() - reach.min();
        let order = |p: DVec3| {
            if size.x >= size.y && size.x >= size.z {
                p
            } else if size.y >= size.z {
                DVec3::new(p.y, p.x, p.z)
            } else {
                DVec3::new(p.z, p.y, p.x)
            }
        };
        let mut items: Vec<Item> = faces
            .into_iter()
            .filter_map(|face| {
                let (ids, at) = (self.faces[face as usize], corners(face));
                let (lo, hi) = bounds(at);
                (lo.cmple(reach.max()).all() && reach.min().cmple(hi).all()).then(|| Item {
                    face,
                    moved: moved.binary_search(&face).is_ok(),
                    ids,
                    at,
                    shifts: ids.map(shift),
                    lo: order(lo),
                    hi: order(hi),
                    was: bounds(ids.map(|x| self.prev_pos[x as usize])),
                })
            })
            .collect();
        items.sort_unstable_by(|a, b| a.lo.x.total_cmp(&b.lo.x));
        // Shifts that differ by less than this are one translation, up to
        // round-off.
        let same = 1e-9 * self.params.edge_max;
        let meet = |a: &Item, b: &Item| {
            let relative =
                b.shifts.iter().flat_map(|&w| a.shifts.map(|u| (u - w).length_squared())).fold(0.0, f64::max).sqrt();
            if relative <= same {
                return false;
            }
            if !a.ids.iter().any(|v| b.ids.contains(v)) {
                // Apart before the move, two faces moved along straight lines
                // first touch where a point of one has caught up with a point
                // of the other: the shifts of their corners differ by at
                // least the faces' distance.
                let ((alo, ahi), (blo, bhi)) = (a.was, b.was);
                if relative < (blo - ahi).max(alo - bhi).max(DVec3::ZERO).length() {
                    return false;
                }
            }
            crate::measure::faces_meet(a.ids, a.at, b.ids, b.at)
        };
        // Columns across the sweep, of a side that most boxes span at most
        // two of; each box is listed in every column it reaches, in the
        // sweep's order, and a pair is tested in the column that holds the
        // larger of their lower corners (once).
        let side = 2.0 * self.params.edge_max;
        let column = |y: f64, z: f64| (floor_i64(y / side), floor_i64(z / side));
        let mut columns: FxHashMap<(i64, i64), Vec<usize>> = FxHashMap::default();
        for (n, i) in items.iter().enumerate() {
            let (lo, hi) = (column(i.lo.y, i.lo.z), column(i.hi.y, i.hi.z));
            for y in lo.0..=hi.0 {
                for z in lo.1..=hi.1 {
                    columns.entry((y, z)).or_default().push(n);
                }
            }
        }
        let columns: Vec<((i64, i64), Vec<usize>)> = columns.into_iter().collect();
        let items = &items;
        columns
            .par_iter()
            .flat_map_iter(|(at, list)| {
                list.iter().enumerate().flat_map(move |(k, &i)| {
                    let a = &items[i];
                    list[k + 1..]
                        .iter()
                        .map(move |&j| &items[j])
                        .take_while(move |b| b.lo.x <= a.hi.x)
                        .filter(move |b| {
                            b.lo.y <= a.hi.y
                                && a.lo.y <= b.hi.y
                                && b.lo.z <= a.hi.z
                                && a.lo.z <= b.hi.z
                                && (a.moved || b.moved)
                                && column(a.lo.y.max(b.lo.y), a.lo.z.max(b.lo.z)) == *at
                                && meet(a, b)
                        })
                        .map(move |b| [a.face, b.face])
                })
            })
            .collect()
    }

    /// Collision handling, beyond the survey: after a move that still makes
    /// the `crossing` faces meet once the rounds of splits are spent (or no
    /// split is left to make), the vertices of those
    /// faces and their neighbours are held back on the straight way from
    /// where the step found them to where it took them: half-way, then a
    /// quarter, an eighth, a sixteenth, then not moved at all, the hold
    /// widening to the faces that meet at each try, until no face meets
    /// another. The surface before the move met nothing, so this ends (at
    /// worst with every moved vertex held where it was) and no step leaves
    /// faces crossing. Where this happens the surface no longer follows the
    /// map: two sheets that a compressing step brings closer than the
    /// refinement's floor (L_min/20) can resolve stop short of each other.
    /// The soak test's coarse session with seed 3 came to this at gesture 86
    /// (two sheets 1.2·10⁻³ apart under a translating ball). Returns the
    /// number of vertices held.
    pub(super) fn hold_back(&mut self, crossing: &[u32]) -> usize {
        // Each held vertex's full move: from, to, and the normals there.
        let mut full: FxHashMap<u32, (DVec3, DVec3, DVec3, DVec3)> = FxHashMap::default();
        let hold = |am: &Self, faces: &[u32], full: &mut FxHashMap<u32, (DVec3, DVec3, DVec3, DVec3)>| {
            let mut grew = false;
            for &face in faces {
                for v in am.faces[face as usize] {
                    for w in std::iter::once(v).chain(am.ring(v)) {
                        let i = w as usize;
                        if am.pos[i] != am.prev_pos[i] && !full.contains_key(&w) {
                            full.insert(w, (am.prev_pos[i], am.pos[i], am.prev_nrm[i], am.nrm[i]));
                            grew = true;
                        }
                    }
                }
            }
            grew
        };
        hold(self, crossing, &mut full);
        for t in [0.5, 0.25, 0.125, 0.0625, 0.0] {
            loop {
                for (&v, &(from, to, from_n, to_n)) in &full {
                    let i = v as usize;
                    let at = from.lerp(to, t);
                    self.grid.moved(v, self.pos[i], at);
                    self.pos[i] = at;
                    self.nrm[i] = from_n.lerp(to_n, t).normalize_or(from_n);
                    self.journal.vertex(v);
                }
                let held: Vec<u32> = full.keys().copied().collect();
                for &v in &held {
                    self.reindex_around(v);
                }
                // Only the faces at held vertices changed since the full
                // test: a pair of the others met before the hold, and then
                // its corners would be held.
                let mut changed = Vec::new();
                for &v in full.keys() {
                    self.for_each_outgoing(v, |e| changed.push(e / 3));
                }
                let crossing = faces_of(self.crossings_of(changed));
                if crossing.is_empty() {
                    self.held.extend(held);
                    return full.len();
                }
                // Each pair that meets with every held vertex back where it
                // was has a moved corner not yet held, so the hold grows
                // until it ends.
                if !hold(self, &crossing, &mut full) || t > 0.0 {
                    break;
                }
            }
        }
        full.len()
    }

    /// Whether any of the `new` faces (each the face it replaces, its
    /// vertices and their places) would meet a face of the neighbourhood, or
    /// another new face, where they should not ([`crate::measure::faces_meet`]:
    /// anywhere when they share no vertex, beyond the vertex or edge they
    /// share otherwise), once `rename.0` is called `rename.1` and the
    /// `removed` faces are gone (exact predicates; candidates from the grid).
    pub(super) fn faces_intersect(
        &self,
        new: &[(u32, [u32; 3], [DVec3; 3])],
        removed: &[u32],
        rename: (u32, u32),
    ) -> bool {
        let Some(bbox) = Aabb::from_points(new.iter().flat_map(|m| m.2)) else { return false };
        let boxes: Vec<(DVec3, DVec3)> =
            new.iter().map(|m| (m.2[0].min(m.2[1]).min(m.2[2]), m.2[0].max(m.2[1]).max(m.2[2]))).collect();
        for (k, (_, ids, p)) in new.iter().enumerate() {
            for (j, (_, jds, q)) in new.iter().enumerate().skip(k + 1) {
                let (lo, hi) = (boxes[k].0.max(boxes[j].0), boxes[k].1.min(boxes[j].1));
                if lo.cmple(hi).all() && crate::measure::faces_meet(*ids, *p, *jds, *q) {
                    return true;
                }
            }
        }
        // The face's box first (most faces near the box miss it), then the
        // exact tests.
        let crosses = |face: u32| {
            let t = self.faces[face as usize].map(|x| if x == rename.0 { rename.1 } else { x });
            let q = t.map(|x| self.pos[x as usize]);
            let (qlo, qhi) = (q[0].min(q[1]).min(q[2]), q[0].max(q[1]).max(q[2]));
            if !(qlo.cmple(bbox.max()).all() && bbox.min().cmple(qhi).all()) {
                return false;
            }
            new.iter().any(|(_, ids, p)| {
                let (plo, phi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
                qlo.cmple(phi).all() && plo.cmple(qhi).all() && crate::measure::faces_meet(*ids, *p, t, q)
            })
        };
        let candidate =
            |face: u32| self.face_alive[face as usize] && !removed.contains(&face) && !new.iter().any(|m| m.0 == face);
        let mut hit = false;
        self.boxes.query(&bbox, |face| {
            if !hit && candidate(face) && crosses(face) {
                hit = true;
            }
        });
        hit
    }

    /// Whether splitting the edge of corner `c` at `at` would make one of the
    /// four new faces cross a face of the neighbourhood (exact predicates).
    pub(super) fn split_intersects(&self, c: u32, at: DVec3) -> bool {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        if g == NONE {
            return false;
        }
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        let [v0, v1, v2] = [self.faces[f][k], self.faces[f][(k + 1) % 3], self.faces[f][(k + 2) % 3]];
        let w = self.faces[f2][(k2 + 2) % 3];
        // The new vertex's id-to-be: no face holds it yet.
        let m = self.pos.len() as u32;
        let p = |v: u32| if v == m { at } else { self.pos[v as usize] };
        let new = [(f, [v0, m, v2]), (f, [m, v1, v2]), (f2, [v1, m, w]), (f2, [m, v0, w])]
            .map(|(face, ids)| (face as u32, ids, ids.map(p)));
        self.faces_intersect(&new, &[], (NONE, NONE))
    }

    /// Whether the faces around the collapsed vertex, placed at `at`, would
    /// meet a face of the neighbourhood or each other where they should not
    /// ([`crate::measure::faces_meet`]).
    pub(super) fn collapse_intersects(&self, a: u32, b: u32, removed: [u32; 2], at: DVec3) -> bool {
        let mut moved_faces: Vec<(u32, [u32; 3], [DVec3; 3])> = Vec::new();
        for v in [a, b] {
            self.for_each_outgoing(v, |e| {
                let face = e / 3;
                if removed.contains(&face) || moved_faces.iter().any(|m| m.0 == face) {
                    return;
                }
                let t = self.faces[face as usize];
                let ids = t.map(|x| if x == b { a } else { x });
                let p = t.map(|x| if x == a || x == b { at } else { self.pos[x as usize] });
                moved_faces.push((face, ids, p));
            });
        }
        self.faces_intersect(&moved_faces, &removed, (b, a))
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use crate::{measure, primitives};
    use spacewarp::blend::Sweeper;
    use spacewarp::math::screw::AffineLog;
    use spacewarp::tool::{Field, Tool};

    /// A vertex of a thin pancake's bottom sheet, pushed up by a tool smaller
    /// than the faces, goes through the top sheet's face above it when that
    /// face stays flat (its corners lie where the tool barely reaches): the
    /// smooth map lifts both sheets alike and does not fold, the flat faces
    /// do. The move is undone, the crossing faces are split, and it is made
    /// again until the surface follows.
    #[test]
    fn a_move_that_makes_flat_faces_cross_is_redone_on_split_faces() {
        let ball = primitives::icosphere(1.0, 2);
        // Tilted first: the icosphere is symmetric across z = 0, which would
        // put a top vertex above every bottom one.
        let tilt = glam::DQuat::from_rotation_x(0.3);
        let flat = Mesh::new(
            ball.positions().iter().map(|p| (tilt * *p) * DVec3::new(1.0, 1.0, 0.03)).collect(),
            ball.faces().to_vec(),
        )
        .unwrap();
        let longest = measure::edge_lengths(&flat).unwrap().2;
        let params = AdaptiveParams::new(longest * 1.01);
        // The bottom vertex near the middle farthest, across, from the top's vertices.
        let ps = flat.positions();
        let across = |p: DVec3| {
            ps.iter()
                .filter(|q| q.z > 0.0)
                .map(|q| (q.truncate() - p.truncate()).length())
                .fold(f64::INFINITY, f64::min)
        };
        let bottom = ps
            .iter()
            .copied()
            .filter(|p| p.z < 0.0 && p.truncate().length() < 0.5)
            .max_by(|a, b| across(*a).total_cmp(&across(*b)))
            .unwrap();
        assert!(across(bottom) > 0.08, "{}", across(bottom));
        let field = Field::new(Tool::ball(bottom, 0.02).unwrap(), 0.04).unwrap();
        let push = Sweeper::new(field, AffineLog::translation(DVec3::new(0.0, 0.0, 0.15)), None, false).unwrap();
        // The move alone, on the flat faces: they cross.
        let moved =
            Mesh::new(flat.positions().iter().map(|p| push.apply(*p)).collect(), flat.faces().to_vec()).unwrap();
        assert!(measure::self_intersections(&moved) > 0);
        let mut surface = AdaptiveMesh::new(&flat, params).unwrap();
        let stats = surface.deform(&push);
        assert!(stats.redone_moves > 0, "{stats:?}");
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0, "{stats:?}");
    }

    /// A step that pushes one ball into another (a map that folds between
    /// them, so that no refinement can resolve it): the faces that would
    /// cross are held back short of their move, the surface stays free of
    /// crossings, and away from the contact it follows the map exactly.
    #[test]
    fn a_move_that_pushes_one_shape_into_another_is_held_back() {
        /// Translates the ball of radius 1.02 about `centre` by `by`, and
        /// nothing beyond 1.09 (a smooth step between).
        #[derive(Debug)]
        struct Push {
            centre: DVec3,
            by: DVec3,
        }
        impl Deformation for Push {
            fn apply(&self, p: DVec3) -> DVec3 {
                let s = (((p - self.centre).length() - 1.02) / 0.07).clamp(0.0, 1.0);
                p + self.by * (1.0 - s * s * (3.0 - 2.0 * s))
            }
            fn support(&self) -> Option<Aabb> {
                None
            }
        }
        let ball = primitives::icosphere(1.0, 2);
        let (left, right) = (DVec3::new(-1.05, 0.0, 0.0), DVec3::new(1.05, 0.0, 0.0));
        let mut pos: Vec<DVec3> = ball.positions().iter().map(|p| *p + left).collect();
        pos.extend(ball.positions().iter().map(|p| *p + right));
        let n = ball.vertex_count() as u32;
        let mut faces = ball.faces().to_vec();
        faces.extend(ball.faces().iter().map(|t| t.map(|v| v + n)));
        let two = Mesh::new(pos, faces).unwrap();
        let push = Push { centre: left, by: DVec3::new(0.3, 0.0, 0.0) };
        // The move alone drives the left ball 0.2 into the right one.
        let moved = Mesh::new(two.positions().iter().map(|p| push.apply(*p)).collect(), two.faces().to_vec()).unwrap();
        assert!(measure::self_intersections(&moved) > 0);
        let longest = measure::edge_lengths(&two).unwrap().2;
        let mut surface = AdaptiveMesh::new(&two, AdaptiveParams::new(longest * 1.01)).unwrap();
        let stats = surface.step(&push);
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0, "{stats:?}");
        assert!(stats.held > 0, "{stats:?}");
        // The far side of the left ball went the whole way, the right ball
        // stayed, and the left ball's front stopped short of the right one.
        let (mut far, mut stopped) = (0, 0);
        for (i, &from) in two.positions().iter().enumerate() {
            if !surface.vertex_alive[i] {
                continue;
            }
            let p = &surface.pos[i];
            if from.x < left.x - 0.5 && (from - left).length() < 1.001 {
                assert_eq!(*p, push.apply(from), "vertex {i} at {from}");
                far += 1;
            }
            if (push.apply(from) - right).length() < 0.99 {
                let r = (*p - right).length();
                assert!(r > 1.0 - longest / 20.0, "vertex {i} at {from} went {r} from the right ball's centre");
                stopped += 1;
            }
        }
        assert!(far > 10 && stopped > 0, "{far} {stopped}");
        // Edges at the held vertices, stretched between them and the moved
        // ones, are split at their middles: every edge within [L_min/20, L_max].
        let p = surface.params;
        for l in surface.edge_lengths(None) {
            assert!((p.edge_min / 20.0..=p.edge_max * (1.0 + 1e-9)).contains(&l), "an edge of {l}");
        }
        // The right ball is only remeshed: its vertices stay on its sphere,
        // to the fictitious curves' L_max/20.
        for p in (n as usize..2 * n as usize).filter(|&i| surface.vertex_alive[i]).map(|i| surface.pos[i]) {
            let r = (p - right).length();
            assert!((r - 1.0).abs() < longest / 20.0, "{p} is {r} from the right ball's centre");
        }
    }

    /// An edge from a held vertex to one the step moved is not f of an edge
    /// before it: refinement splits it at its middle. (At f of its curve
    /// point the new vertex lands by the moved end, which reads as a jump of
    /// the map, and the edge stayed long: the soak test's coarse session
    /// with seed 3, gesture 86, an edge of 1.9 L_max.)
    #[test]
    fn an_edge_stretched_by_a_held_vertex_is_split() {
        #[derive(Debug)]
        struct Shift(DVec3);
        impl Deformation for Shift {
            fn apply(&self, p: DVec3) -> DVec3 {
                p + self.0
            }
            fn support(&self) -> Option<Aabb> {
                None
            }
        }
        let ball = primitives::icosphere(1.0, 2);
        let longest = measure::edge_lengths(&ball).unwrap().2;
        let mut surface = AdaptiveMesh::new(&ball, AdaptiveParams::new(longest * 1.01)).unwrap();
        let shift = Shift(DVec3::new(0.5, 0.2, 0.0));
        // The step's move, with vertex 0 held where it was.
        let all: Vec<u32> = (0..ball.vertex_count() as u32).collect();
        surface.move_vertices(&shift, &all);
        let i = 0;
        surface.grid.moved(0, surface.pos[i], surface.prev_pos[i]);
        (surface.pos[i], surface.nrm[i]) = (surface.prev_pos[i], surface.prev_nrm[i]);
        surface.held.insert(0);
        assert!(surface.edge_lengths(None).iter().any(|&l| l > 1.5 * surface.params.edge_max));
        assert!(surface.refine(&shift, &all) > 0);
        let most = surface.edge_lengths(None).into_iter().fold(0.0, f64::max);
        assert!(most <= surface.params.edge_max, "an edge of {most} is left");
    }
}
