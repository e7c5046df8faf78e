"""Bond-orientational order and coordination from Voronoi neighbours.

``psi6`` and ``coordination`` take ``ase.Atoms`` in any chiralgran cell (periodic or open
along y, Lees-Edwards tilted, rotated) and return lab-frame results.  Two backends give
the same neighbours (tested): ``"qhull"`` (default) - the Delaunay triangulation of
``scipy.spatial.Delaunay`` over the discs and a layer of their periodic images (Voronoi
neighbours are Delaunay neighbours), 7 ms for 4,000 discs; ``"freud"`` -
``freud.locality.Voronoi`` and ``freud.order.Hexatic``, 40x slower on these cells
(docs/performance.md, "Defect analysis"), and the only one that gives facet lengths
(``min_facet > 0``).
"""
from __future__ import annotations

import numpy as np

from ..cell import Cell
from ._box import freud_frame, require_freud

__all__ = ["BACKENDS", "coordination", "psi6", "voronoi_neighbors"]

#: neighbour backends of :func:`voronoi_neighbors`, :func:`psi6`, :func:`coordination`
BACKENDS = ("qhull", "freud")


def _check_backend(backend, min_facet):
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if min_facet > 0:
        return "freud"                     # facet lengths come from the Voronoi cells
    return backend


def _qhull_neighbors(atoms):
    """Delaunay neighbours over the discs and their periodic images: (i, j, rij lab)."""
    return _delaunay_bonds(atoms.positions[:, :2], Cell.from_atoms(atoms).matrix,
                           tuple(atoms.pbc[:2]))


def _delaunay_bonds(positions, H, pbc=(True, True)):
    """Delaunay bonds (i, j, rij) of ``positions`` (N, 2) in the cell H (columns = cell
    vectors) with periodic images along the periodic directions; sorted by i, then j."""
    from scipy.spatial import Delaunay

    cell = Cell(H, pbc)
    n = len(positions)
    f = cell.fractional(np.asarray(positions, float))
    for ax in range(2):
        if cell.pbc[ax]:
            f[:, ax] -= np.floor(f[:, ax])
    # image layer: a few mean spacings wide (Delaunay circumcircles of a packing are a
    # spacing or two across; an empty hole of the layer's size would be a vacuum)
    spacing = np.sqrt(abs(np.linalg.det(H)) / max(n, 1))
    widths = abs(np.linalg.det(H)) / np.linalg.norm(H, axis=0)[::-1]   # heights across a1, a2
    m = np.minimum(4.0 * spacing / widths, 1.0)
    idx, shift = [np.arange(n)], [np.zeros((n, 2))]
    kx = (-1, 0, 1) if cell.pbc[0] else (0,)
    ky = (-1, 0, 1) if cell.pbc[1] else (0,)
    for a in kx:
        for b in ky:
            if a == 0 and b == 0:
                continue
            g = f + (a, b)
            sel = np.flatnonzero((g[:, 0] > -m[0]) & (g[:, 0] < 1 + m[0])
                                 & (g[:, 1] > -m[1]) & (g[:, 1] < 1 + m[1]))
            idx.append(sel)
            shift.append(np.broadcast_to(np.array((a, b), float), (len(sel), 2)))
    idx = np.concatenate(idx)
    fs = f[idx] + np.concatenate(shift)
    pts = fs @ H.T
    simp = Delaunay(pts, qhull_options="Qt Qbb Qc").simplices
    a = simp.astype(np.int64)
    p, q = np.concatenate([a[:, 0], a[:, 1], a[:, 2]]), np.concatenate([a[:, 1], a[:, 2], a[:, 0]])
    p, q = np.concatenate([p, q]), np.concatenate([q, p])
    keep = p < n
    m_all = len(pts)
    key = np.unique(p[keep] * m_all + q[keep])   # an edge is shared by two triangles
    i, jj = key // m_all, key % m_all             # sorted by i
    rij = pts[jj] - pts[i]
    j = idx[jj]
    order = np.lexsort((j, i))
    return i[order].astype(int), j[order].astype(int), rij[order]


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


def voronoi_neighbors(atoms, min_facet=0.0, backend="qhull"):
    """Voronoi neighbour pairs of ``atoms``.

    Parameters
    ----------
    atoms : ase.Atoms
        Discs in the xy plane.
    min_facet : float
        Drop neighbours whose shared Voronoi edge is shorter than this fraction of the
        mean edge length (0: keep all; > 0 uses the freud backend).
    backend : {"qhull", "freud"}
        Delaunay triangulation with periodic images (scipy) or ``freud.locality.Voronoi``.

    Returns
    -------
    i, j : ndarray of int, shape (M,)
        Ordered pairs (each bond appears as (i, j) and (j, i)), sorted by i.
    rij : ndarray, shape (M, 2)
        Minimum-image bond vectors r_j - r_i in the lab frame (length).
    """
    if _check_backend(backend, min_facet) == "qhull":
        return _qhull_neighbors(atoms)
    box, pts, _alpha, rot, nl = _voronoi(atoms, min_facet)
    i = np.asarray(nl.query_point_indices, int)
    j = np.asarray(nl.point_indices, int)
    d = box.wrap(pts[j] - pts[i])[:, :2]       # frame vector from i to j
    return i, j, d @ rot                        # rot^T d: frame -> lab


def coordination(atoms, min_facet=0.0, backend="qhull"):
    """Number of Voronoi neighbours of every disc, int array (N,)."""
    i, _, _ = voronoi_neighbors(atoms, min_facet=min_facet, backend=backend)
    return np.bincount(i, minlength=len(atoms)).astype(int)


def psi6(atoms, min_facet=0.0, backend="qhull"):
    """Bond-orientational order psi6_i = (1/n_i) sum_j exp(6 i theta_ij) over the Voronoi
    neighbours j of i (``freud.order.Hexatic`` with the freud backend), theta_ij the
    lab-frame angle of the bond from x.

    Returns
    -------
    ndarray of complex128, shape (N,)
        |psi6| = 1 for a perfect triangular lattice of any orientation; its phase is
        6 x the lattice orientation (lab frame, also in a rotated or tilted cell).
    """
    if _check_backend(backend, min_facet) == "qhull":
        i, _, rij = _qhull_neighbors(atoms)
        return bond_average(i, np.exp(6j * np.arctan2(rij[:, 1], rij[:, 0])), len(atoms))
    freud = require_freud()
    box, pts, alpha, _rot, nl = _voronoi(atoms, min_facet)
    hx = freud.order.Hexatic(k=6).compute((box, pts), neighbors=nl)
    return np.asarray(hx.particle_order, np.complex128) * np.exp(6j * alpha)


def bond_average(i, values, n):
    """Mean of ``values`` (M,) over the bonds of each disc i (M,), shape (n,); NaN for a
    disc without bonds.  Complex values are averaged component-wise."""
    cnt = np.bincount(i, minlength=n).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        if np.iscomplexobj(values):
            return (np.bincount(i, values.real, minlength=n)
                    + 1j * np.bincount(i, values.imag, minlength=n)) / cnt
        return np.bincount(i, values, minlength=n) / cnt
