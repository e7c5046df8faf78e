"""The simulation cell: a general 2x2 cell matrix, its inverse and its rate of change.

One :class:`Cell` owns everything geometric about the periodic box (the *space* layer):
fractional coordinates, minimum image, wrapping with Lees-Edwards velocity shifts, and
box flips (lattice reduction) when the tilt passes half a box length.  The operations
call the compiled kernels of ``chiralgran/_cell.pxd`` (through ``chiralgran._cell``), the
same code the engine inlines, so the input checks, the viewer, the analysis and the
engine agree to the last bit (tests/test_engine.py).
"""
from __future__ import annotations

import numpy as np

from . import _cell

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

    def __init__(self, matrix, pbc=(True, True), rate=None) -> None:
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
    def from_atoms(cls, atoms) -> "Cell":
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
    def area(self) -> float:
        """Cell area (length^2)."""
        return float(abs(np.linalg.det(self.matrix)))

    @property
    def widths(self):
        """Perpendicular widths (w_1, w_2): distance between opposite faces (length)."""
        return _cell.widths(self.matrix)

    @property
    def tilt(self):
        """Tilt factor (a_1 . a_2)/|a_1|^2; Lees-Edwards flips keep it in [-1/2, 1/2]."""
        return _cell.tilt(self.matrix)

    # ------------------------------------------------------------------ operations
    def fractional(self, r):
        """Fractional coordinates of positions ``r`` (..., 2)."""
        return np.asarray(r, float) @ self.inverse.T

    def cartesian(self, f):
        """Cartesian positions of fractional coordinates ``f`` (..., 2)."""
        return np.asarray(f, float) @ self.matrix.T

    def image_shift(self, dr):
        """Integer image vector k (..., 2) such that dr - H k is the minimum image."""
        d = np.asarray(dr, float)
        return _cell.minimum_image(self.matrix, self.pbc, d)[1].reshape(d.shape).astype(int)

    def minimum_image(self, dr, dv=None):
        """Minimum-image separation of ``dr`` (..., 2); with ``dv`` also the velocity
        difference corrected by the image velocity dH/dt k (Lees-Edwards).

        Exact for separations shorter than half the smallest cell width.
        """
        d = np.asarray(dr, float)
        out, k = _cell.minimum_image(self.matrix, self.pbc, d)
        out = out.reshape(d.shape)
        if dv is None:
            return out
        return out, np.asarray(dv, float) - k.reshape(d.shape) @ self.rate.T

    def wrap(self, r, v=None):
        """Wrap positions into the cell (fractional coordinates in [0, 1) on periodic
        axes, as the engine does at a list rebuild); velocities get the image velocity
        shift -dH/dt k."""
        p = np.asarray(r, float)
        out, k = _cell.wrap(self.matrix, self.pbc, p)
        out = out.reshape(p.shape)
        if v is None:
            return out
        return out, np.asarray(v, float) - k.reshape(p.shape) @ self.rate.T

    def reduced(self) -> "tuple[Cell, int]":
        """Box flip: the same lattice with |tilt| <= 1/2, flipped when the tilt passes
        1/2 + 1e-12, as the engine does.

        Returns
        -------
        cell : Cell
            Reduced cell (a_2 replaced by a_2 - m a_1).
        m : int
            Number of box lengths removed from the tilt.
        """
        if not all(self.pbc) or abs(self.tilt) <= 0.5 + 1e-12:
            return self, 0
        m = _cell.flip_count(self.matrix)
        M = np.array([[1.0, -m], [0.0, 1.0]])
        return Cell(self.matrix @ M, self.pbc, self.rate @ M), m

    def __repr__(self):
        return f"Cell(matrix={self.matrix.tolist()}, pbc={self.pbc})"
