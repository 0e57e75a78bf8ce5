"""The package's API: recipes, arrays of every layout, errors, pickling,
threads and the GIL, meshes, the catalogue."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading

import numpy as np
import pytest
from conftest import RECIPES

import spacewarp


def cloud(n: int = 2000, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 3))


TWIST = dict(axis="z", range=[0, 1], angle_deg=90)


def examples() -> dict[str, spacewarp.Recipe]:
    """Every example recipe, by file name."""
    return {p.stem: spacewarp.Recipe.load(p) for p in sorted(RECIPES.glob("*.toml"))}


def test_every_kind_has_an_example_that_pickles_to_an_equal_recipe() -> None:
    kinds = {k["name"] for k in spacewarp.kinds()}
    seen: set[str] = set()
    pts = cloud(300)
    for name, r in examples().items():
        back = pickle.loads(pickle.dumps(r))
        assert back == r, name
        seen.update(r.kinds)
        if not r.needs_surface:
            assert np.array_equal(back.apply(pts), r.apply(pts)), name
        inv = None
        try:
            inv = r.inverse()
        except ValueError:
            pass
        if inv is not None:
            assert pickle.loads(pickle.dumps(inv)) == inv and inv.is_inverse
    assert kinds <= seen, f"kinds without an example recipe: {kinds - seen}"


def test_the_three_constructors_and_to_toml_agree() -> None:
    a = spacewarp.deformation("twist", **TWIST)
    b = spacewarp.Recipe.from_dict({"deform": [{"kind": "twist", **TWIST}]})
    c = spacewarp.Recipe.from_toml(a.to_toml())
    d = spacewarp.Recipe.from_dict(a.to_dict())
    assert a == b == c == d
    assert a.kinds == ["twist"] and len(a) == 1
    assert "twist" in repr(a)


def test_twist_is_barrs_rotation() -> None:
    # Independent reference: a point at height z turns by θ(z) = 90° z about the axis.
    t = spacewarp.deformation("twist", **TWIST)
    p = np.array([[1.0, 0.0, 0.5], [0.3, 0.4, 1.0], [0.5, 0.0, -1.0]])
    out = t.apply(p)
    a = np.radians(45.0)
    assert np.allclose(out[0], [np.cos(a), np.sin(a), 0.5], atol=1e-14)
    assert np.allclose(out[1], [-0.4, 0.3, 1.0], atol=1e-14)
    assert np.array_equal(out[2], p[2])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_every_layout_gives_the_same_result(dtype) -> None:
    t = spacewarp.deformation("twist", **TWIST)
    p = cloud().astype(dtype)
    expect = t.apply(p)
    assert expect.dtype == dtype
    fortran = np.asfortranarray(p)
    strided = np.zeros((len(p), 6), dtype=dtype)[:, ::2]
    strided[:] = p
    from numpy.lib import recfunctions

    structured = np.zeros(len(p), dtype=[("x", dtype), ("y", dtype), ("z", dtype), ("w", np.int32)])
    view = recfunctions.structured_to_unstructured(structured[["x", "y", "z"]], copy=False)
    assert np.shares_memory(view, structured) and not view.flags.c_contiguous
    for arr in (fortran, strided, p[::-1][::-1]):
        assert np.array_equal(t.apply(arr), expect)
    # In place, every layout that can hold the result.
    for arr in (p.copy(), np.asfortranarray(p), strided.copy(), strided):
        t.apply_inplace(arr)
        assert np.array_equal(arr, expect)
    view[:] = p
    assert np.array_equal(t.apply(view), expect)
    t.apply_inplace(view)
    assert np.array_equal(np.stack([structured["x"], structured["y"], structured["z"]], 1), expect)


def test_lists_and_integer_arrays_are_converted_when_a_copy_is_made() -> None:
    t = spacewarp.deformation("twist", **TWIST)
    out = t.apply([[1, 0, 0], [0, 1, 1]])
    assert out.dtype == np.float64 and out.shape == (2, 3)
    with pytest.raises(TypeError, match="in place"):
        t.apply_inplace(np.zeros((3, 3), dtype=np.int64))
    with pytest.raises(TypeError, match="in place"):
        t.apply_inplace([[0.0, 0.0, 0.0]])


def test_bad_arrays_raise_value_errors_naming_the_problem() -> None:
    t = spacewarp.deformation("twist", **TWIST)
    with pytest.raises(ValueError, match=r"shape \(n, 3\); got \(4, 2\)"):
        t.apply(np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"shape \(n, 3\); got \(3,\)"):
        t.apply(np.zeros(3))
    p = cloud(10)
    p[7, 2] = np.inf
    with pytest.raises(ValueError, match=r"points\[7\] is not finite"):
        t.apply(p)
    before = p.copy()
    with pytest.raises(ValueError, match=r"points\[7\]"):
        t.apply_inplace(p)
    assert np.array_equal(p, before)  # nothing written
    ro = cloud(10)
    ro.setflags(write=False)
    with pytest.raises(ValueError, match="read-only"):
        t.apply_inplace(ro)
    with pytest.raises(ValueError, match="threads"):
        t.apply(cloud(5), threads=0)
    with pytest.raises(ValueError, match="normals"):
        t.apply_with_normals(cloud(5), cloud(4))


def test_a_dict_is_read_as_its_json_text_would_be() -> None:
    """Recipe.from_dict reads Python values directly: every kind of value
    gives what its JSON text gives, float64 arrays to the bit."""
    import json
    from types import MappingProxyType

    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, (7, 3))
    y = x + rng.uniform(-0.05, 0.05, (7, 3))
    direct = spacewarp.Recipe.from_dict(
        {"deform": [{"kind": "rbf", "original": x, "deformed": y.astype(np.float32), "kernel": "gaussian_spline", "radius": np.float32(0.5)}]}
    )
    text = json.dumps({"deform": [{"kind": "rbf", "original": x.tolist(), "deformed": y.astype(np.float32).tolist(), "kernel": "gaussian_spline", "radius": 0.5}]})
    assert direct.to_toml() == spacewarp.Recipe.from_json(text).to_toml()
    p = rng.uniform(0, 1, (50, 3))
    assert np.array_equal(direct.apply(p), spacewarp.Recipe.from_json(text).apply(p))
    # JSON text is read with every float correctly rounded: a pickle (JSON
    # inside) and to_dict give the same recipe back, to the bit.
    import pickle

    again = pickle.loads(pickle.dumps(direct))
    assert np.array_equal(again.apply(p), direct.apply(p))
    assert np.array_equal(spacewarp.Recipe.from_dict(direct.to_dict()).apply(p), direct.apply(p))
    # Tuples, integer arrays, numpy integers and booleans, other mappings.
    t = spacewarp.Recipe.from_dict(
        MappingProxyType({"kind": "twist", "axis": "z", "range": (np.int64(0), 1), "angle_deg": np.array(90, dtype=np.int32)})
    )
    assert t.to_toml() == spacewarp.deformation("twist", axis="z", range=[0, 1], angle_deg=90.0).to_toml()
    f = spacewarp.Recipe.from_dict({"kind": "ffd", "control_points": np.array([2, 2, 2]), "displacements": [[1, 1, 1, 0.1, 0, 0]], "rotation_deg": [0, 0, 0]})
    assert f.apply(np.array([[0.5, 0.5, 0.5]]))[0, 0] > 0.5
    # A value that is not a recipe's, and a recipe that is not a dict.
    with pytest.raises(TypeError, match=r"deform\[0\]\.angle_deg: object is not a recipe value"):
        spacewarp.Recipe.from_dict({"kind": "twist", "axis": "z", "range": [0, 1], "angle_deg": object()})
    with pytest.raises(TypeError, match="a recipe is a dict, got list"):
        spacewarp.Recipe.from_dict([{"kind": "twist"}])
    # Not finite, in a nested list, a numpy scalar and a float32 array, named.
    with pytest.raises(ValueError, match=r"deform\[0\]\.range\[1\]: must be finite, got inf"):
        spacewarp.deformation("twist", axis="z", range=[0, float("inf")], angle_deg=9)
    with pytest.raises(ValueError, match=r"deform\[0\]\.angle_deg: must be finite, got nan"):
        spacewarp.deformation("twist", axis="z", range=[0, 1], angle_deg=np.float32("nan"))
    bad = y.astype(np.float32)
    bad[2, 1] = -np.inf
    with pytest.raises(ValueError, match=r"deform\[0\]\.deformed\[2\]\[1\]: must be finite, got -inf"):
        spacewarp.deformation("rbf", original=x, deformed=bad, kernel="gaussian_spline", radius=0.5)


def test_bad_parameters_name_their_field() -> None:
    with pytest.raises(ValueError, match=r"deform\[0\]\.angle_deg"):
        spacewarp.deformation("twist", axis="z", range=[0, 1], angle_deg=float("nan"))
    with pytest.raises(ValueError, match=r"deform\[0\]"):
        spacewarp.deformation("twist", axis="q", range=[0, 1], angle_deg=9)
    with pytest.raises(ValueError, match="range"):
        spacewarp.deformation("twist", axis="z", range=[1, 0], angle_deg=9)
    with pytest.raises(ValueError, match="unknown"):
        spacewarp.deformation("no_such_kind")
    with pytest.raises(ValueError):
        spacewarp.Recipe.from_toml("[[deform]]\nkind = 'taper'\nrange = [0, 1]\nscale = [1, 1, 1]\n")
    with pytest.raises(ValueError, match="cannot read"):
        spacewarp.Recipe.load("/no/such/recipe.toml")


def test_a_number_that_is_not_finite_in_an_array_parameter_is_named() -> None:
    x = np.random.default_rng(5).uniform(0, 1, (6, 3))
    y = x.copy()
    y[4, 2] = np.inf
    with pytest.raises(ValueError, match=r"deform\[0\]\.deformed\[4\]\[2\]: must be finite"):
        spacewarp.deformation("rbf", original=x, deformed=y, kernel="gaussian_spline", radius=0.5)
    # Finite arrays of floats and of integers pass as they are.
    a = spacewarp.deformation("rbf", original=x, deformed=x + 0.01, kernel="gaussian_spline", radius=0.5)
    b = spacewarp.deformation("rbf", original=x.tolist(), deformed=(x + 0.01).tolist(), kernel="gaussian_spline", radius=0.5)
    assert a.to_toml() == b.to_toml()
    t = spacewarp.deformation("twist", axis="z", range=np.array([0, 1]), angle_deg=np.float64(9))
    assert t.to_toml() == spacewarp.deformation("twist", axis="z", range=[0, 1], angle_deg=9.0).to_toml()


def test_jacobian_matches_finite_differences_and_normals_follow_eq_2() -> None:
    f = spacewarp.Recipe.load(RECIPES / "scodef.toml")
    p = cloud(50, 3) * 0.8
    j = f.jacobian(p)
    assert j.shape == (50, 3, 3)
    h = 1e-6
    for c in range(3):
        e = np.zeros(3)
        e[c] = h
        fd = (f.apply(p + e) - f.apply(p - e)) / (2 * h)
        assert np.abs(j[:, :, c] - fd).max() < 1e-6
    n = np.tile([0.0, 0.0, 1.0], (50, 1))
    q, m = f.apply_with_normals(p, n)
    assert np.array_equal(q, f.apply(p))
    expect = np.linalg.inv(j).transpose(0, 2, 1) @ n[:, :, None]
    expect = expect[:, :, 0] / np.linalg.norm(expect[:, :, 0], axis=1, keepdims=True)
    assert np.abs(m - expect).max() < 1e-12


def test_inverse_round_trips_and_support_bounds_the_motion() -> None:
    t = spacewarp.deformation("twist", **TWIST)
    p = cloud()
    assert np.abs(t.inverse().apply(t.apply(p)) - p).max() < 1e-12
    assert t.inverse().inverse() == t
    s = spacewarp.Recipe.load(RECIPES / "scodef.toml")
    box = s.support()
    assert box.shape == (2, 3)
    far = np.array([box[1] + 0.5, box[0] - 0.5])
    assert np.array_equal(s.apply(far), far)
    assert t.support() is None
    with pytest.raises(ValueError, match="inverse"):
        spacewarp.Recipe.load(RECIPES / "scodef.toml").inverse()


def test_compose_and_blend() -> None:
    t = spacewarp.deformation("twist", **TWIST)
    b = spacewarp.deformation("bend", axis="z", range=[0, 1], angle_deg=60)
    p = cloud()
    assert np.array_equal(spacewarp.compose([t, b]).apply(p), b.apply(t.apply(p)))
    half = spacewarp.blend([t, b], weights=[1.0, 3.0], normalize=True)
    assert np.abs(half.apply(p) - (p + 0.25 * (t.apply(p) - p) + 0.75 * (b.apply(p) - p))).max() < 1e-14


def test_handles_describe_the_controls() -> None:
    h = spacewarp.Recipe.load(RECIPES / "scodef.toml").handles()
    assert {x["shape"] for x in h} == {"ball", "arrow"}
    ball = next(x for x in h if x["shape"] == "ball")
    assert ball["label"] == "constraints[0]" and ball["radius"] == 0.6 and ball["role"] == "anchor"
    assert ball["segments"].ndim == 3 and ball["segments"].shape[1:] == (2, 3)


def test_catalogue_and_schema() -> None:
    ks = {k["name"]: k for k in spacewarp.kinds()}
    assert {"twist", "ffd", "rbf", "idw", "swirling_sweeper"} <= set(ks)
    twist = {p["name"]: p for p in ks["twist"]["params"]}
    assert twist["angle_deg"]["required"] and ks["twist"]["section"].startswith("§")
    assert "radius" in {p["name"] for p in ks["rbf"]["params"]}
    assert "deform" in str(spacewarp.schema())


def test_meshes_read_write_and_deform(tmp) -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    for ext in ("obj", "ply", "stl", "off", "glb"):
        path = tmp / f"t.{ext}"
        spacewarp.write_mesh(path, v, f)
        v2, f2 = spacewarp.read_mesh(path)
        assert np.allclose(v2[f2], v[f]) and f2.dtype == np.int64, ext
    with pytest.raises(ValueError, match=r"faces\[1\] names vertex 9"):
        spacewarp.write_mesh(tmp / "bad.obj", v, [[0, 1, 2], [0, 1, 9]])
    (tmp / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n")
    with pytest.raises(ValueError, match=r"bad\.obj:4: "):
        spacewarp.read_mesh(tmp / "bad.obj")
    t = spacewarp.deformation("twist", **TWIST)
    dv, df = spacewarp.deform_mesh(t, v, f)
    assert np.array_equal(dv, t.apply(v)) and np.array_equal(df, f)
    # The adaptive surface refines where the twist stretches the mesh.
    av, af = spacewarp.deform_mesh(t, v, f, adaptive=0.3)
    assert len(av) > len(v) and len(af) > len(f)
    # A step that the adaptive surface cannot follow is refused by name.
    huge = spacewarp.deformation("taper", scale=[1e5, 1e5])
    with pytest.raises(ValueError, match="stretched an edge at vertex"):
        spacewarp.deform_mesh(huge, v, f, adaptive=0.3)
    assert len(spacewarp.deform_mesh(huge, v, f)[0]) == len(v)
    sfd = spacewarp.Recipe.load(RECIPES / "sfd.toml")
    assert sfd.needs_surface
    with pytest.raises(ValueError, match="deform_mesh"):
        sfd.apply(v)


def test_threads_and_the_gil() -> None:
    t = spacewarp.deformation("twist", **TWIST)
    p = cloud(200_000)
    expect = t.apply(p)
    for k in (1, 2, 3):
        assert np.array_equal(t.apply(p, threads=k), expect)
    # Two Python threads deforming at once, each on its own rayon pool of 1.
    out: list[np.ndarray] = [None, None]  # type: ignore[list-item]

    def work(i: int) -> None:
        out[i] = t.apply(p, threads=1)

    ts = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for x in ts:
        x.start()
    for x in ts:
        x.join()
    assert all(np.array_equal(o, expect) for o in out)


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="counts threads through /proc")
def test_rayon_num_threads_sizes_the_default_pool() -> None:
    # A fresh interpreter for each value (the pool is made on first use); the
    # threads the first deformation starts are counted, BLAS kept to one.
    code = (
        "import os, numpy as np, spacewarp\n"
        "before = len(os.listdir('/proc/self/task'))\n"
        "spacewarp.deformation('twist', axis='z', range=[0, 1], angle_deg=90).apply(np.zeros((100000, 3)))\n"
        "print(spacewarp.default_threads(), len(os.listdir('/proc/self/task')) - before)\n"
    )
    for n in (1, 3):
        env = dict(os.environ, RAYON_NUM_THREADS=str(n), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        assert run.stdout.split() == [str(n), str(n)], run.stdout + run.stderr


def test_apply_steps_ends_at_apply_and_has_one_frame_per_step() -> None:
    sweeper = spacewarp.Recipe.load(RECIPES / "sweeper_translate.toml")
    twist = spacewarp.deformation("twist", **TWIST)
    both = spacewarp.compose([twist, sweeper])
    p = cloud(500)
    frames = both.apply_steps(p)
    assert len(frames) == both.step_count == 1 + sweeper.step_count > 2
    assert np.array_equal(frames[0], twist.apply(p))
    assert np.array_equal(frames[-1], both.apply(p))
