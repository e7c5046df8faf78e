"""Cost of wall particles: BoundaryShear walls are not integrated and wall-wall pairs are
never listed.  Compares callgrind instruction counts per particle-step of the engine's step
loop for a 32 x 32 lattice (pbc x only) whose top and bottom 8 rows are walls, against the
same packing with every disc integrated (no walls).

    python benchmarks/skip_walls.py        # ~1 min (valgrind) -> results/skip_walls.json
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
CHILD = r'''
import numpy as np
import chiralgran as cg
from chiralgran._inspect import view
atoms = cg.build.triangular_lattice(32, 32, 0.92)
atoms.pbc = (True, False, False)
atoms.calc = cg.ChiralGranular(kn=1, kt=10, zeta_n=1, zeta_t=0.5, mu=1, eps=0.6, nthreads=1)
h = 8 * np.sqrt(3) / 2 * cg.build.lattice_spacing(0.92)       # 8 rows
drive = cg.BoundaryShear(1e-3, 1.0, thickness=h) if {walls!r} else None
dyn = cg.DrivenDynamics(atoms, 0.01, drive=drive)
print("walls", int((~view(dyn).mobile).sum()), "pairs", view(dyn).npairs)
dyn._engine.run(100)
print("N", len(atoms))
'''
RUN_SYMBOL = "__pyx_pw_10chiralgran_7_engine_6Engine_*run"


def count(walls, steps=100):
    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "child.py"
        script.write_text(CHILD.format(walls=walls))
        out = Path(d) / "cg.out"
        env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")
        p = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                            f"--toggle-collect={RUN_SYMBOL}", sys.executable, str(script)],
                           env=env, capture_output=True, text=True)
        m = re.search(r"Collected : (\d+)", p.stderr)
        n = int(re.search(r"N (\d+)", p.stdout).group(1))
        nw, npairs = map(int, re.search(r"walls (\d+) pairs (\d+)", p.stdout).groups())
        return int(m.group(1)) / (n * steps), nw, npairs


def main():
    rows = {}
    for walls in (False, True):
        ipps, nw, npairs = count(walls)
        rows["walls" if walls else "all integrated"] = dict(
            instructions_per_particle_step=ipps, wall_discs=nw, listed_pairs=npairs)
        print(f"{'walls' if walls else 'all integrated':<16} {ipps:8.1f} instructions / "
              f"particle-step, {nw} wall discs, {npairs} listed pairs", flush=True)
    out = HERE / "results" / "skip_walls.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
