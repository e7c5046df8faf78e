"""Analysis of disc packings and trajectories (freud style: functions and ``compute()``
objects over data; analysis never runs a simulation).

Modules: :mod:`~chiralgran.analysis.order` (Voronoi neighbours, psi6, coordination).
Needs freud-analysis (``pip install 'chiralgran[analysis]'``).
"""
from .order import coordination, psi6, voronoi_neighbors

__all__ = ["voronoi_neighbors", "psi6", "coordination"]
