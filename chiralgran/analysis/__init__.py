"""Analysis of disc packings and trajectories (freud style: functions and ``compute()``
objects over data; analysis never runs a simulation).

Modules: :mod:`~chiralgran.analysis.order` (Voronoi neighbours, psi6, coordination),
:mod:`~chiralgran.analysis.defects` (5/7-fold discs, dislocations, Burgers vectors,
tracks), :mod:`~chiralgran.analysis.spin` (emergent spin per disc, maps, distributions),
:mod:`~chiralgran.analysis.deformation` (D2min), :mod:`~chiralgran.analysis.flow`
(coarse-grained velocity, vorticity, clusters), :mod:`~chiralgran.analysis.contacts`
(force chains).
The default neighbour backend is scipy's Delaunay triangulation; ``backend="freud"``
uses freud-analysis (``pip install 'chiralgran[analysis]'``).
"""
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
from .defects import Defects, DislocationTracker, defects
from .deformation import D2minSeries, d2min
from .flow import Clusters, VelocityField, mean_velocities, vortex_clusters
from .order import BACKENDS, bond_average, coordination, psi6, voronoi_neighbors
from .spin import SpinMap, particle_spin

__all__ = [
    "BACKENDS", "Clusters", "D2minSeries", "Defects", "DislocationTracker", "ForceChains",
    "SpinMap", "VelocityField", "axial_difference", "bond_angles", "bond_average",
    "compression_axis", "coordination", "d2min", "defects", "fabric_tensor",
    "mean_velocities", "orientation_histogram", "particle_spin", "predicted_deflection",
    "principal_angle", "psi6", "stress_compression_axis", "strong_contacts",
    "voronoi_neighbors", "vortex_clusters",
]
