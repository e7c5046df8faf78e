#!/usr/bin/env python
"""10^6 steps of a driven chiral lattice: total (peculiar) momentum does not drift,
energy bounded.

8 x 8 triangular lattice, phi = 0.92, positions perturbed by 0.02, paper contact law
(kt = 100, eps = 0.6), dt = 0.01,
oscillatory shear amplitude 0.01, period 1 (10^4 periods).  Sampled every 10^4 steps.
    python benchmarks/stress_long_run.py          # ~30 s
"""
from _stress import PAPER, cg, energies, finish, max_overlap, np, peculiar, sys, view

STEPS, EVERY = 10 ** 6, 10 ** 4
atoms = cg.build.triangular_lattice(8, 8, 0.92)
# break the lattice symmetry (a perfect lattice moves affinely and nothing happens)
atoms.positions[:, :2] += np.random.default_rng(6).normal(0, 0.02, (len(atoms), 2))
atoms.calc = cg.ChiralGranular(**PAPER, nthreads=1)
dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(0.01, 1.0))
eng = view(dyn)
P, E, OV, SPIN = [], [], [], []


def sample():
    P.append((eng.mass[:, None] * peculiar(eng)).sum(0))
    kin, pot = energies(atoms, eng)
    E.append(kin + pot)
    OV.append(max_overlap(eng))
    SPIN.append(eng.omega.mean())


dyn.attach(sample, interval=EVERY)
dyn.run(STEPS)
P, E = np.array(P), np.array(E)
pscale = (eng.mass * np.abs(eng.vel).sum(1)).sum()      # sum_i m_i |v_i|
half = len(E) // 2
sys.exit(finish("long_run", dict(
    steps=STEPS, n=len(atoms), dt=0.01,
    max_abs_total_momentum=float(np.abs(P).max()), momentum_scale=float(pscale),
    energy_first_half_max=float(E[:half].max()), energy_second_half_max=float(E[half:].max()),
    energy_min=float(E.min()), max_overlap_over_R=float(max(OV)),
    mean_spin_last=float(SPIN[-1]), list_builds=int(eng.nbuilds)), {
    "total peculiar momentum stays at round-off (< 1e-10 x sum m|v|)":
        np.abs(P).max() < 1e-10 * pscale,
    "energy bounded: 2nd-half max <= 1.5 x 1st-half max":
        E[half:].max() <= 1.5 * E[:half].max(),
    "max overlap < 0.1 R": max(OV) < 0.1,
}))
