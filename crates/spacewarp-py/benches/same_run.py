"""PyGeM's FFD and RBF and spacewarp in the same run: the machine's speed
moves by 1.5-2x within minutes here, so ratios are taken within each round.

PyGeM itself does not install from the package index (`pip install pygem`
is an unrelated project), so its RBF is timed as PyGeM computes it: the
(n + 4)-square system of its `RBF.__init__` solved by `numpy.linalg.solve`,
then its `__call__`'s `scipy.spatial.distance.cdist`, kernel and one matrix
product (the operations of PyGeM's rbf.py, checked below against the outputs
PyGeM wrote in ../shared/peers/pygem/rbf_cases.json, to 1e-9).

PyGeM's FFD is timed the same way: its `__call__` (the box's affine maps
fitted from its vertices, the inside test, then `T`'s Bernstein products
with `numpy.power` and `scipy.special.binom`, summed over every control
point), checked against PyGeM's outputs in ffd_cases.json (to 1e-9).

Timed in each round:
* PyGeM's FFD 4x4x4, every weight moved, on 10^6 points in its box, and
  spacewarp.pygem.FFD on the same (the issue's goal: 50x),
* on 10^5 points, construction (solve) included: PyGeM's RBF, 50 control points in [0, 1]^3, radius 0.5, gaussian and thin plate,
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
from scipy import special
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


def pygem_ffd(ffd: pygem.FFD, src: np.ndarray) -> np.ndarray:
    """PyGeM's FFD.__call__ on the parameters of ``ffd``: psi and its inverse
    fitted (least squares, as PyGeM's fit_affine_transformation) from the box's
    vertices, the points inside the unit cube moved by T's loops."""
    physical = np.vstack([np.zeros((1, 3)), (ffd.rotation_matrix @ np.diag(ffd.box_length)).T])
    reference = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])

    def fit(a: np.ndarray, b: np.ndarray):
        m = np.linalg.lstsq(np.hstack([a, np.ones((4, 1))]), b, rcond=None)[0]
        return lambda q: q @ m[:3] + m[3]

    psi, inverse_psi = fit(physical, reference), fit(reference, physical)
    origin = np.asarray(ffd.box_origin, dtype=np.float64)
    u = psi(src - origin)
    inside = np.all(np.logical_and(u >= 0.0, u <= 1.0), axis=1)
    pts = u[inside]
    mu = (ffd.array_mu_x, ffd.array_mu_y, ffd.array_mu_z)
    dims = mu[0].shape
    bern = []
    for axis, n in enumerate(dims):
        b = np.zeros((n, len(pts)))
        for i in range(n):
            b[i] = special.binom(n - 1, i) * np.multiply(np.power(1 - pts[:, axis], n - 1 - i), np.power(pts[:, axis], i))
        bern.append(b)
    shift = [0.0, 0.0, 0.0]
    for j in range(dims[1]):
        for k in range(dims[2]):
            yz = np.multiply(bern[1][j], bern[2][k])
            for i in range(dims[0]):
                a = np.multiply(bern[0][i], yz)
                for c in range(3):
                    shift[c] = shift[c] + a * mu[c][i, j, k]
    out = src.copy()
    out[inside] = inverse_psi(np.stack(shift, axis=1) + pts) + origin
    return out


def check_ffd_against_pygem() -> float:
    """The largest difference from PyGeM's own FFD outputs over its cases."""
    cases = json.loads((ROOT.parent / "shared" / "peers" / "pygem" / "ffd_cases.json").read_text())["cases"]
    worst = 0.0
    for c in cases:
        par = c["parameters"]
        ffd = pygem.FFD(par["n_control_points"])
        ffd.box_origin = np.array(par["box_origin"], dtype=np.float64)
        ffd.box_length = np.array(par["box_length"], dtype=np.float64)
        ffd.rot_angle = np.array(par["rot_angle_deg"], dtype=np.float64)
        for name in ("array_mu_x", "array_mu_y", "array_mu_z"):
            setattr(ffd, name, np.array(par[name], dtype=np.float64))
        out = pygem_ffd(ffd, np.array(c["input_points"], dtype=np.float64))
        worst = max(worst, float(np.abs(out - np.array(c["output_points"])).max()))
    if worst > 1e-9:
        raise SystemExit(f"the PyGeM FFD re-implementation differs from PyGeM's outputs by {worst}")
    return worst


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
    worst_ffd = check_ffd_against_pygem()
    rng = np.random.default_rng(7)
    ffd = pygem.FFD([4, 4, 4])
    ffd.box_origin = np.array([-1.0, -1.0, -1.0])
    ffd.box_length = np.array([2.0, 2.0, 2.0])
    for name in ("array_mu_x", "array_mu_y", "array_mu_z"):
        setattr(ffd, name, rng.uniform(-0.1, 0.1, (4, 4, 4)))
    big = rng.uniform(-1, 1, (1_000_000, 3))
    diff = np.abs(ffd(big) - pygem_ffd(ffd, big)).max()
    if diff > 1e-12:
        raise SystemExit(f"FFD: spacewarp and PyGeM's computation differ by {diff}")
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
        row = {
            "pygem_ffd_4x4x4_1e6": median_time(lambda: pygem_ffd(ffd, big), 3),
            "spacewarp_ffd_4x4x4_1e6": median_time(lambda: ffd(big), 9),
        }
        for func in ("gaussian_spline", "thin_plate_spline"):
            row[f"pygem_{func}"] = median_time(lambda: pygem_rbf(x, y, pts, func, 0.5), 3)
            row[f"spacewarp_{func}"] = median_time(lambda: pygem.RBF(x, y, func=func, radius=0.5)(pts), 9)
        row["scodef_50_r1"] = median_time(lambda: spacewarp.Recipe.from_toml(scodef_text).apply(cube), 9)
        for k, v in row.items():
            rounds.setdefault(k, []).append(v)
        rounds.setdefault("ratio_ffd", []).append(row["pygem_ffd_4x4x4_1e6"] / row["spacewarp_ffd_4x4x4_1e6"])
        rounds.setdefault("ratio_gaussian", []).append(row["pygem_gaussian_spline"] / row["spacewarp_gaussian_spline"])
        rounds.setdefault("ratio_thin_plate", []).append(row["pygem_thin_plate_spline"] / row["spacewarp_thin_plate_spline"])
        rounds.setdefault("ratio_scodef", []).append(row["pygem_gaussian_spline"] / row["scodef_50_r1"])
    summary = {k: {"median": statistics.median(v), "min": min(v), "max": max(v)} for k, v in rounds.items()}
    summary["pygem_reimplementation_max_abs_diff"] = worst
    summary["pygem_ffd_reimplementation_max_abs_diff"] = worst_ffd
    if "--json" in sys.argv:
        print(json.dumps(summary))
        return
    print(f"PyGeM's computations re-implemented: RBF within {worst:.1e}, FFD within {worst_ffd:.1e} of PyGeM's outputs")
    for k, v in summary.items():
        if isinstance(v, dict):
            scale, unit = (1e3, "ms") if not k.startswith("ratio") else (1.0, "x")
            print(f"{k:32} median {v['median'] * scale:9.2f} {unit}   range {v['min'] * scale:.2f}-{v['max'] * scale:.2f}")


if __name__ == "__main__":
    main()
