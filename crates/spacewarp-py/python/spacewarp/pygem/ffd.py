"""PyGeM's ``pygem.ffd``: ``FFD``, as ``spacewarp.pygem`` has it."""

from ._core import FFD

__all__ = ["FFD"]
