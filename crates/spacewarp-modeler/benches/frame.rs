//! One frame of a grab drag in the modeler, on icospheres of 40 962 and
//! 163 842 vertices: the frame's sweeper on the gesture's adaptive surface,
//! and the display's slots that it changed — what
//! `spacewarp-modeler --replay --bench` times frame by frame. Also the press
//! (the gesture's adaptive surface made from the mesh) and the release (the
//! step recorded with its undo difference).
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use glam::DVec3;
use spacewarp_modeler::gesture::{Brush, FrameMotion};
use spacewarp_modeler::Session;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("modeler");
    group.sample_size(20);
    for level in [6, 7] {
        let Ok(session) = Session::sphere(level, true) else { continue };
        let n = session.mesh().vertex_count();
        let brush = Brush { radius: 0.2, strength: 1.25, ..Brush::default() };
        let top = DVec3::new(0.0, 0.0, 1.0);
        let step = FrameMotion::Translate(DVec3::new(0.008, 0.0, 0.01));
        let started = |s: &Session| {
            let mut s = s.clone_for_bench();
            let _ = s.begin(&brush, top);
            s
        };
        group.bench_function(format!("frame_{n}"), |b| {
            b.iter_batched_ref(
                || started(&session),
                |s| {
                    let _ = s.drag(&brush, step);
                    s.display_mut().take_dirty()
                },
                BatchSize::LargeInput,
            )
        });
        group.bench_function(format!("press_{n}"), |b| {
            b.iter_batched_ref(|| session.clone_for_bench(), |s| s.begin(&brush, top), BatchSize::LargeInput)
        });
        group.bench_function(format!("release_{n}"), |b| {
            b.iter_batched_ref(
                || {
                    let mut s = started(&session);
                    let _ = s.drag(&brush, step);
                    s
                },
                Session::end,
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
