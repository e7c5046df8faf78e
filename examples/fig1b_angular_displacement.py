"""Angular displacement of the discs of a driven chiral lattice over drive cycles (paper Fig. 1b).

Runs the README scene (16 x 16 triangular lattice, eps = +0.6, -0.6 and 0, oscillatory
shear gamma_d = 1e-3, T_d = 1) and plots the mean angle against time in drive periods.
Writes figures/fig1b_angular_displacement.png and .json (the emergent spins)
in the working folder (docs: ``--out docs/figures/fig1b_angular_displacement.png``).
~10 s (measured 8 s):

    python examples/fig1b_angular_displacement.py [--out PNG] [--periods 200]
"""
import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from _common import default_out, save_figure, write_results

import chiralgran as cg


def run(eps, periods=200, warm=100, dt=0.01, n=16):
    atoms = cg.build.triangular_lattice(n, n, phi=0.92)
    atoms.calc = cg.ChiralGranular(kn=1.0, kt=100.0, zeta_n=1.0, zeta_t=0.5, mu=1.0, eps=eps)
    dyn = cg.DrivenDynamics(atoms, dt, drive=cg.OscillatoryShear(1e-3, 1.0))
    dyn.run(int(warm / dt))
    t, th = [], []
    th0 = atoms.arrays["angles"].copy()
    t0 = dyn.time
    dyn.attach(lambda: (t.append(dyn.time - t0), th.append((atoms.arrays["angles"] - th0).copy())),
               interval=5)
    dyn.run(int(periods / dt))
    return np.array(t), np.array(th)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=default_out("fig1b_angular_displacement"),
                    help="PNG path (JSON written next to it)")
    ap.add_argument("--periods", type=float, default=200)
    args = ap.parse_args()
    t0 = time.time()
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    spins = {}
    for eps, c in ((0.6, "tab:blue"), (-0.6, "tab:red"), (0.0, "grey")):
        t, th = run(eps, args.periods)
        spins[f"{eps:+.1f}"] = {"Omega": th[-1].mean() / t[-1],
                                "spread": th[-1].std() / t[-1]}
        axes[0].plot(t, th.mean(1), color=c, label=f"eps = {eps:+.1f}")
        axes[1].plot(t[t <= 5], th[t <= 5, 0], color=c)
        print(f"eps={eps:+.1f}: Omega = {th[-1].mean() / t[-1]:+.4e} rad/time "
              f"(spread over discs {th[-1].std() / t[-1]:.1e})")
    axes[0].set_xlabel("t / T_d")
    axes[0].set_ylabel("mean angle (rad)")
    axes[0].legend()
    axes[1].set_xlabel("t / T_d")
    axes[1].set_ylabel("angle of disc 0 (rad)")
    axes[1].set_title("first cycles: ratcheting")
    save_figure(fig, args.out)
    write_results(args.out, {"periods": args.periods, "Omega_by_eps": spins}, t0)


if __name__ == "__main__":
    main()
