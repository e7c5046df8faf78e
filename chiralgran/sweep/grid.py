"""Parameter grids of a sweep: product axes, zipped axes, seeds, and the id of a point.

A parameter is named by a dotted path: ``model.eps``, ``lattice.phi``, ``drive.phase``,
``run.dt`` (the sections of a TOML scene), ``protocol.relax`` (a setting of the
measurement), ``builder.jitter`` (see :mod:`chiralgran.sweep.point`); for a scene given as a
callable, plain names (``eps``) are its keyword arguments.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Grid", "Point", "SweepError", "canonical", "flatten", "point_id"]


class SweepError(ValueError):
    """A sweep is malformed (grid, scene, measure, store); the message names the key."""


def flatten(tree: Mapping, prefix: str = "") -> dict:
    """Nested tables -> one level with dotted names (``{"model": {"eps": x}}`` ->
    ``{"model.eps": x}``); lists and scalars are leaves."""
    out = {}
    for k, v in tree.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            sub = flatten(v, name + ".")
            if not sub:
                out[name] = {}
            out.update(sub)
        else:
            out[name] = v
    return out


def canonical(value):
    """JSON-ready copy of a parameter value (tuples -> lists, numpy scalars -> Python);
    NaN and infinities are refused (a point must have a well-defined id)."""
    if isinstance(value, Mapping):
        return {str(k): canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):   # numpy scalar
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise SweepError(f"parameter value {value!r} is not finite")
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise SweepError(f"parameter value {value!r} ({type(value).__name__}) is not a number, "
                     "bool, string or list of them")


def point_id(params: Mapping[str, Any], seed: int) -> str:
    """Stable id of a point: the first 16 hex digits of the SHA-256 of its canonical JSON
    (sorted keys, floats by their shortest round-trip repr), seed included."""
    text = json.dumps({"params": canonical(dict(params)), "seed": int(seed)}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Point:
    """One point of a sweep: ``params`` (the grid values, dotted names), ``seed``,
    ``index`` (position in the expansion) and ``id`` (:func:`point_id` of the *resolved*
    parameters, set by the sweep)."""
    params: dict
    seed: int
    index: int
    id: str = field(default="")


class Grid:
    """Product and zipped axes over named parameters.

    Parameters
    ----------
    product : dict, optional
        ``name -> list of values``; every combination is a point (the first axis varies
        slowest, as in :func:`itertools.product`). Nested dicts are flattened to dotted
        names (``{"model": {"eps": [...]}}`` is ``{"model.eps": [...]}``).
    zip : sequence of dict, optional
        Groups of axes that vary together: in each group every list has the same length
        and the k-th values form one combination. Each group is one more product axis.

    Examples
    --------
    >>> g = Grid({"model.eps": [0.3, 0.6]}, zip=[{"model.kt": [10, 100],
    ...                                           "protocol.step": [1e-5, 1e-6]}])
    >>> len(g)
    4
    """

    def __init__(self, product: Mapping | None = None, zip: Sequence[Mapping] = ()):
        self.axes = []                   # list of (label, names, list of value tuples)
        seen = {}
        for where, names, columns in self._groups(product or {}, zip):
            for n in names:
                if n in seen:
                    raise SweepError(f"parameter '{n}' is in two axes ({seen[n]} and "
                                     f"{where}): give it once")
                seen[n] = where
            rows = list(itertools.zip_longest(*columns)) if columns else []
            for k, row in enumerate(rows):
                if row in rows[:k]:
                    shown = row[0] if len(row) == 1 else list(row)
                    raise SweepError(f"'{where}' repeats the value {shown!r}: every point "
                                     "must be distinct")
            self.axes.append((where if where.startswith("zip") else "grid", tuple(names),
                              rows))
        if not self.axes:
            raise SweepError("'grid' is empty: add at least one axis, e.g. "
                             "model.eps = [0.0, 0.3, 0.6]")

    @staticmethod
    def _groups(product, zipped):
        if not isinstance(product, Mapping):
            raise SweepError(f"'grid' must be a table of name = [values], got {product!r}")
        for name, values in flatten(product).items():
            yield f"grid.{name}", [name], [Grid._values(f"grid.{name}", values)]
        if isinstance(zipped, Mapping) or not isinstance(zipped, Sequence):
            raise SweepError("'zip' must be a list of tables ([[zip]] entries), got "
                             f"{zipped!r}")
        for k, group in enumerate(zipped):
            where = f"zip[{k}]"
            if not isinstance(group, Mapping):
                raise SweepError(f"'{where}' must be a table of name = [values], got {group!r}")
            flat = flatten(group)
            if not flat:
                raise SweepError(f"'{where}' is empty: give two or more name = [values] that "
                                 "vary together")
            cols = [Grid._values(f"{where}.{n}", v) for n, v in flat.items()]
            lens = {n: len(c) for n, c in zip(flat, cols)}
            if len(set(lens.values())) > 1:
                desc = ", ".join(f"'{n}' has {m}" for n, m in lens.items())
                raise SweepError(f"'{where}': the lists of a zipped group must have the same "
                                 f"length ({desc})")
            yield where, list(flat), cols

    @staticmethod
    def _values(where, values):
        if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Sequence):
            raise SweepError(f"'{where}' must be a list of values, e.g. [0.1, 0.2], got "
                             f"{values!r}")
        if len(values) == 0:
            raise SweepError(f"'{where}' is empty: give at least one value")
        return [canonical(v) for v in values]

    @property
    def names(self) -> list:
        """Every parameter name of the grid, in axis order."""
        return [n for _, names, _ in self.axes for n in names]

    def __len__(self):
        return math.prod(len(rows) for _, _, rows in self.axes)

    def __iter__(self):
        """The points as dicts ``name -> value`` (first axis slowest)."""
        for combo in itertools.product(*(rows for _, _, rows in self.axes)):
            d = {}
            for (_, names, _), row in zip(self.axes, combo):
                d.update(zip(names, row))
            yield d

    def to_dict(self) -> dict:
        """JSON-ready description (product axes and zipped groups)."""
        prod, zipped = {}, []
        for label, names, rows in self.axes:
            if label == "grid":
                prod[names[0]] = [r[0] for r in rows]
            else:
                zipped.append({n: [r[i] for r in rows] for i, n in enumerate(names)})
        return {"product": prod, "zip": zipped}

    def __repr__(self):
        return f"Grid({len(self)} points: {', '.join(self.names)})"
