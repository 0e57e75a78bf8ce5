"""PyGeM's ``pygem.vffd``: ``VFFD``, as ``spacewarp.pygem`` has it, and the
``_volume`` that PyGeM's tutorial 7 imports from it (private there too)."""

from ._core import VFFD, _volume

__all__ = ["VFFD"]
