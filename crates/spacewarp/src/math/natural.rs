//! Natural-neighbour (Sibson) coordinates from a Delaunay tetrahedralisation
//! ([`super::delaunay`]), by Watson's method (D. F. Watson, *Contouring*, 1992,
//! in three dimensions), and Sibson's interpolation of vectors given at its
//! vertices. DFFD (survey §2.5.3, eq. 43) locates its points here, falling
//! back to clipping Voronoi cells where this method declines a point.
//! Written here because no maintained crate computes natural-neighbour
//! volumes in three dimensions.

use super::delaunay::{coord, Tetrahedra, NONE};
use crate::Aabb;
use glam::DVec3;

/// The faces of one tetrahedron as lanes (lane k: the face opposite vertex
/// k): their circles' centres o, unit normals n along (b − a)×(c − a) for
/// the face a, b, c in the tetrahedron's order, o − c_T, squared radii and
/// 1/|(b − a)×(c − a)|, and the vectors given at the vertices (lane k: vertex k).
#[derive(Clone, Copy, Debug, Default)]
struct Lanes {
    o: [[f64; 4]; 3],
    n: [[f64; 4]; 3],
    oc: [[f64; 4]; 3],
    r2: [f64; 4],
    inv_area: [f64; 4],
    v: [[f64; 4]; 3],
    /// The sign of n·(v_k − o) for the vertex k opposite the face: x is
    /// beyond face k where it times n·(o − x) is positive.
    inward: [f64; 4],
}

/// Stamps marking what one search has seen (points or tetrahedra), reused
/// across the points of a chunk.
#[derive(Debug, Default)]
pub(crate) struct Marks {
    pub(crate) stamp: Vec<u32>,
    generation: u32,
}

impl Marks {
    /// A fresh stamp for `n` things.
    #[inline(always)]
    pub(crate) fn next(&mut self, n: usize) -> u32 {
        if self.stamp.len() != n {
            self.stamp = vec![0; n];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.fill(0);
            self.generation = 1;
        }
        self.generation
    }
}

/// What a search keeps between the points of a chunk: the tetrahedra whose
/// sphere holds the point, the stamps of the tetrahedra and vertices seen,
/// and each vertex's place among the coordinates found.
#[derive(Debug, Default)]
pub(crate) struct Search {
    pub(crate) hits: Vec<u32>,
    marks: Marks,
    seen: Marks,
    slot: Vec<u32>,
}

/// Sibson coordinates from the Delaunay tetrahedra of points in a box whose
/// corners are among them (Watson's method), and Sibson's interpolation of
/// vectors given at those points.
///
/// Inserting x removes the tetrahedra whose circumsphere holds it. At the
/// centre c_T of such a tetrahedron T, the cell of each vertex p_i of T is a
/// corner with three edges: the Voronoi edges dual to the three faces of T at
/// p_i. The bisector plane of x and p_i cuts those edge lines at the centres
/// g_F of the spheres through x and each face F, so the corner cut off is the
/// tetrahedron (c_T, g_F1, g_F2, g_F3), and the volume x steals from p_i is the
/// sum of these corners' signed volumes over the tetrahedra removed at p_i
/// (the corners cut beyond a removed neighbour cancel). No cell is clipped.
/// A grid over the frame lists, per cell, the tetrahedra whose sphere meets
/// it, and a point tests those without a branch. Where a cell's list would
/// pass [`LISTED`] (the large spheres of the box's corners, or many
/// points), the point instead walks from a tetrahedron near it (one per cell)
/// to the one holding it, whose sphere holds it, and visits the others across
/// faces (the removed tetrahedra are connected): one sphere test per
/// tetrahedron removed or next to one, whatever the number of points.
/// Then 4 sphere centres (in 4 lanes, one per face, that [`crate::math::simd`]
/// compiles wide) and 4 determinants per tetrahedron removed.
///
/// Where x lies near the plane of a face of a removed tetrahedron (within
/// 10⁻⁵ of its circumradius), g_F is far off and the signed volumes cancel
/// badly; such a point (one of the given points among them) is declined, and
/// the caller computes it another way (DFFD clips its Voronoi cells).
#[derive(Clone, Debug)]
pub(crate) struct Watson {
    /// The points, box corners among them, for the exact orientations.
    points: Vec<DVec3>,
    tets: Vec<[u32; 4]>,
    /// Per tetrahedron: circumcentre and squared circumradius.
    spheres: Vec<(DVec3, f64)>,
    lanes: Vec<Lanes>,
    adjacent: Vec<[u32; 4]>,
    /// The frame cut in cells; per cell, the tetrahedron holding its centre,
    /// and the tetrahedra whose sphere meets it (`start[c]..start[c + 1]` of
    /// `items`), or none where the cell walks (`walks[c]`).
    origin: DVec3,
    per_unit: DVec3,
    dims: [usize; 3],
    hints: Vec<u32>,
    walks: Vec<bool>,
    start: Vec<u32>,
    items: Vec<u32>,
    /// Stolen volume below which a vertex is no natural neighbour.
    tiny: f64,
}

/// The longest list of a grid cell; a cell that would list more walks.
const LISTED: usize = 96;

/// The centre and squared radius of the sphere through a, b, c, d (not coplanar).
fn circumsphere(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> (DVec3, f64) {
    let (u, v, w) = (b - a, c - a, d - a);
    let o = (v.cross(w) * u.length_squared() + w.cross(u) * v.length_squared() + u.cross(v) * w.length_squared())
        / (2.0 * u.dot(v.cross(w)));
    (a + o, o.length_squared())
}

/// The circle through a, b, c (not collinear): centre, unit normal along
/// (b − a)×(c − a), squared radius, 1/|(b − a)×(c − a)|.
fn circumcircle(a: DVec3, b: DVec3, c: DVec3) -> (DVec3, DVec3, f64, f64) {
    let (u, v) = (b - a, c - a);
    let w = u.cross(v);
    let o = (v.cross(w) * u.length_squared() + w.cross(u) * v.length_squared()) / (2.0 * w.length_squared());
    (a + o, w.normalize(), o.length_squared(), 1.0 / w.length())
}

impl Watson {
    /// The search structure of `d`, the tetrahedra of `points` in the box
    /// `frame`, carrying `vectors[i]` at `points[i]`.
    pub(crate) fn new(points: &[DVec3], vectors: &[DVec3], d: Tetrahedra, frame: &Aabb) -> Self {
        let p = |v: u32| points[v as usize];
        let spheres: Vec<(DVec3, f64)> =
            d.tets.iter().map(|t| circumsphere(p(t[0]), p(t[1]), p(t[2]), p(t[3]))).collect();
        let lanes = d
            .tets
            .iter()
            .zip(&spheres)
            .map(|(t, &(c, _))| {
                let mut l = Lanes::default();
                for k in 0..4 {
                    let (o, n, r2, inv_area) = circumcircle(p(t[(k + 1) % 4]), p(t[(k + 2) % 4]), p(t[(k + 3) % 4]));
                    let v = vectors[t[k] as usize];
                    for a in 0..3 {
                        (l.o[a][k], l.n[a][k], l.oc[a][k], l.v[a][k]) = (o[a], n[a], (o - c)[a], v[a]);
                    }
                    (l.r2[k], l.inv_area[k]) = (r2, inv_area);
                    l.inward[k] = if n.dot(p(t[k]) - o) < 0.0 { -1.0 } else { 1.0 };
                }
                l
            })
            .collect();
        // The floor of a stolen volume, from the box's diagonal.
        let scale = frame.size().length();
        // About 8 cells per tetrahedron, at most 48 a side.
        let side = (crate::math::real::cbrt(8.0 * d.tets.len() as f64).round() as usize).clamp(1, 48);
        let dims = [side; 3];
        let size = frame.size() / side as f64;
        let cell_of = |x: f64, a: usize| (((x - frame.min()[a]) / size[a]).floor().max(0.0) as usize).min(side - 1);
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); side * side * side];
        let mut walks = vec![false; side * side * side];
        for (t, &(c, r2)) in spheres.iter().enumerate() {
            let r = r2.sqrt();
            let lo: [usize; 3] = std::array::from_fn(|a| cell_of(c[a] - r, a));
            let hi: [usize; 3] = std::array::from_fn(|a| cell_of(c[a] + r, a));
            for k in lo[2]..=hi[2] {
                for j in lo[1]..=hi[1] {
                    for i in lo[0]..=hi[0] {
                        let index = (k * side + j) * side + i;
                        if walks[index] {
                            continue;
                        }
                        let cell_lo = frame.min() + DVec3::new(i as f64, j as f64, k as f64) * size;
                        let nearest = c.clamp(cell_lo, cell_lo + size);
                        // A margin, so that every sphere a query finds holding x is listed.
                        if (nearest - c).length_squared() <= r2 * (1.0 + 1e-9) {
                            lists[index].push(t as u32);
                            if lists[index].len() > LISTED {
                                walks[index] = true;
                                lists[index] = Vec::new();
                            }
                        }
                    }
                }
            }
        }
        let mut start = Vec::with_capacity(lists.len() + 1);
        let mut items = Vec::new();
        for l in &lists {
            start.push(items.len() as u32);
            items.extend_from_slice(l);
        }
        start.push(items.len() as u32);
        // The walking cells' starts: the tetrahedron holding the cell's centre, walked to from the last's.
        let mut hints = vec![0; walks.len()];
        let mut last = 0;
        for (index, hint) in hints.iter_mut().enumerate().filter(|(index, _)| walks[*index]) {
            let (i, j, k) = (index % side, index / side % side, index / (side * side));
            let centre = frame.min() + (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * size;
            last = d.locate(points, centre, last).unwrap_or(last);
            *hint = last;
        }
        Self {
            points: points.to_vec(),
            tets: d.tets,
            spheres,
            lanes,
            adjacent: d.adjacent,
            origin: frame.min(),
            per_unit: DVec3::ONE / size,
            dims,
            hints,
            walks,
            start,
            items,
            tiny: 1e-24 * scale * scale * scale,
        }
    }

    /// The tetrahedra whose sphere holds x, into `hits` (their count): from
    /// x's grid cell's list, or by a walk to x and a search across faces
    /// (stamps mark the tetrahedra seen). `None` where none is found, or the
    /// walk does not end in a tetrahedron whose sphere holds x (x within
    /// rounding of a vertex, or a walk that cycles on rounding): x is declined.
    #[inline(always)]
    pub(crate) fn removed(&self, x: DVec3, search: &mut Search) -> Option<usize> {
        let (hits, marks) = (&mut search.hits, &mut search.marks);
        let q = ((x - self.origin) * self.per_unit).floor();
        let cell = |a: usize| (q[a].max(0.0) as usize).min(self.dims[a] - 1);
        let index = (cell(2) * self.dims[1] + cell(1)) * self.dims[0] + cell(0);
        let holds = |t: usize| {
            let (c, r2) = self.spheres[t];
            (x - c).length_squared() < r2
        };
        if !self.walks[index] {
            let listed = &self.items[self.start[index] as usize..self.start[index + 1] as usize];
            hits.resize(listed.len(), 0);
            // Without a branch: whether a sphere holds x is not predictable.
            let mut n = 0;
            for &t in listed {
                hits[n] = t;
                n += usize::from(holds(t as usize));
            }
            return (n > 0).then_some(n);
        }
        let mut t = self.hints[index] as usize;
        let mut steps = 0;
        loop {
            // Across the face x is farthest beyond, if any.
            let l = &self.lanes[t];
            let (mut best, mut across) = (0.0, 4);
            for k in 0..4 {
                let h = l.n[0][k] * (l.o[0][k] - x.x) + l.n[1][k] * (l.o[1][k] - x.y) + l.n[2][k] * (l.o[2][k] - x.z);
                let beyond = h * l.inward[k];
                if beyond > best {
                    (best, across) = (beyond, k);
                }
            }
            if across == 4 || self.adjacent[t][across] == NONE {
                break;
            }
            t = self.adjacent[t][across] as usize;
            steps += 1;
            if steps > 1000 {
                return None;
            }
        }
        if !holds(t) {
            return None;
        }
        let generation = marks.next(self.tets.len());
        hits.clear();
        hits.push(t as u32);
        marks.stamp[t] = generation;
        let mut next = 0;
        while next < hits.len() {
            let t = hits[next] as usize;
            next += 1;
            for &u in &self.adjacent[t] {
                if u != NONE && marks.stamp[u as usize] != generation {
                    marks.stamp[u as usize] = generation;
                    if holds(u as usize) {
                        hits.push(u);
                    }
                }
            }
        }
        Some(hits.len())
    }

    /// The signed volumes of tetrahedron t's corners cut off by x (lane k:
    /// vertex k's), or `None` where x is declined.
    #[inline(always)]
    fn corners(&self, t: usize, x: DVec3) -> Option<[f64; 4]> {
        let l = &self.lanes[t];
        let r2 = self.spheres[t].1;
        let d: [[f64; 4]; 3] = std::array::from_fn(|a| std::array::from_fn(|k| l.o[a][k] - x[a]));
        // x's height over each face, n·(o − x) = n·(a − x).
        let mut h: [f64; 4] = std::array::from_fn(|k| l.n[0][k] * d[0][k] + l.n[1][k] * d[1][k] + l.n[2][k] * d[2][k]);
        let dd: [f64; 4] = std::array::from_fn(|k| d[0][k] * d[0][k] + d[1][k] * d[1][k] + d[2][k] * d[2][k]);
        // The height's rounding, about 10⁻¹⁶ r, moves g by (r/h)² of that: where x is within r/1000
        // of a face's plane, the height comes from the exact orientation; within 10⁻⁵ r, g is far
        // off along the face's normal and the signed volumes would cancel badly.
        if h.iter().any(|&hk| hk * hk < 1e-6 * r2) {
            for (k, hk) in h.iter_mut().enumerate() {
                if *hk * *hk < 1e-6 * r2 {
                    let v = |j: usize| coord(self.points[self.tets[t][(k + j) % 4] as usize]);
                    *hk = robust::orient3d(v(1), v(2), v(3), coord(x)) * l.inv_area[k];
                    if *hk * *hk < 1e-10 * r2 {
                        return None;
                    }
                }
            }
        }
        // g_F − c_T, with g_F = o + n (r_F² − |o − x|²)/(2h): the centre of the sphere through x and face F.
        let s: [f64; 4] = std::array::from_fn(|k| (l.r2[k] - dd[k]) / (2.0 * h[k]));
        let e: [[f64; 4]; 3] = std::array::from_fn(|a| std::array::from_fn(|k| l.oc[a][k] + s[k] * l.n[a][k]));
        // Vertex k's corner is spanned by the g of the three faces holding it.
        let g = |k: usize| DVec3::new(e[0][k], e[1][k], e[2][k]);
        let (e0, e1, e2, e3) = (g(0), g(1), g(2), g(3));
        let c23 = e2.cross(e3);
        let w = [e1.dot(c23), e0.dot(c23), e0.dot(e1.cross(e3)), e0.dot(e1.cross(e2))];
        Some([w[0], -w[1], w[2], -w[3]])
    }

    /// Sibson's interpolation Σ λ_i v_i of the vertices' vectors at x (DFFD's
    /// eq. 43), summed over the corners directly, with no coordinates
    /// gathered; `None` where x is declined.
    #[inline(always)]
    pub(crate) fn interpolate(&self, x: DVec3, search: &mut Search) -> Option<DVec3> {
        let n = self.removed(x, search)?;
        let (mut total, mut sum) = ([0.0; 4], [[0.0; 4]; 3]);
        for &t in &search.hits[..n] {
            let w = self.corners(t as usize, x)?;
            let v = &self.lanes[t as usize].v;
            for k in 0..4 {
                total[k] += w[k];
                for a in 0..3 {
                    sum[a][k] += v[a][k] * w[k];
                }
            }
        }
        let total = (total[0] + total[1]) + (total[2] + total[3]);
        let sum = sum.map(|s| (s[0] + s[1]) + (s[2] + s[3]));
        (total > 0.0).then(|| DVec3::from_array(sum) / total)
    }

    /// The Sibson coordinates of x into `found`: (vertex, λ_i) with λ_i > 0
    /// and Σ λ_i = 1; `false` (and `found` empty) where x is declined. Stolen
    /// volumes below 10⁻¹³ of the cell's (their rounding) are dropped.
    #[inline(always)]
    pub(crate) fn coordinates(&self, x: DVec3, search: &mut Search, found: &mut Vec<(usize, f64)>) -> bool {
        let removed = self.removed(x, search);
        found.clear();
        let Search { hits, seen, slot, .. } = search;
        slot.resize(self.points.len(), 0);
        let generation = seen.next(self.points.len());
        let n = removed.unwrap_or(0);
        let mut ok = removed.is_some();
        for &t in &hits[..n] {
            let Some(corner) = self.corners(t as usize, x) else {
                ok = false;
                break;
            };
            for (&i, v) in self.tets[t as usize].iter().zip(corner) {
                let i = i as usize;
                if seen.stamp[i] == generation {
                    found[slot[i] as usize].1 += v;
                } else {
                    seen.stamp[i] = generation;
                    slot[i] = found.len() as u32;
                    found.push((i, v));
                }
            }
        }
        let total: f64 = found.iter().map(|e| e.1).sum();
        if !ok || total.is_nan() || total <= 0.0 {
            found.clear();
            return false;
        }
        let floor = (1e-13 * total).max(self.tiny);
        found.retain(|e| e.1 > floor);
        let total: f64 = found.iter().map(|e| e.1).sum();
        for e in found.iter_mut() {
            e.1 /= total;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::cloud;

    /// Point sets with their box's corners last: scattered, a grid
    /// (cospherical in many ways) and points on a sphere about its centre.
    fn sets() -> Vec<(&'static str, Vec<DVec3>, Aabb)> {
        let mut grid = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    grid.push(DVec3::new(f64::from(i), f64::from(j), f64::from(k)) - DVec3::ONE);
                }
            }
        }
        let mut sphere: Vec<DVec3> = Aabb::cube(DVec3::ZERO, 1.0).corners().iter().map(|c| c.normalize()).collect();
        sphere.extend([DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z, DVec3::ZERO]);
        [("scattered", cloud(60, DVec3::ZERO, 0.9)), ("grid", grid), ("sphere", sphere)]
            .into_iter()
            .map(|(name, mut pts)| {
                let frame = Aabb::cube(DVec3::ZERO, 2.0);
                pts.extend(frame.corners());
                (name, pts, frame)
            })
            .collect()
    }

    fn watson(pts: &[DVec3], vectors: &[DVec3], frame: &Aabb) -> Watson {
        let d = Tetrahedra::in_box(pts, pts.len() - 8).unwrap_or_else(|| panic!("no tetrahedra"));
        Watson::new(pts, vectors, d, frame)
    }

    #[test]
    fn the_coordinates_are_a_partition_of_unity_with_linear_precision_and_interpolate_the_vectors() {
        for (name, pts, frame) in sets() {
            let vectors: Vec<DVec3> = pts.iter().map(|p| DVec3::new(p.y * p.z, p.x.sin(), 1.0 + p.x)).collect();
            let w = watson(&pts, &vectors, &frame);
            let (mut search, mut found, mut done) = (Search::default(), Vec::new(), 0);
            for x in cloud(1000, DVec3::ZERO, 1.6) {
                if !w.coordinates(x, &mut search, &mut found) {
                    assert!(found.is_empty());
                    continue;
                }
                done += 1;
                let sum: f64 = found.iter().map(|e| e.1).sum();
                let centroid: DVec3 = found.iter().map(|&(i, l)| pts[i] * l).sum();
                assert!(found.iter().all(|e| e.1 > 0.0), "{name} at {x:?}: {found:?}");
                assert!((sum - 1.0).abs() < 1e-12, "{name} at {x:?}: Σλ = {sum}");
                assert!((centroid - x).length() < 1e-9, "{name} at {x:?}: Σλp = {centroid:?}");
                let by_coordinates: DVec3 = found.iter().map(|&(i, l)| vectors[i] * l).sum();
                let direct = w.interpolate(x, &mut search).unwrap_or_else(|| panic!("{name} at {x:?}: declined"));
                let gap = (direct - by_coordinates).length();
                assert!(gap < 1e-9, "{name} at {x:?}: {direct:?} directly, {by_coordinates:?} by the coordinates");
            }
            assert!(done > 950, "{name}: {done} of 1000 points");
        }
    }

    #[test]
    fn a_given_point_is_its_own_only_neighbour_or_declined() {
        for (name, pts, frame) in sets() {
            let w = watson(&pts, &vec![DVec3::ZERO; pts.len()], &frame);
            let (mut search, mut found) = (Search::default(), Vec::new());
            for (i, &p) in pts.iter().enumerate().take(pts.len() - 8) {
                if w.coordinates(p, &mut search, &mut found) {
                    assert!(found.len() == 1 && found[0].0 == i, "{name}: point {i}: {found:?}");
                }
            }
        }
    }

    #[test]
    fn walking_to_the_removed_tetrahedra_finds_those_the_grid_lists() {
        for (name, pts, frame) in sets() {
            let listed = watson(&pts, &vec![DVec3::ZERO; pts.len()], &frame);
            let mut walking = listed.clone();
            walking.walks.fill(true);
            walking.hints.fill(0);
            let (mut a, mut b) = (Search::default(), Search::default());
            let mut both = 0;
            for x in cloud(1000, DVec3::ZERO, 1.6) {
                let (Some(na), Some(nb)) = (listed.removed(x, &mut a), walking.removed(x, &mut b)) else { continue };
                both += 1;
                let mut ta = a.hits[..na].to_vec();
                let mut tb = b.hits[..nb].to_vec();
                ta.sort_unstable();
                tb.sort_unstable();
                assert_eq!(ta, tb, "{name} at {x:?}");
            }
            assert!(both > 950, "{name}: {both}");
        }
    }
}
