"""SM "Stability": odd (active) elastic waves of the time-averaged continuum, predicted from the
measured moduli and looked for in the simulation.

For four scenes (eps = 0.6, phi = 0.92): the default lattice (mu = 1), and mu = 4 with the
default drive (kt = 10, gamma_d = 1e-3), with gamma_d = 2e-3, and with kt = 100: the full
C measured with ``ElasticTensor`` (16x16), the discriminant Delta = Ko (Ko - A) - (B/2)^2
(Delta > 0: odd waves) and the growth rates Re s(k) of rho u'' = -D(k) u' - M(k) u for the
wave vectors of the simulated cell, without damping (no substrate drag in these scenes) and
with a Kelvin-Voigt estimate of the contact dashpots, D = (zeta_n / kn) M_passive(B, G).
Then a 32x32 lattice with random displacements of rms 1e-4 is driven for 1000 periods:
the rms non-affine displacement at whole periods and the amplitude of the longest waves
along x and y are recorded; their growth rates are fitted where they grow exponentially.
~2 min on one core:

    python examples/stability_waves.py --out docs/figures
"""
import argparse
import os
import time
import warnings

import numpy as np

import chiralgran as cg
from chiralgran import theory as th
from chiralgran.results import write_json

NAME = "stability_waves"
SCENES = [("mu=1 (default)", 1.0, 10.0, 1e-3), ("mu=4", 4.0, 10.0, 1e-3),
          ("mu=4, gamma_d=2e-3", 4.0, 10.0, 2e-3), ("mu=4, kt=100", 4.0, 100.0, 1e-3)]
MODES = [(1, 0), (0, 1), (2, 0), (0, 2), (1, 1), (3, 0), (0, 3), (4, 0), (0, 4)]


def measure_tensor(mu, kt, gamma):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        et = cg.measure.ElasticTensor(amplitude=gamma, step=1e-6, nsteps=2, relax=50,
                                      average=20, equilibrate=200).compute(
            cg.build.lattice_scene(16, 16, mu=mu, kt=kt))
    return et


def drive(mu, kt, gamma, n, periods, seed=1):
    atoms = cg.build.lattice_scene(n, n, mu=mu, kt=kt)
    ref = atoms.positions[:, :2].copy()
    rng = np.random.default_rng(seed)
    atoms.positions[:, :2] += rng.normal(0.0, 1e-4, (len(atoms), 2))
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(gamma, 1.0))
    H = np.asarray(atoms.cell)[:2, :2]
    L = np.array([H[0, 0], H[1, 1]])
    kv = np.array([2 * np.pi * np.array(m) / L for m in MODES])
    rms, amp = [], []
    for _ in range(periods):
        dyn.run(100)                                   # whole periods: the cell is square
        fr = (atoms.positions[:, :2] - ref) @ np.linalg.inv(H)
        fr -= np.round(fr)
        d = fr @ H
        d -= d.mean(0)
        rms.append(np.sqrt((d ** 2).sum(1).mean()))
        ph = np.exp(-1j * ref @ kv.T)                  # (N, nmodes)
        amp.append(np.abs(ph.T @ d).max(1) / len(d))   # larger polarisation of each mode
    psi = np.abs(cg.analysis.psi6(atoms).mean())
    return np.array(rms), np.array(amp), kv, float(psi), float(
        atoms.arrays["angular_velocities"].mean())


def growth_fit(x, lo=3e-6, hi=1e-3):
    """Slope of log x over the longest run of periods with x between lo and hi after its
    minimum, if x grows by > 10x there; else None."""
    i0 = int(np.argmin(x))
    y = x[i0:]
    ok = (y > lo) & (y < hi)
    if ok.sum() < 10:
        return None
    idx = np.nonzero(ok)[0]
    t = idx + i0
    if y[idx[-1]] < 10 * y[idx[0]]:
        return None
    return float(np.polyfit(t, np.log(x[t]), 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figures", help="output folder (PNG and JSON)")
    ap.add_argument("--n", type=int, default=32, help="lattice nx = ny of the driven runs")
    ap.add_argument("--periods", type=int, default=1000)
    args = ap.parse_args()
    t0 = time.time()
    out = {"n": args.n, "periods": args.periods, "modes": MODES, "scenes": {}}
    rho = cg.defaults.DENSITY * 0.92             # areal density = density x phi
    series = {}
    for label, mu, kt, gamma in SCENES:
        et = measure_tensor(mu, kt, gamma)
        m = et.moduli
        B, G, Ko, A = m["B"], et.G, m["Ko"], m["A"]
        delta = th.odd_wave_discriminant(B, G, Ko, A)
        rms, amp, kv, psi, _om = drive(mu, kt, gamma, args.n, args.periods)
        C = np.array(et.C)
        damping = cg.defaults.MODEL["zeta_n"] / cg.defaults.MODEL["kn"] * th.isotropic_tensor(
            B, G, 0.0)
        s0 = th.wave_growth_rates(kv[:, 0], kv[:, 1], C, rho)
        s1 = th.wave_growth_rates(kv[:, 0], kv[:, 1], C, rho, damping=damping)
        modes = []
        for j, mode in enumerate(MODES):
            modes.append({"mode": mode, "k": float(np.hypot(*kv[j])),
                          "rate_undamped": float(s0[j].real.max()),
                          "omega_undamped": float(abs(s0[j].imag).max()),
                          "rate_dashpot": float(s1[j].real.max()),
                          "rate_measured": growth_fit(amp[:, j])})
        out["scenes"][label] = {
            "mu": mu, "kt": kt, "gamma_d": gamma, "C": C, "B": B, "G": G, "Ko": Ko, "A": A,
            "Ko_over_G": Ko / G, "Omega_tensor": et.Omega, "Delta": delta,
            "odd_waves": delta > 0, "rms_start": rms[0], "rms_end": rms[-1],
            "rms_min": float(rms.min()), "rms_growth_rate": growth_fit(rms),
            "psi6_end": psi, "modes": modes}
        series[label] = (rms, amp)
        print(f"{label}: Omega={et.Omega:.3g} B={B:.3f} G={G:.3f} Ko={Ko:.3f} Delta={delta:+.3f}"
              f" | rms {rms[0]:.2e} -> {rms[-1]:.2e}, rate {growth_fit(rms)}, psi6 {psi:.3f}")
        for md in modes[:4]:
            print(f"   mode {md['mode']} k={md['k']:.3f}: predicted {md['rate_undamped']:+.4f}"
                  f" (dashpots {md['rate_dashpot']:+.4f}), measured {md['rate_measured']}")
    os.makedirs(args.out, exist_ok=True)
    plot(os.path.join(args.out, NAME + ".png"), out, series)
    out["wall_s"] = time.time() - t0
    write_json(out, os.path.join(args.out, NAME + ".json"))
    print(f"wrote {args.out}/{NAME}.png and .json ({out['wall_s']:.0f} s)")


def plot(path, out, series):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    for j, (label, (rms, _amp)) in enumerate(series.items()):
        sc = out["scenes"][label]
        ax[0].semilogy(np.arange(1, len(rms) + 1), rms, color=f"C{j}",
                       label=f"{label}: Delta = {sc['Delta']:+.2f}, Ko/G = {sc['Ko_over_G']:.2f}")
        k = [md["k"] for md in sc["modes"]]
        ax[1].plot(k, [md["rate_undamped"] for md in sc["modes"]], "x", color=f"C{j}")
        ax[1].plot(k, [md["rate_dashpot"] for md in sc["modes"]], "+", color=f"C{j}")
        meas = [(md["k"], md["rate_measured"]) for md in sc["modes"]
                if md["rate_measured"] is not None]
        if meas:
            ax[1].plot(*zip(*meas), "o", color=f"C{j}", label=label)
    ax[0].set_xlabel("drive periods")
    ax[0].set_ylabel("rms non-affine displacement (whole periods)")
    ax[0].legend(fontsize=7)
    ax[0].set_title("32x32 lattice, random displacements of rms 1e-4 at t = 0")
    ax[1].axhline(0, color="k", lw=0.5)
    ax[1].set_xlabel("|k| of the mode")
    ax[1].set_ylabel("growth rate Re s (1 / time)")
    ax[1].set_title("x: continuum, no damping; +: with a dashpot estimate;\n"
                    "dots: fitted growth of the mode in the simulation")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
