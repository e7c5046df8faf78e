"""Amorphous (bidisperse) disc packings: the glasses of the paper's "Chiral plastic
vortices" and SM "Amorphous systems" (radii 1 and 1.4, which do not crystallise).

:func:`bidisperse_packing` inserts the discs at random positions in a square periodic
cell at the target area fraction (an infinite-temperature quench) and removes the
overlaps by frictionless FIRE relaxation (:func:`chiralgran.build.relax`).  Above
jamming (phi_J ~ 0.84 for the 50:50 mixture of radii 1 and 1.4) the relaxed packing keeps
overlaps that grow with phi - phi_J; a phi whose jammed packing has its deepest overlap
above ``max_overlap`` cannot be built and is refused.
"""
from __future__ import annotations

import numpy as np

from ..checks import check_finite, deepest_overlap
from ..defaults import DENSITY
from .lattice import discs
from .relax import check_optimizer, relax

__all__ = ["bidisperse_packing"]


def bidisperse_packing(n: int, phi: float, radii=(1.0, 1.4), fraction: float = 0.5,
                       seed=None, max_overlap: float = 0.05, density: float = DENSITY,
                       steps: int = 50000, optimizer: str = "ase"):
    """An amorphous packing of two disc sizes at area fraction ``phi``.

    Parameters
    ----------
    n : int
        Number of discs (>= 2).
    phi : float
        Area fraction sum(pi R_i^2) / L^2 of the square periodic cell, 0 < phi < 1.
    radii : (float, float)
        Radii of the two species (length), both > 0; the paper uses (1, 1.4).
    fraction : float
        Number fraction of discs with ``radii[0]``, in [0, 1] (``round(fraction * n)``
        discs; the species are shuffled in index order).
    seed : int or numpy.random.Generator, optional
        Random state; the same seed gives the same packing.
    max_overlap : float
        Bound on the deepest overlap (R_i + R_j - r_ij) / min(R_i, R_j) after the
        relaxation (default 5 % of the smaller radius).
    density : float
        Areal mass density (masses pi R_i^2 density).
    steps : int
        Maximum FIRE steps of the relaxation.
    optimizer : {"ase", "fire"}
        The relaxation of :func:`~chiralgran.build.relax`. The default is
        ``ase.optimize.FIRE``, with which every glass of docs/validation.md was made
        (same seed, same packing). ``"fire"`` (numpy FIRE over a Verlet list) is 4x faster
        at n = 1000 and gives a statistically equivalent glass (mean |psi6| 0.51 against
        0.53 at n = 300), but not the same one.

    Returns
    -------
    ase.Atoms
        ``n`` discs in a square cell of side L = sqrt(sum pi R_i^2 / phi), pbc in x and y,
        with arrays ``radii``, ``angles`` (0), ``angular_velocities`` (0), zero momenta
        and ``atoms.info["phi"]``, ``["deepest_overlap"]``.

    Raises
    ------
    ValueError
        Non-positive radii, a fraction outside [0, 1], n < 2, phi outside (0, 1), or a phi
        so far above jamming that the relaxed packing still overlaps by more than
        ``max_overlap``.
    """
    if int(n) != n or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    n = int(n)
    phi = float(check_finite("phi", phi))
    if not 0.0 < phi < 1.0:
        raise ValueError(f"phi must be an area fraction in (0, 1), got {phi!r}")
    r = check_finite("radii", radii)
    if r.shape != (2,):
        raise ValueError(f"radii must be two radii (small, large), got {radii!r}")
    if np.any(r <= 0):
        raise ValueError(f"radii must be > 0, got {radii!r}")
    fraction = float(check_finite("fraction", fraction))
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction (number fraction of radius {r[0]:g}) must be in [0, 1], "
                         f"got {fraction!r}")
    check_optimizer(optimizer)    # here: relax's errors below are reported as an unreachable phi
    rng = np.random.default_rng(seed)
    n0 = round(fraction * n)
    rad = np.where(np.arange(n) < n0, r[0], r[1])
    rng.shuffle(rad)
    side = float(np.sqrt(np.pi * np.sum(rad ** 2) / phi))
    atoms = discs(rng.random((n, 2)) * side, rad, (side, side), density=density)
    try:
        worst = relax(atoms, max_overlap=max_overlap, steps=steps, optimizer=optimizer)
    except ValueError:
        raise ValueError(
            f"phi = {phi:g} cannot be reached: the relaxed packing keeps an overlap of "
            f"{deepest_overlap(atoms):.3g} x the smaller radius (> max_overlap = "
            f"{max_overlap:g}); it is too far above jamming (phi_J ~ 0.84 for radii 1, 1.4): "
            "lower phi or raise max_overlap") from None
    atoms.info["phi"] = phi
    atoms.info["deepest_overlap"] = worst
    return atoms
