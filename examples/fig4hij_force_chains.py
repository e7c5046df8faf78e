"""Fig. 4h-j and Movie S4: force chains of the driven glass under steady simple shear,
their deflection from the compression axis, and the prediction arctan(Ko/G)/2.

For each (mu, eps) and seed, the bidisperse glass (examples/_amorphous.py, N = ``--n``)
is driven by SLLOD oscillatory shear (gamma_d = ``--amplitude``) for ``--equilibrate``
periods; a copy of that state gives G and Ko (``ElasticTensor``, modes e2/e3, the protocol
``CHOSEN`` of examples/sm_amorphous_moduli.py).  The packing is then sheared steadily:
simple shear u_x = gamma y at the rate ``--rate`` on top of the drive.  The public API has
no superposition of two drives, so the steady part is applied as one
``DrivenDynamics.apply_strain`` step of rate x T_d per period (quasi-static; a
superposed OscillatoryShear + SteadyShear drive would be the literal protocol).  After a
strain of ``--transient`` the contacts are sampled ``--samples`` times per period (the
drive phases average out): force chains are the contacts with f_n above the mean; their
direction is the major axis of their fabric tensor, averaged over the samples of a
period; its deflection is measured from the compression axis of the shear, 3 pi/4
(counterclockwise positive).  The stress (IK, averaged over the sheared window) gives the
deflection of its own compression axis.  With ``--undriven`` the same is done with
``cg.SteadyShear(rate)`` alone (no oscillation).

Paper (our sign convention, counterclockwise positive): the chains tilt clockwise for
Ko > 0 (eps > 0), counterclockwise for eps < 0, by arctan(Ko/G)/2, measured from the
frictionless case (deflection 0).

~12 min on one core (8 cases x 2 seeds, N = 1000); ``--quick`` ~1 min; ``--movie``
~1 min (GIF):

    python examples/fig4hij_force_chains.py --out docs/figures [--undriven] [--movie]
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _amorphous import SCENE, load_partial, packing, parser, paths, write_atomic
from _common import pyplot, save_figure
from sm_amorphous_moduli import CHOSEN

import chiralgran as cg
from chiralgran.analysis import (ForceChains, axial_difference, fabric_tensor,
                                 predicted_deflection, principal_angle,
                                 stress_compression_axis)
from chiralgran.measure import ElasticTensor
from chiralgran.observe import StressAverage

NAME = "fig4hij_force_chains"
AXIS = 0.75 * np.pi
CASES = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.3), (1.0, -0.3), (1.0, 0.6), (1.0, -0.6),
         (0.5, 0.6), (0.5, -0.6)]


def moduli(atoms):
    """G, Ko and the predicted deflection of a copy of the driven packing."""
    b = atoms.copy()
    b.calc = cg.ChiralGranular(**atoms.calc.parameters)
    p = CHOSEN
    et = ElasticTensor(amplitude=p["amplitude"], period=SCENE["period"], dt=SCENE["dt"],
                       step=p["step"], nsteps=p["nsteps"], alternate=p["alternate"],
                       relax=p["relax"], average=p["average"], equilibrate=0, modes=(2, 3))
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        et.compute(b)
    return dict(G=et.G, Ko=et.moduli["Ko"], Ko_err=et.moduli_err["Ko"],
                Ko_over_G=et.Ko_over_G, Ko_over_G_err=et.Ko_over_G_err, linear=et.linear,
                C=et.C, predicted=float(predicted_deflection(Ko=et.moduli["Ko"], G=et.G)),
                predicted_C=float(predicted_deflection(C=et.C)))


def shear_run(atoms, args, driven=True, frames=None):
    """Steady shear of ``atoms``; per-period chain angles and the stress."""
    nsp = int(round(SCENE["period"] / SCENE["dt"]))
    dg = args.rate * SCENE["period"]
    if driven:
        dyn = cg.DrivenDynamics(atoms, SCENE["dt"],
                                drive=cg.OscillatoryShear(args.amplitude, SCENE["period"]))
    else:
        dyn = cg.DrivenDynamics(atoms, SCENE["dt"], drive=cg.SteadyShear(args.rate))
    F = np.array([[1.0, dg], [0.0, 1.0]])
    nper = int(round(args.strain / dg))
    ntrans = int(round(args.transient / dg))
    fc = ForceChains(axis=AXIS)
    per_angle, contacts_angles, t_an = [], [], 0.0
    t0 = time.perf_counter()
    sa = None
    for p in range(nper):
        if p == ntrans:
            sa = StressAverage(dyn).start()
        if driven:
            dyn.apply_strain(F=F)
        fab = []
        for _ in range(args.samples):
            dyn.run(nsp // args.samples)
            if p >= ntrans:
                t = time.perf_counter()
                fc.compute(dyn.contacts())
                fab.append(fc.fabric)
                if p % 10 == 0:
                    contacts_angles.extend(fc.deflections.tolist())
                t_an += time.perf_counter() - t
        if fab:
            per_angle.append(float(principal_angle(np.mean(fab, axis=0))))
        if frames is not None and p % max(nper // 30, 1) == 0:
            c = dyn.contacts()
            frames.append((atoms.copy(), c))
    wall = time.perf_counter() - t0 - t_an
    sa.compute()
    ang = np.array(per_angle)
    mean_axis = 0.5 * np.angle(np.mean(np.exp(2j * ang))) % np.pi
    return dict(deflection=float(axial_difference(mean_axis, AXIS)),
                deflections=axial_difference(ang, AXIS).tolist(),
                deflection_err=float(np.std(axial_difference(ang, mean_axis), ddof=1)
                                     / np.sqrt(len(ang) / 10.0)),
                stress=sa.mean.tolist(),
                stress_deflection=float(axial_difference(stress_compression_axis(sa.mean),
                                                         AXIS)),
                contact_deflections=np.histogram(contacts_angles, 36,
                                                 range=(-np.pi / 2, np.pi / 2)),
                wall_sim=wall, wall_analysis=t_an, periods=nper, strain=nper * dg)


def one(mu, eps, seed, args, driven=True):
    atoms = packing(args.n, seed, eps=eps, mu=mu)
    if driven:
        dyn = cg.DrivenDynamics(atoms, SCENE["dt"],
                                drive=cg.OscillatoryShear(args.amplitude, SCENE["period"]))
        dyn.run(args.equilibrate * int(round(SCENE["period"] / SCENE["dt"])))
        m = moduli(atoms) if mu > 0 else dict(G=np.nan, Ko=0.0, Ko_over_G=0.0,
                                              Ko_over_G_err=0.0, predicted=0.0,
                                              predicted_C=0.0, linear=True)
        atoms = atoms.copy()
        atoms.calc = cg.ChiralGranular(**dyn.atoms.calc.parameters)
    else:
        m = {}
    return dict(moduli=m, shear=shear_run(atoms, args, driven))


def movie(args, out, t0):
    """Movie S4: strong contacts coloured by their tilt from the compression axis."""
    from matplotlib.collections import LineCollection

    from chiralgran.view import render
    plt = pyplot()
    from matplotlib import animation
    frames = []
    atoms = packing(min(args.n, 1000), 1, eps=0.6)
    dyn = cg.DrivenDynamics(atoms, SCENE["dt"],
                            drive=cg.OscillatoryShear(args.amplitude, SCENE["period"]))
    dyn.run(args.equilibrate * 100)
    b = atoms.copy()
    b.calc = cg.ChiralGranular(**atoms.calc.parameters)
    shear_run(b, args, True, frames=frames)
    fig, ax = plt.subplots(figsize=(6, 6))

    def draw(k):
        ax.clear()
        a, c = frames[k]
        render(a, color="radius", ax=ax, colorbar=False, cmap="Greys", vmin=0.0, vmax=3.0,
               title=f"eps = +0.6, steady shear, t = {a.info.get('time', 0):.0f}")
        s = c.fn > c.fn[c.fn > 0].mean()
        p0 = a.positions[c.i[s], :2]
        seg = np.stack([p0, p0 - c.rij[s]], 1)
        tilt = axial_difference(np.arctan2(c.rij[s, 1], c.rij[s, 0]) % np.pi, AXIS)
        lc = LineCollection(seg, cmap="coolwarm", linewidths=1.5 * c.fn[s] / c.fn[s].mean())
        lc.set_array(np.degrees(tilt))
        lc.set_clim(-45, 45)
        ax.add_collection(lc)
        return []

    anim = animation.FuncAnimation(fig, draw, frames=len(frames))
    path = os.path.join(out, f"{NAME}_movie.gif")
    anim.save(path, writer=animation.PillowWriter(fps=4), dpi=50)
    plt.close(fig)
    print(f"wrote {path} ({os.path.getsize(path) / 1e6:.1f} MB, {time.time() - t0:.0f} s)")


def main(argv=None):
    ap = parser(__doc__, NAME)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--amplitude", type=float, default=CHOSEN["amplitude"])
    ap.add_argument("--equilibrate", type=int, default=200)
    ap.add_argument("--rate", type=float, default=3e-4, help="steady shear rate (1/time)")
    ap.add_argument("--strain", type=float, default=0.3, help="total steady strain")
    ap.add_argument("--transient", type=float, default=0.1, help="strain before sampling")
    ap.add_argument("--samples", type=int, default=4, help="contact samples per period")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--undriven", action="store_true", help="cg.SteadyShear alone")
    ap.add_argument("--movie", action="store_true")
    a = ap.parse_args(argv)
    if a.quick:
        a.n, a.equilibrate, a.strain, a.transient, a.seeds = 300, 50, 0.06, 0.03, [1]
        CASES[:] = [(0.0, 0.0), (1.0, 0.6), (1.0, -0.6)]
    t0 = time.time()
    if a.movie:
        return movie(a, a.out, t0)
    name = NAME + ("_undriven" if a.undriven else "")
    png, js, part = paths(a.out, name)
    cases = CASES if not a.undriven else [(0.0, 0.0), (1.0, 0.0), (1.0, 0.6), (1.0, -0.6)]
    config = dict(n=a.n, amplitude=a.amplitude, equilibrate=a.equilibrate, rate=a.rate,
                  strain=a.strain, transient=a.transient, samples=a.samples, seeds=a.seeds,
                  driven=not a.undriven, cases=cases, moduli_protocol=CHOSEN, scene=SCENE)
    done = load_partial(part, config)
    for mu, eps in cases:
        for seed in a.seeds:
            key = f"{mu:g}/{eps:g}/{seed}"
            if key in done:
                continue
            r = one(mu, eps, seed, a, driven=not a.undriven)
            done[key] = r
            sh, m = r["shear"], r["moduli"]
            print(f"mu={mu:g} eps={eps:+g} seed={seed}: chain deflection "
                  f"{np.degrees(sh['deflection']):+.2f} +- {np.degrees(sh['deflection_err']):.2f}"
                  f" deg, stress {np.degrees(sh['stress_deflection']):+.2f} deg; Ko/G="
                  f"{m.get('Ko_over_G', np.nan):+.3f} -> predicted "
                  f"{np.degrees(m.get('predicted', np.nan)):+.2f} deg "
                  f"(sim {sh['wall_sim']:.0f} s, chains {sh['wall_analysis']:.1f} s)", flush=True)
            write_atomic(dict(config=config, cases=done), part)
    ref = np.mean([done[f"0/0/{s}"]["shear"]["deflection"] for s in a.seeds])
    ref_s = np.mean([done[f"0/0/{s}"]["shear"]["stress_deflection"] for s in a.seeds])
    summary = {}
    for mu, eps in cases:
        rs = [done[f"{mu:g}/{eps:g}/{s}"] for s in a.seeds]
        d = np.array([r["shear"]["deflection"] for r in rs])
        sd = np.array([r["shear"]["stress_deflection"] for r in rs])
        row = dict(mu=mu, eps=eps, deflection=float(d.mean()),
                   deflection_rel=float(d.mean() - ref),
                   deflection_err=float(np.sqrt(np.mean([r["shear"]["deflection_err"] ** 2
                                                         for r in rs]) / len(rs))),
                   deflection_seed_sd=float(d.std(ddof=1)) if len(d) > 1 else np.nan,
                   stress_deflection=float(sd.mean()), stress_deflection_rel=float(sd.mean()
                                                                                - ref_s))
        if rs[0]["moduli"]:
            for k in ("Ko_over_G", "predicted", "predicted_C"):
                row[k] = float(np.mean([r["moduli"][k] for r in rs]))
            row["linear"] = [bool(r["moduli"]["linear"]) for r in rs]
        summary[f"{mu:g}/{eps:g}"] = row
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.3))
    for (mu, eps), col in zip(cases, ("0.5", "k", "C3", "C0", "C3", "C0", "C1", "C9")):
        rs = [done[f"{mu:g}/{eps:g}/{s}"] for s in a.seeds]
        d = np.degrees(np.concatenate([r["shear"]["deflections"] for r in rs]) - ref)
        if mu == 0 or abs(eps) == 0.6:
            ax[0].hist(d, 30, histtype="step", density=True, color=col,
                       ls="-" if mu in (0, 1) else "--", label=f"mu={mu:g}, eps={eps:+g}")
    ax[0].set_xlabel("chain deflection per period - frictionless mean (deg)")
    ax[0].legend(fontsize=7)
    for (mu, eps) in cases:
        s = summary[f"{mu:g}/{eps:g}"]
        ax[1].errorbar([eps + 0.02 * (mu == 0.5)], [np.degrees(s["deflection_rel"])],
                       yerr=[np.degrees(s["deflection_err"])], fmt="o" if mu else "s",
                       color="C%d" % (0 if mu == 1 else 1 if mu == 0.5 else 7))
        ax[1].plot([eps + 0.02 * (mu == 0.5)], [np.degrees(s["stress_deflection_rel"])], "x",
                   color="k")
    ax[1].set_xlabel("eps (o: chains, mu = 1 blue / 0.5 orange; x: stress axis)")
    ax[1].set_ylabel("deflection - frictionless (deg, ccw +)")
    ax[1].axhline(0, color="0.7", lw=0.8)
    if not a.undriven:
        x = np.linspace(-0.6, 0.6, 100)
        ax[2].plot(x, np.degrees(-0.5 * np.arctan(x)), "k-", label="-arctan(Ko/G)/2")
        for (mu, eps) in cases:
            s = summary[f"{mu:g}/{eps:g}"]
            if mu == 0:
                continue
            ax[2].errorbar([s["Ko_over_G"]], [np.degrees(s["deflection_rel"])],
                           yerr=[np.degrees(s["deflection_err"])], fmt="o",
                           color="C0" if mu == 1 else "C1")
            ax[2].plot([s["Ko_over_G"]], [np.degrees(s["stress_deflection_rel"])], "x",
                       color="k")
        ax[2].set_xlabel("Ko / G (same packing)")
        ax[2].set_ylabel("deflection - frictionless (deg, ccw +)")
        ax[2].legend(fontsize=8)
    save_figure(fig, png)
    write_atomic(dict(config=config, summary=summary, reference_frictionless=ref,
                      cases=done, wall_s=time.time() - t0), js)
    os.remove(part)
    print(f"wrote {png} and {js} ({time.time() - t0:.0f} s)")
    for k, s in summary.items():
        print(k, {kk: (round(np.degrees(v), 2) if "defl" in kk or "pred" in kk else v)
                  for kk, v in s.items() if kk not in ("mu", "eps")})


if __name__ == "__main__":
    main()
