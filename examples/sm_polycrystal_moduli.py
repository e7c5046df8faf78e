"""SM "Polycrystalline systems - Emergent Omega and odd moduli": the 4x4 elastic tensor of
a driven polycrystal with the SM's shorter relaxations, Ko(eps), and the maps of psi6 and
of the emergent spin with its distribution.

Scene: a polycrystal of about 1,000 discs (4 grains, phi = 0.90, seed 1), mu = 1,
kt = 10, no drag, SLLOD oscillatory shear gamma_d = 1e-3, T_d = 1, dt = 0.01.

* tensor at eps = 0.6: ``ElasticTensor`` with relax = average = 20 T_d after every step
  (the SM uses 10-100 T_d for polycrystals), equilibrate 100 T_d, 4 steps of 1e-4 (the
  SM's size; with 1e-6, the default scene's, the response drowns in the polycrystal's own
  stress fluctuations and fails the linearity check), all four modes; its linearity
  report.
* Ko and G against eps = 0 ... 0.9 (shear modes only).  Paper: Ko > 0 and non-monotonic
  in eps.
* spin map: angles sampled once per period over 100 periods (after 50): Omega_i, its
  histogram, and its mean and spread in the crystalline patches (|psi6| >= 0.9) and at the
  boundaries.  Paper: clockwise mean (eps > 0), uniform within patches, wider spread at
  the boundaries.

Writes sm_polycrystal_moduli.png and .json into ``--out`` (default
./sm_polycrystal_moduli).  ~10 min on one core:

    nice -n 10 python examples/sm_polycrystal_moduli.py --out docs/figures
"""

import os
import time

import numpy as np
from _common import pyplot, save_figure
from _crystal_runs import PointStore, parser, polycrystal_atoms, save_json, spin_map_point

import chiralgran as cg

SCENE = {
    "n": 1000,
    "phi": 0.90,
    "grains": 4,
    "seed": 1,
    "mu": 1.0,
    "kt": 10.0,
    "amplitude": 1e-3,
    "period": 1.0,
    "dt": 0.01,
}
PROTOCOL = {"step": 1e-4, "nsteps": 4, "relax": 20, "average": 20, "equilibrate": 100}
EPS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def tensor_point(
    eps=0.6,
    n=1000,
    phi=0.90,
    grains=4,
    seed=1,
    mu=1.0,
    kt=10.0,
    amplitude=1e-3,
    period=1.0,
    dt=0.01,
    modes=(0, 1, 2, 3),
    step=1e-6,
    nsteps=4,
    relax=20,
    average=20,
    equilibrate=100,
):
    """Elastic tensor of the polycrystal at one eps: dict of the moduli and errors."""
    import warnings

    atoms = polycrystal_atoms(n, phi, grains, seed, mu, eps, kt)
    et = cg.measure.ElasticTensor(
        amplitude=amplitude,
        period=period,
        dt=dt,
        step=step,
        nsteps=nsteps,
        relax=relax,
        average=average,
        equilibrate=equilibrate,
        modes=tuple(modes),
    )
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        et.compute(atoms)
    lin = {str(b): {"spread": v["spread"], "ok": v["ok"]} for b, v in et.linearity.items()}
    return {
        "eps": eps,
        "N": len(atoms),
        "C": et.C,
        "C_err": et.C_err,
        "moduli": et.moduli,
        "moduli_err": et.moduli_err,
        "G": et.G,
        "G_err": et.G_err,
        "Ko_over_G": et.Ko_over_G,
        "Ko_over_G_err": et.Ko_over_G_err,
        "Omega": et.Omega,
        "Omega_err": et.Omega_err,
        "linearity": lin,
        "warnings": [str(x.message)[:200] for x in w],
    }


def spin_point(
    eps=0.6,
    n=1000,
    phi=0.90,
    grains=4,
    seed=1,
    mu=1.0,
    kt=10.0,
    amplitude=1e-3,
    period=1.0,
    dt=0.01,
    equilibrate=50,
    average=100,
    threshold=0.9,
):
    """Per-disc emergent spin map of the polycrystal and its statistics."""
    atoms = polycrystal_atoms(n, phi, grains, seed, mu, eps, kt)
    sm, apsi, pos = spin_map_point(atoms, amplitude, period, dt, equilibrate, average)
    counts, edges = sm.histogram(40)
    return {
        "eps": eps,
        "N": len(atoms),
        "mean": sm.mean,
        "std": sm.std,
        "fraction_clockwise": sm.fraction_clockwise,
        "split": sm.split_by(apsi, threshold),
        "threshold": threshold,
        "hist": counts,
        "edges": edges,
        "omega": sm.particle_spin,
        "psi6": apsi,
        "x": pos[:, 0],
        "y": pos[:, 1],
    }


def main():
    ap = parser(__doc__, "sm_polycrystal_moduli")
    ap.add_argument("--part", choices=("all", "tensor", "sweep", "spin", "figure"), default="all")
    args = ap.parse_args()
    out = os.path.abspath(args.out)
    store = PointStore(os.path.join(out, "sm_polycrystal_moduli_points.json"))
    t0 = time.time()
    full = dict(SCENE, eps=0.6, **PROTOCOL)
    if args.part in ("all", "tensor"):
        store.run(tensor_point, full, "tensor eps = 0.6")
    if args.part in ("all", "sweep"):
        for e in EPS:
            store.run(
                tensor_point, dict(SCENE, eps=e, modes=[2, 3], **PROTOCOL), f"Ko at eps = {e:g}"
            )
    if args.part in ("all", "spin"):
        store.run(spin_point, dict(SCENE, eps=0.6), "spin map")
    res = {"scene": SCENE, "protocol": PROTOCOL}
    t = store.get(full)
    sweep = [store.get(dict(SCENE, eps=e, modes=[2, 3], **PROTOCOL)) for e in EPS]
    sweep = [r for r in sweep if r is not None]
    sp = store.get(dict(SCENE, eps=0.6))
    plt = pyplot()
    fig, axs = plt.subplots(1, 4, figsize=(18, 4.2))
    if t is not None:
        res["tensor"] = {k: t[k] for k in t}
        C = np.array(t["C"], float)
        im = axs[0].imshow(C, cmap="coolwarm", vmin=-np.nanmax(abs(C)), vmax=np.nanmax(abs(C)))
        for (a, b), v in np.ndenumerate(C):
            axs[0].text(b, a, f"{v:.3f}", ha="center", va="center", fontsize=8)
        axs[0].set_title(
            f"C (eps = 0.6): Ko/G = {t['Ko_over_G']:.3f} +- {t['Ko_over_G_err']:.3f}", fontsize=9
        )
        axs[0].set_xlabel("strain e_b")
        axs[0].set_ylabel("stress s_a")
        fig.colorbar(im, ax=axs[0], shrink=0.8)
    if sweep:
        e = [r["eps"] for r in sweep]
        res["sweep"] = [
            {
                "eps": r["eps"],
                "G": r["G"],
                "G_err": r["G_err"],
                "Ko": r["moduli"]["Ko"],
                "Ko_err": r["moduli_err"]["Ko"],
                "Ko_over_G": r["Ko_over_G"],
                "Omega": r["Omega"],
                "linear": all(v["ok"] for v in r["linearity"].values()),
            }
            for r in sweep
        ]
        axs[1].errorbar(
            e,
            [r["moduli"]["Ko"] for r in sweep],
            [r["moduli_err"]["Ko"] for r in sweep],
            fmt="o-",
            label="Ko",
        )
        axs[1].errorbar(
            e, [r["G"] for r in sweep], [r["G_err"] for r in sweep], fmt="s-", label="G"
        )
        axs[1].axhline(0, color="k", lw=0.6)
        axs[1].set_xlabel("eps")
        axs[1].set_ylabel("modulus")
        axs[1].legend(fontsize=8)
        axs[1].set_title("polycrystal: Ko and G against eps", fontsize=9)
    if sp is not None:
        res["spin"] = {k: sp[k] for k in sp if k not in ("omega", "psi6", "x", "y")}
        sc = axs[2].scatter(sp["x"], sp["y"], c=sp["psi6"], s=4, cmap="viridis", vmin=0, vmax=1)
        axs[2].set_aspect("equal")
        axs[2].set_title("|psi6|", fontsize=9)
        fig.colorbar(sc, ax=axs[2], shrink=0.8)
        w = np.array(sp["omega"])
        m = np.nanmax(np.abs(w))
        sc = axs[3].scatter(sp["x"], sp["y"], c=w, s=4, cmap="coolwarm", vmin=-m, vmax=m)
        axs[3].set_aspect("equal")
        axs[3].set_title(
            f"Omega_i: mean {sp['mean']:.2e}, {sp['fraction_clockwise']:.0%} clockwise", fontsize=9
        )
        fig.colorbar(sc, ax=axs[3], shrink=0.8)
        ins = axs[3].inset_axes([0.62, 0.62, 0.36, 0.36])
        ins.stairs(sp["hist"], sp["edges"], fill=True, color="0.5")
        ins.axvline(0, color="k", lw=0.6)
        ins.tick_params(labelsize=5)
    save_figure(fig, os.path.join(out, "sm_polycrystal_moduli.png"))
    res["wall_s_this_call"] = time.time() - t0
    save_json(res, os.path.join(out, "sm_polycrystal_moduli.json"))
    if t is not None:
        print(
            f"eps = 0.6: G = {t['G']:.4f}, Ko = {t['moduli']['Ko']:.4f}, Ko/G = "
            f"{t['Ko_over_G']:.3f} +- {t['Ko_over_G_err']:.3f}"
        )
    for r in res.get("sweep", []):
        print(f"eps = {r['eps']:.1f}: Ko = {r['Ko']:+.4f} +- {r['Ko_err']:.4f}, G = {r['G']:.4f}")
    if sp is not None:
        print(f"spin: mean {sp['mean']:.3e}, std {sp['std']:.2e}, split {sp['split']}")
    print(f"wrote {out} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
