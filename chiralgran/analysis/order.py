"""Bond-orientational order and coordination from Voronoi neighbours.

``psi6`` and ``coordination`` take ``ase.Atoms`` in any chiralgran cell (periodic or open
along y, Lees-Edwards tilted, rotated) and return lab-frame results.  Two backends give
the same neighbours (tested): ``"qhull"`` (default) - the Delaunay triangulation of
``scipy.spatial.Delaunay`` over the discs and a layer of their periodic images (Voronoi
neighbours are Delaunay neighbours), 7 ms for 4,000 discs; ``"freud"`` -
``freud.locality.Voronoi`` and ``freud.order.Hexatic``, 40x slower on these cells
(docs/performance.md, "Defect analysis"), and the only one that gives facet lengths
(``min_facet > 0``).
"""
from __future__ import annotations

import numpy as np

from ..cell import Cell
from . import _triangulation as _kernel
from ._box import freud_frame, require_freud

__all__ = ["BACKENDS", "Neighbors", "bond_average", "coordination", "psi6",
           "voronoi_neighbors"]

#: neighbour backends of :func:`voronoi_neighbors`, :func:`psi6`, :func:`coordination`
BACKENDS = ("qhull", "freud")


def _check_backend(backend, min_facet):
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if min_facet > 0:
        return "freud"                     # facet lengths come from the Voronoi cells
    return backend


def _qhull_neighbors(atoms):
    """Delaunay neighbours over the discs and their periodic images: (i, j, rij lab)."""
    return _delaunay_bonds(atoms.positions[:, :2], Cell.from_atoms(atoms).matrix,
                           tuple(atoms.pbc[:2]))


def _delaunay_bonds(positions, H, pbc=(True, True)):
    """Delaunay bonds (i, j, rij) of ``positions`` (N, 2) in the cell H (columns = cell
    vectors) with periodic images along the periodic directions; sorted by i, then j."""
    t = _Triangulation(np.asarray(positions, float), np.asarray(H, float), tuple(pbc))
    return t.i, t.j, t.rij


#: run the loops of the triangulation and of psi6 in the compiled kernel
#: ``_triangulation`` (False: the numpy reference path it is tested against)
_USE_KERNEL = True

#: image layer of the triangulation, in mean spacings (Delaunay circumcircles of a disc
#: packing are a spacing or two across)
_MARGIN = 4.0


def _safe_radius(margin, c1, c2):
    """Largest eps with c1 eps + c2 eps^2 < margin (0 where margin <= 0), elementwise."""
    m = np.maximum(margin, 0.0)
    return 0.5 * m / (0.5 * c1 + np.sqrt(0.25 * c1 * c1 + c2 * m))


def _safe_incircle(margin, L):
    """Largest eps keeping an in-circle determinant of margin ``margin`` > 0 of one sign
    when its four points move by at most eps (relative vectors of length <= L change by
    at most 2 eps; bound of ``_Triangulation._reference``), with a factor 2 of safety."""
    # |d det| <= 3 (4 L e + 4 e^2)(2 L^2 + 4 L e + 4 e^2), which for e <= L is below
    # 24 L^3 e + 216 L^2 e^2: solve that = margin / 2
    e = _safe_radius(0.5 * margin, 24.0 * (L * L * L), 216.0 * (L * L))
    return np.minimum(e, L)


def _incircle(x, y, a, b, c, d):
    """In-circle determinant of the points a, b, c (counterclockwise) and d: > 0 where d
    is inside their circumcircle.  Index arrays into arrays ``x``, ``y`` (vectorised) or
    ints into lists (the flip loop); the same arithmetic either way."""
    ax, ay = x[a] - x[d], y[a] - y[d]
    bx, by = x[b] - x[d], y[b] - y[d]
    cx, cy = x[c] - x[d], y[c] - y[d]
    return ((ax * ax + ay * ay) * (bx * cy - by * cx)
            - (bx * bx + by * by) * (ax * cy - ay * cx)
            + (cx * cx + cy * cy) * (ax * by - ay * bx))


class _Triangulation:
    """Delaunay triangulation of discs and a layer of their periodic images, kept as a
    planar triangulation (vertices = image points: owner disc + fractional position;
    counterclockwise triangles; the triangle across each edge) so that it can be
    re-checked, and repaired by Lawson edge flips, at later positions.

    The loops (gated checks, flips, bonds, safe distances) run in the compiled kernel
    ``_triangulation`` unless ``_USE_KERNEL`` was False when the triangulation was made;
    then numpy runs the same steps (the reference the kernel is tested against: the same
    triangulations and numbers)."""

    def __init__(self, positions, H, pbc):
        from scipy.spatial import Delaunay

        self.compiled = bool(_USE_KERNEL)
        self._work = None                 # work space of the compiled path

        cell = Cell(H, pbc)
        n = len(positions)
        f_raw = cell.fractional(positions)
        f = f_raw.copy()
        for ax in range(2):
            if cell.pbc[ax]:
                f[:, ax] -= np.floor(f[:, ax])
        spacing = np.sqrt(cell.area / max(n, 1))
        w = cell.widths
        m = np.minimum(_MARGIN * spacing / w, 1.0)
        idx, shift = [np.arange(n)], [np.zeros((n, 2))]
        kx = (-1, 0, 1) if cell.pbc[0] else (0,)
        ky = (-1, 0, 1) if cell.pbc[1] else (0,)
        for a in kx:
            for b in ky:
                if a == 0 and b == 0:
                    continue
                g = f + (a, b)
                sel = np.flatnonzero((g[:, 0] > -m[0]) & (g[:, 0] < 1 + m[0])
                                     & (g[:, 1] > -m[1]) & (g[:, 1] < 1 + m[1]))
                idx.append(sel)
                shift.append(np.broadcast_to(np.array((a, b), float), (len(sel), 2)))
        idx = np.concatenate(idx)
        fs = f[idx] + np.concatenate(shift)
        pts = fs @ cell.matrix.T
        m_in = np.minimum((_MARGIN - 1.0) * spacing / w, 1.0)
        self.inner = np.all((fs > -m_in) & (fs < 1 + m_in), axis=1)
        tri = Delaunay(pts, qhull_options="Qt Qbb Qc")
        simp = tri.simplices.astype(np.int64)
        nb = tri.neighbors.astype(np.int64)
        P = pts[simp]
        cr = ((P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1])
              - (P[:, 1, 1] - P[:, 0, 1]) * (P[:, 2, 0] - P[:, 0, 0]))
        flip = cr < 0                                 # make every triangle counterclockwise
        simp[flip] = simp[flip][:, [0, 2, 1]]
        nb[flip] = nb[flip][:, [0, 2, 1]]
        self.simp, self.nb = simp, nb
        self.n, self.pbc = n, cell.pbc
        self.idx, self.fw = idx, fs
        self.f_raw, self.H = f_raw, cell.matrix.copy()
        self.spacing = spacing
        self.n_flips = 0
        self._derive()
        self._reference(pts)
        self.built = pts[:n].copy()
        self.rij = pts[self.jj] - pts[self.i]

    def _derive(self):
        """Bonds of the discs, and one in-circle test per interior edge, from ``simp`` and
        ``nb``."""
        if self.compiled:
            if self._work is None:
                m = len(self.simp)
                self._work = {"T": np.empty((m, 3), np.int64),
                              "test": np.empty((3 * m, 4), np.int64),
                              "tv": np.empty((3 * m, 2), np.int64),
                              "scratch": np.empty((3 * m, 2), np.int64),
                              "safe_T2": np.empty(m), "safe_test2": np.empty(3 * m),
                              "bad": np.empty(3 * m, np.int64),
                              "disp": np.empty(len(self.idx)),
                              "ref": np.empty((len(self.idx), 2))}
            w = self._work
            self.i, self.jj, self.j, nT, ntest = _kernel.derive(
                self.simp, self.nb, self.n, self.idx, self.inner.view(np.uint8), w["T"],
                w["test"], w["tv"], w["scratch"])
            # views of the work space: the compiled path keeps the tests as rows (a, b,
            # c, d) and (triangle, vertex)
            self.T, self.test, self.tv = w["T"][:nT], w["test"][:ntest], w["tv"][:ntest]
            return
        n, simp, nb = self.n, self.simp, self.nb
        touch = np.flatnonzero((simp < n).any(1))
        T = simp[touch]
        # counterclockwise triangles traverse every edge once in each direction, so the
        # directed edges p -> q of the triangles are the bonds, each exactly once
        p = T.ravel()
        q = T[:, [1, 2, 0]].ravel()
        keep = p < n
        p, q = p[keep], q[keep]
        j = self.idx[q]
        order = np.argsort(p * (n + 1) + j, kind="stable")
        self.i, self.jj, self.j = p[order].astype(int), q[order], j[order].astype(int)
        # one in-circle test per interior edge of the whole planar triangulation (the
        # image layer included: an edge that became illegal there can hide a point from
        # a disc's triangles), from the triangle with the smaller index
        # (the outermost spacing of the layer, with the slivers of the layer's convex
        # hull, is left out: no circumcircle of a disc's triangle reaches it)
        inner = np.flatnonzero(self.inner[simp].any(1))
        isin = np.zeros(len(simp), bool)
        isin[inner] = True
        t, v = np.nonzero(nb[inner] >= 0)
        t = inner[t]
        t2 = nb[t, v]
        once = ~isin[t2] | (t < t2)
        t, v, t2 = t[once], v[once], t2[once]
        S2 = simp[t2]
        e1 = simp[t, (v + 1) % 3][:, None]
        e2 = simp[t, (v + 2) % 3][:, None]
        d = S2[np.arange(len(S2)), np.argmax((S2 != e1) & (S2 != e2), axis=1)]
        self.T = simp[inner]
        self.test = np.stack([simp[t, 0], simp[t, 1], simp[t, 2], d])
        self.test_tv = (t, v)

    def _points(self, positions, H):
        if self.compiled:
            return _kernel.points(np.ascontiguousarray(positions, float), np.linalg.inv(H),
                                  np.ascontiguousarray(H, float), self.f_raw, self.fw,
                                  self.idx, *self.pbc)
        df = positions @ np.linalg.inv(H).T - self.f_raw
        if all(self.pbc):
            df -= np.rint(df)
        else:
            for ax in range(2):
                if self.pbc[ax]:
                    df[:, ax] -= np.rint(df[:, ax])
        return (self.fw + df[self.idx]) @ H.T

    def _reference(self, pts):
        """Remember ``pts`` and, for every triangle and edge test, how far its points may
        move from there before the orientation or the in-circle sign could change."""
        if self.compiled:
            w = self._work
            self.safe_T2 = w["safe_T2"][:len(self.T)]
            self.safe_test2 = w["safe_test2"][:len(self.test)]
            det, cr = _kernel.reference(pts, self.T, self.test, 1e-6 * self.spacing ** 2,
                                        self.safe_T2, self.safe_test2)
            self.ref = w["ref"]
            self.ref[:] = pts
            return np.array([det]), np.array([cr])
        x, y = pts[:, 0], pts[:, 1]
        T = self.T
        ab = np.sqrt((x[T[:, 1]] - x[T[:, 0]]) ** 2 + (y[T[:, 1]] - y[T[:, 0]]) ** 2)
        ac = np.sqrt((x[T[:, 2]] - x[T[:, 0]]) ** 2 + (y[T[:, 2]] - y[T[:, 0]]) ** 2)
        cr = ((x[T[:, 1]] - x[T[:, 0]]) * (y[T[:, 2]] - y[T[:, 0]])
              - (y[T[:, 1]] - y[T[:, 0]]) * (x[T[:, 2]] - x[T[:, 0]]))
        # |d cr| <= 2 eps (|ab| + |ac|) + 4 eps^2 for moves of at most eps
        L = np.maximum(ab, ac)
        self.safe_T = _safe_radius(cr - 1e-6 * self.spacing ** 2, 4.0 * L, 4.0)
        self.safe_T2 = self.safe_T ** 2
        self.Tcols = (np.ascontiguousarray(T[:, 0]), np.ascontiguousarray(T[:, 1]),
                      np.ascontiguousarray(T[:, 2]))
        a, b, c, d = self.test
        det = _incircle(x, y, a, b, c, d)
        L = np.sqrt(np.max(np.stack([(x[k] - x[d]) ** 2 + (y[k] - y[d]) ** 2 for k in (a, b, c)]),
                           axis=0))
        # det is a sum of three products |u|^2 (v x w) of vectors of length <= L, each
        # changing by at most 2 eps: |d det| <= 3 [(4 L eps + 4 eps^2)(L^2)
        # + (L^2 + 4 L eps + 4 eps^2)(4 L eps + 4 eps^2)]
        self.safe_test = _safe_incircle(-det, L)
        self.safe_test2 = self.safe_test ** 2
        self.ref = pts.copy()
        return det, cr

    def update(self, positions, H, max_flips=None):
        """(bond vectors, changed) at new positions: the same triangulation if it is
        still Delaunay there, else repaired by Lawson flips (changed = True); None if it
        cannot be repaired (then triangulate again).  Only the triangles and edges whose
        points moved further than their safe distance since the reference are tested."""
        if len(positions) != self.n:
            return None
        cell = Cell(H, self.pbc)
        if np.max(np.abs(cell.matrix - self.H)) > 0.25 * float(cell.widths.min()):
            return None                                   # a box flip or a large strain
        pts = self._points(positions, H)
        if self.compiled:
            return self._update_compiled(pts, max_flips)
        x, y = pts[:, 0], pts[:, 1]
        scale = self.spacing ** 2
        tol = 1e-9 * scale * scale
        n = self.n
        moved = (x[:n] - self.built[:, 0]) ** 2 + (y[:n] - self.built[:, 1]) ** 2
        if moved.max() > (_MARGIN - 3.0) ** 2 * scale:
            return None                       # the image layer may no longer cover them
        disp = (x - self.ref[:, 0]) ** 2 + (y - self.ref[:, 1]) ** 2     # squared
        T = self.T
        t0, t1, t2 = self.Tcols
        mT = np.maximum(np.maximum(disp[t0], disp[t1]), disp[t2])
        chk = np.flatnonzero(mT >= self.safe_T2)
        if len(chk):
            Tc = T[chk]
            cr = ((x[Tc[:, 1]] - x[Tc[:, 0]]) * (y[Tc[:, 2]] - y[Tc[:, 0]])
                  - (y[Tc[:, 1]] - y[Tc[:, 0]]) * (x[Tc[:, 2]] - x[Tc[:, 0]]))
            if cr.min() <= 1e-6 * scale:
                return None                               # a triangle folded over
        a, b, c, d = self.test
        m = np.maximum(np.maximum(disp[a], disp[b]), np.maximum(disp[c], disp[d]))
        chk = np.flatnonzero(m >= self.safe_test2)
        det = _incircle(x, y, a[chk], b[chk], c[chk], d[chk])
        bad = det >= -tol
        if not bad.any():
            if len(chk) > 0.3 * len(a):
                self._reference(pts)                      # most points moved: re-anchor
            return pts[self.jj] - pts[self.i], False
        if np.any(np.abs(det[bad]) <= tol):
            return None                                   # (nearly) co-circular: qhull
        t, v = self.test_tv
        t, v = t[chk][bad], v[chk][bad]
        if not self._lawson(x, y, list(zip(t.tolist(), v.tolist())), tol,
                            max_flips or 20 * int(bad.sum()) + 50):
            return None
        self._derive()
        det, cr = self._reference(pts)                    # every test, exactly
        if det.max() >= -tol or cr.min() <= 1e-6 * scale:
            return None
        return pts[self.jj] - pts[self.i], True

    def _update_compiled(self, pts, max_flips):
        """``update`` after ``_points``, its loops in the compiled kernel."""
        scale = self.spacing ** 2
        tol = 1e-9 * scale * scale
        w = self._work
        code, nchk, nbad = _kernel.gated_check(
            pts, self.ref, self.built, (_MARGIN - 3.0) ** 2 * scale, self.T, self.safe_T2,
            1e-6 * scale, self.test, self.safe_test2, tol, w["disp"], w["bad"])
        if code:
            return None       # moved beyond the image layer, folded over, or co-circular
        if nbad == 0:
            if nchk > 0.3 * len(self.test):
                self._reference(pts)                      # most points moved: re-anchor
            return _kernel.bond_vectors(pts, self.i, self.jj), False
        flips = _kernel.lawson(self.simp, self.nb, pts, self.tv, w["bad"], nbad, tol,
                               max_flips or 20 * nbad + 50)
        if flips < 0:
            return None
        self.n_flips += flips
        self._derive()
        det, cr = self._reference(pts)                    # every test, exactly
        if det.max() >= -tol or cr.min() <= 1e-6 * scale:
            return None
        return _kernel.bond_vectors(pts, self.i, self.jj), True

    def _lawson(self, x, y, stack, tol, max_flips):
        """Flip non-Delaunay edges until none is left on the stack; False if it takes
        more than ``max_flips`` flips."""
        simp, nb = self.simp, self.nb
        x, y = x.tolist(), y.tolist()
        flips = 0
        while stack:
            t, v = stack.pop()
            t2 = int(nb[t, v])
            if t2 < 0:
                continue
            p, q, r = int(simp[t, v]), int(simp[t, (v + 1) % 3]), int(simp[t, (v + 2) % 3])
            w = [k for k in range(3) if simp[t2, k] != q and simp[t2, k] != r]
            if len(w) != 1:
                continue
            w = w[0]
            d = int(simp[t2, w])
            if _incircle(x, y, p, q, r, d) <= tol:
                continue                                  # already Delaunay
            # the new triangles (p, q, d), (p, d, r) must be counterclockwise (convex quad;
            # not so where a stale triangle of the image layer has folded)
            if ((x[q] - x[p]) * (y[d] - y[p]) - (y[q] - y[p]) * (x[d] - x[p]) <= 0
                    or (x[d] - x[p]) * (y[r] - y[p]) - (y[d] - y[p]) * (x[r] - x[p]) <= 0):
                return False
            flips += 1
            if flips > max_flips:
                return False
            A, B = int(nb[t, (v + 1) % 3]), int(nb[t, (v + 2) % 3])
            C, D = int(nb[t2, (w + 1) % 3]), int(nb[t2, (w + 2) % 3])
            # quadrilateral p q d r (counterclockwise) -> triangles (p, q, d), (p, d, r)
            simp[t] = (p, q, d)
            nb[t] = (C, t2, B)
            simp[t2] = (p, d, r)
            nb[t2] = (D, A, t)
            if A >= 0:
                nb[A][nb[A] == t] = t2
            if C >= 0:
                nb[C][nb[C] == t2] = t
            stack.extend([(t, 0), (t, 2), (t2, 0), (t2, 1)])
        self.n_flips += flips
        return True


class Neighbors:
    """Voronoi (= Delaunay) neighbours of successive frames of a trajectory.

    The first frame is triangulated (scipy's qhull over the discs and a layer of their
    periodic images); each later frame re-uses that triangulation if it is still the
    Delaunay triangulation at the new positions (every triangle keeps its orientation and
    every edge passes the in-circle test, only those whose points moved further than a
    safe distance being re-tested), repairs it by Lawson edge flips where a few edges
    fail, and triangulates again only if a triangle folded over or the repair does not
    converge; the loops run in a compiled kernel (with Defects: about 0.8 ms for 4,000
    discs when the triangulation is re-used, 2 ms when edges flip; docs/performance.md).
    The result is the same as a fresh triangulation (tested), only cheaper.  ``reused``
    is True when the topology did not change; ``n_built``, ``n_reused``, ``n_repaired``
    count the frames.

    Parameters
    ----------
    reuse : bool
        Re-check and re-use the previous triangulation (default); False triangulates
        every frame.
    """

    def __init__(self, reuse=True):
        self.reuse = bool(reuse)
        self._tri = None
        self.n_built = 0
        self.n_reused = 0
        self.n_repaired = 0
        self.reused = False

    def compute(self, atoms):
        """Neighbours of ``atoms``; returns self (``i``, ``j``, ``rij``, ``reused``)."""
        pos = np.asarray(atoms.positions[:, :2], float)
        cell = Cell.from_atoms(atoms)
        res = None
        if self.reuse and self._tri is not None and self._tri.pbc == cell.pbc:
            res = self._tri.update(pos, cell.matrix)
        if res is None:
            self._tri = _Triangulation(pos, cell.matrix, cell.pbc)
            rij = self._tri.rij
            self.n_built += 1
            self.reused = False
        else:
            rij, changed = res
            self.reused = not changed
            if changed:
                self.n_repaired += 1
            else:
                self.n_reused += 1
        self.i, self.j, self.rij = self._tri.i, self._tri.j, rij
        return self


def _voronoi(atoms, min_facet):
    freud = require_freud()
    box, pts, alpha, rot = freud_frame(atoms)
    nl = freud.locality.Voronoi().compute((box, pts)).nlist
    if min_facet > 0 and len(nl):
        w = np.asarray(nl.weights, float)
        keep = w >= min_facet * w.mean()
        nl = freud.locality.NeighborList.from_arrays(
            len(pts), len(pts), np.asarray(nl.query_point_indices)[keep],
            np.asarray(nl.point_indices)[keep], np.asarray(nl.vectors)[keep], w[keep])
    return box, pts, alpha, rot, nl


def voronoi_neighbors(atoms, min_facet=0.0, backend="qhull"):
    """Voronoi neighbour pairs of ``atoms``.

    Parameters
    ----------
    atoms : ase.Atoms
        Discs in the xy plane.
    min_facet : float
        Drop neighbours whose shared Voronoi edge is shorter than this fraction of the
        mean edge length (0: keep all; > 0 uses the freud backend).
    backend : {"qhull", "freud"}
        Delaunay triangulation with periodic images (scipy) or ``freud.locality.Voronoi``.

    Returns
    -------
    i, j : ndarray of int, shape (M,)
        Ordered pairs (each bond appears as (i, j) and (j, i)), sorted by i.
    rij : ndarray, shape (M, 2)
        Minimum-image bond vectors r_j - r_i in the lab frame (length).
    """
    if _check_backend(backend, min_facet) == "qhull":
        return _qhull_neighbors(atoms)
    box, pts, _alpha, rot, nl = _voronoi(atoms, min_facet)
    i = np.asarray(nl.query_point_indices, int)
    j = np.asarray(nl.point_indices, int)
    d = box.wrap(pts[j] - pts[i])[:, :2]       # frame vector from i to j
    return i, j, d @ rot                        # rot^T d: frame -> lab


def coordination(atoms, min_facet=0.0, backend="qhull"):
    """Number of Voronoi neighbours of every disc, int array (N,)."""
    i, _, _ = voronoi_neighbors(atoms, min_facet=min_facet, backend=backend)
    return np.bincount(i, minlength=len(atoms)).astype(int)


def psi6(atoms, min_facet=0.0, backend="qhull"):
    """Bond-orientational order psi6_i = (1/n_i) sum_j exp(6 i theta_ij) over the Voronoi
    neighbours j of i (``freud.order.Hexatic`` with the freud backend), theta_ij the
    lab-frame angle of the bond from x.

    Returns
    -------
    ndarray of complex128, shape (N,)
        |psi6| = 1 for a perfect triangular lattice of any orientation; its phase is
        6 x the lattice orientation (lab frame, also in a rotated or tilted cell).
    """
    if _check_backend(backend, min_facet) == "qhull":
        i, _, rij = _qhull_neighbors(atoms)
        return bond_average(i, bond_psi6(rij), len(atoms))
    freud = require_freud()
    box, pts, alpha, _rot, nl = _voronoi(atoms, min_facet)
    hx = freud.order.Hexatic(k=6).compute((box, pts), neighbors=nl)
    return np.asarray(hx.particle_order, np.complex128) * np.exp(6j * alpha)


def bond_psi6(rij):
    """exp(6 i theta) of bond vectors (M, 2), as ((x + i y) / r)^6 (no trigonometry)."""
    z = rij[:, 0] + 1j * rij[:, 1]
    z2 = z * z
    r2 = rij[:, 0] ** 2 + rij[:, 1] ** 2
    return z2 * z2 * z2 / (r2 * r2 * r2)


def bond_average(i, values, n):
    """Mean of ``values`` (M,) over the bonds of each disc i (M,), shape (n,); NaN for a
    disc without bonds.  Complex values are averaged component-wise."""
    cnt = np.bincount(i, minlength=n).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        if np.iscomplexobj(values):
            return (np.bincount(i, values.real, minlength=n)
                    + 1j * np.bincount(i, values.imag, minlength=n)) / cnt
        return np.bincount(i, values, minlength=n) / cnt
