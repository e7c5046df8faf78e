"""The bridge from a chiralgran cell to freud's box (private).

freud boxes are upper-triangular (a1 along x) and always periodic.  A chiralgran cell may
have a1 in any direction (after a rotation step strain) and may be open along a2 (walls):
:func:`freud_frame` rotates the configuration so that a1 lies along x, wraps the
positions into freud's centred box, and pads an open direction so that no disc sees a
periodic image across it.  Angles measured in that frame are the lab angles minus
``alpha``.
"""
from __future__ import annotations

import numpy as np

from ..cell import Cell

__all__ = ["freud_frame", "require_freud"]


def require_freud():
    """Import freud, or raise ImportError naming the extra to install."""
    try:
        import freud
    except ImportError as exc:  # pragma: no cover - exercised only without freud
        raise ImportError("chiralgran.analysis needs freud-analysis: "
                          "pip install 'chiralgran[analysis]' (or pip install freud-analysis)"
                          ) from exc
    return freud


def freud_frame(atoms):
    """(box, points, alpha, rot) of ``atoms`` for freud.

    Returns
    -------
    box : freud.box.Box
        2D box with a1 along x (``is2D=True``).
    points : ndarray, shape (N, 3)
        Positions in that frame, wrapped into the box, z = 0 (length).
    alpha : float
        Angle of a1 from the lab x axis (rad): lab angle = frame angle + alpha.
    rot : ndarray, shape (2, 2)
        Rotation lab -> frame (points = rot @ r, up to wrapping).
    """
    freud = require_freud()
    cell = Cell.from_atoms(atoms)
    H = cell.matrix
    alpha = float(np.arctan2(H[1, 0], H[0, 0]))
    c, s = np.cos(alpha), np.sin(alpha)
    rot = np.array([[c, s], [-s, c]])
    Hr = rot @ H                                   # upper triangular: [[Lx, xy Ly], [0, Ly]]
    Lx, Ly = float(Hr[0, 0]), float(Hr[1, 1])
    xy = float(Hr[0, 1] / Ly)
    frac = cell.fractional(atoms.positions[:, :2])
    for ax in range(2):
        if cell.pbc[ax]:
            frac[:, ax] -= np.floor(frac[:, ax] + 0.5)
    if not cell.pbc[0]:
        raise ValueError("chiralgran.analysis needs a cell periodic along its first vector "
                         "(x); got pbc = " + str(tuple(bool(p) for p in atoms.pbc)))
    pts = frac @ Hr.T
    if not cell.pbc[1]:
        # open along a2: centre the extent and pad it to several times its size
        lo, hi = pts[:, 1].min(), pts[:, 1].max()
        mid = 0.5 * (lo + hi)
        pts[:, 0] -= xy * mid
        pts[:, 1] -= mid
        Ly = 3.0 * (hi - lo) + 8.0 * float(np.max(atoms.arrays["radii"]))
        xy = 0.0
    box = freud.box.Box(Lx=Lx, Ly=Ly, xy=xy, is2D=True)
    p3 = np.zeros((len(pts), 3))
    p3[:, :2] = pts
    p3 = box.wrap(p3) if cell.pbc[1] else p3
    return box, p3, alpha, rot
