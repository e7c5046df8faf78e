"""Runs shared by the crystal-with-defects scripts (fig4a, fig4c, sm_stability,
sm_polycrystal_moduli); not an example itself.

Every scene is a function of one parameter point that returns a dict of numbers (and
short series), so that a sweep engine can call it point by point; the scripts loop over
points and keep each finished point in a JSON file of their output folder (written
atomically), so that a stopped study loses at most the point it was running.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import chiralgran as cg
from chiralgran.analysis import Defects, SpinMap
from chiralgran.checks import deepest_overlap
from chiralgran.results import write_json

#: the polycrystal scene (docs/validation.md, "Crystals with defects"): paper values where
#: it gives them (mu = 1, eps = 0.6, gamma_d = 1e-3, T_d = 1, dt = 0.01, no drag, N in
#: 1,000-4,000), the library defaults otherwise (kt = 10); phi, grains and the
#: preparation are not given by the paper
POLY = {
    "n": 2000,
    "phi": 0.90,
    "grains": 8,
    "seed": 1,
    "mu": 1.0,
    "eps": 0.6,
    "kt": 10.0,
    "zeta": 0.0,
    "zeta_r": 0.0,
    "amplitude": 1e-3,
    "period": 1.0,
    "dt": 0.01,
    "periods": 1000,
    "sample": 10,
    "min_distance": 0.75,
    "max_overlap": 0.25,
}


def parser(doc, name):
    """argparse parser with ``--out`` (a folder; default ``./<name>``)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument(
        "--out",
        default=os.path.join(os.getcwd(), name),
        help=f"output folder (PNG, JSON); default ./{name}",
    )
    return ap


#: write ``data`` as JSON atomically (a stopped run never leaves half a file)
save_json = write_json


def load_json(path, default=None):
    if not os.path.exists(path):
        return default
    with open(path) as fh:
        return json.load(fh)


def key_of(params):
    """Stable text key of a parameter point."""
    return json.dumps({k: params[k] for k in sorted(params)}, sort_keys=True)


class PointStore:
    """Finished points of a study in ``path`` (JSON: key -> result)."""

    def __init__(self, path):
        self.path = path
        self.data = load_json(path, {})

    def get(self, params):
        return self.data.get(key_of(params))

    def put(self, params, result):
        self.data[key_of(params)] = result
        save_json(self.data, self.path)

    def run(self, fn, params, label=""):
        got = self.get(params)
        if got is not None:
            return got
        t0 = time.time()
        res = fn(**params)
        print(f"  {label or key_of(params)}: {time.time() - t0:.0f} s", flush=True)
        self.put(params, res)
        return res


def polycrystal_atoms(
    n,
    phi,
    grains,
    seed,
    mu,
    eps,
    kt,
    zeta=0.0,
    zeta_r=0.0,
    min_distance=POLY["min_distance"],
    max_overlap=POLY["max_overlap"],
):
    """The polycrystal scene at one point: ``cg.build.polycrystal`` with its calculator
    (serial); the one scene of fig4a, sm_stability and sm_polycrystal_moduli."""
    atoms = cg.build.polycrystal(
        n, phi, grains, seed=seed, min_distance=min_distance, max_overlap=max_overlap
    )
    atoms.calc = cg.ChiralGranular(kt=kt, mu=mu, eps=eps, zeta=zeta, zeta_r=zeta_r, nthreads=1)
    return atoms


def polycrystal_point(
    n=2000,
    phi=0.90,
    grains=8,
    seed=1,
    mu=1.0,
    eps=0.6,
    kt=10.0,
    zeta=0.0,
    zeta_r=0.0,
    amplitude=1e-3,
    period=1.0,
    dt=0.01,
    periods=1000,
    sample=10,
    min_distance=0.75,
    max_overlap=0.25,
    frames=None,
    steady_fraction=0.2,
):
    """Drive a polycrystal and follow its order: one parameter point.

    Returns
    -------
    dict
        ``N``, ``deepest_overlap`` (after the preparation), series ``t``, ``n_defects``,
        ``n_dislocations``, ``psi6_mean_abs`` (mean |psi6_i|), ``psi6_global``
        (|mean psi6_i|), start and ``final`` values, ``steady`` (mean and std of the last
        ``steady_fraction`` of the samples), ``Omega`` (mean spin over the run), ``wall_s``
        and ``analysis_s`` (time spent in the analysis).  With ``frames`` (a list), copies
        of the sampled atoms are appended to it.
    """
    t0 = time.time()
    atoms = polycrystal_atoms(
        n, phi, grains, seed, mu, eps, kt, zeta, zeta_r, min_distance, max_overlap
    )
    worst = deepest_overlap(atoms)
    drive = cg.OscillatoryShear(amplitude, period) if amplitude > 0 else None
    dyn = cg.DrivenDynamics(atoms, dt, drive=drive)
    nsp = round(period / dt)
    d = Defects()
    rows = []
    spent = [0.0]
    th0 = atoms.arrays["angles"].copy()

    def observe():
        ta = time.process_time()
        s = d.compute(atoms).summary()
        spent[0] += time.process_time() - ta
        rows.append(
            (dyn.time, s["n_defects"], s["n_dislocations"], s["psi6_mean_abs"], s["psi6_global"])
        )
        if frames is not None:
            f = atoms.copy()
            f.info.update(time=dyn.time, step=dyn.nsteps)
            frames.append(f)

    dyn.attach(observe, interval=nsp * int(sample))
    dyn.run(nsp * int(periods))
    r = np.array(rows)
    k = max(1, round(steady_fraction * len(r)))
    tail = r[-k:]
    omega = float(((atoms.arrays["angles"] - th0) / dyn.time).mean()) if dyn.time else 0.0
    names = ("n_defects", "n_dislocations", "psi6_mean_abs", "psi6_global")
    return dict(
        N=len(atoms),
        deepest_overlap=worst,
        t=r[:, 0],
        **{nm: r[:, c + 1] for c, nm in enumerate(names)},
        start={nm: float(r[0, c + 1]) for c, nm in enumerate(names)},
        final={nm: float(r[-1, c + 1]) for c, nm in enumerate(names)},
        steady={
            nm: [float(tail[:, c + 1].mean()), float(tail[:, c + 1].std())]
            for c, nm in enumerate(names)
        },
        Omega=omega,
        wall_s=time.time() - t0,
        analysis_s=spent[0],
        reused=[d._neighbors.n_built, d._neighbors.n_reused, d._neighbors.n_repaired],
    )


def spin_map_point(atoms, amplitude=1e-3, period=1.0, dt=0.01, equilibrate=50, average=100):
    """Per-disc emergent spin of ``atoms`` (calculator attached) from angles sampled once
    per period, and |psi6| at the end: returns (SpinMap, |psi6| (N,), positions)."""
    dyn = cg.DrivenDynamics(atoms, dt, drive=cg.OscillatoryShear(amplitude, period))
    nsp = round(period / dt)
    dyn.run(nsp * int(equilibrate))
    th, ts = [], []

    def grab():
        th.append(atoms.arrays["angles"].copy())
        ts.append(dyn.time)

    dyn.attach(grab, interval=nsp)
    dyn.run(nsp * int(average))
    sm = SpinMap().compute(np.array(th), np.array(ts), atoms.positions[:, :2])
    return sm, np.abs(Defects().compute(atoms).psi6), atoms.positions[:, :2].copy()
