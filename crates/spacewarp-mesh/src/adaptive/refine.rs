//! Refinement: the splits of a step (survey §3.2).
//!
//! * **Split** the edges around the moved vertices that the criteria of
//!   `geometry.rs` call too long, too bent or too far from their curve, and
//!   the edges those splits make. Where the four new faces would cross a face
//!   nearby (another sheet within the curve's bulge: a fold, or a second
//!   shape), the edge is split at its middle instead, which leaves the
//!   surface where it is; a split that would cross even there is not made.
//!   Beyond the survey: in the soak test's sessions most of the faces that
//!   crossed were made by refinement, not by the steps' moves.
//! * **Split before the move**, beyond the survey: an edge of the support
//!   longer than L_max over which the step is far from affine (its middle's
//!   image more than L_max/20 from the middle of its ends' images) is split
//!   first, along Rivara's longest-edge path, so that large faces are not
//!   bent by a move they cannot follow (the soak test's coarse sessions
//!   found moves that made faces cross with no split or collapse involved).
//! * **Budgets**: one step's splits may make at most
//!   [`AdaptiveParams::step_faces`] faces, and the surface have at most
//!   [`AdaptiveParams::max_faces`]; past either the step is refused
//!   ([`Stopped::Budget`]).

use super::*;
use std::ops::ControlFlow;

impl AdaptiveMesh {
    /// Splits the too-long edges around `touched`, and the edges the splits make.
    pub(super) fn refine(&mut self, f: &dyn Deformation, touched: &[u32]) -> usize {
        let support = f.support();
        // Longest edge first (Rivara's longest-edge bisection: splitting a
        // triangle across its longest side keeps its angles bounded). In any
        // other order a coarse mesh grows fans of slivers around the far ends of
        // its long edges, whose valence, and the cost, explode.
        let key = |m: &Self, c: u32| {
            let (a, b) = m.edge(c);
            ((m.pos[a as usize] - m.pos[b as usize]).length().to_bits(), c)
        };
        let mut queue: std::collections::BinaryHeap<(u64, u32)> =
            self.edges_around(touched).into_iter().map(|c| key(self, c)).collect();
        let mut splits = 0;
        let limit = 64 * (queue.len() + 16);
        while let Some((_, c)) = queue.pop() {
            if !self.face_alive[(c / 3) as usize] {
                continue;
            }
            let (a, b) = self.edge(c);
            if !self.touches_support(support.as_ref(), c) || !self.should_split(a as usize, b as usize) {
                continue;
            }
            let (mut pre, mut pre_n, mut post, mut post_n) = self.new_vertex(f, a as usize, b as usize);
            if let Some(why) = self.unresolved(a, b, post) {
                self.undefined = true;
                self.beyond = Some(why);
                break;
            }
            if self.would_be_tiny(c, post) || self.straddles_a_jump(a as usize, b as usize, post) {
                continue;
            }
            if self.over_budget() {
                break;
            }
            if self.split_intersects(c, post) {
                // The image of the curve's point would cross a nearby sheet
                // (a fold narrower than the faces' sag): split at the edge's
                // middle, which leaves the surface where it is.
                let (i, j) = (a as usize, b as usize);
                (pre, pre_n) = middle(&self.prev_pos, &self.prev_nrm, i, j);
                (post, post_n) = middle(&self.pos, &self.nrm, i, j);
                if self.split_intersects(c, post) {
                    // Two faces around one vertex already overlap there (a
                    // crossing the vertex hides): halving them would show it.
                    continue;
                }
            }
            let m = self.push_vertex(pre, pre_n, post, post_n);
            if self.is_held(a as usize) || self.is_held(b as usize) {
                self.held.insert(m);
            }
            self.split(c, m);
            splits += 1;
            if splits > limit {
                break;
            }
            let mut around = Vec::new();
            self.for_each_outgoing(m, |e| around.push(e));
            for v in self.ring(m) {
                self.for_each_outgoing(v, |e| around.push(e));
            }
            queue.extend(around.into_iter().map(|c| key(self, c)));
        }
        splits
    }

    /// Before the move: splits the long edges of the support over which f is
    /// far from affine, so that the moved faces follow the image of the
    /// surface.
    ///
    /// A step moves only the vertices, and a face keeps its plane between
    /// them: where f bends the space across a large face (a coarse region
    /// under a tool that turns or swirls), the moved faces can cross one
    /// another though the smooth map folds nothing, and no split after the
    /// move can undo it. So an edge (a, b) of the support longer than L_max,
    /// which refinement would split after the move anyway, is split first,
    /// on its fictitious curve (Rivara's longest-edge path from it), when f
    /// at its middle m is farther than L_max/20 (the faces' tolerance to the
    /// surface) from the middle of the images of its ends:
    /// |f(m) − (f(a) + f(b))/2| ≈ |D²f(b − a, b − a)|/8. Its new vertex is
    /// then where the split after the move would have put it, f of the same
    /// point of the curve. Shorter edges are left to the move: splitting them
    /// would make edges below L_min that the collapses after the move undo,
    /// at every step. An affine step (a rigid tool's inside) splits nothing
    /// here. Beyond the survey, which moves the vertices first.
    pub(super) fn refine_before_move(&mut self, f: &dyn Deformation, touched: &[u32]) -> usize {
        let support = f.support();
        let tolerance = self.params.edge_max / 20.0;
        let mut image: FxHashMap<u32, DVec3> = FxHashMap::default();
        let key = |m: &Self, c: u32| {
            let (a, b) = m.edge(c);
            ((m.pos[a as usize] - m.pos[b as usize]).length().to_bits(), c)
        };
        let mut queue: std::collections::BinaryHeap<(u64, u32)> =
            self.edges_around(touched).into_iter().map(|c| key(self, c)).collect();
        let limit = 16 * (queue.len() + 16);
        let mut splits = 0;
        while let Some((_, c)) = queue.pop() {
            if !self.face_alive[(c / 3) as usize] || self.twin[c as usize] == NONE {
                continue;
            }
            let (a, b) = self.edge(c);
            let (pa, pb) = (self.pos[a as usize], self.pos[b as usize]);
            if (pa - pb).length() <= self.params.edge_max || !self.in_support(support.as_ref(), a, b) {
                continue;
            }
            let mut at = |v: u32, p: DVec3| *image.entry(v).or_insert_with(|| f.apply(p));
            let (fa, fb) = (at(a, pa), at(b, pb));
            let mid = 0.5 * (pa + pb);
            if (f.apply(mid) - 0.5 * (fa + fb)).length() <= tolerance {
                continue;
            }
            // Rivara's longest-edge propagation: the edge split is the longest
            // of its two faces (the first along the path of longest edges from
            // c that is), so that no face is cut across a short side into a
            // sliver, which the move could turn over.
            let e = self.longest_edge_path(c);
            // Before the move the two states agree: the curve is the current one.
            let m = match self.split_before_move(e) {
                ControlFlow::Break(()) => break,
                ControlFlow::Continue(None) => continue,
                ControlFlow::Continue(Some(m)) => m,
            };
            splits += 1;
            if splits > limit {
                break;
            }
            // The faces around m: their edges at m, and opposite it the
            // edges of the split faces (c among them if it was one).
            let mut around = Vec::new();
            self.for_each_outgoing(m, |e| around.extend([0, 1, 2].map(|k| 3 * (e / 3) + k)));
            // c itself where the path led away from its faces.
            around.push(c);
            queue.extend(around.into_iter().map(|c| key(self, c)));
        }
        splits
    }

    /// Splits the edge of corner `e` before the move, at
    /// [`Self::split_point_before_move`] (both states agree there): the new
    /// vertex, `None` where the edge has no such point, `Break` past a budget.
    fn split_before_move(&mut self, e: u32) -> ControlFlow<(), Option<u32>> {
        let Some((pre, pre_n)) = self.split_point_before_move(e) else { return ControlFlow::Continue(None) };
        if self.over_budget() {
            return ControlFlow::Break(());
        }
        let m = self.push_vertex(pre, pre_n, pre, pre_n);
        self.split(e, m);
        ControlFlow::Continue(Some(m))
    }

    /// Splits the longest edge of each of the `faces` (along Rivara's
    /// longest-edge path) before the move of `f`, where it is in the support,
    /// at [`Self::split_point_before_move`]; the number split.
    pub(super) fn split_faces(&mut self, f: &dyn Deformation, faces: &[u32]) -> usize {
        let support = f.support();
        let mut splits = 0;
        for &face in faces {
            if !self.face_alive[face as usize] {
                continue;
            }
            let length = |c: u32| {
                let (a, b) = self.edge(c);
                (self.pos[a as usize] - self.pos[b as usize]).length_squared()
            };
            let c = (3 * face..3 * face + 3).fold(3 * face, |best, c| if length(c) > length(best) { c } else { best });
            let e = self.longest_edge_path(c);
            let (a, b) = self.edge(e);
            if self.twin[e as usize] == NONE || !self.in_support(support.as_ref(), a, b) {
                continue;
            }
            match self.split_before_move(e) {
                ControlFlow::Break(()) => break,
                ControlFlow::Continue(None) => continue,
                ControlFlow::Continue(Some(_)) => splits += 1,
            }
        }
        splits
    }

    /// Where to split the edge of corner `c` before a move (the two states
    /// agree): its fictitious curve's point, or its middle where the four new
    /// faces would cross a face nearby from there (as [`Self::refine`] does
    /// after the move); none where even that would cross or make an edge
    /// below L_min/20.
    pub(super) fn split_point_before_move(&self, c: u32) -> Option<(DVec3, DVec3)> {
        let (a, b) = self.edge(c);
        let (i, j) = (a as usize, b as usize);
        let (pre, pre_n) = self.curve_point(i, j);
        if self.would_be_tiny(c, pre) {
            return None;
        }
        if !self.split_intersects(c, pre) {
            return Some((pre, pre_n));
        }
        let (mid, mid_n) = middle(&self.pos, &self.nrm, i, j);
        (!self.would_be_tiny(c, mid) && !self.split_intersects(c, mid)).then_some((mid, mid_n))
    }

    /// The end of the longest-edge path from the edge of corner `c`: the first
    /// edge along it that is the longest of both its faces.
    pub(super) fn longest_edge_path(&self, mut c: u32) -> u32 {
        let length = |c: u32| {
            let (a, b) = self.edge(c);
            (self.pos[a as usize] - self.pos[b as usize]).length_squared()
        };
        for _ in 0..64 {
            let t = self.twin[c as usize];
            let corners = [c, t].into_iter().filter(|&x| x != NONE).flat_map(|x| {
                let face = 3 * (x / 3);
                [face, face + 1, face + 2]
            });
            let longest = corners.fold(c, |best, x| if length(x) > length(best) { x } else { best });
            if longest == c || longest == t {
                return c;
            }
            c = longest;
        }
        c
    }

    /// Whether one more split would pass a budget ([`AdaptiveParams::step_faces`],
    /// [`AdaptiveParams::max_faces`]); if so the surface stops
    /// ([`Stopped::Budget`]) and the step is refused.
    pub(super) fn over_budget(&mut self) -> bool {
        let over = if self.made + 2 > self.params.step_faces {
            Some(("step_faces", self.params.step_faces))
        } else if self.live_faces + 2 > self.params.max_faces {
            Some(("max_faces", self.params.max_faces))
        } else {
            None
        };
        if let Some((field, limit)) = over {
            self.undefined = true;
            self.beyond = Some(Stopped::Budget { field, limit });
        }
        over.is_some() || self.undefined
    }

    /// Whether the edge (a, b) is in the step's support: an end lies inside it,
    /// before or after the step. Only those are split or collapsed (§3.2), so
    /// that a step's cost follows its support even on a mesh whose edges are all
    /// longer than L_max.
    pub(super) fn in_support(&self, support: Option<&Aabb>, a: u32, b: u32) -> bool {
        support.is_none_or(|s| {
            [a, b].iter().any(|&v| s.contains(self.pos[v as usize]) || s.contains(self.prev_pos[v as usize]))
        })
    }

    /// Whether splitting the edge of corner `c` at `at` for its curvature would
    /// make an edge to an opposite vertex below L_min/20 (a needle split across
    /// its long side): such a split is left out. Edges longer than L_max are
    /// always split.
    pub(super) fn would_be_tiny(&self, c: u32, at: DVec3) -> bool {
        let (a, b) = self.edge(c);
        if (self.pos[a as usize] - self.pos[b as usize]).length() > self.params.edge_max {
            return false;
        }
        let opposite = |c: u32| self.faces[(c / 3) as usize][((c % 3 + 2) % 3) as usize];
        let t = self.twin[c as usize];
        let near = |v: u32| (self.pos[v as usize] - at).length() < self.params.edge_min / 20.0;
        near(opposite(c)) || (t != NONE && near(opposite(t)))
    }

    /// Whether the edge (a, b), split at the image `at` of its middle, lies
    /// across a discontinuity of the map (an FFD lattice that cuts the
    /// shape): its middle lands next to one of its ends. For a continuous map each half of an edge has about half its
    /// image's length; across a jump one half keeps all of it, and splitting
    /// again would never end (the image stays long, however short the edge
    /// before the step; this step or the next ones would split it without end).
    pub(super) fn straddles_a_jump(&self, a: usize, b: usize, at: DVec3) -> bool {
        let after = (self.pos[a] - self.pos[b]).length();
        let longer_half = (self.pos[a] - at).length().max((self.pos[b] - at).length());
        longer_half > 0.9 * after
    }

    /// Whether the edge of corner `c` lies on a face with a vertex in the
    /// step's support: refinement may split it. (An edge with an end in the
    /// support is not enough: a face with one vertex inside could then never
    /// have its far, longest edge split, and its other edges would be split
    /// over and over into a fan of slivers around the far vertices.)
    pub(super) fn touches_support(&self, support: Option<&Aabb>, c: u32) -> bool {
        let (a, b) = self.edge(c);
        if self.in_support(support, a, b) {
            return true;
        }
        let opposite = |c: u32| self.faces[(c / 3) as usize][((c % 3 + 2) % 3) as usize];
        let x = opposite(c);
        let t = self.twin[c as usize];
        let y = if t == NONE { x } else { opposite(t) };
        self.in_support(support, x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::super::*;
    use crate::{measure, primitives};
    use spacewarp::blend::{Sweeper, SwirlMethod, SwirlingSweeper};
    use spacewarp::math::screw::AffineLog;
    use spacewarp::tool::{Field, Tool};

    /// The new vertex of a split goes on the curve through the edge's ends,
    /// which bulges past the faces; where another sheet lies in that bulge
    /// the split is made at the edge's middle instead, and nothing crosses.
    #[test]
    fn a_split_beside_another_sheet_stays_off_it() {
        // A level-0 icosphere (edges 1.05, chords' middles at radius 0.85)
        // and a small ball straddling the unit sphere over one edge's middle,
        // clear of the faces before the step.
        let big = primitives::icosphere(1.0, 0);
        let [a, b, _] = big.faces()[0];
        let (pa, pb) = (big.positions()[a as usize], big.positions()[b as usize]);
        let dir = (0.5 * (pa + pb)).normalize();
        let ball = primitives::icosphere(0.05, 1);
        let mut pos = big.positions().to_vec();
        let first = pos.len() as u32;
        pos.extend(ball.positions().iter().map(|p| *p + dir * 0.97));
        let mut faces = big.faces().to_vec();
        faces.extend(ball.faces().iter().map(|t| t.map(|v| v + first)));
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        assert_eq!(measure::self_intersections(&mesh), 0);
        let params = AdaptiveParams::new(0.8);
        let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
        // The support holds a but not the ball.
        let stats = surface.step(&Still(Aabb::cube(pa, 0.3)));
        assert!(stats.splits > 0);
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0);
        // Away from the ball the new vertices lie on the curves, past the
        // chords' middles.
        let curved =
            out.positions()[first as usize + ball.vertex_count()..].iter().filter(|p| p.length() > 0.95).count();
        assert!(curved > 4, "{curved}");
    }

    /// Before its move, a step that bends space across the coarse faces of a
    /// level-1 icosphere has its edges split until f is within L_max/20 of
    /// affine along each (or the edge is no longer than L_max); the surface stays
    /// where it was, valid, and its faces keep angles that longest-edge
    /// bisection bounds.
    #[test]
    fn a_bending_step_is_refined_before_its_move() {
        let sphere = primitives::icosphere(1.0, 1);
        let params = AdaptiveParams::new(0.1);
        let mut surface = AdaptiveMesh::new(&sphere, params).unwrap();
        let at = sphere.positions()[0];
        let pull = SwirlingSweeper::new(at, at * 0.4, 0.9, 8, SwirlMethod::Split, None).unwrap();
        let step = pull.as_stepped().and_then(|s| s.step(0)).unwrap();
        let touched = surface.in_step_support(step);
        let splits = surface.refine_before_move(step, &touched);
        assert!(splits > 20, "{splits}");
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0);
        let support = step.support();
        let mut checked = 0;
        let around = surface.in_step_support(step);
        for c in surface.edges_around(&around) {
            let (a, b) = surface.edge(c);
            let (pa, pb) = (surface.pos[a as usize], surface.pos[b as usize]);
            if (pa - pb).length() <= params.edge_max || !surface.in_support(support.as_ref(), a, b) {
                continue;
            }
            let bend = (step.apply(0.5 * (pa + pb)) - 0.5 * (step.apply(pa) + step.apply(pb))).length();
            assert!(bend <= params.edge_max / 20.0, "edge ({a}, {b}): f is {bend} from affine");
            checked += 1;
        }
        assert!(checked > 20, "{checked}");
        // The icosphere's faces have angles of 55° to 65°; longest-edge
        // bisection keeps them above half the smallest (the new vertices lie
        // on curves, a little off the chords).
        let smallest = (0..surface.faces.len())
            .filter(|&f| surface.face_alive[f])
            .map(|f| min_angle(surface.faces[f].map(|v| surface.pos[v as usize])))
            .fold(f64::INFINITY, f64::min);
        assert!(smallest.to_degrees() > 25.0, "{}", smallest.to_degrees());
    }

    /// A step that moves every vertex rigidly (inside a large tool) splits
    /// nothing before its move.
    #[test]
    fn a_rigid_step_splits_nothing_before_its_move() {
        let sphere = primitives::icosphere(1.0, 1);
        let mut surface = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.1)).unwrap();
        let field = Field::new(Tool::ball(DVec3::ZERO, 2.0).unwrap(), 1.0).unwrap();
        let turn = Sweeper::new(field, AffineLog::rotation(DVec3::ZERO, DVec3::Z, 1.0), None, false).unwrap();
        let step = turn.as_stepped().and_then(|s| s.step(0)).unwrap();
        let touched = surface.in_step_support(step);
        assert_eq!(touched.len(), sphere.vertex_count());
        assert_eq!(surface.refine_before_move(step, &touched), 0);
    }

    /// A step past `step_faces` or `max_faces` is refused, naming the
    /// budget, and the faces it made stay within it; the same step within
    /// the budgets is followed.
    #[test]
    fn a_step_past_a_budget_is_refused() {
        let sphere = crate::primitives::icosphere(1.0, 2);
        let base = AdaptiveParams::new(0.2);
        let full = {
            let mut am = AdaptiveMesh::new(&sphere, base).unwrap();
            let stats = am.step(&twist(360.0));
            assert_eq!(am.stopped(), None);
            assert_eq!(am.check_indices(), Ok(()));
            (stats.splits, am.face_count())
        };
        assert!(full.0 > 100, "{full:?}");
        let faces = sphere.faces().len();
        for (params, field, limit) in [
            (AdaptiveParams { step_faces: 64, ..base }, "step_faces", 64),
            (AdaptiveParams { max_faces: faces + 50, ..base }, "max_faces", faces + 50),
        ] {
            let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
            am.step(&twist(360.0));
            assert_eq!(am.stopped(), Some(Stopped::Budget { field, limit }));
            assert!(am.face_count() <= faces + 64, "{}", am.face_count());
            let mut runner = crate::run::Runner::new(sphere.clone(), Some(params));
            let err = runner.space(&twist(360.0)).unwrap_err();
            assert!(err.to_string().contains(&format!("`adaptive.{field}` = {limit}")), "{err}");
            assert_eq!(runner.mesh().positions(), sphere.positions(), "the mesh is kept");
        }
        // (Its faces peak before the collapses: at most two a split.)
        let roomy = AdaptiveParams { step_faces: 2 * full.0, max_faces: faces + 2 * full.0, ..base };
        let mut am = AdaptiveMesh::new(&sphere, roomy).unwrap();
        am.step(&twist(360.0));
        assert_eq!(am.stopped(), None);
        assert_eq!(am.face_count(), full.1);
    }

    #[test]
    fn a_long_pull_is_refined_and_stays_manifold() {
        let sphere = primitives::icosphere(1.0, 3);
        let before = sphere.faces().len();
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.15)).unwrap();
        let f = SwirlingSweeper::new(DVec3::Z, DVec3::new(0.0, 0.0, 1.5), 0.4, 8, SwirlMethod::Split, None).unwrap();
        let stats = am.deform(&f);
        assert!(stats.splits > 100, "{stats:?}");
        assert!(am.face_count() > before);
        invariants(&am, None).unwrap();
        let longest = am.edge_lengths(None).into_iter().fold(0.0, f64::max);
        assert!(longest <= 0.15 + 1e-9 || longest <= sphere_edge_max(&sphere), "longest edge {longest}");
    }

    /// An FFD lattice narrower than the sphere moves the part inside and leaves
    /// the rest: the map jumps at the lattice's sides. An edge across the jump
    /// whose middle lands at one of its ends is left long (no refinement can
    /// close a gap) instead of being split without end (36 865 splits, the
    /// step's cap, and 8 GB before).
    #[test]
    fn a_lattice_that_cuts_the_sphere_refines_a_little_and_stops() {
        let recipe =
            spacewarp::recipe::Recipe::from_toml(include_str!("../../../../examples/recipes/ffd.toml")).unwrap();
        let sphere = crate::primitives::icosphere(1.0, 3);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.2)).unwrap();
        let stats = am.deform(&recipe.build().unwrap());
        // The surface stays closed and of genus 0; it may cross itself, as the
        // jump makes it do without the adaptive surface too.
        let m = am.to_mesh();
        let t = m.topology();
        assert!(t.is_closed() && t.is_manifold(&m));
        assert_eq!(m.vertex_count() as i64 - t.edge_count() as i64 + m.faces().len() as i64, 2);
        let n = m.vertex_count();
        assert!(stats.splits > 0, "the lattice's inside is refined");
        assert!(
            n < 4 * sphere.vertex_count(),
            "{} → {n} vertices after {} splits",
            sphere.vertex_count(),
            stats.splits
        );
    }
}
