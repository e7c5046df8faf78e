# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Python access to the compiled cell kernels of ``_cell.pxd`` (used by
:class:`chiralgran.Cell`): the same arithmetic as the engine's neighbour list, wrapping
and box flips."""
import numpy as np
cimport numpy as cnp

from chiralgran._cell cimport (cell_flip_count, cell_min_image, cell_tilt, cell_width,
                               cell_wrap, mat_inv)

cnp.import_array()


cdef void _load(object H, double* h):
    cdef double[:, ::1] a = np.ascontiguousarray(H, dtype=np.float64).reshape(2, 2)
    h[0] = a[0, 0]
    h[1] = a[0, 1]
    h[2] = a[1, 0]
    h[3] = a[1, 1]


def minimum_image(H, pbc, dr):
    """(dr - H k, k) for separations dr (M, 2): k = round(H^-1 dr) on periodic axes."""
    cdef double h[4]
    cdef double hi[4]
    cdef double out[2]
    cdef int k[2]
    cdef Py_ssize_t i, m
    _load(H, h)
    mat_inv(h, hi)
    d = np.ascontiguousarray(dr, dtype=np.float64).reshape(-1, 2)
    m = d.shape[0]
    res = np.empty((m, 2))
    kk = np.empty((m, 2), dtype=np.int64)
    cdef double[:, ::1] dv = d
    cdef double[:, ::1] rv = res
    cdef long long[:, ::1] kv = kk
    cdef int px = 1 if pbc[0] else 0
    cdef int py = 1 if pbc[1] else 0
    for i in range(m):
        cell_min_image(h, hi, px, py, dv[i, 0], dv[i, 1], out, k)
        rv[i, 0] = out[0]
        rv[i, 1] = out[1]
        kv[i, 0] = k[0]
        kv[i, 1] = k[1]
    return res, kk


def wrap(H, pbc, r):
    """(r - H k, k) with k = floor(H^-1 r) on periodic axes: positions into the cell, by
    the engine's wrapping kernel (``cell_wrap``, used at a list rebuild)."""
    cdef double h[4]
    cdef double hi[4]
    cdef Py_ssize_t i, m
    cdef double k[2]
    cdef double s[2]
    _load(H, h)
    mat_inv(h, hi)
    p = np.ascontiguousarray(r, dtype=np.float64).reshape(-1, 2)
    m = p.shape[0]
    res = np.empty((m, 2))
    kk = np.empty((m, 2), dtype=np.int64)
    cdef double[:, ::1] pv = p
    cdef double[:, ::1] rv = res
    cdef long long[:, ::1] kv = kk
    cdef int px = 1 if pbc[0] else 0
    cdef int py = 1 if pbc[1] else 0
    for i in range(m):
        cell_wrap(h, hi, px, py, pv[i, 0], pv[i, 1], k, s)
        rv[i, 0] = pv[i, 0] - s[0]
        rv[i, 1] = pv[i, 1] - s[1]
        kv[i, 0] = <long long> k[0]
        kv[i, 1] = <long long> k[1]
    return res, kk


def widths(H):
    """Perpendicular widths (w1, w2) of the cell: the distances between opposite faces."""
    cdef double h[4]
    _load(H, h)
    return np.array([cell_width(h, 0), cell_width(h, 1)])


def tilt(H):
    """Tilt factor (a1 . a2) / |a1|^2."""
    cdef double h[4]
    _load(H, h)
    return float(cell_tilt(h))


def flip_count(H):
    """m such that a2 - m a1 has |tilt| <= 1/2 (the engine's box flip)."""
    cdef double h[4]
    _load(H, h)
    return int(cell_flip_count(h))
