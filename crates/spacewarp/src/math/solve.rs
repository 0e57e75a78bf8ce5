//! Safeguarded Newton iterations: for monotone scalar equations, and for
//! inverting a map of R³ (local coordinates of lattice cells).

/// The root of the increasing function `f` in `[lo, hi]`, given f(lo) ≤ 0 ≤ f(hi).
///
/// `f` returns (value, derivative). Newton steps that leave the bracket are
/// replaced by bisection, so the iteration always converges; it stops when the
/// bracket is below `tol` or after 200 steps (bisection alone reaches 1e-60 of the
/// initial bracket by then).
#[must_use]
pub fn monotone_root(f: impl Fn(f64) -> (f64, f64), lo: f64, hi: f64, tol: f64) -> f64 {
    monotone_root_from(f, lo, hi, 0.5 * (lo + hi), tol)
}

/// As [`monotone_root`], starting from the guess `x0` (clamped into the bracket).
#[must_use]
pub fn monotone_root_from(f: impl Fn(f64) -> (f64, f64), lo: f64, hi: f64, x0: f64, tol: f64) -> f64 {
    let mut x = [x0];
    monotone_roots(|x, _| f(x), [lo], [hi], &mut x, [true], tol);
    x[0]
}

/// [`monotone_root_from`] for `N` equations at once: lane k solves
/// f(x, k) = 0 in `[lo[k], hi[k]]` from `x[k]`, where
/// `active[k]` (the others keep their `x`). Each lane performs exactly the
/// scalar iteration's operations, selects in place of branches, so that the
/// compiler vectorises the lanes and each gets the bits it would alone; the
/// iteration ends when every lane has.
#[inline(always)]
pub(crate) fn monotone_roots<const N: usize>(
    f: impl Fn(f64, usize) -> (f64, f64),
    mut lo: [f64; N],
    mut hi: [f64; N],
    x: &mut [f64; N],
    active: [bool; N],
    tol: f64,
) {
    let mut done = active.map(|a| !a);
    for k in 0..N {
        if active[k] {
            x[k] = x[k].clamp(lo[k], hi[k]);
        }
    }
    let mut out = *x;
    for _ in 0..200 {
        if done.iter().all(|&d| d) {
            break;
        }
        for k in 0..N {
            let (v, d) = f(x[k], k);
            let step = v / d;
            let newton = x[k] - step;
            let below = v < 0.0;
            let (l, h) = (if below { x[k] } else { lo[k] }, if below { hi[k] } else { x[k] });
            let converged = d > 0.0 && step.abs() <= tol;
            let next = if d > 0.0 && newton > l && newton < h { newton } else { 0.5 * (l + h) };
            let closed = h - l <= tol;
            // The scalar order: a root, then a small Newton step, then a closed bracket.
            let (ends, result) = if v == 0.0 {
                (true, x[k])
            } else if converged {
                (true, newton)
            } else {
                (closed, next)
            };
            if !done[k] {
                lo[k] = l;
                hi[k] = h;
                x[k] = next;
                out[k] = result;
                done[k] = ends;
            }
        }
    }
    // Lanes still running after 200 steps end where they are, as the scalar iteration does.
    for k in 0..N {
        if active[k] && done[k] {
            x[k] = out[k];
        }
    }
}

/// Newton's iteration for X(s) = p from `start`, with the step halved until
/// the residual |X(s) − p| decreases (at most 30 halvings), s kept in the box
/// [lo, hi]. `map` returns X(s) and ∂X/∂s. Stops when the residual is at most
/// `tol`, after `iterations` steps, or when no step decreases it; returns the
/// last s and its residual, for the caller to judge.
#[must_use]
pub fn newton3(
    map: impl Fn(glam::DVec3) -> (glam::DVec3, glam::DMat3),
    p: glam::DVec3,
    start: glam::DVec3,
    lo: glam::DVec3,
    hi: glam::DVec3,
    tol: f64,
    iterations: usize,
) -> (glam::DVec3, f64) {
    let mut s = start;
    let (mut x, mut j) = map(s);
    let mut r = (x - p).length();
    for _ in 0..iterations {
        if r <= tol || j.determinant().abs() < 1e-300 {
            break;
        }
        let step = j.inverse() * (x - p);
        let mut t = 1.0;
        let mut moved = false;
        for _ in 0..30 {
            let trial = (s - step * t).clamp(lo, hi);
            let (xt, jt) = map(trial);
            let rt = (xt - p).length();
            if rt < r {
                (s, x, j, r, moved) = (trial, xt, jt, rt, true);
                break;
            }
            t *= 0.5;
        }
        if !moved {
            break;
        }
    }
    (s, r)
}

/// The minimum-norm least-squares solution X of A X = B for three right-hand
/// sides (the rows of `rhs`), by the pseudo-inverse of A from its singular
/// value decomposition (nalgebra): singular values below `rank_tolerance`
/// times the largest count as zero, so the solution stays finite when rows
/// repeat or columns vanish. Shared by direct manipulation (eq. 36) and
/// scodef (eq. 42).
///
/// # Errors
/// The decomposition's own failure, in words.
pub(crate) fn min_norm_solve(
    a: nalgebra::DMatrix<f64>,
    rhs: &[glam::DVec3],
    rank_tolerance: f64,
) -> Result<Vec<glam::DVec3>, String> {
    let v = nalgebra::DMatrix::<f64>::from_fn(rhs.len(), 3, |r, c| rhs[r][c]);
    let svd = a.svd(true, true);
    let largest = svd.singular_values.iter().copied().fold(0.0, f64::max);
    let x = svd.solve(&v, rank_tolerance * largest).map_err(|e| e.to_string())?;
    Ok((0..x.nrows()).map(|k| glam::DVec3::new(x[(k, 0)], x[(k, 1)], x[(k, 2)])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_cube_root_even_with_flat_derivative() {
        let r = monotone_root(|x| (x * x * x - 2.0, 3.0 * x * x), 0.0, 2.0, 1e-15);
        assert!((r - 2f64.cbrt()).abs() < 1e-14);
        let z = monotone_root(|x| (x * x * x, 3.0 * x * x), -1.0, 1.0, 1e-15);
        assert!(z.abs() < 1e-5);
    }
}
