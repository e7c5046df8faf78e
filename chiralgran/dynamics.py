"""Driven dynamics of discs (the *simulate* layer): velocity Verlet with Lees-Edwards.

``DrivenDynamics`` subclasses ASE's ``MolecularDynamics`` so ``attach``, ``trajectory``,
``logfile``, ``loginterval`` and ``irun`` behave as in ASE; between observer calls the
steps run inside compiled code.
"""
from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
from ase.md.md import MolecularDynamics

from . import theory
from ._engine import ERR_NONFINITE, ERR_OVERLAP, Evaluation
from .calculator import ChiralGranular
from .checks import check_overlaps
from .defaults import (INITIAL_OVERLAP, MAX_OVERLAP, MIN_STEPS_PER_PERIOD,
                       TIMESTEP_RAISE_FACTOR, TIMESTEP_WARN_FRACTION, disc_inertia)
from .drives import Drive, NoDrive
from .strain import deformation_gradient

__all__ = ["DrivenDynamics", "Contacts", "PointLoad", "SimulationError", "TimestepWarning",
           "SCHEMES"]

#: integration schemes (docs/model.md, "Time integration")
SCHEMES = ("verlet", "verlet-predicted")


class SimulationError(RuntimeError):
    """A run blew up (non-finite state or an overlap beyond the allowed limit)."""


class TimestepWarning(UserWarning):
    """The time step is above the recommended fraction of the stability limit."""


class PointLoad:
    """Constant external force and torque on chosen particles.

    Parameters
    ----------
    indices : int or array_like of int
        Particles that receive the load.
    force : array_like, shape (2,) or (len(indices), 2)
        Force (force units) on each particle.
    torque : float or array_like, shape (len(indices),)
        Torque (z, counterclockwise positive).
    """

    def __init__(self, indices, force=(0.0, 0.0), torque=0.0):
        self.indices = np.atleast_1d(np.asarray(indices, dtype=int))
        f = np.asarray(force, float)
        self.force = np.broadcast_to(f[..., :2], (len(self.indices), 2)).copy()
        self.torque = np.broadcast_to(np.asarray(torque, float), (len(self.indices),)).copy()
        if not (np.all(np.isfinite(self.force)) and np.all(np.isfinite(self.torque))):
            raise ValueError("PointLoad force and torque must be finite")

    def __repr__(self):
        return f"PointLoad(indices={self.indices.tolist()}, force={self.force.tolist()})"


class GranularLogger:
    """Log line per call in reduced units: time, step, energies, mean spin, stresses.

    Columns: t, step, Ekin (translational + rotational), Eel (elastic energy of the
    springs), mean angular velocity, sigma_xx, sigma_yy, sigma_xy (symmetric IK stress).
    """

    def __init__(self, dyn, atoms, logfile, mode="a"):
        import sys
        self.dyn, self.atoms = dyn, atoms
        self._own = False
        if logfile == "-":
            self.fd = sys.stdout
        elif isinstance(logfile, str):
            self.fd = open(logfile, mode)
            self._own = True
        else:
            self.fd = logfile
        self.fd.write(f"{'t':>12} {'step':>10} {'Ekin':>12} {'Eel':>12} {'<omega>':>12} "
                      f"{'s_xx':>12} {'s_yy':>12} {'s_xy':>12}\n")

    def __call__(self):
        a = self.atoms
        I = disc_inertia(a.get_masses(), a.arrays["radii"])
        w = a.arrays["angular_velocities"]
        ek = a.get_kinetic_energy() + 0.5 * float(I @ w**2)
        s = a.get_stress()
        self.fd.write(f"{self.dyn.time:12.4f} {self.dyn.nsteps:10d} {ek:12.5e} "
                      f"{a.get_potential_energy():12.5e} {w.mean():12.5e} {s[0]:12.5e} "
                      f"{s[1]:12.5e} {s[5]:12.5e}\n")
        self.fd.flush()

    def close(self):
        if self._own:
            self.fd.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Contacts(NamedTuple):
    """Closed contacts and their forces (:meth:`DrivenDynamics.contacts`).

    Arrays over the M closed contacts: ``i``, ``j`` (int, i < j), ``rij`` (M, 2)
    minimum-image r_i - r_j (length), ``fn``, ``ft`` (normal and tangential force
    components on i along n = rij/|rij| and t = z x n; j feels the opposite), ``force``
    (M, 2) = fn n + ft t on i, ``s`` (tangential spring stretch, length), ``state`` (at
    the last step: 1 sticking, 2 sliding with sense +1, threshold mu (1 + eps), 3 sliding
    with sense -1, mu (1 - eps); 0 not yet stepped), ``image`` (index 0..8 of j's
    periodic image k = (kx, ky): 3 (kx + 1) + (ky + 1)).
    """

    i: np.ndarray
    j: np.ndarray
    rij: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    force: np.ndarray
    s: np.ndarray
    state: np.ndarray
    image: np.ndarray


#: the image vector k = (kx, ky) of the image index 0..8 = 3 (kx + 1) + (ky + 1)
_IMAGES = np.array([[m // 3 - 1, m % 3 - 1] for m in range(9)], float)


def _closed_pairs(pos, radius, H, i, j, image):
    """The closed pairs of a pair list: (rij (M, 2) = r_i - r_j - H k, |rij| (M,), their
    indices in the list (M,)), the pairs with |rij| < R_i + R_j.

    The image shift of every pair is looked up in the table of the nine shifts H k, which
    equals the per-pair k @ H.T bit for bit (k_a in {-1, 0, 1}: each entry is the sum of
    two exact products, one rounding in any order).  ``take`` gathers the same values as
    fancy indexing, at a fraction of its cost for (M, 2) rows."""
    i, j = i.astype(np.intp), j.astype(np.intp)
    rij = pos.take(i, axis=0)
    rij -= pos.take(j, axis=0)
    rij -= (_IMAGES @ H.T).take(image, axis=0)
    x, y = rij[:, 0], rij[:, 1]
    d = np.sqrt(x * x + y * y)                          # = np.linalg.norm(rij, axis=1)
    on = np.flatnonzero(d < radius.take(i) + radius.take(j))
    return rij.take(on, axis=0), d.take(on), on


class DrivenDynamics(MolecularDynamics):
    """Velocity-Verlet dynamics of chiral-friction discs under a drive.

    The dynamics owns the state of the run: it takes the compiled engine of the atoms'
    :class:`ChiralGranular` calculator (with its contact history), writes the state back
    into the atoms after every chunk of compiled steps, and takes the atoms' state again
    when the user (or an observer) changed them (``calc.check_state``) or changed the
    calculator's parameters (``calc.set``).

    Parameters
    ----------
    atoms : ase.Atoms
        Discs (see :mod:`chiralgran.build`) with a :class:`ChiralGranular` calculator.
    timestep : float
        dt (time).
    drive : Drive, optional
        :class:`OscillatoryShear`, :class:`SteadyShear`, :class:`BoundaryShear` or None.
    loads : list of PointLoad, optional
        Constant external forces and torques.
    scheme : {"verlet", "verlet-predicted"}
        "verlet": forces use the half-step velocities (the usual DEM practice, as LAMMPS).
        "verlet-predicted": dashpots use v_n + dt a_n and the tangential spring is
        advanced at mid-step; second order also with damping (docs/model.md).
    affine_start : bool
        At t = 0 add the drive's streaming velocity L(0)(r - r_ref) to the velocities.
    check_timestep : bool
        Warn above ``defaults.TIMESTEP_WARN_FRACTION`` (0.5) x and raise above
        ``defaults.TIMESTEP_RAISE_FACTOR`` (1.2) x the damped Gershgorin estimate
        :func:`chiralgran.theory.critical_timestep` (measured limits of dense packings:
        1.24-1.6 x the estimate).
    max_overlap : float
        Stop with :class:`SimulationError` when an overlap exceeds this fraction of the
        smaller radius.
    initial_overlap : float or None
        Refuse to start when an initial overlap exceeds this fraction of the smaller
        radius (None: no check).
    trajectory, logfile, loginterval, append_trajectory
        As in ASE.
    """

    def __init__(self, atoms, timestep: float, drive: Drive | None = None, loads=None,
                 scheme: str = "verlet", affine_start: bool = True,
                 check_timestep: bool = True, max_overlap: float = MAX_OVERLAP,
                 initial_overlap: float | None = INITIAL_OVERLAP, trajectory=None,
                 logfile=None, loginterval: int = 1, append_trajectory: bool = False):
        if not isinstance(atoms.calc, ChiralGranular):
            raise TypeError("atoms.calc must be a chiralgran.ChiralGranular calculator: "
                            "atoms.calc = chiralgran.ChiralGranular(...)")
        if not (np.isfinite(timestep) and timestep > 0):
            raise ValueError(f"timestep must be finite and > 0, got {timestep!r}")
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        self.drive = NoDrive() if drive is None else drive
        if not isinstance(self.drive, Drive):
            raise TypeError(f"drive must be a chiralgran Drive, got {type(drive).__name__}")
        self.drive.check(atoms)
        if not (np.isfinite(max_overlap) and max_overlap > 0):
            raise ValueError(f"max_overlap must be finite and > 0 (a fraction of the smaller "
                             f"radius), got {max_overlap!r}")
        period = getattr(self.drive, "period", None)
        if period is not None and period / timestep < MIN_STEPS_PER_PERIOD:
            raise ValueError(
                f"the drive period {period:g} is only {period / timestep:.3g} time steps of "
                f"{timestep:g}: the drive is not resolved; use dt <= "
                f"{period / MIN_STEPS_PER_PERIOD:.3g} (at least {MIN_STEPS_PER_PERIOD} steps "
                "per period)")
        if initial_overlap is not None:
            check_overlaps(atoms, initial_overlap)
        self.loads = list(loads or [])
        self.scheme = scheme
        self.max_overlap = float(max_overlap)
        super().__init__(atoms, timestep, trajectory=trajectory, logfile=None,
                         loginterval=loginterval, append_trajectory=append_trajectory)
        if logfile:
            self.attach(self.closelater(GranularLogger(self, atoms, logfile)), loginterval)
        self.calc = atoms.calc
        self._engine = eng = self.calc._bind(self, atoms)
        if check_timestep:
            self._check_timestep(timestep)
        eng.set_integrator(float(timestep), scheme == "verlet-predicted", self.max_overlap)
        pos = eng.particles()["pos"]
        _, m, _, _ = eng.masses()
        rref = (m[:, None] * pos).sum(0) / m.sum()
        kind, amp, omega, phase, E = self.drive._engine_spec()
        eng.set_drive(kind, amp, omega, phase, E, self.drive.deforms_cell, self.drive.sllod,
                      float(rref[0]), float(rref[1]))
        walls = self.drive.wall_mask(atoms) if self.drive.walls else np.zeros(len(atoms), bool)
        self._walls = walls
        if walls.any():
            D = eng.drive_matrices(eng.t)[0]
            eng.set_walls(~walls, rref + (pos - rref) @ np.linalg.inv(D).T)
            omega0 = eng.particles()["omega"]
            omega0[walls] = 0.0
            eng.set_particles(omega=omega0)
        else:
            eng.set_walls(~walls)
        self._set_loads()
        if affine_start and eng.t == 0.0 and self.drive.sllod:
            # central-difference rate of the drive: Verlet then moves the affine state
            # exactly with the cell (docs/model.md, "Time integration")
            L = eng.velocity_gradient(0)
            vel = eng.particles()["vel"]
            vel[~walls] += (pos[~walls] - rref) @ L.T
            eng.set_particles(vel=vel)
        self._prepare()
        self._eval = None
        self._contact_recorders = 0
        self._pull()

    # ------------------------------------------------------------------ helpers
    def _check_timestep(self, dt):
        p = self.calc.parameters
        fric = not self.calc.frictionless
        kt = p["kt"] if fric else 0.0
        zt = p["zeta_t"] if fric else 0.0
        radius, mass, _, _ = self._engine.masses()
        m_min = float(mass.min())
        # rotational drag acts where rotation is integrated (friction or loads)
        loads = any(np.any(ld.force) or np.any(ld.torque) for ld in self.loads)
        zr = p["zeta_r"] if (fric or loads) else 0.0
        mr2 = float((mass * radius ** 2).min())
        est = theory.critical_timestep(p["kn"], kt, m_min, float(radius.min()),
                                       zeta_n=p["zeta_n"], zeta_t=zt, zeta=p["zeta"],
                                       zeta_r=zr, mr2_min=mr2, scheme=self.scheme)
        what = (f"kn={p['kn']:g}, kt={kt:g}, zeta_n={p['zeta_n']:g}, zeta_t={zt:g}, "
                f"zeta={p['zeta']:g}, zeta_r={zr:g}, m_min={m_min:.3g}")
        if dt > TIMESTEP_RAISE_FACTOR * est:
            raise ValueError(
                f"timestep {dt:g} exceeds the stability estimate {est:.3g} by more than "
                f"{TIMESTEP_RAISE_FACTOR:g} x (limit {TIMESTEP_RAISE_FACTOR * est:.3g}; damped "
                f"Gershgorin bound with {what}; measured limits of dense packings are "
                f"1.24-1.6 x the estimate, docs/performance.md); use dt <= "
                f"{TIMESTEP_WARN_FRACTION * est:.3g}, or pass check_timestep=False if the "
                "packing is sparse (a binary contact is stable up to ~2.7 x the estimate)")
        if dt > TIMESTEP_WARN_FRACTION * est:
            warnings.warn(
                f"timestep {dt:g} is above half the stability estimate {est:.3g} "
                f"(TIMESTEP_WARN_FRACTION = {TIMESTEP_WARN_FRACTION:g}; {what}): stable, but "
                f"the end-state error is large "
                f"(docs/performance.md, work-precision); dt <= "
                f"{TIMESTEP_WARN_FRACTION * est:.3g} is recommended",
                TimestepWarning, stacklevel=3)

    def _set_loads(self):
        n = self._engine.n
        force = np.zeros((n, 2))
        torque = np.zeros(n)
        for load in self.loads:
            if load.indices.size and (load.indices.max() >= n or load.indices.min() < -n):
                raise IndexError(f"PointLoad index out of range for {n} particles")
            np.add.at(force, load.indices, load.force)
            np.add.at(torque, load.indices, load.torque)
        self._engine.set_loads(force, torque)

    def _engine_checked(self):
        if self.calc._engine is not self._engine or self.calc._owner_dynamics() is not self:
            raise RuntimeError(
                "this DrivenDynamics no longer owns the atoms' state: another DrivenDynamics "
                "(or a change of the number of atoms) took the calculator's engine; run the "
                "newer dynamics instead")
        return self._engine

    def _prepare(self):
        """Commit the engine's configuration: list rebuild if needed and the forces the
        next step starts from."""
        self._raise_on(self._engine.prepare(), self.nsteps)

    def _raise_on(self, code, step):
        if not code:
            return
        info = self._engine.err_info
        if code == ERR_OVERLAP:
            i, j, d = info
            raise SimulationError(
                f"step {step}: overlap {d:.4g} between particles {i} and {j} exceeds "
                f"{self.max_overlap:g} x the smaller radius: the run blew up "
                "(time step too large or forces too strong); reduce dt")
        if code == ERR_NONFINITE:
            raise SimulationError(
                f"step {step}: non-finite velocity or spin of particle {info[0]}: the run "
                "blew up; reduce dt or check the parameters")
        raise SimulationError(f"step {step}: engine error {code}")

    def _pull(self):
        """Engine -> atoms, and the forces of the last step as the calculator's results."""
        self.calc._pull(self.atoms)

    def _commit(self):
        """Atoms (and calculator parameters) -> engine, then re-prepare: the user or an
        observer changed the atoms since the last pull."""
        eng = self._engine_checked()
        self.calc._configure(eng)
        self.calc._push(self.atoms)
        if self._walls.any():
            omega = eng.particles()["omega"]
            omega[self._walls] = 0.0
            eng.set_particles(omega=omega)
        self._prepare()
        self.calc.atoms = self.atoms.copy()

    def _sync(self):
        """Before compiled steps: commit the atoms if they changed since the last pull
        (ASE's ``check_state`` against the calculator's copy) or if the calculator's
        parameters changed."""
        eng = self._engine_checked()
        if self.calc.atoms is None or eng.dirty or self.calc.check_state(self.atoms):
            self._commit()

    # ------------------------------------------------------------------ public API
    @property
    def time(self) -> float:
        """Simulation time (time units)."""
        return self._engine.t

    def get_time(self):
        return self._engine.t

    def step(self, forces=None):
        """One step (ASE interface); prefer ``run``, which steps in compiled code."""
        self._advance(1)

    def _advance(self, nsteps):
        self._sync()
        code, done = self._engine.run(int(nsteps))
        if code:
            step = self.nsteps + done
            self.nsteps += done
            self._pull()
            self._raise_on(code, step)
        self._pull()

    def _next_observer_step(self):
        nxt = np.inf
        for _, interval, _, _ in self.observers:
            if interval > 0:
                nxt = min(nxt, (self.nsteps // interval + 1) * interval)
            elif abs(interval) > self.nsteps:
                nxt = min(nxt, abs(interval))
        return nxt

    def irun(self, steps=50):
        """Run ``steps`` steps as a generator; yields after every chunk of compiled steps
        that ends where an observer is due (and at the start)."""
        self.max_steps = self.nsteps + int(steps)
        if self.nsteps == 0:
            if self.trajectory is None or self._traj_is_empty():
                self.call_observers()
        yield False
        while self.nsteps < self.max_steps:
            chunk = int(min(self._next_observer_step(), self.max_steps) - self.nsteps)
            self._advance(chunk)
            self.nsteps += chunk
            self.call_observers()
            yield False

    def run(self, steps=50):
        """Run ``steps`` steps (compiled between observer calls)."""
        for _ in self.irun(steps):
            pass
        return False

    def _traj_is_empty(self):
        try:
            return super()._traj_is_empty()
        except AttributeError:  # older ASE
            return True

    def set_loads(self, loads):
        """Replace the constant point loads (a list of :class:`PointLoad`, or None) from the
        next step on; the forces the next step starts from include them."""
        self._engine_checked()
        self.loads = list(loads or [])
        self._set_loads()
        self._prepare()
        self._pull()

    def get_state(self) -> dict:
        """The complete state of the run (particles, cell, drive, contact history and the
        integrator's forces) as a dict of arrays: :meth:`set_state` continues from it bit
        for bit.  Checkpoints and the measurement protocol use it."""
        self._sync()
        return self._engine.get_state()

    def set_state(self, state: dict, recompute_forces: bool = False):
        """Return to a state from :meth:`get_state` (same number of particles); the atoms
        are updated.  ``nsteps`` is not changed.

        With ``recompute_forces`` the forces the next step starts from are evaluated
        afresh instead of taken from ``state`` (use it after editing the state, e.g. the
        tangential springs ``state["pair_s"]``)."""
        eng = self._engine_checked()
        eng.set_state(state)
        if recompute_forces:
            self._prepare()
        elif eng.dirty:
            # a state saved with an invalid list: rebuild it, keep the saved forces
            eng.prepare(forces=False)
        self._pull()

    def apply_strain(self, mode=None, magnitude=None, F=None):
        """Instantaneous affine deformation of cell and particles, history kept.

        Either ``mode`` (0..3, the SM basis e0..e3) and ``magnitude``, or a deformation
        gradient ``F`` (2, 2).  Positions map as r -> r_ref + F (r - r_ref); velocities
        keep their peculiar part relative to the drive's streaming velocity.
        """
        if F is None:
            if mode is None or magnitude is None:
                raise ValueError("give mode (0..3) and magnitude, or a 2x2 deformation gradient F")
            if not np.isfinite(float(magnitude)):
                raise ValueError(f"strain step magnitude {magnitude!r} contains NaN or inf: pass "
                                 "a finite magnitude")
            F = deformation_gradient(mode, magnitude)
        F = np.asarray(F, float).reshape(2, 2)
        if not np.all(np.isfinite(F)):
            raise ValueError(f"strain step F = {F.tolist()} contains NaN or inf: pass a finite "
                             "deformation gradient (or a finite magnitude)")
        if np.linalg.det(F) <= 0.05:
            raise ValueError(f"strain step F = {F.tolist()} would invert or collapse the box "
                             f"(det F = {np.linalg.det(F):.3g}); use a smaller step")
        self._sync()
        eng = self._engine
        st = eng.get_state()
        rref = eng.rref
        D, Dd, _ = eng.drive_matrices(eng.t)
        Href = st["href"]
        if eng.cell_follows_drive:
            Href_new = np.linalg.solve(D, F @ D @ Href)
            L = eng.velocity_gradient(0) if self.drive.sllod else np.zeros((2, 2))
        else:
            Href_new = F @ Href
            L = np.zeros((2, 2))
        pos, vel, x0 = st["pos"], st["vel"], st["x0"]
        dr = pos - rref
        mob = st["mobile"].astype(bool)
        vel[mob] += (dr[mob] @ (F - np.eye(2)).T) @ L.T
        pos = rref + dr @ F.T
        if eng.use_walls:
            G = np.linalg.solve(D, F @ D)
            x0 = rref + (x0 - rref) @ G.T
        # keep the Verlet list: it stays valid under the affine map (checked by skin test)
        eng.deform(pos, vel, x0, Href_new)
        self._prepare()
        self._pull()
        return F

    def contacts(self, source: str = "evaluate") -> Contacts:
        """Closed contacts of the current state and their forces.

        Parameters
        ----------
        source : {"evaluate", "step"}
            ``"evaluate"``: forces evaluated like ``atoms.get_stress()``, at the current
            positions and full-step velocities with the committed tangential history.
            ``"step"``: the forces of the last step, as the integrator computed them
            (half-step or predicted velocities); needs :meth:`record_contacts` on before
            the step.  Either way the run is not changed: the next step is the same with
            or without this call.

        Returns
        -------
        Contacts
        """
        self._sync()
        eng = self._engine
        ii, jj, kk, ss, st, fn, ft = eng.pairs()
        if source == "evaluate":
            if self._eval is None:
                self._eval = Evaluation(eng.n, eng.nthreads)
            eng.evaluate(self._eval, stress=False, energy=False, pairs=True)
            fn, ft = self._eval.pair_fn, self._eval.pair_ft
        elif source == "step":
            if self._contact_recorders <= 0:
                raise ValueError("contacts(source='step') needs dyn.record_contacts(True) "
                                 "before the steps whose forces you want")
        else:
            raise ValueError(f"source must be 'evaluate' or 'step', got {source!r}")
        rij, d, on = _closed_pairs(eng.particles()["pos"], eng.masses()[0], eng.cell()[0],
                                   ii, jj, kk)
        fn, ft = fn.take(on), ft.take(on)
        nx, ny = rij[:, 0] / d, rij[:, 1] / d
        force = np.empty_like(rij)                      # fn n + ft t, t = z x n = (-ny, nx)
        force[:, 0] = fn * nx - ft * ny
        force[:, 1] = fn * ny + ft * nx
        return Contacts(i=ii.take(on).astype(int), j=jj.take(on).astype(int), rij=rij, fn=fn,
                        ft=ft, force=force, s=ss.take(on), state=st.take(on).astype(int),
                        image=kk.take(on).astype(int))

    def pair_history(self):
        """The Verlet list with its tangential history, as copies: (i, j, image, s, state,
        fn, ft) over every listed pair (open ones included, state 0); fn and ft are the
        forces of the last step while :meth:`record_contacts` is on (else 0).  For the
        data layer (H5MD contact output); analysis wants :meth:`contacts`."""
        self._sync()
        return self._engine.pairs()

    @property
    def recording_contacts(self) -> bool:
        """True while some observer asked for the pair forces of every step."""
        return self._contact_recorders > 0

    def record_contacts(self, on: bool = True):
        """Keep (on) or stop keeping (off) the pair forces of every step, for
        ``contacts(source="step")``; calls are counted, so several users can ask."""
        if not on and self._contact_recorders <= 0:
            return
        self._contact_recorders += 1 if on else -1
        self._engine.record_pair_forces(bool(on))

    # ------------------------------------------------------------------ checkpoints
    def checkpoint(self, path, extra=None):
        """Write a restart file with the complete state (see :mod:`chiralgran.checkpoint`)."""
        from .checkpoint import save_checkpoint
        return save_checkpoint(path, self, extra)

    @classmethod
    def from_checkpoint(cls, path, **kwargs):
        """Resume a run from ``path``; it continues bit for bit.  ``kwargs`` as in
        ``__init__`` (trajectory, logfile, ...)."""
        from .checkpoint import load_dynamics
        return load_dynamics(path, cls=cls, **kwargs)
