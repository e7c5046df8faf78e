"""The time-averaged elastic tensor of a driven packing: protocol + fit.

Protocol of :class:`ElasticTensor` (SM "Measurement protocol and results"):

1. drive the packing (SLLOD ``OscillatoryShear`` by default, or any periodic drive such as
   ``BoundaryShear``) for ``equilibrate`` periods and store the full state S0
   (``DrivenDynamics.get_state``);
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

Steps 1-4 run through :meth:`DrivenDynamics.run` with a
:class:`~chiralgran.observe.StressAverage` (so attached observers, trajectories and
``nsteps`` behave as in any run) and produce a
:class:`~chiralgran.measure.series.StressStrainSeries`; step 5 is the pure function
:func:`~chiralgran.measure.fit.fit_elastic_tensor` of that series.

Stress is the Irving-Kirkwood contact stress sigma = -(1/A) sum f_ij r_ij (negative under
compression), split as (s0, s1, s2, s3) by :func:`chiralgran.strain.stress_components`.
Angles are counterclockwise positive, so a clockwise spin has Omega < 0.
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from .. import theory
from ..calculator import ChiralGranular
from ..drives import Drive, OscillatoryShear
from ..dynamics import DrivenDynamics
from ..observe import StressAverage
from ..strain import STRAIN_NAMES, STRESS_NAMES
from .fit import MODULI, block_average, fit_elastic_tensor, named_moduli, named_moduli_err
from .series import StressStrainSeries
from .spin import check_dyn_atoms, layers, progress, steps_per_period

__all__ = ["ElasticTensor", "elastic_tensor", "static_elastic_tensor", "LinearityWarning",
           "contact_statistics"]


class LinearityWarning(UserWarning):
    """The per-step stress increments disagree: the steps are not in the linear regime."""


def contact_statistics(dyn):
    """(mean |f_n|, mean bond length, number) over the closed contacts of the current
    state (no side effect on the run)."""
    c = dyn.contacts()
    if len(c.i) == 0:
        return 0.0, np.nan, 0
    return (float(np.abs(c.fn).mean()), float(np.linalg.norm(c.rij, axis=1).mean()),
            int(len(c.i)))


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
    drive : Drive, optional
        The drive (default ``OscillatoryShear(amplitude, period)``); any drive with a
        ``period``, e.g. ``BoundaryShear`` for wall-driven systems.
    regions : array_like of int (N,), optional
        Region of every disc (-1: none), e.g. :func:`chiralgran.observe.slab_regions`:
        C is also fitted for each region's IK stress (:attr:`C_regions`).
    progress : bool
        tqdm progress bar.
    """

    def __init__(self, amplitude: float = 1e-3, period: float = 1.0, dt: float = 0.01,
                 step: float = 1e-5, nsteps: int = 4, levels=None, alternate: bool = False,
                 relax: int = 50, average: int = 50, equilibrate: int = 200, nblocks: int = 5,
                 modes=(0, 1, 2, 3), linearity_tol: float = 0.2, scheme: str = "verlet",
                 drive: Drive | None = None, regions=None, progress: bool = False):
        self.amplitude, self.period, self.dt = float(amplitude), float(period), float(dt)
        if drive is not None:
            if not isinstance(drive, Drive) or not hasattr(drive, "period"):
                raise TypeError("drive must be a periodic chiralgran Drive (OscillatoryShear "
                                f"or BoundaryShear), got {drive!r}")
            self.period = float(drive.period)
            self.amplitude = float(drive.amplitude)
        self.drive = drive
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
        self.regions = None if regions is None else np.asarray(regions, dtype=np.int32)
        self.progress = progress
        self._fit = None
        self._series = None

    # -------------------------------------------------------------- protocol pieces
    @property
    def strains(self):
        """Strain levels x_k = levels * step."""
        return self.levels * self.step

    def _window(self, dyn, avg, nsp, nper, bar):
        """Per-period stress components (nper, 4), region components (nper, R, 4) or None,
        and per-period mean spin (nper,)."""
        a = dyn.atoms
        out = np.empty((nper, 4))
        reg = np.empty((nper, avg.nregion, 4)) if avg.nregion else None
        spin = np.empty(nper)
        n = len(a)
        for p in range(nper):
            th = a.arrays["angles"].sum()
            avg.start()
            dyn.run(nsp)
            avg.compute()
            out[p] = avg.components
            if reg is not None:
                reg[p] = avg.region_components
            spin[p] = (a.arrays["angles"].sum() - th) / n / (nsp * self.dt)
            if bar is not None:
                bar.update(1)
        return out, reg, spin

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

    def _trajectory(self, dyn, avg, mode, nsp, bar):
        """Run the protocol from the current state: per level, per-period stresses of the
        averaging window.  mode None = baseline (no steps)."""
        res, regs, spins = [], [], []
        cur = 0.0
        for lev in self.levels:
            if mode is not None and lev != cur:
                self._apply_step(dyn, mode, (lev - cur) * self.step)
                cur = lev
            if self.relax:
                # relaxation: nothing is recorded, so no stress is accumulated either
                dyn.run(nsp * self.relax)
                if bar is not None:
                    bar.update(self.relax)
            s, r, w = self._window(dyn, avg, nsp, self.average, bar)
            res.append(s)
            regs.append(r)
            spins.append(w)
        regs = np.array(regs) if avg.nregion else None
        return np.array(res), regs, np.array(spins)

    # -------------------------------------------------------------- compute
    def compute(self, atoms=None, dyn=None):
        """Run the whole protocol and fit; returns self.

        Parameters
        ----------
        atoms : ase.Atoms, optional
            A packing with a ChiralGranular calculator; it is driven in place and left
            in the final strained state of the last mode.
        dyn : DrivenDynamics, optional
            Run the protocol on this dynamics instead (its drive must be the protocol's:
            periodic with ``period``); its observers fire as in any run.
        """
        t_start = time.perf_counter()
        if dyn is None:
            check_dyn_atoms(atoms)
            drive = self.drive if self.drive is not None else \
                OscillatoryShear(self.amplitude, self.period)
            dyn = DrivenDynamics(atoms, self.dt, drive=drive, scheme=self.scheme)
        else:
            if not hasattr(dyn.drive, "period") or not np.isclose(dyn.drive.period,
                                                                   self.period):
                raise ValueError(f"the dynamics' drive {dyn.drive!r} is not the protocol's "
                                 f"(period {self.period:g}): pass ElasticTensor(drive=...)")
            if not np.isclose(dyn.dt, self.dt, rtol=0, atol=1e-15):
                raise ValueError(f"the dynamics' dt {dyn.dt:g} is not the protocol's "
                                 f"{self.dt:g}")
        atoms = dyn.atoms
        p = dict(atoms.calc.parameters)
        self.parameters = dict(p)
        self.n_particles = len(atoms)
        nsp = steps_per_period(self.period, self.dt)
        nlev = len(self.levels)
        per_run = nlev * (self.relax + self.average)
        bar = progress(self.equilibrate + per_run * (1 + len(self.modes)), self.progress,
                       f"moduli eps={p['eps']:g}")
        avg = StressAverage(dyn, regions=self.regions)
        try:
            for _ in range(self.equilibrate):
                dyn.run(nsp)
                if bar is not None:
                    bar.update(1)
            S0 = dyn.get_state()
            fn_mean, bond, ncontacts = contact_statistics(dyn)
            theta0 = atoms.arrays["angles"].copy()
            t0 = dyn.time
            y0 = np.array(S0["pos"][:, 1])
            base, rbase, base_spin = self._trajectory(dyn, avg, None, nsp, bar)
            omega_i = (atoms.arrays["angles"] - theta0) / (dyn.time - t0)
            runs, rruns = {}, {}
            for b in self.modes:
                dyn.set_state(S0)
                runs[b], rruns[b], _ = self._trajectory(dyn, avg, b, nsp, bar)
        finally:
            if bar is not None:
                bar.close()
            avg.close()
        self._series = StressStrainSeries(
            strains=self.strains.copy(), baseline=base, runs=runs, baseline_spin=base_spin,
            protocol=self.protocol(), parameters=dict(p), n_particles=len(atoms),
            particle_spin=omega_i, y0=y0,
            contacts=dict(mean_fn=fn_mean, bond=bond, ncontacts=ncontacts),
            region_baseline=rbase, region_runs=rruns if rbase is not None else None)
        self._analyse()
        self.wall_time = time.perf_counter() - t_start
        return self

    @classmethod
    def from_series(cls, series: StressStrainSeries, nblocks: int | None = None,
                    linearity_tol: float = 0.2):
        """An ElasticTensor fitted to a recorded series (e.g. ``StressStrainSeries.load``),
        without running anything."""
        pr = dict(series.protocol)
        et = cls(amplitude=pr.get("amplitude", 1e-3), period=pr.get("period", 1.0),
                 dt=pr.get("dt", 0.01), step=pr.get("step", 1.0),
                 levels=pr.get("levels", np.asarray(series.strains) / pr.get("step", 1.0)),
                 relax=pr.get("relax", 0), average=max(1, pr.get("average", 1)),
                 equilibrate=pr.get("equilibrate", 0),
                 nblocks=nblocks if nblocks is not None else pr.get("nblocks", 5),
                 modes=series.modes, linearity_tol=linearity_tol,
                 scheme=pr.get("scheme", "verlet"))
        et.parameters = dict(series.parameters)
        et.n_particles = int(series.n_particles)
        et.wall_time = 0.0
        et._series = series
        et._analyse()
        return et

    def _analyse(self):
        s = self._series
        self._fit = fit_elastic_tensor(s, self.nblocks, self.linearity_tol)
        self._omega_i = np.asarray(s.particle_spin) if s.particle_spin is not None else None
        self._fn_mean = float(s.contacts.get("mean_fn", np.nan))
        self._bond = float(s.contacts.get("bond", np.nan))
        self._ncontacts = int(s.contacts.get("ncontacts", 0))
        for b, rep in self._fit.linearity.items():
            if not rep["ok"]:
                worst = rep["worst"]
                inc = rep["increments"]
                scale = np.nanmax(np.abs(self._fit.C[:, b]))
                warnings.warn(
                    f"strain mode e{b} ({STRAIN_NAMES[b]}): per-step increments of "
                    f"{STRESS_NAMES[worst]} are {np.array2string(inc[:, worst], precision=4)} "
                    f"against the fitted slope {self._fit.C[worst, b]:.4g} (spread "
                    f"{rep['spread'][worst]:.0%} of max|C[:, {b}]| = {scale:.4g}, tolerance "
                    f"{self.linearity_tol:.0%}); step {self.step:g} gives a bond tangential "
                    f"displacement ~{self.bond_step:.3g} vs the sliding displacement "
                    f"mu(1-eps)|f_n|/kt = {self.sliding_displacement:.3g}: "
                    "use smaller steps or longer relaxation", LinearityWarning, stacklevel=3)

    # -------------------------------------------------------------- results
    def _need(self):
        if self._fit is None:
            raise RuntimeError("call compute(atoms) first")

    @property
    def fit(self):
        """The :class:`~chiralgran.measure.fit.ElasticFit` of the series."""
        self._need()
        return self._fit

    @property
    def stress_strain(self) -> StressStrainSeries:
        """The recorded :class:`~chiralgran.measure.series.StressStrainSeries` (save it
        with ``.save(path)``; refit with :meth:`from_series`)."""
        self._need()
        return self._series

    @property
    def C(self):
        """Elastic tensor (4, 4): rows = stress components s0..s3, columns = strains e0..e3."""
        self._need()
        return self._fit.C.copy()

    @property
    def C_err(self):
        """Standard errors of C (4, 4)."""
        self._need()
        return self._fit.C_err.copy()

    @property
    def C_regions(self):
        """C of every region (R, 4, 4) from the region IK stresses, or None."""
        self._need()
        return None if self._fit.C_regions is None else self._fit.C_regions.copy()

    @property
    def C_regions_err(self):
        self._need()
        return None if self._fit.C_regions_err is None else self._fit.C_regions_err.copy()

    def region_moduli(self):
        """Named moduli of every region: dict name -> (R,) array, and their errors."""
        self._need()
        if self._fit.C_regions is None:
            return None, None
        ms = [named_moduli(c) for c in self._fit.C_regions]
        es = [named_moduli_err(e) for e in self._fit.C_regions_err]
        return ({k: np.array([m[k] for m in ms]) for k in MODULI},
                {k: np.array([e[k] for e in es]) for k in MODULI})

    @property
    def prestress(self):
        """(p0, tau0, s1_0, s2_0): time-averaged stress components of the unstrained state."""
        self._need()
        return self._fit.prestress.copy()

    @property
    def prestress_err(self):
        self._need()
        return self._fit.prestress_err.copy()

    @property
    def moduli(self):
        """Named moduli of the SM matrix: B = C00, Lambda = C01, A = C10, Gamma = C11,
        G1 = C22, G2 = C33, Ke = (C23 + C32)/2, Ko = (C23 - C32)/2."""
        return named_moduli(self.C)

    @property
    def moduli_err(self):
        return named_moduli_err(self.C_err)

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
        return float(block_average(np.asarray(self._series.baseline_spin).reshape(-1),
                                   self.nblocks)[1])

    @property
    def spinning(self):
        """Omega != 0 beyond numerical noise (|Omega| > 1e-6 / T_d and 5 errors)."""
        return abs(self.Omega) > max(1e-6 / self.period, 5 * self.Omega_err)

    @property
    def spin_layer_profile(self):
        """(y, mean Omega) per lattice row of the initial steady state."""
        self._need()
        y0 = np.asarray(self._series.y0)
        lab = layers(y0)
        cnt = np.bincount(lab)
        return (np.bincount(lab, y0) / cnt, np.bincount(lab, self._omega_i) / cnt)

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
        jumps = np.abs(np.diff(np.concatenate([[0.0], self.levels])))
        return 0.5 * abs(self.step) * np.max(jumps) * self._bond

    @property
    def linear(self):
        """True when every measured column passed the linearity check."""
        self._need()
        return self._fit.linear

    @property
    def linearity(self):
        """Per mode: per-step increments (nsteps, 4), relative spread, ok flag."""
        self._need()
        return self._fit.linearity

    @property
    def series(self):
        """Raw stress-strain series: dict(strain (nlev,), dstress (4 modes, nlev, 4
        components), dstress_err, baseline (nlev, average, 4), runs {mode: (nlev, average, 4)})."""
        self._need()
        return dict(strain=self.strains.copy(), dstress=self._fit.dmean.copy(),
                    dstress_err=self._fit.derr.copy(),
                    baseline=np.array(self._series.baseline),
                    runs={b: np.array(r) for b, r in self._series.runs.items()})

    def protocol(self):
        """The protocol parameters as a dict."""
        return dict(amplitude=self.amplitude, period=self.period, dt=self.dt, step=self.step,
                    levels=self.levels.tolist(), relax=self.relax, average=self.average,
                    equilibrate=self.equilibrate, nblocks=self.nblocks, modes=list(self.modes),
                    scheme=self.scheme,
                    drive=repr(self.drive) if self.drive is not None else None)

    def to_dict(self):
        """JSON-ready results (keys used by the CLI)."""
        self._need()
        m, e = self.moduli, self.moduli_err
        f = lambda a: np.where(np.isfinite(a), a, np.nan).tolist()  # noqa: E731
        out = dict(C=f(self.C), C_err=f(self.C_err))
        for k in MODULI:
            out[k] = float(m[k])
            out[k + "_err"] = float(e[k])
        dmean, derr = self._fit.dmean, self._fit.derr
        out.update(G=float(self.G), G_err=float(self.G_err), Ko_over_G=float(self.Ko_over_G),
                   Ko_over_G_err=float(self.Ko_over_G_err), Omega=self.Omega,
                   Omega_err=self.Omega_err, Omega_std=float(self._omega_i.std()),
                   spinning=bool(self.spinning), Ko_predicted=float(self.Ko_predicted),
                   mu_1_minus_eps=float(self.parameters["mu"] * (1 - self.parameters["eps"])),
                   prestress=f(self.prestress), prestress_err=f(self.prestress_err),
                   linear=bool(self.linear),
                   linearity_spread={str(b): f(v["spread"]) for b, v in self.linearity.items()},
                   sliding_displacement=float(self.sliding_displacement),
                   bond_step=float(self.bond_step), mean_fn=self.mean_fn,
                   n_particles=int(self.n_particles), wall_time=float(self.wall_time),
                   parameters=dict(self.parameters), protocol=self.protocol(),
                   strain=self.strains.tolist(),
                   dstress={str(b): f(dmean[b]) for b in self._series.runs},
                   dstress_err={str(b): f(derr[b]) for b in self._series.runs})
        if self._fit.C_regions is not None:
            out.update(C_regions=f(self._fit.C_regions),
                       C_regions_err=f(self._fit.C_regions_err))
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
    from ..strain import deformation_gradient, stress_components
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
