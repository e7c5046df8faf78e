"""chiralgran: driven 2D granular matter with chiral Coulomb friction.

Layers (as in jax-md): :mod:`chiralgran.cell` (space), :mod:`chiralgran.calculator` and
``_friction.pxd`` (energy/forces), :mod:`chiralgran.dynamics` and
:mod:`chiralgran.drives` (simulate).  See docs/model.md for every equation.
"""
from . import (analysis, build, checkpoint, checks, defaults, export, gsd, h5md, measure,
               observe, strain, theory, view)
from .calculator import ChiralGranular
from .cell import Cell
from .drives import BoundaryShear, Drive, NoDrive, OscillatoryShear, SteadyShear
from .dynamics import DrivenDynamics, PointLoad, SimulationError, TimestepWarning

__version__ = "0.1.0"

__all__ = ["build", "measure", "strain", "theory", "ChiralGranular", "Cell", "Drive", "NoDrive",
           "OscillatoryShear", "SteadyShear", "BoundaryShear", "DrivenDynamics", "PointLoad",
           "SimulationError", "TimestepWarning", "__version__"]
