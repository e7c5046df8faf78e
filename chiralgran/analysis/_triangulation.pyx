# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled loops of the incremental Delaunay triangulation (``order._Triangulation``).

Private.  Every function here is the loop form of a numpy expression of ``order.py``
with the same operations in the same order (no fused multiply-add: the package builds
with ``-ffp-contract=off``), so the two paths give the same triangulations and the same
numbers; ``tests/test_defects.py`` runs both along a trajectory and compares them.
"""
import numpy as np

from libc.math cimport sqrt, hypot
from libc.stdint cimport int64_t
from libc.stdlib cimport malloc, realloc, free


cdef inline double _incircle(const double* x, const double* y, int64_t a, int64_t b,
                             int64_t c, int64_t d) noexcept nogil:
    cdef double ax = x[a] - x[d], ay = y[a] - y[d]
    cdef double bx = x[b] - x[d], by = y[b] - y[d]
    cdef double cx = x[c] - x[d], cy = y[c] - y[d]
    return ((ax * ax + ay * ay) * (bx * cy - by * cx)
            - (bx * bx + by * by) * (ax * cy - ay * cx)
            + (cx * cx + cy * cy) * (ax * by - ay * bx))


cdef inline double _incircle_p(const double* P, int64_t a, int64_t b, int64_t c,
                               int64_t d) noexcept nogil:
    cdef double ax = P[2 * a] - P[2 * d], ay = P[2 * a + 1] - P[2 * d + 1]
    cdef double bx = P[2 * b] - P[2 * d], by = P[2 * b + 1] - P[2 * d + 1]
    cdef double cx = P[2 * c] - P[2 * d], cy = P[2 * c + 1] - P[2 * d + 1]
    return ((ax * ax + ay * ay) * (bx * cy - by * cx)
            - (bx * bx + by * by) * (ax * cy - ay * cx)
            + (cx * cx + cy * cy) * (ax * by - ay * bx))


cdef inline double _cross(const double* x, const double* y, int64_t p, int64_t q,
                          int64_t r) noexcept nogil:
    """(q - p) x (r - p), as ``cr`` of order.py."""
    return (x[q] - x[p]) * (y[r] - y[p]) - (y[q] - y[p]) * (x[r] - x[p])


cdef inline double _safe_radius(double margin, double c1, double c2) noexcept nogil:
    """order._safe_radius for one value (np.maximum keeps a NaN margin)."""
    cdef double m = margin
    if m < 0.0:
        m = 0.0
    return 0.5 * m / (0.5 * c1 + sqrt(0.25 * c1 * c1 + c2 * m))


cdef inline double _max4(double a, double b, double c, double d) noexcept nogil:
    # np.maximum(np.maximum(a, b), np.maximum(c, d)) for values that are not NaN
    if b > a:
        a = b
    if d > c:
        c = d
    return c if c > a else a


def gated_check(const double[:, ::1] pts, const double[:, ::1] ref,
                const double[:, ::1] built, double max_moved2,
                const int64_t[:, ::1] T, const double[::1] safe_T2, double min_cr,
                const int64_t[:, ::1] test, const double[::1] safe_test2, double tol):
    """The gated tests of ``_Triangulation.update``.

    Returns (code, n_checked, bad): code 0 = every checked triangle is counterclockwise
    (cross product > ``min_cr``), 1 = a disc moved more than sqrt(max_moved2) from where
    it was triangulated, 2 = a triangle folded over, 3 = a failing edge is (nearly)
    co-circular; n_checked = edge tests whose points moved past their safe distance;
    bad = indices of the tests with an in-circle determinant >= -tol (code 0 only).
    """
    cdef Py_ssize_t npts = pts.shape[0], n = built.shape[0]
    cdef Py_ssize_t nt = T.shape[0], ne = test.shape[1], k, nbad = 0, nchk = 0
    cdef double* x = <double*> malloc((3 * npts + 1) * sizeof(double))
    cdef double* y = x + npts
    cdef double* disp = y + npts
    cdef double dx, dy, m, det, mv = 0.0
    cdef int code = 0
    cdef int64_t a, b, c, d
    out = np.empty(ne, np.int64)
    cdef int64_t[::1] bad = out
    if x == NULL:
        raise MemoryError()
    with nogil:
        for k in range(npts):
            x[k] = pts[k, 0]
            y[k] = pts[k, 1]
            dx = x[k] - ref[k, 0]
            dy = y[k] - ref[k, 1]
            disp[k] = dx * dx + dy * dy
        for k in range(n):
            dx = x[k] - built[k, 0]
            dy = y[k] - built[k, 1]
            m = dx * dx + dy * dy
            if m > mv:
                mv = m
        if mv > max_moved2:
            code = 1
        if code == 0:
            for k in range(nt):
                a, b, c = T[k, 0], T[k, 1], T[k, 2]
                m = disp[a]
                if disp[b] > m:
                    m = disp[b]
                if disp[c] > m:
                    m = disp[c]
                if m >= safe_T2[k]:
                    if _cross(x, y, a, b, c) <= min_cr:
                        code = 2
                        break
        if code == 0:
            for k in range(ne):
                a, b, c, d = test[0, k], test[1, k], test[2, k], test[3, k]
                if _max4(disp[a], disp[b], disp[c], disp[d]) >= safe_test2[k]:
                    nchk += 1
                    det = _incircle(x, y, a, b, c, d)
                    if det >= -tol:
                        if det <= tol:
                            code = 3
                            break
                        bad[nbad] = k
                        nbad += 1
    free(x)
    return code, nchk, out[:nbad]


def bond_vectors(const double[:, ::1] pts, const int64_t[::1] i, const int64_t[::1] jj):
    """pts[jj] - pts[i], shape (M, 2)."""
    cdef Py_ssize_t m = i.shape[0], k
    out = np.empty((m, 2))
    cdef double[:, ::1] r = out
    with nogil:
        for k in range(m):
            r[k, 0] = pts[jj[k], 0] - pts[i[k], 0]
            r[k, 1] = pts[jj[k], 1] - pts[i[k], 1]
    return out


def psi6_sorted(const double[:, ::1] rij, const int64_t[::1] start):
    """psi6 of every disc from its bonds rij (sorted by disc; disc p owns the bonds
    start[p]:start[p + 1]): the mean of ((x + i y) / r)^6, as ``bond_psi6`` does it;
    NaN for a disc without bonds."""
    cdef Py_ssize_t n = start.shape[0] - 1, p, k
    cdef double zx, zy, ux, uy, vx, vy, r2, scl, sx, sy
    out = np.empty(n, np.complex128)
    cdef double[:, ::1] o = out.view(np.float64).reshape(n, 2)
    with nogil:
        for p in range(n):
            sx = 0.0
            sy = 0.0
            for k in range(start[p], start[p + 1]):
                zx = rij[k, 0]
                zy = rij[k, 1]
                # z2 = z z, then z2 z2, then (z2 z2) z2 (complex products as numpy's)
                ux = zx * zx - zy * zy
                uy = zx * zy + zy * zx
                vx = ux * ux - uy * uy
                vy = ux * uy + uy * ux
                zx = vx * ux - vy * uy
                zy = vx * uy + vy * ux
                r2 = rij[k, 0] * rij[k, 0] + rij[k, 1] * rij[k, 1]
                # numpy divides a complex by a real as z * (1 / r): Smith's algorithm
                scl = 1.0 / (r2 * r2 * r2)
                sx = sx + zx * scl
                sy = sy + zy * scl
            scl = 1.0 / <double> (start[p + 1] - start[p])
            o[p, 0] = sx * scl
            o[p, 1] = sy * scl
    return out


def lawson(int64_t[:, ::1] simp, int64_t[:, ::1] nb, const double[:, ::1] pts,
           const int64_t[::1] st, const int64_t[::1] sv, double tol, int64_t max_flips):
    """``_Triangulation._lawson`` on the arrays ``simp``, ``nb`` (changed in place),
    starting from the stack of edges (st, sv) (the last entry is popped first).
    Returns the number of flips, or -1 if the repair fails (a quadrilateral is not
    convex, or more than ``max_flips`` flips)."""
    cdef Py_ssize_t npts = pts.shape[0], cap = st.shape[0] + 64, top = 0, k
    cdef int64_t* stack = <int64_t*> malloc(2 * cap * sizeof(int64_t))
    cdef int64_t* grown
    cdef double* x = <double*> malloc((2 * npts + 1) * sizeof(double))
    cdef double* y = x + npts
    cdef int64_t t, v, t2, p, q, r, w, d, A, B, C, D, flips = 0, nw
    cdef int failed = 0
    if stack == NULL or x == NULL:
        free(stack)
        free(x)
        raise MemoryError()
    with nogil:
        for k in range(npts):
            x[k] = pts[k, 0]
            y[k] = pts[k, 1]
        for k in range(st.shape[0]):
            stack[2 * k] = st[k]
            stack[2 * k + 1] = sv[k]
        top = st.shape[0]
        while top > 0:
            top -= 1
            t = stack[2 * top]
            v = stack[2 * top + 1]
            t2 = nb[t, v]
            if t2 < 0:
                continue
            p = simp[t, v]
            q = simp[t, (v + 1) % 3]
            r = simp[t, (v + 2) % 3]
            nw = 0
            w = -1
            for k in range(3):
                if simp[t2, k] != q and simp[t2, k] != r:
                    nw += 1
                    w = k
            if nw != 1:
                continue
            d = simp[t2, w]
            if _incircle(x, y, p, q, r, d) <= tol:
                continue
            if _cross(x, y, p, q, d) <= 0 or _cross(x, y, p, d, r) <= 0:
                failed = 1
                break
            flips += 1
            if flips > max_flips:
                failed = 1
                break
            A = nb[t, (v + 1) % 3]
            B = nb[t, (v + 2) % 3]
            C = nb[t2, (w + 1) % 3]
            D = nb[t2, (w + 2) % 3]
            simp[t, 0] = p
            simp[t, 1] = q
            simp[t, 2] = d
            nb[t, 0] = C
            nb[t, 1] = t2
            nb[t, 2] = B
            simp[t2, 0] = p
            simp[t2, 1] = d
            simp[t2, 2] = r
            nb[t2, 0] = D
            nb[t2, 1] = A
            nb[t2, 2] = t
            if A >= 0:
                for k in range(3):
                    if nb[A, k] == t:
                        nb[A, k] = t2
            if C >= 0:
                for k in range(3):
                    if nb[C, k] == t2:
                        nb[C, k] = t
            if top + 4 > cap:
                cap = 2 * cap
                grown = <int64_t*> realloc(stack, 2 * cap * sizeof(int64_t))
                if grown == NULL:
                    failed = 2
                    break
                stack = grown
            stack[2 * top] = t
            stack[2 * top + 1] = 0
            stack[2 * top + 2] = t
            stack[2 * top + 3] = 2
            stack[2 * top + 4] = t2
            stack[2 * top + 5] = 0
            stack[2 * top + 6] = t2
            stack[2 * top + 7] = 1
            top += 4
    free(stack)
    free(x)
    if failed == 2:
        raise MemoryError()
    return -1 if failed else flips


def derive(const int64_t[:, ::1] simp, const int64_t[:, ::1] nb, int64_t n,
           const int64_t[::1] idx, const unsigned char[::1] inner):
    """``_Triangulation._derive``: the bonds (i, jj, j) of the discs from the directed
    edges of the triangles (sorted by i, then j, stably), the triangles with a vertex in
    the inner layer (T), and one in-circle test per interior edge (test (4, K); the
    triangle and edge (t, v) it belongs to)."""
    cdef Py_ssize_t nt = simp.shape[0], k, e, s, u, nbond = 0, nin = 0, ntest = 0
    cdef int64_t p, q, t2, e1, e2, dd, key_p, key_j, key_q
    cdef int64_t ub = 3 * nt
    bi = np.empty(ub, np.int64)
    bq = np.empty(ub, np.int64)
    si = np.empty(ub, np.int64)
    sq = np.empty(ub, np.int64)
    sj = np.empty(ub, np.int64)
    cnt = np.zeros(n + 1, np.int64)
    isin_a = np.zeros(nt, np.uint8)
    inner_t = np.empty(nt, np.int64)
    cdef int64_t[::1] vbi = bi, vbq = bq, vsi = si, vsq = sq, vsj = sj, vc = cnt
    cdef int64_t[::1] vin = inner_t
    cdef unsigned char[::1] isin = isin_a
    with nogil:
        for k in range(nt):
            for e in range(3):
                p = simp[k, e]
                if p < n:
                    vbi[nbond] = p
                    vbq[nbond] = simp[k, (e + 1) % 3]
                    vc[p + 1] += 1
                    nbond += 1
        for k in range(n):
            vc[k + 1] += vc[k]
        # stable counting sort by i, then a stable insertion sort by j within each disc
        for k in range(nbond):
            p = vbi[k]
            s = vc[p]
            vc[p] += 1
            vsi[s] = p
            vsq[s] = vbq[k]
            vsj[s] = idx[vbq[k]]
        s = 0
        for k in range(nbond):
            if k + 1 == nbond or vsi[k + 1] != vsi[k]:
                # segment s..k of one disc
                for e in range(s + 1, k + 1):
                    key_j = vsj[e]
                    key_q = vsq[e]
                    u = e
                    while u > s and vsj[u - 1] > key_j:
                        vsj[u] = vsj[u - 1]
                        vsq[u] = vsq[u - 1]
                        u -= 1
                    vsj[u] = key_j
                    vsq[u] = key_q
                s = k + 1
        for k in range(nt):
            if inner[simp[k, 0]] or inner[simp[k, 1]] or inner[simp[k, 2]]:
                isin[k] = 1
                vin[nin] = k
                nin += 1
    Ta = np.empty((nin, 3), np.int64)
    test_a = np.empty((4, 3 * nin), np.int64)
    tt_a = np.empty(3 * nin, np.int64)
    tv_a = np.empty(3 * nin, np.int64)
    cdef int64_t[:, ::1] vT = Ta, vtest = test_a
    cdef int64_t[::1] vtt = tt_a, vtv = tv_a
    cdef int64_t t
    with nogil:
        for s in range(nin):
            t = vin[s]
            vT[s, 0] = simp[t, 0]
            vT[s, 1] = simp[t, 1]
            vT[s, 2] = simp[t, 2]
            for e in range(3):
                t2 = nb[t, e]
                if t2 < 0:
                    continue
                if isin[t2] and not (t < t2):
                    continue
                e1 = simp[t, (e + 1) % 3]
                e2 = simp[t, (e + 2) % 3]
                dd = simp[t2, 0]                  # np.argmax of an all-False row: 0
                for u in range(3):
                    if simp[t2, u] != e1 and simp[t2, u] != e2:
                        dd = simp[t2, u]
                        break
                vtest[0, ntest] = simp[t, 0]
                vtest[1, ntest] = simp[t, 1]
                vtest[2, ntest] = simp[t, 2]
                vtest[3, ntest] = dd
                vtt[ntest] = t
                vtv[ntest] = e
                ntest += 1
    return (si[:nbond], sq[:nbond], sj[:nbond], Ta,
            np.ascontiguousarray(test_a[:, :ntest]), tt_a[:ntest], tv_a[:ntest])


def reference(const double[:, ::1] pts, const int64_t[:, ::1] T,
              const int64_t[:, ::1] test, double margin_cr):
    """``_Triangulation._reference``: (safe_T2, safe_test2, max in-circle determinant,
    min cross product) at ``pts``."""
    cdef Py_ssize_t nt = T.shape[0], ne = test.shape[1], k, u
    cdef const double* P = &pts[0, 0]
    cdef int64_t a, b, c, d
    cdef double ab, ac, cr, L, s, det, dx, dy, l2, m
    cdef double crmin = np.inf, detmax = -np.inf
    cdef int nan_cr = 0, nan_det = 0
    sT = np.empty(nt)
    sE = np.empty(ne)
    cdef double[::1] vsT = sT, vsE = sE
    with nogil:
        for k in range(nt):
            a, b, c = T[k, 0], T[k, 1], T[k, 2]
            ab = hypot(P[2 * b] - P[2 * a], P[2 * b + 1] - P[2 * a + 1])
            ac = hypot(P[2 * c] - P[2 * a], P[2 * c + 1] - P[2 * a + 1])
            cr = ((P[2 * b] - P[2 * a]) * (P[2 * c + 1] - P[2 * a + 1])
                  - (P[2 * b + 1] - P[2 * a + 1]) * (P[2 * c] - P[2 * a]))
            L = ac if ac > ab else ab
            s = _safe_radius(cr - margin_cr, 4.0 * L, 4.0)
            vsT[k] = s * s
            if cr != cr:
                nan_cr = 1
            elif cr < crmin:
                crmin = cr
        for k in range(ne):
            a, b, c, d = test[0, k], test[1, k], test[2, k], test[3, k]
            det = _incircle_p(P, a, b, c, d)
            l2 = -1.0
            for u in range(3):
                if u == 0:
                    dx = P[2 * a] - P[2 * d]
                    dy = P[2 * a + 1] - P[2 * d + 1]
                elif u == 1:
                    dx = P[2 * b] - P[2 * d]
                    dy = P[2 * b + 1] - P[2 * d + 1]
                else:
                    dx = P[2 * c] - P[2 * d]
                    dy = P[2 * c + 1] - P[2 * d + 1]
                m = dx * dx + dy * dy
                if m > l2:
                    l2 = m
            L = sqrt(l2)
            # _safe_incircle(-det, L)
            s = _safe_radius(0.5 * (-det), 24.0 * (L * L * L), 216.0 * (L * L))
            if s > L:
                s = L
            vsE[k] = s * s
            if det != det:
                nan_det = 1
            elif det > detmax:
                detmax = det
    if nan_cr:
        crmin = np.nan
    if nan_det:
        detmax = np.nan
    return sT, sE, detmax, crmin

