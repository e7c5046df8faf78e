"""Cost of the per-period analyses of issue 12 next to the simulation they analyse.

The driven bidisperse glass (phi = 0.85, eps = 0.6, gamma_d = 1e-2, dt = 0.01, T_d = 1) is
run for ``--periods`` periods with every analysis attached every period, one after the
other in the same run (so the ratios are side by side on the same machine load):

* D2minSeries (rcut 3.6, lag 10, streaming, skin neighbour list);
* VelocityField + vorticity + vortex_clusters of the window of the last 10 periods
  (spacing 2, width 4, threshold 1 r.m.s.), every period (a sliding window) and, as in
  examples/fig4e_vortices.py, once per window of 10 periods (non-overlapping windows;
  the observer still runs every period and keeps the snapshot);
* ForceChains of ``dyn.contacts()`` (strong network, fabric, deflection).

Each observer times itself; the simulation time is the wall time of the run minus the
observers.  Prints and writes ``--json`` (default ``amorphous_analysis.json`` in the
current folder) with the per-frame costs and their fraction of one simulated period.
"all (per window)" is the example studies' set: D2min and force chains every period, the
vorticity once per window.  The JSON records the load average.  ~1 min on one core:

    python benchmarks/amorphous_analysis.py --json benchmarks/results/amorphous_analysis.json
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

import chiralgran as cg
from chiralgran.analysis import (D2minSeries, ForceChains, VelocityField, mean_velocities,
                                 vortex_clusters)
from chiralgran.results import to_json


class Timed:
    """Observer wrapper that accumulates its own wall time."""

    def __init__(self, fn):
        self.fn, self.wall, self.calls = fn, 0.0, 0

    def __call__(self):
        t = time.perf_counter()
        self.fn()
        self.wall += time.perf_counter() - t
        self.calls += 1


def bench(n, periods, seed=1):
    atoms = cg.build.bidisperse_packing(n, 0.85, seed=seed)
    atoms.calc = cg.ChiralGranular(eps=0.6)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(1e-2, 1.0))
    dyn.run(2000)
    series = D2minSeries(3.6, lag=10, keep_particles=False)
    history = []

    def d2():
        series.append(atoms, dyn.time)

    def vort():
        history.append((atoms.copy(), dyn.time))
        if len(history) > 11:
            history.pop(0)
        if len(history) == 11:
            (a0, t0), (a1, t1) = history[0], history[-1]
            v = mean_velocities(a0, a1, t1 - t0)
            w = VelocityField(spacing=2.0, width=4.0).compute(a1, v).vorticity
            vortex_clusters(w, float(np.sqrt(np.mean(w ** 2))), cell=a1, min_size=4)

    last = {}

    def vort_windows():
        if "ref" not in last:
            last["ref"] = (atoms.copy(), dyn.time)
            return
        a0, t0 = last["ref"]
        if dyn.time - t0 >= 10.0 - 1e-9:
            a1 = atoms.copy()
            v = mean_velocities(a0, a1, dyn.time - t0)
            w = VelocityField(spacing=2.0, width=4.0).compute(a1, v).vorticity
            vortex_clusters(w, float(np.sqrt(np.mean(w ** 2))), cell=a1, min_size=4)
            last["ref"] = (a1, dyn.time)

    fc = ForceChains()

    def chains():
        fc.compute(dyn.contacts())
        _ = fc.deflection

    obs = {"d2min": Timed(d2), "vorticity+clusters": Timed(vort),
           "vorticity per window": Timed(vort_windows), "force chains": Timed(chains)}
    for o in obs.values():
        dyn.attach(o, interval=100)
    t = time.perf_counter()
    dyn.run(100 * periods)
    total = time.perf_counter() - t
    sim = total - sum(o.wall for o in obs.values())
    per = sim / periods
    out = dict(n=n, periods=periods, sim_per_period_s=per,
               ns_per_particle_step=per / (100 * n) * 1e9)
    for k, o in obs.items():
        out[k] = dict(per_frame_s=o.wall / o.calls, fraction=o.wall / o.calls / per)
    used = ("d2min", "vorticity+clusters", "force chains")
    out["all (sliding window)"] = dict(per_frame_s=sum(obs[k].wall for k in used) / periods,
                                       fraction=sum(obs[k].wall for k in used) / sim)
    used = ("d2min", "vorticity per window", "force chains")
    out["all (per window)"] = dict(per_frame_s=sum(obs[k].wall for k in used) / periods,
                                   fraction=sum(obs[k].wall for k in used) / sim)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 4000])
    ap.add_argument("--periods", type=int, default=200)
    ap.add_argument("--json", default="amorphous_analysis.json")
    a = ap.parse_args(argv)
    res = []
    for n in a.n:
        load = os.getloadavg()[0]
        r = bench(n, a.periods)
        r["load_average_1min"] = [load, os.getloadavg()[0]]     # before, after
        res.append(r)
        print(f"N = {n}: simulation {r['sim_per_period_s'] * 1e3:.1f} ms / period "
              f"({r['ns_per_particle_step']:.0f} ns per particle-step)")
        for k in ("d2min", "vorticity+clusters", "vorticity per window", "force chains",
                  "all (sliding window)", "all (per window)"):
            print(f"  {k:20s} {r[k]['per_frame_s'] * 1e3:6.2f} ms / frame = "
                  f"{100 * r[k]['fraction']:5.1f} % of a period")
    os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
    with open(a.json + ".tmp", "w") as fh:
        fh.write(to_json(dict(results=res)) + "\n")
    os.replace(a.json + ".tmp", a.json)
    print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
