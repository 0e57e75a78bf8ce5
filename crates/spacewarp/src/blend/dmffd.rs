//! Direct manipulation of FFD (survey §2.5.1, eq. 33–36; Hsu, Hughes and
//! Kaufman 1992): the artist gives point constraints (p_i, v_i) — "move p_i
//! by v_i" — and the control vectors of an FFD come from them.
//!
//! With B the m × N matrix of the lattice's basis products at the constraint
//! points (B_rc = B_c(u(p_r))) and V the m × 3 matrix of wanted displacements
//! (in box units), the control vectors are X = B⁺ V, B⁺ the Moore–Penrose
//! pseudo-inverse computed by a singular value decomposition (nalgebra), not
//! by the normal equations (which square B's condition number): feasible
//! constraints are met exactly, infeasible ones in least squares, and among
//! the solutions the one of minimum norm is chosen. Only the control points
//! some constraint reaches enter the system, so a B-spline lattice of any size
//! costs what its constraints touch.
//!
//! [`crate::blend::repair::repair`] splits a fit that may fold into
//! foldover-free steps (§2.4.3). [`DmffdSpaceTime`] is Borrel and Bechmann's form
//! for animation, with the time basis of eq. 38.

use crate::error::finite3;
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::lattice::basis::{default_degree, Basis};
use crate::lattice::ffd::{in_unit_cube, Ffd};
use crate::lattice::ffd::{lattice_box, LatticeBox};
use crate::math::real::powi;
use crate::Deformation;
use crate::ParamError;
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Relative size below which a singular value counts as zero.
const RANK_TOLERANCE: f64 = 1e-12;

/// The largest dense system (constraints × control points reached) solved.
pub const MAX_SYSTEM: usize = 1 << 24;

/// The basis products of a point of the lattice box, as (control index,
/// weight) pairs with non-zero weight.
///
/// # Errors
/// A non-finite point, or one outside the box (`field`).
fn basis_row(template: &Ffd, p: DVec3, field: &str) -> Result<Vec<(usize, f64)>, ParamError> {
    crate::error::finite3(field, p.to_array())?;
    let u = template.lattice().to_local(p);
    if !in_unit_cube(u) {
        return Err(ParamError::invalid(field, format!("the point {p} lies outside the lattice box")));
    }
    let bases = template.bases();
    let (ex, ey, ez) = (bases[0].eval(u.x), bases[1].eval(u.y), bases[2].eval(u.z));
    let mut row = Vec::with_capacity(ex.len * ey.len * ez.len);
    for a in 0..ex.len {
        for b in 0..ey.len {
            for c in 0..ez.len {
                let w = ex.value[a] * ey.value[b] * ez.value[c];
                if w != 0.0 {
                    row.push((template.index(ex.first + a, ey.first + b, ez.first + c), w));
                }
            }
        }
    }
    Ok(row)
}

/// The minimum-norm least-squares solution X of B X = V (eq. 34–37) by SVD,
/// for a sparse B given by rows of (column, weight) over `columns` columns;
/// columns no row touches get zero.
///
/// # Errors
/// A failed decomposition (not expected for finite input).
fn solve_min_norm(rows: &[Vec<(usize, f64)>], rhs: &[DVec3], columns: usize) -> Result<Vec<DVec3>, ParamError> {
    let mut used: Vec<usize> = rows.iter().flatten().map(|e| e.0).collect();
    used.sort_unstable();
    used.dedup();
    let mut x = vec![DVec3::ZERO; columns];
    if used.is_empty() {
        return Ok(x);
    }
    if rows.len().saturating_mul(used.len()) > MAX_SYSTEM {
        return Err(ParamError::invalid(
            "constraints",
            format!(
                "{} constraints over {} control points make too large a system (at most {MAX_SYSTEM} entries): use fewer constraints or a coarser lattice",
                rows.len(),
                used.len()
            ),
        ));
    }
    let column = |idx: usize| used.binary_search(&idx).unwrap_or(0);
    let mut b = nalgebra::DMatrix::<f64>::zeros(rows.len(), used.len());
    for (r, row) in rows.iter().enumerate() {
        for &(idx, w) in row {
            b[(r, column(idx))] += w;
        }
    }
    let solution = crate::math::solve::min_norm_solve(b, rhs, RANK_TOLERANCE)
        .map_err(|e| ParamError::invalid("constraints", format!("the least-squares solve failed: {e}")))?;
    for (&idx, v) in used.iter().zip(solution) {
        x[idx] = v;
    }
    Ok(x)
}

/// The unknowns whose minimum norm [`fit_with`] takes (Hsu et al.'s three bases).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Unknowns {
    /// The lattice's control vectors (Bernstein or B-spline).
    #[default]
    ControlVectors,
    /// The coefficients c_abc of the simple polynomials u^a v^b w^c (a < n_x,
    /// b < n_y, c < n_z) in box coordinates; the field is then written exactly
    /// on the Bernstein net of the same degrees (u^a = Σ_{k ≥ a} C(k, a)/C(d, a)
    /// B_k^d(u)), so the result is an ordinary FFD that the foldover tests and
    /// the batch kernel take. Needs a Bernstein lattice.
    Monomials,
}

/// The FFD on `template`'s lattice (box and bases; its vectors are ignored)
/// that moves each constraint point p by v, exactly when possible, in least
/// squares otherwise, with the minimum-norm control vectors.
///
/// # Errors
/// A non-finite constraint, or a point outside the lattice box
/// (`constraints[i]`).
pub fn fit(template: &Ffd, constraints: &[(DVec3, DVec3)]) -> Result<Ffd, ParamError> {
    fit_with(template, constraints, Unknowns::ControlVectors)
}

/// [`fit`], with the minimum norm taken over `unknowns`.
///
/// # Errors
/// As [`fit`]; [`Unknowns::Monomials`] on a lattice that is not Bernstein (`basis`).
pub fn fit_with(template: &Ffd, constraints: &[(DVec3, DVec3)], unknowns: Unknowns) -> Result<Ffd, ParamError> {
    let lattice = template.lattice();
    if unknowns == Unknowns::Monomials && !template.bases().iter().all(|b| b.is_bernstein()) {
        return Err(ParamError::invalid("basis", "simple polynomials are fitted on a Bernstein lattice"));
    }
    let mut rows = Vec::with_capacity(constraints.len());
    let mut rhs = Vec::with_capacity(constraints.len());
    for (r, &(p, v)) in constraints.iter().enumerate() {
        let field = format!("constraints[{r}]");
        crate::error::finite3(&field, v.to_array())?;
        rows.push(match unknowns {
            Unknowns::ControlVectors => basis_row(template, p, &field)?,
            Unknowns::Monomials => monomial_row(template, p, &field)?,
        });
        rhs.push(lattice.vector_to_local(v));
    }
    let x = solve_min_norm(&rows, &rhs, template.local_vectors().len())?;
    match unknowns {
        Unknowns::ControlVectors => template.with_local_vectors(x),
        Unknowns::Monomials => template.with_local_vectors(monomials_to_bernstein(template, &x)),
    }
}

/// A direct-manipulation FFD without repair, keeping its constraints: it
/// moves points as its fitted FFD does, and it is linear in the constraints'
/// displacements d_k (eq. 34–37 are a linear least-squares solve, the same
/// for each coordinate): f(x) = x + Σ_k G_k(x) d_k, with G_k(x) the
/// displacement at x of the fit that moves constraint k by a unit vector and
/// the others by nothing. Those K fits are made on the first sensitivity
/// query, not when the deformation is built.
#[derive(Debug)]
pub(crate) struct DmffdFit {
    ffd: Ffd,
    template: Ffd,
    points: Vec<DVec3>,
    unknowns: Unknowns,
    units: std::sync::OnceLock<Vec<Ffd>>,
}

impl DmffdFit {
    /// [`fit_with`], kept with its constraints.
    ///
    /// # Errors
    /// As [`fit_with`].
    pub(crate) fn new(template: &Ffd, constraints: &[(DVec3, DVec3)], unknowns: Unknowns) -> Result<Self, ParamError> {
        let ffd = fit_with(template, constraints, unknowns)?;
        Ok(Self {
            ffd,
            template: template.clone(),
            points: constraints.iter().map(|c| c.0).collect(),
            unknowns,
            units: std::sync::OnceLock::new(),
        })
    }

    /// The unit fits G_k (empty if one failed, which the first fit excludes).
    fn units(&self) -> &[Ffd] {
        self.units.get_or_init(|| {
            (0..self.points.len())
                .map(|k| {
                    let c: Vec<(DVec3, DVec3)> = self
                        .points
                        .iter()
                        .enumerate()
                        .map(|(i, &p)| (p, if i == k { DVec3::X } else { DVec3::ZERO }))
                        .collect();
                    fit_with(&self.template, &c, self.unknowns)
                })
                .collect::<Result<Vec<_>, _>>()
                .unwrap_or_default()
        })
    }
}

impl Deformation for DmffdFit {
    fn apply(&self, p: DVec3) -> DVec3 {
        self.ffd.apply(p)
    }
    fn jacobian(&self, p: DVec3) -> glam::DMat3 {
        self.ffd.jacobian(p)
    }
    fn support(&self) -> Option<crate::Aabb> {
        self.ffd.support()
    }
    fn apply_chunk(&self, points: &mut [DVec3]) {
        self.ffd.apply_chunk(points);
    }
    fn as_linear(&self) -> Option<&dyn crate::Linear> {
        Some(self)
    }
}

/// Linear in the constraints' displacements d_k, at index k (see [`DmffdFit`]).
impl crate::Linear for DmffdFit {
    fn parameter_count(&self) -> usize {
        self.points.len()
    }

    fn weights(&self, x: DVec3, out: &mut Vec<(u32, f64)>) {
        for (k, g) in self.units().iter().enumerate() {
            let w = g.displacement_at(x).x;
            if w != 0.0 {
                out.push((k as u32, w));
            }
        }
    }
}

/// The monomials u^a v^b w^c at p, indexed like the control points.
fn monomial_row(template: &Ffd, p: DVec3, field: &str) -> Result<Vec<(usize, f64)>, ParamError> {
    crate::error::finite3(field, p.to_array())?;
    let u = template.lattice().to_local(p);
    if !in_unit_cube(u) {
        return Err(ParamError::invalid(field, format!("the point {p} lies outside the lattice box")));
    }
    let [nx, ny, nz] = template.counts();
    let mut row = Vec::with_capacity(nx * ny * nz);
    for a in 0..nx {
        for b in 0..ny {
            for c in 0..nz {
                row.push((template.index(a, b, c), powi(u.x, a as i32) * powi(u.y, b as i32) * powi(u.z, c as i32)));
            }
        }
    }
    Ok(row)
}

/// The Bernstein control vectors of Σ c_abc u^a v^b w^c: per axis of degree d,
/// X_k = Σ_{a ≤ k} C(k, a)/C(d, a) c_a.
fn monomials_to_bernstein(template: &Ffd, c: &[DVec3]) -> Vec<DVec3> {
    let counts = template.counts();
    let binomial = |n: usize, k: usize| (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64);
    let change = |n: usize| -> Vec<Vec<f64>> {
        let d = n - 1;
        (0..n).map(|k| (0..n).map(|a| if a <= k { binomial(k, a) / binomial(d, a) } else { 0.0 }).collect()).collect()
    };
    let (tx, ty, tz) = (change(counts[0]), change(counts[1]), change(counts[2]));
    let mut out = vec![DVec3::ZERO; c.len()];
    for i in 0..counts[0] {
        for j in 0..counts[1] {
            for k in 0..counts[2] {
                let mut sum = DVec3::ZERO;
                for a in 0..=i {
                    for b in 0..=j {
                        for cc in 0..=k {
                            sum += c[template.index(a, b, cc)] * (tx[i][a] * ty[j][b] * tz[k][cc]);
                        }
                    }
                }
                out[template.index(i, j, k)] = sum;
            }
        }
    }
    out
}

/// Borrel and Bechmann's space-time DMFFD (survey §2.5.1, eq. 38): an FFD
/// whose control vectors vary with time through the basis
/// T_k(t) = (t − t₀)(t − t_f) t^k, k < `terms`, which vanishes at t₀ and t_f
/// — the shapes at the start and the end of an animation stay as they are —
/// fitted to constraints (p_i, t_i, v_i): move p_i by v_i at time t_i.
#[derive(Clone, Debug, PartialEq)]
pub struct DmffdSpaceTime {
    template: Ffd,
    unknowns: Unknowns,
    t0: f64,
    tf: f64,
    /// Per time term k, the control vectors (box units).
    terms: Vec<Vec<DVec3>>,
}

impl DmffdSpaceTime {
    /// Fits `constraints` (p, t, v) with `terms` (1–8) time terms between t₀ < t_f.
    ///
    /// # Errors
    /// Bad times (`t0`, `tf`, `terms`, a constraint time outside (t₀, t_f)),
    /// or a point outside the box.
    pub fn fit(
        template: &Ffd,
        t0: f64,
        tf: f64,
        terms: usize,
        constraints: &[(DVec3, f64, DVec3)],
    ) -> Result<Self, ParamError> {
        Self::fit_with(template, t0, tf, terms, constraints, Unknowns::ControlVectors)
    }

    /// [`DmffdSpaceTime::fit`], with the minimum norm taken over `unknowns` (per time term).
    ///
    /// # Errors
    /// As [`DmffdSpaceTime::fit`]; [`Unknowns::Monomials`] on a lattice that is not Bernstein (`basis`).
    pub fn fit_with(
        template: &Ffd,
        t0: f64,
        tf: f64,
        terms: usize,
        constraints: &[(DVec3, f64, DVec3)],
        unknowns: Unknowns,
    ) -> Result<Self, ParamError> {
        let (t0, tf) = crate::error::interval("time", [t0, tf])?;
        if unknowns == Unknowns::Monomials && !template.bases().iter().all(|b| b.is_bernstein()) {
            return Err(ParamError::invalid("basis", "simple polynomials are fitted on a Bernstein lattice"));
        }
        if !(1..=8).contains(&terms) {
            return Err(ParamError::out_of_range("terms", terms as f64, "1 to 8"));
        }
        let n = template.local_vectors().len();
        let mut rows = Vec::with_capacity(constraints.len());
        let mut rhs = Vec::with_capacity(constraints.len());
        for (r, &(p, t, v)) in constraints.iter().enumerate() {
            let field = format!("constraints[{r}]");
            crate::error::finite3(&field, v.to_array())?;
            crate::error::finite(&format!("{field}.time"), t)?;
            if !(t > t0 && t < tf) {
                return Err(ParamError::out_of_range(
                    &format!("{field}.time"),
                    t,
                    format!("strictly between t0 = {t0} and tf = {tf}, where the time basis is not zero"),
                ));
            }
            let space = match unknowns {
                Unknowns::ControlVectors => basis_row(template, p, &field)?,
                Unknowns::Monomials => monomial_row(template, p, &field)?,
            };
            let mut row = Vec::with_capacity(space.len() * terms);
            for k in 0..terms {
                let tk = Self::term(t0, tf, k, t);
                row.extend(space.iter().map(|&(c, w)| (k * n + c, w * tk)));
            }
            rows.push(row);
            rhs.push(template.lattice().vector_to_local(v));
        }
        let x = solve_min_norm(&rows, &rhs, n * terms)?;
        Ok(Self { template: template.clone(), unknowns, t0, tf, terms: x.chunks(n).map(<[DVec3]>::to_vec).collect() })
    }

    fn term(t0: f64, tf: f64, k: usize, t: f64) -> f64 {
        (t - t0) * (t - tf) * powi(t, k as i32)
    }

    /// The FFD at time `t`: vectors Σ_k T_k(t) X_k.
    ///
    /// # Errors
    /// A non-finite time.
    pub fn at(&self, t: f64) -> Result<Ffd, ParamError> {
        crate::error::finite("time", t)?;
        let n = self.template.local_vectors().len();
        let mut mu = vec![DVec3::ZERO; n];
        for (k, x) in self.terms.iter().enumerate() {
            let tk = Self::term(self.t0, self.tf, k, t);
            for (m, v) in mu.iter_mut().zip(x) {
                *m += *v * tk;
            }
        }
        match self.unknowns {
            Unknowns::ControlVectors => self.template.with_local_vectors(mu),
            Unknowns::Monomials => self.template.with_local_vectors(monomials_to_bernstein(&self.template, &mu)),
        }
    }
}

/// The basis whose coefficients a direct manipulation solves for (Hsu et al.'s three).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DmffdBasisName {
    /// Clamped uniform B-splines of `degree`: local control.
    #[default]
    Bspline,
    /// Bernstein polynomials: every control point reaches everywhere.
    Bernstein,
    /// Simple polynomials u^a v^b w^c (a below the control points along x, and so on): the minimum norm is
    /// taken over their coefficients, and the field is then written exactly on the Bernstein net.
    Polynomial,
}

/// The template lattice and the unknowns of a DMFFD recipe.
pub(crate) fn dmffd_template(
    lattice: LatticeBox,
    basis: DmffdBasisName,
    degree: usize,
    control_points: Option<[usize; 3]>,
) -> Result<(Ffd, Unknowns), ParamError> {
    let (b, unknowns) = match basis {
        DmffdBasisName::Bspline => (Basis::BSpline { degree }, Unknowns::ControlVectors),
        DmffdBasisName::Bernstein => (Basis::Bernstein, Unknowns::ControlVectors),
        DmffdBasisName::Polynomial => (Basis::Bernstein, Unknowns::Monomials),
    };
    Ok((Ffd::with_basis(lattice, b, control_points.unwrap_or([6; 3]))?, unknowns))
}

/// Parameters of `kind = "dmffd_space_time"` (survey §2.5.1, eq. 38; Borrel and
/// Bechmann 1991): timed constraints on an FFD whose control vectors vary with
/// time through T_k(t) = (t − t₀)(t − t_f) t^k, so that the shapes at t₀ and t_f
/// are untouched; the recipe deforms by the FFD at `time`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DmffdSpaceTimeSpec {
    /// The corner of control point (0, 0, 0) (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<[f64; 3]>,
    /// Edge lengths, each > 0 (default [1, 1, 1]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lengths: Option<[f64; 3]>,
    /// Rotation angles about x, y and z in degrees, R = Rx·Ry·Rz (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_deg: Option<[f64; 3]>,
    /// Control points along the box's x, y and z (default [6, 6, 6]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_points: Option<[usize; 3]>,
    /// "bspline" (default), "bernstein" or "polynomial".
    #[serde(default)]
    pub basis: DmffdBasisName,
    /// The B-spline degree (1–15, default 3).
    #[serde(default = "default_degree")]
    pub degree: usize,
    /// The start of the animation, where nothing moves (default 0).
    #[serde(default)]
    pub t0: f64,
    /// Its end, where nothing moves either (default 1).
    #[serde(default = "default_tf")]
    pub tf: f64,
    /// Time terms T_0 … T_{terms−1} (1–8, default 3).
    #[serde(default = "default_terms")]
    pub terms: usize,
    /// `[x, y, z, t, dx, dy, dz]`: at time t, strictly between t0 and tf, move the point (x, y, z) by (dx, dy, dz).
    pub constraints: Vec<[f64; 7]>,
    /// The time of the frame this recipe produces.
    pub time: f64,
}

fn default_tf() -> f64 {
    1.0
}

fn default_terms() -> usize {
    3
}

impl DmffdSpaceTimeSpec {
    /// The FFD at `time`.
    ///
    /// # Errors
    /// The first invalid field, or a constraint outside the box or outside (t0, tf).
    pub fn technique(&self) -> Result<Ffd, ParamError> {
        let lattice = lattice_box(self.origin, self.lengths, self.rotation_deg)?;
        let (template, unknowns) = dmffd_template(lattice, self.basis, self.degree, self.control_points)?;
        let constraints: Vec<(DVec3, f64, DVec3)> = self
            .constraints
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let field = format!("constraints[{i}]");
                Ok((finite3(&field, [c[0], c[1], c[2]])?, c[3], finite3(&field, [c[4], c[5], c[6]])?))
            })
            .collect::<Result<_, ParamError>>()?;
        let st = crate::blend::dmffd::DmffdSpaceTime::fit_with(
            &template,
            self.t0,
            self.tf,
            self.terms,
            &constraints,
            unknowns,
        )?;
        st.at(self.time)
    }
}

/// Direct-manipulation constraints as arrows, and the lattice's box.
pub(crate) fn constraint_handles(
    constraints: impl Iterator<Item = (DVec3, DVec3)>,
    origin: Option<[f64; 3]>,
    lengths: Option<[f64; 3]>,
    rotation_deg: Option<[f64; 3]>,
) -> Vec<Handle> {
    let mut h: Vec<Handle> = constraints
        .enumerate()
        .map(|(i, (p, d))| Handle::new(Role::Anchor, Shape::Arrow { from: p, to: p + d }, format!("constraints[{i}]")))
        .collect();
    if let Ok(b) = lattice_box(origin, lengths, rotation_deg) {
        let o = b.to_world(DVec3::ZERO);
        let edges = [DVec3::X, DVec3::Y, DVec3::Z].map(|e| b.to_world(e) - o);
        h.push(Handle::new(Role::Anchor, Shape::Box { origin: o, edges }, "lengths"));
    }
    h
}

impl KindSpec for DmffdSpaceTimeSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let c = self.constraints.iter().map(|c| (DVec3::new(c[0], c[1], c[2]), DVec3::new(c[4], c[5], c[6])));
        constraint_handles(c, self.origin, self.lengths, self.rotation_deg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::basis::Basis;
    use crate::lattice::ffd::LatticeBox;
    use crate::Deformation;

    fn template(basis: Basis, n: usize) -> Ffd {
        let lattice =
            LatticeBox::from_degrees(DVec3::splat(-1.0), DVec3::new(2.0, 2.0, 2.5), [0.0, 15.0, 30.0]).unwrap();
        Ffd::with_basis(lattice, basis, [n; 3]).unwrap()
    }

    #[test]
    fn feasible_constraints_are_met_exactly() {
        for basis in [Basis::Bernstein, Basis::BSpline { degree: 3 }] {
            let t = template(basis, 5);
            let c: Vec<(DVec3, DVec3)> = crate::testing::cloud(6, DVec3::new(0.0, 0.3, 0.2), 0.4)
                .into_iter()
                .enumerate()
                .map(|(i, p)| (p, DVec3::new(0.1, -0.05 * i as f64, 0.02)))
                .collect();
            let f = fit(&t, &c).unwrap();
            for (p, v) in &c {
                assert!((f.apply(*p) - (*p + *v)).length() < 1e-9, "{basis:?} {p:?}");
            }
        }
    }

    #[test]
    fn simple_polynomials_meet_feasible_constraints_with_their_own_minimum_norm() {
        let t = template(Basis::Bernstein, 4);
        let c: Vec<(DVec3, DVec3)> = crate::testing::cloud(7, DVec3::new(0.0, 0.3, 0.2), 0.5)
            .into_iter()
            .enumerate()
            .map(|(i, p)| (p, DVec3::new(0.05 * i as f64, 0.1, -0.03)))
            .collect();
        let f = fit_with(&t, &c, Unknowns::Monomials).unwrap();
        for (p, v) in &c {
            assert!((f.apply(*p) - (*p + *v)).length() < 1e-9, "{p:?}");
        }
        // One constraint: the minimum-norm coefficients are m(p) v / |m(p)|², m the monomial vector, so the
        // field at q is (m(q)·m(p)) v / |m(p)|² (in box units), written here with explicit powers.
        let monomials = |q: DVec3| -> Vec<f64> {
            let u = t.lattice().to_local(q);
            let mut out = Vec::new();
            for a in 0..4 {
                for b in 0..4 {
                    for c in 0..4 {
                        out.push(u.x.powi(a) * u.y.powi(b) * u.z.powi(c));
                    }
                }
            }
            out
        };
        let (p, v) = (DVec3::new(0.2, -0.1, 0.4), DVec3::new(0.0, 0.0, 0.2));
        let one = fit_with(&t, &[(p, v)], Unknowns::Monomials).unwrap();
        let mp = monomials(p);
        let norm2: f64 = mp.iter().map(|x| x * x).sum();
        let inside: Vec<DVec3> = crate::testing::cloud(400, DVec3::new(0.0, 0.0, 0.25), 0.9)
            .into_iter()
            .filter(|q| in_unit_cube(t.lattice().to_local(*q)))
            .collect();
        assert!(inside.len() > 100);
        for q in inside {
            let dot: f64 = monomials(q).iter().zip(&mp).map(|(a, b)| a * b).sum();
            let expect = q + t.lattice().vector_to_world(t.lattice().vector_to_local(v) * (dot / norm2));
            assert!((one.apply(q) - expect).length() < 1e-9, "{q:?}");
        }
        // A different norm from the Bernstein net's: the two fields differ away from p.
        let bernstein = fit(&t, &[(p, v)]).unwrap();
        let q = t.lattice().to_world(DVec3::new(0.9, 0.1, 0.9));
        assert!((bernstein.apply(q) - one.apply(q)).length() > 1e-4);
        assert_eq!(
            fit_with(&template(Basis::BSpline { degree: 2 }, 4), &c, Unknowns::Monomials).unwrap_err().field(),
            "basis"
        );
    }

    /// Two constraints at one point asking for different moves: the least
    /// squares answer is their mean, with the minimum-norm vectors (the
    /// pseudo-inverse's), and nothing is NaN.
    #[test]
    fn infeasible_constraints_are_met_in_least_squares_with_minimum_norm() {
        let t = template(Basis::Bernstein, 3);
        let p = DVec3::new(0.1, 0.2, 0.3);
        let (a, b) = (DVec3::new(0.2, 0.0, 0.0), DVec3::new(0.0, 0.2, 0.0));
        let f = fit(&t, &[(p, a), (p, b)]).unwrap();
        assert!((f.apply(p) - (p + 0.5 * (a + b))).length() < 1e-9);
        // Minimum norm: for one point the solution is B^T (B B^T)^{-1} v, i.e.
        // μ_c ∝ B_c(u): compare with that closed form.
        let u = t.lattice().to_local(p);
        let bases = t.bases();
        let (ex, ey, ez) = (bases[0].eval(u.x), bases[1].eval(u.y), bases[2].eval(u.z));
        let mut w = vec![0.0; 27];
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    w[t.index(i, j, k)] = ex.value[i] * ey.value[j] * ez.value[k];
                }
            }
        }
        let norm2: f64 = w.iter().map(|x| x * x).sum();
        let target = t.lattice().vector_to_local(0.5 * (a + b));
        for (c, m) in f.local_vectors().iter().enumerate() {
            assert!((*m - target * (w[c] / norm2)).length() < 1e-12);
        }
    }

    #[test]
    fn bspline_fits_touch_only_the_constraints_spans() {
        let t = template(Basis::BSpline { degree: 2 }, 10);
        let p = DVec3::new(-0.5, -0.5, -0.5);
        let f = fit(&t, &[(p, DVec3::new(0.0, 0.0, 0.1))]).unwrap();
        assert_eq!(f.local_vectors().iter().filter(|m| **m != DVec3::ZERO).count(), 27);
        assert_eq!(f.apply(DVec3::new(0.8, 0.8, 0.8)), DVec3::new(0.8, 0.8, 0.8));
    }

    /// Eq. 38: the time basis leaves the shapes at t₀ and t_f exactly as they
    /// are, and the constraints are met at their times.
    #[test]
    fn the_space_time_basis_keeps_the_first_and_last_shapes() {
        let t = template(Basis::BSpline { degree: 3 }, 5);
        let c = [
            (DVec3::new(0.1, 0.2, 0.3), 0.3, DVec3::new(0.0, 0.0, 0.2)),
            (DVec3::new(0.1, 0.2, 0.3), 0.7, DVec3::new(0.1, 0.0, 0.0)),
            (DVec3::new(-0.4, 0.0, 0.5), 0.5, DVec3::new(0.0, -0.1, 0.0)),
        ];
        for (t, unknowns) in
            [(t.clone(), Unknowns::ControlVectors), (template(Basis::Bernstein, 4), Unknowns::Monomials)]
        {
            let st = DmffdSpaceTime::fit_with(&t, 0.0, 1.0, 3, &c, unknowns).unwrap();
            for time in [0.0, 1.0] {
                let f = st.at(time).unwrap();
                for p in crate::testing::cloud(200, DVec3::ZERO, 0.9) {
                    assert_eq!(f.apply(p), p, "t = {time}, {unknowns:?}");
                }
            }
            for &(p, time, v) in &c {
                assert!((st.at(time).unwrap().apply(p) - (p + v)).length() < 1e-9, "t = {time}, {unknowns:?}");
            }
        }
        assert_eq!(
            DmffdSpaceTime::fit(&t, 0.0, 1.0, 3, &[(DVec3::ZERO, 1.0, DVec3::X)]).unwrap_err().field(),
            "constraints[0].time"
        );
        assert_eq!(DmffdSpaceTime::fit(&t, 1.0, 0.0, 3, &[]).unwrap_err().field(), "time");
        assert_eq!(DmffdSpaceTime::fit(&t, 0.0, 1.0, 0, &[]).unwrap_err().field(), "terms");
    }

    #[test]
    fn bad_constraints_are_refused() {
        let t = template(Basis::Bernstein, 3);
        let e = fit(&t, &[(DVec3::ZERO, DVec3::X * 0.1), (DVec3::splat(5.0), DVec3::ZERO)]).unwrap_err();
        assert_eq!(e.field(), "constraints[1]");
        assert!(fit(&t, &[(DVec3::ZERO, DVec3::new(f64::NAN, 0.0, 0.0))]).is_err());
        assert!(fit(&t, &[]).unwrap().local_vectors().iter().all(|m| *m == DVec3::ZERO));
    }
}
