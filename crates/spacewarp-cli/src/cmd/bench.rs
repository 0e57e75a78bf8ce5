//! `spacewarp bench`: the points per second of the deformation kernels on this machine.

use super::Outcome;
use crate::{gallery, out, Failure};
use glam::DVec3;
use spacewarp::recipe::Recipe;
use spacewarp::Deformation;
use std::time::Instant;

/// Times every example recipe, or the first one that uses `kind`.
pub fn run(kind: Option<&str>, points: usize, threads: Option<usize>, json: bool) -> Outcome {
    if points == 0 {
        return Err(Failure::Input("--points must be at least 1".into()));
    }
    let threads = threads.unwrap_or_else(rayon::current_num_threads);
    if threads == 0 {
        return Err(Failure::Input("--threads must be at least 1".into()));
    }
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| Failure::Internal(e.to_string()))?;
    // Every gallery entry, or, for a kind, the first example recipe that uses it.
    let entries: Vec<&gallery::Entry> = match kind {
        None => gallery::ENTRIES.iter().collect(),
        Some(k) => {
            if spacewarp::recipe::kind_info(k).is_none() {
                return Err(Failure::Input(format!(
                    "unknown kind `{k}`: choose one of {}",
                    spacewarp::recipe::KINDS.join(", ")
                )));
            }
            let uses =
                |e: &&gallery::Entry| Recipe::from_toml(e.recipe).is_ok_and(|r| r.deform.iter().any(|s| s.kind() == k));
            let e = gallery::ENTRIES.iter().find(uses).ok_or_else(|| {
                Failure::Internal(format!("no example recipe uses `{k}` (the gallery misses a kind)"))
            })?;
            if Recipe::from_toml(e.recipe).is_ok_and(|r| r.needs_surface()) {
                return Err(Failure::Input(format!(
                    "`{k}` deforms a surface, not points: time it with `spacewarp apply` on a mesh"
                )));
            }
            vec![e]
        }
    };
    // A deterministic cloud in [-1, 1]³, the same as the criterion benchmarks'.
    let src = spacewarp::testing::cloud(points, DVec3::ZERO, 1.0);
    if !json {
        out!("{:<26} {:>10} {:>8} {:>12} {:>16}", "recipe", "points", "threads", "seconds", "points/second");
    }
    for e in entries {
        let recipe = Recipe::from_toml(e.recipe).map_err(|err| Failure::Internal(format!("{}: {err}", e.id)))?;
        // Surface deformations (SFD) move a mesh's vertices, not points: not timed here.
        if recipe.needs_surface() {
            continue;
        }
        let f = recipe.build().map_err(|err| Failure::Internal(format!("{}: {err}", e.id)))?;
        // The kind timed: the one asked for, else the recipe's first.
        let name = kind.or_else(|| recipe.deform.first().map(spacewarp::recipe::Spec::kind)).unwrap_or("");
        let mut times = Vec::new();
        let mut work = src.clone();
        let start = Instant::now();
        while times.len() < 3 || (times.len() < 15 && start.elapsed().as_secs_f64() < 1.0) {
            work.copy_from_slice(&src);
            let t = Instant::now();
            pool.install(|| f.apply_slice(&mut work));
            times.push(t.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        let rate = points as f64 / median;
        if json {
            out!(
                "{}",
                serde_json::json!({ "kind": name, "recipe": e.id, "points": points, "threads": threads, "seconds": median, "points_per_second": rate })
            );
        } else {
            out!("{:<26} {:>10} {:>8} {:>12.6} {:>16.0}", e.id, points, threads, median, rate);
        }
    }
    Ok(())
}
