//! One adaptive sweeper gesture (a ball pulled out of the surface, with splits
//! and collapses between its steps) on a 10⁵- and a 10⁶-vertex sphere
//! (latitude–longitude spheres of 316² and 1000² vertices), L_max = 1.5 × the
//! mean edge length.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use glam::DVec3;
use spacewarp::blend::Sweeper;
use spacewarp::math::screw::AffineLog;
use spacewarp::tool::{Field, Tool};
use spacewarp_mesh::adaptive::{AdaptiveMesh, AdaptiveParams};
use spacewarp_mesh::{measure, primitives};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("adaptive");
    group.sample_size(10);
    for (name, n) in [("sphere_1e5", 316), ("sphere_1e6", 1000)] {
        let sphere = primitives::uv_sphere(1.0, n, n);
        let mean = measure::edge_lengths(&sphere).map_or(0.0, |e| e.1);
        let Ok(surface) = AdaptiveMesh::new(&sphere, AdaptiveParams::new(1.5 * mean)) else { continue };
        let field = Field::new(Tool::ball(DVec3::new(1.0, 0.0, 0.0), 0.05).unwrap(), 0.1).unwrap();
        let Ok(gesture) = Sweeper::new(field, AffineLog::translation(DVec3::new(0.3, 0.0, 0.0)), None, false) else {
            continue;
        };
        let stats = surface.clone().deform(&gesture);
        eprintln!("{name}: {} vertices, {stats:?}", sphere.vertex_count());
        group.bench_function(name, |b| {
            b.iter_batched_ref(|| surface.clone(), |s| s.deform(&gesture), BatchSize::LargeInput)
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
