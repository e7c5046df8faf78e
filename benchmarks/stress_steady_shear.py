#!/usr/bin/env python
"""Steady shear for 10 strain units (many Lees-Edwards box flips), paper law.

16 x 16 lattice, phi = 0.92, positions perturbed by 0.05 (a perfect lattice shears
affinely and never rearranges), shear rate 0.01, dt = 0.01, 10^5 steps.  Checks: the run
stays finite, the number of box flips matches the strain (one per unit of strain for the
tilt reduced to |tilt| <= 1/2), the peculiar momentum stays at round-off, the stress
signal is steady (no drift between the 2nd and 3rd third of the run).
    python benchmarks/stress_steady_shear.py
"""
from _stress import PAPER, cg, finish, max_overlap, np, peculiar, sys, view

rate, dt, strain = 0.01, 0.01, 10.0
steps = int(round(strain / rate / dt))
atoms = cg.build.triangular_lattice(16, 16, 0.92)
atoms.positions[:, :2] += np.random.default_rng(4).normal(0, 0.05, (len(atoms), 2))
atoms.calc = cg.ChiralGranular(**PAPER, nthreads=1)
dyn = cg.DrivenDynamics(atoms, dt, drive=cg.SteadyShear(rate))
eng = view(dyn)
tilt, ov, sxy, pp = [], [], [], []


def sample():
    H = eng.cell()[0]
    tilt.append(H[0, 1] / H[0, 0])
    ov.append(max_overlap(eng))
    sxy.append(atoms.get_stress()[5])
    pp.append(np.abs((eng.mass[:, None] * peculiar(eng)).sum(0)).max())


dyn.attach(sample, interval=500)
dyn.run(steps)
tilt = np.array(tilt)
flips = int((np.diff(tilt) < -0.5).sum())
H = eng.cell()[0]
Ly = H[1, 1]
expected = int(np.floor(strain * Ly / H[0, 0] + 0.5))
third = len(sxy) // 3
s2, s3 = np.mean(sxy[third:2 * third]), np.mean(sxy[2 * third:])
scale = (eng.mass * np.abs(eng.vel).sum(1)).sum()
sys.exit(finish("steady_shear", dict(
    n=len(atoms), strain=strain, steps=steps, box_flips=flips, expected_flips=expected,
    max_overlap_over_R=float(max(ov)), max_peculiar_momentum=float(max(pp)),
    momentum_scale=float(scale), mean_sxy_2nd_third=float(s2), mean_sxy_3rd_third=float(s3),
    list_builds=int(eng.nbuilds)), {
    "finite": np.isfinite(eng.vel).all(),
    "box flips = round(strain * Ly / Lx)": flips == expected and flips > 0,
    "peculiar momentum at round-off (< 1e-9 x sum m|v|)": max(pp) < 1e-9 * scale,
    # constant-volume shear of a dense packing builds dilatancy pressure: deep overlaps
    # (~0.6 R with kn = 1) are physical here (checked against brute-force minimum image)
    "max overlap < 1 R (the blow-up limit)": max(ov) < 1.0,
    "steady stress: 2nd and 3rd third agree to 30 %": abs(s3 - s2) <= 0.3 * abs(s2),
}))
