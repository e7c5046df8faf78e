"""SM "Measurement protocol and results" / "Torque density": the full 4x4 elastic tensor.

Three driven chiral systems (eps = 0.6, triangular lattice, phi = 0.92, kt = 10, the
default scene of docs/validation.md), all four basis strains e0..e3; what the paper
reports for each (docs/validation.md compares):

  (i)   gamma_d = 1e-3, no drag (SM Fig. constitutive_full_data): A = 0 and torque density
        tau0 = 0; C30 small but non-zero;
  (ii)  gamma_d = 1e-2 (SM Fig. constitutive_full-large_data): G1 != G2, Ke != 0, C20 and
        C30 comparable to the other entries;
  (iii) gamma_d = 1e-3 with substrate drag zeta = zeta_r = 100 (SM Fig.
        constitutive_full_zf): Ko unchanged, A < 0 and a negative torque-density prestress
        (paper: sigma_1 = -4.8e-4).  Rotational drag relative to the sheared medium
        (``rotational_drag="flow"``, the default, docs/model.md);
  (iii-lab) the same with the literal lab-frame drag -zeta_r theta_dot.

Also a sweep of zeta_r (0, 1, 3, 10, 30, 100) in both frames (zeta = 0, since translational
drag relative to the streaming velocity does nothing to a perfect lattice) on a small
lattice, and a check that the small lattice reproduces case (i) of the large one.  Prints
the tensors as markdown
tables, writes figures/sm_full_tensor.png and .json (docs: ``--out
docs/figures/sm_full_tensor.png``).  ~3.5 min on one core (measured 215 s):

    python examples/sm_full_tensor.py [--n 16] [--sweep-n 8]
"""
import sys
import time
import warnings

import numpy as np

from _common import default_out, figure_parser, pyplot, save_figure, write_results
from chiralgran.cli import DEFAULT_SCENE as S
from chiralgran.measure import ElasticTensor
from chiralgran.build import lattice_scene

OUT = default_out("sm_full_tensor")

CASES = (
    ("i", "gamma_d=1e-3", dict(amplitude=1e-3)),
    ("ii", "gamma_d=1e-2", dict(amplitude=1e-2)),
    ("iii", "gamma_d=1e-3, zeta=zeta_r=100", dict(amplitude=1e-3, zeta=100.0, zeta_r=100.0)),
    ("iii-lab", "as (iii), lab-frame rotational drag",
     dict(amplitude=1e-3, zeta=100.0, zeta_r=100.0, rotational_drag="lab")),
)
FRAMES = ("flow", "lab")
ZETA_R = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0)
ROWS = ("s0 pressure", "s1 torque", "s2 shear 1", "s3 shear 2")


def measure(n, amplitude=1e-3, zeta=0.0, zeta_r=0.0, eps=S["eps"], kt=S["kt"], phi=S["phi"],
            rotational_drag="flow"):
    atoms = lattice_scene(n, n, phi=phi, eps=eps, mu=S["mu"], kt=kt, zeta=zeta,
                          zeta_r=zeta_r, rotational_drag=rotational_drag)
    et = ElasticTensor(amplitude=amplitude, period=S["period"], dt=S["dt"], step=S["step"],
                       nsteps=S["nsteps"], relax=S["relax"], average=S["average"],
                       equilibrate=S["equilibrate"], progress=sys.stderr.isatty())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        et.compute(atoms)
    for w in caught:
        print("warning:", w.message)
    return et


def tensor_table(et):
    """Markdown table of C (rows stresses, columns strains) with the named entries."""
    C, E = et.C, et.C_err
    lines = ["| | e0 dilation | e1 rotation | e2 pure shear 1 | e3 pure shear 2 |",
             "|---|---|---|---|---|"]
    for i in range(4):
        lines.append(f"| {ROWS[i]} | " + " | ".join(
            f"{C[i, j]:+.4g}" + (f" ± {E[i, j]:.0e}" if E[i, j] > 1e-3 * abs(C[i, j]) else "")
            for j in range(4)) + " |")
    return "\n".join(lines)


def summary_line(et):
    m = et.moduli
    p = et.prestress
    return (f"G1 = {m['G1']:.4f}, G2 = {m['G2']:.4f}, Ke = {m['Ke']:+.4f}, "
            f"Ko = {m['Ko']:+.4f} (Ko/G = {et.Ko_over_G:+.3f}), A = {m['A']:+.3e}, "
            f"tau0 = {p[1]:+.3e}, p0 = {p[0]:+.4e}, Omega = {et.Omega:+.3e}, "
            f"linear = {et.linear}")


def figure(results, sweep, path):
    plt = pyplot()
    fig, axes = plt.subplots(1, 5, figsize=(21, 4.0))
    for ax, (key, label, et) in zip(axes, results):
        C = et.C
        lim = np.nanmax(np.abs(C))
        ax.imshow(C, cmap="RdBu_r", vmin=-lim, vmax=lim)
        for i in range(4):
            for j in range(4):
                ax.text(j, i, f"{C[i, j]:+.3g}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(4), ["e0", "e1", "e2", "e3"])
        ax.set_yticks(range(4), ["s0", "s1", "s2", "s3"])
        ax.set_title(f"({key}) {label}\nOmega={et.Omega:+.2e}, tau0={et.prestress[1]:+.2e}",
                     fontsize=9)
    ax = axes[4]
    for frame, ls in zip(FRAMES, ("-", "--")):
        rows = [r for r in sweep if r["frame"] == frame]
        if not rows:
            continue
        z = np.array([r["zeta_r"] for r in rows])
        zz = np.where(z > 0, z, 0.1)
        ax.plot(zz, [r["KoG"] for r in rows], "o" + ls, color="C0", label=f"Ko/G ({frame})")
        ax.plot(zz, [r["A"] for r in rows], "s" + ls, color="C1", label=f"A ({frame})")
        ax.plot(zz, [100 * r["tau0"] for r in rows], "^" + ls, color="C2",
                label=f"100 x tau0 ({frame})")
    ax.axhline(-100 * 4.8e-4, color="k", ls=":", lw=0.8, label="paper 100 x sigma_1")
    ax.set_xscale("log")
    ax.set_xlabel("zeta_r (0 plotted at 0.1)")
    ax.legend(fontsize=6)
    ax.set_title("rotational drag sweep: flow (solid) and lab (dashed) frame", fontsize=9)
    save_figure(fig, path)


def main():
    ap = figure_parser(__doc__, OUT, 16, "lattice nx = ny of cases i-iii")
    ap.add_argument("--sweep-n", type=int, default=8, help="lattice of the zeta_r sweep")
    ap.add_argument("--no-sweep", action="store_true", help="skip the zeta_r sweep")
    args = ap.parse_args()
    t0 = time.time()
    results, data = [], {}
    for key, label, kw in CASES:
        et = measure(args.n, **kw)
        results.append((key, label, et))
        data[key] = dict(label=label, **et.to_dict())
        print(f"== ({key}) {label}, {et.n_particles} discs, {et.wall_time:.0f} s")
        print(tensor_table(et))
        print(summary_line(et))
        print()
    sweep = []
    if not args.no_sweep:
        print(f"== zeta_r sweep ({args.sweep_n}x{args.sweep_n}, zeta = 0, gamma_d = 1e-3)")
        print("| frame | zeta_r | Omega | tau0 | N zeta_r Omega / (2 area) | A | Ko | Ko/G | G1 "
              "| G2 | Ke | C30 |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for frame in FRAMES:
            for zr in ZETA_R:
                if frame == "lab" and zr == 0:
                    continue             # no drag: the frame does not matter
                et = measure(args.sweep_n, zeta_r=zr, rotational_drag=frame)
                m = et.moduli
                area_per = np.pi / S["phi"]      # area per disc (R = 1)
                bal = zr * et.Omega / (2 * area_per)
                r = dict(frame=frame, zeta_r=zr, Omega=et.Omega, tau0=et.prestress[1],
                         torque_balance=bal, A=m["A"], Ko=m["Ko"], KoG=et.Ko_over_G,
                         G1=m["G1"], G2=m["G2"], Ke=m["Ke"], C=et.C)
                sweep.append(r)
                print(f"| {frame} | {zr:g} | {r['Omega']:+.3e} | {r['tau0']:+.3e} | "
                      f"{bal:+.3e} | {r['A']:+.4f} | {r['Ko']:+.4f} | {r['KoG']:+.3f} | "
                      f"{r['G1']:.4f} | {r['G2']:.4f} | {r['Ke']:+.4f} | {et.C[3, 0]:+.4f} |",
                      flush=True)
        small = sweep[0]["C"]
        big = results[0][2].C
        dev = float(np.nanmax(np.abs(small - big)))
        print(f"N check: max |C({args.sweep_n}x{args.sweep_n}) - C({args.n}x{args.n})| "
              f"= {dev:.2e} (case i)")
        data["N_check_max_abs_diff"] = dev
    data["zeta_r_sweep"] = sweep
    figure(results, sweep, args.out)
    write_results(args.out, data, t0)


if __name__ == "__main__":
    main()
