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
    """Cloud-in-cell deposit of ``weights`` (N, k) at fractional positions onto a
    periodic grid ``shape`` whose nodes sit at (i + 1/2) / n; returns (n0, n1, k)."""
    n0, n1 = shape
    g = frac * np.array([n0, n1]) - 0.5
    i0 = np.floor(g).astype(int)
    t = g - i0
    w = np.asarray(weights, float)
    out = np.zeros((w.shape[1], n0 * n1))
    for d0 in (0, 1):
        for d1 in (0, 1):
            f = (t[:, 0] if d0 else 1 - t[:, 0]) * (t[:, 1] if d1 else 1 - t[:, 1])
            flat = ((i0[:, 0] + d0) % n0) * n1 + (i0[:, 1] + d1) % n1
            for c in range(w.shape[1]):
                out[c] += np.bincount(flat, weights=f * w[:, c], minlength=n0 * n1)
    return np.moveaxis(out.reshape(-1, n0, n1), 0, -1)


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


def _periodic_label(mask):
    """4-connected labels of a boolean grid with periodic edges (0 = background)."""
    from scipy import ndimage
    lab, n = ndimage.label(mask)
    if n == 0:
        return lab, 0
    a = np.concatenate([lab[0, :], lab[:, 0]])
    b = np.concatenate([lab[-1, :], lab[:, -1]])
    e = (a > 0) & (b > 0)
    a, b = a[e], b[e]
    root = np.arange(n + 1)
    while True:                          # union of the labels touching across the edges
        m = np.minimum(root[a], root[b])
        new = root.copy()
        np.minimum.at(new, root[a], m)
        np.minimum.at(new, root[b], m)
        new = new[new]
        if np.array_equal(new, root):
            break
        root = new
    uniq, comp = np.unique(root, return_inverse=True)      # uniq[0] = 0 (background)
    return comp[lab], len(uniq) - 1


def _cluster_moments(lab, nlab, H):
    """Per-cluster size, centroid (fractional), unwrapped second moments (cartesian) and
    a flag for clusters that span the periodic cell, vectorised over the clusters."""
    n0, n1 = lab.shape
    flat = np.flatnonzero(lab)
    L = lab.ravel()[flat] - 1
    idx = np.unravel_index(flat, lab.shape)
    size = np.bincount(L, minlength=nlab)
    span = np.zeros(nlab, bool)
    un = []
    for k, n in enumerate((n0, n1)):
        i = idx[k]
        th = 2 * np.pi * (i + 0.5) / n
        c = np.arctan2(np.bincount(L, np.sin(th), nlab), np.bincount(L, np.cos(th), nlab))
        c = c / (2 * np.pi) * n - 0.5                        # circular centre (cell index)
        u = (i - c[L] + n / 2) % n - n / 2                   # offset from it, |u| <= n/2
        occupied = np.bincount(np.unique(L * n + i) // n, minlength=nlab)
        far = np.zeros(nlab)
        np.maximum.at(far, L, np.abs(u))
        span |= (occupied == n) | (far >= n / 2 - 1)
        un.append((c[L] + u + 0.5) / n)                      # unwrapped fractional coordinate
    r = np.column_stack(un) @ H.T
    mean = np.column_stack([np.bincount(L, r[:, a], nlab) for a in (0, 1)]) / size[:, None]
    d = r - mean[L]
    M = np.empty((nlab, 2, 2))
    M[:, 0, 0] = np.bincount(L, d[:, 0] ** 2, nlab)
    M[:, 0, 1] = M[:, 1, 0] = np.bincount(L, d[:, 0] * d[:, 1], nlab)
    M[:, 1, 1] = np.bincount(L, d[:, 1] ** 2, nlab)
    M /= size[:, None, None]
    return size, mean, M, span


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
    labels = np.zeros(f.shape, int)
    cols = {k: [] for k in ("sign", "size", "centroid", "M", "span")}
    nkept = 0
    for sgn in signs:
        mask = (f > threshold) if sgn > 0 else (f < -threshold)
        lab, nlab = _periodic_label(mask)
        if nlab == 0:
            continue
        size, mean, M, span = _cluster_moments(lab, nlab, H)
        keep = size >= min_size
        new = np.zeros(nlab + 1, int)
        new[1:][keep] = nkept + 1 + np.arange(keep.sum())
        labels = np.where(lab > 0, new[lab], labels)
        nkept += int(keep.sum())
        cols["sign"].append(np.full(keep.sum(), sgn))
        cols["size"].append(size[keep])
        cols["centroid"].append(mean[keep])
        cols["M"].append(M[keep] + pix)
        cols["span"].append(span[keep])
    if nkept:
        sgn, size, cen, M, perc = (np.concatenate(cols[k]) for k in
                                   ("sign", "size", "centroid", "M", "span"))
    else:
        sgn, size, perc = np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool)
        cen, M = np.zeros((0, 2)), np.zeros((0, 2, 2))
    lam, vec = np.linalg.eigh(M) if len(M) else (np.zeros((0, 2)), np.zeros((0, 2, 2)))
    lam = np.clip(lam, 0.0, None)
    a, b = 2 * np.sqrt(lam[:, 1]), 2 * np.sqrt(lam[:, 0])
    ang = np.arctan2(vec[:, 1, 1], vec[:, 0, 1]) % np.pi
    cf = cen @ np.linalg.inv(H).T
    cen = (cf - np.floor(cf)) @ H.T
    area = size * cell_area
    with np.errstate(invalid="ignore", divide="ignore"):
        aspect = a / b
    return Clusters(sign=np.asarray(sgn, int), size=np.asarray(size, int),
                    area=np.asarray(area, float), centroid=np.asarray(cen, float).reshape(-1, 2),
                    a=a, b=b, aspect=aspect, angle=np.asarray(ang, float),
                    percolating=np.asarray(perc, bool), labels=labels,
                    threshold=float(threshold))
