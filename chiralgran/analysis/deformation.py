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

:class:`D2minSeries` takes stroboscopic snapshots as they come (attach it to the dynamics
once per drive period, at the same drive phase) and gives D2min between snapshots a fixed
lag apart; it keeps only the last ``lag`` snapshots and reuses a neighbour list with a
skin, so that attaching it every period costs little next to the simulation.

The per-pair work (minimum images, the distance cut, the fits and the residuals) runs in
the compiled kernels of ``_d2min.pyx``; the numpy functions of this module are the
reference they are tested against (``_COMPILED = False`` selects them).
"""
from __future__ import annotations

import numpy as np

from . import _d2min

__all__ = ["D2minSeries", "d2min"]

#: use the compiled kernels; False: the numpy reference path (the same results to
#: round-off, tests/test_amorphous.py)
_COMPILED = True


class _Box:
    """The cell of one frame: ``matrix`` H (2, 2, columns = cell vectors), ``pbc`` and the
    ``geometry`` tuple of the compiled kernels, set up once per frame (lighter than a
    :class:`~chiralgran.cell.Cell`, which is made only where wrapping needs it)."""

    __slots__ = ("matrix", "pbc", "geometry")

    def __init__(self, atoms):
        H = np.array(np.asarray(atoms.cell)[:2, :2].T, dtype=float, order="C")
        det = H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]
        if not (np.isfinite(det) and det > 0):
            raise ValueError(f"cell matrix must have positive determinant (right-handed, "
                             f"non-degenerate), got det = {det:.4g} for H = {H.tolist()}")
        self.matrix = H
        self.pbc = (bool(atoms.pbc[0]), bool(atoms.pbc[1]))
        rect = _rectangular(H)
        self.geometry = (H, H if rect else np.linalg.inv(H), rect) + self.pbc

    def cell(self):
        from ..cell import Cell
        return Cell(self.matrix, self.pbc)


def _frame(atoms):
    """(positions (N, 2), _Box) of ``atoms``."""
    return np.asarray(atoms.positions[:, :2], float), _Box(atoms)


def _rectangular(H):
    """True for a cell whose off-diagonal entries are below 1e-12 of its lengths (e.g. a
    Lees-Edwards cell at a whole drive period, tilt ~1e-16 from round-off)."""
    return abs(H[0, 1]) < 1e-12 * abs(H[1, 1]) and abs(H[1, 0]) < 1e-12 * abs(H[0, 0])


def _min_image(d, cell):
    """Minimum-image separations (M, 2) in ``cell`` (periodic directions only)."""
    H = cell.matrix
    d = np.array(d, float)
    if _rectangular(H):                                      # per column
        for k in (0, 1):
            if cell.pbc[k]:
                d[:, k] -= H[k, k] * np.rint(d[:, k] / H[k, k])
        return d
    f = d @ np.linalg.inv(H).T
    for k in (0, 1):
        if cell.pbc[k]:
            f[:, k] -= np.rint(f[:, k])
    return f @ H.T


def _geometry(cell):
    """(H, H^-1, rectangular, pbc_x, pbc_y) of a _Box for the compiled kernels."""
    return cell.geometry


def _index(i):
    return np.ascontiguousarray(i, dtype=np.int64)


def _separations(pos, i, j, cell):
    """Minimum-image r_j - r_i (M, 2) of the pairs (i, j)."""
    if _COMPILED:
        return _d2min.separations(np.ascontiguousarray(pos, dtype=float), _index(i),
                                  _index(j), *_geometry(cell))
    return _min_image(pos[j] - pos[i], cell)


def _max_move2(pos, ref, cell):
    """Largest squared minimum-image displacement of ``pos`` from ``ref``."""
    if _COMPILED:
        return _d2min.max_move2(np.ascontiguousarray(pos, dtype=float),
                                np.ascontiguousarray(ref, dtype=float), *_geometry(cell))
    moved = _min_image(pos - ref, cell)
    return (moved[:, 0] ** 2 + moved[:, 1] ** 2).max()


def _candidate_pairs(pos, cell, reach):
    """Undirected pairs (i, j), i != j, closer than ``reach`` (minimum image): a cell list
    in the compiled kernel, or scipy's cKDTree on the reference path (the same pairs in
    another order)."""
    if _COMPILED:
        return _d2min.cell_pairs(np.ascontiguousarray(pos, dtype=float), *_geometry(cell),
                                 float(reach))
    from scipy.spatial import cKDTree
    n = len(pos)
    H = cell.matrix
    if all(cell.pbc) and _rectangular(H):
        # rectangular periodic cell: scipy's periodic tree, no image copies
        box = np.array([H[0, 0], H[1, 1]])
        w = np.mod(pos, box)
        w[w >= box] = 0.0
        pr = cKDTree(w, boxsize=box).query_pairs(reach, output_type="ndarray")
        return _index(pr[:, 0]), _index(pr[:, 1])
    cell = cell.cell()
    base = cell.wrap(pos)
    shifts = [(sx, sy) for sx in ((-1, 0, 1) if cell.pbc[0] else (0,))
              for sy in ((-1, 0, 1) if cell.pbc[1] else (0,))]
    ext = np.concatenate([base + cell.cartesian(np.array(s, float)) for s in shifts])
    owner = np.tile(np.arange(n), len(shifts))
    sd = cKDTree(base).sparse_distance_matrix(cKDTree(ext), reach, output_type="ndarray")
    i, j = sd["i"].astype(int), owner[sd["j"].astype(int)]
    keep = i < j
    return _index(i[keep]), _index(j[keep])


def _neighbours(pos, cell, rcut, candidates=None):
    """Undirected pairs (i, j) closer than rcut and their separations r_j - r_i (M, 2)."""
    i, j = _candidate_pairs(pos, cell, rcut) if candidates is None else candidates
    if _COMPILED:
        return _d2min.neighbours(np.ascontiguousarray(pos, dtype=float), _index(i),
                                 _index(j), *_geometry(cell), float(rcut))
    d = _min_image(pos[j] - pos[i], cell)
    keep = d[:, 0] ** 2 + d[:, 1] ** 2 < rcut * rcut
    return i[keep], j[keep], d[keep]


def _check_pair(reference, current):
    if len(reference) != len(current):
        raise ValueError(f"reference and current must hold the same discs: {len(reference)} "
                         f"!= {len(current)} atoms")


def _d2min_from(n, i, j, d0, d1, normalize, gradient=True):
    """D2min (N,) and J (N, 2, 2) from undirected pairs (i, j) with separations d0 -> d1
    (J is None for ``gradient=False`` on the compiled path).

    Both discs of a pair see the same products d1 d0^T and d0 d0^T (both vectors change
    sign), so every sum is a bincount over i plus one over j."""
    if _COMPILED:
        return _d2min.d2min_from(n, _index(i), _index(j), np.ascontiguousarray(d0, float),
                                 np.ascontiguousarray(d1, float), bool(normalize),
                                 bool(gradient))

    def acc(w):
        return np.bincount(i, weights=w, minlength=n) + np.bincount(j, weights=w, minlength=n)

    x0, x1, y0, y1 = d0[:, 0], d0[:, 1], d1[:, 0], d1[:, 1]
    X00, X01, X10, X11 = acc(y0 * x0), acc(y0 * x1), acc(y1 * x0), acc(y1 * x1)
    yxx, yxy, yyy = acc(x0 * x0), acc(x0 * x1), acc(x1 * x1)
    nb = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    det = yxx * yyy - yxy ** 2
    ok = (nb >= 2) & (det > 1e-12 * (yxx + yyy) ** 2)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # NaN where not ok
        a, b, c = yyy / det, -yxy / det, yxx / det                  # Y^-1 = [[a, b], [b, c]]
        J00, J01 = X00 * a + X01 * b, X00 * b + X01 * c
        J10, J11 = X10 * a + X11 * b, X10 * b + X11 * c
        D = np.zeros(n)
        for k in (i, j):            # residual d1 - J_k d0 (the sign is the same for both)
            rx = y0 - J00[k] * x0 - J01[k] * x1
            ry = y1 - J10[k] * x0 - J11[k] * x1
            D += np.bincount(k, weights=rx * rx + ry * ry, minlength=n)
    J = np.stack([np.stack([J00, J01], -1), np.stack([J10, J11], -1)], -2)
    J[~ok] = np.nan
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
        Neighbour cutoff on the reference centre distance (length), e.g. 1.3 x the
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
    rcut = _check_rcut(rcut)
    p0, c0 = _frame(reference)
    p1, c1 = _frame(current)
    i, j, d0 = _neighbours(p0, c0, rcut)
    d1 = _separations(p1, i, j, c1)
    D, J = _d2min_from(len(p0), i, j, d0, d1, normalize, return_gradient)
    return (D, J) if return_gradient else D


def _check_rcut(rcut):
    if not (np.isfinite(rcut) and rcut > 0):
        raise ValueError(f"rcut must be a finite length > 0, got {rcut!r}")
    return float(rcut)


class D2minSeries:
    """Time series of D2min between stroboscopic snapshots (paper Fig. 4d).

    Snapshots are analysed as they are appended: D2min of snapshot k against snapshot
    k - ``lag`` (its reference) is computed at once, and only the last ``lag`` snapshots
    are kept.  Neighbour pairs come from a list with a skin, rebuilt only when a disc has
    moved by more than ``skin / 2`` since the last build.

    Parameters
    ----------
    rcut : float
        Neighbour cutoff (length), as in :func:`d2min`.
    lag : int
        D2min is computed between snapshots ``lag`` apart (with one snapshot per drive
        period, the lag in periods).
    normalize : bool
        As in :func:`d2min`.
    skin : float
        Extra reach of the neighbour list (length).
    keep_particles : bool
        Keep D2min of every disc for every pair (``particle_d2min``); otherwise only the
        last one and the per-pair summaries.

    Examples
    --------
    >>> series = D2minSeries(rcut=3.6, lag=10)
    >>> dyn.attach(lambda: series.append(atoms, dyn.time), interval=100)  # doctest: +SKIP
    >>> dyn.run(100_000)                                                  # doctest: +SKIP
    >>> series.compute().mean                                             # doctest: +SKIP
    """

    def __init__(self, rcut: float, lag: int = 1, normalize: bool = False, skin: float = 1.0,
                 keep_particles: bool = True):
        self.rcut = _check_rcut(rcut)
        if int(lag) != lag or lag < 1:
            raise ValueError(f"lag must be an integer >= 1 (snapshots), got {lag!r}")
        if not (np.isfinite(skin) and skin >= 0):
            raise ValueError(f"skin must be a length >= 0, got {skin!r}")
        self.lag, self.normalize, self.skin = int(lag), bool(normalize), float(skin)
        self.keep_particles = bool(keep_particles)
        self._ref = []            # (positions, cell, pairs) of the last lag snapshots:
        #                           the list's candidates (compiled), or (i, j, d0)
        self._list = None         # (candidate pairs, positions at build)
        self._n = None
        self._times, self._pair_times = [], []
        self._D, self._mean, self._last = [], [], None
        self.rebuilds = 0
        self._done = False

    def _candidates(self, pos, cell):
        """The candidate pairs of the skin list, rebuilt when a disc has moved by more
        than skin / 2 since the last build."""
        if self._list is not None:
            _, p_build = self._list
            if _max_move2(pos, p_build, cell) > (0.5 * self.skin) ** 2:
                self._list = None
        if self._list is None:
            self._list = (_candidate_pairs(pos, cell, self.rcut + self.skin), pos.copy())
            self.rebuilds += 1
        return self._list[0]

    def append(self, atoms, time: float | None = None):
        """Add a snapshot of ``atoms`` at ``time`` (default: its index); returns self."""
        pos, cell = _frame(atoms)
        if self._n is None:
            self._n = len(pos)
        elif len(pos) != self._n:
            raise ValueError("every snapshot must hold the same discs")
        pos = np.array(pos, dtype=float, order="C")      # a copy, kept as the reference
        t = float(len(self._times) if time is None else time)
        if len(self._ref) == self.lag:
            p0, c0, pairs = self._ref.pop(0)
            if _COMPILED:
                # the reference frame's candidates: the cut, both separations, the fits
                # and the mean in one kernel call
                D, mean = _d2min.series_d2min(self._n, p0, pos, *pairs, *_geometry(c0),
                                              *_geometry(cell), self.rcut, self.normalize)
            else:
                i, j, d0 = pairs
                d1 = _separations(pos, i, j, cell)
                D = _d2min_from(self._n, i, j, d0, d1, self.normalize, False)[0]
                mean = np.nanmean(D)
            self._mean.append(float(mean))
            self._last = D
            self._pair_times.append(self._times[len(self._pair_times)])
            self._D.append(D if self.keep_particles else None)
        pairs = self._candidates(pos, cell)
        if not _COMPILED:
            pairs = _neighbours(pos, cell, self.rcut, pairs)
        self._ref.append((pos, cell, pairs))
        self._times.append(t)
        return self

    def compute(self):
        """Finish (checks that at least one pair was analysed); returns self."""
        if not self._mean:
            raise ValueError(f"need more than lag = {self.lag} snapshots, have "
                             f"{len(self._times)}")
        self._done = True
        return self

    def _need(self):
        if not self._done:
            raise RuntimeError("call compute() first (after appending > lag snapshots)")

    @property
    def times(self):
        """Times of the first snapshot of each pair, shape (M,)."""
        self._need()
        return np.asarray(self._pair_times)

    @property
    def particle_d2min(self):
        """D2min of every disc for every pair of snapshots, shape (M, N)
        (``keep_particles=True``)."""
        self._need()
        if not self.keep_particles:
            raise RuntimeError("particle_d2min needs keep_particles=True")
        return np.array(self._D)

    @property
    def last(self):
        """D2min of every disc for the last pair, shape (N,)."""
        self._need()
        return self._last.copy()

    @property
    def mean(self):
        """Mean D2min over the discs for every pair of snapshots, shape (M,)."""
        self._need()
        return np.asarray(self._mean)

    def fraction_above(self, threshold: float):
        """Fraction of discs with D2min above ``threshold`` for every pair, shape (M,)
        (``keep_particles=True``)."""
        return np.mean(self.particle_d2min > threshold, axis=1)
