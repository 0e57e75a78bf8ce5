//! The EFFD example (`examples/recipes/effd.toml`: nine cells hugging a
//! sphere's top, so none is a box) on dense samples of the space about it:
//! every result finite, every point outside the cells unchanged bit for bit,
//! and "outside" checked independently of the lattice's own search.
//!
//! `SPACEWARP_AUDIT_POINTS=1000000 cargo test --release -p spacewarp --test
//! effd_example` checks 10⁶ points; the default is 20 000.

use glam::{DMat3, DVec3};
use spacewarp::recipe::{Recipe, Spec};
use spacewarp::{Deformation, Effd};

fn example() -> Effd {
    let recipe = Recipe::from_toml(include_str!("../../../examples/recipes/effd.toml")).unwrap();
    let [Spec::Effd(spec)] = recipe.deform.as_slice() else { panic!("the example is one effd entry") };
    spec.technique().unwrap()
}

/// The smallest |X(s) − p| over s ∈ [0, 1]³ that a grid of 7³ starts and a
/// plain Gauss–Newton descent from the best of them (clamped to the cell)
/// find: an independent estimate of p's distance to the cell.
fn distance_to_cell(e: &Effd, cell: usize, p: DVec3) -> f64 {
    let mut best = (f64::INFINITY, DVec3::splat(0.5));
    for n in 0..7 * 7 * 7 {
        let s = DVec3::new(f64::from(n % 7), f64::from((n / 7) % 7), f64::from(n / 49)) / 6.0;
        let r = (e.map(cell, s).0 - p).length();
        if r < best.0 {
            best = (r, s);
        }
    }
    let mut s = best.1;
    for _ in 0..40 {
        let (x, j): (DVec3, DMat3) = e.map(cell, s);
        let step = j.inverse() * (x - p);
        s = (s - step).clamp(DVec3::ZERO, DVec3::ONE);
    }
    best.0.min((e.map(cell, s).0 - p).length())
}

#[test]
fn the_example_is_finite_and_the_identity_outside_its_cells() {
    let e = example();
    // Cell c stands on the square (c % 3, c / 3) of side 0.5 from (−0.75, −0.75).
    let below = |c: usize, p: DVec3| {
        let (x0, y0) = (-0.75 + 0.5 * (c % 3) as f64, -0.75 + 0.5 * (c / 3) as f64);
        (x0 - 0.05..x0 + 0.55).contains(&p.x) && (y0 - 0.05..y0 + 0.55).contains(&p.y)
    };
    let (mut inside, mut outside_near) = (0, 0);
    let n: usize = std::env::var("SPACEWARP_AUDIT_POINTS").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000);
    for p in spacewarp::testing::cloud(n, DVec3::ZERO, 1.2) {
        let f = e.apply(p);
        assert!(f.is_finite(), "{p:?} went to {f:?}");
        assert!(e.jacobian(p).is_finite(), "J at {p:?}");
        match e.locate(p) {
            Some((c, s)) => {
                inside += 1;
                assert!((e.map(c, s).0 - p).length() < 1e-9, "{p:?} placed at {s:?} of cell {c}");
            }
            None => {
                assert_eq!(f.to_array().map(f64::to_bits), p.to_array().map(f64::to_bits), "{p:?} moved");
                // Near the cells: no cell reaches it.
                if p.x.abs() < 0.75 && p.y.abs() < 0.75 && p.z > 0.0 && p.z < 1.2 {
                    outside_near += 1;
                    for c in (0..e.cell_count()).filter(|&c| below(c, p)) {
                        let d = distance_to_cell(&e, c, p);
                        assert!(d > 1e-9, "{p:?} is {d:e} from cell {c}, yet located nowhere");
                    }
                }
            }
        }
    }
    // The samples cover both sides of the curved top.
    assert!(inside > 1000 && outside_near > 300, "{inside} inside, {outside_near} outside near the cells");
}
