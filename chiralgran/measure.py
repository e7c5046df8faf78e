"""Measurements on driven packings (the *measure* layer): elastic tensor and emergent spin.

Freud style: configure an object with the protocol, call ``compute(atoms)`` (returns
``self``), read the results as properties.  ``elastic_tensor(atoms, ...)`` and
``emergent_spin(atoms, ...)`` are function wrappers.

Protocol of :class:`ElasticTensor` (SM "Measurement protocol and results"):

1. drive the packing by oscillatory shear (SLLOD, ``OscillatoryShear``) for
   ``equilibrate`` periods and store the full engine state S0;
2. **baseline**: from S0, run the unstrained system for the whole measurement time and
   record the stress averaged over every drive period;
3. for each basis strain e_b (b in ``modes``): restore S0, then for every strain level
   x_k = levels[k] * step apply the step strain to reach it (``apply_strain``, on top of
   the drive; history kept), relax ``relax`` periods, average ``average`` periods;
4. the response at level k is the per-period stress of the strained run minus that of the
   baseline over the **same** periods (removes the oscillating response and any drift);
   its mean and block-averaging standard error (``nblocks`` blocks of whole periods) give
   one point of the stress-strain series;
5. column b of C is the least-squares slope of each stress component against strain,
   fitted through the points and the origin (the baseline itself).

Stress is the Irving-Kirkwood contact stress sigma = -(1/A) sum f_ij r_ij (negative under
compression), split as (s0, s1, s2, s3) by :func:`chiralgran.strain.stress_components`.
Angles are counterclockwise positive, so a clockwise spin has Omega < 0.
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from . import theory
from .calculator import ChiralGranular
from .drives import OscillatoryShear
from .dynamics import DrivenDynamics, SimulationError
from .strain import STRAIN_NAMES, STRESS_NAMES, stress_components

__all__ = ["ElasticTensor", "EmergentSpin", "elastic_tensor", "emergent_spin",
           "LinearityWarning", "block_average", "fit_slope",
           "clone_state", "restore_state", "MODULI"]

#: named moduli: name -> how it is read from C (SM Eq. constitutive_full)
MODULI = ("B", "Lambda", "A", "Gamma", "G1", "G2", "Ke", "Ko")


class LinearityWarning(UserWarning):
    """The per-step stress increments disagree: the steps are not in the linear regime."""


# ---------------------------------------------------------------------- helpers
def clone_state(engine):
    """Full engine state (positions, velocities, spins, cell, drive, contact history)."""
    return engine.get_state()


def restore_state(dyn, state):
    """Put ``state`` (from :func:`clone_state`) back into ``dyn``'s engine, including the
    Verlet list with its tangential history, and sync the atoms.  Bit-for-bit: the run
    continues exactly as the original did (tests/test_measure.py)."""
    dyn.engine.set_state(state)
    dyn._pull()


def block_average(x, nblocks=5):
    """Mean of ``x`` along axis 0 and its standard error from ``nblocks`` contiguous blocks
    (the trailing remainder is dropped for the error).  With fewer than 2 blocks the
    error is NaN."""
    x = np.asarray(x, float)
    mean = x.mean(axis=0)
    nb = int(min(nblocks, len(x)))
    if nb < 2:
        return mean, np.full_like(mean, np.nan)
    m = len(x) // nb
    blocks = x[: nb * m].reshape(nb, m, *x.shape[1:]).mean(axis=1)
    return mean, blocks.std(axis=0, ddof=1) / np.sqrt(nb)


def fit_slope(x, y, yerr=None):
    """Least-squares slope of y against x (free intercept).

    Returns (slope, slope_err, intercept).  The error combines the propagated point
    errors and, with more than two points, the scatter of the residuals (which measures
    nonlinearity as well as noise)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    dx = x - x.mean()
    sxx = (dx**2).sum()
    w = dx / sxx
    slope = (w[:, None] * y).sum(0) if y.ndim == 2 else (w * y).sum()
    icpt = y.mean(0) - slope * x.mean()
    var = np.zeros_like(np.asarray(slope, float))
    if yerr is not None:
        e = np.nan_to_num(np.asarray(yerr, float))
        var = var + ((w[:, None] * e) ** 2).sum(0) if y.ndim == 2 else var + ((w * e) ** 2).sum()
    if len(x) > 2:
        res = y - (icpt + np.multiply.outer(x, slope) if y.ndim == 2 else icpt + slope * x)
        var = var + (res**2).sum(0) / (len(x) - 2) / sxx
    return slope, np.sqrt(var), icpt


def _progress(total, enabled, desc):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, desc=desc, unit="T", leave=False)


def _check_dyn_atoms(atoms):
    if not isinstance(atoms.calc, ChiralGranular):
        raise TypeError("atoms.calc must be a chiralgran.ChiralGranular calculator")


def _layers(y, tol=None):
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


# ---------------------------------------------------------------------- emergent spin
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
    """

    def __init__(self, amplitude=1e-3, period=1.0, dt=0.01, equilibrate=100, average=100,
                 nblocks=5, progress=False):
        self.amplitude, self.period, self.dt = float(amplitude), float(period), float(dt)
        self.equilibrate, self.average = int(equilibrate), int(average)
        self.nblocks = int(nblocks)
        self.progress = progress
        self._omega = None

    def compute(self, atoms, dyn=None):
        """Drive ``atoms`` (or continue ``dyn``) and measure; returns self."""
        if dyn is None:
            _check_dyn_atoms(atoms)
            dyn = DrivenDynamics(atoms, self.dt,
                                 drive=OscillatoryShear(self.amplitude, self.period))
        eng = dyn.engine
        nsp = _steps_per_period(self.period, self.dt)
        bar = _progress(self.equilibrate + self.average, self.progress, "spin")
        for _ in range(self.equilibrate):
            _run(dyn, nsp)
            bar is not None and bar.update(1)
        th0 = eng.theta.copy()
        t0 = eng.t
        per = []
        prev = th0
        for _ in range(self.average):
            _run(dyn, nsp)
            th = eng.theta.copy()
            per.append((th - prev).mean() / (nsp * self.dt))
            prev = th
            bar is not None and bar.update(1)
        if bar is not None:
            bar.close()
        dyn._pull()
        self._omega = (eng.theta - th0) / (eng.t - t0)
        self._per_period = np.array(per)
        self._y = np.array(eng.pos[:, 1])
        return self

    @property
    def particle_spin(self):
        """Omega_i per particle (N,)."""
        return self._omega

    @property
    def mean(self):
        """Mean spin Omega (angle advanced / time, averaged over particles)."""
        return float(self._omega.mean())

    @property
    def mean_err(self):
        """Block-averaging standard error of the mean spin over periods."""
        return float(block_average(self._per_period, self.nblocks)[1])

    @property
    def std(self):
        """Particle-to-particle standard deviation of Omega_i."""
        return float(self._omega.std())

    def histogram(self, bins=20):
        """(counts, edges) of the per-particle spin distribution."""
        w = self._omega
        lo, hi = w.min(), w.max()
        if hi - lo < 1e-12 * max(1.0, abs(lo)):
            lo, hi = lo - 1e-12 - 1e-6 * abs(lo), hi + 1e-12 + 1e-6 * abs(hi)
        return np.histogram(w, bins=bins, range=(lo, hi))

    def layer_profile(self):
        """(y_layer, mean Omega per layer, count per layer) over rows of equal y."""
        lab = _layers(self._y)
        n = lab.max() + 1
        cnt = np.bincount(lab, minlength=n)
        y = np.bincount(lab, self._y, minlength=n) / cnt
        om = np.bincount(lab, self._omega, minlength=n) / cnt
        return y, om, cnt


def emergent_spin(atoms, **kwargs):
    """``EmergentSpin(**kwargs).compute(atoms)``."""
    return EmergentSpin(**kwargs).compute(atoms)


def _steps_per_period(period, dt):
    n = period / dt
    if abs(n - round(n)) > 1e-9 * n:
        raise ValueError(f"the drive period {period:g} must be a whole number of time steps "
                         f"dt = {dt:g} (averages are taken over whole periods)")
    return int(round(n))


def _run(dyn, nsteps):
    code, done = dyn.engine.run(nsteps)
    if code:
        dyn._pull()
        dyn._raise_on(code, done)


# ---------------------------------------------------------------------- elastic tensor
class ElasticTensor:
    """Time-averaged elastic tensor C (4x4, SM Eq. constitutive_full) of a driven packing.

    Parameters
    ----------
    amplitude, period : float
        Drive strain amplitude gamma_d and period T_d (SLLOD oscillatory shear along x).
    dt : float
        Time step; ``period / dt`` must be an integer.
    step : float
        Strain step size (magnitude of e_b per step; the paper used ~1e-4).
    nsteps : int
        Number of strain levels (steps) per mode.
    levels : sequence of float, optional
        Cumulative strain levels in units of ``step`` (overrides ``nsteps``/``alternate``);
        the default is 1, 2, ..., nsteps.
    alternate : bool
        Levels +1, -1, +2, -2, ... (sign alternation) instead of 1, 2, 3, ...
    relax : int
        Drive periods of relaxation after every step (not averaged).
    average : int
        Drive periods averaged at every level.
    equilibrate : int
        Periods driven before the measurement starts (steady state).
    nblocks : int
        Blocks of whole periods for the standard errors.
    modes : sequence of int
        Basis strains measured (columns of C); others are NaN.
    linearity_tol : float
        Relative spread of the per-step increments (of the diagonal response) above which a
        :class:`LinearityWarning` is issued.
    scheme : str
        Integration scheme of :class:`DrivenDynamics`.
    progress : bool
        tqdm progress bar.
    """

    def __init__(self, amplitude=1e-3, period=1.0, dt=0.01, step=1e-5, nsteps=4, levels=None,
                 alternate=False, relax=50, average=50, equilibrate=200, nblocks=5,
                 modes=(0, 1, 2, 3), linearity_tol=0.2, scheme="verlet", progress=False):
        self.amplitude, self.period, self.dt = float(amplitude), float(period), float(dt)
        self.step = float(step)
        if levels is None:
            n = int(nsteps)
            if n < 1:
                raise ValueError(f"nsteps must be >= 1, got {nsteps!r}")
            k = np.arange(1, n + 1)
            levels = np.where(k % 2 == 1, (k + 1) // 2, -(k // 2)) if alternate else k
        self.levels = np.asarray(levels, float)
        if self.levels.ndim != 1 or len(self.levels) < 1:
            raise ValueError("levels must be a non-empty 1D sequence")
        self.relax, self.average = int(relax), int(average)
        if self.average < 1:
            raise ValueError("average must be >= 1 period")
        self.equilibrate, self.nblocks = int(equilibrate), int(nblocks)
        self.modes = tuple(int(m) for m in modes)
        if any(m not in (0, 1, 2, 3) for m in self.modes):
            raise ValueError(f"modes must be among 0..3, got {modes!r}")
        self.linearity_tol = float(linearity_tol)
        self.scheme = scheme
        self.progress = progress
        self._done = False

    # -------------------------------------------------------------- protocol pieces
    @property
    def strains(self):
        """Strain levels x_k = levels * step."""
        return self.levels * self.step

    def _window(self, dyn, nsp, nper, bar):
        """Per-period IK stress components (nper, 4) and per-period mean spin (nper,)."""
        eng = dyn.engine
        out = np.empty((nper, 4))
        spin = np.empty(nper)
        for p in range(nper):
            eng.reset_accumulators()
            th = eng.theta.sum()
            _run(dyn, nsp)
            H = eng.get_cell()[0]
            area = abs(np.linalg.det(H))
            raw = np.asarray(eng.acc_stress) / eng.acc_time
            sig = -raw.reshape(2, 2) / area
            out[p] = stress_components(sig)
            spin[p] = (eng.theta.sum() - th) / eng.n / (nsp * self.dt)
            if bar is not None:
                bar.update(1)
        return out, spin

    def _apply_step(self, dyn, mode, magnitude):
        """Apply one step strain of the protocol (hook for subclasses).

        Parameters
        ----------
        dyn : DrivenDynamics
            The driven dynamics, at the current level.
        mode : int
            Basis strain e_mode (0..3).
        magnitude : float
            Strain increment to the next level, ``(level - current) * step``.

        Returns
        -------
        ndarray
            The 2x2 deformation gradient applied (``DrivenDynamics.apply_strain``).
        """
        return dyn.apply_strain(mode, magnitude)

    def _trajectory(self, dyn, mode, nsp, bar):
        """Run the protocol from the current state: per level, per-period stresses of the
        averaging window.  mode None = baseline (no steps)."""
        res = []
        spins = []
        cur = 0.0
        for lev in self.levels:
            if mode is not None and lev != cur:
                self._apply_step(dyn, mode, (lev - cur) * self.step)
                cur = lev
            if self.relax:
                self._window(dyn, nsp, self.relax, bar)
            s, w = self._window(dyn, nsp, self.average, bar)
            res.append(s)
            spins.append(w)
        return np.array(res), np.array(spins)

    def _contact_stats(self, dyn):
        """Mean |f_n| and mean bond length over closed contacts (current state)."""
        eng = dyn.engine
        f, tau = eng.forces.copy(), eng.torques.copy()
        eng.compute(pair=True)
        eng.set_forces(f, tau)
        ii, jj, kk, ss, st, fn, ft = eng.pairs()
        on = fn != 0.0
        if not on.any():
            return 0.0, np.nan, 0
        H = eng.get_cell()[0]
        d = eng.pos[ii[on]] - eng.pos[jj[on]]
        frac = d @ np.linalg.inv(H).T        # minimum image (contacts are short)
        frac -= np.round(frac)
        r = np.linalg.norm(frac @ H.T, axis=1)
        return float(np.abs(fn[on]).mean()), float(r.mean()), int(on.sum())

    # -------------------------------------------------------------- compute
    def compute(self, atoms):
        """Run the whole protocol on ``atoms`` (a packing with a ChiralGranular
        calculator; it is driven in place and left in the final strained state of the
        last mode).  Returns self."""
        _check_dyn_atoms(atoms)
        t_start = time.perf_counter()
        p = dict(atoms.calc.parameters)
        self.parameters = dict(p)
        self.n_particles = len(atoms)
        dyn = DrivenDynamics(atoms, self.dt, drive=OscillatoryShear(self.amplitude, self.period),
                             scheme=self.scheme)
        eng = dyn.engine
        eng.want_stress = True
        eng.accumulate = True
        nsp = _steps_per_period(self.period, self.dt)
        nlev = len(self.levels)
        per_run = nlev * (self.relax + self.average)
        bar = _progress(self.equilibrate + per_run * (1 + len(self.modes)), self.progress,
                        f"moduli eps={p['eps']:g}")
        try:
            for _ in range(self.equilibrate):
                _run(dyn, nsp)
                if bar is not None:
                    bar.update(1)
            dyn._pull()
            S0 = clone_state(eng)
            self._fn_mean, self._bond, self._ncontacts = self._contact_stats(dyn)
            theta0 = eng.theta.copy()
            t0 = eng.t
            base, base_spin = self._trajectory(dyn, None, nsp, bar)
            self._omega_i = (eng.theta - theta0) / (eng.t - t0)
            self._y0 = np.array(S0["pos"][:, 1])
            self._base = base
            self._base_spin = base_spin
            runs = {}
            for b in self.modes:
                restore_state(dyn, S0)
                runs[b] = self._trajectory(dyn, b, nsp, bar)[0]
            dyn._pull()
        finally:
            if bar is not None:
                bar.close()
            eng.accumulate = False
        self._runs = runs
        self._analyse()
        self.wall_time = time.perf_counter() - t_start
        self._done = True
        return self

    def _analyse(self):
        nlev = len(self.levels)
        x = self.strains
        self._dmean = np.full((4, nlev, 4), np.nan)
        self._derr = np.full((4, nlev, 4), np.nan)
        C = np.full((4, 4), np.nan)
        Cerr = np.full((4, 4), np.nan)
        self._icpt = np.full((4, 4), np.nan)
        for b, run in self._runs.items():
            d = run - self._base                  # (nlev, nper, 4)
            for k in range(nlev):
                self._dmean[b, k], self._derr[b, k] = block_average(d[k], self.nblocks)
            xs = np.concatenate([[0.0], x])
            ys = np.vstack([np.zeros(4), self._dmean[b]])
            es = np.vstack([np.zeros(4), self._derr[b]])
            s, e, c = fit_slope(xs, ys, es)
            C[:, b], Cerr[:, b], self._icpt[:, b] = s, e, c
        self._C, self._Cerr = C, Cerr
        allb = self._base.reshape(-1, 4)
        self._pre, self._pre_err = block_average(allb, self.nblocks)
        self._linearity = self._check_linearity()

    def _check_linearity(self):
        """Per-step increments of the response divided by the step: consistent with the
        fitted slope within ``linearity_tol`` (relative to the largest |C| of the column)?"""
        x = np.concatenate([[0.0], self.strains])
        rep = {}
        for b in self._runs:
            ys = np.vstack([np.zeros(4), self._dmean[b]])
            dx = np.diff(x)
            ok = dx != 0
            inc = np.diff(ys, axis=0)[ok] / dx[ok, None]      # (nsteps, 4)
            scale = np.nanmax(np.abs(self._C[:, b]))
            spread = np.abs(inc - self._C[None, :, b]).max(0) / scale if scale > 0 else \
                np.zeros(4)
            worst = int(np.argmax(spread))
            rep[b] = dict(increments=inc, spread=spread, worst=worst,
                          ok=bool(spread[worst] <= self.linearity_tol))
            if not rep[b]["ok"]:
                warnings.warn(
                    f"strain mode e{b} ({STRAIN_NAMES[b]}): per-step increments of "
                    f"{STRESS_NAMES[worst]} are {np.array2string(inc[:, worst], precision=4)} "
                    f"against the fitted slope {self._C[worst, b]:.4g} (spread "
                    f"{spread[worst]:.0%} of max|C[:, {b}]| = {scale:.4g}, tolerance "
                    f"{self.linearity_tol:.0%}); step {self.step:g} gives a bond tangential "
                    f"displacement ~{self.bond_step:.3g} vs the sliding displacement "
                    f"mu(1-eps)|f_n|/kt = {self.sliding_displacement:.3g}: "
                    "use smaller steps or longer relaxation", LinearityWarning, stacklevel=3)
        return rep

    # -------------------------------------------------------------- results
    def _need(self):
        if not self._done:
            raise RuntimeError("call compute(atoms) first")

    @property
    def C(self):
        """Elastic tensor (4, 4): rows = stress components s0..s3, columns = strains e0..e3."""
        self._need()
        return self._C.copy()

    @property
    def C_err(self):
        """Standard errors of C (4, 4)."""
        self._need()
        return self._Cerr.copy()

    @property
    def prestress(self):
        """(p0, tau0, s1_0, s2_0): time-averaged stress components of the unstrained state."""
        self._need()
        return self._pre.copy()

    @property
    def prestress_err(self):
        self._need()
        return self._pre_err.copy()

    @property
    def moduli(self):
        """Named moduli of the SM matrix: B = C00, Lambda = C01, A = C10, Gamma = C11,
        G1 = C22, G2 = C33, Ke = (C23 + C32)/2, Ko = (C23 - C32)/2."""
        C = self.C
        return dict(B=C[0, 0], Lambda=C[0, 1], A=C[1, 0], Gamma=C[1, 1], G1=C[2, 2],
                    G2=C[3, 3], Ke=0.5 * (C[2, 3] + C[3, 2]), Ko=0.5 * (C[2, 3] - C[3, 2]))

    @property
    def moduli_err(self):
        E = self.C_err
        h = 0.5 * np.hypot(E[2, 3], E[3, 2])
        return dict(B=E[0, 0], Lambda=E[0, 1], A=E[1, 0], Gamma=E[1, 1], G1=E[2, 2],
                    G2=E[3, 3], Ke=h, Ko=h)

    @property
    def G(self):
        """(G1 + G2) / 2."""
        m = self.moduli
        return 0.5 * (m["G1"] + m["G2"])

    @property
    def G_err(self):
        e = self.moduli_err
        return 0.5 * np.hypot(e["G1"], e["G2"])

    @property
    def Ko_over_G(self):
        return self.moduli["Ko"] / self.G

    @property
    def Ko_over_G_err(self):
        m, e = self.moduli, self.moduli_err
        r = m["Ko"] / self.G
        return abs(r) * np.hypot(e["Ko"] / m["Ko"] if m["Ko"] else 0.0, self.G_err / self.G) \
            if m["Ko"] else e["Ko"] / abs(self.G)

    @property
    def particle_spin(self):
        """Omega_i (N,): angle advanced / time over the baseline run."""
        self._need()
        return self._omega_i.copy()

    @property
    def Omega(self):
        """Mean emergent spin (counterclockwise positive; clockwise < 0)."""
        self._need()
        return float(self._omega_i.mean())

    @property
    def Omega_err(self):
        self._need()
        return float(block_average(self._base_spin.reshape(-1), self.nblocks)[1])

    @property
    def spinning(self):
        """Omega != 0 beyond numerical noise (|Omega| > 1e-6 / T_d and 5 errors)."""
        return abs(self.Omega) > max(1e-6 / self.period, 5 * self.Omega_err)

    @property
    def spin_layer_profile(self):
        """(y, mean Omega) per lattice row of the initial steady state."""
        lab = _layers(self._y0)
        cnt = np.bincount(lab)
        return (np.bincount(lab, self._y0) / cnt, np.bincount(lab, self._omega_i) / cnt)

    @property
    def Ko_predicted(self):
        """Paper Eq. 4 with our sign convention: theory.odd_modulus_prediction."""
        p = self.parameters
        return theory.odd_modulus_prediction(p["mu"], p["eps"], self.G, spinning=self.spinning,
                                             Omega=self.Omega)

    @property
    def mean_fn(self):
        """Mean normal force per contact of the undeformed driven state.

        Read-only.  The mean of |f_n| over the closed contacts of the steady state reached
        after ``equilibrate`` drive periods (state S0 of the protocol, drive phase 0,
        before any strain step): one snapshot, not a cycle average.  Compare with the
        paper's typical normal force (~1.4e-2 for the default scene) and with
        ``kn (2R - a)`` for a lattice of spacing a.

        Returns
        -------
        float
            Mean |f_n| in reduced units (kn R); 0.0 if no contact is closed.

        Raises
        ------
        RuntimeError
            If :meth:`compute` has not been called.
        """
        self._need()
        return float(self._fn_mean)

    @property
    def sliding_displacement(self):
        """mu (1 - eps) <|f_n|> / kt: tangential spring stretch at which a contact slides
        in the smooth direction."""
        p = self.parameters
        if p["kt"] == 0 or p["mu"] == 0:
            return np.inf
        return p["mu"] * (1 - abs(p["eps"])) * self._fn_mean / p["kt"]

    @property
    def bond_step(self):
        """Largest relative displacement of two contacting centres caused by one strain
        step, ~ step * bond / 2 (pure shears and rotation; dilation gives step*bond/2 too)."""
        return 0.5 * abs(self.step) * np.max(np.abs(np.diff(np.concatenate([[0.0], self.levels])))) \
            * self._bond

    @property
    def linear(self):
        """True when every measured column passed the linearity check."""
        self._need()
        return all(v["ok"] for v in self._linearity.values())

    @property
    def linearity(self):
        """Per mode: per-step increments (nsteps, 4), relative spread, ok flag."""
        self._need()
        return self._linearity

    @property
    def series(self):
        """Raw stress-strain series: dict(strain (nlev,), dstress (4 modes, nlev, 4
        components), dstress_err, baseline (nlev, average, 4), runs {mode: (nlev, average, 4)})."""
        self._need()
        return dict(strain=self.strains.copy(), dstress=self._dmean.copy(),
                    dstress_err=self._derr.copy(), baseline=self._base.copy(),
                    runs={b: r.copy() for b, r in self._runs.items()})

    def protocol(self):
        """The protocol parameters as a dict."""
        return dict(amplitude=self.amplitude, period=self.period, dt=self.dt, step=self.step,
                    levels=self.levels.tolist(), relax=self.relax, average=self.average,
                    equilibrate=self.equilibrate, nblocks=self.nblocks, modes=list(self.modes),
                    scheme=self.scheme)

    def to_dict(self):
        """JSON-ready results (keys used by the CLI)."""
        self._need()
        m, e = self.moduli, self.moduli_err
        f = lambda a: np.where(np.isfinite(a), a, np.nan).tolist()  # noqa: E731
        out = dict(C=f(self.C), C_err=f(self.C_err))
        for k in MODULI:
            out[k] = float(m[k])
            out[k + "_err"] = float(e[k])
        out.update(G=float(self.G), G_err=float(self.G_err), Ko_over_G=float(self.Ko_over_G),
                   Ko_over_G_err=float(self.Ko_over_G_err), Omega=self.Omega,
                   Omega_err=self.Omega_err, Omega_std=float(self._omega_i.std()),
                   spinning=bool(self.spinning), Ko_predicted=float(self.Ko_predicted),
                   mu_1_minus_eps=float(self.parameters["mu"] * (1 - self.parameters["eps"])),
                   prestress=f(self.prestress), prestress_err=f(self.prestress_err),
                   linear=bool(self.linear),
                   linearity_spread={str(b): f(v["spread"]) for b, v in self._linearity.items()},
                   sliding_displacement=float(self.sliding_displacement),
                   bond_step=float(self.bond_step), mean_fn=self.mean_fn,
                   n_particles=int(self.n_particles), wall_time=float(self.wall_time),
                   parameters=dict(self.parameters), protocol=self.protocol(),
                   strain=self.strains.tolist(),
                   dstress={str(b): f(self._dmean[b]) for b in self._runs},
                   dstress_err={str(b): f(self._derr[b]) for b in self._runs})
        return out

    def summary(self):
        """Human-readable table of C and the named moduli."""
        self._need()
        C, E = self.C, self.C_err
        lines = ["C (rows: s0 pressure, s1 torque, s2 shear 1, s3 shear 2; cols: e0..e3)"]
        for i in range(4):
            lines.append("  " + "  ".join(f"{C[i, j]:+.4e}±{E[i, j]:.1e}" for j in range(4)))
        m, e = self.moduli, self.moduli_err
        lines.append("  ".join(f"{k}={m[k]:+.4g}±{e[k]:.2g}" for k in MODULI))
        p = self.parameters
        lines.append(f"Omega={self.Omega:+.4e}±{self.Omega_err:.1e} "
                     f"({'clockwise' if self.Omega < 0 else 'counterclockwise'}"
                     f"{'' if self.spinning else ', not spinning'})")
        lines.append(f"Ko/G={self.Ko_over_G:+.4f}±{self.Ko_over_G_err:.2g}  "
                     f"mu(1-eps)={p['mu'] * (1 - p['eps']):.4f}  "
                     f"Ko_predicted={self.Ko_predicted:+.4g}")
        lines.append(f"linear={self.linear}  bond step {self.bond_step:.3g} vs sliding "
                     f"displacement {self.sliding_displacement:.3g}")
        return "\n".join(lines)


def elastic_tensor(atoms, **kwargs):
    """``ElasticTensor(**kwargs).compute(atoms)``: see :class:`ElasticTensor`."""
    return ElasticTensor(**kwargs).compute(atoms)


def static_elastic_tensor(atoms, h=1e-6):
    """Affine finite-difference C of a packing at rest (no drive, no relaxation): central
    differences of the IK stress under F = expm(+-h tau_b), via the calculator.  Exact for
    a Bravais lattice of frictionless discs (no non-affine relaxation)."""
    from .strain import deformation_gradient
    C = np.zeros((4, 4))
    for b in range(4):
        s = []
        for sgn in (1, -1):
            a = atoms.copy()
            a.calc = ChiralGranular(**atoms.calc.parameters)
            F = deformation_gradient(b, sgn * h)
            a.positions[:, :2] = a.positions[:, :2] @ F.T
            c = a.cell.array.copy()
            c[:2, :2] = c[:2, :2] @ F.T
            a.set_cell(c, scale_atoms=False)
            s.append(stress_components(a.calc.get_stress_full(a)))
        C[:, b] = (s[0] - s[1]) / (2 * h)
    return C


__all__.append("static_elastic_tensor")
