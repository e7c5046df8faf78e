#!/usr/bin/env python
"""Work-precision of the odd modulus Ko/G (issue 4): error against a long, large reference
versus CPU cost as N, equilibration, relaxation, averaging periods and dt vary.

Scene: triangular lattice, phi = 0.92, eps = 0.6, kt = 10 (the `chiralgran moduli` scene),
drive amplitude 1e-3, period 1, steps of 1e-6, 4 levels, modes [2, 3] only
(Ko = (C23 - C32)/2 needs only e2, e3; G = (G1 + G2)/2).

* reference: 16 x 16, dt = 0.0025, equilibrate 200, relax 200, average 200;
* variants: one parameter at a time from the current CLI default (16 x 16, equilibrate
  100, relax 100, average 50, dt 0.01), plus a few combined cheap candidates.

Cost = time.process_time() of ElasticTensor.compute (one OpenMP thread, so CPU time ~
work).  Error = |Ko/G - ref| / |ref| (also reported for G1, G2).

    nice -n 5 python benchmarks/work_precision_moduli.py --jobs 2     # ~5 min on 2 cores
Writes benchmarks/results/work_precision_moduli.json and
docs/figures/work_precision_moduli.png.
"""
from __future__ import annotations

import argparse
import json
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


HERE = Path(__file__).resolve().parent
REPO = HERE.parent

DEFAULT = dict(n=16, equilibrate=100, relax=100, average=50, dt=0.01)
REFERENCE = dict(n=16, equilibrate=200, relax=200, average=200, dt=0.0025)
SWEEPS = dict(n=[4, 8, 16], equilibrate=[20, 50, 100], relax=[2, 5, 10, 20, 50],
              average=[2, 5, 10, 20, 50], dt=[0.01, 0.005])
COMBOS = [
    dict(n=8, equilibrate=50, relax=10, average=10, dt=0.01),
    dict(n=4, equilibrate=50, relax=10, average=10, dt=0.01),
    dict(n=4, equilibrate=20, relax=5, average=5, dt=0.01),
    dict(n=8, equilibrate=20, relax=5, average=5, dt=0.01),
    dict(n=4, equilibrate=20, relax=10, average=5, dt=0.01),
    dict(n=4, equilibrate=20, relax=2, average=2, dt=0.01),
    dict(n=16, equilibrate=50, relax=10, average=10, dt=0.01),
]


def label(p):
    return f"{p['n']}x{p['n']} eq{p['equilibrate']} rx{p['relax']} av{p['average']} dt{p['dt']:g}"


def protocols():
    out, seen = [], set()
    for key, vals in SWEEPS.items():
        for v in vals:
            p = dict(DEFAULT, **{key: v})
            if label(p) not in seen:
                seen.add(label(p))
                out.append((key, p))
    for p in COMBOS:
        if label(p) not in seen:
            seen.add(label(p))
            out.append(("combined", p))
    return out


def run(p, step=1e-6, nsteps=4):
    from chiralgran.build import lattice_scene
    from chiralgran.measure import ElasticTensor
    atoms = lattice_scene(p["n"], p["n"], phi=0.92, eps=0.6, kt=10.0, nthreads=1)
    et = ElasticTensor(amplitude=1e-3, period=1.0, dt=p["dt"], step=step, nsteps=nsteps,
                       relax=p["relax"], average=p["average"], equilibrate=p["equilibrate"],
                       modes=(2, 3))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        c0 = time.process_time()
        et.compute(atoms)
        cpu = time.process_time() - c0
    m = et.moduli
    return dict(params=p, label=label(p), cpu=cpu, wall=et.wall_time, Ko=float(m["Ko"]),
                G1=float(m["G1"]), G2=float(m["G2"]), G=float(et.G),
                Ko_over_G=float(et.Ko_over_G), warnings=[str(x.message) for x in w])


def plot(rows, ref, tol, figure):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 5))
    marks = dict(n="o", equilibrate="s", relax="^", average="v", dt="D", combined="*")
    floor = 1e-5
    ok = sorted((r for r in rows if max(r["err_KoG"], r["err_G1"], r["err_G2"]) < tol),
                key=lambda r: r["cpu"])
    safe = [r for r in ok if max(r["err_KoG"], r["err_G1"], r["err_G2"]) < tol / 4]
    marked = {r["label"] for r in (ok[:1] + safe[:1])}
    for k, mk in marks.items():
        rr = [r for r in rows if r["sweep"] == k]
        if rr:
            ax.loglog([r["cpu"] for r in rr], [max(r["err_KoG"], floor) for r in rr], mk,
                      ms=9 if k == "combined" else 7, label=k if k != "n" else "N",
                      alpha=0.8)
    for r in rows:
        if r["is_default"] or r["label"] in marked:
            ax.annotate(r["label"], (r["cpu"], max(r["err_KoG"], floor)), fontsize=6,
                        xytext=(3, 3), textcoords="offset points")
    ax.axhline(tol, color="r", ls="--", lw=1, label=f"{tol:.0%}")
    ax.set_xlabel("CPU time of ElasticTensor.compute (s, 1 thread)")
    ax.set_ylabel("|Ko/G - ref| / ref")
    ax.set_title(f"Odd-modulus work-precision (ref Ko/G = {ref['Ko_over_G']:.4f}, {ref['label']})",
                 fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(figure).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=130)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--tol", type=float, default=0.02, help="error target")
    ap.add_argument("--json", default=str(HERE / "results" / "work_precision_moduli.json"))
    ap.add_argument("--figure", default=str(REPO / "docs" / "figures" /
                                            "work_precision_moduli.png"))
    ap.add_argument("--quick", action="store_true", help="tiny reference (smoke test)")
    ap.add_argument("--replot", action="store_true",
                    help="only redraw the figure from the existing JSON")
    args = ap.parse_args(argv)
    if args.replot:
        d = json.loads(Path(args.json).read_text())
        safe = [r for r in d["rows"]
                if max(r["err_KoG"], r["err_G1"], r["err_G2"]) < args.tol / 4]
        d["recommended"] = min(safe, key=lambda r: r["cpu"])["label"] if safe else None
        Path(args.json).write_text(json.dumps(d, indent=1))
        plot(d["rows"], d["reference"], args.tol, args.figure)
        return 0

    ref_p = dict(REFERENCE)
    todo = protocols()
    if args.quick:
        ref_p = dict(n=4, equilibrate=20, relax=10, average=10, dt=0.01)
        todo = [("n", dict(DEFAULT, n=4, relax=5, average=5, equilibrate=20))]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        fref = ex.submit(run, ref_p)             # longest first
        futs = [(k, ex.submit(run, p)) for k, p in todo]
        ref = fref.result()
        rows = []
        for k, f in futs:
            r = f.result()
            r["sweep"] = k
            rows.append(r)
            print(f"{r['label']:34s} cpu {r['cpu']:7.2f} s  Ko/G {r['Ko_over_G']:.5f}",
                  flush=True)
    ratio = ref["Ko_over_G"]
    for r in rows:
        r["err_KoG"] = abs(r["Ko_over_G"] - ratio) / abs(ratio)
        r["err_G1"] = abs(r["G1"] - ref["G1"]) / abs(ref["G1"])
        r["err_G2"] = abs(r["G2"] - ref["G2"]) / abs(ref["G2"])
        r["err_Ko"] = abs(r["Ko"] - ref["Ko"]) / abs(ref["Ko"])
        r["is_default"] = r["params"] == DEFAULT
    ok = [r for r in rows if max(r["err_KoG"], r["err_G1"], r["err_G2"]) < args.tol]
    best = min(ok, key=lambda r: r["cpu"]) if ok else None
    # with a safety margin (errors < tol/4): the protocol to recommend
    safe = [r for r in rows if max(r["err_KoG"], r["err_G1"], r["err_G2"]) < args.tol / 4]
    rec = min(safe, key=lambda r: r["cpu"]) if safe else None
    print(f"reference {ref['label']}: cpu {ref['cpu']:.1f} s, Ko/G {ratio:.5f}, "
          f"G1 {ref['G1']:.5f}, G2 {ref['G2']:.5f}")
    print(f"{'protocol':34s} {'cpu s':>7s} {'Ko/G':>8s} {'err':>8s} {'errG1':>8s} {'errG2':>8s}")
    for r in sorted(rows, key=lambda r: r["cpu"]):
        print(f"{r['label']:34s} {r['cpu']:7.2f} {r['Ko_over_G']:8.5f} {r['err_KoG']:8.2%} "
              f"{r['err_G1']:8.2%} {r['err_G2']:8.2%}{'  <- default' if r['is_default'] else ''}")
    if best:
        print(f"cheapest with all errors < {args.tol:.0%}: {best['label']} "
              f"({best['cpu']:.2f} s CPU)")
    if rec:
        print(f"cheapest with all errors < {args.tol / 4:.1%} (recommended): {rec['label']} "
              f"({rec['cpu']:.2f} s CPU)")
    out = dict(reference=ref, rows=rows, tol=args.tol,
               best=best["label"] if best else None,
               recommended=rec["label"] if rec else None, default=DEFAULT,
               total_wall=time.perf_counter() - t0,
               note="modes (2, 3), step 1e-6, nsteps 4, amplitude 1e-3, period 1, "
                    "phi 0.92, eps 0.6, kt 10; one thread per run; cpu = process_time")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1))

    plot(rows, ref, args.tol, args.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
