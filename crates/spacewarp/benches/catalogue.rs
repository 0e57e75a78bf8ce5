//! Throughput of every space kind of the registry on 10⁵ points of [-1, 1]³,
//! each through its example recipe (`examples/recipes/KIND.toml`, else the
//! first example that uses the kind), construction apart: the list is the
//! registry itself, so a new kind is timed here with no edit. The family
//! benchmarks (`point`, `lattice`, `blend`, `curve`) time chosen cases more
//! closely. Surface kinds (SFD, smoothing) move a mesh's vertices, not
//! points, and are timed by `spacewarp apply` on a mesh instead.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use glam::DVec3;
use spacewarp::recipe::{Recipe, CATALOGUE};
use spacewarp::Deformation;
use std::path::Path;

const N: usize = 100_000;

/// The example recipe that shows `kind`, with its `.prm` files read (mesh tools cannot be, here).
fn example(kind: &str) -> Option<(String, Recipe)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes");
    let mut files: Vec<_> = std::fs::read_dir(&dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.sort_by_key(|p| (p.file_stem().is_none_or(|s| s != kind), p.clone()));
    files.into_iter().filter(|p| p.extension().is_some_and(|e| e == "toml")).find_map(|p| {
        let mut recipe = Recipe::from_toml(&std::fs::read_to_string(&p).ok()?).ok()?;
        if !recipe.deform.iter().any(|s| s.uses(kind)) {
            return None;
        }
        recipe
            .load_files(
                |file| Err(format!("{file}: meshes are not read here")),
                |file| std::fs::read_to_string(dir.join(file)).map_err(|e| e.to_string()),
            )
            .ok()?;
        Some((p.file_stem()?.to_string_lossy().to_string(), recipe))
    })
}

fn bench(c: &mut Criterion) {
    let src = spacewarp::testing::cloud(N, DVec3::ZERO, 1.0);
    let mut group = c.benchmark_group("catalogue");
    group
        .throughput(Throughput::Elements(N as u64))
        .sample_size(10)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(1));
    for kind in CATALOGUE {
        let Some((stem, recipe)) = example(kind.name) else {
            eprintln!("catalogue: no example recipe of `{}` can be read here; not timed", kind.name);
            continue;
        };
        if recipe.needs_surface() {
            continue;
        }
        let Ok(f) = recipe.build() else {
            eprintln!("catalogue: examples/recipes/{stem}.toml does not build; not timed");
            continue;
        };
        group.bench_function(format!("{}/{stem}", kind.name), |b| {
            b.iter_batched_ref(|| src.clone(), |p| f.apply_slice(p), BatchSize::LargeInput);
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
