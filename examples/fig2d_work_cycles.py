"""Paper Fig. 2d: work per quasistatic strain cycle against Ko x area.

Square loops in the (e2, e3) plane (sides 1e-5 ... 1e-4, two steps per edge) walked in
step strains on top of the drive of the default scene (16x16 lattice, phi = 0.92,
gamma_d = 1e-3, T_d = 1) with :class:`chiralgran.cycles.StrainCycle`: relax 50 periods
after every step, then average the IK stress over 10 whole periods.  W = (1/2) oint
sigma_a de_a against -Ko x (signed area), Ko measured with ``ElasticTensor`` (modes 2, 3) on
the same lattice; both senses of the loop; eps = 0.6, -0.6 and the passive eps = 0 (after
500 periods: the passive lattice locks after ~450, docs/validation.md); for the passive
lattice also the loops mirrored to e3 < 0 (the mirror y -> -y maps a counterclockwise loop
at e3 > 0 onto a clockwise one at e3 < 0).  ~4 min on one core:

    python examples/fig2d_work_cycles.py --out docs/figures
"""
import argparse
import os
import time
import warnings

import numpy as np

import chiralgran as cg
from chiralgran import theory as th
from chiralgran.cycles import StrainCycle, square_loop
from chiralgran.results import write_json

NAME = "fig2d_work_cycles"
SIDES = (1e-5, 2.5e-5, 5e-5, 7.5e-5, 1e-4)
EQUILIBRATE = 500


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figures", help="output folder (PNG and JSON)")
    ap.add_argument("--n", type=int, default=16, help="lattice nx = ny")
    ap.add_argument("--plot-only", action="store_true", help="redraw from the JSON in --out")
    args = ap.parse_args()
    if args.plot_only:
        import json
        with open(os.path.join(args.out, NAME + ".json")) as fh:
            plot(os.path.join(args.out, NAME + ".png"), json.load(fh))
        return
    t0 = time.time()
    n = args.n
    out = {"n": n, "sides": SIDES, "equilibrate": EQUILIBRATE, "cases": {}, "Ko": {}}
    for eps in (0.6, -0.6, 0.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")       # the passive twin's linearity warning
            et = cg.measure.ElasticTensor(step=1e-6, nsteps=2, relax=50, average=20,
                                          equilibrate=EQUILIBRATE, modes=(2, 3)).compute(
                cg.build.lattice_scene(n, n, eps=eps))
        Ko, Ko_err = et.moduli["Ko"], et.moduli_err["Ko"]
        out["Ko"][f"{eps:g}"] = {"Ko": Ko, "Ko_err": Ko_err, "G": et.G}
        print(f"eps={eps}: Ko = {Ko:.6f} +- {Ko_err:.1e} (ElasticTensor)")
        halves = ("e3>0", "e3<0") if eps == 0.0 else ("e3>0",)
        for half in halves:
            flip = np.array([1.0, 1.0 if half == "e3>0" else -1.0])
            for sense in ("ccw", "cw"):
                rows = []
                for side in SIDES:
                    v = square_loop(side, sense) * flip
                    if half == "e3<0":      # keep the sense: the mirror reverses it
                        v = np.vstack([v[:1], v[:0:-1]])
                    c = StrainCycle(v, substeps=2, relax=50, average=10,
                                    equilibrate=EQUILIBRATE).compute(
                        cg.build.lattice_scene(n, n, eps=eps))
                    rows.append({"side": side, "area": c.signed_area, "W": c.work,
                                 "W_err": c.work_err, "Ko_from_W": c.Ko,
                                 "W_predicted": th.odd_cycle_work(Ko, c.signed_area),
                                 "closure": c.closure, "wall_time": c.wall_time})
                    print(f"  {sense} {half}: side {side:.1e} W = {c.work:+.4e} "
                          f"+- {c.work_err:.1e}  -Ko area = "
                          f"{th.odd_cycle_work(Ko, c.signed_area):+.4e}  Ko_W = {c.Ko:+.5f}")
                out["cases"][f"eps={eps:g} {sense} {half}"] = rows
    os.makedirs(args.out, exist_ok=True)
    plot(os.path.join(args.out, NAME + ".png"), out)
    out["wall_s"] = time.time() - t0
    write_json(out, os.path.join(args.out, NAME + ".json"))
    print(f"wrote {args.out}/{NAME}.png and .json ({out['wall_s']:.0f} s)")


def plot(path, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    style = {"0.6": "C0", "-0.6": "C3", "0": "0.4"}
    for key, rows in out["cases"].items():
        eps, sense, half = key.split()
        eps = eps.split("=")[1]
        area = np.array([r["area"] for r in rows])
        W = np.array([r["W"] for r in rows])
        side = np.array([r["side"] for r in rows])
        mk = {"ccw": "o", "cw": "s"}[sense]
        fill = "full" if half == "e3>0" else "none"
        lab = f"eps = {eps}, {sense}, {half}"
        if eps != "0":
            ax[0].plot(area, -W, mk, color=style[eps], fillstyle=fill, label=lab)
        ax[1].plot(side, -W / area, mk, color=style[eps], fillstyle=fill, label=lab, ms=5)
    a_max = max(abs(r["area"]) for rows in out["cases"].values() for r in rows)
    x = np.linspace(-a_max, a_max, 50)
    for eps, d in out["Ko"].items():
        if eps != "0":
            ax[0].plot(x, d["Ko"] * x, "-", color=style[eps], lw=0.8,
                       label=f"Ko x area, Ko = {d['Ko']:+.4f} (ElasticTensor)")
            ax[1].axhline(d["Ko"], color=style[eps], lw=0.8)
    ax[1].axhline(0.0, color="0.4", lw=0.8)
    ax[0].set_xlabel("signed area in (e2, e3) (> 0: counterclockwise)")
    ax[0].set_ylabel("work given per cycle, -W = -(1/2) oint sigma_a de_a")
    ax[0].set_title("driven lattice: W = -Ko x signed area")
    ax[0].legend(fontsize=7)
    ax[1].set_xscale("log")
    ax[1].set_xlabel("loop side")
    ax[1].set_ylabel("-W / signed area")
    ax[1].set_title("lines: Ko (ElasticTensor); passive (grey): 0 at side 1e-5,\n"
                    "mirror-even nonlinear work above (contacts slide)")
    ax[1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
