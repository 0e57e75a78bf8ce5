//! The driver: one step f_k, pass by pass (the module doc of `adaptive`
//! lists them), and the conditions that stop the refinement.
//!
//! **Stop**: a step that leaves a vertex not finite, takes one beyond
//! 2³⁰ L_max of the origin (the grid's reach), lengthens an edge past
//! 1024 L_max, or takes the middle of an edge farther from its ends than a
//! split could follow, ends the refinement: from then on the surface is only
//! moved, and [`AdaptiveMesh::stopped`] says why.

use super::*;

impl AdaptiveMesh {
    /// Applies a deformation: step by step if it is stepped; else as equal
    /// substeps where it can be split into them and would carry a point
    /// farther than [`AdaptiveParams::travel_max`] (at most [`MAX_SUBSTEPS`]);
    /// else as one step.
    pub fn deform(&mut self, d: &dyn Deformation) -> AdaptiveStats {
        let mut stats = AdaptiveStats::default();
        match d.as_stepped() {
            Some(s) => {
                for k in 0..s.step_count() {
                    if let Some(step) = s.step(k) {
                        stats += self.deform(step);
                    }
                }
            }
            None => match self.substeps(d) {
                Some((s, g)) => {
                    for _ in 0..s {
                        stats += self.step(&*g);
                    }
                }
                None => stats += self.step(d),
            },
        }
        stats
    }

    /// The substeps `d` is taken in, where there are several: the region is
    /// the support, or the surface's box where `d` moves all of space.
    fn substeps(&self, d: &dyn Deformation) -> Option<(usize, Box<dyn Deformation>)> {
        let region = match d.support() {
            Some(b) => b,
            None => {
                Aabb::from_points(self.pos.iter().zip(&self.vertex_alive).filter(|(_, &alive)| alive).map(|(p, _)| *p))?
            }
        };
        let (s, g) = d.substeps(&region, self.params.travel_max)?;
        (2..=MAX_SUBSTEPS).contains(&s).then_some((s, g))
    }

    /// One step f_k: move the vertices in its support, then split and collapse.
    pub fn step(&mut self, f: &dyn Deformation) -> AdaptiveStats {
        self.held.clear();
        self.made = 0;
        let mut touched = self.in_step_support(f);
        if self.undefined {
            self.move_vertices(f, &touched);
            return AdaptiveStats { steps: 1, moved: touched.len(), ..AdaptiveStats::default() };
        }
        let before = self.pos.len();
        let mut presplits = self.refine_before_move(f, &touched);
        touched.extend((before..self.pos.len()).map(|v| v as u32));
        // The smooth map does not fold, but flat faces that cannot follow it
        // may pass through a sheet nearby: such a move is undone, the faces
        // it made cross are split, and it is made again (a few rounds).
        let (mut redone, mut held) = (0, 0);
        loop {
            self.move_vertices(f, &touched);
            if touched.iter().any(|&v| !self.pos[v as usize].is_finite()) {
                self.undefined = true;
                return AdaptiveStats { steps: 1, moved: touched.len(), splits: presplits, ..AdaptiveStats::default() };
            }
            if let Some(why) = self.beyond_reach(&touched).or_else(|| self.first_unresolved(f, &touched)) {
                self.undefined = true;
                self.beyond = Some(why);
                return AdaptiveStats { steps: 1, moved: touched.len(), splits: presplits, ..AdaptiveStats::default() };
            }
            let crossing = self.crossing_faces(&touched);
            if crossing.is_empty() {
                break;
            }
            if redone == MOVE_ROUNDS {
                held = self.hold_back(&crossing);
                break;
            }
            self.undo_move(&touched);
            let before = self.pos.len();
            let splits = self.split_faces(f, &crossing);
            if splits == 0 {
                // The same move again: the long faces are those found after it.
                self.move_vertices(f, &touched);
                held = self.hold_back(&crossing);
                break;
            }
            presplits += splits;
            touched.extend((before..self.pos.len()).map(|v| v as u32));
            redone += 1;
        }
        let mut stats =
            AdaptiveStats { steps: 1, moved: touched.len(), redone_moves: redone, held, ..AdaptiveStats::default() };
        let before = self.pos.len();
        stats.splits = presplits + self.refine(f, &touched);
        if self.undefined {
            // Past a budget, or a motion the surface cannot follow: the step
            // is refused ([`Self::stopped`]), its surface dropped.
            return stats;
        }
        let mut around: Vec<u32> = touched.clone();
        around.extend((before..self.pos.len()).map(|v| v as u32));
        let mut refused = Vec::new();
        stats.collapses = self.decimate(f, &around, &mut refused, &mut stats.flips);
        stats.flips += self.flip_slivers(&around);
        // Edges below L_min/20 whose collapse was refused (a degenerate face
        // beside them would turn over) may go once flips have reshaped their
        // neighbourhood: a few more rounds there alone.
        for _ in 0..3 {
            refused.retain(|&v| self.vertex_alive[v as usize]);
            if refused.is_empty() {
                break;
            }
            let again = std::mem::take(&mut refused);
            let mut flips = 0;
            let collapses = self.decimate(f, &again, &mut refused, &mut flips);
            let mut near: Vec<u32> =
                again.iter().chain(&refused).copied().filter(|&v| self.vertex_alive[v as usize]).collect();
            near.sort_unstable();
            near.dedup();
            flips += self.flip_slivers(&near);
            stats.collapses += collapses;
            stats.flips += flips;
            if collapses + flips == 0 {
                break;
            }
        }
        refused.retain(|&v| self.vertex_alive[v as usize]);
        refused.sort_unstable();
        refused.dedup();
        stats.relaxed = self.relax_tiny(f, &refused);
        // Between steps the two states agree.
        around.append(&mut self.dirty);
        for &v in &around {
            let i = v as usize;
            self.prev_pos[i] = self.pos[i];
            self.prev_nrm[i] = self.nrm[i];
        }
        stats
    }

    /// The live vertices in the support of the step `f`, each once.
    pub(super) fn in_step_support(&self, f: &dyn Deformation) -> Vec<u32> {
        let mut touched = Vec::new();
        match f.support() {
            Some(b) => {
                self.grid.query(&b, &mut touched);
                touched.retain(|&v| b.contains(self.pos[v as usize]));
                touched.sort_unstable();
                touched.dedup();
            }
            None => touched.extend((0..self.pos.len() as u32).filter(|&v| self.vertex_alive[v as usize])),
        }
        touched
    }

    /// The first of the moved vertices (by their order in `touched`) that
    /// lies beyond [`MAX_REACH`] L_max of the origin, else the lowest-numbered
    /// end of an edge that the step lengthened beyond [`MAX_STRETCH`] L_max,
    /// if any. Such an edge's faces have boxes of a side over MAX_STRETCH/√3
    /// L_max: the face index, brought up to date by the move, lists them
    /// apart from the short ones.
    pub(super) fn beyond_reach(&self, touched: &[u32]) -> Option<Stopped> {
        let (far, long) = (MAX_REACH * self.params.edge_max, MAX_STRETCH * self.params.edge_max);
        if let Some(&v) = touched.par_iter().find_first(|&&v| self.pos[v as usize].abs().max_element() >= far) {
            return Some(Stopped::TooFar { vertex: v as usize, position: self.pos[v as usize], limit: far });
        }
        let stretched = |face: u32| {
            let t = self.faces[face as usize];
            (0..3).filter_map(move |k| {
                let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
                let after = (self.pos[a] - self.pos[b]).length();
                (after > long && after > (self.prev_pos[a] - self.prev_pos[b]).length()).then_some((a.min(b), after))
            })
        };
        let mut large = Vec::new();
        self.boxes.larger_than(0.5 * long, |f| large.push(f));
        let edges = large.into_iter().filter(|&f| self.face_alive[f as usize]).flat_map(stretched);
        edges.min_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1))).map(|(vertex, length)| Stopped::Stretched {
            vertex,
            length,
            limit: long,
        })
    }

    /// Whether the image `at` of the middle of the edge (a, b) lies more
    /// than twice the edge's image from one of its ends: a motion the surface
    /// cannot follow ([`Stopped::Unresolved`]). Edges shorter than L_max/20
    /// after the step are not judged (their middles' offsets are within the
    /// surface's tolerance).
    pub(super) fn unresolved(&self, a: u32, b: u32, at: DVec3) -> Option<Stopped> {
        let (pa, pb) = (self.pos[a as usize], self.pos[b as usize]);
        let length = (pa - pb).length();
        let reach = (at - pa).length().max((at - pb).length());
        (length > self.params.edge_max / 20.0 && reach > 2.0 * length).then_some(Stopped::Unresolved {
            vertex: a.min(b) as usize,
            length,
            reach,
        })
    }

    /// The first edge around the moved vertices that the step stretched (its
    /// image over L_max, or twice as long as before) and that the surface
    /// cannot follow ([`Self::unresolved`], with the image of the edge's
    /// middle before the step), if any: checked after the move, before the
    /// tests of crossing faces, which cost the square of the faces on a
    /// surface so scrambled.
    pub(super) fn first_unresolved(&mut self, f: &dyn Deformation, touched: &[u32]) -> Option<Stopped> {
        let edges = self.edges_around(touched);
        edges.par_iter().find_map_first(|&c| {
            let (a, b) = self.edge(c);
            let (i, j) = (a as usize, b as usize);
            let after = (self.pos[i] - self.pos[j]).length();
            let before = (self.prev_pos[i] - self.prev_pos[j]).length();
            if !(after > self.params.edge_max || after > 2.0 * before) {
                return None;
            }
            self.unresolved(a, b, f.apply(0.5 * (self.prev_pos[i] + self.prev_pos[j])))
        })
    }

    /// Why the surface stopped refining, if it did: the first vertex that
    /// a step left not finite, beyond the surface's reach or with an edge
    /// it cannot refine, numbered as in [`Self::to_mesh`].
    #[must_use]
    pub fn stopped(&self) -> Option<Stopped> {
        if !self.undefined {
            // Every non-finite position sets it (a move's, or a new vertex's).
            return None;
        }
        if let Some((vertex, position)) = self.first_non_finite() {
            return Some(Stopped::NonFinite { vertex, position });
        }
        let compact = |v: usize| self.vertex_alive[..v].iter().filter(|a| **a).count();
        self.beyond.map(|why| match why {
            Stopped::TooFar { vertex, position, limit } => Stopped::TooFar { vertex: compact(vertex), position, limit },
            Stopped::Stretched { vertex, length, limit } => {
                Stopped::Stretched { vertex: compact(vertex), length, limit }
            }
            Stopped::Unresolved { vertex, length, reach } => {
                Stopped::Unresolved { vertex: compact(vertex), length, reach }
            }
            other => other,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::super::*;

    /// A twist of 1.43·10¹⁰ degrees in one step scrambles every edge (its
    /// ends turned by random angles): no refinement follows it, and it is
    /// refused after the move, before any test of crossing faces (whose
    /// cost on such a surface is the square of its faces: it ran for ever).
    /// A twist of 720° in one step is followed.
    #[test]
    fn a_motion_no_surface_follows_is_refused_and_one_it_can_is_followed() {
        let sphere = crate::primitives::icosphere(1.0, 3);
        let params = AdaptiveParams::new(0.1);
        let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
        // (Its long edges are split before the move; nothing after it.)
        let stats = am.step(&twist(1.43e10));
        assert_eq!((stats.collapses, stats.flips), (0, 0), "{stats:?}");
        match am.stopped() {
            Some(Stopped::Unresolved { vertex, length, reach }) => {
                assert!(vertex < sphere.vertex_count() && length > 0.005 && reach > 2.0 * length);
            }
            other => panic!("{other:?}"),
        }
        let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
        let stats = am.step(&twist(720.0));
        assert_eq!(am.stopped(), None, "{stats:?}");
        assert!(stats.splits > 1000, "{stats:?}");
        let lengths = am.edge_lengths(None);
        assert!(lengths.iter().all(|&l| l <= 0.1 * 1.000_001), "the twisted surface is refined to L_max");
    }

    /// Survey §3.2: a twist that carries points farther than `travel_max` is
    /// taken in as many equal substeps as the twist's arcs need, the surface
    /// updated after each; the vertices stay on the sphere the twist maps to
    /// itself. A motion that would need more than [`MAX_SUBSTEPS`] is one
    /// step, refused as above.
    #[test]
    fn a_twist_that_travels_far_is_taken_in_substeps() {
        let sphere = crate::primitives::icosphere(1.0, 3);
        let params = AdaptiveParams::new(0.1);
        let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
        let stats = am.deform(&twist(720.0));
        let bounds = Aabb::from_points(sphere.positions().iter().copied()).unwrap();
        let r = bounds.corners().iter().map(|c| DVec3::new(c.x, 0.0, c.z).length()).fold(0.0, f64::max);
        let s = (r * 4.0 * std::f64::consts::PI / (DEFAULT_TRAVEL * 0.1)).ceil() as usize;
        assert!(s > 1);
        assert_eq!(stats.steps, s, "{stats:?}");
        assert_eq!(am.stopped(), None, "{stats:?}");
        invariants(&am, None).unwrap();
        for p in am.to_mesh().positions() {
            assert!((p.length() - 1.0).abs() < 0.01, "{p:?} left the sphere");
        }
        let mut once = AdaptiveMesh::new(&sphere, AdaptiveParams { travel_max: 1e9, ..params }).unwrap();
        assert_eq!(once.deform(&twist(720.0)).steps, 1);
        let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
        assert_eq!(am.deform(&twist(1.43e10)).steps, 1);
        assert!(matches!(am.stopped(), Some(Stopped::Unresolved { .. })), "{:?}", am.stopped());
    }

    /// A step whose map is undefined (NaN) at some vertices: the surface is
    /// only moved from then on, never refined on positions that mean nothing,
    /// so the steps end at once and the caller can name the vertex.
    /// A step that stretches the surface a million-fold, or takes it
    /// beyond the grid's reach, stops the refinement at once (it took
    /// minutes, every vertex in one cell of the grid), and the runner names
    /// the vertex: the mesh is kept.
    #[test]
    fn a_step_beyond_the_surfaces_reach_stops_its_refinement() {
        #[derive(Debug)]
        struct Affine(glam::DAffine3);
        impl Deformation for Affine {
            fn apply(&self, p: DVec3) -> DVec3 {
                self.0.transform_point3(p)
            }
        }
        let sphere = crate::primitives::icosphere(1.0, 2);
        let params = AdaptiveParams::new(0.3);
        let scale = Affine(glam::DAffine3::from_scale(DVec3::splat(1e6)));
        let far = Affine(glam::DAffine3::from_translation(DVec3::new(0.0, 1e12, 0.0)));
        // A rigid move far away stretches nothing but leaves the grid's reach.
        for (map, stretched) in [(&scale, true), (&far, false)] {
            let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
            let stats = am.step(map);
            assert_eq!(stats.splits, 0, "{stats:?}");
            let why = am.stopped().unwrap();
            match why {
                Stopped::Stretched { vertex, length, limit } => {
                    assert!(stretched && limit == MAX_STRETCH * 0.3 && length > limit);
                    assert!(vertex < sphere.vertex_count());
                }
                Stopped::TooFar { position, limit, .. } => {
                    assert!(!stretched && limit == MAX_REACH * 0.3 && position.y > limit);
                }
                Stopped::NonFinite { .. } | Stopped::Unresolved { .. } | Stopped::Budget { .. } => panic!("{why:?}"),
            }
            // Later steps only move it.
            assert_eq!(am.step(&Affine(glam::DAffine3::from_scale(DVec3::splat(0.5)))).splits, 0);
            let mut runner = crate::run::Runner::new(sphere.clone(), Some(params));
            let err = runner.space(map).unwrap_err();
            assert!(
                matches!(err, crate::run::RunError::Stretched { .. } | crate::run::RunError::TooFar { .. }),
                "{err}"
            );
            assert_eq!(runner.mesh().positions(), sphere.positions(), "the mesh is kept");
        }
        // A large rigid move within reach, and a scale by 3, are followed.
        for map in [
            Affine(glam::DAffine3::from_translation(DVec3::new(0.0, 1e6, 0.0))),
            Affine(glam::DAffine3::from_scale(DVec3::splat(3.0))),
        ] {
            let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
            am.step(&map);
            assert_eq!(am.stopped(), None);
        }
    }

    #[test]
    fn a_map_undefined_at_some_vertices_ends_its_steps_at_once() {
        #[derive(Debug)]
        struct Undefined;
        impl Deformation for Undefined {
            fn apply(&self, p: DVec3) -> DVec3 {
                if p.x > 0.5 {
                    DVec3::NAN
                } else {
                    p + DVec3::new(0.0, 0.0, 0.3 * p.x)
                }
            }
        }
        let sphere = crate::primitives::icosphere(1.0, 3);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.24)).unwrap();
        let mut splits = 0;
        for _ in 0..20 {
            splits += am.step(&Undefined).splits;
        }
        let (v, p) = am.first_non_finite().unwrap();
        // The mesh keeps every face, and the vertex where it was taken.
        let out = am.to_mesh();
        assert!(!p.is_finite() && !out.positions()[v].is_finite());
        assert_eq!(out.faces().len(), am.face_count());
        assert!(splits <= sphere.faces().len(), "{splits} splits");
        assert!(am.face_count() <= 2 * sphere.faces().len(), "{} faces", am.face_count());
        // Through the runner: an error that names the vertex, not an empty mesh.
        let mut runner = crate::run::Runner::new(sphere.clone(), Some(AdaptiveParams::new(0.24)));
        let err = runner.space(&Undefined).unwrap_err();
        assert!(matches!(err, crate::run::RunError::NonFiniteVertex { .. }), "{err}");
    }
}
