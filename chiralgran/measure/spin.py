"""Emergent spin of a driven packing (the measurement of Fig. 3a-b)."""
from __future__ import annotations

import numpy as np

from ..calculator import ChiralGranular
from ..drives import OscillatoryShear
from ..dynamics import DrivenDynamics
from .fit import block_average

__all__ = ["EmergentSpin", "emergent_spin", "steps_per_period", "layers", "progress"]


def steps_per_period(period: float, dt: float) -> int:
    """Time steps per drive period; ValueError unless the period is a whole number of
    steps (averages are taken over whole periods)."""
    n = period / dt
    if abs(n - round(n)) > 1e-9 * n or round(n) < 1:
        raise ValueError(f"the drive period {period:g} must be a whole number of time steps "
                         f"dt = {dt:g} (averages are taken over whole periods)")
    return int(round(n))


def progress(total, enabled, desc):
    """A tqdm bar over drive periods, or None."""
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, desc=desc, unit="T", leave=False)


def check_dyn_atoms(atoms):
    if not isinstance(atoms.calc, ChiralGranular):
        raise TypeError("atoms.calc must be a chiralgran.ChiralGranular calculator")


def layers(y, tol=None):
    """Group coordinates ``y`` into layers (rows): sorted unique values within ``tol``."""
    order = np.argsort(y)
    ys = y[order]
    if tol is None:
        gaps = np.diff(ys)
        big = gaps[gaps > 1e-6]
        tol = 0.5 * big.min() if big.size else 1.0
    lab = np.zeros(len(y), int)
    lab[order] = np.concatenate([[0], np.cumsum(np.diff(ys) > tol)])
    return lab


class EmergentSpin:
    """Emergent spin Omega_i = (theta_i(t2) - theta_i(t1)) / (t2 - t1) under oscillatory
    shear (counterclockwise positive).

    Parameters
    ----------
    amplitude, period : float
        Drive gamma_d and T_d.
    dt : float
        Time step.
    equilibrate, average : int
        Periods driven before the measurement and periods measured.
    nblocks : int
        Blocks (of whole periods) for the standard error of the mean spin.
    progress : bool
        tqdm progress bar.
    """

    def __init__(self, amplitude: float = 1e-3, period: float = 1.0, dt: float = 0.01,
                 equilibrate: int = 100, average: int = 100, nblocks: int = 5,
                 progress: bool = False):
        self.amplitude, self.period, self.dt = float(amplitude), float(period), float(dt)
        self.equilibrate, self.average = int(equilibrate), int(average)
        self.nblocks = int(nblocks)
        self.progress = progress
        self._omega = None

    def compute(self, atoms, dyn=None):
        """Drive ``atoms`` (or continue ``dyn``, whose observers fire as usual) and
        measure; returns self."""
        if dyn is None:
            check_dyn_atoms(atoms)
            dyn = DrivenDynamics(atoms, self.dt,
                                 drive=OscillatoryShear(self.amplitude, self.period))
        a = dyn.atoms
        nsp = steps_per_period(self.period, self.dt)
        bar = progress(self.equilibrate + self.average, self.progress, "spin")
        for _ in range(self.equilibrate):
            dyn.run(nsp)
            bar is not None and bar.update(1)
        th0 = a.arrays["angles"].copy()
        t0 = dyn.time
        per = []
        prev = th0
        for _ in range(self.average):
            dyn.run(nsp)
            th = a.arrays["angles"].copy()
            per.append((th - prev).mean() / (nsp * self.dt))
            prev = th
            bar is not None and bar.update(1)
        if bar is not None:
            bar.close()
        self._omega = (a.arrays["angles"] - th0) / (dyn.time - t0)
        self._per_period = np.array(per)
        self._y = np.array(a.positions[:, 1])
        return self

    def _need(self):
        if self._omega is None:
            raise RuntimeError("call compute(atoms) first")

    @property
    def particle_spin(self):
        """Omega_i per particle (N,)."""
        self._need()
        return self._omega.copy()

    @property
    def mean(self):
        """Mean spin Omega (angle advanced / time, averaged over particles)."""
        self._need()
        return float(self._omega.mean())

    @property
    def mean_err(self):
        """Block-averaging standard error of the mean spin over periods."""
        self._need()
        return float(block_average(self._per_period, self.nblocks)[1])

    @property
    def std(self):
        """Particle-to-particle standard deviation of Omega_i."""
        self._need()
        return float(self._omega.std())

    def histogram(self, bins=20):
        """(counts, edges) of the per-particle spin distribution."""
        self._need()
        w = self._omega
        lo, hi = w.min(), w.max()
        if hi - lo < 1e-12 * max(1.0, abs(lo)):
            lo, hi = lo - 1e-12 - 1e-6 * abs(lo), hi + 1e-12 + 1e-6 * abs(hi)
        return np.histogram(w, bins=bins, range=(lo, hi))

    def layer_profile(self):
        """(y_layer, mean Omega per layer, count per layer) over rows of equal y."""
        self._need()
        lab = layers(self._y)
        n = lab.max() + 1
        cnt = np.bincount(lab, minlength=n)
        y = np.bincount(lab, self._y, minlength=n) / cnt
        om = np.bincount(lab, self._omega, minlength=n) / cnt
        return y, om, cnt


def emergent_spin(atoms, **kwargs):
    """``EmergentSpin(**kwargs).compute(atoms)``."""
    return EmergentSpin(**kwargs).compute(atoms)
