//! Flips, beyond the survey (whose surface only splits and collapses):
//! an edge whose two faces have an angle below 10° is flipped when the flip
//! raises their smallest angle and changes the surface by less than
//! L_max/20 — slivers, which compressing steps leave where the collapse
//! criteria keep their short edges. Without them and the degenerate
//! collapses, the soak test's random sessions on the coarse sphere made
//! faces cross after 13 to 24 gestures.

use super::*;

impl AdaptiveMesh {
    /// Flips the edges around `vs` whose two faces have an angle under 10°
    /// and whose flip raises their smallest angle (slivers, which a step that compresses the surface
    /// leaves where the collapse criteria keep their short edges: two
    /// slivers of one sheet overlap under the slightest further move). A flip
    /// is made only where it changes the surface by less than L_max/20 (the
    /// distance between the two diagonals), makes its new edge no longer than
    /// L_max, no shorter than L_min/10 and, unless a face is degenerate, none
    /// that refinement would split,
    /// leaves every vertex a valence of at least 3, turns neither face over
    /// and makes no face cross another. Beyond the survey: Sweepers (2004)
    /// only splits and collapses.
    pub(super) fn flip_slivers(&mut self, vs: &[u32]) -> usize {
        let mut queue = self.edges_around(vs);
        let limit = 4 * (queue.len() + 16);
        let mut flips = 0;
        while let Some(c) = queue.pop() {
            if flips >= limit {
                break;
            }
            if !self.face_alive[(c / 3) as usize] || !self.should_flip(c) {
                continue;
            }
            let g = self.twin[c as usize];
            self.flip(c);
            flips += 1;
            for face in [c / 3, g / 3] {
                for k in 0..3 {
                    let e = 3 * face + k;
                    let t = self.twin[e as usize];
                    if t != NONE {
                        queue.push(t);
                    }
                }
            }
        }
        flips
    }

    pub(super) fn should_flip(&self, c: u32) -> bool {
        let Some([a, b, x, y]) = self.quad(c) else { return false };
        let p = |v: u32| self.pos[v as usize];
        let (pa, pb, px, py) = (p(a), p(b), p(x), p(y));
        // Most pairs are well shaped: told so without the arc tangent.
        if angles_clearly_above_10_degrees([pa, pb, px]) && angles_clearly_above_10_degrees([pb, pa, py]) {
            return false;
        }
        let before = min_angle([pa, pb, px]).min(min_angle([pb, pa, py]));
        // Only slivers: a well-shaped pair is left as it is.
        if before > 10_f64.to_radians() {
            return false;
        }
        let after = min_angle([pa, py, px]).min(min_angle([py, pb, px]));
        let diagonal = (px - py).length();
        if after <= before * 1.05 || diagonal > self.params.edge_max || diagonal < self.params.edge_min / 10.0 || x == y
        {
            return false;
        }
        if segment_distance(pa, pb, px, py) > self.params.edge_max / 20.0 {
            return false;
        }
        // Nor an edge that refinement would split again (flips and splits
        // would undo each other), unless a face is degenerate: the flip of a
        // cap's longest edge is what removes it.
        let degenerate = self.degenerate([pa, pb, px]) || self.degenerate([pb, pa, py]);
        if !degenerate && self.should_split(x as usize, y as usize) {
            return false;
        }
        self.flip_keeps_the_surface(c, [a, b, x, y])
    }

    /// Whether the flip of the edge of corner `c`, whose quad is
    /// `[a, b, x, y]`, leaves a valid surface: a and b keep three
    /// neighbours or more, x and y are not joined yet, the two new faces
    /// turn the same way as each other and as the old pair, and they meet
    /// no face where they should not.
    pub(super) fn flip_keeps_the_surface(&self, c: u32, [a, b, x, y]: [u32; 4]) -> bool {
        let p = |v: u32| self.pos[v as usize];
        let (pa, pb, px, py) = (p(a), p(b), p(x), p(y));
        let (n_ayx, n_ybx) = (self.tri_normal([pa, py, px]), self.tri_normal([py, pb, px]));
        let old = self.tri_normal([pa, pb, px]) + self.tri_normal([pb, pa, py]);
        if n_ayx.dot(n_ybx) <= 0.0 || n_ayx.dot(old) <= 0.0 || n_ybx.dot(old) <= 0.0 {
            return false;
        }
        let (ra, rb) = (self.ring(a), self.ring(b));
        if x == y || ra.len() <= 3 || rb.len() <= 3 || self.ring(x).contains(&y) {
            return false;
        }
        let (f, g) = (c / 3, self.twin[c as usize] / 3);
        let new = [(f, [a, y, x], [pa, py, px]), (g, [y, b, x], [py, pb, px])];
        !self.faces_intersect(&new, &[], (NONE, NONE))
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::super::*;
    use crate::primitives;

    /// A level-3 icosphere whose edge (a, b) of face 0 has its two opposite
    /// vertices x and y drawn to within `h` of the edge's middle, on the
    /// sphere: two slivers, with the surface, its corner of (a, b) and the quad.
    fn slivers(h: f64) -> (AdaptiveMesh, u32, [u32; 4]) {
        let sphere = primitives::icosphere(1.0, 3);
        let mut pos = sphere.positions().to_vec();
        let faces = sphere.faces().to_vec();
        let [a, b, x] = faces[0];
        let y = faces.iter().find_map(|t| (0..3).find(|&k| t[k] == b && t[(k + 1) % 3] == a).map(|k| t[(k + 2) % 3]));
        let y = y.unwrap();
        let (pa, pb) = (pos[a as usize], pos[b as usize]);
        let m = 0.5 * (pa + pb);
        let side = (pb - pa).cross(m).normalize();
        let side = if side.dot(pos[x as usize] - m) > 0.0 { side } else { -side };
        pos[x as usize] = (m + side * h).normalize();
        pos[y as usize] = (m - side * h).normalize();
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        let surface = AdaptiveMesh::new(&mesh, AdaptiveParams::new(0.2)).unwrap();
        (surface, 0, [a, b, x, y])
    }

    fn smallest_angle(s: &AdaptiveMesh, [a, b, x, y]: [u32; 4], flipped: bool) -> f64 {
        let p = |v: u32| s.pos[v as usize];
        if flipped {
            min_angle([p(a), p(y), p(x)]).min(min_angle([p(y), p(b), p(x)]))
        } else {
            min_angle([p(a), p(b), p(x)]).min(min_angle([p(b), p(a), p(y)]))
        }
    }

    /// Two slivers across a long edge become two fatter faces across the
    /// short diagonal; the surface stays a closed manifold with no crossing,
    /// and the flip does not move it by more than L_max/20.
    #[test]
    fn two_slivers_are_flipped_into_fatter_faces() {
        let (mut s, c, q @ [a, b, x, y]) = slivers(0.008);
        assert_eq!(s.quad(c), Some(q));
        let before = smallest_angle(&s, q, false);
        assert!(before < 10f64.to_radians(), "{}", before.to_degrees());
        let p = |v: u32| s.pos[v as usize];
        let far = segment_distance(p(a), p(b), p(x), p(y));
        assert!(far <= s.params.edge_max / 20.0, "{far}");
        let flips = s.flip_slivers(&[a, b]);
        assert!(flips >= 1);
        assert!(s.ring(x).contains(&y) && !s.ring(a).contains(&b), "the diagonal replaced the edge");
        let after = smallest_angle(&s, q, true);
        assert!(after > 1.05 * before, "{} -> {}", before.to_degrees(), after.to_degrees());
        s.check_indices().unwrap();
        invariants(&s, None).unwrap();
    }

    /// Well-shaped faces are left alone, and so are slivers whose flip would
    /// make an edge shorter than L_min/10.
    #[test]
    fn well_shaped_faces_and_too_short_diagonals_are_not_flipped() {
        let sphere = primitives::icosphere(1.0, 3);
        let mut s = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.2)).unwrap();
        let all: Vec<u32> = (0..s.pos.len() as u32).collect();
        assert_eq!(s.flip_slivers(&all), 0);
        let (mut s, _, [a, b, x, y]) = slivers(0.004);
        assert!(2.0 * 0.004 < s.params.edge_min / 10.0);
        assert_eq!(s.flip_slivers(&[a, b]), 0);
        assert!(!s.ring(x).contains(&y));
    }
}
