//! Relaxation, beyond the survey: an end of an edge below L_min/20 that no
//! collapse, flip or removal could take away moves in the state before the
//! step, in its tangent plane, towards the middle of its neighbours or away
//! from the near one, and is deformed by the step again, where no face
//! around it turns by more than 60° or meets another.

use super::*;

impl AdaptiveMesh {
    /// Moves each end of an edge below L_min/20 among `vs` (edges whose
    /// collapse every check refused: a third common neighbour of its ends
    /// breaks the link condition, say) along the surface, towards the middle
    /// of its neighbours, half-way there or away from the near one, the first
    /// of these that keeps its edges within [L_min/20, L_max] and passes
    /// [`Self::can_move`]; the number moved. Beyond the survey (tangential relaxation, as remeshers
    /// do): the vertex moves in the state before the step, in its tangent
    /// plane there, and is deformed by `f` again, so the two states agree.
    pub(super) fn relax_tiny(&mut self, f: &dyn Deformation, vs: &[u32]) -> usize {
        let tiny = self.params.edge_min / 20.0;
        let mut relaxed = 0;
        for &v in vs {
            let ring = self.ring(v);
            let i = v as usize;
            let Some(&near) = ring.iter().find(|&&w| (self.pos[w as usize] - self.pos[i]).length() < tiny) else {
                continue;
            };
            let (p, n) = (self.prev_pos[i], self.prev_nrm[i].normalize_or_zero());
            let along = |d: DVec3| d - n * d.dot(n);
            if self.is_held(i) || f.keeps(p) {
                // Its place after the step is not f of a place before it.
                continue;
            }
            // Towards the middle of the ring, half-way there, or straight
            // away from the near neighbour to twice the bound.
            let centre = ring.iter().map(|&w| self.prev_pos[w as usize]).sum::<DVec3>() / ring.len() as f64;
            let away = along(p - self.prev_pos[near as usize]).normalize_or_zero() * 2.0 * tiny;
            let to = [along(centre - p), 0.5 * along(centre - p), away];
            let Some((pre, post, post_n)) = to.into_iter().find_map(|d| {
                let pre = p + d;
                let (post, post_n) = f.apply_with_normal(pre, self.prev_nrm[i]);
                let lengths_ok = ring.iter().all(|&w| {
                    let l = (self.pos[w as usize] - post).length();
                    (tiny..=self.params.edge_max).contains(&l)
                });
                (d != DVec3::ZERO && lengths_ok && self.can_move(v, post)).then_some((pre, post, post_n))
            }) else {
                continue;
            };
            self.grid.moved(v, self.pos[i], post);
            self.pos[i] = post;
            self.nrm[i] = post_n;
            self.journal.vertex(v);
            self.prev_pos[i] = pre;
            self.dirty.push(v);
            self.reindex_around(v);
            relaxed += 1;
        }
        relaxed
    }

    /// Whether vertex `v` may move to `at`: no face around it turns by more
    /// than acos([`COLLAPSE_TILT`]) or meets another face where it should not.
    pub(super) fn can_move(&self, v: u32, at: DVec3) -> bool {
        let mut fan: Vec<(u32, [u32; 3], [DVec3; 3])> = Vec::new();
        let mut turned = false;
        self.for_each_outgoing(v, |e| {
            let face = e / 3;
            let t = self.faces[face as usize];
            let p = t.map(|x| if x == v { at } else { self.pos[x as usize] });
            turned |= self.turns(t.map(|x| self.pos[x as usize]), p, COLLAPSE_TILT);
            fan.push((face, t, p));
        });
        !turned && !self.faces_intersect(&fan, &[], (NONE, NONE))
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use crate::{measure, primitives};

    /// A vertex brought within L_min/200 of a neighbour, whose collapse is
    /// left aside, moves along the surface away from it: every edge at it is
    /// within [L_min/20, L_max] again and the surface stays where it was.
    #[test]
    fn a_tiny_edge_is_lengthened_by_moving_its_end_along_the_surface() {
        let sphere = primitives::icosphere(1.0, 3);
        let mut surface = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.3)).unwrap();
        let v = 0u32;
        let w = surface.ring(v)[0];
        let (pv, pw) = (surface.pos[v as usize], surface.pos[w as usize]);
        let squeezed = pw + (pv - pw).normalize() * surface.params.edge_min / 200.0;
        for p in [&mut surface.pos, &mut surface.prev_pos] {
            p[v as usize] = squeezed;
        }
        surface.grid.moved(v, pv, squeezed);
        assert_eq!(surface.relax_tiny(&spacewarp::Identity, &[v]), 1);
        let p = surface.pos[v as usize];
        assert_eq!(p, surface.prev_pos[v as usize]);
        let tiny = surface.params.edge_min / 20.0;
        for x in surface.ring(v) {
            let l = (surface.pos[x as usize] - p).length();
            assert!((tiny..=surface.params.edge_max).contains(&l), "{l}");
        }
        // In the tangent plane of a unit sphere: off it by about d²/2.
        assert!((p.length() - 1.0).abs() < 0.01, "{}", p.length());
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0);
    }
}
