//! FFD throughput (survey §2.4.1): a 4×4×4 lattice, Bernstein and cubic
//! B-spline, on 10⁶ points all inside the box, one thread and all threads,
//! beside the `gmac_rs` crate's FFD on the same points and the same moved
//! control points.
#![allow(clippy::disallowed_methods)] // inputs and references by the platform's libm
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use glam::DVec3;
use spacewarp::lattice::Basis;
use spacewarp::lattice::{Ffd, LatticeBox};
use spacewarp::Deformation;

const N: usize = 1_000_000;

/// Moved control points: the rest lattice plus a smooth offset.
fn moved(rest: &[DVec3]) -> Vec<DVec3> {
    rest.iter().map(|p| *p + 0.1 * DVec3::new((3.0 * p.y).sin(), (2.0 * p.z).cos(), (p.x * p.y).sin())).collect()
}

fn bench(c: &mut Criterion) {
    let src = spacewarp::testing::cloud(N, DVec3::ZERO, 0.99);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().ok();
    let lattice = LatticeBox::axis_aligned(DVec3::splat(-1.0), DVec3::splat(2.0)).ok();
    let mut group = c.benchmark_group("ffd");
    group
        .throughput(Throughput::Elements(N as u64))
        .sample_size(15)
        .warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(3));
    let Some(lattice) = lattice else { return };
    for (name, basis, n) in [
        ("bernstein-4x4x4", Basis::Bernstein, 4),
        ("bspline3-4x4x4", Basis::BSpline { degree: 3 }, 4),
        ("bspline3-8x8x8", Basis::BSpline { degree: 3 }, 8),
    ] {
        let Ok(bases) = basis.axes([n; 3]) else { continue };
        let Ok(rest) = Ffd::rest(lattice, bases.clone()) else { continue };
        let Ok(f) = Ffd::from_positions(lattice, bases, &moved(&rest.rest_positions())) else { continue };
        if let Some(pool) = &one {
            group.bench_function(format!("{name}/1-thread"), |b| {
                b.iter_batched_ref(|| src.clone(), |p| pool.install(|| f.apply_slice(p)), BatchSize::LargeInput);
            });
        }
        group.bench_function(format!("{name}/all-threads"), |b| {
            b.iter_batched_ref(|| src.clone(), |p| f.apply_slice(p), BatchSize::LargeInput);
        });
    }
    // gmac_rs: a design block of resolution 3 (4×4×4 nodes) over the same box.
    let block = gmac::morph::design_block::DesignBlock::new([2.0; 3], [0.0; 3], [0.0; 3], [3, 3, 3]);
    if let Ok(block) = block {
        let rest: Vec<DVec3> = block.nodes.iter().map(|n| DVec3::from_array(*n)).collect();
        let target: Vec<[f64; 3]> = moved(&rest).iter().map(|p| p.to_array()).collect();
        let pts: Vec<[f64; 3]> = src.iter().map(|p| p.to_array()).collect();
        if let Ok(ffd) = gmac::morph::ffd::FreeFormDeformer::new(block) {
            if let Some(pool) = &one {
                group.bench_function("gmac_rs-bernstein-4x4x4/1-thread", |b| {
                    b.iter(|| pool.install(|| ffd.deform(criterion::black_box(&pts), &target).map(|v| v.len())));
                });
            }
            group.bench_function("gmac_rs-bernstein-4x4x4/all-threads", |b| {
                b.iter(|| ffd.deform(criterion::black_box(&pts), &target).map(|v| v.len()));
            });
        }
    }
    group.finish();
}

/// The design sensitivity of a 4×4×4 Bernstein FFD on 10⁶ points: the weights
/// matrix W (64 entries a point), and the products W·δ and Wᵀ·g without it.
fn sensitivity(c: &mut Criterion) {
    use spacewarp::sensitivity::{jvp, vjp, weights_matrix};
    let src = spacewarp::testing::cloud(N, DVec3::ZERO, 0.99);
    let Ok(lattice) = LatticeBox::axis_aligned(DVec3::splat(-1.0), DVec3::splat(2.0)) else { return };
    let Ok(bases) = Basis::Bernstein.axes([4; 3]) else { return };
    let Ok(rest) = Ffd::rest(lattice, bases.clone()) else { return };
    let Ok(f) = Ffd::from_positions(lattice, bases, &moved(&rest.rest_positions())) else { return };
    let mut group = c.benchmark_group("ffd-sensitivity");
    group
        .throughput(Throughput::Elements(N as u64))
        .sample_size(10)
        .measurement_time(std::time::Duration::from_secs(5));
    group.bench_function("bernstein-4x4x4/matrix", |b| b.iter(|| weights_matrix(&f, &src).values.len()));
    let delta = vec![DVec3::new(0.1, -0.2, 0.3); 64];
    group.bench_function("bernstein-4x4x4/jvp", |b| b.iter(|| jvp(&f, &src, &delta).map(|v| v.len())));
    let g = src.clone();
    group.bench_function("bernstein-4x4x4/vjp", |b| b.iter(|| vjp(&f, &src, &g).map(|v| v.len())));
    group.finish();
}

criterion_group!(benches, bench, sensitivity);
criterion_main!(benches);
