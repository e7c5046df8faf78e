"""Crystals with defects: polycrystals, a circular grain, a dislocation dipole.

Each builder starts from perfect triangular lattices of equal discs at packing fraction
``phi`` (nearest-neighbour spacing :func:`~chiralgran.build.lattice_spacing`), cuts and
joins them, removes one disc of every pair closer than ``min_distance`` lattice spacings
across an interface, rescales the cell so that the packing fraction is exactly ``phi``, and
removes the remaining overlaps with the frictionless FIRE relaxation
:func:`~chiralgran.build.relax` (deepest overlap below ``max_overlap`` radii).  The atoms
carry what was built in ``atoms.info`` (grain seeds and orientations, Burgers vectors,
core positions), and the packing is deterministic for given arguments.
"""
from __future__ import annotations

import math

import numpy as np

from ..checks import check_positive
from ..defaults import DENSITY, RADIUS
from .lattice import discs, lattice_spacing
from .relax import relax

__all__ = ["circular_grain", "commensurate_rotation", "dislocation_dipole", "max_lattice_phi",
           "polycrystal"]

_SQ3 = math.sqrt(3.0)


def max_lattice_phi(max_overlap=0.05):
    """Largest packing fraction at which a perfect triangular lattice of equal discs has
    overlaps below ``max_overlap`` radii: spacing a = (2 - max_overlap) R, phi =
    2 pi / (sqrt 3 (2 - max_overlap)^2) (0.954 for the default 5 %)."""
    return 2.0 * math.pi / (_SQ3 * (2.0 - float(max_overlap)) ** 2)


def _check_phi(phi, max_overlap):
    phi = float(phi)
    top = max_lattice_phi(max_overlap)
    if not (np.isfinite(phi) and 0.0 < phi <= top):
        raise ValueError(f"phi must be in (0, {top:.4f}]: above it a triangular lattice of "
                         f"equal discs overlaps by more than max_overlap = {max_overlap:g} "
                         f"radii; got phi = {phi!r}")
    return phi


def _check_angle(name, value):
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be a finite angle in degrees, got {value!r}")
    return v


def _lattice_points(a, theta, centre, extent, offset=(0.0, 0.0)):
    """Sites of a triangular lattice (spacing a, bond at angle theta rad from x, through
    ``centre + offset``) within a distance ``extent`` of ``centre``; shape (M, 2)."""
    e1 = a * np.array([math.cos(theta), math.sin(theta)])
    e2 = a * np.array([math.cos(theta + math.pi / 3), math.sin(theta + math.pi / 3)])
    k = math.ceil(extent / (a * _SQ3 / 2)) + 2
    i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
    p = i.reshape(-1, 1) * e1 + j.reshape(-1, 1) * e2 + np.asarray(offset, float)
    keep = np.einsum("ij,ij->i", p, p) <= extent ** 2
    return p[keep] + np.asarray(centre, float)


def _remove_close_pairs(pos, label, box, dmin):
    """Drop one disc of every pair of different ``label`` closer than ``dmin`` (periodic
    box (Lx, Ly)); the disc dropped is the one with more close partners (ties: the
    higher label).  Returns the kept mask."""
    from scipy.spatial import cKDTree

    p = np.mod(pos, box)
    tree = cKDTree(p, boxsize=box)
    pairs = tree.query_pairs(dmin, output_type="ndarray")
    keep = np.ones(len(pos), bool)
    if len(pairs) == 0:
        return keep
    pairs = pairs[label[pairs[:, 0]] != label[pairs[:, 1]]]
    cnt = np.bincount(pairs.ravel(), minlength=len(pos))
    # deterministic greedy: most-crowded discs first
    order = np.lexsort((-label[pairs].max(1), -cnt[pairs].max(1)))
    for a, b in pairs[order]:
        if keep[a] and keep[b]:
            drop = a if (cnt[a], label[a]) > (cnt[b], label[b]) else b
            keep[drop] = False
    return keep


#: FIRE force criterion of the builders (kn = 1 units): a converged relaxation, 1 % of the
#: contact force of a lattice at phi = 0.92, so that the preparation is a well-defined
#: local minimum of the frictionless energy rather than wherever FIRE stopped
RELAX_FMAX = 1e-4


def _finish(pos, box, phi, radius, density, max_overlap, relax_steps, fmax):
    """Discs at ``pos`` in a rescaled periodic box at packing fraction phi, relaxed."""
    fmax = RELAX_FMAX * radius if fmax is None else fmax
    n = len(pos)
    area = n * math.pi * radius ** 2 / phi
    s = math.sqrt(area / (box[0] * box[1]))
    box = np.asarray(box, float) * s
    atoms = discs(np.mod(pos * s, box), radius, tuple(box), density=density)
    relax(atoms, max_overlap=max_overlap, steps=relax_steps, fmax=fmax)
    return atoms, s


def polycrystal(n, phi, grains, radius=RADIUS, seed=None, density=DENSITY, min_distance=0.75,
                max_overlap=0.05, relax_steps=20000, fmax=None):
    """About ``n`` discs in a square periodic cell, ``grains`` Voronoi grains of the
    triangular lattice with random orientations.

    Parameters
    ----------
    n : int
        Target number of discs (the result differs by the discs removed at the grain
        boundaries, typically a few per cent).
    phi : float
        Packing fraction, in (0, :func:`max_lattice_phi`].
    grains : int
        Number of grains (>= 1); seeds uniform in the cell, orientations uniform in
        [0, 60) degrees, lattice offsets uniform.
    radius, density : float
        Disc radius (length) and areal density.
    seed : int or numpy.random.Generator, optional
        Random state; the packing is deterministic for a given seed.
    min_distance : float
        Across a grain boundary, one disc of every pair closer than ``min_distance``
        lattice spacings is removed before the relaxation (preparation parameter).
    max_overlap, relax_steps, fmax
        Passed to :func:`~chiralgran.build.relax`: the deepest overlap must end below
        ``max_overlap`` radii (a ValueError gives the overlap reached otherwise: the
        relaxed grain boundaries of a dense packing overlap more, docs/validation.md,
        "Crystals with defects"); FIRE steps; FIRE force criterion (default
        :data:`RELAX_FMAX`, a converged relaxation).

    Returns
    -------
    ase.Atoms
        ``atoms.info``: ``grain_seeds`` (grains, 2) and ``grain_angles`` (degrees) in the
        final cell, ``phi``, ``lattice_spacing``.
    """
    n = int(n)
    grains = int(grains)
    if grains < 1:
        raise ValueError(f"grains must be >= 1, got {grains}")
    if n < 7 * grains:
        raise ValueError(f"n = {n} is too few discs for {grains} grains: pass n >= 7 * grains "
                         "(a grain needs at least a disc and its six neighbours)")
    phi = _check_phi(phi, max_overlap)
    check_positive("radius", radius, allow_zero=False)
    check_positive("min_distance", min_distance, allow_zero=False)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    a = lattice_spacing(phi, radius)
    L = math.sqrt(n * math.pi * radius ** 2 / phi)
    box = np.array([L, L])
    seeds = rng.uniform(0.0, L, size=(grains, 2))
    angles = rng.uniform(0.0, 60.0, size=grains)
    offsets = rng.uniform(0.0, 1.0, size=(grains, 2))
    pos, lab = [], []
    shifts = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)], float) * L
    for g in range(grains):
        th = math.radians(angles[g])
        e1 = a * np.array([math.cos(th), math.sin(th)])
        e2 = a * np.array([math.cos(th + math.pi / 3), math.sin(th + math.pi / 3)])
        p = _lattice_points(a, th, seeds[g], L / math.sqrt(2.0) + a,
                            offsets[g, 0] * e1 + offsets[g, 1] * e2)
        d = p - seeds[g]
        own = np.einsum("ij,ij->i", d, d)
        # p belongs to grain g if no other seed image (nor another image of its own seed)
        # is closer than its own seed
        best = np.full(len(p), np.inf)
        for k in range(grains):
            for sh in shifts:
                if k == g and not sh.any():
                    continue
                q = p - seeds[k] - sh
                best = np.minimum(best, np.einsum("ij,ij->i", q, q))
        mine = own < best
        pos.append(p[mine])
        lab.append(np.full(int(mine.sum()), g))
    pos = np.concatenate(pos)
    lab = np.concatenate(lab)
    keep = _remove_close_pairs(pos, lab, box, min_distance * a)
    atoms, s = _finish(pos[keep], box, phi, radius, density, max_overlap, relax_steps, fmax)
    atoms.info.update(grain_seeds=seeds * s, grain_angles=angles, phi=phi,
                      lattice_spacing=a, builder="polycrystal")
    atoms.set_array("grain", lab[keep].astype(int))
    return atoms


def circular_grain(nx, ny, phi, grain_radius, misorientation, radius=RADIUS, density=DENSITY,
                   min_distance=0.75, max_overlap=0.05, relax_steps=20000, fmax=None):
    """A circular grain rotated by ``misorientation`` inside a periodic crystal (Fig. 4c).

    Parameters
    ----------
    nx, ny : int
        Size of the host lattice as in :func:`~chiralgran.build.triangular_lattice`
        (bonds along x; ``ny`` even).
    phi : float
        Packing fraction, in (0, :func:`max_lattice_phi`].
    grain_radius : float
        Radius of the grain (length); at most half the shorter cell side minus two
        lattice spacings.
    misorientation : float
        Rotation of the grain relative to the host (degrees, counterclockwise positive);
        its sign sets the sign of the Burgers vectors of the boundary's dislocations.
    radius, density, min_distance, max_overlap, relax_steps, fmax
        As in :func:`polycrystal`.

    Returns
    -------
    ase.Atoms
        ``arrays['grain']`` is 1 inside the grain, 0 outside; ``atoms.info``:
        ``grain_centre``, ``grain_radius`` (in the final cell), ``misorientation``.
    """
    from .lattice import triangular_lattice

    phi = _check_phi(phi, max_overlap)
    mis = _check_angle("misorientation", misorientation)
    grain_radius = check_positive("grain_radius", grain_radius, allow_zero=False)
    host = triangular_lattice(nx, ny, phi, radius=radius)
    box = np.diag(host.cell.array)[:2].copy()
    a = lattice_spacing(phi, radius)
    top = 0.5 * float(box.min()) - 2.0 * a
    if grain_radius > top:
        raise ValueError(f"grain_radius = {grain_radius:g} does not fit the cell "
                         f"{box[0]:.4g} x {box[1]:.4g}: pass grain_radius <= {top:.4g} (half "
                         "the shorter side minus two lattice spacings) or a larger nx, ny")
    c = 0.5 * box
    p = host.positions[:, :2]
    inside = np.linalg.norm(p - c, axis=1) < grain_radius
    # the grain: the host lattice rotated about the host site nearest the centre
    pivot = p[np.argmin(np.linalg.norm(p - c, axis=1))]
    th = math.radians(mis)
    q = _lattice_points(a, th, pivot, grain_radius + a)
    q = q[np.linalg.norm(q - c, axis=1) < grain_radius]
    pos = np.concatenate([p[~inside], q])
    lab = np.concatenate([np.zeros(int((~inside).sum()), int), np.ones(len(q), int)])
    keep = _remove_close_pairs(pos, lab, box, min_distance * a)
    atoms, s = _finish(pos[keep], box, phi, radius, density, max_overlap, relax_steps, fmax)
    atoms.set_array("grain", lab[keep])
    atoms.info.update(grain_centre=c * s, grain_radius=grain_radius * s, misorientation=mis,
                      phi=phi, lattice_spacing=a, builder="circular_grain")
    return atoms


def commensurate_rotation(angle, tol=0.5, max_index=12):
    """Smallest lattice vector u = m a1 + n a2 of the triangular lattice (a1 = (1, 0),
    a2 = (1/2, sqrt 3 / 2)) such that, after rotating the lattice to put u along x, a
    bond lies at ``angle`` (degrees, mod 60) within ``tol`` degrees.

    The rotated lattice is periodic in a rectangular cell |u| k1 x sqrt(3) |u| k2
    (2 (m^2 + m n + n^2) discs per k1 = k2 = 1 cell).

    Returns
    -------
    (m, n, bond_angle)
        Integers m > 0, n >= 0 and the bond angle achieved (degrees, in [0, 60)).
    """
    angle = _check_angle("angle", angle)
    want = angle % 60.0
    best = None
    for m in range(1, max_index + 1):
        for n in range(max_index + 1):
            if math.gcd(m, n) != 1:
                continue
            alpha = math.degrees(math.atan2(n * _SQ3 / 2, m + n / 2))
            got = (-alpha) % 60.0
            err = abs((got - want + 30.0) % 60.0 - 30.0)
            if err <= tol:
                size = m * m + m * n + n * n
                if best is None or size < best[0]:
                    best = (size, m, n, got)
    if best is None:
        raise ValueError(f"no periodic lattice orientation within tol = {tol:g} degrees of "
                         f"{angle:g} for indices up to {max_index}: pass a larger tol or "
                         "max_index")
    return best[1], best[2], best[3]


def _dipole_cell(nx, ny, a, m, n, built):
    """Sites of the triangular lattice rotated so that u = m a1 + n a2 lies along x, in a
    periodic cell with about ``ny`` rows parallel to the bond at ``built`` degrees, each
    of ``nx`` sites: the second cell vector is nx a along that bond (so that the glide
    rows close on themselves after nx spacings) and the first is along x; for a bond
    within 6 degrees of x the cell is rectangular (nx a along x, ny rows).  Returns
    (positions (N, 2), H (2, 2), columns = cell vectors, reduced to |tilt| <= 1/2)."""
    from ..cell import Cell

    ux, uy = a * (m + n / 2), a * n * _SQ3 / 2
    lu = math.hypot(ux, uy)
    alpha = math.atan2(uy, ux)
    row = a * _SQ3 / 2
    th = math.radians(built)
    if abs(math.sin(th)) < 0.1:
        A1 = np.array([max(1, round(nx * a / lu)) * lu, 0.0])
        A2 = np.array([0.0, max(1, round(ny * row / (_SQ3 * lu))) * _SQ3 * lu])
    else:
        e = a * np.array([math.cos(th), math.sin(th)])
        e = -e if e[1] < 0 else e
        A1 = np.array([max(1, round(ny * row / (lu * abs(math.sin(th))))) * lu, 0.0])
        A2 = nx * e
    cell, _ = Cell(np.column_stack([A1, A2])).reduced()
    H = cell.matrix
    centre = 0.5 * (H[:, 0] + H[:, 1])
    p = _lattice_points(a, -alpha, centre, 0.5 * (np.linalg.norm(H[:, 0])
                                                   + np.linalg.norm(H[:, 1])) + 2 * a,
                        offset=(0.25 * a, 0.25 * a * _SQ3 / 2))
    f = cell.fractional(p)
    tol = 1e-9
    p = p[np.all((f >= -tol) & (f < 1 - tol), axis=1)]
    expect = round(cell.area / (a * row))
    if len(p) != expect:  # pragma: no cover - guards the construction
        raise RuntimeError(f"commensurate cell has {len(p)} sites, expected {expect}")
    return p, H


def _network_relax(pos, H, a, pbc=(True, True), maxiter=2000):
    """Relax ``pos`` (N, 2) as a network of harmonic springs of rest length ``a`` along
    the Delaunay bonds of the starting configuration (fixed topology, periodic cell H with
    columns = cell vectors): unlike the contact relaxation it also pulls stretched bonds
    back, so a displacement field that leaves a region in tension is relaxed too."""
    from scipy.optimize import minimize

    from ..analysis.order import _delaunay_bonds

    i, j, rij = _delaunay_bonds(pos, H, pbc)
    keep = i < j
    i, j, rij = i[keep], j[keep], rij[keep]
    shift = rij - (pos[j] - pos[i])                # fixed periodic image of every bond
    n = len(pos)

    def energy(x):
        p = x.reshape(n, 2)
        d = p[j] - p[i] + shift
        r = np.linalg.norm(d, axis=1)
        f = ((r - a) / r)[:, None] * d             # dE/d(d)
        g = np.zeros((n, 2))
        np.add.at(g, j, f)
        np.subtract.at(g, i, f)
        return 0.5 * float(((r - a) ** 2).sum()), g.ravel()

    res = minimize(energy, pos.ravel(), jac=True, method="L-BFGS-B",
                   options={"maxiter": maxiter, "gtol": 1e-10 * a})
    return res.x.reshape(n, 2)


def dislocation_dipole(nx, ny, phi, burgers_angle, separation=None, radius=RADIUS,
                       density=DENSITY, angle_tol=0.5, max_overlap=0.05, relax_steps=20000,
                       fmax=None):
    """A periodic crystal with one pair of edge dislocations of opposite Burgers vectors.

    The lattice is oriented so that a bond lies at ``burgers_angle`` to the drive axis x
    (the nearest orientation periodic along x, within ``angle_tol``); the cell's second
    vector runs along that bond, so that every glide row (a lattice row along b) closes
    on itself after one cell vector.  A strip one lattice spacing wide along b and
    ``separation`` long across it is removed between the two cores, the gap is closed
    with the angular part of the dipole's displacement field (summed over periodic
    images), the plastic strain of the strip is taken out of the cell (so that the
    packing fraction is ``phi`` and the crystal is not pre-sheared), the configuration is
    rotated to put the first cell vector back on x, relaxed as a network of harmonic
    bonds of the lattice spacing (so that no region is left in tension, where contacts
    would be open), and finally relaxed frictionlessly.  The two cores
    glide on rows half the cell's width apart: they never meet while gliding.

    Parameters
    ----------
    nx, ny : int
        Sites per glide row (the cell's length along b, in lattice spacings) and about
        the number of glide rows (rows parallel to b): about nx * ny discs.  For b along x
        this is :func:`~chiralgran.build.triangular_lattice` (nx, ny).  Between the cores
        the rows along b hold one site fewer than elsewhere, a strain of about
        +-1 / (2 nx) (``atoms.info['row_strain']``): keep it below the lattice's own
        compression (2 R - a) / a (0.7 % at phi = 0.92, so nx >~ 80 there), or the
        contacts between the cores open.
    phi : float
        Packing fraction, in (0, :func:`max_lattice_phi`].
    burgers_angle : float
        Angle of b (of the first dislocation) from x, degrees; the second has -b.
    separation : float, optional
        Distance between the cores across the glide rows (length); default half the
        cell's width across b (the farthest apart they can be).  Snapped so that both
        cores lie midway between rows.
    radius, density, max_overlap, relax_steps, fmax
        As in :func:`polycrystal` (a dislocation core in a lattice compressed beyond
        contact, phi > 0.907, overlaps by more than the lattice: 6.4 % at phi = 0.92).
    angle_tol : float
        Largest allowed difference between ``burgers_angle`` and the bond angle built
        (the final rotation adds up to a few tenths of a degree; the built angle is in
        ``atoms.info``).

    Returns
    -------
    ase.Atoms
        In a periodic cell with its first vector along x (possibly tilted).
        ``atoms.info``: ``burgers_angle`` (built, degrees), ``burgers_vectors`` (2, 2):
        b and -b, ``cores`` (2, 2): their core positions before the relaxation,
        ``separation`` (across b), ``row_strain`` (see ``nx``), ``glide_free_length``
        (how far a core glides along +-b before it passes within 3 spacings of the other
        core at rest, minimum image; capped at 4 x the cell length), ``lattice_spacing``,
        ``phi``, ``lattice_index``.
    """
    from ..cell import Cell

    phi = _check_phi(phi, max_overlap)
    ang = _check_angle("burgers_angle", burgers_angle)
    nx, ny = int(nx), int(ny)
    if nx < 8 or ny < 8:
        raise ValueError(f"nx and ny must be >= 8 for a dislocation dipole, got {nx}, {ny}")
    a = lattice_spacing(phi, radius)
    m, n, got = commensurate_rotation(ang, tol=angle_tol)
    built = got + 60.0 * round((ang - got) / 60.0)
    p, H = _dipole_cell(nx, ny, a, m, n, built)
    cell = Cell(H)
    bh = np.array([math.cos(math.radians(built)), math.sin(math.radians(built))])
    nh = np.array([-bh[1], bh[0]])
    row = a * _SQ3 / 2
    # width of the cell across b: area / (its translation along b)
    along = float(nx * a) if abs(bh[1]) >= 0.1 else float(np.linalg.norm(H[:, 0]))
    width = cell.area / along
    hmax = 0.5 * float(cell.widths.min()) - a     # the strip stays within minimum image
    hmax = min(hmax, width - 2 * a)
    if separation is None:
        h = min(0.5 * width, hmax)
    else:
        h = float(separation)
    if not np.isfinite(h) or h < 2 * a or h > hmax:
        raise ValueError(f"separation must be between {2 * a:.3g} and {hmax:.3g} (two lattice "
                         f"spacings; half the cell's width minus one), got {separation!r}")
    ref = p[np.argmin(np.linalg.norm(p - 0.5 * (H[:, 0] + H[:, 1]), axis=1))]
    # cores midway between rows (along nh) and midway between sites (along bh)
    nrows = max(1, round(h / row))
    h = nrows * row
    c1 = ref + (0.25 * a) * bh - (0.5 * row + (nrows // 2) * row) * nh
    c2 = c1 + h * nh
    # remove the strip |x'| < a/2, |y'| < h/2 (x' along b, y' along nh, from the midpoint)
    d = cell.minimum_image(p - 0.5 * (c1 + c2))
    strip = (np.abs(d @ bh) < 0.5 * a) & (np.abs(d @ nh) < 0.5 * h)
    p = p[~strip]
    # close the gap: u = -(b / 2 pi) (phi1 - phi2) bh, summed over periodic images
    u = np.zeros(len(p))
    K = 3
    for i in range(-K, K + 1):
        for j in range(-K, K + 1):
            sh = i * H[:, 0] + j * H[:, 1]
            for c, sgn in ((c1, 1.0), (c2, -1.0)):
                q = p - c - sh
                u += sgn * np.arctan2(q @ bh, -(q @ nh))
    p = p - (a / (2 * math.pi)) * u[:, None] * bh
    # how far a core glides before it comes within 3 spacings of the other (both at rest)
    sg = np.arange(0.0, 4.0 * float(np.linalg.norm(H, axis=0).max()), 0.25 * a)
    dd = np.concatenate([cell.minimum_image(c2 - c1 - sg[:, None] * bh),
                         cell.minimum_image(c2 - c1 + sg[:, None] * bh)])
    near = np.linalg.norm(dd, axis=1).reshape(2, -1).min(0) < 3 * a
    free = float(sg[np.argmax(near)]) if near.any() else float(sg[-1])
    # the removed strip (area a h) is a uniaxial plastic compression along b; take it out
    # of the cell, F = 1 - (a h / A) bh bh (the packing fraction is then phi again), and
    # rotate so that the first cell vector lies along x again (the drive axis)
    F = np.eye(2) - (a * h / cell.area) * np.outer(bh, bh)
    H2 = F @ H
    beta = math.atan2(H2[1, 0], H2[0, 0])
    Rb = np.array([[math.cos(beta), math.sin(beta)], [-math.sin(beta), math.cos(beta)]])
    M = Rb @ F
    H2 = Rb @ H2
    H2[1, 0] = 0.0
    built -= math.degrees(beta)
    bh = M @ bh
    bh /= np.linalg.norm(bh)
    cell2 = Cell(H2)
    q = _network_relax(cell2.wrap(p @ M.T), H2, a)
    atoms = discs(cell2.wrap(q), radius, H2.T, density=density)
    relax(atoms, max_overlap=max_overlap, steps=relax_steps,
          fmax=RELAX_FMAX * radius if fmax is None else fmax)
    b = a * bh
    # the core at c2 has +b (FS/RH circuit of chiralgran.analysis.Defects), the one at c1 -b
    atoms.info.update(burgers_angle=float(built), burgers_vectors=np.array([b, -b]),
                      cores=cell2.wrap(np.array([c2, c1]) @ M.T), lattice_spacing=a,
                      separation=h, glide_free_length=free, phi=phi,
                      row_strain=0.5 * a / along,
                      lattice_index=(m, n), builder="dislocation_dipole")
    return atoms
