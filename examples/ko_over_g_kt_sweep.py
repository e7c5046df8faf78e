"""Ko/G against the tangential spring kt = 10 ... 100 (the SM's range), as one sweep.

The paper's Fig. 2b value Ko = 0.4 G (= mu (1 - eps) G at eps = 0.6) holds at kt = 10 in
this model and not at kt >= 20 (docs/validation.md, "Sensitivity"); this script maps the
whole range on a finer kt grid and repeats every point at ``--phases`` drive phases
(pi j / K): the steady state the lattice reaches depends on how the drive starts, and the
spread over phases is the error bar.  8x8 triangular lattice (bonds along x), eps = 0.6,
phi = 0.92 (and 0.91, 0.93 with ``--phi``), gamma_d = 1e-3, pure shears only (modes 2-3),
step 1e-6 x 4, relax 50 T, average 50 T, equilibrate 200 T: the protocol of the
sensitivity table's converged rows, whose numbers the phase-0 points reproduce.

Every point is one row of the sweep store ``ko_over_g_kt_sweep.h5`` next to the figure
(``chiralgran.sweep``, resumable); the figure and JSON are drawn from the store.  Writes
figures/ko_over_g_kt_sweep.png, .json and .h5 (docs: ``--out
docs/figures/ko_over_g_kt_sweep.png``).  ~4 min on 2 workers (17 kt x 4 phases):

    python examples/ko_over_g_kt_sweep.py [--phases 4] [--workers 2] [--phi 0.92]
"""
import os
import time

import numpy as np
from _common import default_out, figure_parser, pyplot, save_figure, write_results
from _sweep import add_sweep_options, over_phases, phases, run, scene

import chiralgran as cg

OUT = default_out("ko_over_g_kt_sweep")
KT = [10.0, 12.5, 15.0, 17.5, 20.0, 22.5, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 60.0, 70.0,
      80.0, 90.0, 100.0]
PROTOCOL = {"step": 1e-6, "nsteps": 4, "relax": 50, "average": 50, "equilibrate": 200,
            "modes": [2, 3]}
VALUES = ("Ko_over_G", "Ko", "G", "G1", "G2", "Ke", "Omega", "linearity_spread")


def rows_from_store(store, phis, k):
    t = cg.sweep.load(store).done.where({"model.eps": 0.6, **{f"protocol.{n}": v for n, v
                                                            in PROTOCOL.items()
                                                            if n != "modes"}})
    t = t.where({"drive.phase": phases(k)})
    rows = []
    for r in over_phases(t, ["lattice.phi", "model.kt"], VALUES):
        if r["lattice.phi"] in phis and r["model.kt"] in KT:
            rows.append(dict({"phi": r.pop("lattice.phi"), "kt": r.pop("model.kt")}, **r))
    return rows


def figure(rows, path):
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for k, phi in enumerate(sorted({r["phi"] for r in rows})):
        rr = [r for r in rows if r["phi"] == phi]
        kt = np.array([r["kt"] for r in rr])
        c, mk = f"C{k}", "os^"[k % 3]
        for ax, key in ((axes[0], "Ko_over_G"), (axes[1], "Omega")):
            y = np.array([r[key] for r in rr])
            if "Ko_over_G_phase_min" in rr[0]:
                lo = y - np.array([r[key + "_phase_min"] for r in rr])
                hi = np.array([r[key + "_phase_max"] for r in rr]) - y
                ax.errorbar(kt, y, yerr=[lo, hi], fmt=mk + "-", ms=4, color=c, capsize=2,
                            lw=0.8, label=f"phi={phi:g} (bars: min-max over phases)")
            else:
                ax.plot(kt, y, mk + "-", ms=4, color=c, label=f"phi={phi:g}")
    axes[0].axhspan(0.4 * 0.85, 0.4 * 1.15, color="0.88", lw=0, label="0.4 ± 15 %")
    axes[0].axhline(0.4, color="k", ls="--", lw=0.8, label="paper = mu(1-eps)")
    axes[0].set_ylabel("Ko / G")
    axes[1].set_ylabel("Omega (rad / time)")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("kt / kn")
        ax.legend(fontsize=7)
    axes[0].set_title("eps = 0.6, gamma_d = 1e-3, 8x8, step 1e-6", fontsize=8)
    save_figure(fig, path)


def main():
    ap = figure_parser(__doc__, OUT, 8)
    ap.add_argument("--phi", type=float, nargs="+", default=[0.92])
    add_sweep_options(ap)
    ap.set_defaults(phases=4)
    args = ap.parse_args()
    t0 = time.time()
    store = os.path.splitext(args.out)[0] + ".h5"
    os.makedirs(os.path.dirname(os.path.abspath(store)), exist_ok=True)
    print(f"== sweep into {store}")
    run(args, scene(args.n), {"lattice.phi": args.phi, "model.kt": KT,
                              "drive.phase": phases(args.phases)}, "elastic", store, PROTOCOL)
    rows = rows_from_store(store, args.phi, args.phases)
    print("| phi | kt | Ko/G | phase spread (min .. max) | G1 | G2 | Ke | Omega |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        spread = (f"{r['Ko_over_G_phase_min']:+.3f} .. {r['Ko_over_G_phase_max']:+.3f}"
                  if "Ko_over_G_phase_min" in r else "—")
        print(f"| {r['phi']:g} | {r['kt']:g} | {r['Ko_over_G']:+.3f} | {spread} | "
              f"{r['G1']:.4f} | {r['G2']:.4f} | {r['Ke']:+.4f} | {r['Omega']:+.2e} |")
    figure(rows, args.out)
    write_results(args.out, {"rows": rows, "protocol": PROTOCOL, "phases": phases(args.phases),
                                 "store": os.path.basename(store)}, t0)


if __name__ == "__main__":
    main()
