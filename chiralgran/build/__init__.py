"""Builders of disc packings as ASE ``Atoms`` in the xy plane.

Per-atom data lives in ``atoms.arrays``: ``radii`` (length), ``angles`` (rad, accumulated,
counterclockwise positive), ``angular_velocities`` (rad/time); masses are
m = density * pi * R^2.  The cell is ``pbc = (True, True, False)`` with the third cell
vector of length 1 along z, so ``atoms.get_volume()`` is the 2D area.

Modules: :mod:`~chiralgran.build.lattice` (discs, perfect lattices, the measurement
scene), :mod:`~chiralgran.build.relax` (frictionless relaxation of overlaps),
:mod:`~chiralgran.build.crystals` (polycrystals, a circular grain, a dislocation dipole),
:mod:`~chiralgran.build.amorphous` (bidisperse glasses),
:mod:`~chiralgran.build.lammps_data` (LAMMPS ``atom_style sphere`` data files, both ways).
"""
from .amorphous import bidisperse_packing
from .crystals import (
    circular_grain,
    commensurate_rotation,
    dislocation_dipole,
    max_lattice_phi,
    polycrystal,
)
from .lammps_data import read_lammps_data, write_lammps_data
from .lattice import discs, lattice_scene, lattice_spacing, triangular_lattice
from .relax import relax

__all__ = ["bidisperse_packing", "circular_grain", "commensurate_rotation", "discs",
           "dislocation_dipole", "lattice_scene", "lattice_spacing", "max_lattice_phi",
           "polycrystal", "read_lammps_data", "relax", "triangular_lattice",
           "write_lammps_data"]
