"""Fig. 4e and SM "Characterization of vortices": vorticity of the slow plastic flow of the
driven glass, its clusters and their aspect ratios for eps = -0.6, 0, +0.6 (Movie S3 with
``--movie``).

The bidisperse glass (examples/_amorphous.py) is driven by SLLOD oscillatory shear of
amplitude ``--amplitude`` for ``--equilibrate`` periods, then snapshots are taken every
period for ``--periods`` periods.  For windows of W whole periods (non-overlapping) the
time-averaged velocity of every disc, v_i = (r_i(t + W) - r_i(t)) / W, is coarse-grained
on a periodic grid (``VelocityField``: spacing, Gaussian width) and its vorticity
omega = d_x v_y - d_y v_x (counterclockwise positive) is binarised at omega > +th and
omega < -th, th = ``--threshold`` x the r.m.s. of omega of that window (the paper does not
give omega_th).  Clusters of fewer than 4 grid cells and clusters spanning the cell are
dropped; each cluster gets the aspect ratio a/b of its equal-second-moment ellipse.

Per window: the mean aspect ratio of the positive and of the negative clusters and their
difference dA = <a/b>_+ - <a/b>_- (the SM's measure: dA > 0 for eps = +0.6, dA < 0 for
eps = -0.6, dA = 0 for eps = 0), the skewness of omega over the grid, and the fraction of
the area above +th minus that below -th.  Error bars: standard error over the windows of
every run, and over the seeds.  Exact symmetry: eps -> -eps is the mirror image x -> -x
(omega -> -omega; the symmetric sine drive maps onto itself shifted by half a period), so
eps = 0 must give 0 and -0.6 must mirror +0.6 within the errors; the question is whether
|dA| at eps = +-0.6 is larger than the errors, and with which sign.

Open parameters mapped (post hoc on the same snapshots): W, the grid spacing and kernel
width, the threshold; with ``--map amplitude|phi|kt|n`` the drive amplitude, the packing
fraction, kt and N (new runs, eps = +-0.6, 2 seeds, fewer periods; one JSON per map).

Run times on one core: main study (N = 2000, 3 eps x 3 seeds, 1200 periods) ~10 min;
each ``--map`` 3-8 min; ``--movie`` ~1 min; ``--quick`` ~30 s:

    python examples/fig4e_vortices.py --out docs/figures [--map amplitude] [--movie]
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _amorphous import SCENE, drive_run, load_partial, packing, parser, paths, write_atomic
from _common import pyplot, save_figure

from chiralgran.analysis import VelocityField, mean_velocities, psi6, vortex_clusters

NAME = "fig4e_vortices"
DEFAULT = dict(window=10, spacing=2.0, width=4.0, threshold=1.0)
#: the finer coarse graining at which the main study shows a mirror-symmetric dA (see
#: docs/validation.md); the maps analyse both
FINE = dict(DEFAULT, width=2.0)
MIN_SIZE = 4
WINDOWS = (2, 5, 10, 20, 50)
GRIDS = ((1.0, 2.0), (2.0, 2.0), (2.0, 4.0), (4.0, 8.0))
THRESHOLDS = (0.5, 1.0, 1.5, 2.0)
MAPS = dict(amplitude=("amplitude", (3e-3, 1e-2, 3e-2)), phi=("phi", (0.845, 0.85, 0.855)),
            kt=("kt", (10.0, 30.0, 100.0)), n=("n", (1000, 4000)))


def window_stats(st, W, spacing, width, threshold, keep_field=False):
    """Vortex statistics of every non-overlapping window of W periods of a run."""
    out = []
    for k in range(0, len(st.pos) - W, W):
        a, b = st.frame(k), st.frame(k + W)
        v = mean_velocities(a, b, st.times[k + W] - st.times[k])
        vf = VelocityField(spacing=spacing, width=width).compute(b, v)
        w = vf.vorticity
        rms = float(np.sqrt(np.mean(w ** 2)))
        cl = vortex_clusters(w, threshold * rms, cell=b, min_size=MIN_SIZE)
        pos, neg = cl.select(1), cl.select(-1)
        ap, an = cl.aspect[pos], cl.aspect[neg]
        row = dict(t=st.times[k], rms=rms, skew=float(np.mean(w ** 3) / rms ** 3),
                   area=float((np.mean(w > threshold * rms) - np.mean(w < -threshold * rms))),
                   n_pos=int(pos.sum()), n_neg=int(neg.sum()), aspect_pos=ap.tolist(),
                   aspect_neg=an.tolist(),
                   dA=float(ap.mean() - an.mean()) if len(ap) and len(an) else np.nan,
                   v_rms=float(np.sqrt(np.mean(np.sum(v ** 2, axis=1)))))
        if keep_field:
            row["field"] = w
            row["binary"] = np.sign(w) * (np.abs(w) > threshold * rms)
            row["extent"] = vf.points
            row["v_disc"] = vf.at(b.positions)
        out.append(row)
    return out


def summarise(rows):
    """Mean and standard error over windows of the per-window measures."""
    res = {}
    for key in ("dA", "skew", "area", "rms", "v_rms"):
        x = np.array([r[key] for r in rows], float)
        x = x[np.isfinite(x)]
        res[key] = float(x.mean()) if len(x) else np.nan
        res[key + "_err"] = float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else np.nan
    res["aspect_pos"] = float(np.mean(sum((r["aspect_pos"] for r in rows), []) or [np.nan]))
    res["aspect_neg"] = float(np.mean(sum((r["aspect_neg"] for r in rows), []) or [np.nan]))
    res["n_pos"] = float(np.mean([r["n_pos"] for r in rows]))
    res["n_neg"] = float(np.mean([r["n_neg"] for r in rows]))
    res["windows"] = len(rows)
    return res


def over_seeds(per_seed):
    """Mean over seeds of the per-seed means, standard error over seeds."""
    out = {}
    for key in ("dA", "skew", "area"):
        x = np.array([s[key] for s in per_seed], float)
        out[key] = float(np.nanmean(x))
        out[key + "_err"] = float(np.nanstd(x, ddof=1) / np.sqrt(np.isfinite(x).sum())) \
            if np.isfinite(x).sum() > 1 else np.nan
    return out


def run(n, eps, seed, amplitude, equilibrate, periods, phi=SCENE["phi"], kt=10.0):
    atoms = packing(n, seed, phi=phi, eps=eps, kt=kt)
    _, st, wall = drive_run(atoms, amplitude, periods, equilibrate=equilibrate)
    omega = float((atoms.arrays["angles"] - st.theta[0]).mean() / (st.times[-1] - st.times[0]))
    return st, dict(Omega=omega, psi6=float(np.abs(psi6(atoms)).mean()), wall=wall)


def main_study(a, png, js, part, t0):
    eps_list, seeds = (-0.6, 0.0, 0.6), a.seeds
    config = dict(n=a.n, amplitude=a.amplitude, equilibrate=a.equilibrate, periods=a.periods,
                  seeds=seeds, default=DEFAULT, min_size=MIN_SIZE, scene=SCENE)
    cases = load_partial(part, config)
    snap = {}
    for eps in eps_list:
        for seed in seeds:
            key = f"{eps:g}/{seed}"
            if key in cases and seed != seeds[0]:     # the first seed keeps fields: rerun
                continue
            st, info = run(a.n, eps, seed, a.amplitude, a.equilibrate, a.periods)
            c = dict(info)
            d = DEFAULT
            c["default"] = summarise(window_stats(st, d["window"], d["spacing"], d["width"],
                                                  d["threshold"]))
            c["map_window"] = {f"{W}": summarise(window_stats(st, W, d["spacing"], d["width"],
                                                         d["threshold"]))
                               for W in WINDOWS if 3 * W <= len(st.pos)}
            c["map_grid"] = {f"{s:g}/{w:g}": summarise(window_stats(st, d["window"], s, w,
                                                                   d["threshold"]))
                             for s, w in GRIDS}
            c["map_threshold"] = {f"{th:g}": summarise(window_stats(st, d["window"], d["spacing"],
                                                             d["width"], th))
                                  for th in THRESHOLDS}
            if seed == seeds[0]:
                rows = window_stats(st, d["window"], d["spacing"], d["width"], d["threshold"],
                                    keep_field=True)
                c["aspects"] = dict(pos=sum((r["aspect_pos"] for r in rows), []),
                                    neg=sum((r["aspect_neg"] for r in rows), []))
                snap[eps] = rows[-1]
            cases[key] = c
            print(f"eps={eps:+g} seed={seed}: Omega={info['Omega']:+.3e} |psi6|="
                  f"{info['psi6']:.3f} dA={c['default']['dA']:+.3f}+-"
                  f"{c['default']['dA_err']:.3f} skew={c['default']['skew']:+.3f}+-"
                  f"{c['default']['skew_err']:.3f} area={c['default']['area']:+.4f} "
                  f"({info['wall']:.0f} s)", flush=True)
            write_atomic(dict(config=config, cases={k: {kk: vv for kk, vv in v.items()
                                                        if kk != "aspects"}
                                                    for k, v in cases.items()}), part)
    summary = {}
    for eps in eps_list:
        per = [cases[f"{eps:g}/{s}"] for s in seeds]
        summary[f"{eps:g}"] = dict(over_seeds([p["default"] for p in per]),
                                   Omega=float(np.mean([p["Omega"] for p in per])),
                                   psi6=float(np.mean([p["psi6"] for p in per])))
        for m in ("map_window", "map_grid", "map_threshold"):
            keys = per[0][m].keys()
            summary[f"{eps:g}"][m] = {k: over_seeds([p[m][k] for p in per]) for k in keys}
    # figure
    plt = pyplot()
    fig, ax = plt.subplots(2, 4, figsize=(19, 8.5))
    for axi, eps, key in ((ax[0, 0], 0.6, "field"), (ax[0, 1], -0.6, "field"),
                          (ax[0, 2], 0.6, "binary")):
        r = snap[eps]
        w = r[key]
        m = float(np.max(np.abs(w)))
        P = r["extent"]
        im = axi.pcolormesh(P[..., 0], P[..., 1], w, cmap="coolwarm", vmin=-m, vmax=m,
                            shading="auto")
        axi.set_aspect("equal")
        what = "$\\omega$" if key == "field" else \
            f"$\\omega > \\pm${DEFAULT['threshold']:g} r.m.s."
        axi.set_title(f"{what}, $\\epsilon$={eps:+g} (spin "
                      f"{'clockwise' if eps > 0 else 'counterclockwise'}), t={r['t']:.0f}",
                      fontsize=9)
        fig.colorbar(im, ax=axi, shrink=0.8)
    bins = np.linspace(1, 6, 26)
    for axi, eps in zip(ax[1, :3], eps_list):
        asp = cases[f"{eps:g}/{seeds[0]}"]["aspects"]
        axi.hist(asp["pos"], bins, histtype="step", density=True, color="C3", lw=1.5,
                 label=f"$\\omega>+\\omega_{{th}}$ ({len(asp['pos'])})")
        axi.hist(asp["neg"], bins, histtype="step", density=True, color="C0", lw=1.5,
                 label=f"$\\omega<-\\omega_{{th}}$ ({len(asp['neg'])})")
        axi.set_xlabel("aspect ratio $\\Delta$ = a/b")
        axi.set_ylabel("density")
        axi.set_title(f"$\\epsilon$ = {eps:+g}, seed {seeds[0]}")
        axi.legend(fontsize=8)
    for axi, key, lab in ((ax[1, 3], "dA", "$\\langle\\Delta\\rangle_+ - "
                                             "\\langle\\Delta\\rangle_-$"),
                          (ax[0, 3], "skew", "skewness of $\\omega$")):
        for eps in eps_list:
            per = [cases[f"{eps:g}/{s}"]["default"] for s in seeds]
            axi.errorbar(np.full(len(per), eps) + 0.03 * (np.arange(len(per)) - 1),
                         [p[key] for p in per], yerr=[p[key + "_err"] for p in per], fmt="o",
                         color="0.6", ms=3)
            s = summary[f"{eps:g}"]
            axi.errorbar([eps], [s[key]], yerr=[s[key + "_err"]], fmt="s", color="k", ms=6)
            f = s["map_grid"][f"{FINE['spacing']:g}/{FINE['width']:g}"]
            axi.errorbar([eps + 0.06], [f[key]], yerr=[f[key + "_err"]], fmt="D", color="C3",
                         ms=5)
        axi.axhline(0, color="0.7", lw=0.8)
        axi.set_xlabel("$\\epsilon$")
        axi.set_ylabel(lab)
        axi.set_title(f"grey: seeds (error over windows); black: over seeds; red: width "
                      f"{FINE['width']:g}", fontsize=8)
    save_figure(fig, png)
    write_atomic(dict(config=config, summary=summary,
                      cases={k: {kk: vv for kk, vv in v.items() if kk != "aspects"}
                             for k, v in cases.items()},
                      aspects={k: v["aspects"] for k, v in cases.items() if "aspects" in v},
                      wall_s=time.time() - t0), js)
    os.remove(part)
    print(f"wrote {png} and {js} ({time.time() - t0:.0f} s)")
    for eps, s in summary.items():
        print(eps, {k: round(v, 4) for k, v in s.items() if not isinstance(v, dict)})


def map_study(a, name, out, t0):
    param, values = MAPS[name]
    png, js, part = paths(out, f"{NAME}_map_{name}")
    seeds = a.seeds[:2]
    periods = min(a.periods, 600)
    config = dict(param=param, values=values, n=a.n, amplitude=a.amplitude, periods=periods,
                  equilibrate=a.equilibrate, seeds=seeds, default=DEFAULT, scene=SCENE)
    cases = load_partial(part, config)
    for val in values:
        for eps in (0.6, -0.6):
            for seed in seeds:
                key = f"{val:g}/{eps:g}/{seed}"
                if key in cases:
                    continue
                kw = dict(n=a.n, amplitude=a.amplitude, phi=SCENE["phi"], kt=10.0)
                kw[param] = val
                kw["n"] = int(kw["n"])
                st, info = run(kw["n"], eps, seed, kw["amplitude"], a.equilibrate, periods,
                               phi=kw["phi"], kt=kw["kt"])
                c = dict(info)
                for lab, d in (("default", DEFAULT), ("fine", FINE)):
                    c[lab] = summarise(window_stats(st, d["window"], d["spacing"],
                                                    d["width"], d["threshold"]))
                cases[key] = c
                print(f"{param}={val:g} eps={eps:+g} seed={seed}: dA="
                      f"{c['default']['dA']:+.3f}+-{c['default']['dA_err']:.3f} (fine "
                      f"{c['fine']['dA']:+.3f}+-{c['fine']['dA_err']:.3f}) skew="
                      f"{c['default']['skew']:+.3f}+-{c['default']['skew_err']:.3f} "
                      f"({info['wall']:.0f} s)", flush=True)
                write_atomic(dict(config=config, cases=cases), part)
    summary = {}
    for val in values:
        for eps in (0.6, -0.6):
            for lab in ("default", "fine"):
                per = [cases[f"{val:g}/{eps:g}/{s}"][lab] for s in seeds]
                summary[f"{val:g}/{eps:g}/{lab}"] = over_seeds(per)
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    for axi, (key, lab) in zip(ax, (("dA", "default"), ("dA", "fine"), ("skew", "default"))):
        for eps, col in ((0.6, "C3"), (-0.6, "C0")):
            y = [summary[f"{v:g}/{eps:g}/{lab}"][key] for v in values]
            e = [summary[f"{v:g}/{eps:g}/{lab}"][key + "_err"] for v in values]
            axi.errorbar(values, y, yerr=e, fmt="o-", color=col, label=f"$\\epsilon$={eps:+g}")
        axi.axhline(0, color="0.7", lw=0.8)
        axi.set_xlabel(param)
        d = DEFAULT if lab == "default" else FINE
        axi.set_ylabel(f"{key} (spacing {d['spacing']:g}, width {d['width']:g})")
        if param in ("amplitude", "kt", "n"):
            axi.set_xscale("log")
    ax[0].legend()
    save_figure(fig, png)
    write_atomic(dict(config=config, summary=summary, cases=cases, wall_s=time.time() - t0), js)
    os.remove(part)
    print(f"wrote {png} and {js} ({time.time() - t0:.0f} s)")
    for k, s in summary.items():
        print(k, {kk: round(vv, 4) for kk, vv in s.items()})


def movie(a, out, t0):
    """Movie S3: discs coloured by the vorticity of the window, eps = +0.6 (viewer)."""
    from chiralgran.view import save_animation
    n = min(a.n, 1000)
    st, _ = run(n, 0.6, a.seeds[0], a.amplitude, a.equilibrate, 40 * DEFAULT["window"])
    d = DEFAULT
    rows = window_stats(st, d["window"], d["spacing"], d["width"], d["threshold"],
                        keep_field=True)
    frames = []
    for k, r in enumerate(rows):
        f = st.frame((k + 1) * d["window"])
        f.arrays["vorticity"] = r["v_disc"]
        f.info["step"] = int(round(f.info["time"] / SCENE["dt"]))
        frames.append(f)
    path = os.path.join(out, f"{NAME}_movie.gif")
    save_animation(frames, path, color="vorticity", fps=4, dpi=50)
    print(f"wrote {path} ({os.path.getsize(path) / 1e6:.1f} MB, {time.time() - t0:.0f} s)")


def main(argv=None):
    ap = parser(__doc__, NAME)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--amplitude", type=float, default=1e-2)
    ap.add_argument("--equilibrate", type=int, default=200)
    ap.add_argument("--periods", type=int, default=1000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--map", choices=sorted(MAPS), help="map one open parameter instead")
    ap.add_argument("--movie", action="store_true", help="write the Movie S3 GIF instead")
    a = ap.parse_args(argv)
    if a.quick:
        a.n, a.periods, a.equilibrate, a.seeds = 400, 150, 50, [1, 2]
    t0 = time.time()
    png, js, part = paths(a.out, NAME)
    if a.movie:
        movie(a, a.out, t0)
    elif a.map:
        if a.map == "n":
            a.n = 1000
        map_study(a, a.map, a.out, t0)
    else:
        main_study(a, png, js, part, t0)


if __name__ == "__main__":
    main()
