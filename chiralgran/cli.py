"""``chiralgran`` command line.

Subcommands: ``moduli`` (elastic tensor of a driven lattice, chiral vs passive),
``demo`` (emergent spin of a driven chiral lattice; ``--write-scene`` writes the example
scene file), and the data commands ``run``, ``resume``, ``info``, ``export``, ``view``
(:mod:`chiralgran.cli_data`).  Each subcommand registers itself through a
``_add_<name>(subparsers)`` function that sets ``func``; add new ones to ``COMMANDS``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

from . import cli_data, cli_sweep
from .defaults import MODEL, MODULI_SCENE, ROTATIONAL_DRAG_FRAMES, SENSE_RULES, TRUNCATIONS

__all__ = ["DEFAULT_SCENE", "build_parser", "example_scene", "main", "moduli_record"]

#: the documented default scene of ``chiralgran moduli`` (docs/validation.md)
DEFAULT_SCENE = MODULI_SCENE


def _scene_args(p, defaults=DEFAULT_SCENE):
    d = defaults
    g = p.add_argument_group("scene (triangular lattice, bonds along x; SM parameters)")
    g.add_argument("--eps", type=float, default=d["eps"], help="chirality (default %(default)s)")
    g.add_argument("--mu", type=float, default=d["mu"], help="friction coefficient")
    g.add_argument("--kn", type=float, default=d["kn"], help="normal spring")
    g.add_argument("--kt", type=float, default=d["kt"], help="tangential spring")
    g.add_argument("--zeta-n", type=float, default=d["zeta_n"], help="normal dashpot")
    g.add_argument("--zeta-t", type=float, default=d["zeta_t"], help="tangential dashpot")
    g.add_argument("--zeta", type=float, default=MODEL["zeta"],
                   help="translational substrate drag")
    g.add_argument("--zeta-r", type=float, default=MODEL["zeta_r"],
                   help="rotational substrate drag")
    g.add_argument("--rotational-drag", choices=ROTATIONAL_DRAG_FRAMES,
                   default=MODEL["rotational_drag"],
                   help="frame of the rotational drag: relative to the rotation of the "
                        "sheared medium (flow, default) or to the lab (docs/model.md)")
    g.add_argument("--sense", choices=SENSE_RULES, default=MODEL["sense"],
                   help="chiral-sense rule of the sliding threshold: the trial force "
                        "(force, default; main text) or the contact-point velocity "
                        "(velocity; the SM's wording), docs/model.md")
    g.add_argument("--truncation", choices=TRUNCATIONS, default=MODEL["truncation"],
                   help="what the Coulomb cap truncates: the whole tangential force "
                        "(total, default) or the spring only (spring)")
    g.add_argument("--phi", type=float, default=d["phi"], help="packing fraction")
    g.add_argument("--nx", type=int, default=d["nx"], help="discs per row")
    g.add_argument("--ny", type=int, default=d["ny"], help="rows (even)")
    g.add_argument("--amplitude", type=float, default=d["amplitude"], help="drive gamma_d")
    g.add_argument("--period", type=float, default=d["period"], help="drive period T_d")
    g.add_argument("--dt", type=float, default=d["dt"], help="time step")
    g.add_argument("--equilibrate", type=int, default=d["equilibrate"],
                   help="periods driven before measuring (default %(default)s)")
    g.add_argument("--threads", type=int, default=None, help="OpenMP threads")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar, less output")


def _scene(args, eps):
    from .build import lattice_scene
    return lattice_scene(args.nx, args.ny, phi=args.phi, eps=eps, mu=args.mu, kt=args.kt,
                         kn=args.kn, zeta_n=args.zeta_n, zeta_t=args.zeta_t, zeta=args.zeta,
                         zeta_r=args.zeta_r, rotational_drag=args.rotational_drag,
                         sense=args.sense, truncation=args.truncation, nthreads=args.threads)


def _progress_on(args):
    return (not args.quiet) and sys.stderr.isatty()


# ---------------------------------------------------------------------- moduli
def _add_moduli(sub):
    d = DEFAULT_SCENE
    p = sub.add_parser(
        "moduli", help="elastic tensor C of a driven lattice (Fig. 2b), chiral vs passive",
        description="Measure the time-averaged elastic tensor by quasistatic step strains "
        "on top of the oscillatory drive (chiralgran.measure.ElasticTensor), for the chiral "
        "system and the passive eps=0 one; print C with errors and Ko/G against mu(1-eps), "
        "write stress_strain.png and moduli.json.  With no arguments: the default scene "
        "of docs/validation.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    _scene_args(p)
    g = p.add_argument_group("protocol")
    g.add_argument("--step", type=float, default=d["step"], help="strain step size")
    g.add_argument("--nsteps", type=int, default=d["nsteps"], help="steps per mode")
    g.add_argument("--alternate", action="store_true", help="levels +1,-1,+2,-2,...")
    g.add_argument("--relax", type=int, default=d["relax"], help="periods after each step")
    g.add_argument("--average", type=int, default=d["average"], help="periods averaged")
    g.add_argument("--nblocks", type=int, default=d["nblocks"], help="blocks for errors")
    g.add_argument("--modes", default="0123", help="basis strains to apply (digits 0-3)")
    g.add_argument("--passive-eps", type=float, default=d["passive_eps"],
                   help="chirality of the passive comparison")
    g.add_argument("--no-passive", action="store_true", help="skip the passive run")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print the JSON to stdout")
    o.add_argument("--out", default="moduli_out", help="output directory")
    o.add_argument("--no-figure", action="store_true", help="do not write the PNG")
    o.add_argument("--overwrite", action="store_true",
                   help="replace moduli.json / stress_strain.png in --out (default: refuse)")
    p.set_defaults(func=cli_data._guard(cmd_moduli))


def _measure(args, eps):
    from .measure import ElasticTensor
    et = ElasticTensor(amplitude=args.amplitude, period=args.period, dt=args.dt,
                       step=args.step, nsteps=args.nsteps, alternate=args.alternate,
                       relax=args.relax, average=args.average, equilibrate=args.equilibrate,
                       nblocks=args.nblocks, modes=tuple(int(c) for c in args.modes),
                       progress=_progress_on(args))
    return et.compute(_scene(args, eps))


def moduli_record(chiral, passive, settings, caught=(), wall_time=None):
    """The one schema of ``moduli.json`` (``chiralgran moduli``) and of
    ``fig2b_moduli.json`` (examples/fig2b_stress_strain.py), documented in docs/data.md:
    the chiral :meth:`ElasticTensor.to_dict` at the top level, ``passive`` (the same for
    the passive system, or absent), ``settings`` (of the run: the command-line options or
    the script's scene and protocol), ``warnings`` (their
    messages) and ``total_wall_time`` (s)."""
    data = chiral.to_dict()
    data["settings"] = dict(settings)
    if passive is not None:
        data["passive"] = passive.to_dict()
    data["warnings"] = [str(getattr(x, "message", x)) for x in caught]
    if wall_time is not None:
        data["total_wall_time"] = float(wall_time)
    return data


def _moduli_outputs(args):
    js = os.path.join(args.out, "moduli.json")
    png = None if args.no_figure else os.path.join(args.out, "stress_strain.png")
    return js, png


def cmd_moduli(args):
    from .results import plot_stress_strain, to_json, write_json
    from .runfiles import atomic_output, check_outputs
    js, png = _moduli_outputs(args)
    check_outputs({"--out/moduli.json": js, "--out/stress_strain.png": png},
                  args.overwrite)                  # before the measurement, not after
    t0 = time.perf_counter()
    caught = []
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        chiral = _measure(args, args.eps)
        passive = None if args.no_passive else _measure(args, args.passive_eps)
        caught = list(w)
    data = moduli_record(chiral, passive, {k: v for k, v in vars(args).items()
                                           if k not in ("func", "out")},
                         caught, time.perf_counter() - t0)
    os.makedirs(args.out, exist_ok=True)
    write_json(data, js)                    # atomic itself
    jpath = js
    fig = None
    if png and 3 in chiral.modes:
        res, lab = [chiral], [f"chiral eps={args.eps:g}"]
        if passive is not None:
            res.append(passive)
            lab.append(f"passive eps={args.passive_eps:g}")
        with atomic_output(png) as tmp:
            plot_stress_strain(res, lab, tmp, title=f"{chiral.n_particles} discs, "
                               f"phi={args.phi:g}, kt={args.kt:g}, gamma_d={args.amplitude:g}")
        fig = png
    if args.json:
        print(to_json(data))
        return 0
    for name, r in (("chiral", chiral), ("passive", passive)):
        if r is None:
            continue
        par = r.parameters
        drag = (f", zeta={par['zeta']:g}, zeta_r={par['zeta_r']:g} "
                f"({par['rotational_drag']} frame)" if par["zeta"] or par["zeta_r"] else "")
        law = "" if (par["sense"], par["truncation"]) == (MODEL["sense"], MODEL["truncation"]) \
            else f", sense={par['sense']}, truncation={par['truncation']}"
        print(f"== {name}: eps={par['eps']:g}{drag}{law}, N={r.n_particles}, "
              f"{r.wall_time:.1f} s")
        print(r.summary())
    for x in caught:
        print(f"warning: {x.message}", file=sys.stderr)
    if not args.quiet:
        print(f"wrote {jpath}" + (f" and {fig}" if fig else "") +
              f" ({data['total_wall_time']:.1f} s)")
    return 0


# ---------------------------------------------------------------------- demo
def _add_demo(sub):
    p = sub.add_parser("demo", help="drive a chiral lattice and print the emergent spin",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    _scene_args(p, dict(DEFAULT_SCENE, nx=16, ny=16))
    p.add_argument("--average", type=int, default=100, help="periods measured")
    p.add_argument("--write-scene", metavar="PATH", nargs="?", const="scene.toml",
                   help="write the example scene file shipped with chiralgran (default "
                        "scene.toml) for `chiralgran run`, and exit")
    p.add_argument("--overwrite", action="store_true",
                   help="let --write-scene replace an existing file")
    p.set_defaults(func=cli_data._guard(cmd_demo))


def example_scene():
    """Text of the example scene file shipped with chiralgran (``chiralgran/data``)."""
    from importlib.resources import files
    return (files("chiralgran") / "data" / "scene.toml").read_text()


def _write_scene(args):
    from .runfiles import atomic_output, check_outputs
    check_outputs({"--write-scene": args.write_scene}, args.overwrite)
    with atomic_output(args.write_scene) as tmp, open(tmp, "w") as fh:
        fh.write(example_scene())
    if not args.quiet:
        print(f"wrote {args.write_scene}; run it with `chiralgran run {args.write_scene}`")
    return 0


def cmd_demo(args):
    if args.write_scene:
        return _write_scene(args)
    from .measure import EmergentSpin
    sp = EmergentSpin(amplitude=args.amplitude, period=args.period, dt=args.dt,
                      equilibrate=args.equilibrate, average=args.average,
                      progress=_progress_on(args)).compute(_scene(args, args.eps))
    sense = "clockwise" if sp.mean < 0 else "counterclockwise"
    print(f"emergent spin Omega = {sp.mean:+.5e} ± {sp.mean_err:.1e} rad/time ({sense}; "
          f"{sp.mean * args.period / (2 * 3.141592653589793):+.3e} turns per period), "
          f"particle std {sp.std:.2e}")
    if not args.quiet:
        y, om, _ = sp.layer_profile()
        print("layer profile (y, Omega):")
        for yy, oo in zip(y, om):
            print(f"  {yy:8.3f}  {oo:+.5e}")
    return 0


# ---------------------------------------------------------------------- registry
COMMANDS = [_add_moduli, _add_demo, cli_data.add_subparsers, cli_sweep.add_subparser]


def build_parser():
    parser = argparse.ArgumentParser(
        prog="chiralgran", description="Driven 2D granular matter with chiral friction.")
    from . import __version__
    parser.add_argument("--version", action="version", version=f"chiralgran {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
