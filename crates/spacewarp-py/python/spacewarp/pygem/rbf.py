"""PyGeM's ``pygem.rbf``: ``RBF``, as ``spacewarp.pygem`` has it."""

from ._core import RBF

__all__ = ["RBF"]
