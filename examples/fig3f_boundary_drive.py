"""Paper Fig. 3f and SM "Driving from the boundary": emergent spin per layer of a 100-layer
slab driven by its walls.

A triangular lattice of 100 layers (``--nx`` discs each, periodic in x only; eps = 0.6,
phi = 0.92, the default contact law) whose bottom and top layers are the walls of
``BoundaryShear``; (T_d, gamma_d) = (100, 1e-3), (20, 1e-3), (20, 2e-4).  Omega per layer
and per 10-layer slab (the SM's coarse-graining), averaged over whole periods after an
equilibration; the two halves of the average are compared (steady state?).  The wall time
per period and the cost per particle-step are recorded next to a SLLOD run of the same
lattice (side by side), for docs/performance.md.  The odd modulus and G per slab (the
other half of Fig. 3f) are measured by ``examples/fig3f_boundary_ko.py``.
The JSON is rewritten after every case, so an interrupted run keeps the finished ones.
~6 min on one core at nx = 10:

    python examples/fig3f_boundary_drive.py --out docs/figures [--nx 10]
"""
import argparse
import os
import time

import numpy as np

import chiralgran as cg
from chiralgran.boundary import boundary_scene, layer_index, layer_profile, slab_index
from chiralgran.results import write_json

NAME = "fig3f_boundary_drive"
LAYERS = 100
DT = 0.01
# (T_d, gamma_d, equilibrate periods, averaged periods)
CASES = [(100.0, 1e-3, 25, 50), (20.0, 1e-3, 50, 100), (20.0, 2e-4, 50, 100)]


def side_by_side(nx, steps=2000):
    """Seconds per step of the same lattice under BoundaryShear and SLLOD, one after the
    other in this process."""
    out = {}
    for kind in ("boundary", "sllod"):
        if kind == "boundary":
            atoms = boundary_scene(nx, LAYERS)
            drive = cg.BoundaryShear(1e-3, 20.0)
        else:
            atoms = cg.build.lattice_scene(nx, LAYERS)
            drive = cg.OscillatoryShear(1e-3, 20.0)
        dyn = cg.DrivenDynamics(atoms, DT, drive=drive)
        dyn.run(200)
        t = time.perf_counter()
        dyn.run(steps)
        out[kind] = (time.perf_counter() - t) / steps
    out["ratio_boundary_over_sllod"] = out["boundary"] / out["sllod"]
    return out


def run_case(nx, period, gamma, equilibrate, average):
    atoms = boundary_scene(nx, LAYERS)
    lay = layer_index(atoms.positions[:, 1])
    slab = slab_index(lay)
    dyn = cg.DrivenDynamics(atoms, DT, drive=cg.BoundaryShear(gamma, period))
    nsp = round(period / DT)
    t = time.perf_counter()
    dyn.run(equilibrate * nsp)
    th = [atoms.arrays["angles"].copy()]
    for _ in range(average):
        dyn.run(nsp)
        th.append(atoms.arrays["angles"].copy())
    wall = time.perf_counter() - t
    th = np.array(th)
    span = average * period
    om = (th[-1] - th[0]) / span
    half = average // 2
    om1 = (th[half] - th[0]) / (half * period)
    om2 = (th[-1] - th[half]) / ((average - half) * period)
    prof, cnt = layer_profile(om, lay)
    p1, _ = layer_profile(om1, lay)
    p2, _ = layer_profile(om2, lay)
    sprof, _ = layer_profile(om, slab)
    bulk = slice(1, LAYERS - 1)
    periods = equilibrate + average
    return {"T_d": period, "gamma_d": gamma, "equilibrate": equilibrate, "average": average,
            "layer_y": layer_profile(atoms.positions[:, 1], lay)[0],
            "Omega_layer": prof, "Omega_layer_first_half": p1, "Omega_layer_second_half": p2,
            "Omega_slab": sprof, "discs_per_layer": cnt,
            "Omega_bulk_mean": float(prof[bulk].mean()),
            "Omega_bulk_min": float(prof[bulk].min()), "Omega_bulk_max": float(prof[bulk].max()),
            "halves_max_diff": float(np.abs(p2 - p1)[bulk].max()),
            "wall_s": wall, "wall_per_period_s": wall / periods,
            "us_per_particle_step": wall / (periods * nsp * len(atoms)) * 1e6}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figures", help="output folder (PNG and JSON)")
    ap.add_argument("--nx", type=int, default=10, help="discs per layer")
    args = ap.parse_args()
    t0 = time.time()
    os.makedirs(args.out, exist_ok=True)
    js = os.path.join(args.out, NAME + ".json")
    out = {"nx": args.nx, "layers": LAYERS, "dt": DT, "cases": {}}
    out["cost_side_by_side_s_per_step"] = side_by_side(args.nx)
    print("s/step", out["cost_side_by_side_s_per_step"])
    for period, gamma, eq, av in CASES:
        key = f"T_d={period:g} gamma_d={gamma:g}"
        r = run_case(args.nx, period, gamma, eq, av)
        out["cases"][key] = r
        print(f"{key}: bulk Omega mean {r['Omega_bulk_mean']:.3e} "
              f"[{r['Omega_bulk_min']:.3e}, {r['Omega_bulk_max']:.3e}], halves differ by "
              f"{r['halves_max_diff']:.1e}; {r['wall_per_period_s']:.2f} s/period, "
              f"{r['us_per_particle_step']:.3f} us/particle-step")
        out["wall_s"] = time.time() - t0
        write_json(out, js)                     # partial results survive an interruption
    plot(os.path.join(args.out, NAME + ".png"), out)
    print(f"wrote {args.out}/{NAME}.png and .json ({out['wall_s']:.0f} s)")


def plot(path, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cases = out["cases"]
    fig, ax = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 4), sharey=False)
    for a, (key, r) in zip(np.atleast_1d(ax), cases.items()):
        y = np.asarray(r["layer_y"], float)
        y = (y - y.min()) / (y.max() - y.min())
        om = np.asarray(r["Omega_layer"], float)
        a.plot(y, om, ".-", lw=0.6, ms=3, label="per layer")
        ys = [(y[i * 10:(i + 1) * 10]).mean() for i in range(len(r["Omega_slab"]))]
        a.plot(ys, r["Omega_slab"], "s-", color="C3", label="10-layer slabs")
        a.axhline(0, color="k", lw=0.5)
        a.set_yscale("symlog", linthresh=1e-7)
        a.set_xlabel("y / L_y")
        a.set_title(key)
    np.atleast_1d(ax)[0].set_ylabel("Omega (rad / time)")
    np.atleast_1d(ax)[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
