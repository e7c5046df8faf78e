# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled kernels of :mod:`chiralgran.analysis.deformation` (D2min).

The same arithmetic, operation for operation, as the numpy reference functions of that
module (``_min_image``, ``_neighbours``, ``_d2min_from``): minimum-image separations of a
pair list, the cut on the neighbour distance, the largest displacement since a list
build, and the Falk-Langer sums, local fits and residuals.  The sums are accumulated in
the order of ``np.bincount`` (over i, then over j, added), so the results agree with the
numpy path to round-off (bit for bit in a rectangular cell; tests/test_amorphous.py).

Cells are passed as (H, H^-1) row-major with the cell vectors as columns, ``rect`` (H
diagonal: per-axis minimum image, as the reference) and the periodicity of each axis.
"""
import numpy as np
cimport numpy as cnp
from libc.math cimport fabs, rint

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


def d2min_from(Py_ssize_t n, const long long[::1] i, const long long[::1] j,
               const double[:, ::1] d0, const double[:, ::1] d1, bint normalize,
               bint gradient):
    """D2min (N,) and, with ``gradient``, J (N, 2, 2) (else None) of the undirected pairs
    (i, j) with separations d0 -> d1 (``deformation._d2min_from``)."""
    cdef Py_ssize_t k, p, m = i.shape[0]
    # sums over i and over j kept apart (np.bincount(i) + np.bincount(j)), 7 per disc:
    # X00, X01, X10, X11, Yxx, Yxy, Yyy
    si = np.zeros((n, 7))
    sj = np.zeros((n, 7))
    nbi = np.zeros(n, dtype=np.int64)
    nbj = np.zeros(n, dtype=np.int64)
    Jm = np.empty((n, 4))
    Di = np.zeros(n)
    Dj = np.zeros(n)
    D = np.empty(n)
    cdef double[:, ::1] a = si
    cdef double[:, ::1] b = sj
    cdef long long[::1] ci = nbi
    cdef long long[::1] cj = nbj
    cdef double[:, ::1] J = Jm
    cdef double[::1] ri = Di
    cdef double[::1] rj = Dj
    cdef double[::1] Dv = D
    cdef double x0, x1, y0, y1, w, X00, X01, X10, X11, yxx, yxy, yyy, det, ia, ib, ic
    cdef double rx, ry
    cdef long long nb
    cdef double nan = float("nan")
    with nogil:
        for k in range(m):
            x0 = d0[k, 0]
            x1 = d0[k, 1]
            y0 = d1[k, 0]
            y1 = d1[k, 1]
            p = i[k]
            a[p, 0] += y0 * x0
            a[p, 1] += y0 * x1
            a[p, 2] += y1 * x0
            a[p, 3] += y1 * x1
            a[p, 4] += x0 * x0
            a[p, 5] += x0 * x1
            a[p, 6] += x1 * x1
            ci[p] += 1
            p = j[k]
            b[p, 0] += y0 * x0
            b[p, 1] += y0 * x1
            b[p, 2] += y1 * x0
            b[p, 3] += y1 * x1
            b[p, 4] += x0 * x0
            b[p, 5] += x0 * x1
            b[p, 6] += x1 * x1
            cj[p] += 1
        for p in range(n):
            X00 = a[p, 0] + b[p, 0]
            X01 = a[p, 1] + b[p, 1]
            X10 = a[p, 2] + b[p, 2]
            X11 = a[p, 3] + b[p, 3]
            yxx = a[p, 4] + b[p, 4]
            yxy = a[p, 5] + b[p, 5]
            yyy = a[p, 6] + b[p, 6]
            det = yxx * yyy - yxy * yxy
            ia = yyy / det                          # Y^-1 = [[ia, ib], [ib, ic]]
            ib = -yxy / det
            ic = yxx / det
            J[p, 0] = X00 * ia + X01 * ib
            J[p, 1] = X00 * ib + X01 * ic
            J[p, 2] = X10 * ia + X11 * ib
            J[p, 3] = X10 * ib + X11 * ic
        for k in range(m):                  # residual d1 - J_p d0 (same sign for i and j)
            x0 = d0[k, 0]
            x1 = d0[k, 1]
            y0 = d1[k, 0]
            y1 = d1[k, 1]
            p = i[k]
            rx = y0 - J[p, 0] * x0 - J[p, 1] * x1
            ry = y1 - J[p, 2] * x0 - J[p, 3] * x1
            ri[p] += rx * rx + ry * ry
            p = j[k]
            rx = y0 - J[p, 0] * x0 - J[p, 1] * x1
            ry = y1 - J[p, 2] * x0 - J[p, 3] * x1
            rj[p] += rx * rx + ry * ry
        for p in range(n):
            nb = ci[p] + cj[p]
            yxx = a[p, 4] + b[p, 4]
            yxy = a[p, 5] + b[p, 5]
            yyy = a[p, 6] + b[p, 6]
            det = yxx * yyy - yxy * yxy
            w = yxx + yyy
            if nb >= 2 and det > 1e-12 * (w * w):
                Dv[p] = ri[p] + rj[p]
                if normalize:
                    Dv[p] = Dv[p] / <double> nb
            else:
                Dv[p] = nan
                J[p, 0] = nan
                J[p, 1] = nan
                J[p, 2] = nan
                J[p, 3] = nan
    return D, (Jm.reshape(n, 2, 2) if gradient else None)
