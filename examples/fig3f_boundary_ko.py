"""Paper Fig. 3f (right column) and the SM figure "Spatial dependence of Omega (top) and Ko
(bottom)": odd modulus Ko and shear modulus G per 10-layer slab of a 100-layer slab driven
by its walls, next to the spin per layer.

The scene of ``examples/fig3f_boundary_drive.py`` (triangular lattice, ``--nx`` discs per
layer, 100 layers, periodic in x only, eps = 0.6, phi = 0.92, default contact law; the
bottom and top layers are the walls of ``BoundaryShear``), for (T_d, gamma_d) = (100, 1e-3),
(20, 1e-3), (20, 2e-4).  Per case: drive ``equilibrate`` periods, then the step-strain
protocol of ``ElasticTensor`` with the slabs as regions (walls in no slab), modes e2 and
e3 only (G = (C22 + C33)/2, Ko = (C23 - C32)/2), levels +1, -1 steps of ``--step``,
``relax`` periods after each step, ``average`` periods averaged; errors from 5 blocks of
whole periods.  The last equilibration period samples the layers' x oscillation: the
local shear strain amplitude of every slab (how strongly the walls' drive reaches it).  Omega is the spin of the unstrained (baseline) run of the protocol.  The
per-period slab response of the first level is kept (relaxation check), and the cost of
the stress accumulation is measured side by side (steps with and without the per-slab
stress average).  The JSON is rewritten after every case (atomically), so an interrupted
run keeps the finished ones.  Protocol and its choice: docs/validation.md, "Boundary
drive".  ~9 min on one core at nx = 10:

    python examples/fig3f_boundary_ko.py --out docs/figures [--nx 10]

Parameter maps (the width, the step, the windows, the equilibration) use ``--cases``,
``--nx``, ``--step``, ``--equilibrate``, ``--relax``, ``--average`` and ``--name`` (so they
do not overwrite the figure).
"""
import argparse
import os
import time

import numpy as np

import chiralgran as cg
from chiralgran.boundary import boundary_scene, layer_index, layer_profile, slab_index
from chiralgran.results import write_json

NAME = "fig3f_boundary_ko"
LAYERS = 100
DT = 0.01
# (T_d, gamma_d, equilibrate, relax, average) in periods; relax from the measured
# relaxation of a step (docs/validation.md): ~3 periods at T_d = 100, ~15 at T_d = 20
FMT = {"float": "{:.1e}".format}
CASES = [(100.0, 1e-3, 25, 5, 10), (20.0, 1e-3, 300, 20, 60), (20.0, 2e-4, 300, 20, 60)]


def stress_cost(nx, steps=2000):
    """Seconds per step of the T_d = 20 slab without and with a per-slab stress average
    (the protocol's accumulation), side by side in this process."""
    atoms = boundary_scene(nx, LAYERS)
    drive = cg.BoundaryShear(1e-3, 20.0)
    reg = slab_index(layer_index(atoms.positions[:, 1]), 10, exclude=drive.wall_mask(atoms))
    dyn = cg.DrivenDynamics(atoms, DT, drive=drive)
    dyn.run(200)
    out = {}
    for kind in ("plain", "with_slab_stress", "plain_again"):
        avg = cg.observe.StressAverage(dyn, regions=reg) if kind == "with_slab_stress" else None
        if avg is not None:
            avg.start()
        t = time.perf_counter()
        dyn.run(steps)
        out[kind] = (time.perf_counter() - t) / steps
        if avg is not None:
            avg.close()
    out["ratio_stress_over_plain"] = out["with_slab_stress"] / (
        0.5 * (out["plain"] + out["plain_again"]))
    return out


def drive_amplitude(dyn, lay, walls, per_slab, nsamp=50):
    """Run one period sampling the mean x displacement of every layer ``nsamp`` times: the amplitude of
    its oscillation at the drive frequency (first Fourier coefficient, complex), and the
    local shear strain amplitude |d x / d y| of every slab (top minus bottom layer of the
    slab, walls included in the layer means)."""
    drive = dyn.drive
    nsp = round(drive.period / dyn.dt)
    a = dyn.atoms
    nl = lay.max() + 1
    cnt = np.bincount(lay)
    x, ys, ts = [], None, []
    lx = a.cell.array[0, 0]
    x0 = a.positions[:, 0].copy()
    for _ in range(nsamp):
        dyn.run(nsp // nsamp)
        dx = a.positions[:, 0] - x0
        dx -= lx * np.rint(dx / lx)                       # unwrap across the x boundary
        x.append(np.bincount(lay, dx, nl) / cnt)
        ts.append(dyn.time)
        ys = np.bincount(lay, a.positions[:, 1], nl) / cnt
    x = np.array(x)
    w = np.exp(-2j * np.pi * np.asarray(ts) / drive.period)
    amp = 2 * (x * w[:, None]).mean(0)                    # complex amplitude per layer
    nsl = nl // per_slab
    lo = np.array([i * per_slab for i in range(nsl)])
    hi = np.minimum(lo + per_slab, nl - 1)
    strain = np.abs(amp[hi] - amp[lo]) / (ys[hi] - ys[lo])
    return np.abs(amp), np.angle(amp), strain


def run_case(nx, period, gamma, equilibrate, relax, average, step, per_slab):
    atoms = boundary_scene(nx, LAYERS)
    drive = cg.BoundaryShear(gamma, period)
    lay = layer_index(atoms.positions[:, 1])
    walls = drive.wall_mask(atoms)
    reg = slab_index(lay, per_slab, exclude=walls)
    dyn = cg.DrivenDynamics(atoms, DT, drive=drive)
    nsp = round(period / DT)
    t = time.perf_counter()
    dyn.run((equilibrate - 1) * nsp)
    t_eq = time.perf_counter() - t
    x_amp, x_phase, slab_strain = drive_amplitude(dyn, lay, walls, per_slab)
    et = cg.measure.ElasticTensor(drive=drive, dt=DT, step=step, levels=[1, -1], relax=relax,
                                  average=average, equilibrate=0, modes=(2, 3), regions=reg,
                                  nblocks=5)
    et.compute(dyn=dyn)
    m, e = et.region_moduli()
    s = et.stress_strain
    d2 = (s.region_runs[2] - s.region_baseline)[0] / step       # (average, R, 4), level +1
    d3 = (s.region_runs[3] - s.region_baseline)[0] / step
    om = et.particle_spin
    om_layer, cnt = layer_profile(om, lay)
    slab_of_layer = np.arange(LAYERS) // per_slab
    ko = m["Ko"]
    bulk = slice(1, len(ko) - 1)
    periods_et = 3 * 2 * (relax + average)
    return {
        "T_d": period, "gamma_d": gamma, "equilibrate": equilibrate, "relax": relax,
        "average": average, "step": step, "levels": [1, -1], "per_slab": per_slab,
        "slab_discs": np.bincount(reg[reg >= 0]),
        "slab_layers": [[int(lay[(reg == r)].min()), int(lay[(reg == r)].max())]
                        for r in range(reg.max() + 1)],
        "slab_Ko": ko, "slab_Ko_err": e["Ko"],
        "slab_G": 0.5 * (m["G1"] + m["G2"]), "slab_G_err": 0.5 * np.hypot(e["G1"], e["G2"]),
        "slab_G1": m["G1"], "slab_G2": m["G2"], "slab_Ke": m["Ke"], "slab_Ke_err": e["Ke"],
        "cell_G": et.G, "cell_G_err": et.G_err, "cell_Ko": et.moduli["Ko"],
        "cell_Ko_err": et.moduli_err["Ko"], "linear": et.linear,
        "linearity_spread": {str(b): v["spread"] for b, v in et.linearity.items()},
        "Ko_bulk_mean": float(ko[bulk].mean()), "Ko_bulk_min": float(ko[bulk].min()),
        "Ko_bulk_max": float(ko[bulk].max()),
        "Ko_spread_over_mean": float((ko.max() - ko.min()) / abs(ko.mean())),
        "discs_per_layer": cnt, "Omega_layer": om_layer,
        "layer_x_amplitude": x_amp, "layer_x_phase": x_phase,
        "slab_strain_amplitude": slab_strain,
        "Omega_slab": np.array([om_layer[1:-1][slab_of_layer[1:-1] == r].mean()
                                for r in range(LAYERS // per_slab)]),
        "period_slab_Ko": 0.5 * (d3[:, :, 2] - d2[:, :, 3]),
        "period_slab_G": 0.5 * (d2[:, :, 2] + d3[:, :, 3]),
        "wall_equilibrate_s": t_eq, "wall_measure_s": et.wall_time,
        "periods_measure": periods_et,
        "wall_per_period_measure_s": et.wall_time / periods_et,
        "us_per_particle_step_measure": et.wall_time / (periods_et * nsp * len(atoms)) * 1e6,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figures", help="output folder (PNG and JSON)")
    ap.add_argument("--name", default=NAME, help="base name of the PNG and JSON")
    ap.add_argument("--nx", type=int, default=10, help="discs per layer")
    ap.add_argument("--step", type=float, default=1e-5, help="strain step")
    ap.add_argument("--per-slab", type=int, default=10, help="layers per slab")
    ap.add_argument("--cases", default="0,1,2",
                    help="comma-separated case numbers: 0 = (100, 1e-3), 1 = (20, 1e-3), "
                         "2 = (20, 2e-4)")
    for k in ("equilibrate", "relax", "average"):
        ap.add_argument("--" + k, type=int, default=None,
                        help=f"{k} periods for every case (default: per case)")
    ap.add_argument("--no-cost", action="store_true", help="skip the side-by-side cost run")
    args = ap.parse_args()
    try:
        cases = [CASES[int(c)] for c in args.cases.split(",")]
    except (ValueError, IndexError):
        ap.error(f"--cases takes numbers 0..{len(CASES) - 1} separated by commas, "
                 f"got {args.cases!r}")
    if args.nx < 2 or args.step <= 0 or args.per_slab < 1:
        ap.error("--nx must be >= 2, --step > 0 and --per-slab >= 1")
    t0 = time.time()
    os.makedirs(args.out, exist_ok=True)
    js = os.path.join(args.out, args.name + ".json")
    out = {"nx": args.nx, "layers": LAYERS, "dt": DT, "eps": 0.6, "phi": 0.92, "cases": {}}
    if not args.no_cost:
        out["cost_side_by_side_s_per_step"] = stress_cost(args.nx)
        print("s/step", out["cost_side_by_side_s_per_step"], flush=True)
    for period, gamma, eq, rel, av in cases:
        eq = eq if args.equilibrate is None else args.equilibrate
        rel = rel if args.relax is None else args.relax
        av = av if args.average is None else args.average
        key = f"T_d={period:g} gamma_d={gamma:g}"
        r = run_case(args.nx, period, gamma, eq, rel, av, args.step, args.per_slab)
        out["cases"][key] = r
        print(f"{key}: slab Ko {np.array2string(r['slab_Ko'], precision=4)} "
              f"+- {np.array2string(r['slab_Ko_err'], formatter=FMT)}; slab G "
              f"{np.array2string(r['slab_G'], precision=3)}; linear {r['linear']}; "
              f"measure {r['wall_measure_s']:.0f} s, equilibrate "
              f"{r['wall_equilibrate_s']:.0f} s", flush=True)
        out["wall_s"] = time.time() - t0
        write_json(out, js)                  # partial results survive an interruption
    plot(os.path.join(args.out, args.name + ".png"), out)
    print(f"wrote {args.out}/{args.name}.png and .json ({out['wall_s']:.0f} s)")


def plot(path, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cases = out["cases"]
    n = len(cases)
    fig, ax = plt.subplots(2, n, figsize=(4.2 * n, 6.5), sharex=True, squeeze=False)
    for j, (key, r) in enumerate(cases.items()):
        L = len(r["Omega_layer"])
        y = (np.arange(L) + 0.5) / L
        a = ax[0, j]
        a.plot(y[1:-1], -np.asarray(r["Omega_layer"])[1:-1], ".-", lw=0.6, ms=3,
               label="per layer")
        ps = r["per_slab"]
        ys = [(np.mean(s) + 0.5) / L for s in r["slab_layers"]]
        a.plot(ys, -np.asarray(r["Omega_slab"]), "s", color="C3", label="slab mean")
        a.set_yscale("symlog", linthresh=1e-8)
        a.set_title(key)
        a.set_ylabel("-Omega (clockwise spin)")
        a = ax[1, j]
        a.errorbar(ys, r["slab_Ko"], r["slab_Ko_err"], fmt="o-", color="C0", capsize=3,
                   label="Ko")
        a.errorbar(ys, r["slab_G"], r["slab_G_err"], fmt="s--", color="C2", capsize=3,
                   label="G")
        a.plot(ys, 0.4 * np.asarray(r["slab_G"]), ":", color="k", lw=0.8,
               label="mu (1 - eps) G")
        a.axhline(0, color="k", lw=0.5)
        a.set_ylim(min(0, min(r["slab_Ko"]) - 0.05), 0.55)
        a.set_xlabel("y / L_y")
        a.set_ylabel(f"modulus per {ps}-layer slab")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
