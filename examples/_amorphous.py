"""Helpers shared by the amorphous-packing scripts of ``examples/`` (issue 12; not an
example itself): the scene, the command line, stroboscopic runs and safe result files.

The scene is the paper's amorphous system (SM "Amorphous systems"): a 50:50 bidisperse
packing of radii 1 and 1.4 (density 1, masses pi R^2) at phi = 0.85, just above jamming
(phi_J ~ 0.84; the deepest overlap after the frictionless relaxation is ~4 % of the small
radius, the mean ~1 %, as the 1.4 % of the paper's lattice at phi = 0.92), the default
contact parameters (chiralgran.defaults.MODEL, kt = 10), no drag, dt = 0.01, T_d = 1.
"""
import argparse
import json
import os
import time

import numpy as np

import chiralgran as cg
from chiralgran.results import to_json, write_json

#: the amorphous scene of these scripts
SCENE = dict(phi=0.85, radii=(1.0, 1.4), fraction=0.5, dt=0.01, period=1.0)


def parser(doc, name):
    """Parser with ``--out`` (a folder; default ``chiralgran_figures`` in the working
    folder, as the other examples) and ``--quick``."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", default="chiralgran_figures",
                    help=f"output folder for {name}.png/.json (e.g. docs/figures)")
    ap.add_argument("--quick", action="store_true", help="a small, fast version of the run")
    return ap


def paths(out, name):
    """(png, json, partial-json) paths of ``name`` in the folder ``out`` (created)."""
    os.makedirs(out, exist_ok=True)
    base = os.path.join(out, name)
    return base + ".png", base + ".json", base + ".partial.json"


#: write ``data`` as JSON to ``path`` atomically (an interrupted run never leaves a
#: truncated file)
write_atomic = write_json


def load_partial(path, config):
    """Cases already finished by an interrupted run with the same ``config`` (or {})."""
    if not os.path.exists(path):
        return {}
    with open(path) as fh:
        d = json.load(fh)
    return d.get("cases", {}) if d.get("config") == json.loads(to_json(config)) else {}


def packing(n, seed, phi=SCENE["phi"], **model):
    """The bidisperse scene with a ChiralGranular calculator (``model`` overrides)."""
    atoms = cg.build.bidisperse_packing(n, phi, radii=SCENE["radii"],
                                        fraction=SCENE["fraction"], seed=seed)
    atoms.calc = cg.ChiralGranular(**model)
    return atoms


class Stroboscope:
    """Snapshots (positions, angles, cell) once per drive period, at the same phase."""

    def __init__(self, atoms, dyn):
        self.atoms, self.dyn = atoms, dyn
        self.pos, self.theta, self.cells, self.times = [], [], [], []
        self.wall = 0.0

    def __call__(self):
        t = time.perf_counter()
        a = self.atoms
        self.pos.append(a.positions[:, :2].copy())
        self.theta.append(a.arrays["angles"].copy())
        self.cells.append(a.cell.array.copy())
        self.times.append(self.dyn.time)
        self.wall += time.perf_counter() - t

    def frame(self, k):
        """Snapshot k as a new ``Atoms`` (positions and cell; masses and radii kept)."""
        b = self.atoms.copy()
        b.calc = None
        b.set_cell(self.cells[k], scale_atoms=False)
        p = np.zeros((len(b), 3))
        p[:, :2] = self.pos[k]
        b.positions = p
        b.arrays["angles"] = self.theta[k].copy()
        b.info["time"] = self.times[k]
        return b


def drive_run(atoms, amplitude, periods, equilibrate=0, strobe=True):
    """Drive ``atoms`` by SLLOD oscillatory shear; returns (dyn, Stroboscope or None,
    wall seconds of the dynamics).  Snapshots every period after ``equilibrate``."""
    nsp = int(round(SCENE["period"] / SCENE["dt"]))
    dyn = cg.DrivenDynamics(atoms, SCENE["dt"],
                            drive=cg.OscillatoryShear(amplitude, SCENE["period"]))
    t0 = time.perf_counter()
    if equilibrate:
        dyn.run(equilibrate * nsp)
    st = None
    if strobe:
        st = Stroboscope(atoms, dyn)
        if dyn.nsteps:                  # at step 0 the run itself calls the observers
            st()
        dyn.attach(st, interval=nsp)
    dyn.run(periods * nsp)
    wall = time.perf_counter() - t0 - (st.wall if st else 0.0)
    return dyn, st, wall
