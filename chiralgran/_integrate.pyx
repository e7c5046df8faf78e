# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The integrator: velocity Verlet with Lees-Edwards cells, SLLOD and walls (the LAMMPS
"fix nve/sphere + fix deform + fix wall" of chiralgran), box flips and wrapping at list
rebuilds, and the observers' accumulator slots.

docs/model.md ("Time integration", "Drive rates", "Lees-Edwards") states the scheme.  The
step loop runs without the GIL; the O(N) loops (kick, drift, rebuild check, predictor) are
split over the threads like the pair loop.
"""
from libc.math cimport fabs
from libc.stdlib cimport malloc, free
from libc.string cimport memset, memcpy
from cython.parallel cimport prange

from chiralgran._cell cimport (G_SIN, cell_flip_count, cell_flip_due, cell_update, cell_wrap,
                               drive_D, drive_rates, mat_inv, mat_mul)
from chiralgran._forces cimport ForceOut, Kick, chunk_begin, evaluate_forces, half_kick
from chiralgran._nlist cimport (nlist_affine_since_build, nlist_build, nlist_needs_rebuild,
                                nlist_skin_violated)
from chiralgran._state cimport (E_NONE, E_NONFINITE, E_MEMORY, MAX_SLOTS, State)


cdef void _reduce_and_wrap(State* st, int stepping) noexcept nogil:
    """Box flip (Lagrange reduction of a2 against a1) and wrapping, list-build time only.

    A particle moved by a lattice vector H k becomes its own image, so its velocity gets
    the image velocity of the integrator (docs/model.md): V_h Href k for the half-step
    velocities inside a step, V_c Href k for full-step velocities; inside a step the stored
    SLLOD force of the previous step is shifted by -m A_n H_n k too, so that the velocity
    predictor sees the image's force."""
    cdef double m
    cdef int i, k
    cdef double kx, ky, sx, sy
    cdef double kk[2]
    cdef double ss[2]
    cdef double* p = st.p.pos
    cdef double* v = st.p.vel
    cdef double* x0 = st.p.x0
    cdef double* ob = st.ig.ob
    cdef const double* mass = st.p.mass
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
    cdef bint shift_force = False
    cdef double t = st.ig.t
    cdef double dt = st.ig.dt
    if cell_flip_due(&st.cell):
        m = cell_flip_count(st.cell.H)
        st.cell.Href[1] -= m * st.cell.Href[0]
        st.cell.Href[3] -= m * st.cell.Href[2]
        cell_update(&st.cell, &st.drive, t)
    drive_D(&st.drive, t, D)
    mat_inv(D, Dinv)
    if st.drive.cell_follows:
        drive_rates(&st.drive, t, dt, 1 if stepping else 0, V, L, A)
        mat_mul(V, st.cell.Href, HV)
        if stepping and st.drive.sllod and st.drive.kind == G_SIN and st.ig.have_onebody:
            # A_n H_n = (D_{n+1} - 2 D_n + D_{n-1}) / dt^2 Href, with t_{n+1} = t
            drive_D(&st.drive, t, D0)
            drive_D(&st.drive, t - dt, Dm)
            drive_D(&st.drive, t - 2 * dt, Dmm)
            for k in range(4):
                A[k] = (D0[k] - 2 * Dm[k] + Dmm[k]) / (dt * dt)
            mat_mul(A, st.cell.Href, HA)
            shift_force = True
    else:
        memset(HV, 0, 4 * sizeof(double))
    for i in range(st.p.n):
        cell_wrap(st.cell.H, st.cell.Hinv, st.cell.pbcx, st.cell.pbcy, p[2 * i], p[2 * i + 1],
                  kk, ss)
        kx = kk[0]
        ky = kk[1]
        if kx != 0.0 or ky != 0.0:
            sx = ss[0]
            sy = ss[1]
            p[2 * i] -= sx
            p[2 * i + 1] -= sy
            v[2 * i] -= HV[0] * kx + HV[1] * ky
            v[2 * i + 1] -= HV[2] * kx + HV[3] * ky
            if shift_force:
                ob[3 * i] -= mass[i] * (HA[0] * kx + HA[1] * ky)
                ob[3 * i + 1] -= mass[i] * (HA[2] * kx + HA[3] * ky)
            if st.p.use_walls and not st.drive.cell_follows:
                x0[2 * i] -= Dinv[0] * sx + Dinv[1] * sy
                x0[2 * i + 1] -= Dinv[2] * sx + Dinv[3] * sy


cdef int rebuild(State* st, int stepping) noexcept nogil:
    """Wrap, reduce the cell, and rebuild the Verlet list keeping contact history."""
    _reduce_and_wrap(st, stepping)
    return nlist_build(&st.nl, &st.cell, &st.p)


cdef void _integrator_out(State* st, ForceOut* out) noexcept nogil:
    """The integrator's ForceOut: its own force buffers and the observers' region maps."""
    cdef int k
    out.fb = st.ig.fb
    out.ob = st.ig.ob
    out.sb = st.ig.sb
    out.rb = st.obs.rb
    out.rstride = 4 * (st.obs.nreg_total if st.obs.nreg_total > 1 else 1)
    out.nmaps = st.obs.nmaps
    for k in range(st.obs.nmaps):
        out.maps[k] = st.obs.maps[k]
        out.mapoff[k] = st.obs.mapoff[k]
    out.pfn = st.nl.pfn if st.obs.record_pairs else NULL
    out.pft = st.nl.pft if st.obs.record_pairs else NULL
    out.want_stress = 0
    for k in range(st.obs.nslots):
        if st.obs.slots[k].active:
            out.want_stress = 1
    out.want_energy = 0


cdef int initial_forces(State* st) noexcept nogil:
    """Forces of the current state (full-step velocities, committed history) into the
    integrator's buffers: what the first half kick of the next step uses."""
    cdef ForceOut out
    cdef int code
    _integrator_out(st, &out)
    out.want_stress = 0
    code = evaluate_forces(st, 0, 0, st.p.vel, st.p.omega, &out, NULL)
    st.ig.have_onebody = out.have_onebody
    if code != E_NONE:
        st.ig.err[0] = out.err[0]
        st.ig.err[1] = out.err[1]
        st.ig.err[2] = out.err[2]
        st.ig.err[3] = out.err[3]
    return code


cdef void slots_accumulate(State* st, const double* stress, const double* rb,
                           double dt) noexcept nogil:
    """Add one step of the IK stress to every active slot: sum f r dt divided by the
    current area, and undivided (with the range of areas seen), for the cell and for the
    regions of the slot's map."""
    cdef int s, k, off, nr
    cdef double area = fabs(st.cell.H[0] * st.cell.H[3] - st.cell.H[1] * st.cell.H[2])
    cdef double* ar
    for s in range(st.obs.nslots):
        if not st.obs.slots[s].active:
            continue
        if st.obs.slots[s].time == 0.0:
            st.obs.slots[s].amin = area
            st.obs.slots[s].amax = area
        elif area < st.obs.slots[s].amin:
            st.obs.slots[s].amin = area
        elif area > st.obs.slots[s].amax:
            st.obs.slots[s].amax = area
        for k in range(4):
            st.obs.slots[s].acc_raw[k] += stress[k] * dt
            st.obs.slots[s].acc[k] += stress[k] * dt / area
        st.obs.slots[s].time += dt
        if st.obs.slots[s].map >= 0 and rb != NULL:
            off = st.obs.mapoff[st.obs.slots[s].map]
            nr = st.obs.nregion[st.obs.slots[s].map]
            ar = st.obs.slots[s].acc_region
            for k in range(4 * nr):
                ar[k] += rb[4 * off + k] * dt / area
                ar[4 * nr + k] += rb[4 * off + k] * dt


cdef int verlet_run(State* st, long long nsteps, long long* done, double* errbuf) noexcept nogil:
    """Advance nsteps velocity-Verlet steps.  Returns an error code; ``done`` = steps done.

    errbuf (4 doubles): [flag, i, j, overlap] of an overlap error."""
    cdef ForceOut out
    cdef Kick K
    cdef int n = st.p.n
    cdef int nt = st.ig.nt
    cdef long long s
    cdef int i, code = 0, k, c, lo, hi
    cdef double dt = st.ig.dt
    cdef double hdt = 0.5 * dt
    cdef double* p = st.p.pos
    cdef double* v = st.p.vel
    cdef double* th = st.p.theta
    cdef double* w = st.p.omega
    cdef double* vp = st.ig.vpred
    cdef double* wp = st.ig.wpred
    cdef double* fb = st.ig.fb
    cdef double* ob = st.ig.ob
    cdef const double* x0 = st.p.x0
    cdef const double* im = st.p.inv_mass
    cdef const double* iI = st.p.inv_inertia
    cdef const unsigned char* mob = st.p.mobile
    cdef double dxm, dym, d2, dm, bsum, dmax2, rmax
    cdef double Dn1[4]
    cdef double Vh[4]
    cdef double Vw[4]
    cdef double Lw[4]
    cdef double Aw[4]
    cdef double T[4]
    cdef double rx, ry, rrx, rry
    cdef bint rot = st.m.cp.friction != 0 or st.p.use_ext != 0
    cdef bint walls = st.p.use_walls != 0
    cdef bint pred = st.ig.second_order != 0
    cdef bint onebody, need, fuse
    cdef int rebuild_every = st.ig.rebuild_every
    cdef double* pb
    cdef double* cbuf = <double*> malloc(2 * nt * sizeof(double))
    done[0] = 0
    if cbuf == NULL:
        return E_MEMORY
    if not st.nl.valid:
        code = rebuild(st, 0)
        if code != E_NONE:
            free(cbuf)
            return code
    _integrator_out(st, &out)
    rmax = st.p.rmax
    rrx = st.drive.rrefx
    rry = st.drive.rrefy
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
    for s in range(nsteps):
        onebody = st.ig.have_onebody != 0
        pb = st.nl.pos_build
        st.ig.t += dt
        st.ig.step_count += 1
        cell_update(&st.cell, &st.drive, st.ig.t)
        if fuse:
            nlist_affine_since_build(&st.nl, &st.cell, T)
        # kick (half) + drift, and the skin criterion on the new positions
        for c in prange(nt, num_threads=nt, schedule='static'):
            lo = chunk_begin(c, n, nt)
            hi = chunk_begin(c + 1, n, nt)
            dm = 0.0
            for i in range(lo, hi):
                if mob[i]:
                    half_kick(fb, ob, onebody, i, hdt, im[i], iI[i], rot, v, w, v, w)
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
            drive_D(&st.drive, st.ig.t, Dn1)
            drive_rates(&st.drive, st.ig.t, dt, 1, Vh, Lw, Aw)
            drive_rates(&st.drive, st.ig.t, dt, 2 if pred else 1, Vw, Lw, Aw)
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
        need = rebuild_every > 0 and st.ig.step_count % rebuild_every == 0
        if not need:
            if fuse:
                dmax2 = 0.0
                for c in range(nt):
                    if cbuf[c] > dmax2:
                        dmax2 = cbuf[c]
                need = cell_flip_due(&st.cell) or nlist_skin_violated(&st.nl, T, dmax2, rmax)
            else:
                need = nlist_needs_rebuild(&st.nl, &st.cell, &st.p, rrx, rry)
        if need:
            code = rebuild(st, 1)
            if code != E_NONE:
                done[0] = s + 1
                break
            _integrator_out(st, &out)       # the list's arrays may have moved
        if pred:
            # predicted full-step velocity v_{n+1} ~ v_{n+1/2} + dt/2 a_n for dashpots
            for c in prange(nt, num_threads=nt, schedule='static'):
                lo = chunk_begin(c, n, nt)
                hi = chunk_begin(c + 1, n, nt)
                for i in range(lo, hi):
                    if mob[i]:
                        half_kick(fb, ob, onebody, i, hdt, im[i], iI[i], rot, v, w, vp, wp)
        code = evaluate_forces(st, 1, 1 if pred else 0, vp if pred else v,
                               wp if pred else w, &out, &K)
        st.ig.have_onebody = out.have_onebody
        if code != E_NONE:
            errbuf[0] = out.err[0]
            errbuf[1] = out.err[1]
            errbuf[2] = out.err[2]
            errbuf[3] = out.err[3]
            done[0] = s + 1
            break
        bsum = 0.0
        for c in range(nt):
            bsum = bsum + cbuf[nt + c]
        if bsum != 0.0 or bsum != bsum:
            code = E_NONFINITE
            done[0] = s + 1
            break
        if out.want_stress:
            slots_accumulate(st, out.stress, out.rb, dt)
        done[0] = s + 1
    free(cbuf)
    return code
