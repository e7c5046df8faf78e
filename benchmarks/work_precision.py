#!/usr/bin/env python
"""Work-precision of the two integration schemes, "verlet" and "verlet-predicted".

Two problems, paper contact law with eps = 0.6, kt = 100 (kn = 1, zeta_n = 1,
zeta_t = 0.5, mu = 1):

* collision: two discs (R = 1 and 1.4) in an oblique collision with spin, relative speed
  0.2, impact parameter 0.8 (sliding and sticking both occur); end state at t = 20, long
  after separation; 16 independent copies whose contact onsets are staggered by
  (k + 1/2)/16 of the step dt being measured, so that the error (RMS over the copies)
  averages over the phase of contact onset within a step (the copies are the same
  collision shifted in time, so their exact end states are identical);
* lattice: 32 x 32 triangular lattice, phi = 0.92, oscillatory shear amplitude 0.01,
  period 1; end state after one period.

For dt = 0.04 / 2^k down to 0.00125 the error of the end state is measured against a run
with dt_ref = 0.00125 / 64 of the same scheme: e = |(v, R w) - ref|_2 / |ref|_2 over all
particles (velocities and rim speeds).  Cost is process CPU time of DrivenDynamics.run
(min of --repeat runs).  The observed order is the least-squares slope of log e vs log dt
over all six dt (the smallest ones alone are noisy: sliding events).

    python benchmarks/work_precision.py            # ~2 min
Writes benchmarks/results/work_precision.json and docs/figures/work_precision.png.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import chiralgran as cg
from chiralgran._inspect import view

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
LAW = dict(kn=1.0, kt=100.0, zeta_n=1.0, zeta_t=0.5, mu=1.0, eps=0.6)
DTS = [0.04 / 2 ** k for k in range(6)]          # 0.04 ... 0.00125
DT_REF = DTS[-1] / 64
SCHEMES = ("verlet", "verlet-predicted")


def collision(dt, scheme, npairs=16):
    # npairs independent copies of one collision, shifted in time so that the contact
    # onset falls at npairs evenly spaced phases of the step dt: a single collision's error
    # is first order with a phase-dependent constant (onset and release are not located in
    # time, docs/model.md), the ensemble RMS averages over the phase.  The approach is a
    # free flight at relative speed 0.2 along x, so an extra gap 0.2 * tau delays the onset
    # by tau.  (The gaps used to be staggered by 0.05 k / npairs, i.e. onsets 1/64 apart:
    # commensurate with the dyadic steps, the copies had only 8, 4, 2 distinct phases at
    # dt = 0.005, 0.0025, 0.00125, which made the error look like it stalled.)
    k = np.arange(npairs)
    base = np.column_stack([20.0 * (k % 4) + 5.0, 20.0 * (k // 4) + 10.0])
    tau = dt * (k + 0.5) / npairs
    off = np.column_stack([3.0 + 0.2 * tau, np.full(npairs, 0.8)])
    pos = np.empty((2 * npairs, 2))
    pos[0::2], pos[1::2] = base, base + off
    radii = np.tile([1.0, 1.4], npairs)
    atoms = cg.build.discs(pos, radii, (80.0, 80.0))
    v = np.zeros((2 * npairs, 3))
    v[0::2, 0] = 0.2
    atoms.set_velocities(v)
    atoms.arrays["angular_velocities"][:] = np.tile([0.3, -0.1], npairs)
    atoms.calc = cg.ChiralGranular(**LAW, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, dt, scheme=scheme, check_timestep=False)
    return dyn, int(round(20.0 / dt))


def lattice(dt, scheme):
    atoms = cg.build.triangular_lattice(32, 32, 0.92)
    atoms.calc = cg.ChiralGranular(**LAW, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, dt, drive=cg.OscillatoryShear(0.01, 1.0), scheme=scheme,
                            check_timestep=False)
    return dyn, int(round(1.0 / dt))


PROBLEMS = {"collision": collision, "lattice": lattice}


def end_state(make, dt, scheme, repeat=1):
    best = np.inf
    for _ in range(repeat):
        dyn, steps = make(dt, scheme)
        t0 = time.process_time()
        dyn.run(steps)
        best = min(best, time.process_time() - t0)
    e = view(dyn)
    x = np.concatenate([e.vel.ravel(), e.omega * e.radius])
    return x, best


def order(dts, errs, k=6):
    p = np.polyfit(np.log(dts[-k:]), np.log(errs[-k:]), 1)
    return float(p[0])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--json", default=str(HERE / "results" / "work_precision.json"))
    ap.add_argument("--fig", default=str(REPO / "docs" / "figures" / "work_precision.png"))
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="override the contact law, e.g. --set mu=1000")
    ap.add_argument("--only", choices=list(PROBLEMS), default=None)
    a = ap.parse_args(argv)
    for kv in a.set:
        k, v = kv.split("=")
        LAW[k] = float(v)
    if a.only:
        for k in list(PROBLEMS):
            if k != a.only:
                del PROBLEMS[k]
    if a.plot_only:
        res = json.loads(Path(a.json).read_text())
    else:
        res = {}
        for name, make in PROBLEMS.items():
            for scheme in SCHEMES:
                ref, tref = end_state(make, DT_REF, scheme)
                errs, cost = [], []
                for dt in DTS:
                    x, t = end_state(make, dt, scheme, a.repeat)
                    errs.append(float(np.linalg.norm(x - ref) / np.linalg.norm(ref)))
                    cost.append(t)
                res[f"{name}/{scheme}"] = dict(dt=DTS, err=errs, cpu=cost, ref_cpu=tref,
                                               order=order(DTS, errs))
                print(f"{name:>9} {scheme:>16}: order {res[f'{name}/{scheme}']['order']:.2f}; "
                      + " ".join(f"{e:.2e}" for e in errs), flush=True)
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(res, indent=1))
    print(f"{'problem':>9} {'scheme':>16} {'order':>6} | " + " ".join(f"{d:>9.5f}" for d in DTS))
    for k, r in res.items():
        name, scheme = k.split("/")
        print(f"{name:>9} {scheme:>16} {r['order']:>6.2f} | "
              + " ".join(f"{e:>9.2e}" for e in r["err"]))
        print(f"{'':>9} {'cpu s':>16} {'':>6} | " + " ".join(f"{c:>9.4f}" for c in r["cpu"]))
    # cheapest run of each scheme that reaches a given accuracy
    for name in PROBLEMS:
        for tol in (1e-2, 1e-3, 1e-4):
            line = []
            for scheme in SCHEMES:
                r = res[f"{name}/{scheme}"]
                ok = [c for e, c in zip(r["err"], r["cpu"]) if e <= tol]
                line.append(f"{scheme}: {min(ok):.3g} s" if ok else f"{scheme}: not reached")
            print(f"  {name}, error <= {tol:g}: " + ", ".join(line))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 2, figsize=(10, 8))
    for col, name in enumerate(PROBLEMS):
        for scheme, m in zip(SCHEMES, ("o-", "s-")):
            r = res[f"{name}/{scheme}"]
            ax[0, col].loglog(r["dt"], r["err"], m, label=f"{scheme} (order {r['order']:.2f})")
            ax[1, col].loglog(r["cpu"], r["err"], m, label=scheme)
        d = np.array(DTS)
        e0 = res[f"{name}/verlet"]["err"][-1]
        ax[0, col].loglog(d, e0 * (d / d[-1]), "k:", lw=0.8, label="slope 1")
        ax[0, col].loglog(d, e0 * (d / d[-1]) ** 2, "k--", lw=0.8, label="slope 2")
        ax[0, col].set(xlabel="dt", ylabel="relative end-state error", title=name)
        ax[1, col].set(xlabel="CPU seconds", ylabel="relative end-state error",
                       title=f"{name}: work-precision")
        for q in ax[:, col]:
            q.legend(fontsize=8)
            q.grid(True, which="both", alpha=0.3)
    from matplotlib.ticker import NullFormatter
    for q in np.ravel(ax):
        q.xaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    Path(a.fig).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.fig, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
