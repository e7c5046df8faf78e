"""Where the points run: any :class:`concurrent.futures.Executor`.

:func:`executor_for` turns what the user passed into an executor and the number of points
to keep in flight:

* ``None`` or ``"local"``/``"pool"``: a local process pool (``spawn`` start method: the
  OpenMP runtime of the engine is not fork-safe), ``workers`` processes, each running one
  point at a time; its workers exit when the driver dies;
* ``"serial"``: the driver's own process, one point after another (debugging);
* a dask ``distributed.Client`` (its executor), a ``distributed.LocalCluster``, an address
  ``"tcp://HOST:8786"`` (a Client is opened and closed again), or ``"dask-local"`` (a
  ``LocalCluster`` of ``workers`` single-threaded worker processes, closed at the end);
* any other ``Executor`` (used as it is; ``workers`` tells how many points to keep in
  flight, default its ``_max_workers`` or the CPU count).

The engine runs one thread per point unless the scene sets ``model.nthreads``.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from .grid import SweepError

__all__ = ["Runner", "SerialExecutor", "executor_for", "local_pool"]


class SerialExecutor(Executor):
    """Runs each submitted call at once in the calling process."""

    def submit(self, fn, /, *args, **kwargs):
        fut = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:     # noqa: BLE001 - handed to the future
            fut.set_exception(exc)
        return fut


def _watch_parent(parent):
    """Worker initializer: exit when the driver (``parent``) is gone, so a killed driver
    leaves no pool processes behind."""
    def watch():
        import time
        while True:
            if os.getppid() != parent:
                os._exit(3)
            time.sleep(0.5)
    threading.Thread(target=watch, daemon=True, name="chiralgran-parent-watch").start()


def local_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """The default executor: ``workers`` (default: the CPU count) spawned processes."""
    n = workers or os.cpu_count() or 1
    return ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_watch_parent, initargs=(os.getpid(),))


class Runner:
    """An executor with what the sweep needs to know about it.

    Attributes
    ----------
    executor : concurrent.futures.Executor
    slots : int
        Points kept in flight.
    kind : str
        ``"pool"``, ``"serial"``, ``"dask"`` or ``"executor"``.
    owned : bool
        Created here (shut down by :meth:`close`; a broken pool is replaced).
    """

    def __init__(self, executor, slots, kind, owned, make=None, closers=(), threads=None):
        self.executor, self.slots, self.kind, self.owned = executor, int(slots), kind, owned
        self.threads = threads if threads is not None else self.slots
        self._make, self._closers = make, list(closers)

    @property
    def restartable(self) -> bool:
        return self._make is not None

    def probe(self):
        """Check that a local pool's workers start (run a no-op in one); raise
        :class:`SweepError` if they die at start-up (e.g. the main module cannot be
        re-imported by ``spawn``: a script read from stdin)."""
        if self.kind != "pool":
            return
        try:
            self.executor.submit(os.getpid).result()
        except BrokenProcessPool:
            raise SweepError("the worker processes of the local pool die at start-up (they "
                             "re-import the main module: run the script from a file, guard "
                             "it with if __name__ == '__main__', or pass executor='serial')"
                             ) from None

    def restart(self):
        """Replace a broken pool by a new one (and check that it starts)."""
        with contextlib.suppress(Exception):    # it is broken already
            self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._make()
        self.probe()

    def close(self, cancel=False):
        if self.owned:
            if self.kind == "dask":             # ClientExecutor.shutdown(wait) only
                self.executor.shutdown(wait=not cancel)
            else:
                self.executor.shutdown(wait=not cancel, cancel_futures=cancel)
        for c in reversed(self._closers):
            with contextlib.suppress(Exception):    # closing is best effort
                c.close()

    def describe(self) -> str:
        return {"pool": f"local pool of {self.slots} processes", "serial": "in-process",
                "dask": f"dask ({self.threads} worker threads)",
                "executor": type(self.executor).__name__}[self.kind]


def _dask_runner(client, closers=(), slots=None):
    """Points in flight: ``slots``, default twice the cluster's worker threads (the
    scheduler always has the next point at hand)."""
    nthreads = sum(client.nthreads().values()) if client.scheduler_info()["workers"] else 1
    return Runner(client.get_executor(pure=False), slots or max(1, 2 * nthreads), "dask",
                  True, closers=closers, threads=nthreads)


def _is_dask(obj, name):
    return type(obj).__name__ == name and type(obj).__module__.startswith("distributed")


def executor_for(executor=None, workers: int | None = None) -> Runner:
    """The :class:`Runner` of what was passed as ``executor`` (see the module docstring)."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise SweepError(f"workers must be a positive integer, got {workers!r}")
    if executor is None or (isinstance(executor, str) and executor in ("local", "pool")):
        n = workers or os.cpu_count() or 1
        return Runner(local_pool(n), n, "pool", True, make=lambda: local_pool(n))
    if isinstance(executor, str) and executor == "serial":
        return Runner(SerialExecutor(), 1, "serial", True)
    if isinstance(executor, str):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise SweepError("dask.distributed is not installed: pip install "
                             "'chiralgran[sweep]'") from None
        if executor == "dask-local":
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                   threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
            return _dask_runner(client, closers=(cluster, client))
        if "://" not in executor:
            raise SweepError(f"executor {executor!r}: give 'local', 'serial', 'dask-local', "
                             "a scheduler address 'tcp://HOST:8786' or an Executor")
        try:
            client = Client(executor, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"cannot reach the dask scheduler at {executor}: {exc}") from None
        return _dask_runner(client, closers=(client,), slots=workers)
    if _is_dask(executor, "Client"):
        return _dask_runner(executor, slots=workers)
    if _is_dask(executor, "LocalCluster") or hasattr(executor, "scheduler_address"):
        from distributed import Client
        client = Client(executor)
        return _dask_runner(client, closers=(client,))
    if _is_dask(executor, "ClientExecutor"):
        client = executor._client
        nthreads = sum(client.nthreads().values()) or 1
        return Runner(executor, workers or 2 * nthreads, "dask", False, threads=nthreads)
    if isinstance(executor, Executor):
        n = workers or getattr(executor, "_max_workers", None) or os.cpu_count() or 1
        return Runner(executor, n, "executor", False)
    raise SweepError(f"executor must be a concurrent.futures.Executor, a dask Client, "
                     f"'local', 'serial', 'dask-local' or 'tcp://HOST:PORT', got {executor!r}")
