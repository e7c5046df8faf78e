#!/usr/bin/env python
"""Data-layer numbers quoted in docs/data.md and docs/performance.md (~30 s):

* memory per disc of a scene run (engine, atoms, contacts): the basis of
  ``chiralgran.scene.BYTES_PER_DISC``, measured as the growth of the resident set size of
  a fresh process that builds a scene, runs 10 steps and evaluates its contacts;
* ``chiralgran view`` of one frame of a 2001-frame trajectory: reading that frame (what
  view does) against reading every frame (what it did), side by side in one run.

    python benchmarks/data_layer.py [--out benchmarks/results/data_layer.json]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

MEM = """
import os, sys
from chiralgran.scene import parse_scene, build_scene
def rss():
    with open('/proc/self/statm') as fh:
        return int(fh.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')
n = int(sys.argv[1])
r0 = rss()
sc = parse_scene({"lattice": {"nx": n, "ny": n, "phi": 0.9},
                  "run": {"dt": 0.01, "steps": 10}, "output": {}})
atoms, dyn = build_scene(sc)
dyn.run(10)
dyn.contacts()
print((rss() - r0) / n**2)
"""


def memory_per_disc(sizes):
    out = {}
    for n in sizes:
        res = subprocess.run([sys.executable, "-c", MEM, str(n)], capture_output=True,
                             text=True, check=True)
        out[n * n] = float(res.stdout.strip())
    return out


def view_one_frame(frames=2001, n=16):
    import chiralgran as cg
    from chiralgran.h5md import H5MDReader, H5MDWriter, read_h5md
    from chiralgran.view import save_png
    with tempfile.TemporaryDirectory() as d:
        a = cg.build.triangular_lattice(n, n, 0.92)
        a.calc = cg.ChiralGranular(eps=0.6, nthreads=1)
        dyn = cg.DrivenDynamics(a, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0))
        w = H5MDWriter(os.path.join(d, "run.h5"), a, dyn=dyn)
        dyn.attach(w, interval=10)
        dyn.run(10 * (frames - 1))
        w.close()
        path = os.path.join(d, "run.h5")
        times = {}
        for label in ("one frame (H5MDReader)", "every frame (read_h5md)") * 2:
            t0 = time.perf_counter()
            if label.startswith("one"):
                with H5MDReader(path) as r:
                    save_png(r, os.path.join(d, "a.png"))
            else:
                save_png(read_h5md(path), os.path.join(d, "b.png"))
            times.setdefault(label, []).append(time.perf_counter() - t0)
        return {"frames": frames, "discs": n * n,
                "seconds": {k: min(v) for k, v in times.items()}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="data_layer.json", help="JSON path")
    args = ap.parse_args(argv)
    data = {"bytes_per_disc": memory_per_disc((100, 300)), "view": view_one_frame()}
    s = data["view"]["seconds"]
    data["view"]["ratio"] = s["every frame (read_h5md)"] / s["one frame (H5MDReader)"]
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(data, fh, indent=1)
    print(json.dumps(data, indent=1))


if __name__ == "__main__":
    main()
