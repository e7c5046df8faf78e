#!/usr/bin/env python
"""LAMMPS reference for the chiralgran headline throughput benchmark.

Usage::

    python benchmarks/lammps_bench.py --n 1000 4000 16000 64000 --steps 2000 --json out.json
    bash benchmarks/lammps_env.sh --n 1000 4000 --steps 2000      # creates the venv first

or, from another benchmark script::

    from lammps_bench import run_lammps, triangular_lattice
    res = run_lammps(4000, steps=2000)        # runs in a fresh subprocess

System
------
2D triangular lattice of N = nx*ny discs (radius R=1, nearest-neighbour
spacing a=1.986 -> 6 contacts per disc, overlap 0.014) in a periodic
triclinic box Lx = nx*a, Ly = ny*a*sqrt(3)/2 (ny even).  Areal density 1,
so m = pi R^2 = pi and, with ``fix nve/sphere disc``, I = m R^2 / 2.
Oscillatory simple shear: ``fix deform xy wiggle A Tp`` with A = gamma0*Ly,
gamma0 = 1e-3, Tp = 1 (time units), started in the affine state
v_x = gammadot(0) (y - y_c), gammadot(0) = 2 pi gamma0 / Tp.

Contact law -> LAMMPS options (checked against the GRANULAR sources and
with a two-disc test, LAMMPS 22 Jul 2025 from PyPI)
-------------------------------------------------------------------------
``pair_coeff * * hooke KN ETA_N tangential linear_history KT XT MU damping velocity``

* ``hooke KN ETA_N``      : elastic normal force  f_ne = KN * delta
                            (delta = R_i + R_j - r).  ETA_N is *not* used by
                            hooke itself; it is handed to the damping model.
* ``damping velocity``    : f_nd = -ETA_N * v_n, v_n = (v_i - v_j).n,
                            n = (x_i - x_j)/r.  ETA_N is an absolute
                            coefficient (force/velocity).  The default
                            (``viscoelastic``) would multiply by m_eff*a,
                            ``mass_velocity`` by m_eff -- do not omit it.
* ``linear_history KT XT MU``: f_t = -KT s - (XT*ETA_N) v_t, i.e. XT is a
                            *ratio* to the normal damping prefactor, so
                            zeta_t = XT*ETA_N (here 0.5*1 = 0.5).  s is the
                            tangential spring (integral of v_t dt, projected
                            on the tangent plane with its length kept).
                            Coulomb: |f_t| <= MU*|f_ne + f_nd| (total normal
                            force incl. damping); when exceeded f_t is scaled
                            to MU|f_n| and s reset to -(f_t + zeta_t v_t)/KT.
* v_t uses full radii: v_t = v_t,trans - (R_i w_i + R_j w_j) x n; the torque
  arm is (R_i - delta/2).  Forces see the half-step velocities of LAMMPS'
  velocity Verlet (v(t+dt/2)), positions x(t+dt).
So f_n = kn delta - zeta_n v_n, f_t = -kt s - zeta_t v_t, |f_t| <= mu|f_n| with
KN=kn, ETA_N=zeta_n, KT=kt, XT=zeta_t/zeta_n, MU=mu.

Drive (default ``--drive sllod``, as chiralgran): ``remap v`` + lab-frame
velocities + SLLOD body force f_x = m gamma''(t) (y - <y>) (fix external,
numpy callback).  ``remap v`` makes LAMMPS add the box velocity difference to
ghost images across the y boundary (Lees-Edwards); the body force makes the
affine field follow the box everywhere, so the lattice stays a Bravais lattice
(6 contacts, overlap 0.014 throughout).  ``--drive inertial`` drops the body
force: the period (1) is far shorter than the shear-wave crossing time (tens
of time units), so the bulk keeps its initial streaming velocity, strains
~gammadot0*t and loses contacts within ~0.5 time units.  ``--remap x`` moves
atoms affinely *in addition* to their velocity and never shifts ghost
velocities (double-counts the affine velocity, velocity jump gammadot*Ly at the
boundary); ``--remap x --v-init zero --drive inertial`` is the purely
kinematic, static reference (springs never loaded).
LAMMPS details: fix deform sets the wiggle h_rate only in end_of_step and
zeroes it in init(), so the first force call of every ``run`` with init has no
Lees-Edwards velocity offset (done once at ``run 0``; the timed run uses
``pre no``); ghost images use the tilt/h_rate of the previous step.

Timing: wall clock (time.perf_counter) around ``run STEPS`` after a warm-up
run; serial (1 MPI rank, OMP_NUM_THREADS=1).  Peak RSS is
``ru_maxrss`` of the (per-N) subprocess.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from time import perf_counter as _cb_clock  # callback timer; `time` itself may be patched

HERE = Path(__file__).resolve().parent
REPO_ROOT = HERE.parent
VENV_ENV_VAR = "CHIRALGRAN_LAMMPS_VENV"

RADIUS = 1.0
SPACING = 1.986
DENSITY = 1.0


def venv_dir() -> Path:
    return Path(os.environ.get(VENV_ENV_VAR, str(REPO_ROOT / ".venv-lammps"))).resolve()


# --------------------------------------------------------------------------
# geometry (pure python/numpy: usable by the chiralgran side as well)
# --------------------------------------------------------------------------
def lattice_dims(n: int) -> tuple[int, int]:
    """(nx, ny) with ny even and Lx ~= Ly; nx*ny is close to (not always equal to) n."""
    ny = max(2, 2 * round(math.sqrt(2.0 * n / math.sqrt(3.0)) / 2.0))
    nx = max(1, round(n / ny))
    return nx, ny


def triangular_lattice(n: int, spacing: float = SPACING):
    """Positions (N,2) float64, Lx, Ly, nx, ny of the benchmark lattice.

    Row j sits at y = (j + 0.5) h, h = spacing*sqrt(3)/2; odd rows are shifted
    by spacing/2 in x.  Box is [0,Lx) x [0,Ly).
    """
    import numpy as np

    nx, ny = lattice_dims(n)
    h = spacing * math.sqrt(3.0) / 2.0
    lx, ly = nx * spacing, ny * h
    i = np.arange(nx, dtype=np.float64)
    j = np.arange(ny)
    xs = (i[None, :] + 0.25 + 0.5 * (j[:, None] % 2)) * spacing
    ys = np.broadcast_to(((j + 0.5) * h)[:, None], xs.shape)
    pos = np.stack([xs.ravel(), ys.ravel()], axis=1)
    return pos, lx, ly, nx, ny


# --------------------------------------------------------------------------
# LAMMPS input
# --------------------------------------------------------------------------
def lammps_input(lx, ly, *, dt=0.01, kn=1.0, zeta_n=1.0, kt=10.0, zeta_t=0.5, mu=1.0,
                 strain=1e-3, period=1.0, skin=0.3, remap="v", drive="sllod", y_ref=None):
    """The LAMMPS commands, split at the point where the atoms are created."""
    if drive not in ("sllod", "inertial"):
        raise ValueError(drive)
    y_ref = ly / 2 if y_ref is None else y_ref
    sllod = "" if drive != "sllod" else f"""
# SLLOD body force f_x = m * gamma''(t) * (y - y_ref), gamma''(t) =
# -(2 pi/Tp)^2 gamma0 sin(2 pi step dt/Tp), y_ref = {y_ref!r}: the affine part of
# the motion follows the box everywhere, not only through the Lees-Edwards images.
# Added by a numpy callback (lmp.set_fix_external_callback, ~1-2% of the run);
# an atom-style variable + fix addforce gives the same forces but is slower.
fix             sllod all external pf/callback 1 1"""
    xt = zeta_t / zeta_n if zeta_n > 0 else 0.0
    head = f"""\
units           lj
dimension       2
atom_style      sphere
boundary        p p p
newton          on
region          box prism 0 {lx!r} 0 {ly!r} -0.5 0.5 0 0 0 units box
create_box      1 box"""
    tail = f"""\
# atoms: lmp.create_atoms(N, ids, types, x, v) with the triangular lattice and
#        v_x = gammadot0*(y - <y>), gammadot0 = 2*pi*{strain}/{period}
set             group all diameter {2 * RADIUS!r}
set             group all density/disc {DENSITY!r}
pair_style      granular
pair_coeff      * * hooke {kn!r} {zeta_n!r} tangential linear_history {kt!r} {xt!r} {mu!r} damping velocity
comm_modify     vel yes
neighbor        {skin!r} bin
neigh_modify    delay 0 every 1 check yes
timestep        {dt!r}
fix             integ all nve/sphere disc
fix             twod all enforce2d
fix             shear all deform 1 xy wiggle {strain * ly!r} {period!r} remap {remap} units box{sllod}
compute         cnt all contact/atom
compute         pl all pair/local dist force p4
thermo_style    custom step cpu xy
thermo          0"""
    return head, tail


def _preload_mpi():
    """Make libmpi.so.12 (shipped by the PyPI 'mpich' wheel) loadable without LD_LIBRARY_PATH."""
    import ctypes

    for d in (Path(sys.prefix) / "lib", venv_dir() / "lib"):
        lib = d / "libmpi.so.12"
        if lib.exists():
            try:
                ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
                return
            except OSError:
                pass


def lammps_importable() -> bool:
    try:
        _preload_mpi()
        import lammps  # noqa: F401
        return True
    except Exception:
        return False


def _run_here(n, steps, warmup=200, dt=0.01, kn=1.0, zeta_n=1.0, kt=10.0, zeta_t=0.5, mu=1.0,
              strain=1e-3, period=1.0, skin=0.3, remap="v", v_init="affine", drive="sllod"):
    """Run one benchmark in *this* process (needs LAMMPS importable)."""
    _preload_mpi()
    import numpy as np
    import lammps as lm
    from lammps import lammps

    pos, lx, ly, nx, ny = triangular_lattice(n)
    natoms = nx * ny
    gd0 = 2.0 * math.pi * strain / period
    # fix deform restarts the wiggle phase (from the current tilt) at every
    # `run`: keep the warm-up a whole number of periods so the timed run
    # continues the same oscillation.
    nper = round(period / dt)
    if abs(nper * dt - period) < 1e-9 * period and warmup % nper:
        warmup = -(-warmup // nper) * nper

    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    head, tail = lammps_input(lx, ly, dt=dt, kn=kn, zeta_n=zeta_n, kt=kt, zeta_t=zeta_t, mu=mu,
                              strain=strain, period=period, skin=skin, remap=remap,
                              drive=drive, y_ref=float(pos[:, 1].mean()))
    lmp.commands_string(head)
    x3 = np.zeros((natoms, 3))
    x3[:, :2] = pos
    v3 = np.zeros((natoms, 3))
    if v_init == "affine":
        v3[:, 0] = gd0 * (pos[:, 1] - pos[:, 1].mean())
    elif v_init != "zero":
        raise ValueError(v_init)
    ids = np.arange(1, natoms + 1)
    created = lmp.create_atoms(natoms, ids.tolist(), [1] * natoms, x3.ravel().tolist(),
                               v3.ravel().tolist())
    assert created == natoms, (created, natoms)
    lmp.commands_string("\n".join(l for l in tail.splitlines() if not l.startswith("#")))
    if drive == "sllod":
        masses = lmp.numpy.extract_atom("rmass")[:natoms]
        mass = float(masses[0])
        assert np.all(masses == mass)
        omega, amp, y_ref = 2 * math.pi / period, (2 * math.pi / period) ** 2 * strain, \
            float(pos[:, 1].mean())

        zeroed = [-1]
        cb_time = [0.0]

        def _sllod(caller, ntimestep, nlocal, tag, x, f):
            tc = _cb_clock()
            # called in post_force of step `ntimestep` (positions x(t_n));
            # f is fix external's own per-atom array (y, z stay zero once set)
            if zeroed[0] != nlocal:
                f[:, 1:] = 0.0
                zeroed[0] = nlocal
            fx = f[:, 0]
            np.subtract(x[:, 1], y_ref, out=fx)
            fx *= -mass * amp * math.sin(omega * ntimestep * dt)
            cb_time[0] += _cb_clock() - tc

        lmp.set_fix_external_callback("sllod", _sllod)

    def extract_local():
        arr = lmp.numpy.extract_compute("pl", lm.LMP_STYLE_LOCAL, lm.LMP_TYPE_ARRAY)
        arr = np.array(arr, copy=True).reshape(-1, 3) if arr is not None else np.zeros((0, 3))
        return arr[arr[:, 0] < 2 * RADIUS]

    def contacts():
        c = lmp.numpy.extract_compute("cnt", lm.LMP_STYLE_ATOM, lm.LMP_TYPE_VECTOR)
        return np.array(c[: lmp.extract_setting("nlocal")], copy=True)

    lmp.command("run 0")
    rmass = lmp.numpy.extract_atom("rmass")[:natoms]
    c0 = contacts()
    loc0 = extract_local()

    t0 = time.perf_counter()
    lmp.command(f"run {warmup} post no")
    t_warm = time.perf_counter() - t0

    # `pre no`: skip init(), which would reset fix deform's wiggle h_rate to 0
    # (LAMMPS sets it only in end_of_step) and give one step of wrong
    # Lees-Edwards ghost velocities; the phase continues (warm-up = k periods).
    if drive == "sllod":
        cb_time[0] = 0.0
    ru0 = resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.perf_counter()
    lmp.command(f"run {steps} pre no post no")
    seconds = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu_seconds = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    thermo_last = lmp.last_thermo() or {}
    lmp_cpu = float(thermo_last.get("CPU", float("nan")))

    c1 = contacts()
    loc1 = extract_local()
    v = lmp.numpy.extract_atom("v")[:natoms]
    m = lmp.numpy.extract_atom("rmass")[:natoms]
    px, py = float(np.sum(m * v[:, 0])), float(np.sum(m * v[:, 1]))
    xy = float(lmp.extract_box()[2])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    res = {
        "n": natoms, "nx": nx, "ny": ny, "lx": lx, "ly": ly,
        "steps": steps, "warmup_steps": warmup, "dt": dt, "remap": remap, "v_init": v_init,
        "drive": drive,
        "seconds": seconds, "lammps_loop_seconds": lmp_cpu, "warmup_seconds": t_warm,
        "us_per_particle_step": seconds / (natoms * steps) * 1e6,
        # process CPU time: much less sensitive than wall time to other load
        "cpu_seconds": cpu_seconds,
        # time inside the SLLOD numpy callback (excl. the ctypes wrapper), part of `seconds`
        "sllod_callback_seconds": cb_time[0] if drive == "sllod" else 0.0,
        "us_per_particle_step_cpu": cpu_seconds / (natoms * steps) * 1e6,
        "peak_rss_bytes": peak, "baseline_rss_bytes": rss0,
        "peak_rss_bytes_per_particle": peak / natoms,
        "delta_rss_bytes_per_particle": (peak - rss0) / natoms,
        "mass": float(rmass[0]), "mass_minus_pi": float(rmass[0] - math.pi),
        "contacts_start_min": int(c0.min()), "contacts_start_max": int(c0.max()),
        "all_six_contacts_start": bool((c0 == 6).all()),
        "n_contacts_start": int(len(loc0)),
        "contacts_end_min": int(c1.min()), "contacts_end_max": int(c1.max()),
        "n_contacts_end": int(len(loc1)),
        "mean_overlap_start": float(np.mean(2 * RADIUS - loc0[:, 0])) if len(loc0) else None,
        "mean_overlap": float(np.mean(2 * RADIUS - loc1[:, 0])) if len(loc1) else None,
        "mean_abs_fn": float(np.mean(np.abs(loc1[:, 1]))) if len(loc1) else None,
        "mean_abs_fn_start": float(np.mean(np.abs(loc0[:, 1]))) if len(loc0) else None,
        "mean_abs_ft": float(np.mean(loc1[:, 2])) if len(loc1) else None,
        "px": px, "py": py,
        "xy_tilt_end": xy,
        "xy_tilt_expected": strain * ly * math.sin(2 * math.pi * (steps * dt) / period),
        "loadavg_1min_end": os.getloadavg()[0],  # >1 on this 2-core box: timings disturbed
        "lammps_version": lmp.version(),
    }
    lmp.close()
    return res


# --------------------------------------------------------------------------
# public entry point: subprocess per N (RSS is per N)
# --------------------------------------------------------------------------
_PYTHON_CACHE: list = []


def _python_with_lammps() -> str:
    """An interpreter that can run LAMMPS: this one if it can, else the venv's.

    Probed in a subprocess (constructing a LAMMPS instance here would MPI_Init
    the parent and the library may only fail to load at construction time).
    """
    if _PYTHON_CACHE:
        return _PYTHON_CACHE[0]
    probe = ("import sys; sys.path.insert(0, %r); import lammps_bench as b; b._preload_mpi(); "
             "from lammps import lammps; "
             "lammps(cmdargs=['-log','none','-screen','none','-nocite']).close()" % str(HERE))
    candidates = [sys.executable, str(venv_dir() / "bin" / "python")]
    for py in candidates:
        if Path(py).exists() and subprocess.run(
                [py, "-c", probe], env=_child_env(py), capture_output=True).returncode == 0:
            _PYTHON_CACHE.append(py)
            return py
    raise RuntimeError(
        f"LAMMPS not importable and no venv at {venv_dir()}; run "
        f"`bash {HERE / 'lammps_env.sh'}` (or set {VENV_ENV_VAR})")


def _child_env(python: str) -> dict:
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = "1"
    libdir = str(Path(python).resolve().parent.parent / "lib")
    libdir2 = str(Path(python).parent.parent / "lib")
    env["LD_LIBRARY_PATH"] = os.pathsep.join(
        [libdir2, libdir] + ([env["LD_LIBRARY_PATH"]] if env.get("LD_LIBRARY_PATH") else []))
    return env


def run_lammps(n, steps, dt=0.01, kt=10.0, *, kn=1.0, zeta_n=1.0, zeta_t=0.5, mu=1.0,
               warmup=200, strain=1e-3, period=1.0, skin=0.3, remap="v", v_init="affine",
               drive="sllod", subprocess_per_run=True, timeout=None) -> dict:
    """Benchmark N discs in LAMMPS; returns the result dict (see module docstring).

    By default runs in a fresh interpreter (the venv's python when lammps is
    not importable here) so that peak RSS is per run.
    """
    kw = dict(warmup=warmup, dt=dt, kn=kn, zeta_n=zeta_n, kt=kt, zeta_t=zeta_t, mu=mu,
              strain=strain, period=period, skin=skin, remap=remap, v_init=v_init, drive=drive)
    if not subprocess_per_run:
        return _run_here(n, steps, **kw)
    python = _python_with_lammps()
    cmd = [python, str(Path(__file__).resolve()), "--single", str(n), "--steps", str(steps),
           "--params", json.dumps(kw)]
    out = subprocess.run(cmd, env=_child_env(python), capture_output=True, text=True,
                         timeout=timeout)
    if out.returncode != 0:
        raise RuntimeError(f"LAMMPS run failed (rc={out.returncode}):\n{out.stderr[-4000:]}")
    line = [l for l in out.stdout.splitlines() if l.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def _table(results: dict) -> str:
    hdr = (f"{'N':>7} {'steps':>6} {'seconds':>9} {'us/(p*step)':>12} {'cpu us/ps':>10} {'peakRSS/N':>10} "
           f"{'dRSS/N':>8} {'6 cont.':>7} {'<overlap>':>10} {'<|fn|>':>9} {'px':>10}")
    rows = [hdr, "-" * len(hdr)]
    for r in results.values():
        rows.append(f"{r['n']:>7} {r['steps']:>6} {r['seconds']:>9.3f} "
                    f"{r['us_per_particle_step']:>12.4f} {r['us_per_particle_step_cpu']:>10.4f} "
                    f"{r['peak_rss_bytes_per_particle']:>10.0f} "
                    f"{r['delta_rss_bytes_per_particle']:>8.0f} "
                    f"{str(r['all_six_contacts_start']):>7} {r['mean_overlap']:>10.6f} "
                    f"{r['mean_abs_fn']:>9.6f} {r['px']:>10.2e}")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--kt", type=float, default=10.0)
    ap.add_argument("--remap", choices=["v", "x"], default="v")
    ap.add_argument("--v-init", choices=["affine", "zero"], default="affine")
    ap.add_argument("--drive", choices=["sllod", "inertial"], default="sllod",
                    help="sllod: + body force m*gamma''(t)*(y-y_ref) (as chiralgran); "
                         "inertial: box/Lees-Edwards images only")
    ap.add_argument("--repeat", type=int, default=1, help="runs per N; the fastest is reported")
    ap.add_argument("--json", type=str, default=None)
    ap.add_argument("--single", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--params", type=str, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--print-input", type=int, metavar="N", default=None,
                    help="print the LAMMPS input for N discs and exit")
    a = ap.parse_args(argv)

    if a.print_input is not None:
        _, lx, ly, _, _ = triangular_lattice(a.print_input)
        pos = triangular_lattice(a.print_input)[0]
        print("\n".join(lammps_input(lx, ly, dt=a.dt, kt=a.kt, remap=a.remap, drive=a.drive,
                                      y_ref=float(pos[:, 1].mean()))))
        print(f"run 0\nrun {a.warmup} post no\nrun {a.steps} pre no post no   # timed")
        return 0

    if a.single is not None:  # child mode
        os.environ["OMP_NUM_THREADS"] = "1"
        kw = json.loads(a.params) if a.params else {}
        res = _run_here(a.single, a.steps, **kw)
        print("RESULT " + json.dumps(res), flush=True)
        return 0

    results = {}
    for n in a.n:
        runs = [run_lammps(n, a.steps, dt=a.dt, kt=a.kt, warmup=a.warmup, remap=a.remap,
                           v_init=a.v_init, drive=a.drive) for _ in range(a.repeat)]
        # report the fastest repeat (least disturbed); keep all timings
        r = dict(min(runs, key=lambda q: q["seconds"]))
        r["us_per_particle_step_all"] = [q["us_per_particle_step"] for q in runs]
        r["us_per_particle_step_cpu_all"] = [q["us_per_particle_step_cpu"] for q in runs]
        r["peak_rss_bytes"] = max(q["peak_rss_bytes"] for q in runs)
        results[str(r["n"])] = r
        print(f"N={r['n']}: {r['us_per_particle_step']:.4f} us/particle-step "
              f"({r['seconds']:.2f} s)", file=sys.stderr, flush=True)
    print(f"LAMMPS {next(iter(results.values()))['lammps_version']}, serial, "
          f"dt={a.dt}, remap {a.remap}, v_init {a.v_init}, drive {a.drive}")
    print(_table(results))
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
