"""Space deformations on numpy arrays.

Every deformation kind of the spacewarp toolkit (the techniques of Angelidis
and Singh's survey "Space deformations and their application to shape
modeling", and PyGeM's RBF and IDW), in the recipes' own names and units::

    import numpy as np
    import spacewarp

    twist = spacewarp.deformation("twist", axis="z", range=[0, 1], angle_deg=90)
    points = np.random.default_rng(0).uniform(-1, 1, (1000, 3))
    moved = twist.apply(points)

A :class:`Recipe` is validated when it is made: a bad parameter raises
``ValueError`` naming its field (``deform[0].range``). Points are arrays of
shape (n, 3), float64 or float32, in any layout; they are deformed with the GIL
released, on ``threads`` threads or on all cores (``RAYON_NUM_THREADS``
caps them).

``spacewarp.pygem`` is a drop-in layer for PyGeM's FFD, RBF and IDW scripts;
``spacewarp.dask`` deforms dask arrays block by block.
"""

from __future__ import annotations

import json as _json
import math as _math
import os as _os
from typing import Any, Iterable, Mapping, Sequence

import numpy as _np

from . import _native
from ._native import Recipe, default_threads, deform_mesh, icosphere, read_mesh, read_volume

__all__ = [
    "Recipe",
    "Deformation",
    "deformation",
    "compose",
    "blend",
    "read_mesh",
    "read_volume",
    "cell_quality",
    "sensitivity",
    "write_mesh",
    "deform_mesh",
    "icosphere",
    "kinds",
    "schema",
    "default_threads",
]

__version__ = "0.1.0"

#: Another name for :class:`Recipe`: a recipe is a deformation.
Deformation = Recipe


def deformation(kind: str, **params: Any) -> Recipe:
    """One deformation of ``kind`` with its recipe parameters, e.g.
    ``deformation("twist", axis="z", range=[0, 1], angle_deg=90)``."""
    return Recipe.from_dict({"kind": kind, **params})


def compose(parts: Iterable[Recipe]) -> Recipe:
    """The recipes applied one after the other, first to last (eq. 1)."""
    return Recipe.compose(list(parts))


def blend(parts: Sequence[Recipe], weights: Sequence[Any], normalize: bool = False) -> Recipe:
    """p + Σ w_i(p) (f_i(p) − p) (eq. 3): each part a single deformation,
    each weight a number or ``{"center": [...], "radius": r, "falloff": ...}``."""
    children = []
    for i, p in enumerate(parts):
        d = p.to_dict()["deform"]
        if len(d) != 1:
            raise ValueError(f"parts[{i}] has {len(d)} entries: blend single deformations")
        children.append(d[0])
    ws = [float(w) if isinstance(w, (int, float, _np.number)) else w for w in weights]
    return Recipe.from_dict({"kind": "blend", "children": children, "weights": ws, "normalize": normalize})


def write_mesh(
    path: str | _os.PathLike[str], vertices: Any, faces: Any = None, ascii: bool = False
) -> None:
    """Writes a mesh (OBJ, PLY, STL, OFF, GLB, XYZ, ... by the extension),
    atomically: the file is either the old one or the whole new one."""
    _native.write_mesh(_os.fspath(path), vertices, faces, ascii)


def kinds() -> list[dict[str, Any]]:
    """Every kind: ``name``, the survey ``section``, a ``summary`` and its
    ``params`` (``name``, ``required``, ``default``, ``doc`` with units)."""
    return _json.loads(_native.kinds_json())


def schema() -> dict[str, Any]:
    """The JSON Schema of recipes."""
    return _json.loads(_native.schema_json())


def cell_quality(points: Any, cells: Any) -> dict[str, Any]:
    """The cell-quality certificate of a volume mesh: each cell's scaled
    Jacobian (the least over its corners of the normalised corner Jacobian,
    1 for the ideal cell, <= 0 for an inverted or flat one; Verdict's
    definitions for tetrahedra, hexahedra, wedges and pyramids).

    ``points`` is an (n, 3) array; ``cells`` is meshio's form, a list of
    ``(type, array)`` pairs or a ``{type: array}`` dict, with meshio's type
    names and VTK's node order (``"tetra"``, ``"hexahedron"``, ``"wedge"``,
    ``"pyramid"``, their higher-order forms by their corners, and any other
    type, which is kept but not measured). ``read_volume`` returns this form.

    Returns a dict: ``scaled_jacobian`` (one float per cell, in the order
    given, NaN for cells not measured), ``measured``, ``min`` (None when
    nothing was measured), ``inverted`` (the count of cells <= 0) and
    ``first_inverted`` (its index, or None), as ``spacewarp apply`` reports
    them.
    """
    pairs = list(cells.items()) if isinstance(cells, Mapping) else list(cells)
    names: list[str] = []
    blocks: list[Any] = []
    for i, pair in enumerate(pairs):
        try:
            name, block = pair
        except (TypeError, ValueError):
            block = getattr(pair, "data", None)
            name = getattr(pair, "type", None)
            if block is None or name is None:
                raise ValueError(f"cells[{i}]: expected a (type, array) pair") from None
        arr = _np.asarray(block)
        if arr.ndim != 2 or not _np.issubdtype(arr.dtype, _np.integer):
            raise ValueError(f"cells[{i}] ({name}): expected a 2-d integer array, got shape {arr.shape} of {arr.dtype}")
        names.append(str(name))
        blocks.append(_np.ascontiguousarray(arr, dtype=_np.int64))
    scaled, (measured, least, inverted, first) = _native._cell_quality(points, names, blocks)
    return {
        "scaled_jacobian": scaled,
        "measured": measured,
        "min": least,
        "inverted": inverted,
        "first_inverted": first,
    }


def sensitivity(recipe: Recipe, points: Any, expand: bool = False, threads: int | None = None) -> Any:
    """The exact design sensitivity of a recipe linear in its parameters,
    as a ``scipy.sparse.csr_array`` (scipy is needed for this function only).

    For an FFD (``kind = "ffd"``, Bernstein or B-spline, one entry, no
    placement) the parameters are the world displacements of the control
    points, control point (i, j, k) at index (i*ny + j)*nz + k, and the
    deformed points are ``f(x) = f0(x) + sum_q W[x, q] * theta_q``. The
    default result is W, of shape (points, control points): moving control
    point q by d moves point p by ``W[p, q] * d``. For RBF and IDW
    (``kind = "rbf"``, ``"idw"``) the parameters are the deformed control
    points, in their order; W is dense for an RBF (its first use solves the
    interpolation system for every control point, cubic in their number) and
    holds Shepard's normalised weights for IDW. For a direct-manipulation FFD
    without repair (``kind = "dmffd"``, ``repair = "none"``) they are the
    constraints' displacements (target minus point), in their order. With ``expand=True`` it is
    the full Jacobian W ⊗ I3, of shape (3 points, 3 control points), rows and
    columns ordered x, y, z per point and per control point.

    ``recipe.jvp(points, delta)`` and ``recipe.vjp(points, g)`` give W @ delta
    and W.T @ g for (m, 3) and (n, 3) arrays without forming the matrix.
    A recipe that is not linear raises ValueError.

    For every other kind, ``recipe.tangent(points, direction)`` gives the
    forward-mode product in any numeric field: ``recipe.fields()`` lists them
    by path (``"deform[0].angle_deg"``), ``direction`` is one path or a dict
    from paths to rates, and the result is the (n, 3) first-order motion of
    the deformed points (Richardson-extrapolated central differences of the
    recipe rebuilt at nearby values, about 1e-10 relative on smooth kernels).
    ``recipe.with_fields({path: value})`` sets design variables.
    """
    try:
        import scipy.sparse as _sparse
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("spacewarp.sensitivity returns a scipy.sparse matrix: pip install scipy") from e
    indptr, indices, values, rows, cols = recipe._sensitivity_csr(points, threads=threads)
    w = _sparse.csr_array((values, indices, indptr), shape=(rows, cols))
    if expand:
        return _sparse.kron(w, _sparse.eye_array(3), format="csr")
    return w
