"""Volume meshes from Python: the cell-quality certificate, reading VTK and
Gmsh files, and the exact design sensitivities of an FFD."""

from __future__ import annotations

import json
import math
import pathlib
import subprocess

import numpy as np
import pytest

import spacewarp
from conftest import RECIPES

CUBE = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float
)


def test_cell_quality_of_cells_whose_answers_are_known() -> None:
    s = 0.75
    sheared = CUBE + np.outer(CUBE[:, 2], [s, 0, 0])
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, 0.0]])
    points = np.vstack([CUBE, sheared, tet])
    cells = [
        ("hexahedron", np.array([range(8), range(8, 16)])),
        ("tetra", np.array([[16, 17, 18, 19]])),
        ("triangle", np.array([[0, 1, 2]])),
    ]
    q = spacewarp.cell_quality(points, cells)
    sj = q["scaled_jacobian"]
    assert sj[0] == pytest.approx(1.0, abs=1e-15)
    # A cube sheared by x += s z: 1 / sqrt(1 + s^2) at every corner.
    assert sj[1] == pytest.approx(1 / math.sqrt(1 + s * s), abs=1e-15)
    # A tetrahedron pressed flat is 0: counted, and named first.
    assert sj[2] == 0.0
    assert math.isnan(sj[3])
    assert (q["measured"], q["inverted"], q["first_inverted"]) == (3, 1, 2)
    assert q["min"] == 0.0
    # The same in a dict, and a mirror image inverts the hexahedra.
    mirrored = points * np.array([-1.0, 1.0, 1.0])
    q2 = spacewarp.cell_quality(mirrored, {"hexahedron": cells[0][1]})
    assert q2["inverted"] == 2 and q2["first_inverted"] == 0 and q2["min"] < 0


def test_cell_quality_refuses_bad_cells() -> None:
    with pytest.raises(ValueError, match="unknown cell type `cube`"):
        spacewarp.cell_quality(CUBE, [("cube", np.array([range(8)]))])
    with pytest.raises(ValueError, match=r"names point 8, but there are 8 points"):
        spacewarp.cell_quality(CUBE, [("hexahedron", np.array([range(1, 9)]))])
    with pytest.raises(ValueError, match="2-d integer array"):
        spacewarp.cell_quality(CUBE, [("hexahedron", np.zeros((1, 8)))])
    bad = CUBE.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="points"):
        spacewarp.cell_quality(bad, [("hexahedron", np.array([range(8)]))])


def test_read_volume_agrees_with_the_command(tmp_path: pathlib.Path, cli: pathlib.Path) -> None:
    grid = tmp_path / "airfoil.vtu"
    subprocess.run([str(cli), "primitive", "airfoil-grid", "--around", "32", "-o", str(grid)], check=True)
    points, cells = spacewarp.read_volume(grid)
    assert points.shape == (32 * 25 * 5, 3)
    assert [(name, block.shape) for name, block in cells] == [("hexahedron", (32 * 24 * 4, 8))]
    q = spacewarp.cell_quality(points, cells)
    info = subprocess.run([str(cli), "info", "--json", str(grid)], check=True, capture_output=True, text=True)
    report = json.loads(info.stdout)
    assert q["min"] == report["scaled_jacobian_min"] and q["inverted"] == report["inverted_cells"] == 0


FFD = """
[[deform]]
kind = "ffd"
origin = [-0.6, -0.6, -0.6]
lengths = [1.2, 1.2, 1.2]
control_points = [4, 4, 5]
basis = "{basis}"
moved = [[1, 1, 2, 0.1, 0.2, 0.3], [3, 3, 4, 0.7, 0.5, 0.8]]
"""


def ffd(basis: str, moved: list[list[float]] | None = None) -> spacewarp.Recipe:
    text = FFD.format(basis=basis)
    if moved is not None:
        text = text.split("moved")[0] + "moved = " + repr(moved) + "\n"
    return spacewarp.Recipe.from_toml(text)


@pytest.mark.parametrize("basis", ["bernstein", "bspline"])
def test_ffd_sensitivity_equals_finite_differences(basis: str) -> None:
    pytest.importorskip("scipy")
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.8, 0.8, (400, 3))
    r = ffd(basis)
    w = spacewarp.sensitivity(r, points)
    assert w.shape == (400, 80) and r.parameter_count == 80
    full = spacewarp.sensitivity(r, points, expand=True)
    assert full.shape == (1200, 240)
    # Control point (i, j, k) is column (i*ny + j)*nz + k; the base position of the
    # difference need not be its rest one (the map is linear in it).
    h = 1e-4
    for q in [0, 17, 47, 79]:
        i, j, k = q // 20, (q // 5) % 4, q % 5
        for c in range(3):
            rest = [-0.6 + 1.2 * i / 3, -0.6 + 1.2 * j / 3, -0.6 + 1.2 * k / 4]
            base = [[1, 1, 2, 0.1, 0.2, 0.3], [3, 3, 4, 0.7, 0.5, 0.8]]
            moved = {(m[0], m[1], m[2]): m[3:] for m in base}

            def shifted(sign: float) -> np.ndarray:
                target = list(moved.get((i, j, k), rest))
                target[c] += sign * h
                entries = {**moved, (i, j, k): target}
                return ffd(basis, [[*key, *val] for key, val in entries.items()]).apply(points)
            fd = (shifted(1.0) - shifted(-1.0)) / (2 * h)
            want = np.zeros_like(points)
            want[:, c] = w[:, [q]].toarray()[:, 0]
            assert np.allclose(fd, want, rtol=1e-7, atol=1e-7), (q, c)
            assert np.array_equal(full[:, [3 * q + c]].toarray()[:, 0].reshape(-1, 3), want)


def test_jvp_and_vjp_without_the_matrix() -> None:
    pytest.importorskip("scipy")
    rng = np.random.default_rng(5)
    points = rng.uniform(-0.7, 0.7, (5000, 3))
    r = ffd("bernstein")
    w = spacewarp.sensitivity(r, points)
    delta = rng.normal(size=(80, 3))
    assert np.allclose(r.jvp(points, delta), w @ delta, rtol=1e-12, atol=1e-12)
    g = rng.normal(size=(5000, 3))
    assert np.allclose(r.vjp(points, g), w.T @ g, rtol=1e-10, atol=1e-10)
    with pytest.raises(ValueError, match="delta"):
        r.jvp(points, delta[:5])
    twist = spacewarp.deformation("twist", angle_deg=30)
    assert twist.parameter_count is None
    with pytest.raises(ValueError, match="not"):
        spacewarp.sensitivity(twist, points)


def test_idw_sensitivity_in_the_deformed_control_points() -> None:
    pytest.importorskip("scipy")
    rng = np.random.default_rng(8)
    original = rng.uniform(-1, 1, (10, 3))
    deformed = original + rng.normal(scale=0.1, size=original.shape)
    points = rng.uniform(-1.2, 1.2, (300, 3))

    def idw(d: np.ndarray) -> spacewarp.Recipe:
        return spacewarp.deformation("idw", original=original, deformed=d)

    w = spacewarp.sensitivity(idw(deformed), points)
    assert w.shape == (300, 10)
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-13)
    h = 1e-5
    for q in (0, 9):
        d_plus, d_minus = deformed.copy(), deformed.copy()
        d_plus[q, 1] += h
        d_minus[q, 1] -= h
        fd = (idw(d_plus).apply(points) - idw(d_minus).apply(points)) / (2 * h)
        assert np.allclose(fd[:, 1], w[:, [q]].toarray()[:, 0], rtol=1e-7, atol=1e-7)
        assert np.allclose(fd[:, [0, 2]], 0.0, atol=1e-7)


def test_rbf_sensitivity_reproduces_its_control_points() -> None:
    pytest.importorskip("scipy")
    rng = np.random.default_rng(9)
    original = rng.uniform(-1, 1, (20, 3))
    deformed = original + rng.normal(scale=0.1, size=original.shape)
    r = spacewarp.deformation("rbf", original=original, deformed=deformed, kernel="thin_plate_spline", radius=0.5)
    points = rng.uniform(-1, 1, (100, 3))
    w = spacewarp.sensitivity(r, np.vstack([points, original]))
    # W @ Y is the deformation itself, and W is the identity at the control points.
    assert np.allclose(w @ deformed, r.apply(np.vstack([points, original])), atol=1e-9)
    assert np.allclose(w[100:].toarray(), np.eye(20), atol=1e-9)


def test_dmffd_sensitivity_in_its_targets() -> None:
    pytest.importorskip("scipy")
    points_at = np.array([[0.1, 0.2, 0.3], [-0.4, 0.1, 0.0]])

    def dmffd(moves: np.ndarray) -> spacewarp.Recipe:
        return spacewarp.deformation(
            "dmffd", origin=[-1, -1, -1], lengths=[2, 2, 2], control_points=[5, 5, 5],
            constraints=np.hstack([points_at, moves]), repair="none",
        )

    moves = np.array([[0.05, 0.0, 0.1], [0.0, -0.1, 0.02]])
    points = np.random.default_rng(2).uniform(-0.9, 0.9, (300, 3))
    w = spacewarp.sensitivity(dmffd(moves), points)
    assert w.shape == (300, 2)
    h = 1e-5
    for k in range(2):
        plus, minus = moves.copy(), moves.copy()
        plus[k, 0] += h
        minus[k, 0] -= h
        fd = (dmffd(plus).apply(points) - dmffd(minus).apply(points)) / (2 * h)
        assert np.allclose(fd[:, 0], w[:, [k]].toarray()[:, 0], rtol=1e-7, atol=1e-7)


def test_fields_are_listed_and_set_by_path() -> None:
    r = spacewarp.Recipe.from_toml('[[deform]]\nkind = "twist"\nrange = [-1.0, 1.0]\nangle_deg = 120.0\n')
    assert r.fields() == {"deform[0].angle_deg": 120.0, "deform[0].range[0]": -1.0, "deform[0].range[1]": 1.0}
    moved = r.with_fields({"deform[0].angle_deg": 30.0})
    assert moved.fields()["deform[0].angle_deg"] == 30.0 and r.fields()["deform[0].angle_deg"] == 120.0
    with pytest.raises(ValueError, match=r"deform\[0\]\.radius"):
        r.with_fields({"deform[0].radius": 1.0})
    with pytest.raises(ValueError, match="must be"):
        r.with_fields({"deform[0].range[1]": -2.0})


def test_the_tangent_of_a_twist_is_its_rotation_rate() -> None:
    # x' = R_z(angle * s(z)) x, s = (z + 1) / 2 on [-1, 1]: d x'/d angle = s * pi/180 * (z x x').
    r = spacewarp.Recipe.from_toml('[[deform]]\nkind = "twist"\nrange = [-1.0, 1.0]\nangle_deg = 120.0\n')
    points = np.random.default_rng(3).uniform(-0.9, 0.9, (200, 3))
    t = r.tangent(points, "deform[0].angle_deg")
    moved = r.apply(points)
    s = (points[:, 2] + 1) / 2
    exact = np.cross([0.0, 0.0, 1.0], moved) * (s * np.pi / 180)[:, None]
    assert np.allclose(t, exact, rtol=1e-9, atol=1e-12)
    # A direction over several fields is the sum of their tangents.
    both = r.tangent(points, {"deform[0].angle_deg": 2.0, "deform[0].range[1]": -0.5})
    parts = 2 * t - 0.5 * r.tangent(points, "deform[0].range[1]")
    assert np.allclose(both, parts, rtol=1e-8, atol=1e-10)


def test_the_tangent_of_a_nonlinear_kind_is_the_finite_difference() -> None:
    r = spacewarp.Recipe.load(RECIPES / "inflate.toml")
    points = np.random.default_rng(4).uniform(-1, 1, (200, 3))
    for path, value in list(r.fields().items())[:4]:
        h = 1e-6 * max(abs(value), 1.0)
        fd = (r.with_fields({path: value + h}).apply(points) - r.with_fields({path: value - h}).apply(points)) / (2 * h)
        assert np.allclose(r.tangent(points, path), fd, rtol=1e-6, atol=1e-7), path
    with pytest.raises(ValueError, match="direction"):
        r.tangent(points, 3.0)  # type: ignore[arg-type]
