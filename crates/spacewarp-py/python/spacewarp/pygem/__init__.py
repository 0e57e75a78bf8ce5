"""A PyGeM-compatible layer: ``from spacewarp.pygem import FFD, RBF, IDW``.

The package follows PyGeM's layout: the submodules ``deformation``, ``ffd``,
``rbf``, ``rbf_factory``, ``idw``, ``cffd``, ``bffd``, ``vffd`` and
``custom_deformation`` hold PyGeM's classes of those names
(``from spacewarp.pygem.cffd import CFFD``), and ``__version__`` is the
version of PyGeM whose API the layer follows.

Scripts written for PyGeM (github.com/mathLab/PyGeM) run with only the import
changed: the classes have PyGeM's constructors, attribute names and units
(``rot_angle`` in degrees, ``array_mu_*`` as fractions of the box length along
the box's own axes), its ``.prm`` parameter files, and compute what PyGeM
computes (checked against PyGeM's own outputs). The deformation itself runs in
spacewarp's Rust kernels: the classes build a spacewarp recipe from their
current attributes at each call (cached while they do not change).

Where this layer differs from PyGeM, on purpose:

* ``FFD`` deforms every point whose box coordinates lie in [0, 1]³, faces
  included. PyGeM finds box coordinates by a least-squares fit, so points
  exactly on a face can come out at -1e-17 and stay unmoved (PyGeM issue #272:
  the corners of an unrotated unit box do not move).
* ``RBF.write_parameters`` writes the kernel in use; PyGeM always writes
  ``gaussian_spline``. A Python callable kernel (``func=callable``) works as
  in PyGeM but runs in numpy, not Rust, and has no name to write: its
  ``write_parameters`` raises ``ValueError``.
* ``FFD`` takes any number of control points along an axis, as PyGeM does:
  up to 16 in spacewarp's Rust kernel, more through ``psi``, ``T`` and
  ``inverse_psi`` in numpy (Bernstein values by de Casteljau's recurrence,
  stable at any degree; slower).
* ``IDW.write_parameters`` writes the first deformed control point; PyGeM
  writes the first original one in its place (its files lose that point).
  Otherwise the files of ``FFD``, ``RBF`` and ``IDW`` are PyGeM's, byte for
  byte, with one more line per ``extra_parameter`` of an RBF (``k: 4``), which
  PyGeM leaves out and so does not read back.
* ``IDW`` weighs by what PyGeM computes, 1/‖x − X_i‖_p (the Minkowski p-norm
  distance), not by the Shepard weights its documentation states;
  ``spacewarp.deformation("idw", weights="shepard", ...)`` gives the latter.
* ``CFFD.adjust_control_points`` finds the affine map from weights to the
  constraint as PyGeM does (sampled weights, least squares) but with its own
  random generator, leaving numpy's global one alone. ``BFFD`` and ``VFFD``
  compute that map exactly (the barycentre is linear in the weights; the
  volume is linear in each axis's weights), which is PyGeM's answer up to
  round-off. Where a constraint does not depend on one axis's weights (its
  share of the change is then never made, as in PyGeM), PyGeM divides by a
  Gram matrix of rounding noise and moves those weights by amounts of 10¹³;
  this layer leaves them as they are.
"""

from ._core import BFFD, CFFD, FFD, IDW, RBF, VFFD, CustomDeformation, Deformation
from . import bffd, cffd, custom_deformation, deformation, ffd, idw, rbf, rbf_factory, vffd
from .rbf_factory import RBFFactory

#: The version of PyGeM whose API this layer follows (mathLab/PyGeM at b482f27).
__version__ = "2.0.0"

__all__ = [
    "Deformation",
    "FFD",
    "CFFD",
    "RBF",
    "IDW",
    "RBFFactory",
    "CustomDeformation",
    "BFFD",
    "VFFD",
    "deformation",
    "ffd",
    "rbf",
    "idw",
    "rbf_factory",
    "custom_deformation",
    "cffd",
    "bffd",
    "vffd",
    "__version__",
]
