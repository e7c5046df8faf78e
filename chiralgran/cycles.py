"""Quasistatic strain cycles on top of the drive: the work an odd solid gives per cycle
(paper Fig. 2d, SM "Elastic engine cycles").

A closed loop in the (e2, e3) plane is walked in step strains; after every step the packing
relaxes for whole drive periods, then the IK stress is averaged over whole periods.  The
work is W = (1/2) oint sigma_a de_a (:func:`chiralgran.theory.cycle_work`, trapezoid rule
on the time-ordered vertices, the return to the start measured again).  For an odd solid
W = -Ko x (signed area): a loop that is counterclockwise in (e2, e3) gives work (W < 0)
when Ko > 0 (docs/model.md, "Work per cycle").

The steps put the packing exactly at exp(e2 tau_2 + e3 tau_3) at every vertex (each step
is exp(U_new) exp(U_old)^-1), so the loop closes without the O(h^2) rotation that
composing exp(e2 tau_2) and exp(e3 tau_3) steps would leave.
"""
from __future__ import annotations

import time

import numpy as np
from scipy.linalg import expm

from .calculator import ChiralGranular
from .drives import OscillatoryShear
from .dynamics import DrivenDynamics
from .observe import StressAverage
from .strain import STRAIN_BASIS
from .theory import cycle_work, signed_area

__all__ = ["StrainCycle", "square_loop"]


def square_loop(side, sense="ccw"):
    """Vertices (4, 2) in (e2, e3) of a square of ``side`` with a corner at the origin:
    (0, 0), (side, 0), (side, side), (0, side) for ``sense="ccw"``, reversed for "cw"."""
    if not (np.isfinite(side) and side > 0):
        raise ValueError(f"side must be finite and > 0, got {side!r}")
    v = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
    if sense == "ccw":
        return v
    if sense == "cw":
        return np.vstack([v[:1], v[:0:-1]])
    raise ValueError(f"sense must be 'ccw' or 'cw', got {sense!r}")


def _block(x, nblocks):
    x = np.asarray(x, float)
    nb = max(1, min(int(nblocks), len(x)))
    m = len(x) // nb
    b = x[: nb * m].reshape(nb, m, *x.shape[1:]).mean(1)
    err = b.std(0, ddof=1) / np.sqrt(nb) if nb > 1 else np.zeros(x.shape[1:])
    return x.mean(0), err


class StrainCycle:
    """Work per quasistatic strain cycle in the (e2, e3) plane of a driven packing.

    Parameters
    ----------
    vertices : array_like, shape (V, 2)
        Loop corners (e2, e3) in order, the first one is the start (normally (0, 0));
        e.g. :func:`square_loop`.
    substeps : int
        Steps per edge (the stress is measured after each).
    amplitude, period, dt : float
        SLLOD drive gamma_d, T_d and the time step (``period / dt`` whole).
    equilibrate, relax, average : int
        Drive periods before the loop, after every step (not averaged) and averaged at
        every level.
    nblocks : int
        Blocks of whole periods for the standard errors.
    phase : float
        Phase of the drive (rad): gamma(t) = gamma_d sin(2 pi t / T_d + phase); pi is the
        mirror image (y -> -y) of 0 for the whole history.
    offset : float
        Fraction of a period run after the equilibration, so that the steps fall at drive
        phase 2 pi offset (0: at phase 0, where gamma(t) = 0 and rising; 0.5: the mirror
        image y -> -y of phase 0, since the mirror maps gamma(t) to gamma(t + T/2)).

    Examples
    --------
    >>> cyc = StrainCycle(square_loop(1e-4)).compute(cg.build.lattice_scene(16, 16))
    >>> cyc.work, cyc.signed_area, cyc.Ko          # doctest: +SKIP
    """

    def __init__(self, vertices, substeps=2, amplitude=1e-3, period=1.0, dt=0.01,
                 equilibrate=200, relax=100, average=20, nblocks=5, phase=0.0,
                 offset=0.0):
        v = np.asarray(vertices, float)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"vertices must be a finite (V >= 3, 2) array of (e2, e3), got "
                             f"shape {v.shape}")
        self.vertices = v
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps!r}")
        self.amplitude, self.period, self.dt = float(amplitude), float(period), float(dt)
        nsp = self.period / self.dt
        if abs(nsp - round(nsp)) > 1e-9 * nsp or round(nsp) < 1:
            raise ValueError(f"period / dt must be a whole number of steps, got {nsp!r}")
        self.nsp = round(nsp)
        self.equilibrate, self.relax, self.average = int(equilibrate), int(relax), int(average)
        if self.average < 2:
            raise ValueError("average must be >= 2 periods (errors need blocks)")
        self.nblocks = int(nblocks)
        self.offset = float(offset)
        self.phase = float(phase)
        k = self.offset * self.nsp
        if not 0 <= self.offset < 1 or abs(k - round(k)) > 1e-9:
            raise ValueError(f"offset must be in [0, 1) and a whole number of steps, got "
                             f"{offset!r}")
        self._offset_steps = round(k)
        self._s = None

    @property
    def path(self):
        """Strain levels (K + 1, 2) in (e2, e3): the loop subdivided, back at the start."""
        v = np.vstack([self.vertices, self.vertices[:1]])
        pts = [v[0]]
        for a, b in zip(v[:-1], v[1:]):
            for j in range(1, self.substeps + 1):
                pts.append(a + (b - a) * j / self.substeps)
        return np.array(pts)

    def _levels(self, dyn, avg):
        out, err = [], []
        for _ in range(self.relax):
            dyn.run(self.nsp)
        per = []
        for _ in range(self.average):
            avg.start()
            dyn.run(self.nsp)
            per.append(avg.compute().components)
        m, e = _block(per, self.nblocks)
        out.append(m)
        err.append(e)
        return out[0], err[0]

    def compute(self, atoms):
        """Drive ``atoms`` in place, walk the loop, measure; returns self."""
        if not isinstance(atoms.calc, ChiralGranular):
            raise TypeError("atoms.calc must be a chiralgran.ChiralGranular calculator")
        t0 = time.perf_counter()
        dyn = DrivenDynamics(atoms, self.dt, drive=OscillatoryShear(self.amplitude, self.period,
                                                                   self.phase))
        avg = StressAverage(dyn)
        dyn.run(self.equilibrate * self.nsp + self._offset_steps)
        path = self.path
        s, se = [], []
        Fcur = np.eye(2)
        for k, (e2, e3) in enumerate(path):
            if k:
                Fnew = expm(e2 * STRAIN_BASIS[2] + e3 * STRAIN_BASIS[3])
                dyn.apply_strain(F=Fnew @ np.linalg.inv(Fcur))
                Fcur = Fnew
            m, e = self._levels(dyn, avg)
            s.append(m)
            se.append(e)
        self._s, self._se = np.array(s), np.array(se)
        e = np.zeros((len(path), 4))
        e[:, 2:] = path
        self._e = e
        self._W = cycle_work(e, self._s)
        # W is linear in the vertex stresses: W = sum_k c_k . s_k
        de = np.diff(e, axis=0)
        c = np.zeros_like(e)
        c[:-1] += 0.25 * de
        c[1:] += 0.25 * de
        self._W_err = float(np.sqrt(np.sum((c * self._se) ** 2)))
        self.wall_time = time.perf_counter() - t0
        return self

    def _need(self):
        if self._s is None:
            raise RuntimeError("call compute(atoms) first")

    @property
    def strains(self):
        """Strain levels (K + 1, 4) (e0..e3) in time order."""
        self._need()
        return self._e

    @property
    def stresses(self):
        """Time-averaged stresses (K + 1, 4) (s0..s3) at the levels (force / length)."""
        self._need()
        return self._s

    @property
    def stress_err(self):
        """Block standard errors (K + 1, 4) of :attr:`stresses`."""
        self._need()
        return self._se

    @property
    def work(self):
        """W = (1/2) oint sigma_a de_a over the loop (force / length); < 0: the packing
        gave work."""
        self._need()
        return self._W

    @property
    def work_err(self):
        """Standard error of :attr:`work` from the per-level block errors."""
        self._need()
        return self._W_err

    @property
    def signed_area(self):
        """Signed area of the loop in (e2, e3) (> 0 counterclockwise)."""
        return signed_area(self.vertices[:, 0], self.vertices[:, 1])

    @property
    def Ko(self):
        """Odd modulus from the work, -W / signed area (force / length)."""
        self._need()
        return -self._W / self.signed_area

    @property
    def closure(self):
        """Stress (4,) back at the start minus at the start: drift over the loop."""
        self._need()
        return self._s[-1] - self._s[0]

    def to_dict(self):
        """Results as plain numbers (JSON)."""
        self._need()
        return {"vertices": self.vertices, "substeps": self.substeps, "work": self.work,
                    "work_err": self.work_err, "signed_area": self.signed_area, "Ko": self.Ko,
                    "closure": self.closure, "strains": self.strains, "stresses": self.stresses,
                    "stress_err": self.stress_err, "wall_time": self.wall_time,
                    "protocol": {"amplitude": self.amplitude, "period": self.period, "dt": self.dt,
                                  "equilibrate": self.equilibrate, "relax": self.relax,
                                  "average": self.average, "nblocks": self.nblocks,
                                  "offset": self.offset, "phase": self.phase}}
