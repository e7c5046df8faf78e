#!/usr/bin/env python
"""kt/kn = 10, 30, 100 at the recommended step (0.5 x critical_timestep) and at 1.0 x:
driven lattice (eps = 0.6, amplitude 0.01, period 1, 20 periods) stays finite with
bounded peculiar speeds.

    python benchmarks/stress_stiff.py
"""
from _stress import PAPER, cg, finish, max_overlap, np, peculiar, sys, view
from chiralgran import theory

res, checks = [], {}
for kt in (10.0, 30.0, 100.0):
    for frac in (0.5, 1.0):
        atoms = cg.build.triangular_lattice(12, 12, 0.92)
        rng = np.random.default_rng(5)   # break the symmetry (else the motion is affine)
        atoms.positions[:, :2] += rng.normal(0, 0.02, (len(atoms), 2))
        atoms.calc = cg.ChiralGranular(**dict(PAPER, kt=kt), nthreads=1)
        est = theory.critical_timestep(1.0, kt, np.pi, 1.0, zeta_n=1.0, zeta_t=0.5)
        dt = frac * est
        dt = 1.0 / np.ceil(1.0 / dt)          # whole steps per period
        dyn = cg.DrivenDynamics(atoms, dt, drive=cg.OscillatoryShear(0.01, 1.0),
                                check_timestep=False)
        dyn.run(int(round(20 / dt)))
        eng = view(dyn)
        pec = float(np.abs(peculiar(eng)).max())
        ov = max_overlap(eng)
        res.append(dict(kt=kt, dt=dt, dt_over_estimate=dt / est, max_peculiar_speed=pec,
                        max_overlap_over_R=ov, mean_spin=float(eng.omega.mean())))
        checks[f"kt/kn={kt:g}, dt={dt:.4g} ({dt / est:.2f} x est): finite, overlap < 0.1 R, "
               f"peculiar speed < 0.05"] = np.isfinite(eng.vel).all() and ov < 0.1 and pec < 0.05
sys.exit(finish("stiff", dict(runs=res), checks))
