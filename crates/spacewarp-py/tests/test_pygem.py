"""spacewarp.pygem against PyGeM's own outputs (tests/pygem_reference/)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REFERENCE, reference

from spacewarp import pygem


def _ffd_of(case: dict, cls=pygem.FFD) -> pygem.FFD:
    p = case["parameters"]
    ffd = cls(p["n_control_points"])
    ffd.box_origin = np.array(p["box_origin"])
    ffd.box_length = np.array(p["box_length"])
    ffd.rot_angle = np.array(p["rot_angle_deg"])
    ffd.array_mu_x = np.array(p["array_mu_x"])
    ffd.array_mu_y = np.array(p["array_mu_y"])
    ffd.array_mu_z = np.array(p["array_mu_z"])
    return ffd


@pytest.mark.parametrize("case", reference("ffd_cases.json"), ids=lambda c: c["name"])
def test_ffd_matches_pygem(case: dict) -> None:
    ffd = _ffd_of(case)
    out = ffd(np.array(case["input_points"]))
    assert np.abs(out - np.array(case["output_points"])).max() < 1e-12
    assert np.abs(ffd.rotation_matrix - np.array(case["parameters"]["rotation_matrix"])).max() < 1e-15
    assert np.abs(ffd.control_points(deformed=False) - np.array(case["control_points_undeformed"])).max() < 1e-12
    assert np.abs(ffd.control_points() - np.array(case["control_points_deformed"])).max() < 1e-12


def test_ffd_tutorial_script_runs_with_only_the_import_changed() -> None:
    # PyGeM's tutorial: build, set array_mu_x[...], call.
    from spacewarp.pygem import FFD

    ffd = FFD([2, 2, 2])
    ffd.box_length = [2.0, 2.0, 2.0]
    ffd.box_origin = [-1.0, -1.0, -1.0]
    ffd.array_mu_x[1, 1, 1] = 0.5
    ffd.array_mu_z[0, 0, 0] = -0.25
    mesh = np.random.default_rng(1).uniform(-1, 1, (500, 3))
    new = ffd(mesh)
    assert new.shape == mesh.shape
    # Trilinear (2×2×2) FFD: the corner (1, 1, 1) moves by 0.5 × box length along x.
    corner = ffd(np.array([[1.0, 1.0, 1.0], [-1.0, -1.0, -1.0], [0.0, 0.0, 0.0]]))
    assert np.allclose(corner[0], [2.0, 1.0, 1.0], atol=1e-14)
    assert np.allclose(corner[1], [-1.0, -1.0, -1.5], atol=1e-14)
    # The centre moves by the mean of the corner weights times the box length.
    assert np.allclose(corner[2], [0.5 * 2 / 8, 0.0, -0.25 * 2 / 8], atol=1e-14)
    ffd.reset_weights()
    assert np.array_equal(ffd(mesh), mesh)


def test_ffd_points_on_the_box_faces_move_unlike_pygem_issue_272() -> None:
    ffd = pygem.FFD([2, 2, 2])
    ffd.array_mu_x[:] = 0.1
    out = ffd(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [1.5, 0.5, 0.5]]))
    assert np.allclose(out[:2, 0], [0.1, 1.1], atol=1e-15)
    assert out[2, 0] == 1.5  # outside the box: unchanged


def test_ffd_prm_case_matches_pygem_and_round_trips(tmp) -> None:
    import json

    case = json.loads((REFERENCE / "ffd_3x2x4_prm_case.json").read_text())
    ffd = pygem.FFD()
    ffd.read_parameters(str(REFERENCE / "ffd_3x2x4.prm"))
    assert list(ffd.n_control_points) == [3, 2, 4]
    out = ffd(np.array(case["input_points"]))
    assert np.abs(out - np.array(case["output_points"])).max() < 1e-12
    path = str(tmp / "again.prm")
    ffd.write_parameters(path)
    again = pygem.FFD()
    again.read_parameters(path)
    for name in ("box_origin", "box_length", "rot_angle", "array_mu_x", "array_mu_y", "array_mu_z"):
        assert np.array_equal(getattr(ffd, name), getattr(again, name)), name


def test_a_missing_prm_file_is_written_with_the_defaults_as_pygem_does(tmp) -> None:
    path = tmp / "new.prm"
    pygem.FFD([3, 3, 3]).read_parameters(str(path))
    assert path.exists()
    back = pygem.FFD()
    back.read_parameters(str(path))
    assert list(back.n_control_points) == [3, 3, 3]


def test_a_bad_prm_file_names_its_line(tmp) -> None:
    path = tmp / "bad.prm"
    path.write_text("[Box info]\nn control points x: two\n")
    with pytest.raises(ValueError, match=r"bad\.prm.*line 2"):
        pygem.FFD().read_parameters(str(path))


def test_fit_to_points_boxes_the_points_with_padding() -> None:
    pts = np.random.default_rng(2).uniform([0, 1, 2], [1, 3, 6], (300, 3))
    ffd = pygem.FFD([3, 3, 3])
    ffd.fit_to_points(pts, padding_factor=0.1)
    lo, hi = pts.min(0), pts.max(0)
    assert np.allclose(ffd.box_origin, lo - 0.1 * (hi - lo))
    assert np.allclose(ffd.box_origin + ffd.box_length, hi + 0.1 * (hi - lo))
    ffd.array_mu_y[1, 1, 1] = 0.2
    moved = ffd(pts)
    assert np.all(np.abs(moved - pts).sum(1) > 0)  # every point is inside, and moves


@pytest.mark.parametrize("case", reference("rbf_cases.json"), ids=lambda c: c["name"])
def test_rbf_matches_pygem(case: dict) -> None:
    p = case["parameters"]
    rbf = pygem.RBF(
        case["original_control_points"], case["deformed_control_points"], func=p["func"], radius=p["radius"],
        extra_parameter=p["extra_parameter"] or None,
    )
    out = rbf(np.array(case["input_points"]))
    assert np.abs(out - np.array(case["output_points"])).max() < 1e-9
    assert rbf.n_control_points == case["n_control_points"]
    # The solved weights, in PyGeM's layout (kernel weights, constant, Qᵀ).
    weights = np.array(case["weights"])
    assert rbf.weights.shape == weights.shape == (case["n_control_points"] + 4, 3)
    assert np.abs(rbf.weights - weights).max() < 1e-9 * max(1.0, np.abs(weights).max())
    assert rbf.weights is rbf.weights, "solved once per set of parameters"


@pytest.mark.parametrize("case", reference("idw_cases.json"), ids=lambda c: c["name"])
def test_idw_matches_pygem(case: dict) -> None:
    idw = pygem.IDW(case["original_control_points"], case["deformed_control_points"], power=case["parameters"]["power"])
    out = idw(np.array(case["input_points"]))
    assert np.abs(out - np.array(case["output_points"])).max() < 1e-12


def test_rbf_and_idw_parameter_files_as_pygem_wrote_them(tmp) -> None:
    rbf = pygem.RBF()
    rbf.read_parameters(str(REFERENCE / "rbf_thin_plate_6.prm"))
    assert rbf.n_control_points == 6 and rbf.radius == 0.7
    idw = pygem.IDW()
    idw.read_parameters(str(REFERENCE / "idw_p3_6.prm"))
    assert idw.power == 3 and len(idw.original_control_points) == 6
    pts = np.random.default_rng(3).uniform(0, 1, (50, 3))
    for obj, cls, name in ((rbf, pygem.RBF, "r.prm"), (idw, pygem.IDW, "i.prm")):
        obj.write_parameters(str(tmp / name))
        again = cls()
        again.read_parameters(str(tmp / name))
        assert np.array_equal(again(pts), obj(pts))


def test_defaults_are_the_identity_on_the_unit_cube() -> None:
    pts = np.random.default_rng(4).uniform(0, 1, (100, 3))
    assert np.abs(pygem.RBF()(pts) - pts).max() < 1e-12
    assert np.abs(pygem.IDW()(pts) - pts).max() < 1e-15


@pytest.mark.parametrize("case", reference("constrained_ffd_cases.json"), ids=lambda c: c["name"])
def test_constrained_ffds_match_pygem(case: dict) -> None:
    n = case["n_control_points"]
    pts = np.array(case["input_points"])
    if case["class"] == "VFFD":
        c = pygem.VFFD(np.array(case["triangles"]), case["fixval"], n)
    else:
        c = pygem.BFFD(case["fixval"], n)
    # The reference stores the weights axis first: mu[axis][i][j][k].
    mu0 = np.array(case["initial_array_mu"])
    c.array_mu_x, c.array_mu_y, c.array_mu_z = (mu0[k].copy() for k in range(3))
    c.adjust_control_points(pts)
    mu = np.stack([c.array_mu_x, c.array_mu_y, c.array_mu_z])
    assert np.abs(mu - np.array(case["adjusted_array_mu"])).max() < 1e-9
    out = c(pts)
    assert np.abs(out - np.array(case["output_points"])).max() < 1e-9
    assert np.abs(c.fun(out) - np.array(case["fixval"])).max() < 1e-9


def test_cffd_meets_an_affine_constraint_of_any_function() -> None:
    pts = np.random.default_rng(5).uniform(0.1, 0.9, (40, 3))
    weights = np.linspace(0.5, 1.5, 40)

    def fun(x):
        return np.array([np.sum(weights * (x[:, 0] + 2 * x[:, 1] - x[:, 2])) / 40.0])

    # The default fun_mask: the constraint depends on every axis, a third of
    # the change each.
    c = pygem.CFFD(np.array([0.7]), fun, [3, 3, 3])
    c.adjust_control_points(pts)
    assert abs(fun(c.ffd(pts))[0] - 0.7) < 1e-9
    assert c.array_mu_x.any() and c.array_mu_y.any() and c.array_mu_z.any()
    # Only the x weights allowed to move, the constraint said to depend on x alone.
    mask = np.zeros((3, 3, 3, 3), dtype=bool)
    mask[..., 0] = True
    c2 = pygem.CFFD(np.array([0.7]), fun, [3, 3, 3], ffd_mask=mask, fun_mask=np.array([[True, False, False]]))
    c2.adjust_control_points(pts)
    assert abs(fun(c2.ffd(pts))[0] - 0.7) < 1e-9
    assert not c2.array_mu_y.any() and not c2.array_mu_z.any()


def test_custom_deformation_vectorised_and_per_point() -> None:
    pts = np.random.default_rng(6).uniform(-1, 1, (20, 3))
    assert np.array_equal(pygem.CustomDeformation(lambda x: x + x**2)(pts), pts + pts**2)

    def per_point(x):
        x0, x1, x2 = x
        return [x0**2, x1, x2]

    out = pygem.CustomDeformation(per_point)(pts)
    assert np.array_equal(out[:, 0], pts[:, 0] ** 2)
