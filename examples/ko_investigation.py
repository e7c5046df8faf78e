"""Why did Ko/G fall below the paper's 0.4?  Controlled experiments on the driven lattice.

The chiral sense of the sliding threshold is a model choice that the paper states two ways
(main text: the direction of the force; SM: the sign of v_ij x r_ij).  The library default
is the trial-force rule (``ChiralGranular(sense="force")``); the SM's velocity rule is
``sense="velocity"``, and two more variants of docs/validation.md ("Why Ko/G differs from
0.4") are ``sense="centre-velocity"`` and ``truncation="spring"`` (docs/model.md, "Chiral
sense").  ``--sense`` and ``--truncation`` apply to every row.

Scene (paper, Fig. 2b): triangular lattice, phi = 0.92, kn = 1, zeta_n = 1, zeta_t = 0.5,
mu = 1, eps = 0.6, SLLOD oscillatory shear gamma_d = 1e-3, T_d = 1, dt = 0.01.
A perfect driven lattice reaches an exactly periodic state, so a 4x4 lattice gives the
same moduli as 8x8 and 16x16 (docs/validation.md); 4x4 is used for speed.

Each row changes ONE thing:

* base                the default protocol
* affine-history      (a) the step strain also loads the tangential springs affinely,
                      s += ((F - I) r_ij) . t for every closed contact (instead of keeping
                      s unchanged, as LAMMPS displace_atoms does)
* angle=30            (d) lattice rotated, one bond family along y
* verlet-predicted    (e) second-order scheme;   dt=0.005  (e) half time step

For every row: the elastic-tensor protocol (`ElasticTensor`, modes e2 and e3, 4 steps of
1e-6, relax 20 T, average 20 T) gives G1, G2, Ko, Omega; a second route (SM "Effective
interactions") records every contact at every time step over one drive period, before
and after an e3 / e2 step, and gives

* the fraction of the cycle each contact sticks / slides smooth (mu(1-eps)) / rough;
* the cycle-averaged tangential force change per bond family, compared with
  mu(1-eps) times the change of the cycle-averaged |f_n| (SM Eq. ft_eff);
* the split of every modulus into its normal-force and tangential-force part of the
  IK stress.  Ko comes only from the tangential forces; the heuristic Ko = mu(1-eps) G
  holds iff d<f_t> = mu(1-eps) d<|f_n|> on every bond AND G is all normal-force.

Usage (every row of the table in docs/validation.md; ~30 s per command on 2 cores):
    python examples/ko_investigation.py                     # trial-force rule (default)
    python examples/ko_investigation.py --sense velocity --label "velocity rule"
    python examples/ko_investigation.py --sense centre-velocity --rows base --label "(c)"
    python examples/ko_investigation.py --sense velocity --truncation spring --rows base \
        --label "(g)"
"""
import argparse
import json
import warnings

import numpy as np

from chiralgran import build
from chiralgran.calculator import ChiralGranular
from chiralgran.drives import OscillatoryShear
from chiralgran.dynamics import DrivenDynamics
from chiralgran.cell import Cell
from chiralgran.measure import ElasticTensor

MU, EPS, PHI = 1.0, 0.6, 0.92
ROWS = {
    "base": {},
    "affine-history": {"history": "affine"},
    "affine-history-stick": {"history": "affine-stick"},
    "angle=30": {"angle": 30},
    "verlet-predicted": {"scheme": "verlet-predicted"},
    "dt=0.005": {"dt": 0.005},
}


#: the contact-law variant of every row (set from --sense / --truncation)
LAW = dict(sense="force", truncation="total")


def scene(n, kt, angle=0.0, eps=EPS):
    atoms = build.triangular_lattice(n, n, phi=PHI, angle=angle)
    atoms.calc = ChiralGranular(kn=1.0, kt=kt, zeta_n=1.0, zeta_t=0.5, mu=MU, eps=eps, **LAW)
    return atoms


def _rij(dyn, ii, jj):
    """Minimum-image r_i - r_j of the listed pairs."""
    pos = dyn.atoms.positions[:, :2]
    return Cell.from_atoms(dyn.atoms).minimum_image(pos[ii] - pos[jj])


def strain_step(dyn, mode, mag, history="keep"):
    """apply_strain, optionally followed by the affine load of the tangential springs."""
    if history == "keep":
        return dyn.apply_strain(mode, mag)
    ii, jj, kk, ss, st, _, _ = dyn.pair_history()
    r = _rij(dyn, ii, jj)
    F = dyn.apply_strain(mode, mag)
    i2, j2, _, ss2, st2, _, _ = dyn.pair_history()
    assert np.array_equal(ii, i2) and np.array_equal(jj, j2), "list rebuilt by the step"
    d = np.linalg.norm(r, axis=1)
    t = np.stack([-r[:, 1], r[:, 0]], 1) / d[:, None]
    ds = np.einsum("ka,ka->k", r @ (F - np.eye(2)).T, t)
    on = st != 0 if history == "affine" else st == 1
    s = ss + np.where(on, ds, 0.0)
    state = dyn.get_state()
    state["pair_s"] = s
    dyn.set_state(state, recompute_forces=True)
    return F


class StepET(ElasticTensor):
    """ElasticTensor whose step strain may load the tangential history affinely."""

    def __init__(self, history="keep", **kw):
        super().__init__(**kw)
        self.history = history

    def _apply_step(self, dyn, mode, magnitude):
        return strain_step(dyn, mode, magnitude, self.history)


# ------------------------------------------------------------------ second route
def record_period(dyn, nsp):
    """Per-step contact data over one period: fn, ft, state (nsp, npairs), bond family
    (npairs,), and the normal / tangential parts of the IK stress (period averages, 2x2)."""
    dyn.record_contacts(True)
    FN, FT, ST = [], [], []
    sig_n = np.zeros((2, 2))
    sig_t = np.zeros((2, 2))
    for _ in range(nsp):
        dyn.run(1)
        ii, jj, kk, ss, st, fn, ft = dyn.pair_history()
        r = _rij(dyn, ii, jj)
        d = np.linalg.norm(r, axis=1)
        nh = r / d[:, None]
        th = np.stack([-nh[:, 1], nh[:, 0]], 1)
        area = abs(np.linalg.det(dyn.atoms.cell.array[:2, :2]))
        sig_n -= np.einsum("k,ka,kb->ab", fn, nh, r) / area / nsp
        sig_t -= np.einsum("k,ka,kb->ab", ft, th, r) / area / nsp
        FN.append(fn)
        FT.append(ft)
        ST.append(st)
    dyn.record_contacts(False)
    ang = np.degrees(np.arctan2(r[:, 1], r[:, 0])) % 180.0
    fam = np.round(ang / 60.0).astype(int) % 3
    return dict(fn=np.array(FN), ft=np.array(FT), st=np.array(ST), fam=fam, ang=ang,
                sig_n=sig_n, sig_t=sig_t)


def comps(s):
    xx, xy, yx, yy = s[0, 0], s[0, 1], s[1, 0], s[1, 1]
    return np.array([(xx + yy) / 2, (-xy + yx) / 2, (xx - yy) / 2, (xy + yx) / 2])


def second_route(n, kt, angle=0.0, scheme="verlet", dt=0.01, history="keep", step=1e-6,
                 equilibrate=200, relax=20):
    atoms = scene(n, kt, angle)
    dyn = DrivenDynamics(atoms, dt, drive=OscillatoryShear(1e-3, 1.0), scheme=scheme)
    nsp = int(round(1.0 / dt))
    dyn.run(equilibrate * nsp)
    S0 = dyn.get_state()
    dyn.run(relax * nsp)
    base = record_period(dyn, nsp)
    out = {}
    for mode in (2, 3):
        dyn.set_state(S0)
        strain_step(dyn, mode, step, history)
        dyn.run(relax * nsp)
        out[mode] = record_period(dyn, nsp)
    # moduli split into normal / tangential parts
    Cn = {m: (comps(out[m]["sig_n"]) - comps(base["sig_n"])) / step for m in (2, 3)}
    Ct = {m: (comps(out[m]["sig_t"]) - comps(base["sig_t"])) / step for m in (2, 3)}
    G_n = 0.5 * (Cn[2][2] + Cn[3][3])
    G_t = 0.5 * (Ct[2][2] + Ct[3][3])
    Ko_n = 0.5 * (Cn[3][2] - Cn[2][3])
    Ko_t = 0.5 * (Ct[3][2] - Ct[2][3])
    st = base["st"]
    on = st != 0
    frac = dict(stick=float((st == 1).sum() / on.sum()),
                smooth=float((st == 3).sum() / on.sum()),    # sense -1: mu (1 - eps)
                rough=float((st == 2).sum() / on.sum()),     # sense +1: mu (1 + eps)
                # truncations whose force points ALONG the slip velocity (sense from vt
                # disagrees with the trial force), per contact per cycle
                anti=float((((st == 3) & (base["ft"] > 0)) | ((st == 2) & (base["ft"] < 0))).sum()
                           / on.any(axis=0).sum()))
    # per family under e3: d<ft> vs mu(1-eps) d<|fn|>
    fam = []
    e3 = out[3]
    for f in range(3):
        k = base["fam"] == f
        dfn = (np.abs(e3["fn"][:, k]).mean() - np.abs(base["fn"][:, k]).mean()) / step
        dft = (e3["ft"][:, k].mean() - base["ft"][:, k].mean()) / step
        sk = base["st"][:, k]
        dsl = ((e3["ft"][:, k] * (e3["st"][:, k] > 1)).mean()
               - (base["ft"][:, k] * (sk > 1)).mean()) / step
        fam.append(dict(angle=float(np.round(base["ang"][k].mean())),
                        fn=float(np.abs(base["fn"][:, k]).mean()),
                        ft=float(base["ft"][:, k].mean()),
                        dfn=float(dfn), dft=float(dft), dft_slide=float(dsl),
                        ratio=float(dft / (MU * (1 - EPS) * dfn)) if abs(dfn) > 1e-3 else np.nan,
                        smooth=float((sk == 3).mean()), rough=float((sk == 2).mean()),
                        stick=float((sk == 1).mean())))
    return dict(G_n=G_n, G_t=G_t, Ko_n=Ko_n, Ko_t=Ko_t, frac=frac, families=fam,
                fn_mean=float(np.abs(base["fn"][on]).mean()))


def run_row(label, change, kt, n):
    p = dict(angle=0.0, scheme="verlet", dt=0.01, history="keep")
    p.update(change)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        et = StepET(history=p["history"], dt=p["dt"], scheme=p["scheme"], step=1e-6,
                    nsteps=4, relax=20, average=20, equilibrate=200,
                    modes=(2, 3)).compute(scene(n, kt, p["angle"]))
    m = et.moduli
    sr = second_route(n, kt, p["angle"], p["scheme"], p["dt"], p["history"])
    return dict(label=label, kt=kt, G1=m["G1"], G2=m["G2"], Ke=m["Ke"], Ko=m["Ko"],
                KoG=et.Ko_over_G, Omega=et.Omega, linear=bool(et.linear), **sr)


def fmt(r):
    f = r["frac"]
    return (f"| {r['label']} | {r['kt']:g} | {r['KoG']:.3f} | {r['G1']:.4f} | {r['G2']:.4f} | "
            f"{r['Omega']:+.2e} | {f['smooth']:.2f} / {f['rough']:.2f} | {f['anti']:.2f} | "
            f"{r['G_n']:.3f} / {r['G_t']:+.3f} | {r['Ko_t']:.4f} ({r['Ko_n']:+.0e}) | "
            f"{r['Ko_t'] / (MU * (1 - EPS) * r['G_n']):.2f} |")


HEAD = ("| variant | kt | Ko/G | G1 | G2 | Omega | sliding smooth / rough | anti-Coulomb caps / contact / cycle | G normal / tang."
        " part | Ko tang. (normal) | Ko_t / (mu(1-eps) G_n) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--kt", type=float, nargs="+", default=[10.0, 100.0])
    ap.add_argument("--rows", nargs="+", default=list(ROWS))
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--sense", choices=("force", "velocity", "centre-velocity"),
                    default="force", help="chiral-sense rule of every row (docs/model.md)")
    ap.add_argument("--truncation", choices=("total", "spring"), default="total",
                    help="what the Coulomb cap truncates (docs/model.md)")
    ap.add_argument("--label", default=None, help="label prefix of the rows")
    ap.add_argument("--json", default=None, help="write the rows as JSON to this file")
    a = ap.parse_args()
    LAW.update(sense=a.sense, truncation=a.truncation)
    rows = []
    print(HEAD)
    for kt in a.kt:
        for name in a.rows:
            r = run_row(f"{a.label}, {name}" if a.label else name, ROWS[name], kt, a.n)
            rows.append(r)
            print(fmt(r), flush=True)
    print("\nper bond family under e3 (d<f_t>/d<|f_n|> in units of mu(1-eps)):")
    for r in rows:
        fams = ", ".join(f"{f['angle']:.0f} deg: d<fn> {f['dfn']:+.3f} d<ft> {f['dft']:+.3f} (sliding steps "
                         f"{f['dft_slide']:+.3f}) "
                         f"ratio {f['ratio']:+.2f} (smooth "
                         f"{f['smooth']:.2f}, rough {f['rough']:.2f})" for f in r["families"])
        print(f"  {r['label']}, kt={r['kt']:g}: {fams}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=float)
