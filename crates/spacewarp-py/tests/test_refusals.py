"""What the package refuses, and how: a point sent to a non-finite position,
arrays that are not of real numbers, too many threads, arguments that must be
integers, and recipe errors that name their line and field."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

import spacewarp
import spacewarp.pygem as pg

# A taper that scales the plane z = 1 by 10^300: a point 10^10 from the axis
# there leaves the range of floating-point numbers; the others stay finite.
OVERFLOW = dict(axis="z", range=[-1.0, 1.0], scale=[1.0, 1e300])
ASTRAY = re.escape("point 2 (counted from 0), at [10000000000, 0, 1], to [inf, 0, 1], which is not finite")


def points() -> np.ndarray:
    return np.array([[0.1, 0.2, 0.3], [0.0, 0.0, 1.0], [1e10, 0.0, 1.0], [0.5, 0.5, -2.0]])


def test_a_point_sent_to_infinity_raises_naming_it_at_every_entry() -> None:
    taper = spacewarp.deformation("taper", **OVERFLOW)
    p = points()
    with pytest.raises(ValueError, match=ASTRAY):
        taper.apply(p)
    with pytest.raises(ValueError, match=ASTRAY):
        taper.apply_steps(p)
    with pytest.raises(ValueError, match=ASTRAY):
        taper.apply_with_normals(p, np.tile([0.0, 0.0, 1.0], (4, 1)))
    with pytest.raises(ValueError, match=r"Jacobian at point 2 \(counted from 0\), at \[10000000000, 0, 1\]"):
        taper.jacobian(p)
    # In place: nothing written, in either float type or layout (in float32,
    # point 0 already leaves its range: 0.1 · 0.65e300).
    for a, named in ((p.copy(), ASTRAY), (np.asfortranarray(p), ASTRAY), (p.astype(np.float32), r"point 0 .*not finite")):
        before = a.copy()
        with pytest.raises(ValueError, match=named):
            taper.apply_inplace(a)
        assert np.array_equal(a, before)


def test_the_first_point_astray_is_named_across_chunks() -> None:
    taper = spacewarp.deformation("taper", **OVERFLOW)
    p = np.zeros((3 * spacewarp._native.CHUNK + 5, 3))
    for i in (2 * spacewarp._native.CHUNK + 3, spacewarp._native.CHUNK + 1, 3 * spacewarp._native.CHUNK + 4):
        p[i] = [1e10, 0.0, 1.0]
    with pytest.raises(ValueError, match=rf"point {spacewarp._native.CHUNK + 1} \(counted from 0\)"):
        taper.apply(p)


def test_float32_results_beyond_its_range_are_refused() -> None:
    # Finite in float64 (2e299), infinite once stored as float32.
    taper = spacewarp.deformation("taper", **OVERFLOW)
    p = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 1.0]], dtype=np.float32)
    assert np.isfinite(taper.apply(p.astype(np.float64))).all()
    with pytest.raises(ValueError, match=r"point 1 \(counted from 0\), at \[2, 0, 1\]"):
        taper.apply(p)


def test_nonfinite_keep_returns_what_the_deformation_gives() -> None:
    taper = spacewarp.deformation("taper", **OVERFLOW)
    p = points()
    out = taper.apply(p, nonfinite="keep")
    assert np.isinf(out[2, 0]) and np.isfinite(np.delete(out, 2, axis=0)).all()
    assert np.array_equal(np.delete(out, 2, axis=0), taper.apply(np.delete(p, 2, axis=0)))
    a = p.copy()
    taper.apply_inplace(a, nonfinite="keep")
    assert np.array_equal(a, out, equal_nan=True)
    assert not np.isfinite(taper.jacobian(p, nonfinite="keep")[2]).all()
    assert np.isinf(taper.apply_steps(p, nonfinite="keep")[-1][2, 0])
    with pytest.raises(ValueError, match=r'nonfinite must be "raise" or "keep"'):
        taper.apply(p, nonfinite="ignore")


def test_the_mesh_entry_refuses_too(tmp_path) -> None:
    taper = spacewarp.deformation("taper", **OVERFLOW)
    v = points()
    with pytest.raises(ValueError, match=ASTRAY):
        spacewarp.deform_mesh(taper, v, np.array([[0, 1, 2], [0, 2, 3]]))


def test_arrays_of_other_than_real_numbers_are_type_errors() -> None:
    t = spacewarp.deformation("twist", axis="z", range=[0, 1], angle_deg=90)
    for bad in (
        np.zeros((3, 3), dtype=complex),
        [[1 + 2j, 0, 0]],
        np.zeros((3, 3), dtype=bool),
        [[True, False, True]],
        np.array([["1", "2", "3"]]),
        np.array([[1, 2, None]], dtype=object),
        np.zeros((3, 3), dtype="datetime64[s]"),
    ):
        with pytest.raises(TypeError, match="real numbers"):
            t.apply(bad)
        with pytest.raises(TypeError, match="real numbers"):
            t.jacobian(bad)
    # Integers and narrower floats are real numbers.
    assert t.apply(np.zeros((2, 3), dtype=np.int16)).dtype == np.float64
    assert t.apply(np.zeros((2, 3), dtype=np.float16)).dtype == np.float64


def test_threads_are_bounded_by_the_machine() -> None:
    t = spacewarp.deformation("twist", axis="z", range=[0, 1], angle_deg=90)
    p = np.zeros((10, 3))
    most = 4 * (os.cpu_count() or 1)
    assert np.array_equal(t.apply(p, threads=most), t.apply(p))
    for call in (t.apply, t.apply_inplace, t.jacobian, t.apply_steps):
        with pytest.raises(ValueError, match=rf"threads = {most + 1} is more than 4 per hardware thread.*at most {most}"):
            call(p.copy(), threads=most + 1)
    with pytest.raises(ValueError, match="threads"):
        spacewarp.deform_mesh(t, p[:3], np.array([[0, 1, 2]]), threads=10_000)


def test_recipe_errors_name_the_line_column_and_field() -> None:
    text = '[[deform]]\nkind = "twist"\naxis = "q"\nrange = [0.0, 1.0]\nangle_deg = 9\n'
    with pytest.raises(ValueError) as e:
        spacewarp.Recipe.from_toml(text)
    assert "line 3" in str(e.value) and "deform[0].axis" in str(e.value), str(e.value)
    text = '[[deform]]\nkind = "twist"\naxis = "z"\nrange = [0.0, 1.0]\nangle_deg = "x"\n'
    with pytest.raises(ValueError) as e:
        spacewarp.Recipe.from_toml(text)
    assert "line 5" in str(e.value) and "deform[0].angle_deg" in str(e.value), str(e.value)
    # A value the parser accepts and the kind refuses: named by its field and line.
    text = '[[deform]]\nkind = "twist"\naxis = "z"\nrange = [1.0, 0.0]\nangle_deg = 9\n'
    with pytest.raises(ValueError) as e:
        spacewarp.Recipe.from_toml(text)
    assert "deform[0].range" in str(e.value), str(e.value)


@pytest.mark.parametrize(
    "call",
    [
        lambda: pg.FFD([2.5, 2, 2]),
        lambda: pg.FFD([2, 2, True]),
        lambda: pg.FFD(np.array([2.0, 2.0, 2.5])),
        lambda: pg.FFD("222"),
        lambda: pg.FFD([2, 2, None]),
    ],
)
def test_integer_arguments_that_are_not_integers_are_type_errors(call) -> None:
    with pytest.raises(TypeError, match="integer"):
        call()


def test_integer_arguments_accept_integers_of_any_kind() -> None:
    ffd = pg.FFD(np.array([3, 2, 2]))
    assert list(ffd.n_control_points) == [3, 2, 2]
    assert pg.FFD([np.int64(2), 2, 2]).array_mu_x.shape == (2, 2, 2)
    # A float with an integral value is that integer (as PyGeM's files write them).
    assert pg.FFD([3.0, 2, 2]).array_mu_x.shape == (3, 2, 2)


def test_unaligned_arrays_are_copied_not_read_out_of_alignment() -> None:
    # A contiguous float64 array one byte off its alignment, as a block
    # unpickled from a byte buffer can be (dask's workers get such blocks).
    t = spacewarp.deformation("twist", axis="z", range=[0, 1], angle_deg=90)
    p = np.random.default_rng(3).uniform(-1, 1, (1000, 3))
    raw = bytearray(p.nbytes + 1)
    u = np.frombuffer(raw, dtype=np.float64, offset=1, count=p.size).reshape(-1, 3)
    u[...] = p
    assert not u.flags.aligned and u.flags.c_contiguous
    assert np.array_equal(t.apply(u), t.apply(p))
    assert np.array_equal(t.jacobian(u[:10]), t.jacobian(p[:10]))
    t.apply_inplace(u)
    assert np.array_equal(u, t.apply(p))


def test_the_adaptive_surface_refuses_a_motion_it_cannot_follow_and_a_step_past_its_budget():
    v, f = spacewarp.icosphere(level=2)
    # A twist of 1.43e10 degrees in one entry: refused at once, naming it.
    wound = spacewarp.Recipe.from_toml(
        '[[deform]]\nkind = "taper"\nscale = [1.1, 1.1]\n\n'
        '[[deform]]\nkind = "twist"\naxis = "y"\nrange = [-1.0, 1.0]\nangle_deg = 1.43e10\n'
    )
    with pytest.raises(ValueError, match=re.escape("deform[1]: a motion the adaptive surface cannot follow")):
        spacewarp.deform_mesh(wound, v, f, adaptive=0.1)
    # A budget of 64 new faces a step, which a 360-degree twist passes.
    budget = spacewarp.Recipe.from_toml(
        "[adaptive]\nedge_max = 0.3\nstep_faces = 64\n\n"
        '[[deform]]\nkind = "twist"\naxis = "y"\nrange = [-1.0, 1.0]\nangle_deg = 360.0\n'
    )
    with pytest.raises(ValueError, match=re.escape("`adaptive.step_faces` = 64")):
        spacewarp.deform_mesh(budget, v, f)
    with pytest.raises(ValueError, match=re.escape("`adaptive.max_faces` = 1 is out of range")):
        spacewarp.deform_mesh(
            spacewarp.Recipe.from_toml(
                '[adaptive]\nedge_max = 0.3\nmax_faces = 1\n\n[[deform]]\nkind = "twist"\nangle_deg = 1.0\n'
            ),
            v,
            f,
        )
