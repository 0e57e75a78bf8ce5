//! Dense LU factorisation with partial pivoting, blocked and parallel, with
//! the same bits on every target (the RBF's interpolation system, §2.5.2's
//! global relative of scodef, at thousands of control points).
//!
//! Right-looking and blocked by panels of [`PANEL`] columns: each panel is
//! factored (a pivot chosen per column as the first of largest magnitude, rows
//! swapped whole), its rows of U solved, and the trailing matrix updated by
//! one product, in parallel over rows. Every entry receives its updates
//! a_ij ← a_ij − l_ik u_kj in the order of k, each one fused (`mul_add`), in
//! every phase: so the result is, bit for bit, that of the textbook unblocked
//! algorithm with fused updates (tested against one), whatever the number of
//! threads, the SIMD width (the trailing update is register-tiled across
//! columns, a lane per entry) or the target. `mul_add` is the hardware FMA on
//! x86-64 with AVX2 or AVX-512 and a correctly rounded software one at the
//! baseline and on wasm32: the same bits, slower there.
//!
//! Hand-written rather than faer's LU: faer (through pulp) picks its blocking
//! and its reductions' order by the SIMD width it detects at run time, so an
//! AVX2, an AVX-512 and a wasm32 build would solve the same system to
//! different bits, which this project's kernels never do. nalgebra's LU,
//! used before, is unblocked and serial: 4 000 control points took about
//! 20 s there.

use rayon::prelude::*;

/// Columns of a panel.
const PANEL: usize = 128;
/// Columns of a tile of the trailing update (the accumulators of
/// [`TILE_ROWS`] rows held in registers: 16 vectors under AVX-512).
const TILE_COLS: usize = 32;
/// Rows of a tile of the trailing update.
const TILE_ROWS: usize = 4;
/// Right-hand sides a parallel task of [`Lu::solve`] takes.
const SOLVE_GROUP: usize = 16;
/// Rows of the trailing matrix a parallel task updates.
const TASK_ROWS: usize = 32;

/// A singular matrix: the column where no pivot was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Singular {
    pub column: usize,
}

/// P A = L U of an n × n matrix: L unit lower (below the diagonal), U upper,
/// both in one row-major array, and the permutation.
#[derive(Clone, Debug)]
pub(crate) struct Lu {
    n: usize,
    a: Vec<f64>,
    /// Row i of P A is row `perm[i]` of A.
    perm: Vec<usize>,
}

impl Lu {
    /// Factors the row-major n × n matrix `a`.
    ///
    /// # Errors
    /// [`Singular`] where a column has no nonzero, finite pivot.
    pub(crate) fn new(mut a: Vec<f64>, n: usize) -> Result<Self, Singular> {
        debug_assert_eq!(a.len(), n * n);
        let mut perm: Vec<usize> = (0..n).collect();
        let mut k0 = 0;
        while k0 < n {
            let kb = PANEL.min(n - k0);
            factor_panel(&mut a, n, k0, kb, &mut perm)?;
            let w = n - k0 - kb;
            if w > 0 {
                let u = solve_panel_rows(&a, n, k0, kb);
                // The panel's rows of U, back in place.
                for p in 0..kb {
                    let row = &mut a[(k0 + p) * n + k0 + kb..(k0 + p + 1) * n];
                    for (c, v) in row.iter_mut().enumerate() {
                        *v = u[packed(c, p, kb)];
                    }
                }
                update_trailing(&mut a, n, k0, kb, &u);
            }
            k0 += kb;
        }
        Ok(Self { n, a, perm })
    }

    /// Solves A x = b in place for `b`, row-major n × `m` (m right-hand sides).
    /// Many right-hand sides (an inverse's columns) are solved in groups of
    /// [`SOLVE_GROUP`], in parallel: each column's operations are the same
    /// either way, so are its bits.
    pub(crate) fn solve(&self, b: &mut [f64], m: usize) {
        if m <= SOLVE_GROUP {
            crate::math::simd::dispatch(Solve { lu: self, b, m });
            return;
        }
        let n = self.n;
        let groups: Vec<(usize, Vec<f64>)> = (0..m)
            .step_by(SOLVE_GROUP)
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|c0| {
                let g = SOLVE_GROUP.min(m - c0);
                let mut part: Vec<f64> = (0..n).flat_map(|i| b[i * m + c0..i * m + c0 + g].iter().copied()).collect();
                crate::math::simd::dispatch(Solve { lu: self, b: &mut part, m: g });
                (c0, part)
            })
            .collect();
        for (c0, part) in groups {
            let g = SOLVE_GROUP.min(m - c0);
            for (i, row) in part.chunks_exact(g).enumerate() {
                b[i * m + c0..i * m + c0 + g].copy_from_slice(row);
            }
        }
    }

    #[inline(always)]
    fn solve_here(&self, b: &mut [f64], m: usize) {
        let n = self.n;
        debug_assert_eq!(b.len(), n * m);
        let mut x = vec![0.0; n * m];
        for (i, &p) in self.perm.iter().enumerate() {
            x[i * m..(i + 1) * m].copy_from_slice(&b[p * m..(p + 1) * m]);
        }
        // L y = P b, then U x = y, each entry's terms in the order of k.
        for i in 0..n {
            let (done, rest) = x.split_at_mut(i * m);
            let xi = &mut rest[..m];
            for (k, &l) in self.a[i * n..i * n + i].iter().enumerate() {
                for (v, &y) in xi.iter_mut().zip(&done[k * m..(k + 1) * m]) {
                    *v = (-l).mul_add(y, *v);
                }
            }
        }
        for i in (0..n).rev() {
            let (head, tail) = x.split_at_mut((i + 1) * m);
            let xi = &mut head[i * m..];
            for (k, &u) in self.a[i * n + i + 1..(i + 1) * n].iter().enumerate() {
                for (v, &y) in xi.iter_mut().zip(&tail[k * m..(k + 1) * m]) {
                    *v = (-u).mul_add(y, *v);
                }
            }
            let d = self.a[i * n + i];
            for v in xi.iter_mut() {
                *v /= d;
            }
        }
        b.copy_from_slice(&x);
    }
}

crate::math::simd::kernel!(
    /// [`Lu::solve`], compiled for the CPU.
    Solve<'a> { lu: &'a Lu, b: &'a mut [f64], m: usize } => lu.solve_here(b, m)
);

/// Where entry (p, c) of the panel's rows of U (c counted from the panel's
/// end) is in their packed copy: blocks of [`TILE_COLS`] columns, each block
/// row-major (so a tile's row of U is contiguous).
#[inline(always)]
fn packed(c: usize, p: usize, kb: usize) -> usize {
    (c / TILE_COLS) * TILE_COLS * kb + p * TILE_COLS + c % TILE_COLS
}

/// Factors columns k0..k0 + kb over rows k0..n: a pivot per column, rows
/// swapped whole, the multipliers stored, the panel's columns updated.
fn factor_panel(a: &mut [f64], n: usize, k0: usize, kb: usize, perm: &mut [usize]) -> Result<(), Singular> {
    for j in k0..k0 + kb {
        let (mut p, mut best) = (j, a[j * n + j].abs());
        for i in j + 1..n {
            let v = a[i * n + j].abs();
            if v > best {
                (p, best) = (i, v);
            }
        }
        if best == 0.0 || !best.is_finite() {
            return Err(Singular { column: j });
        }
        if p != j {
            let (top, bottom) = a.split_at_mut(p * n);
            top[j * n..(j + 1) * n].swap_with_slice(&mut bottom[..n]);
            perm.swap(j, p);
        }
        let (top, rest) = a.split_at_mut((j + 1) * n);
        let pivot_row = &top[j * n..(j + 1) * n];
        let pivot = pivot_row[j];
        let u = &pivot_row[j + 1..k0 + kb];
        if rest.len() >= 256 * n {
            rest.par_chunks_mut(256 * n).for_each(|rows| {
                crate::math::simd::dispatch(PanelRows { rows, n, j, pivot, u });
            });
        } else {
            crate::math::simd::dispatch(PanelRows { rows: rest, n, j, pivot, u });
        }
    }
    Ok(())
}

crate::math::simd::kernel!(
    /// [`panel_rows`], compiled for the CPU.
    PanelRows<'a> { rows: &'a mut [f64], n: usize, j: usize, pivot: f64, u: &'a [f64] } =>
        panel_rows(rows, n, j, pivot, u)
);

/// Column j's multipliers of some whole rows, and their update of the
/// panel's columns right of j (the pivot row's entries there are `u`).
#[inline(always)]
fn panel_rows(rows: &mut [f64], n: usize, j: usize, pivot: f64, u: &[f64]) {
    for row in rows.chunks_exact_mut(n) {
        let l = row[j] / pivot;
        row[j] = l;
        for (v, &y) in row[j + 1..j + 1 + u.len()].iter_mut().zip(u) {
            *v = (-l).mul_add(y, *v);
        }
    }
}

/// The panel's rows of U right of it: L11⁻¹ A12, packed ([`packed`]), in
/// parallel over blocks of columns.
fn solve_panel_rows(a: &[f64], n: usize, k0: usize, kb: usize) -> Vec<f64> {
    let w = n - k0 - kb;
    let blocks = w.div_ceil(TILE_COLS);
    let mut u = vec![0.0; blocks * TILE_COLS * kb];
    u.par_chunks_mut(TILE_COLS * kb).enumerate().for_each(|(b, block)| {
        crate::math::simd::dispatch(PanelBlock {
            a,
            block,
            n,
            k0,
            kb,
            c0: b * TILE_COLS,
            cw: TILE_COLS.min(w - b * TILE_COLS),
        });
    });
    u
}

crate::math::simd::kernel!(
    /// [`panel_block`], compiled for the CPU.
    PanelBlock<'a> { a: &'a [f64], block: &'a mut [f64], n: usize, k0: usize, kb: usize, c0: usize, cw: usize } =>
        panel_block(a, block, n, k0, kb, c0, cw)
);

/// One block of [`TILE_COLS`] columns of the panel's rows of U, packed.
#[inline(always)]
fn panel_block(a: &[f64], block: &mut [f64], n: usize, k0: usize, kb: usize, c0: usize, cw: usize) {
    for p in 0..kb {
        let src = &a[(k0 + p) * n + k0 + kb + c0..][..cw];
        let (done, row) = block.split_at_mut(p * TILE_COLS);
        let row = &mut row[..cw];
        row.copy_from_slice(src);
        for (q, &l) in a[(k0 + p) * n + k0..(k0 + p) * n + k0 + p].iter().enumerate() {
            for (v, &y) in row.iter_mut().zip(&done[q * TILE_COLS..q * TILE_COLS + cw]) {
                *v = (-l).mul_add(y, *v);
            }
        }
    }
}

/// A₂₂ ← A₂₂ − L₂₁ U₁₂ below and right of the panel, in parallel over
/// blocks of rows, a register tile at a time.
fn update_trailing(a: &mut [f64], n: usize, k0: usize, kb: usize, u: &[f64]) {
    let start = (k0 + kb) * n;
    a[start..].par_chunks_mut(TASK_ROWS * n).for_each(|rows| {
        crate::math::simd::dispatch(Trailing { rows, n, k0, kb, u });
    });
}

crate::math::simd::kernel!(
    /// [`trailing_rows`], compiled for the CPU.
    Trailing<'a> { rows: &'a mut [f64], n: usize, k0: usize, kb: usize, u: &'a [f64] } =>
        trailing_rows(rows, n, k0, kb, u)
);

/// The trailing update of some whole rows.
#[inline(always)]
fn trailing_rows(rows: &mut [f64], n: usize, k0: usize, kb: usize, u: &[f64]) {
    let w = n - k0 - kb;
    for group in rows.chunks_mut(TILE_ROWS * n) {
        let r = group.len() / n;
        let mut split: [&mut [f64]; TILE_ROWS] = Default::default();
        let mut rest = group;
        for s in split.iter_mut().take(r) {
            let (row, tail) = rest.split_at_mut(n);
            *s = row;
            rest = tail;
        }
        let mut c0 = 0;
        while c0 < w {
            let block = &u[(c0 / TILE_COLS) * TILE_COLS * kb..][..TILE_COLS * kb];
            if r == TILE_ROWS && w - c0 >= TILE_COLS {
                tile(&mut split, k0, kb, c0, block);
            } else {
                edge(&mut split[..r], k0, kb, c0, TILE_COLS.min(w - c0), block);
            }
            c0 += TILE_COLS;
        }
    }
}

/// A full tile: [`TILE_ROWS`] × [`TILE_COLS`] entries accumulated in
/// registers over the panel's columns, in their order.
#[inline(always)]
fn tile(rows: &mut [&mut [f64]; TILE_ROWS], k0: usize, kb: usize, c0: usize, block: &[f64]) {
    let at = k0 + kb + c0;
    let load = |row: &[f64]| -> [f64; TILE_COLS] {
        let mut a = [0.0; TILE_COLS];
        a.copy_from_slice(&row[at..at + TILE_COLS]);
        a
    };
    let (mut a0, mut a1, mut a2, mut a3) = (load(rows[0]), load(rows[1]), load(rows[2]), load(rows[3]));
    let (l0, l1, l2, l3) = (&rows[0][k0..k0 + kb], &rows[1][k0..k0 + kb], &rows[2][k0..k0 + kb], &rows[3][k0..k0 + kb]);
    for (p, u) in block.chunks_exact(TILE_COLS).take(kb).enumerate() {
        let (m0, m1, m2, m3) = (-l0[p], -l1[p], -l2[p], -l3[p]);
        for c in 0..TILE_COLS {
            a0[c] = m0.mul_add(u[c], a0[c]);
            a1[c] = m1.mul_add(u[c], a1[c]);
            a2[c] = m2.mul_add(u[c], a2[c]);
            a3[c] = m3.mul_add(u[c], a3[c]);
        }
    }
    for (row, a) in rows.iter_mut().zip([a0, a1, a2, a3]) {
        row[at..at + TILE_COLS].copy_from_slice(&a);
    }
}

/// A partial tile at the matrix's edge: the same operations in the same order.
#[inline(always)]
fn edge(rows: &mut [&mut [f64]], k0: usize, kb: usize, c0: usize, cw: usize, block: &[f64]) {
    let at = k0 + kb + c0;
    for row in rows.iter_mut() {
        let (left, right) = row.split_at_mut(at);
        let out = &mut right[..cw];
        for p in 0..kb {
            let l = -left[k0 + p];
            for (v, &y) in out.iter_mut().zip(&block[p * TILE_COLS..p * TILE_COLS + cw]) {
                *v = l.mul_add(y, *v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook unblocked LU with partial pivoting and fused updates.
    fn reference(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<usize>) {
        let mut perm: Vec<usize> = (0..n).collect();
        for j in 0..n {
            let mut p = j;
            for i in j + 1..n {
                if a[i * n + j].abs() > a[p * n + j].abs() {
                    p = i;
                }
            }
            for c in 0..n {
                a.swap(j * n + c, p * n + c);
            }
            perm.swap(j, p);
            for i in j + 1..n {
                let l = a[i * n + j] / a[j * n + j];
                a[i * n + j] = l;
                for c in j + 1..n {
                    a[i * n + c] = (-l).mul_add(a[j * n + c], a[i * n + c]);
                }
            }
        }
        (a, perm)
    }

    fn matrix(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n * n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
            })
            .collect()
    }

    /// Blocked, parallel and tiled, the factors are the textbook algorithm's
    /// to the bit, across sizes that leave partial panels and tiles.
    #[test]
    fn the_blocked_factors_are_the_unblocked_ones_bit_for_bit() {
        for n in [1, 2, 5, 33, 64, 65, 130, 200, 257] {
            let a = matrix(n, n as u64);
            let lu = Lu::new(a.clone(), n).expect("regular");
            let (want, perm) = reference(a, n);
            assert_eq!(lu.perm, perm, "{n}");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&lu.a), bits(&want), "{n}");
        }
    }

    /// The same bits on every SIMD path, and the solve's residual is round-off.
    #[test]
    fn solves_to_round_off_with_the_same_bits_at_the_baseline() {
        let n = 150;
        let a = matrix(n, 7);
        let lu = Lu::new(a.clone(), n).expect("regular");
        let base = crate::math::simd::at_baseline(|| Lu::new(a.clone(), n)).expect("regular");
        assert_eq!(
            lu.a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            base.a.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        let x: Vec<f64> = (0..n * 3).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut b = vec![0.0; n * 3];
        for i in 0..n {
            for k in 0..n {
                for c in 0..3 {
                    b[i * 3 + c] += a[i * n + k] * x[k * 3 + c];
                }
            }
        }
        lu.solve(&mut b, 3);
        let err = b.iter().zip(&x).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
        assert!(err < 1e-10, "{err}");
        // 40 right-hand sides, solved in parallel groups: each column's bits
        // are those of its own solve.
        let m = 40;
        let many: Vec<f64> = (0..n * m).map(|i| (i as f64 * 0.11).cos()).collect();
        let mut all = many.clone();
        lu.solve(&mut all, m);
        for c in [0, 15, 16, 39] {
            let mut one: Vec<f64> = (0..n).map(|i| many[i * m + c]).collect();
            lu.solve(&mut one, 1);
            assert!((0..n).all(|i| one[i].to_bits() == all[i * m + c].to_bits()), "column {c}");
        }
    }

    #[test]
    fn a_singular_matrix_names_its_column() {
        // Two equal rows (coincident control points): they stay equal
        // through the elimination, and their difference is exactly 0.
        let mut a = matrix(70, 3);
        let row: Vec<f64> = a[5 * 70..6 * 70].to_vec();
        a[66 * 70..67 * 70].copy_from_slice(&row);
        let r = Lu::new(a, 70);
        assert!(matches!(r, Err(Singular { .. })), "{r:?}");
        assert_eq!(Lu::new(vec![0.0; 4], 2).err(), Some(Singular { column: 0 }));
    }
}
