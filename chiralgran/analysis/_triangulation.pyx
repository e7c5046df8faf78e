# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled loops of the incremental Delaunay triangulation (``order._Triangulation``).

Private.  Every function here is the loop form of a numpy expression of ``order.py``
with the same operations in the same order (no fused multiply-add: the package builds
with ``-ffp-contract=off``), so the two paths give the same triangulations and the same
numbers; ``tests/test_defects.py`` runs both along a trajectory and compares them.
"""
import numpy as np

from libc.math cimport sqrt, rint
from libc.stdint cimport int64_t
from libc.stdlib cimport malloc, realloc, free


# (k + 1) % 3 and (k + 2) % 3 without an integer division
cdef Py_ssize_t _N1[3]
cdef Py_ssize_t _N2[3]
_N1[:] = [1, 2, 0]
_N2[:] = [2, 0, 1]


cdef inline double _incircle_p(const double* P, int64_t a, int64_t b, int64_t c,
                               int64_t d) noexcept nogil:
    cdef double ax = P[2 * a] - P[2 * d], ay = P[2 * a + 1] - P[2 * d + 1]
    cdef double bx = P[2 * b] - P[2 * d], by = P[2 * b + 1] - P[2 * d + 1]
    cdef double cx = P[2 * c] - P[2 * d], cy = P[2 * c + 1] - P[2 * d + 1]
    return ((ax * ax + ay * ay) * (bx * cy - by * cx)
            - (bx * bx + by * by) * (ax * cy - ay * cx)
            + (cx * cx + cy * cy) * (ax * by - ay * bx))


cdef inline double _cross_p(const double* P, int64_t p, int64_t q, int64_t r) noexcept nogil:
    return ((P[2 * q] - P[2 * p]) * (P[2 * r + 1] - P[2 * p + 1])
            - (P[2 * q + 1] - P[2 * p + 1]) * (P[2 * r] - P[2 * p]))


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
                const int64_t[:, ::1] test, const double[::1] safe_test2, double tol,
                double[::1] disp, int64_t[::1] bad):
    """The gated tests of ``_Triangulation.update``; ``test`` is (K, 4) (a, b, c, d).

    Returns (code, n_checked, n_bad): code 0 = every checked triangle is
    counterclockwise (cross product > ``min_cr``), 1 = a disc moved more than
    sqrt(max_moved2) from where it was triangulated, 2 = a triangle folded over, 3 = a
    failing edge is (nearly) co-circular; n_checked = edge tests whose points moved past
    their safe distance; bad[:n_bad] = the tests with an in-circle determinant >= -tol
    (code 0 only).  ``disp`` (>= len(pts)) and ``bad`` (>= K) are work space.
    """
    cdef Py_ssize_t npts = pts.shape[0], n = built.shape[0]
    cdef Py_ssize_t nt = T.shape[0], ne = test.shape[0], k, nbad = 0, nchk = 0
    cdef const double* P = &pts[0, 0]
    cdef double dx, dy, m, det, mv = 0.0
    cdef int code = 0
    cdef int64_t a, b, c, d
    with nogil:
        for k in range(npts):
            dx = P[2 * k] - ref[k, 0]
            dy = P[2 * k + 1] - ref[k, 1]
            disp[k] = dx * dx + dy * dy
        for k in range(n):
            dx = P[2 * k] - built[k, 0]
            dy = P[2 * k + 1] - built[k, 1]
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
                    if _cross_p(P, a, b, c) <= min_cr:
                        code = 2
                        break
        if code == 0:
            for k in range(ne):
                a, b, c, d = test[k, 0], test[k, 1], test[k, 2], test[k, 3]
                if _max4(disp[a], disp[b], disp[c], disp[d]) >= safe_test2[k]:
                    nchk += 1
                    det = _incircle_p(P, a, b, c, d)
                    if det >= -tol:
                        if det <= tol:
                            code = 3
                            break
                        bad[nbad] = k
                        nbad += 1
    return code, nchk, nbad


def points(const double[:, ::1] positions, const double[:, ::1] Hinv,
           const double[:, ::1] H, const double[:, ::1] f_raw, const double[:, ::1] fw,
           const int64_t[::1] idx, bint pbc_x, bint pbc_y):
    """``_Triangulation._points``: the image points (K, 2) of the discs at ``positions``
    (N, 2), each disc's fractional displacement since the triangulation taken to the
    nearest image along the periodic directions."""
    cdef Py_ssize_t n = positions.shape[0], npts = idx.shape[0], k
    cdef double* df = <double*> malloc((2 * n + 1) * sizeof(double))
    cdef double g0, g1, u
    cdef int64_t q
    if df == NULL:
        raise MemoryError()
    out = np.empty((npts, 2))
    cdef double[:, ::1] pts = out
    with nogil:
        for k in range(n):
            u = positions[k, 0] * Hinv[0, 0] + positions[k, 1] * Hinv[0, 1] - f_raw[k, 0]
            if pbc_x:
                u = u - rint(u)
            df[2 * k] = u
            u = positions[k, 0] * Hinv[1, 0] + positions[k, 1] * Hinv[1, 1] - f_raw[k, 1]
            if pbc_y:
                u = u - rint(u)
            df[2 * k + 1] = u
        for k in range(npts):
            q = idx[k]
            g0 = fw[k, 0] + df[2 * q]
            g1 = fw[k, 1] + df[2 * q + 1]
            pts[k, 0] = g0 * H[0, 0] + g1 * H[0, 1]
            pts[k, 1] = g0 * H[1, 0] + g1 * H[1, 1]
    free(df)
    return out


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
           const int64_t[:, ::1] tv, const int64_t[::1] bad, Py_ssize_t nbad, double tol,
           int64_t max_flips):
    """``_Triangulation._lawson`` on the arrays ``simp``, ``nb`` (changed in place),
    starting from the stack of the edges tv[bad[:nbad]] ((triangle, vertex opposite);
    the last entry is popped first).  Returns the number of flips, or -1 if the repair
    fails (a quadrilateral is not convex, or more than ``max_flips`` flips)."""
    cdef Py_ssize_t cap = nbad + 64, top = 0, k
    cdef int64_t* stack = <int64_t*> malloc(2 * cap * sizeof(int64_t))
    cdef int64_t* grown
    cdef const double* P = &pts[0, 0]
    cdef int64_t t, v, t2, p, q, r, w, d, A, B, C, D, flips = 0, nw
    cdef int failed = 0
    if stack == NULL:
        raise MemoryError()
    with nogil:
        for k in range(nbad):
            stack[2 * k] = tv[bad[k], 0]
            stack[2 * k + 1] = tv[bad[k], 1]
        top = nbad
        while top > 0:
            top -= 1
            t = stack[2 * top]
            v = stack[2 * top + 1]
            t2 = nb[t, v]
            if t2 < 0:
                continue
            p = simp[t, v]
            q = simp[t, _N1[v]]
            r = simp[t, _N2[v]]
            nw = 0
            w = -1
            for k in range(3):
                if simp[t2, k] != q and simp[t2, k] != r:
                    nw += 1
                    w = k
            if nw != 1:
                continue
            d = simp[t2, w]
            if _incircle_p(P, p, q, r, d) <= tol:
                continue
            if _cross_p(P, p, q, d) <= 0 or _cross_p(P, p, d, r) <= 0:
                failed = 1
                break
            flips += 1
            if flips > max_flips:
                failed = 1
                break
            A = nb[t, _N1[v]]
            B = nb[t, _N2[v]]
            C = nb[t2, _N1[w]]
            D = nb[t2, _N2[w]]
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
    if failed == 2:
        raise MemoryError()
    return -1 if failed else flips


def derive(const int64_t[:, ::1] simp, const int64_t[:, ::1] nb, int64_t n,
           const int64_t[::1] idx, const unsigned char[::1] inner, int64_t[:, ::1] T,
           int64_t[:, ::1] test, int64_t[:, ::1] tv, int64_t[:, ::1] work):
    """``_Triangulation._derive``: the bonds (i, jj, j) of the discs from the directed
    edges of the triangles (sorted by i, then j, stably; new arrays), the triangles with
    a vertex in the inner layer (written to T[:n_T]), and one in-circle test per
    interior edge (test[:n_test] = (a, b, c, d), tv[:n_test] = the triangle and the
    vertex opposite the edge).  T (>= len(simp), 3), test (>= 3 len(simp), 4), tv and
    work (>= 3 len(simp), 2; scratch) are work space.  Returns (i, jj, j, n_T, n_test)."""
    cdef Py_ssize_t nt = simp.shape[0], k, e, s, u, nbond = 0, nin = 0, ntest = 0
    cdef int64_t p, t, t2, e1, e2, dd
    cnt = np.zeros(n + 1, np.int64)
    cntj = np.zeros(n + 1, np.int64)
    cdef int64_t[::1] vc = cnt, vcj = cntj
    with nogil:
        for k in range(nt):
            for e in range(3):
                p = simp[k, e]
                if p < n:
                    work[nbond, 0] = p
                    work[nbond, 1] = simp[k, _N1[e]]
                    vc[p + 1] += 1
                    vcj[idx[simp[k, _N1[e]]] + 1] += 1
                    nbond += 1
        for k in range(n):
            vc[k + 1] += vc[k]
            vcj[k + 1] += vcj[k]
    si = np.empty(nbond, np.int64)
    sq = np.empty(nbond, np.int64)
    sj = np.empty(nbond, np.int64)
    cdef int64_t[::1] vsi = si, vsq = sq, vsj = sj
    with nogil:
        # a stable sort by (i, j), as np.argsort(i * (n + 1) + j, kind="stable"): a
        # least-significant-first radix sort, a stable counting sort by j (the order of
        # the bonds, in sj for now), then one by i
        for k in range(nbond):
            u = vcj[idx[work[k, 1]]]
            vcj[idx[work[k, 1]]] += 1
            vsj[u] = k
        for e in range(nbond):
            k = vsj[e]
            p = work[k, 0]
            s = vc[p]
            vc[p] += 1
            vsi[s] = p
            vsq[s] = work[k, 1]
        for k in range(nbond):
            vsj[k] = idx[vsq[k]]
        # work[:, 0] = 1 for the triangles with a vertex in the inner layer
        for k in range(nt):
            work[k, 0] = inner[simp[k, 0]] or inner[simp[k, 1]] or inner[simp[k, 2]]
        for t in range(nt):
            if not work[t, 0]:
                continue
            T[nin, 0] = simp[t, 0]
            T[nin, 1] = simp[t, 1]
            T[nin, 2] = simp[t, 2]
            nin += 1
            for e in range(3):
                t2 = nb[t, e]
                if t2 < 0:
                    continue
                if work[t2, 0] and not (t < t2):
                    continue
                e1 = simp[t, _N1[e]]
                e2 = simp[t, _N2[e]]
                dd = simp[t2, 0]                  # np.argmax of an all-False row: 0
                for u in range(3):
                    if simp[t2, u] != e1 and simp[t2, u] != e2:
                        dd = simp[t2, u]
                        break
                test[ntest, 0] = simp[t, 0]
                test[ntest, 1] = simp[t, 1]
                test[ntest, 2] = simp[t, 2]
                test[ntest, 3] = dd
                tv[ntest, 0] = t
                tv[ntest, 1] = e
                ntest += 1
    return si, sq, sj, nin, ntest


def reference(const double[:, ::1] pts, const int64_t[:, ::1] T,
              const int64_t[:, ::1] test, double margin_cr, double[::1] vsT,
              double[::1] vsE):
    """``_Triangulation._reference``: the squared safe distances of the triangles T
    (written to vsT[:len(T)]) and of the tests (K, 4) (to vsE[:K]) at ``pts``; returns
    (max in-circle determinant, min cross product)."""
    cdef Py_ssize_t nt = T.shape[0], ne = test.shape[0], k, u
    cdef const double* P = &pts[0, 0]
    cdef int64_t a, b, c, d
    cdef double ab, ac, cr, L, s, det, dx, dy, l2, m
    cdef double crmin = np.inf, detmax = -np.inf
    cdef int nan_cr = 0, nan_det = 0
    with nogil:
        for k in range(nt):
            a, b, c = T[k, 0], T[k, 1], T[k, 2]
            dx = P[2 * b] - P[2 * a]
            dy = P[2 * b + 1] - P[2 * a + 1]
            ab = sqrt(dx * dx + dy * dy)
            dx = P[2 * c] - P[2 * a]
            dy = P[2 * c + 1] - P[2 * a + 1]
            ac = sqrt(dx * dx + dy * dy)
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
            a, b, c, d = test[k, 0], test[k, 1], test[k, 2], test[k, 3]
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
    return detmax, crmin

