"""The simulation cell: a general 2x2 cell matrix, its inverse and its rate of change.

One :class:`Cell` owns everything geometric about the periodic box (the *space* layer):
fractional coordinates, minimum image, wrapping with Lees-Edwards velocity shifts, and
box flips (lattice reduction) when the tilt passes half a box length.  The compiled
engine implements the same operations inline (``chiralgran/_engine.pyx``); the tests
check that both agree.
"""
from __future__ import annotations

import numpy as np

__all__ = ["Cell"]


class Cell:
    """A 2D cell whose columns are the cell vectors.

    Parameters
    ----------
    matrix : array_like, shape (2, 2)
        Cell matrix H; column k is cell vector a_k (length units).
    pbc : tuple of bool, shape (2,)
        Periodicity along a_1 and a_2.
    rate : array_like, shape (2, 2), optional
        dH/dt (length / time); zero by default.
    """

    def __init__(self, matrix, pbc=(True, True), rate=None):
        self.matrix = np.array(matrix, dtype=float).reshape(2, 2)
        det = np.linalg.det(self.matrix)
        if not np.isfinite(det) or det <= 0:
            raise ValueError(
                f"cell matrix must have positive determinant (right-handed, non-degenerate), "
                f"got det = {det:.4g} for H = {self.matrix.tolist()}; "
                "check the cell vectors (columns) or a strain step that inverted the box")
        self.pbc = tuple(bool(p) for p in pbc)
        self.rate = np.zeros((2, 2)) if rate is None else np.array(rate, float).reshape(2, 2)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_atoms(cls, atoms):
        """Cell of an ASE ``Atoms`` (rows of ``atoms.cell`` are cell vectors)."""
        c = np.asarray(atoms.cell)
        return cls(c[:2, :2].T, pbc=tuple(atoms.pbc[:2]))

    def to_ase(self, thickness=1.0):
        """3x3 ASE cell (rows = vectors); the third vector is ``thickness`` along z."""
        c = np.zeros((3, 3))
        c[:2, :2] = self.matrix.T
        c[2, 2] = thickness
        return c

    # ------------------------------------------------------------------ properties
    @property
    def inverse(self):
        """H^{-1}, shape (2, 2)."""
        return np.linalg.inv(self.matrix)

    @property
    def area(self):
        """Cell area (length^2)."""
        return float(abs(np.linalg.det(self.matrix)))

    @property
    def widths(self):
        """Perpendicular widths (w_1, w_2): distance between opposite faces."""
        a1, a2 = self.matrix[:, 0], self.matrix[:, 1]
        return np.array([self.area / np.linalg.norm(a2), self.area / np.linalg.norm(a1)])

    @property
    def tilt(self):
        """Tilt factor (a_1 . a_2)/|a_1|^2; Lees-Edwards flips keep it in [-1/2, 1/2]."""
        a1, a2 = self.matrix[:, 0], self.matrix[:, 1]
        return float(a1 @ a2 / (a1 @ a1))

    # ------------------------------------------------------------------ operations
    def fractional(self, r):
        """Fractional coordinates of positions ``r`` (..., 2)."""
        return np.asarray(r, float) @ self.inverse.T

    def cartesian(self, f):
        """Cartesian positions of fractional coordinates ``f`` (..., 2)."""
        return np.asarray(f, float) @ self.matrix.T

    def image_shift(self, dr):
        """Integer image vector k (..., 2) such that dr - H k is the minimum image."""
        f = self.fractional(dr)
        k = np.where(self.pbc, np.floor(f + 0.5), 0.0)
        return k.astype(int)

    def minimum_image(self, dr, dv=None):
        """Minimum-image separation of ``dr`` (..., 2); with ``dv`` also the velocity
        difference corrected by the image velocity dH/dt k (Lees-Edwards).

        Exact for separations shorter than half the smallest cell width.
        """
        k = self.image_shift(dr)
        out = np.asarray(dr, float) - k @ self.matrix.T
        if dv is None:
            return out
        return out, np.asarray(dv, float) - k @ self.rate.T

    def wrap(self, r, v=None):
        """Wrap positions into the cell; velocities get the image velocity shift."""
        f = self.fractional(r)
        k = np.where(self.pbc, np.floor(f), 0.0)
        rw = np.asarray(r, float) - k @ self.matrix.T
        if v is None:
            return rw
        return rw, np.asarray(v, float) - k @ self.rate.T

    def reduced(self):
        """Box flip: the same lattice with |tilt| <= 1/2.

        Returns
        -------
        cell : Cell
            Reduced cell (a_2 replaced by a_2 - m a_1).
        m : int
            Number of box lengths removed from the tilt.
        """
        if not all(self.pbc):
            return self, 0
        m = int(np.floor(self.tilt + 0.5))
        if m == 0:
            return self, 0
        M = np.array([[1.0, -m], [0.0, 1.0]])
        return Cell(self.matrix @ M, self.pbc, self.rate @ M), m

    def deformed(self, F):
        """Cell after the homogeneous deformation r -> F r."""
        F = np.asarray(F, float)
        return Cell(F @ self.matrix, self.pbc, F @ self.rate)

    def __repr__(self):
        return f"Cell(matrix={self.matrix.tolist()}, pbc={self.pbc})"
