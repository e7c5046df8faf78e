"""Fig. 4d: D2min time series of the driven amorphous packing (continuous plastic
rearrangements, chiral and achiral), and the drive amplitude they need.

The bidisperse glass (examples/_amorphous.py: N = 1000, phi = 0.85, kt = 10, mu = 1) is
driven by SLLOD oscillatory shear for ``--periods`` T_d at each drive amplitude gamma_d,
for eps = 0.6 (chiral) and 0 (achiral), over seeds.  Once per period (same drive phase)
the positions are stored; D2min (Falk-Langer, per neighbour, rcut = 3.6, in units of the
small radius squared) between snapshots ``--lag`` periods apart gives the time series.
Reported per run: the mean D2min and the fraction of discs with D2min > 0.01 (a non-affine
displacement above 10 % of the small radius in ``lag`` periods) in the first and last
quarters of the run, their ratio (1: steady, << 1: the rearrangements die out), the
emergent spin and mean |psi6| at the end (the packing must not crystallise), and the
analysis cost per snapshot against the simulation cost per period.

~6 min on one core (16 runs of 1000 periods); ``--quick`` ~20 s:

    python examples/fig4d_d2min.py --out docs/figures
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _amorphous import SCENE, drive_run, load_partial, packing, parser, paths, write_atomic
from _common import pyplot, save_figure

from chiralgran.analysis import D2minSeries, psi6

NAME = "fig4d_d2min"
RCUT = 3.6
THRESHOLD = 0.01


def run_case(n, amplitude, eps, seed, periods, lag):
    atoms = packing(n, seed, eps=eps)
    _, st, wall = drive_run(atoms, amplitude, periods)
    t = time.perf_counter()
    ser = D2minSeries(RCUT, lag=lag, normalize=True)
    for k in range(len(st.pos)):              # the series analyses each snapshot as it comes
        ser.append(st.frame(k), st.times[k])
    ser.compute()
    t_d2 = (time.perf_counter() - t) / len(st.pos)
    mean = ser.mean
    frac = ser.fraction_above(THRESHOLD)
    q = max(len(mean) // 4, 1)
    omega = float((atoms.arrays["angles"] - st.theta[0]).mean() / (st.times[-1] - st.times[0]))
    return dict(amplitude=amplitude, eps=eps, seed=seed, times=ser.times, mean=mean,
                fraction=frac, early_mean=float(mean[:q].mean()),
                late_mean=float(mean[-q:].mean()), early_fraction=float(frac[:q].mean()),
                late_fraction=float(frac[-q:].mean()),
                late_over_early=float(mean[-q:].mean() / mean[:q].mean()),
                Omega=omega, psi6=float(np.abs(psi6(atoms)).mean()),
                map_positions=st.pos[-1 - lag], map_d2min=ser.particle_d2min[-1],
                radii=atoms.arrays["radii"],
                wall_sim_per_period=wall / periods, wall_d2min_per_frame=t_d2,
                wall_snapshot_per_frame=st.wall / len(st.pos))


def main(argv=None):
    ap = parser(__doc__, NAME)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--periods", type=int, default=1000)
    ap.add_argument("--lag", type=int, default=10)
    ap.add_argument("--amplitudes", type=float, nargs="+", default=[1e-3, 3e-3, 1e-2, 3e-2])
    ap.add_argument("--eps", type=float, nargs="+", default=[0.6, 0.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    a = ap.parse_args(argv)
    if a.quick:
        a.n, a.periods, a.amplitudes, a.seeds = 300, 100, [1e-3, 3e-2], [1]
    t0 = time.time()
    png, js, part = paths(a.out, NAME)
    config = dict(n=a.n, periods=a.periods, lag=a.lag, amplitudes=a.amplitudes, eps=a.eps,
                  seeds=a.seeds, rcut=RCUT, threshold=THRESHOLD, scene=SCENE)
    cases = load_partial(part, config)
    for amp in a.amplitudes:
        for eps in a.eps:
            for seed in a.seeds:
                key = f"{amp:g}/{eps:g}/{seed}"
                if key in cases:
                    continue
                r = run_case(a.n, amp, eps, seed, a.periods, a.lag)
                cases[key] = r
                print(f"gamma_d={amp:g} eps={eps:g} seed={seed}: D2min early/late "
                      f"{r['early_mean']:.3g}/{r['late_mean']:.3g} (ratio "
                      f"{r['late_over_early']:.2f}), fraction > {THRESHOLD:g}: "
                      f"{r['early_fraction']:.3f}/{r['late_fraction']:.3f}, "
                      f"Omega={r['Omega']:+.3e}, |psi6|={r['psi6']:.3f}, sim "
                      f"{r['wall_sim_per_period'] * 1e3:.1f} ms/T, D2min "
                      f"{r['wall_d2min_per_frame'] * 1e3:.1f} ms/frame", flush=True)
                write_atomic(dict(config=config, cases=cases), part)
    # summary per (amplitude, eps): mean and spread over seeds
    summary = []
    for amp in a.amplitudes:
        for eps in a.eps:
            rs = [cases[f"{amp:g}/{eps:g}/{s}"] for s in a.seeds]
            row = dict(amplitude=amp, eps=eps)
            for k in ("late_mean", "late_fraction", "late_over_early", "Omega", "psi6"):
                v = np.array([r[k] for r in rs])
                row[k] = float(v.mean())
                row[k + "_err"] = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None
            summary.append(row)
    cost = np.array([[r["wall_sim_per_period"], r["wall_d2min_per_frame"],
                      r["wall_snapshot_per_frame"]] for r in cases.values()])
    perf = dict(n=a.n, sim_per_period_s=float(cost[:, 0].mean()),
                d2min_per_frame_s=float(cost[:, 1].mean()),
                snapshot_per_frame_s=float(cost[:, 2].mean()),
                analysis_fraction=float((cost[:, 1] + cost[:, 2]).mean() / cost[:, 0].mean()))

    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.3))
    colors = dict(zip(a.amplitudes, ["C0", "C1", "C2", "C3", "C4", "C5"]))
    for amp in a.amplitudes:
        for eps in a.eps:
            r = cases[f"{amp:g}/{eps:g}/{a.seeds[0]}"]
            ax[0].semilogy(r["times"], r["mean"], color=colors[amp],
                           ls="-" if eps else "--", lw=0.8,
                           label=f"$\\gamma_d$={amp:g}, $\\epsilon$={eps:g}")
    ax[0].set_xlabel("t / T_d")
    ax[0].set_ylabel(f"mean D2min(t, t+{a.lag} T_d) / R$^2$ per neighbour")
    ax[0].legend(fontsize=7, ncol=2)
    for eps, mk in zip(a.eps, "os^"):
        rows = [s for s in summary if s["eps"] == eps]
        ax[1].errorbar([s["amplitude"] for s in rows], [s["late_fraction"] for s in rows],
                       yerr=[s["late_fraction_err"] or 0 for s in rows], fmt=mk + "-",
                       label=f"$\\epsilon$={eps:g}, last quarter")
    ax[1].set_xscale("log")
    ax[1].set_xlabel("drive amplitude $\\gamma_d$")
    ax[1].set_ylabel(f"fraction of discs with D2min > {THRESHOLD:g}")
    ax[1].legend(fontsize=8)
    big = 1e-2 if 1e-2 in a.amplitudes else max(a.amplitudes)
    r = cases[f"{big:g}/{a.eps[0]:g}/{a.seeds[0]}"]
    p = np.asarray(r["map_positions"])
    sc = ax[2].scatter(p[:, 0], p[:, 1], c=np.log10(np.asarray(r["map_d2min"]) + 1e-8),
                       s=12 * np.asarray(r["radii"]) ** 2, cmap="magma")
    fig.colorbar(sc, ax=ax[2], label="log10 D2min")
    ax[2].set_aspect("equal")
    ax[2].set_title(f"last {a.lag} T_d, $\\gamma_d$={big:g}, $\\epsilon$={a.eps[0]:g}")
    save_figure(fig, png)
    keep = {}
    for k, v in cases.items():            # time series every 10th pair (keeps the JSON small)
        keep[k] = {kk: vv for kk, vv in v.items()
                   if kk not in ("map_positions", "map_d2min", "radii")}
        for kk in ("times", "mean", "fraction"):
            keep[k][kk] = np.asarray(v[kk])[::10]
    write_atomic(dict(config=config, summary=summary, performance=perf, cases=keep,
                      wall_s=time.time() - t0), js)
    os.remove(part)
    print(f"wrote {png} and {js} ({time.time() - t0:.0f} s)")
    for s in summary:
        print(s)
    print(perf)


if __name__ == "__main__":
    main()
