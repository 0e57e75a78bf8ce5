"""PyGeM's ``pygem.cffd``: ``CFFD``, as ``spacewarp.pygem`` has it."""

from ._core import CFFD

__all__ = ["CFFD"]
