"""PyGeM's ``pygem.bffd``: ``BFFD``, as ``spacewarp.pygem`` has it."""

from ._core import BFFD

__all__ = ["BFFD"]
