//! Radial basis function interpolation of control points (the global relative
//! of scodef, survey §2.5.2; the RBF morphing of PyGeM and of CFD mesh
//! morphing).
//!
//! Control points X_i move to Y_i. The map is
//!
//! f(x) = Σ_i W_i φ(‖x − X_i‖) + c + Qᵀ x
//!
//! with the kernel weights W_i, the constant c and the linear part Q solved from
//! the (n + 4)-square system
//!
//! ```text
//! [ Φ   1  X ] [ W  ]   [ Y ]
//! [ 1ᵀ  0  0 ] [ c  ] = [ 0 ]
//! [ Xᵀ  0  0 ] [ Qᵀ ]   [ 0 ]
//! ```
//!
//! Φ_ab = φ(‖X_a − X_b‖), so f(X_i) = Y_i exactly and an affine motion of the
//! control points is reproduced exactly by the affine part. This is PyGeM's
//! `RBF` (positions in, positions out), solved by LU with partial pivoting as
//! numpy's `solve` is; unlike scodef, f is not the identity anywhere in
//! general, so it has no support.
//!
//! The six kernels are PyGeM's, with the same names, radius r and exponent k
//! (`extra_parameter`). The Jacobian is analytic: J = Σ_i W_i ∇φ_iᵀ + Qᵀ.
//!
//! Two solvers, by kernel and size ([`RbfSolver`]):
//! * **dense**: every kernel up to [`SPARSE_FROM`] control points, and every
//!   kernel but the compact one beyond, up to [`MAX_RBF_POINTS`]: A is
//!   assembled in parallel and factored by a blocked, parallel LU with
//!   partial pivoting (`math::lu`, the same bits on every target). It takes
//!   8 (n + 4)² bytes, 7.2 GB at the limit.
//! * **sparse**: Beckert and Wendland's compactly supported C² kernel
//!   (`beckert_wendland_c2_basis`) from [`SPARSE_FROM`] control points, up to
//!   [`MAX_SPARSE_RBF_POINTS`]. Φ then has an entry only for pairs nearer
//!   than r (found in an R-tree), and is positive definite (Wendland's
//!   functions are, in R³). The saddle-point system is reduced to Φ's:
//!   Z = Φ⁻¹ [Y | 1 X] by conjugate gradients (seven right-hand sides in one
//!   sweep of Φ), then the affine part a = (Pᵀ Φ⁻¹ P)⁻¹ Pᵀ Φ⁻¹ Y with
//!   P = [1 X], and W = Φ⁻¹ Y − Φ⁻¹ P a. The iteration stops at a relative
//!   residual of [`CG_TOLERANCE`]; evaluating a point sums only the control
//!   points within r of it. Not a sparse factorisation: an iteration keeps
//!   memory at Φ's nonzeros (a Cholesky factor of a 3-D neighbourhood
//!   graph fills in), and its sums run in a fixed order, so the bits are the
//!   same on every target and at any number of threads.

use crate::error::points;
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::outer;
use crate::math::real::{exp, ln, powf, powi};
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use rstar::{primitives::GeomWithData, RTree};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The most control points of a dense RBF: its system takes 8 (n + 4)²
/// bytes (7.2 GB here) and its solve is cubic in n.
pub const MAX_RBF_POINTS: usize = 30_000;

/// The most control points of a sparse (compactly supported) RBF.
pub const MAX_SPARSE_RBF_POINTS: usize = 4_000_000;

/// From how many control points the compact kernel's system is solved sparse.
pub const SPARSE_FROM: usize = 1000;

/// The most nonzeros of a sparse system (12 bytes each: 2.4 GB).
pub const MAX_SPARSE_ENTRIES: usize = 200_000_000;

/// The relative residual at which the sparse solve's iteration stops.
pub const CG_TOLERANCE: f64 = 1e-13;

/// How an RBF's system was solved (see the module).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RbfSolver {
    /// Blocked LU of the whole (n + 4)² system.
    Dense,
    /// Conjugate gradients on the sparse Φ of a compact kernel, in this many
    /// iterations.
    Sparse {
        /// The iterations the slowest right-hand side took.
        iterations: usize,
    },
}

/// A radial kernel φ(d), by PyGeM's names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RbfKernel {
    /// exp(−d²/r²).
    Gaussian,
    /// √(d² + r²).
    MultiQuadratic,
    /// 1 / √(d² + r²).
    InverseMultiQuadratic,
    /// (d/r)^k ln(d/r), 0 at d = 0.
    ThinPlate {
        /// The exponent k (PyGeM's default 2).
        k: f64,
    },
    /// max(1 − d/r, 0)⁴ (4d/r + 1), compactly supported and C².
    BeckertWendland,
    /// (d/r)^k for odd k, (d/r)^k ln(d/r) for even k (0 at d = 0).
    Polyharmonic {
        /// The exponent k, a positive integer (PyGeM's default 2).
        k: u32,
    },
}

impl RbfKernel {
    /// φ(d) and φ′(d) for the radius r.
    #[inline]
    #[must_use]
    pub fn eval(self, d: f64, r: f64) -> (f64, f64) {
        match self {
            Self::Gaussian => {
                let v = exp(-(d * d) / (r * r));
                (v, -2.0 * d / (r * r) * v)
            }
            Self::MultiQuadratic => {
                let v = (d * d + r * r).sqrt();
                (v, d / v)
            }
            Self::InverseMultiQuadratic => {
                let s = d * d + r * r;
                let v = 1.0 / s.sqrt();
                (v, -d * v / s)
            }
            Self::ThinPlate { k } => log_power(d / r, k, r),
            Self::BeckertWendland => {
                let a = d / r;
                if a >= 1.0 {
                    (0.0, 0.0)
                } else {
                    let m = 1.0 - a;
                    let m3 = m * m * m;
                    (m3 * m * (4.0 * a + 1.0), -20.0 * a * m3 / r)
                }
            }
            Self::Polyharmonic { k } => {
                let a = d / r;
                if k % 2 == 1 {
                    let p = powi(a, k as i32 - 1);
                    (p * a, f64::from(k) * p / r)
                } else {
                    log_power(a, f64::from(k), r)
                }
            }
        }
    }
}

/// a^k ln a and its derivative in d = a r, both 0 at a = 0.
fn log_power(a: f64, k: f64, r: f64) -> (f64, f64) {
    if a <= 0.0 {
        return (0.0, 0.0);
    }
    let p = powf(a, k - 1.0);
    let l = ln(a);
    (p * a * l, p * (k * l + 1.0) / r)
}

/// Control points and their images: at least one, as many images as points,
/// at most `max`, all finite (fields `original`, `deformed`, `original[i]`, …).
pub(crate) fn check_pairs(original: &[DVec3], deformed: &[DVec3], max: usize, why: &str) -> Result<(), ParamError> {
    let n = original.len();
    if n == 0 {
        return Err(ParamError::invalid("original", "needs at least one control point"));
    }
    if deformed.len() != n {
        return Err(ParamError::invalid(
            "deformed",
            format!("{} deformed points for {n} original ones: give one per control point", deformed.len()),
        ));
    }
    if n > max {
        return Err(ParamError::out_of_range("original", n as f64, format!("at most {max} control points: {why}")));
    }
    for (i, (x, y)) in original.iter().zip(deformed).enumerate() {
        crate::error::finite3(&format!("original[{i}]"), x.to_array())?;
        crate::error::finite3(&format!("deformed[{i}]"), y.to_array())?;
    }
    Ok(())
}

/// A validated RBF interpolation.
#[derive(Clone, Debug, PartialEq)]
pub struct Rbf {
    centers: Vec<DVec3>,
    weights: Vec<DVec3>,
    constant: DVec3,
    /// f's linear part: f = … + linear · x.
    linear: DMat3,
    kernel: RbfKernel,
    radius: f64,
    solver: RbfSolver,
    /// The control points by place, for the sparse solver's evaluation.
    tree: Tree,
    /// A⁻¹'s first n columns, (n + 4) × n column-major, made on the first
    /// sensitivity query.
    inverse: Lazy,
}

/// The control points' R-tree (indices into `centers`), built for a sparse
/// RBF only; equal whatever it holds (a function of the centres).
#[derive(Clone, Debug, Default)]
struct Tree(Option<std::sync::Arc<CenterTree>>);

/// An R-tree of the control points, each with its index.
type CenterTree = RTree<GeomWithData<[f64; 3], u32>>;

impl PartialEq for Tree {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Tree {
    fn new(centers: &[DVec3]) -> Self {
        let items = centers.iter().enumerate().map(|(i, c)| GeomWithData::new(c.to_array(), i as u32)).collect();
        Self(Some(std::sync::Arc::new(RTree::bulk_load(items))))
    }

    /// The control points nearer than `r` to `p`, by ascending index, into `out`.
    fn within(&self, p: DVec3, r: f64, out: &mut Vec<u32>) {
        out.clear();
        if let Some(t) = &self.0 {
            // A hair wider than r: the kernel itself is 0 from r on, and no
            // point inside is lost to the tree's rounding of the distance.
            let wide = r * (1.0 + 1e-9);
            out.extend(t.locate_within_distance(p.to_array(), wide * wide).map(|g| g.data));
        }
        out.sort_unstable();
    }
}

/// A value computed once when first asked for; equal whatever it holds (it is
/// a function of the rest of the struct).
#[derive(Clone, Debug, Default)]
struct Lazy(std::sync::OnceLock<Vec<f64>>);

impl PartialEq for Lazy {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Rbf {
    /// The RBF moving `original[i]` to `deformed[i]`.
    ///
    /// # Errors
    /// No control point, lists of different lengths, a value that is not finite
    /// (`original[i]`, `deformed[i]`), a radius ≤ 0, too many points, or a
    /// singular system (coincident points, or points all in one plane with a
    /// kernel that cannot fit them).
    pub fn new(original: &[DVec3], deformed: &[DVec3], kernel: RbfKernel, radius: f64) -> Result<Self, ParamError> {
        let sparse = kernel == RbfKernel::BeckertWendland && original.len() >= SPARSE_FROM;
        Self::solved(original, deformed, kernel, radius, sparse)
    }

    /// [`Rbf::new`] by the solver chosen (sparse for the compact kernel only).
    fn solved(
        original: &[DVec3],
        deformed: &[DVec3],
        kernel: RbfKernel,
        radius: f64,
        sparse: bool,
    ) -> Result<Self, ParamError> {
        if sparse {
            check_pairs(
                original,
                deformed,
                MAX_SPARSE_RBF_POINTS,
                "the sparse solve holds each control point's neighbours within the radius",
            )?;
        } else {
            let why = if kernel == RbfKernel::BeckertWendland {
                "a dense system takes 8 (n + 4)² bytes, 7.2 GB at 30 000"
            } else {
                "a dense system takes 8 (n + 4)² bytes, 7.2 GB at 30 000; for more, the compactly supported \
                 kernel beckert_wendland_c2_basis solves a sparse one"
            };
            check_pairs(original, deformed, MAX_RBF_POINTS, why)?;
        }
        crate::error::positive("radius", radius)?;
        let n = original.len();
        let singular = || {
            ParamError::invalid(
                "original",
                "the interpolation system is singular: control points coincide, or too few of them span space for the affine part",
            )
        };
        let (w, solver, tree) = if sparse {
            let tree = Tree::new(original);
            let (w, iterations) = sparse_solve(original, deformed, radius, MAX_SPARSE_ENTRIES)?;
            (w, RbfSolver::Sparse { iterations }, tree)
        } else {
            let lu = crate::math::lu::Lu::new(system(original, kernel, radius), n + 4).map_err(|_| singular())?;
            let mut b = vec![0.0; (n + 4) * 3];
            for (i, y) in deformed.iter().enumerate() {
                b[3 * i..3 * i + 3].copy_from_slice(&y.to_array());
            }
            lu.solve(&mut b, 3);
            let w: Vec<DVec3> = b.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect();
            (w, RbfSolver::Dense, Tree::default())
        };
        if w.iter().any(|v| !v.is_finite()) {
            return Err(singular());
        }
        // Row n + 1 + d holds ∂f/∂x_d: column d of the linear part.
        let linear = DMat3::from_cols(w[n + 1], w[n + 2], w[n + 3]);
        Ok(Self {
            centers: original.to_vec(),
            weights: w[..n].to_vec(),
            constant: w[n],
            linear,
            kernel,
            radius,
            solver,
            tree,
            inverse: Lazy::default(),
        })
    }

    /// How the system was solved.
    #[must_use]
    pub fn solver(&self) -> RbfSolver {
        self.solver
    }

    /// f of a chunk with the sparse solver's weights: each point's sum over
    /// the control points within r, in the order of their indices, with the
    /// batch kernel's operations (so each point gets the bits the batch
    /// kernel's sum over every control point gives, whose other terms are 0).
    fn sparse_chunk(&self, points: &mut [DVec3]) {
        use rayon::prelude::*;
        let (c, l, r) = (self.constant, self.linear, self.radius);
        let one = |near: &mut Vec<u32>, q: &mut DVec3| {
            let p = *q;
            let mut acc = [0.0; 3];
            for (a, v) in acc.iter_mut().enumerate() {
                *v = c[a] + ((l.x_axis[a] * p.x + l.y_axis[a] * p.y) + l.z_axis[a] * p.z);
            }
            self.tree.within(p, r, near);
            for &i in near.iter() {
                let (x, w) = (self.centers[i as usize], self.weights[i as usize]);
                let (dx, dy, dz) = (p.x - x.x, p.y - x.y, p.z - x.z);
                let f = wendland((dx * dx + dy * dy) + dz * dz, r);
                acc[0] += w.x * f;
                acc[1] += w.y * f;
                acc[2] += w.z * f;
            }
            *q = DVec3::from_array(acc);
        };
        if points.len() >= 4096 {
            points.par_chunks_mut(1024).for_each_init(Vec::new, |near, chunk| {
                for q in chunk {
                    one(near, q);
                }
            });
        } else {
            let mut near = Vec::new();
            for q in points {
                one(&mut near, q);
            }
        }
    }

    /// A⁻¹[:, ..n], solved once (the system was solvable when built, so the
    /// LU solves again; a failure leaves it empty and the weights zero).
    fn inverse_columns(&self) -> &[f64] {
        self.inverse.0.get_or_init(|| {
            let n = self.centers.len();
            let Ok(lu) = crate::math::lu::Lu::new(system(&self.centers, self.kernel, self.radius), n + 4) else {
                return Vec::new();
            };
            let mut rhs = vec![0.0; (n + 4) * n];
            for i in 0..n {
                rhs[i * n + i] = 1.0;
            }
            lu.solve(&mut rhs, n);
            // Row-major (n + 4) × n to column-major.
            let mut out = vec![0.0; (n + 4) * n];
            for (i, row) in rhs.chunks_exact(n).enumerate() {
                for (j, v) in row.iter().enumerate() {
                    out[j * (n + 4) + i] = *v;
                }
            }
            out
        })
    }

    /// The kernel weights W_i, one per control point.
    #[must_use]
    pub fn weights(&self) -> &[DVec3] {
        &self.weights
    }

    /// The affine part: the constant c and the matrix whose column d is ∂f/∂x_d.
    #[must_use]
    pub fn affine(&self) -> (DVec3, DMat3) {
        (self.constant, self.linear)
    }
}

/// The interpolation matrix A (see the module) of `centers`, row-major,
/// (n + 4)², assembled in parallel over rows.
fn system(centers: &[DVec3], kernel: RbfKernel, radius: f64) -> Vec<f64> {
    use rayon::prelude::*;
    let n = centers.len();
    let m = n + 4;
    let mut a = vec![0.0; m * m];
    a.par_chunks_mut(m).enumerate().for_each(|(i, row)| {
        if i < n {
            let xi = centers[i];
            for (v, xj) in row.iter_mut().zip(centers) {
                *v = kernel.eval(xi.distance(*xj), radius).0;
            }
            row[n] = 1.0;
            row[n + 1..].copy_from_slice(&xi.to_array());
        } else {
            for (v, x) in row.iter_mut().zip(centers) {
                *v = if i == n { 1.0 } else { x[i - n - 1] };
            }
        }
    });
    a
}

/// φ of Beckert and Wendland's kernel from the squared distance: the batch
/// kernel's and the sparse evaluation's, so that they agree bit for bit.
#[inline(always)]
fn wendland(d2: f64, r: f64) -> f64 {
    let a = d2.sqrt() / r;
    let m = (1.0 - a).max(0.0);
    m * m * m * m * (4.0 * a + 1.0)
}

/// Φ of the compact kernel as a sparse symmetric matrix: per row, the
/// columns nearer than r by ascending index, and their values.
struct SparsePhi {
    starts: Vec<usize>,
    columns: Vec<u32>,
    values: Vec<f64>,
}

impl SparsePhi {
    /// Φ of `centers`; `names` gives each centre's index in the user's list,
    /// for messages.
    fn new(centers: &[DVec3], r: f64, tree: &Tree, max_entries: usize, names: &[u32]) -> Result<Self, ParamError> {
        use rayon::prelude::*;
        let rows: Vec<(Vec<u32>, Vec<f64>)> = centers
            .par_iter()
            .map_init(Vec::new, |near, x| {
                tree.within(*x, r, near);
                let values = near.iter().map(|&j| wendland(x.distance_squared(centers[j as usize]), r)).collect();
                (near.clone(), values)
            })
            .collect();
        for (i, (near, _)) in rows.iter().enumerate() {
            if let Some(&j) = near.iter().find(|&&j| j as usize != i && centers[j as usize] == centers[i]) {
                let (a, b) = (names[i] as usize, names[j as usize] as usize);
                return Err(ParamError::invalid(
                    &format!("original[{}]", a.max(b)),
                    format!("control points {} and {} coincide: the system is singular", a.min(b), a.max(b)),
                ));
            }
        }
        let total: usize = rows.iter().map(|r| r.0.len()).sum();
        if total > max_entries {
            return Err(ParamError::out_of_range(
                "radius",
                r,
                format!(
                    "a radius that gives at most {max_entries} pairs of control points nearer than it \
                     (this one gives {total}, {:.0} a point): the sparse system holds each",
                    total as f64 / centers.len() as f64
                ),
            ));
        }
        let mut starts = Vec::with_capacity(centers.len() + 1);
        let (mut columns, mut values) = (Vec::with_capacity(total), Vec::with_capacity(total));
        starts.push(0);
        for (c, v) in rows {
            columns.extend(c);
            values.extend(v);
            starts.push(columns.len());
        }
        Ok(Self { starts, columns, values })
    }

    /// out = Φ x for `K` interleaved vectors (x and out n × K row-major), in
    /// parallel over rows, each row's sum in the order of its columns.
    fn mul<const K: usize>(&self, x: &[[f64; K]], out: &mut [[f64; K]]) {
        use rayon::prelude::*;
        out.par_chunks_mut(1024).enumerate().for_each(|(b, rows)| {
            for (k, o) in rows.iter_mut().enumerate() {
                let i = b * 1024 + k;
                let mut acc = [0.0; K];
                for e in self.starts[i]..self.starts[i + 1] {
                    let (v, xj) = (self.values[e], &x[self.columns[e] as usize]);
                    for c in 0..K {
                        acc[c] += v * xj[c];
                    }
                }
                *o = acc;
            }
        });
    }
}

/// Σ a_i b_i for each of `K` interleaved pairs, in a fixed order (blocks of
/// 4 096 rows summed in parallel, then the blocks in order): the same bits at
/// any number of threads.
fn dots<const K: usize>(a: &[[f64; K]], b: &[[f64; K]]) -> [f64; K] {
    use rayon::prelude::*;
    let parts: Vec<[f64; K]> = a
        .par_chunks(4096)
        .zip(b.par_chunks(4096))
        .map(|(x, y)| {
            let mut s = [0.0; K];
            for (u, v) in x.iter().zip(y) {
                for c in 0..K {
                    s[c] += u[c] * v[c];
                }
            }
            s
        })
        .collect();
    let mut s = [0.0; K];
    for p in parts {
        for c in 0..K {
            s[c] += p[c];
        }
    }
    s
}

/// A block-Jacobi preconditioner: the control points grouped by the cell of
/// side r that holds them, and each group's block of Φ factored. Nearly
/// coincident control points, whose pairs of rows make Φ nearly singular
/// (random points have many), mostly share a cell, so the blocks take out
/// the slow modes that plain conjugate gradients would take thousands of
/// iterations over (on 10⁵ random points in the unit cube with r = 0.05,
/// 1 217 iterations without it, 321 with it).
/// The control points' indices sorted by the cell of side r that holds
/// them (then by index): neighbours near in memory, and the groups of
/// [`BlockJacobi`] contiguous.
fn cell_order(centers: &[DVec3], r: f64) -> Vec<u32> {
    let mut order: Vec<u32> = (0..centers.len() as u32).collect();
    order.sort_by_key(|&i| (cell_key(centers[i as usize], r), i));
    order
}

/// The cell of side r that holds `p`.
fn cell_key(p: DVec3, r: f64) -> [i64; 3] {
    (p / r).floor().to_array().map(|v| v as i64)
}

struct BlockJacobi {
    /// The control points grouped: group g is `order[starts[g]..starts[g + 1]]`.
    order: Vec<u32>,
    starts: Vec<usize>,
    /// Each group's block inverse, row-major, one after another.
    inverses: Vec<f64>,
}

impl BlockJacobi {
    fn new(centers: &[DVec3], r: f64) -> Self {
        use rayon::prelude::*;
        let order = cell_order(centers, r);
        let mut starts = vec![0];
        for k in 1..order.len() {
            if cell_key(centers[order[k] as usize], r) != cell_key(centers[order[k - 1] as usize], r) {
                starts.push(k);
            }
        }
        starts.push(order.len());
        let inverses: Vec<Vec<f64>> = starts
            .par_windows(2)
            .map(|w| {
                let g = &order[w[0]..w[1]];
                let m = g.len();
                let mut a = vec![0.0; m * m];
                for (u, &i) in g.iter().enumerate() {
                    for (v, &j) in g.iter().enumerate() {
                        a[u * m + v] = wendland(centers[i as usize].distance_squared(centers[j as usize]), r);
                    }
                }
                // Φ's principal blocks are positive definite; one the LU
                // finds singular (coincident points, refused before) is
                // left as the identity.
                let mut inv = vec![0.0; m * m];
                for u in 0..m {
                    inv[u * m + u] = 1.0;
                }
                if let Ok(lu) = crate::math::lu::Lu::new(a, m) {
                    lu.solve(&mut inv, m);
                }
                inv
            })
            .collect();
        Self { order, starts, inverses: inverses.concat() }
    }

    /// z = M⁻¹ r: each group's block inverse times its entries of r, in
    /// parallel over groups, each sum in a fixed order.
    fn apply<const K: usize>(&self, r: &[[f64; K]], z: &mut [[f64; K]]) {
        use rayon::prelude::*;
        let mut grouped = vec![[0.0; K]; self.order.len()];
        let mut parts = Vec::with_capacity(self.starts.len());
        let (mut rest, mut at) = (grouped.as_mut_slice(), 0usize);
        for w in self.starts.windows(2) {
            let m = w[1] - w[0];
            let (head, tail) = rest.split_at_mut(m);
            parts.push((w[0], head, at));
            at += m * m;
            rest = tail;
        }
        parts.into_par_iter().for_each(|(start, out, at)| {
            let m = out.len();
            let g = &self.order[start..start + m];
            let inv = &self.inverses[at..at + m * m];
            for (u, o) in out.iter_mut().enumerate() {
                let mut acc = [0.0; K];
                for (&a, &j) in inv[u * m..(u + 1) * m].iter().zip(g) {
                    let rj = &r[j as usize];
                    for c in 0..K {
                        acc[c] += a * rj[c];
                    }
                }
                *o = acc;
            }
        });
        for (&i, v) in self.order.iter().zip(grouped) {
            z[i as usize] = v;
        }
    }
}

/// Solves Φ Z = B by conjugate gradients preconditioned by [`BlockJacobi`],
/// the `K` right-hand sides in one sweep of Φ; each stops at
/// [`CG_TOLERANCE`] of its ‖b‖. Returns Z and the iterations of the slowest.
fn conjugate_gradients<const K: usize>(
    phi: &SparsePhi,
    m: &BlockJacobi,
    b: &[[f64; K]],
    r: f64,
) -> Result<(Vec<[f64; K]>, usize), ParamError> {
    let n = b.len();
    let limit = 20 * n.max(50);
    let mut x = vec![[0.0; K]; n];
    let mut res = b.to_vec();
    let mut z = vec![[0.0; K]; n];
    m.apply(&res, &mut z);
    let mut p = z.clone();
    let mut q = vec![[0.0; K]; n];
    let norm_b = dots(b, b);
    let mut rz = dots(&res, &z);
    let mut done = norm_b.map(|v| v == 0.0);
    let goal = norm_b.map(|v| v * CG_TOLERANCE * CG_TOLERANCE);
    let mut rr = norm_b;
    for it in 0..limit {
        if done.iter().all(|&d| d) {
            return Ok((x, it));
        }
        phi.mul(p.as_slice(), &mut q);
        let pq = dots(&p, &q);
        let mut alpha = [0.0; K];
        for c in 0..K {
            if !done[c] {
                if pq[c] <= 0.0 || !pq[c].is_finite() {
                    return Err(ParamError::invalid(
                        "original",
                        "the compact kernel's system is singular: control points coincide",
                    ));
                }
                alpha[c] = rz[c] / pq[c];
            }
        }
        for ((xi, ri), (pi, qi)) in x.iter_mut().zip(res.iter_mut()).zip(p.iter().zip(&q)) {
            for c in 0..K {
                xi[c] += alpha[c] * pi[c];
                ri[c] -= alpha[c] * qi[c];
            }
        }
        rr = dots(&res, &res);
        m.apply(&res, &mut z);
        let next = dots(&res, &z);
        let mut beta = [0.0; K];
        for c in 0..K {
            if !done[c] {
                beta[c] = next[c] / rz[c];
                done[c] = rr[c] <= goal[c];
            }
        }
        rz = next;
        for (pi, zi) in p.iter_mut().zip(&z) {
            for c in 0..K {
                pi[c] = zi[c] + beta[c] * pi[c];
            }
        }
    }
    let worst = (0..K).map(|c| (rr[c] / norm_b[c].max(f64::MIN_POSITIVE)).sqrt()).fold(0.0, f64::max);
    Err(ParamError::out_of_range(
        "radius",
        r,
        format!(
            "a radius small enough for the control points' spacing: the sparse system did not converge in \
             {limit} iterations (relative residual {worst:.1e})"
        ),
    ))
}

/// The sparse solve of the module: W, c and the linear part's rows (as the
/// dense solve's (n + 4) rows), and the iterations taken.
fn sparse_solve(
    original: &[DVec3],
    deformed: &[DVec3],
    r: f64,
    max_entries: usize,
) -> Result<(Vec<DVec3>, usize), ParamError> {
    let n = original.len();
    // Solved in the cells' order (see [`cell_order`]), for the caches.
    let order = cell_order(original, r);
    let xs: Vec<DVec3> = order.iter().map(|&i| original[i as usize]).collect();
    let phi = SparsePhi::new(&xs, r, &Tree::new(&xs), max_entries, &order)?;
    // B = [Y | 1 X], seven right-hand sides.
    let b: Vec<[f64; 7]> = order
        .iter()
        .map(|&i| {
            let (x, y) = (original[i as usize], deformed[i as usize]);
            [y.x, y.y, y.z, 1.0, x.x, x.y, x.z]
        })
        .collect();
    let (z, iterations) = conjugate_gradients(&phi, &BlockJacobi::new(&xs, r), &b, r)?;
    // S = Pᵀ Φ⁻¹ P (4 × 4) and T = Pᵀ Φ⁻¹ Y (4 × 3), in row order.
    let (mut s, mut t) = ([0.0; 16], [0.0; 12]);
    for (bi, zi) in b.iter().zip(&z) {
        let pi = [bi[3], bi[4], bi[5], bi[6]];
        for a in 0..4 {
            for c in 0..4 {
                s[4 * a + c] += pi[a] * zi[3 + c];
            }
            for c in 0..3 {
                t[3 * a + c] += pi[a] * zi[c];
            }
        }
    }
    let singular =
        || ParamError::invalid("original", "the control points all lie in one plane: the affine part cannot be fitted");
    let lu = crate::math::lu::Lu::new(s.to_vec(), 4).map_err(|_| singular())?;
    lu.solve(&mut t, 3);
    let mut w = vec![DVec3::ZERO; n];
    for (zi, &i) in z.iter().zip(&order) {
        let mut v = [zi[0], zi[1], zi[2]];
        for c in 0..3 {
            for a in 0..4 {
                v[c] -= zi[3 + a] * t[3 * a + c];
            }
        }
        w[i as usize] = DVec3::from_array(v);
    }
    w.extend(t.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])));
    Ok((w, iterations))
}

/// Points per block of the batch kernel under AVX-512: one vector, so that a
/// block's coordinates and sums stay in its 32 registers over all the control
/// points (13.0 → 10.6 ms for 50 gaussian centres on 10⁵ points, one thread).
/// With 16 registers (AVX2, the baseline) they would spill: blocks of
/// [`BLOCK`] there. Every loop over a block has a constant length (a short
/// last block is padded, its padding never written back), and the block size
/// changes no bit: each point's sums run in the same order.
const BLOCK_AVX512: usize = 8;

/// The Gaussian's blocks under AVX-512: two vectors. Its fused loop over one
/// vector is unrolled into scalar code by the compiler, and two give its
/// long dependency chain (the exponential's) a second chain to overlap.
const BLOCK_AVX512_GAUSSIAN: usize = 16;

/// Points per block of the batch kernel without AVX-512.
const BLOCK: usize = 64;

/// Linear in the deformed control points Y_j: f(x) = Σ_j g_j(x) Y_j with
/// g(x) = (A⁻¹[:, ..n])ᵀ b(x), b(x) = (φ(‖x − X_i‖)_i, 1, x), A the
/// interpolation matrix. The first query solves A for n right-hand sides
/// (cubic in n); each point then costs (n + 4)·n products.
impl crate::Linear for Rbf {
    fn parameter_count(&self) -> usize {
        self.centers.len()
    }

    fn weights(&self, x: DVec3, out: &mut Vec<(u32, f64)>) {
        let n = self.centers.len();
        let c = self.inverse_columns();
        if c.len() != (n + 4) * n {
            return;
        }
        let mut b: Vec<f64> = self.centers.iter().map(|xi| self.kernel.eval(x.distance(*xi), self.radius).0).collect();
        b.extend([1.0, x.x, x.y, x.z]);
        for j in 0..n {
            let column = &c[j * (n + 4)..(j + 1) * (n + 4)];
            out.push((j as u32, column.iter().zip(&b).map(|(a, v)| a * v).sum()));
        }
    }
}

impl Deformation for Rbf {
    /// Linear in its deformed control points; the sensitivity matrix is
    /// offered for the dense solver only (a sparse RBF's A⁻¹ is dense: n²
    /// numbers for 10⁵ control points would not fit; `Recipe::tangent`
    /// serves it).
    fn as_linear(&self) -> Option<&dyn crate::Linear> {
        (self.solver == RbfSolver::Dense).then_some(self as &dyn crate::Linear)
    }

    /// By the batch kernel, so that one point and a batch agree bit for bit.
    fn apply(&self, p: DVec3) -> DVec3 {
        let mut one = [p];
        self.apply_chunk(&mut one);
        one[0]
    }

    /// A block of points against each control point in turn: squared
    /// distances, the kernel on the block, the weighted sum; compiled for the
    /// CPU's widest vectors (the same bits at every width).
    fn apply_chunk(&self, points: &mut [DVec3]) {
        if self.tree.0.is_some() {
            self.sparse_chunk(points);
            return;
        }
        if crate::math::simd::avx512() {
            if self.kernel == RbfKernel::Gaussian {
                crate::math::simd::dispatch(RbfGaussian16 { rbf: self, points });
            } else {
                crate::math::simd::dispatch(RbfChunk8 { rbf: self, points });
            }
        } else {
            crate::math::simd::dispatch(RbfChunk { rbf: self, points });
        }
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let mut j = self.linear;
        if self.tree.0.is_some() {
            let mut near = Vec::new();
            self.tree.within(p, self.radius, &mut near);
            for &i in &near {
                let u = p - self.centers[i as usize];
                let d = u.length();
                if d > 0.0 {
                    j += outer(self.weights[i as usize], u * (self.kernel.eval(d, self.radius).1 / d));
                }
            }
            return j;
        }
        for (x, w) in self.centers.iter().zip(&self.weights) {
            let u = p - *x;
            let d = u.length();
            if d > 0.0 {
                j += outer(*w, u * (self.kernel.eval(d, self.radius).1 / d));
            }
        }
        j
    }
}

crate::math::simd::kernel!(
    /// [`rbf_chunk`], compiled for the CPU.
    RbfChunk<'a> { rbf: &'a Rbf, points: &'a mut [DVec3] } => rbf_chunk::<BLOCK>(rbf, points)
);

crate::math::simd::kernel!(
    /// [`rbf_chunk`] in blocks of [`BLOCK_AVX512`], compiled for the CPU.
    RbfChunk8<'a> { rbf: &'a Rbf, points: &'a mut [DVec3] } => rbf_chunk::<BLOCK_AVX512>(rbf, points)
);

crate::math::simd::kernel!(
    /// [`rbf_chunk`] in blocks of [`BLOCK_AVX512_GAUSSIAN`], compiled for the CPU.
    RbfGaussian16<'a> { rbf: &'a Rbf, points: &'a mut [DVec3] } => rbf_chunk::<BLOCK_AVX512_GAUSSIAN>(rbf, points)
);

/// f of a chunk of points, a block at a time in structure-of-arrays form (one
/// array per coordinate), each control point's term in one vector loop. The
/// kernel is chosen once per chunk, so that the loop over the control points
/// has no branch and a block's sums stay in registers across it.
#[inline(always)]
fn rbf_chunk<const B: usize>(rbf: &Rbf, points: &mut [DVec3]) {
    use crate::math::explog::{exp_lane, exp_lane_nonpositive_fused, ln_lane};
    let r = rbf.radius;
    let (r2, inv_r2) = (r * r, 1.0 / (r * r));
    match rbf.kernel {
        RbfKernel::Gaussian => rbf_blocks::<B, true>(rbf, points, |d2| exp_lane_nonpositive_fused(-d2 * inv_r2)),
        RbfKernel::MultiQuadratic => rbf_blocks::<B, false>(rbf, points, |d2| (d2 + r2).sqrt()),
        RbfKernel::InverseMultiQuadratic => rbf_blocks::<B, false>(rbf, points, |d2| 1.0 / (d2 + r2).sqrt()),
        RbfKernel::BeckertWendland => rbf_blocks::<B, false>(rbf, points, |d2| wendland(d2, r)),
        RbfKernel::Polyharmonic { k } if k % 2 == 1 => {
            rbf_blocks::<B, false>(rbf, points, |d2| powi(d2.sqrt() / r, k as i32));
        }
        RbfKernel::ThinPlate { .. } | RbfKernel::Polyharmonic { .. } => {
            // a^k ln a = (a²)^(k/2) · ½ ln a², 0 at a = 0.
            let half_k = match rbf.kernel {
                RbfKernel::ThinPlate { k } => 0.5 * k,
                RbfKernel::Polyharmonic { k } => 0.5 * f64::from(k),
                _ => 1.0,
            };
            if half_k == 1.0 {
                rbf_blocks::<B, false>(rbf, points, |d2| {
                    let a2 = d2 * inv_r2;
                    let ln_a2 = ln_lane(a2);
                    if a2 > 0.0 {
                        a2 * 0.5 * ln_a2
                    } else {
                        0.0
                    }
                });
            } else {
                rbf_blocks::<B, false>(rbf, points, |d2| {
                    let a2 = d2 * inv_r2;
                    let ln_a2 = ln_lane(a2);
                    let power = exp_lane(half_k * ln_a2);
                    if a2 > 0.0 {
                        power * 0.5 * ln_a2
                    } else {
                        0.0
                    }
                });
            }
        }
    }
}

/// [`rbf_chunk`] for one kernel φ, given as a function of the squared
/// distance: per block, the affine part, then w φ(‖p_k − x‖) added for each
/// control point in turn (one loop of the distance, the kernel and the sum,
/// which the compiler vectorises). `FUSED`: the squared distance and the
/// sums by fused multiply-adds (the Gaussian's path, whose exponential is
/// fused too: about half the operations where the CPU has FMA, the same bits
/// everywhere).
#[inline(always)]
fn rbf_blocks<const B: usize, const FUSED: bool>(rbf: &Rbf, points: &mut [DVec3], phi: impl Fn(f64) -> f64) {
    let (c, l) = (rbf.constant, rbf.linear);
    for block in points.chunks_mut(B) {
        // The lanes computed: a whole vector block (constant, so that its values stay in registers), or
        // just the block's points in a large block (a lone point is not computed 64 times).
        let m = if B <= BLOCK_AVX512_GAUSSIAN { B } else { block.len().min(B) };
        let mut p = [[0.0; B]; 3];
        for (k, q) in block.iter().enumerate() {
            p[0][k] = q.x;
            p[1][k] = q.y;
            p[2][k] = q.z;
        }
        // The affine part, c + L p, with glam's order of operations.
        let mut acc = [[0.0; B]; 3];
        for (a, axis) in acc.iter_mut().enumerate() {
            let (cx, cy, cz) = (l.x_axis[a], l.y_axis[a], l.z_axis[a]);
            for k in 0..m {
                axis[k] = c[a] + ((cx * p[0][k] + cy * p[1][k]) + cz * p[2][k]);
            }
        }
        for (x, w) in rbf.centers.iter().zip(&rbf.weights) {
            for k in 0..m {
                let (dx, dy, dz) = (p[0][k] - x.x, p[1][k] - x.y, p[2][k] - x.z);
                if FUSED {
                    let f = phi(dz.mul_add(dz, dy.mul_add(dy, dx * dx)));
                    acc[0][k] = w.x.mul_add(f, acc[0][k]);
                    acc[1][k] = w.y.mul_add(f, acc[1][k]);
                    acc[2][k] = w.z.mul_add(f, acc[2][k]);
                } else {
                    let f = phi((dx * dx + dy * dy) + dz * dz);
                    acc[0][k] += w.x * f;
                    acc[1][k] += w.y * f;
                    acc[2][k] += w.z * f;
                }
            }
        }
        for (k, q) in block.iter_mut().enumerate() {
            *q = DVec3::new(acc[0][k], acc[1][k], acc[2][k]);
        }
    }
}

/// An RBF kernel by PyGeM's name (`func`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum KernelName {
    /// exp(−d²/r²).
    #[default]
    GaussianSpline,
    /// √(d² + r²).
    MultiQuadraticBiharmonicSpline,
    /// 1 / √(d² + r²).
    InvMultiQuadraticBiharmonicSpline,
    /// (d/r)^k ln(d/r), k = `extra_parameter` (default 2).
    ThinPlateSpline,
    /// max(1 − d/r, 0)⁴ (4d/r + 1).
    BeckertWendlandC2Basis,
    /// (d/r)^k for odd k, (d/r)^k ln(d/r) for even k; k = `extra_parameter` (default 2).
    PolyharmonicSpline,
}

impl KernelName {
    /// The kernel, with the exponent k where it takes one.
    ///
    /// # Errors
    /// An exponent out of range (`extra_parameter`).
    pub fn with_exponent(self, k: Option<f64>) -> Result<RbfKernel, ParamError> {
        let field = "extra_parameter";
        Ok(match self {
            Self::GaussianSpline => RbfKernel::Gaussian,
            Self::MultiQuadraticBiharmonicSpline => RbfKernel::MultiQuadratic,
            Self::InvMultiQuadraticBiharmonicSpline => RbfKernel::InverseMultiQuadratic,
            Self::BeckertWendlandC2Basis => RbfKernel::BeckertWendland,
            Self::ThinPlateSpline => {
                let k = k.unwrap_or(2.0);
                if !(k.is_finite() && (1.0..=64.0).contains(&k)) {
                    return Err(ParamError::out_of_range(field, k, "an exponent from 1 to 64"));
                }
                RbfKernel::ThinPlate { k }
            }
            Self::PolyharmonicSpline => {
                let k = k.unwrap_or(2.0);
                if !((1.0..=64.0).contains(&k) && k.fract() == 0.0) {
                    return Err(ParamError::out_of_range(field, k, "an integer exponent from 1 to 64"));
                }
                RbfKernel::Polyharmonic { k: k as u32 }
            }
        })
    }
}

/// The moved control points of an RBF or IDW: their images (`deformed`) or
/// their displacements, exactly one of the two.
pub(crate) fn moved_points(
    original: &[DVec3],
    deformed: Option<&[[f64; 3]]>,
    displacements: Option<&[[f64; 3]]>,
) -> Result<Vec<DVec3>, ParamError> {
    match (deformed, displacements) {
        (Some(d), None) => points("deformed", d),
        (None, Some(v)) => {
            if v.len() != original.len() {
                return Err(ParamError::invalid(
                    "displacements",
                    format!(
                        "{} displacements for {} original points: give one per control point",
                        v.len(),
                        original.len()
                    ),
                ));
            }
            Ok(points("displacements", v)?.iter().zip(original).map(|(v, x)| *x + *v).collect())
        }
        (Some(_), Some(_)) => Err(ParamError::invalid("deformed", "give `deformed` or `displacements`, not both")),
        (None, None) => {
            Err(ParamError::invalid("deformed", "give the control points' images `deformed` or their `displacements`"))
        }
    }
}

fn default_rbf_radius() -> f64 {
    0.5
}

/// Parameters of `kind = "rbf"`: radial basis function interpolation with an
/// affine part, PyGeM's `RBF` (positions in, positions out).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RbfSpec {
    /// The control points X_i before the deformation.
    pub original: Vec<[f64; 3]>,
    /// Where they go, Y_i (absolute positions, as PyGeM's `deformed_control_points`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformed: Option<Vec<[f64; 3]>>,
    /// Or their displacements Y_i − X_i.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacements: Option<Vec<[f64; 3]>>,
    /// The kernel φ (default "gaussian_spline").
    #[serde(default)]
    pub kernel: KernelName,
    /// The kernel's radius r (length, > 0; default 0.5).
    #[serde(default = "default_rbf_radius")]
    pub radius: f64,
    /// The exponent k of the thin plate and polyharmonic kernels (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra_parameter: Option<f64>,
}

impl RbfSpec {
    /// The validated RBF.
    ///
    /// # Errors
    /// The first invalid field, or a singular system.
    pub fn technique(&self) -> Result<Rbf, ParamError> {
        let x = points("original", &self.original)?;
        let y = moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref())?;
        Rbf::new(&x, &y, self.kernel.with_exponent(self.extra_parameter)?, self.radius)
    }
}

/// Handles of point-to-point interpolations: the control points and their arrows.
pub(crate) fn control_point_handles(original: &[[f64; 3]], moved: Result<Vec<DVec3>, ParamError>) -> Vec<Handle> {
    let x: Vec<DVec3> = original.iter().map(|p| DVec3::from_array(*p)).collect();
    let mut h: Vec<Handle> = x
        .iter()
        .enumerate()
        .map(|(i, p)| Handle::new(Role::Reference, Shape::Point(*p), format!("original[{i}]")))
        .collect();
    if let Ok(y) = moved {
        h.extend(x.iter().zip(&y).enumerate().filter(|(_, (a, b))| a != b).map(|(i, (a, b))| {
            Handle::new(Role::Deformed, Shape::Arrow { from: *a, to: *b }, format!("deformed[{i}]"))
        }));
    }
    h
}

impl KindSpec for RbfSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let x: Vec<DVec3> = self.original.iter().map(|p| DVec3::from_array(*p)).collect();
        control_point_handles(&self.original, moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::check_jacobian;

    fn cloud() -> (Vec<DVec3>, Vec<DVec3>) {
        let x: Vec<DVec3> = (0..12)
            .map(|i| {
                let t = f64::from(i);
                DVec3::new((t * 1.3).sin(), (t * 0.7).cos(), (t * 2.1).sin() * 0.8)
            })
            .collect();
        let y = x.iter().map(|p| *p + DVec3::new(0.1 * p.y, -0.05, 0.2 * p.x * p.z)).collect();
        (x, y)
    }

    fn kernels() -> Vec<RbfKernel> {
        use RbfKernel::*;
        vec![
            Gaussian,
            MultiQuadratic,
            InverseMultiQuadratic,
            ThinPlate { k: 2.0 },
            ThinPlate { k: 3.5 },
            BeckertWendland,
            Polyharmonic { k: 2 },
            Polyharmonic { k: 3 },
        ]
    }

    #[test]
    fn interpolates_the_control_points_with_every_kernel() {
        let (x, y) = cloud();
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.9).unwrap();
            for (a, b) in x.iter().zip(&y) {
                assert!((f.apply(*a) - *b).length() < 1e-9, "{k:?}");
            }
        }
    }

    #[test]
    fn the_wide_kernel_gives_the_baselines_bits() {
        let (x, y) = cloud();
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.9).unwrap();
            crate::math::simd::check_same_bits(&f, &crate::testing::cloud(4099, DVec3::ZERO, 1.5));
        }
    }

    /// Every block size (AVX-512's two and the others') gives the same bits, on
    /// chunks of every remainder and on a lone point.
    #[test]
    fn both_block_sizes_give_the_same_bits() {
        let (x, y) = cloud();
        let points = crate::testing::cloud(1000, DVec3::ZERO, 1.5);
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.9).unwrap();
            for n in [1, 7, 8, 9, 63, 64, 65, 1000] {
                let (mut a, mut b, mut c) = (points[..n].to_vec(), points[..n].to_vec(), points[..n].to_vec());
                rbf_chunk::<BLOCK_AVX512>(&f, &mut a);
                rbf_chunk::<BLOCK>(&f, &mut b);
                rbf_chunk::<BLOCK_AVX512_GAUSSIAN>(&f, &mut c);
                for ((p, q), r) in a.iter().zip(&b).zip(&c) {
                    assert_eq!(p.to_array().map(f64::to_bits), q.to_array().map(f64::to_bits), "{k:?}, {n} points");
                    assert_eq!(p.to_array().map(f64::to_bits), r.to_array().map(f64::to_bits), "{k:?}, {n} points");
                }
                assert_ne!(a[0], points[0], "{k:?}: the points moved");
            }
        }
    }

    #[test]
    fn reproduces_an_affine_motion_exactly() {
        // The affine part carries affine motions: W = 0 and f = A x + t everywhere.
        let (x, _) = cloud();
        let a = DMat3::from_cols_array(&[1.1, 0.2, 0.0, -0.1, 0.9, 0.3, 0.0, 0.05, 1.2]);
        let t = DVec3::new(0.3, -0.2, 0.5);
        let y: Vec<DVec3> = x.iter().map(|p| a * *p + t).collect();
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.7).unwrap();
            let q = DVec3::new(2.5, -1.0, 0.4);
            assert!((f.apply(q) - (a * q + t)).length() < 1e-8, "{k:?}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let (x, y) = cloud();
        for k in kernels() {
            let f = Rbf::new(&x, &y, k, 0.9).unwrap();
            for p in [DVec3::new(0.2, 0.1, -0.3), DVec3::new(-0.6, 0.4, 0.5), DVec3::new(1.5, 1.0, 0.2)] {
                check_jacobian(&f, p, 1e-6).unwrap();
            }
        }
    }

    #[test]
    fn kernel_derivatives_match_finite_differences() {
        for k in kernels() {
            for d in [0.1, 0.45, 0.8, 1.7] {
                let h = 1e-6;
                let fd = (k.eval(d + h, 0.9).0 - k.eval(d - h, 0.9).0) / (2.0 * h);
                assert!((fd - k.eval(d, 0.9).1).abs() < 1e-6 * (1.0 + fd.abs()), "{k:?} at {d}");
            }
        }
    }

    #[test]
    fn bad_input_is_refused_with_its_field() {
        let (x, y) = cloud();
        let g = RbfKernel::Gaussian;
        assert_eq!(Rbf::new(&[], &[], g, 1.0).unwrap_err().field(), "original");
        assert_eq!(Rbf::new(&x, &y[..3], g, 1.0).unwrap_err().field(), "deformed");
        assert_eq!(Rbf::new(&x, &y, g, 0.0).unwrap_err().field(), "radius");
        let mut bad = y.clone();
        bad[4].x = f64::NAN;
        assert_eq!(Rbf::new(&x, &bad, g, 1.0).unwrap_err().field(), "deformed[4][0]");
        // Four points in a plane cannot fix the affine part's normal direction.
        let flat = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::ONE.with_z(0.0)];
        assert!(Rbf::new(&flat, &flat, g, 1.0).is_err());
    }

    /// `n` points spread through the unit cube (a low-discrepancy sequence,
    /// no two alike) and a smooth motion of them.
    fn spread(n: usize) -> (Vec<DVec3>, Vec<DVec3>) {
        let g = 1.220_744_084_605_759_5_f64; // the plastic number's cube: R₃'s step
        let a = [1.0 / g, 1.0 / (g * g), 1.0 / (g * g * g)];
        let x: Vec<DVec3> = (1..=n).map(|i| DVec3::from_array(a.map(|s| (0.5 + s * i as f64).fract()))).collect();
        let y = x.iter().map(|p| *p + DVec3::new(0.05 * (3.0 * p.y).sin(), 0.02 * p.x * p.z, -0.03 * p.x)).collect();
        (x, y)
    }

    /// The compact kernel's sparse solve: the solver it says, the control
    /// points interpolated, the dense solve's weights and values to round-off
    /// of the conditioning, and an affine motion kept exactly.
    #[test]
    fn the_sparse_solve_agrees_with_the_dense_one() {
        let (x, y) = spread(1500);
        let r = 0.2;
        let sparse = Rbf::new(&x, &y, RbfKernel::BeckertWendland, r).expect("solves");
        assert!(matches!(sparse.solver(), RbfSolver::Sparse { iterations } if iterations > 0), "{:?}", sparse.solver());
        assert!(sparse.as_linear().is_none());
        let dense = Rbf::solved(&x, &y, RbfKernel::BeckertWendland, r, false).expect("solves");
        assert_eq!(dense.solver(), RbfSolver::Dense);
        let residual = x.iter().zip(&y).map(|(p, q)| (sparse.apply(*p) - *q).length()).fold(0.0, f64::max);
        assert!(residual < 1e-9, "{residual}");
        let scale = dense.weights().iter().map(|w| w.length()).fold(0.0, f64::max);
        let dw = sparse.weights().iter().zip(dense.weights()).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
        assert!(dw < 1e-7 * scale, "{dw} of {scale}");
        for p in spread(300).0 {
            let q = p * 1.2 - DVec3::splat(0.1);
            assert!((sparse.apply(q) - dense.apply(q)).length() < 1e-9, "{q}");
        }
        let m = DMat3::from_cols(DVec3::new(1.1, 0.1, 0.0), DVec3::new(-0.2, 0.9, 0.05), DVec3::new(0.0, 0.3, 1.2));
        let t = DVec3::new(0.3, -0.1, 0.2);
        let affine: Vec<DVec3> = x.iter().map(|p| m * *p + t).collect();
        let f = Rbf::new(&x, &affine, RbfKernel::BeckertWendland, r).expect("solves");
        let (c, l) = f.affine();
        assert!((c - t).length() < 1e-10 && (l - m).to_cols_array().iter().all(|v| v.abs() < 1e-10), "{c} {l}");
        assert!(f.weights().iter().all(|w| w.length() < 1e-9));
    }

    /// The sparse evaluation is the batch kernel's sum over every control
    /// point, bit for bit (the terms it leaves out are exactly 0), in
    /// parallel and one point at a time alike; the Jacobian is the dense
    /// formula's.
    #[test]
    fn the_sparse_evaluation_is_the_full_sum_bit_for_bit() {
        let (x, y) = spread(1200);
        let f = Rbf::new(&x, &y, RbfKernel::BeckertWendland, 0.15).expect("solves");
        let points: Vec<DVec3> = spread(6000).0.iter().map(|p| *p * 1.3 - DVec3::splat(0.15)).collect();
        let mut sparse = points.clone();
        f.apply_chunk(&mut sparse);
        let mut full = points.clone();
        rbf_chunk::<BLOCK>(&f, &mut full);
        let bits = |v: &[DVec3]| v.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&sparse), bits(&full));
        for (p, q) in points.iter().zip(&sparse).step_by(97) {
            assert_eq!(f.apply(*p).to_array().map(f64::to_bits), q.to_array().map(f64::to_bits));
        }
        for p in points.iter().step_by(500) {
            assert_eq!(check_jacobian(&f, *p, 1e-6), Ok(()), "{p}");
        }
    }

    /// What the sparse solve refuses, each naming its field.
    #[test]
    fn the_sparse_solve_refuses_with_its_field() {
        let (mut x, y) = spread(1100);
        x[700] = x[20];
        let e = Rbf::new(&x, &y, RbfKernel::BeckertWendland, 0.2).expect_err("coincident");
        assert!(e.to_string().contains("original[700]") && e.to_string().contains("20 and 700 coincide"), "{e}");
        let (x, y) = spread(1100);
        let e = sparse_solve(&x, &y, 0.2, 10_000).expect_err("too many pairs");
        assert!(e.to_string().contains("radius") && e.to_string().contains("at most 10000 pairs"), "{e}");
        let flat: Vec<DVec3> = x.iter().map(|p| DVec3::new(p.x, p.y, 0.0)).collect();
        assert!(Rbf::new(&flat, &y, RbfKernel::BeckertWendland, 0.1).is_err());
    }
}
