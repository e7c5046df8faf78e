"""SM "Effective interactions": normal and tangential forces on one disc from its six
neighbours over a single drive cycle (SM Fig. "Normal and tangential forces ... over a
single cycle", (a)-(c)).

Driven chiral triangular lattice (eps = 0.6, phi = 0.92, kt = 10, gamma_d = 1e-3, T_d = 1,
the default scene).  After ``--equilibrate`` periods the state is stored; then for (a) no
deformation, (b) isotropic compression e0 = -strain and (c) pure shear e3 = +strain the
state is restored, the step strain applied (history kept), the lattice relaxed
``--relax`` periods and one period recorded at every time step from the per-pair forces
(``dyn.record_contacts``, ``dyn.pair_history()``).  The tangential panels carry the sliding
thresholds -mu(1-eps)|f_n| (smooth sense, dashed) and +mu(1+eps)|f_n| (rough sense,
dash-dotted); ft is the component along t = z x n, n pointing from the neighbour to the
centre (the same scalar as in the pair list), and a contact slides in the smooth sense
exactly when ft = -mu(1-eps)|fn| (sense = sign of the trial force, docs/model.md).  So the
paper's effective tangential force under pure shear, mu(1-eps) Delta<|fn|> in magnitude,
reads -mu(1-eps) Delta<|fn|> here.

Printed: the mean normal force per contact of the undeformed lattice (paper ~1.4e-2) and
kn (2R - a); per neighbour the cycle-averaged fn, ft and sliding fractions; the changes
under each strain, with the paper's effective tangential force mu(1-eps) Delta<|fn|> for
comparison; and the stress of the cycle-averaged forces split into normal and tangential
parts.  Writes figures/forces_one_cycle.png and .json (docs: ``--out
docs/figures/forces_one_cycle.png``).  ~5 s (measured 3 s):

    python examples/forces_one_cycle.py [--strain 1e-3] [--relax 50]
"""
import argparse
import os
import time

import numpy as np

import chiralgran as cg
from chiralgran.build import lattice_spacing
from chiralgran.build import lattice_scene
from chiralgran.results import write_json

from _common import default_out

OUT = default_out("forces_one_cycle")
CASES = (("a", "no deformation", None), ("b", "isotropic compression e0", 0),
         ("c", "pure shear e3", 3))


def record_cycle(dyn, centre, nsp):
    """One period at every step: per neighbour (by particle index) fn, ft, state and the
    bond vector r_c - r_j; plus the mean |fn| over all contacts of the lattice."""
    dyn.record_contacts(True)
    rec = dict(t=[], nb={}, all_fn=[])

    def obs():
        ii, jj, kk, ss, st, fn, ft = dyn.pair_history()
        on = fn != 0.0
        rec["t"].append(dyn.time)
        rec["all_fn"].append(np.abs(fn[on]).mean() if on.any() else 0.0)
        H = dyn.atoms.cell.array[:2, :2].T
        Hinv = np.linalg.inv(H)
        sel = np.nonzero(on & ((ii == centre) | (jj == centre)))[0]
        for k in sel:
            j = int(jj[k] if ii[k] == centre else ii[k])
            pos = dyn.atoms.positions[:, :2]
            d = pos[centre] - pos[j]          # r_c - r_j, minimum image
            f = d @ Hinv.T
            d = (f - np.round(f)) @ H.T
            rec["nb"].setdefault(j, []).append((dyn.time, fn[k], ft[k], int(st[k]), d[0], d[1]))

    dyn.attach(obs, interval=1)
    dyn.run(nsp)
    dyn.observers.pop()
    dyn.record_contacts(False)
    t = np.array(rec["t"])
    nbs = {}
    for j, rows in rec["nb"].items():
        a = np.array(rows)
        # fill open steps (contact missing) with zeros so every neighbour has len(t) rows
        full = np.zeros((len(t), 6))
        full[:, 0] = t
        idx = np.searchsorted(t, a[:, 0])
        full[idx] = a
        full[:, 3] = np.where(np.isin(np.arange(len(t)), idx), full[:, 3], 0)
        nbs[j] = full
    return t, nbs, float(np.mean(rec["all_fn"]))


def neighbour_angles(nbs):
    """Angle (deg) of the bond from the centre to each neighbour, averaged over the cycle."""
    out = {}
    for j, a in nbs.items():
        d = -a[:, 4:6].mean(0)                # r_j - r_c
        out[j] = float(np.degrees(np.arctan2(d[1], d[0])) % 360)
    return out


def cycle_stats(nbs, mu, eps):
    st = {}
    for j, a in nbs.items():
        fn, ft, s = a[:, 1], a[:, 2], a[:, 3]
        st[j] = dict(fn=float(fn.mean()), abs_fn=float(np.abs(fn).mean()), ft=float(ft.mean()),
                     ft_min=float(ft.min()), ft_max=float(ft.max()),
                     smooth=float((s == 3).mean()), rough=float((s == 2).mean()),
                     open=float((fn == 0).mean()))
        # threshold reading: a sliding contact has ft = -mu(1-eps)|fn| (smooth sense, state
        # 3) or ft = +mu(1+eps)|fn| (rough, state 2); smooth_pos counts smooth-sense caps
        # with ft > 0 (a force capped along the slip velocity: impossible with the
        # trial-force sense rule, once per cycle with the old velocity rule)
        sm, ro = s == 3, s == 2
        st[j]["smooth_pos"] = float((sm & (ft > 0)).mean())
        st[j]["smooth_check"] = float(np.abs(ft[sm] + mu * (1 - eps) *
                                             np.abs(fn[sm])).max()) if sm.any() else 0.0
        st[j]["rough_check"] = float(np.abs(ft[ro] - mu * (1 + eps) *
                                            np.abs(fn[ro])).max()) if ro.any() else 0.0
    return st


def particle_stress(nbs, area_per):
    """Cycle average of the IK stress of the centre's contacts, -(1/(2 A/N)) sum_j f r,
    split into normal and tangential parts, as (s0, s1, s2, s3)."""
    out = {}
    for part in ("normal", "tangential"):
        S = np.zeros((2, 2))
        for a in nbs.values():
            r = a[:, 4:6]
            d = np.linalg.norm(r, axis=1)
            d = np.where(d > 0, d, 1.0)
            n = r / d[:, None]
            t = np.column_stack([-n[:, 1], n[:, 0]])
            f = (a[:, 1:2] * n) if part == "normal" else (a[:, 2:3] * t)
            S += np.einsum("ka,kb->ab", f, r) / len(a)
        out[part] = cg.strain.stress_components(-S / (2 * area_per))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=OUT, help="PNG path (JSON written next to it)")
    ap.add_argument("--n", type=int, default=8, help="lattice nx = ny")
    ap.add_argument("--eps", type=float, default=0.6)
    ap.add_argument("--kt", type=float, default=10.0)
    ap.add_argument("--phi", type=float, default=0.92)
    ap.add_argument("--strain", type=float, default=1e-3, help="magnitude of e0 and e3")
    ap.add_argument("--equilibrate", type=int, default=200)
    ap.add_argument("--relax", type=int, default=50, help="periods after the strain")
    ap.add_argument("--centre", type=int, default=0, help="index of the centre disc")
    args = ap.parse_args()
    t0 = time.time()
    mu, eps, kn, R = 1.0, args.eps, 1.0, 1.0
    atoms = lattice_scene(args.n, args.n, phi=args.phi, eps=eps, kt=args.kt)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0))
    nsp = 100
    dyn.run(args.equilibrate * nsp)
    S0 = dyn.get_state()
    area_per = np.pi * R**2 / args.phi
    a0 = lattice_spacing(args.phi, R)
    f_affine = kn * (2 * R - a0)
    data = dict(params={k: v for k, v in vars(args).items() if k != "out"},
                kn_2R_minus_a=f_affine, cases={})
    res = {}
    for key, label, mode in CASES:
        dyn.set_state(S0)
        if mode is not None:
            dyn.apply_strain(mode, -args.strain if mode == 0 else args.strain)
        dyn.run(args.relax * nsp)
        t, nbs, mean_fn = record_cycle(dyn, args.centre, nsp)
        ang = neighbour_angles(nbs)
        stats = cycle_stats(nbs, mu, eps)
        sig = particle_stress(nbs, area_per)
        res[key] = dict(t=t, nbs=nbs, ang=ang, stats=stats, mean_fn=mean_fn, sig=sig)
        data["cases"][key] = dict(
            label=label, mode=mode, mean_abs_fn_per_contact=mean_fn,
            neighbours={str(j): dict(angle=ang[j], **stats[j]) for j in nbs},
            sum_mean_ft=float(sum(s["ft"] for s in stats.values())),
            stress_normal=sig["normal"], stress_tangential=sig["tangential"],
            series={str(j): dict(angle=ang[j], t=a[:, 0], fn=a[:, 1], ft=a[:, 2],
                                 state=a[:, 3]) for j, a in nbs.items()
                    if ang[j] < 180 - 1e-6})       # the opposite three are identical
    # ------------------------------------------------------------------ report
    base = res["a"]
    print(f"mean |f_n| per contact, undeformed, cycle average: {base['mean_fn']:.5f} "
          f"(paper ~1.4e-2; kn (2R - a) = {f_affine:.5f})")
    order = sorted(base["ang"], key=lambda j: base["ang"][j])
    for key, label, mode in CASES:
        r = res[key]
        print(f"== ({key}) {label}" + ("" if mode is None else
                                       f", strain {(-1 if mode == 0 else 1) * args.strain:+g}"))
        print("| neighbour angle | <fn> | <ft> | ft range | sliding smooth (with ft > 0) | "
              "sliding rough | open | D<|fn|> | D<ft> | -mu(1-eps) D<|fn|> |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for j in order:
            s, b = r["stats"][j], base["stats"][j]
            dfn, dft = s["abs_fn"] - b["abs_fn"], s["ft"] - b["ft"]
            print(f"| {base['ang'][j]:.0f} | {s['fn']:.5f} | {s['ft']:+.5f} | "
                  f"[{s['ft_min']:+.4f}, {s['ft_max']:+.4f}] | {s['smooth']:.2f} "
                  f"({s['smooth_pos']:.2f}) | "
                  f"{s['rough']:.2f} | {s['open']:.2f} | {dfn:+.2e} | {dft:+.2e} | "
                  f"{-mu * (1 - eps) * dfn:+.2e} |")
        chk = max(max(s["smooth_check"], s["rough_check"]) for s in r["stats"].values())
        tot = sum(s["ft"] for s in r["stats"].values())
        print(f"sum over neighbours of <ft> = {tot:+.3e} (torque on the centre "
              f"{-0.5 * a0 * tot:+.3e}); threshold check max|ft -+ mu(1-+eps)|fn|| when sliding "
              f"= {chk:.1e}")
        sn, st_ = r["sig"]["normal"], r["sig"]["tangential"]
        print(f"stress of the cycle-averaged forces (s0, s1, s2, s3): normal "
              f"{np.array2string(sn, precision=4)}, tangential "
              f"{np.array2string(st_, precision=4)}")
        if mode is not None:
            x = (-1 if mode == 0 else 1) * args.strain
            dn = (sn - base["sig"]["normal"]) / x
            dt_ = (st_ - base["sig"]["tangential"]) / x
            print(f"  per unit strain: normal part {np.array2string(dn, precision=4)}, "
                  f"tangential part {np.array2string(dt_, precision=4)}")
            if mode == 3:
                print(f"  => G from the normal forces = {dn[3]:.4f} (+ tangential "
                      f"{dt_[3]:+.4f}); C23 from the tangential forces = {dt_[2]:+.4f}, from "
                      f"the normal forces = {dn[2]:+.4f}; tangential C23 / normal C33 = "
                      f"{dt_[2] / dn[3]:+.3f} vs mu(1-eps) = {mu * (1 - eps):.2f}")
            data["cases"][key]["dstress_normal_per_strain"] = dn
            data["cases"][key]["dstress_tangential_per_strain"] = dt_
    # opposite neighbours are equivalent (Bravais lattice): check
    opp = []
    for j in order:
        k = min(order, key=lambda m: abs(((base["ang"][m] - base["ang"][j] - 180) + 180) % 360
                                          - 180))
        opp.append(np.abs(base["nbs"][j][:, 1:3] - base["nbs"][k][:, 1:3]).max())
    print(f"opposite neighbours identical to {max(opp):.1e}")
    data["opposite_max_diff"] = float(max(opp))
    figure(res, order, mu, eps, args, f_affine, args.out)
    data["mean_abs_fn_undeformed"] = base["mean_fn"]
    js = os.path.splitext(args.out)[0] + ".json"
    os.makedirs(os.path.dirname(os.path.abspath(js)), exist_ok=True)
    write_json(data, js)
    print(f"wrote {args.out} and {js} ({time.time() - t0:.0f} s)")


def figure(res, order, mu, eps, args, f_affine, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.2), sharex=True)
    base = res["a"]
    three = [j for j in order if base["ang"][j] < 180 - 1e-6][:3]
    colors = ("C0", "C2", "C1")
    for col, (key, label, mode) in enumerate(CASES):
        r = res[key]
        t0 = r["t"][0]
        for j, c in zip(three, colors):
            a = r["nbs"][j]
            tt = (a[:, 0] - t0) / 1.0
            fn = np.abs(a[:, 1])
            axes[0, col].plot(tt, fn, color=c, label=f"neighbour at {base['ang'][j]:.0f} deg")
            axes[1, col].plot(tt, a[:, 2], color=c)
            axes[1, col].plot(tt, -mu * (1 - eps) * fn, "--", color=c, lw=0.8)
            axes[1, col].plot(tt, mu * (1 + eps) * fn, "-.", color=c, lw=0.6)
        axes[0, col].axhline(f_affine, color="grey", ls=":", lw=0.8)
        axes[0, col].set_title(f"({key}) {label}" + ("" if mode is None else
                               f" {(-1 if mode == 0 else 1) * args.strain:+g}"), fontsize=9)
        axes[1, col].set_xlabel("t / T_d (one cycle)")
    axes[0, 0].set_ylabel("|f_n|")
    axes[1, 0].set_ylabel("f_t  (dashed -mu(1-eps)|fn|, dash-dot +mu(1+eps)|fn|)",
                          fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
