"""Force chains: the strong contact network, its orientation, and its deflection from the
compression axis (paper "Dynamic force chain deflection", Fig. 4h-j).

A force chain contact is a closed contact whose normal force exceeds the mean normal
force (the strong network).  Its orientation is the axial angle of the contact normal,
theta in [0, pi), counterclockwise from x.  The chain direction of a snapshot is the major
principal axis of the fabric tensor <n n^T> of the strong contacts (the mean of axial
angles); its deflection is the angle from the compression axis, in (-pi/2, pi/2],
counterclockwise positive.

Under simple shear u_x = gamma y (gamma > 0) the compression axis of the strain rate is
at 3 pi / 4 (:func:`compression_axis`).  The odd modulus rotates the stress response to
the pure-shear part e3 of that strain: the stress is C33 s3 + C23 s2 per unit e3, whose
principal axes are turned by -arctan(C23 / C33) / 2, i.e. clockwise by arctan(Ko/G)/2 for
Ko > 0 with Ke = 0 and G1 = G2 = G (:func:`predicted_deflection`).
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "ForceChains",
    "axial_difference",
    "bond_angles",
    "compression_axis",
    "fabric_tensor",
    "orientation_histogram",
    "predicted_deflection",
    "principal_angle",
    "stress_compression_axis",
    "strong_contacts",
]


def bond_angles(rij):
    """Axial angles of bond vectors ``rij`` (M, 2) in [0, pi) (rad)."""
    r = np.asarray(rij, float)
    return np.arctan2(r[:, 1], r[:, 0]) % np.pi


def axial_difference(a, b):
    """a - b for axial angles, wrapped into (-pi/2, pi/2] (rad)."""
    d = (np.asarray(a, float) - np.asarray(b, float) + np.pi / 2) % np.pi - np.pi / 2
    return np.where(d == -np.pi / 2, np.pi / 2, d)


def strong_contacts(fn, threshold=None):
    """Mask (M,) of contacts with normal force above ``threshold`` (default: the mean of
    the compressive normal forces ``fn > 0``)."""
    f = np.asarray(fn, float)
    if threshold is None:
        pos = f[f > 0]
        threshold = pos.mean() if len(pos) else 0.0
    return f > threshold


def fabric_tensor(rij, weights=None):
    """Fabric tensor sum_c w_c n_c n_c^T / sum_c w_c of the unit normals of ``rij``,
    shape (2, 2).

    n_a n_b = r_a r_b / |r|^2, summed as three dot products (cheaper than normalising
    every bond and an einsum; the same tensor to round-off)."""
    r = np.asarray(rij, float).reshape(-1, 2)
    if len(r) == 0:
        return np.full((2, 2), np.nan)
    x, y = r[:, 0], r[:, 1]
    q = x * x + y * y
    if weights is None:
        total = float(len(r))
        wq = np.divide(1.0, q)
    else:
        w = np.asarray(weights, float)
        total = w.sum()
        if total == 0:
            return np.full((2, 2), np.nan)
        wq = w / q
    wx = wq * x
    xx, xy, yy = wx @ x, wx @ y, (wq * y) @ y
    return np.array([[xx, xy], [xy, yy]]) / total


def principal_angle(tensor):
    """Axial angle of the major principal axis of a symmetric 2x2 ``tensor``, in [0, pi)."""
    T = np.asarray(tensor, float)
    return 0.5 * np.arctan2(T[0, 1] + T[1, 0], T[0, 0] - T[1, 1]) % np.pi


def compression_axis(velocity_gradient):
    """Axial angle in [0, pi) of the most compressive eigenvector of the strain rate
    sym(L) of the velocity gradient L[a, b] = d_b v_a (2, 2)."""
    L = np.asarray(velocity_gradient, float)
    D = 0.5 * (L + L.T)
    return (principal_angle(D) + np.pi / 2) % np.pi


def stress_compression_axis(sigma):
    """Axial angle in [0, pi) of the most compressive principal axis of a stress
    ``sigma`` (2, 2) (tension-positive, e.g. ``StressAverage.mean``)."""
    return (principal_angle(0.5 * (np.asarray(sigma, float) + np.asarray(sigma, float).T))
            + np.pi / 2) % np.pi


def orientation_histogram(angles, bins: int = 36, reference: float = 0.0, weights=None):
    """Probability density of axial angles relative to ``reference``.

    Returns
    -------
    centres : ndarray, shape (bins,)
        Bin centres in (-pi/2, pi/2] (rad).
    density : ndarray, shape (bins,)
        Normalised to integrate to 1 over the half circle (1/rad).
    """
    d = axial_difference(angles, reference)
    edges = np.linspace(-np.pi / 2, np.pi / 2, bins + 1)
    h, _ = np.histogram(d, edges, weights=weights, density=True)
    return 0.5 * (edges[1:] + edges[:-1]), h


def predicted_deflection(C=None, Ko=None, G=None):
    """Deflection of the stress axes under simple shear by the odd modulus (rad,
    counterclockwise positive).

    Either the 4x4 tensor ``C`` (SM basis; uses the response C23 s2 + C33 s3 to e3:
    -arctan(C23 / C33) / 2), or ``Ko`` and ``G``: -arctan(Ko / G) / 2, the paper's
    clockwise angle arctan(Ko/G)/2.
    """
    if C is not None:
        C = np.asarray(C, float)
        return -0.5 * np.arctan2(C[2, 3], C[3, 3])
    if Ko is None or G is None:
        raise ValueError("give the tensor C, or Ko and G")
    return -0.5 * np.arctan(np.asarray(Ko, float) / np.asarray(G, float))


class ForceChains:
    """Strong-contact network of one snapshot (freud style: ``compute`` returns self).

    Parameters
    ----------
    axis : float
        Compression axis (axial angle, rad) that deflections are measured from; default
        3 pi / 4, that of simple shear u_x = gamma y with gamma > 0.
    threshold : float, optional
        Normal-force threshold; default the mean normal force of the snapshot.
    """

    def __init__(self, axis: float = 0.75 * np.pi, threshold: float | None = None):
        self.axis = float(axis)
        self.threshold = threshold
        self._mask = None

    def compute(self, contacts):
        """Analyse ``contacts`` (``DrivenDynamics.contacts()`` or anything with ``rij``
        (M, 2) and ``fn`` (M,)); returns self."""
        rij = np.asarray(contacts.rij, float).reshape(-1, 2)
        fn = np.asarray(contacts.fn, float)
        self._mask = strong_contacts(fn, self.threshold)
        self._rij, self._fn = rij, fn
        # rij of the strong contacts (take: the rows of rij[mask], without the cost of a
        # boolean row index) and their fabric, computed once on first use
        self._strong_rij = rij.take(np.flatnonzero(self._mask), axis=0)
        self._fabric = None
        return self

    def _need(self):
        if self._mask is None:
            raise RuntimeError("call compute() first")

    @property
    def strong(self):
        """Mask (M,) of the force-chain contacts."""
        self._need()
        return self._mask.copy()

    @property
    def angles(self):
        """Axial angles of the force-chain contacts in [0, pi) (rad)."""
        self._need()
        return bond_angles(self._strong_rij)

    @property
    def deflections(self):
        """Angles of the force-chain contacts from the compression axis, (-pi/2, pi/2]."""
        return axial_difference(self.angles, self.axis)

    @property
    def fabric(self):
        """Fabric tensor of the force-chain contacts (2, 2)."""
        self._need()
        if self._fabric is None:
            self._fabric = fabric_tensor(self._strong_rij)
        return self._fabric.copy()

    @property
    def anisotropy(self):
        """Difference of the principal values of the strong fabric (0 isotropic, 1 all
        parallel)."""
        ev = np.linalg.eigvalsh(self.fabric)
        return float(ev[1] - ev[0])

    @property
    def angle(self):
        """Chain direction: major axis of the strong fabric, in [0, pi) (rad)."""
        return float(principal_angle(self.fabric))

    @property
    def deflection(self):
        """Chain direction minus the compression axis, in (-pi/2, pi/2] (rad)."""
        return float(axial_difference(self.angle, self.axis))
