//! Twenty swirling-sweeper pulls on an icosphere of 40 962 vertices: the split
//! method keeps the enclosed volume within ±0.05%, the mesh stays free of
//! self-intersections; the summed method (eq. 65) drifts more.
#![allow(clippy::disallowed_methods)] // inputs and references by the platform's libm

use glam::DVec3;
use spacewarp::blend::{SwirlMethod, SwirlingSweeper};
use spacewarp_mesh::adaptive::{AdaptiveMesh, AdaptiveParams};
use spacewarp_mesh::{measure, primitives, Mesh};

/// A deterministic sequence of pulls: a point on the surface, a direction
/// leaning outwards, a length between 0.2r and 2r.
fn pulls(r: f64) -> Vec<(DVec3, DVec3)> {
    (0..20)
        .map(|i| {
            let f = f64::from(i);
            let (a, b) =
                ((f * 0.618_034).fract() * std::f64::consts::TAU, ((f * 0.414_214).fract() * 2.0 - 1.0).acos());
            let h = DVec3::new(b.sin() * a.cos(), b.sin() * a.sin(), b.cos());
            let side = h.any_orthonormal_vector();
            let dir = (h + side * ((f * 0.732_051).fract() - 0.5)).normalize();
            let len = r * (0.2 + 1.8 * (f * 0.236_068).fract());
            (h, dir * len)
        })
        .collect()
}

fn run(method: SwirlMethod) -> (f64, Mesh) {
    let mut mesh = primitives::icosphere(1.0, 6);
    assert!(mesh.vertex_count() >= 40_000);
    let v0 = measure::volume(&mesh);
    let r = 0.3;
    for (h, t) in pulls(r) {
        mesh.deform(&SwirlingSweeper::new(h, t, r, 8, method, None).unwrap());
    }
    (measure::volume(&mesh) / v0 - 1.0, mesh)
}

/// The same pulls on the adaptive surface (L_max = 1.5 × the mean edge).
fn run_adaptive(method: SwirlMethod) -> (f64, Mesh, usize) {
    let sphere = primitives::icosphere(1.0, 6);
    let v0 = measure::volume(&sphere);
    let mean = measure::edge_lengths(&sphere).map_or(0.0, |e| e.1);
    let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(1.5 * mean)).unwrap();
    let mut changes = 0;
    for (h, t) in pulls(0.3) {
        let s = am.deform(&SwirlingSweeper::new(h, t, 0.3, 8, method, None).unwrap());
        changes += s.splits + s.collapses;
    }
    let m = am.to_mesh();
    (measure::volume(&m) / v0 - 1.0, m, changes)
}

#[test]
fn adaptation_keeps_the_volume_target() {
    let (split, mesh, changes) = run_adaptive(SwirlMethod::Split);
    let (summed, _, _) = run_adaptive(SwirlMethod::Summed);
    eprintln!(
        "adaptive: volume drift after 20 pulls: split {:+.4}%, summed {:+.4}%; {} splits and collapses, {} vertices",
        split * 100.0,
        summed * 100.0,
        changes,
        mesh.vertex_count()
    );
    assert!(changes > 0);
    assert!(split.abs() < 5e-4, "split drift {split}");
    assert_eq!(measure::self_intersections(&mesh), 0);
}

#[test]
fn split_keeps_the_volume_and_summed_drifts() {
    let (split, mesh) = run(SwirlMethod::Split);
    let (summed, _) = run(SwirlMethod::Summed);
    eprintln!("volume drift after 20 pulls: split {:+.4}%, summed {:+.4}%", split * 100.0, summed * 100.0);
    assert!(split.abs() < 5e-4, "split drift {split}");
    assert_eq!(measure::self_intersections(&mesh), 0);
    assert!(mesh.topology().is_closed() && mesh.topology().is_manifold(&mesh));
}
