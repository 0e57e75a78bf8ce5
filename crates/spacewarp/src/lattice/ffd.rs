//! Free-form deformation (survey §2.4.1, eq. 22–23; Sederberg–Parry 1986,
//! Griessmair–Purgathofer 1989 for B-splines).
//!
//! A box placed anywhere — origin o (the corner of control point (0, 0, 0)),
//! edge lengths L, rotation R — carries a lattice of n_x × n_y × n_z control
//! vectors. A point p has local coordinates u = diag(1/L)·Rᵀ·(p − o); inside
//! the box (u ∈ [0, 1]³, faces included) it moves by the smoothed vector field
//!
//! v(p) = R·diag(L)·Σ_{ijk} B_i(u_x) B_j(u_y) B_k(u_z) μ_ijk   (eq. 22, 23)
//!
//! where μ_ijk is the control vector in box units (fractions of the box's
//! lengths, along its own axes: PyGeM's convention, see [`super::prm`]) and B
//! the [`Basis`]. Outside the box points do not move.
//!
//! **Continuity at the box.** v is polynomial (C^∞) inside a Bernstein lattice
//! and C^{d−1} inside a B-spline lattice of degree d. At a face of the box, v
//! equals the combination of the control vectors on that face (both bases
//! interpolate their end coefficients), so the deformation is continuous across
//! the box only if those boundary vectors are zero — as the survey says; with
//! the outermost m layers zero it is C^{m−1} there. Nothing enforces it: PyGeM's
//! files routinely move boundary points, and a shape that lies entirely inside
//! the box never sees the jump.
//!
//! **Control points.** Artists move control points rather than write vectors:
//! [`Ffd::from_positions`] takes the moved points and derives μ = local(q) −
//! ξ, ξ the rest position at the Greville abscissae (the uniform grid for
//! Bernstein). Both bases have linear precision, so the lattice at rest is
//! the identity and f(p) = Σ B(u) q for p in the box.
//!
//! **Locality.** With B-splines a control vector reaches only the
//! (d + 1)³ spans around it; [`Deformation::support`] is the box of the spans
//! that non-zero vectors reach, so a mesh touches only the vertices there.

use super::basis::{checked_total, AxisBasis, Basis, Values};
use crate::error::{finite3, index};
use crate::handle::{Handle, Role, Shape};
use crate::kind::{Files, KindSpec};
use crate::lattice::basis::{default_degree, BasisName};
use crate::lattice::prm::Prm;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The box of a lattice: origin, edge lengths and rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatticeBox {
    origin: DVec3,
    lengths: DVec3,
    rotation: DMat3,
    /// R·diag(L): local (unit cube) to world, less the origin.
    to_world: DMat3,
    /// diag(1/L)·Rᵀ.
    to_local: DMat3,
}

impl LatticeBox {
    /// A box with its control point (0, 0, 0) at `origin`, edges `lengths` along
    /// the columns of `rotation`.
    ///
    /// # Errors
    /// Non-finite values, a length ≤ 0, or a matrix that is not a rotation.
    pub fn new(origin: DVec3, lengths: DVec3, rotation: DMat3) -> Result<Self, ParamError> {
        crate::error::finite3("origin", origin.to_array())?;
        for (i, l) in lengths.to_array().into_iter().enumerate() {
            crate::error::positive(&format!("lengths[{i}]"), l)?;
        }
        if !crate::math::rotation::is_rotation(rotation, 1e-9) {
            return Err(ParamError::invalid("rotation", "must be a rotation matrix (orthonormal, determinant +1)"));
        }
        let to_world = rotation * DMat3::from_diagonal(lengths);
        let to_local = DMat3::from_diagonal(lengths.recip()) * rotation.transpose();
        Ok(Self { origin, lengths, rotation, to_world, to_local })
    }

    /// The axis-aligned box from `origin` with edges `lengths`.
    ///
    /// # Errors
    /// As [`LatticeBox::new`].
    pub fn axis_aligned(origin: DVec3, lengths: DVec3) -> Result<Self, ParamError> {
        Self::new(origin, lengths, DMat3::IDENTITY)
    }

    /// PyGeM's box: rotation angles in degrees about x, y and z, composed as
    /// R = R_x(θ_x)·R_y(θ_y)·R_z(θ_z), about the origin.
    ///
    /// # Errors
    /// As [`LatticeBox::new`]; non-finite angles are `rotation_deg[i]`.
    pub fn from_degrees(origin: DVec3, lengths: DVec3, angles_deg: [f64; 3]) -> Result<Self, ParamError> {
        let a = crate::error::finite3("rotation_deg", angles_deg)?;
        let r = DMat3::from_rotation_x(a.x.to_radians())
            * DMat3::from_rotation_y(a.y.to_radians())
            * DMat3::from_rotation_z(a.z.to_radians());
        Self::new(origin, lengths, r)
    }

    /// The corner of control point (0, 0, 0).
    #[must_use]
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// The edge lengths.
    #[must_use]
    pub fn lengths(&self) -> DVec3 {
        self.lengths
    }

    /// The rotation (its columns are the box's axes).
    #[must_use]
    pub fn rotation(&self) -> DMat3 {
        self.rotation
    }

    /// u = diag(1/L)·Rᵀ·(p − o).
    #[inline]
    #[must_use]
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        self.to_local * (p - self.origin)
    }

    /// p = o + R·diag(L)·u.
    #[inline]
    #[must_use]
    pub fn to_world(&self, u: DVec3) -> DVec3 {
        self.origin + self.to_world * u
    }

    /// A local vector (box units) in world units.
    #[inline]
    #[must_use]
    pub fn vector_to_world(&self, v: DVec3) -> DVec3 {
        self.to_world * v
    }

    /// A world vector in box units.
    #[inline]
    #[must_use]
    pub fn vector_to_local(&self, v: DVec3) -> DVec3 {
        self.to_local * v
    }

    /// The world bounding box of the local box [lo, hi].
    #[must_use]
    pub fn world_bounds(&self, lo: DVec3, hi: DVec3) -> Aabb {
        let corners = (0..8).map(|c| {
            let pick = |bit: usize, a: f64, b: f64| if c & bit == 0 { a } else { b };
            self.to_world(DVec3::new(pick(1, lo.x, hi.x), pick(2, lo.y, hi.y), pick(4, lo.z, hi.z)))
        });
        Aabb::from_points(corners).unwrap_or(Aabb::new(self.origin, self.origin))
    }
}

/// Whether u lies in the closed unit cube.
#[inline]
pub(crate) fn in_unit_cube(u: DVec3) -> bool {
    u.cmpge(DVec3::ZERO).all() && u.cmple(DVec3::ONE).all()
}

/// A validated free-form deformation.
#[derive(Clone, Debug, PartialEq)]
pub struct Ffd {
    lattice: LatticeBox,
    bases: [AxisBasis; 3],
    /// μ_ijk in box units, index (i·n_y + j)·n_z + k.
    mu: Vec<DVec3>,
    support: Aabb,
    /// The field in the power basis of every span, for the batch kernel.
    power: Option<PowerTable>,
}

/// The most spans for which the batch kernel keeps power-basis tables
/// (each 3·4³ numbers).
const MAX_TABLE_SPANS: usize = 4096;

/// The displacement on every span (s_x, s_y, s_z) as a polynomial in the span's
/// parameters (σ, τ, ρ) ∈ [0, 1]³, degree ≤ 3 along each axis (padded with
/// zeros): Σ C_abc σ^a τ^b ρ^c. Evaluated by nested Horner schemes on blocks
/// of points, about a third fewer operations than summing basis products, and
/// in a form the compiler vectorises across points.
#[derive(Clone, Debug, PartialEq)]
struct PowerTable {
    spans: [usize; 3],
    /// Per span, 3·64 numbers: component-major, then a, b, c.
    coefficients: Vec<f64>,
}

impl PowerTable {
    fn new(bases: &[AxisBasis; 3], mu: &[DVec3]) -> Option<Self> {
        if bases.iter().any(|b| b.degree() > 3) {
            return None;
        }
        let spans = [bases[0].spans(), bases[1].spans(), bases[2].spans()];
        if spans.iter().product::<usize>() > MAX_TABLE_SPANS {
            return None;
        }
        let (ny, nz) = (bases[1].count(), bases[2].count());
        let mut coefficients = Vec::with_capacity(spans.iter().product::<usize>() * 192);
        for sx in 0..spans[0] {
            let mx = bases[0].power_form(sx);
            for sy in 0..spans[1] {
                let my = bases[1].power_form(sy);
                for sz in 0..spans[2] {
                    let mz = bases[2].power_form(sz);
                    let first = [bases[0].span_first(sx), bases[1].span_first(sy), bases[2].span_first(sz)];
                    let mut c = [DVec3::ZERO; 64];
                    for i in 0..=bases[0].degree() {
                        for j in 0..=bases[1].degree() {
                            for k in 0..=bases[2].degree() {
                                let m = mu[((first[0] + i) * ny + first[1] + j) * nz + first[2] + k];
                                if m == DVec3::ZERO {
                                    continue;
                                }
                                for a in 0..=bases[0].degree() {
                                    for b in 0..=bases[1].degree() {
                                        for e in 0..=bases[2].degree() {
                                            c[(a * 4 + b) * 4 + e] += m * (mx[i][a] * my[j][b] * mz[k][e]);
                                        }
                                    }
                                }
                            }
                        }
                    }
                    for comp in 0..3 {
                        coefficients.extend(c.iter().map(|v| v[comp]));
                    }
                }
            }
        }
        Some(Self { spans, coefficients })
    }

    /// Displacements (box units) of up to N points of one span.
    #[inline(always)]
    fn eval<const N: usize>(&self, span: usize, s: &[f64; N], t: &[f64; N], r: &[f64; N]) -> [[f64; N]; 3] {
        let c = &self.coefficients[span * 192..span * 192 + 192];
        let mut out = [[0.0; N]; 3];
        for (comp, o) in out.iter_mut().enumerate() {
            let mut acc1 = [0.0; N];
            for a in (0..4).rev() {
                let mut acc2 = [0.0; N];
                for b in (0..4).rev() {
                    let base = comp * 64 + (a * 4 + b) * 4;
                    let (c0, c1, c2, c3) = (c[base], c[base + 1], c[base + 2], c[base + 3]);
                    for p in 0..N {
                        let h = ((c3 * r[p] + c2) * r[p] + c1) * r[p] + c0;
                        acc2[p] = acc2[p] * t[p] + h;
                    }
                }
                for p in 0..N {
                    acc1[p] = acc1[p] * s[p] + acc2[p];
                }
            }
            *o = acc1;
        }
        out
    }
}

impl Ffd {
    /// An FFD with control vectors `mu` in box units (PyGeM's weights), one per
    /// control point, index (i·n_y + j)·n_z + k.
    ///
    /// # Errors
    /// A count that does not match the bases, or a non-finite vector (`mu[index]`).
    pub fn from_local(lattice: LatticeBox, bases: [AxisBasis; 3], mu: Vec<DVec3>) -> Result<Self, ParamError> {
        let n = Self::checked_count(&bases)?;
        if mu.len() != n {
            return Err(ParamError::invalid("mu", format!("{} control vectors for a lattice of {n}", mu.len())));
        }
        for (i, v) in mu.iter().enumerate() {
            crate::error::finite3(&format!("mu[{i}]"), v.to_array())?;
        }
        let support = Self::reach(&lattice, &bases, &mu);
        let power = PowerTable::new(&bases, &mu);
        Ok(Self { lattice, bases, mu, support, power })
    }

    /// An FFD with control vectors in world units (eq. 23's v_ijk).
    ///
    /// # Errors
    /// As [`Ffd::from_local`].
    pub fn new(lattice: LatticeBox, bases: [AxisBasis; 3], vectors: &[DVec3]) -> Result<Self, ParamError> {
        Self::from_local(lattice, bases, vectors.iter().map(|&v| lattice.vector_to_local(v)).collect())
    }

    /// The FFD whose control points have been moved to `positions` (world),
    /// from their rest positions [`Ffd::rest_positions`].
    ///
    /// # Errors
    /// As [`Ffd::from_local`].
    pub fn from_positions(lattice: LatticeBox, bases: [AxisBasis; 3], positions: &[DVec3]) -> Result<Self, ParamError> {
        let rest = Self::rest_local(&bases);
        if positions.len() != rest.len() {
            return Err(ParamError::invalid(
                "positions",
                format!("{} positions for a lattice of {}", positions.len(), rest.len()),
            ));
        }
        let mu = positions.iter().zip(&rest).map(|(&q, &r)| lattice.to_local(q) - r).collect();
        Self::from_local(lattice, bases, mu)
    }

    /// The identity lattice: every vector zero.
    ///
    /// # Errors
    /// Never for valid bases; kept fallible like the other constructors.
    pub fn rest(lattice: LatticeBox, bases: [AxisBasis; 3]) -> Result<Self, ParamError> {
        let n = Self::checked_count(&bases)?;
        Self::from_local(lattice, bases, vec![DVec3::ZERO; n])
    }

    /// Builds the lattice from a basis choice and counts.
    ///
    /// # Errors
    /// As [`Basis::axes`].
    pub fn with_basis(lattice: LatticeBox, basis: Basis, counts: [usize; 3]) -> Result<Self, ParamError> {
        Self::rest(lattice, basis.axes(counts)?)
    }

    /// The number of control points, if at most [`MAX_CONTROL_POINTS`](super::MAX_CONTROL_POINTS).
    fn checked_count(bases: &[AxisBasis; 3]) -> Result<usize, ParamError> {
        checked_total(bases.each_ref().map(AxisBasis::count))
    }

    fn rest_local(bases: &[AxisBasis; 3]) -> Vec<DVec3> {
        let [a, b, c] = bases;
        let mut out = Vec::with_capacity(a.count() * b.count() * c.count());
        for i in 0..a.count() {
            for j in 0..b.count() {
                for k in 0..c.count() {
                    out.push(DVec3::new(a.greville(i), b.greville(j), c.greville(k)));
                }
            }
        }
        out
    }

    /// The rest positions of the control points (world), index (i·n_y + j)·n_z + k.
    #[must_use]
    pub fn rest_positions(&self) -> Vec<DVec3> {
        Self::rest_local(&self.bases).into_iter().map(|r| self.lattice.to_world(r)).collect()
    }

    /// The moved control points q = rest + v (world).
    #[must_use]
    pub fn control_points(&self) -> Vec<DVec3> {
        Self::rest_local(&self.bases).iter().zip(&self.mu).map(|(&r, &m)| self.lattice.to_world(r + m)).collect()
    }

    /// The control vectors in box units.
    #[must_use]
    pub fn local_vectors(&self) -> &[DVec3] {
        &self.mu
    }

    /// The control vectors in world units.
    #[must_use]
    pub fn vectors(&self) -> Vec<DVec3> {
        self.mu.iter().map(|&m| self.lattice.vector_to_world(m)).collect()
    }

    /// The same lattice with other control vectors (box units).
    ///
    /// # Errors
    /// As [`Ffd::from_local`].
    pub fn with_local_vectors(&self, mu: Vec<DVec3>) -> Result<Self, ParamError> {
        Self::from_local(self.lattice, self.bases.clone(), mu)
    }

    /// The box.
    #[must_use]
    pub fn lattice(&self) -> &LatticeBox {
        &self.lattice
    }

    /// The three axis bases.
    #[must_use]
    pub fn bases(&self) -> &[AxisBasis; 3] {
        &self.bases
    }

    /// Control points along each axis.
    #[must_use]
    pub fn counts(&self) -> [usize; 3] {
        [self.bases[0].count(), self.bases[1].count(), self.bases[2].count()]
    }

    /// The flat index of control point (i, j, k).
    #[must_use]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.bases[1].count() + j) * self.bases[2].count() + k
    }

    /// The world box of the spans that non-zero vectors reach.
    fn reach(lattice: &LatticeBox, bases: &[AxisBasis; 3], mu: &[DVec3]) -> Aabb {
        let (ny, nz) = (bases[1].count(), bases[2].count());
        let mut lo = [usize::MAX; 3];
        let mut hi = [0usize; 3];
        for (idx, m) in mu.iter().enumerate() {
            if *m == DVec3::ZERO {
                continue;
            }
            let ijk = [idx / (ny * nz), (idx / nz) % ny, idx % nz];
            for a in 0..3 {
                lo[a] = lo[a].min(ijk[a]);
                hi[a] = hi[a].max(ijk[a]);
            }
        }
        if lo[0] == usize::MAX {
            return Aabb::new(lattice.origin, lattice.origin);
        }
        let l = DVec3::from_array(std::array::from_fn(|a| bases[a].support(lo[a]).0));
        let h = DVec3::from_array(std::array::from_fn(|a| bases[a].support(hi[a]).1));
        lattice.world_bounds(l, h)
    }

    /// The displacement in box units at local u, and optionally its gradient
    /// (columns ∂/∂u_x, ∂/∂u_y, ∂/∂u_z).
    #[inline]
    fn displacement(&self, u: DVec3, gradient: bool) -> (DVec3, DMat3) {
        let [bx, by, bz] = &self.bases;
        let (ex, ey, ez) = (bx.eval(u.x), by.eval(u.y), bz.eval(u.z));
        let (ny, nz) = (by.count(), bz.count());
        if !gradient {
            return (self.contract(&ex, &ey, &ez, ny, nz), DMat3::ZERO);
        }
        let (mut d, mut dx, mut dy, mut dz) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
        for a in 0..ex.len {
            let i = ex.first + a;
            let (mut s, mut sy, mut sz) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
            for b in 0..ey.len {
                let start = (i * ny + ey.first + b) * nz + ez.first;
                let row = &self.mu[start..start + ez.len];
                let (mut t, mut tz) = (DVec3::ZERO, DVec3::ZERO);
                for (c, m) in row.iter().enumerate() {
                    t += *m * ez.value[c];
                    tz += *m * ez.slope[c];
                }
                s += t * ey.value[b];
                sy += t * ey.slope[b];
                sz += tz * ey.value[b];
            }
            d += s * ex.value[a];
            dx += s * ex.slope[a];
            dy += sy * ex.value[a];
            dz += sz * ex.value[a];
        }
        (d, DMat3::from_cols(dx, dy, dz))
    }

    #[inline]
    fn contract(&self, ex: &Values, ey: &Values, ez: &Values, ny: usize, nz: usize) -> DVec3 {
        let mut d = DVec3::ZERO;
        for a in 0..ex.len {
            let i = ex.first + a;
            let mut s = DVec3::ZERO;
            for b in 0..ey.len {
                let start = (i * ny + ey.first + b) * nz + ez.first;
                let row = &self.mu[start..start + ez.len];
                let mut t = DVec3::ZERO;
                for (m, w) in row.iter().zip(&ez.value[..ez.len]) {
                    t += *m * *w;
                }
                s += t * ey.value[b];
            }
            d += s * ex.value[a];
        }
        d
    }

    /// The world displacement Σ B v at p (zero outside the lattice), without
    /// adding p: no digit is lost to p's magnitude.
    #[must_use]
    pub fn displacement_at(&self, p: DVec3) -> DVec3 {
        let u = self.lattice.to_local(p);
        if !in_unit_cube(u) {
            return DVec3::ZERO;
        }
        self.lattice.vector_to_world(self.displacement(u, false).0)
    }

    /// The displaced local coordinates u' = u + Σ B μ, for u in the unit cube.
    #[must_use]
    pub fn local_map(&self, u: DVec3) -> DVec3 {
        u + self.displacement(u, false).0
    }
}

/// Linear in the control points' world displacements: f(p) = p + Σ B_ijk(u) v_ijk
/// inside the lattice (eq. 23), the identity outside.
impl crate::Linear for Ffd {
    fn parameter_count(&self) -> usize {
        self.mu.len()
    }

    fn weights(&self, p: DVec3, out: &mut Vec<(u32, f64)>) {
        let u = self.lattice.to_local(p);
        if !in_unit_cube(u) {
            return;
        }
        let [bx, by, bz] = &self.bases;
        let (ex, ey, ez) = (bx.eval(u.x), by.eval(u.y), bz.eval(u.z));
        for a in 0..ex.len {
            for b in 0..ey.len {
                let wab = ex.value[a] * ey.value[b];
                for c in 0..ez.len {
                    let q = self.index(ex.first + a, ey.first + b, ez.first + c);
                    out.push((q as u32, wab * ez.value[c]));
                }
            }
        }
    }
}

impl Ffd {
    /// f(p) by the basis functions, point by point (no power table).
    fn apply_scalar(&self, p: DVec3) -> DVec3 {
        if !self.support.contains(p) {
            return p;
        }
        let u = self.lattice.to_local(p);
        if !in_unit_cube(u) {
            return p;
        }
        p + self.lattice.vector_to_world(self.displacement(u, false).0)
    }
}

impl Deformation for Ffd {
    /// By the batch kernel when it has one, so that one point and a batch
    /// agree bit for bit.
    fn apply(&self, p: DVec3) -> DVec3 {
        if self.power.is_none() {
            return self.apply_scalar(p);
        }
        let mut one = [p];
        self.apply_chunk(&mut one);
        one[0]
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let u = self.lattice.to_local(p);
        if !self.support.contains(p) || !in_unit_cube(u) {
            return DMat3::IDENTITY;
        }
        let (_, g) = self.displacement(u, true);
        DMat3::IDENTITY + self.lattice.to_world * g * self.lattice.to_local
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support)
    }

    fn as_linear(&self) -> Option<&dyn crate::Linear> {
        Some(self)
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        let Some(table) = &self.power else {
            for p in points.iter_mut() {
                *p = self.apply_scalar(*p);
            }
            return;
        };
        // Blocks of BLOCK points all inside one span are moved where they are; the
        // others' inside points are gathered with their span and parameters.
        let mut inside: Vec<(u32, u32, DVec3)> = Vec::new();
        crate::math::simd::dispatch(PowerBlocks { ffd: self, table, inside: &mut inside, points });
        let spans = table.coefficients.len() / 192;
        if spans > 1 {
            inside = by_span(&inside, spans);
        }
        crate::math::simd::dispatch(PowerSpans { table, lattice: &self.lattice, inside: &inside, points });
    }
}

/// The gathered points grouped by span, in the order they came within a span:
/// a counting sort, one pass to count and one to place (the spans are few:
/// at most [`MAX_TABLE_SPANS`]).
fn by_span(inside: &[(u32, u32, DVec3)], spans: usize) -> Vec<(u32, u32, DVec3)> {
    let mut start = vec![0usize; spans + 1];
    for e in inside {
        start[e.0 as usize + 1] += 1;
    }
    for i in 0..spans {
        start[i + 1] += start[i];
    }
    let mut out = vec![(0u32, 0u32, DVec3::ZERO); inside.len()];
    for e in inside {
        let at = &mut start[e.0 as usize];
        out[*at] = *e;
        *at += 1;
    }
    out
}

impl Ffd {
    /// The span index and span parameters of `p`, or `None` outside the lattice.
    #[inline(always)]
    fn locate(&self, table: &PowerTable, p: DVec3) -> Option<(usize, DVec3)> {
        if !self.support.contains(p) {
            return None;
        }
        let u = self.lattice.to_local(p);
        if !in_unit_cube(u) {
            return None;
        }
        let (sx, a) = self.bases[0].span_local(u.x);
        let (sy, b) = self.bases[1].span_local(u.y);
        let (sz, c) = self.bases[2].span_local(u.z);
        Some(((sx * table.spans[1] + sy) * table.spans[2] + sz, DVec3::new(a, b, c)))
    }

    /// [`Ffd::locate`] for N points at once, as plain arrays that the compiler
    /// vectorises, with the same operations per point (so the same bits):
    /// whether each point is inside the lattice, its span (as a float: an
    /// index into the table, exact) and its span parameters (σ, τ, ρ).
    #[inline(always)]
    fn locate_lanes<const N: usize>(&self, table: &PowerTable, block: &[DVec3; N]) -> Lanes<N> {
        let (lo, hi, o, m) = (self.support.min(), self.support.max(), self.lattice.origin, &self.lattice.to_local);
        let mut inside = [false; N];
        let mut u = [[0.0; N]; 3];
        for (k, p) in block.iter().enumerate() {
            let boxed = (p.x >= lo.x) & (p.y >= lo.y) & (p.z >= lo.z) & (p.x <= hi.x) & (p.y <= hi.y) & (p.z <= hi.z);
            let (dx, dy, dz) = (p.x - o.x, p.y - o.y, p.z - o.z);
            // diag(1/L)·Rᵀ·(p − o), in glam's order of operations.
            u[0][k] = (m.x_axis.x * dx + m.y_axis.x * dy) + m.z_axis.x * dz;
            u[1][k] = (m.x_axis.y * dx + m.y_axis.y * dy) + m.z_axis.y * dz;
            u[2][k] = (m.x_axis.z * dx + m.y_axis.z * dy) + m.z_axis.z * dz;
            inside[k] = boxed & u.iter().all(|axis| (0.0..=1.0).contains(&axis[k]));
        }
        let mut span = [0.0; N];
        if table.spans != [1, 1, 1] {
            for (axis, ua) in u.iter_mut().enumerate() {
                // AxisBasis::span_local: the span is the floor of u·n, at most
                // n − 1, and σ = u·n − span. Its clamp of u to [0, 1] changes
                // nothing where a point is inside, and the other lanes are not used.
                let n = self.bases[axis].spans() as f64;
                let next = table.spans.get(axis + 1).map_or(1.0, |&s| s as f64);
                for (v, sk) in ua.iter_mut().zip(span.iter_mut()) {
                    let s = (*v * n).floor().min(n - 1.0);
                    *v = *v * n - s;
                    // ((sx·n_y + sy)·n_z + sz), one axis at a time.
                    *sk = (*sk + s) * next;
                }
            }
        }
        // One span (Bernstein): σ = u·1 − 0 is u, bit for bit.
        let [s, t, r] = u;
        Lanes { inside, span, s, t, r }
    }
}

/// What [`Ffd::locate_lanes`] finds for a block of points.
struct Lanes<const N: usize> {
    inside: [bool; N],
    span: [f64; N],
    s: [f64; N],
    t: [f64; N],
    r: [f64; N],
}

impl<const N: usize> Lanes<N> {
    /// The one span that holds every point of the block, if there is one.
    #[inline(always)]
    fn one_span(&self) -> Option<usize> {
        let first = self.span[0];
        (self.inside.iter().all(|&i| i) && self.span.iter().all(|&s| s == first)).then_some(first as usize)
    }
}

/// Points per block of the batch kernel: one AVX-512 vector, two AVX2 ones
/// (blocks of 16 were slower here).
const BLOCK: usize = 8;

crate::math::simd::kernel!(
    /// The batch FFD's first pass, compiled for the CPU: each block of BLOCK
    /// points that lie in one span is moved at once; the inside points of the
    /// other blocks go to `inside` (span, index, span parameters).
    PowerBlocks<'a> {
        ffd: &'a Ffd,
        table: &'a PowerTable,
        inside: &'a mut Vec<(u32, u32, DVec3)>,
        points: &'a mut [DVec3],
    } => {
        // The gathered points of mixed blocks, written without a branch on whether each is
        // inside (a point's slot is taken only if it is), then moved to `inside` in bulk.
        const HELD: usize = 256;
        let mut held = [(0u32, 0u32, DVec3::ZERO); HELD + BLOCK];
        let mut m = 0;
        for (b, block) in points.chunks_mut(BLOCK).enumerate() {
            if let Ok(block) = <&mut [DVec3; BLOCK]>::try_from(&mut *block) {
                let lanes = ffd.locate_lanes(table, block);
                if let Some(span) = lanes.one_span() {
                    let d = table.eval(span, &lanes.s, &lanes.t, &lanes.r);
                    let w = &ffd.lattice.to_world;
                    for (k, p) in block.iter_mut().enumerate() {
                        // p + to_world·d, in glam's order of operations.
                        p.x += (w.x_axis.x * d[0][k] + w.y_axis.x * d[1][k]) + w.z_axis.x * d[2][k];
                        p.y += (w.x_axis.y * d[0][k] + w.y_axis.y * d[1][k]) + w.z_axis.y * d[2][k];
                        p.z += (w.x_axis.z * d[0][k] + w.y_axis.z * d[1][k]) + w.z_axis.z * d[2][k];
                    }
                    continue;
                }
                for k in 0..BLOCK {
                    let q = DVec3::new(lanes.s[k], lanes.t[k], lanes.r[k]);
                    // A lane outside has a span of no meaning; its slot is overwritten.
                    held[m] = (lanes.span[k] as u32, (BLOCK * b + k) as u32, q);
                    m += usize::from(lanes.inside[k]);
                }
                if m >= HELD {
                    inside.extend_from_slice(&held[..m]);
                    m = 0;
                }
                continue;
            }
            // The chunk's last block, shorter than BLOCK, after the held points (`inside`
            // keeps the points' order).
            inside.extend_from_slice(&held[..m]);
            m = 0;
            for (k, p) in block.iter().enumerate() {
                if let Some((span, q)) = ffd.locate(table, *p) {
                    inside.push((span as u32, (BLOCK * b + k) as u32, q));
                }
            }
        }
        inside.extend_from_slice(&held[..m]);
    }
);

crate::math::simd::kernel!(
    /// The batch FFD: the points inside, grouped by span (span, index, span
    /// parameters), moved by the power-basis table 8 at a time, compiled for
    /// the CPU.
    PowerSpans<'a> {
        table: &'a PowerTable,
        lattice: &'a LatticeBox,
        inside: &'a [(u32, u32, DVec3)],
        points: &'a mut [DVec3],
    } => {
        for run in inside.chunk_by(|x, y| x.0 == y.0) {
            for block in run.chunks(8) {
                let (mut s, mut t, mut r) = ([0.0; 8], [0.0; 8], [0.0; 8]);
                for (k, e) in block.iter().enumerate() {
                    (s[k], t[k], r[k]) = (e.2.x, e.2.y, e.2.z);
                }
                let d = table.eval(block[0].0 as usize, &s, &t, &r);
                for (k, e) in block.iter().enumerate() {
                    let p = &mut points[e.1 as usize];
                    *p += lattice.vector_to_world(DVec3::new(d[0][k], d[1][k], d[2][k]));
                }
            }
        }
    }
);

/// The box of the optional recipe fields, with their defaults.
pub(crate) fn lattice_box(
    origin: Option<[f64; 3]>,
    lengths: Option<[f64; 3]>,
    rotation_deg: Option<[f64; 3]>,
) -> Result<LatticeBox, ParamError> {
    let origin = finite3("origin", origin.unwrap_or([0.0; 3]))?;
    let lengths = finite3("lengths", lengths.unwrap_or([1.0; 3]))?;
    LatticeBox::from_degrees(origin, lengths, rotation_deg.unwrap_or([0.0; 3]))
}

/// Parameters of `kind = "ffd"` (survey §2.4.1, eq. 22–23).
///
/// The box is either read from a PyGeM parameter file (`prm`) or given by
/// `origin`, `lengths`, `rotation_deg` and `control_points`. The control
/// vectors come from the file, from `displacements` (PyGeM's units: fractions
/// of the box lengths, along the box's own axes) or from `moved` control
/// points (world positions); entries left out are zero.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FfdSpec {
    /// A PyGeM `.prm` file (box and weights), relative to the recipe. Excludes
    /// the box fields and `displacements`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prm: Option<String>,
    /// The corner of control point (0, 0, 0), also the centre of rotation (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<[f64; 3]>,
    /// Edge lengths along the box's own axes, each > 0 (default [1, 1, 1]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lengths: Option<[f64; 3]>,
    /// Rotation angles about x, y and z in degrees, R = Rx·Ry·Rz as in PyGeM (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_deg: Option<[f64; 3]>,
    /// Control points along the box's x, y and z (default [3, 3, 3]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_points: Option<[usize; 3]>,
    /// `[i, j, k, dx, dy, dz]`: the vector of control point (i, j, k) in box units.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub displacements: Vec<[f64; 6]>,
    /// `[i, j, k, x, y, z]`: control point (i, j, k) moved to the world position (x, y, z).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub moved: Vec<[f64; 6]>,
    /// "bernstein" (default) or "bspline".
    #[serde(default)]
    pub basis: BasisName,
    /// The B-spline degree (1–15, default 3); ignored for Bernstein.
    #[serde(default = "default_degree")]
    pub degree: usize,
}

impl FfdSpec {
    /// Replaces `prm` by the box and weights of the file's text.
    ///
    /// # Errors
    /// The file's error, or box fields given beside the file.
    pub fn fill_from_prm(&mut self, text: &str) -> Result<(), String> {
        let given = [
            ("origin", self.origin.is_some()),
            ("lengths", self.lengths.is_some()),
            ("rotation_deg", self.rotation_deg.is_some()),
            ("control_points", self.control_points.is_some()),
            ("displacements", !self.displacements.is_empty()),
        ];
        if let Some((name, _)) = given.iter().find(|g| g.1) {
            return Err(format!("`{name}` cannot be given with `prm`: the file holds the box and its weights"));
        }
        let p = Prm::parse(text).map_err(|e| e.to_string())?;
        self.origin = Some(p.origin);
        self.lengths = Some(p.lengths);
        self.rotation_deg = Some(p.rotation_deg);
        self.control_points = Some(p.control_points);
        let [_, ny, nz] = p.control_points;
        self.displacements =
            p.mu.iter()
                .enumerate()
                .filter(|(_, m)| **m != DVec3::ZERO)
                .map(|(n, m)| [(n / (ny * nz)) as f64, ((n / nz) % ny) as f64, (n % nz) as f64, m.x, m.y, m.z])
                .collect();
        self.prm = None;
        Ok(())
    }

    /// The box these parameters describe.
    ///
    /// # Errors
    /// An unloaded `prm`, non-finite values or lengths ≤ 0.
    pub fn lattice(&self) -> Result<LatticeBox, ParamError> {
        if let Some(file) = &self.prm {
            return Err(ParamError::invalid("prm", format!("`{file}` was not read (see Recipe::load_files)")));
        }
        lattice_box(self.origin, self.lengths, self.rotation_deg)
    }

    /// The basis choice.
    #[must_use]
    pub fn basis(&self) -> Basis {
        self.basis.with_degree(self.degree)
    }

    /// The validated FFD.
    ///
    /// # Errors
    /// The first invalid field: the box, the counts, an index that is not an
    /// integer in range, a non-finite vector or position.
    pub fn technique(&self) -> Result<Ffd, ParamError> {
        let lattice = self.lattice()?;
        let counts = self.control_points.unwrap_or([3; 3]);
        let bases = self.basis().axes(counts)?;
        let rest = Ffd::rest(lattice, bases.clone())?;
        let mut mu = vec![DVec3::ZERO; counts.iter().product()];
        let ijk = |field: &str, row: &[f64; 6]| -> Result<usize, ParamError> {
            let at = |a: usize| index(&format!("{field}[{a}]"), row[a], counts[a]);
            Ok(rest.index(at(0)?, at(1)?, at(2)?))
        };
        for (n, row) in self.displacements.iter().enumerate() {
            let field = format!("displacements[{n}]");
            let i = ijk(&field, row)?;
            mu[i] = finite3(&field, [row[3], row[4], row[5]])?;
        }
        let rest_points = rest.rest_positions();
        for (n, row) in self.moved.iter().enumerate() {
            let field = format!("moved[{n}]");
            let i = ijk(&field, row)?;
            let q = finite3(&field, [row[3], row[4], row[5]])?;
            mu[i] = lattice.vector_to_local(q - rest_points[i]);
        }
        rest.with_local_vectors(mu)
    }
}

impl KindSpec for FfdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let Ok(f) = self.technique() else {
            return Vec::new();
        };
        let net = |points: Vec<DVec3>| Shape::Lattice { points, counts: f.counts() };
        if f.local_vectors().len() <= 64 {
            return vec![
                Handle::new(Role::Reference, net(f.rest_positions()), "control_points"),
                Handle::new(Role::Deformed, net(f.control_points()), "moved"),
            ];
        }
        // A fine lattice would hide the shape: its box, and the net around the moved points only.
        let b = f.lattice();
        let o = b.to_world(DVec3::ZERO);
        let edges = [DVec3::X, DVec3::Y, DVec3::Z].map(|e| b.to_world(e) - o);
        let moved: Vec<bool> = f.local_vectors().iter().map(|m| *m != DVec3::ZERO).collect();
        let near = |pts: &[DVec3]| -> Vec<[DVec3; 2]> {
            let whole = Handle::new(Role::Reference, Shape::Lattice { points: pts.to_vec(), counts: f.counts() }, "");
            whole
                .segments()
                .into_iter()
                .filter(|[a, c]| pts.iter().zip(&moved).any(|(p, m)| *m && (a == p || c == p)))
                .collect()
        };
        vec![
            Handle::new(Role::Anchor, Shape::Box { origin: o, edges }, "lengths"),
            Handle::new(Role::Reference, Shape::Segments(near(&f.rest_positions())), "control_points"),
            Handle::new(Role::Deformed, Shape::Segments(near(&f.control_points())), "moved"),
        ]
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        match self.prm.clone() {
            Some(file) => {
                let contents = files.text(&file)?;
                self.fill_from_prm(&contents).map_err(|e| format!("{file}: {e}"))
            }
            None => Ok(()),
        }
    }
}

/// A PyGeM parameter file's lattice as an FFD (here, so that the reader of
/// the format, `prm.rs`, needs no FFD and the FFD's spec can read files).
impl Prm {
    /// PyGeM's FFD: the Bernstein lattice these parameters describe.
    ///
    /// # Errors
    /// A lattice the Bernstein basis cannot hold (more than 16 points along an axis).
    pub fn to_ffd(&self) -> Result<Ffd, ParamError> {
        self.to_ffd_with(Basis::Bernstein)
    }

    /// The same box and weights with another basis.
    ///
    /// # Errors
    /// As [`Basis::axes`].
    pub fn to_ffd_with(&self, basis: Basis) -> Result<Ffd, ParamError> {
        let lattice = LatticeBox::from_degrees(
            DVec3::from_array(self.origin),
            DVec3::from_array(self.lengths),
            self.rotation_deg,
        )?;
        Ffd::from_local(lattice, basis.axes(self.control_points)?, self.mu.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{check_batch, check_identity_outside, check_jacobian, cloud};
    use proptest::prelude::*;

    #[test]
    fn the_wide_kernel_gives_the_baselines_bits() {
        for basis in [Basis::Bernstein, Basis::BSpline { degree: 3 }] {
            let f = Ffd::from_local(lattice(), basis.axes([4, 4, 4]).unwrap(), random_mu(64, 5, 0.2)).unwrap();
            crate::math::simd::check_same_bits(&f, &cloud(4099, DVec3::ZERO, 1.0));
        }
    }

    /// Blocks of 8 points that all lie in one span take the block kernel's
    /// vectorised location, the others the point-by-point one: both must give
    /// each point the bits it gets alone, on the box's faces and span borders
    /// too (where round-off decides inside or out).
    #[test]
    fn a_block_moves_each_point_as_it_moves_alone() {
        let l = lattice();
        let inner = cloud(4096, l.to_world(DVec3::splat(0.5)), 0.08);
        // Local coordinates on the faces, the span borders of a 3-span axis
        // and just beside them, in blocks of 8 of one kind.
        let marks = [0.0, 1.0, 1.0 / 3.0, 2.0 / 3.0, 1e-17, 1.0 - 1e-16, 0.5];
        // Points in and out of the lattice in every block (more than the kernel holds before
        // moving them to its list), in a length that is not a multiple of the block's.
        let mixed = cloud(6001, l.to_world(DVec3::splat(0.5)), 1.0);
        assert!(mixed.iter().any(|p| !in_unit_cube(l.to_local(*p))));
        let mut border = Vec::new();
        for (a, &x) in marks.iter().enumerate() {
            for (b, &y) in marks.iter().enumerate() {
                for k in 0..8 {
                    let z = marks[(a + b + k) % marks.len()];
                    border.push(l.to_world(DVec3::new(x, y, z)));
                }
            }
        }
        for (basis, counts) in [
            (Basis::Bernstein, [4, 4, 4]),
            (Basis::BSpline { degree: 3 }, [4, 4, 4]),
            (Basis::BSpline { degree: 3 }, [6, 5, 7]),
        ] {
            let n = counts.iter().product();
            let f = Ffd::from_local(l, basis.axes(counts).unwrap(), random_mu(n, 11, 0.2)).unwrap();
            for (points, share) in [(&inner, 2), (&border, 2), (&mixed, 8)] {
                let mut batch = points.clone();
                f.apply_chunk(&mut batch);
                for (p, b) in points.iter().zip(&batch) {
                    assert_eq!(f.apply(*p).to_array().map(f64::to_bits), b.to_array().map(f64::to_bits), "at {p:?}");
                }
                assert!(batch.iter().zip(points.iter()).filter(|(b, p)| b != p).count() > points.len() / share);
                crate::math::simd::check_same_bits(&f, points);
            }
        }
    }

    fn lattice() -> LatticeBox {
        LatticeBox::from_degrees(DVec3::new(-0.6, -0.5, -0.7), DVec3::new(1.2, 1.1, 1.5), [20.0, -35.0, 50.0]).unwrap()
    }

    fn random_mu(n: usize, seed: u64, scale: f64) -> Vec<DVec3> {
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * scale
        };
        (0..n).map(|_| DVec3::new(next(), next(), next())).collect()
    }

    #[test]
    fn zero_vectors_are_the_identity_and_rest_positions_reproduce_it() {
        for basis in [Basis::Bernstein, Basis::BSpline { degree: 2 }, Basis::BSpline { degree: 3 }] {
            let f = Ffd::with_basis(lattice(), basis, [5, 4, 6]).unwrap();
            for p in cloud(500, DVec3::ZERO, 1.2) {
                assert_eq!(f.apply(p), p);
            }
            let g = Ffd::from_positions(lattice(), basis.axes([5, 4, 6]).unwrap(), &f.rest_positions()).unwrap();
            assert!(g.local_vectors().iter().all(|m| m.length() < 1e-14));
        }
    }

    /// Moving the control points: inside the box f(p) = Σ B(u) q (linear precision).
    #[test]
    fn moved_control_points_give_the_weighted_sum_of_positions() {
        let bases = Basis::BSpline { degree: 3 }.axes([6, 5, 4]).unwrap();
        let rest = Ffd::rest(lattice(), bases.clone()).unwrap().rest_positions();
        let moved: Vec<DVec3> = rest.iter().zip(random_mu(rest.len(), 3, 0.1)).map(|(&r, d)| r + d).collect();
        let f = Ffd::from_positions(lattice(), bases.clone(), &moved).unwrap();
        for p in cloud(300, DVec3::ZERO, 0.5) {
            let u = f.lattice().to_local(p);
            if !in_unit_cube(u) {
                continue;
            }
            let (ex, ey, ez) = (bases[0].eval(u.x), bases[1].eval(u.y), bases[2].eval(u.z));
            let mut q = DVec3::ZERO;
            for a in 0..ex.len {
                for b in 0..ey.len {
                    for c in 0..ez.len {
                        let w = ex.value[a] * ey.value[b] * ez.value[c];
                        q += w * moved[f.index(ex.first + a, ey.first + b, ez.first + c)];
                    }
                }
            }
            assert!((f.apply(p) - q).length() < 1e-12, "{p:?}");
        }
    }

    /// Degree elevation (Farin): the Bernstein coefficients of degree n + 1 in x
    /// are c'_i = i/(n+1) c_{i−1} + (1 − i/(n+1)) c_i; the lattice they make
    /// deforms exactly like the original.
    #[test]
    fn a_degree_elevated_lattice_deforms_identically() {
        let (nx, ny, nz) = (3, 4, 3);
        let f =
            Ffd::from_local(lattice(), Basis::Bernstein.axes([nx, ny, nz]).unwrap(), random_mu(nx * ny * nz, 7, 0.2))
                .unwrap();
        let m = nx; // new count along x: degree nx − 1 + 1 = nx, so nx + 1 points
        let mut elevated = vec![DVec3::ZERO; (m + 1) * ny * nz];
        for i in 0..=m {
            let a = i as f64 / m as f64;
            for j in 0..ny {
                for k in 0..nz {
                    let prev = if i >= 1 { f.local_vectors()[f.index(i - 1, j, k)] } else { DVec3::ZERO };
                    let here = if i < nx { f.local_vectors()[f.index(i, j, k)] } else { DVec3::ZERO };
                    elevated[(i * ny + j) * nz + k] = a * prev + (1.0 - a) * here;
                }
            }
        }
        let g = Ffd::from_local(lattice(), Basis::Bernstein.axes([m + 1, ny, nz]).unwrap(), elevated).unwrap();
        for p in cloud(400, DVec3::ZERO, 1.0) {
            assert!((f.apply(p) - g.apply(p)).length() < 1e-13, "{p:?}");
        }
    }

    /// A B-spline control vector moves only the points in its (d+1)³ spans.
    #[test]
    fn a_bspline_vector_moves_only_its_spans() {
        let lat = LatticeBox::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
        let bases = Basis::BSpline { degree: 2 }.axes([8, 8, 8]).unwrap();
        let mut mu = vec![DVec3::ZERO; 512];
        let (i, j, k) = (3, 4, 2);
        mu[(i * 8 + j) * 8 + k] = DVec3::new(0.05, -0.03, 0.02);
        let f = Ffd::from_local(lat, bases.clone(), mu).unwrap();
        let (sx, sy, sz) = (bases[0].support(i), bases[1].support(j), bases[2].support(k));
        let inside = |p: DVec3| p.x > sx.0 && p.x < sx.1 && p.y > sy.0 && p.y < sy.1 && p.z > sz.0 && p.z < sz.1;
        let mut moved = 0;
        for p in cloud(4000, DVec3::splat(0.5), 0.5) {
            let q = f.apply(p);
            if inside(p) {
                moved += usize::from(q != p);
            } else {
                assert_eq!(q, p, "{p:?} outside the vector's spans moved");
            }
            check_identity_outside(&f, p).unwrap();
        }
        assert!(moved > 50);
        let s = f.support().unwrap();
        assert!((s.min() - DVec3::new(sx.0, sy.0, sz.0)).length() < 1e-12);
        assert!((s.max() - DVec3::new(sx.1, sy.1, sz.1)).length() < 1e-12);
    }

    #[test]
    fn points_outside_the_box_do_not_move() {
        let f = Ffd::from_local(lattice(), Basis::Bernstein.axes([3, 3, 3]).unwrap(), random_mu(27, 1, 0.3)).unwrap();
        for p in cloud(2000, DVec3::ZERO, 2.0) {
            if !in_unit_cube(f.lattice().to_local(p)) {
                assert_eq!(f.apply(p), p);
            }
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(LatticeBox::axis_aligned(DVec3::ZERO, DVec3::new(1.0, 0.0, 1.0)).is_err());
        assert!(LatticeBox::new(DVec3::ZERO, DVec3::ONE, DMat3::from_diagonal(DVec3::new(1.0, 1.0, -1.0))).is_err());
        assert!(LatticeBox::from_degrees(DVec3::ZERO, DVec3::ONE, [f64::NAN, 0.0, 0.0]).is_err());
        let bases = Basis::Bernstein.axes([2, 2, 2]).unwrap();
        assert!(Ffd::from_local(lattice(), bases.clone(), vec![DVec3::ZERO; 7]).is_err());
        let mut mu = vec![DVec3::ZERO; 8];
        mu[5].y = f64::INFINITY;
        assert_eq!(Ffd::from_local(lattice(), bases, mu).unwrap_err().field(), "mu[5][1]");
    }

    proptest! {
        #[test]
        fn jacobian_matches_finite_differences(
            seed in 0u64..1000, basis in 0usize..3, x in 1e-4f64..0.9999, y in 1e-4f64..0.9999, z in 1e-4f64..0.9999,
        ) {
            let basis = [Basis::Bernstein, Basis::BSpline { degree: 2 }, Basis::BSpline { degree: 3 }][basis];
            let counts = [4, 5, 4];
            let f = Ffd::from_local(lattice(), basis.axes(counts).unwrap(), random_mu(80, seed, 0.15)).unwrap();
            // Inside the box, away from its faces, where f is smooth.
            let p = f.lattice().to_world(DVec3::new(x, y, z));
            check_jacobian(&f, p, 1e-6).map_err(TestCaseError::fail)?;
            check_batch(&f, &cloud(64, p, 0.3), 1e-13).map_err(TestCaseError::fail)?;
        }
    }
}

/// The kind as recipes write it: fields, files and their errors.
#[cfg(test)]
mod recipe_tests {
    use crate::lattice::Prm;
    use crate::recipe::{Recipe, Spec};
    use crate::Deformation;
    use glam::DVec3;

    #[test]
    fn ffd_recipes_build_and_name_bad_fields() {
        let r = Recipe::from_toml(
            "[[deform]]\nkind = \"ffd\"\norigin = [-1.0, -1.0, -1.0]\nlengths = [2.0, 2.0, 2.0]\n\
             control_points = [3, 3, 3]\ndisplacements = [[1, 1, 2, 0.0, 0.0, 0.25]]\n",
        )
        .unwrap();
        let f = r.build().unwrap();
        // The top centre control point moved up by a quarter of the box: the
        // centre of the top face moves by 2 · 0.25 · B_1(0.5)² B_2(1) = 0.125.
        let top = f.apply(DVec3::new(0.0, 0.0, 1.0));
        assert!((top - DVec3::new(0.0, 0.0, 1.125)).length() < 1e-12, "{top:?}");
        let bad = |text: &str| {
            let r = Recipe::from_toml(&format!("[[deform]]\nkind = \"ffd\"\n{text}")).unwrap();
            r.build().unwrap_err().field().to_string()
        };
        assert_eq!(bad("displacements = [[3, 0, 0, 0.1, 0.0, 0.0]]"), "deform[0].displacements[0][0]");
        assert_eq!(bad("displacements = [[0, 0.5, 0, 0.1, 0.0, 0.0]]"), "deform[0].displacements[0][1]");
        assert_eq!(bad("moved = [[0, 0, 0, 0.1, nan, 0.0]]"), "deform[0].moved[0][1]");
        assert_eq!(bad("lengths = [1.0, 0.0, 1.0]"), "deform[0].lengths[1]");
        assert_eq!(bad("basis = \"bspline\"\ndegree = 3\ncontrol_points = [4, 3, 4]"), "deform[0].control_points[1]");
        assert_eq!(bad("prm = \"box.prm\""), "deform[0].prm");
        assert_eq!(bad("basis = \"bspline\"\ncontrol_points = [1000, 1000, 1000]"), "deform[0].control_points");
    }

    #[test]
    fn moved_points_and_displacements_agree() {
        let text = |body: &str| {
            format!("[[deform]]\nkind = \"ffd\"\norigin = [0.0, 0.0, 0.0]\nlengths = [2.0, 1.0, 1.0]\nrotation_deg = [0.0, 0.0, 90.0]\n{body}")
        };
        // Control point (2, 1, 1) of a 3×3×3 box rotated 90° about z rests at
        // R·(2, 0.5, 0.5) = (−0.5, 2, 0.5); its box-x axis is world y.
        let a = Recipe::from_toml(&text("displacements = [[2, 1, 1, 0.1, 0.0, 0.0]]")).unwrap().build().unwrap();
        let b = Recipe::from_toml(&text("moved = [[2, 1, 1, -0.5, 2.2, 0.5]]")).unwrap().build().unwrap();
        for p in crate::testing::cloud(200, DVec3::new(-0.5, 1.0, 0.5), 0.5) {
            assert!((a.apply(p) - b.apply(p)).length() < 1e-12);
        }
    }

    #[test]
    fn a_prm_file_fills_the_spec() {
        let mut r = Recipe::from_toml("[[deform]]\nkind = \"ffd\"\nprm = \"box.prm\"\n").unwrap();
        let prm = Prm {
            control_points: [2, 3, 2],
            lengths: [1.0, 2.0, 1.0],
            origin: [0.5, 0.0, 0.0],
            rotation_deg: [0.0, 10.0, 0.0],
            mu: (0..12).map(|i| DVec3::new(0.0, 0.0, if i == 7 { 0.2 } else { 0.0 })).collect(),
        };
        let text = prm.to_text();
        r.load_files(
            |_| panic!("no mesh tools"),
            |file| if file == "box.prm" { Ok(text.clone()) } else { Err("?".into()) },
        )
        .unwrap();
        let Spec::Ffd(s) = &r.deform[0] else { panic!() };
        assert_eq!(s.control_points, Some([2, 3, 2]));
        assert_eq!(s.displacements, vec![[1.0, 0.0, 1.0, 0.0, 0.0, 0.2]]);
        let (f, g) = (r.build().unwrap(), prm.to_ffd().unwrap());
        for p in crate::testing::cloud(300, DVec3::new(1.0, 1.0, 0.5), 1.0) {
            assert_eq!(f.apply(p), g.apply(p));
        }
        // Box fields beside the file are refused.
        let mut both =
            Recipe::from_toml("[[deform]]\nkind = \"ffd\"\nprm = \"box.prm\"\norigin = [0.0, 0.0, 0.0]\n").unwrap();
        let e = both.load_files(|_| Err("?".into()), |_| Ok(text.clone())).unwrap_err();
        assert!(e.to_string().contains("`origin` cannot be given with `prm`"), "{e}");
    }
}
