"""Paper Fig. 4(a) and Movie S2: grain-boundary self-healing of a driven polycrystal.

A polycrystal (about 2,000 discs, 8 grains, phi = 0.90) with mu = 1, eps = 0.6, kt = 10,
no drag, under SLLOD oscillatory shear (T_d = 1, dt = 0.01), analysed every 10 periods
(mean |psi6|, number of discs with coordination != 6).  Paper: over ~10^3 T_d the grain
boundaries merge and leave a nearly pristine crystal.

Parts (``--part``, default all; each keeps its finished points in ``<out>/*.json`` and
resumes from them):

* ``series``: the paper's drive gamma_d = 1e-3 and gamma_d = 1e-2, each at eps = 0.6
  and at eps = 0 (the achiral control), 10^3 periods; psi6 snapshots and a GIF (viewer,
  colour by |psi6|) of the gamma_d = 1e-2 run.
* ``long``: gamma_d = 1e-3 for 10^4 periods.
* ``map``: the effect over what the paper leaves open (N = 1,000, 10^3 periods): drive
  amplitude 1e-3 ... 3e-2 with eps = 0.6 and 0, packing fraction, kt, drag, grain count,
  drive period, and the preparation (how close boundary discs may start).
* ``figure``: the figures from the stored numbers.

Writes fig4a_healing.png, fig4a_healing_map.png, fig4a_healing.gif and fig4a_healing.json
into ``--out`` (default ./fig4a_healing).  Run time on one core: series ~5 min, long
~10 min, map ~15 min (2-3x that on a loaded machine):

    nice -n 10 python examples/fig4a_healing.py --out docs/figures [--part map]
"""

import os
import time

import numpy as np
from _common import pyplot, save_figure
from _crystal_runs import POLY, PointStore, parser, polycrystal_point, save_json

SERIES = [
    {"amplitude": 1e-3, "eps": 0.6},
    {"amplitude": 1e-3, "eps": 0.0},
    {"amplitude": 1e-2, "eps": 0.6},
    {"amplitude": 1e-2, "eps": 0.0},
]
LONG = {"amplitude": 1e-3, "eps": 0.6, "periods": 10000, "sample": 100}
MAP_BASE = dict(POLY, n=1000, grains=4)
MAP = [{"amplitude": a, "eps": e} for a in (1e-3, 3e-3, 1e-2, 3e-2) for e in (0.6, 0.0)] + [
    dict(amplitude=a, **o)
    for a in (1e-3, 1e-2)
    for o in (
        {"phi": 0.88},
        {"phi": 0.92},
        {"kt": 100.0},
        {"grains": 8},
        {"grains": 2},
        {"zeta": 1.0, "zeta_r": 1.0},
        {"min_distance": 0.9},
        {"period": 10.0},
    )
]
SNAP_T = (0, 100, 300, 1000)


def label(p, base=None):
    base = POLY if base is None else base
    keys = [k for k in p if k not in ("amplitude", "eps") and base.get(k) != p[k]]
    extra = ", ".join(f"{k}={p[k]:g}" for k in keys if k not in ("n", "periods", "sample"))
    return f"gd={p['amplitude']:g} eps={p['eps']:g}" + (f" {extra}" if extra else "")


def run_series(store, out):
    for s in SERIES:
        p = dict(POLY, **s)
        movie = s["amplitude"] == 1e-2 and s["eps"] == 0.6
        if movie and not os.path.exists(os.path.join(out, "fig4a_healing.gif")):
            fr = []
            t0 = time.time()
            res = polycrystal_point(**p, frames=fr)  # deterministic: same numbers
            print(f"  {label(p)} (with frames): {time.time() - t0:.0f} s", flush=True)
            write_snapshots(fr, out)
            store.put(p, res)
        else:
            store.run(polycrystal_point, p, label(p))


def write_snapshots(frames, out):
    """psi6 snapshots (PNG panels data) and the GIF of the healing run."""
    import chiralgran.view
    from chiralgran.analysis import psi6

    snaps = {}
    for f in frames:
        t = round(f.info["time"])
        if t in SNAP_T:
            snaps[t] = {
                "x": f.positions[:, 0],
                "y": f.positions[:, 1],
                "psi6": np.abs(psi6(f)),
                "cell": f.cell.array[:2, :2],
            }
    save_json(snaps, os.path.join(out, "fig4a_healing_snapshots.json"))
    gif = os.path.join(out, "fig4a_healing.gif")
    chiralgran.view.save_animation(
        frames[::4], gif + ".tmp.gif", color="psi6", fps=6, dpi=45, vmin=0.0, vmax=1.0
    )
    os.replace(gif + ".tmp.gif", gif)


def figure(store, out):
    plt = pyplot()
    from _crystal_runs import load_json

    snaps = load_json(os.path.join(out, "fig4a_healing_snapshots.json"), {})
    fig = plt.figure(figsize=(13, 8))
    gs = fig.add_gridspec(2, 4)
    for k, t in enumerate(SNAP_T):
        ax = fig.add_subplot(gs[0, k])
        s = snaps.get(str(t))
        if s is None:
            ax.set_axis_off()
            continue
        sc = ax.scatter(s["x"], s["y"], c=s["psi6"], s=2.5, cmap="viridis", vmin=0, vmax=1)
        ax.set_aspect("equal")
        ax.set_title(f"gamma_d = 1e-2, t = {t} T_d", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(sc, ax=ax, shrink=0.8, label="|psi6|")
    ax1, ax2 = fig.add_subplot(gs[1, :2]), fig.add_subplot(gs[1, 2:])
    runs = [dict(POLY, **s) for s in SERIES] + [dict(POLY, **LONG)]
    for p in runs:
        r = store.get(p)
        if r is None:
            continue
        ls = "-" if p["eps"] else "--"
        c = {1e-3: "C0", 1e-2: "C3"}[p["amplitude"]]
        lw = 0.8 if p["periods"] > 1000 else 1.5
        lab = label(p) + (f", {p['periods']} T" if p["periods"] > 1000 else "")
        ax1.plot(np.maximum(r["t"], 1), r["psi6_mean_abs"], ls, color=c, lw=lw, label=lab)
        ax2.plot(np.maximum(r["t"], 1), r["n_defects"], ls, color=c, lw=lw, label=lab)
    for ax, yl in ((ax1, "mean |psi6|"), (ax2, "discs with z != 6")):
        ax.set_xscale("log")
        ax.set_xlabel("t / T_d")
        ax.set_ylabel(yl)
        ax.legend(fontsize=7)
    save_figure(fig, os.path.join(out, "fig4a_healing.png"))

    # the map: change of mean |psi6| and of the defect count over 10^3 periods
    rows = []
    for m in MAP:
        p = dict(MAP_BASE, **m)
        r = store.get(p)
        if r is not None:
            rows.append((label(p, MAP_BASE), r))
    if rows:
        fig, axs = plt.subplots(1, 2, figsize=(13, 0.28 * len(rows) + 1.5), sharey=True)
        yy = np.arange(len(rows))
        dpsi = [r["steady"]["psi6_mean_abs"][0] - r["start"]["psi6_mean_abs"] for _, r in rows]
        ratio = [r["steady"]["n_defects"][0] / r["start"]["n_defects"] for _, r in rows]
        cols = ["C3" if "eps=0 " in lab + " " or lab.endswith("eps=0") else "C0" for lab, _ in rows]
        axs[0].barh(yy, dpsi, color=cols)
        axs[1].barh(yy, ratio, color=cols)
        axs[1].axvline(1.0, color="k", lw=0.6)
        axs[0].axvline(0.0, color="k", lw=0.6)
        axs[0].set_yticks(yy)
        axs[0].set_yticklabels([lab for lab, _ in rows], fontsize=7)
        axs[0].set_xlabel("change of mean |psi6| over 10^3 T_d (last 20 %)")
        axs[1].set_xlabel("defects after / before")
        axs[0].invert_yaxis()
        fig.suptitle(
            "N = 1000, 4 grains, phi = 0.90, kt = 10, mu = 1 unless stated "
            "(blue eps = 0.6, red eps = 0)",
            fontsize=9,
        )
        save_figure(fig, os.path.join(out, "fig4a_healing_map.png"))


def summary(store):
    out = {"scene": POLY, "map_base": MAP_BASE, "series": [], "long": None, "map": []}
    for s in SERIES:
        p = dict(POLY, **s)
        r = store.get(p)
        if r is not None:
            out["series"].append(
                {
                    "params": s,
                    "N": r["N"],
                    "start": r["start"],
                    "final": r["final"],
                    "steady": r["steady"],
                    "Omega": r["Omega"],
                    "wall_s": r["wall_s"],
                    "deepest_overlap": r["deepest_overlap"],
                }
            )
    r = store.get(dict(POLY, **LONG))
    if r is not None:
        out["long"] = {
            "params": LONG,
            "start": r["start"],
            "final": r["final"],
            "steady": r["steady"],
            "t": r["t"],
            "psi6_mean_abs": r["psi6_mean_abs"],
            "n_defects": r["n_defects"],
            "wall_s": r["wall_s"],
        }
    for m in MAP:
        r = store.get(dict(MAP_BASE, **m))
        if r is not None:
            out["map"].append(
                {
                    "params": m,
                    "start": r["start"],
                    "steady": r["steady"],
                    "Omega": r["Omega"],
                    "deepest_overlap": r["deepest_overlap"],
                }
            )
    return out


def main():
    ap = parser(__doc__, "fig4a_healing")
    ap.add_argument("--part", choices=("all", "series", "long", "map", "figure"), default="all")
    args = ap.parse_args()
    out = os.path.abspath(args.out)
    store = PointStore(os.path.join(out, "fig4a_healing_points.json"))
    t0 = time.time()
    if args.part in ("all", "series"):
        run_series(store, out)
    if args.part in ("all", "long"):
        store.run(polycrystal_point, dict(POLY, **LONG), "long run")
    if args.part in ("all", "map"):
        for m in MAP:
            p = dict(MAP_BASE, **m)
            store.run(polycrystal_point, p, label(p, MAP_BASE))
    figure(store, out)
    res = summary(store)
    res["wall_s_this_call"] = time.time() - t0
    save_json(res, os.path.join(out, "fig4a_healing.json"))
    for s in res["series"]:
        print(
            f"{s['params']}: mean|psi6| {s['start']['psi6_mean_abs']:.4f} -> "
            f"{s['final']['psi6_mean_abs']:.4f}, defects {s['start']['n_defects']:.0f} -> "
            f"{s['final']['n_defects']:.0f}"
        )
    print(f"wrote {out} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
