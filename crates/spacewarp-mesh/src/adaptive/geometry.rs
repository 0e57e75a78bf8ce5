//! The geometry of §3.2: the fictitious vertex of eq. 72–74, the split
//! and collapse criteria, where a new vertex goes, and the small tests of
//! triangles the passes share.
//!
//! The fictitious vertex is the middle of the cubic Hermite curve of eq. 72 with
//! the tangents of eq. 73, t_i = g − (g·n_i) n_i, g = v_1 − v_0:
//! c(½) = (v_0 + v_1)/2 + (t_0 − t_1)/8 = (v_0 + v_1 + ((g·n_1) n_1 − (g·n_0) n_0)/4)/2.
//! The survey's eq. 74 lost the normals from its last term (it adds the scalars
//! g·n_i to points); eq. 72 also prints (1 − u²) for the Hermite factors (1 − u)².
//!
//! An edge is **split** if its length exceeds L_max, or the angle between its
//! normals exceeds θ_max, or its fictitious vertex lies farther than L_max/20
//! from its midpoint; it is **collapsed** if its length is below L_min
//! (default L_max/2), the angle between its normals below θ_min and its
//! fictitious vertex within L_min/20 of its midpoint — or, regardless, if it
//! is shorter than L_min/20. New vertices are made in the pre-step state, on
//! the fictitious curve of the pre-step edge, and deformed by f_k (their
//! normals by the co-matrix); edges at held vertices are split and
//! collapsed at their middles in both states.
//!
//! The angle and fictitious-vertex criteria only split edges longer than
//! L_min/5, so that a sharp crease (whose normals differ by a fixed angle at
//! any scale) is refined down to that length and no further, and a new vertex
//! stays within a quarter of its edge from the middle (the curve's point, or the
//! midpoint where the curve bulges more at a crease): the halves stay near or
//! above the collapse threshold L_min/20 and the refinement terminates.

use super::*;

/// The middle of the edge (i, j) in one state (`pos`, `nrm`), with the
/// mean of its ends' normals.
pub(super) fn middle(pos: &[DVec3], nrm: &[DVec3], i: usize, j: usize) -> (DVec3, DVec3) {
    (0.5 * (pos[i] + pos[j]), (nrm[i] + nrm[j]).try_normalize().unwrap_or(nrm[i]))
}

/// Whether the angle between the unit vectors `a` and `b`,
/// acos(a·b) (a·b clamped to [−1, 1]), exceeds `theta` (or equals it, with
/// `or_equal`), where `cos_theta` is cos θ to within 1e-15: the same answer,
/// bit for bit, without the arc cosine (a software one, for the same bits on
/// every machine, and a twentieth of a frame's time) except within 1e-12 of
/// the threshold. There the arc cosine decides as before; elsewhere the
/// cosine does: acos has a slope of at least 1 and is computed within an
/// ulp (under 5e-16 for angles up to π), so a cosine more than 1e-12 from
/// cos θ puts the computed angle on the same side of θ as the true one.
pub(super) fn angle_beyond(a: DVec3, b: DVec3, theta: f64, cos_theta: f64, or_equal: bool) -> bool {
    let d = a.dot(b);
    if d.is_nan() {
        return false;
    }
    let x = d.clamp(-1.0, 1.0);
    if x < cos_theta - 1e-12 {
        true
    } else if x > cos_theta + 1e-12 {
        false
    } else if or_equal {
        acos(x) >= theta
    } else {
        acos(x) > theta
    }
}

/// The fictitious vertex c(½) of eq. 72–74 (with the normals restored).
#[inline]
#[must_use]
pub fn fictitious_vertex(v0: DVec3, n0: DVec3, v1: DVec3, n1: DVec3) -> DVec3 {
    let g = v1 - v0;
    0.5 * (v0 + v1 + (g.dot(n1) * n1 - g.dot(n0) * n0) * 0.25)
}

/// The smallest angle of a triangle (0 for a degenerate one).
pub(super) fn min_angle(t: [DVec3; 3]) -> f64 {
    (0..3)
        .map(|i| {
            let (u, v) = (t[(i + 1) % 3] - t[i], t[(i + 2) % 3] - t[i]);
            spacewarp::math::real::atan2(u.cross(v).length(), u.dot(v))
        })
        .fold(f64::INFINITY, f64::min)
}

/// Whether every angle of a triangle is, as [`min_angle`] computes it,
/// above 10° — decided without the arc tangent wherever the angle is more
/// than 1e-9 rad from 10°, and `false` (undecided) there, so that a caller
/// that then computes [`min_angle`] gets the same answer, bit for bit, as
/// one that always does. The angle at a corner is atan2(s, c) of the same
/// s = |u × v| and c = u·v; s cos 10° − c sin 10° = r sin(φ − 10°) with
/// r = |(s, c)|, so a value above 1e-9 (|s| + |c|) — far beyond the
/// rounding of the products, and of the arc tangent's ulp — puts φ above
/// 10°. A degenerate or non-finite triangle is undecided.
pub(super) fn angles_clearly_above_10_degrees(t: [DVec3; 3]) -> bool {
    // cos 10° and sin 10° (to the last digit that matters here: the margin is 1e-9).
    const COS: f64 = 0.984_807_753_012_208;
    const SIN: f64 = 0.173_648_177_666_930_33;
    (0..3).all(|i| {
        let (u, v) = (t[(i + 1) % 3] - t[i], t[(i + 2) % 3] - t[i]);
        let (s, c) = (u.cross(v).length(), u.dot(v));
        s * COS - c * SIN > 1e-9 * (s.abs() + c.abs())
    })
}

/// The distance between the segments pq and rs.
pub(super) fn segment_distance(p: DVec3, q: DVec3, r: DVec3, s: DVec3) -> f64 {
    let (d1, d2, w) = (q - p, s - r, p - r);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(w));
    let (b, c) = (d1.dot(d2), d1.dot(w));
    let denom = a * e - b * b;
    let mut t = if denom > 1e-300 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut u = if e > 0.0 { (b * t + f) / e } else { 0.0 };
    if u < 0.0 {
        u = 0.0;
        t = if a > 0.0 { (-c / a).clamp(0.0, 1.0) } else { 0.0 };
    } else if u > 1.0 {
        u = 1.0;
        t = if a > 0.0 { ((b - c) / a).clamp(0.0, 1.0) } else { 0.0 };
    }
    ((p + d1 * t) - (r + d2 * u)).length()
}

impl AdaptiveMesh {
    pub(super) fn should_split(&self, a: usize, b: usize) -> bool {
        let p = &self.params;
        let len = (self.pos[a] - self.pos[b]).length();
        if len > p.edge_max {
            return true;
        }
        if len < p.edge_min / 5.0 {
            return false;
        }
        if angle_beyond(self.nrm[a], self.nrm[b], p.angle_max, self.cos_angle[0], false) {
            return true;
        }
        let c = fictitious_vertex(self.pos[a], self.nrm[a], self.pos[b], self.nrm[b]);
        (c - 0.5 * (self.pos[a] + self.pos[b])).length() > p.edge_max / 20.0
    }

    pub(super) fn should_collapse(&self, a: usize, b: usize) -> bool {
        let p = &self.params;
        let len = (self.pos[a] - self.pos[b]).length();
        if len < p.edge_min / 20.0 {
            return true;
        }
        if len >= p.edge_min || angle_beyond(self.nrm[a], self.nrm[b], p.angle_min, self.cos_angle[1], true) {
            return false;
        }
        let c = fictitious_vertex(self.pos[a], self.nrm[a], self.pos[b], self.nrm[b]);
        (c - 0.5 * (self.pos[a] + self.pos[b])).length() < p.edge_min / 20.0
    }

    /// The new vertex of edge (a, b): on the pre-step fictitious curve, deformed by f.
    /// At an end held back by the step, the middle in both states.
    pub(super) fn new_vertex(&self, f: &dyn Deformation, a: usize, b: usize) -> (DVec3, DVec3, DVec3, DVec3) {
        if self.is_held(a) || self.is_held(b) {
            let (pre, pre_n) = middle(&self.prev_pos, &self.prev_nrm, a, b);
            let (post, post_n) = middle(&self.pos, &self.nrm, a, b);
            return (pre, pre_n, post, post_n);
        }
        let (pre, pre_n) = self.curve_point(a, b);
        let (post, post_n) = f.apply_with_normal(pre, pre_n);
        (pre, pre_n, post, post_n)
    }

    pub(super) fn is_held(&self, v: usize) -> bool {
        !self.held.is_empty() && self.held.contains(&(v as u32))
    }

    /// The point of edge (a, b)'s pre-step fictitious curve where it is split, and its normal.
    pub(super) fn curve_point(&self, a: usize, b: usize) -> (DVec3, DVec3) {
        let (p0, n0, p1, n1) = (self.prev_pos[a], self.prev_nrm[a], self.prev_pos[b], self.prev_nrm[b]);
        let mid = 0.5 * (p0 + p1);
        let curve = fictitious_vertex(p0, n0, p1, n1);
        // Where the normals disagree strongly (a crease) the curve can bulge towards
        // an end: keep the new vertex within a quarter of the edge from its middle.
        let pre = if (curve - mid).length() <= 0.25 * (p1 - p0).length() { curve } else { mid };
        let pre_n = (n0 + n1).try_normalize().unwrap_or(n0);
        (pre, pre_n)
    }

    pub(super) fn tri_normal(&self, p: [DVec3; 3]) -> DVec3 {
        (p[1] - p[0]).cross(p[2] - p[0])
    }

    /// Whether a face with corners `before` turns, with corners `after`, to a
    /// normal whose cosine with its old one is `tilt` or less (or degenerates).
    pub(super) fn turns(&self, before: [DVec3; 3], after: [DVec3; 3], tilt: f64) -> bool {
        let (old, new) = (self.tri_normal(before), self.tri_normal(after));
        old.dot(new) <= tilt * old.length() * new.length() || new.length() == 0.0
    }

    /// Whether a face's height over its longest edge is below L_min/20.
    pub(super) fn degenerate(&self, t: [DVec3; 3]) -> bool {
        let longest = (t[1] - t[0]).length().max((t[2] - t[1]).length()).max((t[0] - t[2]).length());
        self.tri_normal(t).length() < longest * self.params.edge_min / 20.0
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;

    #[test]
    fn the_fast_test_of_angles_agrees_with_min_angle() {
        // Triangles whose smallest angle sweeps through 10°, and random ones.
        let threshold = 10f64.to_radians();
        let mut seed = 7u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut decided = 0;
        for k in 0..20_000 {
            let t = if k < 10_000 {
                let angle = threshold * (0.9 + 0.2 * k as f64 / 10_000.0);
                let (a, b) = (DVec3::ZERO, DVec3::new(1.0, 0.0, 0.0));
                [a, b, DVec3::new(0.5, 0.5 * angle.tan(), 0.0)]
            } else {
                [(); 3].map(|()| DVec3::new(next(), next(), next()) * 2.0 - 1.0)
            };
            let exact = min_angle(t) > threshold;
            if angles_clearly_above_10_degrees(t) {
                decided += 1;
                assert!(exact, "{t:?}: {}", min_angle(t).to_degrees());
            }
        }
        assert!(decided > 5_000, "{decided}");
        let degenerate = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        assert!(!angles_clearly_above_10_degrees(degenerate));
        assert!(!angles_clearly_above_10_degrees([DVec3::NAN, DVec3::X, DVec3::Y]));
    }

    #[test]
    fn fictitious_vertex_lies_on_the_circle_for_sphere_normals() {
        // Two points of the unit circle with their radial normals: c(½) is much
        // closer to the arc than the chord's midpoint.
        for deg in [10.0f64, 30.0, 60.0] {
            let (a, b) = (DVec3::X, DVec3::new(deg.to_radians().cos(), deg.to_radians().sin(), 0.0));
            let c = fictitious_vertex(a, a, b, b);
            let chord = 1.0 - (0.5 * (a + b)).length();
            assert!((c.length() - 1.0).abs() < 0.3 * chord, "{deg}: {c:?}");
        }
        // Coplanar normals on a flat edge: the midpoint.
        let c = fictitious_vertex(DVec3::ZERO, DVec3::Z, DVec3::X, DVec3::Z);
        assert!((c - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-15);
    }
}
