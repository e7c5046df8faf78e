"""Cost of the defect analysis and of the healing run with the analysis attached.

1. One 4,000-disc polycrystal frame (phi = 0.90, 16 grains): psi6 + coordination through
   freud (``freud.locality.Voronoi`` + ``freud.order.Hexatic``), through scipy's qhull
   (``psi6(..., backend="qhull")``), the full ``Defects`` analysis from scratch (qhull,
   5-7 matching, Burgers circuits), and ``Defects`` on the next frame of a driven run when
   the previous triangulation is re-used (still Delaunay) or repaired by edge flips.  CPU
   times (``time.process_time``), median of repeats, the variants interleaved.
2. The healing run (the same polycrystal, mu = 1, eps = 0.6, gamma_d = 1e-3 and 1e-2,
   T_d = 1, dt = 0.01, 1,000 periods): three copies from the same state - without an
   observer, with an empty observer every period (the library's cost of stopping the
   compiled loop and pulling the state into the atoms), with ``Defects`` every period -
   advanced in alternating chunks of 20 periods, so that all see the same machine load;
   CPU and wall time of each, and the cost per particle-step.
3. ``cg.build.relax`` with numpy FIRE and with ``ase.optimize.FIRE`` (400 discs).

Writes defect_analysis.json into ``--out`` (default ./benchmarks_out; the committed
numbers are in benchmarks/results/).  ~5 min on one core (the healing part 4 min):

    nice -n 10 python benchmarks/defect_analysis.py --out benchmarks/results
"""

import argparse
import os
import sys
import time

import numpy as np

import chiralgran as cg
from chiralgran.analysis import Defects, psi6, voronoi_neighbors

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples"))
from _crystal_runs import save_json


def cpu(fn, repeats):
    out = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        out.append(time.process_time() - t)
    return out


def frame_costs(repeats=15):
    atoms = cg.build.polycrystal(4000, 0.90, 16, seed=2, max_overlap=0.25)
    n = len(atoms)

    def freud_psi6():
        # one freud.locality.Voronoi + freud.order.Hexatic (coordination is a count of
        # the same neighbour list)
        psi6(atoms, backend="freud")

    def freud_voronoi():
        voronoi_neighbors(atoms, backend="freud")

    def qhull_psi6():
        psi6(atoms)

    def fresh():
        Defects(reuse=False).compute(atoms)

    # frames of a driven run: one unchanged topology (re-use), one with a few flips
    atoms.calc = cg.ChiralGranular(eps=0.6, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(1e-2, 1.0))
    frames = []
    for _ in range(40):
        dyn.run(100)
        frames.append(atoms.copy())
    probe = Defects()
    kinds = []
    probe.compute(frames[0])
    for f in frames[1:]:
        before = (probe._neighbors.n_reused, probe._neighbors.n_repaired)
        probe.compute(f)
        after = (probe._neighbors.n_reused, probe._neighbors.n_repaired)
        kinds.append("reused" if after[0] > before[0] else
                     "repaired" if after[1] > before[1] else "built")
    pairs = {}
    for k in ("reused", "repaired"):
        idx = [i for i, x in enumerate(kinds) if x == k]
        if idx:
            pairs[k] = (frames[idx[0]], frames[idx[0] + 1])

    def incremental(kind):
        prev, cur = pairs[kind]

        # prime on the previous frame before every timed call: each call does the same work
        def timed():
            d2 = Defects()
            d2.compute(prev)
            t = time.process_time()
            d2.compute(cur)
            return time.process_time() - t

        return [timed() for _ in range(repeats)]

    res = {"N": n, "repeats": repeats}
    variants = {"freud_psi6": freud_psi6, "freud_voronoi": freud_voronoi,
                "qhull_psi6": qhull_psi6, "defects_fresh": fresh}
    times = {k: [] for k in variants}
    for _ in range(repeats):                       # interleaved
        for k, fn in variants.items():
            times[k] += cpu(fn, 1)
    for k, v in times.items():
        res[k + "_ms"] = 1e3 * float(np.median(v))
    for k in pairs:
        res[f"defects_{k}_ms"] = 1e3 * float(np.median(incremental(k)))
    res["frame_kinds_gd1e-2"] = {k: kinds.count(k) for k in ("reused", "repaired", "built")}
    return res


def relax_costs():
    """CPU time of ``cg.build.relax`` to forces below 1e-4 with both optimizers, from the
    same unrelaxed 400-disc polycrystal (phi = 0.85)."""
    out = {}
    for opt in ("fire", "ase"):
        at = cg.build.polycrystal(400, 0.85, 4, seed=3, fmax=10.0, max_overlap=0.9)
        t = time.process_time()
        worst = cg.build.relax(at, max_overlap=0.5, fmax=1e-4, optimizer=opt)
        out[opt] = {"cpu_s": time.process_time() - t, "deepest_overlap": worst, "N": len(at)}
    return out


def healing(amplitude, periods=1000, chunk=20):
    base = cg.build.polycrystal(4000, 0.90, 16, seed=2, max_overlap=0.25)
    runs = {}
    for name in ("plain", "observer", "analysed"):
        a = base.copy()
        a.calc = cg.ChiralGranular(eps=0.6, nthreads=1)
        dyn = cg.DrivenDynamics(a, 0.01, drive=cg.OscillatoryShear(amplitude, 1.0))
        runs[name] = {"atoms": a, "dyn": dyn, "cpu": 0.0, "wall": 0.0}
    d = Defects()
    an = runs["analysed"]
    spent = [0.0]

    def observe():
        t = time.process_time()
        d.compute(an["atoms"])
        spent[0] += time.process_time() - t

    an["dyn"].attach(observe, interval=100)
    # the library's own cost of calling any observer every period (state pulled into atoms)
    runs["observer"]["dyn"].attach(lambda: None, interval=100)
    for _ in range(periods // chunk):
        for name in ("plain", "observer", "analysed"):
            r = runs[name]
            t, w = time.process_time(), time.perf_counter()
            r["dyn"].run(100 * chunk)
            r["cpu"] += time.process_time() - t
            r["wall"] += time.perf_counter() - w
    n = len(base)
    steps = 100 * periods
    nb = d._neighbors
    out = {"amplitude": amplitude, "N": n, "periods": periods, "steps": steps,
           "frames": nb.n_built + nb.n_reused + nb.n_repaired, "built": nb.n_built,
           "reused": nb.n_reused, "repaired": nb.n_repaired, "analysis_cpu_s": spent[0]}
    for name, r in runs.items():
        out[f"{name}_cpu_s"] = r["cpu"]
        out[f"{name}_wall_s"] = r["wall"]
        out[f"{name}_us_per_particle_step"] = 1e6 * r["cpu"] / (n * steps)
    out["slowdown_cpu"] = runs["analysed"]["cpu"] / runs["plain"]["cpu"] - 1.0
    out["slowdown_wall"] = runs["analysed"]["wall"] / runs["plain"]["wall"] - 1.0
    out["observer_overhead_cpu"] = runs["observer"]["cpu"] / runs["plain"]["cpu"] - 1.0
    out["analysis_ms_per_frame"] = 1e3 * spent[0] / max(out["frames"], 1)
    out["final"] = Defects().compute(an["atoms"]).summary()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(os.getcwd(), "benchmarks_out"))
    ap.add_argument("--periods", type=int, default=1000)
    ap.add_argument("--part", choices=("all", "frame", "healing", "relax"), default="all",
                    help="run one part and merge it into an existing defect_analysis.json")
    args = ap.parse_args()
    t0 = time.time()
    path = os.path.join(os.path.abspath(args.out), "defect_analysis.json")
    res = {}
    if args.part != "all" and os.path.exists(path):
        import json
        with open(path) as fh:
            res = json.load(fh)
    res[f"load_average_{args.part}"] = os.getloadavg()
    if args.part in ("all", "frame"):
        res["frame"] = frame_costs()
        print("frame:", res["frame"], flush=True)
    if args.part in ("all", "relax"):
        res["relax"] = relax_costs()
        print("relax:", res["relax"], flush=True)
    if args.part in ("all", "healing"):
        res["healing"] = [healing(a, args.periods) for a in (1e-3, 1e-2)]
    for h in res.get("healing", []):
        print(f"healing gd={h['amplitude']:g}: plain {h['plain_cpu_s']:.1f} s, empty observer "
              f"{h['observer_cpu_s']:.1f} s, analysed "
              f"{h['analysed_cpu_s']:.1f} s (analysis {h['analysis_cpu_s']:.1f} s), slowdown "
              f"{100 * h['slowdown_cpu']:.1f} % CPU / {100 * h['slowdown_wall']:.1f} % wall, "
              f"{h['plain_us_per_particle_step']:.3f} us per particle-step; frames "
              f"built/reused/repaired {h['built']}/{h['reused']}/{h['repaired']}", flush=True)
    res[f"wall_s_{args.part}"] = time.time() - t0
    save_json(res, path)
    print(f"wrote {path} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
