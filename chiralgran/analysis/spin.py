"""Per-particle emergent spin from angle series: maps and distributions (SM "Polycrystal",
"Amorphous": maps of Omega and its distribution).

The emergent spin of disc i over a window is Omega_i = slope of theta_i(t) (least squares
over the samples, or the end-point difference (theta(t2) - theta(t1)) / (t2 - t1) of the
SM), counterclockwise positive: eps > 0 gives Omega < 0.  Sample the angles once per drive
period (at the same phase) so that the oscillation of the drive does not enter the slope.
"""
from __future__ import annotations

import numpy as np

__all__ = ["SpinMap", "particle_spin"]

METHODS = ("fit", "endpoints")


def particle_spin(angles, times, method="fit"):
    """Time-averaged spin of every disc.

    Parameters
    ----------
    angles : array_like, shape (T, N)
        Accumulated angles theta_i(t_k) (rad), e.g. ``atoms.arrays['angles']`` of T frames.
    times : array_like, shape (T,)
        Sample times (time units), increasing.
    method : {"fit", "endpoints"}
        Least-squares slope over all samples, or (theta_T - theta_1) / (t_T - t_1).

    Returns
    -------
    ndarray, shape (N,)
        Omega_i (rad / time).
    """
    th = np.asarray(angles, float)
    t = np.asarray(times, float)
    if th.ndim != 2 or t.ndim != 1 or th.shape[0] != t.shape[0]:
        raise ValueError(f"angles must have shape (T, N) and times (T,), got {th.shape} and "
                         f"{t.shape}")
    if th.shape[0] < 2 or not np.all(np.diff(t) > 0):
        raise ValueError("need at least two samples at increasing times")
    if method == "endpoints":
        return (th[-1] - th[0]) / (t[-1] - t[0])
    if method != "fit":
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    tc = t - t.mean()
    return tc @ (th - th.mean(0)) / (tc @ tc)


class SpinMap:
    """Emergent spin per disc, its distribution, and its relation to a per-disc field
    (e.g. |psi6|: crystalline patches vs grain boundaries).

    Parameters
    ----------
    method : {"fit", "endpoints"}
        As in :func:`particle_spin`.

    Examples
    --------
    >>> sm = SpinMap().compute(angles, times, positions)     # doctest: +SKIP
    >>> sm.mean, sm.std, sm.histogram(40)
    """

    def __init__(self, method="fit"):
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.method = method
        self._omega = None

    def compute(self, angles, times, positions=None):
        """Spins from ``angles`` (T, N) at ``times`` (T,); ``positions`` (N, 2) optional
        (kept for :meth:`grid`).  Returns self."""
        self._omega = particle_spin(angles, times, self.method)
        self._pos = None if positions is None else np.asarray(positions, float)[:, :2]
        return self

    def _need(self):
        if self._omega is None:
            raise AttributeError("call compute(angles, times) first")
        return self._omega

    @property
    def particle_spin(self):
        """Omega_i (N,), rad / time."""
        return self._need().copy()

    @property
    def mean(self):
        """Mean Omega over discs."""
        return float(self._need().mean())

    @property
    def std(self):
        """Disc-to-disc standard deviation of Omega."""
        return float(self._need().std())

    @property
    def fraction_clockwise(self):
        """Fraction of discs with Omega < 0."""
        return float(np.mean(self._need() < 0))

    def histogram(self, bins=40, range=None):
        """(counts, edges) of the spin distribution."""
        return np.histogram(self._need(), bins=bins, range=range)

    def split_by(self, field, threshold):
        """Mean and spread of Omega where ``field`` (N,) >= threshold and where it is below.

        Returns
        -------
        dict
            ``above`` / ``below``: dicts with ``n``, ``mean``, ``std`` of Omega.
        """
        w = self._need()
        f = np.asarray(field, float)
        out = {}
        for name, m in (("above", f >= threshold), ("below", f < threshold)):
            sel = w[m]
            out[name] = {"n": int(m.sum()), "mean": float(sel.mean()) if len(sel) else np.nan,
                         "std": float(sel.std()) if len(sel) else np.nan}
        return out

    def grid(self, cell, bins=16):
        """Coarse-grained map: mean Omega in ``bins x bins`` cells of the fractional
        coordinates of ``cell`` (a :class:`chiralgran.Cell` or ase.Atoms).

        Returns
        -------
        ndarray, shape (bins, bins)
            [row = fractional y, column = fractional x]; NaN where a bin is empty.
        """
        from ..cell import Cell
        w = self._need()
        if self._pos is None:
            raise ValueError("grid needs the positions: compute(angles, times, positions)")
        c = cell if isinstance(cell, Cell) else Cell.from_atoms(cell)
        f = c.fractional(self._pos)
        f -= np.floor(f)
        k = np.minimum((f * bins).astype(int), bins - 1)
        flat = k[:, 1] * bins + k[:, 0]
        s = np.bincount(flat, w, minlength=bins * bins)
        n = np.bincount(flat, minlength=bins * bins)
        with np.errstate(invalid="ignore", divide="ignore"):
            return (s / n).reshape(bins, bins)
