"""Analysis of disc packings and trajectories (freud style: functions and ``compute()``
objects over data; analysis never runs a simulation).

Modules: :mod:`~chiralgran.analysis.order` (Voronoi neighbours, psi6, coordination),
:mod:`~chiralgran.analysis.deformation` (D2min), :mod:`~chiralgran.analysis.flow`
(coarse-grained velocity, vorticity, clusters), :mod:`~chiralgran.analysis.contacts`
(force chains).
Needs freud-analysis (``pip install 'chiralgran[analysis]'``).
"""
from .order import coordination, psi6, voronoi_neighbors

__all__ = ["voronoi_neighbors", "psi6", "coordination"]

from .contacts import (
    ForceChains,
    axial_difference,
    bond_angles,
    compression_axis,
    fabric_tensor,
    orientation_histogram,
    predicted_deflection,
    principal_angle,
    stress_compression_axis,
    strong_contacts,
)
from .deformation import D2minSeries, d2min
from .flow import Clusters, VelocityField, mean_velocities, vortex_clusters

__all__ += [
    "Clusters", "D2minSeries", "ForceChains", "VelocityField", "axial_difference",
    "bond_angles", "compression_axis", "d2min", "fabric_tensor", "mean_velocities",
    "orientation_histogram", "predicted_deflection", "principal_angle",
    "stress_compression_axis", "strong_contacts", "vortex_clusters",
]
