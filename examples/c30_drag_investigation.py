"""C30 and rotational drag: what they are made of (docs/validation.md, "C30 and drag: what
they are made of").

Two SM claims: C30 (shear stress 2 per unit dilation) = 0.378 = 0.89 G where the SM calls
it "small" (not reproduced, Open discrepancies), and Ko unchanged at zeta = zeta_r = 100,
which holds with the rotational drag relative to the sheared medium (the default,
docs/model.md) and fails with the lab-frame drag (Ko/G = 0.06).  Controlled
experiments, one change at a time from the default scene (eps = 0.6, kt = 10,
phi = 0.92, gamma_d = 1e-3, T_d = 1, dt = 0.01; 4x4 lattice, which is N-independent):

  A. decomposition of C30 (and C23, C03) into normal- and tangential-force parts of the IK
     stress, per bond family, from every contact at every step of one cycle
     (``dyn.record_contacts``), unstrained and after one step of +-x;
  B. C30 and C03 (protocol, ``ElasticTensor``) against gamma_d, step size and sign, kt,
     lattice orientation, eps (mirror symmetry: C30 must be odd in eps), relax/average;
  C. rotational drag in both frames: Omega, Ko/G, G1, G2, A, tau0 and the cycle's sliding
     fractions per family against zeta_r, with zeta = 0 and zeta = zeta_r; also at kt = 100.

Prints markdown tables and writes figures/c30_drag_investigation.json (docs:
``--out docs/figures/c30_drag_investigation.json``).  ~45 s on 2 shared cores (measured 44 s):

    nice -n 5 python examples/c30_drag_investigation.py [--n 4] [--relax 10] [--average 10]
"""
import argparse
import time
import warnings

import numpy as np

from chiralgran import build
from chiralgran.calculator import ChiralGranular
from chiralgran.drives import OscillatoryShear
from chiralgran.dynamics import DrivenDynamics
from chiralgran.measure import ElasticTensor
from chiralgran.strain import stress_components

from _common import default_out, write_data

OUT = default_out("c30_drag_investigation", ".json")
BASE = dict(eps=0.6, kt=10.0, phi=0.92, mu=1.0, zeta=0.0, zeta_r=0.0, angle=0.0,
            amplitude=1e-3, rotational_drag="flow")


def scene(n, eps, kt, phi, mu, zeta, zeta_r, angle, rotational_drag="flow", **_):
    atoms = build.triangular_lattice(n, n, phi=phi, angle=angle)
    atoms.calc = ChiralGranular(kn=1.0, kt=kt, zeta_n=1.0, zeta_t=0.5, mu=mu, eps=eps,
                                zeta=zeta, zeta_r=zeta_r, rotational_drag=rotational_drag)
    return atoms


# ------------------------------------------------------------------ B: protocol tensor
def tensor(args, step=1e-6, levels=(1, 2, 3, 4), modes=(0, 1, 2, 3), relax=None,
           average=None, **over):
    p = dict(BASE, **over)
    et = ElasticTensor(amplitude=p["amplitude"], period=1.0, dt=0.01, step=step,
                       levels=levels, relax=args.relax if relax is None else relax,
                       average=args.average if average is None else average,
                       equilibrate=args.equilibrate, modes=modes)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        et.compute(scene(args.n, **p))
    C = et.C
    m = et.moduli
    return dict(params=p, step=step, levels=list(levels), C=C, Omega=et.Omega,
                tau0=float(et.prestress[1]), G=et.G if np.isfinite(m["G1"]) else np.nan,
                G1=m["G1"], G2=m["G2"], Ke=m["Ke"], Ko=m["Ko"], A=m["A"],
                Ko_over_G=et.Ko_over_G, linear=bool(et.linear), warnings=len(caught))


# ------------------------------------------------------------------ A: per-family forces
def family_of(d, angle0):
    """Bond family 0, 1, 2 = angle0 + 0, 60, 120 deg (mod 180) of bond vectors d (m, 2)."""
    th = np.degrees(np.arctan2(d[:, 1], d[:, 0])) - angle0
    return np.round((th % 180.0) / 60.0).astype(int) % 3


def record_cycle(dyn, angle0, nsp):
    """Cycle averages, per bond family, of the IK stress -(1/A) sum f_i (x) r_ij split into
    normal and tangential parts (as s0..s3), of <|fn|>, <ft> per contact and of the
    fractions of contact-steps sticking / sliding smooth / sliding rough."""
    dyn.record_contacts(True)
    acc = dict(sn=np.zeros((3, 2, 2)), st=np.zeros((3, 2, 2)), fn=np.zeros(3),
               ft=np.zeros(3), cnt=np.zeros(3), stick=np.zeros(3), smooth=np.zeros(3),
               rough=np.zeros(3))

    def obs():
        ii, jj, kk, ss, st, fn, ft = dyn.pair_history()
        on = fn != 0.0
        ii, jj, st, fn, ft = ii[on], jj[on], st[on], fn[on], ft[on]
        H = dyn.atoms.cell.array[:2, :2].T
        Hi = np.linalg.inv(H)
        d = dyn.atoms.positions[:, :2][ii] - dyn.atoms.positions[:, :2][jj]
        f = d @ Hi.T
        d = (f - np.round(f)) @ H.T
        r = np.linalg.norm(d, axis=1)
        nv = d / r[:, None]
        tv = np.column_stack([-nv[:, 1], nv[:, 0]])
        area = abs(np.linalg.det(H))
        fam = family_of(d, angle0)
        for k in range(3):
            s = fam == k
            acc["sn"][k] -= np.einsum("m,ma,mb->ab", fn[s], nv[s], d[s]) / area
            acc["st"][k] -= np.einsum("m,ma,mb->ab", ft[s], tv[s], d[s]) / area
            acc["fn"][k] += np.abs(fn[s]).sum()
            acc["ft"][k] += ft[s].sum()
            acc["cnt"][k] += s.sum()
            acc["stick"][k] += (st[s] == 1).sum()
            acc["rough"][k] += (st[s] == 2).sum()
            acc["smooth"][k] += (st[s] == 3).sum()

    dyn.attach(obs, interval=1)
    dyn.run(nsp)
    dyn.observers.pop()
    dyn.record_contacts(False)
    c = np.maximum(acc["cnt"], 1)
    return dict(s_normal=stress_components(acc["sn"] / nsp),      # (3 families, 4)
                s_tang=stress_components(acc["st"] / nsp),
                abs_fn=acc["fn"] / c, ft=acc["ft"] / c, stick=acc["stick"] / c,
                smooth=acc["smooth"] / c, rough=acc["rough"] / c,
                contacts_per_step=acc["cnt"] / nsp)


def equilibrated(args, **over):
    p = dict(BASE, **over)
    dyn = DrivenDynamics(scene(args.n, **p), 0.01, drive=OscillatoryShear(p["amplitude"], 1.0))
    dyn.run(args.equilibrate * 100)
    return dyn, dyn.get_state(), p


def decompose(args, modes=(0, 3), x=1e-6, relax=None, **over):
    """Per-unit-strain change of the family stresses for steps +x and -x of each mode."""
    dyn, S0, p = equilibrated(args, **over)
    relax = args.relax if relax is None else relax
    dyn.set_state(S0)
    dyn.run(relax * 100)
    base = record_cycle(dyn, p["angle"], 100)
    out = dict(params=p, x=x, base=base, modes={})
    for m in modes:
        for sgn in (+1, -1):
            dyn.set_state(S0)
            dyn.apply_strain(m, sgn * x)
            dyn.run(relax * 100)
            r = record_cycle(dyn, p["angle"], 100)
            d = {k: (r[k] - base[k]) / (sgn * x) for k in ("s_normal", "s_tang", "abs_fn", "ft")}
            d.update({k: r[k] for k in ("smooth", "rough", "stick")})
            out["modes"][f"{m}{'+' if sgn > 0 else '-'}"] = d
    return out


def fmt(v, p=4):
    return "nan" if not np.isfinite(v) else f"{v:+.{p}g}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4, help="lattice nx = ny (N-independent)")
    ap.add_argument("--equilibrate", type=int, default=100)
    ap.add_argument("--relax", type=int, default=10)
    ap.add_argument("--average", type=int, default=10)
    ap.add_argument("--out", default=OUT)
    args = ap.parse_args()
    t0 = time.time()
    data = dict(params={k: v for k, v in vars(args).items() if k != "out"}, base_scene=BASE)
    mu_e = BASE["mu"] * (1 - BASE["eps"])

    # ---------------------------------------------------------- A. decomposition
    print("## A. C30 by force type and bond family (one cycle, every contact, "
          "steps of +-1e-6, relax", args.relax, "T)")
    dec = {}
    for lab, over in (("angle 0", {}), ("angle 30", dict(angle=30.0)),
                      ("angle 0, zeta_r = 100 (flow frame)", dict(zeta_r=100.0))):
        dec[lab] = decompose(args, **over)
    data["decomposition"] = dec
    for lab, D in dec.items():
        a0 = D["params"]["angle"]
        b = D["base"]
        print(f"\n### {lab} (families at {a0:.0f} / {a0 + 60:.0f} / {a0 + 120:.0f} deg)")
        print("unstrained: <|fn|> =", np.array2string(b["abs_fn"], precision=5),
              " <ft> =", np.array2string(b["ft"], precision=3),
              " sliding smooth / rough =",
              " ".join(f"{s:.2f}/{r:.2f}" for s, r in zip(b["smooth"], b["rough"])))
        print("| step | family | d<|fn|>/de | d<ft>/de | -mu(1-eps) d<|fn|>/de | ds0 normal | "
              "ds2 normal | ds3 normal | ds2 tangential | ds3 tangential |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for key, d in D["modes"].items():
            for k in range(3):
                print(f"| e{key} | {a0 + 60 * k:.0f} | {d['abs_fn'][k]:+.4f} | {d['ft'][k]:+.4f} | "
                      f"{-mu_e * d['abs_fn'][k]:+.4f} | {d['s_normal'][k, 0]:+.4f} | "
                      f"{d['s_normal'][k, 2]:+.4f} | {d['s_normal'][k, 3]:+.4f} | "
                      f"{d['s_tang'][k, 2]:+.4f} | {d['s_tang'][k, 3]:+.4f} |")
            sn, st = d["s_normal"].sum(0), d["s_tang"].sum(0)
            m = int(key[0])
            print(f"| e{key} | sum | | {d['ft'].sum():+.2e} | | {sn[0]:+.4f} | {sn[2]:+.4f} | "
                  f"{sn[3]:+.4f} | {st[2]:+.4f} | {st[3]:+.4f} |")
        for m in (0, 3):
            tot = 0.5 * sum(D["modes"][f"{m}{s}"]["s_normal"].sum(0) +
                            D["modes"][f"{m}{s}"]["s_tang"].sum(0) for s in "+-")
            print(f"  column e{m} (mean of +-): s0 {tot[0]:+.4f}  s1 {tot[1]:+.2e}  "
                  f"s2 {tot[2]:+.4f}  s3 {tot[3]:+.4f}")
    a = build.lattice_spacing(0.92, 1.0)
    pred = 3 * a * a * mu_e / (4 * np.pi / 0.92)
    print(f"\nheuristic: sliding families d<ft> = -mu(1-eps) d<|fn|>, zero torque => the "
          f"non-oscillating family takes +2 mu(1-eps) d<|fn|>; C30 = -+(3/4)(a^2/A_disc) "
          f"kn mu(1-eps) = -+{pred:.4f} (angle 0 / 30)")
    data["C30_heuristic"] = pred

    # ---------------------------------------------------------- B. protocol scans
    print("\n## B. C30 and C03 from the protocol (ElasticTensor), one change at a time")
    rows = [("default (step 1e-6, levels 1..4)", {}, {})]
    for g in (1e-4, 3e-4, 1.5e-3, 2e-3, 3e-3):
        rows.append((f"gamma_d = {g:g}", dict(amplitude=g), {}))
    for s in (1e-7, 1e-5, 1e-4, 1e-3):
        rows.append((f"step {s:g}", {}, dict(step=s)))
    rows.append(("step -1e-6 (compression, levels -1..-4)", {}, dict(levels=(-1, -2, -3, -4))))
    rows.append(("step -1e-4 (compression)", {}, dict(step=1e-4, levels=(-1, -2, -3, -4))))
    rows.append(("alternate +1,-1,+2,-2 x 1e-6", {}, dict(levels=(1, -1, 2, -2))))
    rows.append(("alternate x 1e-4", {}, dict(step=1e-4, levels=(1, -1, 2, -2))))
    for kt in (30.0, 100.0):
        rows.append((f"kt = {kt:g}", dict(kt=kt), {}))
    rows.append(("angle 30", dict(angle=30.0), {}))
    rows.append(("angle 30, kt = 100", dict(angle=30.0, kt=100.0), {}))
    rows.append(("eps = -0.6", dict(eps=-0.6), {}))
    rows.append(("eps = 0 (passive)", dict(eps=0.0), {}))
    rows.append(("relax 50 / average 50", {}, dict(relax=50, average=50)))
    scan = []
    print("| change | Omega | G1 | G2 | Ko/G | C30 | C30/G | C03 | C20 | C02 | linear |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for lab, over, prot in rows:
        r = tensor(args, **prot, **over)
        r["label"] = lab
        scan.append(r)
        C = r["C"]
        print(f"| {lab} | {r['Omega']:+.3e} | {r['G1']:.4f} | {r['G2']:.4f} | {fmt(r['Ko_over_G'], 3)} | "
              f"{C[3, 0]:+.4f} | {C[3, 0] / r['G']:+.3f} | {C[0, 3]:+.1e} | {C[2, 0]:+.4f} | "
              f"{C[0, 2]:+.1e} | {'yes' if r['linear'] else 'no'} |")
    data["scan"] = scan

    # ---------------------------------------------------------- C. drag
    print("\n## C. rotational drag in the flow frame (default) and the lab frame, zeta = 0 "
          "vs zeta = zeta_r; sliding fractions per family (0 / 60 / 120 deg) in the unstrained "
          "cycle")
    drag = []
    print("| frame | kt | zeta_r | zeta | Omega | tau0 | N zeta_r Omega/(2A) | A | G1 | G2 | "
          "Ko/G | C30 | smooth sliding | rough sliding | stick |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    area_per = np.pi / 0.92
    for frame in ("flow", "lab"):
        for kt in (10.0, 100.0):
            zrs = (0.0, 1.0, 3.0, 10.0, 20.0, 25.0, 30.0, 100.0) if kt == 10.0 else \
                (0.0, 1.0, 3.0, 10.0, 30.0, 100.0)
            for zr in zrs:
                if frame == "lab" and zr == 0.0:
                    continue          # no drag: the frame does not matter
                both = kt == 10.0 and zr in (1.0, 3.0, 10.0, 30.0, 100.0)
                for z in ((0.0, zr) if both else (0.0,)):
                    r = tensor(args, kt=kt, zeta=z, zeta_r=zr, rotational_drag=frame)
                    dyn, S0, p = equilibrated(args, kt=kt, zeta=z, zeta_r=zr,
                                              rotational_drag=frame)
                    dyn.run(args.relax * 100)
                    cyc = record_cycle(dyn, 0.0, 100)
                    r.update(frame=frame, zeta=z, zeta_r=zr, kt=kt, cycle=cyc,
                             tau0_drag=zr * r["Omega"] / (2 * area_per))
                    drag.append(r)
                    print(f"| {frame} | {kt:g} | {zr:g} | {z:g} | {r['Omega']:+.3e} | {r['tau0']:+.2e} | "
                          f"{r['tau0_drag']:+.2e} | {r['A']:+.4f} | {r['G1']:.4f} | "
                          f"{r['G2']:.4f} | {r['Ko_over_G']:+.3f} | {r['C'][3, 0]:+.4f} | "
                          + " / ".join(f"{v:.2f}" for v in cyc["smooth"]) + " | "
                          + " / ".join(f"{v:.2f}" for v in cyc["rough"]) + " | "
                          + " / ".join(f"{v:.2f}" for v in cyc["stick"]) + " |", flush=True)
    data["drag"] = drag
    # longer relaxation at the two large drags (is the collapse a transient?)
    print("\nlonger protocol (relax 50 / average 50) at kt = 10, zeta = 0:")
    long = []
    for frame, zr in (("flow", 100.0), ("lab", 30.0), ("lab", 100.0)):
        r = tensor(args, zeta_r=zr, relax=50, average=50, rotational_drag=frame)
        r.update(zeta_r=zr, frame=frame)
        long.append(r)
        print(f"  {frame}, zeta_r = {zr:g}: Omega {r['Omega']:+.3e}, Ko/G {r['Ko_over_G']:+.3f}, "
              f"G1 {r['G1']:.4f}, G2 {r['G2']:.4f}, A {r['A']:+.4f}, tau0 {r['tau0']:+.2e}")
    data["drag_long"] = long
    write_data(args.out, data, t0, lead="\n")


if __name__ == "__main__":
    main()
