#!/usr/bin/env python
"""What a sweep costs: one process against a 2-worker local pool and a 2-worker dask
LocalCluster on the same sweep, and the driver's overheads (store rewrite per point,
pool start-up) that set the cost of a 200-point sweep.

The sweep: 16 points of the Fig. 3d-e protocol (8x8 lattice, measure "elastic", modes 2-3,
step 1e-7 x 4, relax 20 T, average 20 T, equilibrate 200 T; eps x kt grid), the same
points for every executor.  The three are timed side by side in the order A B C C B A
(serial, pool, dask) so that a change of machine load hits them alike; the speed-up is
the ratio of the summed wall times.  The stores of the three are checked to hold the same
numbers bit for bit.  The store rewrite is timed on a table of 200 rows of a real
"elastic" point (~120 columns).  Every store is written in a temporary folder inside the
output folder and removed.  On a shared machine the wall-time ratio measures the
scheduler: the script waits (up to --wait s) for the 1-minute load average to fall below
--max-load and records the load, and it also reports the CPU time the points got
(``cpu_time`` of the store), whose sum over wall time is the number of cores the sweep
actually had.  ~3 min on a quiet 2-core machine:

    python benchmarks/sweep_speedup.py [--out benchmarks/results] [--workers 2]
                                       [--max-load 0.5] [--wait 1800]

Writes sweep_speedup.json in --out (default benchmarks/results next to this script).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import chiralgran as cg

HERE = Path(__file__).resolve().parent
SCENE = {"lattice": {"nx": 8, "ny": 8, "phi": 0.92}, "model": {"eps": 0.6},
         "drive": {"type": "oscillatory", "amplitude": 1e-3, "period": 1.0},
         "run": {"dt": 0.01}}
PROTOCOL = {"step": 1e-7, "nsteps": 4, "relax": 20, "average": 20, "equilibrate": 200,
            "modes": [2, 3]}
GRID = {"model.kt": [10.0, 100.0], "model.eps": [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]}


def timed_sweep(kind, folder, workers, tag):
    store = os.path.join(folder, f"{kind}-{tag}.h5")
    if kind == "dask":
        from distributed import Client, LocalCluster
        t0 = time.perf_counter()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            t_start = time.perf_counter() - t0
            rep = cg.sweep.run(SCENE, GRID, "elastic", store, protocol=PROTOCOL,
                               executor=client)
        wall = time.perf_counter() - t0
    else:
        t0 = time.perf_counter()
        rep = cg.sweep.run(SCENE, GRID, "elastic", store, protocol=PROTOCOL,
                           executor="serial" if kind == "serial" else None,
                           workers=None if kind == "serial" else workers)
        wall = time.perf_counter() - t0
        t_start = None
    t = cg.sweep.load(store)
    assert rep.done == len(t) == 16, rep.summary()
    return {"kind": kind, "wall": wall, "cluster_start": t_start,
            "point_time": float(np.sum(t["wall_time"])),
            "cpu_time": float(np.sum(t["cpu_time"])), "store": store}


def write_cost(folder, nrows=200):
    """Seconds per ResultStore.put when the store holds ``nrows`` rows of an elastic point."""
    sweep = cg.sweep.Sweep(SCENE, {"model.eps": [0.6]}, "elastic", protocol=PROTOCOL)
    p, task = sweep.points[0], sweep.tasks[0]
    out = cg.sweep.evaluate(task)
    row = {"params": dict(p.params), "results": out["results"], "meta": dict(out["meta"])}
    path = os.path.join(folder, "write.h5")
    times = []
    with cg.sweep.ResultStore(path) as st:
        for k in range(nrows):
            r = {g: dict(v) for g, v in row.items()}
            r["meta"].update(point_id=f"{k:016x}", seed=0, index=k, attempts=1)
            t0 = time.perf_counter()
            st.put(r)
            times.append(time.perf_counter() - t0)
    ncols = sum(len(v) for v in row.values())
    return {"rows": nrows, "columns": ncols, "first": times[0], "last": times[-1],
                "total": float(np.sum(times)), "size_bytes": os.path.getsize(path)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "results"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-load", type=float, default=0.5)
    ap.add_argument("--wait", type=float, default=1800.0)
    args = ap.parse_args(argv)
    t_wait = time.time()
    while os.getloadavg()[0] > args.max_load and time.time() - t_wait < args.wait:
        time.sleep(10)
    load_before = os.getloadavg()
    quiet = load_before[0] <= args.max_load
    print(f"load average {load_before[0]:.2f} ({'quiet' if quiet else 'NOT quiet'} after "
          f"{time.time() - t_wait:.0f} s of waiting)")
    os.makedirs(args.out, exist_ok=True)
    folder = tempfile.mkdtemp(prefix="sweep-bench-", dir=args.out)
    try:
        order = ["serial", "pool", "dask", "dask", "pool", "serial"]
        runs = []
        for k, kind in enumerate(order):
            r = timed_sweep(kind, folder, args.workers, k)
            runs.append(r)
            print(f"{kind:6s} wall {r['wall']:6.1f} s, summed point time {r['point_time']:6.1f} s, "
                  f"cpu {r['cpu_time']:6.1f} s ({r['cpu_time'] / r['wall']:.2f} cores)"
                  + (f", cluster start {r['cluster_start']:.1f} s" if r["cluster_start"]
                     else ""))
        ref = cg.sweep.load(runs[0]["store"])
        for r in runs[1:]:
            t = cg.sweep.load(r["store"])
            for k in ref.results:
                assert np.array_equal(ref.results[k], t.results[k], equal_nan=True), k
        total = {kind: sum(r["wall"] for r in runs if r["kind"] == kind) for kind in order}
        points = {kind: sum(r["point_time"] for r in runs if r["kind"] == kind)
                  for kind in order}
        cpu = {kind: sum(r["cpu_time"] for r in runs if r["kind"] == kind) for kind in order}
        t0 = time.perf_counter()
        pool = cg.sweep.local_pool(args.workers)
        pool.submit(os.getpid).result()
        pool_start = time.perf_counter() - t0
        pool.shutdown()
        wc = write_cost(folder)
        load = os.getloadavg()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    res = {"points": 16, "workers": args.workers, "protocol": PROTOCOL, "grid": GRID,
               "runs": [{k: v for k, v in r.items() if k != "store"} for r in runs],
               "wall": {k: float(v) for k, v in total.items()},
               "summed_point_time": {k: float(v) for k, v in points.items()},
               "summed_cpu_time": {k: float(v) for k, v in cpu.items()},
               "cores_used": {k: float(cpu[k] / total[k]) for k in cpu},
               "load_before": load_before, "quiet": quiet,
               "speedup_pool": float(total["serial"] / total["pool"]),
               "speedup_dask": float(total["serial"] / total["dask"]),
               "per_point_serial": float(total["serial"] / 32),
               "pool_start": pool_start, "store_write_200_rows": wc, "load_average": load,
               "identical_results": True, "chiralgran_version": cg.__version__,
               "engine_id": cg.sweep.provenance()["engine_id"]}
    print(f"speed-up over one process: pool {res['speedup_pool']:.2f}x, dask "
          f"{res['speedup_dask']:.2f}x ({args.workers} workers); pool start {pool_start:.1f} s")
    print(f"store rewrite with {wc['rows']} rows x {wc['columns']} columns: "
          f"{1e3 * wc['last']:.1f} ms (first row {1e3 * wc['first']:.1f} ms), "
          f"{wc['size_bytes'] / 1e3:.0f} kB; all 200 puts {wc['total']:.1f} s")
    print("cores the points had (cpu / wall): " + ", ".join(
        f"{k} {res['cores_used'][k]:.2f}" for k in ("serial", "pool", "dask")))
    print(f"load average before {load_before}, after {load}")
    path = os.path.join(args.out, "sweep_speedup.json")
    with open(path, "w") as fh:
        json.dump(res, fh, indent=2)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
