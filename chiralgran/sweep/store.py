"""The results store of a sweep: one HDF5 file, one row per point.

Layout (format ``chiralgran-sweep`` 1)::

    /            attrs: format, format_version, n_rows, sweep (JSON of the last sweep),
                        written_by (chiralgran version), updated (UTC ISO 8601)
    /params      (n_rows,) compound: every parameter of the point (model.eps, ...)
    /results     (n_rows,) compound: what the measure returned (X_err: the error of X)
    /meta        (n_rows,) compound: point_id, index, seed, status, error, traceback,
                 warnings, attempts, measure, wall_time, cpu_time, started, finished,
                 host, pid, worker, chiralgran_version, engine_id, commit

Each group is one table (a compound dataset, one field per column: ``f["results"]
["Omega"]`` is a column, ``f["results"][()]`` a numpy record array); fields are bool,
int64, float64 or UTF-8 strings.  A column that some rows lack (e.g. the results of a
failed point) is float64 with NaN there, strings are ``""``; the dataset's ``kinds``
attribute (JSON) keeps every column's logical type.

Crash safety: the driver is the only writer.  It holds an exclusive lock on
``STORE.lock`` (``fcntl.flock``, released by the OS if the driver dies) for the whole
sweep, and after every finished point it writes the complete table to ``STORE.tmp-PID``,
fsyncs it and renames it over the store (``os.replace``, atomic on POSIX).  A kill at any
moment leaves the previous complete store, so at most the points that were running are
lost; readers always see a complete table.
"""
from __future__ import annotations

import datetime
import glob
import json
import math
import os
import socket

import numpy as np

from ..runfiles import fsync_dir
from .grid import SweepError

try:
    import fcntl
except ImportError:                     # pragma: no cover - Windows: no lock
    fcntl = None

__all__ = ["FORMAT", "FORMAT_VERSION", "GROUPS", "ResultStore", "read_columns"]

FORMAT = "chiralgran-sweep"
_MISSING = object()
FORMAT_VERSION = 1
GROUPS = ("params", "results", "meta")


_KIND_OF_TYPE = {bool: "bool", np.bool_: "bool", int: "int", float: "float", str: "str"}


def _kind(values):
    """Logical type of the present values of a column."""
    kinds = {_KIND_OF_TYPE.get(t, "json") for t in {type(v) for v in values}}
    if not kinds:
        return "float"
    for kind, allowed in (("bool", {"bool"}), ("int", {"bool", "int"}),
                          ("float", {"bool", "int", "float"}), ("str", {"str"})):
        if kinds <= allowed:
            return kind
    return "json"


def _encode(values, present):
    """(numpy dtype, array, kind) of one column; ``values[i]`` is ignored where not
    ``present[i]``."""
    import h5py
    kind = _kind([v for v, p in zip(values, present) if p] if not all(present) else values)
    complete = all(present)
    if kind in ("str", "json"):
        enc = (lambda v: v) if kind == "str" else json.dumps
        blank = "" if kind == "str" else "null"
        data = np.array([enc(v) if p else blank for v, p in zip(values, present)],
                        dtype=object)
        return h5py.string_dtype(), data, kind
    if complete and kind == "bool":
        return np.dtype(bool), np.array(values, dtype=bool), kind
    if complete and kind == "int":
        return np.dtype(np.int64), np.array(values, dtype=np.int64), kind
    if complete:
        return np.dtype(np.float64), np.array(values, dtype=np.float64), kind
    return np.dtype(np.float64), np.array([float(v) if p else math.nan for v, p in
                                           zip(values, present)], dtype=np.float64), kind


def _decode(raw, kind):
    """Python values of a stored column (``None`` where missing)."""
    if kind in ("str", "json"):
        vals = [v.decode() if isinstance(v, bytes) else str(v) for v in raw]
        return [json.loads(v) for v in vals] if kind == "json" else vals
    if raw.dtype == np.float64 and kind in ("bool", "int"):
        cast = bool if kind == "bool" else int
        return [None if math.isnan(v) else cast(v) for v in raw]
    return [v.item() for v in raw]


def read_columns(path):
    """``(attrs, {group: {name: (array, kind)}})`` of a store file (no lock needed)."""
    import h5py
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise SweepError(f"sweep store {path} does not exist") from None
    except OSError as exc:
        raise SweepError(f"{path} is not a readable HDF5 file ({exc}); it is not a sweep "
                         "store") from None
    with f:
        fmt = f.attrs.get("format", "")
        fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
        if fmt != FORMAT:
            raise SweepError(f"{path} is not a chiralgran sweep store (format attribute "
                             f"{fmt!r}); name another file for the store")
        ver = int(f.attrs.get("format_version", 0))
        if ver > FORMAT_VERSION:
            raise SweepError(f"{path} has sweep store format {ver}, newer than this "
                             f"chiralgran reads ({FORMAT_VERSION}); update chiralgran")
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        cols = {}
        for g in GROUPS:
            cols[g] = {}
            if g in f:
                ds = f[g]
                kinds = json.loads(ds.attrs.get("kinds", "{}"))
                table = ds[()]
                for name in table.dtype.names:
                    cols[g][name] = (table[name], kinds.get(name, "float"))
    return attrs, cols


class ResultStore:
    """The results file of a sweep, opened by its one writer (the driver).

    Parameters
    ----------
    path : str
        The HDF5 file (created if missing).

    Use as a context manager: it locks the store, reads the rows already there and
    releases the lock on exit.  :meth:`put` replaces the file atomically.
    """

    def __init__(self, path):
        self.path = os.path.abspath(os.fspath(path))
        self.rows = {}           # point id -> {"params": {}, "results": {}, "meta": {}}
        self._lock_fd = None
        self.attrs = {}

    # -------------------------------------------------------------- locking
    def _acquire(self):
        folder = os.path.dirname(self.path)
        if not os.path.isdir(folder):
            raise SweepError(f"the folder of the store {self.path} does not exist; create it "
                             "or name another store")
        if fcntl is None:                       # pragma: no cover
            return
        lock = self.path + ".lock"
        for _ in range(10):
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                try:
                    who = os.pread(fd, 200, 0).decode(errors="replace").strip()
                finally:
                    os.close(fd)
                raise SweepError(f"the store {self.path} is in use by another sweep "
                                 f"({who or 'unknown process'}); wait for it or name "
                                 "another store") from None
            try:                                 # the lock file may have been replaced
                same = os.fstat(fd).st_ino == os.stat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
                self._lock_fd = fd
                return
            os.close(fd)
        raise SweepError(f"could not lock {lock}")  # pragma: no cover

    def _release(self):
        if self._lock_fd is not None:
            try:
                os.unlink(self.path + ".lock")
            except FileNotFoundError:
                pass
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self):
        self._acquire()
        try:
            for stale in glob.glob(glob.escape(self.path) + ".tmp-*"):
                os.unlink(stale)                 # a killed writer's unfinished copy
            if os.path.exists(self.path):
                self._read()
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc):
        self._release()

    # -------------------------------------------------------------- rows
    def _read(self):
        attrs, cols = read_columns(self.path)
        self.attrs = attrs
        n = int(attrs["n_rows"])
        rows = [{g: {} for g in GROUPS} for _ in range(n)]
        for g in GROUPS:
            for name, (raw, kind) in cols[g].items():
                for r, v in zip(rows, _decode(raw, kind)):
                    if v is not None:
                        r[g][name] = v
        for r in rows:
            self.rows[r["meta"]["point_id"]] = r

    def get(self, pid):
        """The row of point ``pid``, or None."""
        return self.rows.get(pid)

    def status(self, pid):
        """``"done"``, ``"failed"`` or None (not in the store)."""
        r = self.rows.get(pid)
        return None if r is None else r["meta"].get("status")

    def put(self, row, order=None, sweep=None, write=True):
        """Add or replace a row (``row["meta"]["point_id"]`` is its key; ``None`` values
        are missing) and rewrite the store atomically.

        ``order`` maps point ids to their position in the current sweep (rows sort by it;
        rows of other sweeps follow in their stored order); ``sweep`` is the JSON-ready
        description stored in the attributes; with ``write=False`` the caller writes
        (once for several rows)."""
        row = {g: {k: v for k, v in row[g].items() if v is not None} for g in GROUPS}
        self.rows[row["meta"]["point_id"]] = row
        if write:
            self.write(order, sweep)

    def write(self, order=None, sweep=None):
        """Write every row to a temporary file and move it over the store."""
        import h5py

        from .. import __version__
        order = order or {}
        rows = list(self.rows.values())
        big = len(order) + len(rows)
        rank = {id(r): (order.get(r["meta"]["point_id"], big + k)) for k, r in
                enumerate(rows)}
        rows.sort(key=lambda r: rank[id(r)])
        for r in rows:
            r["meta"]["index"] = order.get(r["meta"]["point_id"], -1)
        tmp = f"{self.path}.tmp-{os.getpid()}"
        try:
            with h5py.File(tmp, "w") as f:
                f.attrs["format"] = FORMAT
                f.attrs["format_version"] = FORMAT_VERSION
                f.attrs["n_rows"] = len(rows)
                f.attrs["written_by"] = __version__
                f.attrs["updated"] = datetime.datetime.now(datetime.timezone.utc).isoformat(
                    timespec="seconds")
                if sweep is not None:
                    self.attrs["sweep"] = json.dumps(sweep)
                if "sweep" in self.attrs:
                    f.attrs["sweep"] = self.attrs["sweep"]
                for g in GROUPS:
                    names = list(dict.fromkeys(name for r in rows for name in r[g]))
                    if not names or not rows:
                        continue
                    fields, kinds = [], {}
                    for name in names:
                        values = [r[g].get(name, _MISSING) for r in rows]
                        present = [v is not _MISSING for v in values]
                        dt, data, kinds[name] = _encode(values, present)
                        fields.append((name, dt, data))
                    table = np.empty(len(rows), dtype=[(n, dt) for n, dt, _ in fields])
                    for name, _, data in fields:
                        table[name] = data
                    ds = f.create_dataset(g, data=table)
                    ds.attrs["kinds"] = json.dumps(kinds)
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, self.path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        fsync_dir(os.path.dirname(self.path))
