#!/usr/bin/env python
"""Python-layer overhead of DrivenDynamics.run vs the compiled Engine.run, noise-free.

N = 256 (16 x 16 lattice, throughput scene), 4000 steps, no observers.  Three processes
under `valgrind --tool=callgrind` count all instructions of: set-up only; set-up +
engine.run(4000); set-up + dyn.run(4000) (and 40 x dyn.run(100), i.e. returning to
Python every 100 steps as with an observer at interval 100).  The overhead ratio is
(instructions of the run) / (instructions of engine.run).  Timings of the same
comparison are in benchmarks/throughput.py (`Python layer`), but on this shared machine
their noise (+-20 %) exceeds the effect.

    python benchmarks/python_overhead.py          # ~3 min
Writes benchmarks/results/python_overhead.json.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

SETUP = r'''
import sys, numpy as np
sys.path.insert(0, {here!r})
import chiralgran as cg

from throughput import SCENE, DT, AMP, PERIOD
phi = np.pi / (np.sqrt(3) / 2 * 1.986 ** 2)
atoms = cg.build.triangular_lattice(16, 16, phi)
atoms.calc = cg.ChiralGranular(**SCENE, nthreads=1)
dyn = cg.DrivenDynamics(atoms, DT, drive=cg.OscillatoryShear(AMP, PERIOD))
eng = dyn._engine
dyn.run(10)
'''
CASES = {"setup": "", "engine.run(4000)": "eng.run(4000)",
         "DrivenDynamics.run(4000)": "dyn.run(4000)",
         "40 x DrivenDynamics.run(100)": "for _ in range(40): dyn.run(100)"}


def instructions(code):
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "c.py"
        f.write_text(SETUP.format(here=str(HERE)) + code + "\n")
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(HERE)]),
                   OMP_NUM_THREADS="1")
        p = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={d}/o",
                            sys.executable, str(f)], env=env, capture_output=True, text=True)
        return int(re.search(r"Collected : (\d+)", p.stderr).group(1))


def main():
    counts = {k: instructions(v) for k, v in CASES.items()}
    base = counts["engine.run(4000)"] - counts["setup"]
    res = {}
    for k in CASES:
        if k == "setup":
            continue
        net = counts[k] - counts["setup"]
        res[k] = dict(instructions_per_step=net / 4000, ratio=net / base)
        print(f"{k:<32} {net / 4000:10.0f} instructions/step  ({net / base:.4f} x engine.run)")
    out = HERE / "results" / "python_overhead.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(n=256, counts=counts, result=res), indent=1))


if __name__ == "__main__":
    main()
