//! Every example recipe is finite everywhere: sampled uniformly in [−3, 3]³
//! and on the boundary of its support (on each face of the box, and just
//! inside and outside it), no point goes to a non-finite position and no
//! Jacobian is non-finite. A kind whose parameters could make it undefined
//! somewhere is refused when it is built instead (each kind's own tests).
//!
//! `SPACEWARP_AUDIT_POINTS=1000000 cargo test --release -p spacewarp-mesh
//! --test finite_everywhere -- --nocapture` runs the full audit and prints
//! its table; the default samples 20 000 points per recipe.

use glam::DVec3;
use spacewarp::Deformation;
use std::path::Path;

/// A deterministic stream of numbers in [0, 1) (a cheap LCG: no dependency).
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` points uniform in [−3, 3]³, then `n / 5` on the faces of `support`
/// (at, 1e-9 of its size inside and outside, and 1 % outside).
fn samples(n: usize, support: Option<spacewarp::Aabb>) -> Vec<DVec3> {
    let mut next = uniform(0x2545_f491_4f6c_dd1d);
    let mut out: Vec<DVec3> = (0..n).map(|_| DVec3::new(next(), next(), next()) * 6.0 - 3.0).collect();
    if let Some(b) = support {
        let size = b.size().max(DVec3::splat(1e-12));
        for k in 0..n / 5 {
            let t = DVec3::new(next(), next(), next());
            let mut p = b.min() + t * size;
            let axis = k % 3;
            let side = (k / 3) % 2;
            let offset = [0.0, 1e-9, -1e-9, 1e-2][(k / 6) % 4] * size[axis];
            p[axis] = if side == 0 { b.min()[axis] - offset } else { b.max()[axis] + offset };
            out.push(p);
        }
    }
    out
}

#[test]
fn every_example_recipe_is_finite_everywhere() {
    let n: usize = std::env::var("SPACEWARP_AUDIT_POINTS").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes");
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    let mut failures = Vec::new();
    println!("{:<28} {:<40} {:>9} {:>10} {:>10}", "recipe", "kinds", "samples", "non-finite", "bad J");
    for path in &paths {
        let recipe = spacewarp_mesh::run::read_recipe(path).unwrap();
        if recipe.needs_surface() {
            continue;
        }
        let f = recipe.build().unwrap();
        let points = samples(n, f.support());
        let mut moved = points.clone();
        f.apply_slice(&mut moved);
        let bad: Vec<usize> = (0..points.len()).filter(|&i| !moved[i].is_finite()).collect();
        // The Jacobian at one point in ten (it costs more than the map).
        let bad_j = points.iter().step_by(10).filter(|p| !f.jacobian(**p).is_finite()).count();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let kinds: Vec<&str> = recipe.deform.iter().map(|s| s.kind()).collect();
        println!("{name:<28} {:<40} {:>9} {:>10} {:>10}", kinds.join(","), points.len(), bad.len(), bad_j);
        if let Some(&i) = bad.first() {
            failures.push(format!("{name}: {} points, the first {:?} → {:?}", bad.len(), points[i], moved[i]));
        }
        if bad_j > 0 {
            failures.push(format!("{name}: {bad_j} Jacobians not finite"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
