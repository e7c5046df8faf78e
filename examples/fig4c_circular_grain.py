"""Paper Fig. 4(c): a circular grain boundary elongates along one axis and shrinks, for
both signs of the misorientation (both signs of the boundary's Burgers vectors).

Scene: ``cg.build.circular_grain`` - a 64 x 64 triangular crystal (4,096 discs, bonds
along x) at phi = 0.90 with a circular grain of radius 15 (about 210 discs) rotated by
+10 or -10 degrees; mu = 1, eps = 0.6, kt = 10, no drag, SLLOD oscillatory shear T_d = 1,
dt = 0.01, 10^3 periods at gamma_d = 1e-3 (the paper's) and 1e-2, each with the
achiral control eps = 0.  Every 10 periods the grain is the set of discs whose lattice
orientation (phase of psi6 / 6) is closer to the grain's than to the host's; its area,
centre, orientation and the principal axes of its second-moment tensor (aspect ratio,
angle of the long axis to x) are recorded.

Writes fig4c_circular_grain.png and .json into ``--out`` (default ./fig4c_circular_grain);
finished runs are kept in fig4c_circular_grain_points.json.  ~12 min on one core:

    nice -n 10 python examples/fig4c_circular_grain.py --out docs/figures
"""

import math
import os
import time

import numpy as np
from _common import pyplot, save_figure
from _crystal_runs import PointStore, parser, save_json

import chiralgran as cg
from chiralgran.analysis import Defects
from chiralgran.cell import Cell

SCENE = {
    "nx": 64,
    "ny": 64,
    "phi": 0.90,
    "grain_radius": 15.0,
    "mu": 1.0,
    "eps": 0.6,
    "kt": 10.0,
    "amplitude": 1e-3,
    "period": 1.0,
    "dt": 0.01,
    "periods": 1000,
    "sample": 10,
    "max_overlap": 0.25,
}
RUNS = [
    {"misorientation": m, "amplitude": a, "eps": e}
    for a, e in ((1e-3, 0.6), (1e-3, 0.0), (1e-2, 0.6), (1e-2, 0.0))
    for m in (10.0, -10.0)
]


def grain_shape(atoms, psi, centre, mis_deg):
    """Area, centre, aspect ratio, long-axis angle (deg) and mean orientation (deg) of
    the discs oriented closer to the grain (``mis_deg``) than to the host (0)."""
    th = np.degrees(np.angle(psi)) / 6.0
    dg = (th - mis_deg + 30.0) % 60.0 - 30.0
    dh = (th + 30.0) % 60.0 - 30.0
    sel = (np.abs(dg) < np.abs(dh)) & (np.abs(psi) > 0.5)
    cell = Cell.from_atoms(atoms)
    n = int(sel.sum())
    if n < 5:
        return {
            "n": n,
            "area": 0.0,
            "centre": [np.nan, np.nan],
            "aspect": np.nan,
            "axis": np.nan,
            "orientation": np.nan,
        }
    d = cell.minimum_image(atoms.positions[sel, :2] - centre)
    # keep the connected blob around the grain: drop far strays
    keep = (
        np.linalg.norm(d - np.median(d, axis=0), axis=1)
        < 3.0 * math.sqrt(n * cell.area / len(atoms) / math.pi) + 2.0
    )
    d = d[keep]
    c = d.mean(0)
    m = np.cov((d - c).T)
    w, v = np.linalg.eigh(m)
    ang = math.degrees(math.atan2(v[1, 1], v[0, 1])) % 180.0
    return {
        "n": int(keep.sum()),
        "area": float(keep.sum() * cell.area / len(atoms)),
        "centre": (centre + c).tolist(),
        "aspect": float(math.sqrt(w[1] / max(w[0], 1e-12))),
        "axis": ang,
        "orientation": float(mis_deg + np.mean(dg[sel][keep])),
    }


def grain_point(
    misorientation,
    nx=64,
    ny=64,
    phi=0.90,
    grain_radius=15.0,
    mu=1.0,
    eps=0.6,
    kt=10.0,
    amplitude=1e-3,
    period=1.0,
    dt=0.01,
    periods=1000,
    sample=10,
    max_overlap=0.25,
):
    """Drive the circular-grain scene; series of the grain's shape."""
    atoms = cg.build.circular_grain(
        nx, ny, phi, grain_radius, misorientation, max_overlap=max_overlap
    )
    atoms.calc = cg.ChiralGranular(eps=eps, mu=mu, kt=kt, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, dt, drive=cg.OscillatoryShear(amplitude, period))
    nsp = round(period / dt)
    d = Defects()
    centre = np.array(atoms.info["grain_centre"])
    rows = []

    def observe():
        nonlocal centre
        d.compute(atoms)
        g = grain_shape(atoms, d.psi6, centre, misorientation)
        if np.all(np.isfinite(g["centre"])):
            centre = np.array(g["centre"])
        rows.append(dict(t=dyn.time, n_defects=d.n_defects, **g))

    dyn.attach(observe, interval=nsp * sample)
    dyn.run(nsp * periods)
    ser = {k: [r[k] for r in rows] for k in rows[0] if k != "centre"}
    return {
        "N": len(atoms),
        "series": ser,
        "start": rows[0],
        "end": rows[-1],
        "area_ratio": rows[-1]["area"] / rows[0]["area"] if rows[0]["area"] else None,
    }


def figure(store, out):
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(15, 4))
    for k, r0 in enumerate(RUNS):
        r = store.get(dict(SCENE, **r0))
        if r is None:
            continue
        s = r["series"]
        t = np.array(s["t"])
        n = np.array(s["n"], float)
        asp = np.array([np.nan if v is None else v for v in s["aspect"]], float)
        ax_ = np.array([np.nan if v is None else v for v in s["axis"]], float)
        asp[n < 20] = np.nan                     # too few discs for a shape
        ax_[~(asp > 1.15)] = np.nan              # no long axis of a round grain
        ls = "-" if r0["misorientation"] > 0 else "--"
        lab = f"mis={r0['misorientation']:+g}, gd={r0['amplitude']:g}, eps={r0['eps']:g}"
        col = f"C{k // 2}"
        area = np.array(s["area"]) / s["area"][0]
        if r0["amplitude"] > 1e-3 and r0["eps"] == 0:
            area[:] = np.nan                     # the host disorders: no grain to measure
        axs[0].plot(t, area, ls, color=col, label=lab)
        axs[1].plot(t, asp, ls, color=col, label=lab)
        axs[2].plot(t, ax_, ls, marker=".", ms=3, lw=0.6, color=col, label=lab)
    axs[0].set_ylabel("grain area / initial")
    axs[0].set_title("(gd = 1e-2, eps = 0: the host disorders, not shown)", fontsize=8)
    axs[1].set_ylabel("aspect ratio (principal axes; grains of >= 20 discs)")
    axs[2].set_ylabel("long axis angle to x (deg; where aspect > 1.15)")
    for ax in axs:
        ax.set_xlabel("t / T_d")
    axs[0].legend(fontsize=7)
    save_figure(fig, os.path.join(out, "fig4c_circular_grain.png"))


def main():
    ap = parser(__doc__, "fig4c_circular_grain")
    ap.add_argument("--part", choices=("all", "figure"), default="all")
    args = ap.parse_args()
    out = os.path.abspath(args.out)
    store = PointStore(os.path.join(out, "fig4c_circular_grain_points.json"))
    t0 = time.time()
    if args.part == "all":
        for r0 in RUNS:
            store.run(grain_point, dict(SCENE, **r0), str(r0))
    figure(store, out)
    res = {"scene": SCENE, "runs": []}
    for r0 in RUNS:
        r = store.get(dict(SCENE, **r0))
        if r is not None:
            res["runs"].append(
                dict(r0, N=r["N"], start=r["start"], end=r["end"], area_ratio=r["area_ratio"])
            )
            print(
                f"{r0}: area x{r['area_ratio']:.3f}, aspect {r['start']['aspect']:.2f} -> "
                f"{r['end']['aspect']:.2f}, long axis {r['end']['axis']:.0f} deg"
            )
    save_json(res, os.path.join(out, "fig4c_circular_grain.json"))
    print(f"wrote {out} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
