"""Bond-orientational order and coordination from Voronoi neighbours (freud).

``psi6`` and ``coordination`` are thin functions over ``freud.locality.Voronoi`` and
``freud.order.Hexatic``; they take ``ase.Atoms`` in any chiralgran cell (periodic or
open along y, Lees-Edwards tilted, rotated) and return lab-frame results.
"""
from __future__ import annotations

import numpy as np

from ._box import freud_frame, require_freud

__all__ = ["voronoi_neighbors", "psi6", "coordination"]


def _voronoi(atoms, min_facet):
    freud = require_freud()
    box, pts, alpha, rot = freud_frame(atoms)
    nl = freud.locality.Voronoi().compute((box, pts)).nlist
    if min_facet > 0 and len(nl):
        w = np.asarray(nl.weights, float)
        keep = w >= min_facet * w.mean()
        nl = freud.locality.NeighborList.from_arrays(
            len(pts), len(pts), np.asarray(nl.query_point_indices)[keep],
            np.asarray(nl.point_indices)[keep], np.asarray(nl.vectors)[keep], w[keep])
    return box, pts, alpha, rot, nl


def voronoi_neighbors(atoms, min_facet=0.0):
    """Voronoi neighbour pairs of ``atoms``.

    Parameters
    ----------
    atoms : ase.Atoms
        Discs in the xy plane.
    min_facet : float
        Drop neighbours whose shared Voronoi edge is shorter than this fraction of the
        mean edge length (0: keep all).

    Returns
    -------
    i, j : ndarray of int, shape (M,)
        Ordered pairs (each bond appears as (i, j) and (j, i)), sorted by i.
    rij : ndarray, shape (M, 2)
        Minimum-image bond vectors r_j - r_i in the lab frame (length).
    """
    box, pts, alpha, rot, nl = _voronoi(atoms, min_facet)
    i = np.asarray(nl.query_point_indices, int)
    j = np.asarray(nl.point_indices, int)
    d = box.wrap(pts[j] - pts[i])[:, :2]       # frame vector from i to j
    return i, j, d @ rot                        # rot^T d: frame -> lab


def coordination(atoms, min_facet=0.0):
    """Number of Voronoi neighbours of every disc, int array (N,)."""
    i, _, _ = voronoi_neighbors(atoms, min_facet=min_facet)
    return np.bincount(i, minlength=len(atoms)).astype(int)


def psi6(atoms, min_facet=0.0):
    """Bond-orientational order psi6_i = (1/n_i) sum_j exp(6 i theta_ij) over the Voronoi
    neighbours j of i (``freud.order.Hexatic``), theta_ij the lab-frame angle of the bond
    from x.

    Returns
    -------
    ndarray of complex128, shape (N,)
        |psi6| = 1 for a perfect triangular lattice of any orientation; its phase is
        6 x the lattice orientation (lab frame, also in a rotated or tilted cell).
    """
    freud = require_freud()
    box, pts, alpha, rot, nl = _voronoi(atoms, min_facet)
    hx = freud.order.Hexatic(k=6).compute((box, pts), neighbors=nl)
    return np.asarray(hx.particle_order, np.complex128) * np.exp(6j * alpha)
