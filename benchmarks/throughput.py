#!/usr/bin/env python
"""Throughput of chiralgran vs LAMMPS on the headline scene, side by side in one run.

Scene (issue 4): triangular lattice of N discs, R = 1, nearest-neighbour spacing 1.986
(6 contacts per disc), kn = 1, zeta_n = 1, kt = 10, zeta_t = 0.5, mu = 1, eps = 0,
dt = 0.01, oscillatory shear amplitude 1e-3, period 1.  The LAMMPS side is
``benchmarks/lammps_bench.py`` (same lattice, same contact law, ``fix deform wiggle``).

Every measurement runs in its own subprocess (so peak RSS / N is per run).  The runs are
interleaved (for each repeat: for each N: chiralgran, LAMMPS, chiralgran 2 threads) and
the minimum over repeats is kept.  Both wall time and process CPU time are recorded: on
a loaded machine the CPU-time ratio is the steadier one for serial runs; the OpenMP
speedup is a wall-time ratio and only means something on a quiet machine (the load
average at the time of each run is recorded).

Usage::

    python benchmarks/throughput.py                       # full table, ~5 min
    python benchmarks/throughput.py --n 1000 4000 --repeat 1 --no-lammps
    python benchmarks/throughput.py --plot-only           # redraw from the JSON

Writes benchmarks/results/throughput.json and docs/figures/throughput.png.
LAMMPS venv: $CHIRALGRAN_LAMMPS_VENV (default <repo>/.venv-lammps).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
RESULTS = HERE / "results"
FIG = REPO / "docs" / "figures"

SCENE = dict(kn=1.0, zeta_n=1.0, kt=10.0, zeta_t=0.5, mu=1.0, eps=0.0)
DT, AMP, PERIOD = 0.01, 1e-3, 1.0

#: scene variants for the skip-gains table: calculator overrides and engine switches
VARIANTS = {
    "default": {},
    "frictionless (mu=0)": dict(calc=dict(mu=0.0)),
    "with stress accumulation": dict(stress=True),
    "with drag (zeta=zeta_r=0.1)": dict(calc=dict(zeta=0.1, zeta_r=0.1)),
    "list rebuilt every step": dict(rebuild_every=1),
    "scheme verlet-predicted": dict(scheme="verlet-predicted"),
}


def steps_for(n, work=4e6):
    return int(max(50, min(4000, work / n)))


def make_dynamics(n, nthreads=1, variant="default"):
    """The headline scene at about ``n`` discs, set up as scene variant ``variant``.

    Parameters
    ----------
    n : int
        Target number of discs (``lammps_bench.lattice_dims``).
    nthreads : int
        OpenMP threads of the calculator.
    variant : str
        Key of :data:`VARIANTS`.

    Returns
    -------
    atoms : ase.Atoms
        The lattice, with its ``ChiralGranular`` calculator.
    dyn : chiralgran.DrivenDynamics
        Oscillatory shear on it; the engine switches of the variant are set.
    """
    import numpy as np
    import chiralgran as cg
    from lammps_bench import lattice_dims

    spec = VARIANTS[variant]
    nx, ny = lattice_dims(n)
    phi = np.pi / (np.sqrt(3) / 2 * 1.986 ** 2)
    atoms = cg.build.triangular_lattice(nx, ny, phi)
    atoms.calc = cg.ChiralGranular(**dict(SCENE, **spec.get("calc", {})), nthreads=nthreads)
    dyn = cg.DrivenDynamics(atoms, DT, drive=cg.OscillatoryShear(AMP, PERIOD),
                            scheme=spec.get("scheme", "verlet"))
    if spec.get("stress"):
        # an active stress observer: the engine computes and accumulates the IK stress
        dyn._stress_observer = cg.observe.StressAverage(dyn).start()
    if spec.get("rebuild_every"):
        dyn._engine.set_integrator(DT, spec.get("scheme") == "verlet-predicted",
                                   dyn.max_overlap, spec["rebuild_every"])
        dyn._engine.prepare()
    return atoms, dyn


# ----------------------------------------------------------------------------- children
def _cg_child(n, steps, nthreads, variant):
    os.environ["OMP_NUM_THREADS"] = str(nthreads)
    # imported before the RSS baseline (dRSS = peak - RSS after the imports)
    import numpy as np  # noqa: F401
    import chiralgran as cg
    import lammps_bench  # noqa: F401

    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    atoms, dyn = make_dynamics(n, nthreads, variant)
    eng = dyn._engine
    eng.run(100)                       # warm-up (one drive period)
    b0 = eng.nbuilds
    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    code, done = eng.run(steps)
    t1, c1 = time.perf_counter(), time.process_time()
    assert code == 0 and done == steps
    _, _, _, _, st, _, _ = eng.pairs()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return dict(engine="chiralgran", n=len(atoms), steps=steps, nthreads=nthreads,
                variant=variant, seconds=t1 - t0, cpu_seconds=c1 - c0,
                us=(t1 - t0) / (len(atoms) * steps) * 1e6,
                us_cpu=(c1 - c0) / (len(atoms) * steps) * 1e6,
                loadavg=load, builds=eng.nbuilds - b0, contacts=int((st > 0).sum()),
                peak_rss_per_particle=peak / len(atoms),
                delta_rss_per_particle=(peak - rss0) / len(atoms),
                module=os.path.join("chiralgran", os.path.basename(cg.__file__)))


def _lammps_child(n, steps):
    """lammps_bench._run_here, with process CPU time recorded next to its wall clock."""
    import lammps_bench as lb

    marks = []

    class _Clock:
        @staticmethod
        def perf_counter():
            marks.append(time.process_time())
            return time.perf_counter()

    lb.time = _Clock
    load = os.getloadavg()[0]
    r = lb._run_here(n, steps, warmup=100)
    cpu = marks[3] - marks[2]          # calls: warm-up start/end, timed run start/end
    return dict(engine="lammps", n=r["n"], steps=steps, nthreads=1, variant="default",
                seconds=r["seconds"], cpu_seconds=cpu, us=r["us_per_particle_step"],
                us_cpu=cpu / (r["n"] * steps) * 1e6, loadavg=load,
                contacts=r["n_contacts_end"],
                peak_rss_per_particle=r["peak_rss_bytes_per_particle"],
                delta_rss_per_particle=r["delta_rss_bytes_per_particle"],
                version=r["lammps_version"])


def _overhead_child(n, steps, repeat):
    """Per-step cost of DrivenDynamics.run (no observers) vs the compiled engine.run."""
    import numpy as np
    import chiralgran as cg

    side = int(round(np.sqrt(n)))
    side += side % 2
    phi = np.pi / (np.sqrt(3) / 2 * 1.986 ** 2)
    atoms = cg.build.triangular_lattice(side, side, phi)
    atoms.calc = cg.ChiralGranular(**SCENE, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, DT, drive=cg.OscillatoryShear(AMP, PERIOD))
    eng = dyn._engine
    dyn.run(100)
    best = {"engine.run": 1e9, "DrivenDynamics.run": 1e9, "DrivenDynamics.run, 10 chunks": 1e9}
    for _ in range(repeat):
        t0 = time.process_time()
        eng.run(steps)
        best["engine.run"] = min(best["engine.run"], time.process_time() - t0)
        t0 = time.process_time()
        dyn.run(steps)
        best["DrivenDynamics.run"] = min(best["DrivenDynamics.run"], time.process_time() - t0)
        t0 = time.process_time()
        for _ in range(10):
            dyn.run(steps // 10)
        best["DrivenDynamics.run, 10 chunks"] = min(best["DrivenDynamics.run, 10 chunks"],
                                                    time.process_time() - t0)
    return dict(n=len(atoms), steps=steps,
                us_per_step={k: v / steps * 1e6 for k, v in best.items()})


def _spawn(args, python=sys.executable, env=None):
    cmd = [python, str(Path(__file__).resolve())] + [str(a) for a in args]
    env = dict(os.environ if env is None else env)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(HERE)] +
                                        ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{out.stderr[-3000:]}")
    line = [l for l in out.stdout.splitlines() if l.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def run_cg(n, steps, nthreads=1, variant="default"):
    return _spawn(["--child", "cg", n, steps, nthreads, variant])


def run_lmp(n, steps):
    import lammps_bench as lb
    py = lb._python_with_lammps()
    return _spawn(["--child", "lammps", n, steps], python=py, env=lb._child_env(py))


# ----------------------------------------------------------------------------- report
def _min_by(rows, key):
    best = {}
    for r in rows:
        k = key(r)
        if k not in best or r["seconds"] < best[k]["seconds"]:
            keep = dict(r)
            keep["us_cpu"] = min(q["us_cpu"] for q in rows if key(q) == k)
            keep["us_all"] = [q["us"] for q in rows if key(q) == k]
            best[k] = keep
    return best


def report(data):
    lines = []
    rows = data["runs"]
    best = _min_by(rows, lambda r: (r["engine"], r["n"], r["nthreads"], r["variant"]))
    ns = sorted({r["n"] for r in rows if r["variant"] == "default"})
    lines.append("Throughput (min over repeats; us per particle-step; RSS in bytes/particle: "
                 "peak RSS / N, and dRSS = (peak - RSS after imports) / N)")
    hdr = (f"{'N':>6} | {'cg wall':>8} {'cg cpu':>7} | {'LMP wall':>8} {'LMP cpu':>7} | "
           f"{'LMP/cg wall':>11} {'LMP/cg cpu':>10} | {'cg 2thr':>8} {'OMP x':>6} {'load':>5} | "
           f"{'cg RSS/N':>8} {'LMP RSS/N':>9} {'cg dRSS/N':>9} {'LMP dRSS/N':>10}")
    lines += [hdr, "-" * len(hdr)]
    for n in ns:
        c = best.get(("chiralgran", n, 1, "default"))
        l = best.get(("lammps", n, 1, "default"))
        c2 = best.get(("chiralgran", n, 2, "default"))
        def f(x, k, fmt):
            return format(x[k], fmt) if x else "-"
        rw = f"{l['us'] / c['us']:.2f}" if (c and l) else "-"
        rc = f"{l['us_cpu'] / c['us_cpu']:.2f}" if (c and l) else "-"
        so = f"{c['us'] / c2['us']:.2f}" if (c and c2) else "-"
        loads2 = [q["loadavg"] for q in rows if q["engine"] == "chiralgran" and q["n"] == n
                  and q["nthreads"] == 2]
        ld = f"{min(loads2):.1f}" if c2 else "-"
        lines.append(f"{n:>6} | {f(c, 'us', '8.4f')} {f(c, 'us_cpu', '7.4f')} | "
                     f"{f(l, 'us', '8.4f')} {f(l, 'us_cpu', '7.4f')} | {rw:>11} {rc:>10} | "
                     f"{f(c2, 'us', '8.4f')} {so:>6} {ld:>5} | "
                     f"{f(c, 'peak_rss_per_particle', '8.0f')} "
                     f"{f(l, 'peak_rss_per_particle', '9.0f')} "
                     f"{f(c, 'delta_rss_per_particle', '9.0f')} "
                     f"{f(l, 'delta_rss_per_particle', '10.0f')}")
    var = [k for k in best if k[0] == "chiralgran" and k[3] != "default"]
    if var:
        lines.append("")
        lines.append("Skip gains (chiralgran serial, CPU time, min over repeats)")
        for n in sorted({k[1] for k in var}):
            base = best[("chiralgran", n, 1, "default")]
            lines.append(f"  N = {n}: default {base['us_cpu']:.4f} us/particle-step")
            for v in VARIANTS:
                if v == "default" or ("chiralgran", n, 1, v) not in best:
                    continue
                r = best[("chiralgran", n, 1, v)]
                lines.append(f"    {v:<30} {r['us_cpu']:.4f}  "
                             f"({r['us_cpu'] / base['us_cpu']:.2f} x default)")
    if data.get("overhead"):
        o = data["overhead"]
        lines.append("")
        lines.append(f"Python layer at N = {o['n']} (CPU us per step, {o['steps']} steps):")
        e = o["us_per_step"]["engine.run"]
        for k, v in o["us_per_step"].items():
            lines.append(f"    {k:<32} {v:8.2f}  ({v / e:.3f} x engine.run)")
    return "\n".join(lines)


def plot(data, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = data["runs"]
    best = _min_by(rows, lambda r: (r["engine"], r["n"], r["nthreads"], r["variant"]))
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for (eng, nt, lab, m, col) in (("chiralgran", 1, "chiralgran, 1 thread", "o-", "C0"),
                                   ("chiralgran", 2, "chiralgran, 2 threads (loaded machine)",
                                    "s--", "C1"),
                                   ("lammps", 1, "LAMMPS, 1 rank", "^-", "C2")):
        ks = sorted(k for k in best if k[0] == eng and k[2] == nt and k[3] == "default")
        if not ks:
            continue
        n = [k[1] for k in ks]
        ax[0].loglog(n, [best[k]["us"] for k in ks], m, color=col, label=lab)
        if nt == 1:
            ax[1].loglog(n, [best[k]["us_cpu"] for k in ks], m, color=col, label=lab)
    ax[0].set(xlabel="N", ylabel="wall us / (particle step)", title="wall time (min of repeats)")
    ax[1].set(xlabel="N", ylabel="CPU us / (particle step)", title="process CPU time")
    for a in ax:
        a.legend()
        a.grid(True, which="both", alpha=0.3)
    from matplotlib.ticker import NullFormatter
    for q in ax:
        q.xaxis.set_minor_formatter(NullFormatter())
    fig.suptitle("driven triangular lattice, 6 contacts/disc, dt = 0.01 (flat = linear in N)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 4000, 16000, 64000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-lammps", action="store_true")
    ap.add_argument("--no-threads", action="store_true")
    ap.add_argument("--variants-n", type=int, nargs="*", default=[4000],
                    help="N at which the skip-gains variants are run")
    ap.add_argument("--json", default=str(RESULTS / "throughput.json"))
    ap.add_argument("--fig", default=str(FIG / "throughput.png"))
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)

    if a.child:
        kind, *rest = a.child
        if kind == "cg":
            res = _cg_child(int(rest[0]), int(rest[1]), int(rest[2]), rest[3])
        elif kind == "lammps":
            res = _lammps_child(int(rest[0]), int(rest[1]))
        else:
            res = _overhead_child(int(rest[0]), int(rest[1]), int(rest[2]))
        print("RESULT " + json.dumps(res), flush=True)
        return 0

    if a.plot_only:
        data = json.loads(Path(a.json).read_text())
    else:
        runs = []
        for rep in range(a.repeat):
            for n in a.n:
                s = steps_for(n)
                jobs = [lambda: run_cg(n, s)]
                if not a.no_lammps:
                    jobs.append(lambda: run_lmp(n, s))
                if not a.no_threads:
                    jobs.append(lambda: run_cg(n, s, nthreads=2))
                for job in jobs:
                    r = job()
                    runs.append(r)
                    print(f"[rep {rep}] {r['engine']:>10} N={r['n']:>6} nt={r['nthreads']} "
                          f"{r['us']:.4f} us wall, {r['us_cpu']:.4f} us cpu, load "
                          f"{r['loadavg']:.1f}", file=sys.stderr, flush=True)
            for n in a.variants_n:
                for v in VARIANTS:
                    if v != "default":
                        runs.append(run_cg(n, steps_for(n), variant=v))
        overhead = _spawn(["--child", "overhead", 256, 4000, 5 * a.repeat])
        data = dict(runs=runs, overhead=overhead, scene=SCENE, dt=DT,
                    uname=" ".join(os.uname()), date=time.strftime("%Y-%m-%d %H:%M"))
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(data, indent=1))
    print(report(data))
    plot(data, Path(a.fig))
    return 0


if __name__ == "__main__":
    sys.exit(main())
