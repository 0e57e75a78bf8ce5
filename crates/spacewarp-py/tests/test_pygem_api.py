"""spacewarp.pygem's API against PyGeM's: its modules and names, the kernel
factory, the RBF kernel as a function (named or the user's), the printed
forms, and plotting (tests/pygem_reference/api_cases.json)."""

from __future__ import annotations

import importlib
import json
import re

import numpy as np
import pytest
from conftest import REFERENCE

from spacewarp import pygem
from spacewarp.pygem import RBF, IDW, RBFFactory

API = json.loads((REFERENCE / "api_cases.json").read_text())

# PyGeM's modules and the public names each defines.
MODULES = {
    "deformation": ["Deformation"],
    "ffd": ["FFD"],
    "rbf": ["RBF"],
    "rbf_factory": ["RBFFactory"],
    "idw": ["IDW"],
    "cffd": ["CFFD"],
    "bffd": ["BFFD"],
    "vffd": ["VFFD"],
    "custom_deformation": ["CustomDeformation"],
}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_each_of_pygems_modules_is_a_submodule_with_its_names(module: str) -> None:
    sub = importlib.import_module(f"spacewarp.pygem.{module}")
    assert getattr(pygem, module) is sub
    for name in MODULES[module]:
        # The same class from the package and from the submodule, as in PyGeM.
        assert getattr(sub, name) is getattr(pygem, name), name
        assert name in pygem.__all__ and module in pygem.__all__


def test_the_version_is_the_pygem_api_followed() -> None:
    assert pygem.__version__ == "2.0.0"
    # PyGeM's tutorial 7 imports, with only the package changed.
    from spacewarp.pygem.cffd import CFFD
    from spacewarp.pygem.bffd import BFFD
    from spacewarp.pygem.vffd import VFFD

    assert issubclass(BFFD, CFFD) and issubclass(VFFD, CFFD) and issubclass(CFFD, pygem.FFD)
    assert issubclass(pygem.FFD, pygem.Deformation) and issubclass(RBF, pygem.Deformation)


def test_the_factory_lists_pygems_kernels_and_refuses_other_names() -> None:
    assert RBFFactory.bases == API["rbf_factory"]["bases"]
    with pytest.raises(NameError, match="no_such_kernel"):
        RBFFactory("no_such_kernel")


@pytest.mark.parametrize(
    "case", API["rbf_factory"]["values"], ids=lambda c: f"{c['name']}-r{c['r']}-k{c['k']}"
)
def test_each_kernel_gives_pygems_values(case: dict) -> None:
    kernel = RBFFactory(case["name"])
    assert kernel is getattr(RBFFactory, case["name"])
    x = np.array(API["rbf_factory"]["distances"])
    args = {} if case["k"] is None else {"k": case["k"]}
    got = kernel(x, case["r"], **args)
    want = np.array(case["values"])
    assert np.allclose(got, want, rtol=1e-13, atol=1e-15), (got, want)


def _controls(seed: int, n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (n, 3))
    return x, x + rng.normal(0, 0.05, (n, 3))


def test_the_basis_is_the_kernel_function_as_in_pygem() -> None:
    rbf = RBF(func="thin_plate_spline")
    assert rbf.basis is RBFFactory("thin_plate_spline")
    rbf.basis = "gaussian_spline"
    assert rbf.basis is RBFFactory.gaussian_spline
    with pytest.raises(NameError):
        rbf.basis = "gauss"
    with pytest.raises(TypeError):
        rbf.basis = 3


@pytest.mark.parametrize("name", ["gaussian_spline", "thin_plate_spline", "multi_quadratic_biharmonic_spline"])
def test_a_callable_kernel_runs_in_python_and_agrees_with_the_named_one(name: str) -> None:
    x, y = _controls(3)
    points = np.random.default_rng(4).uniform(-0.2, 1.2, (300, 3))
    named = RBF(x, y, func=name, radius=0.8)
    named_function = RBFFactory(name)
    # The same formula, but not the factory's function: the slow path.
    mine = RBF(x, y, func=lambda d, r, **extra: named_function(d, r, **extra), radius=0.8)
    assert np.abs(mine(points) - named(points)).max() < 1e-10
    assert np.abs(mine.weights - named.weights).max() < 1e-8 * np.abs(named.weights).max()
    # It interpolates: the control points go where they were sent.
    assert np.abs(mine(x) - y).max() < 1e-10


def test_a_callable_kernel_with_its_own_parameters_and_no_file() -> None:
    x, y = _controls(5)
    rbf = RBF(x, y, func=lambda d, r, eps=1.0: np.exp(-eps * (d / r) ** 2), radius=0.6, extra_parameter={"eps": 2.0})
    assert np.abs(rbf(x) - y).max() < 1e-9
    with pytest.raises(ValueError, match="callable kernel has no name"):
        rbf.write_parameters("never-written.prm")


def test_weights_are_computed_settable_and_laid_out_as_pygems() -> None:
    x, y = _controls(6)
    rbf = RBF(x, y, func="gaussian_spline", radius=0.7)
    w = rbf.weights
    assert w.shape == (len(x) + 4, 3)
    # out(p) = Σ W_i φ(|p − X_i|) + c + p Qᵀ, from the weights alone.
    p = np.random.default_rng(7).uniform(0, 1, (50, 3))
    d = np.linalg.norm(p[:, None, :] - x[None, :, :], axis=-1)
    by_hand = RBFFactory.gaussian_spline(d, 0.7) @ w[: len(x)] + w[len(x)] + p @ w[len(x) + 1 :]
    assert np.abs(by_hand - rbf(p)).max() < 1e-12
    rbf.weights = np.zeros_like(w)
    assert np.array_equal(rbf.weights, np.zeros_like(w))
    rbf.compute_weights()
    assert np.abs(rbf.weights - w).max() == 0.0
    # New control points: new weights.
    rbf.deformed_control_points = x
    assert np.abs(rbf.weights[: len(x)]).max() < 1e-9


def _without_address(text: str) -> str:
    return re.sub(r" at 0x[0-9a-f]+>", " at ADDRESS>", text)


def test_str_of_rbf_and_idw_is_pygems() -> None:
    case = API["rbf_written"]
    rbf = RBF(case["original_control_points"], case["deformed_control_points"], func=case["func"], radius=case["radius"])
    assert _without_address(str(rbf)) == _without_address(case["str"])
    case = API["idw_written"]
    idw = IDW(case["original_control_points"], case["deformed_control_points"], power=case["power"])
    assert str(idw) == case["str"]


def test_plot_points_needs_matplotlib_and_says_so_or_saves(tmp_path) -> None:
    rbf = RBF()
    try:
        import matplotlib

        matplotlib.use("Agg")
    except ImportError:
        with pytest.raises(ImportError, match="pip install matplotlib"):
            rbf.plot_points(str(tmp_path / "points.png"))
        return
    rbf.plot_points(str(tmp_path / "points.png"))
    assert (tmp_path / "points.png").stat().st_size > 0


def _written(tmp_path, obj, name: str) -> str:
    path = tmp_path / name
    obj.write_parameters(str(path))
    return path.read_text()


def _lines_differing(a: str, b: str) -> list[int]:
    la, lb = a.split("\n"), b.split("\n")
    assert len(la) == len(lb)
    return [i for i, (x, y) in enumerate(zip(la, lb)) if x != y]


def test_ffd_files_are_pygems_byte_for_byte(tmp_path) -> None:
    assert _written(tmp_path, pygem.FFD(), "default.prm") == (REFERENCE / "ffd_default_written.prm").read_text()
    case = API["ffd_control_points"]
    ffd = pygem.FFD(case["n_control_points"])
    ffd.box_origin = np.array(case["box_origin"])
    ffd.box_length = np.array(case["box_length"])
    ffd.rot_angle = np.array(case["rot_angle"])
    for i, j, k, axis, w in case["mu"]:
        getattr(ffd, f"array_mu_{axis}")[i, j, k] = w
    assert _written(tmp_path, ffd, "set.prm") == (REFERENCE / "ffd_2x3x2_written.prm").read_text()


def test_rbf_files_are_pygems_but_name_the_kernel_in_use(tmp_path) -> None:
    assert _written(tmp_path, RBF(), "default.prm") == (REFERENCE / "rbf_default_written.prm").read_text()
    case = API["rbf_written"]
    rbf = RBF(case["original_control_points"], case["deformed_control_points"], func=case["func"], radius=case["radius"])
    mine, theirs = _written(tmp_path, rbf, "mq.prm"), (REFERENCE / "rbf_mq_5_written.prm").read_text()
    # PyGeM writes gaussian_spline whatever the kernel; the rest is the same.
    (line,) = _lines_differing(mine, theirs)
    assert (mine.split("\n")[line], theirs.split("\n")[line]) == (
        "basis function: multi_quadratic_biharmonic_spline",
        "basis function: gaussian_spline",
    )
    back = RBF()
    back.read_parameters(str(tmp_path / "mq.prm"))
    assert back.basis is RBFFactory.multi_quadratic_biharmonic_spline
    assert np.array_equal(back.deformed_control_points, rbf.deformed_control_points)


def test_idw_files_are_pygems_but_keep_the_first_deformed_point(tmp_path) -> None:
    case = API["idw_written"]
    idw = IDW(case["original_control_points"], case["deformed_control_points"], power=case["power"])
    mine, theirs = _written(tmp_path, idw, "idw.prm"), (REFERENCE / "idw_p3_4_written.prm").read_text()
    (line,) = _lines_differing(mine, theirs)
    first = lambda p: "   ".join(repr(float(v)) for v in p)  # noqa: E731
    assert mine.split("\n")[line] == "deformed control points: " + first(case["deformed_control_points"][0])
    assert theirs.split("\n")[line] == "deformed control points: " + first(case["original_control_points"][0])
    back = IDW()
    back.read_parameters(str(tmp_path / "idw.prm"))
    assert np.array_equal(back.deformed_control_points, np.array(case["deformed_control_points"]))


def test_one_control_point_on_an_axis_is_a_constant_along_it() -> None:
    # PyGeM's tutorial 7: FFD([8, 8, 1]). Degree 0 along z: the one layer of
    # weights moves every height alike, as two equal layers do (B₀¹ + B₁¹ = 1).
    rng = np.random.default_rng(8)
    flat, thick = pygem.FFD([4, 3, 1]), pygem.FFD([4, 3, 2])
    for axis in "xyz":
        w = rng.normal(0, 0.1, (4, 3))
        getattr(flat, f"array_mu_{axis}")[:, :, 0] = w
        getattr(thick, f"array_mu_{axis}")[:] = w[:, :, None]
    points = rng.uniform(0, 1, (400, 3))
    assert np.abs(flat(points) - thick(points)).max() < 1e-14
    assert np.abs(flat(points) - points).max() > 0.01
    with pytest.raises(ValueError, match="≥ 1"):
        pygem.FFD([3, 0, 3])


def _ffd_from(attributes: dict, n) -> pygem.FFD:
    ffd = pygem.FFD(n)
    for name in ("box_origin", "box_length", "rot_angle", "array_mu_x", "array_mu_y", "array_mu_z"):
        setattr(ffd, name, np.array(attributes[name], dtype=np.float64))
    return ffd


@pytest.mark.parametrize("case", API["ffd_reflect"], ids=lambda c: f"axis{c['axis']}")
def test_reflect_gives_pygems_lattice_and_outputs(case: dict) -> None:
    ffd = _ffd_from(case["before"], case["n_control_points"])
    mirrored = ffd.reflect(axis=case["axis"], in_place=False)
    # The original is left as it was.
    assert list(ffd.n_control_points) == case["n_control_points"]
    after = case["after"]
    assert list(mirrored.n_control_points) == after["n_control_points"]
    for name in ("box_origin", "box_length", "rot_angle", "array_mu_x", "array_mu_y", "array_mu_z"):
        assert np.array_equal(getattr(mirrored, name), np.array(after[name])), name
    out = mirrored(np.array(case["points"]))
    assert np.abs(out - np.array(case["reflected_outputs"])).max() < 1e-12
    assert ffd.reflect(axis=case["axis"]) is None
    assert list(ffd.n_control_points) == after["n_control_points"]


def test_reflect_refuses_a_bad_axis_and_a_moved_symmetry_plane() -> None:
    ffd = pygem.FFD([3, 3, 3])
    with pytest.raises(ValueError, match="0, 1, or 2"):
        ffd.reflect(axis=3)
    ffd.array_mu_y[1, -1, 2] = 0.1
    with pytest.raises(RuntimeError, match="symmetry plane"):
        ffd.reflect(axis=1)
    ffd.reflect(axis=0)  # the plane x = L moves along y only: allowed
    assert list(ffd.n_control_points) == [5, 3, 3]


def test_psi_maps_the_box_to_the_unit_cube_and_t_is_the_deformation_there() -> None:
    ffd = pygem.FFD([3, 2, 4])
    ffd.box_origin = np.array([0.2, -0.4, 1.0])
    ffd.box_length = np.array([1.5, 0.7, 2.0])
    ffd.rot_angle = np.array([10.0, -25.0, 40.0])
    rng = np.random.default_rng(9)
    for name in ("array_mu_x", "array_mu_y", "array_mu_z"):
        setattr(ffd, name, rng.normal(0, 0.1, (3, 2, 4)))
    frame = ffd.position_vertices - ffd.box_origin
    assert np.abs(ffd.psi(frame) - ffd.reference_frame).max() < 1e-15
    q = rng.uniform(-1, 1, (50, 3))
    assert np.abs(ffd.inverse_psi(ffd.psi(q)) - q).max() < 1e-14
    # Inside the cube, T is the deformation read in the box's frame.
    u = rng.uniform(0, 1, (200, 3))
    physical = ffd.inverse_psi(u) + ffd.box_origin
    by_t = ffd.inverse_psi(ffd.T(u)) + ffd.box_origin
    assert np.abs(by_t - ffd(physical)).max() < 1e-12
    # A trilinear lattice with one weight: T's shift is that weight times u_x u_y u_z.
    one = pygem.FFD([2, 2, 2])
    one.array_mu_x[1, 1, 1] = 0.3
    shifted = one.T(u)
    assert np.abs(shifted[:, 0] - (u[:, 0] + 0.3 * u[:, 0] * u[:, 1] * u[:, 2])).max() < 1e-15
    assert np.array_equal(shifted[:, 1:], u[:, 1:])


def test_any_number_of_control_points_on_an_axis_against_exact_values() -> None:
    from fractions import Fraction
    from math import comb

    # Σ_i (i/d)² B_i^d(t) = t² (d − 1)/d + t/d exactly (degree elevation of t²).
    for n in (17, 25, 60):
        d = n - 1
        ffd = pygem.FFD([n, 2, 3])
        ffd.array_mu_x[:] = (np.arange(n) / d)[:, None, None] ** 2
        ts = [Fraction(1, 3), Fraction(2, 7), Fraction(1, 2), Fraction(9, 10), Fraction(0), Fraction(1)]
        points = np.array([[float(t), 0.25, 0.75] for t in ts])
        out = ffd(points)
        for row, t in zip(out, ts):
            exact = t + t * t * (d - 1) / d + t / d
            assert abs(row[0] - float(exact)) < 1e-14, (n, t)
            assert row[1] == 0.25 and row[2] == 0.75
    # Random weights at degree 39: the sum of exact rational Bernstein values.
    rng = np.random.default_rng(10)
    ffd = pygem.FFD([40, 1, 1])
    ffd.array_mu_z[:, 0, 0] = rng.normal(0, 0.1, 40)
    for t in (Fraction(1, 5), Fraction(5, 8)):
        exact = sum(
            Fraction(float(w)) * comb(39, i) * t**i * (1 - t) ** (39 - i) for i, w in enumerate(ffd.array_mu_z[:, 0, 0])
        )
        got = ffd(np.array([[float(t), 0.5, 0.5]]))[0, 2]
        assert abs(got - (0.5 + float(exact))) < 1e-14
    # Points outside the box stay where they are.
    assert np.array_equal(ffd(np.array([[1.5, 0.5, 0.5]])), np.array([[1.5, 0.5, 0.5]]))


def test_the_numpy_lattice_agrees_with_the_rust_one_where_both_run() -> None:
    rng = np.random.default_rng(11)
    rust = pygem.FFD([16, 3, 2])
    rust.rot_angle = np.array([5.0, 10.0, -20.0])
    for name in ("array_mu_x", "array_mu_y", "array_mu_z"):
        setattr(rust, name, rng.normal(0, 0.05, (16, 3, 2)))
    points = rng.uniform(-0.1, 1.1, (300, 3))
    # 16 along x, the most the Rust kernel takes: the numpy path (psi, T,
    # inverse_psi), which larger lattices use, gives the same points.
    u = rust.psi(points - rust.box_origin)
    inside = np.all((u >= 0) & (u <= 1), axis=1)
    by_numpy = points.copy()
    by_numpy[inside] = rust.inverse_psi(rust.T(u[inside])) + rust.box_origin
    assert np.abs(rust(points) - by_numpy).max() < 1e-12


def test_errors_are_of_pygems_types(tmp_path) -> None:
    for obj in (pygem.FFD(), RBF(), IDW()):
        for method in (obj.read_parameters, obj.write_parameters):
            with pytest.raises(TypeError, match="filename must be a string"):
                method(3)
    # An RBF file whose point counts differ: PyGeM's TypeError (and a ValueError).
    path = tmp_path / "uneven.prm"
    RBF().write_parameters(str(path))
    text = path.read_text().replace("                         1.0   1.0   1.0\n", "", 1)
    path.write_text(text)
    with pytest.raises(TypeError, match="differ in number") as caught:
        RBF().read_parameters(str(path))
    assert isinstance(caught.value, ValueError)


def test_rbf_at_scale_sparse_for_the_compact_kernel_and_limits_named() -> None:
    """The compact kernel's sparse solve (from 1 000 control points)
    interpolates its control points and agrees with PyGeM's dense formula
    evaluated in numpy; past the dense limit the error names it and its
    reason, and points to the compact kernel."""
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, (1500, 3))
    y = x + 0.02 * np.sin(3 * x[:, [1, 2, 0]])
    rbf = RBF(x, y, func="beckert_wendland_c2_basis", radius=0.2)
    assert np.abs(rbf(x) - y).max() < 1e-9
    # PyGeM's own formula: the dense (n + 4) system by numpy, then its sum.
    n = len(x)
    phi = RBFFactory("beckert_wendland_c2_basis")
    d = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    h = np.zeros((n + 4, n + 4))
    h[:n, :n] = phi(d, 0.2)
    h[:n, n] = h[n, :n] = 1.0
    h[:n, n + 1 :] = x
    h[n + 1 :, :n] = x.T
    rhs = np.zeros((n + 4, 3))
    rhs[:n] = y
    w = np.linalg.solve(h, rhs)
    pts = rng.uniform(-0.1, 1.1, (400, 3))
    dp = np.sqrt(((pts[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    want = phi(dp, 0.2) @ w[:n] + w[n] + pts @ w[n + 1 :]
    assert np.abs(rbf(pts) - want).max() < 1e-8
    many = np.zeros((30_001, 3))
    with pytest.raises(ValueError, match=r"at most 30000 control points.*8 \(n \+ 4\)² bytes.*beckert_wendland_c2_basis"):
        RBF(many, many, func="thin_plate_spline")
