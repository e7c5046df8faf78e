# cython: language_level=3
"""Forces: the pair law over the Verlet list plus the one-body terms (declarations).

``evaluate_forces`` writes into a caller-given :c:type:`ForceOut`; it reads the state and,
only when ``stepping`` is set, advances the contact history of the list (the integrator's
fused "fix neigh/history").  An evaluation (``stepping = 0``) changes nothing but ``out``.
"""
from chiralgran._state cimport State, MAX_MAPS


cdef struct ForceOut:
    double* fb            # (nt, n, 3) thread buffers; fb[0] = interaction forces on return
    double* ob            # (n, 3) one-body forces/torques (drag, SLLOD force, loads)
    double* sb            # (nt, 8) stress/energy thread buffers
    double* rb            # (nt, rstride / 4, 4) region stress thread buffers
    int rstride
    int nmaps             # region maps (observer slots with regions), 0 for none
    int* maps[MAX_MAPS]
    int mapoff[MAX_MAPS]
    double* pfn           # (npairs,) per-pair fn, ft output, or NULL
    double* pft
    int want_stress
    int want_energy
    # results
    double stress[4]      # sum over contacts of f_ij^a r_ij^b: xx, xy, yx, yy
    double energy         # elastic energy of the normal and tangential springs
    int have_onebody
    double err[4]         # overlap error: flag, i, j, overlap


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


cdef inline int chunk_begin(int c, int n, int nc) noexcept nogil:
    """First index of chunk c when 0..n-1 is split into nc contiguous chunks (chunk c is
    [chunk_begin(c), chunk_begin(c + 1))).  Used inside prange so lo is thread-private."""
    return <int> ((<long long> c * n) // nc)


cdef inline void half_kick(const double* fb, const double* ob, bint onebody, int i, double hdt,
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


cdef int evaluate_forces(State* st, int stepping, int predicted, const double* vels,
                         const double* oms, ForceOut* out, Kick* K) noexcept nogil
