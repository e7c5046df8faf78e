"""Fig. 4h-j and Movie S4: force chains of the driven glass under steady simple shear,
their deflection from the compression axis, and the prediction arctan(Ko/G)/2.

For each (mu, eps) and seed, the bidisperse glass (examples/_amorphous.py, N = ``--n``)
is driven by SLLOD oscillatory shear (gamma_d = ``--amplitude``) for ``--equilibrate``
periods; G and Ko come from ``ElasticTensor`` (modes e2/e3, the protocol ``CHOSEN`` of
examples/sm_amorphous_moduli.py) in a separate run from the same built packing.  The packing is then sheared steadily:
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

~13 min on one core (9 cases x 2 seeds, N = 1000); ``--quick`` ~1 min; ``--movie``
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
from chiralgran.analysis import (ForceChains, axial_difference, compression_axis,
                                 predicted_deflection, principal_angle,
                                 stress_compression_axis)
from chiralgran.measure import ElasticTensor
from chiralgran.observe import StressAverage

NAME = "fig4hij_force_chains"
AXIS = 0.75 * np.pi
#: (mu, eps, sense of the steady shear); (1, +0.6, -1) is the mirror image x -> -x of
#: (1, -0.6, +1) and must give the opposite deflection
CASES = [(0.0, 0.0, 1), (1.0, 0.0, 1), (1.0, 0.3, 1), (1.0, -0.3, 1), (1.0, 0.6, 1),
         (1.0, -0.6, 1), (0.5, 0.6, 1), (0.5, -0.6, 1), (1.0, 0.6, -1)]
NBLOCKS = 6


def moduli(n, seed, mu, eps):
    """G, Ko and the predicted deflection of the packing: ``ElasticTensor`` with the
    protocol CHOSEN (including its equilibration) on the same built packing (same seed),
    i.e. the measurement of examples/sm_amorphous_moduli.py.  (A copy of the driven
    state would start without the tangential contact history.)"""
    import warnings
    b = packing(n, seed, eps=eps, mu=mu)
    p = CHOSEN
    et = ElasticTensor(amplitude=p["amplitude"], period=SCENE["period"], dt=SCENE["dt"],
                       step=p["step"], nsteps=p["nsteps"], alternate=p["alternate"],
                       relax=p["relax"], average=p["average"], equilibrate=p["equilibrate"],
                       modes=(2, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        et.compute(b)
    return dict(G=et.G, Ko=et.moduli["Ko"], Ko_err=et.moduli_err["Ko"],
                Ko_over_G=et.Ko_over_G, Ko_over_G_err=et.Ko_over_G_err, linear=et.linear,
                C=et.C, predicted=float(predicted_deflection(Ko=et.moduli["Ko"], G=et.G)),
                predicted_C=float(predicted_deflection(C=et.C)))


def shear_run(atoms, args, driven=True, frames=None, sense=1, dyn=None):
    """Steady shear of ``atoms`` (u_x = sense * gamma y), continuing the driven dynamics
    ``dyn`` if given; per-period chain fabrics and the stress; deflections from that
    shear's compression axis."""
    nsp = int(round(SCENE["period"] / SCENE["dt"]))
    dg = args.rate * SCENE["period"]
    axis = compression_axis(sense * np.array([[0.0, 1.0], [0.0, 0.0]]))
    if dyn is None and driven:
        dyn = cg.DrivenDynamics(atoms, SCENE["dt"],
                                drive=cg.OscillatoryShear(args.amplitude, SCENE["period"]))
    elif dyn is None:
        dyn = cg.DrivenDynamics(atoms, SCENE["dt"], drive=cg.SteadyShear(sense * args.rate))
    F = np.array([[1.0, sense * dg], [0.0, 1.0]])
    nper = int(round(args.strain / dg))
    ntrans = int(round(args.transient / dg))
    fc = ForceChains(axis=axis)
    per_fabric, contacts_angles, t_an = [], [], 0.0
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
            per_fabric.append(np.mean(fab, axis=0))
        if frames is not None and p % max(nper // 30, 1) == 0:
            f = atoms.copy()
            f.info["time"] = dyn.time
            frames.append((f, dyn.contacts()))
    wall = time.perf_counter() - t0 - t_an
    sa.compute()
    per_fabric = np.array(per_fabric)
    ang = np.array([principal_angle(f) for f in per_fabric])
    blocks = [principal_angle(b.mean(0)) for b in np.array_split(per_fabric, NBLOCKS)]
    mean_axis = principal_angle(per_fabric.mean(0))
    bd = axial_difference(blocks, mean_axis)
    return dict(deflection=float(axial_difference(mean_axis, axis)),
                deflections=axial_difference(ang, axis).tolist(),
                block_deflections=axial_difference(blocks, axis).tolist(),
                deflection_err=float(np.std(bd, ddof=1) / np.sqrt(NBLOCKS)),
                anisotropy=float(np.diff(np.linalg.eigvalsh(per_fabric.mean(0)))[0]),
                stress=sa.mean.tolist(),
                stress_deflection=float(axial_difference(stress_compression_axis(sa.mean),
                                                         axis)),
                contact_deflections=np.histogram(contacts_angles, 36,
                                                 range=(-np.pi / 2, np.pi / 2)),
                wall_sim=wall, wall_analysis=t_an, periods=nper, strain=nper * dg,
                axis=float(axis))


def one(mu, eps, sense, seed, args, driven=True):
    atoms = packing(args.n, seed, eps=eps, mu=mu)
    if driven:
        nsp = int(round(SCENE["period"] / SCENE["dt"]))
        dyn = cg.DrivenDynamics(atoms, SCENE["dt"],
                                drive=cg.OscillatoryShear(args.amplitude, SCENE["period"]))
        dyn.run(args.equilibrate * nsp)
        m = moduli(args.n, seed, mu, eps) if mu > 0 else dict(
            G=np.nan, Ko=0.0, Ko_over_G=0.0, Ko_over_G_err=0.0, predicted=0.0,
            predicted_C=0.0, linear=True)
    else:
        m, dyn = {}, None
    return dict(moduli=m, shear=shear_run(atoms, args, driven, sense=sense, dyn=dyn))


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
    shear_run(atoms, args, True, frames=frames, dyn=dyn)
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


def label(mu, eps, sense):
    return f"{mu:g}/{eps:g}/{sense:+d}"


def main(argv=None):
    ap = parser(__doc__, NAME)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--amplitude", type=float, default=CHOSEN["amplitude"])
    ap.add_argument("--equilibrate", type=int, default=200)
    ap.add_argument("--rate", type=float, default=3e-4, help="steady shear rate (1/time)")
    ap.add_argument("--strain", type=float, default=0.4, help="total steady strain")
    ap.add_argument("--transient", type=float, default=0.1, help="strain before sampling")
    ap.add_argument("--samples", type=int, default=4, help="contact samples per period")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--undriven", action="store_true", help="cg.SteadyShear alone")
    ap.add_argument("--movie", action="store_true")
    ap.add_argument("--from-json", action="store_true",
                    help="redraw the figure and summary from the JSON of an earlier run")
    a = ap.parse_args(argv)
    cases = list(CASES)
    if a.undriven:
        cases = [(0.0, 0.0, 1), (1.0, 0.0, 1), (1.0, 0.6, 1), (1.0, -0.6, 1), (1.0, 0.6, -1)]
    if a.quick:
        a.n, a.equilibrate, a.strain, a.transient, a.seeds = 300, 50, 0.12, 0.06, [1]
        cases = [(0.0, 0.0, 1), (1.0, 0.6, 1), (1.0, -0.6, 1)]
    t0 = time.time()
    if a.movie:
        return movie(a, a.out, t0)
    name = NAME + ("_undriven" if a.undriven else "")
    png, js, part = paths(a.out, name)
    config = dict(n=a.n, amplitude=a.amplitude, equilibrate=a.equilibrate, rate=a.rate,
                  strain=a.strain, transient=a.transient, samples=a.samples, seeds=a.seeds,
                  driven=not a.undriven, cases=cases, moduli_protocol=CHOSEN, scene=SCENE)
    done = load_partial(part, config)
    if a.from_json:
        import json
        with open(js) as fh:
            old = json.load(fh)
        config, done = old["config"], old["cases"]
        cases = [tuple(c) for c in config["cases"]]
        a.seeds = config["seeds"]
        t0 = time.time() - old.get("wall_s", 0.0)
    for mu, eps, sense in cases:
        for seed in a.seeds:
            key = f"{label(mu, eps, sense)}/{seed}"
            if key in done:
                continue
            r = one(mu, eps, sense, seed, a, driven=not a.undriven)
            done[key] = r
            sh, m = r["shear"], r["moduli"]
            print(f"mu={mu:g} eps={eps:+g} shear {sense:+d} seed={seed}: chain deflection "
                  f"{np.degrees(sh['deflection']):+.2f} +- {np.degrees(sh['deflection_err']):.2f}"
                  f" deg (anisotropy {sh['anisotropy']:.3f}), stress "
                  f"{np.degrees(sh['stress_deflection']):+.2f} deg; Ko/G="
                  f"{m.get('Ko_over_G', np.nan):+.3f} -> predicted "
                  f"{np.degrees(m.get('predicted', np.nan)):+.2f} deg "
                  f"(sim {sh['wall_sim']:.0f} s, chains {sh['wall_analysis']:.1f} s)", flush=True)
            write_atomic(dict(config=config, cases=done), part)
    ref = np.mean([done[f"0/0/+1/{s}"]["shear"]["deflection"] for s in a.seeds])
    ref_s = np.mean([done[f"0/0/+1/{s}"]["shear"]["stress_deflection"] for s in a.seeds])
    summary = {}
    for mu, eps, sense in cases:
        rs = [done[f"{label(mu, eps, sense)}/{s}"] for s in a.seeds]
        d = np.array([r["shear"]["deflection"] for r in rs])
        sd = np.array([r["shear"]["stress_deflection"] for r in rs])
        err = np.sqrt(np.sum([r["shear"]["deflection_err"] ** 2 for r in rs])) / len(rs)
        row = dict(mu=mu, eps=eps, sense=sense, deflection=float(d.mean()),
                   deflection_rel=float(d.mean() - sense * ref), deflection_err=float(err),
                   deflection_seed_sd=float(d.std(ddof=1)) if len(d) > 1 else np.nan,
                   stress_deflection=float(sd.mean()),
                   stress_deflection_rel=float(sd.mean() - sense * ref_s),
                   anisotropy=float(np.mean([r["shear"]["anisotropy"] for r in rs])))
        if rs[0]["moduli"]:
            for k in ("Ko_over_G", "predicted", "predicted_C"):
                row[k] = float(np.mean([r["moduli"][k] for r in rs]))
            row["linear"] = [bool(r["moduli"]["linear"]) for r in rs]
        summary[label(mu, eps, sense)] = row
    # odd (antisymmetric in eps) and even parts at fixed shear sense, and the mirror check
    odd = {}
    for mu, eps, sense in cases:
        if eps > 0 and sense > 0 and label(mu, -eps, 1) in summary:
            sp, sm = summary[label(mu, eps, 1)], summary[label(mu, -eps, 1)]
            row = dict(odd=0.5 * (sp["deflection"] - sm["deflection"]),
                       even=0.5 * (sp["deflection"] + sm["deflection"]),
                       err=0.5 * np.hypot(sp["deflection_err"], sm["deflection_err"]),
                       seed_sd=0.5 * np.hypot(sp["deflection_seed_sd"],
                                              sm["deflection_seed_sd"]),
                       stress_odd=0.5 * (sp["stress_deflection"] - sm["stress_deflection"]),
                       stress_even=0.5 * (sp["stress_deflection"] + sm["stress_deflection"]))
            if "Ko_over_G" in sp:
                kg = 0.5 * (sp["Ko_over_G"] - sm["Ko_over_G"])
                row.update(Ko_over_G_odd=kg, predicted=float(-0.5 * np.arctan(kg)))
            odd[f"{mu:g}/{eps:g}"] = row
    mirror = {}
    for mu, eps, sense in cases:
        if sense < 0 and label(mu, -eps, 1) in summary:
            mirror[label(mu, eps, sense)] = dict(
                deflection=summary[label(mu, eps, sense)]["deflection"],
                mirror_of=label(mu, -eps, 1),
                minus_mirror=-summary[label(mu, -eps, 1)]["deflection"])
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.3))
    colour = {(0.0, 0.0): "0.5", (1.0, 0.0): "k"}
    for mu, eps, sense in cases:
        if sense < 0 or not (mu == 0 or (mu == 1 and abs(eps) == 0.6)):
            continue
        rs = [done[f"{label(mu, eps, sense)}/{s}"] for s in a.seeds]
        d = np.degrees(np.concatenate([r["shear"]["deflections"] for r in rs]) - ref)
        ax[0].hist(d, 30, histtype="step", density=True, lw=1.5,
                   color=colour.get((mu, eps), "C0" if eps > 0 else "C3"),
                   label=f"mu={mu:g}, eps={eps:+g}")
    ax[0].set_xlabel("chain deflection per period - frictionless mean (deg, ccw +)")
    ax[0].set_ylabel("density")
    ax[0].legend(fontsize=8)
    for mu, eps, sense in cases:
        s = summary[label(mu, eps, sense)]
        # a mirrored shear is drawn as its mirror image: at -eps, with the opposite sign
        x = sense * eps + 0.03 * (mu == 0.5) + 0.03 * (sense < 0)
        c = "C7" if mu == 0 else ("C0" if mu == 1 else "C1")
        ax[1].errorbar([x], [np.degrees(sense * s["deflection_rel"])],
                       yerr=[np.degrees(s["deflection_err"])], fmt="o" if sense > 0 else "v",
                       color=c)
        ax[1].plot([x], [np.degrees(sense * s["stress_deflection_rel"])], "x", color="k")
    ax[1].set_xlabel("eps (o: chains, mu = 1 blue, 0.5 orange; v: mirror image of "
                     "(+0.6, -shear); x: stress axis)", fontsize=8)
    ax[1].set_ylabel("deflection - frictionless (deg, ccw +)")
    ax[1].axhline(0, color="0.7", lw=0.8)
    if not a.undriven:
        x = np.linspace(-0.3, 0.3, 100)
        ax[2].plot(x, np.degrees(-0.5 * np.arctan(x)), "k-", label="$-\\arctan(K^o/G)/2$")
        for mu, eps, sense in cases:
            s = summary[label(mu, eps, sense)]
            if mu == 0 or sense < 0:
                continue
            ax[2].errorbar([s["Ko_over_G"]], [np.degrees(s["deflection_rel"])],
                           yerr=[np.degrees(s["deflection_err"])], fmt="o",
                           color="C0" if mu == 1 else "C1")
            ax[2].plot([s["Ko_over_G"]], [np.degrees(s["stress_deflection_rel"])], "x",
                       color="k")
        ax[2].set_xlabel("Ko / G (same packing; o: chains mu = 1 / 0.5, x: stress axis)",
                         fontsize=8)
        ax[2].set_ylabel("deflection - frictionless (deg, ccw +)")
        ax[2].legend(fontsize=8)
    else:
        ax[2].axis("off")
    save_figure(fig, png)
    write_atomic(dict(config=config, summary=summary, odd_even=odd, mirror=mirror,
                      reference_frictionless=ref, cases=done, wall_s=time.time() - t0), js)
    if os.path.exists(part):
        os.remove(part)
    print(f"wrote {png} and {js} ({time.time() - t0:.0f} s)")
    for k, s in summary.items():
        print(k, {kk: (round(float(np.degrees(v)), 2) if "defl" in kk or "pred" in kk else v)
                  for kk, v in s.items() if kk not in ("mu", "eps", "sense")})
    for k, s in odd.items():
        print("odd/even", k, {kk: round(float(np.degrees(v)), 2) if kk != "Ko_over_G_odd"
                              else round(v, 3) for kk, v in s.items()})
    for k, s in mirror.items():
        print("mirror", k, {kk: round(float(np.degrees(v)), 2) if kk != "mirror_of" else v
                            for kk, v in s.items()})


if __name__ == "__main__":
    main()
