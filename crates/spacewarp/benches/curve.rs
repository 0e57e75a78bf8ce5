//! Curve and surface controls (survey §2.2–2.3) on 10⁶ points: Chang–Rockwood
//! with 5 knots (both recursions), blendeforming with 8 height points, axial
//! deformation along a curved axis and along a 480-triangle surface, the
//! skeleton-driven lattice's frame map;
//! the skeleton simulation per frame; SOFFD with a driver of about 500
//! patches, registration and deformation apart, on 10⁵ points.
#![allow(clippy::disallowed_methods)] // inputs and references by the platform's libm
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use glam::DVec3;
use spacewarp::curve::{Amplitude, Blendeform, HeightPoint, Profile, Streamlines};
use spacewarp::curve::{Axial, FrameMethod};
use spacewarp::curve::{Bone, Material, SkeletonLattice};
use spacewarp::curve::{ChangRockwood, KnotFrame, Recursion};
use spacewarp::curve::{Curve, CurveKind};
use spacewarp::math::rotation::about_axis;
use spacewarp::math::screw::Affine;
use spacewarp::surface::SurfaceAxial;
use spacewarp::surface::{ControlSurface, Soffd};
use spacewarp::Deformation;

const N: usize = 1_000_000;

/// A UV sphere of 2·lon·(lat − 1) triangles.
fn sphere(lat: u32, lon: u32) -> ControlSurface {
    let (v, f) = spacewarp::testing::uv_sphere(lat, lon);
    ControlSurface::new(v, f).expect("a valid sphere")
}

fn bench(c: &mut Criterion) {
    let src = spacewarp::testing::cloud(N, DVec3::new(0.0, 0.0, 0.5), 0.5);
    let mut group = c.benchmark_group("curve");
    group
        .throughput(Throughput::Elements(N as u64))
        .sample_size(10)
        .warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(3));
    let frames: Vec<KnotFrame> = (0..5)
        .map(|i| {
            let z = f64::from(i) / 4.0;
            let r = about_axis(DVec3::new(0.3, 1.0, 0.2).normalize(), 0.4 * z);
            KnotFrame { center: DVec3::new(0.3 * z * z, 0.0, z), u: r * DVec3::X, v: r * DVec3::Y }
        })
        .collect();
    for (name, recursion) in [("points", Recursion::Points), ("rigid-maps", Recursion::RigidMaps)] {
        if let Ok(f) = ChangRockwood::new(0.0, 1.0, &frames, recursion) {
            group.bench_function(format!("chang-rockwood-5-knots-{name}"), |b| {
                b.iter_batched_ref(|| src.clone(), |p| f.apply_slice(p), BatchSize::LargeInput);
            });
        }
    }
    let points: Vec<HeightPoint> = (0..8)
        .map(|i| {
            let t = f64::from(i);
            HeightPoint { center: [(t * 1.3).sin() * 0.4, (t * 0.7).cos() * 0.4], height: 0.04, radius: 0.3 }
        })
        .collect();
    if let Ok(f) =
        Blendeform::new(Amplitude::Points(points), Profile::Quartic, Streamlines::Parallel, [0.0, 1.0], false)
    {
        group.bench_function("blendeform-8-points", |b| {
            b.iter_batched_ref(|| src.clone(), |p| f.apply_slice(p), BatchSize::LargeInput);
        });
    }
    // Axial: a curved B-spline axis of 5 points through the cloud and a deformed copy.
    let reference: Vec<DVec3> =
        (0..5).map(|k| DVec3::new(0.1 * (f64::from(k) * 0.8).sin(), 0.0, f64::from(k) / 4.0)).collect();
    let deformed: Vec<DVec3> = reference.iter().map(|p| *p + DVec3::new(0.3 * p.z * p.z, 0.1 * p.z, 0.0)).collect();
    if let (Ok(r), Ok(d)) = (Curve::new(reference, CurveKind::BSpline), Curve::new(deformed, CurveKind::BSpline)) {
        if let Ok(f) = Axial::new(r, d, FrameMethod::DoubleReflection, None, None, None) {
            group.bench_function("axial-bspline-5-points", |b| {
                b.iter_batched_ref(|| src.clone(), |p| f.apply_slice(p), BatchSize::LargeInput);
            });
        }
    }
    // Axial along a surface: the 480-triangle sphere of radius 1 (around the cloud's box) inflated at its top.
    let sph = sphere(13, 20);
    let inflated: Vec<DVec3> = sph.vertices().iter().map(|v| *v * (1.0 + 0.2 * v.z.max(0.0))).collect();
    if let Ok(f) = SurfaceAxial::new(sph.clone(), inflated, None) {
        group.bench_function("surface-axial-480-triangles", |b| {
            b.iter_batched_ref(|| src.clone(), |p| f.apply_slice(p), BatchSize::LargeInput);
        });
    }
    // Skeleton: two bones in a 0.1-cell lattice over the unit box, 10 frames bending the elbow.
    let bones = [
        Bone { head: DVec3::new(0.5, 0.5, 0.0), tail: DVec3::new(0.5, 0.5, 0.5) },
        Bone { head: DVec3::new(0.5, 0.5, 0.5), tail: DVec3::new(0.5, 0.5, 1.0) },
    ];
    let bounds = spacewarp::Aabb::new(DVec3::ZERO, DVec3::ONE);
    let poses: Vec<Vec<Affine>> = (1..=10)
        .map(|k| {
            let r = about_axis(DVec3::Y, 0.08 * f64::from(k));
            let elbow = DVec3::new(0.5, 0.5, 0.5);
            vec![Affine::IDENTITY, Affine { linear: r, translation: elbow - r * elbow }]
        })
        .collect();
    let skeleton = SkeletonLattice::new(&bones, bounds, 0.1, 0.08, Material::default()).ok();
    if let Some(lattice) = &skeleton {
        println!("skeleton: {} lattice nodes", lattice.rest().len());
        if let Ok(anim) = lattice.clone().simulate(&poses, 1.0 / 30.0, 4) {
            if let Ok(f) = anim.deformation(10) {
                group.bench_function("skeleton-frame-map", |b| {
                    b.iter_batched_ref(|| src.clone(), |p| f.apply_slice(p), BatchSize::LargeInput);
                });
            }
        }
    }
    group.finish();
    if let Some(lattice) = &skeleton {
        let mut g = c.benchmark_group("skeleton");
        g.sample_size(10).throughput(Throughput::Elements(10));
        g.bench_function("simulate-10-frames-4-substeps", |b| {
            b.iter(|| lattice.clone().simulate(&poses, 1.0 / 30.0, 4).map(|a| a.frame_count()))
        });
        g.finish();
    }

    // SOFFD: 10⁵ points inside a sphere of 2·20·(13 − 1) = 480 patches.
    let n = 100_000;
    let pts = spacewarp::testing::cloud(n, DVec3::ZERO, 0.9);
    let surface = sphere(13, 20);
    let mut group = c.benchmark_group("soffd");
    group.throughput(Throughput::Elements(n as u64)).sample_size(10);
    if let Ok(f) = Soffd::new(surface.clone(), 4.0, 0.2) {
        let pose: Vec<DVec3> = surface.vertices().iter().map(|v| *v + DVec3::Z * (0.3 * v.z.max(0.0))).collect();
        if let (Ok(posed), Ok(reg)) = (f.with_driver(pose), f.register(&pts, 1e-3, 32)) {
            println!("soffd: {} patches, {:.1} kept per point", surface.faces().len(), reg.mean_patches());
            group.bench_function("register-480-patches", |b| b.iter(|| f.register(&pts, 1e-3, 32).map(|r| r.len())));
            let mut out = Vec::new();
            group.bench_function("deform-480-patches", |b| b.iter(|| reg.deform(&posed, &mut out)));
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
