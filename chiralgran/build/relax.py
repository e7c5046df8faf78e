"""Frictionless relaxation of disc overlaps (the last step of every disordered builder).

A packing made by placing discs (grains cut from rotated lattices, random insertion) has
overlaps deeper than the contact law is meant for.  :func:`relax` removes them with FIRE
on the frictionless, undamped harmonic contacts of :class:`~chiralgran.ChiralGranular`
(``mu = 0``: the energy 1/2 kn delta^2 summed over contacts is the potential whose forces
FIRE follows), at fixed cell.  Two implementations give the same minimisation:
``optimizer="fire"`` (default) - FIRE (Bitzek et al. 2006, ASE's parameters) written
with numpy over a Verlet list of the contacts, 20-50x faster than ``optimizer="ase"`` -
``ase.optimize.FIRE`` with the ChiralGranular calculator, whose per-step cost is ASE's
state checks (docs/performance.md, "Defect analysis").
"""
from __future__ import annotations

import numpy as np

from ..checks import check_positive, deepest_overlap

__all__ = ["OPTIMIZERS", "check_optimizer", "relax"]

#: implementations of :func:`relax`
OPTIMIZERS = ("fire", "ase")


def check_optimizer(optimizer):
    """Refuse an optimizer name that :func:`relax` does not know (ValueError)."""
    if optimizer not in OPTIMIZERS:
        raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {optimizer!r}")


class _Contacts:
    """Frictionless harmonic contact forces over a Verlet list (any cell tilt)."""

    def __init__(self, atoms, kn, skin):
        from ..cell import Cell

        self.cell = Cell.from_atoms(atoms)
        self.r = np.asarray(atoms.arrays["radii"], float)
        self.kn, self.skin = float(kn), float(skin)
        self.ref = None

    def build(self, pos):
        from scipy.spatial import cKDTree

        cell, n = self.cell, len(pos)
        base = cell.wrap(pos)
        wrap_shift = base - pos
        shifts = np.array([(sx, sy) for sx in ((-1, 0, 1) if cell.pbc[0] else (0,))
                           for sy in ((-1, 0, 1) if cell.pbc[1] else (0,))], float)
        ext = np.concatenate([base + cell.cartesian(s) for s in shifts])
        d = cKDTree(base).sparse_distance_matrix(
            cKDTree(ext), 2.0 * float(self.r.max()) + self.skin, output_type="ndarray")
        i, k = d["i"], d["j"]
        j = k % n
        keep = (i < j) & (d["v"] < self.r[i] + self.r[j] + self.skin)
        i, k, j = i[keep], k[keep], j[keep]
        # r_ij = pos_j + offset - pos_i with a fixed offset until the next build
        self.offset = (ext[k] - base[j]) + wrap_shift[j] - wrap_shift[i]
        self.i, self.j = i.astype(np.intp), j.astype(np.intp)
        self.sum = self.r[self.i] + self.r[self.j]
        self.ref = pos.copy()

    def forces(self, pos):
        if self.ref is None or np.max(np.sum((pos - self.ref) ** 2, axis=1)) > \
                (0.5 * self.skin) ** 2:
            self.build(pos)
        d = pos[self.j] + self.offset - pos[self.i]
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        over = np.maximum(self.sum - dist, 0.0)
        f = (self.kn * over / np.where(dist > 0, dist, 1.0))[:, None] * d   # on j
        n = len(pos)
        F = np.zeros((n, 2))
        for c in range(2):
            F[:, c] = (np.bincount(self.j, f[:, c], minlength=n)
                       - np.bincount(self.i, f[:, c], minlength=n))
        return F


def _fire(pos, contacts, fmax, steps, maxstep, dt=0.1, dtmax=1.0, nmin=5, finc=1.1,
          fdec=0.5, astart=0.1, fa=0.99):
    """FIRE with ASE's parameters and unit masses; returns (positions, converged)."""
    v = np.zeros_like(pos)
    a, nsteps_pos = astart, 0
    F = contacts.forces(pos)
    for _ in range(int(steps)):
        if np.max(np.einsum("ij,ij->i", F, F)) < fmax * fmax:
            return pos, True
        vf = float(np.vdot(F, v))
        if vf > 0.0:
            v = (1.0 - a) * v + a * F / np.sqrt(np.vdot(F, F)) * np.sqrt(np.vdot(v, v))
            if nsteps_pos > nmin:
                dt = min(dt * finc, dtmax)
                a *= fa
            nsteps_pos += 1
        else:
            v[:] = 0.0
            a = astart
            dt *= fdec
            nsteps_pos = 0
        v += dt * F
        dr = dt * v
        norm = np.sqrt(np.vdot(dr, dr))
        if norm > maxstep:
            dr *= maxstep / norm
        pos = pos + dr
        F = contacts.forces(pos)
    return pos, bool(np.max(np.einsum("ij,ij->i", F, F)) < fmax * fmax)


def relax(atoms, max_overlap: float = 0.05, fmax: float | None = None, steps: int = 20000,
          kn: float = 1.0, maxstep: float | None = None, logfile=None,
          optimizer: str = "fire") -> float:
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
        FIRE log ("-" for stdout) of ``optimizer="ase"``; silent by default.
    optimizer : {"fire", "ase"}
        numpy FIRE over a Verlet list (default) or ``ase.optimize.FIRE``: the same
        algorithm and parameters, but not the same path (a frictionless packing has
        many minima; both end with every force below ``fmax``).

    Returns
    -------
    float
        The deepest relative overlap reached.

    Raises
    ------
    ValueError
        If the overlaps are not below ``max_overlap`` at the end: either the relaxation
        converged (forces below ``fmax``) to a packing that overlaps more (a dense packing
        with defects: the message gives the overlap reached), or it did not converge in
        ``steps`` steps.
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
    check_optimizer(optimizer)
    converged = True
    try:
        if optimizer == "fire":
            c = _Contacts(atoms, kn, skin=0.5 * rmin)

            def stage(f):                   # -> (converged, steps left)
                p, ok = _fire(atoms.positions[:, :2].copy(), c, f, steps, maxstep)
                pos = np.zeros((n, 3))
                pos[:, :2] = p
                atoms.positions = pos
                return ok, True
        else:
            opt = FIRE(atoms, maxstep=maxstep, logfile=logfile)

            def stage(f):
                ok = bool(opt.run(fmax=f, steps=max(int(steps) - opt.nsteps, 0)))
                return ok, opt.nsteps < int(steps)
        f = float(fmax)
        if optimizer == "fire" or deepest_overlap(atoms) > max_overlap or fmax > 0:
            while True:
                converged, left = stage(f)
                # converged at f but still too deep: tighten (jammed packings, see fmax)
                if not (converged and left and f > fmax * 1e-4
                        and deepest_overlap(atoms) > max_overlap):
                    break
                f *= 0.1
        pos = atoms.positions
        pos[:, 2] = 0.0
        atoms.positions = pos
    finally:
        atoms.calc = old
    worst = deepest_overlap(atoms)
    if worst > max_overlap and converged:
        raise ValueError(
            f"the relaxed packing (all forces below fmax = {f:.3g}) still has an overlap "
            f"of {worst:.3g} x the smaller radius, above max_overlap = {max_overlap:g}: this "
            "configuration cannot be relaxed below it at this density; lower the packing "
            f"fraction or pass max_overlap >= {worst:.2g}")
    if worst > max_overlap:
        raise ValueError(
            f"relaxation left an overlap of {worst:.3g} x the smaller radius after {steps} "
            f"FIRE steps (target max_overlap = {max_overlap:g}): lower the packing fraction "
            "or pass more steps")
    return worst
