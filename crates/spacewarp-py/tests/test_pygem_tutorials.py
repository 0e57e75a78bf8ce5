"""PyGeM's tutorials (mathLab/PyGeM, tutorials/), step by step, with only the
package of their imports changed: `pygem` → `spacewarp.pygem`. Their
plotting is left out; where a tutorial reads a file of PyGeM's own test data
(a parameter file, an OpenFOAM mesh, the Stanford bunny), a file or shape
made here stands in. Each checks what the tutorial's step shows, by a
property of the method."""

from __future__ import annotations

import numpy as np
import pytest

from spacewarp import pygem


def mesh_points(num_pts: int = 2000) -> np.ndarray:
    """Tutorials 1 and 7's points: a Fibonacci sphere of radius 1."""
    indices = np.arange(0, num_pts, dtype=float) + 0.5
    phi = np.arccos(1 - 2 * indices / num_pts)
    theta = np.pi * (1 + 5**0.5) * indices
    return np.array([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)]).T


def cube_lattice(n: int = 10) -> np.ndarray:
    """Tutorials 3 and 4's 10 × 10 × 10 lattice of the unit cube."""
    v = np.linspace(0, 1, n)
    z, y, x = np.meshgrid(v, v, v)
    return np.array([x.ravel(), y.ravel(), z.ravel()]).T


def test_tutorial_1_ffd_on_a_sphere() -> None:
    from spacewarp.pygem import FFD

    assert isinstance(pygem.__version__, str)
    mesh = mesh_points()
    ffd = FFD([2, 2, 2])
    assert "n_control_points = [2 2 2]" in str(ffd)
    assert ffd.array_mu_x[1, 1, 1] == 0.0 and ffd.array_mu_z[1, 1, 1] == 0.0
    ffd.array_mu_x[1, 1, 1] = 2
    ffd.array_mu_z[1, 1, 1] = 0.8
    new_mesh = ffd(mesh)
    assert isinstance(new_mesh, np.ndarray) and new_mesh.shape == (2000, 3)
    # Trilinear: a point u of the unit box moves by (2, 0, 0.8) u_x u_y u_z.
    inside = np.all((mesh >= 0) & (mesh <= 1), axis=1)
    assert inside.sum() > 100
    w = np.prod(mesh[inside], axis=1)[:, None]
    assert np.abs(new_mesh[inside] - (mesh[inside] + w * [2.0, 0.0, 0.8])).max() < 1e-14
    assert np.array_equal(new_mesh[~inside], mesh[~inside])
    assert np.abs(ffd.control_points()[-1] - [3.0, 1.0, 1.8]).max() < 1e-15


def _cube_file(tmp_path, cls, name: str, **kwargs):
    """A parameter file like PyGeM's cube tests': the 8 corners of the unit
    cube (the first not exactly a corner), 3 of them moved."""
    original = np.array(
        [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]]
    )
    original[0] = [0.05, 0.05, 0.05]
    deformed = original.copy()
    deformed[[1, 4, 7]] += [[0.2, 0.1, 0.3], [-0.1, 0.3, 0.2], [0.3, 0.2, 0.4]]
    cls(original, deformed, **kwargs).write_parameters(str(tmp_path / name))
    return original, deformed, str(tmp_path / name)


def test_tutorial_3_rbf_on_a_cube(tmp_path) -> None:
    from spacewarp.pygem import RBF

    original, deformed, path = _cube_file(tmp_path, RBF, "parameters_rbf_cube.prm", func="gaussian_spline", radius=0.5)
    rbf = RBF()
    rbf.read_parameters(filename=path)
    assert rbf.basis is pygem.RBFFactory.gaussian_spline and rbf.radius == 0.5
    mesh = cube_lattice()
    new_mesh = rbf(mesh)
    assert new_mesh.shape == mesh.shape
    # RBF interpolates: the control points go where the file sends them.
    assert np.abs(rbf(original) - deformed).max() < 1e-10


def test_tutorial_4_idw_on_a_cube(tmp_path) -> None:
    from spacewarp.pygem import IDW

    original, deformed, path = _cube_file(tmp_path, IDW, "parameters_idw_cube.prm", power=2)
    idw = IDW()
    idw.read_parameters(filename=path)
    new_mesh = idw(cube_lattice())
    assert new_mesh.shape == (1000, 3)
    assert np.abs(idw(original) - deformed).max() < 1e-14
    # Every output is the input moved by a convex combination of the moves.
    moves = deformed - original
    shift = new_mesh - cube_lattice()
    assert np.all(shift >= moves.min(axis=0) - 1e-15) and np.all(shift <= moves.max(axis=0) + 1e-15)


def test_tutorial_6_ffd_then_rbf_on_a_mesh_around_an_obstacle() -> None:
    from spacewarp.pygem import FFD, RBF

    # The OpenFOAM mesh of a cylinder in a channel, made here: its obstacle
    # (a cylinder of radius 1 at z = ±0.5), its walls and the points between.
    t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    obstacle = np.vstack([np.c_[np.cos(t), np.sin(t), np.full(60, z)] for z in (-0.5, 0.5)])
    s = np.linspace(-4, 4, 17)
    ring = np.vstack([np.c_[s, np.full(17, -4)], np.c_[s, np.full(17, 4)], np.c_[np.full(17, -4), s], np.c_[np.full(17, 4), s]])
    walls = np.vstack([np.c_[ring, np.full(len(ring), z)] for z in (-0.5, 0.5)])
    gx, gy = np.meshgrid(np.linspace(-3.5, 3.5, 15), np.linspace(-3.5, 3.5, 15))
    between = np.c_[gx.ravel(), gy.ravel()]
    between = between[np.hypot(between[:, 0], between[:, 1]) > 1.3]
    points = np.vstack([obstacle, walls] + [np.c_[between, np.full(len(between), z)] for z in (-0.5, 0.5)])

    ffd = FFD([2, 2, 2])
    ffd.box_origin = np.array([-2.6, -2.6, -1.1])
    ffd.box_length = np.array([5.2, 5.2, 2.2])
    ffd.array_mu_x[1, 1, 0] = 0.3
    ffd.array_mu_y[1, 1, 0] = 0.3
    ffd.array_mu_x[1, 1, 1] = 0.3
    ffd.array_mu_y[1, 1, 1] = 0.3
    new_obstacle = ffd(obstacle)
    assert np.abs(new_obstacle - obstacle).max() > 0.1

    undeformed_points = np.vstack([walls, obstacle])
    deformed_points = np.vstack([walls, new_obstacle])
    undeformed_points, uindexes = np.unique(undeformed_points, return_index=True, axis=0)
    deformed_points = deformed_points[uindexes]
    rbf = RBF(original_control_points=undeformed_points, deformed_control_points=deformed_points, radius=5)
    new_mesh_points = rbf(points)
    # The walls stay, the obstacle takes the FFD's shape, the rest follows, to
    # the round-off of the interpolation: a Gaussian as wide as the channel
    # makes its system badly conditioned (about 10¹⁹, in PyGeM as here), its
    # weights reach 10⁹, and a backward-stable solve and sum leave residuals
    # up to about (n + 4)·ε·max|W| (a change of one ulp in the inputs moves
    # them by 10⁻⁶ to 10⁻⁵).
    n = len(obstacle)
    move = np.abs(new_obstacle - obstacle).max()
    noise = (len(undeformed_points) + 4) * np.finfo(np.float64).eps * np.abs(rbf.weights).max()
    assert noise < 1e-3 * move
    assert np.abs(new_mesh_points[:n] - new_obstacle).max() < noise
    assert np.abs(new_mesh_points[n : n + len(walls)] - walls).max() < noise
    assert np.all(np.isfinite(new_mesh_points))


def test_tutorial_7_constrained_ffds() -> None:
    from spacewarp.pygem.bffd import BFFD
    from spacewarp.pygem.cffd import CFFD
    from spacewarp.pygem.ffd import FFD
    from spacewarp.pygem.vffd import VFFD, _volume

    np.random.seed(0)
    x = 0.5 * np.random.rand(100, 3) + 0.25
    ffd = FFD([8, 8, 1])
    np.random.seed(0)
    ffd.array_mu_x = ffd.array_mu_x + 0.5 * np.random.rand(*ffd.array_mu_x.shape)
    ffd.array_mu_y = ffd.array_mu_x + 0.5 * np.random.rand(*ffd.array_mu_x.shape)
    x_def = ffd(x)

    def custom_linear_constraint(x: np.ndarray) -> float:
        x = x[:, :-1]
        return float(np.mean(np.sum(x, axis=1)))

    assert abs(custom_linear_constraint(x_def) - custom_linear_constraint(x)) > 0.1
    cffd = CFFD(np.array([1.0]), custom_linear_constraint, [3, 3, 1])
    np.random.seed(0)
    cffd.array_mu_x = cffd.array_mu_x + 0.5 * np.random.rand(*cffd.array_mu_x.shape)
    cffd.array_mu_y = cffd.array_mu_x + 0.5 * np.random.rand(*cffd.array_mu_x.shape)
    before = custom_linear_constraint(cffd(x))
    z_weights = cffd.array_mu_z.copy()
    cffd.adjust_control_points(x)
    # The constraint's share is split among x, y and z (the default
    # fun_mask), and it does not depend on z: x and y make their two thirds
    # of the change, as in PyGeM, and z's weights are left alone.
    assert custom_linear_constraint(cffd(x)) == pytest.approx(before + 2 / 3 * (1.0 - before), abs=1e-10)
    assert np.array_equal(cffd.array_mu_z, z_weights)
    # Saying so through fun_mask, the constraint is met.
    cffd = CFFD(np.array([1.0]), custom_linear_constraint, [3, 3, 1], fun_mask=np.array([[True, True, False]]))
    cffd.adjust_control_points(x)
    assert custom_linear_constraint(cffd(x)) == pytest.approx(1.0, abs=1e-10)

    mesh = mesh_points()
    bffd = BFFD(np.array([0.0, 0.0, 0.0]), [2, 2, 2])
    bffd.array_mu_x[1, 1, 1] = 2
    bffd.array_mu_z[1, 1, 1] = 0
    bffd.adjust_control_points(mesh)
    assert np.abs(np.mean(bffd(mesh), axis=0)).max() < 1e-10

    # The Stanford bunny's place: a closed, outward triangulated sphere.
    from spacewarp import icosphere

    points, faces = icosphere(1.0, 3)
    points = points - np.min(points) + 0.1
    points = points / np.max(points)
    points = 0.95 * points
    initvolume = _volume(points, faces)
    vffd = VFFD(faces, np.array(initvolume), [2, 2, 2])
    np.random.seed(0)
    vffd.array_mu_x = vffd.array_mu_x + 0.5 * np.random.rand(2, 2, 2)
    vffd.array_mu_y = vffd.array_mu_y + 0.5 * np.random.rand(2, 2, 2)
    vffd.array_mu_z = vffd.array_mu_z + 0.5 * np.random.rand(2, 2, 2)
    vffd.adjust_control_points(points)
    mesh_def = vffd(points).reshape(points.shape)
    assert _volume(mesh_def, faces) == pytest.approx(initvolume, rel=1e-9)
    assert np.linalg.norm(mesh_def - points) / np.linalg.norm(points) > 0.01
