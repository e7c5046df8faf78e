# cython: language_level=3
"""Space: the periodic cell and the drive that deforms it (inline, nogil).

Matrices are row-major 2x2 arrays [a0 a1; a2 a3].  The cell vectors are the *columns* of
H.  The drive is a deformation gradient D(t) = I + g(t) E; a drive that deforms the cell
gives H(t) = D(t) Href (Lees-Edwards).  Every function here is pure: it reads its
arguments and writes only its outputs.  ``chiralgran/_cell.pyx`` exposes the same
operations to Python (:class:`chiralgran.Cell`), and the engine compiles them inline.
"""
from libc.math cimport sqrt, fabs, sin, cos, floor
from libc.string cimport memcpy, memset

# drive kinds (g(t) in D(t) = I + g(t) E)
cdef enum:
    G_NONE = 0
    G_SIN = 1
    G_LINEAR = 2


cdef struct CellGeom:
    double Href[4]      # reference cell (columns = cell vectors)
    double H[4]         # current cell H(t)
    double Hinv[4]
    double Hdot[4]      # dH/dt (analytic)
    int pbcx
    int pbcy


cdef struct DriveSpec:
    int kind            # G_NONE, G_SIN, G_LINEAR
    double amp
    double omega
    double phase
    double E[4]
    int cell_follows    # H(t) = D(t) Href
    int sllod           # SLLOD equations of motion for mobile particles
    double rrefx        # reference point of the affine map (centre of mass at start)
    double rrefy


cdef inline void mat_inv(const double* a, double* out) noexcept nogil:
    cdef double det = a[0] * a[3] - a[1] * a[2]
    out[0] = a[3] / det
    out[1] = -a[1] / det
    out[2] = -a[2] / det
    out[3] = a[0] / det


cdef inline void mat_mul(const double* a, const double* b, double* out) noexcept nogil:
    # row-major 2x2: [a0 a1; a2 a3]; out may alias a or b
    cdef double o0 = a[0] * b[0] + a[1] * b[2]
    cdef double o1 = a[0] * b[1] + a[1] * b[3]
    cdef double o2 = a[2] * b[0] + a[3] * b[2]
    cdef double o3 = a[2] * b[1] + a[3] * b[3]
    out[0] = o0
    out[1] = o1
    out[2] = o2
    out[3] = o3


cdef inline void drive_g(const DriveSpec* d, double t, double* g) noexcept nogil:
    """g, g', g'' at time t."""
    cdef double a
    if d.kind == G_SIN:
        a = d.omega * t + d.phase
        g[0] = d.amp * sin(a)
        g[1] = d.amp * d.omega * cos(a)
        g[2] = -d.amp * d.omega * d.omega * sin(a)
    elif d.kind == G_LINEAR:
        g[0] = d.amp * t
        g[1] = d.amp
        g[2] = 0.0
    else:
        g[0] = 0.0
        g[1] = 0.0
        g[2] = 0.0


cdef inline void drive_D(const DriveSpec* d, double t, double* D) noexcept nogil:
    cdef double g[3]
    drive_g(d, t, g)
    D[0] = 1.0 + g[0] * d.E[0]
    D[1] = g[0] * d.E[1]
    D[2] = g[0] * d.E[2]
    D[3] = 1.0 + g[0] * d.E[3]


cdef inline void drive_rates(const DriveSpec* d, double t, double h, int mode, double* V,
                             double* L, double* A) noexcept nogil:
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
    cdef int k
    drive_D(d, t - h, Dm)
    drive_D(d, t, D0)
    drive_D(d, t + h, Dp)
    if mode == 2:
        drive_D(d, t - 2 * h, Dmm)
    for k in range(4):
        if mode == 0:
            V[k] = (Dp[k] - Dm[k]) / (2 * h)
        elif mode == 1:
            V[k] = (D0[k] - Dm[k]) / h
        else:
            V[k] = (3 * D0[k] - 4 * Dm[k] + Dmm[k]) / (2 * h)
        acc[k] = (Dp[k] - 2 * D0[k] + Dm[k]) / (h * h)
    mat_inv(D0, Dinv)
    mat_mul(V, Dinv, L)
    mat_mul(acc, Dinv, A)


cdef inline void cell_update(CellGeom* c, const DriveSpec* d, double t) noexcept nogil:
    """H(t) = D(t) Href, dH/dt and H^-1 at time t."""
    cdef double g[3]
    cdef double D[4]
    cdef double Dd[4]
    if d.cell_follows:
        drive_g(d, t, g)
        D[0] = 1.0 + g[0] * d.E[0]
        D[1] = g[0] * d.E[1]
        D[2] = g[0] * d.E[2]
        D[3] = 1.0 + g[0] * d.E[3]
        Dd[0] = g[1] * d.E[0]
        Dd[1] = g[1] * d.E[1]
        Dd[2] = g[1] * d.E[2]
        Dd[3] = g[1] * d.E[3]
        mat_mul(D, c.Href, c.H)
        mat_mul(Dd, c.Href, c.Hdot)
    else:
        memcpy(c.H, c.Href, 4 * sizeof(double))
        memset(c.Hdot, 0, 4 * sizeof(double))
    mat_inv(c.H, c.Hinv)


cdef inline double cell_width(const double* H, int k) noexcept nogil:
    """Perpendicular width of the cell H across cell vector k's direction: area / |a_(1-k)|."""
    cdef double area = fabs(H[0] * H[3] - H[1] * H[2])
    cdef double lo
    if k == 0:   # width along the first lattice direction = area / |a2|
        lo = sqrt(H[1] * H[1] + H[3] * H[3])
    else:
        lo = sqrt(H[0] * H[0] + H[2] * H[2])
    return area / lo


cdef inline double cell_tilt(const double* H) noexcept nogil:
    """Tilt factor (a1 . a2) / |a1|^2."""
    return (H[0] * H[1] + H[2] * H[3]) / (H[0] * H[0] + H[2] * H[2])


cdef inline bint cell_flip_due(const CellGeom* c) noexcept nogil:
    """A Lees-Edwards tilt past half a box length (box flip due)."""
    cdef double q
    if c.pbcx and c.pbcy:
        q = cell_tilt(c.H)
        if q > 0.5 + 1e-12 or q < -0.5 - 1e-12:
            return True
    return False


cdef inline double cell_flip_count(const double* H) noexcept nogil:
    """m such that a2 - m a1 has |tilt| <= 1/2 (Lagrange reduction of a2 against a1)."""
    return floor(cell_tilt(H) + 0.5)


cdef inline void cell_min_image(const double* H, const double* Hinv, int pbcx, int pbcy,
                                double dx, double dy, double* out, int* k) noexcept nogil:
    """Minimum image of the separation (dx, dy): out = d - H k with k = round(H^-1 d) on
    the periodic axes.  Exact for separations below half the smallest cell width."""
    cdef double fx = Hinv[0] * dx + Hinv[1] * dy
    cdef double fy = Hinv[2] * dx + Hinv[3] * dy
    cdef int kx = <int> floor(fx + 0.5) if pbcx else 0
    cdef int ky = <int> floor(fy + 0.5) if pbcy else 0
    fx -= kx
    fy -= ky
    out[0] = H[0] * fx + H[1] * fy
    out[1] = H[2] * fx + H[3] * fy
    k[0] = kx
    k[1] = ky


cdef inline void cell_wrap(const double* H, const double* Hinv, int pbcx, int pbcy,
                           double x, double y, double* k, double* s) noexcept nogil:
    """Wrapping of the position (x, y) into the cell: k = floor(H^-1 r) on the periodic
    axes (0 on open ones) and the shift s = H k, so that r - s lies in the cell."""
    cdef double fx = Hinv[0] * x + Hinv[1] * y
    cdef double fy = Hinv[2] * x + Hinv[3] * y
    k[0] = floor(fx) if pbcx else 0.0
    k[1] = floor(fy) if pbcy else 0.0
    s[0] = H[0] * k[0] + H[1] * k[1]
    s[1] = H[2] * k[0] + H[3] * k[1]
