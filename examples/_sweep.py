"""Helpers shared by the sweep-based figure scripts of ``examples/`` (not an example).

The scene of the paper's Fig. 2-3 measurements as a scene dict (the TOML scene format of
docs/data.md), the command-line options every sweep script has (``--workers``,
``--scheduler``, ``--phases``, ``--from-store``) and the averaging over drive phases.
"""
import sys

import numpy as np

import chiralgran as cg

#: triangular lattice (bonds along x) under SLLOD oscillatory shear, gamma_d = 1e-3, T_d = 1
LATTICE_SCENE = {"lattice": {"nx": 8, "ny": 8, "phi": 0.92},
                 "model": {"eps": 0.6, "kt": 10.0},
                 "drive": {"type": "oscillatory", "amplitude": 1e-3, "period": 1.0},
                 "run": {"dt": 0.01}}


def scene(n):
    """:data:`LATTICE_SCENE` with an n x n lattice."""
    s = {k: dict(v) for k, v in LATTICE_SCENE.items()}
    s["lattice"].update(nx=n, ny=n)
    return s


def phases(k):
    """``k`` drive phases 2 pi j / k, j = 0 .. k-1 (rad); ``[0.0]`` for k = 1.

    A whole turn: at eps = 0 the phases phi and phi + pi are mirror images and give
    opposite spins (docs/validation.md, "Sweeps"), so only a whole turn averages them."""
    return [float(2 * np.pi * j / k) for j in range(k)]


def add_sweep_options(ap, workers=2):
    """``--workers``, ``--scheduler``, ``--phases``, ``--from-store`` on a parser."""
    ap.add_argument("--workers", type=int, default=workers,
                    help="local worker processes (default %(default)s)")
    ap.add_argument("--scheduler", default=None,
                    help="dask scheduler address tcp://HOST:8786 (default: a local pool)")
    ap.add_argument("--phases", type=int, default=1,
                    help="drive phases per point (2 pi j / K): K > 1 gives error bars over "
                         "phases (default 1: phase 0, the numbers of docs/validation.md)")
    ap.add_argument("--from-store", action="store_true",
                    help="only redraw the figure from the store (no simulation)")
    return ap


def run(args, scene_dict, grid, measure, store, protocol=None):
    """Run (or resume) one sweep of a script into ``store`` and print its summary."""
    if args.from_store:
        return None
    rep = cg.sweep.run(scene_dict, grid, measure, store, protocol=protocol,
                       executor=args.scheduler, workers=args.workers,
                       progress=sys.stderr.isatty())
    print(f"  sweep: {rep.summary()}")
    for params, err in rep.failures:
        print(f"  failed: {params}: {err}")
    return rep


def over_phases(table, by, values):
    """Rows of ``table`` grouped by the columns ``by``: for each result in ``values`` the
    mean over the drive phases (``name``), the standard error of that mean
    (``name_phase_sem``) and the spread (``name_phase_min`` / ``_max``); ``phases`` is the
    number of phases averaged.  With one phase the values are that row's, unchanged."""
    out = None
    for v in values:
        agg = cg.sweep.aggregate(table, by=by, value=v, err="")
        if out is None:
            out = [{b: agg[b][i] for b in by} | {"phases": int(agg["n"][i])}
                   for i in range(len(agg["n"]))]
        for i, row in enumerate(out):
            row[v] = float(agg["mean"][i])
            if agg["n"][i] > 1:
                row[v + "_phase_sem"] = float(agg["sem"][i])
                row[v + "_phase_min"] = float(agg["min"][i])
                row[v + "_phase_max"] = float(agg["max"][i])
    return out
