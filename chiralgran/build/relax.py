"""Frictionless relaxation of disc overlaps (the last step of every disordered builder).

A packing made by placing discs (grains cut from rotated lattices, random insertion) has
overlaps deeper than the contact law is meant for.  :func:`relax` removes them with
``ase.optimize.FIRE`` on the frictionless, undamped harmonic contacts of
:class:`~chiralgran.ChiralGranular` (``mu = 0``: the energy 1/2 kn delta^2 summed over
contacts is the potential whose forces FIRE follows), at fixed cell.
"""
from __future__ import annotations

import numpy as np

from ..checks import check_positive, deepest_overlap

__all__ = ["relax"]


def relax(atoms, max_overlap=0.05, fmax=None, steps=20000, kn=1.0, maxstep=None,
          logfile=None):
    """Relax overlaps in place with FIRE until the deepest one is below ``max_overlap``.

    Parameters
    ----------
    atoms : ase.Atoms
        Discs (:func:`chiralgran.build.discs`); positions change, the cell does not.
        Velocities, angles and spins are reset to zero.  A calculator already attached
        is restored afterwards.
    max_overlap : float
        Target: deepest overlap (R_i + R_j - r_ij) / min(R_i, R_j) below this (default 5 %).
    fmax : float, optional
        FIRE force criterion (force units); default ``kn * max_overlap * R_min / 10``, a
        tenth of the force of the target overlap, so that the result is well inside it.
        A packing near jamming can meet this criterion with overlaps still above
        ``max_overlap`` (large contact forces that cancel on every disc); then FIRE
        continues with the criterion tightened tenfold, up to ``fmax / 1e4`` (the
        relaxation of a disordered packing, :func:`~chiralgran.build.bidisperse_packing`).
    steps : int
        Maximum FIRE steps in total (over all tightening stages).
    kn : float
        Normal spring of the relaxation potential (only the ratio to fmax matters).
    maxstep : float, optional
        FIRE's largest step (length); default R_min / 10.
    logfile : str or file, optional
        FIRE log ("-" for stdout); silent by default.

    Returns
    -------
    float
        The deepest relative overlap reached.

    Raises
    ------
    ValueError
        If the overlaps cannot be brought below ``max_overlap`` in ``steps`` steps (the
        packing fraction is too high for the cell, or more steps are needed).
    """
    from ase.optimize import FIRE

    from ..calculator import ChiralGranular

    check_positive("max_overlap", max_overlap, allow_zero=False)
    rmin = float(np.min(atoms.arrays["radii"]))
    if fmax is None:
        fmax = 0.1 * kn * max_overlap * rmin
    if maxstep is None:
        maxstep = 0.1 * rmin
    n = len(atoms)
    old = atoms.calc
    atoms.set_momenta(np.zeros((n, 3)))
    atoms.arrays["angular_velocities"][:] = 0.0
    atoms.arrays["angles"][:] = 0.0
    atoms.calc = ChiralGranular(kn=kn, kt=0.0, zeta_n=0.0, zeta_t=0.0, mu=0.0)
    try:
        opt = FIRE(atoms, maxstep=maxstep, logfile=logfile)
        f = float(fmax)
        while fmax > 0 or deepest_overlap(atoms) > max_overlap:
            converged = opt.run(fmax=f, steps=max(int(steps) - opt.nsteps, 0))
            # converged at f but still too deep: tighten (jammed packings, see fmax)
            if not (converged and f > fmax * 1e-4 and opt.nsteps < int(steps)
                    and deepest_overlap(atoms) > max_overlap):
                break
            f *= 0.1
        pos = atoms.positions
        pos[:, 2] = 0.0
        atoms.positions = pos
    finally:
        atoms.calc = old
    worst = deepest_overlap(atoms)
    if worst > max_overlap:
        raise ValueError(
            f"relaxation left an overlap of {worst:.3g} x the smaller radius after "
            f"{opt.nsteps} FIRE steps (limit {steps}, target max_overlap = "
            f"{max_overlap:g}): lower the packing fraction or pass more steps")
    return worst
