"""Coarse-grained velocity fields, their vorticity, and vortical clusters (paper Fig. 4e,
SM "Characterization of vortices").

* :func:`mean_velocities`: the time-averaged velocity of every disc over a window,
  v_i = (r_i(t + W) - r_i(t)) / W.  Over whole periods of an oscillatory drive the cell
  returns to itself and the drive's streaming velocity integrates to zero, so v_i is the
  slow (plastic) motion only.
* :class:`VelocityField`: mass-weighted coarse graining of per-disc velocities onto a
  periodic grid, v(x) = sum_i m_i v_i phi(x - r_i) / sum_i m_i phi(x - r_i), with a
  Gaussian phi of standard deviation ``width``, and the vorticity
  omega = d_x v_y - d_y v_x (z component, counterclockwise positive; a rigid rotation at
  angular velocity Omega has omega = 2 Omega).
* :func:`vortex_clusters`: the field binarised at omega > +threshold and
  omega < -threshold, clusters labelled with ``scipy.ndimage.label`` and merged across
  the periodic boundaries, each with the aspect ratio a/b of the ellipse that has the
  same second central moments (:class:`Clusters`).

Grids are regular in the fractional coordinates of the cell (arrays indexed [i0, i1]
along the first and second cell vectors), so Lees-Edwards tilted cells are handled
exactly; for a tilted cell the Gaussian is the one of the fractional coordinates.
"""
from __future__ import annotations

import numpy as np

__all__ = ["Clusters", "VelocityField", "mean_velocities", "vortex_clusters"]


def _cell(atoms):
    from ..cell import Cell
    return Cell.from_atoms(atoms)


def mean_velocities(reference, current, duration: float, subtract_mean: bool = True):
    """Time-averaged velocity of every disc between two snapshots.

    Parameters
    ----------
    reference, current : ase.Atoms
        The same discs at times t and t + ``duration``; for an oscillatory drive take
        both at the same drive phase (a window of whole periods).
    duration : float
        W = t1 - t0 (time), > 0.
    subtract_mean : bool
        Remove the mean velocity (centre-of-mass drift).

    Returns
    -------
    ndarray, shape (N, 2)
        (r_i(t1) - r_i(t0)) / W (length / time); displacements are minimum images in the
        current cell (exact for displacements below half the smallest cell width).
    """
    if len(reference) != len(current):
        raise ValueError(f"reference and current must hold the same discs: {len(reference)} "
                         f"!= {len(current)} atoms")
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a time > 0, got {duration!r}")
    du = current.positions[:, :2] - reference.positions[:, :2]
    v = _cell(current).minimum_image(du) / float(duration)
    if subtract_mean:
        m = current.get_masses()
        v = v - (m[:, None] * v).sum(0) / m.sum()
    return v


def _cic_deposit(frac, weights, shape):
    """Cloud-in-cell deposit of ``weights`` (N,) or (N, k) at fractional positions onto a
    periodic grid ``shape`` whose nodes sit at (i + 1/2) / n."""
    n0, n1 = shape
    g = frac * np.array([n0, n1]) - 0.5
    i0 = np.floor(g).astype(int)
    t = g - i0
    w = np.asarray(weights, float)
    w = w[:, None] if w.ndim == 1 else w
    out = np.zeros((n0, n1, w.shape[1]))
    for d0 in (0, 1):
        for d1 in (0, 1):
            f = (t[:, 0] if d0 else 1 - t[:, 0]) * (t[:, 1] if d1 else 1 - t[:, 1])
            a = (i0[:, 0] + d0) % n0
            b = (i0[:, 1] + d1) % n1
            np.add.at(out, (a, b), f[:, None] * w)
    return out


class VelocityField:
    """Coarse-grained velocity field on a periodic grid and its vorticity.

    Parameters
    ----------
    spacing : float
        Target grid spacing (length); the grid has round(|a_k| / spacing) nodes along each
        cell vector a_k.  Ignored when ``bins`` is given.
    width : float
        Standard deviation of the Gaussian coarse-graining kernel (length); default
        ``2 * spacing``.
    bins : (int, int), optional
        Number of grid nodes along the two cell vectors.
    """

    def __init__(self, spacing: float = 2.0, width: float | None = None, bins=None):
        if not (np.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing must be a length > 0, got {spacing!r}")
        self.spacing = float(spacing)
        self.width = 2.0 * self.spacing if width is None else float(width)
        if not (np.isfinite(self.width) and self.width > 0):
            raise ValueError(f"width must be a length > 0, got {width!r}")
        if bins is not None:
            bins = tuple(int(b) for b in bins)
            if len(bins) != 2 or min(bins) < 3:
                raise ValueError(f"bins must be two integers >= 3, got {bins!r}")
        self.bins = bins
        self._v = None

    def compute(self, atoms, velocities=None):
        """Coarse-grain ``velocities`` (default ``atoms.get_velocities()``) of the discs of
        ``atoms`` (positions, masses, cell); returns self.

        Parameters
        ----------
        atoms : ase.Atoms
            Positions, masses and the (periodic) cell.
        velocities : array_like, shape (N, 2) or (N, 3), optional
            Per-disc velocities, e.g. from :func:`mean_velocities`.
        """
        from scipy.ndimage import gaussian_filter
        cell = _cell(atoms)
        if not all(cell.pbc):
            raise ValueError("VelocityField needs a cell periodic in x and y")
        H = cell.matrix                                   # columns = cell vectors
        lengths = np.linalg.norm(H, axis=0)
        shape = self.bins or tuple(max(3, round(L / self.spacing)) for L in lengths)
        v = atoms.get_velocities()[:, :2] if velocities is None else \
            np.asarray(velocities, float)[:, :2]
        if v.shape != (len(atoms), 2):
            raise ValueError(f"velocities must have shape (N, 2) with N = {len(atoms)}, got "
                             f"{np.shape(velocities)}")
        m = atoms.get_masses()
        frac = cell.fractional(atoms.positions[:, :2])
        frac -= np.floor(frac)
        dep = _cic_deposit(frac, np.column_stack([m, m * v[:, 0], m * v[:, 1]]), shape)
        sig = [self.width / lengths[k] * shape[k] for k in (0, 1)]
        sm = np.stack([gaussian_filter(dep[..., c], sig, mode="wrap") for c in range(3)], -1)
        rho = sm[..., 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            self._v = sm[..., 1:] / rho[..., None]
        self._rho = rho / (cell.area / (shape[0] * shape[1]))
        self._H = H
        self._shape = shape
        # d/ds_k by periodic central differences (exact for linear fields), then chain rule
        ds = [1.0 / shape[0], 1.0 / shape[1]]
        dv = [(np.roll(self._v, -1, axis=k) - np.roll(self._v, 1, axis=k)) / (2 * ds[k])
              for k in (0, 1)]
        Hi = np.linalg.inv(H)                              # grad = H^-T d_s
        dx = Hi[0, 0] * dv[0] + Hi[1, 0] * dv[1]
        dy = Hi[0, 1] * dv[0] + Hi[1, 1] * dv[1]
        self._grad = np.stack([dx, dy], axis=-1)           # [..., component, derivative]
        self._omega = dx[..., 1] - dy[..., 0]
        return self

    def _need(self):
        if self._v is None:
            raise RuntimeError("call compute() first")

    @property
    def shape(self):
        """Grid shape (n0, n1) along the two cell vectors."""
        self._need()
        return self._shape

    @property
    def points(self):
        """Cartesian grid nodes, shape (n0, n1, 2) (length)."""
        self._need()
        n0, n1 = self._shape
        f0, f1 = np.meshgrid((np.arange(n0) + 0.5) / n0, (np.arange(n1) + 0.5) / n1,
                             indexing="ij")
        return np.stack([f0, f1], -1) @ self._H.T

    @property
    def velocity(self):
        """Coarse-grained velocity, shape (n0, n1, 2) (length / time)."""
        self._need()
        return self._v.copy()

    @property
    def density(self):
        """Coarse-grained mass density, shape (n0, n1) (mass / length^2)."""
        self._need()
        return self._rho.copy()

    @property
    def velocity_gradient(self):
        """d_b v_a, shape (n0, n1, 2, 2) with [..., a, b] (1 / time)."""
        self._need()
        return self._grad.copy()

    @property
    def vorticity(self):
        """omega = d_x v_y - d_y v_x, shape (n0, n1) (1 / time)."""
        self._need()
        return self._omega.copy()

    def at(self, positions):
        """Vorticity at ``positions`` (N, 2): value of the nearest grid node (e.g. to
        colour the discs by it)."""
        self._need()
        from ..cell import Cell
        frac = Cell(self._H).fractional(np.asarray(positions, float)[:, :2])
        frac -= np.floor(frac)
        idx = np.floor(frac * np.array(self._shape)).astype(int) % np.array(self._shape)
        return self._omega[idx[:, 0], idx[:, 1]]


class Clusters:
    """Clusters of a binarised periodic field (returned by :func:`vortex_clusters`).

    Attributes (arrays over the K clusters kept)
    ----------
    sign : ndarray of int, shape (K,)
        +1 for field > threshold, -1 for field < -threshold.
    size : ndarray of int, shape (K,)
        Number of grid cells.
    area : ndarray, shape (K,)
        Area (length^2).
    centroid : ndarray, shape (K, 2)
        Cartesian centroid wrapped into the cell (length).
    a, b : ndarray, shape (K,)
        Semi-major and semi-minor axes of the ellipse with the same second central
        moments (length); for a uniform ellipse they are its own semi-axes.
    aspect : ndarray, shape (K,)
        a / b >= 1.
    angle : ndarray, shape (K,)
        Direction of the major axis, counterclockwise from x, in [0, pi) (rad).
    percolating : ndarray of bool, shape (K,)
        The cluster spans the whole periodic cell along a cell vector (its moments are
        then not meaningful).
    labels : ndarray of int, shape (n0, n1)
        Cluster index + 1 of every grid cell (0: none); only kept clusters.
    threshold : float
        The threshold used.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def __len__(self):
        return len(self.sign)

    def select(self, sign: int, include_percolating: bool = False):
        """Boolean mask (K,) of the clusters of ``sign`` (+1 / -1)."""
        m = self.sign == sign
        return m if include_percolating else m & ~self.percolating


def _find(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


def _periodic_label(mask):
    """4-connected labels of a boolean grid with periodic edges (0 = background)."""
    from scipy import ndimage
    lab, n = ndimage.label(mask)
    parent = np.arange(n + 1)
    for a, b in ((lab[0, :], lab[-1, :]), (lab[:, 0], lab[:, -1])):
        for x, y in zip(a[(a > 0) & (b > 0)], b[(a > 0) & (b > 0)]):
            rx, ry = _find(parent, x), _find(parent, y)
            if rx != ry:
                parent[max(rx, ry)] = min(rx, ry)
    root = np.array([_find(parent, k) for k in range(n + 1)])
    uniq, lab2 = np.unique(root[lab], return_inverse=True)
    lab2 = lab2.reshape(lab.shape)
    if uniq[0] != 0:                                 # no background at all
        lab2 = lab2 + 1
    return lab2, int(lab2.max())


def _unwrap(idx, n):
    """Unwrap periodic indices (M,) of one cluster: cut the circle at its largest gap.
    Returns (unwrapped indices, spans the whole circle)."""
    occ = np.zeros(n, bool)
    occ[idx] = True
    if occ.all():
        return idx.astype(float), True
    if not (occ[0] and occ[-1]):
        return idx.astype(float), False
    empty = np.flatnonzero(~occ)
    # the largest run of empty cells; the cluster starts after it
    runs = np.split(empty, np.flatnonzero(np.diff(empty) != 1) + 1)
    last = max(runs, key=len)[-1]
    return np.where(idx > last, idx - n, idx).astype(float), False


def vortex_clusters(field, threshold: float, cell=None, min_size: int = 1,
                    signs=(1, -1)) -> Clusters:
    """Clusters of ``field > threshold`` and ``field < -threshold`` on a periodic grid.

    Parameters
    ----------
    field : array_like, shape (n0, n1)
        E.g. :attr:`VelocityField.vorticity`, indexed along the two cell vectors.
    threshold : float
        omega_th >= 0 (units of the field).
    cell : ase.Atoms, chiralgran.Cell or (2, 2) array, optional
        The cell the grid covers (columns = cell vectors for an array); default a unit
        square per grid cell (lengths in grid cells).
    min_size : int
        Drop clusters of fewer grid cells.
    signs : tuple of int
        Which binarisations to label (+1, -1).

    Returns
    -------
    Clusters
    """
    from ..cell import Cell
    f = np.asarray(field, float)
    if f.ndim != 2 or min(f.shape) < 2:
        raise ValueError(f"field must be a 2D grid, got shape {f.shape}")
    if not (np.isfinite(threshold) and threshold >= 0):
        raise ValueError(f"threshold must be >= 0, got {threshold!r}")
    n0, n1 = f.shape
    if cell is None:
        H = np.diag([float(n0), float(n1)])
    elif isinstance(cell, Cell):
        H = cell.matrix
    elif hasattr(cell, "cell"):
        H = Cell.from_atoms(cell).matrix
    else:
        H = np.asarray(cell, float).reshape(2, 2)
    pix = H @ np.diag([1.0 / n0 ** 2, 1.0 / n1 ** 2]) @ H.T / 12.0   # own moment of a cell
    cell_area = abs(np.linalg.det(H)) / (n0 * n1)
    rows = []
    labels = np.zeros(f.shape, int)
    for sgn in signs:
        mask = (f > threshold) if sgn > 0 else (f < -threshold)
        lab, nlab = _periodic_label(mask)
        if nlab == 0:
            continue
        order = np.argsort(lab, axis=None, kind="stable")
        flat = lab.ravel()[order]
        bounds = np.searchsorted(flat, np.arange(1, nlab + 2))
        for k in range(nlab):
            sel = order[bounds[k]:bounds[k + 1]]
            if len(sel) < min_size:
                continue
            i0, i1 = np.unravel_index(sel, f.shape)
            u0, p0 = _unwrap(i0, n0)
            u1, p1 = _unwrap(i1, n1)
            fr = np.column_stack([(u0 + 0.5) / n0, (u1 + 0.5) / n1])
            r = fr @ H.T
            c = r.mean(0)
            d = r - c
            M = d.T @ d / len(sel) + pix
            lam, vec = np.linalg.eigh(M)
            lam = np.clip(lam, 0.0, None)
            a, b = 2 * np.sqrt(lam[1]), 2 * np.sqrt(lam[0])
            cf = np.linalg.solve(H, c)
            rows.append((sgn, len(sel), len(sel) * cell_area, (cf - np.floor(cf)) @ H.T, a, b,
                         np.arctan2(vec[1, 1], vec[0, 1]) % np.pi, p0 or p1))
            labels.ravel()[sel] = len(rows)
    if rows:
        sgn, size, area, cen, a, b, ang, perc = zip(*rows)
    else:
        sgn = size = area = a = b = ang = perc = ()
        cen = np.zeros((0, 2))
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        aspect = a / b
    return Clusters(sign=np.asarray(sgn, int), size=np.asarray(size, int),
                    area=np.asarray(area, float), centroid=np.asarray(cen, float).reshape(-1, 2),
                    a=a, b=b, aspect=aspect, angle=np.asarray(ang, float),
                    percolating=np.asarray(perc, bool), labels=labels,
                    threshold=float(threshold))
