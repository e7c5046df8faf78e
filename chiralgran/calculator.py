"""ASE calculator for discs with chiral Coulomb friction (the *energy/forces* layer).

The contact law is in ``_friction.pxd`` and docs/model.md.  The calculator holds the
model parameters and the compiled :class:`~chiralgran._engine.Engine` with the contact
history; a :class:`~chiralgran.dynamics.DrivenDynamics` built on the atoms becomes the
engine's owner and advances it.  The calculator never changes the integrator's buffers:
it evaluates into its own (:class:`~chiralgran._engine.Evaluation`), and after a run
returns the forces the last step used (ASE's ``md=True`` forces) instead of recomputing
them.  docs/architecture.md shows who owns what.
"""
from __future__ import annotations

import os
import weakref

import numpy as np
from ase.calculators.calculator import Calculator, all_changes

from ._engine import Engine, Evaluation
from .cell import Cell
from .checks import check_atoms, check_choice, check_positive, check_rotational_drag
from .defaults import MODEL, SENSE_RULES, TRUNCATIONS, disc_inertia

__all__ = ["ChiralGranular", "default_threads"]

#: per-atom arrays besides ASE's own whose change invalidates results
WATCHED_ARRAYS = ("momenta", "radii", "angles", "angular_velocities", "masses")

#: the calculator's parameters (ASE ``parameters``), defaults in chiralgran.defaults.MODEL
PARAMETERS = ("kn", "kt", "zeta_n", "zeta_t", "mu", "eps", "zeta", "zeta_r",
              "rotational_drag", "sense", "truncation", "skin")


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


def _check_parameters(p):
    """Validate a full parameter dict (raises ValueError naming the parameter)."""
    for name in ("kn", "kt", "zeta_n", "zeta_t", "mu", "zeta", "zeta_r"):
        check_positive(name, p[name])
    check_positive("kn", p["kn"], allow_zero=False)
    check_positive("skin", p["skin"], allow_zero=False)
    eps = p["eps"]
    if not (np.isfinite(eps) and -1.0 < eps < 1.0):
        raise ValueError(f"chirality eps must satisfy -1 < eps < 1 (mu_pm = mu (1 +- eps) "
                         f"must stay positive), got eps = {eps!r}")
    check_rotational_drag(p["rotational_drag"])
    check_choice("sense", p["sense"], SENSE_RULES,
                 " (the rule for the chiral sense of the sliding threshold, docs/model.md)")
    check_choice("truncation", p["truncation"], TRUNCATIONS,
                 " (what the Coulomb cap truncates, docs/model.md)")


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
    sense : {"force", "velocity", "centre-velocity"}
        Rule for the chiral sense of the threshold mu (1 + eps sense) (docs/model.md,
        "Chiral sense").  ``"force"`` (default): the sense of the trial tangential force,
        i.e. the direction the contact would slide (main text: "depends on the direction
        of the force").  ``"velocity"``: the sign of (v_c x r_ij).z of the contact-point
        velocity (the SM's wording).  ``"centre-velocity"``: the same with the centre
        velocities only.  docs/validation.md, "Why Ko/G differs from 0.4", compares them.
    truncation : {"total", "spring"}
        What the Coulomb cap truncates: the whole tangential force -kt s - zeta_t vt
        (``"total"``, default, SM) or the spring -kt s alone with the dashpot added after
        (``"spring"``, a variant).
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
    After a :class:`~chiralgran.DrivenDynamics` step, ``forces`` and ``torques`` are those
    the step used; ``stress`` and ``energy`` are evaluated at the current state.
    """

    implemented_properties = ["energy", "free_energy", "forces", "stress", "torques",
                              "stress_full"]
    default_parameters = {k: MODEL[k] for k in PARAMETERS}

    def __init__(self, kn: float = MODEL["kn"], kt: float = MODEL["kt"],
                 zeta_n: float = MODEL["zeta_n"], zeta_t: float = MODEL["zeta_t"],
                 mu: float = MODEL["mu"], eps: float = MODEL["eps"],
                 zeta: float = MODEL["zeta"], zeta_r: float = MODEL["zeta_r"],
                 rotational_drag: str = MODEL["rotational_drag"],
                 sense: str = MODEL["sense"], truncation: str = MODEL["truncation"],
                 skin: float = MODEL["skin"], nthreads: int | None = None, **kwargs):
        super().__init__(**kwargs)
        p = dict(kn=kn, kt=kt, zeta_n=zeta_n, zeta_t=zeta_t, mu=mu, eps=eps, zeta=zeta,
                 zeta_r=zeta_r, rotational_drag=rotational_drag, sense=sense,
                 truncation=truncation, skin=skin)
        _check_parameters(p)
        self.parameters.update({k: (v if isinstance(v, str) else float(v))
                                for k, v in p.items()})
        self.nthreads = default_threads() if nthreads is None else max(1, int(nthreads))
        self._engine = None
        self._owner = None          # weakref to the DrivenDynamics that owns the engine
        self._eval = None

    # ------------------------------------------------------------------ model facts
    @property
    def frictionless(self) -> bool:
        """True when no tangential force acts (mu = 0, or kt = 0 and zeta_t = 0)."""
        p = self.parameters
        return p["mu"] == 0.0 or (p["kt"] == 0.0 and p["zeta_t"] == 0.0)

    def set(self, **kwargs):
        if kwargs:
            p = dict(self.parameters)
            p.update(kwargs)
            unknown = set(kwargs) - set(PARAMETERS)
            if unknown:
                raise ValueError(f"unknown ChiralGranular parameter(s) {sorted(unknown)}; "
                                 f"the parameters are {', '.join(PARAMETERS)}")
            _check_parameters(p)
        changed = super().set(**kwargs)
        if changed and self._engine is not None:
            self._configure(self._engine)
        return changed

    # ------------------------------------------------------------------ engine
    def _configure(self, eng):
        p = self.parameters
        eng.set_model(p["kn"], p["kt"], p["zeta_n"], p["zeta_t"], p["mu"], p["eps"],
                      p["zeta"], p["zeta_r"], p["rotational_drag"] == "flow",
                      not self.frictionless, SENSE_RULES.index(p["sense"]),
                      TRUNCATIONS.index(p["truncation"]), p["skin"])

    def _engine_for(self, atoms):
        """The engine for ``atoms`` (created on first use or when N changes; a new engine
        detaches the dynamics that owned the old one)."""
        if self._engine is None or self._engine.n != len(atoms):
            check_atoms(atoms)
            self._engine = Engine(len(atoms), self.nthreads)
            self._owner = None
            self._configure(self._engine)
            self._push(atoms)
        return self._engine

    def _bind(self, dyn, atoms):
        """Give ``dyn`` the engine (a previous owner is detached); returns the engine with
        ``atoms``' state pushed."""
        eng = self._engine_for(atoms)
        self._owner = weakref.ref(dyn)
        self._push(atoms)
        return eng

    def _owner_dynamics(self):
        return self._owner() if self._owner is not None else None

    def _push(self, atoms):
        """Copy the state of ``atoms`` into the engine (positions, velocities, spins,
        radii, masses, cell).  The contact history is kept; the engine must then be
        committed (``prepare``)."""
        eng = self._engine
        check_atoms(atoms)
        n = len(atoms)
        r = np.asarray(atoms.arrays["radii"], float)
        m = atoms.get_masses()
        eng.set_particles(pos=atoms.positions[:, :2],
                          vel=atoms.get_velocities()[:, :2] if atoms.has("momenta") else 0.0,
                          theta=atoms.arrays.get("angles", np.zeros(n)),
                          omega=atoms.arrays.get("angular_velocities", np.zeros(n)),
                          radius=r, mass=m, inertia=disc_inertia(m, r))
        cell = Cell.from_atoms(atoms)
        H, _, _ = eng.cell()
        if (not np.allclose(H, cell.matrix, rtol=0, atol=1e-12 * np.abs(cell.matrix).max())
                or eng.pbc != cell.pbc):
            D = eng.drive_matrices(eng.t)[0] if eng.cell_follows_drive else np.eye(2)
            eng.set_cell(np.linalg.solve(D, cell.matrix), cell.pbc)

    def _pull(self, atoms, results=True):
        """Copy the engine state into ``atoms`` (positions, momenta, spins, cell) and,
        with ``results``, install the forces of the last step as the current results."""
        eng = self._engine
        n = len(atoms)
        st = eng.particles()
        _, mass, _, _ = eng.masses()
        pos = np.zeros((n, 3))
        pos[:, :2] = st["pos"]
        atoms.positions[:] = pos
        mom = np.zeros((n, 3))
        mom[:, :2] = st["vel"] * mass[:, None]
        atoms.set_momenta(mom, apply_constraint=False)
        atoms.arrays["angles"][:] = st["theta"]
        atoms.arrays["angular_velocities"][:] = st["omega"]
        H, _, _ = eng.cell()
        c = atoms.cell.array.copy()
        c[:2, :2] = H.T
        atoms.set_cell(c, scale_atoms=False)
        if results:
            f2, tau = eng.forces()
            f = np.zeros((n, 3))
            f[:, :2] = f2
            self.results = {"forces": f, "torques": tau}
            self.atoms = atoms.copy()

    # ------------------------------------------------------------------ ASE interface
    def check_state(self, atoms, tol=1e-15):
        if self.atoms is not None and self._unchanged(atoms):
            return []
        # any change counts, down to one ulp (the engine is deterministic: a change ASE's
        # tolerance would ignore still changes the trajectory)
        changes = super().check_state(atoms, 0.0)
        if self.atoms is None:
            return changes
        for key in WATCHED_ARRAYS:
            a = self.atoms.arrays.get(key)
            b = atoms.arrays.get(key)
            if (a is None) != (b is None) or (a is not None and (
                    a.shape != b.shape or not np.array_equal(a, b))):
                changes.append(key)
        return changes

    def _unchanged(self, atoms) -> bool:
        """True if ``atoms`` equals the calculator's copy bit for bit: the same cell, pbc
        and set of per-atom arrays, each exactly equal (positions, numbers, ASE's watched
        arrays and :data:`WATCHED_ARRAYS`).  The fast path of :meth:`check_state`, which a
        dynamics calls before every chunk of compiled steps; 10x cheaper than ASE's
        ``compare_atoms`` (``numpy.isclose`` on every array)."""
        ref = self.atoms
        if (ref.arrays.keys() != atoms.arrays.keys()
                or not np.array_equal(ref.pbc, atoms.pbc)
                or not np.array_equal(ref.cell.array, atoms.cell.array)):
            return False
        return all(np.array_equal(a, atoms.arrays[k]) for k, a in ref.arrays.items())

    def calculate(self, atoms=None, properties=("energy",), system_changes=all_changes):
        md = not system_changes and "forces" in self.results
        super().calculate(atoms, properties, system_changes)
        eng = self._engine_for(self.atoms)
        owner = self._owner_dynamics()
        if system_changes or eng.dirty:
            if owner is not None:
                owner._commit()             # the owner keeps its integrator consistent
            else:
                self._push(self.atoms)
                eng.prepare(forces=False)
        if self._eval is None:
            self._eval = Evaluation(eng.n, eng.nthreads)
        eng.evaluate(self._eval, stress=True, energy=True)   # overlap limits: the dynamics'
        ev = self._eval
        area = Cell(eng.cell()[0]).area
        sig = -ev.stress_raw / area
        self.results["stress_full"] = sig
        self.results["stress"] = np.array([sig[0, 0], sig[1, 1], 0.0, 0.0, 0.0,
                                           0.5 * (sig[0, 1] + sig[1, 0])])
        self.results["energy"] = self.results["free_energy"] = ev.energy
        if not (md and owner is not None):
            f = np.zeros((eng.n, 3))
            f[:, :2] = ev.forces
            self.results["forces"] = f
            self.results["torques"] = ev.torques

    def get_torques(self, atoms=None):
        """Torques (N,) on the discs (z, counterclockwise positive)."""
        return self.get_property("torques", atoms)

    def get_stress_full(self, atoms=None):
        """Full asymmetric Irving-Kirkwood stress (2, 2), per unit area."""
        return self.get_property("stress_full", atoms)
