"""``chiralgran sweep SWEEP.toml``: run a parameter sweep (schema: docs/data.md, "Sweep
files") on a local process pool or a dask cluster, resuming its store.

Exit codes: 0 every point run now finished, 1 some failed (their errors are printed and
stored), 2 bad input (the message names the key; nothing ran), 130 interrupted (the rows
written so far are kept; rerun to resume).
"""
from __future__ import annotations

import argparse
import os
import sys

__all__ = ["add_subparser", "cmd_sweep"]


def add_subparser(subparsers):
    """Register ``sweep`` on an argparse subparsers object."""
    p = subparsers.add_parser(
        "sweep", help="run a parameter sweep (SWEEP.toml) into one results store",
        description="Run every point of a sweep file that its store does not have yet, on a "
                    "local process pool (default) or a dask cluster, writing one row per "
                    "point as it finishes (schema: docs/data.md, 'Sweep files').")
    p.add_argument("sweep", help="sweep file (.toml)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="dask scheduler address, e.g. tcp://HOST:8786, or 'local' for a dask "
                        "LocalCluster of --workers processes (default: a local process pool)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the local pool or LocalCluster (default: the CPU "
                        "count); with a scheduler address: points kept in flight")
    p.add_argument("--retry-failed", action="store_true",
                   help="rerun the points recorded as failed")
    p.add_argument("--dry-run", action="store_true",
                   help="check the sweep file and say how many points would run")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


def _error(msg):
    print(f"chiralgran: error: {msg}", file=sys.stderr)
    return 2


def _dry_run(sweep, store, retry_failed):
    from .sweep import load
    status = {}
    if os.path.exists(store):
        t = load(store)
        status = dict(zip(t.meta["point_id"], t.meta["status"]))
    runs = sum(1 for p in sweep.points
               if status.get(p.id) not in ("done",) and
               (status.get(p.id) != "failed" or retry_failed))
    print(f"{sweep!r}\n{len(sweep)} points, {runs} to run, {len(sweep) - runs} in the store "
          f"({os.path.basename(store)})")
    return 0


def cmd_sweep(args):
    from .sweep import SweepError, SweepInterrupted, execute, load_sweep
    if args.workers is not None and args.workers < 1:
        return _error(f"--workers must be >= 1, got {args.workers}")
    try:
        sweep, store = load_sweep(args.sweep)
    except SweepError as exc:
        return _error(str(exc))
    if args.dry_run:
        try:
            return _dry_run(sweep, store, args.retry_failed)
        except SweepError as exc:
            return _error(str(exc))
    if args.scheduler is None:
        executor = None
    elif args.scheduler == "local":
        executor = "dask-local"
    else:
        executor = args.scheduler
    progress = not args.quiet and sys.stderr.isatty()
    try:
        report = execute(sweep, store, executor=executor, workers=args.workers,
                         retry_failed=args.retry_failed, progress=progress)
    except SweepError as exc:
        return _error(str(exc))
    except SweepInterrupted as exc:
        print(f"sweep: {exc.report.summary()}; rerun to resume -> {exc.report.store}",
              file=sys.stderr)
        return 130
    print(f"sweep: {report.summary()} -> {report.store}"
          + (f" [{report.executor}]" if report.executor else ""))
    for params, err in report.failures[:10]:
        desc = ", ".join(f"{k} = {v!r}" for k, v in params.items())
        print(f"  failed: {desc}: {err}")
    if len(report.failures) > 10:
        print(f"  ... and {len(report.failures) - 10} more (status 'failed' in the store)")
    for note in report.notes:
        print(f"  note: {note}")
    return 1 if report.failed else 0


if __name__ == "__main__":                     # pragma: no cover
    parser = argparse.ArgumentParser(prog="chiralgran")
    add_subparser(parser.add_subparsers(dest="command"))
    ns = parser.parse_args()
    sys.exit(ns.func(ns))
