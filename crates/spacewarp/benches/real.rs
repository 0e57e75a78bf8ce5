//! What the portable transcendental functions (`spacewarp::math::real`, the
//! libm crate) cost against the platform's (`f64::sin`, …): each on 4096
//! arguments across its usual domain.
#![allow(missing_docs, clippy::disallowed_methods)]

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use spacewarp::math::real;

const N: usize = 4096;

fn args(lo: f64, hi: f64) -> Vec<f64> {
    (0..N).map(|i| lo + (hi - lo) * (i as f64 + 0.5) / N as f64).collect()
}

type Unary = fn(f64) -> f64;

fn unary(c: &mut Criterion) {
    let cases: [(&str, f64, f64, Unary, Unary); 8] = [
        ("sin", -10.0, 10.0, f64::sin, real::sin),
        ("cos", -10.0, 10.0, f64::cos, real::cos),
        ("exp", -20.0, 20.0, f64::exp, real::exp),
        ("ln", 1e-3, 1e3, f64::ln, real::ln),
        ("acos", -1.0, 1.0, f64::acos, real::acos),
        ("asin", -1.0, 1.0, f64::asin, real::asin),
        ("cbrt", -8.0, 8.0, f64::cbrt, real::cbrt),
        ("tanh", -5.0, 5.0, f64::tanh, real::tanh),
    ];
    for (name, lo, hi, platform, portable) in cases {
        let x = args(lo, hi);
        let mut g = c.benchmark_group(format!("real/{name}"));
        g.throughput(Throughput::Elements(N as u64));
        g.bench_function("platform", |b| b.iter(|| x.iter().map(|&v| platform(black_box(v))).sum::<f64>()));
        g.bench_function("portable", |b| b.iter(|| x.iter().map(|&v| portable(black_box(v))).sum::<f64>()));
        g.finish();
    }
}

fn binary(c: &mut Criterion) {
    type Binary = fn(f64, f64) -> f64;
    let cases: [(&str, Binary, Binary); 3] =
        [("powf", f64::powf, real::powf), ("atan2", f64::atan2, real::atan2), ("hypot", f64::hypot, real::hypot)];
    let x = args(0.01, 4.0);
    let y = args(-3.0, 3.0);
    for (name, platform, portable) in cases {
        let mut g = c.benchmark_group(format!("real/{name}"));
        g.throughput(Throughput::Elements(N as u64));
        g.bench_function("platform", |b| {
            b.iter(|| x.iter().zip(&y).map(|(&a, &b)| platform(black_box(a), black_box(b))).sum::<f64>())
        });
        g.bench_function("portable", |b| {
            b.iter(|| x.iter().zip(&y).map(|(&a, &b)| portable(black_box(a), black_box(b))).sum::<f64>())
        });
        g.finish();
    }
    let mut g = c.benchmark_group("real/sin_cos");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("platform", |b| b.iter(|| x.iter().map(|&v| f64::sin_cos(black_box(v)).0).sum::<f64>()));
    g.bench_function("portable", |b| b.iter(|| x.iter().map(|&v| real::sin_cos(black_box(v)).0).sum::<f64>()));
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = unary, binary
}
criterion_main!(benches);
