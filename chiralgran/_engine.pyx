# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The owner of one simulation's state, with a small typed interface (private module).

Use :class:`chiralgran.DrivenDynamics` (which owns an :class:`Engine`) and
:class:`chiralgran.ChiralGranular` (which evaluates it).  The kernels live in
``_cell.pxd`` (space), ``_nlist.pyx`` (Verlet list with contact history), ``_forces.pyx``
(pair law + one-body terms), ``_integrate.pyx`` (velocity Verlet, box flips, observer
slots); docs/architecture.md shows the layers and docs/model.md every equation.

The interface:

* configuration: :meth:`Engine.set_model`, :meth:`~Engine.set_integrator`,
  :meth:`~Engine.set_cell`, :meth:`~Engine.set_drive`, :meth:`~Engine.set_particles`,
  :meth:`~Engine.set_walls`, :meth:`~Engine.set_loads` - each marks the state *dirty*;
* :meth:`Engine.prepare` commits a configured state: rebuilds the list if needed and
  computes the forces the next step starts from;
* :meth:`Engine.evaluate` writes forces, stress and energy of the current state into a
  caller-owned :class:`Evaluation` and changes nothing else;
* :meth:`Engine.run` advances the integrator;
* :meth:`Engine.get_state` / :meth:`Engine.set_state` copy the complete state (bit for
  bit: a restored engine continues exactly as the original);
* observer slots (:meth:`~Engine.slot_open` ...) accumulate the time-averaged stress of
  the cell and of regions, each slot independently.

No attribute can be assigned from Python; reads return copies.
"""
import numpy as np
cimport numpy as cnp
from libc.math cimport INFINITY, fabs
from libc.string cimport memcpy, memset

from chiralgran._cell cimport (CellGeom, DriveSpec, G_NONE, cell_update, cell_width, drive_D,
                               drive_g, drive_rates, mat_inv, mat_mul)
from chiralgran._forces cimport ForceOut, evaluate_forces
from chiralgran._friction cimport SENSE_FORCE, TRUNC_TOTAL
from chiralgran._integrate cimport initial_forces, rebuild, verlet_run
from chiralgran._nlist cimport (nlist_cutoff, nlist_free, nlist_init, nlist_mark_built,
                                nlist_needs_rebuild, nlist_reserve)
from chiralgran._state cimport (E_CELL, E_MEMORY, E_NONE, E_NONFINITE, E_OVERLAP, MAX_MAPS,
                                MAX_SLOTS, State)

cnp.import_array()

ERR_NONE = E_NONE
ERR_NONFINITE = E_NONFINITE
ERR_OVERLAP = E_OVERLAP
ERR_CELL = E_CELL
ERR_MEMORY = E_MEMORY

#: keys of :meth:`Engine.get_state` that describe the model (checkpoints store them)
MODEL_KEYS = ("kn", "kt", "zeta_n", "zeta_t", "mu", "eps", "zeta", "zeta_r", "rdrag_flow",
              "friction", "sense_rule", "trunc")


cdef inline double* _dp(object a):
    return <double*> cnp.PyArray_DATA(a)


cdef object _m2(const double* a):
    return np.array([[a[0], a[1]], [a[2], a[3]]])


cdef void _set_m2(double* out, object m):
    cdef double[:, ::1] h = np.ascontiguousarray(m, dtype=np.float64).reshape(2, 2)
    out[0] = h[0, 0]
    out[1] = h[0, 1]
    out[2] = h[1, 0]
    out[3] = h[1, 1]


cdef class Evaluation:
    """Caller-owned output of :meth:`Engine.evaluate`: forces, torques, one-body terms,
    the contact stress sum and the elastic energy of one state.

    Properties return copies: ``forces`` (N, 2) and ``torques`` (N,) of the contacts,
    ``onebody`` (N, 3) (drag, SLLOD force, loads), ``stress_raw`` (2, 2) = sum over
    contacts of f_ij^a r_ij^b (divide by -area for the IK stress), ``energy``, and with
    ``pairs=True`` ``pair_fn``, ``pair_ft`` (npairs,) in the order of
    :meth:`Engine.pairs`.
    """
    cdef object fbuf, obuf, sbuf, rbuf, pfn, pft
    cdef int n, nt, npairs
    cdef double stress[4]
    cdef double energy_
    cdef int have_onebody
    cdef double err[4]

    def __init__(self, int n, int nthreads=1):
        self._alloc(n, nthreads)

    cdef void _alloc(self, int n, int nt):
        self.n = n
        self.nt = max(1, nt)
        self.fbuf = np.zeros((self.nt, n, 3))
        self.obuf = np.zeros((n, 3))
        self.sbuf = np.zeros((self.nt, 8))
        self.rbuf = np.zeros((self.nt, 1, 4))
        self.pfn = np.zeros(0)
        self.pft = np.zeros(0)
        self.npairs = 0
        self.energy_ = 0.0
        self.have_onebody = 0
        memset(self.stress, 0, 4 * sizeof(double))
        memset(self.err, 0, 4 * sizeof(double))

    @property
    def forces(self):
        return np.array(np.asarray(self.fbuf)[0, :, :2])

    @property
    def torques(self):
        return np.array(np.asarray(self.fbuf)[0, :, 2])

    @property
    def onebody(self):
        return np.array(self.obuf) if self.have_onebody else np.zeros((self.n, 3))

    @property
    def stress_raw(self):
        return _m2(self.stress)

    @property
    def energy(self):
        return float(self.energy_)

    @property
    def pair_fn(self):
        return np.array(self.pfn[:self.npairs])

    @property
    def pair_ft(self):
        return np.array(self.pft[:self.npairs])

    @property
    def overlap(self):
        """(i, j, overlap) of the first overlap beyond the engine's limit, or None."""
        return (int(self.err[1]), int(self.err[2]), float(self.err[3])) if self.err[0] else None


cdef class Engine:
    """State and kernels of one simulation (private; see the module docstring).

    Matrices are 2x2 arrays.  The cell is H(t) = D(t) Href with the cell vectors as the
    columns of H; D(t) = I + g(t) E is the drive's deformation gradient.
    """
    cdef State st
    cdef int n_
    cdef bint dirty
    # owned arrays (the State points into them)
    cdef object pos, vel, theta, omega, radius, mass, inertia, inv_mass, inv_inertia
    cdef object mobile, x0, ext_force, ext_torque
    cdef object fbuf, obuf, sbuf, vpred, wpred, rbuf
    cdef list maps, slot_region, slot_map
    cdef object err_info_
    cdef int pair_recorders

    def __cinit__(self):
        memset(&self.st, 0, sizeof(State))

    def __dealloc__(self):
        nlist_free(&self.st.nl)

    def __init__(self, int n, int nthreads=1):
        self.n_ = n
        self.pos = np.zeros((n, 2))
        self.vel = np.zeros((n, 2))
        self.theta = np.zeros(n)
        self.omega = np.zeros(n)
        self.radius = np.ones(n)
        self.mass = np.ones(n)
        self.inertia = np.ones(n)
        self.inv_mass = np.ones(n)
        self.inv_inertia = np.ones(n)
        self.mobile = np.ones(n, dtype=np.uint8)
        self.x0 = np.zeros((n, 2))
        self.ext_force = np.zeros((n, 2))
        self.ext_torque = np.zeros(n)
        self.obuf = np.zeros((n, 3))
        self.vpred = np.zeros((n, 2))
        self.wpred = np.zeros(n)
        self.maps = []
        self.slot_region = [None] * MAX_SLOTS
        self.slot_map = [-1] * MAX_SLOTS
        self.pair_recorders = 0
        self.err_info_ = None
        if nlist_init(&self.st.nl, n) != E_NONE:
            raise MemoryError("chiralgran: cannot allocate the neighbour list")
        self.st.p.n = n
        self.st.p.rmax = 1.0 if n > 0 else 0.0
        # model: frictionless unit springs until configured
        self.st.m.cp.kn = 1.0
        self.st.nl.skin = 0.3
        # integrator
        self.st.ig.dt = 0.01
        self.st.ig.second_order = 1
        self.st.ig.overlap_limit = INFINITY
        # cell: unit square, periodic; no drive
        self.st.cell.Href[0] = 1.0
        self.st.cell.Href[3] = 1.0
        self.st.cell.pbcx = 1
        self.st.cell.pbcy = 1
        self.st.drive.kind = G_NONE
        self._threads(nthreads)
        cell_update(&self.st.cell, &self.st.drive, 0.0)
        self.dirty = True

    # ------------------------------------------------------------------ internals
    cdef void _threads(self, int nt):
        nt = max(1, nt)
        self.st.ig.nt = nt
        self.fbuf = np.zeros((nt, self.n_, 3))
        self.sbuf = np.zeros((nt, 8))
        self._alloc_rb()
        self._bind()

    cdef void _alloc_rb(self):
        cdef int tot = 0
        for m in self.maps:
            tot += m[1]
        self.rbuf = np.zeros((self.st.ig.nt, max(1, tot), 4))
        self.st.obs.nreg_total = tot

    cdef void _bind(self):
        """Point the State at the owned arrays (after any reallocation)."""
        cdef int k
        self.st.p.pos = _dp(self.pos)
        self.st.p.vel = _dp(self.vel)
        self.st.p.theta = _dp(self.theta)
        self.st.p.omega = _dp(self.omega)
        self.st.p.radius = _dp(self.radius)
        self.st.p.mass = _dp(self.mass)
        self.st.p.inv_mass = _dp(self.inv_mass)
        self.st.p.inv_inertia = _dp(self.inv_inertia)
        self.st.p.mobile = <unsigned char*> cnp.PyArray_DATA(self.mobile)
        self.st.p.x0 = _dp(self.x0)
        self.st.p.ext_force = _dp(self.ext_force)
        self.st.p.ext_torque = _dp(self.ext_torque)
        self.st.ig.fb = _dp(self.fbuf)
        self.st.ig.ob = _dp(self.obuf)
        self.st.ig.sb = _dp(self.sbuf)
        self.st.ig.vpred = _dp(self.vpred)
        self.st.ig.wpred = _dp(self.wpred)
        self.st.obs.rb = _dp(self.rbuf)
        self.st.obs.nmaps = len(self.maps)
        off = 0
        for k in range(len(self.maps)):
            self.st.obs.maps[k] = <int*> cnp.PyArray_DATA(self.maps[k][0])
            self.st.obs.nregion[k] = self.maps[k][1]
            self.st.obs.mapoff[k] = off
            off += self.maps[k][1]
        for k in range(MAX_SLOTS):
            if self.slot_region[k] is not None:
                self.st.obs.slots[k].acc_region = _dp(self.slot_region[k])
                self.st.obs.slots[k].map = self.slot_map[k]
            else:
                self.st.obs.slots[k].acc_region = NULL
                self.st.obs.slots[k].map = -1

    cdef void _mass_terms(self):
        m = np.asarray(self.mass)
        I = np.asarray(self.inertia)
        self.inv_mass[:] = 1.0 / m
        self.inv_inertia[:] = np.where(I > 0, 1.0 / np.where(I > 0, I, 1.0), 0.0)
        self.st.p.rmax = float(np.max(self.radius)) if self.n_ > 0 else 0.0

    def _raise_cell(self):
        rc = nlist_cutoff(&self.st.nl, &self.st.p)
        w0 = cell_width(self.st.cell.H, 0)
        w1 = cell_width(self.st.cell.H, 1)
        raise ValueError(
            f"cell too small for the interaction range: the neighbour cutoff "
            f"2*max(R)+skin = {rc:.4g} must be below half the cell widths "
            f"({w0:.4g}, {w1:.4g}); use a larger cell (more particles) or a smaller skin")

    def _check(self, int code):
        if code == E_CELL:
            self._raise_cell()
        if code == E_MEMORY:
            raise MemoryError("chiralgran: cannot allocate the neighbour list")
        return code

    # ------------------------------------------------------------------ read-only facts
    @property
    def n(self):
        """Number of discs."""
        return self.n_

    @property
    def nthreads(self):
        return int(self.st.ig.nt)

    @property
    def t(self):
        """Simulation time."""
        return float(self.st.ig.t)

    @property
    def dt(self):
        return float(self.st.ig.dt)

    @property
    def step_count(self):
        return int(self.st.ig.step_count)

    @property
    def nbuilds(self):
        """Neighbour-list builds so far."""
        return int(self.st.nl.nbuilds)

    @property
    def npairs(self):
        return int(self.st.nl.npairs)

    @property
    def skin(self):
        return float(self.st.nl.skin)

    @property
    def overlap_limit(self):
        return float(self.st.ig.overlap_limit)

    @property
    def pbc(self):
        return (bool(self.st.cell.pbcx), bool(self.st.cell.pbcy))

    @property
    def rref(self):
        """Reference point of the drive's affine map (centre of mass at the start)."""
        return np.array([self.st.drive.rrefx, self.st.drive.rrefy])

    @property
    def cell_follows_drive(self):
        return bool(self.st.drive.cell_follows)

    @property
    def sllod(self):
        return bool(self.st.drive.sllod)

    @property
    def use_walls(self):
        return bool(self.st.p.use_walls)

    @property
    def use_ext(self):
        return bool(self.st.p.use_ext)

    @property
    def err_info(self):
        """(i, j, overlap) of the last overlap error, or (i, -1, 0) of a non-finite disc."""
        return self.err_info_

    @property
    def dirty(self):
        """True when the configuration changed since the last :meth:`prepare`."""
        return bool(self.dirty)

    def model(self):
        """The model parameters (dict)."""
        cp = self.st.m.cp
        return dict(kn=cp.kn, kt=cp.kt, zeta_n=cp.zeta_n, zeta_t=cp.zeta_t, mu=cp.mu,
                    eps=cp.eps, zeta=self.st.m.zeta, zeta_r=self.st.m.zeta_r,
                    rdrag_flow=bool(self.st.m.rdrag_flow), friction=bool(cp.friction),
                    sense_rule=int(cp.sense_rule), trunc=int(cp.trunc),
                    skin=float(self.st.nl.skin))

    def particles(self):
        """Copies of the particle state: dict(pos, vel, theta, omega) (N, 2) / (N,)."""
        return dict(pos=np.array(self.pos), vel=np.array(self.vel),
                    theta=np.array(self.theta), omega=np.array(self.omega))

    def masses(self):
        """Copies of (radius, mass, inertia, mobile)."""
        return (np.array(self.radius), np.array(self.mass), np.array(self.inertia),
                np.array(self.mobile, dtype=bool))

    def forces(self):
        """(F (N, 2), tau (N,)) of the contacts at the last step (what the integrator
        used; ASE's md=True forces), copies."""
        fb = np.asarray(self.fbuf)
        return np.array(fb[0, :, :2]), np.array(fb[0, :, 2])

    def cell(self):
        """(H, Hdot, Href) at the current time as 2x2 arrays (columns = cell vectors)."""
        return _m2(self.st.cell.H), _m2(self.st.cell.Hdot), _m2(self.st.cell.Href)

    def drive_matrices(self, double t):
        """(D, Ddot, Dddot) of the drive at time t, as 2x2 arrays."""
        cdef double g[3]
        drive_g(&self.st.drive, t, g)
        E = _m2(self.st.drive.E)
        return np.eye(2) + g[0] * E, g[1] * E, g[2] * E

    def velocity_gradient(self, int mode=0):
        """Streaming velocity gradient L (2x2) at the current time (mode as in
        ``drive_rates``: 0 central, 1 half-step, 2 predicted)."""
        cdef double V[4]
        cdef double L[4]
        cdef double A[4]
        drive_rates(&self.st.drive, self.st.ig.t, self.st.ig.dt, mode, V, L, A)
        return _m2(L)

    # ------------------------------------------------------------------ configuration
    def set_nthreads(self, int nt):
        self._threads(nt)

    def set_model(self, double kn, double kt, double zeta_n, double zeta_t, double mu,
                  double eps, double zeta, double zeta_r, bint rdrag_flow, bint friction,
                  int sense_rule=SENSE_FORCE, int trunc=TRUNC_TOTAL, double skin=0.3):
        """Contact law, drags and the Verlet skin (validated by the calculator)."""
        self.st.m.cp.kn = kn
        self.st.m.cp.kt = kt
        self.st.m.cp.zeta_n = zeta_n
        self.st.m.cp.zeta_t = zeta_t
        self.st.m.cp.mu = mu
        self.st.m.cp.eps = eps
        self.st.m.cp.friction = 1 if friction else 0
        self.st.m.cp.sense_rule = sense_rule
        self.st.m.cp.trunc = trunc
        self.st.m.zeta = zeta
        self.st.m.zeta_r = zeta_r
        self.st.m.rdrag_flow = 1 if rdrag_flow else 0
        if skin != self.st.nl.skin:
            self.st.nl.skin = skin
            self.st.nl.valid = 0
        self.dirty = True

    def set_integrator(self, double dt, bint second_order, double overlap_limit,
                       int rebuild_every=0):
        """Time step, scheme (second_order: verlet-predicted), the overlap stop and a
        forced rebuild period (0: skin criterion only)."""
        self.st.ig.dt = dt
        self.st.ig.second_order = 1 if second_order else 0
        self.st.ig.overlap_limit = overlap_limit
        self.st.ig.rebuild_every = rebuild_every
        self.dirty = True

    def set_cell(self, href, pbc):
        """Reference cell Href (2x2, columns = cell vectors) and periodicity; the list is
        rebuilt at the next :meth:`prepare`."""
        _set_m2(self.st.cell.Href, href)
        self.st.cell.pbcx = 1 if pbc[0] else 0
        self.st.cell.pbcy = 1 if pbc[1] else 0
        cell_update(&self.st.cell, &self.st.drive, self.st.ig.t)
        self.st.nl.valid = 0
        self.dirty = True

    def set_href(self, href):
        """Replace Href (restarts); the list is rebuilt at the next :meth:`prepare`."""
        _set_m2(self.st.cell.Href, href)
        cell_update(&self.st.cell, &self.st.drive, self.st.ig.t)
        self.st.nl.valid = 0
        self.dirty = True

    def set_drive(self, int kind, double amp, double omega, double phase, E,
                  bint cell_follows, bint sllod, double rrefx, double rrefy):
        """g(t) = amp sin(omega t + phase) (kind 1), amp t (kind 2) or 0 (kind 0); H(t)
        stays continuous: the old deformation is absorbed into Href."""
        cdef double Dold[4]
        cdef double Dnew[4]
        cdef double Dinv[4]
        cdef double tmp[4]
        if self.st.drive.cell_follows:
            drive_D(&self.st.drive, self.st.ig.t, Dold)
        else:
            Dold[0] = 1.0
            Dold[1] = 0.0
            Dold[2] = 0.0
            Dold[3] = 1.0
        self.st.drive.kind = kind
        self.st.drive.amp = amp
        self.st.drive.omega = omega
        self.st.drive.phase = phase
        _set_m2(self.st.drive.E, E)
        self.st.drive.cell_follows = 1 if cell_follows else 0
        self.st.drive.sllod = 1 if sllod else 0
        self.st.drive.rrefx = rrefx
        self.st.drive.rrefy = rrefy
        if cell_follows:
            drive_D(&self.st.drive, self.st.ig.t, Dnew)
            mat_inv(Dnew, Dinv)
            mat_mul(Dinv, Dold, tmp)
            mat_mul(tmp, self.st.cell.Href, self.st.cell.Href)
        cell_update(&self.st.cell, &self.st.drive, self.st.ig.t)
        self.dirty = True

    def set_particles(self, pos=None, vel=None, theta=None, omega=None, radius=None,
                      mass=None, inertia=None):
        """Copy the given particle arrays in (others unchanged).  The contact history is
        kept; a change of radii invalidates the list, a change of positions is checked
        against the skin at :meth:`prepare`."""
        if pos is not None:
            self.pos[...] = pos
        if vel is not None:
            self.vel[...] = vel
        if theta is not None:
            self.theta[...] = theta
        if omega is not None:
            self.omega[...] = omega
        if radius is not None:
            r = np.asarray(radius, float)
            if not np.array_equal(r, self.radius):
                self.radius[...] = r
                self.st.nl.valid = 0
        if mass is not None:
            self.mass[...] = mass
        if inertia is not None:
            self.inertia[...] = inertia
        if radius is not None or mass is not None or inertia is not None:
            self._mass_terms()
        self.dirty = True

    def set_walls(self, mobile, x0=None):
        """Mobile mask (N,) (False: a wall moved by the drive) and the walls' reference
        positions x0 (N, 2) in the undeformed frame."""
        mob = np.asarray(mobile, dtype=np.uint8)
        if not np.array_equal(mob, self.mobile):
            # wall-wall pairs are not listed: a new mask needs a new list
            self.mobile[...] = mob
            self.st.nl.valid = 0
        if x0 is not None:
            self.x0[...] = x0
        self.st.p.use_walls = 0 if np.all(self.mobile) else 1
        self.dirty = True

    def set_loads(self, force, torque):
        """Constant external forces (N, 2) and torques (N,)."""
        self.ext_force[...] = force
        self.ext_torque[...] = torque
        self.st.p.use_ext = 1 if (np.any(self.ext_force) or np.any(self.ext_torque)) else 0
        self.dirty = True

    def deform(self, pos, vel, x0, href):
        """Install an affinely deformed state (step strains): new positions, velocities,
        wall references and Href, keeping the Verlet list and its build state (an affine
        map keeps it valid up to the skin criterion, checked at the next step)."""
        self.pos[...] = pos
        self.vel[...] = vel
        self.x0[...] = x0
        _set_m2(self.st.cell.Href, href)
        cell_update(&self.st.cell, &self.st.drive, self.st.ig.t)
        self.dirty = True

    # ------------------------------------------------------------------ commit, evaluate, run
    def prepare(self, bint forces=True):
        """Commit the configuration: wrap and rebuild the list if it is invalid or the
        skin is violated, then (``forces``) compute the forces of the current state into
        the integrator's buffers.  Returns an error code (ERR_OVERLAP: see err_info)."""
        cdef int code
        if not self.st.nl.valid or nlist_needs_rebuild(&self.st.nl, &self.st.cell, &self.st.p,
                                                       self.st.drive.rrefx,
                                                       self.st.drive.rrefy):
            self._check(rebuild(&self.st, 0))
        self.dirty = False
        if not forces:
            return E_NONE
        with nogil:
            code = initial_forces(&self.st)
        if code == E_OVERLAP:
            self.err_info_ = (int(self.st.ig.err[1]), int(self.st.ig.err[2]),
                              float(self.st.ig.err[3]))
        return code

    def rebuild_list(self):
        """Wrap the positions, flip the box if due and rebuild the Verlet list now (keeping
        the history and the integrator's forces); a commit like :meth:`prepare`."""
        self._check(rebuild(&self.st, 0))
        self.dirty = False

    def evaluate(self, Evaluation out, bint stress=True, bint energy=True, bint pairs=False):
        """Forces, torques, one-body terms, stress and energy of the current state (full
        step velocities, committed history) into ``out``; nothing else changes.  Returns
        an error code (ERR_OVERLAP: ``out.overlap`` names the pair)."""
        cdef ForceOut fo
        cdef int code
        if self.dirty or not self.st.nl.valid:
            raise RuntimeError("chiralgran engine: the state changed since prepare(); "
                               "commit it first")
        if out.n != self.n_ or out.nt != self.st.ig.nt:
            out._alloc(self.n_, self.st.ig.nt)
        if pairs and out.pfn.shape[0] < self.st.nl.npairs:
            out.pfn = np.zeros(self.st.nl.npairs)
            out.pft = np.zeros(self.st.nl.npairs)
        fo.fb = _dp(out.fbuf)
        fo.ob = _dp(out.obuf)
        fo.sb = _dp(out.sbuf)
        fo.rb = _dp(out.rbuf)
        fo.rstride = 4
        fo.nmaps = 0
        fo.pfn = _dp(out.pfn) if pairs else NULL
        fo.pft = _dp(out.pft) if pairs else NULL
        fo.want_stress = 1 if stress else 0
        fo.want_energy = 1 if energy else 0
        with nogil:
            code = evaluate_forces(&self.st, 0, 0, self.st.p.vel, self.st.p.omega, &fo, NULL)
        memcpy(out.stress, fo.stress, 4 * sizeof(double))
        out.energy_ = fo.energy
        out.have_onebody = fo.have_onebody
        memcpy(out.err, fo.err, 4 * sizeof(double))
        out.npairs = self.st.nl.npairs if pairs else 0
        return code

    def run(self, long long nsteps):
        """Advance nsteps velocity-Verlet steps.  Returns (error_code, steps_done)."""
        cdef long long done = 0
        cdef int code
        cdef double errbuf[4]
        if self.dirty:
            raise RuntimeError("chiralgran engine: the state changed since prepare(); "
                               "commit it first")
        errbuf[0] = 0.0
        with nogil:
            code = verlet_run(&self.st, nsteps, &done, errbuf)
        if code == E_OVERLAP:
            self.err_info_ = (int(errbuf[1]), int(errbuf[2]), errbuf[3])
        elif code == E_NONFINITE:
            bad = ~(np.isfinite(np.asarray(self.vel)).all(axis=1) & np.isfinite(self.omega))
            self.err_info_ = (int(np.argmax(bad)), -1, 0.0)
        elif code != E_NONE:
            self._check(code)
        return code, done

    # ------------------------------------------------------------------ neighbour list
    def pairs(self):
        """The Verlet list and history: (i, j, image, s, state, fn, ft) arrays (copies);
        fn, ft are those of the last step recorded (see :meth:`record_pair_forces`)."""
        cdef int m = self.st.nl.npairs
        cdef int i, k
        ii = np.empty(m, dtype=np.int32)
        jj = np.empty(m, dtype=np.int32)
        kk = np.empty(m, dtype=np.uint8)
        ss = np.empty(m)
        st = np.empty(m, dtype=np.uint8)
        fn = np.empty(m)
        ft = np.empty(m)
        cdef int[::1] iv = ii
        cdef int[::1] jv = jj
        cdef unsigned char[::1] kv = kk
        cdef double[::1] sv = ss
        cdef unsigned char[::1] stv = st
        cdef double[::1] fnv = fn
        cdef double[::1] ftv = ft
        for i in range(self.n_):
            for k in range(self.st.nl.start[i], self.st.nl.start[i + 1]):
                iv[k] = i
        for k in range(m):
            jv[k] = self.st.nl.nbr[k]
            kv[k] = self.st.nl.img[k]
            sv[k] = self.st.nl.hist[k]
            stv[k] = self.st.nl.state[k]
            fnv[k] = self.st.nl.pfn[k]
            ftv[k] = self.st.nl.pft[k]
        return ii, jj, kk, ss, st, fn, ft

    def record_pair_forces(self, bint on):
        """Count one observer that wants each step's pair forces stored (on) or no longer
        (off); they are recorded while any observer wants them."""
        self.pair_recorders = max(0, self.pair_recorders + (1 if on else -1))
        self.st.obs.record_pairs = 1 if self.pair_recorders > 0 else 0

    cdef void _install_pairs(self, ii, jj, kk, ss, st):
        cdef int m = len(jj)
        cdef int k, i
        cdef int[::1] b = np.ascontiguousarray(jj, dtype=np.int32)
        cdef unsigned char[::1] c = np.ascontiguousarray(kk, dtype=np.uint8)
        cdef double[::1] s = np.ascontiguousarray(ss, dtype=np.float64)
        cdef unsigned char[::1] z = np.ascontiguousarray(st, dtype=np.uint8)
        if nlist_reserve(&self.st.nl, max(m, 16)) != E_NONE:
            raise MemoryError("chiralgran: cannot allocate the neighbour list")
        counts = np.bincount(np.asarray(ii, dtype=np.int64), minlength=self.n_)
        starts = np.zeros(self.n_ + 1, dtype=np.int64)
        np.cumsum(counts, out=starts[1:])
        for i in range(self.n_ + 1):
            self.st.nl.start[i] = starts[i]
        for k in range(m):
            self.st.nl.nbr[k] = b[k]
            self.st.nl.img[k] = c[k]
            self.st.nl.hist[k] = s[k]
            self.st.nl.state[k] = z[k]
            self.st.nl.pfn[k] = 0.0
            self.st.nl.pft[k] = 0.0
        self.st.nl.npairs = m

    def _buffers(self):
        """Copies of every array the engine owns, scratch included (for the tests that
        check that an evaluation changes nothing)."""
        ii, jj, kk, ss, st, fn, ft = self.pairs()
        out = dict(pos=self.pos, vel=self.vel, theta=self.theta, omega=self.omega,
                   radius=self.radius, mass=self.mass, inertia=self.inertia,
                   inv_mass=self.inv_mass, inv_inertia=self.inv_inertia, mobile=self.mobile,
                   x0=self.x0, ext_force=self.ext_force, ext_torque=self.ext_torque,
                   fbuf=self.fbuf, obuf=self.obuf, sbuf=self.sbuf, vpred=self.vpred,
                   wpred=self.wpred, rbuf=self.rbuf, pair_i=ii, pair_j=jj, pair_image=kk,
                   pair_s=ss, pair_state=st, pair_fn=fn, pair_ft=ft,
                   pos_build=np.array(<double[:self.n_, :2]> self.st.nl.pos_build)
                   if self.n_ else np.zeros((0, 2)))
        out = {k: np.array(v) for k, v in out.items()}
        out["scalars"] = np.array([self.st.ig.t, self.st.ig.step_count, self.st.nl.nbuilds,
                                   self.st.ig.have_onebody, self.st.nl.valid,
                                   self.st.cell.H[0], self.st.cell.H[1], self.st.cell.H[2],
                                   self.st.cell.H[3], self.st.cell.Href[0],
                                   self.st.cell.Href[1], self.st.cell.Href[2],
                                   self.st.cell.Href[3]], dtype=float)
        return out

    # ------------------------------------------------------------------ full state
    def get_state(self):
        """Everything needed to continue bit for bit, as a dict of numpy arrays/scalars."""
        ii, jj, kk, ss, st, _, _ = self.pairs()
        H, Hd, Href = self.cell()
        F, tau = self.forces()
        m = self.model()
        d = dict(
            pos=np.array(self.pos), vel=np.array(self.vel), theta=np.array(self.theta),
            omega=np.array(self.omega), radius=np.array(self.radius),
            mass=np.array(self.mass), inertia=np.array(self.inertia),
            mobile=np.array(self.mobile), x0=np.array(self.x0),
            ext_force=np.array(self.ext_force), ext_torque=np.array(self.ext_torque),
            use_ext=bool(self.st.p.use_ext), use_walls=bool(self.st.p.use_walls),
            forces=F, torques=tau, onebody=np.array(self.obuf),
            have_onebody=bool(self.st.ig.have_onebody),
            href=Href, pbc=np.array([self.st.cell.pbcx, self.st.cell.pbcy]),
            gkind=int(self.st.drive.kind), gamp=float(self.st.drive.amp),
            gomega=float(self.st.drive.omega), gphase=float(self.st.drive.phase),
            E=_m2(self.st.drive.E), cell_follows_drive=bool(self.st.drive.cell_follows),
            sllod=bool(self.st.drive.sllod), rref=self.rref, t=float(self.st.ig.t),
            dt=float(self.st.ig.dt), step_count=int(self.st.ig.step_count),
            nbuilds=int(self.st.nl.nbuilds), second_order=bool(self.st.ig.second_order),
            rebuild_every=int(self.st.ig.rebuild_every),
            skin=float(self.st.nl.skin), overlap_limit=float(self.st.ig.overlap_limit),
            pair_i=ii, pair_j=jj, pair_image=kk, pair_s=ss, pair_state=st,
            pos_build=np.array(<double[:self.n_, :2]> self.st.nl.pos_build) if self.n_ else
            np.zeros((0, 2)),
            h_build=_m2(self.st.nl.Hb), list_valid=bool(self.st.nl.valid),
        )
        for k in MODEL_KEYS:
            d[k] = m[k]
        return d

    def set_state(self, d):
        """Inverse of :meth:`get_state` (the engine must have the same N).  States written
        before the flow-frame drag or the sense rules existed read as the lab frame and
        the force rule."""
        cdef int k
        if len(d["pos"]) != self.n_:
            raise ValueError(f"state has {len(d['pos'])} particles, engine has {self.n_}")
        arrays = dict(pos=self.pos, vel=self.vel, theta=self.theta, omega=self.omega,
                      radius=self.radius, mass=self.mass, inertia=self.inertia, x0=self.x0,
                      ext_force=self.ext_force, ext_torque=self.ext_torque)
        for key, arr in arrays.items():
            arr[...] = d[key]
        self.mobile[...] = np.asarray(d["mobile"], dtype=np.uint8)
        self._mass_terms()
        self.st.p.use_ext = 1 if d["use_ext"] else 0
        self.st.p.use_walls = 1 if d["use_walls"] else 0
        self.set_model(d["kn"], d["kt"], d["zeta_n"], d["zeta_t"], d["mu"], d["eps"],
                       d["zeta"], d["zeta_r"], bool(d.get("rdrag_flow", False)),
                       bool(d["friction"]), int(d.get("sense_rule", SENSE_FORCE)),
                       int(d.get("trunc", TRUNC_TOTAL)), float(d["skin"]))
        self.st.ig.dt = float(d["dt"])
        self.st.ig.second_order = 1 if d["second_order"] else 0
        self.st.ig.overlap_limit = float(d["overlap_limit"])
        self.st.ig.rebuild_every = int(d.get("rebuild_every", 0))
        self.st.ig.t = 0.0
        self.st.drive.cell_follows = 0
        _set_m2(self.st.cell.Href, d["href"])
        self.st.cell.pbcx = 1 if d["pbc"][0] else 0
        self.st.cell.pbcy = 1 if d["pbc"][1] else 0
        cell_update(&self.st.cell, &self.st.drive, 0.0)
        self.set_drive(int(d["gkind"]), float(d["gamp"]), float(d["gomega"]),
                       float(d["gphase"]), d["E"], False, bool(d["sllod"]),
                       float(d["rref"][0]), float(d["rref"][1]))
        self.st.drive.cell_follows = 1 if d["cell_follows_drive"] else 0
        self.st.ig.t = float(d["t"])
        _set_m2(self.st.cell.Href, d["href"])
        cell_update(&self.st.cell, &self.st.drive, self.st.ig.t)
        self.st.ig.step_count = int(d["step_count"])
        self.st.nl.nbuilds = int(d["nbuilds"])
        fb = np.asarray(self.fbuf)
        fb[0, :, :2] = d["forces"]
        fb[0, :, 2] = d["torques"]
        self.obuf[...] = d["onebody"]
        self.st.ig.have_onebody = 1 if d["have_onebody"] else 0
        self._install_pairs(d["pair_i"], d["pair_j"], d["pair_image"], d["pair_s"],
                            d["pair_state"])
        pb = np.ascontiguousarray(d["pos_build"], dtype=np.float64)
        if self.n_:
            memcpy(self.st.nl.pos_build, _dp(pb), 2 * self.n_ * sizeof(double))
        _set_m2(self.st.nl.Hb, d["h_build"])
        self.st.nl.valid = 1 if d["list_valid"] else 0
        self._bind()
        self.dirty = not self.st.nl.valid

    # ------------------------------------------------------------------ observer slots
    def slot_open(self, regions=None):
        """Open an accumulator slot (inactive, zeroed); ``regions`` (N,) int assigns discs
        to regions 0..R-1 (-1: none).  Returns the slot id."""
        cdef int s, mp = -1, nreg = 0
        for s in range(MAX_SLOTS):
            if s >= self.st.obs.nslots or self.st.obs.slots[s].time < 0:
                break
        else:
            raise RuntimeError(f"chiralgran engine: more than {MAX_SLOTS} stress observers")
        if regions is not None:
            reg = np.ascontiguousarray(regions, dtype=np.int32)
            if reg.shape != (self.n_,):
                raise ValueError(f"regions must have shape ({self.n_},), got {reg.shape}")
            nreg = int(reg.max()) + 1 if reg.size and reg.max() >= 0 else 0
            if nreg > 0:
                if len(self.maps) >= MAX_MAPS:
                    raise RuntimeError(f"chiralgran engine: more than {MAX_MAPS} region maps")
                self.maps.append((reg, nreg, s))
                mp = len(self.maps) - 1
                self.slot_region[s] = np.zeros((2, nreg, 4))
                self._alloc_rb()
        self.slot_map[s] = mp
        memset(&self.st.obs.slots[s], 0, sizeof(self.st.obs.slots[s]))
        self.st.obs.slots[s].map = mp
        if s >= self.st.obs.nslots:
            self.st.obs.nslots = s + 1
        self._bind()
        return s

    def _slot(self, int s):
        if s < 0 or s >= self.st.obs.nslots or self.st.obs.slots[s].time < 0:
            raise ValueError(f"no open stress slot {s}")

    def slot_activate(self, int s, bint on):
        """Start (on) or pause (off) the accumulation of slot s."""
        self._slot(s)
        self.st.obs.slots[s].active = 1 if on else 0

    def slot_reset(self, int s):
        """Zero slot s's accumulators."""
        self._slot(s)
        memset(self.st.obs.slots[s].acc, 0, 4 * sizeof(double))
        memset(self.st.obs.slots[s].acc_raw, 0, 4 * sizeof(double))
        self.st.obs.slots[s].time = 0.0
        if self.slot_region[s] is not None:
            self.slot_region[s][...] = 0.0

    def slot_read(self, int s):
        """(time, integral of raw / area dt (2, 2), region integrals (R, 2, 2) or None,
        integral of raw dt (2, 2), region integral of raw dt or None, (amin, amax)): the
        time-averaged IK stress is -integral / time; with a constant area it equals
        -(integral of raw dt / time) / area."""
        self._slot(s)
        sl = self.st.obs.slots[s]
        reg = reg_raw = None
        if self.slot_region[s] is not None:
            r = np.array(self.slot_region[s])
            reg, reg_raw = r[0].reshape(-1, 2, 2), r[1].reshape(-1, 2, 2)
        return (float(sl.time), _m2(sl.acc), reg, _m2(sl.acc_raw), reg_raw,
                (float(sl.amin), float(sl.amax)))

    def slot_close(self, int s):
        """Close slot s (its id can be reused)."""
        self._slot(s)
        mp = self.slot_map[s]
        if mp >= 0:
            del self.maps[mp]
            for k in range(MAX_SLOTS):
                if self.slot_map[k] > mp:
                    self.slot_map[k] -= 1
            self.slot_region[s] = None
            self._alloc_rb()
        self.slot_map[s] = -1
        memset(&self.st.obs.slots[s], 0, sizeof(self.st.obs.slots[s]))
        self.st.obs.slots[s].time = -1.0          # closed
        self._bind()
