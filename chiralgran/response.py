"""Point-force response of a driven packing (paper Fig. 1d and 2c).

A constant force F on one disc of a periodic packing under the drive.  A periodic cell
cannot take a net force without accelerating (there is no substrate drag by default), so
every disc also gets -F/N: the loaded disc gets F (1 - 1/N).  This is the continuum problem
of :func:`chiralgran.theory.periodic_green` (a point force and the uniform body force that
cancels it, the k = 0 mode of the force removed).  The displacement is the time average of
the loaded run over whole drive periods minus that of an unloaded twin run from the same
initial state (the affine oscillation of the drive and the baseline fluctuations cancel),
minus its mean over the discs (the rigid translation, the k = 0 mode of u; with zero net
force it is zero to round-off anyway).  docs/model.md, "Point-force response".
"""
from __future__ import annotations

import time

import numpy as np

from .calculator import ChiralGranular
from .drives import OscillatoryShear
from .dynamics import DrivenDynamics, PointLoad
from .theory import mean_rotation_angle, rotation_angle

__all__ = ["PointForceResponse", "balanced_load"]


def balanced_load(n, index, force):
    """:class:`PointLoad` on all ``n`` discs: ``force`` on disc ``index`` and -force/n on
    every disc (zero net force)."""
    F = np.asarray(force, float).reshape(-1)
    if F.shape != (2,) or not np.all(np.isfinite(F)):
        raise ValueError(f"force must be a finite 2-vector (fx, fy), got {force!r}")
    if not 0 <= int(index) < n:
        raise ValueError(f"index must be in [0, {n}), got {index!r}")
    f = np.tile(-F / n, (n, 1))
    f[int(index)] += F
    return PointLoad(np.arange(n), force=f)


def _copy_scene(atoms):
    a = atoms.copy()
    a.calc = ChiralGranular(**dict(atoms.calc.parameters))
    return a


class PointForceResponse:
    """Time-averaged displacement field of a driven periodic packing under a point force.

    Parameters
    ----------
    force : array_like, shape (2,)
        F on the loaded disc (force units).
    index : int
        The loaded disc.
    amplitude, period : float
        SLLOD oscillatory shear gamma_d and T_d (time).
    dt : float
        Time step; ``period / dt`` must be a whole number.
    equilibrate : int
        Drive periods before the average (the load is on from t = 0 in the loaded run).
    average : int
        Drive periods averaged.
    samples : int
        Samples of the positions per period (equally spaced; must divide the steps per
        period); the mean of equally spaced samples of the drive's sinusoid is exact.

    Examples
    --------
    >>> atoms = cg.build.lattice_scene(16, 16)
    >>> r = PointForceResponse(force=(1e-3, 0)).compute(atoms)    # doctest: +SKIP
    >>> r.displacement, r.mean_angle()                              # doctest: +SKIP
    """

    def __init__(self, force=(1e-3, 0.0), index=0, amplitude=1e-3, period=1.0, dt=0.01,
                 equilibrate=200, average=100, samples=20):
        self.force = np.asarray(force, float).reshape(-1)
        if self.force.shape != (2,) or not np.all(np.isfinite(self.force)) or not np.any(
                self.force):
            raise ValueError(f"force must be a finite non-zero 2-vector, got {force!r}")
        self.index = int(index)
        self.amplitude, self.period, self.dt = float(amplitude), float(period), float(dt)
        nsp = self.period / self.dt
        if abs(nsp - round(nsp)) > 1e-9 * nsp or round(nsp) < 1:
            raise ValueError(f"period / dt must be a whole number of steps, got {nsp!r}")
        self.nsp = round(nsp)
        self.equilibrate, self.average = int(equilibrate), int(average)
        if self.average < 1 or self.equilibrate < 0:
            raise ValueError("average must be >= 1 and equilibrate >= 0 periods")
        self.samples = int(samples)
        if self.samples < 1 or self.nsp % self.samples:
            raise ValueError(f"samples must divide the {self.nsp} steps per period, "
                             f"got {samples!r}")
        self._u = None

    def _mean_displacement(self, atoms, loads):
        dyn = DrivenDynamics(atoms, self.dt, drive=OscillatoryShear(self.amplitude, self.period),
                             loads=loads)
        ref = atoms.positions[:, :2].copy()
        dyn.run(self.equilibrate * self.nsp)
        acc = np.zeros_like(ref)
        count = [0]

        def sample():
            H = np.asarray(atoms.cell)[:2, :2]
            fr = (atoms.positions[:, :2] - ref) @ np.linalg.inv(H)
            fr -= np.round(fr)                       # minimum image in the current cell
            acc[:] += fr @ H
            count[0] += 1

        dyn.attach(sample, interval=self.nsp // self.samples)
        dyn.run(self.average * self.nsp)
        return ref, acc / count[0]

    def compute(self, atoms):
        """Run the unloaded and the loaded twin from ``atoms`` (left unchanged); returns
        self."""
        if not isinstance(atoms.calc, ChiralGranular):
            raise TypeError("atoms.calc must be a chiralgran.ChiralGranular calculator")
        t0 = time.perf_counter()
        n = len(atoms)
        load = balanced_load(n, self.index, self.force)
        ref, d0 = self._mean_displacement(_copy_scene(atoms), [])
        _, d1 = self._mean_displacement(_copy_scene(atoms), [load])
        u = d1 - d0
        self._drift = u.mean(0)
        self._u = u - self._drift
        self._baseline = d0
        self._ref = ref
        H = np.asarray(atoms.cell)[:2, :2]
        rel = ref - ref[self.index]
        fr = rel @ np.linalg.inv(H)
        fr -= np.round(fr)
        self._rel = fr @ H
        self.cell = H
        self.wall_time = time.perf_counter() - t0
        return self

    def _need(self):
        if self._u is None:
            raise RuntimeError("call compute(atoms) first")

    @property
    def displacement(self):
        """Displacement u (N, 2) of every disc (length), mean over discs removed."""
        self._need()
        return self._u

    @property
    def drift(self):
        """Mean displacement (2,) removed from :attr:`displacement` (rigid translation)."""
        self._need()
        return self._drift

    @property
    def positions(self):
        """Reference positions (N, 2) relative to the loaded disc, minimum image, in
        (-L/2, L/2] (the initial lattice)."""
        self._need()
        return self._rel

    @property
    def baseline(self):
        """Time-averaged displacement (N, 2) of the unloaded run from the initial positions
        (the drive's mean offset; ~0 for a perfect lattice)."""
        self._need()
        return self._baseline

    def angles(self, form="arctan"):
        """u_phi (N,) of every disc relative to the force (rad, counterclockwise > 0), see
        :func:`chiralgran.theory.rotation_angle`."""
        self._need()
        return rotation_angle(self._u[:, 0], self._u[:, 1], self.force, form)

    def mean_angle(self, form="arctan"):
        """<u_phi> over all discs."""
        self._need()
        return mean_rotation_angle(self._u[:, 0], self._u[:, 1], self.force, form)
