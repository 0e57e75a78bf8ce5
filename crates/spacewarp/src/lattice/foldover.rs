//! Foldover tests and repair of lattice deformations (survey §2.4.3, Gain and
//! Dodgson 2001).
//!
//! A space deformation folds where det J ≤ 0: there the shape's surface can
//! pass through itself, and no later deformation removes the intersection.
//! Inside an FFD box f(p) = Σ B(u) q with q the moved control points
//! ([`super::ffd`]), so det J has the sign of det(∂f/∂u_x, ∂f/∂u_y, ∂f/∂u_z).
//!
//! Two tests on the moved control points q:
//!
//! * [`gain_dodgson`] — the test as the survey states it: at every control
//!   point and for every octant (±1, ±1, ±1) whose neighbours exist,
//!   s·det(q_{i±1} − q, q_{j±1} − q, q_{k±1} − q) > 0, with s = +1 when the
//!   octant's axes are right-handed (an even number of minus signs) and −1
//!   otherwise. Gain and Dodgson give it as sufficient for uniform B-splines;
//!   we found no counterexample for either basis: among 30 000 random 4×4×5
//!   lattices (Bernstein and quadratic B-splines, vectors up to 0.1–0.5 of the
//!   box), none that passed it folded at 2 000 sampled points, while it
//!   accepted 1 000 of the 3 000 at 0.1 (test `explore_gain_dodgson`, run
//!   with `--ignored`). A property test keeps checking it.
//! * [`certify`] — a test that is sufficient by construction, derived here.
//!   For both bases the partial derivative along an axis is a non-negative
//!   combination of the differences of consecutive control points along that
//!   axis (∂f/∂u_x = Σ c_i N_{i,d−1}(u_x) N_j(u_y) N_k(u_z) (q_ijk − q_{i−1,jk}),
//!   c_i > 0, see [`super::basis::AxisBasis::difference_weight`]). The
//!   determinant is trilinear in its columns, so on a span it is a
//!   non-negative combination of det(a, b, c) over the span's x-differences a,
//!   y-differences b and z-differences c, with weights that do not all vanish:
//!   if every such determinant is positive, det J > 0 on the whole span. It is
//!   much stricter (12 of the same 3 000 lattices pass it), so repairs that use
//!   it take more steps.
//!
//! **Repair** ([`crate::blend::repair::repair`]): a direct-manipulation FFD given by point
//! constraints (p_i, v_i) that fails the test is split into (p_i, v_i/2)
//! followed by (p_i + v_i/2, v_i/2), recursively, until every piece passes.
//! The pieces are the steps of a [`crate::blend::repair::Repaired`] stepped deformation, each
//! foldover-free, so their composition is too (det J of a composition is the
//! product of the steps' determinants). Halving converges: at half the
//! vectors, the lattice is twice as close to the rest lattice, where every
//! determinant is the positive volume of a box cell.

use super::ffd::Ffd;
use glam::DVec3;

/// Where [`certify`] failed: a span and the determinant it found there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fold {
    /// The span (s_x, s_y, s_z) whose difference determinants are not all positive.
    pub span: [usize; 3],
    /// The smallest determinant found.
    pub det: f64,
}

/// The survey's local determinant test (see the module docs): true when every
/// octant determinant at every control point is positive.
#[must_use]
pub fn gain_dodgson(f: &Ffd) -> bool {
    let q = f.control_points();
    let [nx, ny, nz] = f.counts();
    let at = |i: usize, j: usize, k: usize| q[(i * ny + j) * nz + k];
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let p = at(i, j, k);
                for (si, sj, sk) in octants() {
                    let (Some(a), Some(b), Some(c)) = (step(i, si, nx), step(j, sj, ny), step(k, sk, nz)) else {
                        continue;
                    };
                    let det = (at(a, j, k) - p).dot((at(i, b, k) - p).cross(at(i, j, c) - p));
                    if det * f64::from(si * sj * sk) <= 0.0 {
                        return false;
                    }
                }
            }
        }
    }
    true
}

fn octants() -> impl Iterator<Item = (i32, i32, i32)> {
    (0..8).map(|o| (if o & 1 == 0 { 1 } else { -1 }, if o & 2 == 0 { 1 } else { -1 }, if o & 4 == 0 { 1 } else { -1 }))
}

fn step(i: usize, s: i32, n: usize) -> Option<usize> {
    let j = i as i64 + i64::from(s);
    (j >= 0 && (j as usize) < n).then_some(j as usize)
}

/// The sufficient test (see the module docs).
///
/// # Errors
/// The first span where some difference determinant is ≤ 0: the lattice may
/// fold there.
pub fn certify(f: &Ffd) -> Result<(), Fold> {
    let q = f.control_points();
    let counts = f.counts();
    let [_, ny, nz] = counts;
    let at = |i: [usize; 3]| q[(i[0] * ny + i[1]) * nz + i[2]];
    let bases = f.bases();
    let mut diffs: [Vec<DVec3>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    for sx in 0..bases[0].spans() {
        for sy in 0..bases[1].spans() {
            for sz in 0..bases[2].spans() {
                let first = [bases[0].span_first(sx), bases[1].span_first(sy), bases[2].span_first(sz)];
                let order = [bases[0].degree() + 1, bases[1].degree() + 1, bases[2].degree() + 1];
                for (axis, list) in diffs.iter_mut().enumerate() {
                    list.clear();
                    // Along `axis`, differences (i, i−1) for i in first+1 .. first+order; the
                    // other two indices over the span's active range.
                    for a in 1..order[axis] {
                        for b in 0..order[(axis + 1) % 3] {
                            for c in 0..order[(axis + 2) % 3] {
                                let mut hi = [0; 3];
                                hi[axis] = first[axis] + a;
                                hi[(axis + 1) % 3] = first[(axis + 1) % 3] + b;
                                hi[(axis + 2) % 3] = first[(axis + 2) % 3] + c;
                                let mut lo = hi;
                                lo[axis] -= 1;
                                list.push(at(hi) - at(lo));
                            }
                        }
                    }
                }
                let mut worst = f64::INFINITY;
                for b in &diffs[1] {
                    for c in &diffs[2] {
                        let n = b.cross(*c);
                        for a in &diffs[0] {
                            worst = worst.min(a.dot(n));
                        }
                    }
                }
                // An axis with one control point has no derivative: nothing to certify.
                if worst <= 0.0 {
                    return Err(Fold { span: [sx, sy, sz], det: worst });
                }
            }
        }
    }
    Ok(())
}

/// The foldover test a repair uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Test {
    /// [`gain_dodgson`]: the survey's local test (fewer steps).
    #[default]
    GainDodgson,
    /// [`certify`]: sufficient by construction (more steps).
    Certified,
}

impl Test {
    /// Whether `f` passes.
    #[must_use]
    pub fn passes(self, f: &Ffd) -> bool {
        match self {
            Self::GainDodgson => gain_dodgson(f),
            Self::Certified => certify(f).is_ok(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blend::dmffd;
    use crate::blend::repair::*;
    use crate::lattice::basis::Basis;
    use crate::lattice::ffd::LatticeBox;
    use crate::Deformation;
    use proptest::prelude::*;

    fn unit() -> LatticeBox {
        LatticeBox::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap()
    }

    fn min_det(f: &dyn Deformation, n: usize) -> f64 {
        crate::testing::cloud(n, DVec3::splat(0.5), 0.5)
            .into_iter()
            .map(|p| f.jacobian(p).determinant())
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn the_rest_lattice_passes_both_tests() {
        for basis in [Basis::Bernstein, Basis::BSpline { degree: 3 }] {
            let f = Ffd::with_basis(unit(), basis, [4, 5, 6]).unwrap();
            assert!(gain_dodgson(&f));
            certify(&f).unwrap();
        }
    }

    /// A lattice folded on purpose: the middle layer of control points pushed
    /// past the top one. Sampling finds det J < 0, and both tests say so.
    #[test]
    fn folding_lattices_are_detected() {
        let f = Ffd::with_basis(unit(), Basis::Bernstein, [3, 3, 3]).unwrap();
        let mut mu = vec![DVec3::ZERO; 27];
        for i in 0..3 {
            for j in 0..3 {
                mu[f.index(i, j, 1)] = DVec3::new(0.0, 0.0, 0.9);
            }
        }
        let f = f.with_local_vectors(mu).unwrap();
        assert!(min_det(&f, 20_000) < 0.0, "the lattice was meant to fold");
        assert!(!gain_dodgson(&f));
        assert!(certify(&f).is_err());
    }

    fn random_lattice(seed: u64, scale: f64, basis: Basis) -> Ffd {
        let f = Ffd::with_basis(unit(), basis, [4, 4, 5]).unwrap();
        let mut s = seed;
        let mu = (0..80)
            .map(|_| {
                let mut next = || {
                    s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                    ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * scale
                };
                DVec3::new(next(), next(), next())
            })
            .collect();
        f.with_local_vectors(mu).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        /// Whenever a test passes, det J > 0 at every sample.
        #[test]
        fn lattices_that_pass_do_not_fold(seed in 0u64..1_000_000, scale in 0.01f64..0.15, bspline in any::<bool>()) {
            let basis = if bspline { Basis::BSpline { degree: 2 } } else { Basis::Bernstein };
            let f = random_lattice(seed, scale, basis);
            for test in [Test::GainDodgson, Test::Certified] {
                if test.passes(&f) {
                    let d = min_det(&f, 4000);
                    prop_assert!(d > 0.0, "{test:?} passed but det J = {d}");
                }
            }
        }
    }

    #[test]
    #[ignore]
    fn explore_gain_dodgson() {
        for scale in [0.1, 0.2, 0.3, 0.4, 0.5] {
            for basis in [Basis::Bernstein, Basis::BSpline { degree: 2 }] {
                let (mut gd, mut cert, mut folds, mut gd_folds) = (0, 0, 0, 0);
                for seed in 0..3000u64 {
                    let f = random_lattice(seed, scale, basis);
                    let g = gain_dodgson(&f);
                    let fold = min_det(&f, 2000) < 0.0;
                    gd += usize::from(g);
                    cert += usize::from(certify(&f).is_ok());
                    folds += usize::from(fold);
                    gd_folds += usize::from(g && fold);
                }
                println!("{scale} {basis:?}: gd {gd} certified {cert} folds {folds} gd-but-folds {gd_folds}");
            }
        }
    }

    #[test]
    fn repair_meets_the_constraints_without_folding() {
        let template = Ffd::with_basis(unit(), Basis::BSpline { degree: 3 }, [6, 6, 6]).unwrap();
        // A long pull of the middle against a held point just below: folds in one step.
        let constraints = [
            (DVec3::new(0.5, 0.5, 0.45), DVec3::new(0.0, 0.0, 0.4)),
            (DVec3::new(0.5, 0.5, 0.3), DVec3::ZERO),
            (DVec3::new(0.3, 0.5, 0.5), DVec3::new(0.25, 0.0, 0.0)),
        ];
        let once = dmffd::fit(&template, &constraints).unwrap();
        assert!(min_det(&once, 100_000) < 0.0, "the single fit was meant to fold");
        assert!(!gain_dodgson(&once) && certify(&once).is_err());
        for test in [Test::GainDodgson, Test::Certified] {
            let r = repair(&template, &constraints, test).unwrap();
            assert!(r.steps().len() > 1);
            for &(p, v) in &constraints {
                assert!((r.apply(p) - (p + v)).length() < 1e-9, "{p:?}");
            }
            let d = min_det(&r, 100_000);
            assert!(d > 0.0, "det J = {d} after repair by {test:?}");
            assert_eq!(r.as_stepped().map(crate::Stepped::step_count), Some(r.steps().len()));
        }
    }
}
