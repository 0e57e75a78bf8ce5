"""The classes of the PyGeM-compatible layer; the package's docstring says
how they differ from PyGeM's. Users import them from ``spacewarp.pygem`` or
its submodules, named as PyGeM's."""

from __future__ import annotations

import configparser
import copy
import os
from typing import Any, Callable

import numpy as np

from .. import Recipe
from .rbf_factory import RBFFactory

__all__ = ["FFD", "RBF", "IDW", "CFFD", "BFFD", "VFFD", "CustomDeformation", "Deformation"]


class Deformation:
    """The base of the PyGeM classes: ``deformation(points)`` gives the
    deformed points, an (n, 3) array."""

    def __call__(self, src_pts: Any) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


def _points(x: Any, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3); got {a.shape}")
    return a


def _integers(value: Any, name: str) -> np.ndarray:
    """``value`` as an array of integers: integers (Python's or numpy's) and
    floats with an integral value pass; other floats (2.5), booleans, strings
    and other objects raise TypeError naming ``name``."""
    a = np.asarray(value)
    kind = a.dtype.kind
    # numpy reads [2, 2, True] as integers: a boolean among them is refused.
    if isinstance(value, (list, tuple)) and any(isinstance(v, (bool, np.bool_)) for v in value):
        kind = "b"
    if kind in "iu":
        return a.astype(int)
    if kind == "f" and bool(np.all(np.isfinite(a))) and bool(np.all(a == np.round(a))):
        return a.astype(int)
    raise TypeError(f"{name} must be integers; got {value!r}")


def _rotation(angles_deg: Any) -> np.ndarray:
    """Rx(ax)·Ry(ay)·Rz(az), column vectors: PyGeM's rotation of the box."""
    ax, ay, az = np.radians(np.asarray(angles_deg, dtype=np.float64))
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rx @ ry @ rz


def _key(value: Any) -> Any:
    """A comparable, hashable image of a spec: arrays by their bytes."""
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, dict):
        return tuple((k, _key(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return tuple(_key(v) for v in value)
    return value


class _Cached:
    """Rebuilds the spacewarp recipe only when the parameters change."""

    _key: Any = None
    _recipe: Recipe | None = None

    def _spec(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def recipe(self) -> Recipe:
        """The spacewarp recipe of the current parameters."""
        spec = self._spec()
        key = _key(spec)
        if self._recipe is None or key != self._key:
            self._recipe = Recipe.from_dict(spec)
            self._key = key
        return self._recipe

    def __call__(self, src_pts: Any) -> np.ndarray:
        return self.recipe().apply(_points(src_pts, "src_pts"))


class FFD(_Cached, Deformation):
    """PyGeM's free-form deformation: a box of ``n_control_points`` (default
    [2, 2, 2]) with its corner at ``box_origin`` (also the centre of rotation),
    edges ``box_length`` along axes rotated by ``rot_angle`` (degrees about x,
    y, z: R = Rx·Ry·Rz), and the weights ``array_mu_x/y/z`` of shape
    ``n_control_points``, in box lengths along the box's own axes."""

    def __init__(self, n_control_points: Any = None) -> None:
        self.conversion_unit = 1.0
        self.box_length = np.array([1.0, 1.0, 1.0])
        self.box_origin = np.array([0.0, 0.0, 0.0])
        self.rot_angle = np.array([0.0, 0.0, 0.0])
        self.n_control_points = [2, 2, 2] if n_control_points is None else n_control_points

    @property
    def n_control_points(self) -> np.ndarray:
        """Control points along the box's x, y and z; setting it resets the weights."""
        return self._n_control_points

    @n_control_points.setter
    def n_control_points(self, npts: Any) -> None:
        n = _integers(npts, "n_control_points")
        if n.shape != (3,) or np.any(n < 1):
            raise ValueError(f"n_control_points must be three integers ≥ 1; got {npts}")
        self._n_control_points = n
        self.array_mu_x = np.zeros(n)
        self.array_mu_y = np.zeros(n)
        self.array_mu_z = np.zeros(n)

    def reset_weights(self) -> None:
        """Sets every weight to 0."""
        self.array_mu_x.fill(0.0)
        self.array_mu_y.fill(0.0)
        self.array_mu_z.fill(0.0)

    @property
    def rotation_matrix(self) -> np.ndarray:
        """R = Rx·Ry·Rz of ``rot_angle``."""
        return _rotation(self.rot_angle)

    @property
    def position_vertices(self) -> np.ndarray:
        """The box's origin and the ends of its three edges from it, (4, 3)."""
        return self.box_origin + np.vstack([np.zeros((1, 3)), (self.rotation_matrix @ np.diag(self.box_length)).T])

    def _mu(self) -> np.ndarray:
        """The weights as an (nx, ny, nz, 3) array."""
        shape = tuple(self.n_control_points)
        mus = [np.asarray(m, dtype=np.float64) for m in (self.array_mu_x, self.array_mu_y, self.array_mu_z)]
        for c, m in zip("xyz", mus):
            if m.shape != shape:
                raise ValueError(f"array_mu_{c} has shape {m.shape}; n_control_points is {shape}")
        return np.stack(mus, axis=-1)

    def _spec(self) -> dict[str, Any]:
        mu = self._mu()
        idx = np.argwhere(np.any(mu != 0.0, axis=-1))
        disp = np.hstack([idx.astype(np.float64), mu[tuple(idx.T)]]) if len(idx) else np.zeros((0, 6))
        return {
            "kind": "ffd",
            "origin": np.asarray(self.box_origin, dtype=np.float64),
            "lengths": np.asarray(self.box_length, dtype=np.float64),
            "rotation_deg": np.asarray(self.rot_angle, dtype=np.float64),
            "control_points": [int(n) for n in self.n_control_points],
            "displacements": disp,
        }

    def control_points(self, deformed: bool = True) -> np.ndarray:
        """The lattice's points, (nx·ny·nz, 3), index (i·ny + j)·nz + k; moved
        by the weights when ``deformed``."""
        n = self.n_control_points
        grid = np.stack(
            np.meshgrid(*[np.linspace(0.0, 1.0, int(k)) for k in n], indexing="ij"), axis=-1
        ).reshape(-1, 3)
        if deformed:
            grid = grid + self._mu().reshape(-1, 3)
        return (self.rotation_matrix @ (grid * self.box_length).T).T + self.box_origin

    def __call__(self, src_pts: Any) -> np.ndarray:
        if int(np.max(self.n_control_points)) <= _MAX_BERNSTEIN:
            return super().__call__(src_pts)
        # Past the Rust lattice's order: the same map through psi, T and
        # inverse_psi in numpy (slower, any number of control points).
        p = _points(src_pts, "src_pts")
        u = self.psi(p - np.asarray(self.box_origin, dtype=np.float64))
        inside = np.all((u >= 0.0) & (u <= 1.0), axis=1)
        out = p.copy()
        out[inside] = self.inverse_psi(self.T(u[inside])) + self.box_origin
        return out

    @property
    def reference_frame(self) -> np.ndarray:
        """The unit cube's origin and the ends of its three edges from it,
        (4, 3): what ``psi`` maps ``position_vertices − box_origin`` to."""
        return np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])

    @property
    def psi(self) -> Callable[[Any], np.ndarray]:
        """The map from the box (points relative to ``box_origin``, by row) to
        the unit cube: u = diag(1/L) Rᵀ q."""
        r, lengths = self.rotation_matrix, np.asarray(self.box_length, dtype=np.float64)
        return lambda q: (np.asarray(q, dtype=np.float64) @ r) / lengths

    @property
    def inverse_psi(self) -> Callable[[Any], np.ndarray]:
        """The map from the unit cube back to the box: q = R diag(L) u."""
        r, lengths = self.rotation_matrix, np.asarray(self.box_length, dtype=np.float64)
        return lambda u: (np.asarray(u, dtype=np.float64) * lengths) @ r.T

    @property
    def T(self) -> Callable[[Any], np.ndarray]:  # noqa: N802 - PyGeM's name
        """The deformation of the unit cube, u + Σ B_i(u_x) B_j(u_y) B_k(u_z)
        μ_ijk, for points by row anywhere (the polynomial, not clipped to the
        cube as the deformation is). Evaluated in numpy, the Bernstein values
        by de Casteljau's recurrence."""
        mu = self._mu()

        def mapping(points: Any) -> np.ndarray:
            u = np.asarray(points, dtype=np.float64)
            bx, by, bz = (_bernstein(n, u[:, a]) for a, n in enumerate(mu.shape[:3]))
            return u + np.einsum("pi,pj,pk,ijkc->pc", bx, by, bz, mu)

        return mapping

    def reflect(self, axis: int = 0, in_place: bool = True) -> "FFD | None":
        """Mirrors the lattice in its face opposite the origin across ``axis``
        (0, 1 or 2): 2n − 1 control points and twice the box length along it,
        the weights mirrored (those along ``axis`` negated). The weights along
        ``axis`` in that face must be 0 (``RuntimeError`` otherwise). Returns
        the mirrored copy when ``in_place`` is False, else None."""
        if axis not in (0, 1, 2):
            raise ValueError(f"The axis has to be 0, 1, or 2. Current value {axis}.")
        along = (self.array_mu_x, self.array_mu_y, self.array_mu_z)[axis]
        if np.count_nonzero(np.take(np.asarray(along), -1, axis=axis)) != 0:
            raise RuntimeError(
                f"If you want to reflect the FFD bounding box along axis {axis} you can not displace "
                "the control points in the symmetry plane along that axis."
            )
        target = self if in_place else copy.deepcopy(self)
        inner = [slice(None)] * 3
        inner[axis] = slice(1, None)
        mirrored = []
        for c, m in enumerate((target.array_mu_x, target.array_mu_y, target.array_mu_z)):
            m = np.asarray(m, dtype=np.float64)
            sign = -1.0 if c == axis else 1.0
            mirrored.append(np.append(m, sign * np.flip(m, axis)[tuple(inner)], axis=axis))
        n = np.array(target.n_control_points)
        n[axis] = 2 * n[axis] - 1
        target._n_control_points = n
        target.box_length = np.array(target.box_length, dtype=np.float64)
        target.box_length[axis] *= 2
        target.array_mu_x, target.array_mu_y, target.array_mu_z = mirrored
        return None if in_place else target

    def fit_to_points(self, points: Any, padding_factor: float = 0.05) -> None:
        """Places an unrotated box around ``points``, grown on every side by
        ``padding_factor`` of its extent (an axis where the points are flat
        gets ``padding_factor`` of the largest extent, or 1)."""
        p = _points(points, "points")
        if not np.all(np.isfinite(p)):
            raise ValueError("points must be finite")
        if padding_factor < 0 or not np.isfinite(padding_factor):
            raise ValueError(f"padding_factor must be ≥ 0; got {padding_factor}")
        lo, hi = p.min(axis=0), p.max(axis=0)
        extent = hi - lo
        flat = extent <= 0
        extent[flat] = (padding_factor * extent.max()) or 1.0
        lo[flat] -= extent[flat] / 2
        self.box_origin = lo - padding_factor * extent
        self.box_length = extent * (1 + 2 * padding_factor)
        self.rot_angle = np.zeros(3)

    def read_parameters(self, filename: str = "parameters.prm") -> None:
        """Reads a PyGeM FFD parameter file (writes the current parameters
        there first when it does not exist, as PyGeM does)."""
        _check_filename(filename)
        if not os.path.isfile(filename):
            self.write_parameters(filename)
            return
        with open(filename, encoding="utf-8") as f:
            text = f.read()
        d = _native_prm(text, filename)
        self.n_control_points = d["control_points"]
        self.box_length = np.array(d["lengths"], dtype=np.float64)
        self.box_origin = np.array(d["origin"], dtype=np.float64)
        self.rot_angle = np.array(d["rotation_deg"], dtype=np.float64)
        mu = np.array(d["mu"], dtype=np.float64).reshape(*self.n_control_points, 3)
        self.array_mu_x, self.array_mu_y, self.array_mu_z = (mu[..., c].copy() for c in range(3))

    def write_parameters(self, filename: str = "parameters.prm") -> None:
        """Writes the parameters as a PyGeM FFD parameter file."""
        _check_filename(filename)
        from .. import _native

        text = _native.write_ffd_prm(
            [int(n) for n in self.n_control_points],
            [float(v) for v in self.box_length],
            [float(v) for v in self.box_origin],
            [float(v) for v in self.rot_angle],
            self._mu().reshape(-1, 3).tolist(),
        )
        _write_text(filename, text)

    def __str__(self) -> str:
        return (
            f"conversion_unit = {self.conversion_unit}\nn_control_points = {self.n_control_points}\n\n"
            f"box_length = {self.box_length}\nbox_origin = {self.box_origin}\nrot_angle  = {self.rot_angle}\n\n"
            f"array_mu_x =\n{self.array_mu_x}\n\narray_mu_y =\n{self.array_mu_y}\n\narray_mu_z =\n{self.array_mu_z}\n\n"
            f"rotation_matrix = \n{self.rotation_matrix}\n\nposition_vertices = {self.position_vertices}\n"
        )


# The most control points along an axis that spacewarp's Rust Bernstein
# lattice takes (`spacewarp::lattice::MAX_ORDER`); an FFD with more runs in numpy.
_MAX_BERNSTEIN = 16


def _bernstein(n: int, t: np.ndarray) -> np.ndarray:
    """The n Bernstein polynomials of degree n − 1 at each t, (len(t), n), by
    de Casteljau's recurrence (stable at any degree)."""
    b = np.zeros((len(t), n))
    b[:, 0] = 1.0
    for m in range(1, n):
        b[:, 1 : m + 1] = (1 - t)[:, None] * b[:, 1 : m + 1] + t[:, None] * b[:, :m]
        b[:, 0] *= 1 - t
    return b


def _native_prm(text: str, filename: Any) -> dict[str, Any]:
    from .. import _native

    try:
        return _native.read_ffd_prm(text)
    except ValueError as e:
        raise ValueError(f"{os.fspath(filename)}: {e}") from None


def _check_filename(filename: Any) -> None:
    """PyGeM's ``TypeError`` for a filename that is not a string (a path
    object is taken too)."""
    if not isinstance(filename, (str, os.PathLike)):
        raise TypeError(f"filename must be a string; got {filename!r}")


class CountMismatchError(ValueError, TypeError):
    """A parameter file whose original and deformed control points differ
    in number: a ``TypeError``, as PyGeM raises, and a ``ValueError``."""


def _write_text(filename: Any, text: str) -> None:
    """Writes ``text`` atomically: a temporary file beside, then a rename."""
    _check_filename(filename)
    path = os.fspath(filename)
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


_CUBE = np.array(
    [[0, 0, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 1, 1], [1, 0, 1], [1, 1, 0], [1, 1, 1]], dtype=np.float64
)


def _point_lines(points: np.ndarray, indent: int) -> str:
    rows = ["   ".join(repr(float(v)) for v in p) for p in points]
    return ("\n" + " " * indent).join(rows)


def _read_points(config: configparser.RawConfigParser, filename: Any, key: str) -> np.ndarray:
    try:
        rows = [line.split() for line in config.get("Control points", key).strip().split("\n") if line.strip()]
        return _points(np.array(rows, dtype=np.float64), key)
    except (configparser.Error, ValueError) as e:
        raise ValueError(f"{os.fspath(filename)}: [Control points] {key}: {e}") from None


def _open_prm(obj: Any, filename: Any) -> configparser.RawConfigParser | None:
    """The parameter file's contents, or None after writing `obj`'s current
    parameters there when it does not exist (as PyGeM does)."""
    _check_filename(filename)
    if not os.path.isfile(filename):
        obj.write_parameters(filename)
        return None
    config = configparser.RawConfigParser()
    config.read(filename, encoding="utf-8")
    return config


# The [Control points] section's comments, as PyGeM writes them for an RBF
# and for an IDW file.
_CONTROL_COMMENTS = {
    "RBF": (
        "# This section describes the RBF control points.\n",
        "# original control points collects the coordinates of the interpolation control points before the deformation.\n",
        "# deformed control points collects the coordinates of the interpolation control points after the deformation.\n",
    ),
    "IDW": (
        "# This section describes the IDW control points.\n",
        "# original control points collects the coordinates\n# of the interpolation control points before the\n# deformation.\n",
        "# deformed control points collects the coordinates\n# of the interpolation control points after the\n# deformation.\n",
    ),
}


def _control_points_text(original: Any, deformed: Any, kind: str) -> str:
    """The [Control points] section of an RBF or IDW parameter file, as PyGeM
    writes it."""
    section, before, after = _CONTROL_COMMENTS[kind]
    return (
        f"[Control points]\n{section}\n{before}"
        f"original control points: {_point_lines(np.asarray(original), 25)}\n\n{after}"
        f"deformed control points: {_point_lines(np.asarray(deformed), 25)}\n"
    )


class RBF(_Cached, Deformation):
    """PyGeM's radial basis function interpolation: ``original_control_points``
    X go to ``deformed_control_points`` Y (positions, default both the unit
    cube's corners) through the kernel ``func`` of ``radius`` with
    ``extra_parameter`` (a dict, ``{"k": 4}`` for the thin plate and
    polyharmonic kernels) and an affine part.

    ``func`` is one of PyGeM's kernel names (``RBFFactory.bases``), evaluated
    in Rust, or any callable ``φ(distances, radius, **extra_parameter)`` on a
    numpy array, as in PyGeM: the slow path, which solves and evaluates in
    numpy (an n × n and an m × n matrix of the kernel's values)."""

    KERNELS = tuple(RBFFactory.bases)

    def __init__(
        self,
        original_control_points: Any = None,
        deformed_control_points: Any = None,
        func: str | Callable[..., Any] = "gaussian_spline",
        radius: float = 0.5,
        extra_parameter: dict[str, Any] | None = None,
    ) -> None:
        self.basis = func
        self.radius = radius
        self.original_control_points = _CUBE.copy() if original_control_points is None else _points(original_control_points, "original_control_points")
        self.deformed_control_points = _CUBE.copy() if deformed_control_points is None else _points(deformed_control_points, "deformed_control_points")
        self.extra = dict(extra_parameter) if extra_parameter else {}
        if self._kernel is not None:
            self.recipe()

    @property
    def basis(self) -> Callable[..., Any]:
        """The kernel function, as in PyGeM: set it by name (one of
        ``RBFFactory.bases``, ``NameError`` otherwise) or as a callable."""
        return self._basis

    @basis.setter
    def basis(self, func: Any) -> None:
        if isinstance(func, str):
            self._basis = RBFFactory(func)
        elif callable(func):
            self._basis = func
        else:
            raise TypeError("`func` is not valid: give a kernel's name or a callable")

    @property
    def _kernel(self) -> str | None:
        """The name of the kernel, ``None`` for a callable of the user's."""
        return RBFFactory.name_of(self._basis)

    @property
    def n_control_points(self) -> int:
        """The number of control points."""
        return int(np.asarray(self.original_control_points).shape[0])

    @property
    def weights(self) -> np.ndarray:
        """The solved weights, as PyGeM lays them out: an (n + 4, 3) array of
        the kernel weights, the constant, then the rows of the linear part
        Qᵀ (out = Σ W_i φ(‖x − X_i‖) + c + x Qᵀ). Solved once per set of
        parameters (the solve is cubic in the number of control points). It
        may be set, as in PyGeM, where the deformation solves again at each
        call: the value set is read back until the parameters change, and
        does not change what the deformation computes."""
        key = self._weights_key()
        if getattr(self, "_weights_of", None) != key:
            self._weights = self.recipe()._rbf_weights() if self._kernel else self._python_weights()
            self._weights_of = key
        return self._weights

    @weights.setter
    def weights(self, value: Any) -> None:
        self._weights = np.asarray(value, dtype=np.float64)
        self._weights_of = self._weights_key()

    def _weights_key(self) -> Any:
        return (_key(self._spec()), id(self._basis) if self._kernel is None else None)

    def compute_weights(self) -> None:
        """Solves for the weights of the current control points (PyGeM's
        ``compute_weights``)."""
        self._weights_of = None
        self.weights  # noqa: B018 - solves and stores

    def _kernel_values(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        distances = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))
        return np.asarray(self._basis(distances, self.radius, **self.extra), dtype=np.float64)

    def _python_weights(self) -> np.ndarray:
        x = _points(self.original_control_points, "original_control_points")
        y = _points(self.deformed_control_points, "deformed_control_points")
        n = len(x)
        h = np.zeros((n + 4, n + 4))
        h[:n, :n] = self._kernel_values(x, x)
        h[n, :n] = h[:n, n] = 1.0
        h[:n, n + 1 :] = x
        h[n + 1 :, :n] = x.T
        rhs = np.zeros((n + 4, 3))
        rhs[:n] = y
        try:
            return np.linalg.solve(h, rhs)
        except np.linalg.LinAlgError as e:
            raise ValueError(f"RBF: the interpolation system of the {n} control points is singular ({e})") from None

    def __call__(self, src_pts: Any) -> np.ndarray:
        if self._kernel is not None:
            return self.recipe().apply(_points(src_pts, "src_pts"))
        src = _points(src_pts, "src_pts")
        w = self.weights
        x = _points(self.original_control_points, "original_control_points")
        return self._kernel_values(src, x) @ w[: len(x)] + w[len(x)] + src @ w[len(x) + 1 :]

    def __str__(self) -> str:
        return (
            f"basis function = {self.basis}\nradius = {self.radius}\nextra_parameter = {self.extra}\n"
            f"\noriginal control points =\n{self.original_control_points}\n"
            f"\ndeformed control points =\n{self.deformed_control_points}\n"
        )

    def plot_points(self, filename: str | None = None) -> None:
        """Draws the original (blue circles) and deformed (red crosses)
        control points in 3D with matplotlib (an optional dependency), shown
        on screen or saved to ``filename``."""
        fig = _figure_3d()
        axes = fig.axes[0]
        x = np.asarray(self.original_control_points)
        y = np.asarray(self.deformed_control_points)
        before = axes.scatter(x[:, 0], x[:, 1], x[:, 2], c="blue", marker="o")
        after = axes.scatter(y[:, 0], y[:, 1], y[:, 2], c="red", marker="x")
        axes.set_xlabel("X axis")
        axes.set_ylabel("Y axis")
        axes.set_zlabel("Z axis")
        axes.legend((before, after), ("Original", "Deformed"), scatterpoints=1, loc="lower left", ncol=2, fontsize=10)
        _show_or_save(fig, filename)

    def _spec(self) -> dict[str, Any]:
        unknown = set(self.extra) - {"k"}
        if unknown and self._kernel is not None:
            raise ValueError(f"extra_parameter: unknown key(s) {sorted(unknown)}; the kernels take k")
        spec: dict[str, Any] = {
            "kind": "rbf",
            "original": _points(self.original_control_points, "original_control_points"),
            "deformed": _points(self.deformed_control_points, "deformed_control_points"),
            "kernel": self._kernel or "gaussian_spline",
            "radius": float(self.radius),
        }
        if "k" in self.extra:
            spec["extra_parameter"] = float(self.extra["k"])
        return spec

    def read_parameters(self, filename: str = "parameters_rbf.prm") -> None:
        """Reads a PyGeM RBF parameter file (writes the current parameters
        there first when it does not exist, as PyGeM does)."""
        config = _open_prm(self, filename)
        if config is None:
            return
        try:
            settings = dict(config.items("Radial Basis Functions"))
            self.basis = settings.pop("basis function")
            self.radius = float(settings.pop("radius"))
            self.extra = {k: float(v) for k, v in settings.items()}
        except (configparser.Error, KeyError, ValueError) as e:
            raise ValueError(f"{os.fspath(filename)}: [Radial Basis Functions]: {e}") from None
        self.original_control_points = _read_points(config, filename, "original control points")
        self.deformed_control_points = _read_points(config, filename, "deformed control points")
        if len(self.original_control_points) != len(self.deformed_control_points):
            raise CountMismatchError(f"{os.fspath(filename)}: the original and deformed control points differ in number")

    def _kernel_for_file(self) -> str:
        if self._kernel is None:
            raise ValueError("RBF.write_parameters: a Python callable kernel has no name to write; set `basis` to one of " + ", ".join(self.KERNELS))
        return self._kernel

    def write_parameters(self, filename: str = "parameters_rbf.prm") -> None:
        """Writes the parameters as a PyGeM RBF parameter file."""
        extra = "".join(f"{k}: {v}\n" for k, v in self.extra.items())
        text = (
            "\n[Radial Basis Functions]\n"
            "# This section describes the radial basis functions shape.\n\n"
            "# basis funtion is the name of the basis functions to use in the transformation. The functions\n"
            "# implemented so far are: gaussian_spline, multi_quadratic_biharmonic_spline,\n"
            "# inv_multi_quadratic_biharmonic_spline, thin_plate_spline, beckert_wendland_c2_basis, polyharmonic_spline.\n"
            "# For a comprehensive list with details see the class RBF.\n"
            f"basis function: {self._kernel_for_file()}\n\n"
            "# radius is the scaling parameter r that affects the shape of the basis functions. See the documentation\n"
            "# of the class RBF for details.\n"
            f"radius: {self.radius}\n{extra}\n\n"
            + _control_points_text(self.original_control_points, self.deformed_control_points, "RBF")
        )
        _write_text(filename, text)


def _figure_3d() -> Any:
    """A matplotlib figure with one 3D axes; a clear error without matplotlib."""
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise ImportError("plotting needs matplotlib: pip install matplotlib") from None
    fig = plt.figure()
    fig.add_subplot(111, projection="3d")
    return fig


def _show_or_save(fig: Any, filename: str | None) -> None:
    import matplotlib.pyplot as plt

    if filename is None:
        plt.show()
    else:
        fig.savefig(filename)
        plt.close(fig)


class IDW(_Cached, Deformation):
    """PyGeM's inverse distance weighting: ``original_control_points`` go to
    ``deformed_control_points`` (default both the unit cube's corners) and
    space follows with weights 1/‖x − X_i‖_power."""

    def __init__(self, original_control_points: Any = None, deformed_control_points: Any = None, power: float = 2) -> None:
        self.power = power
        self.original_control_points = _CUBE.copy() if original_control_points is None else _points(original_control_points, "original_control_points")
        self.deformed_control_points = _CUBE.copy() if deformed_control_points is None else _points(deformed_control_points, "deformed_control_points")
        self.recipe()

    def __str__(self) -> str:
        return (
            f"p = {self.power}\n\noriginal_control_points =\n{self.original_control_points}\n"
            f"\ndeformed_control_points =\n{self.deformed_control_points}\n"
        )

    def _spec(self) -> dict[str, Any]:
        return {
            "kind": "idw",
            "original": _points(self.original_control_points, "original_control_points"),
            "deformed": _points(self.deformed_control_points, "deformed_control_points"),
            "power": float(self.power),
            "weights": "minkowski",
        }

    def read_parameters(self, filename: str = "parameters_idw.prm") -> None:
        """Reads a PyGeM IDW parameter file (writes the current parameters
        there first when it does not exist, as PyGeM does)."""
        config = _open_prm(self, filename)
        if config is None:
            return
        try:
            self.power = config.getint("Inverse Distance Weighting", "power")
        except (configparser.Error, ValueError) as e:
            raise ValueError(f"{os.fspath(filename)}: [Inverse Distance Weighting] power: {e}") from None
        self.original_control_points = _read_points(config, filename, "original control points")
        self.deformed_control_points = _read_points(config, filename, "deformed control points")

    def write_parameters(self, filename: str = "parameters_idw.prm") -> None:
        """Writes the parameters as a PyGeM IDW parameter file."""
        text = (
            "\n[Inverse Distance Weighting]\n"
            "# This section describes the settings of idw.\n\n"
            "# the power parameter\n"
            f"power = {self.power}\n\n\n"
            + _control_points_text(self.original_control_points, self.deformed_control_points, "IDW")
        )
        _write_text(filename, text)


class CFFD(FFD):
    """PyGeM's constrained FFD: ``adjust_control_points(points)`` changes the
    weights so that ``fun(ffd(points)) = fixval``, one axis at a time, each by
    the minimum-norm change of the weights ``ffd_mask`` (nx, ny, nz, 3) lets
    move; ``fun_mask`` (n_constraints, 3) says which axes each constraint
    depends on, its share of the change split equally among them. Exact when
    ``fun`` is affine in each axis's coordinates."""

    def __init__(self, fixval: Any, fun: Callable[[np.ndarray], Any] | None, n_control_points: Any = None, ffd_mask: Any = None, fun_mask: Any = None) -> None:
        super().__init__(n_control_points)
        self.fixval = np.atleast_1d(np.asarray(fixval, dtype=np.float64)) if fixval is not None else np.array([1.0])
        self.num_cons = len(self.fixval)
        self.fun = fun
        self.ffd_mask = np.full((*self.n_control_points, 3), True) if ffd_mask is None else np.asarray(ffd_mask, dtype=bool)
        self.fun_mask = np.full((self.num_cons, 3), True) if fun_mask is None else np.asarray(fun_mask, dtype=bool)

    def ffd(self, src_pts: Any) -> np.ndarray:
        """The plain FFD of the current weights."""
        return FFD.__call__(self, src_pts)

    def _constraint(self, pts: np.ndarray) -> np.ndarray:
        if self.fun is None:
            raise ValueError("fun is not set: give the constraint function F of F(ffd(points)) = fixval")
        return np.atleast_1d(np.asarray(self.fun(pts), dtype=np.float64))

    def _get_weights(self) -> np.ndarray:
        return self._mu().copy()

    def _set_weights(self, mu: np.ndarray) -> None:
        self.array_mu_x, self.array_mu_y, self.array_mu_z = (mu[..., c].copy() for c in range(3))

    def _linear_map(self, src_pts: np.ndarray, axis: int, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A, b) with F(ffd(points)) = A w + b for the weights w of `axis` at
        the flat indices `free`, the others held: sampled as PyGeM does."""
        mu = self._get_weights()
        n = len(free)
        rng = np.random.RandomState(0)
        inputs = np.empty((n + 1, n + 1))
        outputs = np.empty((n + 1, self.num_cons))
        for s in range(n + 1):
            w = rng.rand(n)
            trial = mu.copy()
            flat = trial[..., axis].reshape(-1)
            flat[free] = w
            trial[..., axis] = flat.reshape(trial.shape[:3])
            self._set_weights(trial)
            inputs[s] = np.append(w, 1.0)
            outputs[s] = self._constraint(self.ffd(src_pts))
        self._set_weights(mu)
        sol = np.linalg.lstsq(inputs, outputs, rcond=None)[0].T
        return sol[:, :-1], sol[:, -1]

    def adjust_control_points(self, src_pts: Any) -> None:
        """Changes the allowed weights so that ``fun(ffd(src_pts)) = fixval``."""
        pts = _points(src_pts, "src_pts")
        share = self.fun_mask.astype(np.float64)
        counts = share.sum(axis=1, keepdims=True)
        if np.any(counts == 0):
            raise ValueError("fun_mask: every constraint must depend on at least one axis")
        share = share / counts
        if self.ffd_mask.shape != (*self.n_control_points, 3):
            raise ValueError(f"ffd_mask must have shape {(*self.n_control_points, 3)}; got {self.ffd_mask.shape}")
        missing = self.fixval - self._constraint(self.ffd(pts))
        for axis in range(3):
            rows = self.fun_mask[:, axis]
            free = np.flatnonzero(self.ffd_mask[..., axis].reshape(-1))
            if not rows.any() or len(free) == 0:
                continue
            target = self._constraint(self.ffd(pts)) + share[:, axis] * missing
            a, b = self._linear_map(pts, axis, free)
            a, b, target = a[rows], b[rows], target[rows]
            if np.abs(a).max() <= 1e-12 * max(1.0, float(np.abs(b).max())):
                # The constraint does not depend on these weights (its map is
                # rounding noise): PyGeM's step divides by that noise; none here.
                continue
            mu = self._get_weights()
            flat = mu[..., axis].reshape(-1).copy()
            current = a @ flat[free] + b
            gram = a @ a.T
            try:
                step = a.T @ np.linalg.solve(gram, target - current)
            except np.linalg.LinAlgError:
                raise ValueError(
                    f"the constraint cannot be met by moving the weights of axis {'xyz'[axis]}: "
                    "the allowed weights do not change it (check ffd_mask and fun_mask)"
                ) from None
            flat[free] += step
            mu[..., axis] = flat.reshape(mu.shape[:3])
            self._set_weights(mu)


class _ExactCFFD(CFFD):
    """A CFFD whose constraint's map from each axis's weights is computed exactly."""

    def _deformed_columns(self, src_pts: np.ndarray, axis: int, free: np.ndarray) -> np.ndarray:
        """d ffd(points) / d w for the weights of `axis` at `free`: (n_points, 3, len(free))."""
        mu = self._get_weights()
        base = self.ffd(src_pts)
        cols = np.empty((len(src_pts), 3, len(free)))
        for j, f in enumerate(free):
            trial = mu.copy()
            flat = trial[..., axis].reshape(-1)
            flat[f] += 1.0
            trial[..., axis] = flat.reshape(trial.shape[:3])
            self._set_weights(trial)
            cols[:, :, j] = self.ffd(src_pts) - base
        self._set_weights(mu)
        return cols


class BFFD(_ExactCFFD):
    """PyGeM's barycentre-constrained FFD: ``adjust_control_points(points)``
    moves the weights so that the points' mean becomes ``fixval``."""

    def __init__(self, fixval: Any = None, n_control_points: Any = None, ffd_mask: Any = None) -> None:
        super().__init__(np.zeros(3) if fixval is None else fixval, None, n_control_points, ffd_mask, np.eye(3, dtype=bool))
        self.fun = lambda x: np.mean(np.asarray(x).reshape(-1, 3), axis=0)

    def _linear_map(self, src_pts: np.ndarray, axis: int, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # The mean is linear in the deformed points, which are affine in the weights.
        a = self._deformed_columns(src_pts, axis, free).mean(axis=0)
        flat = self._get_weights()[..., axis].reshape(-1)
        b = self._constraint(self.ffd(src_pts)) - a @ flat[free]
        return a, b


def _volume(points: Any, triangles: Any) -> float:
    """PyGeM's "volume" of a closed triangulated surface (``pygem.vffd._volume``):
    Σ det([a; b; c]) over the triangles, six times the signed volume."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return float(np.sum(np.linalg.det(p[np.asarray(triangles)])))


class VFFD(_ExactCFFD):
    """PyGeM's volume-constrained FFD: ``adjust_control_points(points)`` moves
    the weights so that the closed surface ``triangles`` over the points gets
    the "volume" ``fixval``, which PyGeM defines as Σ det([a; b; c]) over the
    triangles (six times the signed volume)."""

    def __init__(self, triangles: Any, fixval: Any, n_control_points: Any = None, ffd_mask: Any = None) -> None:
        super().__init__(fixval, None, n_control_points, ffd_mask, np.array([[True, True, True]]))
        self.triangles = np.asarray(triangles, dtype=np.int64)
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3:
            raise ValueError(f"triangles must have shape (m, 3); got {self.triangles.shape}")
        self.fun = lambda x: np.array([_volume(x, self.triangles)])

    def _linear_map(self, src_pts: np.ndarray, axis: int, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Σ det is linear in each coordinate column of the box frame, so along
        # one axis's weights it is affine, with the gradient d det/d a = b × c.
        x = self.ffd(src_pts)
        t = x[self.triangles]
        grad = np.zeros_like(x)
        np.add.at(grad, self.triangles[:, 0], np.cross(t[:, 1], t[:, 2]))
        np.add.at(grad, self.triangles[:, 1], np.cross(t[:, 2], t[:, 0]))
        np.add.at(grad, self.triangles[:, 2], np.cross(t[:, 0], t[:, 1]))
        cols = self._deformed_columns(src_pts, axis, free)
        a = np.einsum("pc,pcj->j", grad, cols)[None, :]
        flat = self._get_weights()[..., axis].reshape(-1)
        b = self._constraint(x) - a @ flat[free]
        return a, b


class CustomDeformation(Deformation):
    """PyGeM's custom deformation: ``func`` of an (n, 3) array, or, when that
    raises ValueError or TypeError, of each point."""

    def __init__(self, func: Callable[[Any], Any]) -> None:
        self._func = func

    def __call__(self, src_pts: Any) -> np.ndarray:
        try:
            return np.asarray(self._func(src_pts))
        except (ValueError, TypeError):
            return np.array([self._func(p) for p in src_pts])
