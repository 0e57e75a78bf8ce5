//! Linear elasticity on cubic cells and a matrix-free solver: the skeleton
//! lattice of Capell et al. (survey §2.2.4) is made of these elements. Written
//! here because the stiffness, turned into the bones' frames, changes every
//! step and is applied cell by cell instead of assembled.

use crate::math::real::powi;
use glam::DVec3;

/// The 24×24 stiffness of a cube of side h, nodes ordered by (i, j, k) bits (x fastest).
pub(crate) fn cube_stiffness(h: f64, e: f64, nu: f64) -> Box<[[f64; 24]; 24]> {
    let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let mu = e / (2.0 * (1.0 + nu));
    let mut k = Box::new([[0.0; 24]; 24]);
    let g = 1.0 / 3.0_f64.sqrt();
    let sign = |n: usize, axis: usize| if (n >> axis) & 1 == 1 { 1.0 } else { -1.0 };
    for gp in 0..8 {
        let xi = [sign(gp, 0) * g, sign(gp, 1) * g, sign(gp, 2) * g];
        // dN_n/dx = (2/h) dN_n/dξ, N_n = Π (1 + s ξ)/2.
        let mut grad = [[0.0; 3]; 8];
        for (n, gr) in grad.iter_mut().enumerate() {
            for (a, slot) in gr.iter_mut().enumerate() {
                let mut v = sign(n, a) / 2.0;
                for (b, x) in xi.iter().enumerate() {
                    if b != a {
                        v *= (1.0 + sign(n, b) * x) / 2.0;
                    }
                }
                *slot = v * 2.0 / h;
            }
        }
        let weight = powi(h / 2.0, 3);
        // K_{(m,a),(n,b)} = λ ∂_a N_m ∂_b N_n + μ (∂_b N_m ∂_a N_n + δ_ab ∇N_m·∇N_n).
        for m in 0..8 {
            for n in 0..8 {
                let dot: f64 = (0..3).map(|c| grad[m][c] * grad[n][c]).sum();
                for a in 0..3 {
                    for b in 0..3 {
                        let mut v = lambda * grad[m][a] * grad[n][b] + mu * grad[m][b] * grad[n][a];
                        if a == b {
                            v += mu * dot;
                        }
                        k[3 * m + a][3 * n + b] += v * weight;
                    }
                }
            }
        }
    }
    k
}

/// Solves A v = rhs on the free entries (the others keep `v`) by
/// Jacobi-preconditioned conjugate gradients: `apply` computes y = A x,
/// `diag` is A's diagonal per axis. Stops at a residual of 1e-12 of the first,
/// or after 10 n iterations.
pub(crate) fn conjugate_gradients(
    mut apply: impl FnMut(&[DVec3], &mut [DVec3]),
    diag: &[DVec3],
    free: impl Fn(usize) -> bool,
    rhs: &[DVec3],
    v: &mut [DVec3],
) {
    let n = v.len();
    let mut av = vec![DVec3::ZERO; n];
    apply(v, &mut av);
    let mut r: Vec<DVec3> = (0..n).map(|i| if free(i) { rhs[i] - av[i] } else { DVec3::ZERO }).collect();
    let mut z: Vec<DVec3> = (0..n).map(|i| r[i] / diag[i]).collect();
    let mut p = z.clone();
    let dot = |x: &[DVec3], y: &[DVec3]| x.iter().zip(y).map(|(a, b)| a.dot(*b)).sum::<f64>();
    let mut rz = dot(&r, &z);
    let norm0 = dot(&r, &r).sqrt().max(1e-300);
    let mut ap = vec![DVec3::ZERO; n];
    for _ in 0..10 * n {
        if dot(&r, &r).sqrt() <= 1e-12 * norm0 || rz == 0.0 {
            break;
        }
        apply(&p, &mut ap);
        for (i, e) in ap.iter_mut().enumerate() {
            if !free(i) {
                *e = DVec3::ZERO;
            }
        }
        let alpha = rz / dot(&p, &ap);
        for i in 0..n {
            v[i] += p[i] * alpha;
            r[i] -= ap[i] * alpha;
        }
        z = (0..n).map(|i| r[i] / diag[i]).collect();
        let rz1 = dot(&r, &z);
        let beta = rz1 / rz;
        rz = rz1;
        for i in 0..n {
            p[i] = z[i] + p[i] * beta;
        }
    }
}
