//! `spacewarp bench`: the points per second of the deformation kernels on
//! this machine, beside a plain copy of the same array (the memory's limit).

use super::{read_recipe, Outcome};
use crate::{gallery, out, Failure};
use glam::DVec3;
use spacewarp::recipe::Recipe;
use spacewarp::Deformation;
use std::path::Path;
use std::time::Instant;

/// What `spacewarp bench` times.
#[derive(Debug)]
pub struct BenchArgs<'a> {
    /// One recipe kind, timed on the first example recipe that uses it.
    pub kind: Option<&'a str>,
    /// A recipe file.
    pub recipe: Option<&'a Path>,
    /// A point file whose points are timed instead of the built-in cloud.
    pub input: Option<&'a Path>,
    /// Points of the built-in cloud in [−1, 1]³.
    pub points: usize,
    pub threads: Option<usize>,
    pub json: bool,
}

/// The median of a few runs of `run` (at least 3, more within about a second).
fn median_seconds(mut run: impl FnMut() -> f64) -> f64 {
    median_pairs(|| (run(), 0.0)).0
}

/// The medians of a few runs of `run`, which times two things back to back
/// (at least 3 runs, more within about a second), and the median of their
/// ratios second / first: a ratio of two times taken moments apart moves
/// less with the machine's load than a ratio of medians taken apart.
fn median_pairs(mut run: impl FnMut() -> (f64, f64)) -> (f64, f64, f64) {
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 3 || (times.len() < 15 && start.elapsed().as_secs_f64() < 1.0) {
        times.push(run());
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (
        median(times.iter().map(|t| t.0).collect()),
        median(times.iter().map(|t| t.1).collect()),
        median(times.iter().map(|t| t.1 / t.0).collect()),
    )
}

/// Times the recipe file, the example of a kind, or every example recipe.
pub fn run(a: &BenchArgs) -> Outcome {
    if a.points == 0 {
        return Err(Failure::Input("--points must be at least 1".into()));
    }
    let threads = a.threads.unwrap_or_else(rayon::current_num_threads);
    if threads == 0 {
        return Err(Failure::Input("--threads must be at least 1".into()));
    }
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| Failure::Internal(e.to_string()))?;
    // (name shown, recipe, the kind reported)
    let mut jobs: Vec<(String, Recipe, Option<String>)> = Vec::new();
    match (a.recipe, a.kind) {
        (Some(_), Some(_)) => return Err(Failure::Input("give --recipe or --kind, not both".into())),
        (Some(path), None) => {
            let recipe = read_recipe(path)?;
            if let Some(s) = recipe.deform.iter().find(|s| s.is_surface()) {
                return Err(Failure::Input(format!(
                    "{}: `{}` deforms a surface, not points: time it with `spacewarp apply` on a mesh",
                    path.display(),
                    s.kind()
                )));
            }
            jobs.push((path.display().to_string(), recipe, None));
        }
        (None, Some(k)) => {
            if spacewarp::recipe::kind_info(k).is_none() {
                return Err(Failure::Input(format!(
                    "unknown kind `{k}`: choose one of {}",
                    spacewarp::recipe::KINDS.join(", ")
                )));
            }
            // The recipe named after the kind, else the first gallery entry that uses it, else any example.
            let uses = |text: &str| Recipe::from_toml(text).is_ok_and(|r| r.deform.iter().any(|s| s.kind() == k));
            let entries = gallery::entries().map_err(Failure::Internal)?;
            let e = gallery::recipe_text(k)
                .filter(|text| uses(text))
                .map(|text| (k, text))
                .or_else(|| entries.iter().find(|e| uses(e.recipe)).map(|e| (e.id, e.recipe)))
                .or_else(|| gallery::RECIPES.iter().copied().find(|(_, text)| uses(text)))
                .ok_or_else(|| {
                    Failure::Internal(format!(
                        "no example recipe uses `{k}`: add examples/recipes/{k}.toml with a [[deform]] of kind = \"{k}\""
                    ))
                })?;
            let recipe = Recipe::from_toml(e.1).map_err(|err| Failure::Internal(format!("{}: {err}", e.0)))?;
            if recipe.needs_surface() {
                return Err(Failure::Input(format!(
                    "`{k}` deforms a surface, not points: time it with `spacewarp apply` on a mesh"
                )));
            }
            jobs.push((e.0.to_string(), recipe, Some(k.to_string())));
        }
        (None, None) => {
            for e in gallery::entries().map_err(Failure::Internal)? {
                let recipe =
                    Recipe::from_toml(e.recipe).map_err(|err| Failure::Internal(format!("{}: {err}", e.id)))?;
                // Surface deformations (SFD) move a mesh's vertices, not points: not timed here.
                if !recipe.needs_surface() {
                    jobs.push((e.id.to_string(), recipe, None));
                }
            }
        }
    }
    let src = match a.input {
        Some(path) => spacewarp_mesh::io::read(path).map_err(super::input)?.into_parts().0,
        // A deterministic cloud in [-1, 1]³, the same as the criterion benchmarks'.
        None => spacewarp::testing::cloud(a.points, DVec3::ZERO, 1.0),
    };
    let points = src.len();
    let mut work = src.clone();
    if !a.json {
        // The memory's limit for the header: a plain copy of the same array (each recipe's
        // ratio takes its own copies, timed beside its runs).
        let copy = median_seconds(|| {
            let t = Instant::now();
            work.copy_from_slice(std::hint::black_box(&src));
            std::hint::black_box(&work);
            t.elapsed().as_secs_f64()
        });
        out!(
            "{points} points, {threads} threads, {} kernels; a plain copy of them takes {copy:.6} s",
            spacewarp::math::simd::width()
        );
        out!("{:<26} {:>12} {:>16} {:>10}", "recipe", "seconds", "points/second", "× copy");
    }
    for (id, recipe, kind) in jobs {
        let f = recipe.build().map_err(|err| Failure::Input(format!("{id}: {err}")))?;
        // The kind reported: the one asked for, else the recipe's first.
        let name = kind.or_else(|| recipe.deform.first().map(|s| s.kind().to_string())).unwrap_or_default();
        // Each run restores the points by a timed plain copy, then deforms them: the copy and the
        // kernel are timed moments apart, so the ratio of each pair sees the same load.
        let (copy, median, ratio) = median_pairs(|| {
            let t = Instant::now();
            work.copy_from_slice(std::hint::black_box(&src));
            std::hint::black_box(&work);
            let copied = t.elapsed().as_secs_f64();
            let t = Instant::now();
            pool.install(|| f.apply_slice(&mut work));
            (copied, t.elapsed().as_secs_f64())
        });
        let rate = points as f64 / median;
        if a.json {
            out!(
                "{}",
                serde_json::json!({
                    "kind": name, "recipe": id, "points": points, "threads": threads, "seconds": median,
                    "points_per_second": rate, "copy_seconds": copy, "ratio_to_copy": ratio,
                    "simd": spacewarp::math::simd::width(),
                })
            );
        } else {
            out!("{:<26} {:>12.6} {:>16.0} {:>10.2}", id, median, rate, ratio);
        }
    }
    Ok(())
}
