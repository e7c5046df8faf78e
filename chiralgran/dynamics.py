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
from .calculator import ChiralGranular
from .drives import Drive, NoDrive
from .strain import deformation_gradient
from .checks import check_overlaps
from .defaults import (INITIAL_OVERLAP, MAX_OVERLAP, TIMESTEP_RAISE_FACTOR,
                       TIMESTEP_WARN_FRACTION, disc_inertia)

__all__ = ["DrivenDynamics", "Contacts", "PointLoad", "SimulationError", "TimestepWarning", "SCHEMES"]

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
    """Closed contacts and their forces (:meth:`DrivenDynamics.contacts`)."""

    i: np.ndarray
    j: np.ndarray
    rij: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    force: np.ndarray
    s: np.ndarray
    state: np.ndarray
    image: np.ndarray


class DrivenDynamics(MolecularDynamics):
    """Velocity-Verlet dynamics of chiral-friction discs under a drive.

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
        Warn above ``TIMESTEP_WARN_FRACTION`` (0.5) x and raise above
        ``TIMESTEP_RAISE_FACTOR`` (1.2) x the damped Gershgorin estimate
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

    def __init__(self, atoms, timestep, drive=None, loads=None, scheme="verlet",
                 affine_start=True, check_timestep=True, max_overlap=MAX_OVERLAP,
                 initial_overlap=INITIAL_OVERLAP,
                 trajectory=None, logfile=None, loginterval=1, append_trajectory=False):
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
        if initial_overlap is not None:
            check_overlaps(atoms, initial_overlap)
        self.loads = list(loads or [])
        self.scheme = scheme
        super().__init__(atoms, timestep, trajectory=trajectory, logfile=None,
                         loginterval=loginterval, append_trajectory=append_trajectory)
        if logfile:
            self.attach(self.closelater(GranularLogger(self, atoms, logfile)), loginterval)
        self.calc = atoms.calc
        self.engine = self.calc.get_engine(atoms)
        self.calc.push_state(atoms)
        if check_timestep:
            self._check_timestep(timestep)
        eng = self.engine
        eng.dt = float(timestep)
        eng.second_order = scheme == "verlet-predicted"
        eng.overlap_limit = float(max_overlap)
        m = eng.mass
        rref = (m[:, None] * eng.pos).sum(0) / m.sum()
        kind, amp, omega, phase, E = self.drive._engine_spec()
        eng.set_drive(kind, amp, omega, phase, E, self.drive.deforms_cell, self.drive.sllod,
                      float(rref[0]), float(rref[1]))
        walls = self.drive.wall_mask(atoms) if self.drive.walls else np.zeros(len(atoms), bool)
        eng.mobile[:] = ~walls
        eng.use_walls = bool(walls.any())
        if eng.use_walls:
            D = eng.drive_matrices(eng.t)[0]
            eng.x0[:] = rref + (eng.pos - rref) @ np.linalg.inv(D).T
            eng.omega[walls] = 0.0
        self._set_loads()
        if affine_start and eng.t == 0.0 and self.drive.sllod:
            # central-difference rate of the drive: Verlet then moves the affine state
            # exactly with the cell (docs/model.md, "Time integration")
            L = eng.velocity_gradient(0)
            eng.vel[~walls] += (eng.pos[~walls] - rref) @ L.T
        # initial forces (full-step velocities, committed history)
        self._initial_forces()
        self._snapshot = None
        self._pull()

    # ------------------------------------------------------------------ helpers
    def _check_timestep(self, dt):
        p = self.calc.parameters
        eng = self.engine
        fric = not self.calc.frictionless
        kt = p["kt"] if fric else 0.0
        zt = p["zeta_t"] if fric else 0.0
        m_min = float(eng.mass.min())
        # rotational drag acts where rotation is integrated (friction or loads)
        zr = p["zeta_r"] if (fric or eng.use_ext) else 0.0
        mr2 = float((eng.mass * eng.radius ** 2).min())
        est = theory.critical_timestep(p["kn"], kt, m_min, float(eng.radius.min()),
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
                f"(TIMESTEP_WARN_FRACTION = {TIMESTEP_WARN_FRACTION:g}; {what}): stable, but the "
                f"end-state error is large "
                f"(docs/performance.md, work-precision); dt <= "
                f"{TIMESTEP_WARN_FRACTION * est:.3g} is recommended",
                TimestepWarning, stacklevel=3)

    def _set_loads(self):
        eng = self.engine
        eng.ext_force[:] = 0.0
        eng.ext_torque[:] = 0.0
        for load in self.loads:
            if load.indices.size and (load.indices.max() >= eng.n or load.indices.min() < -eng.n):
                raise IndexError(f"PointLoad index out of range for {eng.n} particles")
            np.add.at(eng.ext_force, load.indices, load.force)
            np.add.at(eng.ext_torque, load.indices, load.torque)
        eng.use_ext = bool(np.any(eng.ext_force) or np.any(eng.ext_torque))

    def _initial_forces(self):
        code = self.engine.compute()
        self._raise_on(code, 0)

    def _raise_on(self, code, step):
        if not code:
            return
        info = self.engine.err_info
        if code == 2:
            i, j, d = info
            raise SimulationError(
                f"step {step}: overlap {d:.4g} between particles {i} and {j} exceeds "
                f"{self.engine.overlap_limit:g} x the smaller radius: the run blew up "
                "(time step too large or forces too strong); reduce dt")
        raise SimulationError(
            f"step {step}: non-finite velocity of particle {info[0]}: the run blew up; "
            "reduce dt or check the parameters")

    def _pull(self):
        """Engine -> atoms and calculator results; remember what we wrote."""
        self.calc.pull_state(self.atoms)
        self.calc._results_from_dynamics(self.atoms)
        self._snapshot = self._state_key()

    def _state_key(self):
        """What the user may change between runs: the atoms and the calculator parameters
        (a ``calc.set(...)`` must not leave the forces of the old parameters for the first
        half kick)."""
        a = self.atoms
        return (a.positions.copy(), a.get_momenta().copy(), a.arrays["angles"].copy(),
                a.arrays["angular_velocities"].copy(), a.arrays["radii"].copy(),
                a.get_masses().copy(), a.cell.array.copy(),
                repr(sorted(self.calc.parameters.items())))

    def _push_if_changed(self):
        """atoms -> engine when the user (or an observer) changed the atoms."""
        key = self._state_key()
        if self._snapshot is not None and all(np.array_equal(x, y)
                                              for x, y in zip(key, self._snapshot)):
            return
        self.calc.push_state(self.atoms)
        if self.engine.use_walls:
            self.engine.omega[~self.engine.mobile.astype(bool)] = 0.0
        self._initial_forces()
        self._snapshot = key

    # ------------------------------------------------------------------ public API
    @property
    def time(self):
        """Simulation time (time units)."""
        return self.engine.t

    def get_time(self):
        return self.engine.t

    def step(self, forces=None):
        """One step (ASE interface); prefer ``run``, which steps in compiled code."""
        self._advance(1)

    def _advance(self, nsteps):
        self._push_if_changed()
        code, done = self.engine.run(int(nsteps))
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
        self._push_if_changed()
        eng = self.engine
        rref = np.array([eng.rrefx, eng.rrefy])
        t = eng.t
        D, Dd, _ = eng.drive_matrices(t)
        _, _, Href = eng.get_cell()
        if eng.cell_follows_drive:
            Href_new = np.linalg.solve(D, F @ D @ Href)
            L = eng.velocity_gradient(0) if self.drive.sllod else np.zeros((2, 2))
        else:
            Href_new = F @ Href
            L = np.zeros((2, 2))
        dr = eng.pos - rref
        mob = eng.mobile.astype(bool)
        eng.vel[mob] += (dr[mob] @ (F - np.eye(2)).T) @ L.T
        eng.pos[:] = rref + dr @ F.T
        if eng.use_walls:
            G = np.linalg.solve(D, F @ D)
            eng.x0[:] = rref + (eng.x0 - rref) @ G.T
        # keep the Verlet list: it stays valid under the affine map (checked by skin test)
        pb, Hb = eng.get_build_state()
        eng.set_href(Href_new)
        eng.set_build_state(pb, Hb)
        self._initial_forces()
        self._pull()
        return F

    def contacts(self):
        """Closed contacts of the current state and their forces.

        Evaluated like ``atoms.get_forces()``: at the current positions and full-step
        velocities with the committed tangential history; the integrator's buffers are
        not changed (the next step is the same with or without this call).

        Returns
        -------
        Contacts
            Named arrays over the M closed contacts: ``i``, ``j`` (int, i < j), ``rij``
            (M, 2) minimum-image r_i - r_j (length), ``fn``, ``ft`` (normal and tangential
            force components on i along n = rij/|rij| and t = z x n; j feels the
            opposite), ``force`` (M, 2) = fn n + ft t on i, ``s`` (tangential spring
            stretch, length), ``state`` (at the last step: 1 sticking, 2 sliding with sense
            +1, threshold mu (1 + eps), 3 sliding with sense -1, mu (1 - eps); 0 not yet
            stepped), and ``image`` (index 0..8 of j's periodic image).
        """
        self._push_if_changed()
        eng = self.engine
        saved = (eng.forces.copy(), eng.torques.copy(), eng.onebody.copy(), eng.have_onebody)
        try:
            eng.compute(pair=True)
            ii, jj, kk, ss, st, fn, ft = eng.pairs()
        finally:
            eng.set_forces(saved[0], saved[1])
            eng.onebody[...] = saved[2]
            eng.have_onebody = saved[3]
        from .cell import Cell
        cell = Cell(eng.get_cell()[0], (bool(eng.pbcx), bool(eng.pbcy)))
        r = np.asarray(eng.radius)
        rij = cell.minimum_image(eng.pos[ii] - eng.pos[jj])
        d = np.linalg.norm(rij, axis=1)
        on = d < r[ii] + r[jj]
        rij, d = rij[on], d[on]
        nvec = rij / d[:, None]
        tvec = np.column_stack([-nvec[:, 1], nvec[:, 0]])
        fn, ft = fn[on], ft[on]
        return Contacts(i=ii[on].astype(int), j=jj[on].astype(int), rij=rij, fn=fn, ft=ft,
                        force=fn[:, None] * nvec + ft[:, None] * tvec, s=ss[on],
                        state=st[on].astype(int), image=kk[on].astype(int))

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
