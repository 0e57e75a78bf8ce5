"""PyGeM's ``pygem.custom_deformation``: ``CustomDeformation``, as ``spacewarp.pygem`` has it."""

from ._core import CustomDeformation

__all__ = ["CustomDeformation"]
