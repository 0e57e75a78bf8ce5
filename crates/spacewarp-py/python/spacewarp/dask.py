"""Deforming dask arrays: ``spacewarp.dask.apply(deformation, array)``.

The array, of shape (n, 3), is deformed block by block (``map_blocks``) by a
:class:`spacewarp.Recipe` (or a ``spacewarp.pygem`` object), which pickles by
its recipe to reach the workers. Blocks must span the three columns; rows may
be chunked at will. Each block runs on ``threads`` rayon threads: by default
the machine's cores divided by the dask threads that may run at once (every
worker's threads on a ``distributed`` cluster, else the local scheduler's), so
that workers do not oversubscribe the cores.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import Recipe

__all__ = ["apply", "threads_per_task"]


def threads_per_task() -> int:
    """The cores divided by the dask tasks that may run at once (at least 1)."""
    cores = os.cpu_count() or 1
    try:
        from distributed import get_client

        total = sum(get_client().nthreads().values())
    except (ImportError, ValueError):
        import dask

        total = dask.config.get("num_workers", None) or cores
    return max(1, cores // max(1, total))


def _block(block: np.ndarray, recipe: Recipe, threads: int) -> np.ndarray:
    return recipe.apply(block, threads=threads)


def apply(deformation: Any, array: Any, threads: int | None = None) -> Any:
    """The dask array of ``deformation`` applied to every row of ``array``."""
    import dask.array as da

    recipe = deformation.recipe() if hasattr(deformation, "recipe") and not isinstance(deformation, Recipe) else deformation
    if not isinstance(recipe, Recipe):
        raise TypeError(f"deformation must be a spacewarp.Recipe or a spacewarp.pygem object, got {type(deformation).__name__}")
    arr = array if isinstance(array, da.Array) else da.asarray(array)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"array must have shape (n, 3); got {arr.shape}")
    if len(arr.chunks[1]) != 1:
        arr = arr.rechunk({1: 3})
    if threads is None:
        threads = threads_per_task()
    if threads < 1:
        raise ValueError("threads must be at least 1")
    dtype = arr.dtype if arr.dtype in (np.float32, np.float64) else np.float64
    return arr.map_blocks(_block, recipe, threads, dtype=dtype, meta=np.empty((0, 3), dtype=dtype))  # type: ignore[arg-type]
