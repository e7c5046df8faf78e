"""Paper Fig. 3(a)-(b): emergent spin Omega against chirality eps and packing fraction phi.

Triangular lattice (bonds along x) under SLLOD oscillatory shear (gamma_d = 1e-3, T_d = 1),
the paper's contact law, mu = 1.  (a) Omega(eps), eps = 0 ... 0.9 at phi = 0.92, for
kt = 10 (the default scene) and kt = 100; (b) Omega(phi), phi = 0.88 ... 0.97 at eps = 0.6
(below pi/(2 sqrt 3) = 0.9069 the discs do not touch).  For every point the fraction of
contact-steps that slide over one period (smooth sense mu(1-eps), rough sense mu(1+eps)) is
recorded too: the paper's explanation of the eps threshold is that below it the slip force
is never reached.

A perfect lattice under the drive stays a Bravais lattice (all discs equivalent), so the
8x8 default gives the same Omega as any N (checked against 16x16 at one point).

Every point is one row of a sweep store (``chiralgran.sweep``; ``fig3ab_spin.h5`` next to
the figure): the points run on ``--workers`` processes (or a dask cluster,
``--scheduler``), a rerun resumes, and the figure and JSON are drawn from the store.
``--fine`` halves the grid steps, ``--phases K`` repeats every point at K drive phases
(error bars: standard error over the phases).  Prints the numbers, writes
figures/fig3ab_spin.png, .json and .h5 (docs: ``--out docs/figures/fig3ab_spin.png``).
~1 min on 2 workers (default grid, 1 phase); ``--fine --phases 4`` (668 points) ~6 min:

    python examples/fig3ab_spin.py [--n 8] [--equilibrate 200] [--workers 2]
    python examples/fig3ab_spin.py --fine --phases 4 --out docs/figures/fig3ab_spin_sweep.png
"""
import os
import time

import numpy as np

from _common import default_out, figure_parser, pyplot, save_figure, write_results
from _sweep import add_sweep_options, over_phases, phases, run, scene
import chiralgran as cg
from chiralgran.measure import EmergentSpin

OUT = default_out("fig3ab_spin")
PHI_CONTACT = np.pi / (2 * np.sqrt(3))           # 0.9069: neighbours touch
EPS = sorted(set(np.round(np.arange(0.0, 0.901, 0.05), 3).tolist()
                 + [0.01, 0.02, 0.03, 0.12, 0.14, 0.16, 0.18]))
PHI = sorted(set(np.round(np.arange(0.88, 0.9701, 0.005), 4).tolist()
                 + [0.907, 0.908, 0.9325, 0.9375]))
ZERO = 1e-6          # |Omega| below this (1e-3 of the eps = 0.6 value) counts as no spin


def sliding_fractions(dyn):
    """Run one drive period recording the state of every contact at every step: fraction
    of contact-steps sliding in the smooth (mu(1-eps)) and rough (mu(1+eps)) sense."""
    dyn.record_contacts(True)
    counts = np.zeros(3)

    def obs():
        _, _, _, _, st, fn, _ = dyn.pair_history()
        on = fn != 0.0
        counts[0] += on.sum()
        counts[1] += (st[on] == 3).sum()      # sense -1: smooth, threshold mu(1-eps)|fn|
        counts[2] += (st[on] == 2).sum()      # sense +1: rough, threshold mu(1+eps)|fn|

    dyn.attach(obs, interval=1)
    dyn.run(int(round(1.0 / dyn.dt)))
    dyn.observers.pop()
    dyn.record_contacts(False)
    if counts[0] == 0:
        return 0.0, 0.0, 0.0
    return counts[1] / counts[0], counts[2] / counts[0], counts[0] / (1.0 / dyn.dt) / len(dyn.atoms)


def spin_and_sliding(dyn, equilibrate=200, average=100):
    """The sweep's measure: Omega (mean, error, particle spread) and the sliding
    fractions over one more period."""
    drv = dyn.drive
    sp = EmergentSpin(amplitude=drv.amplitude, period=drv.period, dt=dyn.dt,
                      equilibrate=equilibrate, average=average).compute(dyn.atoms, dyn=dyn)
    smooth, rough, z = sliding_fractions(dyn)
    return dict(Omega=sp.mean, Omega_err=sp.mean_err, Omega_std=sp.std, slide_smooth=smooth,
                slide_rough=rough, contacts=z)


VALUES = ("Omega", "Omega_err", "Omega_std", "slide_smooth", "slide_rough", "contacts")


def scan_rows(table, n, key, fixed):
    """Rows of one scan (``key`` varies; ``fixed`` columns held) from the store, averaged
    over the drive phases, in the keys of the figure and JSON."""
    t = table.done.where({"lattice.nx": n, **fixed})
    rows = []
    for r in over_phases(t, ["model.kt", key], VALUES):
        row = dict(eps=fixed.get("model.eps", r.get("model.eps")),
                   phi=fixed.get("lattice.phi", r.get("lattice.phi")), kt=r["model.kt"], n=n)
        row.update({k: v for k, v in r.items() if k not in ("model.kt", key)})
        row["spinning"] = bool(abs(row["Omega"]) > ZERO)
        rows.append(row)
    return rows


def linear_fit(rows, lo, hi):
    pts = [(r["eps"], r["Omega"]) for r in rows if lo - 1e-9 <= r["eps"] <= hi + 1e-9]
    x, y = np.array(pts).T
    s, c = np.polyfit(x, y, 1)
    res = y - (s * x + c)
    return dict(range=[lo, hi], slope=float(s), intercept=float(c),
                eps_c=float(-c / s), max_rel_residual=float(np.abs(res).max() / np.abs(y).max()))


def _scan_column(top, bottom, rows, key, fits=None):
    """Omega (top) and sliding fractions (bottom) against ``key``, one line per kt; with
    ``fits`` (the eps scan) the linear fit of every kt is drawn dotted."""
    for k, kt in enumerate(sorted({r["kt"] for r in rows})):
        mk, c = "os^"[k % 3], f"C{k}"
        rr = [r for r in rows if r["kt"] == kt]
        x = np.array([r[key] for r in rr])
        top.plot(x, [r["Omega"] for r in rr], mk + "-", ms=4, color=c, label=f"kt={kt:g}")
        if "Omega_phase_sem" in rr[0]:
            top.errorbar(x, [r["Omega"] for r in rr], yerr=[r["Omega_phase_sem"] for r in rr],
                         fmt="none", ecolor=c, capsize=2, lw=0.8)
        if fits is not None:
            f = fits[str(kt)]
            xx = np.linspace(max(f["eps_c"], 0), 0.9, 2)
            top.plot(xx, f["slope"] * xx + f["intercept"], "k:", lw=0.8)
        bottom.plot(x, [r["slide_smooth"] for r in rr], mk + "-", ms=3, color=c,
                    label=f"smooth, kt={kt:g}")
        bottom.plot(x, [r["slide_rough"] for r in rr], mk + "--", ms=3, mfc="none",
                    color=c, label=f"rough, kt={kt:g}")


def figure(eps_rows, phi_rows, fits, path):
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.4), sharex="col",
                             gridspec_kw=dict(height_ratios=(2, 1)))
    _scan_column(axes[0, 0], axes[1, 0], eps_rows, "eps", fits)
    axes[0, 0].set_ylabel("Omega (rad / time)")
    axes[0, 0].set_title("(a) phi = 0.92 (dotted: linear fits)", fontsize=9)
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].set_xlabel("eps")
    axes[1, 0].set_ylabel("sliding fraction")
    axes[1, 0].legend(fontsize=7)
    _scan_column(axes[0, 1], axes[1, 1], phi_rows, "phi")
    for ax in axes[:, 1]:
        ax.axvline(PHI_CONTACT, color="grey", ls=":", lw=0.8)
    axes[0, 1].set_title("(b) eps = 0.6 (dotted: contact at pi/(2 sqrt 3))", fontsize=9)
    axes[0, 1].legend(fontsize=8)
    axes[1, 1].set_xlabel("phi")
    axes[1, 1].legend(fontsize=7)
    save_figure(fig, path)


def main():
    ap = figure_parser(__doc__, OUT, 8)
    ap.add_argument("--equilibrate", type=int, default=200, help="periods before measuring")
    ap.add_argument("--average", type=int, default=100, help="periods measured")
    ap.add_argument("--kt", type=float, nargs="+", default=[10.0, 100.0],
                    help="tangential springs of the eps scan")
    ap.add_argument("--phi-kt", type=float, nargs="+", default=[10.0, 100.0],
                    help="tangential springs of the phi scan")
    ap.add_argument("--fine", action="store_true", help="half the grid steps")
    add_sweep_options(ap)
    args = ap.parse_args()
    t0 = time.time()
    store = os.path.splitext(args.out)[0] + ".h5"
    os.makedirs(os.path.dirname(os.path.abspath(store)), exist_ok=True)
    eps_grid, phi_grid = EPS, PHI
    if args.fine:
        eps_grid = sorted(set(EPS) | set(np.round(np.arange(0.0, 0.901, 0.025), 4).tolist()))
        phi_grid = sorted(set(PHI) | set(np.round(np.arange(0.88, 0.9701, 0.0025), 5).tolist()))
    proto = dict(equilibrate=args.equilibrate, average=args.average)
    ph = {"drive.phase": phases(args.phases)}
    n = args.n
    print(f"== sweeps into {store}")
    run(args, scene(n), {"model.kt": args.kt, "model.eps": eps_grid, **ph}, spin_and_sliding,
        store, proto)
    base = dict(scene(n), model={"eps": 0.6})
    run(args, base, {"model.kt": args.phi_kt, "lattice.phi": phi_grid, **ph},
        spin_and_sliding, store, proto)
    big = scene(2 * n)
    big["model"] = {"eps": 0.6}
    run(args, big, {"model.kt": [10.0], **ph}, spin_and_sliding, store, proto)
    table = cg.sweep.load(store)
    t = table.where({"protocol.equilibrate": args.equilibrate,
                     "protocol.average": args.average})
    t = t.where({"drive.phase": phases(args.phases)})
    eps_rows = [r for r in scan_rows(t, n, "model.eps", {"lattice.phi": 0.92})
                if r["kt"] in args.kt and r["eps"] in eps_grid]
    phi_rows = [r for r in scan_rows(t, n, "lattice.phi", {"model.eps": 0.6})
                if r["kt"] in args.phi_kt and r["phi"] in phi_grid]
    fits = {}
    for kt in args.kt:
        rr = [r for r in eps_rows if r["kt"] == kt]
        print(f"== Omega(eps), phi = 0.92, kt = {kt:g}, {n}x{n}, {rr[0]['phases']} phase(s)")
        print("| eps | Omega | err | particle std | sliding smooth | sliding rough |")
        print("|---|---|---|---|---|---|")
        for r in rr:
            err = r.get("Omega_phase_sem", r["Omega_err"])
            print(f"| {r['eps']:.3f} | {r['Omega']:+.4e} | {err:.1e} | "
                  f"{r['Omega_std']:.1e} | {r['slide_smooth']:.3f} | {r['slide_rough']:.3f} |")
        on = [r["eps"] for r in rr if r["spinning"]]
        off = [r["eps"] for r in rr if not r["spinning"] and r["eps"] < min(on, default=1)]
        lo = min(on) + 0.05 if on else 0.2
        fits[str(kt)] = dict(linear_fit(rr, lo, 0.6), last_zero=max(off, default=None),
                             first_spinning=min(on, default=None),
                             fit_all=linear_fit(rr, lo, 0.9))
        f = fits[str(kt)]
        print(f"kt={kt:g}: |Omega| < {ZERO:g} for eps <= {f['last_zero']}, spinning from "
              f"eps = {f['first_spinning']}; linear fit on [{lo:.2f}, 0.6]: slope "
              f"{f['slope']:+.4e}, eps_c = {f['eps_c']:.3f}, max rel. residual "
              f"{f['max_rel_residual']:.3f}; on [{lo:.2f}, 0.9]: max rel. residual "
              f"{f['fit_all']['max_rel_residual']:.3f}")
    for kt in args.phi_kt:
        rr = [r for r in phi_rows if r["kt"] == kt]
        print(f"== Omega(phi), eps = 0.6, kt = {kt:g}, {n}x{n}")
        print("| phi | Omega | err | contacts/disc | sliding smooth | sliding rough |")
        print("|---|---|---|---|---|---|")
        for r in rr:
            err = r.get("Omega_phase_sem", r["Omega_err"])
            print(f"| {r['phi']:.4f} | {r['Omega']:+.4e} | {err:.1e} | "
                  f"{2 * r['contacts']:.2f} | {r['slide_smooth']:.3f} | "
                  f"{r['slide_rough']:.3f} |")
        on = [r["phi"] for r in rr if r["spinning"]]
        print(f"kt={kt:g}: spinning (|Omega| > {ZERO:g}) for phi in "
              f"[{min(on, default=np.nan):.4f}, {max(on, default=np.nan):.4f}]")
        fits[f"phi_window_kt{kt:g}"] = [min(on, default=None), max(on, default=None)]
    small = next(r for r in scan_rows(t, n, "model.eps", {"lattice.phi": 0.92})
                 if r["kt"] == 10.0 and r["eps"] == 0.6)
    big_row = next(r for r in scan_rows(t, 2 * n, "model.eps", {"lattice.phi": 0.92})
                   if r["kt"] == 10.0 and r["eps"] == 0.6)
    print(f"N check (eps 0.6, kt 10): Omega {small['Omega']:+.6e} ({n}x{n}) vs "
          f"{big_row['Omega']:+.6e} ({2 * n}x{2 * n})")
    figure(eps_rows, phi_rows, fits, args.out)
    write_results(args.out, dict(eps_scan=eps_rows, phi_scan=phi_rows, fits=fits,
                                 N_check=[small, big_row], zero_threshold=ZERO,
                                 phi_contact=PHI_CONTACT, phases=phases(args.phases),
                                 store=os.path.basename(store)), t0)


if __name__ == "__main__":
    main()
