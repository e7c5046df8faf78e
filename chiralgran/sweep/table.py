"""Reading a sweep store: :func:`load` gives a :class:`Table` of columns; :func:`aggregate`
averages a result over repeats (seeds, drive phases) with its standard error."""
from __future__ import annotations

import json
from collections.abc import Mapping, Sequence

import numpy as np

from .grid import SweepError
from .store import GROUPS, read_columns

__all__ = ["Table", "aggregate", "load"]


class Table:
    """Columns of a sweep store (numpy arrays of one length, one entry per point).

    Attributes
    ----------
    params, results, meta : dict of str -> numpy.ndarray
        The three groups of the store (docs/data.md, "Sweep files"). ``t["model.eps"]``
        looks a name up in params, then results, then meta.
    kinds : dict of str -> str
        Logical type of every column (``bool``, ``int``, ``float``, ``str``, ``json``).
    sweep : dict
        The description of the last sweep that wrote the store.
    """

    def __init__(self, params, results, meta, kinds=None, sweep=None):
        self.params, self.results, self.meta = dict(params), dict(results), dict(meta)
        self.kinds = dict(kinds or {})
        self.sweep = dict(sweep or {})
        lens = {len(v) for g in (self.params, self.results, self.meta) for v in g.values()}
        if len(lens) > 1:
            raise ValueError(f"columns of unequal length {sorted(lens)}")
        self._n = lens.pop() if lens else 0

    def __len__(self):
        return self._n

    @property
    def columns(self) -> list:
        """Every column name: params, results, meta."""
        return list(self.params) + list(self.results) + list(self.meta)

    def __contains__(self, name):
        return any(name in g for g in (self.params, self.results, self.meta))

    def __getitem__(self, name) -> np.ndarray:
        for g in (self.params, self.results, self.meta):
            if name in g:
                return g[name]
        raise KeyError(f"no column {name!r} in the store; columns are "
                       f"{', '.join(self.columns)}")

    def _take(self, index):
        sub = {g: {k: v[index] for k, v in getattr(self, g).items()} for g in GROUPS}
        return Table(sub["params"], sub["results"], sub["meta"], self.kinds, self.sweep)

    def where(self, conditions: Mapping | None = None, **kw) -> Table:
        """Rows whose columns equal the given values (a list: any of them; floats to a
        relative 1e-12), e.g. ``t.where({"model.kt": 10.0, "drive.phase": [0.0, 3.14159]},
        status="done")``."""
        mask = np.ones(len(self), bool)
        for name, value in dict(conditions or {}, **kw).items():
            col = self[name]
            values = value if isinstance(value, (list, tuple, np.ndarray)) else [value]
            hit = np.zeros(len(self), bool)
            for v in values:
                if col.dtype.kind == "f" and isinstance(v, (int, float)):
                    hit |= np.isclose(col, v, rtol=1e-12, atol=0)
                else:
                    hit |= col == v
            mask &= hit
        return self._take(np.flatnonzero(mask))

    @property
    def done(self) -> Table:
        """The rows with status ``"done"``."""
        return self.where(status="done")

    @property
    def failed(self) -> Table:
        """The rows with status ``"failed"``."""
        return self.where(status="failed")

    def sort(self, *names) -> Table:
        """Rows sorted by the given columns (the first is the primary key)."""
        if not names:
            return self
        return self._take(np.lexsort([self[n] for n in reversed(names)]))

    def rows(self) -> list:
        """The rows as dicts ``name -> value`` (params, results, meta)."""
        out = []
        for i in range(len(self)):
            d = {}
            for g in (self.meta, self.params, self.results):
                for k, v in g.items():
                    d[k] = v[i].item() if hasattr(v[i], "item") else v[i]
            out.append(d)
        return out

    def to_pandas(self):
        """A :class:`pandas.DataFrame` (needs pandas); results that share a name with a
        parameter get a ``result.`` prefix."""
        import pandas as pd
        cols = dict(self.params)
        for k, v in self.results.items():
            cols["result." + k if k in cols else k] = v
        for k, v in self.meta.items():
            cols.setdefault(k, v)
        return pd.DataFrame(cols)

    def __repr__(self):
        st = self.meta.get("status", np.array([], object))
        n_done, n_failed = int(np.sum(st == "done")), int(np.sum(st == "failed"))
        return (f"Table({len(self)} rows: {n_done} done, {n_failed} failed; "
                f"{len(self.params)} params, {len(self.results)} results)")


def _column(arr, kind):
    if kind in ("str", "json"):
        vals = [v.decode() if isinstance(v, bytes) else v for v in arr]
        if kind == "json":
            vals = [json.loads(v) for v in vals]
        out = np.empty(len(vals), dtype=object)
        out[:] = vals
        return out
    return np.asarray(arr)


def load(path) -> Table:
    """Read a sweep store (any time, also while its sweep runs: the writer replaces the
    file atomically).

    Parameters
    ----------
    path : str
        The HDF5 store of :func:`chiralgran.sweep.run`.

    Returns
    -------
    Table
    """
    attrs, cols = read_columns(path)
    groups, kinds = {}, {}
    for g in GROUPS:
        groups[g] = {}
        for name, (arr, kind) in cols[g].items():
            groups[g][name] = _column(arr, kind)
            kinds[name] = kind
    sweep = json.loads(attrs["sweep"]) if "sweep" in attrs else {}
    return Table(groups["params"], groups["results"], groups["meta"], kinds, sweep)


def aggregate(table: Table, by: Sequence[str], value: str, err: str | None = None) -> dict:
    """Average ``value`` over the rows that share the columns ``by`` (repeats over seeds,
    drive phases, ...), done rows only.

    Parameters
    ----------
    table : Table
        Rows of a store.
    by : sequence of str
        Columns that label a group (e.g. ``["model.kt", "model.eps"]``).
    value : str
        The result averaged.
    err : str, optional
        Its per-row error (default ``value + "_err"`` if present): ``err_within`` is the
        root mean square of it over the group.

    Returns
    -------
    dict of numpy.ndarray
        ``by`` columns (one entry per group, sorted), ``mean``, ``std`` (sample standard
        deviation over the repeats, 0 for one repeat), ``sem`` (std / sqrt(n)), ``n``,
        ``min``, ``max`` and ``err_within`` (NaN without errors).
    """
    t = table.done
    if not len(t):
        raise SweepError("no done rows to aggregate")
    err = err if err is not None else (value + "_err" if value + "_err" in t else None)
    keys = [tuple(t[b][i].item() if hasattr(t[b][i], "item") else t[b][i] for b in by)
            for i in range(len(t))]
    groups = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    out = {b: [] for b in by}
    out.update(mean=[], std=[], sem=[], n=[], min=[], max=[], err_within=[])
    y = np.asarray(t[value], float)
    e = np.asarray(t[err], float) if err else None
    for k in sorted(groups):
        idx = groups[k]
        v = y[idx]
        for b, kv in zip(by, k):
            out[b].append(kv)
        n = len(v)
        sd = float(np.std(v, ddof=1)) if n > 1 else 0.0
        out["mean"].append(float(np.mean(v)))
        out["std"].append(sd)
        out["sem"].append(sd / np.sqrt(n))
        out["n"].append(n)
        out["min"].append(float(np.min(v)))
        out["max"].append(float(np.max(v)))
        out["err_within"].append(float(np.sqrt(np.mean(e[idx] ** 2))) if e is not None
                                 else float("nan"))
    return {k: np.asarray(v) for k, v in out.items()}
