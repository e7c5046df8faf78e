"""Builders of disc packings as ASE ``Atoms`` in the xy plane.

Per-atom data lives in ``atoms.arrays``: ``radii`` (length), ``angles`` (rad, accumulated,
counterclockwise positive), ``angular_velocities`` (rad/time); masses are
m = density * pi * R^2.  The cell is ``pbc = (True, True, False)`` with the third cell
vector of length 1 along z, so ``atoms.get_volume()`` is the 2D area.
"""
from __future__ import annotations

import numpy as np
from ase import Atoms

from ..cell import Cell
from ..checks import check_atoms, check_finite
from ..defaults import DENSITY, RADIUS

__all__ = ["discs", "triangular_lattice", "lattice_spacing", "lattice_scene"]


def _ase_cell(cell):
    """3x3 ASE cell (rows = vectors) from what ``ase.Atoms(cell=...)`` accepts for a cell
    in the xy plane: (Lx, Ly), (Lx, Ly, Lz), 6 cell parameters (a, b, c, alpha, beta,
    gamma) with alpha = beta = 90, a 2x2 or 3x3 matrix with the cell vectors as rows, an
    ase Cell, or a chiralgran Cell."""
    if isinstance(cell, Cell):
        return cell.to_ase()
    c = np.asarray(cell, dtype=float)
    out = np.zeros((3, 3))
    out[2, 2] = 1.0
    if c.shape == (2,):
        out[0, 0], out[1, 1] = c
    elif c.shape == (3,):
        out = np.diag(c)
    elif c.shape == (6,):
        from ase.geometry import cellpar_to_cell
        out = cellpar_to_cell(c)
    elif c.shape == (2, 2):
        out[:2, :2] = c          # rows = cell vectors, as in ASE
    elif c.shape == (3, 3):
        out = c.copy()
    else:
        raise ValueError(f"cell must be (Lx, Ly), (Lx, Ly, Lz), 6 cell parameters (a, b, c, "
                         f"alpha, beta, gamma), a 2x2 or 3x3 matrix with cell vectors as rows "
                         f"(ASE convention), or a chiralgran.Cell; got shape {c.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"cell contains NaN or inf: {np.asarray(cell).tolist()}; pass finite "
                         "cell lengths or vectors")
    if np.any(np.abs(out[:2, 2]) > 1e-12 * np.abs(out).max()) or \
            np.any(np.abs(out[2, :2]) > 1e-12 * np.abs(out).max()):
        raise ValueError("the cell must lie in the xy plane with the third vector along z "
                         "(cell parameters alpha = beta = 90); got "
                         f"{np.round(out, 12).tolist()}")
    out[:2, 2] = 0.0
    out[2, :2] = 0.0
    if out[2, 2] <= 0:
        out[2, 2] = 1.0
    return out


def discs(positions, radii, cell, pbc=(True, True, False), density: float = DENSITY) -> Atoms:
    """Discs at ``positions`` with ``radii`` in ``cell``.

    Parameters
    ----------
    positions : array_like, shape (N, 2) or (N, 3)
        Centres (length); z must be 0.
    radii : float or array_like, shape (N,)
        Radii R_i > 0 (length).
    cell : (Lx, Ly), (Lx, Ly, Lz), (a, b, c, alpha, beta, gamma), (2, 2) or (3, 3) array with
        cell vectors as rows (what ``ase.Atoms(cell=...)`` accepts), or Cell
    pbc : tuple of bool, shape (3,)
        Periodicity; z is never periodic.
    density : float
        Areal mass density; m_i = density * pi * R_i^2 (mass / length^2).

    Returns
    -------
    ase.Atoms
        With arrays ``radii``, ``angles`` (0), ``angular_velocities`` (0) and zero momenta.
    """
    p = check_finite("positions", positions)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"positions must have shape (N, 2) or (N, 3), got {p.shape}")
    n = len(p)
    pos = np.zeros((n, 3))
    pos[:, : p.shape[1]] = p
    r = np.broadcast_to(np.asarray(radii, dtype=float), (n,)).copy()
    if not density > 0 or not np.isfinite(density):
        raise ValueError(f"density must be finite and > 0, got {density!r}")
    pbc = tuple(bool(x) for x in pbc)
    if len(pbc) == 2:
        pbc = pbc + (False,)
    if pbc[2]:
        raise ValueError("chiralgran is two-dimensional: pbc must be (px, py, False)")
    atoms = Atoms(numbers=np.zeros(n, dtype=int), positions=pos, cell=_ase_cell(cell), pbc=pbc)
    atoms.set_array("radii", r)
    atoms.set_masses(density * np.pi * r**2)
    atoms.set_array("angles", np.zeros(n))
    atoms.set_array("angular_velocities", np.zeros(n))
    atoms.set_momenta(np.zeros((n, 3)))
    check_atoms(atoms)
    return atoms


def lattice_spacing(phi: float, radius: float = RADIUS) -> float:
    """Nearest-neighbour spacing of a triangular lattice of discs at packing fraction phi."""
    if not 0 < phi < 1:
        raise ValueError(f"packing fraction must be in (0, 1), got {phi!r}")
    return radius * np.sqrt(2 * np.pi / (np.sqrt(3) * phi))


def triangular_lattice(nx: int, ny: int, phi: float, radius: float = RADIUS,
                       density: float = DENSITY, angle: float = 0.0) -> Atoms:
    """Periodic triangular lattice of ``nx * ny`` equal discs.

    Parameters
    ----------
    nx, ny : int
        Discs per row and number of rows (``ny`` even so that the lattice is periodic).
    phi : float
        Packing fraction pi R^2 / (area per disc); phi > pi/(2 sqrt 3) = 0.9069 means
        overlapping neighbours (every disc has 6 contacts).
    radius, density : float
        Disc radius (length) and areal density.
    angle : float
        Orientation in degrees, a multiple of 30: 0 puts one family of nearest-neighbour
        bonds along x (the drive direction); 30 (or 90) puts one along y.

    Returns
    -------
    ase.Atoms
    """
    nx, ny = int(nx), int(ny)
    if nx < 1 or ny < 2 or ny % 2:
        raise ValueError(f"need nx >= 1 and an even ny >= 2 for a periodic triangular lattice, "
                         f"got nx={nx}, ny={ny}")
    a = lattice_spacing(phi, radius)
    h = a * np.sqrt(3) / 2
    rot = float(angle) % 60.0
    if np.isclose(rot, 0.0) or np.isclose(rot, 60.0):
        swap = False
    elif np.isclose(rot, 30.0):
        swap = True
    else:
        raise ValueError(f"angle must be a multiple of 30 degrees for a periodic lattice in a "
                         f"rectangular cell, got {angle!r}")
    j, i = np.divmod(np.arange(nx * ny), nx)
    x = (i + 0.5 * (j % 2) + 0.25) * a
    y = (j + 0.5) * h
    L = (nx * a, ny * h)
    if swap:
        x, y = y, x
        L = (L[1], L[0])
    return discs(np.column_stack([x, y]), radius, L, density=density)


def lattice_scene(nx: int = 16, ny: int = 16, phi: float = 0.92, eps: float = 0.6,
                  nthreads: int | None = None, **model) -> Atoms:
    """Triangular lattice (bonds along x) with a :class:`~chiralgran.ChiralGranular`
    calculator: the scene of the paper's Fig. 2-3 measurements.

    Parameters
    ----------
    nx, ny, phi : int, int, float
        As in :func:`triangular_lattice`.
    eps : float
        Chirality (default 0.6, the paper's).
    nthreads : int, optional
        OpenMP threads of the calculator.
    **model
        Any other :class:`~chiralgran.ChiralGranular` parameter (kn, kt, zeta_n, zeta_t,
        mu, zeta, zeta_r, rotational_drag, sense, truncation, skin); the defaults are
        :data:`chiralgran.defaults.MODEL`.

    Returns
    -------
    ase.Atoms
    """
    from ..calculator import ChiralGranular

    atoms = triangular_lattice(nx, ny, phi=phi)
    atoms.calc = ChiralGranular(eps=eps, nthreads=nthreads, **model)
    return atoms
