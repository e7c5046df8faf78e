"""chiralgran: driven 2D granular matter with chiral Coulomb friction.

Layers (as in jax-md / LAMMPS, docs/architecture.md): :mod:`chiralgran.cell` (space),
:mod:`chiralgran.calculator` and ``_friction.pxd`` (energy/forces),
:mod:`chiralgran.dynamics` and :mod:`chiralgran.drives` (simulate),
:mod:`chiralgran.observe` (computes), :mod:`chiralgran.measure` (protocols and fits),
:mod:`chiralgran.analysis` (analysis of configurations and trajectories),
:mod:`chiralgran.build` (builders).  See docs/model.md for every equation.
"""
from . import (analysis, build, checkpoint, checks, defaults, export, gsd, h5md, measure,
               observe, strain, sweep, theory, view)
from .calculator import ChiralGranular
from .cell import Cell
from .drives import BoundaryShear, Drive, NoDrive, OscillatoryShear, SteadyShear
from .dynamics import Contacts, DrivenDynamics, PointLoad, SimulationError, TimestepWarning

__version__ = "0.1.0"

__all__ = ["analysis", "build", "checkpoint", "checks", "defaults", "export", "gsd", "h5md",
           "measure", "observe", "strain", "sweep", "theory", "view",
           "ChiralGranular", "Cell", "Drive", "NoDrive", "OscillatoryShear", "SteadyShear",
           "BoundaryShear", "DrivenDynamics", "Contacts", "PointLoad", "SimulationError",
           "TimestepWarning", "__version__"]
