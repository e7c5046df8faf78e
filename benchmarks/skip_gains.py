#!/usr/bin/env python
"""Cost of each optional feature, as callgrind instruction counts (noise-free).

The throughput scene (benchmarks/throughput.py) at N ~ 1000, 100 steps (the list is
built when the dynamics is created, before collection starts),
each variant in its own `valgrind --tool=callgrind` process with collection switched on
only inside Engine.run.  Instructions per particle-step are independent of the machine
load (wall times on this shared 2-core machine are not); they are a proxy for time
(memory stalls are not counted).

    python benchmarks/skip_gains.py               # ~5 min (valgrind)
Writes benchmarks/results/skip_gains.json.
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
sys.path.insert(0, str(HERE))
from throughput import VARIANTS  # noqa: E402

CHILD = r'''
import sys
sys.path.insert(0, {here!r})
from throughput import make_dynamics
atoms, dyn = make_dynamics({n}, 1, {variant!r})
dyn._engine.run({steps})
print("N", len(atoms))
'''
RUN_SYMBOL = "__pyx_pw_10chiralgran_7_engine_6Engine_*run"


def count(variant, n=1000, steps=100):
    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "child.py"
        script.write_text(CHILD.format(here=str(HERE), variant=variant, n=n, steps=steps))
        out = Path(d) / "cg.out"
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(HERE)]),
                   OMP_NUM_THREADS="1")
        p = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                            f"--toggle-collect={RUN_SYMBOL}", sys.executable, str(script)],
                           env=env, capture_output=True, text=True)
        m = re.search(r"Collected : (\d+)", p.stderr)
        natoms = int(re.search(r"N (\d+)", p.stdout).group(1))
        return int(m.group(1)) / (natoms * steps), natoms


def main():
    rows = {}
    for v in VARIANTS:
        ipps, natoms = count(v)
        rows[v] = ipps
        print(f"{v:<30} {ipps:8.1f} instructions / particle-step "
              f"({ipps / rows['default']:.2f} x default)", flush=True)
    out = HERE / "results" / "skip_gains.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(n=natoms, instructions_per_particle_step=rows), indent=1))


if __name__ == "__main__":
    main()
