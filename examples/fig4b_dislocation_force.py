"""Paper Fig. 4(b) and SM "Microscopic mechanisms of defect motion": the cycle-averaged
tangential force on the sevenfold disc of a dislocation, projected on its Burgers vector,
against the angle b_phi of b to the drive axis; and the glide of the dislocation.

Scene: a periodic crystal with one dislocation dipole (``cg.build.dislocation_dipole``,
100 sites per glide row, ~30 rows, phi = 0.92, so about 3,000 discs), mu = 1, eps = 0.6,
kt = 10, substrate drag zeta = zeta_r = 1 (the SM's value for this figure), SLLOD
oscillatory shear T_d = 1, dt = 0.01.  Paper: motion antiparallel to b near 0 and 90
degrees, parallel near 45 and 135 degrees; f_t.b > 0 means motion antiparallel to b.

Parts (``--part``, default all; finished points are kept in ``<out>/*.json``):

* ``force``: b_phi = 0, 15, ..., 165 degrees at gamma_d = 1e-3 (the paper's) and 1e-2:
  after 20 periods, 10 cycles of ``dyn.contacts()`` at every step; per cycle the mean
  over steps of every neighbour's tangential (and total) force on the sevenfold disc,
  projected on b / |b|, for both dislocations of the dipole (b and -b: the same number by
  symmetry, a check); and one cycle of the per-neighbour series at 0 and 30 degrees (the
  SM figure "Tangential forces on the sevenfold particle").
* ``glide``: b_phi = 0, 45, 90, 135 at gamma_d = 1e-3 ... 3e-2, 300 periods, the
  dislocations tracked every period (``DislocationTracker``): glide velocity along b.
* ``figure``.

Writes fig4b_dislocation_force.png, fig4b_forces_one_cycle.png and
fig4b_dislocation_force.json into ``--out`` (default ./fig4b_dislocation_force).
Run time on one core: force ~8 min, glide ~8 min:

    nice -n 10 python examples/fig4b_dislocation_force.py --out docs/figures
"""

import os
import time

import numpy as np
from _common import pyplot, save_figure
from _crystal_runs import PointStore, parser, save_json

import chiralgran as cg
from chiralgran.analysis import Defects, DislocationTracker

SCENE = {
    "nx": 100,
    "ny": 30,
    "phi": 0.92,
    "eps": 0.6,
    "mu": 1.0,
    "kt": 10.0,
    "zeta": 1.0,
    "zeta_r": 1.0,
    "amplitude": 1e-3,
    "period": 1.0,
    "dt": 0.01,
    "max_overlap": 0.1,
}
ANGLES = [float(a) for a in range(0, 180, 15)]
FORCE_AMPS = (1e-3, 1e-2)
GLIDE_ANGLES = (0.0, 45.0, 90.0, 135.0)
GLIDE_AMPS = (1e-3, 3e-3, 1e-2, 3e-2)


def _setup(angle, scene):
    """(atoms, dynamics, steps per period) of the dipole at ``angle``: :data:`SCENE`
    with the entries of ``scene`` replaced."""
    unknown = set(scene) - set(SCENE)
    if unknown:
        raise TypeError(f"unknown scene parameters {sorted(unknown)}; known: {sorted(SCENE)}")
    s = dict(SCENE, **scene)
    atoms = cg.build.dislocation_dipole(
        s["nx"], s["ny"], s["phi"], angle, max_overlap=s["max_overlap"]
    )
    atoms.calc = cg.ChiralGranular(
        eps=s["eps"], mu=s["mu"], kt=s["kt"], zeta=s["zeta"], zeta_r=s["zeta_r"], nthreads=1
    )
    drive = cg.OscillatoryShear(s["amplitude"], s["period"])
    dyn = cg.DrivenDynamics(atoms, s["dt"], drive=drive)
    return atoms, dyn, round(s["period"] / s["dt"])


def _dislocations(atoms, bref):
    """(sevenfold disc, unit b) of the dislocation with b along +bref and along -bref."""
    d = Defects().compute(atoms)
    out = []
    for sgn in (1.0, -1.0):
        b = d.burgers_vectors
        ok = np.all(np.isfinite(b), axis=1)
        if not ok.any():
            return None
        score = np.where(ok, b @ (sgn * bref), -np.inf)
        k = int(np.argmax(score))
        if score[k] < 0.5 * np.dot(bref, bref):
            return None
        out.append((int(d.pairs[k, 1]), b[k] / np.linalg.norm(b[k])))
    return out


def _forces_on(c, p, bh):
    """Per-neighbour (tangential, total) force on disc p projected on bh (dicts)."""
    tan, tot = {}, {}
    for sel, other, sgn in ((c.i == p, c.j, 1.0), (c.j == p, c.i, -1.0)):
        rows = np.flatnonzero(sel)          # only p's contacts, not the whole list
        n = c.rij[rows] / np.linalg.norm(c.rij[rows], axis=1)[:, None]
        ft = c.ft[rows, None] * np.column_stack([-n[:, 1], n[:, 0]])
        for k, fk, fa in zip(other[rows], ft, c.force[rows]):
            tan[int(k)] = sgn * float(fk @ bh)
            tot[int(k)] = sgn * float(fa @ bh)
    return tan, tot


def force_point(angle, equilibrate=20, cycles=10, series=False, **scene):
    """Cycle-averaged force on the sevenfold disc of each dislocation, projected on b
    (``scene``: entries of :data:`SCENE` to change)."""
    atoms, dyn, nsp = _setup(angle, scene)
    bref = atoms.info["burgers_vectors"][0]
    dyn.run(nsp * equilibrate)
    per = {"+b": [], "-b": []}
    one_cycle = None
    for cyc in range(cycles):
        who = _dislocations(atoms, bref)
        if who is None:
            break
        acc = [({}, {}), ({}, {})]
        ser = {}
        for step in range(nsp):
            dyn.run(1)
            c = dyn.contacts()
            for w, (p, bh) in enumerate(who):
                tan, tot = _forces_on(c, p, bh)
                for nbr, v in tan.items():
                    acc[w][0][nbr] = acc[w][0].get(nbr, 0.0) + v / nsp
                    acc[w][1][nbr] = acc[w][1].get(nbr, 0.0) + tot[nbr] / nsp
                    if w == 0 and cyc == 0 and series:
                        ser.setdefault(nbr, np.zeros(nsp))[step] = v
        for w, name in enumerate(("+b", "-b")):
            per[name].append(
                {
                    "tangential": sum(acc[w][0].values()),
                    "total": sum(acc[w][1].values()),
                    "neighbours": {str(k): v for k, v in acc[w][0].items()},
                }
            )
        if cyc == 0 and series:
            one_cycle = {
                "t": (np.arange(nsp) + 1) / nsp,
                "f_t_b": {str(k): v for k, v in ser.items()},
                "mean": {str(k): acc[0][0][k] for k in ser},
            }
    res = {
        "angle": float(atoms.info["burgers_angle"]),
        "N": len(atoms),
        "b": atoms.info["burgers_vectors"][0],
        "cycles": per,
        "one_cycle": one_cycle,
    }
    for name, cyc in per.items():
        ft = np.array([c["tangential"] for c in cyc])
        fa = np.array([c["total"] for c in cyc])
        res[name] = {
            "ft_mean": float(ft.mean()) if len(ft) else None,
            "ft_sem": float(ft.std(ddof=1) / np.sqrt(len(ft))) if len(ft) > 1 else None,
            "f_mean": float(fa.mean()) if len(fa) else None,
            "f_sem": float(fa.std(ddof=1) / np.sqrt(len(fa))) if len(fa) > 1 else None,
            "cycles": len(ft),
        }
    return res


def glide_point(angle, periods=300, **scene):
    """Track the dipole's dislocations every period: glide velocities along b
    (``scene``: entries of :data:`SCENE` to change)."""
    atoms, dyn, nsp = _setup(angle, scene)
    bref = atoms.info["burgers_vectors"][0]
    d = Defects()
    tr = DislocationTracker()
    counts = []

    def observe():
        d.compute(atoms)
        tr.update(dyn.time, d)
        counts.append(d.n_defects)

    dyn.attach(observe, interval=nsp)
    dyn.run(nsp * periods)
    tracks = []
    for t in tr.as_arrays(min_length=max(3, periods // 3)):
        v = float(np.polyfit(t["t"], t["glide"], 1)[0])
        tracks.append(
            {
                "sign": "+b" if t["b"] @ bref > 0 else "-b",
                "v_glide": v,
                "glide_total": float(t["glide"][-1]),
                "climb_total": float(t["climb"][-1]),
                "frames": len(t["t"]),
                "t_end": float(t["t"][-1]),
            }
        )
    return {
        "angle": float(atoms.info["burgers_angle"]),
        "N": len(atoms),
        "tracks": tracks,
        "n_defects_start": int(counts[0]),
        "n_defects_end": int(counts[-1]),
        "n_defects_max": int(max(counts)),
        "spacing": float(atoms.info["lattice_spacing"]),
    }


def initial_tracks(r):
    """The tracks of the two dislocations built into the dipole (started at t = 0)."""
    return [t for t in r["tracks"] if abs(t["t_end"] - (t["frames"] - 1)) < 0.5]


def figure(store, out):
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.2))
    for amp, col in zip(FORCE_AMPS, ("C0", "C3")):
        for name, mk in (("+b", "o"), ("-b", "s")):
            pts = [store.get(dict(SCENE, angle=a, amplitude=amp)) for a in ANGLES]
            pts = [r for r in pts if r is not None and r[name]["ft_mean"] is not None]
            if not pts:
                continue
            x = [r["angle"] % 180 for r in pts]
            y = np.array([r[name]["ft_mean"] for r in pts]) / amp
            e = np.array([r[name]["ft_sem"] or 0 for r in pts]) / amp
            axs[0].errorbar(
                x,
                y,
                e,
                fmt=mk,
                color=col,
                mfc="none" if name == "-b" else col,
                label=f"gamma_d={amp:g}, dislocation {name}",
            )
    axs[0].axhline(0, color="k", lw=0.6)
    axs[0].set_xlabel("b_phi (degrees)")
    axs[0].set_ylabel("<f_t . b/|b|> on the sevenfold disc / gamma_d")
    axs[0].legend(fontsize=7)
    axs[0].set_title("cycle-averaged tangential force (Fig. 4b)", fontsize=9)
    for amp, mk in zip(GLIDE_AMPS, "os^D"):
        for a in GLIDE_ANGLES:
            r = store.get(dict(SCENE, angle=a, amplitude=amp, periods=300))
            if r is None:
                continue
            for t in initial_tracks(r):
                axs[1].plot(
                    a % 180 + (3 if t["sign"] == "-b" else -3) + 1.5 * GLIDE_AMPS.index(amp),
                    t["glide_total"] / r["spacing"],
                    mk,
                    color=f"C{GLIDE_AMPS.index(amp)}",
                    mfc="none" if t["sign"] == "-b" else None,
                )
        axs[1].plot([], [], mk, color=f"C{GLIDE_AMPS.index(amp)}", label=f"gamma_d={amp:g}")
    axs[1].axhline(0, color="k", lw=0.6)
    axs[1].set_xlabel("b_phi (degrees)")
    axs[1].set_ylabel("glide along b of the two dislocations (spacings)")
    axs[1].legend(fontsize=7)
    axs[1].set_title("displacement along b in 300 T_d (filled +b, open -b)", fontsize=9)
    for a, ax in ((0.0, axs[2]),):
        r = store.get(dict(SCENE, angle=a, amplitude=1e-2, series=True))
        if r is None or r["one_cycle"] is None:
            continue
        oc = r["one_cycle"]
        for k, (nbr, v) in enumerate(oc["f_t_b"].items()):
            ax.plot(oc["t"], v, color=f"C{k}", lw=1)
            ax.axhline(oc["mean"][nbr], color=f"C{k}", ls="--", lw=0.8)
        ax.set_xlabel("t / T_d (one cycle)")
        ax.set_ylabel("f_t . b/|b| per neighbour")
        ax.set_title(
            f"b_phi = {r['angle']:.0f} deg, gamma_d = 1e-2 (dashed: cycle means)", fontsize=9
        )
    save_figure(fig, os.path.join(out, "fig4b_dislocation_force.png"))


def summary(store):
    res = {"scene": SCENE, "force": {}, "glide": {}}
    for amp in FORCE_AMPS:
        rows = []
        for a in ANGLES:
            r = store.get(dict(SCENE, angle=a, amplitude=amp))
            if r is not None:
                rows.append({"angle": r["angle"], "plus": r["+b"], "minus": r["-b"]})
        res["force"][f"{amp:g}"] = rows
    for amp in GLIDE_AMPS:
        rows = []
        for a in GLIDE_ANGLES:
            r = store.get(dict(SCENE, angle=a, amplitude=amp, periods=300))
            if r is not None:
                rows.append(dict(r, initial=initial_tracks(r)))
        res["glide"][f"{amp:g}"] = rows
    for a in (0.0, 30.0):
        r = store.get(dict(SCENE, angle=a, amplitude=1e-2, series=True))
        if r is not None:
            res[f"one_cycle_{a:.0f}"] = r["one_cycle"]
    return res


def main():
    ap = parser(__doc__, "fig4b_dislocation_force")
    ap.add_argument("--part", choices=("all", "force", "glide", "figure"), default="all")
    args = ap.parse_args()
    out = os.path.abspath(args.out)
    store = PointStore(os.path.join(out, "fig4b_dislocation_force_points.json"))
    t0 = time.time()
    if args.part in ("all", "force"):
        for a in (0.0, 30.0):
            store.run(
                force_point, dict(SCENE, angle=a, amplitude=1e-2, series=True), f"series {a:g}"
            )
        for amp in FORCE_AMPS:
            for a in ANGLES:
                store.run(
                    force_point, dict(SCENE, angle=a, amplitude=amp), f"force {a:g} deg gd={amp:g}"
                )
    if args.part in ("all", "glide"):
        for amp in GLIDE_AMPS:
            for a in GLIDE_ANGLES:
                store.run(
                    glide_point,
                    dict(SCENE, angle=a, amplitude=amp, periods=300),
                    f"glide {a:g} deg gd={amp:g}",
                )
    figure(store, out)
    res = summary(store)
    res["wall_s_this_call"] = time.time() - t0
    save_json(res, os.path.join(out, "fig4b_dislocation_force.json"))
    for amp, rows in res["force"].items():
        for r in rows:
            print(
                f"gd={amp} b_phi={r['angle']:6.1f}: <f_t.b> = {r['plus']['ft_mean']:+.3e} "
                f"(+b) {r['minus']['ft_mean']:+.3e} (-b)"
            )
    print(f"wrote {out} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
