//! Dirichlet free-form deformation (DFFD, survey §2.5.3, eq. 43; Moccozet and
//! Magnenat-Thalmann 1997, on Farin 1990).
//!
//! The control points need no lattice: their Voronoi diagram is the lattice.
//! A point p is located by its Sibson coordinates λ_i = a_i / a, where a is the
//! volume of the Voronoi cell p would have if it were inserted among the
//! control points and a_i the part of that cell stolen from control point i
//! (its *natural neighbours* are the i with a_i > 0). Then
//!
//! * **C0** (eq. 43): p += Σ λ_i v_i, which interpolates the vectors v_i and is
//!   smooth everywhere except at the control points, where it has kinks;
//! * **C1** (Farin's construction): the cubic Bernstein polynomial over the
//!   natural neighbours, F(p) = Σ_{|α|=3} b_α B_α(λ), on the local control net
//!   whose Bézier abscissae are (p_i + p_j + p_k)/3 and whose ordinates are
//!   b_iii = v_i, b_iij = v_i + G_i (p_j − p_i)/3 (G_i the gradient of the
//!   displacement at p_i) and, for distinct i, j, k, Farin's choice
//!   b_ijk = (b_iij + b_iik + b_jji + b_jjk + b_kki + b_kkj)/4 − (v_i + v_j + v_k)/6,
//!   which reproduces every quadratic field (the ordinates are then its blossom,
//!   checked in a test). Its gradient at p_i is G_i: C1 at the control points too.
//!
//! The gradients G_i are given, zero (each handle moves a flat neighbourhood
//! along) or, by default, estimated by weighted least squares over the Voronoi
//! neighbours of p_i, which is exact for affine fields.
//!
//! **Frame.** Sibson coordinates exist only inside the convex hull of the
//! control points, so eight fixed points (v = 0, G = 0) are added at the corners
//! of the *frame*, the points' bounding box grown by a margin. The frame is the
//! support: inside it every point has coordinates, outside it f is the identity,
//! and f tends to the identity at its faces, where only corner points remain
//! natural neighbours. The cells of the hull points are unbounded; they are cut
//! at 10³ frame diagonals, which changes the coordinates only within about 10⁻³
//! diagonal of the frame's faces (where f is the identity to about 10⁻⁴ v),
//! and adds a rounding noise of about 10⁻¹³ diagonal to the volumes.
//!
//! **The Voronoi structure** is built here, not taken from a crate: the
//! maintained Delaunay crates of Rust (spade, delaunator) are planar, and none
//! computes natural-neighbour volumes. Each control point's cell is cut out of
//! a box by the bisector planes of the others (nearest first, stopping when no
//! further point can reach the cell), the dual of Bowyer–Watson's Delaunay
//! tetrahedralisation without its predicates: degenerate configurations
//! (cospherical points, where a Voronoi vertex is shared by more than four
//! cells, and coplanar ones) only produce zero-area faces, which are dropped,
//! and the volumes are continuous functions of the planes. A stolen volume a_i
//! is the volume of cell i on p's side of the bisector of p and p_i, summed as
//! cones from a point of that plane, so that the cut face costs nothing; the
//! natural neighbours are found by a walk over the Voronoi neighbours from the
//! nearest control point (they are connected, the stolen regions tiling p's
//! cell).
//!
//! **Points are located through the Delaunay tetrahedra** of the control
//! points and frame corners ([`crate::math::delaunay`]) by Watson's method
//! ([`crate::math::natural`]): a point's stolen volumes are sums of one small signed
//! volume per tetrahedron whose sphere holds it, with no cell clipped
//! (on 10⁵ points, 13× faster than the clipping for C0 and 8× for C1). The clipping above remains
//! the reference, and the way for the rare points (about 0.2 %) that lie
//! within 10⁻⁵ circumradius of a face's plane, where Watson's signed volumes
//! cancel badly. The two agree to 10⁻⁹ in every coordinate inside the
//! frame's inner 80 % (a test on scattered, grid, cospherical and coplanar
//! control points). Nearer its faces, where the tetrahedra are large, they
//! were seen to differ by up to 3·10⁻⁸ of the largest control vector (2
//! points in 2 000, 0.1 diagonal from a face; the tetrahedra's Σλ_i p_i
//! missing x by 5·10⁻¹¹ there, the cells' by 2·10⁻¹³).
//!
//! The Jacobian is the trait's central difference (the Sibson coordinates are
//! C1 away from the control points).

use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::delaunay::Tetrahedra;
use crate::math::natural::{Marks, Search, Watson};
use crate::math::polytope::{Cell, Polytope};
use crate::math::real::powi;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use rstar::{primitives::GeomWithData, RTree};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The most control points a DFFD takes (its cells cost O(n log n) each to build).
pub const MAX_CONTROL_POINTS: usize = 20_000;

/// How far the unbounded cells of the hull points are cut, in frame diagonals.
const FAR: f64 = 1e3;

/// Tolerance of the cell construction, in frame diagonals.
const EPS: f64 = 1e-10;

/// How the deformation interpolates the control vectors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Continuity {
    /// Eq. 43: Sibson's linear interpolation, kinks at the control points.
    C0,
    /// Farin's cubic Bernstein polynomial on the Sibson coordinates.
    #[default]
    C1,
}

/// The gradients G_i of the displacement at the control points (C1 only).
#[derive(Clone, Debug, PartialEq, Default)]
pub enum Gradients {
    /// Weighted least squares over each point's Voronoi neighbours (exact for affine fields).
    #[default]
    Estimated,
    /// G_i = 0: every control point carries a flat neighbourhood.
    Zero,
    /// Given, one per control point (columns ∂v/∂x, ∂v/∂y, ∂v/∂z).
    Given(Vec<DMat3>),
}

/// Per-query work space, reused across the points of a chunk.
#[derive(Debug, Default)]
struct Scratch {
    /// The control points a search of the cells has seen.
    seen: Marks,
    stack: Vec<usize>,
    dist: Vec<f64>,
    found: Vec<(usize, f64)>,
    /// The search of the tetrahedra.
    search: Search,
}

/// A validated DFFD.
#[derive(Debug)]
pub struct Dffd {
    /// The control points, then the 8 frame corners.
    points: Vec<DVec3>,
    displacements: Vec<DVec3>,
    gradients: Vec<DMat3>,
    cells: Vec<Cell>,
    /// Per cell, the distance from its control point to its farthest vertex.
    reach: Vec<f64>,
    /// Per cell and face, the face's area vector A (the fan's cross products
    /// from its first vertex o) and A·o: a face wholly on x's side adds
    /// (A·o − A·r)/6 to the stolen volume without being clipped.
    areas: Vec<Vec<(DVec3, f64)>>,
    tree: RTree<GeomWithData<[f64; 3], usize>>,
    /// The Delaunay tetrahedra, where they could be built.
    watson: Option<Watson>,
    frame: Aabb,
    continuity: Continuity,
    /// Distance below which p is a control point.
    snap: f64,
    /// Volume below which a stolen volume is zero.
    tiny: f64,
}

impl Dffd {
    /// The DFFD moving each control point `points[i]` by `displacements[i]`,
    /// inside the frame of the points' bounding box grown by `margin` (half
    /// its diagonal by default).
    ///
    /// # Errors
    /// Non-finite values, lengths that differ, no point, too many points,
    /// two points closer than 10⁻⁹ of the frame (`points[j]`), a margin ≤ 0,
    /// given gradients of the wrong count or non-finite.
    pub fn new(
        points: &[DVec3],
        displacements: &[DVec3],
        continuity: Continuity,
        gradients: Gradients,
        margin: Option<f64>,
    ) -> Result<Self, ParamError> {
        for (i, p) in points.iter().enumerate() {
            crate::error::finite3(&format!("points[{i}]"), p.to_array())?;
        }
        for (i, v) in displacements.iter().enumerate() {
            crate::error::finite3(&format!("displacements[{i}]"), v.to_array())?;
        }
        if displacements.len() != points.len() {
            return Err(ParamError::invalid(
                "displacements",
                format!("{} displacements for {} points", displacements.len(), points.len()),
            ));
        }
        if points.is_empty() {
            return Err(ParamError::invalid("points", "a DFFD needs at least one control point"));
        }
        if points.len() > MAX_CONTROL_POINTS {
            return Err(ParamError::out_of_range(
                "points",
                points.len() as f64,
                format!("at most {MAX_CONTROL_POINTS} control points"),
            ));
        }
        let bounds = Aabb::from_points(points.iter().copied()).unwrap_or(Aabb::new(DVec3::ZERO, DVec3::ZERO));
        let diagonal = bounds.size().length();
        let margin = match margin {
            Some(m) => crate::error::positive("margin", m)?,
            None if diagonal > 0.0 => 0.5 * diagonal,
            None => 1.0,
        };
        let frame = bounds.expanded(margin);
        let scale = frame.size().length();
        let eps = EPS * scale;
        let n = points.len();
        let mut all: Vec<DVec3> = points.to_vec();
        all.extend(frame.corners());
        let mut vectors = displacements.to_vec();
        vectors.extend([DVec3::ZERO; 8]);
        let tree = RTree::bulk_load(all.iter().enumerate().map(|(i, p)| GeomWithData::new(p.to_array(), i)).collect());
        // Coincident control points have no bisector.
        for (i, p) in points.iter().enumerate() {
            let mut near = tree.nearest_neighbor_iter(&p.to_array());
            let (a, b) = (near.next(), near.next());
            if let Some(other) = [a, b].into_iter().flatten().find(|q| q.data != i) {
                if (DVec3::from_array(*other.geom()) - *p).length() <= 1e-9 * scale {
                    let (lo, hi) = (i.min(other.data), i.max(other.data));
                    return Err(ParamError::invalid(
                        &format!("points[{hi}]"),
                        format!("coincides with points[{lo}]: the Voronoi cells need distinct control points"),
                    ));
                }
            }
        }
        let far = Aabb::cube(frame.center(), FAR * scale);
        let cells: Vec<Cell> = {
            use rayon::prelude::*;
            (0..all.len())
                .into_par_iter()
                .map(|i| {
                    let p = all[i];
                    let mut poly = Polytope::cuboid(&far);
                    let mut radius = poly.radius(p);
                    for q in tree.nearest_neighbor_iter(&p.to_array()).skip(1) {
                        let o = DVec3::from_array(*q.geom());
                        let dist = (o - p).length();
                        if dist > 2.0 * radius + eps {
                            break;
                        }
                        let normal = (o - p) / dist;
                        poly.clip(normal, normal.dot(0.5 * (o + p)), eps, q.data as u32);
                        radius = poly.radius(p);
                    }
                    poly.into_cell(eps)
                })
                .collect()
        };
        let gradients = match gradients {
            Gradients::Zero => vec![DMat3::ZERO; n + 8],
            Gradients::Given(g) => {
                if g.len() != n {
                    return Err(ParamError::invalid("gradients", format!("{} gradients for {n} points", g.len())));
                }
                for (i, m) in g.iter().enumerate() {
                    if !m.is_finite() {
                        return Err(ParamError::invalid(&format!("gradients[{i}]"), "must be finite"));
                    }
                }
                let mut g = g;
                g.extend([DMat3::ZERO; 8]);
                g
            }
            Gradients::Estimated => {
                let mut g: Vec<DMat3> = (0..n).map(|i| estimate_gradient(i, &all, &vectors, &cells[i])).collect();
                g.extend([DMat3::ZERO; 8]);
                g
            }
        };
        let reach = cells
            .iter()
            .zip(&all)
            .map(|(c, p)| c.vertices.iter().map(|v| (*v - *p).length()).fold(0.0, f64::max))
            .collect();
        let areas = cells
            .iter()
            .map(|c| {
                c.faces
                    .iter()
                    .map(|f| {
                        let o = f.vertices.first().map_or(DVec3::ZERO, |&k| c.vertices[k as usize]);
                        let a: DVec3 = f
                            .vertices
                            .windows(2)
                            .skip(1)
                            .map(|w| (c.vertices[w[0] as usize] - o).cross(c.vertices[w[1] as usize] - o))
                            .sum();
                        (a, a.dot(o))
                    })
                    .collect()
            })
            .collect();
        let watson = Tetrahedra::in_box(&all, n).map(|d| Watson::new(&all, &vectors, d, &frame));
        Ok(Self {
            points: all,
            displacements: vectors,
            gradients,
            cells,
            reach,
            areas,
            watson,
            tree,
            frame,
            continuity,
            snap: 1e-9 * scale,
            tiny: 1e-24 * scale * scale * scale,
        })
    }

    /// The frame: the support, whose corners are the 8 fixed control points
    /// following the given ones.
    #[must_use]
    pub fn frame(&self) -> Aabb {
        self.frame
    }

    /// The control points' gradients G_i (estimated, zero or given).
    #[must_use]
    pub fn gradients(&self) -> &[DMat3] {
        &self.gradients[..self.points.len() - 8]
    }

    /// The Voronoi neighbours of control point `i` (indices past the given
    /// points are frame corners); empty for an index out of range.
    #[must_use]
    pub fn voronoi_neighbours(&self, i: usize) -> Vec<usize> {
        let mut out: Vec<usize> = self
            .cells
            .get(i)
            .map(|c| c.faces.iter().filter_map(|f| f.neighbour.map(|k| k as usize)).collect())
            .unwrap_or_default();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The edges of control point `i`'s Voronoi cell (each once); empty for an
    /// index out of range. The cells of the frame corners reach the far cut.
    #[must_use]
    pub fn voronoi_edges(&self, i: usize) -> Vec<(DVec3, DVec3)> {
        let Some(cell) = self.cells.get(i) else {
            return Vec::new();
        };
        let mut edges: Vec<(u32, u32)> = cell
            .faces
            .iter()
            .flat_map(|f| {
                let k = f.vertices.len();
                (0..k).map(move |e| {
                    let (a, b) = (f.vertices[e], f.vertices[(e + 1) % k]);
                    (a.min(b), a.max(b))
                })
            })
            .collect();
        edges.sort_unstable();
        edges.dedup();
        edges.into_iter().map(|(a, b)| (cell.vertices[a as usize], cell.vertices[b as usize])).collect()
    }

    /// The Sibson coordinates of `p`: (natural neighbour, λ_i) with λ_i > 0,
    /// Σ λ_i = 1 and Σ λ_i p_i = p; empty outside the frame. Indices past the
    /// given points are frame corners.
    #[must_use]
    pub fn sibson(&self, p: DVec3) -> Vec<(usize, f64)> {
        let mut scratch = Scratch::default();
        self.sibson_into(p, &mut scratch);
        scratch.found
    }

    fn sibson_into(&self, x: DVec3, s: &mut Scratch) {
        s.found.clear();
        if !self.frame.contains(x) || !x.is_finite() {
            return;
        }
        if let Some(w) = &self.watson {
            if w.coordinates(x, &mut s.search, &mut s.found) {
                return;
            }
        }
        self.sibson_from_cells(x, s);
    }

    /// Sibson coordinates by clipping the cells of the natural neighbours.
    fn sibson_from_cells(&self, x: DVec3, s: &mut Scratch) {
        let Some(nearest) = self.tree.nearest_neighbor(&x.to_array()) else {
            return;
        };
        let m = nearest.data;
        if (self.points[m] - x).length() <= self.snap {
            s.found.push((m, 1.0));
            return;
        }
        let generation = s.seen.next(self.points.len());
        s.stack.clear();
        s.stack.push(m);
        s.seen.stamp[m] = generation;
        let mut total = 0.0;
        while let Some(v) = s.stack.pop() {
            let a = self.stolen(v, x, &mut s.dist);
            if a <= self.tiny {
                continue;
            }
            total += a;
            s.found.push((v, a));
            for f in &self.cells[v].faces {
                if let Some(k) = f.neighbour {
                    let k = k as usize;
                    if s.seen.stamp[k] != generation {
                        s.seen.stamp[k] = generation;
                        s.stack.push(k);
                    }
                }
            }
        }
        if total > 0.0 {
            for e in &mut s.found {
                e.1 /= total;
            }
        } else {
            s.found.clear();
            s.found.push((m, 1.0));
        }
    }

    /// The volume of cell v on x's side of their bisector.
    fn stolen(&self, v: usize, x: DVec3, dist: &mut Vec<f64>) -> f64 {
        let cell = &self.cells[v];
        let pv = self.points[v];
        // The bisector is |p_v − x|/2 from p_v: beyond the cell's farthest vertex, nothing is stolen.
        if 0.5 * (pv - x).length() >= self.reach[v] {
            return 0.0;
        }
        // Keep n·y ≤ d: the points nearer to x than to p_v.
        let n = pv - x;
        let d = 0.5 * (pv.length_squared() - x.length_squared());
        dist.clear();
        let mut any = false;
        for c in &cell.vertices {
            let s = n.dot(*c) - d;
            any |= s < 0.0;
            dist.push(s);
        }
        if !any {
            return 0.0;
        }
        // Cones from r, a point of the cut plane: the cut face adds nothing.
        let r = 0.5 * (pv + x);
        let mut volume = 0.0;
        for (f, &(area, ao)) in cell.faces.iter().zip(&self.areas[v]) {
            let k = f.vertices.len();
            let (mut inside, mut outside) = (true, true);
            for &i in &f.vertices {
                let si = dist[i as usize];
                inside &= si <= 0.0;
                outside &= si >= 0.0;
            }
            if inside {
                volume += (ao - area.dot(r)) / 6.0;
                continue;
            }
            if outside {
                continue;
            }
            let mut first: Option<DVec3> = None;
            let mut prev = DVec3::ZERO;
            let mut area = DVec3::ZERO;
            let mut emit = |q: DVec3| match first {
                None => {
                    first = Some(q);
                    prev = q;
                }
                Some(o) => {
                    area += (prev - o).cross(q - o);
                    prev = q;
                }
            };
            for e in 0..k {
                let (ia, ib) = (f.vertices[e] as usize, f.vertices[(e + 1) % k] as usize);
                let (sa, sb) = (dist[ia], dist[ib]);
                let a = cell.vertices[ia];
                if sa <= 0.0 {
                    emit(a);
                }
                if (sa < 0.0 && sb > 0.0) || (sa > 0.0 && sb < 0.0) {
                    emit(a + (cell.vertices[ib] - a) * (sa / (sa - sb)));
                }
            }
            if let Some(o) = first {
                volume += area.dot(o - r) / 6.0;
            }
        }
        volume.max(0.0)
    }

    /// The displacement at x from its Sibson coordinates in `s.found`.
    fn displacement(&self, s: &Scratch) -> DVec3 {
        match self.continuity {
            Continuity::C0 => s.found.iter().map(|&(i, l)| self.displacements[i] * l).sum(),
            Continuity::C1 => self.bernstein(&s.found),
        }
    }

    /// Farin's cubic Σ_{|α|=3} b_α B_α(λ), in O(n²) with Σ λ = 1:
    /// F = Σ λ_i³ v_i + 3 Σ_{i≠j} λ_i² λ_j b_iij + T, where the sum over distinct
    /// i, j, k is T = (3/2) Σ_{i≠j} λ_i λ_j (1 − λ_i − λ_j) b_iij
    /// − (1/2) Σ_i λ_i v_i ((1 − λ_i)² − Q + λ_i²), Q = Σ λ_j².
    #[inline(always)]
    fn bernstein(&self, lambda: &[(usize, f64)]) -> DVec3 {
        let q: f64 = lambda.iter().map(|e| e.1 * e.1).sum();
        let mut f = DVec3::ZERO;
        for &(i, li) in lambda {
            let (vi, gi, pi) = (self.displacements[i], self.gradients[i], self.points[i]);
            f += vi * (li * li * li - 0.5 * li * ((1.0 - li) * (1.0 - li) - q + li * li));
            // Σ_j w_ij b_iij = v_i Σ_j w_ij + G_i (Σ_j w_ij p_j − p_i Σ_j w_ij)/3: one product by G_i per i.
            let (mut w, mut wp) = (0.0, DVec3::ZERO);
            for &(j, lj) in lambda {
                if j == i {
                    continue;
                }
                let wij = li * lj * (3.0 * li + 1.5 * (1.0 - li - lj));
                w += wij;
                wp += self.points[j] * wij;
            }
            f += vi * w + gi * ((wp - pi * w) / 3.0);
        }
        f
    }

    fn apply_with(&self, p: DVec3, s: &mut Scratch) -> DVec3 {
        self.sibson_into(p, s);
        self.displaced(p, s)
    }

    /// p moved by the displacement of its Sibson coordinates in `s.found`
    /// (none: p itself).
    fn displaced(&self, p: DVec3, s: &Scratch) -> DVec3 {
        if s.found.is_empty() {
            return p;
        }
        p + self.displacement(s)
    }
}

/// G_i from the Voronoi neighbours j of p_i: minimises
/// Σ |v_j − v_i − G (p_j − p_i)|² / |p_j − p_i|².
fn estimate_gradient(i: usize, points: &[DVec3], vectors: &[DVec3], cell: &Cell) -> DMat3 {
    let mut m = DMat3::ZERO;
    let mut r = DMat3::ZERO;
    for f in &cell.faces {
        let Some(j) = f.neighbour else { continue };
        let d = points[j as usize] - points[i];
        let w = 1.0 / d.length_squared();
        let dv = vectors[j as usize] - vectors[i];
        m += crate::math::outer(d, d * w);
        r += crate::math::outer(dv, d * w);
    }
    // G M = R; faces of one neighbour counted once each side alike.
    if m.determinant().abs() > 1e-12 * powi(m.to_cols_array().iter().map(|x| x.abs()).fold(0.0, f64::max), 3) {
        r * m.inverse()
    } else {
        DMat3::ZERO
    }
}

crate::math::simd::kernel!(
    /// DFFD on a chunk through the tetrahedra, compiled for the CPU: C0 sums
    /// the corners' weighted vectors directly, C1 gathers the coordinates for
    /// Farin's cubic. The points that fall back to the cells go to `missed`.
    WatsonChunk<'a> {
        dffd: &'a Dffd,
        watson: &'a Watson,
        points: &'a mut [DVec3],
        scratch: &'a mut Scratch,
        missed: &'a mut Vec<usize>,
    } => {
        for (i, p) in points.iter_mut().enumerate() {
            if !(dffd.frame.contains(*p) && p.is_finite()) {
                continue;
            }
            let d = match dffd.continuity {
                Continuity::C0 => watson.interpolate(*p, &mut scratch.search),
                Continuity::C1 => watson
                    .coordinates(*p, &mut scratch.search, &mut scratch.found)
                    .then(|| dffd.bernstein(&scratch.found)),
            };
            match d {
                Some(d) => *p += d,
                None => missed.push(i),
            }
        }
    }
);

impl Deformation for Dffd {
    fn apply(&self, p: DVec3) -> DVec3 {
        let mut q = [p];
        self.apply_chunk(&mut q);
        q[0]
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.frame)
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        let mut s = Scratch::default();
        if let Some(watson) = &self.watson {
            let mut missed = Vec::new();
            crate::math::simd::dispatch(WatsonChunk {
                dffd: self,
                watson,
                points,
                scratch: &mut s,
                missed: &mut missed,
            });
            // Straight to the cells: these points, inside the frame, failed the tetrahedra.
            for i in missed {
                s.found.clear();
                self.sibson_from_cells(points[i], &mut s);
                points[i] = self.displaced(points[i], &s);
            }
            return;
        }
        for p in points {
            *p = self.apply_with(*p, &mut s);
        }
    }
}

/// How a DFFD interpolates (survey §2.5.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ContinuityName {
    /// Eq. 43: Sibson's interpolation, kinks at the control points.
    C0,
    /// Farin's cubic Bernstein polynomial on the Sibson coordinates: smooth everywhere.
    #[default]
    C1,
}

/// The gradients of a C1 DFFD's displacement at its control points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GradientsName {
    /// Least squares over each point's Voronoi neighbours (affine fields come out exact).
    #[default]
    Estimated,
    /// Zero: each control point carries a flat neighbourhood along.
    Zero,
}

/// Parameters of `kind = "dffd"` (survey §2.5.3, eq. 43; Moccozet and
/// Magnenat-Thalmann): control points anywhere, their Voronoi diagram as the lattice.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DffdSpec {
    /// The control points `[x, y, z]`, distinct.
    pub points: Vec<[f64; 3]>,
    /// The vector `[dx, dy, dz]` each control point moves by (same count as `points`).
    pub displacements: Vec<[f64; 3]>,
    /// `c1` (default) or `c0`.
    #[serde(default)]
    pub continuity: ContinuityName,
    /// For `c1`: `estimated` (default) or `zero`.
    #[serde(default)]
    pub gradients: GradientsName,
    /// The fixed frame around the points (the support), grown by this length; half their bounding diagonal by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
}

impl DffdSpec {
    /// The validated DFFD.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::blend::dffd::Dffd, ParamError> {
        use crate::blend::dffd::{Continuity, Dffd, Gradients};
        let p: Vec<DVec3> = self.points.iter().map(|q| DVec3::from_array(*q)).collect();
        let v: Vec<DVec3> = self.displacements.iter().map(|q| DVec3::from_array(*q)).collect();
        let continuity = match self.continuity {
            ContinuityName::C0 => Continuity::C0,
            ContinuityName::C1 => Continuity::C1,
        };
        let gradients = match self.gradients {
            GradientsName::Estimated => Gradients::Estimated,
            GradientsName::Zero => Gradients::Zero,
        };
        Dffd::new(&p, &v, continuity, gradients, self.margin)
    }
}

impl KindSpec for DffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let Ok(d) = self.technique() else {
            return Vec::new();
        };
        // The Voronoi cells that serve as the lattice, cut at the control points' box
        // grown by 15%, and the moved points' vectors.
        let pts: Vec<DVec3> = self.points.iter().map(|p| DVec3::from_array(*p)).collect();
        let mut h = Vec::new();
        if let Some(b) = crate::Aabb::from_points(pts.iter().copied()) {
            let grow = 0.15 * (b.max() - b.min()).max_element().max(1e-9);
            let view = crate::Aabb::new(b.min() - DVec3::splat(grow), b.max() + DVec3::splat(grow));
            let cells = (0..pts.len())
                .flat_map(|i| d.voronoi_edges(i))
                .filter_map(|(a, b)| crate::handle::clip_segment(a, b, &view))
                .collect();
            h.push(Handle::new(Role::Reference, Shape::Segments(cells), "points"));
        }
        h.extend(pts.iter().zip(&self.displacements).enumerate().filter(|(_, (_, v))| **v != [0.0; 3]).map(
            |(i, (p, v))| {
                let shape = Shape::Arrow { from: *p, to: *p + DVec3::from_array(*v) };
                Handle::new(Role::Deformed, shape, format!("displacements[{i}]"))
            },
        ));
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::cloud;

    fn scattered(n: usize, seed: f64) -> Vec<DVec3> {
        (0..n)
            .map(|i| {
                let t = i as f64 * 1.618 + seed;
                DVec3::new((t * 12.9898).sin(), (t * 78.233).sin(), (t * 37.719).sin()) * 0.9
            })
            .collect()
    }

    fn grid() -> Vec<DVec3> {
        let mut out = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    out.push(DVec3::new(f64::from(i), f64::from(j), f64::from(k)) - DVec3::ONE);
                }
            }
        }
        out
    }

    /// Cospherical: the 8 cube corners and the 6 face centres' directions on the unit sphere, plus the centre.
    fn sphere() -> Vec<DVec3> {
        let mut out: Vec<DVec3> = Aabb::cube(DVec3::ZERO, 1.0).corners().iter().map(|c| c.normalize()).collect();
        out.extend([DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z]);
        out.push(DVec3::ZERO);
        out
    }

    /// Coplanar: a square grid in z = 0.
    fn plane() -> Vec<DVec3> {
        let mut out = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                out.push(DVec3::new(f64::from(i), f64::from(j), 0.0) / 3.0);
            }
        }
        out
    }

    fn dffd(points: &[DVec3], continuity: Continuity, gradients: Gradients) -> Dffd {
        let v: Vec<DVec3> = points.iter().map(|p| DVec3::new(p.y, -p.x, p.z * p.z) * 0.1).collect();
        Dffd::new(points, &v, continuity, gradients, None).unwrap()
    }

    /// Points well inside the frame (away from its faces, where the far cut acts).
    fn samples(f: &Dffd, n: usize) -> Vec<DVec3> {
        let fr = f.frame();
        cloud(n, fr.center(), 1.0).into_iter().map(|q| fr.center() + (q - fr.center()) * fr.size() * 0.4).collect()
    }

    #[test]
    fn sibson_coordinates_are_a_partition_of_unity_with_linear_precision() {
        for (name, pts) in
            [("scattered", scattered(40, 0.0)), ("grid", grid()), ("sphere", sphere()), ("plane", plane())]
        {
            let f = dffd(&pts, Continuity::C0, Gradients::Zero);
            for x in samples(&f, 400) {
                let s = f.sibson(x);
                assert!(!s.is_empty(), "{name}: {x:?}");
                let sum: f64 = s.iter().map(|e| e.1).sum();
                let centroid: DVec3 = s.iter().map(|&(i, l)| f.points[i] * l).sum();
                assert!(s.iter().all(|e| e.1 > 0.0), "{name}");
                assert!((sum - 1.0).abs() < 1e-12, "{name}: Σλ = {sum}");
                assert!((centroid - x).length() < 1e-9, "{name}: Σλp = {centroid:?} for {x:?}");
            }
        }
    }

    #[test]
    fn the_tetrahedra_give_the_coordinates_that_the_cells_give() {
        for (name, pts) in
            [("scattered", scattered(60, 0.5)), ("grid", grid()), ("sphere", sphere()), ("plane", plane())]
        {
            let f = dffd(&pts, Continuity::C0, Gradients::Zero);
            let w = f.watson.as_ref().unwrap_or_else(|| panic!("{name}: no tetrahedra"));
            let (mut s, mut fast) = (Scratch::default(), 0);
            for x in samples(&f, 2000) {
                let mut cells = Scratch::default();
                f.sibson_from_cells(x, &mut cells);
                if !w.coordinates(x, &mut s.search, &mut s.found) {
                    continue;
                }
                fast += 1;
                // C0's kernel sums the corners without gathering coordinates: the same displacement.
                let by_cells: DVec3 = cells.found.iter().map(|&(i, l)| f.displacements[i] * l).sum();
                assert!((f.apply(x) - x - by_cells).length() < 1e-9, "{name} at {x:?}: C0 displacement");
                let mut a = s.found.clone();
                let mut b = cells.found.clone();
                a.sort_by_key(|e| e.0);
                b.sort_by_key(|e| e.0);
                let lambda = |v: &[(usize, f64)], i: usize| v.iter().find(|e| e.0 == i).map_or(0.0, |e| e.1);
                for i in a.iter().chain(&b).map(|e| e.0) {
                    let (p, q) = (lambda(&a, i), lambda(&b, i));
                    assert!(
                        (p - q).abs() < 1e-9,
                        "{name} at {x:?}: λ_{i} = {p} from the tetrahedra, {q} from the cells\n{a:?}\n{b:?}"
                    );
                }
            }
            assert!(fast > 1900, "{name}: {fast} of 2000 points from the tetrahedra");
        }
    }

    #[test]
    fn extreme_scales_and_degenerate_sets_give_finite_coordinates() {
        let collinear: Vec<DVec3> = (0..6).map(|i| DVec3::X * f64::from(i)).collect();
        let close = vec![DVec3::ZERO, DVec3::X * 1e-8, DVec3::Y];
        for (name, pts, scale) in [
            ("tiny", scattered(30, 8.0), 1e-150),
            ("huge", scattered(30, 8.0), 1e150),
            ("far from the origin", scattered(30, 8.0), 1.0),
            ("collinear", collinear, 1.0),
            ("two close", close, 1.0),
            ("one", vec![DVec3::ONE], 1.0),
        ] {
            let offset = if name == "far from the origin" { DVec3::splat(1e8) } else { DVec3::ZERO };
            let pts: Vec<DVec3> = pts.iter().map(|p| *p * scale + offset).collect();
            let f = dffd(&pts, Continuity::C0, Gradients::Zero);
            for x in samples(&f, 300) {
                let s = f.sibson(x);
                let sum: f64 = s.iter().map(|e| e.1).sum();
                assert!(!s.is_empty() && (sum - 1.0).abs() < 1e-9, "{name}: Σλ = {sum} at {x:?}");
                assert!(f.apply(x).is_finite(), "{name} at {x:?}");
            }
        }
    }

    #[test]
    fn the_natural_neighbours_of_a_control_point_are_itself() {
        let pts = scattered(30, 1.0);
        let f = dffd(&pts, Continuity::C0, Gradients::Zero);
        for (i, p) in pts.iter().enumerate() {
            assert_eq!(f.sibson(*p), vec![(i, 1.0)]);
        }
    }

    #[test]
    fn both_versions_interpolate_the_control_vectors() {
        for c in [Continuity::C0, Continuity::C1] {
            let pts = grid();
            let v: Vec<DVec3> = (0..pts.len()).map(|i| DVec3::new((i as f64).sin(), 0.3, -0.2) * 0.1).collect();
            let f = Dffd::new(&pts, &v, c, Gradients::Estimated, None).unwrap();
            for (p, v) in pts.iter().zip(&v) {
                assert!((f.apply(*p) - (*p + *v)).length() < 1e-12, "{c:?}");
                // Near the point too (continuity at the control point).
                let q = *p + DVec3::new(1e-6, -2e-6, 1e-6);
                assert!((f.apply(q) - (q + *v)).length() < 1e-4, "{c:?}");
            }
        }
    }

    #[test]
    fn affine_fields_are_reproduced_by_both_versions() {
        let a = DMat3::from_cols_array(&[0.1, 0.02, -0.03, 0.05, -0.1, 0.02, 0.0, 0.04, 0.07]);
        let t = DVec3::new(0.1, -0.2, 0.05);
        for pts in [scattered(50, 2.0), grid(), sphere()] {
            // The frame corners stay fixed, so the affine field holds well inside only: use a large margin.
            let v: Vec<DVec3> = pts.iter().map(|p| a * *p + t).collect();
            for c in [Continuity::C0, Continuity::C1] {
                let f = Dffd::new(&pts, &v, c, Gradients::Estimated, None).unwrap();
                // Sibson coordinates of points whose natural neighbours are all given points.
                for x in cloud(300, DVec3::ZERO, 0.5) {
                    let s = f.sibson(x);
                    if s.iter().any(|e| e.0 >= pts.len()) {
                        continue;
                    }
                    let g_ok = s.iter().all(|e| (f.gradients[e.0] - a).to_cols_array().iter().all(|x| x.abs() < 1e-9));
                    if c == Continuity::C1 && !g_ok {
                        continue;
                    }
                    assert!((f.apply(x) - (x + a * x + t)).length() < 1e-9, "{c:?} at {x:?}");
                }
            }
        }
    }

    #[test]
    fn the_c1_version_reproduces_quadratic_fields_with_their_gradients() {
        // v(p) = (x², yz, x − z²): the Bézier ordinates are its blossom.
        let field = |p: DVec3| DVec3::new(p.x * p.x, p.y * p.z, p.x - p.z * p.z);
        let grad = |p: DVec3| {
            DMat3::from_cols(
                DVec3::new(2.0 * p.x, 0.0, 1.0),
                DVec3::new(0.0, p.z, 0.0),
                DVec3::new(0.0, p.y, -2.0 * p.z),
            )
        };
        let mut pts = scattered(60, 3.0);
        // Corners of the frame hold v = 0 ≠ the field: keep to points far from them.
        pts.extend(Aabb::cube(DVec3::ZERO, 1.6).corners());
        let v: Vec<DVec3> = pts.iter().map(|p| field(*p)).collect();
        let g: Vec<DMat3> = pts.iter().map(|p| grad(*p)).collect();
        let f = Dffd::new(&pts, &v, Continuity::C1, Gradients::Given(g), None).unwrap();
        let mut checked = 0;
        for x in cloud(500, DVec3::ZERO, 1.0) {
            let s = f.sibson(x);
            if s.is_empty() || s.iter().any(|e| e.0 >= pts.len()) {
                continue;
            }
            checked += 1;
            assert!((f.apply(x) - (x + field(x))).length() < 1e-9, "at {x:?}");
        }
        assert!(checked > 200, "{checked}");
        // The C0 version does not (it is only linear-precise).
        let f0 = Dffd::new(&pts, &v, Continuity::C0, Gradients::Zero, None).unwrap();
        let worst =
            cloud(200, DVec3::ZERO, 0.8).into_iter().map(|x| (f0.apply(x) - x - field(x)).length()).fold(0.0, f64::max);
        assert!(worst > 1e-3, "{worst}");
    }

    /// One-sided finite-difference derivatives of f along `e` at `p`.
    fn one_sided(f: &Dffd, p: DVec3, e: DVec3, h: f64) -> (DVec3, DVec3) {
        ((f.apply(p + e * h) - f.apply(p)) / h, (f.apply(p) - f.apply(p - e * h)) / h)
    }

    #[test]
    fn the_c1_version_is_smooth_at_the_control_points_and_the_c0_one_is_not() {
        let pts = scattered(40, 4.0);
        let v: Vec<DVec3> = (0..pts.len())
            .map(|i| DVec3::new((i as f64).sin(), (3.0 * i as f64).cos(), (7.0 * i as f64).sin()) * 0.1)
            .collect();
        let c1 = Dffd::new(&pts, &v, Continuity::C1, Gradients::Estimated, None).unwrap();
        let c0 = Dffd::new(&pts, &v, Continuity::C0, Gradients::Zero, None).unwrap();
        // One-sided differences err by O(h) with a large constant where two control points are close, so
        // the test is their convergence: at h/4 the C1 version's errors shrink about 4×, the C0 kinks do not.
        let h = 1e-5;
        for (i, p) in pts.iter().enumerate() {
            for e in [DVec3::X, DVec3::Y, DVec3::Z, DVec3::ONE.normalize()] {
                // The derivative at p_i is I + G_i, from both sides.
                let expect = e + c1.gradients()[i] * e;
                let err = |h: f64| {
                    let (a, b) = one_sided(&c1, *p, e, h);
                    (a - expect).length().max((b - expect).length())
                };
                let (coarse, fine) = (err(h), err(h / 4.0));
                assert!(fine < 0.35 * coarse + 1e-6, "{i} along {e:?}: C1 errors {coarse} then {fine}");
                let kink = |h: f64| {
                    let (a, b) = one_sided(&c0, *p, e, h);
                    (a - b).length()
                };
                let (coarse, fine) = (kink(h), kink(h / 4.0));
                assert!(fine > 0.9 * coarse && fine > 1e-3, "{i} along {e:?}: C0 kinks {coarse} then {fine}");
            }
        }
    }

    #[test]
    fn both_versions_have_continuous_derivatives_across_voronoi_faces() {
        let pts = scattered(40, 5.0);
        for c in [Continuity::C0, Continuity::C1] {
            let f = dffd(&pts, c, Gradients::Estimated);
            let h = 1e-5;
            let mut worst = 0.0_f64;
            let mut crossed = 0;
            for (i, p) in pts.iter().enumerate() {
                for j in f.voronoi_neighbours(i) {
                    if j >= pts.len() {
                        continue;
                    }
                    // The midpoint of a Delaunay edge lies on the shared Voronoi face when nearest to both ends.
                    let m = 0.5 * (*p + f.points[j]);
                    let nearest = f.tree.nearest_neighbor(&m.to_array()).map(|q| q.data);
                    if nearest != Some(i) && nearest != Some(j) {
                        continue;
                    }
                    let e = (f.points[j] - *p).normalize();
                    let (a, b) = one_sided(&f, m, e, h);
                    worst = worst.max((a - b).length());
                    crossed += 1;
                }
            }
            assert!(crossed > 20, "{crossed}");
            assert!(worst < 1e-3, "{c:?}: derivative jump {worst} across a Voronoi face");
        }
    }

    #[test]
    fn the_deformation_is_the_identity_outside_the_frame_and_continuous_at_it() {
        let pts = scattered(30, 6.0);
        let f = dffd(&pts, Continuity::C1, Gradients::Estimated);
        let fr = f.frame();
        for x in cloud(2000, fr.center(), 3.0 * fr.size().max_element()) {
            crate::testing::check_identity_outside(&f, x).unwrap();
            if !fr.contains(x) {
                assert_eq!(f.apply(x), x);
            }
        }
        // Just inside a face the displacement is nearly zero.
        let v = pts.iter().map(|p| DVec3::new(p.y, -p.x, p.z * p.z).length() * 0.1).fold(0.0, f64::max);
        for t in [0.2, 0.5, 0.7] {
            let x = DVec3::new(fr.max().x - 1e-4 * fr.size().x, fr.min().y + t * fr.size().y, fr.center().z);
            assert!((f.apply(x) - x).length() < 1e-2 * v, "{x:?}");
        }
    }

    #[test]
    fn the_batch_kernel_agrees_with_single_points() {
        for c in [Continuity::C0, Continuity::C1] {
            let f = dffd(&scattered(50, 7.0), c, Gradients::Estimated);
            crate::testing::check_batch(&f, &cloud(3000, DVec3::ZERO, 1.5), 0.0).unwrap();
            crate::math::simd::check_same_bits(&f, &cloud(3000, DVec3::ZERO, 1.5));
        }
    }

    #[test]
    fn bad_input_is_refused() {
        let p = [DVec3::ZERO, DVec3::X];
        let v = [DVec3::ZERO; 2];
        let err = |r: Result<Dffd, ParamError>| r.unwrap_err().field().to_string();
        assert_eq!(
            err(Dffd::new(&[DVec3::NAN], &[DVec3::ZERO], Continuity::C0, Gradients::Zero, None)),
            "points[0][0]"
        );
        assert_eq!(err(Dffd::new(&p, &v[..1], Continuity::C0, Gradients::Zero, None)), "displacements");
        assert_eq!(err(Dffd::new(&[], &[], Continuity::C0, Gradients::Zero, None)), "points");
        assert_eq!(
            err(Dffd::new(
                &[DVec3::X, DVec3::ZERO, DVec3::X],
                &[DVec3::ZERO; 3],
                Continuity::C0,
                Gradients::Zero,
                None
            )),
            "points[2]"
        );
        assert_eq!(err(Dffd::new(&p, &v, Continuity::C0, Gradients::Zero, Some(0.0))), "margin");
        assert_eq!(err(Dffd::new(&p, &v, Continuity::C1, Gradients::Given(vec![DMat3::ZERO]), None)), "gradients");
        // One point alone: a translation of its neighbourhood.
        let one = Dffd::new(&[DVec3::ZERO], &[DVec3::X * 0.1], Continuity::C1, Gradients::Estimated, None).unwrap();
        assert!((one.apply(DVec3::ZERO) - DVec3::X * 0.1).length() < 1e-12);
    }
}
