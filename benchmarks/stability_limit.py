#!/usr/bin/env python
"""Measured stability limit of the time step vs theory.critical_timestep (bisection).

Compares the measured limit with the undamped Gershgorin bound (the estimate before
this study) and the damped one (theory.critical_timestep with zeta_n, zeta_t), both for
the coordination of the problem (6 for the lattice, 1 for the binary collision).

Contact law kn = 1, zeta_n = 1, zeta_t = 0.5, mu = 1, eps = 0.6, kt/kn = 10, 30, 100;
both schemes.

* lattice: 8 x 8 triangular lattice at spacing 1.986 (6 contacts per disc, the
  throughput scene) under oscillatory shear (amplitude 1e-3, period 1), velocities
  seeded with 1e-4 noise, run for 3000 steps, with mu = 1000 so that no contact slides:
  with mu = 1 an unstable tangential mode saturates at the Coulomb limit and chatters
  (bounded, wrong) instead of diverging, which no blow-up test can see.  Unstable if the
  run stops with SimulationError (non-finite state or overlap > 1 radius) or the peculiar
  speed ends above 0.01 (stable runs: ~1e-5).
* collision: two equal discs (R = 1), oblique impact (normal speed 0.1, tangential 0.1,
  spins 0), mu = 1000 (the contact sticks) - unstable if the run errors or the kinetic
  energy after separation exceeds
  the energy before (the model only dissipates).

Bisection on dt in [0.3, 3] x estimate to 0.5 %, assuming one stable/unstable boundary.

    python benchmarks/stability_limit.py           # ~1 min
Writes benchmarks/results/stability_limit.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

import chiralgran as cg
from chiralgran._inspect import view
from chiralgran import theory
from chiralgran.dynamics import SimulationError

HERE = Path(__file__).resolve().parent
LAW = dict(kn=1.0, zeta_n=1.0, zeta_t=0.5, mu=1.0, eps=0.6)
KTS = (10.0, 30.0, 100.0)


def lattice_stable(dt, kt, scheme, steps=3000, mu=1e3):
    phi = np.pi / (np.sqrt(3) / 2 * 1.986 ** 2)
    atoms = cg.build.triangular_lattice(8, 8, phi)
    rng = np.random.default_rng(1)
    v = np.zeros((len(atoms), 3))
    v[:, :2] = rng.normal(0, 1e-4, (len(atoms), 2))
    atoms.set_velocities(v)
    atoms.calc = cg.ChiralGranular(**dict(LAW, mu=mu), kt=kt, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, dt, drive=cg.OscillatoryShear(1e-3, 1.0), scheme=scheme,
                            check_timestep=False)
    try:
        dyn.run(steps)
    except SimulationError:
        return False
    e = view(dyn)
    L = e.velocity_gradient(0)
    rref = e.rref
    pec = e.vel - (e.pos - rref) @ L.T
    return bool(np.isfinite(pec).all() and np.abs(pec).max() < 1e-2)


def collision_stable(dt, kt, scheme, mu=1e3):
    atoms = cg.build.discs([[10.0, 10.0], [12.3, 10.0]], 1.0, (30.0, 30.0))
    v = np.zeros((2, 3))
    v[0, :2] = [0.1, 0.1]
    atoms.set_velocities(v)
    atoms.calc = cg.ChiralGranular(**dict(LAW, mu=mu), kt=kt, nthreads=1)
    ke0 = atoms.get_kinetic_energy()
    dyn = cg.DrivenDynamics(atoms, dt, scheme=scheme, check_timestep=False)
    try:
        dyn.run(int(np.ceil(30.0 / dt)))
    except SimulationError:
        return False
    e = view(dyn)
    ke = 0.5 * (e.mass * (e.vel ** 2).sum(1)).sum() + 0.5 * (e.inertia * e.omega ** 2).sum()
    gap = np.linalg.norm(e.pos[0] - e.pos[1]) - 2.0
    return bool(np.isfinite(ke) and ke <= ke0 * (1 + 1e-9) and gap > 0)


def bisect(stable, est, tol=0.005):
    lo, hi = 0.3 * est, 3.0 * est
    if not stable(lo):
        return float("nan")
    if stable(hi):
        return float("inf")
    while hi / lo > 1 + tol:
        mid = np.sqrt(lo * hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return float(lo)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=str(HERE / "results" / "stability_limit.json"))
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    m = np.pi
    rows = []
    print(f"{'problem':>9} {'scheme':>16} {'kt/kn':>6} {'undamped':>9} {'damped':>8} "
          f"{'measured':>9} {'meas/undamped':>13} {'meas/damped':>11}")
    for problem, fn, z in (("lattice", lattice_stable, 6), ("collision", collision_stable, 1)):
        for scheme in ("verlet", "verlet-predicted"):
            for kt in KTS:
                est = theory.critical_timestep(1.0, kt, m, 1.0, coordination=z)
                damped = theory.critical_timestep(1.0, kt, m, 1.0, coordination=z,
                                                  zeta_n=LAW["zeta_n"], zeta_t=LAW["zeta_t"])
                meas = bisect(lambda dt: fn(dt, kt, scheme), est)
                rows.append(dict(problem=problem, scheme=scheme, kt=kt, coordination=z,
                                 undamped_estimate=est, damped_estimate=damped, measured=meas,
                                 ratio_undamped=meas / est, ratio_damped=meas / damped))
                print(f"{problem:>9} {scheme:>16} {kt:>6g} {est:>9.4f} {damped:>8.4f} "
                      f"{meas:>9.4f} {meas / est:>13.2f} {meas / damped:>11.2f}", flush=True)
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    sys.exit(main())
