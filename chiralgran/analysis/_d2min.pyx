# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled kernels of :mod:`chiralgran.analysis.deformation` (D2min).

``separations``, ``neighbours``, ``max_move2`` and ``d2min_from`` do the same arithmetic,
operation for operation, as the numpy reference functions of that module (``_min_image``,
``_neighbours``, ``_d2min_from``): minimum-image separations of a pair list, the cut on
the neighbour distance, the largest displacement since a list build, and the Falk-Langer
sums, local fits and residuals, accumulated in the order of ``np.bincount`` (over i, then
over j, added), so that ``d2min`` agrees with the numpy path to round-off (bit for bit in
a rectangular cell; tests/test_amorphous.py).

``cell_pairs`` (the skin list's candidates from a cell list; the reference uses scipy's
cKDTree) finds the same pairs in another order, and ``series_d2min`` (one frame of
``D2minSeries`` in one call) accumulates both discs of a pair together: the same D2min to
round-off (1e-12 relative in the tests).

Cells are passed as (H, H^-1) row-major with the cell vectors as columns, ``rect`` (H
diagonal: per-axis minimum image, as the reference) and the periodicity of each axis.
"""
import numpy as np
cimport numpy as cnp
from libc.math cimport NAN, fabs, floor, rint, sqrt
from libc.stdlib cimport free, malloc, realloc

cnp.import_array()


cdef struct Geom:
    double h[4]
    double hi[4]
    double inside[2]    # |d| below this is its own minimum image (rectangular cells)
    int rect
    int px
    int py


cdef Geom _geom(object H, object Hinv, bint rect, bint px, bint py):
    cdef Geom g
    cdef double[:, ::1] a = np.ascontiguousarray(H, dtype=np.float64)
    cdef double[:, ::1] b = np.ascontiguousarray(Hinv, dtype=np.float64)
    g.h[0], g.h[1], g.h[2], g.h[3] = a[0, 0], a[0, 1], a[1, 0], a[1, 1]
    g.hi[0], g.hi[1], g.hi[2], g.hi[3] = b[0, 0], b[0, 1], b[1, 0], b[1, 1]
    g.rect, g.px, g.py = rect, px, py
    # rint(d / L) = 0 for |d| < 0.49 L: d - L * rint(d / L) = d exactly, so the division
    # is skipped for the pairs that do not cross the box (the result is the same)
    g.inside[0] = 0.49 * g.h[0]
    g.inside[1] = 0.49 * g.h[3]
    return g


cdef inline double _rint(double x) noexcept nogil:
    """rint(x) (round half to even) without the libm call: adding and subtracting 1.5 2^52
    rounds to an integer in the default rounding mode, exactly for |x| < 2^51 (the
    build has no -ffast-math, so the compiler keeps both additions)."""
    if fabs(x) < 2251799813685248.0:
        return (x + 6755399441055744.0) - 6755399441055744.0
    return rint(x)


cdef inline void _mi(const Geom* g, double* dx, double* dy) noexcept nogil:
    """Minimum image of (dx, dy) in place (``deformation._min_image``)."""
    cdef double f0, f1
    if g.rect:
        if g.px and not fabs(dx[0]) < g.inside[0]:
            dx[0] = dx[0] - g.h[0] * _rint(dx[0] / g.h[0])
        if g.py and not fabs(dy[0]) < g.inside[1]:
            dy[0] = dy[0] - g.h[3] * _rint(dy[0] / g.h[3])
        return
    f0 = dx[0] * g.hi[0] + dy[0] * g.hi[1]          # f = d @ H^-1.T
    f1 = dx[0] * g.hi[2] + dy[0] * g.hi[3]
    if g.px:
        f0 = f0 - _rint(f0)
    if g.py:
        f1 = f1 - _rint(f1)
    dx[0] = f0 * g.h[0] + f1 * g.h[1]               # d = f @ H.T
    dy[0] = f0 * g.h[2] + f1 * g.h[3]


def separations(const double[:, ::1] pos, const long long[::1] i, const long long[::1] j,
                H, Hinv, bint rect, bint px, bint py):
    """Minimum-image r_j - r_i (M, 2) of the pairs (i, j)."""
    cdef Geom g = _geom(H, Hinv, rect, px, py)
    cdef Py_ssize_t k, m = i.shape[0]
    out = np.empty((m, 2))
    cdef double[:, ::1] o = out
    cdef double dx, dy
    with nogil:
        for k in range(m):
            dx = pos[j[k], 0] - pos[i[k], 0]
            dy = pos[j[k], 1] - pos[i[k], 1]
            _mi(&g, &dx, &dy)
            o[k, 0] = dx
            o[k, 1] = dy
    return out


def neighbours(const double[:, ::1] pos, const long long[::1] i, const long long[::1] j,
               H, Hinv, bint rect, bint px, bint py, double rcut):
    """The candidate pairs (i, j) closer than ``rcut`` (minimum image) and their
    separations r_j - r_i: (i (K,), j (K,), d (K, 2)), in the order of the candidates."""
    cdef Geom g = _geom(H, Hinv, rect, px, py)
    cdef Py_ssize_t k, n = 0, m = i.shape[0]
    ii = np.empty(m, dtype=np.int64)
    jj = np.empty(m, dtype=np.int64)
    out = np.empty((m, 2))
    cdef long long[::1] iv = ii
    cdef long long[::1] jv = jj
    cdef double[:, ::1] o = out
    cdef double dx, dy, r2 = rcut * rcut
    with nogil:
        for k in range(m):
            dx = pos[j[k], 0] - pos[i[k], 0]
            dy = pos[j[k], 1] - pos[i[k], 1]
            _mi(&g, &dx, &dy)
            if dx * dx + dy * dy < r2:
                iv[n] = i[k]
                jv[n] = j[k]
                o[n, 0] = dx
                o[n, 1] = dy
                n += 1
    return ii[:n].copy(), jj[:n].copy(), out[:n].copy()


def max_move2(const double[:, ::1] pos, const double[:, ::1] ref, H, Hinv, bint rect,
              bint px, bint py):
    """Largest squared minimum-image displacement |r - r_ref|^2 over the discs."""
    cdef Geom g = _geom(H, Hinv, rect, px, py)
    cdef Py_ssize_t k, m = pos.shape[0]
    cdef double dx, dy, s, best = 0.0
    with nogil:
        for k in range(m):
            dx = pos[k, 0] - ref[k, 0]
            dy = pos[k, 1] - ref[k, 1]
            _mi(&g, &dx, &dy)
            s = dx * dx + dy * dy
            if s > best or s != s:          # NaN propagates, as numpy's max
                best = s
    return best


cdef void _sums(Py_ssize_t n, Py_ssize_t m, const long long* i, const long long* j,
                const double* d0, const double* d1, bint normalize, double* a, double* b,
                long long* ci, long long* cj, double* J, double* ri, double* rj,
                double* D) noexcept nogil:
    """The Falk-Langer sums, fits and residuals of ``d2min_from`` on raw buffers (a, b,
    ci, cj, ri, rj zeroed by the caller; a, b (n, 7), J (n, 4), d0, d1 (m, 2) row-major)."""
    cdef Py_ssize_t k, p
    cdef double x0, x1, y0, y1, w, X00, X01, X10, X11, yxx, yxy, yyy, det, ia, ib, ic
    cdef double rx, ry
    cdef double* q
    cdef long long nb
    cdef double nan = NAN
    for k in range(m):
        x0 = d0[2 * k]
        x1 = d0[2 * k + 1]
        y0 = d1[2 * k]
        y1 = d1[2 * k + 1]
        p = i[k]
        q = a + 7 * p
        q[0] += y0 * x0
        q[1] += y0 * x1
        q[2] += y1 * x0
        q[3] += y1 * x1
        q[4] += x0 * x0
        q[5] += x0 * x1
        q[6] += x1 * x1
        ci[p] += 1
        p = j[k]
        q = b + 7 * p
        q[0] += y0 * x0
        q[1] += y0 * x1
        q[2] += y1 * x0
        q[3] += y1 * x1
        q[4] += x0 * x0
        q[5] += x0 * x1
        q[6] += x1 * x1
        cj[p] += 1
    for p in range(n):
        X00 = a[7 * p] + b[7 * p]
        X01 = a[7 * p + 1] + b[7 * p + 1]
        X10 = a[7 * p + 2] + b[7 * p + 2]
        X11 = a[7 * p + 3] + b[7 * p + 3]
        yxx = a[7 * p + 4] + b[7 * p + 4]
        yxy = a[7 * p + 5] + b[7 * p + 5]
        yyy = a[7 * p + 6] + b[7 * p + 6]
        det = yxx * yyy - yxy * yxy
        ia = yyy / det                          # Y^-1 = [[ia, ib], [ib, ic]]
        ib = -yxy / det
        ic = yxx / det
        J[4 * p] = X00 * ia + X01 * ib
        J[4 * p + 1] = X00 * ib + X01 * ic
        J[4 * p + 2] = X10 * ia + X11 * ib
        J[4 * p + 3] = X10 * ib + X11 * ic
    for k in range(m):                  # residual d1 - J_p d0 (same sign for i and j)
        x0 = d0[2 * k]
        x1 = d0[2 * k + 1]
        y0 = d1[2 * k]
        y1 = d1[2 * k + 1]
        p = i[k]
        rx = y0 - J[4 * p] * x0 - J[4 * p + 1] * x1
        ry = y1 - J[4 * p + 2] * x0 - J[4 * p + 3] * x1
        ri[p] += rx * rx + ry * ry
        p = j[k]
        rx = y0 - J[4 * p] * x0 - J[4 * p + 1] * x1
        ry = y1 - J[4 * p + 2] * x0 - J[4 * p + 3] * x1
        rj[p] += rx * rx + ry * ry
    for p in range(n):
        nb = ci[p] + cj[p]
        yxx = a[7 * p + 4] + b[7 * p + 4]
        yxy = a[7 * p + 5] + b[7 * p + 5]
        yyy = a[7 * p + 6] + b[7 * p + 6]
        det = yxx * yyy - yxy * yxy
        w = yxx + yyy
        if nb >= 2 and det > 1e-12 * (w * w):
            D[p] = ri[p] + rj[p]
            if normalize:
                D[p] = D[p] / <double> nb
        else:
            D[p] = nan
            J[4 * p] = nan
            J[4 * p + 1] = nan
            J[4 * p + 2] = nan
            J[4 * p + 3] = nan


cdef object _run_sums(Py_ssize_t n, const long long[::1] i, const long long[::1] j,
                      const double[:, ::1] d0, const double[:, ::1] d1, bint normalize):
    """(D (n,), J (n, 4)) of the pairs; scratch sums in one zeroed block."""
    cdef Py_ssize_t m = i.shape[0]
    scratch = np.zeros(18 * n)                  # a, b (7 n each), ri, rj; ci, cj below
    counts = np.zeros(2 * n, dtype=np.int64)
    Jm = np.empty((n, 4))
    D = np.empty(n)
    cdef double[::1] s = scratch
    cdef long long[::1] c = counts
    cdef double[:, ::1] Jv = Jm
    cdef double[::1] Dv = D
    if n == 0:
        return D, Jm
    cdef const double* p0 = &d0[0, 0] if m > 0 else NULL
    cdef const double* p1 = &d1[0, 0] if m > 0 else NULL
    cdef const long long* pi = &i[0] if m > 0 else NULL
    cdef const long long* pj = &j[0] if m > 0 else NULL
    with nogil:
        _sums(n, m, pi, pj, p0, p1, normalize, &s[0], &s[7 * n], &c[0], &c[n],
              &Jv[0, 0], &s[14 * n], &s[15 * n], &Dv[0])
    return D, Jm


def d2min_from(Py_ssize_t n, const long long[::1] i, const long long[::1] j,
               const double[:, ::1] d0, const double[:, ::1] d1, bint normalize,
               bint gradient):
    """D2min (N,) and, with ``gradient``, J (N, 2, 2) (else None) of the undirected pairs
    (i, j) with separations d0 -> d1 (``deformation._d2min_from``)."""
    D, Jm = _run_sums(n, i, j, d0, d1, normalize)
    return D, (Jm.reshape(n, 2, 2) if gradient else None)


def series_d2min(Py_ssize_t n, const double[:, ::1] ref, const double[:, ::1] pos,
                 const long long[::1] i, const long long[::1] j, H0, Hinv0, bint rect0,
                 bint px0, bint py0, H1, Hinv1, bint rect1, bint px1, bint py1,
                 double rcut, bint normalize):
    """One pair of frames of ``D2minSeries`` in one call, from the candidate pairs (i, j)
    of the neighbour list valid for the reference frame ``ref`` (cell 0): the reference
    separations and the rcut cut (``neighbours``), the current ones in ``pos`` (cell 1,
    ``separations``), D2min (N,) (``d2min_from``) and its mean over the discs that have
    one (``np.nanmean``; NaN if none).

    The sums over both discs of a pair go into one accumulator per disc (not the order of
    ``np.bincount(i) + np.bincount(j)``): the same D2min to round-off."""
    cdef Geom g0 = _geom(H0, Hinv0, rect0, px0, py0)
    cdef Geom g1 = _geom(H1, Hinv1, rect1, px1, py1)
    cdef Py_ssize_t k, p, q, u, kept = 0, cnt = 0, m = i.shape[0]
    acc = np.zeros((n, 8))            # X00, X01, X10, X11, Yxx, Yxy, Yyy, residual
    nbs = np.zeros(n, dtype=np.int64)
    Jm = np.empty((n, 4))
    D = np.empty(n)
    sep = np.empty((m, 4))            # d0, d1 of the kept pairs
    sel = np.empty(m, dtype=np.int64)
    cdef double[:, ::1] a = acc
    cdef long long[::1] c = nbs
    cdef double[:, ::1] J = Jm
    cdef double[::1] Dv = D
    cdef double[:, ::1] dd = sep
    cdef long long[::1] sv = sel
    cdef double x0, x1, y0, y1, t0, t1, t2, t3, t4, t5, t6, w, det, ia, ib, ic, rx, ry
    cdef double tot = 0.0, r2 = rcut * rcut
    with nogil:
        for k in range(m):
            p = i[k]
            q = j[k]
            x0 = ref[q, 0] - ref[p, 0]
            x1 = ref[q, 1] - ref[p, 1]
            _mi(&g0, &x0, &x1)
            if not x0 * x0 + x1 * x1 < r2:
                continue
            y0 = pos[q, 0] - pos[p, 0]
            y1 = pos[q, 1] - pos[p, 1]
            _mi(&g1, &y0, &y1)
            sv[kept] = k
            dd[kept, 0] = x0
            dd[kept, 1] = x1
            dd[kept, 2] = y0
            dd[kept, 3] = y1
            kept += 1
            t0 = y0 * x0
            t1 = y0 * x1
            t2 = y1 * x0
            t3 = y1 * x1
            t4 = x0 * x0
            t5 = x0 * x1
            t6 = x1 * x1
            a[p, 0] += t0
            a[p, 1] += t1
            a[p, 2] += t2
            a[p, 3] += t3
            a[p, 4] += t4
            a[p, 5] += t5
            a[p, 6] += t6
            a[q, 0] += t0
            a[q, 1] += t1
            a[q, 2] += t2
            a[q, 3] += t3
            a[q, 4] += t4
            a[q, 5] += t5
            a[q, 6] += t6
            c[p] += 1
            c[q] += 1
        for p in range(n):
            det = a[p, 4] * a[p, 6] - a[p, 5] * a[p, 5]
            ia = a[p, 6] / det                      # Y^-1 = [[ia, ib], [ib, ic]]
            ib = -a[p, 5] / det
            ic = a[p, 4] / det
            J[p, 0] = a[p, 0] * ia + a[p, 1] * ib
            J[p, 1] = a[p, 0] * ib + a[p, 1] * ic
            J[p, 2] = a[p, 2] * ia + a[p, 3] * ib
            J[p, 3] = a[p, 2] * ib + a[p, 3] * ic
        for u in range(kept):               # residual d1 - J_p d0 (same sign for i and j)
            k = sv[u]
            x0 = dd[u, 0]
            x1 = dd[u, 1]
            y0 = dd[u, 2]
            y1 = dd[u, 3]
            p = i[k]
            rx = y0 - J[p, 0] * x0 - J[p, 1] * x1
            ry = y1 - J[p, 2] * x0 - J[p, 3] * x1
            a[p, 7] += rx * rx + ry * ry
            p = j[k]
            rx = y0 - J[p, 0] * x0 - J[p, 1] * x1
            ry = y1 - J[p, 2] * x0 - J[p, 3] * x1
            a[p, 7] += rx * rx + ry * ry
        for p in range(n):
            det = a[p, 4] * a[p, 6] - a[p, 5] * a[p, 5]
            w = a[p, 4] + a[p, 6]
            if c[p] >= 2 and det > 1e-12 * (w * w):
                Dv[p] = a[p, 7] / <double> c[p] if normalize else a[p, 7]
                tot += Dv[p]
                cnt += 1
            else:
                Dv[p] = NAN
    return D, (tot / cnt if cnt > 0 else float("nan"))


def cell_pairs(const double[:, ::1] pos, H, Hinv, bint rect, bint px, bint py,
               double reach):
    """Undirected pairs (i, j), i < j, whose minimum-image distance is below ``reach``,
    from a cell list in the fractional coordinates (the candidates of the neighbour list;
    the same set as ``deformation._candidate_pairs``, in another order).

    Cells are at least ``reach`` wide across (the width of the cell along fractional axis
    k is 1 / |row k of H^-1|), so that the minimum image of every pair closer than
    ``reach`` lies in the 3 x 3 cells around a disc; an axis with fewer than 3 cells is
    one cell (all discs along it are tested)."""
    cdef Geom g = _geom(H, Hinv, rect, px, py)
    cdef Py_ssize_t n = pos.shape[0], k, p, q, c, m = 0, cap
    cdef double w[2]
    cdef double lo[2]
    cdef double span[2]
    cdef int nc[2]
    cdef int per[2]
    cdef double f0, f1, dx, dy, r2 = reach * reach
    cdef int a, cx, cy, ox, oy, ex, ey, nox, noy
    per[0], per[1] = px, py
    if rect:
        w[0], w[1] = g.h[0], g.h[3]
    else:
        w[0] = 1.0 / sqrt(g.hi[0] * g.hi[0] + g.hi[1] * g.hi[1])
        w[1] = 1.0 / sqrt(g.hi[2] * g.hi[2] + g.hi[3] * g.hi[3])
    frac = np.empty((n, 2))
    cdef double[:, ::1] fr = frac
    cell_of = np.empty(n, dtype=np.int64)
    cdef long long[::1] co = cell_of
    for a in range(2):
        lo[a], span[a] = 0.0, 1.0
    with nogil:
        for p in range(n):
            if rect:
                f0 = pos[p, 0] / g.h[0]
                f1 = pos[p, 1] / g.h[3]
            else:
                f0 = pos[p, 0] * g.hi[0] + pos[p, 1] * g.hi[1]
                f1 = pos[p, 0] * g.hi[2] + pos[p, 1] * g.hi[3]
            fr[p, 0] = f0
            fr[p, 1] = f1
        for a in range(2):
            if not per[a] and n > 0:            # open axis: the extent of the discs
                lo[a] = fr[0, a]
                f0 = fr[0, a]
                for p in range(n):
                    if fr[p, a] < lo[a]:
                        lo[a] = fr[p, a]
                    if fr[p, a] > f0:
                        f0 = fr[p, a]
                span[a] = f0 - lo[a]
            # cells of width >= reach (a margin against round-off at the boundary)
            f1 = span[a] * w[a] / (reach * (1.0 + 1e-9)) if reach > 0 else 1.0
            nc[a] = <int> floor(f1) if f1 < 1024 else 1024     # wider cells: still exact
            if nc[a] < 1 or (per[a] and nc[a] < 3):
                nc[a] = 1
    cdef Py_ssize_t ncell = nc[0] * nc[1]
    start = np.zeros(ncell + 1, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    cdef long long[::1] st = start
    cdef long long[::1] od = order
    cdef long long* pi = NULL
    cdef long long* pj = NULL
    cdef long long* tmp
    cdef long long[::1] iv
    cdef long long[::1] jv
    cdef int ok = 1
    cap = 16 * n + 16
    pi = <long long*> malloc(cap * sizeof(long long))
    pj = <long long*> malloc(cap * sizeof(long long))
    if pi == NULL or pj == NULL:
        free(pi)
        free(pj)
        raise MemoryError()
    try:
        with nogil:
            for p in range(n):
                for a in range(2):
                    f0 = fr[p, a] - lo[a]
                    if per[a]:
                        f0 = f0 - floor(f0)
                    else:
                        f0 = f0 / span[a] if span[a] > 0 else 0.0
                    c = <Py_ssize_t> (f0 * nc[a])
                    if c >= nc[a]:
                        c = nc[a] - 1
                    if c < 0:
                        c = 0
                    if a == 0:
                        cx = <int> c
                    else:
                        cy = <int> c
                co[p] = cx * nc[1] + cy
                st[co[p] + 1] += 1
            for c in range(ncell):
                st[c + 1] += st[c]
            for p in range(n):                  # counting sort, discs in index order
                od[st[co[p]]] = p
                st[co[p]] += 1
            for c in range(ncell, 0, -1):
                st[c] = st[c - 1]
            st[0] = 0
            nox = 1 if nc[0] >= 3 or not per[0] else 0
            noy = 1 if nc[1] >= 3 or not per[1] else 0
            for p in range(n):
                cx = <int> (co[p] // nc[1])
                cy = <int> (co[p] % nc[1])
                for ox in range(-nox, nox + 1):
                    ex = cx + ox
                    if per[0]:
                        ex = (ex + nc[0]) % nc[0]
                    elif ex < 0 or ex >= nc[0]:
                        continue
                    for oy in range(-noy, noy + 1):
                        ey = cy + oy
                        if per[1]:
                            ey = (ey + nc[1]) % nc[1]
                        elif ey < 0 or ey >= nc[1]:
                            continue
                        c = ex * nc[1] + ey
                        for k in range(st[c], st[c + 1]):
                            q = od[k]
                            if q <= p:
                                continue
                            dx = pos[q, 0] - pos[p, 0]
                            dy = pos[q, 1] - pos[p, 1]
                            _mi(&g, &dx, &dy)
                            if dx * dx + dy * dy < r2:
                                if m == cap:
                                    cap = 2 * cap
                                    tmp = <long long*> realloc(pi, cap * sizeof(long long))
                                    if tmp == NULL:
                                        ok = 0
                                        break
                                    pi = tmp
                                    tmp = <long long*> realloc(pj, cap * sizeof(long long))
                                    if tmp == NULL:
                                        ok = 0
                                        break
                                    pj = tmp
                                pi[m] = p
                                pj[m] = q
                                m += 1
                        if not ok:
                            break
                    if not ok:
                        break
                if not ok:
                    break
        if not ok:
            raise MemoryError()
        ii = np.empty(m, dtype=np.int64)
        jj = np.empty(m, dtype=np.int64)
        iv = ii
        jv = jj
        with nogil:
            for k in range(m):
                iv[k] = pi[k]
                jv[k] = pj[k]
    finally:
        free(pi)
        free(pj)
    return ii, jj
