"""Topological defects of disc crystals: 5- and 7-fold discs, 5-7 dislocations with their
Burgers vectors, and dislocation tracks over a trajectory.

Coordination is the number of Voronoi neighbours (``freud.locality.Voronoi`` through
:func:`~chiralgran.analysis.voronoi_neighbors`, so periodic, Lees-Edwards tilted and
rotated cells are handled as in :func:`~chiralgran.analysis.psi6`).  A dislocation is a
5-fold disc matched to a Voronoi-neighbouring 7-fold disc (maximum bipartite matching over
all 5-7 bonds).  Its Burgers vector comes from a circuit through the discs around the pair
(the Voronoi neighbours of the 5 and the 7), counterclockwise; each step of the circuit is
mapped to the nearest bond of the perfect lattice of the local orientation (the phase of
the mean psi6 around the pair), and **b = -(sum of the mapped steps)** - the closure failure
from finish to start (FS/RH convention with the dislocation line along +z).  With this
convention b is, to within a few degrees, the 5->7 bond rotated by +90 degrees,
b ~ z x (r_7 - r_5) (checked in the tests: the two constructions agree).
"""
from __future__ import annotations

import numpy as np

from ..cell import Cell
from . import _triangulation as _kernel
from . import order
from .order import Neighbors, bond_average, bond_psi6, voronoi_neighbors

__all__ = ["Defects", "DislocationTracker", "defects"]


class _Unset:
    pass


def _need(obj, attr):
    v = getattr(obj, attr, None)
    if v is None:
        raise AttributeError(f"call compute(...) before reading {attr.lstrip('_')}")
    return v


class Defects:
    """Coordination defects and dislocations of one frame.

    Call ``compute`` again with the next frame of a trajectory: the neighbours come from
    :class:`~chiralgran.analysis.order.Neighbors`, which re-uses the previous frame's
    triangulation while it is still Delaunay; then the topology (coordination, 5-7 pairs,
    Burgers vectors) is unchanged and only psi6 and the positions are recomputed.

    Parameters
    ----------
    min_facet : float
        Passed to :func:`~chiralgran.analysis.voronoi_neighbors` (0: every Voronoi
        neighbour counts; > 0 uses freud on every frame).
    reuse : bool
        Re-use the triangulation of the previous frame when it is still valid.

    Examples
    --------
    >>> d = Defects().compute(atoms)          # doctest: +SKIP
    >>> d.n_defects, d.dislocation_positions, d.burgers_vectors
    """

    def __init__(self, min_facet=0.0, reuse=True):
        self.min_facet = float(min_facet)
        self._neighbors = Neighbors(reuse=reuse)
        self._z = None

    @property
    def reused(self):
        """True if the last ``compute`` re-used the previous frame's topology."""
        return bool(self._neighbors.reused and self.min_facet == 0)

    def compute(self, atoms):
        """Analyse ``atoms`` (ase.Atoms in a chiralgran cell); returns self."""
        n = len(atoms)
        if self.min_facet > 0:
            i, j, rij = voronoi_neighbors(atoms, min_facet=self.min_facet)
            same = False
        else:
            nb = self._neighbors.compute(atoms)
            i, j, rij = nb.i, nb.j, nb.rij
            same = nb.reused and self._z is not None and len(self._z) == n
        if not same:
            z = np.bincount(i, minlength=n)
        else:
            z = self._z
        start = np.concatenate([[0], np.cumsum(z)])
        self._psi6 = _psi6_sorted(i, rij, z, start, n)
        self._z = z
        self._cell = Cell.from_atoms(atoms)
        self._pos = np.asarray(atoms.positions[:, :2], float).copy()
        self._nl = (i, j, rij, start)
        # lattice spacing of a triangular crystal at this density (length of b)
        self._spacing = float(np.sqrt(2.0 * self._cell.area / (np.sqrt(3.0) * n)))
        if not same:
            self._match()
        # Burgers circuits and core positions are computed when first asked for
        self._circuits_done = False
        return self

    def _need_circuits(self):
        _need(self, "_z")
        if not self._circuits_done:
            if len(self._pairs):
                self._circuits(self._pairs)
            self._circuits_done = True

    # ---------------------------------------------------------------- dislocations
    def _match(self):
        i, j, _rij, _start = self._nl
        z = self._z
        sel = (z[i] == 5) & (z[j] == 7)
        p5, p7 = i[sel], j[sel]
        if len(p5) == 0:
            self._pairs = np.zeros((0, 2), int)
            self._empty_circuits()
            return
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import maximum_bipartite_matching

        u5, inv5 = np.unique(p5, return_inverse=True)
        u7, inv7 = np.unique(p7, return_inverse=True)
        g = csr_matrix((np.ones(len(p5)), (inv5, inv7)), shape=(len(u5), len(u7)))
        m = maximum_bipartite_matching(g, perm_type="column")
        ok = m >= 0
        self._pairs = np.column_stack([u5[ok], u7[m[ok]]])
        self._empty_circuits()

    def _empty_circuits(self):
        self._k57 = np.zeros(0, int)
        self._bvec = np.zeros((0, 2))
        self._dpos = np.zeros((0, 2))
        self._isolated = np.zeros(0, bool)
        self._r57 = np.zeros((0, 2))
        self._method = np.zeros(0, "<U7")

    def _circuits(self, pairs):
        """Burgers vectors of all 5-7 pairs at once (arrays padded to 12 ring entries)."""
        _i, j, rij, start = self._nl
        z = self._z
        nb = len(pairs)
        a5, a7 = pairs[:, 0], pairs[:, 1]
        k5 = start[a5][:, None] + np.arange(5)          # bonds of the 5 (z = 5)
        k7 = start[a7][:, None] + np.arange(7)          # bonds of the 7 (z = 7)
        to7 = j[k5] == a7[:, None]
        self._k57 = k5[to7].reshape(nb)
        r57 = rij[self._k57]
        ring = np.concatenate([j[k5], j[k7]], axis=1)                  # (nb, 12)
        vec = np.concatenate([rij[k5], rij[k7] + r57[:, None, :]], axis=1)
        valid = (ring != a5[:, None]) & (ring != a7[:, None])
        # a neighbour common to the 5 and the 7 appears twice: keep its first entry
        srt = np.argsort(np.where(valid, ring, -1), axis=1, kind="stable")
        rs = np.take_along_axis(ring, srt, 1)
        dup = np.zeros_like(valid)
        dup_sorted = np.zeros_like(valid)
        dup_sorted[:, 1:] = rs[:, 1:] == rs[:, :-1]
        np.put_along_axis(dup, srt, dup_sorted, 1)
        valid &= ~dup
        mid = 0.5 * r57[:, None, :]
        ang = np.arctan2(vec[..., 1] - mid[..., 1], vec[..., 0] - mid[..., 0])
        order = np.argsort(np.where(valid, ang, np.inf), axis=1)
        ring = np.take_along_axis(ring, order, 1)
        vec = np.take_along_axis(vec, order[..., None], 1)
        cnt = valid.sum(1)
        col = np.arange(12)[None, :]
        inside = col < cnt[:, None]
        nxt = np.where(col + 1 < cnt[:, None], col + 1, 0)
        steps = np.take_along_axis(vec, nxt[..., None], 1) - vec
        steps[~inside] = 0.0
        lengths = np.linalg.norm(steps, axis=2)
        a = np.full(nb, self._spacing)
        self._ring, self._inside = ring, inside
        th0 = self._orientation()
        x = (np.arctan2(steps[..., 1], steps[..., 0]) - th0[:, None]) / (np.pi / 3)
        k = np.round(x)
        # b = -a exp(i th0) sum_k exp(i k pi / 3): the lattice part (an integer sum) is fixed
        # by the topology, th0 follows the local orientation
        S = np.where(inside, np.exp(1j * k * (np.pi / 3)), 0.0).sum(1)
        # a step within 6 degrees of half-way between two lattice directions cannot be
        # mapped: the circuit is ambiguous
        ambiguous = np.any(inside & (np.abs(x - k) > 0.4), axis=1)
        bad = (np.where(inside, lengths, 0.0).max(1) > 1.5 * a) | (cnt < 3) | ambiguous
        isolated = ~np.any(inside & (z[ring] != 6), axis=1)
        # an isolated pair whose circuit is too distorted to map (a core caught between
        # two glide steps): b from the disclination dipole, z x r_57 snapped to the nearest
        # lattice vector of the local orientation (the circuit's b where both are defined,
        # tested)
        dip = bad & isolated
        kd = np.round((np.arctan2(r57[:, 1], r57[:, 0]) + np.pi / 2 - th0) / (np.pi / 3))
        S = np.where(dip, -np.exp(1j * kd * (np.pi / 3)), S)
        S[bad & ~isolated] = np.nan                  # circuit not made of lattice bonds
        self._method = np.where(bad, np.where(isolated, "dipole", "none"), "circuit")
        self._S, self._th0 = S, th0
        self._bvec = self._burgers(th0)
        self._r57 = r57
        self._dpos = self._cell.wrap(self._pos[a5] + 0.5 * r57)
        self._isolated = isolated

    def _orientation(self):
        """Local lattice orientation th0 (rad) of every pair: phase of the mean psi6 of
        the 6-fold discs of its circuit (of all its discs if there is none) / 6."""
        ring, inside, z, psi = self._ring, self._inside, self._z, self._psi6
        ps = np.where(inside & (z[ring] == 6), psi[ring], 0.0)
        ps = np.where(np.abs(ps.sum(1))[:, None] > 0, ps, np.where(inside, psi[ring], 0.0))
        return np.angle(ps.sum(1)) / 6.0

    def _burgers(self, th0):
        """b = -a exp(i th0) S (as a 2-vector) for the circuits' lattice sums S."""
        c = -self._spacing * np.exp(1j * th0) * self._S
        return np.column_stack([c.real, c.imag])

    # ---------------------------------------------------------------- results
    @property
    def coordination(self):
        """Voronoi coordination of every disc, int array (N,)."""
        return _need(self, "_z").copy()

    @property
    def psi6(self):
        """psi6 of every disc over its Voronoi neighbours (lab frame), complex (N,)."""
        return _need(self, "_psi6").copy()

    @property
    def fivefold(self):
        """Indices of discs with fewer than 6 neighbours."""
        return np.flatnonzero(_need(self, "_z") < 6)

    @property
    def sevenfold(self):
        """Indices of discs with more than 6 neighbours."""
        return np.flatnonzero(_need(self, "_z") > 6)

    @property
    def n_defects(self):
        """Number of discs whose coordination is not 6."""
        return int(np.count_nonzero(_need(self, "_z") != 6))

    @property
    def pairs(self):
        """(M, 2) int: the (5-fold, 7-fold) discs of each dislocation."""
        _need(self, "_z")
        return self._pairs.copy()

    @property
    def n_dislocations(self):
        _need(self, "_z")
        return len(self._pairs)

    @property
    def burgers_vectors(self):
        """(M, 2) Burgers vectors (length; NaN for a pair in a cluster of defects whose
        circuit is not made of lattice bonds: a step longer than 1.5 spacings, or within
        6 degrees of half-way between two lattice directions; see ``burgers_method``)."""
        self._need_circuits()
        return self._bvec.copy()

    @property
    def dislocation_positions(self):
        """(M, 2) midpoints of the 5-7 bonds, wrapped into the cell (length)."""
        self._need_circuits()
        return self._dpos.copy()

    @property
    def burgers_method(self):
        """(M,) str: how b was found: ``"circuit"``, ``"dipole"`` (z x r_57 snapped to the
        lattice, for an isolated pair whose circuit is too distorted) or ``"none"``."""
        self._need_circuits()
        return self._method.copy()

    @property
    def isolated(self):
        """(M,) bool: the circuit around the pair passes only through 6-fold discs (the
        Burgers vector is that of this dislocation alone)."""
        self._need_circuits()
        return self._isolated.copy()

    @property
    def r57(self):
        """(M, 2) minimum-image vector from the 5-fold to the 7-fold disc (length)."""
        self._need_circuits()
        return self._r57.copy()

    def summary(self):
        """Dict of numbers: n_defects, n5, n7, n_dislocations, mean |psi6|."""
        z = _need(self, "_z")
        return {"n_defects": self.n_defects, "n5": int(np.count_nonzero(z < 6)),
                "n7": int(np.count_nonzero(z > 6)), "n_dislocations": self.n_dislocations,
                "psi6_mean_abs": float(np.abs(self._psi6).mean()),
                "psi6_global": float(abs(self._psi6.mean()))}


def _psi6_sorted(i, rij, z, start, n):
    """psi6 of every disc from its bonds, sorted by i (``start`` = offsets of each disc's
    bonds, ``z`` their numbers): one sum per disc with ``np.add.reduceat``, or the loop of
    the compiled kernel."""
    if order._USE_KERNEL:
        return _kernel.psi6_sorted(np.ascontiguousarray(rij, float), start)
    v = bond_psi6(rij)
    if len(v) == 0 or np.any(z == 0):
        return bond_average(i, v, n)
    return np.add.reduceat(v, start[:-1]) / z


def defects(atoms, min_facet=0.0):
    """``Defects(min_facet).compute(atoms)``."""
    return Defects(min_facet=min_facet).compute(atoms)


class DislocationTracker:
    """Links the dislocations of successive frames into tracks; glide velocities.

    Call :meth:`update` with every frame (or pass a list to :meth:`compute`).  A
    dislocation of the new frame continues a track when it lies within ``max_step`` of the
    track's last position (minimum image) and has the same Burgers vector within
    ``b_tol`` lattice spacings; otherwise it starts a new track.

    Parameters
    ----------
    max_step : float
        Largest displacement between two frames (length); default 1.5 x the Burgers
        vector length.
    b_tol : float
        Largest |b_new - b_old| / |b| for the same dislocation.
    """

    def __init__(self, max_step=None, b_tol=0.3):
        self.max_step = max_step
        self.b_tol = float(b_tol)
        self.tracks = []
        self._open = []

    def update(self, time, result, cell=None):
        """Add one frame: ``result`` is a computed :class:`Defects` (``cell`` defaults to
        its cell)."""
        cell = result._cell if cell is None else cell
        pos = result.dislocation_positions
        b = result.burgers_vectors
        ok = np.all(np.isfinite(b), axis=1)
        pos, b = pos[ok], b[ok]
        taken = np.zeros(len(pos), bool)
        still = []
        for tr in self._open:
            if len(pos) == 0:
                break
            blen = np.linalg.norm(tr["b"][-1])
            step = self.max_step if self.max_step is not None else 1.5 * blen
            d = cell.minimum_image(pos - tr["wrapped"])
            dist = np.linalg.norm(d, axis=1)
            dist[taken] = np.inf
            dist[np.linalg.norm(b - tr["b"][-1], axis=1) > self.b_tol * blen] = np.inf
            k = int(np.argmin(dist))
            if dist[k] <= step:
                taken[k] = True
                tr["t"].append(float(time))
                tr["x"].append(tr["x"][-1] + d[k])
                tr["b"].append(b[k])
                tr["wrapped"] = pos[k]
                still.append(tr)
        for k in np.flatnonzero(~taken):
            tr = {"t": [float(time)], "x": [pos[k].copy()], "b": [b[k]], "wrapped": pos[k]}
            self.tracks.append(tr)
            still.append(tr)
        self._open = still
        return self

    def compute(self, times, results):
        """Track over ``results`` (computed :class:`Defects`) at ``times``; returns self."""
        for t, r in zip(times, results):
            self.update(t, r)
        return self

    def as_arrays(self, min_length=2):
        """Tracks with at least ``min_length`` frames: list of dicts with ``t`` (T,),
        ``x`` (T, 2) unwrapped positions, ``b`` (2,) mean Burgers vector,
        ``glide`` (T,) displacement along b / |b| from the start, ``climb`` (T,) across."""
        out = []
        for tr in self.tracks:
            if len(tr["t"]) < min_length:
                continue
            t = np.array(tr["t"])
            x = np.array(tr["x"])
            b = np.mean(tr["b"], axis=0)
            bh = b / np.linalg.norm(b)
            nh = np.array([-bh[1], bh[0]])
            out.append({"t": t, "x": x, "b": b, "glide": (x - x[0]) @ bh, "climb": (x - x[0]) @ nh})
        return out

    def glide_velocities(self, min_length=3):
        """(K,) least-squares glide velocity along b / |b| of every track with at least
        ``min_length`` frames (length / time); positive = parallel to b."""
        v = []
        for tr in self.as_arrays(min_length):
            v.append(np.polyfit(tr["t"], tr["glide"], 1)[0])
        return np.array(v)
