"""PyGeM's RBF and spacewarp in the same run: the machine's speed moves by
1.5-2x within minutes here, so ratios are taken within each round.

PyGeM itself does not install from the package index (`pip install pygem`
is an unrelated project), so its RBF is timed as PyGeM computes it: the
(n + 4)-square system of its `RBF.__init__` solved by `numpy.linalg.solve`,
then its `__call__`'s `scipy.spatial.distance.cdist`, kernel and one matrix
product (the operations of PyGeM's rbf.py, checked below against the outputs
PyGeM wrote in ../shared/peers/pygem/rbf_cases.json, to 1e-9).

Timed in each round, 10^5 points, construction (solve) included:
* PyGeM's RBF, 50 control points in [0, 1]^3, radius 0.5, gaussian and thin plate,
* spacewarp.pygem.RBF on the same,
* scodef with 50 constraints of radius 1 (benches/recipes/scodef_50_r1.toml)
  through Python, from the recipe's text (its solve of eq. 42 included),
  against PyGeM's gaussian RBF (the issue's reference for scodef).

Run: python crates/spacewarp-py/benches/same_run.py [--json]   (needs numpy and scipy)
"""

from __future__ import annotations

import json
import pathlib
import statistics
import sys
import time

import numpy as np
from scipy.spatial.distance import cdist

import spacewarp
from spacewarp import pygem

ROOT = pathlib.Path(__file__).resolve().parents[3]
ROUNDS = 7


def kernel(func: str, d: np.ndarray, r: float) -> np.ndarray:
    """PyGeM's basis functions (rbf_factory.py) for the two benchmarked kernels."""
    if func == "gaussian_spline":
        return np.exp(-(d * d) / (r * r))
    if func == "thin_plate_spline":
        a = d / r
        out = a * a * np.log(a, where=a > 0, out=np.zeros_like(a))
        return np.where(a > 0, out, 0.0)
    raise ValueError(func)


def pygem_rbf(original: np.ndarray, deformed: np.ndarray, points: np.ndarray, func: str, radius: float) -> np.ndarray:
    """PyGeM's RBF: weights from its interpolation system, then its __call__."""
    n = original.shape[0]
    h = np.zeros((n + 4, n + 4))
    h[:n, :n] = kernel(func, cdist(original, original), radius)
    h[:n, n] = 1.0
    h[:n, -3:] = original
    h[n, :n] = 1.0
    h[-3:, :n] = original.T
    rhs = np.zeros((n + 4, 3))
    rhs[:n, :] = deformed
    weights = np.linalg.solve(h, rhs)
    m = points.shape[0]
    big = np.zeros((m, n + 4))
    big[:, :n] = kernel(func, cdist(points, original), radius)
    big[:, n] = 1.0
    big[:, -3:] = points
    return big @ weights


def check_against_pygem() -> float:
    """The largest difference from PyGeM's own outputs over its gaussian and thin plate cases."""
    cases = json.loads((ROOT.parent / "shared" / "peers" / "pygem" / "rbf_cases.json").read_text())["cases"]
    worst = 0.0
    for c in cases:
        func = c["parameters"]["func"]
        if func not in ("gaussian_spline", "thin_plate_spline"):
            continue
        out = pygem_rbf(
            np.array(c["original_control_points"]),
            np.array(c["deformed_control_points"]),
            np.array(c["input_points"]),
            func,
            c["parameters"]["radius"],
        )
        worst = max(worst, float(np.abs(out - np.array(c["output_points"])).max()))
    if worst > 1e-9:
        raise SystemExit(f"the PyGeM re-implementation differs from PyGeM's outputs by {worst}")
    return worst


def median_time(f, runs: int) -> float:
    # OpenBLAS's threads spin for a while after numpy's solve and matrix
    # product, taking the cores from whatever runs next: let them sleep.
    time.sleep(0.2)
    f()
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    worst = check_against_pygem()
    rng = np.random.default_rng(7)
    x = rng.uniform(0, 1, (50, 3))
    y = x + rng.uniform(-0.05, 0.05, (50, 3))
    pts = rng.uniform(0, 1, (100_000, 3))
    cube = rng.uniform(-1, 1, (100_000, 3))
    scodef_text = (ROOT / "benches" / "recipes" / "scodef_50_r1.toml").read_text()
    # The two compute the same map (to the solve's rounding).
    for func in ("gaussian_spline", "thin_plate_spline"):
        diff = np.abs(pygem.RBF(x, y, func=func, radius=0.5)(pts) - pygem_rbf(x, y, pts, func, 0.5)).max()
        if diff > 1e-9:
            raise SystemExit(f"{func}: spacewarp and PyGeM's computation differ by {diff}")
    rounds: dict[str, list[float]] = {}
    for _ in range(ROUNDS):
        row = {}
        for func in ("gaussian_spline", "thin_plate_spline"):
            row[f"pygem_{func}"] = median_time(lambda: pygem_rbf(x, y, pts, func, 0.5), 3)
            row[f"spacewarp_{func}"] = median_time(lambda: pygem.RBF(x, y, func=func, radius=0.5)(pts), 9)
        row["scodef_50_r1"] = median_time(lambda: spacewarp.Recipe.from_toml(scodef_text).apply(cube), 9)
        for k, v in row.items():
            rounds.setdefault(k, []).append(v)
        rounds.setdefault("ratio_gaussian", []).append(row["pygem_gaussian_spline"] / row["spacewarp_gaussian_spline"])
        rounds.setdefault("ratio_thin_plate", []).append(row["pygem_thin_plate_spline"] / row["spacewarp_thin_plate_spline"])
        rounds.setdefault("ratio_scodef", []).append(row["pygem_gaussian_spline"] / row["scodef_50_r1"])
    summary = {k: {"median": statistics.median(v), "min": min(v), "max": max(v)} for k, v in rounds.items()}
    summary["pygem_reimplementation_max_abs_diff"] = worst
    if "--json" in sys.argv:
        print(json.dumps(summary))
        return
    print(f"PyGeM's computation re-implemented: within {worst:.1e} of PyGeM's outputs")
    for k, v in summary.items():
        if isinstance(v, dict):
            scale, unit = (1e3, "ms") if not k.startswith("ratio") else (1.0, "x")
            print(f"{k:32} median {v['median'] * scale:9.2f} {unit}   range {v['min'] * scale:.2f}-{v['max'] * scale:.2f}")


if __name__ == "__main__":
    main()
