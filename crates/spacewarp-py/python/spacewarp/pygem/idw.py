"""PyGeM's ``pygem.idw``: ``IDW``, as ``spacewarp.pygem`` has it."""

from ._core import IDW

__all__ = ["IDW"]
