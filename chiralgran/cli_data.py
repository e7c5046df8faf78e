"""``chiralgran run | resume | info | view``: the data-layer subcommands.

Hook into the main CLI with ``cli_data.add_subparsers(subparsers)``; every command is a
function of the parsed namespace returning an exit code (0 ok, 1 the run blew up, 2 bad
input).  ``python -m chiralgran.cli_data ...`` runs them standalone.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

__all__ = ["add_subparsers", "cmd_run", "cmd_resume", "cmd_info", "cmd_view", "main",
           "ProgressBar"]


class ProgressBar:
    """Observer showing a tqdm bar (steps/s, ETA); silent when not a TTY or ``quiet``.

    ``dyn.attach(ProgressBar(dyn, total), interval=ProgressBar.interval_for(total))``
    """

    def __init__(self, dyn, total, quiet=False, file=None):
        from tqdm import tqdm
        self.dyn = dyn
        self.start = int(dyn.nsteps)
        file = sys.stderr if file is None else file
        disable = quiet or not (hasattr(file, "isatty") and file.isatty())
        self.bar = tqdm(total=int(total), unit="step", unit_scale=True, dynamic_ncols=True,
                        disable=disable, file=file, desc="chiralgran")
        self._done = 0

    @staticmethod
    def interval_for(total):
        return int(max(1, min(1000, total // 100)))

    def __call__(self):
        done = int(self.dyn.nsteps) - self.start
        if done > self._done:
            self.bar.update(done - self._done)
            self._done = done

    def close(self):
        self()
        self.bar.close()


def _err(msg):
    print(f"chiralgran: error: {msg}", file=sys.stderr)


def _say(args, msg):
    if not getattr(args, "quiet", False):
        print(msg)


def _attach_outputs(dyn, out, extra, append, quiet, total):
    """Attach H5MD writer, checkpointer and progress bar; returns (writer, ckpt, bar)."""
    from .checkpoint import Checkpointer
    from .h5md import H5MDWriter
    writer = ckpt = None
    if out.get("h5md"):
        comp = None if out["compression"] == "none" else out["compression"]
        writer = H5MDWriter(out["h5md"], dyn.atoms, dyn=dyn, mode="a" if append else "w",
                            contacts=out["contacts"], compression=comp)
        dyn.attach(writer, interval=out["interval"])
    if out.get("checkpoint"):
        ckpt = Checkpointer(out["checkpoint"], dyn, extra=extra)
        dyn.attach(ckpt, interval=out["checkpoint_interval"])
    bar = ProgressBar(dyn, total, quiet=quiet)
    dyn.attach(bar, interval=ProgressBar.interval_for(total))
    return writer, ckpt, bar


def _drive_run(args, dyn, steps, out, extra, append):
    """Run with outputs; on a blow-up report where, keep the last good files."""
    from .dynamics import SimulationError
    writer, ckpt, bar = _attach_outputs(dyn, out, extra, append, args.quiet, steps)
    code = 0
    try:
        dyn.run(steps)
    except SimulationError as exc:
        code = 1
        bar.bar.close()
        _err(f"the run blew up: {exc}")
        if ckpt is not None and ckpt.last_step is not None:
            _err(f"last good checkpoint: {ckpt.path} (step {ckpt.last_step}); resume with "
                 f"a smaller dt, or inspect it with `chiralgran info {ckpt.path}`")
        elif ckpt is not None and os.path.exists(ckpt.path):
            _err(f"the checkpoint {ckpt.path} from before this run is kept")
    finally:
        if writer is not None:
            writer.close()
            if code:
                _err(f"trajectory {writer.path} keeps the frames written before the failure")
    if code == 0:
        bar.close()
        if ckpt is not None and ckpt.last_step != dyn.nsteps:
            ckpt()
        if out.get("extxyz") and writer is not None:
            from .export import write_extxyz
            from .h5md import read_h5md
            write_extxyz(out["extxyz"], read_h5md(writer.path))
        _say(args, f"done: step {dyn.nsteps}, t = {dyn.get_time():.6g}"
             + (f"; trajectory {writer.path}" if writer else "")
             + (f"; checkpoint {ckpt.path}" if ckpt else ""))
    return code


# ---------------------------------------------------------------------- commands
def cmd_run(args):
    """chiralgran run SCENE.toml"""
    from .scene import build_scene, load_scene
    scene = load_scene(args.scene)
    out = scene["output"]
    steps = scene["run"]["steps"] if args.steps is None else int(args.steps)
    if not args.overwrite:
        for key in ("h5md", "checkpoint"):
            if out[key] and os.path.exists(out[key]):
                raise FileExistsError(
                    f"output {out[key]} exists (scene.output.{key}); pass --overwrite to "
                    f"replace it, or continue with `chiralgran resume CHECKPOINT`")
    _, dyn = build_scene(scene)
    extra = {"scene": os.path.abspath(args.scene), "target_steps": steps, "output": out}
    _say(args, f"chiralgran run {args.scene}: {len(dyn.atoms)} discs, {steps} steps of "
               f"dt = {dyn.dt:g}, drive {dyn.drive!r}")
    return _drive_run(args, dyn, steps, out, extra, append=False)


def cmd_resume(args):
    """chiralgran resume CHECKPOINT [--steps N]"""
    from .checkpoint import load_dynamics
    dyn = load_dynamics(args.checkpoint)
    meta = dyn.checkpoint_meta
    extra = dict(meta.get("extra") or {})
    out = dict(extra.get("output") or {})
    if args.steps is not None:
        steps = int(args.steps)
        extra["target_steps"] = int(dyn.nsteps) + steps
    else:
        target = extra.get("target_steps")
        if target is None:
            raise ValueError(f"{args.checkpoint} does not record how many steps the run "
                             "should take; pass --steps N")
        steps = int(target) - int(dyn.nsteps)
    if steps <= 0:
        _say(args, f"nothing to do: the run is at step {dyn.nsteps}, its target "
                   f"{extra.get('target_steps')}; pass --steps N to go further")
        return 0
    out.setdefault("checkpoint", os.path.abspath(args.checkpoint))
    out.setdefault("checkpoint_interval", 1000)
    out.setdefault("interval", 100)
    out.setdefault("contacts", False)
    out.setdefault("compression", "gzip")
    if out.get("h5md") and not os.path.exists(out["h5md"]):
        _say(args, f"trajectory {out['h5md']} is missing; starting a new one")
    _say(args, f"resuming {args.checkpoint} at step {dyn.nsteps} (t = {dyn.get_time():.6g}) "
               f"for {steps} steps")
    return _drive_run(args, dyn, steps, out, extra, append=True)


def info_dict(path):
    """What a trajectory or checkpoint holds, as a JSON-able dict."""
    from .checkpoint import load_checkpoint
    from .h5md import H5MDReader, is_h5md
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path} does not exist")
    size = os.path.getsize(path)
    if is_h5md(path):
        with H5MDReader(path) as r:
            steps, times = r.steps, r.times
            d = {"file": path, "kind": "h5md trajectory", "bytes": size, "n": r.n,
                 "frames": len(r),
                 "steps": [int(steps[0]), int(steps[-1])] if len(r) else None,
                 "time": [float(times[0]), float(times[-1])] if len(r) else None,
                 "pbc": list(r.pbc[:2]), "observables": r.observables(),
                 "contacts": "chiralgran/contacts" in r.file,
                 "radius": [float(r.radius.min()), float(r.radius.max())],
                 "parameters": r.parameters}
        return d
    with open(path, "rb") as fh:
        head = fh.read(4)
    if head.startswith(b"PK"):
        meta, st = load_checkpoint(path)
        dm = meta["dynamics"]
        return {"file": path, "kind": "checkpoint", "bytes": size, "n": meta["n"],
                "step": dm["nsteps"], "time": dm["time"], "dt": dm["dt"],
                "scheme": dm["scheme"], "max_overlap": dm["max_overlap"],
                "contacts": int(np.count_nonzero(st["pair_state"])),
                "calculator": meta["calculator"], "drive": meta["drive"],
                "loads": len(meta["loads"]), "pbc": meta["atoms"]["pbc"],
                "format_version": ".".join(map(str, meta["format_version"])),
                "chiralgran_version": meta["chiralgran_version"],
                "target_steps": (meta.get("extra") or {}).get("target_steps"),
                "output": (meta.get("extra") or {}).get("output")}
    from ase.io import read
    try:
        frames = read(path, ":")
    except Exception as exc:
        raise ValueError(f"{path} is neither an H5MD trajectory, a chiralgran checkpoint nor "
                         f"a file ASE can read ({exc})") from exc
    a = frames[-1]
    return {"file": path, "kind": "ase file", "bytes": size, "n": len(a), "frames": len(frames),
            "arrays": sorted(a.arrays), "pbc": [bool(p) for p in a.pbc[:2]]}


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}={_fmt(x)}" for k, x in v.items())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def cmd_info(args):
    """chiralgran info FILE [--json]"""
    d = info_dict(args.file)
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        for k, v in d.items():
            if isinstance(v, dict) and v and k in ("parameters", "output"):
                print(f"{k}:")
                for kk, vv in v.items():
                    print(f"  {kk}: {_fmt(vv)}")
            else:
                print(f"{k}: {_fmt(v)}")
    return 0


def cmd_view(args):
    """chiralgran view FILE [--frame -1] [--color spin] [-o out.png] [--gif out.gif]"""
    from .view import load_frames, save_animation, save_png
    frames = load_frames(args.file)
    if not isinstance(frames, list):
        frames = [frames]
    if not frames:
        raise ValueError(f"{args.file} holds no frames")
    wrote = []
    if args.gif or args.mp4:
        sel = frames[slice(*[int(x) if x else None for x in args.frames.split(":")])] \
            if args.frames else frames
        for out in (args.gif, args.mp4):
            if out:
                save_animation(sel, out, color=args.color, fps=args.fps)
                wrote.append(out)
    if args.output or not wrote:
        out = args.output or os.path.splitext(os.path.basename(args.file))[0] + ".png"
        save_png(frames, out, frame=args.frame, color=args.color)
        wrote.append(out)
    _say(args, "wrote " + ", ".join(wrote))
    return 0


# ---------------------------------------------------------------------- parser
def _guard(func):
    def run(args):
        from .checkpoint import CheckpointError
        from .scene import SceneError
        try:
            return func(args)
        except (SceneError, CheckpointError, FileNotFoundError, FileExistsError,
                ValueError, TypeError, RuntimeError, OSError, KeyError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            _err(msg)
            return 2
    run.__name__ = func.__name__
    run.__doc__ = func.__doc__
    return run


def add_subparsers(subparsers):
    """Register run, resume, info and view on an argparse subparsers object."""
    from .view import QUANTITIES
    p = subparsers.add_parser("run", help="run a TOML scene file (docs/data.md)",
                              description="Build, drive, observe and write a run described "
                                          "by a TOML scene file (schema: docs/data.md).")
    p.add_argument("scene", help="scene file (.toml)")
    p.add_argument("--steps", type=int, help="override scene.run.steps")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or messages")
    p.set_defaults(func=_guard(cmd_run))

    p = subparsers.add_parser("resume", help="continue a run from its checkpoint")
    p.add_argument("checkpoint", help="checkpoint file written by `chiralgran run`")
    p.add_argument("--steps", type=int,
                   help="steps to run (default: up to the run's target)")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=_guard(cmd_resume))

    p = subparsers.add_parser("info", help="what a trajectory or checkpoint holds")
    p.add_argument("file")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_guard(cmd_info))

    p = subparsers.add_parser("view", help="render a frame (PNG) or an animation (GIF/MP4)")
    p.add_argument("file", help="H5MD trajectory, extxyz, or checkpoint")
    p.add_argument("--frame", type=int, default=-1, help="frame for the PNG (default last)")
    p.add_argument("--color", default="spin", choices=list(QUANTITIES),
                   help="per-disc quantity: " + ", ".join(f"{k} ({v})"
                                                          for k, v in QUANTITIES.items()))
    p.add_argument("-o", "--output", help="PNG file (default FILE stem + .png)")
    p.add_argument("--gif", help="write an animated GIF (pillow)")
    p.add_argument("--mp4", help="write an MP4 (needs ffmpeg: pip install 'chiralgran[video]')")
    p.add_argument("--frames", help="frame slice for animations, e.g. ::10")
    p.add_argument("--fps", type=int, default=10)
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=_guard(cmd_view))
    return subparsers


def main(argv=None):
    parser = argparse.ArgumentParser(prog="chiralgran")
    sub = parser.add_subparsers(dest="command", required=True)
    add_subparsers(sub)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":      # pragma: no cover
    sys.exit(main())
