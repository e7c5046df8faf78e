"""Paper Fig. 3(d)-(e): odd modulus Ko against eps and phi, with the heuristic
Ko = mu (1 - eps) G (paper Eq. 4, ``chiralgran.theory.odd_modulus_prediction``).

Only the pure shears are applied (modes 2 and 3): Ko = (C23 - C32)/2, G = (G1 + G2)/2.
Triangular lattice (bonds along x), gamma_d = 1e-3, T_d = 1, mu = 1, step 1e-7 x 4, relax
20 T, average 20 T (10 T of relaxation is already converged, docs/validation.md),
equilibrate 200 T.  (d) eps = 0 ... 0.9 at phi = 0.92 for kt = 10 and kt = 100; (e) phi =
0.905 ... 0.97 at eps = 0.6, kt = 10 and kt = 100.  Points that fail the linearity check
are drawn hollow and left out of the lines (kt = 10, eps = 0.05 and kt = 100, eps = 0.4;
steps of 1e-6 give the same Ko elsewhere).

Every point is one row of a sweep store (``chiralgran.sweep``, measure ``"elastic"``;
``fig3de_ko.h5`` next to the figure), run on ``--workers`` processes or a dask cluster
and resumed on a rerun; the figure and JSON are drawn from the store.  ``--fine`` adds
points between the grid's, ``--phases K`` repeats every point at K drive phases (error
bars: min-max over the phases).  Prints the numbers, writes figures/fig3de_ko.png, .json
and .h5 (docs: ``--out docs/figures/fig3de_ko.png``).  ~1.5 min on 2 workers (default
grid, 1 phase); ``--fine --phases 4`` (528 points) ~12 min:

    python examples/fig3de_ko.py [--n 8] [--workers 2]
    python examples/fig3de_ko.py --fine --phases 4 --out docs/figures/fig3de_ko_sweep.png
"""
import os
import time

import numpy as np

from _common import default_out, figure_parser, pyplot, save_figure, write_results
from _sweep import add_sweep_options, over_phases, phases, run, scene
import chiralgran as cg
from chiralgran import theory

OUT = default_out("fig3de_ko")
EPS = sorted(set(np.round(np.arange(0.0, 0.901, 0.05), 3).tolist() + [0.12, 0.14, 0.16]))
PHI = [0.905, 0.9075, 0.91, 0.9125, 0.915, 0.92, 0.925, 0.93, 0.9325, 0.935, 0.94, 0.945,
       0.95, 0.96, 0.97]
PROTOCOL = dict(amplitude=1e-3, period=1.0, dt=0.01, step=1e-7, nsteps=4, relax=20,
                average=20, equilibrate=200, modes=(2, 3))


VALUES = ("G1", "G2", "G", "Ke", "Ko", "Ko_err", "Omega", "C_2_3", "C_3_2", "mean_fn",
          "linearity_spread", "linear_all", "spinning")


def scan_rows(table, n, key, fixed):
    """Rows of one scan from the store (``key`` varies, ``fixed`` held), averaged over the
    drive phases, with the heuristic mu(1-eps)G of the averaged G and Omega."""
    t = table.done.where({"lattice.nx": n, **fixed})
    # a point is linear when the fit says so and no LinearityWarning was raised
    t.results["linear_all"] = np.array(
        [bool(lin) and "LinearityWarning" not in w for lin, w in zip(t["linear"],
                                                                      t["warnings"])])
    rows = []
    for r in over_phases(t, ["model.kt", key], VALUES):
        eps = fixed.get("model.eps", r.get("model.eps"))
        phi = fixed.get("lattice.phi", r.get("lattice.phi"))
        spinning = r["spinning"] >= 0.5          # ElasticTensor.spinning (most phases)
        G = r["G"]
        pred = theory.odd_modulus_prediction(1.0, eps, G, spinning=spinning, Omega=r["Omega"])
        row = dict(eps=eps, phi=phi, kt=r["model.kt"], n=n, G1=r["G1"], G2=r["G2"], G=G,
                   Ke=r["Ke"], Ko=r["Ko"], Ko_err=r["Ko_err"],
                   Ko_over_G=r["Ko"] / G if G > 0 else float("nan"), Ko_pred=pred,
                   mu_1_minus_eps=1.0 * (1 - eps), Omega=r["Omega"], spinning=spinning,
                   linear=r["linear_all"] == 1.0, spread=r["linearity_spread"],
                   C23=r["C_2_3"], C32=r["C_3_2"], mean_fn=r["mean_fn"], phases=r["phases"])
        row.update({k: v for k, v in r.items() if "_phase_" in k})
        rows.append(row)
    return rows


def print_rows(rows, key):
    print(f"| {key} | Omega | G1 | G2 | G | Ke | Ko | Ko/G | mu(1-eps)G | Ko/pred | linear |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ratio = r["Ko"] / r["Ko_pred"] if r["Ko_pred"] else float("nan")
        print(f"| {r[key]:.4g} | {r['Omega']:+.3e} | {r['G1']:.4f} | {r['G2']:.4f} | "
              f"{r['G']:.4f} | {r['Ke']:+.4f} | {r['Ko']:+.4f} | {r['Ko_over_G']:+.3f} | "
              f"{r['Ko_pred']:+.4f} | {ratio:.2f} | "
              f"{'yes' if r['linear'] else 'NO'} ({r['spread']:.2g}) |")


def figure(eps_rows, phi_rows, path):
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, rows, key in ((axes[0], eps_rows, "eps"), (axes[1], phi_rows, "phi")):
        for kt, c in ((10.0, "C0"), (100.0, "C3")):
            rr = [r for r in rows if r["kt"] == kt]
            if not rr:
                continue
            x = np.array([r[key] for r in rr])
            ko = np.array([r["Ko"] for r in rr])
            lin = np.array([r["linear"] for r in rr])
            pred = np.array([r["Ko_pred"] for r in rr])
            ax.plot(x[lin], ko[lin], "o-", color=c, ms=4, lw=0.8, label=f"Ko, kt={kt:g}")
            if "Ko_phase_min" in rr[0]:            # spread over the drive phases
                lo = ko - np.array([r["Ko_phase_min"] for r in rr])
                hi = np.array([r["Ko_phase_max"] for r in rr]) - ko
                ax.errorbar(x[lin], ko[lin], yerr=[lo[lin], hi[lin]], fmt="none", ecolor=c,
                            capsize=2, lw=0.7)
            ax.plot(x[lin], pred[lin], "--", color=c, label=f"mu(1-eps)G, kt={kt:g}")
            if (~lin).any():
                lo, hi = ko[lin].min(), max(ko[lin].max(), pred[lin].max())
                ax.plot(x[~lin], np.clip(ko[~lin], lo - 0.05, hi + 0.05), "o", color=c,
                        mfc="none", ms=6, label=f"non-linear (clipped), kt={kt:g}")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel(key)
        ax.set_ylabel("Ko")
        ax.legend(fontsize=7)
    bars = " (bars: min-max over drive phases)" if "Ko_phase_min" in eps_rows[0] else ""
    axes[0].set_title(f"(d) phi = 0.92{bars}", fontsize=9)
    axes[1].set_title("(e) eps = 0.6", fontsize=9)
    axes[1].axvline(np.pi / (2 * np.sqrt(3)), color="grey", ls=":", lw=0.8)
    save_figure(fig, path)


def main():
    ap = figure_parser(__doc__, OUT, 8)
    ap.add_argument("--kt", type=float, nargs="+", default=[10.0, 100.0])
    ap.add_argument("--fine", action="store_true", help="more points between the grid's")
    add_sweep_options(ap)
    args = ap.parse_args()
    t0 = time.time()
    store = os.path.splitext(args.out)[0] + ".h5"
    os.makedirs(os.path.dirname(os.path.abspath(store)), exist_ok=True)
    eps_grid, phi_grid = EPS, PHI
    if args.fine:
        eps_grid = sorted(set(EPS) | set(np.round(np.arange(0.0, 0.901, 0.025), 4).tolist()))
        phi_grid = sorted(set(PHI) | set(np.round(np.arange(0.905, 0.9701, 0.0025), 5)
                                              .tolist()))
    proto = {k: v for k, v in PROTOCOL.items() if k not in ("amplitude", "period", "dt")}
    proto["modes"] = list(proto["modes"])
    ph = {"drive.phase": phases(args.phases)}
    n = args.n
    print(f"== sweeps into {store}")
    run(args, scene(n), {"model.kt": args.kt, "model.eps": eps_grid, **ph}, "elastic", store,
        proto)
    run(args, scene(n), {"model.kt": args.kt, "lattice.phi": phi_grid, **ph}, "elastic",
        store, proto)
    table = cg.sweep.load(store)
    t = table.where({"protocol.step": PROTOCOL["step"], "protocol.relax": PROTOCOL["relax"],
                     "protocol.average": PROTOCOL["average"]})
    t = t.where({"drive.phase": phases(args.phases)})
    eps_rows = [r for r in scan_rows(t, n, "model.eps", {"lattice.phi": 0.92})
                if r["kt"] in args.kt and r["eps"] in eps_grid]
    phi_rows = [r for r in scan_rows(t, n, "lattice.phi", {"model.eps": 0.6})
                if r["kt"] in args.kt and r["phi"] in phi_grid]
    for kt in args.kt:
        print(f"== Ko(eps), phi = 0.92, kt = {kt:g}, {n}x{n}")
        print_rows([r for r in eps_rows if r["kt"] == kt], "eps")
    for kt in args.kt:
        print(f"== Ko(phi), eps = 0.6, kt = {kt:g}, {n}x{n}")
        print_rows([r for r in phi_rows if r["kt"] == kt], "phi")
    figure(eps_rows, phi_rows, args.out)
    write_results(args.out, dict(eps_scan=eps_rows, phi_scan=phi_rows, protocol=PROTOCOL,
                                 phases=phases(args.phases), store=os.path.basename(store)),
                  t0)


if __name__ == "__main__":
    main()
