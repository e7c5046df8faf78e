"""SM "Amorphous systems / Emergent Omega and odd moduli": spin map and distribution, the
4x4 elastic tensor with short relaxations, Ko(eps), and the protocol study that a
plastically rearranging packing needs.

The bidisperse glass (examples/_amorphous.py; N = ``--n``, phi = 0.85, kt = 10, mu = 1)
is measured with ``chiralgran.measure.ElasticTensor`` (SLLOD drive gamma_d, strain steps
on top, response = strained run minus the baseline from the same state).  Parts (each
writes sm_amorphous_moduli_<part>.png/.json):

* ``protocol`` (eps = 0.6, modes e2/e3): step size (against the sliding displacement
  mu (1 - eps) <f_n> / kt and the bond displacement of one step), relax/average windows,
  seeds and the drive amplitude; what the linearity check says for each.
* ``tensor``: the full 4x4 tensor at eps = 0.6 with the chosen protocol, the map of the
  emergent spin Omega_i of its baseline run and its distribution (clockwise mean).
* ``eps``: G and Ko against eps (0 ... 0.9) with the chosen protocol, over seeds
  (paper: Ko > 0 and non-monotonic in eps).

The chosen protocol (``CHOSEN``) is the one the protocol study supports; change it there.
Run times on one core at N = 1000: protocol ~15 min, tensor ~2 min, eps ~10 min:

    python examples/sm_amorphous_moduli.py --part protocol --out docs/figures
"""
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _amorphous import SCENE, load_partial, packing, parser, paths, write_atomic
from _common import pyplot, save_figure

from chiralgran.measure import ElasticTensor

NAME = "sm_amorphous_moduli"
#: the protocol used for the tensor and the eps sweep (see the protocol part)
CHOSEN = dict(amplitude=1e-3, step=1e-4, nsteps=4, alternate=True, relax=5, average=20,
              equilibrate=200)
#: the protocol grid: (label, overrides of CHOSEN)
PROTOCOLS = [
    ("step 1e-5, relax 20 / average 100", dict(step=1e-5, relax=20, average=100)),
    ("step 1e-4, relax 20 / average 100", dict(relax=20, average=100)),
    ("step 1e-3, relax 20 / average 100", dict(step=1e-3, relax=20, average=100)),
    ("step 1e-4, relax 100 / average 100", dict(relax=100, average=100)),
    ("step 1e-4, relax 20 / average 100, monotonic", dict(relax=20, average=100,
                                                          alternate=False)),
    ("step 1e-4, relax 5 / average 20 (chosen)", {}),
    ("step 1e-4, relax 2 / average 10", dict(relax=2, average=10)),
    ("step 1e-3, relax 5 / average 20", dict(step=1e-3)),
    ("step 1e-5, relax 5 / average 20", dict(step=1e-5)),
    ("step 1e-4, relax 5 / average 20, N 4000", dict(n=4000)),
    ("gamma_d 1e-2, step 1e-4, relax 20 / average 100", dict(amplitude=1e-2, relax=20,
                                                              average=100)),
    ("gamma_d 1e-2, step 1e-3, relax 20 / average 100", dict(amplitude=1e-2, step=1e-3,
                                                              relax=20, average=100)),
    ("gamma_d 1e-2, step 1e-4, relax 5 / average 20", dict(amplitude=1e-2)),
    ("gamma_d 1e-2, step 1e-3, relax 2 / average 10", dict(amplitude=1e-2, step=1e-3,
                                                            relax=2, average=10)),
]
EPS = (0.0, 0.1, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9)


def measure(n_default, seed, eps, modes=(2, 3), mu=1.0, **proto):
    """ElasticTensor of a fresh packing; returns (ElasticTensor, warnings, sliding
    displacement, bond step)."""
    p = dict(CHOSEN, **proto)
    atoms = packing(p.get("n", n_default), seed, eps=eps, mu=mu)
    et = ElasticTensor(amplitude=p["amplitude"], period=SCENE["period"], dt=SCENE["dt"],
                       step=p["step"], nsteps=p["nsteps"], alternate=p["alternate"],
                       relax=p["relax"], average=p["average"],
                       equilibrate=p["equilibrate"], modes=modes)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        et.compute(atoms)
    return et, [str(w.message) for w in caught]


def row_of(et, msgs):
    m, e = et.moduli, et.moduli_err
    lin = {int(b): dict(spread=np.asarray(v.get("spread", np.nan)).tolist(), ok=bool(v["ok"]))
           for b, v in et.linearity.items()}
    return dict(G1=m["G1"], G2=m["G2"], G=et.G, Ko=m["Ko"], Ke=m["Ke"], Ko_err=e["Ko"],
                G1_err=e["G1"], G2_err=e["G2"], Ko_over_G=et.Ko_over_G,
                Ko_over_G_err=et.Ko_over_G_err, Omega=et.Omega, linear=bool(et.linear),
                linearity=lin, warnings=msgs, mean_fn=et.mean_fn,
                sliding_displacement=et.sliding_displacement, bond_step=et.bond_step,
                C=et.C, C_err=et.C_err, wall=et.wall_time)


def json_key(proto, seed):
    """Identity of a protocol row: its full protocol and seed."""
    import json
    return json.dumps(dict(CHOSEN, **proto, seed=seed), sort_keys=True)


def earlier_rows(js, a):
    """Rows of an earlier complete protocol study (same n and scene), by json_key: a
    longer study reuses them instead of running them again."""
    import json
    if not os.path.exists(js):
        return {}
    with open(js) as fh:
        d = json.load(fh)
    if d.get("config", {}).get("n") != a.n:
        return {}
    out = {}
    for r in d.get("cases", {}).values():
        if "protocol" in r:
            p = dict(r["protocol"])
            out[json.dumps(dict(p, seed=r["seed"]), sort_keys=True)] = r
    return out


def part_protocol(a, out, t0):
    png, js, part = paths(out, f"{NAME}_protocol")
    config = dict(n=a.n, seeds=a.seeds, chosen=CHOSEN, protocols=PROTOCOLS, scene=SCENE)
    cases = load_partial(part, config)
    done = earlier_rows(js, a)
    for label, proto in PROTOCOLS:
        for seed in a.seeds:
            key = f"{label}/{seed}"
            if key not in cases and json_key(proto, seed) in done:
                cases[key] = dict(done[json_key(proto, seed)], label=label)
            if key in cases:
                continue
            et, msgs = measure(a.n, seed, 0.6, **proto)
            cases[key] = dict(row_of(et, msgs), label=label, seed=seed,
                              protocol=dict(CHOSEN, **proto))
            r = cases[key]
            print(f"{label:38s} seed {seed}: G={r['G']:.4f} Ko/G={r['Ko_over_G']:+.3f}+-"
                  f"{r['Ko_over_G_err']:.3f} G1/G2={r['G1']:.4f}/{r['G2']:.4f} linear="
                  f"{r['linear']} bond step {r['bond_step']:.2e} vs sliding "
                  f"{r['sliding_displacement']:.2e} ({r['wall']:.0f} s)", flush=True)
            write_atomic(dict(config=config, cases=cases), part)
    summary = {}
    for label, _ in PROTOCOLS:
        rs = [cases[f"{label}/{s}"] for s in a.seeds]
        row = {}
        for k in ("G", "Ko", "Ko_over_G", "G1", "G2", "Omega"):
            v = np.array([r[k] for r in rs], float)
            row[k] = float(v.mean())
            row[k + "_seed_sd"] = float(v.std(ddof=1)) if len(v) > 1 else np.nan
        row["Ko_over_G_err_mean"] = float(np.mean([r["Ko_over_G_err"] for r in rs]))
        row["linear"] = [r["linear"] for r in rs]
        row["bond_step"] = float(np.mean([r["bond_step"] for r in rs]))
        row["sliding_displacement"] = float(np.mean([r["sliding_displacement"] for r in rs]))
        summary[label] = row
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(13, 4.5))
    labels = [lb for lb, _ in PROTOCOLS]
    for k, lb in enumerate(labels):
        rs = [cases[f"{lb}/{s}"] for s in a.seeds]
        for j, r in enumerate(rs):
            mk = "o" if r["linear"] else "x"
            ax[0].errorbar([k + 0.1 * j], [r["Ko_over_G"]], yerr=[r["Ko_over_G_err"]], fmt=mk,
                           color=f"C{j}")
            ax[1].errorbar([k + 0.1 * j], [r["G"]], yerr=[0.5 * np.hypot(r["G1_err"],
                                                                          r["G2_err"])],
                           fmt=mk, color=f"C{j}")
    for axi, lab in zip(ax, ("Ko / G", "G = (G1 + G2) / 2")):
        axi.set_xticks(range(len(labels)))
        axi.set_xticklabels(labels, rotation=35, ha="right", fontsize=7)
        axi.set_ylabel(lab)
        axi.axhline(0, color="0.7", lw=0.8)
    ax[0].set_title("eps = 0.6; o: linearity check passed, x: LinearityWarning; "
                    "colours: seeds", fontsize=9)
    save_figure(fig, png)
    write_atomic(dict(config=config, summary=summary, cases=cases, wall_s=time.time() - t0),
                 js)
    os.remove(part)
    print(f"wrote {png} and {js} ({time.time() - t0:.0f} s)")


def part_tensor(a, out, t0):
    png, js, _ = paths(out, f"{NAME}_tensor")
    et, msgs = measure(a.n, a.seeds[0], 0.6, modes=(0, 1, 2, 3))
    r = row_of(et, msgs)
    atoms_pos = et.series  # noqa: F841  (kept for symmetry with the other parts)
    spin = et.particle_spin
    pk = packing(a.n, a.seeds[0])
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    lim = float(np.percentile(np.abs(spin), 99))
    sc = ax[0].scatter(pk.positions[:, 0], pk.positions[:, 1], c=spin, cmap="coolwarm",
                       vmin=-lim, vmax=lim, s=6 * pk.arrays["radii"] ** 2)
    ax[0].set_aspect("equal")
    ax[0].set_title("emergent spin $\\Omega_i$ ($\\epsilon$ = 0.6; initial positions)")
    fig.colorbar(sc, ax=ax[0], shrink=0.8)
    ax[1].hist(spin, 60, color="0.4")
    ax[1].axvline(spin.mean(), color="C3", label=f"mean {spin.mean():+.2e}")
    ax[1].axvline(0, color="k", lw=0.8)
    ax[1].set_xlabel("$\\Omega_i$ (rad / time)")
    ax[1].legend()
    C = et.C
    im = ax[2].imshow(C, cmap="RdBu_r", vmin=-np.nanmax(np.abs(C)), vmax=np.nanmax(np.abs(C)))
    for i in range(4):
        for j in range(4):
            ax[2].text(j, i, f"{C[i, j]:+.3f}", ha="center", va="center", fontsize=8)
    ax[2].set_xticks(range(4))
    ax[2].set_xticklabels(["e0", "e1", "e2", "e3"])
    ax[2].set_yticks(range(4))
    ax[2].set_yticklabels(["s0", "s1", "s2", "s3"])
    ax[2].set_title(f"C (Ko/G = {et.Ko_over_G:+.3f}, linear: {et.linear})")
    fig.colorbar(im, ax=ax[2], shrink=0.8)
    save_figure(fig, png)
    write_atomic(dict(protocol=CHOSEN, n=a.n, seed=a.seeds[0], result=r,
                      spin=dict(mean=float(spin.mean()), std=float(spin.std()),
                                fraction_clockwise=float(np.mean(spin < 0)),
                                histogram=np.histogram(spin, 40)),
                      wall_s=time.time() - t0), js)
    print(f"C =\n{np.array2string(C, precision=4)}\nKo/G = {et.Ko_over_G:+.4f} +- "
          f"{et.Ko_over_G_err:.4f}, linear = {et.linear}, Omega = {spin.mean():+.3e} "
          f"(clockwise fraction {np.mean(spin < 0):.2f}); warnings: {msgs}")
    print(f"wrote {png} and {js} ({time.time() - t0:.0f} s)")


def part_eps(a, out, t0):
    png, js, part = paths(out, f"{NAME}_eps")
    config = dict(n=a.n, seeds=a.seeds, chosen=CHOSEN, eps=EPS, scene=SCENE)
    cases = load_partial(part, config)
    for eps in EPS:
        for seed in a.seeds:
            key = f"{eps:g}/{seed}"
            if key in cases:
                continue
            et, msgs = measure(a.n, seed, eps)
            cases[key] = dict(row_of(et, msgs), eps=eps, seed=seed)
            r = cases[key]
            print(f"eps={eps:g} seed {seed}: G={r['G']:.4f} Ko={r['Ko']:+.4f}+-{r['Ko_err']:.4f}"
                  f" Ko/G={r['Ko_over_G']:+.3f} Omega={r['Omega']:+.3e} linear={r['linear']}"
                  f" ({r['wall']:.0f} s)", flush=True)
            write_atomic(dict(config=config, cases=cases), part)
    summary = {}
    for eps in EPS:
        rs = [cases[f"{eps:g}/{s}"] for s in a.seeds]
        row = {}
        for k in ("G", "Ko", "Ko_over_G", "Omega"):
            v = np.array([r[k] for r in rs], float)
            row[k] = float(v.mean())
            row[k + "_err"] = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else np.nan
        row["linear"] = [r["linear"] for r in rs]
        summary[f"{eps:g}"] = row
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    for axi, k in zip(ax, ("Ko", "G", "Omega")):
        axi.errorbar(EPS, [summary[f"{e:g}"][k] for e in EPS],
                     yerr=[summary[f"{e:g}"][k + "_err"] for e in EPS], fmt="o-")
        axi.set_xlabel("$\\epsilon$")
        axi.set_ylabel(k)
        axi.axhline(0, color="0.7", lw=0.8)
    mu = 1.0
    ax[0].plot(EPS, [mu * (1 - e) * summary[f"{e:g}"]["G"] for e in EPS], "k:",
               label="$\\mu(1-\\epsilon)G$ (Fig. 3d heuristic)")
    ax[0].legend(fontsize=8)
    save_figure(fig, png)
    write_atomic(dict(config=config, summary=summary, cases=cases, wall_s=time.time() - t0),
                 js)
    os.remove(part)
    print(f"wrote {png} and {js} ({time.time() - t0:.0f} s)")
    for k, v in summary.items():
        print(k, v)


def main(argv=None):
    ap = parser(__doc__, NAME)
    ap.add_argument("--part", choices=("protocol", "tensor", "eps"), default="tensor")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    a = ap.parse_args(argv)
    if a.quick:
        a.n, a.seeds = 300, [1, 2]
        CHOSEN.update(relax=5, average=10, equilibrate=50)
        PROTOCOLS[:] = PROTOCOLS[:2]
        EPS_Q = (0.0, 0.6)
        globals()["EPS"] = EPS_Q
    t0 = time.time()
    {"protocol": part_protocol, "tensor": part_tensor, "eps": part_eps}[a.part](a, a.out, t0)


if __name__ == "__main__":
    main()
