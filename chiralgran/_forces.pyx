# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Forces: the pair law over the Verlet list plus the one-body terms (the LAMMPS "pair
style" of chiralgran, with the substrate drag, SLLOD force and loads of its "fixes").

One call evaluates every contact of the half list into thread buffers, sums them in a
fixed order (deterministic for a given thread count), adds the one-body terms and, when
the integrator asks (``Kick``), applies the second half kick in the same per-particle
pass.  Inputs are the state and the velocities to use; outputs go to ``ForceOut``.  With
``stepping = 0`` (an evaluation) the state is only read.
"""
from libc.math cimport sqrt
from libc.string cimport memset
from cython.parallel cimport prange, parallel, threadid

from chiralgran._cell cimport G_SIN, drive_rates, mat_mul
from chiralgran._friction cimport (ContactParams, ContactOut, SENSE_FORCE, TRUNC_TOTAL,
                                   contact_law, contact_law_default)
from chiralgran._state cimport E_NONE, E_OVERLAP


cdef struct Sys:
    # flat view of the state and the output for the pair loop (filled once per call)
    int n
    const double* pos
    const double* velh    # velocity used for the history increment (half step when stepping)
    const double* vels    # velocity used for dashpots / sliding sense / drag
    const double* omh
    const double* oms
    const double* radius
    const int* start
    const int* nbr
    const unsigned char* img
    double* hist
    unsigned char* state
    double* pfn
    double* pft
    double imgx[9]
    double imgy[9]
    double imgvx[9]       # H-dot k   (with vels)
    double imgvy[9]
    double imghx[9]       # (H_{n+1} - H_n)/dt k  (with velh)
    double imghy[9]
    ContactParams cp
    int stepping
    int second_order
    double dt
    int want_stress
    int want_energy
    int nmaps
    int* maps[8]
    int mapoff[8]
    double overlap_limit


cdef inline int _imidx(int kx, int ky) noexcept nogil:
    return (kx + 1) * 3 + (ky + 1)


cdef inline void _row_impl(Sys* S, int i, double* fb, double* sb, double* rb, double* err,
                           const bint variant) noexcept nogil:
    """All contacts (i, j > i) of row i.  fb: (N, 3) thread buffer [fx, fy, tau];
    sb: [sxx, sxy, syx, syy, energy]; rb: region stress buffer (rows, 4);
    err: [flag, i, j, overlap].  ``variant`` is a constant of each caller (_row_default,
    _row_variant), so the compiler specialises the loop to one contact law."""
    cdef int kk, j, im, mm, off
    cdef double dx, dy, d2, d, nx, ny, tx, ty, rsum, delta, ai, aj, vx, vy, vn, vt, vtc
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
            if S.pfn != NULL:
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
        vtc = vx * tx + vy * ty
        vt = vtc - (ai * S.oms[i] + aj * S.oms[j])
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
        if variant:
            contact_law(&S.cp, delta, vn, vt, vtc, s_trial, &co)
        else:
            contact_law_default(&S.cp, delta, vn, vt, s_trial, &co)
        if S.stepping:
            S.hist[kk] = co.s_new
            S.state[kk] = 1 if co.sliding == 0 else (2 if co.sliding > 0 else 3)
        if S.pfn != NULL:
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
            for mm in range(S.nmaps):
                off = S.mapoff[mm]
                ri_reg = S.maps[mm][i]
                rj_reg = S.maps[mm][j]
                if ri_reg >= 0:
                    rb[4 * (off + ri_reg)] += 0.5 * sxx
                    rb[4 * (off + ri_reg) + 1] += 0.5 * sxy
                    rb[4 * (off + ri_reg) + 2] += 0.5 * syx
                    rb[4 * (off + ri_reg) + 3] += 0.5 * syy
                if rj_reg >= 0:
                    rb[4 * (off + rj_reg)] += 0.5 * sxx
                    rb[4 * (off + rj_reg) + 1] += 0.5 * sxy
                    rb[4 * (off + rj_reg) + 2] += 0.5 * syx
                    rb[4 * (off + rj_reg) + 3] += 0.5 * syy
        if S.want_energy:
            sb[4] += 0.5 * S.cp.kn * delta * delta
            if S.cp.friction:
                sb[4] += 0.5 * S.cp.kt * co.s_new * co.s_new


cdef void _row_default(Sys* S, int i, double* fb, double* sb, double* rb,
                       double* err) noexcept nogil:
    _row_impl(S, i, fb, sb, rb, err, 0)


cdef void _row_variant(Sys* S, int i, double* fb, double* sb, double* rb,
                       double* err) noexcept nogil:
    _row_impl(S, i, fb, sb, rb, err, 1)


cdef void _row(Sys* S, int i, double* fb, double* sb, double* rb, double* err) noexcept nogil:
    if S.cp.sense_rule == SENSE_FORCE and S.cp.trunc == TRUNC_TOTAL:
        _row_default(S, i, fb, sb, rb, err)
    else:
        _row_variant(S, i, fb, sb, rb, err)


cdef void _fill_images(const State* st, Sys* S, int stepping, int predicted) noexcept nogil:
    """Image offsets H k and image velocities of S at the current cell and time."""
    cdef int kx, ky, k
    cdef double Vs[4]
    cdef double Vh[4]
    cdef double L[4]
    cdef double A[4]
    cdef double HVs[4]
    cdef double HVh[4]
    cdef double t = st.ig.t
    cdef double h = st.ig.dt
    if st.drive.cell_follows:
        drive_rates(&st.drive, t, h, (2 if predicted else 1) if stepping else 0, Vs, L, A)
        drive_rates(&st.drive, t, h, 1 if stepping else 0, Vh, L, A)
        mat_mul(Vs, st.cell.Href, HVs)
        mat_mul(Vh, st.cell.Href, HVh)
    else:
        memset(HVs, 0, 4 * sizeof(double))
        memset(HVh, 0, 4 * sizeof(double))
    for kx in range(-1, 2):
        for ky in range(-1, 2):
            k = _imidx(kx, ky)
            S.imgx[k] = st.cell.H[0] * kx + st.cell.H[1] * ky
            S.imgy[k] = st.cell.H[2] * kx + st.cell.H[3] * ky
            S.imgvx[k] = HVs[0] * kx + HVs[1] * ky
            S.imgvy[k] = HVs[2] * kx + HVs[3] * ky
            S.imghx[k] = HVh[0] * kx + HVh[1] * ky
            S.imghy[k] = HVh[2] * kx + HVh[3] * ky


cdef int evaluate_forces(State* st, int stepping, int predicted, const double* vels,
                         const double* oms, ForceOut* out, Kick* K) noexcept nogil:
    """Forces and torques into out.fb[0] (interaction) and out.ob (one-body); no GIL.

    vels, oms: velocities for dashpots, the sliding sense and the drags (the half-step or
    predicted ones when stepping, the full-step ones for an evaluation).  With
    nthreads > 1 the rows of the half list are split statically over the threads, each
    thread scatters into its own buffer, and the buffers are summed in a fixed order
    (deterministic for a given thread count).  The thread-buffer sum, the one-body terms
    and (with K) the second half kick run in one per-particle pass: two OpenMP regions
    per force evaluation.  Returns E_NONE or E_OVERLAP (out.err says which pair)."""
    cdef Sys S
    cdef int n = st.p.n
    cdef int nt = st.ig.nt
    cdef int i, tid, k, r, c, lo, hi, mm
    cdef long long stride = 3 * <long long> n
    cdef double* fb = out.fb
    cdef double* ob = out.ob
    cdef double* sb = out.sb
    cdef double* rb = out.rb
    cdef double* err = out.err
    cdef const double* p = st.p.pos
    cdef const double* m = st.p.mass
    cdef double L[4]
    cdef double A[4]
    cdef double Dd[4]
    cdef double ux, uy, rx, ry, fxo, fyo, bsum
    cdef bint onebody
    cdef bint friction = st.m.cp.friction != 0
    cdef bint use_ext = st.p.use_ext != 0
    cdef bint drag = st.m.zeta != 0.0
    cdef bint rdrag = st.m.zeta_r != 0.0 and (friction or use_ext)
    cdef bint sllod_acc
    cdef double zeta = st.m.zeta
    cdef double zeta_r = st.m.zeta_r
    cdef double rrx = st.drive.rrefx
    cdef double rry = st.drive.rrefy
    cdef double wflow = 0.0
    cdef int nreg4 = 0
    S.n = n
    S.pos = st.p.pos
    S.velh = st.p.vel
    S.omh = st.p.omega
    S.vels = vels
    S.oms = oms
    S.radius = st.p.radius
    S.start = st.nl.start
    S.nbr = st.nl.nbr
    S.img = st.nl.img
    S.hist = st.nl.hist
    S.state = st.nl.state
    S.pfn = out.pfn
    S.pft = out.pft
    S.cp = st.m.cp
    S.stepping = stepping
    S.second_order = st.ig.second_order
    S.dt = st.ig.dt
    S.want_stress = out.want_stress
    S.want_energy = out.want_energy
    S.nmaps = out.nmaps if out.want_stress else 0
    for mm in range(S.nmaps):
        S.maps[mm] = out.maps[mm]
        S.mapoff[mm] = out.mapoff[mm]
        nreg4 = out.rstride
    S.overlap_limit = st.ig.overlap_limit
    err[0] = 0.0
    _fill_images(st, &S, stepping, predicted)
    memset(sb, 0, nt * 8 * sizeof(double))
    if nreg4 > 0:
        memset(rb, 0, nt * out.rstride * sizeof(double))
    tid = 0
    if nt == 1:
        memset(fb, 0, stride * sizeof(double))
        for i in range(n):
            _row(&S, i, fb, sb, rb, err)
    else:
        with parallel(num_threads=nt):
            # each thread zeroes and fills only its own buffer: no barrier needed
            tid = threadid()
            memset(fb + tid * stride, 0, stride * sizeof(double))
            for i in prange(n, schedule='static'):
                _row(&S, i, fb + tid * stride, sb + 8 * tid, rb + tid * out.rstride, err)
        for k in range(1, nt):
            for r in range(5):
                sb[r] += sb[8 * k + r]
            for i in range(nreg4):
                rb[i] += rb[k * out.rstride + i]
    out.stress[0] = sb[0]
    out.stress[1] = sb[1]
    out.stress[2] = sb[2]
    out.stress[3] = sb[3]
    out.energy = sb[4]
    # one-body terms (drag relative to the streaming velocity, SLLOD force, loads) go
    # to ob, so that fb[0] keeps the interaction forces alone
    sllod_acc = st.drive.sllod != 0 and st.drive.kind == G_SIN
    out.have_onebody = 1 if (drag or sllod_acc or rdrag or use_ext) else 0
    onebody = out.have_onebody != 0
    if onebody and (drag or sllod_acc or (rdrag and st.m.rdrag_flow)):
        drive_rates(&st.drive, st.ig.t, st.ig.dt, (2 if predicted else 1) if stepping else 0,
                    Dd, L, A)
        if not st.drive.sllod:
            memset(L, 0, 4 * sizeof(double))
            memset(A, 0, 4 * sizeof(double))
        if rdrag and st.m.rdrag_flow:
            wflow = 0.5 * (L[2] - L[1])
    if nt > 1 or onebody or K != NULL:
        for c in prange(nt, num_threads=nt, schedule='static'):
            lo = chunk_begin(c, n, nt)
            hi = chunk_begin(c + 1, n, nt)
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
                            fxo = fxo - zeta * (vels[2 * i] - ux)
                            fyo = fyo - zeta * (vels[2 * i + 1] - uy)
                        if sllod_acc:
                            fxo = fxo + m[i] * (A[0] * rx + A[1] * ry)
                            fyo = fyo + m[i] * (A[2] * rx + A[3] * ry)
                    if use_ext:
                        fxo = fxo + st.p.ext_force[2 * i]
                        fyo = fyo + st.p.ext_force[2 * i + 1]
                    ob[3 * i] = fxo
                    ob[3 * i + 1] = fyo
                    ob[3 * i + 2] = ((-zeta_r * (oms[i] - wflow)) if rdrag else 0.0) + (st.p.ext_torque[i] if use_ext else 0.0)
                if K != NULL:
                    # second half kick, with a NaN/inf probe on the new velocities and spins
                    if K.mob[i]:
                        half_kick(fb, ob, onebody, i, K.hdt, K.im[i], K.iI[i], K.rot,
                                  K.v, K.w, K.v, K.w)
                        bsum = bsum + (K.v[2 * i] * 0.0 + K.v[2 * i + 1] * 0.0 + K.w[i] * 0.0)
                    elif K.walls:
                        K.v[2 * i] = K.vp[2 * i]
                        K.v[2 * i + 1] = K.vp[2 * i + 1]
            if K != NULL:
                K.cbuf[c] = bsum
    if err[0] != 0.0:
        return E_OVERLAP
    return E_NONE
