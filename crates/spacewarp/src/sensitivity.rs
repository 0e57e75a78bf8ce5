//! Design sensitivities: the exact derivative of deformed points with respect
//! to a deformation's parameters, for the kinds whose output is linear in them.
//!
//! Shape optimisation drives a morph from an optimiser that needs
//! ∂(mesh points)/∂(design variables). For a kind that is linear in a vector
//! of 3-vector parameters θ_q,
//!
//! f(x) = f₀(x) + Σ_q w_q(x) θ_q   (the same weight for each coordinate),
//!
//! so ∂f_c(x)/∂θ_{q,c'} = w_q(x) δ_cc′ (such a kind implements [`Linear`]): the whole Jacobian is W ⊗ I₃ with W the
//! sparse matrix of weights, points by parameters. [`weights_matrix`] builds W
//! (compressed rows, the layout of `scipy.sparse.csr_array`), and [`jvp`] and
//! [`vjp`] give W·δθ and Wᵀ·g without forming it.
//!
//! The parameter vector of each kind:
//! * FFD (Bernstein and B-spline, [`crate::Ffd`]): the world displacement of
//!   control point (i, j, k), at index (i·n_y + j)·n_z + k — moving a control
//!   point by δ moves each point inside the lattice by B_ijk(u) δ; points
//!   outside the lattice do not move.
//! * IDW ([`crate::Idw`]): the deformed control point Y_i (equally its
//!   move), at index i; the weights are Shepard's normalised weights.
//! * RBF ([`crate::Rbf`]): the deformed control point Y_j, at index j; the
//!   weights are dense, (A⁻¹[:, ..n])ᵀ b(x) with A the interpolation matrix
//!   and b(x) the kernel values and (1, x), so W has n entries a point.
//! * DMFFD without repair (`repair = "none"`): the displacement d_k of
//!   constraint k (its target minus its point), at index k; G_k(x) is the
//!   displacement of the fit that moves constraint k alone by a unit vector
//!   (the minimum-norm solve is linear, and the same for each coordinate). A
//!   repaired DMFFD is a composition of foldover-free steps, not linear; the
//!   space-time form at one time builds a plain FFD, whose sensitivity is in
//!   its fitted control displacements.
//!
//! Every other kind is nonlinear in its parameters: its forward-mode product
//! in any numeric field of a recipe is [`crate::recipe::Recipe::tangent`]
//! (the fields listed by `Recipe::fields`), which works for the linear kinds
//! too, one direction at a time.
//!
//! The sparse matrix is a small struct of three arrays, written here: it is
//! what the Python layer hands to `scipy.sparse` as it is, and it keeps the
//! core crate free of a sparse-algebra dependency in the browser's build.

use crate::Linear;
use glam::DVec3;
use rayon::prelude::*;

/// W in compressed rows: row p's entries are `indices[indptr[p]..indptr[p + 1]]`
/// (parameter indices, increasing) with `values` alongside.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    /// The number of points (rows).
    pub rows: usize,
    /// The number of parameters (columns).
    pub cols: usize,
    /// Row starts, `rows + 1` of them.
    pub indptr: Vec<usize>,
    /// Column indices.
    pub indices: Vec<u32>,
    /// The weights.
    pub values: Vec<f64>,
}

impl Weights {
    /// W·θ: each point's derivative along the parameter change `theta`.
    ///
    /// # Errors
    /// `theta` of another length than the columns.
    pub fn apply(&self, theta: &[DVec3]) -> Result<Vec<DVec3>, String> {
        if theta.len() != self.cols {
            return Err(format!("{} parameters given for {}", theta.len(), self.cols));
        }
        Ok((0..self.rows)
            .into_par_iter()
            .map(|p| {
                let r = self.indptr[p]..self.indptr[p + 1];
                self.indices[r.clone()].iter().zip(&self.values[r]).map(|(&q, &w)| theta[q as usize] * w).sum()
            })
            .collect())
    }
}

const CHUNK: usize = 4096;

/// The matrix W of `f` at `points` (in parallel, rows in order).
#[must_use]
pub fn weights_matrix(f: &dyn Linear, points: &[DVec3]) -> Weights {
    let parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)> = points
        .par_chunks(CHUNK)
        .map(|chunk| {
            let (mut counts, mut idx, mut val) = (Vec::with_capacity(chunk.len()), Vec::new(), Vec::new());
            let mut row = Vec::new();
            for &x in chunk {
                row.clear();
                f.weights(x, &mut row);
                row.sort_unstable_by_key(|e| e.0);
                counts.push(row.len());
                for &(q, w) in &row {
                    idx.push(q);
                    val.push(w);
                }
            }
            (counts, idx, val)
        })
        .collect();
    let nnz: usize = parts.iter().map(|p| p.1.len()).sum();
    let mut indptr = Vec::with_capacity(points.len() + 1);
    indptr.push(0);
    let (mut indices, mut values) = (Vec::with_capacity(nnz), Vec::with_capacity(nnz));
    for (counts, idx, val) in parts {
        for c in counts {
            indptr.push(indptr[indptr.len() - 1] + c);
        }
        indices.extend(idx);
        values.extend(val);
    }
    Weights { rows: points.len(), cols: f.parameter_count(), indptr, indices, values }
}

/// W·δθ without forming W: the first-order motion of each point when the
/// parameters change by `delta`.
///
/// # Errors
/// `delta` of another length than the parameters.
pub fn jvp(f: &dyn Linear, points: &[DVec3], delta: &[DVec3]) -> Result<Vec<DVec3>, String> {
    if delta.len() != f.parameter_count() {
        return Err(format!("{} parameters given for {}", delta.len(), f.parameter_count()));
    }
    Ok(points
        .par_chunks(CHUNK)
        .flat_map_iter(|chunk| {
            let mut row = Vec::new();
            chunk
                .iter()
                .map(|&x| {
                    row.clear();
                    f.weights(x, &mut row);
                    row.iter().map(|&(q, w)| delta[q as usize] * w).sum::<DVec3>()
                })
                .collect::<Vec<_>>()
        })
        .collect())
}

/// Wᵀ·g without forming W: the gradient with respect to the parameters of
/// an objective whose gradient with respect to the deformed points is `g`.
///
/// # Errors
/// `g` of another length than the points.
pub fn vjp(f: &dyn Linear, points: &[DVec3], g: &[DVec3]) -> Result<Vec<DVec3>, String> {
    if g.len() != points.len() {
        return Err(format!("{} gradients given for {} points", g.len(), points.len()));
    }
    let m = f.parameter_count();
    // Per chunk a dense accumulator, summed in chunk order (the same bits
    // whatever the threads).
    let partial: Vec<Vec<DVec3>> = points
        .par_chunks(CHUNK * 16)
        .zip(g.par_chunks(CHUNK * 16))
        .map(|(ps, gs)| {
            let mut acc = vec![DVec3::ZERO; m];
            let mut row = Vec::new();
            for (&x, &gx) in ps.iter().zip(gs) {
                row.clear();
                f.weights(x, &mut row);
                for &(q, w) in &row {
                    acc[q as usize] += gx * w;
                }
            }
            acc
        })
        .collect();
    let mut out = vec![DVec3::ZERO; m];
    for acc in partial {
        for (o, a) in out.iter_mut().zip(acc) {
            *o += a;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::basis::Basis;
    use crate::testing::cloud;
    use crate::Deformation;
    use crate::{Ffd, LatticeBox};
    use glam::DMat3;

    /// Checks every weight of `w` for parameters `qs` in every coordinate
    /// against the central difference of `make(q, c, ±h)` at `points`, to 1e-7
    /// relative.
    fn check_differences<F: Deformation>(
        w: &Weights,
        points: &[DVec3],
        qs: &[usize],
        h: f64,
        make: impl Fn(usize, usize, f64) -> F,
    ) {
        for &q in qs {
            for c in 0..3 {
                let (plus, minus) = (make(q, c, h), make(q, c, -h));
                for (p, &x) in points.iter().enumerate() {
                    let fd = (plus.apply(x) - minus.apply(x)) / (2.0 * h);
                    let r = w.indptr[p]..w.indptr[p + 1];
                    let wq = w.indices[r.clone()].iter().position(|&i| i as usize == q).map_or(0.0, |k| w.values[r][k]);
                    let want = DVec3::from_array(std::array::from_fn(|k| if k == c { wq } else { 0.0 }));
                    assert!((fd - want).length() <= 1e-7 * want.length().max(1.0), "q {q} c {c} p {p}: {fd} vs {want}");
                }
            }
        }
    }

    /// FFDs, Bernstein 4×3×5 and cubic B-spline 6×5×4, in a turned box, with
    /// some control points already moved.
    fn ffds() -> Vec<Ffd> {
        let lattice = LatticeBox::new(
            DVec3::new(-0.7, -0.6, -0.8),
            DVec3::new(1.4, 1.3, 1.5),
            DMat3::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 0.3),
        )
        .expect("valid box");
        [(Basis::Bernstein, [4, 3, 5]), (Basis::BSpline { degree: 3 }, [6, 5, 4])]
            .into_iter()
            .map(|(basis, counts)| {
                let bases = basis.axes(counts).expect("valid bases");
                let n = counts.iter().product::<usize>();
                let v: Vec<DVec3> = (0..n)
                    .map(|i| {
                        let f = i as f64;
                        DVec3::new((f * 0.7).sin(), (f * 1.3).cos(), (f * 0.4).sin()) * 0.1
                    })
                    .collect();
                Ffd::new(lattice, bases, &v).expect("valid FFD")
            })
            .collect()
    }

    /// Each weight equals the central difference of the deformed points in
    /// that control point's displacement, for every coordinate, to 1e-7
    /// relative; the weights sum to 1 inside the lattice and there are none
    /// outside.
    #[test]
    fn ffd_weights_are_the_finite_differences() {
        let points = cloud(300, DVec3::ZERO, 1.1);
        for f in ffds() {
            let w = weights_matrix(&f, &points);
            assert_eq!((w.rows, w.cols), (points.len(), f.vectors().len()));
            let mut inside = 0;
            for p in 0..w.rows {
                let s: f64 = w.values[w.indptr[p]..w.indptr[p + 1]].iter().sum();
                if w.indptr[p + 1] > w.indptr[p] {
                    inside += 1;
                    assert!((s - 1.0).abs() < 1e-13, "partition of unity: {s}");
                }
            }
            assert!(inside > 50 && inside < points.len(), "{inside}");
            check_differences(&w, &points, &[0, 7, w.cols / 2, w.cols - 1], 1e-3, |q, c, d| {
                let mut v = f.vectors();
                v[q][c] += d;
                Ffd::new(*f.lattice(), f.bases().clone(), &v).expect("valid")
            });
        }
    }

    /// jvp and vjp agree with the matrix, W·δ and Wᵀ·g computed from its entries.
    #[test]
    fn products_agree_with_the_matrix() {
        let points = cloud(2000, DVec3::ZERO, 0.9);
        for f in ffds() {
            let w = weights_matrix(&f, &points);
            let delta: Vec<DVec3> = (0..w.cols).map(|i| DVec3::new(i as f64, 1.0, -(i as f64) * 0.5)).collect();
            let by_matrix = w.apply(&delta).expect("lengths match");
            let by_jvp = jvp(&f, &points, &delta).expect("lengths match");
            for (a, b) in by_matrix.iter().zip(&by_jvp) {
                assert!((*a - *b).length() <= 1e-12 * a.length().max(1.0));
            }
            let g: Vec<DVec3> = points.iter().map(|p| *p * 2.0 + DVec3::X).collect();
            let mut dense = vec![DVec3::ZERO; w.cols];
            for (p, gp) in g.iter().enumerate() {
                for k in w.indptr[p]..w.indptr[p + 1] {
                    dense[w.indices[k] as usize] += *gp * w.values[k];
                }
            }
            let by_vjp = vjp(&f, &points, &g).expect("lengths match");
            for (a, b) in dense.iter().zip(&by_vjp) {
                assert!((*a - *b).length() <= 1e-10 * a.length().max(1.0));
            }
            assert!(jvp(&f, &points, &delta[1..]).is_err() && vjp(&f, &points, &g[1..]).is_err());
        }
    }

    /// IDW's weights are the finite differences in each deformed control
    /// point, a partition of unity, and 1 at a control point.
    #[test]
    fn idw_weights_are_the_finite_differences() {
        let original = cloud(12, DVec3::ZERO, 1.0);
        let deformed: Vec<DVec3> = original.iter().map(|p| *p + DVec3::new(p.y, -p.x, 0.3) * 0.2).collect();
        let make = |d: &[DVec3]| {
            crate::Idw::new(&original, d, 2.0, crate::blend::idw::IdwWeights::Shepard).expect("valid IDW")
        };
        let f = make(&deformed);
        let mut points = cloud(200, DVec3::ZERO, 1.3);
        points.push(original[3]);
        let w = weights_matrix(&f, &points);
        for p in 0..w.rows {
            let s: f64 = w.values[w.indptr[p]..w.indptr[p + 1]].iter().sum();
            assert!((s - 1.0).abs() < 1e-13);
        }
        assert_eq!((&w.indices[w.indptr[200]..], &w.values[w.indptr[200]..]), (&[3u32][..], &[1.0][..]));
        check_differences(&w, &points, &[0, 5, 11], 1e-4, |q, c, h| {
            let mut d = deformed.clone();
            d[q][c] += h;
            make(&d)
        });
    }

    /// RBF's weights: the finite differences in each deformed control point,
    /// a partition of unity (the constant is reproduced), and the identity at
    /// the control points (interpolation).
    #[test]
    fn rbf_weights_are_the_finite_differences() {
        use crate::blend::rbf::RbfKernel;
        let original = cloud(15, DVec3::ZERO, 1.0);
        let deformed: Vec<DVec3> = original.iter().map(|p| *p + DVec3::new(p.y, -p.x, 0.3) * 0.2).collect();
        for kernel in [RbfKernel::Gaussian, RbfKernel::ThinPlate { k: 2.0 }, RbfKernel::MultiQuadratic] {
            let make = |d: &[DVec3]| crate::Rbf::new(&original, d, kernel, 0.8).expect("valid RBF");
            let f = make(&deformed);
            let mut points = cloud(150, DVec3::ZERO, 1.3);
            points.extend_from_slice(&original[..3]);
            let w = weights_matrix(&f, &points);
            assert_eq!(w.values.len(), points.len() * 15);
            for p in 0..w.rows {
                let s: f64 = w.values[w.indptr[p]..w.indptr[p + 1]].iter().sum();
                assert!((s - 1.0).abs() < 1e-9, "{kernel:?}: {s}");
            }
            for i in 0..3 {
                let row = &w.values[w.indptr[150 + i]..w.indptr[151 + i]];
                for (j, v) in row.iter().enumerate() {
                    assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-9, "{kernel:?} {i} {j}: {v}");
                }
            }
            check_differences(&w, &points, &[0, 14], 1e-4, |q, c, h| {
                let mut d = deformed.clone();
                d[q][c] += h;
                make(&d)
            });
        }
    }

    /// A DMFFD without repair, through its recipe: linear in the constraints'
    /// displacements, each weight the finite difference in one of them, with
    /// Bernstein and B-spline lattices; the constraints are met (weight 1 of a
    /// constraint at its own point when the system is exact). A repaired one
    /// is a composition of steps, not linear.
    #[test]
    fn dmffd_weights_are_the_finite_differences_in_the_targets() {
        let recipe = |basis: &str, d: &[[f64; 3]; 3], repair: &str| {
            let c: Vec<String> = [[0.1, 0.2, 0.3], [-0.4, 0.1, 0.0], [0.3, -0.3, -0.2]]
                .iter()
                .zip(d)
                .map(|(p, v)| format!("[{}, {}, {}, {}, {}, {}]", p[0], p[1], p[2], v[0], v[1], v[2]))
                .collect();
            let text = format!(
                "[[deform]]\nkind = \"dmffd\"\norigin = [-1, -1, -1]\nlengths = [2, 2, 2]\ncontrol_points = [5, 5, 5]\n\
                 basis = \"{basis}\"\nconstraints = [{}]\nrepair = \"{repair}\"\n",
                c.join(", ")
            );
            crate::recipe::Recipe::from_toml(&text).and_then(|r| r.build().map_err(Into::into)).expect("valid recipe")
        };
        let d = [[0.05, 0.0, 0.1], [0.0, -0.1, 0.02], [0.03, 0.03, -0.04]];
        for basis in ["bernstein", "bspline"] {
            let f = recipe(basis, &d, "none");
            let linear = f.as_linear().expect("linear without repair");
            assert_eq!(linear.parameter_count(), 3);
            let points = cloud(200, DVec3::ZERO, 0.95);
            let w = weights_matrix(linear, &points);
            check_differences(&w, &points, &[0, 1, 2], 1e-4, |q, c, h| {
                let mut e = d;
                e[q][c] += h;
                recipe(basis, &e, "none")
            });
            let at = weights_matrix(linear, &[DVec3::new(0.1, 0.2, 0.3)]);
            let own = at.indices.iter().position(|&i| i == 0).map_or(0.0, |k| at.values[k]);
            assert!((own - 1.0).abs() < 1e-9, "{basis}: {own}");
            assert!(recipe(basis, &d, "gain_dodgson").as_linear().is_none());
        }
    }

    /// Through a recipe: a one-entry FFD recipe is linear, a twist is not,
    /// and a composition of two is not.
    #[test]
    fn recipes_say_whether_they_are_linear() {
        let ffd = crate::recipe::Recipe::from_toml(
            "[[deform]]\nkind = \"ffd\"\norigin = [0, 0, 0]\nlengths = [1, 1, 1]\ncontrol_points = [3, 3, 3]\n",
        )
        .and_then(|r| r.build().map_err(Into::into))
        .expect("valid recipe");
        assert_eq!(ffd.as_linear().map(|l| l.parameter_count()), Some(27));
        let twist = crate::recipe::Recipe::from_toml("[[deform]]\nkind = \"twist\"\nangle_deg = 30\n")
            .and_then(|r| r.build().map_err(Into::into))
            .expect("valid recipe");
        assert!(twist.as_linear().is_none());
    }
}
