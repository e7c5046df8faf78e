"""The driver of a sweep: skip what the store has, run the rest on an executor, write
every row as it arrives.

Resume is the default: rerunning a sweep skips the points whose row is ``done`` (and
``failed`` ones unless ``retry_failed``).  A point that raises is a failed row with the
library's message and the sweep goes on.  When a worker process of the local pool dies
(SIGKILL, segfault, out of memory) the pool is replaced and the points that were running
are rerun one at a time: one that kills its worker alone is recorded as failed, the others
are rerun (on dask the scheduler reschedules them itself, ``KilledWorker`` after its
allowed failures).
"""
from __future__ import annotations

import collections
import contextlib
import datetime
import time
from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

from .executor import executor_for
from .grid import SweepError
from .point import evaluate, provenance
from .spec import Sweep
from .store import ResultStore

__all__ = ["SweepInterrupted", "SweepReport", "execute", "run"]


@dataclass
class SweepReport:
    """What a sweep call did.

    Attributes
    ----------
    store : str
        The results file.
    total : int
        Points of the sweep.
    done, failed : int
        Points run by this call that finished / failed.
    skipped : int
        Points not run because the store has them (``skipped_failed`` of them failed
        earlier: ``retry_failed`` reruns them).
    other_rows : int
        Rows of the store that are not points of this sweep (earlier grids).
    failures : list of (dict, str)
        Parameters (grid values and seed) and error of every point that failed now.
    notes : list of str
        Warnings about the store (e.g. rows from several engine builds).
    wall_time : float
        Seconds.
    executor : str
        Where the points ran.
    interrupted : bool
        Stopped by Ctrl-C (rows written so far are in the store).
    """
    store: str
    total: int
    done: int = 0
    failed: int = 0
    skipped: int = 0
    skipped_failed: int = 0
    other_rows: int = 0
    failures: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    wall_time: float = 0.0
    executor: str = ""
    interrupted: bool = False

    def summary(self) -> str:
        """One line: done / failed / skipped."""
        s = (f"{self.done} done, {self.failed} failed, {self.skipped} skipped "
             f"(of {self.total} points")
        if self.skipped_failed:
            s += f"; {self.skipped_failed} of the skipped failed before: --retry-failed reruns them"
        s += f") in {self.wall_time:.1f} s"
        if self.interrupted:
            s += ", interrupted"
        return s

    def table(self):
        """The store as a :class:`~chiralgran.sweep.Table`."""
        from .table import load
        return load(self.store)


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; ``report`` says what was written."""

    def __init__(self, report):
        super().__init__(report.summary())
        self.report = report


def run(scene, grid, measure, store, executor=None, seeds=None, protocol=None, builder=None,
        workers: int | None = None, retry_failed: bool = False,
        progress: bool = False) -> SweepReport:
    """Run a parameter sweep into a results store, resuming what is there.

    Parameters
    ----------
    scene : str, dict or callable
        A TOML scene file, a scene dict, or ``scene(**params[, seed=])`` returning
        ``ase.Atoms`` (with a calculator) or a ``DrivenDynamics``
        (:class:`~chiralgran.sweep.Sweep`).
    grid : Grid or dict
        ``name -> values`` (product); :class:`~chiralgran.sweep.Grid` for zipped axes.
    measure : {"spin", "elastic"}, EmergentSpin, ElasticTensor or callable
        What is measured at every point; a callable ``measure(dyn, **protocol)`` returns a
        dict of numbers.
    store : str
        The HDF5 results file (created, or resumed).
    executor : Executor, dask Client, str, optional
        Where the points run (:func:`chiralgran.sweep.executor_for`): a local process pool
        by default, ``"serial"``, a dask ``Client``, ``"tcp://HOST:8786"``,
        ``"dask-local"``.
    seeds : sequence of int, optional
        Repeats of every point (default ``[0]``).
    protocol, builder : dict, optional
        Fixed measurement / builder settings.
    workers : int, optional
        Processes of the local pool (default: the CPU count); points in flight otherwise.
    retry_failed : bool
        Rerun points recorded as failed.
    progress : bool
        tqdm bar over the points.

    Returns
    -------
    SweepReport

    Raises
    ------
    SweepError
        A malformed sweep (before anything runs), a locked or foreign store.
    SweepInterrupted
        On Ctrl-C, after the rows that finished are written.
    """
    sweep = Sweep(scene, grid, measure, protocol=protocol, seeds=seeds, builder=builder)
    return execute(sweep, store, executor=executor, workers=workers,
                   retry_failed=retry_failed, progress=progress)


def _lost(task, message):
    """The output of a point whose run was lost (worker died, executor error)."""
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")
    meta = dict(status="failed", error=message, traceback="", warnings="",
                wall_time=float("nan"), cpu_time=float("nan"), started="", finished=now,
                pid=-1, worker="",
                **dict(provenance(), host=""))
    return {"id": task["id"], "meta": meta, "results": {}}


def execute(sweep: Sweep, store: str, executor=None, workers: int | None = None,
            retry_failed: bool = False, progress: bool = False,
            on_row=None) -> SweepReport:
    """Run a checked :class:`~chiralgran.sweep.Sweep` into ``store`` (see :func:`run`);
    ``on_row(row)`` is called after each row is written."""
    from tqdm.auto import tqdm
    t0 = time.perf_counter()
    report = SweepReport(store=str(store), total=len(sweep))
    order = {p.id: p.index for p in sweep.points}
    description = sweep.to_dict()
    with ResultStore(store) as st:
        report.store = st.path
        todo = collections.deque()
        for p, task in zip(sweep.points, sweep.tasks):
            status = st.status(p.id)
            if status == "done" or (status == "failed" and not retry_failed):
                report.skipped += 1
                report.skipped_failed += status == "failed"
            else:
                todo.append((p, task))
        report.other_rows = len(set(st.rows) - set(order))
        if not todo:
            report.wall_time = time.perf_counter() - t0
            _notes(st, report)
            return report
        runner = executor_for(executor, workers)
        try:
            runner.probe()
        except SweepError:
            runner.close(cancel=True)
            raise
        report.executor = runner.describe()
        bar = tqdm(total=len(todo), disable=not progress, desc="sweep", unit="point",
                   dynamic_ncols=True)
        inflight, suspects, cancel, unwritten = {}, collections.deque(), False, []

        def record(p, out):
            old = st.get(p.id)
            attempts = (old["meta"].get("attempts", 0) if old else 0) + 1
            meta = dict(point_id=p.id, seed=p.seed, index=p.index, measure=sweep.measure_name,
                        attempts=attempts, **out["meta"])
            row = {"params": dict(p.params), "results": dict(out["results"]), "meta": meta}
            st.put(row, write=False)
            unwritten.append(row)
            if meta["status"] == "done":
                report.done += 1
            else:
                report.failed += 1
                report.failures.append((_label(sweep, p), meta["error"]))

        def flush():
            """Write the rows that arrived since the last write (one atomic rewrite)."""
            if not unwritten:
                return
            st.write(order, description)
            bar.update(len(unwritten))
            bar.set_postfix(done=report.done, failed=report.failed, refresh=False)
            for row in unwritten:
                if on_row is not None:
                    on_row(row)
            unwritten.clear()

        def submit(queue, alone):
            """Submit the next point of ``queue``; False (point put back) if the pool is
            broken."""
            p, task = queue.popleft()
            try:
                inflight[runner.executor.submit(evaluate, task)] = (p, task, alone)
            except BrokenProcessPool:
                queue.appendleft((p, task))
                return False
            return True

        def collect(futures, broken):
            for fut in futures:
                p, task, alone = inflight.pop(fut)
                try:
                    out = fut.result()
                except BrokenProcessPool:
                    broken.append((p, task, alone))
                    continue
                except Exception as exc:           # noqa: BLE001 - KilledWorker, pickling
                    out = _lost(task, f"{type(exc).__name__}: {exc}")
                record(p, out)

        try:
            while todo or inflight or suspects:
                ok = True
                if suspects:                       # after a worker died: one at a time
                    if not inflight:
                        ok = submit(suspects, True)
                else:
                    while ok and todo and len(inflight) < runner.slots:
                        ok = submit(todo, False)
                broken = []
                if inflight:
                    finished, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                    collect(finished, broken)
                    flush()
                if not (broken or not ok):
                    continue
                # a worker died: the pool fails every point in flight (some may have
                # finished just before); wait for all of them, keep what finished
                collect(wait(list(inflight)).done, broken)
                flush()
                if not runner.restartable:
                    for p, task, _ in broken:
                        record(p, _lost(task, "BrokenProcessPool: the executor broke while "
                                              "running this point (a worker process died)"))
                    flush()
                    raise SweepError("the executor broke (a worker process died); the points "
                                     "that were running are recorded as failed; rerun with "
                                     "--retry-failed")
                runner.restart()
                for p, task, alone in broken:
                    if alone:
                        record(p, _lost(task, "WorkerDied: the worker process died while "
                                              "running this point alone (killed, crashed "
                                              "or out of memory)"))
                    else:
                        suspects.append((p, task))
                flush()
        except BaseException as exc:
            with contextlib.suppress(Exception):
                flush()              # rows that arrived before the exception
            cancel = True
            if isinstance(exc, KeyboardInterrupt):
                report.interrupted = True
                raise SweepInterrupted(report) from None
            raise
        finally:
            bar.close()
            runner.close(cancel=cancel or bool(inflight))
            report.wall_time = time.perf_counter() - t0
            _notes(st, report)
    return report


def _label(sweep, p):
    vals = {n: p.params.get(n) for n in sweep.grid.names}
    if len(sweep.seeds) > 1:
        vals["seed"] = p.seed
    return vals


def _notes(st, report):
    ids = {r["meta"].get("engine_id") for r in st.rows.values()
           if r["meta"].get("status") == "done"}
    if len(ids) > 1:
        report.notes.append(f"the store has rows from {len(ids)} engine builds "
                            f"({', '.join(sorted(map(str, ids)))}): compare before mixing them")
    if report.other_rows:
        report.notes.append(f"{report.other_rows} rows of the store are not points of this "
                            "sweep (an earlier grid); they are kept")
