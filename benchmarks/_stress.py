"""Shared helpers of the benchmarks/stress_*.py scripts (not a benchmark itself)."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

import chiralgran as cg
from chiralgran._inspect import view

HERE = Path(__file__).resolve().parent
PAPER = dict(kn=1.0, kt=100.0, zeta_n=1.0, zeta_t=0.5, mu=1.0, eps=0.6)


def peculiar(eng):
    """Velocities relative to the drive's streaming velocity L(t)(r - r_ref)."""
    L = eng.velocity_gradient(0)
    return eng.vel - (eng.pos - eng.rref) @ L.T


def energies(atoms, eng):
    ke = 0.5 * (eng.mass * (peculiar(eng) ** 2).sum(1)).sum()
    kr = 0.5 * (eng.inertia * eng.omega ** 2).sum()
    return ke + kr, atoms.get_potential_energy()


def max_overlap(eng):
    ii, jj, kk, _, st, _, _ = eng.pairs()
    if not len(ii):
        return 0.0
    H = eng.cell()[0]
    kk = kk.astype(int)
    k = np.stack([kk // 3 - 1, kk % 3 - 1], 1)
    d = eng.pos[ii] - eng.pos[jj] - k @ H.T
    ov = eng.radius[ii] + eng.radius[jj] - np.linalg.norm(d, axis=1)
    return float(max(0.0, (ov / np.minimum(eng.radius[ii], eng.radius[jj])).max()))


def finish(name, result, checks):
    """Print and record a stress test: checks is {description: bool}."""
    result = dict(result, checks={k: bool(v) for k, v in checks.items()},
                  passed=bool(all(checks.values())), date=time.strftime("%Y-%m-%d %H:%M"))
    out = HERE / "results" / f"stress_{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1, default=float))
    for k, v in result.items():
        if k != "checks":
            print(f"  {k}: {v}")
    for k, v in checks.items():
        print(f"  [{'PASS' if v else 'FAIL'}] {k}")
    print(f"stress_{name}: {'PASS' if result['passed'] else 'FAIL'}")
    return 0 if result["passed"] else 1


__all__ = ["cg", "np", "PAPER", "peculiar", "energies", "max_overlap", "finish", "sys", "view"]
