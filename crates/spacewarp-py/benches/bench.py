"""Benchmarks of the Python package, each against its reference measured in
the same run (medians of repeated runs, after a warm-up):

* apply and apply_inplace on 10⁶ random points against the Rust kernel in
  place (`spacewarp bench --kind K --input`: the same example recipe, on the
  same points, read from a file), in rounds of one then the other, the
  figure being the median of the rounds' ratios (with their range),
* spacewarp.pygem.FFD 4×4×4 on 10⁶ points, every control point moved,
* spacewarp.pygem.RBF with 50 control points on 10⁵ points, construction included,
* the memory apply_inplace adds on 10⁷ points (peak resident size),
* two Python threads deforming at once with threads=1 each, against one.

Run: python crates/spacewarp-py/benches/bench.py [--json]  (needs the
`spacewarp` binary: $SPACEWARP_BIN or target/release/spacewarp).
"""

from __future__ import annotations

import json
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

import spacewarp
from spacewarp import pygem

ROOT = pathlib.Path(__file__).resolve().parents[3]
# Rounds of each comparison; the figure is the median of the rounds' ratios.
ROUNDS = 7
def _target_dir() -> pathlib.Path:
    """Where cargo puts the workspace's builds (CARGO_TARGET_DIR, build.target-dir, or target/)."""
    meta = subprocess.run(["cargo", "metadata", "--format-version", "1", "--no-deps", "--offline"],
                          cwd=ROOT, check=True, capture_output=True, text=True)
    return pathlib.Path(json.loads(meta.stdout)["target_directory"])


CLI = pathlib.Path(os.environ.get("SPACEWARP_BIN") or _target_dir() / "release" / "spacewarp")


def median_time(f, runs: int = 9, setup=None) -> float:
    """The median time of f() over `runs` runs after a warm-up; `setup()`,
    untimed, before each."""
    times = []
    for _ in range(runs + 1):
        if setup is not None:
            setup()
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times[1:])


def rust_rate(kind: str, points: pathlib.Path, threads: int) -> tuple[float, str]:
    """The Rust kernel's rate on the same points (read from `points`)."""
    out = subprocess.run(
        [str(CLI), "bench", "--kind", kind, "--input", str(points), "--threads", str(threads), "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    d = json.loads(out.splitlines()[0])
    return d["points_per_second"], d["recipe"]


def main() -> None:
    threads = os.cpu_count() or 1
    results = {}
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-1, 1, (1_000_000, 3))
    # The Rust kernel is timed on these very points: its built-in cloud is a
    # low-discrepancy sequence, whose order the FFD's span lookups predict
    # better than random points (1.5-2x faster on one thread).
    tmp = tempfile.TemporaryDirectory()
    points_file = pathlib.Path(tmp.name) / "cloud.ply"
    spacewarp.write_mesh(points_file, cloud)
    for kind in ("twist", "ffd"):
        rust, recipe_name = rust_rate(kind, points_file, threads)
        r = spacewarp.Recipe.load(ROOT / "examples" / "recipes" / f"{recipe_name}.toml")
        work = cloud.copy()
        # Rounds of the Rust kernel then Python, each ratio taken within its
        # round: the load of this shared host changes over seconds, so that
        # rates measured far apart are not comparable.
        rounds = []
        for _ in range(ROUNDS):
            rust = rust_rate(kind, points_file, threads)[0]
            t_apply = median_time(lambda: r.apply(cloud), runs=5)
            # Each run deforms the same points (a deformed cloud may leave the lattice).
            t_inplace = median_time(lambda: r.apply_inplace(work), runs=5, setup=lambda: np.copyto(work, cloud))
            rounds.append((rust, len(cloud) / t_apply, len(cloud) / t_inplace))
        ratios_apply = [a / rust for rust, a, _ in rounds]
        ratios_inplace = [b / rust for rust, _, b in rounds]
        results[kind] = {
            "recipe": recipe_name,
            "rust_points_per_second": statistics.median(x[0] for x in rounds),
            "apply_points_per_second": statistics.median(x[1] for x in rounds),
            "apply_inplace_points_per_second": statistics.median(x[2] for x in rounds),
            "apply_ratio_to_rust": statistics.median(ratios_apply),
            "apply_inplace_ratio_to_rust": statistics.median(ratios_inplace),
            "apply_ratio_range": [min(ratios_apply), max(ratios_apply)],
            "apply_inplace_ratio_range": [min(ratios_inplace), max(ratios_inplace)],
        }

    ffd = pygem.FFD([4, 4, 4])
    ffd.box_origin = np.array([-1.0, -1.0, -1.0])
    ffd.box_length = np.array([2.0, 2.0, 2.0])
    for name in ("array_mu_x", "array_mu_y", "array_mu_z"):
        setattr(ffd, name, rng.uniform(-0.1, 0.1, (4, 4, 4)))
    results["pygem_ffd_4x4x4_1e6"] = {"seconds": median_time(lambda: ffd(cloud)), "pygem_seconds": 1.63}

    x = rng.uniform(0, 1, (50, 3))
    y = x + rng.uniform(-0.05, 0.05, (50, 3))
    pts = rng.uniform(0, 1, (100_000, 3))
    for func in ("gaussian_spline", "thin_plate_spline"):
        t = median_time(lambda: pygem.RBF(x, y, func=func, radius=0.5)(pts))
        results[f"pygem_rbf_{func}_50_1e5"] = {"seconds": t, "pygem_seconds": [0.07, 0.15] if func == "gaussian_spline" else [0.12, 0.21]}

    twist = spacewarp.deformation("twist", axis="z", range=[-1, 1], angle_deg=90)
    big = rng.uniform(-1, 1, (10_000_000, 3))
    twist.apply_inplace(big[:1000])  # the pools exist before measuring
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    twist.apply_inplace(big)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    results["apply_inplace_1e7_extra_peak_kib"] = after - before

    arrays = [rng.uniform(-1, 1, (2_000_000, 3)) for _ in range(2)]
    for name in ("apply", "apply_inplace"):
        method = getattr(twist, name)

        def two() -> None:
            ts = [threading.Thread(target=method, args=(a,), kwargs={"threads": 1}) for a in arrays]
            for t in ts:
                t.start()
            for t in ts:
                t.join()

        # One thread then two, in rounds, each speedup taken within its round.
        speedups = [
            2 * median_time(lambda: method(arrays[0], threads=1), runs=3) / median_time(two, runs=3)
            for _ in range(ROUNDS)
        ]
        results[f"two_python_threads_speedup_{name}"] = statistics.median(speedups)
        results[f"two_python_threads_speedup_{name}_range"] = [min(speedups), max(speedups)]
    results["threads"] = threads
    if "--json" in sys.argv:
        print(json.dumps(results, indent=1))
        return
    for k, v in results.items():
        print(f"{k}: {v}")


if __name__ == "__main__":
    main()
