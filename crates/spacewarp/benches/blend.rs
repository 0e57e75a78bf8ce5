//! scodef (survey §2.5.2): 50 constraints on 10⁵ points, the solve of eq. 42
//! included, as PyGeM's RBF is timed (0.15 s here for 50 control points on 10⁵
//! points with a Gaussian kernel). Two cases: radii of 1 (every constraint
//! reaches most points, as a global RBF does) and 0.3 (local edits). Then 10
//! wires on 10⁵ points of the unit sphere; DFFD with 100 control points on
//! 10⁵ points, C0 and C1, the Voronoi cells' construction apart. Last, RBF
//! construction at scale: the dense solve (thin plate) of 2 000 and 4 000
//! control points, and the sparse one of the compact kernel (10⁵ control
//! points, radius 0.05: about 50 neighbours each).
#![allow(clippy::disallowed_methods)] // inputs and references by the platform's libm
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use glam::DVec3;
use spacewarp::blend::Scodef;
use spacewarp::blend::{Continuity, Dffd, Gradients};
use spacewarp::blend::{Wire, WireBlending, Wires};
use spacewarp::curve::{Curve, CurveKind};
use spacewarp::Deformation;

const N: usize = 100_000;

fn constraints(radius: f64) -> Vec<(DVec3, DVec3, f64)> {
    (0..50)
        .map(|i| {
            let t = f64::from(i);
            let p = DVec3::new((t * 1.3).sin(), (t * 0.7).cos(), (t * 2.1).sin()).normalize_or(DVec3::Z);
            (p, DVec3::new((t * 0.5).cos(), (t * 1.9).sin(), (t * 0.3).cos()) * 0.05, radius)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let src = spacewarp::testing::cloud(N, DVec3::ZERO, 1.0);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().ok();
    let mut group = c.benchmark_group("blend");
    group
        .throughput(Throughput::Elements(N as u64))
        .sample_size(20)
        .warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(2));
    for radius in [1.0, 0.3] {
        let cs = constraints(radius);
        let name = format!("scodef-50-constraints-r{radius}");
        if let Some(pool) = &one {
            group.bench_function(format!("{name}/1-thread"), |b| {
                b.iter_batched_ref(
                    || src.clone(),
                    |p| {
                        pool.install(|| {
                            if let Ok(f) = Scodef::new(&cs) {
                                f.apply_slice(p);
                            }
                        });
                    },
                    BatchSize::LargeInput,
                );
            });
        }
        group.bench_function(format!("{name}/all-threads"), |b| {
            b.iter_batched_ref(
                || src.clone(),
                |p| {
                    if let Ok(f) = Scodef::new(&cs) {
                        f.apply_slice(p);
                    }
                },
                BatchSize::LargeInput,
            );
        });
    }
    // Wires: 10 Catmull–Rom wires of 6 points over the sphere, radius 0.35, on 10⁵ vertices of it.
    let sphere: Vec<DVec3> = src.iter().map(|p| p.normalize_or(DVec3::Z)).collect();
    let wires: Vec<Wire> = (0..10)
        .filter_map(|i| {
            let a = f64::from(i) / 10.0 * std::f64::consts::TAU;
            let axis = DVec3::new(a.cos(), a.sin(), 0.3).normalize();
            let side = axis.any_orthonormal_vector();
            let pts: Vec<DVec3> = (0..6)
                .map(|k| {
                    let t = (f64::from(k) / 5.0 - 0.5) * 1.2;
                    (axis * t.cos() + side * t.sin()).normalize()
                })
                .collect();
            let moved: Vec<DVec3> = pts.iter().map(|p| *p * 1.15).collect();
            let r = Curve::new(pts, CurveKind::CatmullRom).ok()?;
            let w = Curve::new(moved, CurveKind::CatmullRom).ok()?;
            Wire::new(r, w, 1.0, 0.35).ok()
        })
        .collect();
    if let Ok(w) = Wires::new(wires, WireBlending::Influence { m: 2.0 }) {
        if let Some(pool) = &one {
            group.bench_function("wires-10/1-thread", |b| {
                b.iter_batched_ref(|| sphere.clone(), |p| pool.install(|| w.apply_slice(p)), BatchSize::LargeInput);
            });
        }
        group.bench_function("wires-10/all-threads", |b| {
            b.iter_batched_ref(|| sphere.clone(), |p| w.apply_slice(p), BatchSize::LargeInput);
        });
    }
    // DFFD: 100 control points scattered in the unit cube, every one moved.
    let controls = spacewarp::testing::cloud(101, DVec3::ZERO, 1.0).split_off(1);
    let vectors: Vec<DVec3> = controls.iter().map(|p| DVec3::new(p.y, -p.x, p.z * p.z) * 0.1).collect();
    group.bench_function("dffd-100-build", |b| {
        b.iter(|| Dffd::new(&controls, &vectors, Continuity::C1, Gradients::Estimated, None).map(|d| d.frame()));
    });
    for (name, continuity) in [("c0", Continuity::C0), ("c1", Continuity::C1)] {
        let Ok(d) = Dffd::new(&controls, &vectors, continuity, Gradients::Estimated, None) else {
            continue;
        };
        if let Some(pool) = &one {
            group.bench_function(format!("dffd-100-{name}/1-thread"), |b| {
                b.iter_batched_ref(|| src.clone(), |p| pool.install(|| d.apply_slice(p)), BatchSize::LargeInput);
            });
        }
        group.bench_function(format!("dffd-100-{name}/all-threads"), |b| {
            b.iter_batched_ref(|| src.clone(), |p| d.apply_slice(p), BatchSize::LargeInput);
        });
    }
    group.finish();
}

/// `n` control points spread through the unit cube and a smooth motion.
fn controls(n: usize) -> (Vec<DVec3>, Vec<DVec3>) {
    let x = spacewarp::testing::cloud(n, DVec3::splat(0.5), 0.5);
    let y = x.iter().map(|p| *p + DVec3::new(0.05 * (3.0 * p.y).sin(), 0.02 * p.x * p.z, -0.03 * p.x)).collect();
    (x, y)
}

fn rbf_solve(c: &mut Criterion) {
    use spacewarp::blend::{Rbf, RbfKernel};
    let mut group = c.benchmark_group("rbf-solve");
    group.sample_size(10).warm_up_time(std::time::Duration::from_secs(1));
    for n in [2000, 4000] {
        let (x, y) = controls(n);
        group.bench_function(format!("dense-thin-plate-{n}"), |b| {
            b.iter(|| Rbf::new(&x, &y, RbfKernel::ThinPlate { k: 2.0 }, 0.5).map(|r| r.affine()));
        });
    }
    let (x, y) = controls(100_000);
    group.bench_function("sparse-wendland-100000", |b| {
        b.iter(|| Rbf::new(&x, &y, RbfKernel::BeckertWendland, 0.05).map(|r| r.affine()));
    });
    group.finish();
}

criterion_group!(benches, bench, rbf_solve);
criterion_main!(benches);
