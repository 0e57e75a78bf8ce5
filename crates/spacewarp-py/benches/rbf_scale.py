"""RBF at scale, spacewarp against PyGeM's computation in the same run, on
10^5 points, construction included (see same_run.py for why PyGeM's RBF is
timed as its operations re-implemented, and the check of them against
PyGeM's own outputs):

* dense, thin plate spline, radius 0.5: 50, 2 000, 4 000 and 10 000 control
  points in [0, 1]^3. PyGeM forms the 10^5 x n matrix of distances and
  another of kernel values, 8 GB each at 10 000: that size is timed in a
  subprocess, and reported as what it did (a MemoryError, or killed);
* sparse: 10^5 control points with the compact kernel
  (beckert_wendland_c2_basis, radius 0.05: about 50 neighbours each), which
  PyGeM solves densely (80 GB: not attempted);
* for each, the fit's residual max |f(X_i) - Y_i| at the control points and
  the solver spacewarp took.

Rounds alternate PyGeM and spacewarp; the figure is the median of the rounds.

Run: python crates/spacewarp-py/benches/rbf_scale.py [--json] [--rounds K]
"""

from __future__ import annotations

import json
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from same_run import check_against_pygem, pygem_rbf  # noqa: E402

from spacewarp import pygem  # noqa: E402

POINTS = 100_000


def cloud(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (n, 3))
    return x, x + 0.02 * np.sin(3 * x[:, [1, 2, 0]])


def timed(f):
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def spacewarp_run(x, y, pts, func, radius):
    rbf = pygem.RBF(x, y, func=func, radius=radius)
    return rbf, rbf(pts)


PYGEM_CHILD = """
import sys, time, numpy as np
sys.path.insert(0, {here!r})
from same_run import pygem_rbf
rng = np.random.default_rng({seed})
x = rng.uniform(0, 1, ({n}, 3)); y = x + 0.02 * np.sin(3 * x[:, [1, 2, 0]])
pts = np.random.default_rng(1).uniform(0, 1, ({points}, 3))
t = time.perf_counter()
try:
    pygem_rbf(x, y, pts, "thin_plate_spline", 0.5)
    print(time.perf_counter() - t)
except MemoryError:
    print("MemoryError")
"""


def pygem_in_child(n: int, seed: int) -> str:
    code = PYGEM_CHILD.format(here=str(pathlib.Path(__file__).resolve().parent), seed=seed, n=n, points=POINTS)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if r.returncode != 0:
        return f"failed (exit {r.returncode}: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else 'killed'})"
    return r.stdout.strip()


def main() -> None:
    rounds = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 3
    worst = check_against_pygem()
    pts = np.random.default_rng(1).uniform(0, 1, (POINTS, 3))
    rows = []
    for n in (50, 2000, 4000):
        x, y = cloud(n, n)
        ours, theirs = [], []
        for _ in range(rounds):
            theirs.append(timed(lambda: pygem_rbf(x, y, pts, "thin_plate_spline", 0.5))[0])
            t, (rbf, out) = timed(lambda: spacewarp_run(x, y, pts, "thin_plate_spline", 0.5))
            ours.append(t)
        diff = float(np.abs(out - pygem_rbf(x, y, pts, "thin_plate_spline", 0.5)).max())
        residual = float(np.abs(rbf(x) - y).max())
        rows.append({"control_points": n, "kernel": "thin_plate_spline", "pygem_s": statistics.median(theirs),
                     "spacewarp_s": statistics.median(ours), "ratio": statistics.median(theirs) / statistics.median(ours),
                     "residual": residual, "max_diff_from_pygem": diff})
    n = 10_000
    x, y = cloud(n, n)
    t, (rbf, out) = timed(lambda: spacewarp_run(x, y, pts, "thin_plate_spline", 0.5))
    rows.append({"control_points": n, "kernel": "thin_plate_spline", "pygem_s": pygem_in_child(n, n),
                 "spacewarp_s": t, "residual": float(np.abs(rbf(x) - y).max())})
    n = 100_000
    x, y = cloud(n, 5)
    ours = []
    for _ in range(rounds):
        t, (rbf, out) = timed(lambda: spacewarp_run(x, y, pts, "beckert_wendland_c2_basis", 0.05))
        ours.append(t)
    rows.append({"control_points": n, "kernel": "beckert_wendland_c2_basis", "pygem_s": "not attempted (80 GB)",
                 "spacewarp_s": statistics.median(ours), "residual": float(np.abs(rbf(x) - y).max())})
    if "--json" in sys.argv:
        print(json.dumps({"pygem_reimplementation_max_abs_diff": worst, "rows": rows}))
        return
    print(f"PyGeM's computation re-implemented: within {worst:.1e} of PyGeM's outputs; {POINTS} points")
    print(f"{'control points':>15} {'kernel':>26} {'PyGeM':>14} {'spacewarp':>10} {'ratio':>7} {'residual':>9}")
    for r in rows:
        p = f"{r['pygem_s']:.2f} s" if isinstance(r["pygem_s"], float) else r["pygem_s"]
        ratio = f"{r['ratio']:.1f}x" if "ratio" in r else ""
        print(f"{r['control_points']:>15} {r['kernel']:>26} {p:>14} {r['spacewarp_s']:>8.2f} s {ratio:>7} {r['residual']:>9.1e}")


if __name__ == "__main__":
    main()
