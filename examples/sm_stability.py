"""SM "Stability": a polycrystal heals at small mu(1-eps) and proliferates defects at large
mu(1-eps); the steady mean |psi6| against mu(1-eps) for mu = 1 ... 4 at eps = 0.6 (paper:
a transition near mu(1-eps) = 1.1; at mu = 4, Ko ~ 1.6 G).

The points run through :func:`chiralgran.sweep.run` (a local process pool, or a dask
cluster with ``--scheduler``): the scene is :func:`polycrystal_dynamics` (one parameter
point -> a driven polycrystal), the measure :func:`order_series` (mean |psi6| and defects
every ``sample`` periods).  :func:`stability_point` is the same point as one function call.
The scene is a polycrystal of about 1,000 discs (4 grains, phi = 0.90,
kt = 10, no drag) driven 10^3 periods, mean |psi6| averaged over the last 20 % of the
samples.  mu = 1, 1.5, 2, 2.5, 2.75, 3, 3.25, 3.5, 4 with three seeds at gamma_d = 1e-2
(where the polycrystal evolves within 10^3 periods, fig4a_healing.py), one seed at the
paper's gamma_d = 1e-3, and three seeds at gamma_d = 1e-3 with kt = 100 (the SM's upper
kt, at which the lattice at mu = 4 has the paper's Ko = 1.6 G).  The transition is located where the seed-averaged steady
|psi6| crosses half-way between its mu = 1 and mu = 4 values (error from resampling the
seeds).  Also Ko / G of the perfect lattice at mu = 4, eps = 0.6 (8x8, the default
protocol, modes e2 and e3) at kt = 10 and 100.

Writes sm_stability.png and .json into ``--out`` (default ./sm_stability;
``--fine``: sm_stability_fine.png and .json, ~20 min more on 2 workers); the points are
kept in the sweep store sm_stability.h5 there (a rerun resumes it; ``--from-store`` only
redraws).  ~45 min of CPU, 25 min on 2 workers:

    nice -n 10 python examples/sm_stability.py --out docs/figures
"""

import os
import sys
import time

import numpy as np
from _common import pyplot, save_figure
from _crystal_runs import (POLY, PointStore, parser, polycrystal_atoms, polycrystal_point,
                          save_json)
from _sweep import add_sweep_options

import chiralgran as cg

MUS = (1.0, 1.5, 2.0, 2.5, 2.75, 3.0, 3.25, 3.5, 4.0)
SEEDS = (1, 2, 3)
#: ``--fine``: mu(1-eps) = 0.4 ... 1.6 in steps of 0.1 and six seeds (the points of the
#: default grid are reused from the store)
MUS_FINE = tuple(float(m) for m in np.round(np.arange(1.0, 4.001, 0.25), 2))
SEEDS_FINE = (1, 2, 3, 4, 5, 6)
BASE = dict(POLY, n=1000, grains=4, eps=0.6)


def stability_point(
    mu,
    eps=0.6,
    seed=1,
    amplitude=1e-2,
    n=1000,
    grains=4,
    phi=0.90,
    kt=10.0,
    periods=1000,
    sample=10,
):
    """One point of the stability sweep: dict with ``mu_minus`` = mu(1-eps), the steady
    mean |psi6| (mean, std over the last 20 % of the samples), defect counts and the
    psi6 series."""
    p = dict(
        BASE,
        mu=mu,
        eps=eps,
        seed=seed,
        amplitude=amplitude,
        n=n,
        grains=grains,
        phi=phi,
        kt=kt,
        periods=periods,
        sample=sample,
    )
    r = polycrystal_point(**p)
    return {
        "mu": mu,
        "eps": eps,
        "mu_minus": mu * (1 - eps),
        "seed": seed,
        "amplitude": amplitude,
        "N": r["N"],
        "psi6_steady": r["steady"]["psi6_mean_abs"][0],
        "psi6_steady_std": r["steady"]["psi6_mean_abs"][1],
        "psi6_start": r["start"]["psi6_mean_abs"],
        "defects_start": r["start"]["n_defects"],
        "defects_steady": r["steady"]["n_defects"][0],
        "t": r["t"],
        "psi6": r["psi6_mean_abs"],
        "wall_s": r["wall_s"],
    }


def polycrystal_dynamics(mu, eps=0.6, amplitude=1e-2, n=1000, grains=4, phi=0.90, kt=10.0,
                         seed=1):
    """The sweep's scene: the polycrystal of :data:`BASE` at one point, with its
    calculator and the oscillatory drive (T_d = 1, dt = 0.01), as a DrivenDynamics."""
    atoms = polycrystal_atoms(n, phi, grains, seed, mu, eps, kt, BASE["zeta"], BASE["zeta_r"],
                              BASE["min_distance"], BASE["max_overlap"])
    return cg.DrivenDynamics(atoms, BASE["dt"],
                             drive=cg.OscillatoryShear(amplitude, BASE["period"]))


def order_series(dyn, periods=1000, sample=10, steady_fraction=0.2):
    """The sweep's measure: drive ``periods`` periods analysing the order every ``sample``
    periods (:class:`chiralgran.analysis.Defects`); the steady mean |psi6| (mean and std
    of the last ``steady_fraction`` of the samples), the start values, the defect counts
    and the series (``psi6_series_k``, ``t_k``)."""
    from chiralgran.analysis import Defects

    nsp = round(dyn.drive.period / dyn.dt)
    d = Defects()
    rows = []

    def observe():
        s = d.compute(dyn.atoms).summary()
        rows.append((dyn.time, s["n_defects"], s["psi6_mean_abs"]))

    dyn.attach(observe, interval=nsp * int(sample))
    dyn.run(nsp * int(periods))
    r = np.array(rows)
    tail = r[-max(1, round(steady_fraction * len(r))):]
    return {"N": len(dyn.atoms), "psi6_steady": float(tail[:, 2].mean()),
            "psi6_steady_std": float(tail[:, 2].std()), "psi6_start": float(r[0, 2]),
            "defects_start": float(r[0, 1]), "defects_steady": float(tail[:, 1].mean()),
            "t": r[:, 0], "psi6_series": r[:, 2]}


def lattice_Ko(mu=4.0, eps=0.6, kt=None):
    """Ko / G of the 8x8 lattice at (mu, eps) with the default protocol, shear modes."""
    from chiralgran.defaults import MODULI_SCENE as S

    kt = S["kt"] if kt is None else kt
    atoms = cg.build.lattice_scene(8, 8, phi=S["phi"], eps=eps, mu=mu, kt=kt)
    et = cg.measure.ElasticTensor(
        amplitude=S["amplitude"],
        period=S["period"],
        dt=S["dt"],
        step=S["step"],
        nsteps=S["nsteps"],
        relax=S["relax"],
        average=S["average"],
        equilibrate=S["equilibrate"],
        modes=(2, 3),
    ).compute(atoms)
    return {
        "mu": mu,
        "eps": eps,
        "kt": kt,
        "G": et.G,
        "Ko": et.moduli["Ko"],
        "Ko_over_G": et.Ko_over_G,
        "Ko_over_G_err": et.Ko_over_G_err,
        "predicted": mu * (1 - eps),
    }


def transition(rows, rng_seed=0, nboot=400):
    """mu(1-eps) where the seed-mean steady |psi6| crosses half-way between the ends;
    (value, bootstrap std)."""
    mus = sorted({r["mu_minus"] for r in rows})
    by = {m: [r["psi6_steady"] for r in rows if r["mu_minus"] == m] for m in mus}

    def cross(means):
        lo, hi = means[0], means[-1]
        half = 0.5 * (lo + hi)
        for k in range(len(means) - 1):
            a, b = means[k], means[k + 1]
            if (a - half) * (b - half) <= 0 and a != b:
                return mus[k] + (half - a) / (b - a) * (mus[k + 1] - mus[k])
        return np.nan

    x = cross([np.mean(by[m]) for m in mus])
    rng = np.random.default_rng(rng_seed)
    boot = [cross([np.mean(rng.choice(by[m], len(by[m]))) for m in mus]) for _ in range(nboot)]
    boot = np.array(boot)
    return float(x), float(np.nanstd(boot))


#: the sweeps: (name, amplitude, kt, seeds); kt = 100 is where the lattice at mu = 4 has
#: the paper's Ko ~ 1.6 G (at kt = 10 its contacts never slide: Ko = 0)
SWEEPS = (("gd=1e-2, kt=10", 1e-2, 10.0, SEEDS), ("gd=1e-3, kt=10", 1e-3, 10.0, (1,)),
          ("gd=1e-3, kt=100", 1e-3, 100.0, SEEDS))
SWEEPS_FINE = (("gd=1e-2, kt=10", 1e-2, 10.0, SEEDS_FINE), ("gd=1e-3, kt=10", 1e-3, 10.0, (1,)),
               ("gd=1e-3, kt=100", 1e-3, 100.0, SEEDS_FINE))


def point_key(mu, seed, amplitude, kt):
    """Key of a point in sm_stability_points.json (the same points run one by one through
    :func:`stability_point` before the sweep store existed)."""
    k = {"mu": mu, "seed": seed, "amplitude": amplitude}
    if kt != 10.0:
        k["kt"] = kt
    return k


def rows_from_store(table, amplitude, kt, mus, seeds):
    """The finished points of one sweep (``mus`` x ``seeds``) as rows (dicts) of the figure
    and the JSON."""
    t = table.done.where({"amplitude": amplitude, "kt": kt})
    rows = []
    for r in t.rows():
        if r["mu"] not in mus or int(r["seed"]) not in seeds:
            continue
        k = sorted(int(c.rsplit("_", 1)[1]) for c in r if c.startswith("psi6_series_"))
        rows.append({"mu": r["mu"], "eps": r["eps"], "mu_minus": r["mu"] * (1 - r["eps"]),
                     "seed": int(r["seed"]), "amplitude": amplitude, "kt": kt,
                     "N": int(r["N"]), "psi6_steady": r["psi6_steady"],
                     "psi6_steady_std": r["psi6_steady_std"], "psi6_start": r["psi6_start"],
                     "defects_start": r["defects_start"],
                     "defects_steady": r["defects_steady"], "wall_s": r["wall_time"],
                     "t": np.array([r[f"t_{i}"] for i in k]),
                     "psi6": np.array([r[f"psi6_series_{i}"] for i in k])})
    return sorted(rows, key=lambda r: (r["seed"], r["mu"]))


def main():
    ap = parser(__doc__, "sm_stability")
    ap.add_argument("--part", choices=("all", "lattice", "sweeps", "figure"), default="all")
    ap.add_argument("--fine", action="store_true",
                    help="mu in steps of 0.25 and six seeds (sm_stability_fine.png / .json)")
    add_sweep_options(ap)
    args = ap.parse_args()
    mus, sweeps = (MUS_FINE, SWEEPS_FINE) if args.fine else (MUS, SWEEPS)
    name_out = "sm_stability_fine" if args.fine else "sm_stability"
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    store = PointStore(os.path.join(out, "sm_stability_points.json"))
    h5 = os.path.join(out, "sm_stability.h5")
    t0 = time.time()
    if args.part in ("all", "lattice") and not args.from_store:
        store.run(lattice_Ko, {"mu": 4.0, "eps": 0.6}, "lattice Ko at mu = 4, kt = 10")
        store.run(lattice_Ko, {"mu": 4.0, "eps": 0.6, "kt": 100.0}, "lattice, kt = 100")
    if args.part in ("all", "sweeps") and not args.from_store:
        for name, amp, kt, seeds in sweeps:
            print(f"== {name}: {len(mus)} x {len(seeds)} points into {h5}", flush=True)
            rep = cg.sweep.run(polycrystal_dynamics,
                               {"mu": list(mus), "amplitude": [amp], "kt": [kt]},
                               order_series, h5, seeds=list(seeds),
                               protocol={"periods": 1000, "sample": 10},
                               executor=args.scheduler, workers=args.workers,
                               progress=sys.stderr.isatty())
            print(f"  sweep: {rep.summary()}", flush=True)
            for params, err in rep.failures:
                print(f"  failed: {params}: {err}")
    table = cg.sweep.load(h5) if os.path.exists(h5) else None
    res = {"base": BASE, "mus": mus, "seeds": sorted({x for sw in sweeps for x in sw[3]}),
           "lattice_mu4": {"kt=10": store.get({"mu": 4.0, "eps": 0.6}),
                           "kt=100": store.get({"mu": 4.0, "eps": 0.6, "kt": 100.0})}}
    plt = pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.2))
    for (name, amp, kt, seeds), col in zip(sweeps, ("C0", "C3", "C2")):
        rows = rows_from_store(table, amp, kt, mus, seeds) if table is not None else []
        if not rows:
            continue
        for r in rows:
            if r["seed"] == 1 and r["mu"] in (1.0, 2.75, 4.0):
                axs[0].plot(r["t"], r["psi6"], color=col, alpha=0.3 + 0.7 * r["mu"] / 4, lw=1,
                            label=f"{name}, mu(1-eps)={r['mu_minus']:.2f}")
        mm = sorted({r["mu_minus"] for r in rows})
        mean = [np.mean([r["psi6_steady"] for r in rows if r["mu_minus"] == m]) for m in mm]
        err = [np.std([r["psi6_steady"] for r in rows if r["mu_minus"] == m]) for m in mm]
        ns = len({r["seed"] for r in rows})
        axs[1].errorbar(mm, mean, err, fmt="o-", color=col, capsize=3,
                        label=f"{name} ({ns} seed{'s' * (ns > 1)})")
        start = np.mean([r["psi6_start"] for r in rows])
        axs[1].axhline(start, color=col, ls=":", lw=0.8)
        # the same points through the one-function path, where they were run that way
        old = [(store.get(point_key(r["mu"], r["seed"], amp, kt)), r) for r in rows]
        diff = [abs(o["psi6_steady"] - r["psi6_steady"]) for o, r in old if o is not None]
        res[name] = {"rows": [{k: r[k] for k in r if k not in ("t", "psi6")} for r in rows],
                     "points": len(rows),
                     "function_path": {"points": len(diff),
                                       "max_abs_diff": max(diff) if diff else None},
                     "psi6_start": start}
        if ns > 1 and min(mean) < start - 0.05:
            x, e = transition(rows)
            res[name]["transition"] = [x, e]
            axs[1].axvline(x, color=col, lw=0.8)
            axs[1].axvspan(x - e, x + e, color=col, alpha=0.15)
    axs[1].axvline(1.1, color="k", ls="--", lw=0.8, label="paper: 1.1")
    axs[0].set_xlabel("t / T_d")
    axs[0].set_ylabel("mean |psi6|")
    axs[0].legend(fontsize=6)
    axs[1].set_xlabel("mu (1 - eps)")
    axs[1].set_ylabel("steady mean |psi6| (dotted: initial)")
    axs[1].legend(fontsize=7)
    save_figure(fig, os.path.join(out, name_out + ".png"))
    res["wall_s_this_call"] = time.time() - t0
    save_json(res, os.path.join(out, name_out + ".json"))
    for name, *_ in sweeps:
        if name in res and "transition" in res[name]:
            x, e = res[name]["transition"]
            print(f"{name}: transition at mu(1-eps) = {x:.3f} +- {e:.3f}")
    for k, ko in res["lattice_mu4"].items():
        if ko:
            print(f"lattice mu = 4, {k}: Ko/G = {ko['Ko_over_G']:.3f} (mu(1-eps) = 1.6)")
    print(f"wrote {out} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
