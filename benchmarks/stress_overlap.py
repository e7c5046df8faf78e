#!/usr/bin/env python
"""Large initial overlaps: a compressed lattice (overlap 0.3 R, plus noise: up to 0.39 R)
stays finite; a random bidisperse packing with overlaps up to 0.45 R relaxes without
blowing up (elastic energy and overlaps decrease).  Paper law, dt = 0.01, 5000 steps.

    python benchmarks/stress_overlap.py
"""
from _stress import PAPER, cg, finish, max_overlap, np, sys, view


def release(atoms):
    """Paper law on ``atoms``, released undriven for 5000 steps of dt = 0.01.

    Parameters
    ----------
    atoms : ase.Atoms
        The packing (overlaps up to 0.6 R allowed).

    Returns
    -------
    dyn : chiralgran.DrivenDynamics
        The dynamics after the run.
    record : dict
        Largest overlap (in units of the smaller radius) and elastic energy, before and
        after.
    """
    atoms.calc = cg.ChiralGranular(**PAPER, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, 0.01, initial_overlap=0.6)
    e0 = atoms.get_potential_energy()
    ov0 = max_overlap(view(dyn))
    dyn.run(5000)
    e1 = atoms.get_potential_energy()
    return dyn, dict(initial_max_overlap=ov0, final_max_overlap=max_overlap(view(dyn)),
                     energy_start=e0, energy_end=e1)


res, checks = {}, {}
# (a) triangular lattice at spacing 1.7 (overlap 0.3 per contact), undriven, released
a = 1.7
ref = cg.build.triangular_lattice(10, 10, 0.9)
c = a / cg.build.lattice_spacing(0.9)
rng = np.random.default_rng(3)
pos = ref.positions[:, :2] * c + rng.normal(0, 0.02, (len(ref), 2))
atoms = cg.build.discs(pos, 1.0, ref.cell.array[:2, :2] * c)
dyn, res["lattice"] = release(atoms)
checks["compressed lattice (0.3 R overlaps): finite, overlaps stay < 0.45 R"] = (
    np.isfinite(view(dyn).vel).all() and max_overlap(view(dyn)) < 0.45)
# (b) random bidisperse packing, overlaps up to 0.45 R (allowed up to initial_overlap)
L = 20.0
pos, r = [], []
for _ in range(20000):        # random sequential addition allowing overlaps <= 0.45 R
    p, q = rng.uniform(0, L, 2), rng.choice([1.0, 1.4])
    if pos:
        d = np.asarray(pos) - p
        d -= L * np.round(d / L)
        ov = (np.asarray(r) + q - np.linalg.norm(d, axis=1)) / np.minimum(np.asarray(r), q)
        if ov.max() > 0.45:
            continue
    pos.append(p)
    r.append(q)
atoms = cg.build.discs(np.array(pos), np.array(r), (L, L))
dyn, rec = release(atoms)
res["random"] = dict(n=len(atoms), **rec)
checks["random packing (<= 0.45 R overlaps): finite, relaxes (energy halves, overlaps "
       "shrink)"] = (np.isfinite(view(dyn).vel).all()
                     and rec["energy_end"] < 0.5 * rec["energy_start"]
                     and max_overlap(view(dyn)) < rec["initial_max_overlap"])
sys.exit(finish("overlap", res, checks))
