"""Side-by-side cost of two builds of chiralgran on the same scene (issue 9 acceptance: the
engine split must not cost more than 3 % per particle-step).

Each tree is a checkout with its compiled extensions built in place
(``python setup.py build_ext --inplace``).  For every repeat the two trees are timed in
turn, each in its own subprocess (``PYTHONPATH=<tree>``), on the 4,000-disc throughput
scene of benchmarks/throughput.py (triangular lattice, 6 contacts per disc, SLLOD
oscillatory shear, serial); the minimum CPU time per particle-step over the repeats is
kept.  With ``--callgrind`` the instruction count per particle-step of the compiled step
loop is also measured (independent of the machine's load).  The check that both trees
compute the same trajectory (a hash of the final state) is printed with the result.

    python benchmarks/compare_builds.py --tree OLD_CHECKOUT --tree NEW_CHECKOUT \\
        [--n 4000] [--steps 2000] [--repeat 5] [--callgrind] [--out results.json]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r'''
import hashlib, os, sys, time
import numpy as np
import chiralgran as cg
nx = {nx}; ny = {ny}
phi = np.pi / (np.sqrt(3) / 2 * 1.986 ** 2)
atoms = cg.build.triangular_lattice(nx, ny, phi)
atoms.calc = cg.ChiralGranular(kn=1.0, kt=10.0, zeta_n=1.0, zeta_t=0.5, mu=1.0, eps=0.6,
                               nthreads=1)
dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0))
eng = dyn._engine if hasattr(dyn, "_engine") else dyn.engine
eng.run(100)
t0, c0 = time.perf_counter(), time.process_time()
code, done = eng.run({steps})
t1, c1 = time.perf_counter(), time.process_time()
assert code == 0
g = eng.get_state()
h = hashlib.sha256()
for k in ("pos", "vel", "omega", "theta"):
    h.update(np.ascontiguousarray(g[k]).tobytes())
print("RESULT", len(atoms), t1 - t0, c1 - c0, h.hexdigest()[:16], os.getloadavg()[0])
'''

RUN_SYMBOL = "__pyx_pw_10chiralgran_7_engine_6Engine_*run"


def child(tree, nx, ny, steps, callgrind=False):
    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "child.py"
        script.write_text(CHILD.format(nx=nx, ny=ny, steps=steps))
        env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1",
                   CHIRALGRAN_NUM_THREADS="1")
        cmd = [sys.executable, str(script)]
        if callgrind:
            out = Path(d) / "cg.out"
            cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                   f"--toggle-collect={RUN_SYMBOL}"] + cmd
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=d)
        m = re.search(r"RESULT (\d+) (\S+) (\S+) (\S+) (\S+)", p.stdout)
        if m is None:
            raise RuntimeError(f"child failed in {tree}:\n{p.stdout}\n{p.stderr}")
        n, wall, cpu, digest, load = m.groups()
        res = dict(n=int(n), wall=float(wall), cpu=float(cpu), digest=digest,
                   load=float(load))
        if callgrind:
            res["instructions"] = int(re.search(r"Collected : (\d+)", p.stderr).group(1))
        return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tree", action="append", required=True,
                    help="a source tree with built extensions (give two)")
    ap.add_argument("--n", type=int, default=4000, help="approximate number of discs")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--callgrind", action="store_true")
    ap.add_argument("--callgrind-steps", type=int, default=200)
    ap.add_argument("--out", default=None, help="JSON file for the results")
    a = ap.parse_args(argv)
    if len(a.tree) != 2:
        ap.error("give exactly two --tree")
    side = int(round((a.n / 1.0) ** 0.5))
    nx, ny = side, side + side % 2
    names = ["A", "B"]
    rows = {k: [] for k in names}
    for rep in range(a.repeat):
        for k, tree in zip(names, a.tree):
            r = child(tree, nx, ny, a.steps)
            rows[k].append(r)
            print(f"[rep {rep}] {k}: {r['cpu'] / (r['n'] * a.steps) * 1e6:.4f} us CPU / "
                  f"particle-step (wall {r['wall']:.2f} s, load {r['load']:.1f}, "
                  f"state {r['digest']})", flush=True)
    best = {k: min(r["cpu"] for r in rows[k]) / (rows[k][0]["n"] * a.steps) * 1e6
            for k in names}
    same = len({r["digest"] for k in names for r in rows[k]}) == 1
    out = dict(date=time.strftime("%Y-%m-%d %H:%M"), n=rows["A"][0]["n"], steps=a.steps,
               repeat=a.repeat, us_cpu_min=best, ratio_B_over_A=best["B"] / best["A"],
               same_trajectory=same, runs=rows)
    print(f"min CPU us / particle-step: A {best['A']:.4f}, B {best['B']:.4f}, "
          f"B / A = {best['B'] / best['A']:.4f}; same final state: {same}")
    if a.callgrind:
        ins = {k: child(t, nx, ny, a.callgrind_steps, callgrind=True)["instructions"]
               / (rows["A"][0]["n"] * a.callgrind_steps) for k, t in zip(names, a.tree)}
        out["instructions_per_particle_step"] = ins
        out["instruction_ratio_B_over_A"] = ins["B"] / ins["A"]
        print(f"callgrind instructions / particle-step: A {ins['A']:.1f}, B {ins['B']:.1f}, "
              f"B / A = {ins['B'] / ins['A']:.4f}")
    if a.out:
        Path(a.out).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
