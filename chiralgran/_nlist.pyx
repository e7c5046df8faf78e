# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The Verlet list with per-contact tangential history (the LAMMPS neighbor + fix
neigh/history pair).

The half list keeps, for every disc i, the neighbours j > i within R_i + R_j + skin,
sorted by j, each with its periodic image index.  A rebuild carries the history (s and
the contact state) of every pair that is in both lists; a pair that leaves the list
loses it (it has been out of contact for at least the skin distance).  Bins are laid out
in fractional coordinates, so the build works in any tilted cell.
"""
from libc.math cimport floor, sqrt, fabs
from libc.stdlib cimport malloc, realloc, free
from libc.string cimport memset, memcpy

from chiralgran._cell cimport cell_flip_due, cell_width, mat_inv, mat_mul
from chiralgran._state cimport E_NONE, E_CELL, E_MEMORY


cdef inline int _imidx(int kx, int ky) noexcept nogil:
    return (kx + 1) * 3 + (ky + 1)


cdef int nlist_init(NList* nl, int n) noexcept nogil:
    """Empty list for n discs (skin 0.3 until set)."""
    nl.n = n
    nl.start = <int*> malloc((n + 1) * sizeof(int))
    nl.pos_build = <double*> malloc((2 * n if n > 0 else 1) * sizeof(double))
    nl.nbr = NULL
    nl.img = NULL
    nl.hist = NULL
    nl.state = NULL
    nl.pfn = NULL
    nl.pft = NULL
    nl.cap = 0
    nl.npairs = 0
    nl.skin = 0.3
    nl.nbuilds = 0
    nl.valid = 0
    memset(nl.Hb, 0, 4 * sizeof(double))
    if nl.start == NULL or nl.pos_build == NULL:
        return E_MEMORY
    memset(nl.start, 0, (n + 1) * sizeof(int))
    memset(nl.pos_build, 0, 2 * n * sizeof(double))
    return nlist_reserve(nl, 16 if 8 * n < 16 else 8 * n)


cdef void nlist_free(NList* nl) noexcept nogil:
    free(nl.start)
    free(nl.pos_build)
    free(nl.nbr)
    free(nl.img)
    free(nl.hist)
    free(nl.state)
    free(nl.pfn)
    free(nl.pft)
    nl.start = NULL
    nl.pos_build = NULL
    nl.nbr = NULL
    nl.img = NULL
    nl.hist = NULL
    nl.state = NULL
    nl.pfn = NULL
    nl.pft = NULL
    nl.cap = 0
    nl.npairs = 0


cdef void* _grow(void* a, size_t nbytes, bint* ok) noexcept nogil:
    """realloc(a, nbytes); on failure a itself (still valid, unchanged) and *ok = False."""
    cdef void* q = realloc(a, nbytes)
    if q == NULL:
        ok[0] = False
        return a
    return q


cdef int nlist_reserve(NList* nl, int cap) noexcept nogil:
    """Room for cap pairs in every per-pair array (E_MEMORY leaves nl.cap as it was)."""
    cdef bint ok = True
    if cap <= nl.cap:
        return E_NONE
    nl.nbr = <int*> _grow(nl.nbr, cap * sizeof(int), &ok)
    nl.img = <unsigned char*> _grow(nl.img, cap * sizeof(unsigned char), &ok)
    nl.hist = <double*> _grow(nl.hist, cap * sizeof(double), &ok)
    nl.state = <unsigned char*> _grow(nl.state, cap * sizeof(unsigned char), &ok)
    nl.pfn = <double*> _grow(nl.pfn, cap * sizeof(double), &ok)
    nl.pft = <double*> _grow(nl.pft, cap * sizeof(double), &ok)
    if not ok:
        return E_MEMORY
    nl.cap = cap
    return E_NONE


cdef double nlist_cutoff(const NList* nl, const Particles* p) noexcept nogil:
    """Neighbour cutoff 2 max(R) + skin."""
    return 2.0 * p.rmax + nl.skin


cdef void nlist_mark_built(NList* nl, const CellGeom* c, const Particles* p) noexcept nogil:
    """Declare the installed list built at the current positions and cell."""
    memcpy(nl.pos_build, p.pos, 2 * p.n * sizeof(double))
    memcpy(nl.Hb, c.H, 4 * sizeof(double))
    nl.valid = 1


cdef int nlist_build(NList* nl, const CellGeom* c, const Particles* p) noexcept nogil:
    """Rebuild the list at the current (wrapped) positions, keeping contact history.

    Returns E_NONE, E_CELL (the cutoff is not below half a cell width: the minimum image
    would be ambiguous) or E_MEMORY."""
    cdef int n = p.n
    cdef const double* pos = p.pos
    cdef const double* R = p.radius
    cdef const unsigned char* mob = p.mobile
    cdef int i, j, a, b, cc, q, kx, ky, nbx, nby, bxi, byi, nb, ii, jj, tmpj
    cdef double rc, w0, w1, dfx, dfy, rx, ry, lim
    cdef unsigned char tmpi
    cdef int stencil[9]
    cdef int ns, s, dup, bx2, by2, rowbeg, code
    cdef int m = 0
    cdef bint failed
    cdef double* fr = NULL
    cdef int* binof = NULL
    cdef int* bstart = NULL
    cdef int* fill = NULL
    cdef int* members = NULL
    cdef int* ostart = NULL
    cdef int* onbr = NULL
    cdef double* ohist = NULL
    cdef unsigned char* ostate = NULL
    rc = nlist_cutoff(nl, p)
    w0 = cell_width(c.H, 0)
    w1 = cell_width(c.H, 1)
    if (c.pbcx and rc >= 0.5 * w0) or (c.pbcy and rc >= 0.5 * w1):
        return E_CELL
    nbx = max(1, min(<int> floor(w0 / rc), 4096))
    nby = max(1, min(<int> floor(w1 / rc), 4096))
    nb = nbx * nby
    code = E_MEMORY
    fr = <double*> malloc((2 * n + 2) * sizeof(double))
    binof = <int*> malloc((n + 1) * sizeof(int))
    bstart = <int*> malloc((nb + 1) * sizeof(int))
    fill = <int*> malloc((nb + 1) * sizeof(int))
    members = <int*> malloc((n + 1) * sizeof(int))
    ostart = <int*> malloc((n + 1) * sizeof(int))
    onbr = <int*> malloc(max(1, nl.npairs) * sizeof(int))
    ohist = <double*> malloc(max(1, nl.npairs) * sizeof(double))
    ostate = <unsigned char*> malloc(max(1, nl.npairs))
    if (fr == NULL or binof == NULL or bstart == NULL or fill == NULL or members == NULL
            or ostart == NULL or onbr == NULL or ohist == NULL or ostate == NULL):
        failed = True
    else:
        failed = False
    if not failed:
        # fractional coordinates and bins (counting sort: members by bin, then by index)
        memset(bstart, 0, (nb + 1) * sizeof(int))
        for i in range(n):
            fr[2 * i] = c.Hinv[0] * pos[2 * i] + c.Hinv[1] * pos[2 * i + 1]
            fr[2 * i + 1] = c.Hinv[2] * pos[2 * i] + c.Hinv[3] * pos[2 * i + 1]
            bxi = <int> floor(fr[2 * i] * nbx)
            byi = <int> floor(fr[2 * i + 1] * nby)
            bxi = min(max(bxi, 0), nbx - 1)
            byi = min(max(byi, 0), nby - 1)
            binof[i] = bxi + nbx * byi
            bstart[binof[i] + 1] += 1
        for i in range(nb):
            bstart[i + 1] += bstart[i]
            fill[i] = bstart[i]
        for i in range(n):
            members[fill[binof[i]]] = i
            fill[binof[i]] += 1
        # old list, for the history transfer
        memcpy(ostart, nl.start, (n + 1) * sizeof(int))
        if nl.npairs > 0:
            memcpy(onbr, nl.nbr, nl.npairs * sizeof(int))
            memcpy(ohist, nl.hist, nl.npairs * sizeof(double))
            memcpy(ostate, nl.state, nl.npairs)
        code = E_NONE
        for i in range(n):
            nl.start[i] = m
            rowbeg = m
            bxi = binof[i] % nbx
            byi = binof[i] // nbx
            ns = 0
            for a in range(-1, 2):
                bx2 = bxi + a
                if c.pbcx:
                    bx2 = (bx2 + nbx) % nbx
                elif bx2 < 0 or bx2 >= nbx:
                    continue
                for b in range(-1, 2):
                    by2 = byi + b
                    if c.pbcy:
                        by2 = (by2 + nby) % nby
                    elif by2 < 0 or by2 >= nby:
                        continue
                    cc = bx2 + nbx * by2
                    dup = 0
                    for s in range(ns):
                        if stencil[s] == cc:
                            dup = 1
                    if not dup:
                        stencil[ns] = cc
                        ns += 1
            for s in range(ns):
                cc = stencil[s]
                for q in range(bstart[cc], bstart[cc + 1]):
                    j = members[q]
                    if j <= i:
                        continue
                    if not mob[i] and not mob[j]:
                        continue
                    dfx = fr[2 * i] - fr[2 * j]
                    dfy = fr[2 * i + 1] - fr[2 * j + 1]
                    kx = <int> floor(dfx + 0.5) if c.pbcx else 0
                    ky = <int> floor(dfy + 0.5) if c.pbcy else 0
                    dfx -= kx
                    dfy -= ky
                    rx = c.H[0] * dfx + c.H[1] * dfy
                    ry = c.H[2] * dfx + c.H[3] * dfy
                    lim = R[i] + R[j] + nl.skin
                    if rx * rx + ry * ry < lim * lim:
                        if m >= nl.cap:
                            if nlist_reserve(nl, 2 * nl.cap) != E_NONE:
                                code = E_MEMORY
                                break
                        nl.nbr[m] = j
                        nl.img[m] = <unsigned char> _imidx(kx, ky)
                        m += 1
                if code != E_NONE:
                    break
            if code != E_NONE:
                break
            # sort the row by j (insertion sort; rows are short)
            for ii in range(rowbeg + 1, m):
                tmpj = nl.nbr[ii]
                tmpi = nl.img[ii]
                jj = ii - 1
                while jj >= rowbeg and nl.nbr[jj] > tmpj:
                    nl.nbr[jj + 1] = nl.nbr[jj]
                    nl.img[jj + 1] = nl.img[jj]
                    jj -= 1
                nl.nbr[jj + 1] = tmpj
                nl.img[jj + 1] = tmpi
            # carry the history of row i over (both rows sorted by j)
            jj = ostart[i]
            for ii in range(rowbeg, m):
                nl.hist[ii] = 0.0
                nl.state[ii] = 0
                nl.pfn[ii] = 0.0
                nl.pft[ii] = 0.0
                if nl.npairs > 0:
                    while jj < ostart[i + 1] and onbr[jj] < nl.nbr[ii]:
                        jj += 1
                    if jj < ostart[i + 1] and onbr[jj] == nl.nbr[ii]:
                        nl.hist[ii] = ohist[jj]
                        nl.state[ii] = ostate[jj]
        if code == E_NONE:
            nl.start[n] = m
            nl.npairs = m
            nlist_mark_built(nl, c, p)
            nl.nbuilds += 1
        else:
            # out of memory half-way: restore the old list (history intact)
            memcpy(nl.start, ostart, (n + 1) * sizeof(int))
            if nl.npairs > 0:
                memcpy(nl.nbr, onbr, nl.npairs * sizeof(int))
                memcpy(nl.hist, ohist, nl.npairs * sizeof(double))
                memcpy(nl.state, ostate, nl.npairs)
            nl.valid = 0
    free(fr)
    free(binof)
    free(bstart)
    free(fill)
    free(members)
    free(ostart)
    free(onbr)
    free(ohist)
    free(ostate)
    return code


cdef void nlist_affine_since_build(const NList* nl, const CellGeom* c, double* T) noexcept nogil:
    """T = H Hb^-1, the cell deformation since the last build."""
    cdef double Hbinv[4]
    mat_inv(nl.Hb, Hbinv)
    mat_mul(c.H, Hbinv, T)


cdef bint nlist_skin_violated(const NList* nl, const double* T, double dmax2,
                              double rmax) noexcept nogil:
    """Skin criterion: 2 max|non-affine displacement| + (1 - s_min(T)) (2 R_max + skin)
    >= skin, with s_min the smallest singular value of the cell deformation T."""
    cdef double a, b, c, d, s1, s2, q, smin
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
    return 2.0 * sqrt(dmax2) + (1.0 - smin) * (2.0 * rmax + nl.skin) >= nl.skin


cdef bint nlist_needs_rebuild(const NList* nl, const CellGeom* c, const Particles* p,
                              double rrefx, double rrefy) noexcept nogil:
    """Skin criterion relative to the affine deformation since the last build, or a
    Lees-Edwards tilt past half a box length (box flip due)."""
    cdef double T[4]
    cdef double dxm, dym, dmax2, d2
    cdef int i
    cdef const double* pp = p.pos
    cdef const double* pb = nl.pos_build
    if cell_flip_due(c):
        return True
    nlist_affine_since_build(nl, c, T)
    dmax2 = 0.0
    for i in range(p.n):
        dxm = (pp[2 * i] - rrefx) - (T[0] * (pb[2 * i] - rrefx) + T[1] * (pb[2 * i + 1] - rrefy))
        dym = (pp[2 * i + 1] - rrefy) - (T[2] * (pb[2 * i] - rrefx) + T[3] * (pb[2 * i + 1] - rrefy))
        d2 = dxm * dxm + dym * dym
        if d2 > dmax2:
            dmax2 = d2
    return nlist_skin_violated(nl, T, dmax2, p.rmax)
