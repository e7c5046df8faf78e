"""Paper Fig. 3(d)-(e): odd modulus Ko against eps and phi, with the heuristic
Ko = mu (1 - eps) G (paper Eq. 4, ``chiralgran.theory.odd_modulus_prediction``).

Only the pure shears are applied (modes 2 and 3): Ko = (C23 - C32)/2, G = (G1 + G2)/2.
Triangular lattice (bonds along x), gamma_d = 1e-3, T_d = 1, mu = 1, step 1e-7 x 4, relax
20 T, average 20 T (10 T of relaxation is already converged, docs/validation.md),
equilibrate 200 T.  (d) eps = 0 ... 0.9 at phi = 0.92 for kt = 10 and kt = 100; (e) phi =
0.905 ... 0.97 at eps = 0.6, kt = 10 and kt = 100.  Points that fail the linearity check
are drawn hollow and left out of the lines (kt = 10, eps = 0.05 and kt = 100, eps = 0.4;
steps of 1e-6 give the same Ko elsewhere).  Prints the numbers, writes
figures/fig3de_ko.png and .json (docs: ``--out docs/figures/fig3de_ko.png``).
~2 min on one core (measured 106 s):

    python examples/fig3de_ko.py [--n 8]
"""
import time
import warnings

import numpy as np

from _common import default_out, figure_parser, pyplot, save_figure, write_results
from chiralgran import theory
from chiralgran.measure import ElasticTensor, LinearityWarning
from chiralgran.build import lattice_scene

OUT = default_out("fig3de_ko")
EPS = sorted(set(np.round(np.arange(0.0, 0.901, 0.05), 3).tolist() + [0.12, 0.14, 0.16]))
PHI = [0.905, 0.9075, 0.91, 0.9125, 0.915, 0.92, 0.925, 0.93, 0.9325, 0.935, 0.94, 0.945,
       0.95, 0.96, 0.97]
PROTOCOL = dict(amplitude=1e-3, period=1.0, dt=0.01, step=1e-7, nsteps=4, relax=20,
                average=20, equilibrate=200, modes=(2, 3))


def measure(n, eps, phi, kt, **proto):
    atoms = lattice_scene(n, n, phi=phi, eps=eps, kt=kt)
    p = dict(PROTOCOL, **proto)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        et = ElasticTensor(**p).compute(atoms)
    nonlin = sum(issubclass(w.category, LinearityWarning) for w in caught)
    m = et.moduli
    G = et.G
    pred = theory.odd_modulus_prediction(1.0, eps, G, spinning=et.spinning, Omega=et.Omega)
    spread = max(float(np.max(v["spread"])) for v in et.linearity.values())
    return dict(eps=eps, phi=phi, kt=kt, n=n, G1=m["G1"], G2=m["G2"], G=G, Ke=m["Ke"],
                Ko=m["Ko"], Ko_err=et.moduli_err["Ko"],
                Ko_over_G=m["Ko"] / G if G > 0 else float("nan"), Ko_pred=pred,
                mu_1_minus_eps=1.0 * (1 - eps), Omega=et.Omega, spinning=et.spinning,
                linear=et.linear and not nonlin, spread=spread, C23=et.C[2, 3],
                C32=et.C[3, 2], mean_fn=et.mean_fn)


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
            ax.plot(x[lin], pred[lin], "--", color=c, label=f"mu(1-eps)G, kt={kt:g}")
            if (~lin).any():
                lo, hi = ko[lin].min(), max(ko[lin].max(), pred[lin].max())
                ax.plot(x[~lin], np.clip(ko[~lin], lo - 0.05, hi + 0.05), "o", color=c,
                        mfc="none", ms=6, label=f"non-linear (clipped), kt={kt:g}")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel(key)
        ax.set_ylabel("Ko")
        ax.legend(fontsize=7)
    axes[0].set_title("(d) phi = 0.92", fontsize=9)
    axes[1].set_title("(e) eps = 0.6", fontsize=9)
    axes[1].axvline(np.pi / (2 * np.sqrt(3)), color="grey", ls=":", lw=0.8)
    save_figure(fig, path)


def main():
    ap = figure_parser(__doc__, OUT, 8)
    ap.add_argument("--kt", type=float, nargs="+", default=[10.0, 100.0])
    args = ap.parse_args()
    t0 = time.time()
    eps_rows, phi_rows = [], []
    for kt in args.kt:
        print(f"== Ko(eps), phi = 0.92, kt = {kt:g}, {args.n}x{args.n}")
        rows = [measure(args.n, e, 0.92, kt) for e in EPS]
        print_rows(rows, "eps")
        eps_rows += rows
    for kt in args.kt:
        print(f"== Ko(phi), eps = 0.6, kt = {kt:g}, {args.n}x{args.n}")
        rows = [measure(args.n, 0.6, p, kt) for p in PHI]
        print_rows(rows, "phi")
        phi_rows += rows
    figure(eps_rows, phi_rows, args.out)
    write_results(args.out, dict(eps_scan=eps_rows, phi_scan=phi_rows, protocol=PROTOCOL), t0)


if __name__ == "__main__":
    main()
