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
from ._native import Recipe, default_threads, deform_mesh, icosphere, read_mesh

__all__ = [
    "Recipe",
    "Deformation",
    "deformation",
    "compose",
    "blend",
    "read_mesh",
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


def _plain(value: Any, path: str = "") -> Any:
    """numpy values as plain Python ones, for JSON; a number that is not
    finite raises ValueError naming its field."""
    if isinstance(value, _np.ndarray):
        # Integers, or floats all finite: the nested lists as they are.
        kind = value.dtype.kind
        plain = kind in "iu" or (kind == "f" and bool(_np.isfinite(value).all()))
        value = value.tolist()
        if plain:
            return value
    elif isinstance(value, _np.generic):
        value = value.item()
    if isinstance(value, float) and not _math.isfinite(value):
        raise ValueError(f"{path or 'value'}: must be finite, got {value}")
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{path}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
    return value


def _dict_to_json(d: Mapping[str, Any]) -> str:
    """A recipe dict as JSON text (used by ``Recipe.from_dict``)."""
    if not isinstance(d, Mapping):
        raise TypeError(f"a recipe is a dict, got {type(d).__name__}")
    if "kind" in d:
        return _json.dumps({"deform": [_plain(d, "deform[0]")]})
    return _json.dumps(_plain(d))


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
    ws = [float(w) if isinstance(w, (int, float, _np.number)) else _plain(w) for w in weights]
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
