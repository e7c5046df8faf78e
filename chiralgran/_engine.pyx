# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled core of chiralgran: neighbour list, contact forces, Lees-Edwards stepping.

Private module.  Use :class:`chiralgran.ChiralGranular` and
:class:`chiralgran.DrivenDynamics`; docs/model.md states every equation implemented here.

Layout: particle arrays are C-contiguous float64, (N, 2) for vectors.  The half
Verlet list stores, for every i, the neighbours j > i sorted by j, each with the index
(0..8) of its periodic image k = (kx, ky) in {-1, 0, 1}^2 so that
r_ij = r_i - r_j - H k.  Positions are wrapped into the cell and the cell is reduced
(box flip) only when the list is rebuilt, so k is constant between rebuilds.
"""
import numpy as np
cimport numpy as cnp
from libc.math cimport sqrt, floor, fabs, sin, cos, INFINITY
from libc.stdlib cimport malloc, realloc, free
from libc.string cimport memset, memcpy
from cython.parallel cimport prange, parallel, threadid

from chiralgran._friction cimport ContactParams, ContactOut, contact_law

cnp.import_array()

# drive kinds (g(t) in D(t) = I + g(t) E)
cdef enum:
    G_NONE = 0
    G_SIN = 1
    G_LINEAR = 2

# error codes returned by the stepping loop
cdef enum:
    E_NONE = 0
    E_NONFINITE = 1
    E_OVERLAP = 2
    E_CELL = 3

ERR_NONE = E_NONE
ERR_NONFINITE = E_NONFINITE
ERR_OVERLAP = E_OVERLAP
ERR_CELL = E_CELL


cdef struct Sys:
    int n
    double* pos
    double* velh      # velocity used for the history increment (half step when stepping)
    double* vels      # velocity used for dashpots / sliding sense / drag
    double* omh
    double* oms
    double* radius
    int* start
    int* nbr
    unsigned char* img
    double* hist
    unsigned char* state
    double* pfn
    double* pft
    int store_pair
    double imgx[9]
    double imgy[9]
    double imgvx[9]   # H-dot k   (with vels)
    double imgvy[9]
    double imghx[9]   # (H_{n+1} - H_n)/dt k  (with velh)
    double imghy[9]
    ContactParams cp
    int stepping
    int second_order
    double dt
    int want_stress
    int want_energy
    int* region
    int nregion
    double overlap_limit
    # buffers (raw pointers into the engine's numpy arrays; filled by _fill_sys)
    int nt            # OpenMP threads
    double* fb        # (nt, n, 3) force/torque thread buffers
    double* sb        # (nt, 8) stress/energy thread buffers
    double* rb        # (nt, max(1, nregion), 4) region stress thread buffers
    int rstride       # 4 * max(1, nregion)
    double* ob        # (n, 3) one-body forces
    double* ef        # (n, 2) external forces
    double* et        # (n,) external torques
    double* mass      # (n,)


cdef struct Kick:
    # second half kick fused into the per-particle pass of the force evaluation
    double hdt
    const double* im      # 1/m
    const double* iI      # 1/I (0 where I = 0)
    int rot               # integrate spins
    int walls             # walls present: their velocity is set to the predicted one
    double* v
    double* w
    const double* vp
    const unsigned char* mob
    double* cbuf          # per-chunk NaN/inf probe (nt doubles)


cdef inline int _cb(int c, int n, int nc) noexcept nogil:
    """First index of chunk c when 0..n-1 is split into nc contiguous chunks (chunk c is
    [_cb(c), _cb(c + 1))).  Used as lo = _cb(...) inside prange so lo is thread-private."""
    return <int> ((<long long> c * n) // nc)


cdef inline void _kick(const double* fb, const double* ob, bint onebody, int i, double hdt,
                       double im, double iI, bint rot, const double* vin, const double* win,
                       double* vout, double* wout) noexcept nogil:
    """Half kick of disc i with the total force (interaction fb + one-body ob):
    vout = vin + (dt/2) F/m, wout = win + (dt/2) tau/I (in place when vin is vout)."""
    cdef double fx = fb[3 * i]
    cdef double fy = fb[3 * i + 1]
    cdef double tz = fb[3 * i + 2]
    if onebody:
        fx = fx + ob[3 * i]
        fy = fy + ob[3 * i + 1]
        tz = tz + ob[3 * i + 2]
    vout[2 * i] = vin[2 * i] + hdt * fx * im
    vout[2 * i + 1] = vin[2 * i + 1] + hdt * fy * im
    if rot:
        wout[i] = win[i] + hdt * tz * iI


cdef inline int _imidx(int kx, int ky) noexcept nogil:
    return (kx + 1) * 3 + (ky + 1)


cdef void _row(Sys* S, int i, double* fb, double* sb, double* rb, double* err) noexcept nogil:
    """All contacts (i, j > i) of row i.  fb: (N, 3) thread buffer [fx, fy, tau];
    sb: [sxx, sxy, syx, syy, energy]; rb: region stress buffer (nregion, 4);
    err: [flag, i, j, overlap]."""
    cdef int kk, j, im
    cdef double dx, dy, d2, d, nx, ny, tx, ty, rsum, delta, ai, aj, vx, vy, vn, vt
    cdef double hx, hy, mx, my, dm, vtm, s0, s_trial, fx, fy, ri, rj, sxx, sxy, syx, syy
    cdef ContactOut co
    cdef int ri_reg, rj_reg
    ri = S.radius[i]
    for kk in range(S.start[i], S.start[i + 1]):
        j = S.nbr[kk]
        im = S.img[kk]
        rj = S.radius[j]
        dx = S.pos[2 * i] - S.pos[2 * j] - S.imgx[im]
        dy = S.pos[2 * i + 1] - S.pos[2 * j + 1] - S.imgy[im]
        rsum = ri + rj
        d2 = dx * dx + dy * dy
        if d2 >= rsum * rsum:
            if S.stepping:
                S.hist[kk] = 0.0
                S.state[kk] = 0
            if S.store_pair:
                S.pfn[kk] = 0.0
                S.pft[kk] = 0.0
            continue
        d = sqrt(d2)
        nx = dx / d
        ny = dy / d
        tx = -ny
        ty = nx
        delta = rsum - d
        if delta > S.overlap_limit * (ri if ri < rj else rj) and err[0] == 0.0:
            err[0] = 1.0
            err[1] = i
            err[2] = j
            err[3] = delta
        ai = ri * d / rsum
        aj = rj * d / rsum
        vx = S.vels[2 * i] - S.vels[2 * j] - S.imgvx[im]
        vy = S.vels[2 * i + 1] - S.vels[2 * j + 1] - S.imgvy[im]
        vn = vx * nx + vy * ny
        vt = vx * tx + vy * ty - (ai * S.oms[i] + aj * S.oms[j])
        s_trial = 0.0
        if S.cp.friction:
            s0 = S.hist[kk] if S.state[kk] != 0 else 0.0
            if S.stepping:
                if S.second_order:
                    # history increment at the mid-step geometry and half-step velocity
                    hx = S.velh[2 * i] - S.velh[2 * j] - S.imghx[im]
                    hy = S.velh[2 * i + 1] - S.velh[2 * j + 1] - S.imghy[im]
                    mx = dx - 0.5 * S.dt * hx
                    my = dy - 0.5 * S.dt * hy
                    dm = sqrt(mx * mx + my * my)
                    vtm = (-hx * my + hy * mx) / dm - dm / rsum * (ri * S.omh[i] + rj * S.omh[j])
                    s_trial = s0 + S.dt * vtm
                else:
                    s_trial = s0 + S.dt * vt
            else:
                s_trial = s0
        contact_law(&S.cp, delta, vn, vt, s_trial, &co)
        if S.stepping:
            S.hist[kk] = co.s_new
            S.state[kk] = 1 if co.sliding == 0 else (2 if co.sliding > 0 else 3)
        if S.store_pair:
            S.pfn[kk] = co.fn
            S.pft[kk] = co.ft
        fx = co.fn * nx + co.ft * tx
        fy = co.fn * ny + co.ft * ty
        fb[3 * i] += fx
        fb[3 * i + 1] += fy
        fb[3 * j] -= fx
        fb[3 * j + 1] -= fy
        if S.cp.friction:
            fb[3 * i + 2] -= ai * co.ft
            fb[3 * j + 2] -= aj * co.ft
        if S.want_stress:
            sxx = fx * dx
            sxy = fx * dy
            syx = fy * dx
            syy = fy * dy
            sb[0] += sxx
            sb[1] += sxy
            sb[2] += syx
            sb[3] += syy
            if S.nregion > 0:
                ri_reg = S.region[i]
                rj_reg = S.region[j]
                if ri_reg >= 0:
                    rb[4 * ri_reg] += 0.5 * sxx
                    rb[4 * ri_reg + 1] += 0.5 * sxy
                    rb[4 * ri_reg + 2] += 0.5 * syx
                    rb[4 * ri_reg + 3] += 0.5 * syy
                if rj_reg >= 0:
                    rb[4 * rj_reg] += 0.5 * sxx
                    rb[4 * rj_reg + 1] += 0.5 * sxy
                    rb[4 * rj_reg + 2] += 0.5 * syx
                    rb[4 * rj_reg + 3] += 0.5 * syy
        if S.want_energy:
            sb[4] += 0.5 * S.cp.kn * delta * delta
            if S.cp.friction:
                sb[4] += 0.5 * S.cp.kt * co.s_new * co.s_new


cdef inline void _mat_inv(const double* a, double* out) noexcept nogil:
    cdef double det = a[0] * a[3] - a[1] * a[2]
    out[0] = a[3] / det
    out[1] = -a[1] / det
    out[2] = -a[2] / det
    out[3] = a[0] / det


cdef inline void _mat_mul(const double* a, const double* b, double* out) noexcept nogil:
    # row-major 2x2: [a0 a1; a2 a3]
    cdef double o0 = a[0] * b[0] + a[1] * b[2]
    cdef double o1 = a[0] * b[1] + a[1] * b[3]
    cdef double o2 = a[2] * b[0] + a[3] * b[2]
    cdef double o3 = a[2] * b[1] + a[3] * b[3]
    out[0] = o0
    out[1] = o1
    out[2] = o2
    out[3] = o3


cdef class Engine:
    """State and kernels of one simulation (private; see DrivenDynamics).

    Matrices are row-major 2x2 arrays.  The cell is H(t) = D(t) Href with the cell
    vectors as the columns of H; D(t) = I + g(t) E is the drive's deformation gradient.
    """
    cdef public int n
    cdef public object pos, vel, theta, omega, radius, mass, inertia, ext_force, ext_torque
    cdef public object mobile, region, x0, pos_build, vpred, wpred
    cdef object fbuf, sbuf, rbuf, obuf
    cdef public bint have_onebody
    cdef public int nthreads
    # parameters
    cdef public double kn, kt, zeta_n, zeta_t, mu, eps, zeta, zeta_r
    cdef public bint friction, second_order, use_ext, use_walls, sllod, cell_follows_drive
    cdef public bint rdrag_flow
    cdef public double skin, overlap_limit
    cdef public int rebuild_every
    cdef public bint want_stress, want_energy, accumulate, store_pair
    cdef public int nregion
    # cell and drive
    cdef double Href[4]
    cdef double H[4]
    cdef double Hinv[4]
    cdef double Hdot[4]
    cdef double Hb[4]
    cdef public int pbcx, pbcy
    cdef public int gkind
    cdef public double gamp, gomega, gphase
    cdef double E[4]
    cdef public double rrefx, rrefy
    cdef public double t, dt
    cdef public long long step_count
    # neighbour list
    cdef int* start
    cdef int* nbr
    cdef unsigned char* img
    cdef double* hist
    cdef unsigned char* state
    cdef double* pfn
    cdef double* pft
    cdef int cap
    cdef public int npairs
    cdef public long long nbuilds
    cdef public bint list_valid
    # results of the last force evaluation
    cdef public double energy
    cdef double sraw[4]
    cdef public object region_raw
    cdef public double acc_time
    cdef public object acc_stress, acc_region
    cdef public object err_info

    def __cinit__(self):
        self.start = NULL
        self.nbr = NULL
        self.img = NULL
        self.hist = NULL
        self.state = NULL
        self.pfn = NULL
        self.pft = NULL
        self.cap = 0
        self.npairs = 0

    def __dealloc__(self):
        free(self.start)
        free(self.nbr)
        free(self.img)
        free(self.hist)
        free(self.state)
        free(self.pfn)
        free(self.pft)

    def __init__(self, int n, int nthreads=1):
        self.n = n
        self.nthreads = max(1, nthreads)
        self.pos = np.zeros((n, 2))
        self.vel = np.zeros((n, 2))
        self.theta = np.zeros(n)
        self.omega = np.zeros(n)
        self.radius = np.ones(n)
        self.mass = np.ones(n)
        self.inertia = np.ones(n)
        self.ext_force = np.zeros((n, 2))
        self.ext_torque = np.zeros(n)
        self.mobile = np.ones(n, dtype=np.uint8)
        self.region = -np.ones(n, dtype=np.int32)
        self.x0 = np.zeros((n, 2))
        self.pos_build = np.zeros((n, 2))
        self.vpred = np.zeros((n, 2))
        self.wpred = np.zeros(n)
        self.fbuf = np.zeros((self.nthreads, n, 3))
        self.obuf = np.zeros((n, 3))
        self.have_onebody = False
        self.sbuf = np.zeros((self.nthreads, 8))
        self.nregion = 0
        self.rbuf = np.zeros((self.nthreads, 1, 4))
        self.region_raw = np.zeros((1, 4))
        self.acc_stress = np.zeros(4)
        self.acc_region = np.zeros((1, 4))
        self.acc_time = 0.0
        self.start = <int*> malloc((n + 1) * sizeof(int))
        memset(self.start, 0, (n + 1) * sizeof(int))
        self._reserve(max(16, 8 * n))
        self.skin = 0.3
        self.overlap_limit = INFINITY
        self.rebuild_every = 0
        self.kn = 1.0
        self.kt = 0.0
        self.zeta_n = 0.0
        self.zeta_t = 0.0
        self.mu = 0.0
        self.eps = 0.0
        self.zeta = 0.0
        self.zeta_r = 0.0
        self.rdrag_flow = False
        self.friction = False
        self.second_order = True
        self.gkind = G_NONE
        self.gamp = 0.0
        self.gomega = 0.0
        self.gphase = 0.0
        self.E[0] = 0.0
        self.E[1] = 0.0
        self.E[2] = 0.0
        self.E[3] = 0.0
        self.pbcx = 1
        self.pbcy = 1
        self.cell_follows_drive = False
        self.sllod = False
        self.use_walls = False
        self.use_ext = False
        self.t = 0.0
        self.dt = 0.01
        self.step_count = 0
        self.nbuilds = 0
        self.list_valid = False
        self.err_info = None

    cdef void _reserve(self, int cap):
        if cap <= self.cap:
            return
        self.nbr = <int*> realloc(self.nbr, cap * sizeof(int))
        self.img = <unsigned char*> realloc(self.img, cap * sizeof(unsigned char))
        self.hist = <double*> realloc(self.hist, cap * sizeof(double))
        self.state = <unsigned char*> realloc(self.state, cap * sizeof(unsigned char))
        self.pfn = <double*> realloc(self.pfn, cap * sizeof(double))
        self.pft = <double*> realloc(self.pft, cap * sizeof(double))
        if self.nbr == NULL or self.img == NULL or self.hist == NULL or self.state == NULL \
                or self.pfn == NULL or self.pft == NULL:
            raise MemoryError("chiralgran: cannot allocate the neighbour list")
        self.cap = cap

    # ------------------------------------------------------------------ cell & drive
    def set_cell(self, href, pbc):
        """Set the reference cell Href (2x2, columns = cell vectors) and periodicity."""
        cdef double[:, ::1] h = np.ascontiguousarray(href, dtype=np.float64)
        self.Href[0] = h[0, 0]
        self.Href[1] = h[0, 1]
        self.Href[2] = h[1, 0]
        self.Href[3] = h[1, 1]
        self.pbcx = 1 if pbc[0] else 0
        self.pbcy = 1 if pbc[1] else 0
        self._update_cell(self.t)
        self.list_valid = False

    def set_drive(self, int kind, double amp, double omega, double phase, E,
                  bint cell_follows, bint sllod, double rrefx, double rrefy):
        """g(t) = amp*sin(omega*t + phase) (kind 1), amp*t (kind 2) or 0 (kind 0)."""
        cdef double[:, ::1] e = np.ascontiguousarray(E, dtype=np.float64)
        # keep H(t) continuous: absorb the old deformation into Href
        cdef double Dold[4]
        cdef double Dnew[4]
        cdef double Dinv[4]
        cdef double tmp[4]
        if self.cell_follows_drive:
            self._D(self.t, Dold)
        else:
            Dold[0] = 1.0
            Dold[1] = 0.0
            Dold[2] = 0.0
            Dold[3] = 1.0
        self.gkind = kind
        self.gamp = amp
        self.gomega = omega
        self.gphase = phase
        self.E[0] = e[0, 0]
        self.E[1] = e[0, 1]
        self.E[2] = e[1, 0]
        self.E[3] = e[1, 1]
        self.cell_follows_drive = cell_follows
        self.sllod = sllod
        self.rrefx = rrefx
        self.rrefy = rrefy
        if cell_follows:
            self._D(self.t, Dnew)
            _mat_inv(Dnew, Dinv)
            _mat_mul(Dinv, Dold, tmp)
            _mat_mul(tmp, self.Href, self.Href)
        self._update_cell(self.t)

    cdef void _g(self, double t, double* g) noexcept nogil:
        # g, g', g''
        cdef double a
        if self.gkind == G_SIN:
            a = self.gomega * t + self.gphase
            g[0] = self.gamp * sin(a)
            g[1] = self.gamp * self.gomega * cos(a)
            g[2] = -self.gamp * self.gomega * self.gomega * sin(a)
        elif self.gkind == G_LINEAR:
            g[0] = self.gamp * t
            g[1] = self.gamp
            g[2] = 0.0
        else:
            g[0] = 0.0
            g[1] = 0.0
            g[2] = 0.0

    cdef void _D(self, double t, double* D) noexcept nogil:
        cdef double g[3]
        self._g(t, g)
        D[0] = 1.0 + g[0] * self.E[0]
        D[1] = g[0] * self.E[1]
        D[2] = g[0] * self.E[2]
        D[3] = 1.0 + g[0] * self.E[3]

    cdef void _rates(self, double t, int mode, double* V, double* L, double* A) noexcept nogil:
        """Discrete drive rates at time t, consistent with the integrator (docs/model.md).

        mode 0 (central, full-step velocities): V = (D(t+dt) - D(t-dt)) / 2dt
        mode 1 (half-step velocities):          V = (D(t) - D(t-dt)) / dt
        mode 2 (predicted velocities):          V = (3D(t) - 4D(t-dt) + D(t-2dt)) / 2dt
        L = V D(t)^-1 (streaming velocity gradient),
        A = (D(t+dt) - 2D(t) + D(t-dt)) / dt^2 D(t)^-1 (SLLOD acceleration gradient), so that
        velocity Verlet moves an affine state exactly with the cell.
        """
        cdef double Dm[4]
        cdef double D0[4]
        cdef double Dp[4]
        cdef double Dmm[4]
        cdef double Dinv[4]
        cdef double acc[4]
        cdef double h = self.dt
        cdef int k
        self._D(t - h, Dm)
        self._D(t, D0)
        self._D(t + h, Dp)
        if mode == 2:
            self._D(t - 2 * h, Dmm)
        for k in range(4):
            if mode == 0:
                V[k] = (Dp[k] - Dm[k]) / (2 * h)
            elif mode == 1:
                V[k] = (D0[k] - Dm[k]) / h
            else:
                V[k] = (3 * D0[k] - 4 * Dm[k] + Dmm[k]) / (2 * h)
            acc[k] = (Dp[k] - 2 * D0[k] + Dm[k]) / (h * h)
        _mat_inv(D0, Dinv)
        _mat_mul(V, Dinv, L)
        _mat_mul(acc, Dinv, A)

    cdef void _update_cell(self, double t) noexcept nogil:
        """H(t) = D(t) Href, dH/dt and H^-1 at time t."""
        cdef double g[3]
        cdef double D[4]
        cdef double Dd[4]
        if self.cell_follows_drive:
            self._g(t, g)
            D[0] = 1.0 + g[0] * self.E[0]
            D[1] = g[0] * self.E[1]
            D[2] = g[0] * self.E[2]
            D[3] = 1.0 + g[0] * self.E[3]
            Dd[0] = g[1] * self.E[0]
            Dd[1] = g[1] * self.E[1]
            Dd[2] = g[1] * self.E[2]
            Dd[3] = g[1] * self.E[3]
            _mat_mul(D, self.Href, self.H)
            _mat_mul(Dd, self.Href, self.Hdot)
        else:
            memcpy(self.H, self.Href, 4 * sizeof(double))
            memset(self.Hdot, 0, 4 * sizeof(double))
        _mat_inv(self.H, self.Hinv)

    def velocity_gradient(self, int mode=0):
        """Streaming velocity gradient L (2x2) at the current time (see _rates)."""
        cdef double V[4]
        cdef double L[4]
        cdef double A[4]
        self._rates(self.t, mode, V, L, A)
        return np.array([[L[0], L[1]], [L[2], L[3]]])

    def drive_matrices(self, double t):
        """(D, Ddot, Dddot) of the drive at time t, as 2x2 arrays."""
        cdef double g[3]
        self._g(t, g)
        E = np.array([[self.E[0], self.E[1]], [self.E[2], self.E[3]]])
        return np.eye(2) + g[0] * E, g[1] * E, g[2] * E

    def get_cell(self):
        """(H, Hdot, Href) at the current time as 2x2 arrays (columns = cell vectors)."""
        return (np.array([[self.H[0], self.H[1]], [self.H[2], self.H[3]]]),
                np.array([[self.Hdot[0], self.Hdot[1]], [self.Hdot[2], self.Hdot[3]]]),
                np.array([[self.Href[0], self.Href[1]], [self.Href[2], self.Href[3]]]))

    def set_href(self, href):
        """Replace Href (used by step strains and restarts); the list is rebuilt."""
        cdef double[:, ::1] h = np.ascontiguousarray(href, dtype=np.float64)
        self.Href[0] = h[0, 0]
        self.Href[1] = h[0, 1]
        self.Href[2] = h[1, 0]
        self.Href[3] = h[1, 1]
        self._update_cell(self.t)
        self.list_valid = False

    # ------------------------------------------------------------------ neighbour list
    cdef double _width(self, int k):
        """Perpendicular width of the current cell across cell vector k's direction."""
        cdef double area = fabs(self.H[0] * self.H[3] - self.H[1] * self.H[2])
        cdef double lo
        if k == 0:   # width along the first lattice direction = area / |a2|
            lo = sqrt(self.H[1] * self.H[1] + self.H[3] * self.H[3])
        else:
            lo = sqrt(self.H[0] * self.H[0] + self.H[2] * self.H[2])
        return area / lo

    def _reduce_and_wrap(self, bint stepping=False):
        """Box flip (Lagrange reduction of a2 against a1) and wrapping, list-build time only.

        A particle moved by a lattice vector H k becomes its own image, so its velocity
        gets the image velocity of the integrator (docs/model.md): V_h Href k for the
        half-step velocities inside a step, V_c Href k for full-step velocities; inside a
        step the stored SLLOD force of the previous step is shifted by -m A_n H_n k too,
        so that the velocity predictor sees the image's force."""
        cdef double a1x, a1y, a2x, a2y, tau, m
        cdef int i, k
        cdef double fx, fy, kx, ky
        cdef double[:, ::1] p = self.pos
        cdef double[:, ::1] v = self.vel
        cdef double[:, ::1] x0 = self.x0
        cdef double[:, ::1] ob = self.obuf
        cdef double[::1] mass = self.mass
        cdef double D[4]
        cdef double Dinv[4]
        cdef double V[4]
        cdef double L[4]
        cdef double A[4]
        cdef double HV[4]
        cdef double HA[4]
        cdef double D0[4]
        cdef double Dm[4]
        cdef double Dmm[4]
        cdef double sx, sy
        cdef bint shift_force = False
        if self.pbcx and self.pbcy:
            a1x = self.H[0]
            a1y = self.H[2]
            a2x = self.H[1]
            a2y = self.H[3]
            tau = (a1x * a2x + a1y * a2y) / (a1x * a1x + a1y * a1y)
            if tau > 0.5 + 1e-12 or tau < -0.5 - 1e-12:
                m = floor(tau + 0.5)
                self.Href[1] -= m * self.Href[0]
                self.Href[3] -= m * self.Href[2]
                self._update_cell(self.t)
        self._D(self.t, D)
        _mat_inv(D, Dinv)
        if self.cell_follows_drive:
            self._rates(self.t, 1 if stepping else 0, V, L, A)
            _mat_mul(V, self.Href, HV)
            if stepping and self.sllod and self.gkind == G_SIN and self.have_onebody:
                # A_n H_n = (D_{n+1} - 2 D_n + D_{n-1}) / dt^2 Href, with t_{n+1} = self.t
                self._D(self.t, D0)
                self._D(self.t - self.dt, Dm)
                self._D(self.t - 2 * self.dt, Dmm)
                for k in range(4):
                    A[k] = (D0[k] - 2 * Dm[k] + Dmm[k]) / (self.dt * self.dt)
                _mat_mul(A, self.Href, HA)
                shift_force = True
        else:
            memset(HV, 0, 4 * sizeof(double))
        for i in range(self.n):
            fx = self.Hinv[0] * p[i, 0] + self.Hinv[1] * p[i, 1]
            fy = self.Hinv[2] * p[i, 0] + self.Hinv[3] * p[i, 1]
            kx = floor(fx) if self.pbcx else 0.0
            ky = floor(fy) if self.pbcy else 0.0
            if kx != 0.0 or ky != 0.0:
                sx = self.H[0] * kx + self.H[1] * ky
                sy = self.H[2] * kx + self.H[3] * ky
                p[i, 0] -= sx
                p[i, 1] -= sy
                v[i, 0] -= HV[0] * kx + HV[1] * ky
                v[i, 1] -= HV[2] * kx + HV[3] * ky
                if shift_force:
                    ob[i, 0] -= mass[i] * (HA[0] * kx + HA[1] * ky)
                    ob[i, 1] -= mass[i] * (HA[2] * kx + HA[3] * ky)
                if self.use_walls and not self.cell_follows_drive:
                    x0[i, 0] -= Dinv[0] * sx + Dinv[1] * sy
                    x0[i, 1] -= Dinv[2] * sx + Dinv[3] * sy

    def build(self, bint stepping=False):
        """Wrap, reduce the cell, and rebuild the Verlet list keeping contact history."""
        self._reduce_and_wrap(stepping)
        self._build()

    cdef void _build(self) except *:
        cdef int n = self.n
        cdef double[:, ::1] p = self.pos
        cdef double[::1] R = self.radius
        cdef unsigned char[::1] mob = self.mobile
        cdef double rmax = 0.0
        cdef int i, j, a, b, c, q, kx, ky, nbx, nby, bxi, byi, nb, cnt, ii, jj, tmpj
        cdef double rc, w0, w1, dfx, dfy, rx, ry, lim, tmps
        cdef unsigned char tmpi, tmpst
        for i in range(n):
            if R[i] > rmax:
                rmax = R[i]
        rc = 2.0 * rmax + self.skin
        w0 = self._width(0)
        w1 = self._width(1)
        if (self.pbcx and rc >= 0.5 * w0) or (self.pbcy and rc >= 0.5 * w1):
            raise ValueError(
                f"cell too small for the interaction range: the neighbour cutoff "
                f"2*max(R)+skin = {rc:.4g} must be below half the cell widths "
                f"({w0:.4g}, {w1:.4g}); use a larger cell (more particles) or a smaller skin")
        nbx = <int> floor(w0 / rc) if self.pbcx else max(1, <int> floor(w0 / rc))
        nby = <int> floor(w1 / rc) if self.pbcy else max(1, <int> floor(w1 / rc))
        nbx = max(1, min(nbx, 4096))
        nby = max(1, min(nby, 4096))
        nb = nbx * nby
        # fractional coordinates and bins
        f = np.empty((n, 2))
        cdef double[:, ::1] fr = f
        binof = np.empty(n, dtype=np.int32)
        cdef int[::1] bo = binof
        for i in range(n):
            fr[i, 0] = self.Hinv[0] * p[i, 0] + self.Hinv[1] * p[i, 1]
            fr[i, 1] = self.Hinv[2] * p[i, 0] + self.Hinv[3] * p[i, 1]
            bxi = <int> floor(fr[i, 0] * nbx)
            byi = <int> floor(fr[i, 1] * nby)
            bxi = min(max(bxi, 0), nbx - 1)
            byi = min(max(byi, 0), nby - 1)
            bo[i] = bxi + nbx * byi
        counts = np.bincount(binof, minlength=nb).astype(np.int32)
        bstart_np = np.zeros(nb + 1, dtype=np.int32)
        np.cumsum(counts, out=bstart_np[1:])
        members_np = np.argsort(binof, kind="stable").astype(np.int32)
        cdef int[::1] bstart = bstart_np
        cdef int[::1] members = members_np
        # old list, for the history transfer
        cdef int* ostart = <int*> malloc((n + 1) * sizeof(int))
        cdef int* onbr = <int*> malloc(max(1, self.npairs) * sizeof(int))
        cdef double* ohist = <double*> malloc(max(1, self.npairs) * sizeof(double))
        cdef unsigned char* ostate = <unsigned char*> malloc(max(1, self.npairs))
        memcpy(ostart, self.start, (n + 1) * sizeof(int))
        if self.npairs > 0:
            memcpy(onbr, self.nbr, self.npairs * sizeof(int))
            memcpy(ohist, self.hist, self.npairs * sizeof(double))
            memcpy(ostate, self.state, self.npairs)
        cdef int stencil[9]
        cdef int ns, s, dup, bx2, by2
        cdef int m = 0
        cdef int rowbeg
        try:
            for i in range(n):
                self.start[i] = m
                rowbeg = m
                bxi = bo[i] % nbx
                byi = bo[i] // nbx
                ns = 0
                for a in range(-1, 2):
                    bx2 = bxi + a
                    if self.pbcx:
                        bx2 = (bx2 + nbx) % nbx
                    elif bx2 < 0 or bx2 >= nbx:
                        continue
                    for b in range(-1, 2):
                        by2 = byi + b
                        if self.pbcy:
                            by2 = (by2 + nby) % nby
                        elif by2 < 0 or by2 >= nby:
                            continue
                        c = bx2 + nbx * by2
                        dup = 0
                        for s in range(ns):
                            if stencil[s] == c:
                                dup = 1
                        if not dup:
                            stencil[ns] = c
                            ns += 1
                for s in range(ns):
                    c = stencil[s]
                    for q in range(bstart[c], bstart[c + 1]):
                        j = members[q]
                        if j <= i:
                            continue
                        if not mob[i] and not mob[j]:
                            continue
                        dfx = fr[i, 0] - fr[j, 0]
                        dfy = fr[i, 1] - fr[j, 1]
                        kx = <int> floor(dfx + 0.5) if self.pbcx else 0
                        ky = <int> floor(dfy + 0.5) if self.pbcy else 0
                        dfx -= kx
                        dfy -= ky
                        rx = self.H[0] * dfx + self.H[1] * dfy
                        ry = self.H[2] * dfx + self.H[3] * dfy
                        lim = R[i] + R[j] + self.skin
                        if rx * rx + ry * ry < lim * lim:
                            if m >= self.cap:
                                self._reserve(2 * self.cap)
                            self.nbr[m] = j
                            self.img[m] = <unsigned char> _imidx(kx, ky)
                            m += 1
                # sort the row by j (insertion sort; rows are short)
                for ii in range(rowbeg + 1, m):
                    tmpj = self.nbr[ii]
                    tmpi = self.img[ii]
                    jj = ii - 1
                    while jj >= rowbeg and self.nbr[jj] > tmpj:
                        self.nbr[jj + 1] = self.nbr[jj]
                        self.img[jj + 1] = self.img[jj]
                        jj -= 1
                    self.nbr[jj + 1] = tmpj
                    self.img[jj + 1] = tmpi
                # carry the history of row i over (both rows sorted by j)
                jj = ostart[i]
                for ii in range(rowbeg, m):
                    self.hist[ii] = 0.0
                    self.state[ii] = 0
                    self.pfn[ii] = 0.0
                    self.pft[ii] = 0.0
                    if self.npairs > 0:
                        while jj < ostart[i + 1] and onbr[jj] < self.nbr[ii]:
                            jj += 1
                        if jj < ostart[i + 1] and onbr[jj] == self.nbr[ii]:
                            self.hist[ii] = ohist[jj]
                            self.state[ii] = ostate[jj]
            self.start[n] = m
            self.npairs = m
        finally:
            free(ostart)
            free(onbr)
            free(ohist)
            free(ostate)
        self.pos_build[:, :] = self.pos
        memcpy(self.Hb, self.H, 4 * sizeof(double))
        self.nbuilds += 1
        self.list_valid = True

    cdef bint _needs_rebuild(self):
        """Skin criterion relative to the affine deformation since the last build, or a
        Lees-Edwards tilt past half a box length (box flip due)."""
        cdef double* p = <double*> cnp.PyArray_DATA(self.pos)
        cdef double* pb = <double*> cnp.PyArray_DATA(self.pos_build)
        cdef double* R = <double*> cnp.PyArray_DATA(self.radius)
        cdef double rmax = 0.0
        cdef int i
        for i in range(self.n):
            if R[i] > rmax:
                rmax = R[i]
        return self._needs_rebuild_c(p, pb, rmax)

    cdef inline bint _flip_due(self) noexcept nogil:
        cdef double q
        if self.pbcx and self.pbcy:
            q = (self.H[0] * self.H[1] + self.H[2] * self.H[3]) / (self.H[0] * self.H[0] + self.H[2] * self.H[2])
            if q > 0.5 + 1e-12 or q < -0.5 - 1e-12:
                return True
        return False

    cdef inline void _affine_since_build(self, double* T) noexcept nogil:
        """T = H Hb^-1, the cell deformation since the last build."""
        cdef double Hbinv[4]
        _mat_inv(self.Hb, Hbinv)
        _mat_mul(self.H, Hbinv, T)

    cdef inline bint _skin_violated(self, const double* T, double dmax2, double rmax) noexcept nogil:
        cdef double a, b, c, d, s1, s2, q, smin
        # smallest singular value of T
        a = T[0]
        b = T[1]
        c = T[2]
        d = T[3]
        s1 = a * a + b * b + c * c + d * d
        s2 = fabs(a * d - b * c)
        q = s1 * s1 - 4.0 * s2 * s2
        if q < 0.0:
            q = 0.0
        smin = sqrt(0.5 * (s1 - sqrt(q)))
        return 2.0 * sqrt(dmax2) + (1.0 - smin) * (2.0 * rmax + self.skin) >= self.skin

    cdef bint _needs_rebuild_c(self, const double* p, const double* pb, double rmax) noexcept nogil:
        cdef double T[4]
        cdef double dxm, dym, dmax2, d2
        cdef int i
        if self._flip_due():
            return True
        self._affine_since_build(T)
        dmax2 = 0.0
        for i in range(self.n):
            dxm = (p[2 * i] - self.rrefx) - (T[0] * (pb[2 * i] - self.rrefx) + T[1] * (pb[2 * i + 1] - self.rrefy))
            dym = (p[2 * i + 1] - self.rrefy) - (T[2] * (pb[2 * i] - self.rrefx) + T[3] * (pb[2 * i + 1] - self.rrefy))
            d2 = dxm * dxm + dym * dym
            if d2 > dmax2:
                dmax2 = d2
        return self._skin_violated(T, dmax2, rmax)

    # ------------------------------------------------------------------ forces
    cdef void _fill_sys(self, Sys* S, bint stepping, bint predicted):
        """Pointers and flags of S (needs the GIL; redo after a list rebuild)."""
        S.n = self.n
        S.pos = <double*> cnp.PyArray_DATA(self.pos)
        S.velh = <double*> cnp.PyArray_DATA(self.vel)
        S.omh = <double*> cnp.PyArray_DATA(self.omega)
        if predicted:
            S.vels = <double*> cnp.PyArray_DATA(self.vpred)
            S.oms = <double*> cnp.PyArray_DATA(self.wpred)
        else:
            S.vels = S.velh
            S.oms = S.omh
        S.radius = <double*> cnp.PyArray_DATA(self.radius)
        S.start = self.start
        S.nbr = self.nbr
        S.img = self.img
        S.hist = self.hist
        S.state = self.state
        S.pfn = self.pfn
        S.pft = self.pft
        S.store_pair = 1 if self.store_pair else 0
        S.cp.kn = self.kn
        S.cp.kt = self.kt
        S.cp.zeta_n = self.zeta_n
        S.cp.zeta_t = self.zeta_t
        S.cp.mu = self.mu
        S.cp.eps = self.eps
        S.cp.friction = 1 if self.friction else 0
        S.stepping = 1 if stepping else 0
        S.second_order = 1 if self.second_order else 0
        S.dt = self.dt
        S.want_stress = 1 if self.want_stress else 0
        S.want_energy = 1 if self.want_energy else 0
        S.region = <int*> cnp.PyArray_DATA(self.region)
        S.nregion = self.nregion if self.want_stress else 0
        S.overlap_limit = self.overlap_limit
        S.nt = self.nthreads
        S.fb = <double*> cnp.PyArray_DATA(self.fbuf)
        S.sb = <double*> cnp.PyArray_DATA(self.sbuf)
        S.rb = <double*> cnp.PyArray_DATA(self.rbuf)
        S.rstride = 4 * (self.nregion if self.nregion > 1 else 1)
        S.ob = <double*> cnp.PyArray_DATA(self.obuf)
        S.ef = <double*> cnp.PyArray_DATA(self.ext_force)
        S.et = <double*> cnp.PyArray_DATA(self.ext_torque)
        S.mass = <double*> cnp.PyArray_DATA(self.mass)

    cdef void _fill_images(self, Sys* S, bint stepping, bint predicted) noexcept nogil:
        """Image offsets H k and image velocities of S at the current cell and time."""
        cdef int kx, ky, k
        cdef double Vs[4]
        cdef double Vh[4]
        cdef double L[4]
        cdef double A[4]
        cdef double HVs[4]
        cdef double HVh[4]
        if self.cell_follows_drive:
            self._rates(self.t, (2 if predicted else 1) if stepping else 0, Vs, L, A)
            self._rates(self.t, 1 if stepping else 0, Vh, L, A)
            _mat_mul(Vs, self.Href, HVs)
            _mat_mul(Vh, self.Href, HVh)
        else:
            memset(HVs, 0, 4 * sizeof(double))
            memset(HVh, 0, 4 * sizeof(double))
        for kx in range(-1, 2):
            for ky in range(-1, 2):
                k = _imidx(kx, ky)
                S.imgx[k] = self.H[0] * kx + self.H[1] * ky
                S.imgy[k] = self.H[2] * kx + self.H[3] * ky
                S.imgvx[k] = HVs[0] * kx + HVs[1] * ky
                S.imgvy[k] = HVs[2] * kx + HVs[3] * ky
                S.imghx[k] = HVh[0] * kx + HVh[1] * ky
                S.imghy[k] = HVh[2] * kx + HVh[3] * ky

    cdef int _forces(self, bint stepping, bint predicted) except -1:
        """Evaluate all forces and torques into fbuf[0]; returns 0 or an error code."""
        cdef Sys S
        cdef double errbuf[4]
        cdef int code
        if not self.list_valid:
            self.build()
        self._fill_sys(&S, stepping, predicted)
        with nogil:
            code = self._forces_c(&S, stepping, predicted, errbuf)
        if code == ERR_OVERLAP:
            self.err_info = (int(errbuf[1]), int(errbuf[2]), errbuf[3])
        return code

    cdef int _forces_c(self, Sys* S, bint stepping, bint predicted, double* errbuf,
                       Kick* K=NULL) noexcept nogil:
        """Forces and torques into fb[0] (interaction) and ob (one-body); no GIL.

        With nthreads > 1 the rows of the half list are split statically over the
        threads, each thread scatters into its own buffer, and the buffers are summed in
        a fixed order (deterministic for a given thread count).  The thread-buffer sum,
        the one-body terms and (with K) the second half kick run in one per-particle
        pass: two OpenMP regions per force evaluation."""
        cdef int n = S.n
        cdef int nt = S.nt
        cdef int i, tid, k, r, c, lo, hi
        cdef long long stride = 3 * <long long> n
        cdef double* fb = S.fb
        cdef double* ob = S.ob
        cdef double* vs = S.vels
        cdef double* ws = S.oms
        cdef double* p = S.pos
        cdef double* m = S.mass
        cdef double g[3]
        cdef double L[4]
        cdef double A[4]
        cdef double Dd[4]
        cdef double ux, uy, rx, ry, fxo, fyo, fx, fy, tz, bsum
        cdef bint onebody
        cdef bint drag = self.zeta != 0.0
        cdef bint rdrag = self.zeta_r != 0.0 and (self.friction or self.use_ext)
        cdef bint sllod_acc, use_ext = self.use_ext
        cdef double zeta = self.zeta
        cdef double zeta_r = self.zeta_r
        cdef double rrx = self.rrefx
        cdef double rry = self.rrefy
        cdef double wflow = 0.0
        errbuf[0] = 0.0
        self._fill_images(S, stepping, predicted)
        memset(S.sb, 0, nt * 8 * sizeof(double))
        if S.nregion > 0:
            memset(S.rb, 0, nt * S.rstride * sizeof(double))
        if nt == 1:
            memset(fb, 0, stride * sizeof(double))
            for i in range(n):
                _row(S, i, fb, S.sb, S.rb, errbuf)
        else:
            with parallel(num_threads=nt):
                # each thread zeroes and fills only its own buffer: no barrier needed
                tid = threadid()
                memset(fb + tid * stride, 0, stride * sizeof(double))
                for i in prange(n, schedule='static'):
                    _row(S, i, fb + tid * stride, S.sb + 8 * tid, S.rb + tid * S.rstride, errbuf)
            for k in range(1, nt):
                for r in range(5):
                    S.sb[r] += S.sb[8 * k + r]
                for i in range(S.nregion * 4):
                    S.rb[i] += S.rb[k * S.rstride + i]
        self.sraw[0] = S.sb[0]
        self.sraw[1] = S.sb[1]
        self.sraw[2] = S.sb[2]
        self.sraw[3] = S.sb[3]
        self.energy = S.sb[4]
        # one-body terms (drag relative to the streaming velocity, SLLOD force, loads) go
        # to ob, so that fb[0] keeps the interaction forces alone
        self._g(self.t, g)
        sllod_acc = self.sllod and self.gkind == G_SIN
        self.have_onebody = drag or sllod_acc or rdrag or use_ext
        onebody = self.have_onebody
        if onebody and (drag or sllod_acc or (rdrag and self.rdrag_flow)):
            self._rates(self.t, (2 if predicted else 1) if stepping else 0, Dd, L, A)
            if not self.sllod:
                memset(L, 0, 4 * sizeof(double))
                memset(A, 0, 4 * sizeof(double))
            if rdrag and self.rdrag_flow:
                wflow = 0.5 * (L[2] - L[1])
        if nt > 1 or onebody or K != NULL:
            for c in prange(nt, num_threads=nt, schedule='static'):
                lo = _cb(c, n, nt)
                hi = _cb(c + 1, n, nt)
                bsum = 0.0
                for i in range(lo, hi):
                    # thread buffers, summed in a fixed order (deterministic for a given
                    # thread count)
                    for k in range(1, nt):
                        fb[3 * i] = fb[3 * i] + fb[k * stride + 3 * i]
                        fb[3 * i + 1] = fb[3 * i + 1] + fb[k * stride + 3 * i + 1]
                        fb[3 * i + 2] = fb[3 * i + 2] + fb[k * stride + 3 * i + 2]
                    if onebody:
                        fxo = 0.0
                        fyo = 0.0
                        if drag or sllod_acc:
                            rx = p[2 * i] - rrx
                            ry = p[2 * i + 1] - rry
                            if drag:
                                ux = L[0] * rx + L[1] * ry
                                uy = L[2] * rx + L[3] * ry
                                fxo = fxo - zeta * (vs[2 * i] - ux)
                                fyo = fyo - zeta * (vs[2 * i + 1] - uy)
                            if sllod_acc:
                                fxo = fxo + m[i] * (A[0] * rx + A[1] * ry)
                                fyo = fyo + m[i] * (A[2] * rx + A[3] * ry)
                        if use_ext:
                            fxo = fxo + S.ef[2 * i]
                            fyo = fyo + S.ef[2 * i + 1]
                        ob[3 * i] = fxo
                        ob[3 * i + 1] = fyo
                        ob[3 * i + 2] = ((-zeta_r * (ws[i] - wflow)) if rdrag else 0.0) + (S.et[i] if use_ext else 0.0)
                    if K != NULL:
                        # second half kick, with a NaN/inf probe on the new velocities
                        if K.mob[i]:
                            _kick(fb, ob, onebody, i, K.hdt, K.im[i], K.iI[i], K.rot,
                                  K.v, K.w, K.v, K.w)
                            bsum = bsum + (K.v[2 * i] * 0.0 + K.v[2 * i + 1] * 0.0)
                        elif K.walls:
                            K.v[2 * i] = K.vp[2 * i]
                            K.v[2 * i + 1] = K.vp[2 * i + 1]
                if K != NULL:
                    K.cbuf[c] = bsum
        if errbuf[0] != 0.0:
            return E_OVERLAP
        return 0

    def compute(self, bint stress=False, bint energy=False, bint pair=False):
        """Evaluate forces at the current state with the committed history (no update).

        Velocities are taken as full-step velocities.  Returns an error code."""
        ws, we, wp = self.want_stress, self.want_energy, self.store_pair
        self.want_stress = stress or ws
        self.want_energy = energy
        self.store_pair = pair or wp
        try:
            if not self.list_valid or self._needs_rebuild():
                self.build()
            return self._forces(False, False)
        finally:
            self.want_stress, self.want_energy, self.store_pair = ws, we, wp

    # ------------------------------------------------------------------ stepping
    def run(self, long long nsteps):
        """Advance nsteps velocity-Verlet steps.  Returns (error_code, steps_done).

        The step loop runs without the GIL; the O(N) loops (kick, drift, rebuild check,
        predictor) are split over ``nthreads`` OpenMP threads like the pair loop.  The
        GIL is taken back only to rebuild the neighbour list."""
        cdef Sys S
        cdef Kick K
        cdef int n = self.n
        cdef int nt = self.nthreads
        cdef long long st, done = 0
        cdef int i, code = 0, k, c, lo, hi
        cdef double dt = self.dt
        cdef double hdt = 0.5 * dt
        cdef double* p
        cdef double* v
        cdef double* th
        cdef double* w
        cdef double* vp
        cdef double* wp
        cdef double* fb
        cdef double* ob
        cdef double* x0
        cdef double* pb
        cdef double* R
        cdef double* acc_s
        cdef double* acc_r
        cdef double* im
        cdef double* iI
        cdef unsigned char* mob
        cdef double fx, fy, tz, dxm, dym, d2, dm, bsum, dmax2, rmax
        cdef double Dn1[4]
        cdef double Vh[4]
        cdef double Vw[4]
        cdef double Lw[4]
        cdef double Aw[4]
        cdef double T[4]
        cdef double errbuf[4]
        cdef double rx, ry, rrx, rry
        cdef bint rot = self.friction or self.use_ext
        cdef bint walls = self.use_walls
        cdef bint pred = self.second_order
        cdef bint onebody, need, fuse
        cdef bint accumulate = self.accumulate
        cdef int nreg4
        cdef int rebuild_every = self.rebuild_every
        cdef double* cbuf = <double*> malloc(2 * nt * sizeof(double))
        if cbuf == NULL:
            raise MemoryError()
        invm_np = np.ascontiguousarray(1.0 / np.asarray(self.mass))
        invI_np = np.ascontiguousarray(np.where(np.asarray(self.inertia) > 0,
                                                1.0 / np.asarray(self.inertia), 0.0))
        im = <double*> cnp.PyArray_DATA(invm_np)
        iI = <double*> cnp.PyArray_DATA(invI_np)
        if not self.list_valid:
            self.build()
        self._fill_sys(&S, True, pred)
        p = S.pos
        v = S.velh
        w = S.omh
        th = <double*> cnp.PyArray_DATA(self.theta)
        vp = <double*> cnp.PyArray_DATA(self.vpred)
        wp = <double*> cnp.PyArray_DATA(self.wpred)
        fb = S.fb
        ob = S.ob
        x0 = <double*> cnp.PyArray_DATA(self.x0)
        pb = <double*> cnp.PyArray_DATA(self.pos_build)
        R = S.radius
        mob = <unsigned char*> cnp.PyArray_DATA(self.mobile)
        acc_s = <double*> cnp.PyArray_DATA(self.acc_stress)
        acc_r = <double*> cnp.PyArray_DATA(self.acc_region)
        nreg4 = 4 * self.nregion
        rmax = float(np.max(self.radius)) if n > 0 else 0.0
        rrx = self.rrefx
        rry = self.rrefy
        fuse = not walls
        K.hdt = hdt
        K.im = im
        K.iI = iI
        K.rot = 1 if rot else 0
        K.walls = 1 if walls else 0
        K.v = v
        K.w = w
        K.vp = vp
        K.mob = mob
        K.cbuf = cbuf + nt
        try:
            with nogil:
                for st in range(nsteps):
                    onebody = self.have_onebody
                    self.t += dt
                    self.step_count += 1
                    self._update_cell(self.t)
                    if fuse:
                        self._affine_since_build(T)
                    # kick (half) + drift, and the skin criterion on the new positions
                    for c in prange(nt, num_threads=nt, schedule='static'):
                        lo = _cb(c, n, nt)
                        hi = _cb(c + 1, n, nt)
                        dm = 0.0
                        for i in range(lo, hi):
                            if mob[i]:
                                _kick(fb, ob, onebody, i, hdt, im[i], iI[i], rot, v, w, v, w)
                                p[2 * i] = p[2 * i] + dt * v[2 * i]
                                p[2 * i + 1] = p[2 * i + 1] + dt * v[2 * i + 1]
                                if rot:
                                    th[i] = th[i] + dt * w[i]
                            if fuse:
                                dxm = (p[2 * i] - rrx) - (T[0] * (pb[2 * i] - rrx) + T[1] * (pb[2 * i + 1] - rry))
                                dym = (p[2 * i + 1] - rry) - (T[2] * (pb[2 * i] - rrx) + T[3] * (pb[2 * i + 1] - rry))
                                d2 = dxm * dxm + dym * dym
                                if d2 > dm:
                                    dm = d2
                        cbuf[c] = dm
                    if walls:
                        self._D(self.t, Dn1)
                        self._rates(self.t, 1, Vh, Lw, Aw)
                        self._rates(self.t, 2 if pred else 1, Vw, Lw, Aw)
                        for i in range(n):
                            if not mob[i]:
                                rx = x0[2 * i] - rrx
                                ry = x0[2 * i + 1] - rry
                                p[2 * i] = rrx + Dn1[0] * rx + Dn1[1] * ry
                                p[2 * i + 1] = rry + Dn1[2] * rx + Dn1[3] * ry
                                # half-step velocity for the history, predicted one for dashpots
                                v[2 * i] = Vh[0] * rx + Vh[1] * ry
                                v[2 * i + 1] = Vh[2] * rx + Vh[3] * ry
                                vp[2 * i] = Vw[0] * rx + Vw[1] * ry
                                vp[2 * i + 1] = Vw[2] * rx + Vw[3] * ry
                                w[i] = 0.0
                                wp[i] = 0.0
                    need = rebuild_every > 0 and self.step_count % rebuild_every == 0
                    if not need:
                        if fuse:
                            dmax2 = 0.0
                            for c in range(nt):
                                if cbuf[c] > dmax2:
                                    dmax2 = cbuf[c]
                            need = self._flip_due() or self._skin_violated(T, dmax2, rmax)
                        else:
                            need = self._needs_rebuild_c(p, pb, rmax)
                    if need:
                        with gil:
                            self.build(True)
                            self._fill_sys(&S, True, pred)
                    if pred:
                        # predicted full-step velocity v_{n+1} ~ v_{n+1/2} + dt/2 a_n for dashpots
                        for c in prange(nt, num_threads=nt, schedule='static'):
                            lo = _cb(c, n, nt)
                            hi = _cb(c + 1, n, nt)
                            for i in range(lo, hi):
                                if mob[i]:
                                    _kick(fb, ob, onebody, i, hdt, im[i], iI[i], rot, v, w, vp, wp)
                    code = self._forces_c(&S, True, pred, errbuf, &K)
                    if code != 0:
                        done = st + 1
                        break
                    bsum = 0.0
                    for c in range(nt):
                        bsum = bsum + cbuf[nt + c]
                    if bsum != 0.0 or bsum != bsum:
                        code = E_NONFINITE
                        done = st + 1
                        break
                    if accumulate:
                        for k in range(4):
                            acc_s[k] += self.sraw[k] * dt
                        for k in range(nreg4):
                            acc_r[k] += S.rb[k] * dt
                        self.acc_time += dt
                    done = st + 1
        finally:
            free(cbuf)
        if code == ERR_OVERLAP:
            self.err_info = (int(errbuf[1]), int(errbuf[2]), errbuf[3])
        elif code == ERR_NONFINITE:
            self.err_info = (int(np.argmax(~np.isfinite(np.asarray(self.vel)).any(axis=1))), -1, 0.0)
        return code, done

    def reset_accumulators(self):
        self.acc_stress = np.zeros(4)
        self.acc_region = np.zeros((max(1, self.nregion), 4))
        self.acc_time = 0.0

    def set_regions(self, region, int nregion):
        """Assign particles to stress sub-regions (-1: none)."""
        self.region = np.ascontiguousarray(region, dtype=np.int32)
        self.nregion = nregion
        self.rbuf = np.zeros((self.nthreads, max(1, nregion), 4))
        self.acc_region = np.zeros((max(1, nregion), 4))

    def set_nthreads(self, int nt):
        self.nthreads = max(1, nt)
        self.fbuf = np.zeros((self.nthreads, self.n, 3))
        self.sbuf = np.zeros((self.nthreads, 8))
        self.rbuf = np.zeros((self.nthreads, max(1, self.nregion), 4))
        self.list_valid = self.list_valid

    # ------------------------------------------------------------------ accessors
    property forces:
        def __get__(self):
            return np.asarray(self.fbuf)[0, :, :2]

    property onebody:
        """One-body forces and torques (N, 3) of the last evaluation: drag, SLLOD, loads."""
        def __get__(self):
            return np.asarray(self.obuf)

    property torques:
        def __get__(self):
            return np.asarray(self.fbuf)[0, :, 2]

    property stress_raw:
        """sum over contacts of f_ij^a r_ij^b from the last evaluation, [[xx, xy], [yx, yy]]."""
        def __get__(self):
            return np.array([[self.sraw[0], self.sraw[1]], [self.sraw[2], self.sraw[3]]])

    def set_forces(self, f, tau):
        fb = np.asarray(self.fbuf)
        fb[0, :, :2] = f
        fb[0, :, 2] = tau

    def pairs(self):
        """The Verlet list and history: (i, j, image, s, state, fn, ft) arrays (copies)."""
        cdef int m = self.npairs
        cdef int i, k
        ii = np.empty(m, dtype=np.int32)
        jj = np.empty(m, dtype=np.int32)
        kk = np.empty(m, dtype=np.uint8)
        ss = np.empty(m)
        st = np.empty(m, dtype=np.uint8)
        fn = np.empty(m)
        ft = np.empty(m)
        for i in range(self.n):
            for k in range(self.start[i], self.start[i + 1]):
                ii[k] = i
        for k in range(m):
            jj[k] = self.nbr[k]
            kk[k] = self.img[k]
            ss[k] = self.hist[k]
            st[k] = self.state[k]
            fn[k] = self.pfn[k]
            ft[k] = self.pft[k]
        return ii, jj, kk, ss, st, fn, ft

    def set_pairs(self, ii, jj, kk, ss, st):
        """Install a Verlet list with history (restarts).  Rows must be sorted by (i, j)."""
        cdef int m = len(jj)
        cdef int k, i
        cdef int[::1] a = np.ascontiguousarray(ii, dtype=np.int32)
        cdef int[::1] b = np.ascontiguousarray(jj, dtype=np.int32)
        cdef unsigned char[::1] c = np.ascontiguousarray(kk, dtype=np.uint8)
        cdef double[::1] s = np.ascontiguousarray(ss, dtype=np.float64)
        cdef unsigned char[::1] z = np.ascontiguousarray(st, dtype=np.uint8)
        self._reserve(max(m, 16))
        counts = np.bincount(np.asarray(a), minlength=self.n)
        starts = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(counts, out=starts[1:])
        for i in range(self.n + 1):
            self.start[i] = starts[i]
        for k in range(m):
            self.nbr[k] = b[k]
            self.img[k] = c[k]
            self.hist[k] = s[k]
            self.state[k] = z[k]
            self.pfn[k] = 0.0
            self.pft[k] = 0.0
        self.npairs = m

    def set_history(self, ss, st):
        """Overwrite the history of the current list (same order as pairs())."""
        cdef int k
        cdef double[::1] s = np.ascontiguousarray(ss, dtype=np.float64)
        cdef unsigned char[::1] z = np.ascontiguousarray(st, dtype=np.uint8)
        for k in range(self.npairs):
            self.hist[k] = s[k]
            self.state[k] = z[k]

    def mark_built(self):
        """Declare the installed list valid for the current positions and cell."""
        self.pos_build[:, :] = self.pos
        memcpy(self.Hb, self.H, 4 * sizeof(double))
        self.list_valid = True

    def get_build_state(self):
        """(positions, cell) at the last neighbour-list build."""
        return (np.array(self.pos_build),
                np.array([[self.Hb[0], self.Hb[1]], [self.Hb[2], self.Hb[3]]]))

    def set_build_state(self, pos_build, hb):
        """Declare the installed list built at ``pos_build`` in cell ``hb``."""
        cdef double[:, ::1] h = np.ascontiguousarray(hb, dtype=np.float64)
        self.pos_build[:, :] = pos_build
        self.Hb[0] = h[0, 0]
        self.Hb[1] = h[0, 1]
        self.Hb[2] = h[1, 0]
        self.Hb[3] = h[1, 1]
        self.list_valid = True

    # ------------------------------------------------------------------ full state
    def get_state(self):
        """Everything needed to continue bit for bit, as a dict of numpy arrays/scalars."""
        ii, jj, kk, ss, st, _, _ = self.pairs()
        pb, hb = self.get_build_state()
        H, Hd, Href = self.get_cell()
        return dict(
            pos=np.array(self.pos), vel=np.array(self.vel), theta=np.array(self.theta),
            omega=np.array(self.omega), radius=np.array(self.radius),
            mass=np.array(self.mass), inertia=np.array(self.inertia),
            mobile=np.array(self.mobile), x0=np.array(self.x0),
            ext_force=np.array(self.ext_force), ext_torque=np.array(self.ext_torque),
            use_ext=bool(self.use_ext), use_walls=bool(self.use_walls),
            forces=np.array(self.forces), torques=np.array(self.torques),
            onebody=np.array(self.obuf), have_onebody=bool(self.have_onebody),
            href=Href, pbc=np.array([self.pbcx, self.pbcy]),
            gkind=int(self.gkind), gamp=float(self.gamp), gomega=float(self.gomega),
            gphase=float(self.gphase),
            E=np.array([[self.E[0], self.E[1]], [self.E[2], self.E[3]]]),
            cell_follows_drive=bool(self.cell_follows_drive), sllod=bool(self.sllod),
            rref=np.array([self.rrefx, self.rrefy]), t=float(self.t), dt=float(self.dt),
            step_count=int(self.step_count), nbuilds=int(self.nbuilds),
            second_order=bool(self.second_order), skin=float(self.skin),
            overlap_limit=float(self.overlap_limit),
            kn=self.kn, kt=self.kt, zeta_n=self.zeta_n, zeta_t=self.zeta_t, mu=self.mu,
            eps=self.eps, zeta=self.zeta, zeta_r=self.zeta_r, rdrag_flow=bool(self.rdrag_flow),
            friction=bool(self.friction),
            pair_i=ii, pair_j=jj, pair_image=kk, pair_s=ss, pair_state=st,
            pos_build=pb, h_build=hb, list_valid=bool(self.list_valid),
        )

    def set_state(self, d):
        """Inverse of get_state (the engine must have the same N)."""
        if len(d["pos"]) != self.n:
            raise ValueError(f"state has {len(d['pos'])} particles, engine has {self.n}")
        for key in ("pos", "vel", "theta", "omega", "radius", "mass", "inertia", "mobile",
                    "x0", "ext_force", "ext_torque"):
            getattr(self, key)[...] = d[key]
        for key in ("use_ext", "use_walls", "second_order", "skin", "overlap_limit", "kn",
                    "kt", "zeta_n", "zeta_t", "mu", "eps", "zeta", "zeta_r", "friction", "dt"):
            setattr(self, key, d[key])
        # states written before the flow-frame rotational drag existed used the lab frame
        self.rdrag_flow = bool(d.get("rdrag_flow", False))
        self.t = 0.0
        self.cell_follows_drive = False
        self.set_cell(d["href"], tuple(bool(p) for p in d["pbc"]))
        self.set_drive(int(d["gkind"]), float(d["gamp"]), float(d["gomega"]),
                       float(d["gphase"]), d["E"], False, bool(d["sllod"]),
                       float(d["rref"][0]), float(d["rref"][1]))
        self.cell_follows_drive = bool(d["cell_follows_drive"])
        self.t = float(d["t"])
        self.set_href(d["href"])
        self.step_count = int(d["step_count"])
        self.nbuilds = int(d["nbuilds"])
        self.set_forces(d["forces"], d["torques"])
        self.obuf[...] = d["onebody"]
        self.have_onebody = bool(d["have_onebody"])
        self.set_pairs(d["pair_i"], d["pair_j"], d["pair_image"], d["pair_s"], d["pair_state"])
        self.set_build_state(d["pos_build"], d["h_build"])
        self.list_valid = bool(d["list_valid"])
