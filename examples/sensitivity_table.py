"""Sensitivity of the measured moduli to every protocol choice and to kt, phi, N.

Each row changes one thing relative to the base (8x8 lattice, eps = 0.6, kt = 10,
phi = 0.92, gamma_d = 1e-3, step 1e-5, 4 monotonic steps, relax 50 T, average 50 T,
equilibrate 200 T).  Prints the markdown table used in docs/validation.md, writes
sensitivity.json and ko_over_g_vs_kt.png to --out (default figures/ in the
working folder; docs: ``--out docs/figures``).  ~7 min with 2 workers (measured 406 s)
(chiral sense = sign of the trial force):

    python examples/sensitivity_table.py [--workers 2] [--out docs/figures]
"""
import argparse
import json
import os
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

OUT = "figures"          # examples/_common.OUT_DIR
BASE = dict(eps=0.6, kt=10.0, phi=0.92, n=8, step=1e-5, nsteps=4, alternate=False,
            relax=50, average=50, equilibrate=200)
ROWS = [
    {}, {"relax": 10}, {"relax": 200}, {"relax": 1000}, {"average": 10}, {"step": 1e-6}, {"step": 1e-4},
    {"step": 1e-3}, {"alternate": True}, {"nsteps": 8}, {"n": 4}, {"n": 16},
    {"n": 32}, {"n": 64},
    {"kt": 20}, {"kt": 30, "step": 1e-6}, {"kt": 50, "step": 1e-6}, {"kt": 100},
    {"kt": 100, "step": 1e-6}, {"kt": 100, "step": 1e-7}, {"kt": 100, "step": 1e-6, "relax": 200},
    {"phi": 0.91}, {"phi": 0.93}, {"phi": 0.91, "kt": 100, "step": 1e-6},
    {"phi": 0.93, "kt": 100, "step": 1e-6},
    {"eps": 0.0}, {"eps": 0.0, "step": 1e-6}, {"eps": 0.0, "step": 1e-6, "relax": 200, "average": 100},
    {"eps": 0.0, "kt": 100, "step": 1e-6},
]


def one(change):
    from chiralgran.build import lattice_scene
    from chiralgran.measure import ElasticTensor
    p = dict(BASE, **change)
    atoms = lattice_scene(p["n"], p["n"], phi=p["phi"], eps=p["eps"], kt=p["kt"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        et = ElasticTensor(step=p["step"], nsteps=p["nsteps"], alternate=p["alternate"],
                           relax=p["relax"], average=p["average"],
                           equilibrate=p["equilibrate"]).compute(atoms)
    m, C = et.moduli, et.C
    spread = max(float(np.max(v["spread"])) for v in et.linearity.values())
    return dict(change=change, params=p, G1=m["G1"], G2=m["G2"], Ke=m["Ke"], Ko=m["Ko"],
                Ko_err=et.moduli_err["Ko"], KoG=et.Ko_over_G, C20=C[2, 0], C30=C[3, 0],
                A=m["A"], B=m["B"], Omega=et.Omega, linear=et.linear, spread=spread,
                wall=et.wall_time)


def table(rows):
    lines = ["| change from base | G1 | G2 | Ke | Ko/G | C20 | C30 | Omega | linear (spread) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ch = ", ".join(f"{k}={v}" for k, v in r["change"].items()) or "base"
        lines.append(f"| {ch} | {r['G1']:.4f} | {r['G2']:.4f} | {r['Ke']:+.4f} | "
                     f"{r['KoG']:+.3f} | {r['C20']:+.4f} | {r['C30']:+.4f} | "
                     f"{r['Omega']:+.2e} | {'yes' if r['linear'] else 'NO'} "
                     f"({r['spread']:.2g}) |")
    return "\n".join(lines)


def figure(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    ymax = 0.6
    for phi, mk in ((0.91, "s"), (0.92, "o"), (0.93, "^")):
        best = {}                  # one point per kt: the linear run with the smallest step
        for r in rows:
            q = r["params"]
            if (q["phi"] == phi and q["eps"] == 0.6 and r["linear"] and q["n"] == 8
                    and set(r["change"]) <= {"kt", "step", "phi"} and q["step"] <= 1e-4
                    and (q["kt"] not in best or q["step"] < best[q["kt"]][0])):
                best[q["kt"]] = (q["step"], r["KoG"])
        pts = sorted((kt, v[1]) for kt, v in best.items())
        if pts:
            ax.plot(*zip(*pts), mk + "-", label=f"phi={phi}")
            ymax = max(ymax, 1.1 * max(p[1] for p in pts))
    ax.axhspan(0.4 * 0.85, 0.4 * 1.15, color="0.85", lw=0, label="0.4 ± 15 %")
    ax.axhline(0.4, color="k", ls="--", lw=0.8, label="paper / mu(1-eps)")
    ax.set_xscale("log")
    ax.set_xlabel("kt / kn")
    ax.set_ylabel("Ko / G")
    ax.set_ylim(min(0.0, min((r["KoG"] for r in rows if r["linear"]), default=0.0)), ymax)
    ax.legend(fontsize=8)
    ax.set_title("eps=0.6, gamma_d=1e-3, 8x8, linear runs, smallest step per kt",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=OUT, help="output folder (default %(default)s)")
    ap.add_argument("--from-json", action="store_true",
                    help="redraw the table and figure from OUT/sensitivity.json")
    a = ap.parse_args()
    if a.from_json:
        with open(os.path.join(a.out, "sensitivity.json")) as fh:
            rows = json.load(fh)
    else:
        with ProcessPoolExecutor(a.workers) as ex:
            rows = list(ex.map(one, ROWS))
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "sensitivity.json"), "w") as fh:
        json.dump(rows, fh, indent=1, default=float)
    figure(rows, os.path.join(a.out, "ko_over_g_vs_kt.png"))
    print(table(rows))
