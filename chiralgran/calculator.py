"""ASE calculator for discs with chiral Coulomb friction (the *energy/forces* layer).

The contact law is in ``_friction.pxd`` and docs/model.md.  The calculator owns the
compiled :class:`~chiralgran._engine.Engine`, which also holds the per-contact
tangential history; :class:`~chiralgran.dynamics.DrivenDynamics` advances that history,
a plain ``atoms.get_forces()`` only reads it.
"""
from __future__ import annotations

import os

import numpy as np
from ase.calculators.calculator import Calculator, all_changes

from ._engine import Engine
from .cell import Cell
from .checks import check_atoms, check_positive, check_rotational_drag
from .defaults import MODEL, disc_inertia

__all__ = ["ChiralGranular", "default_threads"]

#: per-atom arrays besides ASE's own whose change invalidates results
WATCHED_ARRAYS = ("momenta", "radii", "angles", "angular_velocities", "masses")


def default_threads():
    """Threads for the force loop: $CHIRALGRAN_NUM_THREADS, else $OMP_NUM_THREADS, else 1."""
    for var in ("CHIRALGRAN_NUM_THREADS", "OMP_NUM_THREADS"):
        v = os.environ.get(var)
        if v:
            try:
                return max(1, int(v))
            except ValueError:
                pass
    return 1


class ChiralGranular(Calculator):
    """Spring-dashpot discs with chiral Coulomb friction (paper Eqs. 1-3, SM Eqs. fn, ft).

    Parameters
    ----------
    kn : float
        Normal spring constant (force / length).
    kt : float
        Tangential spring constant (force / length).
    zeta_n, zeta_t : float
        Normal and tangential dashpot coefficients (force * time / length).
    mu : float
        Friction coefficient; the sliding threshold is mu (1 +- eps) |f_n|.
    eps : float
        Chirality, -1 < eps < 1.  eps > 0 gives clockwise emergent spin.
    zeta, zeta_r : float
        Substrate drag coefficients on translation (force * time / length) and rotation
        (torque * time), both measured relative to the streaming medium of a SLLOD
        drive: the force is -zeta (v - L r) and the torque -zeta_r (omega - w), with L the
        streaming velocity gradient and w the medium's rotation rate (see
        ``rotational_drag``).  Without a SLLOD drive L = 0 and w = 0.
    rotational_drag : {"flow", "lab"}
        Frame of the rotational drag.  ``"flow"`` (default): w = (L_yx - L_xy) / 2, half
        the vorticity of the streaming flow, the rotation rate of the co-deforming
        medium that also sets the translational drag.  ``"lab"``: w = 0, the literal
        -zeta_r theta_dot of the paper's Eq. 2 also under SLLOD.  The two differ only for
        a SLLOD drive with a rotational part (simple shear) and zeta_r > 0
        (docs/model.md, "Substrate drag").
    skin : float
        Verlet-list skin (length).
    nthreads : int, optional
        OpenMP threads for the force loop (default :func:`default_threads`).

    Notes
    -----
    Results: ``energy`` (elastic energy of the normal and tangential springs), ``forces``
    (N, 3), ``torques`` (N,) (z, counterclockwise positive), ``stress`` (Voigt,
    symmetric part of the Irving-Kirkwood stress per unit area, negative under
    compression) and ``stress_full`` (2, 2), the full asymmetric IK tensor
    sigma_ab = -(1/A) sum_contacts f_ij^a r_ij^b.  With ``mu = 0`` or ``kt = 0 = zeta_t``
    the model is frictionless and conservative at rest, so ASE optimizers can relax it.
    """

    implemented_properties = ["energy", "free_energy", "forces", "stress", "torques",
                              "stress_full"]
    default_parameters = {k: v for k, v in MODEL.items() if k in (
        "kn", "kt", "zeta_n", "zeta_t", "mu", "eps", "zeta", "zeta_r", "rotational_drag", "skin")}

    def __init__(self, kn=MODEL["kn"], kt=MODEL["kt"], zeta_n=MODEL["zeta_n"],
                 zeta_t=MODEL["zeta_t"], mu=MODEL["mu"], eps=MODEL["eps"], zeta=MODEL["zeta"],
                 zeta_r=MODEL["zeta_r"], rotational_drag=MODEL["rotational_drag"],
                 skin=MODEL["skin"], nthreads=None, **kwargs):
        super().__init__(**kwargs)
        for name, val in (("kn", kn), ("kt", kt), ("zeta_n", zeta_n), ("zeta_t", zeta_t),
                          ("mu", mu), ("zeta", zeta), ("zeta_r", zeta_r)):
            check_positive(name, val)
        check_positive("kn", kn, allow_zero=False)
        check_positive("skin", skin, allow_zero=False)
        if not (np.isfinite(eps) and -1.0 < eps < 1.0):
            raise ValueError(f"chirality eps must satisfy -1 < eps < 1 (mu_pm = mu (1 +- eps) "
                             f"must stay positive), got eps = {eps!r}")
        check_rotational_drag(rotational_drag)
        self.parameters.update(rotational_drag=rotational_drag)
        self.parameters.update(kn=float(kn), kt=float(kt), zeta_n=float(zeta_n),
                               zeta_t=float(zeta_t), mu=float(mu), eps=float(eps),
                               zeta=float(zeta), zeta_r=float(zeta_r), skin=float(skin))
        self.nthreads = default_threads() if nthreads is None else max(1, int(nthreads))
        self.engine = None
        #: True while ``results`` hold the forces of the last dynamics step
        self._from_dynamics = False

    # ------------------------------------------------------------------ model facts
    @property
    def frictionless(self):
        """True when no tangential force acts (mu = 0, or kt = 0 and zeta_t = 0)."""
        p = self.parameters
        return p["mu"] == 0.0 or (p["kt"] == 0.0 and p["zeta_t"] == 0.0)

    def set(self, **kwargs):
        if "rotational_drag" in kwargs:
            check_rotational_drag(kwargs["rotational_drag"])
        changed = super().set(**kwargs)
        if changed and self.engine is not None:
            self._configure(self.engine)
        return changed

    # ------------------------------------------------------------------ engine sync
    def _configure(self, eng):
        p = self.parameters
        eng.kn, eng.kt = p["kn"], p["kt"]
        eng.zeta_n, eng.zeta_t = p["zeta_n"], p["zeta_t"]
        eng.mu, eng.eps = p["mu"], p["eps"]
        eng.zeta, eng.zeta_r = p["zeta"], p["zeta_r"]
        eng.rdrag_flow = check_rotational_drag(p["rotational_drag"]) == "flow"
        eng.friction = not self.frictionless
        if eng.skin != p["skin"]:
            eng.skin = p["skin"]
            eng.list_valid = False

    def get_engine(self, atoms):
        """The engine for ``atoms`` (created on first use or when N changes)."""
        if self.engine is None or self.engine.n != len(atoms):
            check_atoms(atoms)
            self.engine = Engine(len(atoms), self.nthreads)
            self._configure(self.engine)
            self.push_state(atoms)
        return self.engine

    def push_state(self, atoms):
        """Copy the state of ``atoms`` into the engine (positions, velocities, spins,
        radii, masses, cell).  The contact history is kept."""
        eng = self.engine
        check_atoms(atoms)
        n = len(atoms)
        eng.pos[:] = atoms.positions[:, :2]
        eng.vel[:] = atoms.get_velocities()[:, :2] if atoms.has("momenta") else 0.0
        eng.theta[:] = atoms.arrays.get("angles", np.zeros(n))
        eng.omega[:] = atoms.arrays.get("angular_velocities", np.zeros(n))
        r = np.asarray(atoms.arrays["radii"], float)
        if not np.array_equal(r, eng.radius):
            eng.radius[:] = r
            eng.list_valid = False
        m = atoms.get_masses()
        eng.mass[:] = m
        eng.inertia[:] = disc_inertia(m, r)
        cell = Cell.from_atoms(atoms)
        H, _, _ = eng.get_cell()
        if (not np.allclose(H, cell.matrix, rtol=0, atol=1e-12 * np.abs(cell.matrix).max())
                or (eng.pbcx, eng.pbcy) != tuple(int(p) for p in cell.pbc)):
            D = eng.drive_matrices(eng.t)[0] if eng.cell_follows_drive else np.eye(2)
            eng.set_cell(np.linalg.solve(D, cell.matrix), cell.pbc)

    def pull_state(self, atoms):
        """Copy the engine state into ``atoms`` (positions, momenta, spins, cell)."""
        eng = self.engine
        n = len(atoms)
        pos = np.zeros((n, 3))
        pos[:, :2] = eng.pos
        atoms.positions[:] = pos
        mom = np.zeros((n, 3))
        mom[:, :2] = eng.vel * eng.mass[:, None]
        atoms.set_momenta(mom, apply_constraint=False)
        atoms.arrays["angles"][:] = eng.theta
        atoms.arrays["angular_velocities"][:] = eng.omega
        H, _, _ = eng.get_cell()
        c = atoms.cell.array.copy()
        c[:2, :2] = H.T
        atoms.set_cell(c, scale_atoms=False)

    # ------------------------------------------------------------------ ASE interface
    def check_state(self, atoms, tol=1e-15):
        changes = super().check_state(atoms, tol)
        if self.atoms is None:
            return changes
        for key in WATCHED_ARRAYS:
            a = self.atoms.arrays.get(key)
            b = atoms.arrays.get(key)
            if (a is None) != (b is None) or (a is not None and (
                    a.shape != b.shape or not np.array_equal(a, b))):
                changes.append(key)
        return changes

    def calculate(self, atoms=None, properties=("energy",), system_changes=all_changes):
        keep = self._from_dynamics and not system_changes and "forces" in self.results
        super().calculate(atoms, properties, system_changes)
        eng = self.get_engine(self.atoms)
        if keep:
            # results come from the dynamics: add what is asked without touching the
            # forces (and the force buffer the integrator needs for its next kick)
            f, tau = eng.forces.copy(), eng.torques.copy()
            onebody, have_onebody = eng.onebody.copy(), eng.have_onebody
            saved = dict(self.results)
        else:
            self.push_state(self.atoms)
        eng.compute(stress=True, energy=True)   # overlap limits are the dynamics' business
        self._store_results(eng)
        if keep:
            eng.set_forces(f, tau)
            eng.onebody[...] = onebody
            eng.have_onebody = have_onebody
            self.results["forces"] = saved["forces"]
            self.results["torques"] = saved["torques"]
        else:
            self._from_dynamics = False

    def _store_results(self, eng, full=True):
        n = eng.n
        f = np.zeros((n, 3))
        f[:, :2] = eng.forces
        self.results["forces"] = f
        self.results["torques"] = eng.torques.copy()
        if full:
            area = Cell(eng.get_cell()[0]).area
            sig = -eng.stress_raw / area
            self.results["stress_full"] = sig
            self.results["stress"] = np.array([sig[0, 0], sig[1, 1], 0.0, 0.0, 0.0,
                                               0.5 * (sig[0, 1] + sig[1, 0])])
            self.results["energy"] = self.results["free_energy"] = eng.energy

    def _results_from_dynamics(self, atoms):
        """Install the forces of the last dynamics step as current results."""
        self.results = {}
        self._store_results(self.engine, full=False)
        self.atoms = atoms.copy()
        self._from_dynamics = True

    def get_torques(self, atoms=None):
        """Torques (N,) on the discs (z, counterclockwise positive)."""
        return self.get_property("torques", atoms)

    def get_stress_full(self, atoms=None):
        """Full asymmetric Irving-Kirkwood stress (2, 2), per unit area."""
        return self.get_property("stress_full", atoms)
