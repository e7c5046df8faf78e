"""Non-affine deformation: the Falk-Langer D2min of every disc and its time series.

``d2min(reference, current, rcut)`` compares two configurations of the same discs (ase
``Atoms``, any periodic or Lees-Edwards sheared cell, which may differ between the two):
for disc i with reference neighbours j (centre distance < ``rcut``),

    D2min_i = min_J sum_j | d_ij - J d0_ij |^2,

with d0_ij and d_ij the minimum-image separations r_j - r_i in the reference and current
configurations; the minimising local deformation gradient is J_i = X Y^-1 with
X = sum_j d_ij d0_ij^T and Y = sum_j d0_ij d0_ij^T (Falk & Langer, PRE 57, 7192 (1998)).
D2min vanishes for any affine map (in particular the drive's own shear and any change of
the cell) and measures the plastic, non-affine rearrangements (paper Fig. 4d).

:class:`D2minSeries` stores stroboscopic snapshots (attach it to the dynamics once per
drive period, at the same drive phase) and gives D2min between snapshots a fixed lag apart.
"""
from __future__ import annotations

import numpy as np

__all__ = ["D2minSeries", "d2min"]


def _frame(atoms):
    """(positions (N, 2), Cell) of ``atoms``."""
    from ..cell import Cell
    return np.asarray(atoms.positions[:, :2], float), Cell.from_atoms(atoms)


def _pairs(pos, cell, rcut):
    """Directed neighbour pairs (i, j) with |r_j - r_i| < rcut (minimum image) and the
    reference separations r_j - r_i (M, 2)."""
    from scipy.spatial import cKDTree
    n = len(pos)
    base = cell.wrap(pos)
    shifts = [(sx, sy) for sx in ((-1, 0, 1) if cell.pbc[0] else (0,))
              for sy in ((-1, 0, 1) if cell.pbc[1] else (0,))]
    ext = np.concatenate([base + cell.cartesian(np.array(s, float)) for s in shifts])
    owner = np.tile(np.arange(n), len(shifts))
    sd = cKDTree(base).sparse_distance_matrix(cKDTree(ext), rcut, output_type="ndarray")
    i, k = sd["i"].astype(int), sd["j"].astype(int)
    j = owner[k]
    keep = i != j
    i, k, j = i[keep], k[keep], j[keep]
    return i, j, ext[k] - base[i]


def _check_pair(reference, current):
    if len(reference) != len(current):
        raise ValueError(f"reference and current must hold the same discs: {len(reference)} "
                         f"!= {len(current)} atoms")


def _d2min_arrays(pos0, cell0, pos1, cell1, rcut, normalize):
    n = len(pos0)
    i, j, d0 = _pairs(pos0, cell0, rcut)
    d1 = cell1.minimum_image(pos1[j] - pos1[i])
    X = np.zeros((n, 2, 2))
    Y = np.zeros((n, 2, 2))
    np.add.at(X, i, d1[:, :, None] * d0[:, None, :])
    np.add.at(Y, i, d0[:, :, None] * d0[:, None, :])
    nb = np.bincount(i, minlength=n)
    det = Y[:, 0, 0] * Y[:, 1, 1] - Y[:, 0, 1] * Y[:, 1, 0]
    ok = (nb >= 2) & (det > 1e-12 * np.einsum("nii->n", Y) ** 2)
    J = np.full((n, 2, 2), np.nan)
    J[ok] = X[ok] @ np.linalg.inv(Y[ok])
    res = d1 - np.einsum("mab,mb->ma", J[i], d0)
    D = np.bincount(i, weights=np.sum(res ** 2, axis=1), minlength=n).astype(float)
    D[~ok] = np.nan
    if normalize:
        with np.errstate(invalid="ignore", divide="ignore"):
            D = D / nb
    return D, J


def d2min(reference, current, rcut: float, normalize: bool = False,
          return_gradient: bool = False):
    """Falk-Langer non-affine displacement D2min of every disc.

    Parameters
    ----------
    reference, current : ase.Atoms
        The same N discs (same order) at two times; periodic or sheared cells, which may
        differ (e.g. a strained or Lees-Edwards tilted current cell).  Positions may be
        wrapped or not: separations are minimum images, exact while every neighbour pair
        stays shorter than half the smallest cell width.
    rcut : float
        Neighbour cutoff on the reference centre distance (length), e.g. 1.5 x the
        largest diameter.
    normalize : bool
        Divide by the number of neighbours of each disc (mean instead of sum).
    return_gradient : bool
        Also return the best local deformation gradients J_i.

    Returns
    -------
    D2min : ndarray, shape (N,)
        Length^2 (or length^2 per neighbour with ``normalize``); NaN for a disc with fewer
        than two non-collinear neighbours inside ``rcut``.
    J : ndarray, shape (N, 2, 2)
        Only with ``return_gradient``: the best affine map of each neighbourhood.
    """
    _check_pair(reference, current)
    if not (np.isfinite(rcut) and rcut > 0):
        raise ValueError(f"rcut must be a finite length > 0, got {rcut!r}")
    p0, c0 = _frame(reference)
    p1, c1 = _frame(current)
    D, J = _d2min_arrays(p0, c0, p1, c1, float(rcut), normalize)
    return (D, J) if return_gradient else D


class D2minSeries:
    """Time series of D2min between stroboscopic snapshots (paper Fig. 4d).

    Parameters
    ----------
    rcut : float
        Neighbour cutoff (length), as in :func:`d2min`.
    lag : int
        D2min is computed between snapshots ``lag`` apart (with one snapshot per drive
        period, the lag in periods).
    normalize : bool
        As in :func:`d2min`.

    Examples
    --------
    >>> series = D2minSeries(rcut=3.6, lag=10)
    >>> dyn.attach(lambda: series.append(atoms, dyn.time), interval=100)  # doctest: +SKIP
    >>> dyn.run(100_000)                                                  # doctest: +SKIP
    >>> series.compute().mean                                             # doctest: +SKIP
    """

    def __init__(self, rcut: float, lag: int = 1, normalize: bool = False):
        if not (np.isfinite(rcut) and rcut > 0):
            raise ValueError(f"rcut must be a finite length > 0, got {rcut!r}")
        if int(lag) != lag or lag < 1:
            raise ValueError(f"lag must be an integer >= 1 (snapshots), got {lag!r}")
        self.rcut, self.lag, self.normalize = float(rcut), int(lag), bool(normalize)
        self._frames = []
        self._times = []
        self._D = None

    def append(self, atoms, time: float | None = None):
        """Store a snapshot (positions and cell) of ``atoms`` at ``time``; returns self."""
        if self._frames and len(atoms) != len(self._frames[0][0]):
            raise ValueError("every snapshot must hold the same discs")
        pos, cell = _frame(atoms)
        self._frames.append((pos.copy(), cell))
        self._times.append(float(len(self._times) if time is None else time))
        self._D = None
        return self

    def compute(self):
        """D2min of every disc between snapshots k and k + lag; returns self."""
        m = len(self._frames) - self.lag
        if m < 1:
            raise ValueError(f"need more than lag = {self.lag} snapshots, have "
                             f"{len(self._frames)}")
        out = np.empty((m, len(self._frames[0][0])))
        for k in range(m):
            (p0, c0), (p1, c1) = self._frames[k], self._frames[k + self.lag]
            out[k] = _d2min_arrays(p0, c0, p1, c1, self.rcut, self.normalize)[0]
        self._D = out
        return self

    def _need(self):
        if self._D is None:
            raise RuntimeError("call compute() first (after appending > lag snapshots)")

    @property
    def times(self):
        """Times of the first snapshot of each pair, shape (M,)."""
        self._need()
        return np.asarray(self._times[:len(self._D)])

    @property
    def particle_d2min(self):
        """D2min of every disc for every pair of snapshots, shape (M, N)."""
        self._need()
        return self._D.copy()

    @property
    def mean(self):
        """Mean D2min over the discs for every pair of snapshots, shape (M,)."""
        self._need()
        return np.nanmean(self._D, axis=1)

    def fraction_above(self, threshold: float):
        """Fraction of discs with D2min above ``threshold`` for every pair, shape (M,)."""
        self._need()
        return np.mean(self._D > threshold, axis=1)
