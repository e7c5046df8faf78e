"""``chiralgran run | resume | info | export | view``: the data-layer subcommands.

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

__all__ = [
    "ProgressBar",
    "add_subparsers",
    "cmd_export",
    "cmd_info",
    "cmd_resume",
    "cmd_run",
    "cmd_view",
    "main",
]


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


#: the files a run writes, keys of the scene's [output] section
OUTPUT_FILES = ("h5md", "gsd", "checkpoint", "extxyz")
#: exit code of a run stopped by Ctrl-C (128 + SIGINT, as a shell reports it)
EXIT_INTERRUPTED = 130


def _inside(path, folder):
    """True if ``path`` is ``folder`` or below it (both absolute)."""
    path, folder = os.path.normpath(path), os.path.normpath(folder)
    return os.path.commonpath([path, folder]) == folder


def _run_files(out):
    return [out[k] for k in OUTPUT_FILES if out.get(k)]


def _attach_outputs(dyn, out, extra, append, quiet, total, stop):
    """Attach trajectory writers, checkpointer, progress bar and the Ctrl-C check ``stop``
    (last, so that every other observer has seen a step before the run stops at it);
    returns (writers, ckpt, bar)."""
    from .checkpoint import Checkpointer
    writers, ckpt = [], None
    if out.get("h5md"):
        from .h5md import H5MDWriter
        comp = None if out["compression"] == "none" else out["compression"]
        w = H5MDWriter(out["h5md"], dyn.atoms, dyn=dyn, mode="a" if append else "w",
                       contacts=out["contacts"], compression=comp,
                       dimension=out.get("h5md_dimension", 2))
        writers.append(w)
        dyn.attach(w, interval=out["interval"])
    if out.get("gsd"):
        from .gsd import GSDWriter
        w = GSDWriter(out["gsd"], dyn.atoms, dyn=dyn, mode="a" if append else "w",
                      precision=out.get("gsd_precision", "single"))
        writers.append(w)
        dyn.attach(w, interval=out["interval"])
    if out.get("checkpoint"):
        ckpt = Checkpointer(out["checkpoint"], dyn, extra=extra)
        dyn.attach(ckpt, interval=out["checkpoint_interval"])
    bar = ProgressBar(dyn, total, quiet=quiet)
    dyn.attach(bar, interval=ProgressBar.interval_for(total))
    dyn.attach(stop, interval=ProgressBar.interval_for(total))
    return writers, ckpt, bar


class _Stopped(Exception):
    """Raised by :class:`_StopRequest` at an observer call after Ctrl-C."""


class _StopRequest:
    """SIGINT handling of a run: the first Ctrl-C asks the run to stop at the next call of
    this observer (a step every other observer has seen: the state is consistent and can
    be checkpointed); a second Ctrl-C interrupts at once."""

    def __init__(self):
        self.asked = False
        self._old = None

    def _handler(self, signum, frame):
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True

    def __enter__(self):
        import signal
        import threading
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc):
        import signal
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None

    def __call__(self):
        if self.asked:
            raise _Stopped


def _export_at_end(out, writers):
    """The end-of-run export of the trajectory to extxyz (atomic)."""
    if not out.get("extxyz"):
        return
    from .export import write_extxyz
    from .h5md import read_h5md
    h5 = next(w.path for w in writers if w.path == out.get("h5md"))
    write_extxyz(out["extxyz"], read_h5md(h5))


def _drive_run(args, dyn, steps, out, extra, append):
    """Run with outputs; on a blow-up or Ctrl-C report where, keep the last good files."""
    from .dynamics import SimulationError
    code = 0
    with _StopRequest() as stop:
        writers, ckpt, bar = _attach_outputs(dyn, out, extra, append, args.quiet, steps, stop)
        try:
            dyn.run(steps)
        except SimulationError as exc:
            code = 1
            bar.bar.close()
            _err(f"the run blew up: {exc}")
            if ckpt is not None and ckpt.last_step is not None:
                _err(f"last good checkpoint: {ckpt.path} (step {ckpt.last_step}); resume "
                     f"with a smaller dt, or inspect it with `chiralgran info {ckpt.path}`")
            elif ckpt is not None and os.path.exists(ckpt.path):
                _err(f"the checkpoint {ckpt.path} from before this run is kept")
        except _Stopped:
            code = EXIT_INTERRUPTED
            bar.bar.close()
            if ckpt is not None:
                ckpt()                     # the state is consistent at an observer step
            _interrupted(dyn, ckpt, writers, at_observer=True)
        except KeyboardInterrupt:
            code = EXIT_INTERRUPTED
            bar.bar.close()
            _interrupted(dyn, ckpt, writers, at_observer=False)
        finally:
            for w in writers:
                w.close()
            if code == 1:
                for w in writers:
                    _err(f"trajectory {w.path} keeps the frames written before the failure")
    if code == 0:
        bar.close()
        if ckpt is not None and ckpt.last_step != dyn.nsteps:
            ckpt()
        _export_at_end(out, writers)
        _say(args, f"done: step {dyn.nsteps}, t = {dyn.get_time():.6g}"
             + "".join(f"; trajectory {w.path}" for w in writers)
             + (f"; checkpoint {ckpt.path}" if ckpt else ""))
    return code


def _interrupted(dyn, ckpt, writers, at_observer):
    where = (f"interrupted at step {dyn.nsteps} (t = {dyn.get_time():.6g})" if at_observer
             else f"interrupted near step {dyn.nsteps}")
    if ckpt is not None and ckpt.last_step is not None:
        keep = (f"checkpoint {ckpt.path} at step {ckpt.last_step}; continue with "
                f"`chiralgran resume {ckpt.path}`")
    elif ckpt is not None and os.path.exists(ckpt.path):
        keep = (f"checkpoint {ckpt.path} from before this run is kept; continue with "
                f"`chiralgran resume {ckpt.path}`")
    else:
        keep = "no checkpoint (scene.output.checkpoint), so the run cannot be resumed"
    traj = "".join(f"; {w.path} keeps its frames" for w in writers)
    _err(f"{where}: {keep}{traj}")


def _check_run_outputs(out, overwrite):
    """The overwrite policy for `run`, and the run-folder rule: with a checkpoint, every
    output lies in the checkpoint's folder or below, where `resume` finds it again."""
    from .runfiles import check_outputs
    from .scene import SceneError
    check_outputs({f"scene.output.{k}": out.get(k) for k in OUTPUT_FILES}, overwrite)
    ck = out.get("checkpoint")
    if ck:
        root = os.path.dirname(ck)
        for k in OUTPUT_FILES:
            if out.get(k) and not _inside(out[k], root):
                raise SceneError(
                    f"scene.output.{k} ({out[k]}) is not in the folder of "
                    f"scene.output.checkpoint ({root}) or below it: `chiralgran resume` "
                    "finds a run's files relative to its checkpoint, so keep them together")
    if out.get("extxyz") and not out.get("h5md"):
        raise SceneError("scene.output.extxyz exports the trajectory at the end of the run: "
                         "set scene.output.h5md too")
    _check_gsd_installed(out)


def _check_gsd_installed(out):
    import importlib.util
    if out.get("gsd") and importlib.util.find_spec("gsd") is None:
        from .scene import SceneError
        raise SceneError("scene.output.gsd needs the gsd package: pip install gsd (or pip "
                         "install 'chiralgran[gsd]')")


def _relative_outputs(out):
    """The output settings as stored in the checkpoint: file names relative to the
    checkpoint's folder (a copied or moved run folder resumes into its own files)."""
    root = os.path.dirname(out["checkpoint"]) if out.get("checkpoint") else None
    rel = dict(out)
    for k in OUTPUT_FILES:
        if rel.get(k) and root:
            rel[k] = os.path.relpath(rel[k], root)
    return rel


def _resolved_outputs(stored, ckpt):
    """Output paths of a resumed run: the stored names, relative to the folder of the
    checkpoint being resumed; anything outside that folder is refused.  The checkpoint
    written is always ``ckpt`` itself, whatever the file records."""
    from .checkpoint import CheckpointError
    root = os.path.dirname(ckpt)
    old_ck = stored.get("checkpoint")
    # checkpoints of chiralgran <= 0.1.0 stored absolute paths (their folder: old_ck's)
    legacy_root = os.path.dirname(old_ck) if isinstance(old_ck, str) and \
        os.path.isabs(old_ck) else None
    out = dict(stored)
    out["checkpoint"] = ckpt
    for k in OUTPUT_FILES:
        if k == "checkpoint" or not stored.get(k):
            out[k] = None if k != "checkpoint" else ckpt
            continue
        p = stored[k]
        if not isinstance(p, str):
            raise CheckpointError(f"{ckpt}: output {k} = {p!r} is not a file name")
        if os.path.isabs(p) and legacy_root and _inside(p, legacy_root):
            p = os.path.relpath(p, legacy_root)
        norm = os.path.normpath(p)
        if os.path.isabs(norm) or norm == ".." or norm.startswith(".." + os.sep):
            raise CheckpointError(
                f"{ckpt} names the output {k} = {p!r}, outside the checkpoint's folder; "
                "a resumed run writes only next to its checkpoint (restart from the scene "
                "file to write elsewhere)")
        out[k] = os.path.join(root, norm)
    return out


def _prepare_outputs(out):
    """Create the folders of the outputs, lock the run (one writer), remove the stale
    temporaries of its files; returns the lock (held until the process ends)."""
    from .runfiles import RunLock, remove_stale_temporaries
    files = _run_files(out)
    lock = RunLock(files)
    for p in files:
        remove_stale_temporaries(p)
    return lock


def _make_folders(out):
    for p in _run_files(out):
        os.makedirs(os.path.dirname(p), exist_ok=True)


def _check_steps(steps, what="--steps"):
    if steps is not None and int(steps) < 0:
        raise ValueError(f"{what} must be >= 0, got {steps}")


# ---------------------------------------------------------------------- commands
def cmd_run(args):
    """chiralgran run SCENE.toml"""
    from .scene import build_scene, load_scene
    _check_steps(args.steps)
    scene = load_scene(args.scene)
    out = scene["output"]
    steps = scene["run"]["steps"] if args.steps is None else int(args.steps)
    _check_run_outputs(out, args.overwrite)
    _, dyn = _build(build_scene, scene)
    _make_folders(out)
    lock = _prepare_outputs(out)
    root = os.path.dirname(out["checkpoint"]) if out.get("checkpoint") else os.getcwd()
    extra = {"scene": os.path.relpath(os.path.abspath(args.scene), root),
             "target_steps": steps, "output": _relative_outputs(out),
             "paths": "relative to the checkpoint's folder"}
    _say(args, f"chiralgran run {args.scene}: {len(dyn.atoms)} discs, {steps} steps of "
               f"dt = {dyn.dt:g}, drive {dyn.drive!r}")
    try:
        return _drive_run(args, dyn, steps, out, extra, append=False)
    finally:
        lock.release()


def _build(build_scene, scene):
    """build_scene with its warnings (e.g. a large dt) printed as one line each."""
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = build_scene(scene)
    for w in caught:
        print(f"chiralgran: warning: {w.message}", file=sys.stderr)
    return res


def cmd_resume(args):
    """chiralgran resume CHECKPOINT [--steps N]"""
    from .checkpoint import load_checkpoint, load_dynamics
    _check_steps(args.steps)
    ckpt = os.path.abspath(args.checkpoint)
    meta, _ = load_checkpoint(ckpt)
    extra = dict(meta.get("extra") or {})
    out = _resolved_outputs(dict(extra.get("output") or {}), ckpt)
    _check_resume_outputs(out)
    _make_folders(out)
    lock = _prepare_outputs(out)
    try:
        dyn = load_dynamics(ckpt)          # under the lock: the state no one else writes
        meta = dyn.checkpoint_meta
        extra = dict(meta.get("extra") or {})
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
        for k, v in (("checkpoint_interval", 1000), ("interval", 100), ("contacts", False),
                     ("compression", "gzip")):
            out.setdefault(k, v)
        extra["output"] = _relative_outputs(out)
        extra["paths"] = "relative to the checkpoint's folder"
        for k in ("h5md", "gsd"):
            if out.get(k) and not os.path.exists(out[k]):
                _say(args, f"trajectory {out[k]} is missing; starting a new one")
        _say(args, f"resuming {args.checkpoint} at step {dyn.nsteps} "
                   f"(t = {dyn.get_time():.6g}) for {steps} steps")
        return _drive_run(args, dyn, steps, out, extra, append=True)
    finally:
        lock.release()


def _check_resume_outputs(out):
    """A resumed run appends only to files of its own kind."""
    _check_gsd_installed(out)
    from .h5md import is_h5md
    if out.get("h5md") and os.path.exists(out["h5md"]) and not is_h5md(out["h5md"]):
        raise ValueError(f"{out['h5md']} (the run's trajectory) exists but is not an H5MD "
                         "trajectory; move it away to let the run write a new one")
    if out.get("gsd") and os.path.exists(out["gsd"]):
        from .gsd import is_gsd
        if not is_gsd(out["gsd"]):
            raise ValueError(f"{out['gsd']} (the run's GSD trajectory) exists but is not a "
                             "GSD file; move it away to let the run write a new one")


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
    from .gsd import GSDReader, is_gsd
    if is_gsd(path):
        with GSDReader(path) as r:
            steps = r.steps
            first = r[0] if len(r) else None
            return {"file": path, "kind": "gsd trajectory", "bytes": size,
                    "n": len(first) if first is not None else 0, "frames": len(r),
                    "steps": [int(steps[0]), int(steps[-1])] if len(r) else None,
                    "pbc": list(r.pbc[:2]), "parameters": r.parameters}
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
                "loads": meta["loads"], "pbc": meta["atoms"]["pbc"],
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


def _frame_slice(text):
    try:
        parts = [int(x) if x.strip() else None for x in text.split(":")]
        if not 1 <= len(parts) <= 3:
            raise ValueError
        return slice(*parts) if len(parts) > 1 else slice(parts[0], parts[0] + 1 or None)
    except ValueError:
        raise ValueError(f"--frames {text!r} is not a slice: give start:stop:step, e.g. ::10 "
                         "or 100:200") from None


def cmd_view(args):
    """chiralgran view FILE [--frame -1] [--color spin] [-o out.png] [--gif out.gif]"""
    from .runfiles import atomic_output, check_outputs
    from .view import _animation_writer, open_frames, save_animation, save_png
    anims = [a for a in (args.gif, args.mp4) if a]
    png = args.output or (None if anims else
                          os.path.splitext(os.path.basename(args.file))[0] + ".png")
    check_outputs({"-o": png, "--gif": args.gif, "--mp4": args.mp4}, args.overwrite)
    for a in anims:
        _animation_writer(a, args.fps)             # refuse a bad name or missing ffmpeg now
    sel = _frame_slice(args.frames) if args.frames else slice(None)
    progress = not args.quiet and sys.stderr.isatty()
    wrote = []
    with open_frames(args.file) as frames:
        n = len(frames)
        if n == 0:
            raise ValueError(f"{args.file} holds no frames")
        if args.color == "dangle" and n < 2:
            raise ValueError(f"--color dangle is the angle change between frames and "
                             f"{args.file} has one frame: use --color spin")
        if png and not -n <= args.frame < n:
            raise ValueError(f"--frame {args.frame} is out of range: {args.file} has {n} "
                             f"frames (0 .. {n - 1}, or -1 for the last)")
        if anims:
            idx = range(n)[sel]
            if not len(idx):
                raise ValueError(f"--frames {args.frames} selects no frame of the {n} in "
                                 f"{args.file}")
            drawn = [frames[k] for k in idx]            # only the frames drawn are read
            before = (frames[idx[0] - idx.step] if args.color == "dangle"
                      and 0 <= idx[0] - idx.step < n else None)
            for out in anims:
                with atomic_output(out) as tmp:
                    save_animation(drawn, tmp, color=args.color, fps=args.fps,
                                   before=before, progress=progress)
                wrote.append(out)
        if png:
            with atomic_output(png) as tmp:
                save_png(frames, tmp, frame=args.frame, color=args.color)
            wrote.append(png)
    _say(args, "wrote " + ", ".join(wrote))
    return 0


def cmd_export(args):
    """chiralgran export RUN --to OUT.extxyz|OUT.gsd [--frames a:b:c]"""
    from .export import export_frames
    from .runfiles import check_outputs
    ext = os.path.splitext(args.to)[1].lower()
    if ext not in (".extxyz", ".xyz", ".gsd"):
        raise ValueError(f"--to {args.to}: give a file ending in .extxyz, .xyz or .gsd")
    check_outputs({"--to": args.to}, args.overwrite)
    if os.path.abspath(args.to) == os.path.abspath(args.file):
        raise ValueError("--to names the file being exported")
    sel = _frame_slice(args.frames) if args.frames else slice(None)
    n = export_frames(args.file, args.to, sel, precision=args.precision)
    _say(args, f"wrote {n} frames to {args.to}")
    return 0


# ---------------------------------------------------------------------- parser
def _guard(func):
    def run(args):
        from .checkpoint import CheckpointError
        from .scene import SceneError
        try:
            return func(args)
        except (SceneError, CheckpointError, FileNotFoundError, FileExistsError,
                ValueError, TypeError, RuntimeError, OSError, KeyError, ImportError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            _err(" ".join(str(msg).split("\n")))
            return 2
        except MemoryError:
            _err("out of memory: the scene or file is too large for this machine")
            return 2
        except KeyboardInterrupt:
            _err("interrupted")
            return EXIT_INTERRUPTED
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
    p.add_argument("--overwrite", action="store_true",
                   help="replace existing output files (default: refuse)")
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

    p = subparsers.add_parser("export", help="write frames of a run to extxyz or GSD",
                              description="Export frames of a trajectory (H5MD, GSD, "
                              "extxyz) or checkpoint to extended XYZ (ASE, OVITO; full "
                              "precision) or GSD (HOOMD, OVITO, freud, MDAnalysis); the "
                              "target's extension picks the format (docs/data.md).")
    p.add_argument("file", help="H5MD trajectory, GSD, extxyz or checkpoint")
    p.add_argument("--to", required=True, help="output file: .extxyz, .xyz or .gsd")
    p.add_argument("--frames", help="frame slice start:stop:step, e.g. ::10 (default all)")
    p.add_argument("--precision", choices=("single", "double"), default="single",
                   help="GSD float precision: single is HOOMD's schema every reader opens; "
                        "double needs gsd >= 5 / OVITO >= 3.15.2 (default %(default)s)")
    p.add_argument("--overwrite", action="store_true", help="replace --to if it exists")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(func=_guard(cmd_export))

    p = subparsers.add_parser("view", help="render a frame (PNG) or an animation (GIF/MP4)")
    p.add_argument("file", help="H5MD or GSD trajectory, extxyz, or checkpoint")
    p.add_argument("--frame", type=int, default=-1, help="frame for the PNG (default last)")
    p.add_argument("--color", default="spin", choices=list(QUANTITIES),
                   help="per-disc quantity: " + ", ".join(f"{k} ({v})"
                                                          for k, v in QUANTITIES.items()))
    p.add_argument("-o", "--output", help="PNG file (default FILE stem + .png)")
    p.add_argument("--gif", help="write an animated GIF (pillow)")
    p.add_argument("--mp4", help="write an MP4 (needs ffmpeg: pip install 'chiralgran[video]')")
    p.add_argument("--frames", help="frame slice for animations, e.g. ::10")
    p.add_argument("--fps", type=int, default=10)
    p.add_argument("--overwrite", action="store_true",
                   help="replace existing pictures (default: refuse)")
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
