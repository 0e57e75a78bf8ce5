//! Distances from a point to many triangles, and the nearest of them.
//!
//! Two techniques ask this of a coarse control surface for every point they
//! move: SOFFD weighs *every* patch by its distance (survey §2.3.1, eq. 20),
//! and the axial deformation along a surface attaches a point to its *closest*
//! triangle (§2.2.2). Both are written here, by hand: no maintained crate
//! answers either on many triangles at a time (`rstar` answers the nearest one,
//! but on a closed surface with the point deep inside every triangle's box is
//! about as near as the best, and its search visits most of them).
//!
//! * [`Triangles`] keeps the triangles as structure-of-arrays and computes the
//!   squared distances from one point to all of them in a branch-free kernel
//!   (the face's plane inside the triangle, else the nearest of its three
//!   edges), compiled for the CPU's widest vectors ([`crate::math::simd`]).
//! * [`NearestIndex`] is an octree whose leaves list the triangles that can be
//!   nearest to some point of the leaf: with c the leaf's centre, h its
//!   half-diagonal and d* the least distance from c to a triangle, a triangle
//!   farther than d* + 2h from c is never the nearest to a point p of the leaf
//!   (the nearest is within d* + h of p, so within d* + 2h of c). A leaf is
//!   split while it lists more than a few triangles; its children choose among
//!   its list. The nearest triangle is then the best of a leaf's few, by the
//!   exact closest-point construction, the same one as before, so the answer
//!   is the R-tree's.

use crate::Aabb;
use glam::DVec3;

/// The closest feature of a triangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    /// The corner of that index.
    Vertex(usize),
    /// The edge from the corner of that index to the next.
    Edge(usize),
    /// The inside of the face.
    Face,
}

/// The point of triangle `t` closest to `p`, and the feature it lies on
/// (by the Voronoi regions of its corners, edges and face; not finite for
/// some points and a triangle of no area).
#[must_use]
pub fn closest_on_triangle(p: DVec3, t: [DVec3; 3]) -> (DVec3, Feature) {
    let [a, b, c] = t;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3)), Feature::Edge(0));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6)), Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), Feature::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    (a + ab * (vb * denom) + ac * (vc * denom), Feature::Face)
}

/// Triangles as structure-of-arrays, with what the distance kernel reuses.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Triangles {
    /// Corner a, edges e0 = b − a, e1 = c − a, e2 = c − b and the unit normal, by coordinate.
    a: [Vec<f64>; 3],
    e0: [Vec<f64>; 3],
    e1: [Vec<f64>; 3],
    e2: [Vec<f64>; 3],
    n: [Vec<f64>; 3],
    /// e0·e0, e0·e1, e1·e1 over the Gram determinant, and the edges' inverse squared lengths.
    g00: Vec<f64>,
    g01: Vec<f64>,
    g11: Vec<f64>,
    inv00: Vec<f64>,
    inv11: Vec<f64>,
    inv22: Vec<f64>,
}

impl Triangles {
    /// The triangles, which must have an area (callers validate it).
    pub(crate) fn new(triangles: impl IntoIterator<Item = [DVec3; 3]>) -> Self {
        let mut s = Self::default();
        for [a, b, c] in triangles {
            let (e0, e1, e2) = (b - a, c - a, c - b);
            let n = e0.cross(e1).normalize_or_zero();
            let (d00, d01, d11) = (e0.dot(e0), e0.dot(e1), e1.dot(e1));
            let det = d00 * d11 - d01 * d01;
            for k in 0..3 {
                s.a[k].push(a[k]);
                s.e0[k].push(e0[k]);
                s.e1[k].push(e1[k]);
                s.e2[k].push(e2[k]);
                s.n[k].push(n[k]);
            }
            s.g00.push(d00 / det);
            s.g01.push(d01 / det);
            s.g11.push(d11 / det);
            s.inv00.push(1.0 / d00);
            s.inv11.push(1.0 / d11);
            s.inv22.push(1.0 / e2.length_squared());
        }
        s
    }

    /// The number of triangles.
    pub(crate) fn len(&self) -> usize {
        self.g00.len()
    }

    /// The squared distance from `p` to every triangle, into `out` (resized).
    /// Within a few ulps of the squared length of `p − closest_on_triangle(p, t)`.
    pub(crate) fn distances_squared(&self, p: DVec3, out: &mut Vec<f64>) {
        out.resize(self.len(), 0.0);
        crate::math::simd::dispatch(Distances { t: self, p, out });
    }
}

crate::math::simd::kernel!(
    /// [`distances_kernel`], compiled for the CPU.
    Distances<'a> { t: &'a Triangles, p: DVec3, out: &'a mut [f64] } => distances_kernel(t, p, out)
);

/// Squared distances from p to each triangle, without branches: the plane
/// inside the triangle (both barycentric coordinates and their sum in [0, 1]),
/// else the least of the three edges' distances (the closest point of a
/// triangle to a point outside its prism lies on its boundary).
#[inline(always)]
pub(crate) fn distances_kernel(t: &Triangles, p: DVec3, out: &mut [f64]) {
    let n = out.len();
    let (ax, ay, az) = (&t.a[0][..n], &t.a[1][..n], &t.a[2][..n]);
    let (e0x, e0y, e0z) = (&t.e0[0][..n], &t.e0[1][..n], &t.e0[2][..n]);
    let (e1x, e1y, e1z) = (&t.e1[0][..n], &t.e1[1][..n], &t.e1[2][..n]);
    let (e2x, e2y, e2z) = (&t.e2[0][..n], &t.e2[1][..n], &t.e2[2][..n]);
    let (nx, ny, nz) = (&t.n[0][..n], &t.n[1][..n], &t.n[2][..n]);
    let (g00, g01, g11) = (&t.g00[..n], &t.g01[..n], &t.g11[..n]);
    let (i00, i11, i22) = (&t.inv00[..n], &t.inv11[..n], &t.inv22[..n]);
    for i in 0..n {
        let (vx, vy, vz) = (p.x - ax[i], p.y - ay[i], p.z - az[i]);
        let s0 = vx * e0x[i] + vy * e0y[i] + vz * e0z[i];
        let s1 = vx * e1x[i] + vy * e1y[i] + vz * e1z[i];
        // Barycentric coordinates of the projection: G⁻¹ (s0, s1).
        let u = g11[i] * s0 - g01[i] * s1;
        let w = g00[i] * s1 - g01[i] * s0;
        let h = vx * nx[i] + vy * ny[i] + vz * nz[i];
        let plane = h * h;
        let t0 = (s0 * i00[i]).clamp(0.0, 1.0);
        let (rx, ry, rz) = (vx - t0 * e0x[i], vy - t0 * e0y[i], vz - t0 * e0z[i]);
        let d0 = rx * rx + ry * ry + rz * rz;
        let t1 = (s1 * i11[i]).clamp(0.0, 1.0);
        let (rx, ry, rz) = (vx - t1 * e1x[i], vy - t1 * e1y[i], vz - t1 * e1z[i]);
        let d1 = rx * rx + ry * ry + rz * rz;
        let (bx, by, bz) = (vx - e0x[i], vy - e0y[i], vz - e0z[i]);
        let t2 = ((bx * e2x[i] + by * e2y[i] + bz * e2z[i]) * i22[i]).clamp(0.0, 1.0);
        let (rx, ry, rz) = (bx - t2 * e2x[i], by - t2 * e2y[i], bz - t2 * e2z[i]);
        let d2 = rx * rx + ry * ry + rz * rz;
        let edge = d0.min(d1).min(d2);
        let inside = u >= 0.0 && w >= 0.0 && u + w <= 1.0;
        out[i] = if inside { plane } else { edge };
    }
}

/// Triangles per leaf below which a cell is not split.
const LEAF: usize = 32;

/// Levels of the octree below its root cell.
const DEPTH: u32 = 6;

/// A node: 8 children from `first`, or a leaf listing `candidates[first..first + len]`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Node {
    first: u32,
    len: u32,
    leaf: bool,
}

/// A subtree's nodes (its root first) and its leaves' lists.
type Subtree = (Vec<Node>, Vec<(u32, f64)>);

/// An octree over a box around triangles, each leaf listing the triangles
/// that can be nearest to a point in it (see the module's doc).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct NearestIndex {
    triangles: Vec<[DVec3; 3]>,
    soa: Triangles,
    root: Aabb,
    nodes: Vec<Node>,
    /// Each leaf's triangles with their distances to its centre, nearest first.
    candidates: Vec<(u32, f64)>,
    /// Slack on distances compared, for rounding.
    slack: f64,
}

impl NearestIndex {
    /// The index of `triangles` (each with an area; callers validate it),
    /// its octree over `region` grown to a cube around the triangles' box.
    /// Points outside the octree are answered by every triangle's distance.
    pub(crate) fn new(triangles: Vec<[DVec3; 3]>, region: Option<Aabb>) -> Self {
        let soa = Triangles::new(triangles.iter().copied());
        let bounds =
            Aabb::from_points(triangles.iter().flatten().copied()).unwrap_or(Aabb::new(DVec3::ZERO, DVec3::ZERO));
        let bounds = region.map_or(bounds, |r| r.union(&bounds));
        let half = 0.5 * bounds.size().max_element().max(1e-300);
        let root = Aabb::cube(bounds.center(), half * (1.0 + 1e-9));
        let slack = 1e-9 * bounds.size().length().max(1e-300);
        let mut s = Self { triangles, soa, root, nodes: Vec::new(), candidates: Vec::new(), slack };
        let all: Vec<u32> = (0..s.triangles.len() as u32).collect();
        (s.nodes, s.candidates) = s.subtree(root, &all, 0);
        s
    }

    /// The triangles of `from` that can be nearest to a point of `cell`,
    /// with their distances to its centre, nearest first.
    fn keep(&self, cell: &Aabb, from: &[u32]) -> Vec<(u32, f64)> {
        let c = cell.center();
        let h = 0.5 * cell.size().length();
        let mut d: Vec<(u32, f64)> =
            from.iter().map(|&i| (i, (closest_on_triangle(c, self.triangles[i as usize]).0 - c).length())).collect();
        let best = d.iter().map(|e| e.1).fold(f64::INFINITY, f64::min);
        let reach = best + 2.0 * h + self.slack;
        d.retain(|e| e.1 <= reach);
        d.sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        d
    }

    /// The subtree of `cell` choosing among `parent`: its nodes (its root
    /// first, a node's 8 children consecutive) and their lists. The top
    /// levels are built in parallel.
    fn subtree(&self, cell: Aabb, parent: &[u32], depth: u32) -> Subtree {
        use rayon::prelude::*;
        let kept = self.keep(&cell, parent);
        if kept.len() <= LEAF || depth >= DEPTH {
            return (vec![Node { first: 0, len: kept.len() as u32, leaf: true }], kept);
        }
        let list: Vec<u32> = kept.iter().map(|e| e.0).collect();
        let (lo, mid) = (cell.min(), cell.center());
        let half = 0.5 * cell.size();
        let child = |k: usize| {
            let corner = DVec3::new(
                if k & 1 == 0 { lo.x } else { mid.x },
                if k & 2 == 0 { lo.y } else { mid.y },
                if k & 4 == 0 { lo.z } else { mid.z },
            );
            self.subtree(Aabb::new(corner, corner + half), &list, depth + 1)
        };
        let children: Vec<Subtree> =
            if depth < 2 { (0..8).into_par_iter().map(child).collect() } else { (0..8).map(child).collect() };
        // [root, the children's roots, then the rest of each child's nodes].
        let mut nodes = Vec::with_capacity(1 + children.iter().map(|c| c.0.len()).sum::<usize>());
        nodes.push(Node { first: 1, len: 0, leaf: false });
        nodes.extend([Node { first: 0, len: 0, leaf: true }; 8]);
        let mut candidates = Vec::new();
        for (k, (sub, lists)) in children.into_iter().enumerate() {
            let base = nodes.len() as u32;
            let offset = candidates.len() as u32;
            // A child's local index j > 0 lands at base + j − 1; its root at 1 + k.
            let place = |n: &Node| Node { first: n.first + if n.leaf { offset } else { base - 1 }, ..*n };
            let mut placed = sub.iter().map(place);
            if let Some(root) = placed.next() {
                nodes[1 + k] = root;
            }
            nodes.extend(placed);
            candidates.extend(lists);
        }
        (nodes, candidates)
    }

    /// The leaf of `p` (its centre and its list); `None` outside the octree.
    fn leaf(&self, p: DVec3) -> Option<(DVec3, &[(u32, f64)])> {
        if !self.root.contains(p) {
            return None;
        }
        let mut node = self.nodes[0];
        let (mut lo, mut size) = (self.root.min(), self.root.size());
        while !node.leaf {
            size *= 0.5;
            let mid = lo + size;
            let (x, y, z) = (p.x >= mid.x, p.y >= mid.y, p.z >= mid.z);
            let k = usize::from(x) | usize::from(y) << 1 | usize::from(z) << 2;
            lo = DVec3::new(if x { mid.x } else { lo.x }, if y { mid.y } else { lo.y }, if z { mid.z } else { lo.z });
            node = self.nodes[node.first as usize + k];
        }
        Some((lo + 0.5 * size, &self.candidates[node.first as usize..(node.first + node.len) as usize]))
    }

    /// The nearest triangle to `p`: its index, closest point and feature;
    /// `None` for a non-finite point or no triangle. A leaf's triangles are
    /// tried nearest to its centre c first, and the search stops at the
    /// first that is farther from c than the best distance found plus |p − c|
    /// (no later one can be nearer).
    pub(crate) fn nearest(&self, p: DVec3) -> Option<(u32, DVec3, Feature)> {
        if !p.is_finite() {
            return None;
        }
        let mut best: Option<(f64, u32, DVec3, Feature)> = None;
        let consider = |best: &mut Option<(f64, u32, DVec3, Feature)>, i: u32| {
            let (q, f) = closest_on_triangle(p, self.triangles[i as usize]);
            let d = (q - p).length_squared();
            if best.is_none_or(|b| d < b.0) {
                *best = Some((d, i, q, f));
            }
        };
        match self.leaf(p) {
            Some((c, list)) => {
                let r = (p - c).length() + self.slack;
                for &(i, dc) in list {
                    if let Some((d2, ..)) = best {
                        let low = dc - r;
                        if low > 0.0 && low * low > d2 {
                            break;
                        }
                    }
                    consider(&mut best, i);
                }
            }
            None => {
                // Far from the surface: every triangle's distance, then the
                // exact best among the nearest (in a buffer kept by the thread).
                thread_local! {
                    static DISTANCES: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
                }
                DISTANCES.with_borrow_mut(|d| {
                    self.soa.distances_squared(p, d);
                    let least = d.iter().copied().fold(f64::INFINITY, f64::min).sqrt();
                    let reach = least + self.slack * (1.0 + least);
                    let reach = reach * reach;
                    for i in (0..d.len() as u32).filter(|&i| d[i as usize] <= reach) {
                        consider(&mut best, i);
                    }
                });
            }
        }
        best.map(|(_, i, q, f)| (i, q, f))
    }

    /// The number of octree nodes and the mean triangles listed per leaf.
    #[cfg(test)]
    fn stats(&self) -> (usize, f64) {
        let leaves: Vec<&Node> = self.nodes.iter().filter(|n| n.leaf).collect();
        (self.nodes.len(), leaves.iter().map(|n| f64::from(n.len)).sum::<f64>() / leaves.len().max(1) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::cloud;

    /// The UV sphere's triangles.
    fn sphere(lat: u32, lon: u32) -> Vec<[DVec3; 3]> {
        let (v, f) = crate::testing::uv_sphere(lat, lon);
        f.into_iter().map(|t| t.map(|k| v[k as usize])).collect()
    }

    /// A few triangles of every shape: thin, large, tilted, and apart.
    fn odd() -> Vec<[DVec3; 3]> {
        vec![
            [DVec3::ZERO, DVec3::X, DVec3::Y],
            [DVec3::new(2.0, 0.0, 0.0), DVec3::new(2.0, 1e-3, 0.0), DVec3::new(2.5, 0.0, 3.0)],
            [DVec3::new(-1.0, -1.0, 1.0), DVec3::new(1.0, -1.0, 1.5), DVec3::new(0.0, 1.0, 0.5)],
            [DVec3::new(0.0, 0.0, -2.0), DVec3::new(0.0, 0.1, -2.0), DVec3::new(0.1, 0.0, -2.1)],
        ]
    }

    #[test]
    fn the_kernel_equals_the_closest_point_construction() {
        for tris in [sphere(7, 9), odd()] {
            let soa = Triangles::new(tris.iter().copied());
            let mut d = Vec::new();
            for p in cloud(2000, DVec3::ZERO, 2.5) {
                soa.distances_squared(p, &mut d);
                for (t, &di) in tris.iter().zip(&d) {
                    let exact = (closest_on_triangle(p, *t).0 - p).length_squared();
                    assert!((di - exact).abs() <= 1e-12 * (1.0 + exact), "{p}: {di} against {exact}");
                }
            }
        }
    }

    #[test]
    fn the_wide_kernel_gives_the_baselines_bits() {
        let soa = Triangles::new(sphere(9, 13));
        let (mut wide, mut base) = (Vec::new(), Vec::new());
        for p in cloud(300, DVec3::ZERO, 1.5) {
            soa.distances_squared(p, &mut wide);
            crate::math::simd::at_baseline(|| soa.distances_squared(p, &mut base));
            assert_eq!(
                wide.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                base.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
        }
    }

    #[test]
    fn the_nearest_triangle_is_the_brute_forces() {
        for (tris, region) in
            [(sphere(13, 20), None), (odd(), None), (sphere(5, 6), Some(Aabb::cube(DVec3::ZERO, 3.0)))]
        {
            let index = NearestIndex::new(tris.clone(), region);
            // Inside the octree, near the surface and deep inside, and outside it.
            for p in cloud(5000, DVec3::ZERO, 1.2).into_iter().chain(cloud(500, DVec3::ZERO, 6.0)) {
                let Some((i, q, _)) = index.nearest(p) else { panic!("no triangle for {p}") };
                let best =
                    tris.iter().map(|t| (closest_on_triangle(p, *t).0 - p).length()).fold(f64::INFINITY, f64::min);
                let found = (q - p).length();
                assert!(found <= best * (1.0 + 1e-12) + 1e-15, "{p}: triangle {i} at {found}, the nearest at {best}");
            }
        }
        assert!(NearestIndex::new(odd(), None).nearest(DVec3::NAN).is_none());
    }

    #[test]
    fn leaves_list_few_triangles() {
        let index = NearestIndex::new(sphere(13, 20), None);
        let (nodes, mean) = index.stats();
        assert!(nodes < 200_000 && mean <= LEAF as f64, "{nodes} nodes, {mean} triangles per leaf");
    }
}
