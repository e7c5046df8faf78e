#!/usr/bin/env python
"""Bidisperse radii 1 and 1.4 (50:50), random dense packing, oscillatory shear amplitude
0.02, period 2, 20 periods, paper law: finite, peculiar momentum sum m (v - L r)
conserved (the lab momentum changes when a disc is wrapped across the sheared boundary),
Newton's third law.

    python benchmarks/stress_bidisperse.py
"""
from ase.optimize import FIRE

from _stress import PAPER, cg, finish, max_overlap, np, peculiar, sys, view

rng = np.random.default_rng(11)
n = 200
r = np.repeat([1.0, 1.4], n // 2)
area = np.pi * (r ** 2).sum() / 0.86
L = np.sqrt(area)
atoms = cg.build.discs(rng.uniform(0, L, (n, 2)), r, (L, L))
atoms.calc = cg.ChiralGranular(mu=0.0, zeta_n=0.0, nthreads=1)
FIRE(atoms, logfile=None).run(fmax=1e-4, steps=3000)
atoms.calc = cg.ChiralGranular(**PAPER, nthreads=1)
dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(0.02, 2.0))
eng = view(dyn)
p0 = (eng.mass[:, None] * peculiar(eng)).sum(0)
dyn.run(4000)
p1 = (eng.mass[:, None] * peculiar(eng)).sum(0)
f = atoms.get_forces()
_, _, _, _, st, _, _ = eng.pairs()
scale = (eng.mass * np.abs(eng.vel).sum(1)).sum()
sys.exit(finish("bidisperse", dict(
    n=n, contacts=int((st > 0).sum()), sliding=int((st > 1).sum()),
    momentum_change=float(np.abs(p1 - p0).max()), momentum_scale=float(scale),
    max_overlap_over_R=max_overlap(eng), sum_force=float(np.abs(f.sum(0)).max())), {
    "finite": np.isfinite(eng.vel).all(),
    "peculiar momentum conserved to 1e-10 x sum m|v|": np.abs(p1 - p0).max() < 1e-10 * scale,
    "pair forces sum to zero": np.abs(f.sum(0)).max() < 1e-12 * np.abs(f).sum(),
    "contacts present and some sliding": (st > 0).sum() > n and (st > 1).sum() > 0,
    "max overlap < 0.1 R": max_overlap(eng) < 0.1,
}))
