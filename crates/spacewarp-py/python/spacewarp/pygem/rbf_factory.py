"""PyGeM's ``RBFFactory``: the six radial kernels by name.

``RBFFactory(name)`` is the kernel function itself, ``φ(X, r=1, ...)`` on an
array of distances X (numpy, vectorised); ``RBFFactory.bases`` lists the
names. ``RBF`` evaluates a kernel given by name in spacewarp's Rust code; these
functions are the same formulas in numpy, for scripts that call them and for
``RBF.basis``, which is the kernel function as in PyGeM."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

__all__ = ["RBFFactory"]


class _ClassProperty:
    """A read-only property of the class itself (``RBFFactory.bases``)."""

    def __init__(self, getter: Callable[[Any], Any]) -> None:
        self.getter = getter

    def __get__(self, obj: Any, owner: type) -> Any:
        return self.getter(owner)


class RBFFactory:
    """The kernels: ``RBFFactory("gaussian_spline")(X, r)``. An unknown name
    raises ``NameError``, as PyGeM's factory does. Each kernel takes the
    distances X and the radius r; the thin plate and polyharmonic kernels
    also take the power k (default 2)."""

    @staticmethod
    def gaussian_spline(X: Any, r: float = 1) -> np.ndarray:
        """exp(−X²/r²)."""
        X = np.asarray(X)
        return np.exp(-(X * X) / (r * r))

    @staticmethod
    def multi_quadratic_biharmonic_spline(X: Any, r: float = 1) -> np.ndarray:
        """√(X² + r²)."""
        X = np.asarray(X)
        return np.sqrt(X * X + r * r)

    @staticmethod
    def inv_multi_quadratic_biharmonic_spline(X: Any, r: float = 1) -> np.ndarray:
        """1/√(X² + r²)."""
        X = np.asarray(X)
        return 1.0 / np.sqrt(X * X + r * r)

    @staticmethod
    def thin_plate_spline(X: Any, r: float = 1, k: float = 2) -> np.ndarray:
        """(X/r)^k ln(X/r), 0 where X = 0."""
        s = np.asarray(X) / r
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(s > 0, np.power(s, k) * np.log(np.where(s > 0, s, 1.0)), np.power(s, k))

    @staticmethod
    def beckert_wendland_c2_basis(X: Any, r: float = 1) -> np.ndarray:
        """(1 − X/r)₊⁴ (4X/r + 1): zero beyond the radius."""
        s = np.asarray(X) / r
        return np.where(1 - s > 0, np.power(1 - s, 4), 0) * (4 * s + 1)

    @staticmethod
    def polyharmonic_spline(X: Any, r: float = 1, k: int = 2) -> np.ndarray:
        """(X/r)^k for odd k; (X/r)^k ln(X/r) for even k (0 where X = 0)."""
        s = np.asarray(X) / r
        if int(k) & 1:
            return np.power(s, k)
        with np.errstate(divide="ignore", invalid="ignore"):
            # Below 1, as (X/r)^(k−1) ln((X/r)^(X/r)), which is finite at 0.
            return np.where(s < 1, np.power(s, k - 1) * np.log(np.power(s, s)), np.power(s, k) * np.log(np.where(s > 0, s, 1.0)))

    _BASES: dict[str, Callable[..., np.ndarray]] = {}

    def __new__(cls, fname: str) -> Callable[..., np.ndarray]:  # type: ignore[misc]
        try:
            return cls._BASES[fname]
        except (KeyError, TypeError):
            raise NameError(
                f"unknown radial basis function {fname!r}: choose one of " + ", ".join(cls._BASES)
            ) from None

    @_ClassProperty
    def bases(cls) -> list[str]:
        """The kernels' names."""
        return list(cls._BASES)

    @classmethod
    def name_of(cls, func: Any) -> str | None:
        """The name of one of the six kernels, ``None`` for another callable."""
        return next((name for name, f in cls._BASES.items() if f is func), None)


RBFFactory._BASES.update(
    {
        name: getattr(RBFFactory, name)
        for name in (
            "gaussian_spline",
            "multi_quadratic_biharmonic_spline",
            "inv_multi_quadratic_biharmonic_spline",
            "thin_plate_spline",
            "beckert_wendland_c2_basis",
            "polyharmonic_spline",
        )
    }
)
