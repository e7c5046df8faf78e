"""Paper Fig. 1d and 2c: point-force response of the driven lattice against the odd Green's
function with the moduli measured on the same system.

A force F on one disc (every disc also gets -F/N, so the net force is zero; docs/model.md,
"Point-force response") of the default scene (16x16 triangular lattice, phi = 0.92, eps = 0.6,
gamma_d = 1e-3, T_d = 1).  The displacement is the time average over whole periods of the
loaded run minus that of the unloaded twin, mean removed.  Measured: the field (Fig. 1d),
the distribution of its angle u_phi to the force (Fig. 2c) with <u_phi> in the arctan and
the atan2 forms, linearity in F (F = 2.5e-4, 5e-4, 1e-3 and a force along y), the eps = 0
control (F = 1e-4; its locked contacts slide near the load at 1e-3) and the eps = -0.6
mirror.  Predicted: the periodic solution (the simulation's cell,
k = 0 removed) with the isotropic (B, G, Ko) and with the full 4x4 C, both measured with
``ElasticTensor`` on the same lattice, and the SM's infinite-medium box average.  Whole
fields are compared by the relative L2 error over all discs (and without the loaded disc,
whose own displacement depends on the cut-off of the continuum).  ~3 min on one core:

    python examples/fig1d_point_force.py --out docs/figures [--n 16]
"""
import argparse
import os
import time

import numpy as np

import chiralgran as cg
from chiralgran import theory as th
from chiralgran.response import PointForceResponse
from chiralgran.results import write_json

NAME = "fig1d_point_force"
PROTOCOL = {"step": 1e-6, "nsteps": 4, "relax": 200, "average": 100}   # the moduli scene's
EQUILIBRATE = 500        # the passive lattice locks after ~450 periods (docs/validation.md)


def mirror_index(pos, cell):
    """Index of the disc at (x, -y) for every disc (positions relative to the loaded one)."""
    L = np.array(cell)
    m = pos * np.array([1.0, -1.0])
    d = m[:, None, :] - pos[None, :, :]
    d -= np.round(d / L) * L
    return np.argmin((d ** 2).sum(-1), axis=1)


def mirror_residual(u, v, idx):
    """||v - M u(M r)|| / ||u||, M = diag(1, -1): 0 if v is the mirror image of u."""
    mu = u[idx] * np.array([1.0, -1.0])
    return float(np.linalg.norm(v - mu) / np.linalg.norm(u))


def predictions(resp, C, cell, shape):
    """(N, 2) periodic predictions at the discs for a 4x4 C."""
    ux, uy = th.periodic_displacement(resp.positions, cell, resp.force, C, shape)
    return np.column_stack([ux, uy])


def field_stats(u, p, force):
    return {"rel_l2_all": th.relative_l2(u, p),
            "rel_l2_without_loaded": th.relative_l2(u[1:], p[1:]),
                "uphi_arctan": th.mean_rotation_angle(p[:, 0], p[:, 1], force),
                "uphi_atan2": th.mean_rotation_angle(p[:, 0], p[:, 1], force, "atan2")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figures", help="output folder (PNG and JSON)")
    ap.add_argument("--n", type=int, default=16, help="lattice nx = ny")
    ap.add_argument("--force", type=float, default=1e-3, help="largest |F|")
    ap.add_argument("--average", type=int, default=100, help="periods averaged")
    args = ap.parse_args()
    t0 = time.time()
    n, F = args.n, args.force
    out = {"n": n, "force": F, "equilibrate": EQUILIBRATE, "average": args.average,
           "protocol": PROTOCOL}
    tensors = {}
    for eps in (0.6, 0.0):
        et = cg.measure.ElasticTensor(equilibrate=EQUILIBRATE, **PROTOCOL).compute(
            cg.build.lattice_scene(n, n, eps=eps))
        m = dict(et.moduli, G=et.G)
        tensors[eps] = et
        out[f"moduli_eps{eps:g}"] = {"C": et.C, "C_err": et.C_err, "B": m["B"], "G": m["G"],
                                     "Ko": m["Ko"],
                                         "A": m["A"], "Omega": et.Omega}
        print(f"eps={eps}: B={m['B']:.4f} G={m['G']:.4f} Ko={m['Ko']:.4f} "
              f"C20={et.C[2, 0]:.4f} C30={et.C[3, 0]:.4f}")

    def respond(eps, force):
        r = PointForceResponse(force=force, equilibrate=EQUILIBRATE, average=args.average)
        return r.compute(cg.build.lattice_scene(n, n, eps=eps))

    runs = {}
    for eps, force in [(0.6, (F, 0.0)), (0.6, (F / 2, 0.0)), (0.6, (F / 4, 0.0)),
                       (0.6, (0.0, F)), (0.0, (F / 10, 0.0)), (0.0, (F, 0.0)),
                       (-0.6, (F, 0.0))]:
        runs[(eps, force)] = respond(eps, force)
    main_run = runs[(0.6, (F, 0.0))]
    cell = (main_run.cell[0, 0], main_run.cell[1, 1])
    shape = (2 * n, 2 * n)
    out["cell"], out["grid"] = cell, shape
    a = cg.build.lattice_spacing(0.92)
    res = {}
    for (eps, force), r in runs.items():
        et = tensors[0.0 if eps == 0.0 else 0.6]
        C = np.array(et.C)
        if eps < 0:   # the mirror image y -> -y: e1, e3, s1, s3 change sign (C30, Ko do)
            p = np.array([1.0, -1.0, 1.0, -1.0])
            C = C * np.outer(p, p)
        m = {"B": C[0, 0], "G": 0.5 * (C[2, 2] + C[3, 3]), "Ko": 0.5 * (C[2, 3] - C[3, 2])}
        u = r.displacement
        iso = predictions(r, th.isotropic_tensor(m["B"], m["G"], m["Ko"]), cell, shape)
        full = predictions(r, C, cell, shape)
        key = f"eps={eps:g} F=({force[0]:g},{force[1]:g})"
        res[key] = {
            "eps": eps, "force": force, "max_u": float(np.abs(u).max()), "drift": r.drift,
            "uphi_arctan": r.mean_angle(), "uphi_atan2": r.mean_angle("atan2"),
            "loaded_disc": u[0], "isotropic": field_stats(u, iso, force),
            "full": field_stats(u, full, force),
            "box_closed_form": {
                "arctan": th.box_mean_rotation(m["B"], m["G"], m["Ko"], cell, a=a, force=force),
                "atan2": th.box_mean_rotation(m["B"], m["G"], m["Ko"], cell, a=a, force=force,
                                           form="atan2")},
            "wall_time": r.wall_time}
        print(f"{key}: <u_phi> {r.mean_angle():+.4f} (atan2 {r.mean_angle('atan2'):+.4f}); "
              f"iso {res[key]['isotropic']['uphi_arctan']:+.4f} L2 "
              f"{res[key]['isotropic']['rel_l2_without_loaded']:.3f}; full "
              f"{res[key]['full']['uphi_arctan']:+.4f} L2 "
              f"{res[key]['full']['rel_l2_without_loaded']:.3f}")
    out["runs"] = res
    # linearity and symmetry
    u1 = main_run.displacement / F
    out["linearity"] = {f"F={f:g}": th.relative_l2(u1, runs[(0.6, (f, 0.0))].displacement / f)
                        for f in (F / 2, F / 4)}
    # the passive lattice is locked: F slides its contacts near the load (not linear)
    out["linearity_passive"] = {f"F={F:g} vs F={F / 10:g}": th.relative_l2(
        runs[(0.0, (F / 10, 0.0))].displacement / (F / 10), runs[(0.0, (F, 0.0))].displacement / F)}
    idx = mirror_index(main_run.positions, cell)
    u0 = runs[(0.0, (F / 10, 0.0))].displacement
    ud = main_run.displacement
    out["mirror"] = {"passive_self": mirror_residual(u0, u0, idx),
                     "driven_self": mirror_residual(ud, ud, idx),
                     "eps_minus_vs_mirror": mirror_residual(
                         ud, runs[(-0.6, (F, 0.0))].displacement, idx)}
    print("linearity", out["linearity"], out["linearity_passive"], "mirror", out["mirror"])
    os.makedirs(args.out, exist_ok=True)
    plot(os.path.join(args.out, NAME + ".png"), main_run, runs[(0.0, (F / 10, 0.0))], tensors, cell,
         shape, res)
    out["wall_s"] = time.time() - t0
    write_json(out, os.path.join(args.out, NAME + ".json"))
    print(f"wrote {args.out}/{NAME}.png and .json ({out['wall_s']:.0f} s)")


def plot(path, run, passive, tensors, cell, shape, res):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    C = np.array(tensors[0.6].C)
    full = predictions(run, C, cell, shape)
    m = dict(tensors[0.6].moduli, G=tensors[0.6].G)
    iso = predictions(run, th.isotropic_tensor(m["B"], m["G"], m["Ko"]), cell, shape)
    u, p = run.displacement, run.positions
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.8))
    # arrows: direction of u, length |u|^(1/3) (the far field is ~100x smaller)
    mag = np.linalg.norm(u, axis=1)
    s = 0.9 * cg.build.lattice_spacing(0.92) * (mag / mag.max()) ** (1 / 3) / mag
    q = ax[0].quiver(p[:, 0], p[:, 1], u[:, 0] * s, u[:, 1] * s, run.angles(), cmap="coolwarm",
                     angles="xy", scale_units="xy", scale=1, clim=(-np.pi / 2, np.pi / 2),
                     width=0.004)
    ax[0].plot(0, 0, "r*", ms=10)
    fig.colorbar(q, ax=ax[0], label="u_phi (rad, arctan)")
    ax[0].set_aspect("equal")
    ax[0].set_title("(1d) driven eps = 0.6, F along +x (red star)\n"
                    "arrow length ~ |u|^(1/3)")
    bins = np.linspace(-np.pi / 2, np.pi / 2, 37)
    for r, lab, c in ((run, "driven eps = 0.6", "C0"), (passive, "passive eps = 0 (F/10)", "0.5")):
        ang = r.angles()
        ax[1].hist(ang, bins=bins, histtype="step", color=c, label=lab, lw=1.5)
        ax[1].axvline(np.nanmean(ang), color=c, ls="-")
    key = next(k for k in res if k.startswith("eps=0.6 F=(") and k.endswith(",0)"))
    ax[1].axvline(res[key]["full"]["uphi_arctan"], color="C3", ls="--", label="full C (periodic)")
    ax[1].axvline(res[key]["isotropic"]["uphi_arctan"], color="C2", ls=":",
                  label="isotropic B, G, Ko (periodic)")
    ax[1].axvline(res[key]["box_closed_form"]["arctan"], color="C1", ls="-.",
                  label="SM: infinite medium, box average")
    ax[1].set_xlabel("u_phi (rad)")
    ax[1].set_ylabel("discs")
    ax[1].legend(fontsize=8)
    ax[1].set_title("(2c) u_phi; vertical lines: averages")
    for pred, lab, c in ((full, "full C", "C3"), (iso, "isotropic", "C2")):
        ax[2].plot(u[1:].ravel(), pred[1:].ravel(), ".", color=c, ms=3,
                   label=f"{lab}: rel. L2 {th.relative_l2(u[1:], pred[1:]):.2f}")
    lim = np.abs(u[1:]).max() * 1.1
    ax[2].plot([-lim, lim], [-lim, lim], "k-", lw=0.5)
    ax[2].set_xlabel("measured u_x, u_y (all discs but the loaded one)")
    ax[2].set_ylabel("predicted")
    ax[2].legend(fontsize=8)
    ax[2].set_title("whole field")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
