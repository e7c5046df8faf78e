"""Analysis of disc packings and trajectories (freud style: functions and ``compute()``
objects over data; analysis never runs a simulation).

Modules: :mod:`~chiralgran.analysis.order` (Voronoi neighbours, psi6, coordination),
:mod:`~chiralgran.analysis.defects` (5/7-fold discs, dislocations, Burgers vectors,
tracks), :mod:`~chiralgran.analysis.spin` (emergent spin per disc, maps, distributions).
The default neighbour backend is scipy's Delaunay triangulation; ``backend="freud"``
uses freud-analysis (``pip install 'chiralgran[analysis]'``).
"""
from .defects import Defects, DislocationTracker, defects
from .order import BACKENDS, bond_average, coordination, psi6, voronoi_neighbors
from .spin import SpinMap, particle_spin

__all__ = ["BACKENDS", "Defects", "DislocationTracker", "SpinMap", "bond_average",
           "coordination", "defects", "particle_spin", "psi6", "voronoi_neighbors"]
