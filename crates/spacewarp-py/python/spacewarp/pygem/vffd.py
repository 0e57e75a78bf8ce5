"""PyGeM's ``pygem.vffd``: ``VFFD``, as ``spacewarp.pygem`` has it."""

from ._core import VFFD

__all__ = ["VFFD"]
