"""Builders of disc packings as ASE ``Atoms`` in the xy plane.

Per-atom data lives in ``atoms.arrays``: ``radii`` (length), ``angles`` (rad, accumulated,
counterclockwise positive), ``angular_velocities`` (rad/time); masses are
m = density * pi * R^2.  The cell is ``pbc = (True, True, False)`` with the third cell
vector of length 1 along z, so ``atoms.get_volume()`` is the 2D area.

Modules: :mod:`~chiralgran.build.lattice` (discs, perfect lattices, the measurement
scene), :mod:`~chiralgran.build.relax` (frictionless relaxation of overlaps),
:mod:`~chiralgran.build.amorphous` (bidisperse glasses).
"""
from .lattice import discs, lattice_scene, lattice_spacing, triangular_lattice
from .relax import relax

__all__ = ["discs", "triangular_lattice", "lattice_spacing", "lattice_scene", "relax"]

from .amorphous import bidisperse_packing

__all__ += ["bidisperse_packing"]
