//! Extended free-form deformation (survey §2.4.2, eq. 24; Coquillart 1990).
//!
//! The lattice is made of *cells*, each a small tricubic Bézier FFD of 4³
//! control points p_ijk placed anywhere: world position
//! X(s) = Σ B_i³(u) B_j³(v) B_k³(w) p_ijk for local s = (u, v, w) ∈ [0, 1]³
//! (eq. 24). Cells that share a face share that face's 16 control points (they
//! are identified by position when the lattice is built), so the deformation
//! is continuous (C0) across the face. [`Effd::from_hexahedra`] builds the
//! common case: hexahedral cells given by 8 corners each, their control points
//! on the trilinear map of the corners, so that cells sharing 4 corners share a
//! face exactly.
//!
//! The artist then moves control points: each gets a vector v, and a point p
//! of a cell moves by Σ B(s) v (eq. 24 with the vectors in place of the
//! points), where s are p's local coordinates. Because cells are not boxes,
//! s = X⁻¹(p) is found by a bracketed search ([`Effd::locate`]): a damped
//! Newton iteration from the cell's centre, and where that fails, a
//! subdivision of the cell's control net that proves, piece by piece, where
//! p cannot be. A point outside every cell (inside a cell's bounding box
//! above a curved face, say) is left unchanged, exactly. Cells whose map is
//! inverted or degenerate at any of 27 sample points are refused when the
//! lattice is built.

use crate::error::{finite3, index, points};
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A lattice of tricubic Bézier cells with control vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct Effd {
    /// Distinct control points (rest positions).
    points: Vec<DVec3>,
    /// Their vectors.
    vectors: Vec<DVec3>,
    /// Per cell, the 64 control point indices, (i·4 + j)·4 + k.
    cells: Vec<[u32; 64]>,
    /// Per cell, the bounds of its control points (the cell lies inside, by
    /// the convex hull property), slightly enlarged.
    bounds: Vec<Aabb>,
    support: Option<Aabb>,
    iterations: usize,
    /// Distances below this are zero (relative to the lattice's size).
    tolerance: f64,
}

#[inline]
fn bernstein3(t: f64) -> ([f64; 4], [f64; 4]) {
    let s = 1.0 - t;
    (
        [s * s * s, 3.0 * t * s * s, 3.0 * t * t * s, t * t * t],
        [-3.0 * s * s, 3.0 * s * s - 6.0 * t * s, 6.0 * t * s - 3.0 * t * t, 3.0 * t * t],
    )
}

/// Σ B(s) c over 64 coefficients, and its derivative with respect to s.
fn tricubic(c: impl Fn(usize) -> DVec3, s: DVec3) -> (DVec3, DMat3) {
    let (bu, du) = bernstein3(s.x);
    let (bv, dv) = bernstein3(s.y);
    let (bw, dw) = bernstein3(s.z);
    let (mut x, mut xu, mut xv, mut xw) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                let p = c((i * 4 + j) * 4 + k);
                x += p * (bu[i] * bv[j] * bw[k]);
                xu += p * (du[i] * bv[j] * bw[k]);
                xv += p * (bu[i] * dv[j] * bw[k]);
                xw += p * (bu[i] * bv[j] * dw[k]);
            }
        }
    }
    (x, DMat3::from_cols(xu, xv, xw))
}

impl Effd {
    /// A lattice of cells given by their 64 control points each,
    /// index (i·4 + j)·4 + k. Control points at the same position (to 1e-9 of
    /// the lattice's size) are one point, shared by the cells.
    ///
    /// # Errors
    /// No cells, a non-finite point (`cells[c][n]`), or a cell whose map is
    /// inverted or degenerate (`cells[c]`).
    pub fn from_cells(cells: &[[DVec3; 64]]) -> Result<Self, ParamError> {
        if cells.is_empty() {
            return Err(ParamError::invalid("cells", "an EFFD lattice needs at least one cell"));
        }
        for (c, cell) in cells.iter().enumerate() {
            for (n, p) in cell.iter().enumerate() {
                crate::error::finite3(&format!("cells[{c}][{n}]"), p.to_array())?;
            }
        }
        let all = Aabb::from_points(cells.iter().flatten().copied()).unwrap_or(Aabb::cube(DVec3::ZERO, 1.0));
        let size = all.size().max_element().max(f64::MIN_POSITIVE);
        let quantum = 1e-9 * size;
        let key = |p: DVec3| {
            let q = ((p - all.min()) / quantum).round();
            (q.x as i64, q.y as i64, q.z as i64)
        };
        let mut ids: std::collections::HashMap<(i64, i64, i64), u32> = std::collections::HashMap::new();
        let mut points = Vec::new();
        let mut index = Vec::with_capacity(cells.len());
        for cell in cells {
            let mut idx = [0u32; 64];
            for (n, p) in cell.iter().enumerate() {
                idx[n] = *ids.entry(key(*p)).or_insert_with(|| {
                    points.push(*p);
                    (points.len() - 1) as u32
                });
            }
            index.push(idx);
        }
        let margin = 1e-7 * size;
        let bounds: Vec<Aabb> = index
            .iter()
            .map(|idx| Aabb::from_points(idx.iter().map(|&i| points[i as usize])).unwrap_or(all).expanded(margin))
            .collect();
        let lattice = Self {
            vectors: vec![DVec3::ZERO; points.len()],
            points,
            cells: index,
            bounds,
            support: None,
            iterations: 50,
            tolerance: 1e-12 * size,
        };
        for c in 0..lattice.cells.len() {
            let mut worst = f64::INFINITY;
            for n in 0..27 {
                let s = DVec3::new(f64::from(n % 3), f64::from((n / 3) % 3), f64::from(n / 9)) * 0.5;
                worst = worst.min(lattice.map(c, s).1.determinant());
            }
            if worst.is_nan() || worst <= 0.0 {
                return Err(ParamError::invalid(
                    &format!("cells[{c}]"),
                    format!(
                        "the cell is inverted or degenerate (det J = {worst:.3e} at a sample); order its control points so that i, j, k form a right-handed frame"
                    ),
                ));
            }
        }
        Ok(lattice)
    }

    /// Hexahedral cells given by 8 corners each (indices into `corners`,
    /// corner `n` at (i, j, k) = (n & 1, n >> 1 & 1, n >> 2) of the cell),
    /// their control points on the trilinear map of the corners.
    ///
    /// # Errors
    /// An index out of range (`cells[c][n]`), and as [`Effd::from_cells`].
    pub fn from_hexahedra(corners: &[DVec3], cells: &[[u32; 8]]) -> Result<Self, ParamError> {
        let mut out = Vec::with_capacity(cells.len());
        for (c, cell) in cells.iter().enumerate() {
            let mut x = [DVec3::ZERO; 8];
            for (n, &i) in cell.iter().enumerate() {
                x[n] = *corners.get(i as usize).ok_or_else(|| {
                    ParamError::out_of_range(
                        &format!("cells[{c}][{n}]"),
                        f64::from(i),
                        format!("a corner index below {}", corners.len()),
                    )
                })?;
            }
            let mut points = [DVec3::ZERO; 64];
            for i in 0..4 {
                for j in 0..4 {
                    for k in 0..4 {
                        let (u, v, w) = (i as f64 / 3.0, j as f64 / 3.0, k as f64 / 3.0);
                        let lerp = |a: DVec3, b: DVec3, t: f64| a + (b - a) * t;
                        let y0 = lerp(lerp(x[0], x[1], u), lerp(x[2], x[3], u), v);
                        let y1 = lerp(lerp(x[4], x[5], u), lerp(x[6], x[7], u), v);
                        points[(i * 4 + j) * 4 + k] = lerp(y0, y1, w);
                    }
                }
            }
            out.push(points);
        }
        Self::from_cells(&out)
    }

    /// The same lattice with at most `n` Newton iterations per start (default
    /// 50); the search by subdivision places every point whatever `n`.
    #[must_use]
    pub fn with_iterations(mut self, n: usize) -> Self {
        self.iterations = n.max(1);
        self
    }

    /// The distinct control points at rest.
    #[must_use]
    pub fn control_points(&self) -> &[DVec3] {
        &self.points
    }

    /// Their vectors.
    #[must_use]
    pub fn vectors(&self) -> &[DVec3] {
        &self.vectors
    }

    /// Number of cells.
    #[must_use]
    pub fn cell_count(&self) -> usize {
        self.cells.len()
    }

    /// The index of control point (i, j, k) of `cell` among [`Effd::control_points`].
    #[must_use]
    pub fn point_of(&self, cell: usize, i: usize, j: usize, k: usize) -> Option<usize> {
        (i < 4 && j < 4 && k < 4).then(|| self.cells.get(cell).map(|c| c[(i * 4 + j) * 4 + k] as usize)).flatten()
    }

    /// Sets the vector of control point `index`.
    ///
    /// # Errors
    /// An index out of range or a non-finite vector (`vectors[index]`).
    pub fn set_vector(&mut self, index: usize, v: DVec3) -> Result<(), ParamError> {
        let field = format!("vectors[{index}]");
        crate::error::finite3(&field, v.to_array())?;
        let slot = self
            .vectors
            .get_mut(index)
            .ok_or_else(|| ParamError::out_of_range(&field, index as f64, "an index of a control point"))?;
        *slot = v;
        if v == DVec3::ZERO {
            // A vector taken back: the cells that still move.
            let moved: Vec<Aabb> = self
                .cells
                .iter()
                .zip(&self.bounds)
                .filter(|(c, _)| c.iter().any(|&i| self.vectors[i as usize] != DVec3::ZERO))
                .map(|(_, b)| *b)
                .collect();
            self.support = moved.into_iter().reduce(|a, b| a.union(&b));
        } else {
            // The cells of this control point join the support.
            let index = index as u32;
            for (c, b) in self.cells.iter().zip(&self.bounds) {
                if c.contains(&index) {
                    self.support = Some(self.support.map_or(*b, |s| s.union(b)));
                }
            }
        }
        Ok(())
    }

    /// The world position and ∂X/∂s of local `s` in `cell` (eq. 24).
    #[must_use]
    pub fn map(&self, cell: usize, s: DVec3) -> (DVec3, DMat3) {
        let idx = &self.cells[cell];
        tricubic(|n| self.points[idx[n] as usize], s)
    }

    /// The local coordinates of `p`: its cell and s ∈ [0, 1]³ with X(s) = p,
    /// or `None` when p lies in no cell.
    ///
    /// The cells whose bounds hold p are tried first by Newton's iteration
    /// from their centres (the common case: p well inside a cell). Where that
    /// does not place p, each such cell is searched by subdividing its control
    /// net (`Effd::search`), which either finds s or proves that p lies
    /// outside the cell: a point outside every cell is `None`, never an error.
    #[must_use]
    pub fn locate(&self, p: DVec3) -> Option<(usize, DVec3)> {
        let holding = || self.bounds.iter().enumerate().filter(move |(_, b)| b.contains(p)).map(|(c, _)| c);
        holding()
            .find_map(|c| self.newton(c, p, DVec3::splat(0.5), DVec3::splat(-0.5), DVec3::splat(1.5)).map(|s| (c, s)))
            .or_else(|| holding().find_map(|c| self.search(c, p).map(|s| (c, s))))
    }

    /// Newton's iteration for X(s) = p in `cell` from `start`, s kept in
    /// [lo, hi]: s (clamped to the cell) when it converges inside the cell.
    fn newton(&self, cell: usize, p: DVec3, start: DVec3, lo: DVec3, hi: DVec3) -> Option<DVec3> {
        let (s, r) =
            crate::math::solve::newton3(|s| self.map(cell, s), p, start, lo, hi, self.tolerance, self.iterations);
        let inside = s.cmpge(DVec3::splat(-SLACK)).all() && s.cmple(DVec3::splat(1.0 + SLACK)).all();
        (r <= 10.0 * self.tolerance && inside).then(|| s.clamp(DVec3::ZERO, DVec3::ONE))
    }

    /// The bracketed search for s in `cell`, by Bézier subdivision.
    ///
    /// A piece of the cell (a box of local coordinates) maps inside the convex
    /// hull of its own 64 control points, which de Casteljau's algorithm gives
    /// (each split halves the box along u, v and w). A piece is dropped when a
    /// plane separates p from its control points: the planes normal to the
    /// axes (its bounding box) and to the gradients of u, v and w at its
    /// centre (which cut thin pieces along a curved face closely). This is a
    /// proof that the piece does not hold p. A piece that is not dropped is
    /// tried by Newton's iteration from its centre, when the linear map at its
    /// centre puts p near it, then split. When no piece is left p lies outside
    /// the cell. Pieces stop splitting at 2⁻³⁰ of the cell, where the map is
    /// affine to rounding and Newton's iteration decides.
    fn search(&self, cell: usize, p: DVec3) -> Option<DVec3> {
        const MAX_DEPTH: u32 = 30;
        let idx = &self.cells[cell];
        let net: [DVec3; 64] = std::array::from_fn(|n| self.points[idx[n] as usize]);
        let mut stack = vec![(net, DVec3::ZERO, 1.0_f64, 0_u32)];
        while let Some((net, lo, width, depth)) = stack.pop() {
            let centre = lo + DVec3::splat(0.5 * width);
            let (x, j) = self.map(cell, centre);
            let gradients = (j.determinant().abs() > f64::MIN_POSITIVE).then(|| j.inverse().transpose());
            if self.separated(&net, p, gradients) {
                continue;
            }
            // Where the linear map at the centre puts p, in local coordinates:
            // Newton's iteration is tried when that is near the piece and not
            // clearly outside the cell (the linear map errs by about the
            // square of the piece's width).
            let near = gradients.is_some_and(|g| {
                let s = centre + g.transpose() * (p - x);
                let reach = width + SLACK;
                (s - centre).abs().max_element() <= width
                    && s.cmpge(DVec3::splat(-reach)).all()
                    && s.cmple(DVec3::splat(1.0 + reach)).all()
            });
            if near || depth == MAX_DEPTH {
                let reach = DVec3::splat(0.5 * width);
                let from = (lo - reach).max(DVec3::splat(-SLACK));
                let to = (lo + DVec3::splat(width) + reach).min(DVec3::splat(1.0 + SLACK));
                if let Some(s) = self.newton(cell, p, centre, from, to) {
                    return Some(s);
                }
            }
            if depth < MAX_DEPTH {
                let half = 0.5 * width;
                for (n, child) in split8(&net).into_iter().enumerate() {
                    let offset =
                        DVec3::new(f64::from(n as u32 & 1), f64::from((n as u32 >> 1) & 1), f64::from(n as u32 >> 2));
                    stack.push((child, lo + offset * half, half, depth + 1));
                }
            }
        }
        None
    }

    /// Whether a plane separates `p` from the control points `net`, by more
    /// than the lattice's tolerance: normal to an axis, or to one of the
    /// `gradients` (the columns).
    fn separated(&self, net: &[DVec3; 64], p: DVec3, gradients: Option<DMat3>) -> bool {
        let apart = |n: DVec3| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for c in net {
                let d = c.dot(n);
                lo = lo.min(d);
                hi = hi.max(d);
            }
            let at = p.dot(n);
            let margin = 10.0 * self.tolerance * n.length();
            at < lo - margin || at > hi + margin
        };
        [DVec3::X, DVec3::Y, DVec3::Z].into_iter().any(apart)
            || gradients.is_some_and(|g| [g.x_axis, g.y_axis, g.z_axis].into_iter().any(apart))
    }

    /// f(p).
    #[must_use]
    pub fn displaced(&self, p: DVec3) -> DVec3 {
        if !self.support.is_some_and(|b| b.contains(p)) {
            return p;
        }
        match self.locate(p) {
            Some((c, s)) => {
                let idx = &self.cells[c];
                p + tricubic(|n| self.vectors[idx[n] as usize], s).0
            }
            None => p,
        }
    }
}

/// Local coordinates this far outside [0, 1] still count as inside a cell
/// (and are clamped to it): the rounding of Newton's iteration at a face.
const SLACK: f64 = 1e-9;

/// The control nets of the 8 halves of a tricubic Bézier piece (de
/// Casteljau's algorithm at 1/2 along each axis), child n at offset
/// (n & 1, n >> 1 & 1, n >> 2) halves.
fn split8(net: &[DVec3; 64]) -> [[DVec3; 64]; 8] {
    // Splits the 16 cubics along `axis` (stride 16, 4 or 1 in the index).
    fn split(net: &[DVec3; 64], stride: usize) -> ([DVec3; 64], [DVec3; 64]) {
        let (mut a, mut b) = ([DVec3::ZERO; 64], [DVec3::ZERO; 64]);
        for base in (0..64).filter(|n| (n / stride) % 4 == 0) {
            let c = [net[base], net[base + stride], net[base + 2 * stride], net[base + 3 * stride]];
            let (m01, m12, m23) = ((c[0] + c[1]) * 0.5, (c[1] + c[2]) * 0.5, (c[2] + c[3]) * 0.5);
            let (m012, m123) = ((m01 + m12) * 0.5, (m12 + m23) * 0.5);
            let mid = (m012 + m123) * 0.5;
            [a[base], a[base + stride], a[base + 2 * stride], a[base + 3 * stride]] = [c[0], m01, m012, mid];
            [b[base], b[base + stride], b[base + 2 * stride], b[base + 3 * stride]] = [mid, m123, m23, c[3]];
        }
        (a, b)
    }
    let mut out = [[DVec3::ZERO; 64]; 8];
    let (u0, u1) = split(net, 16);
    for (i, u) in [u0, u1].iter().enumerate() {
        let (v0, v1) = split(u, 4);
        for (j, v) in [v0, v1].iter().enumerate() {
            let (w0, w1) = split(v, 1);
            out[i | j << 1] = w0;
            out[i | j << 1 | 4] = w1;
        }
    }
    out
}

impl Deformation for Effd {
    /// f(p): p moved by its cell's vectors, p itself outside every cell.
    fn apply(&self, p: DVec3) -> DVec3 {
        self.displaced(p)
    }

    /// J = I + (∂V/∂s)(∂X/∂s)⁻¹.
    fn jacobian(&self, p: DVec3) -> DMat3 {
        if !self.support.is_some_and(|b| b.contains(p)) {
            return DMat3::IDENTITY;
        }
        match self.locate(p) {
            Some((c, s)) => {
                let idx = &self.cells[c];
                let dv = tricubic(|n| self.vectors[idx[n] as usize], s).1;
                DMat3::IDENTITY + dv * self.map(c, s).1.inverse()
            }
            None => DMat3::IDENTITY,
        }
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support.unwrap_or(Aabb::new(self.points[0], self.points[0])))
    }
}

/// Parameters of `kind = "effd"` (survey §2.4.2, eq. 24; Coquillart 1990):
/// hexahedral cells placed anywhere, each a tricubic Bézier FFD, joined
/// continuously where they share 4 corners.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EffdSpec {
    /// The cells' corner points.
    pub corners: Vec<[f64; 3]>,
    /// Per cell, its 8 corners (indices into `corners`): corner n sits at
    /// (i, j, k) = (n & 1, (n >> 1) & 1, n >> 2) of the cell, right-handed.
    pub cells: Vec<[u32; 8]>,
    /// `[cell, i, j, k, dx, dy, dz]`: the vector of control point (i, j, k) ∈ 0..4 of a cell (world units).
    #[serde(default)]
    pub displacements: Vec<[f64; 7]>,
}

impl EffdSpec {
    /// The validated lattice with its vectors.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::lattice::effd::Effd, ParamError> {
        let corners = points("corners", &self.corners)?;
        let mut e = crate::lattice::effd::Effd::from_hexahedra(&corners, &self.cells)?;
        for (n, d) in self.displacements.iter().enumerate() {
            let field = format!("displacements[{n}]");
            let int = |a: usize, below: usize| index(&format!("{field}[{a}]"), d[a], below);
            let cell = int(0, e.cell_count())?;
            let (i, j, k) = (int(1, 4)?, int(2, 4)?, int(3, 4)?);
            let index =
                e.point_of(cell, i, j, k).ok_or_else(|| ParamError::invalid(&field, "no such control point"))?;
            e.set_vector(index, finite3(&field, [d[4], d[5], d[6]])?).map_err(|err| err.at(&field))?;
        }
        Ok(e)
    }
}

impl KindSpec for EffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let Ok(e) = self.technique() else {
            return Vec::new();
        };
        // The cells' corner boxes, and each moved control point's vector.
        let pts = e.control_points();
        let mut h: Vec<Handle> = (0..e.cell_count())
            .map(|c| {
                let corners: Vec<DVec3> = (0..8)
                    .filter_map(|n| e.point_of(c, 3 * (n >> 2), 3 * ((n >> 1) & 1), 3 * (n & 1)))
                    .map(|i| pts[i])
                    .collect();
                Handle::new(Role::Anchor, Shape::Lattice { points: corners, counts: [2, 2, 2] }, format!("cells[{c}]"))
            })
            .collect();
        h.extend(
            pts.iter()
                .zip(e.vectors())
                .filter(|(_, v)| **v != DVec3::ZERO)
                .map(|(p, v)| Handle::new(Role::Deformed, Shape::Arrow { from: *p, to: *p + *v }, "displacements")),
        );
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::basis::Basis;
    use crate::lattice::ffd::{Ffd, LatticeBox};

    /// Two hexahedra side by side along x, sharing a face; their corners bent
    /// so that neither is a box.
    fn pair() -> Effd {
        let corners: Vec<DVec3> = (0..12)
            .map(|n| {
                let (i, j, k) = (n % 3, (n / 3) % 2, n / 6);
                let (x, y, z) = (i as f64, j as f64, k as f64);
                DVec3::new(x + 0.2 * y * z, y + 0.15 * x * x, z + 0.1 * x - 0.1 * y)
            })
            .collect();
        let at = |i: u32, j: u32, k: u32| i + 3 * j + 6 * k;
        let cell = |o: u32| {
            let mut c = [0u32; 8];
            for (n, slot) in c.iter_mut().enumerate() {
                let n = n as u32;
                *slot = at(o + (n & 1), (n >> 1) & 1, n >> 2);
            }
            c
        };
        Effd::from_hexahedra(&corners, &[cell(0), cell(1)]).unwrap()
    }

    #[test]
    fn shared_faces_share_their_control_points() {
        let e = pair();
        assert_eq!(e.cell_count(), 2);
        assert_eq!(e.control_points().len(), 2 * 64 - 16);
        for j in 0..4 {
            for k in 0..4 {
                assert_eq!(e.point_of(0, 3, j, k), e.point_of(1, 0, j, k));
            }
        }
    }

    #[test]
    fn world_to_local_to_world_round_trips_in_every_cell() {
        let e = pair();
        for c in 0..e.cell_count() {
            for n in 0..343 {
                let s = DVec3::new(f64::from(n % 7), f64::from((n / 7) % 7), f64::from(n / 49)) / 6.0;
                let (p, _) = e.map(c, s);
                let (cell, t) = e.locate(p).expect("inside");
                assert!((e.map(cell, t).0 - p).length() < 1e-10, "cell {c} s {s:?}");
                if cell == c {
                    assert!((t - s).length() < 1e-8, "cell {c}: {s:?} -> {t:?}");
                }
            }
        }
        // Points outside every cell are not located.
        assert_eq!(e.locate(DVec3::new(-1.0, 0.5, 0.5)), None);
    }

    #[test]
    fn the_deformation_is_continuous_across_the_shared_face() {
        let mut e = pair();
        for (n, i) in (0..e.control_points().len()).enumerate() {
            let t = n as f64;
            e.set_vector(i, DVec3::new((t * 0.7).sin(), (t * 1.3).cos(), (t * 0.4).sin()) * 0.1).unwrap();
        }
        for n in 0..50 {
            let (v, w) = (0.1 + 0.8 * f64::from(n % 7) / 6.0, 0.1 + 0.8 * f64::from(n / 7) / 7.0);
            let (on, _) = e.map(0, DVec3::new(1.0, v, w));
            let (_, j) = e.map(0, DVec3::new(1.0, v, w));
            let across = j.col(0).normalize() * 1e-7;
            let (a, b) = (e.apply(on - across), e.apply(on + across));
            assert!((a - b).length() < 1e-5, "jump {} at {on:?}", (a - b).length());
        }
    }

    /// One axis-aligned cell with trilinear control points is the 4×4×4
    /// Bernstein FFD of its box.
    #[test]
    fn a_box_cell_is_the_bernstein_ffd() {
        let corners: Vec<DVec3> = (0..8)
            .map(|n| DVec3::new(f64::from(n & 1) * 2.0, f64::from((n >> 1) & 1), f64::from(n >> 2) * 1.5))
            .collect();
        let mut e = Effd::from_hexahedra(&corners, &[[0, 1, 2, 3, 4, 5, 6, 7]]).unwrap();
        let lattice = LatticeBox::axis_aligned(DVec3::ZERO, DVec3::new(2.0, 1.0, 1.5)).unwrap();
        let mut vectors = vec![DVec3::ZERO; 64];
        for (n, v) in vectors.iter_mut().enumerate() {
            let t = n as f64;
            *v = DVec3::new((t * 0.3).sin(), (t * 0.9).cos(), (t * 0.5).sin()) * 0.2;
            e.set_vector(e.point_of(0, n / 16, (n / 4) % 4, n % 4).unwrap(), *v).unwrap();
        }
        let f = Ffd::new(lattice, Basis::Bernstein.axes([4, 4, 4]).unwrap(), &vectors).unwrap();
        for p in crate::testing::cloud(500, DVec3::new(1.0, 0.5, 0.75), 0.7) {
            assert!((e.apply(p) - f.apply(p)).length() < 1e-10, "{p:?}");
        }
        for p in crate::testing::cloud(50, DVec3::new(1.0, 0.5, 0.75), 0.4) {
            crate::testing::check_jacobian(&e, p, 1e-6).unwrap();
        }
    }

    /// One Newton step per start is too few to converge from a cell's
    /// centre; the subdivision brings a start close enough that it does.
    #[test]
    fn one_newton_step_per_start_still_places_every_point() {
        let e = pair().with_iterations(1);
        for c in 0..e.cell_count() {
            for n in 0..27 {
                let s = (DVec3::new(f64::from(n % 3), f64::from((n / 3) % 3), f64::from(n / 9)) * 0.4 + 0.1)
                    .min(DVec3::ONE);
                let (p, _) = e.map(c, s);
                let (cell, t) = e.locate(p).expect("inside");
                assert!((e.map(cell, t).0 - p).length() < 1e-10, "cell {c} s {s:?}");
            }
        }
    }

    /// The outward direction at local `s` of a cell's boundary: the sum of
    /// the outward gradients of the coordinates at 0 or 1.
    fn outward(e: &Effd, cell: usize, s: DVec3) -> DVec3 {
        let g = e.map(cell, s).1.inverse().transpose();
        let mut n = DVec3::ZERO;
        for (a, col) in [g.x_axis, g.y_axis, g.z_axis].into_iter().enumerate() {
            if s[a] == 0.0 {
                n -= col.normalize();
            } else if s[a] == 1.0 {
                n += col.normalize();
            }
        }
        n.normalize()
    }

    /// Points just outside every face, edge and corner of the lattice's
    /// boundary are outside every cell: unchanged, bit for bit, even where
    /// the boundary's control points move; points just inside move.
    #[test]
    fn points_just_outside_the_cells_are_unchanged_exactly() {
        let mut e = pair();
        for i in 0..e.control_points().len() {
            let t = i as f64;
            e.set_vector(i, DVec3::new((t * 0.7).sin(), (t * 1.3).cos(), 0.5 + 0.5 * (t * 0.4).sin()) * 0.1).unwrap();
        }
        let grid = [0.0, 0.013, 0.25, 0.5, 0.77, 0.99, 1.0];
        let mut outside = 0;
        for c in 0..2 {
            for (a, b, d) in itertools_product(&grid) {
                let s = DVec3::new(a, b, d);
                let on_boundary = s.to_array().iter().any(|&x| x == 0.0 || x == 1.0);
                // The face the two cells share is not the lattice's boundary.
                let shared = if c == 0 { s.x == 1.0 } else { s.x == 0.0 };
                if !on_boundary || shared {
                    continue;
                }
                let (x, _) = e.map(c, s);
                let n = outward(&e, c, s);
                // Beyond the slack of 1e-9 in local coordinates (SLACK), which counts as on the face.
                for delta in [1e-7, 1e-5, 1e-3, 3e-2] {
                    let q = x + n * delta;
                    assert_eq!(e.locate(q), None, "cell {c} s {s:?} δ {delta}");
                    let f = e.apply(q);
                    assert_eq!(f.to_array().map(f64::to_bits), q.to_array().map(f64::to_bits), "{q:?}");
                    assert_eq!(e.jacobian(q), DMat3::IDENTITY);
                    outside += 1;
                    if delta > 1e-3 {
                        // Farther in, a sheared cell's point near another face may leave it.
                        continue;
                    }
                    let inner = x - n * delta;
                    let (cell, t) =
                        e.locate(inner).unwrap_or_else(|| panic!("{inner:?} just inside cell {c} at {s:?} δ {delta}"));
                    assert!((e.map(cell, t).0 - inner).length() < 1e-10);
                    assert!((e.apply(inner) - inner).length() > 1e-3, "{inner:?} did not move");
                }
            }
        }
        assert!(outside > 400, "{outside}");
    }

    fn itertools_product(g: &[f64]) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        g.iter().flat_map(move |&a| g.iter().flat_map(move |&b| g.iter().map(move |&c| (a, b, c))))
    }

    #[test]
    fn inverted_cells_and_bad_input_are_refused() {
        let corners: Vec<DVec3> =
            (0..8).map(|n| DVec3::new(f64::from(n & 1), f64::from((n >> 1) & 1), f64::from(n >> 2))).collect();
        // Swapping i and j makes the frame left-handed.
        let e = Effd::from_hexahedra(&corners, &[[0, 2, 1, 3, 4, 6, 5, 7]]).unwrap_err();
        assert_eq!(e.field(), "cells[0]");
        assert_eq!(Effd::from_hexahedra(&corners, &[[0, 1, 2, 3, 4, 5, 6, 9]]).unwrap_err().field(), "cells[0][7]");
        assert!(Effd::from_cells(&[]).is_err());
        let mut e = Effd::from_hexahedra(&corners, &[[0, 1, 2, 3, 4, 5, 6, 7]]).unwrap();
        assert!(e.set_vector(64, DVec3::ZERO).is_err());
        assert!(e.set_vector(3, DVec3::new(f64::NAN, 0.0, 0.0)).is_err());
    }
}
