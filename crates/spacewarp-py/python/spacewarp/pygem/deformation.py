"""PyGeM's ``pygem.deformation``: ``Deformation``, as ``spacewarp.pygem`` has it."""

from ._core import Deformation

__all__ = ["Deformation"]
