#!/usr/bin/env python
"""OpenMP speedup of chiralgran (2 threads vs 1) on the throughput scene, quiet machine only.

With 2 threads on a 2-core machine every OpenMP barrier waits for the other thread; if
another job holds a core, that wait is a scheduler time slice and 2 threads are *slower*
than 1.  This script therefore polls the 1-minute load average and measures only when it
is below --max-load (default 0.5), for at most --wait seconds; otherwise it measures
anyway and says so.  It also reports the CPU-time efficiency cpu(1 thread) / cpu(2
threads); on a quiet machine 2 x that number bounds the speedup (under load, threads
spinning at barriers inflate cpu(2 threads), so it means little there).

    python benchmarks/omp_speedup.py --n 16000 64000 --wait 1800

Writes benchmarks/results/omp_speedup.json.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from throughput import run_cg, steps_for  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[16000, 64000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-load", type=float, default=0.5)
    ap.add_argument("--wait", type=float, default=1800.0)
    ap.add_argument("--json", default=str(HERE / "results" / "omp_speedup.json"))
    a = ap.parse_args(argv)
    t0 = time.time()
    while os.getloadavg()[0] >= a.max_load and time.time() - t0 < a.wait:
        time.sleep(10)
    load = os.getloadavg()[0]
    quiet = load < a.max_load
    print(f"load average {load:.2f} ({'quiet' if quiet else 'NOT quiet: timings unreliable'})")
    out = dict(quiet=quiet, load_start=load, runs=[])
    for n in a.n:
        s = steps_for(n)
        best = {}
        for _ in range(a.repeat):
            for nt in (1, 2):
                r = run_cg(n, s, nthreads=nt)
                out["runs"].append(r)
                b = best.setdefault(nt, dict(us=1e9, us_cpu=1e9, load=0.0))
                b["us"] = min(b["us"], r["us"])
                b["us_cpu"] = min(b["us_cpu"], r["us_cpu"])
                b["load"] = max(b["load"], r["loadavg"])
        sp = best[1]["us"] / best[2]["us"]
        eff = best[1]["us_cpu"] / best[2]["us_cpu"]
        print(f"N={n}: 1 thread {best[1]['us']:.4f} us, 2 threads {best[2]['us']:.4f} us wall "
              f"-> speedup {sp:.2f} (max load {max(best[1]['load'], best[2]['load']):.2f}); "
              f"CPU efficiency {eff:.2f} -> idle-machine bound {2 * eff:.2f}")
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
