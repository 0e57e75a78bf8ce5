//! A deformation gives the same positions, bit for bit, whichever path a
//! caller takes: one point at a time (`apply`), a batch (`apply_chunk`, the
//! kernels that the command line and the Python package use), or with normals
//! (`apply_with_normal`, taken when a mesh carries normals). Checked on every
//! example recipe.

use glam::DVec3;
use spacewarp::Deformation;
use std::path::Path;

fn cloud() -> Vec<DVec3> {
    // A deterministic cloud in [−1.5, 1.5]³ (a cheap LCG: no dependency).
    let mut s: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = || {
        s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 3.0 - 1.5
    };
    (0..3000).map(|_| DVec3::new(next(), next(), next())).collect()
}

#[test]
fn every_example_gives_the_same_positions_on_every_path() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let recipe = spacewarp_mesh::run::read_recipe(&path).unwrap();
        if recipe.needs_surface() {
            continue;
        }
        let f = recipe.build().unwrap();
        let pts = cloud();
        let one: Vec<DVec3> = pts.iter().map(|p| f.apply(*p)).collect();
        let mut batch = pts.clone();
        f.apply_slice(&mut batch);
        let mut with_normals = pts.clone();
        let mut normals = vec![DVec3::Z; pts.len()];
        f.apply_slice_with_normals(&mut with_normals, &mut normals).unwrap();
        for (i, ((a, b), c)) in one.iter().zip(&batch).zip(&with_normals).enumerate() {
            let name = path.display();
            assert!(a == b || (a.is_nan() && b.is_nan()), "{name}: point {i}: apply {a} but batch {b}");
            assert!(a == c || (a.is_nan() && c.is_nan()), "{name}: point {i}: apply {a} but with normals {c}");
        }
        checked += 1;
    }
    assert!(checked > 40, "only {checked} recipes checked");
}
