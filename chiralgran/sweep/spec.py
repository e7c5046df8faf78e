"""The definition of a sweep (scene, grid, measure, protocol, seeds), checked before
anything runs, and its SWEEP.toml form (schema: docs/data.md, "Sweep files").

:class:`Sweep` refuses what can be known without running: unknown parameter names, wrong
types, empty axes, zipped lists of unequal length, scene values the scene schema refuses.
Everything the library raises while building or measuring a point is the point's error
(:func:`chiralgran.sweep.point.evaluate`).
"""
from __future__ import annotations

import copy
import difflib
import importlib
import inspect
import json
import os
from collections.abc import Mapping, Sequence
from typing import Any

from .grid import Grid, Point, SweepError, canonical, flatten, point_id
from ..scene import read_toml
from .point import MEASURES, measure_class, takes_seed

__all__ = ["BUILDER_KEYS", "SWEEP_KEYS", "Sweep", "load_sweep", "parse_sweep"]

#: SWEEP.toml: section -> allowed keys (None: free-form, checked elsewhere)
SWEEP_KEYS = {"sweep": ("store", "measure", "scene", "seeds"), "scene": None,
              "protocol": None, "builder": None, "grid": None, "zip": None}
#: builder parameters of TOML scenes: name -> (type, default, description)
BUILDER_KEYS = {"jitter": (float, 0.0, ("Gaussian displacement of every disc (x its "
                                        "radius), seeded by the point's seed; 0 to 0.1"))}
#: scene sections a sweep may set (no [output]: a sweep writes one store)
SCENE_SECTIONS = ("lattice", "model", "drive", "run")
#: measurement settings that come from a TOML scene, not from the protocol
FROM_SCENE = {"amplitude": "scene.drive.amplitude", "period": "scene.drive.period",
              "dt": "scene.run.dt", "scheme": "scene.run.scheme"}
#: constructor arguments of the built-in measures that are not protocol settings
NOT_PROTOCOL = ("progress", "regions", "drive")


def _near(word, choices):
    m = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {m[0]!r}?)" if m else ""


def _type_name(typ):
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string",
            list: "a list"}[typ]


def _check_type(where, typ, value):
    """Raise SweepError unless ``value`` fits ``typ`` (float accepts integers)."""
    if typ is None:
        return
    ok = {bool: lambda v: isinstance(v, bool),
          int: lambda v: isinstance(v, int) and not isinstance(v, bool),
          float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
          str: lambda v: isinstance(v, str),
          list: lambda v: isinstance(v, list)}[typ](value)
    if not ok:
        raise SweepError(f"{where} must be {_type_name(typ)}, got {value!r}")


def _default_type(default):
    if isinstance(default, bool):
        return bool
    if isinstance(default, int):
        return int
    if isinstance(default, float):
        return float
    if isinstance(default, str):
        return str
    if isinstance(default, (tuple, list)):
        return list
    return None


def _signature(fn):
    """name -> (type, default) of ``fn``'s keyword parameters, and whether it takes
    ``**kwargs``."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return {}, True
    params, var = {}, False
    for name, p in sig.parameters.items():
        if p.kind is p.VAR_KEYWORD:
            var = True
        elif p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            d = None if p.default is p.empty else p.default
            params[name] = (_default_type(d), d)
    return params, var


def _plain(d):
    """The entries of ``d`` that are plain data (recorded as parameters)."""
    out = {}
    for k, v in d.items():
        try:
            out[k] = canonical(v)
        except SweepError:
            pass
    return out


def _qualname(fn):
    f = getattr(fn, "func", fn)            # functools.partial
    return f"{getattr(f, '__module__', '?')}:{getattr(f, '__qualname__', repr(f))}"


def import_callable(spec: str, where: str):
    """``"package.module:function"`` -> the function."""
    mod, _, name = spec.partition(":")
    if not mod or not name:
        raise SweepError(f"{where} = {spec!r}: give 'spin', 'elastic' or "
                         "'package.module:function'")
    try:
        obj = importlib.import_module(mod)
        for part in name.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise SweepError(f"{where} = {spec!r} cannot be imported: {exc}") from None
    if not callable(obj):
        raise SweepError(f"{where} = {spec!r} is not callable")
    return obj


class Sweep:
    """A checked sweep: every point resolved to the task a worker runs.

    Parameters
    ----------
    scene : str, os.PathLike, dict or callable
        A TOML scene file, a scene dict in that format (sections ``lattice``, ``model``,
        ``drive``, ``run``; ``run.steps`` are run before the measurement, default 0), or a
        callable ``scene(**params[, seed=])`` returning ``ase.Atoms`` with a
        :class:`~chiralgran.ChiralGranular` calculator (the measure drives it with its own
        protocol, as ``compute(atoms)`` does) or a :class:`~chiralgran.DrivenDynamics`.
    grid : Grid or dict
        The axes (a dict is ``Grid(product=dict)``). Names: ``section.key`` for a TOML
        scene, plain keyword names for a callable scene, ``protocol.<name>`` for the
        measurement, ``builder.jitter`` (TOML scenes).
    measure : {"spin", "elastic"}, EmergentSpin, ElasticTensor or callable
        A built-in measurement (name, class, or a configured instance whose settings are
        the protocol defaults), or ``measure(dyn, **protocol[, seed=])`` returning a dict
        of numbers (``X_err`` is the error of ``X``); it must be importable by the
        workers (a module-level function).
    protocol : dict, optional
        Fixed measurement settings (constructor arguments of the built-in measures, keyword
        arguments of a callable); the grid's ``protocol.*`` values override them.
    seeds : sequence of int, optional
        Every point is run once per seed (default ``[0]``); the seed drives
        ``builder.jitter`` and is passed as ``seed=`` to callables that take one.
    builder : dict, optional
        Fixed builder settings of TOML scenes (:data:`BUILDER_KEYS`).
    base_dir : str
        Folder that relative paths of a scene dict are relative to.
    """

    def __init__(self, scene, grid, measure, protocol: Mapping | None = None,
                 seeds: Sequence[int] | None = None, builder: Mapping | None = None,
                 base_dir: str = "."):
        self.base_dir = base_dir
        self.grid = grid if isinstance(grid, Grid) else Grid(grid)
        self._set_measure(measure)
        self._set_scene(scene)
        self.protocol = self._checked_protocol(protocol or {}, "protocol")
        self.builder = self._checked_builder(builder or {}, "builder")
        self.seeds = self._checked_seeds(seeds)
        self._check_grid_names()
        self.points, self.tasks = self._resolve()

    # -------------------------------------------------------------- parts
    def _set_measure(self, measure):
        self.measure_obj = None
        if isinstance(measure, str) and measure in MEASURES:
            self.measure_kind, self.measure_name = measure, measure
        elif isinstance(measure, str):
            raise SweepError(f"measure = {measure!r} is not a measurement{_near(measure, MEASURES)}"
                             f": give {', '.join(repr(m) for m in MEASURES)} or "
                             "'package.module:function'")
        elif isinstance(measure, type) and measure in [measure_class(m) for m in MEASURES]:
            self.measure_kind = next(m for m in MEASURES if measure_class(m) is measure)
            self.measure_name = self.measure_kind
        elif type(measure) in [measure_class(m) for m in MEASURES]:
            self.measure_kind = next(m for m in MEASURES if measure_class(m) is type(measure))
            self.measure_name = self.measure_kind
            self.measure_obj = measure
        elif callable(measure):
            self.measure_kind, self.measure_name = "callable", _qualname(measure)
        else:
            raise SweepError(f"measure must be 'spin', 'elastic', EmergentSpin, ElasticTensor "
                             f"or a callable of the dynamics, got {measure!r}")
        self.measure = None if self.measure_kind != "callable" else measure
        if self.measure_kind == "callable":
            params, var = _signature(measure)
            try:
                first = next((n for n, p in inspect.signature(measure).parameters.items()
                              if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)), None)
            except (TypeError, ValueError):
                first = None
            params.pop(first, None)                     # the dynamics
            self.measure_takes_seed = params.pop("seed", None) is not None or takes_seed(measure)
        else:
            params, var = _signature(measure_class(self.measure_kind).__init__)
            params.pop("self", None)
            for k in NOT_PROTOCOL:
                params.pop(k, None)
            self.measure_takes_seed = False
            if self.measure_obj is not None:       # a configured instance: its settings
                params = {k: (t, getattr(self.measure_obj, k, d)) for k, (t, d) in
                          params.items()}
                if "levels" in params:
                    params["levels"] = (list, [float(x) for x in self.measure_obj.levels])
                    params.pop("nsteps", None)
                    params.pop("alternate", None)
                if "modes" in params:
                    params["modes"] = (list, list(self.measure_obj.modes))
        self.protocol_keys, self.protocol_var = params, var

    def _set_scene(self, scene):
        if callable(scene):
            self.scene_kind, self.scene_fn = "callable", scene
            self.scene_name = _qualname(scene)
            params, var = _signature(scene)
            self.scene_takes_seed = params.pop("seed", None) is not None
            self.scene_keys, self.scene_var = params, var
            self.scene_raw = None
            return
        self.scene_kind, self.scene_fn, self.scene_takes_seed = "toml", None, False
        if isinstance(scene, (str, os.PathLike)):
            path = os.fspath(scene)
            raw = read_toml(path, "scene", SweepError)
            self.base_dir = os.path.dirname(os.path.abspath(path))
            self.scene_name = os.path.basename(path)
        elif isinstance(scene, Mapping):
            raw, self.scene_name = copy.deepcopy(dict(scene)), "scene"
        else:
            raise SweepError("scene must be a TOML scene file, a scene dict or a callable "
                             f"returning Atoms or a DrivenDynamics, got {scene!r}")
        for sec in raw:
            if sec not in SCENE_SECTIONS:
                hint = ("; a sweep writes one store, not per-point output files"
                        if sec == "output" else "")
                raise SweepError(f"section 'scene.{sec}' is not allowed in a sweep "
                                 f"scene{_near(sec, SCENE_SECTIONS)}: it takes "
                                 f"{', '.join(SCENE_SECTIONS)}{hint}")
            if not isinstance(raw[sec], Mapping):
                raise SweepError(f"'scene.{sec}' must be a table, got {raw[sec]!r}")
        raw.setdefault("run", {})
        if isinstance(raw["run"], Mapping):
            raw["run"].setdefault("steps", 0)
        self.scene_raw = raw
        self.scene_takes_seed = False
        from ..scene import SCHEMA
        self.scene_schema = {sec: SCHEMA[sec] for sec in SCENE_SECTIONS}
        self._parse_scene(raw, "scene")                       # the base must be valid

    def _parse_scene(self, raw, where):
        from ..scene import SceneError, parse_scene
        try:
            scene = parse_scene(raw, self.base_dir)
        except SceneError as exc:
            raise SweepError(f"{where}: {exc}" if where != "scene" else str(exc)) from None
        kind = scene["drive"]["type"]
        allowed = {"spin": ("oscillatory",), "elastic": ("oscillatory", "boundary")}.get(
            self.measure_kind, ())
        if allowed and kind not in allowed:
            raise SweepError(f"scene.drive.type = {kind!r}: measure {self.measure_kind!r} "
                             f"needs a periodic drive (type = {' or '.join(map(repr, allowed))})")
        return scene

    def _checked_protocol(self, protocol, where):
        if not isinstance(protocol, Mapping):
            raise SweepError(f"'{where}' must be a table, got {protocol!r}")
        out = {}
        for k, v in flatten(protocol).items():
            self._check_protocol_value(f"{where}.{k}", k, v)
            out[k] = canonical(v)
        return out

    def _check_protocol_value(self, label, key, value, where=None):
        """``label`` names the key (unknown keys), ``where`` the value (wrong types)."""
        if self.scene_kind == "toml" and self.measure_kind != "callable" and key in FROM_SCENE:
            raise SweepError(f"'{label}': the measurement's {key} comes from the scene "
                             f"({FROM_SCENE[key]}); set it there")
        if key not in self.protocol_keys:
            if self.protocol_var:
                return
            keys = [k for k in self.protocol_keys if not (
                self.scene_kind == "toml" and self.measure_kind != "callable" and
                k in FROM_SCENE)]
            raise SweepError(f"unknown key '{label}'{_near(key, keys)}; the measure "
                             f"{self.measure_name} takes {', '.join(keys) or 'no settings'}")
        _check_type(where or label, self.protocol_keys[key][0], value)

    def _checked_builder(self, builder, where):
        if not isinstance(builder, Mapping):
            raise SweepError(f"'{where}' must be a table, got {builder!r}")
        if builder and self.scene_kind != "toml":
            raise SweepError(f"'{where}' applies to TOML scenes; a scene callable builds "
                             "the packing itself (pass its arguments in the grid)")
        out = {}
        for k, v in flatten(builder).items():
            self._check_builder_value(f"{where}.{k}", k, v)
            out[k] = canonical(v)
        return out

    def _check_builder_value(self, label, key, value, where=None):
        if key not in BUILDER_KEYS:
            raise SweepError(f"unknown key '{label}'{_near(key, BUILDER_KEYS)}; builder "
                             f"takes {', '.join(BUILDER_KEYS)}")
        typ, _, desc = BUILDER_KEYS[key]
        _check_type(where or label, typ, value)
        if key == "jitter" and not 0 <= value <= 0.1:
            raise SweepError(f"{where or label} = {value!r} is out of range: {desc}")

    def _checked_seeds(self, seeds):
        if seeds is None:
            return [0]
        if isinstance(seeds, (str, bytes, Mapping)) or not isinstance(seeds, Sequence):
            raise SweepError(f"sweep.seeds must be a list of integers, e.g. [0, 1, 2], got "
                             f"{seeds!r}")
        if not seeds:
            raise SweepError("sweep.seeds is empty: give at least one seed, or leave it out")
        for k, s in enumerate(seeds):
            _check_type(f"sweep.seeds[{k}]", int, s)
        if len(set(seeds)) != len(seeds):
            raise SweepError(f"sweep.seeds repeats a seed: {list(seeds)!r}")
        uses = (self.scene_takes_seed or self.measure_takes_seed
                or self.builder.get("jitter", 0) or "builder.jitter" in self.grid.names)
        if len(seeds) > 1 and not uses:
            raise SweepError("sweep.seeds: the seed changes nothing in this sweep (no "
                             "builder.jitter and no scene or measure callable with a 'seed' "
                             "argument), so every seed would give the same numbers; leave "
                             "seeds out or set builder.jitter")
        return [int(s) for s in seeds]

    def _check_grid_names(self):
        for label, names, rows in self.grid.axes:
            for i, name in enumerate(names):
                key_label = f"{label}.{name}"
                for k, row in enumerate(rows):
                    self._check_name_value(key_label, name, row[i], f"{key_label}[{k}]")

    def _check_name_value(self, label, name, value, where):
        head, _, key = name.partition(".")
        if head == "protocol" and key:
            self._check_protocol_value(label, key, value, where)
            return
        if head == "builder" and key:
            if self.scene_kind != "toml":
                raise SweepError(f"'{label}': builder parameters apply to TOML scenes; a "
                                 "scene callable builds the packing itself")
            self._check_builder_value(label, key, value, where)
            return
        if self.scene_kind == "callable":
            if "." in name or (name not in self.scene_keys and not self.scene_var):
                raise SweepError(f"unknown key '{label}'{_near(name, self.scene_keys)}: the "
                                 f"scene {self.scene_name} takes "
                                 f"{', '.join(self.scene_keys)} (and protocol.* for the "
                                 "measure)")
            return
        sections = self.scene_schema
        if head not in sections or not key:
            choices = [f"{s}.{k2}" for s, ks in sections.items() for k2 in ks]
            raise SweepError(f"unknown key '{label}'{_near(name, choices)}: grid names are "
                             "lattice.*, model.*, drive.*, run.*, protocol.*, builder.*")
        if key not in sections[head]:
            full = [f"{head}.{k2}" for k2 in sections[head]]
            raise SweepError(f"unknown key '{label}'{_near(name, full)}; [{head}] takes "
                             f"{', '.join(sections[head])}")
        typ = int if key == "nthreads" else sections[head][key][0]
        _check_type(where, typ, value)

    # -------------------------------------------------------------- points
    def _resolve(self):
        points, tasks = [], []
        base = {"scene_kind": self.scene_kind, "measure_kind": self.measure_kind,
                "measure": self.measure, "measure_takes_seed": self.measure_takes_seed}
        index = 0
        for seed in self.seeds:
            for k, values in enumerate(self.grid):
                task = dict(base, protocol=dict(self.protocol), builder=dict(self.builder),
                            seed=seed)
                scene_kw = {}
                raw = copy.deepcopy(self.scene_raw) if self.scene_raw is not None else None
                for name, v in values.items():
                    head, _, key = name.partition(".")
                    if head == "protocol" and key:
                        task["protocol"][key] = v
                    elif head == "builder" and key:
                        task["builder"][key] = v
                    elif raw is not None:
                        raw.setdefault(head, {})[key] = v
                    else:
                        scene_kw[name] = v
                if raw is not None:
                    desc = ", ".join(f"{n} = {v!r}" for n, v in values.items())
                    task["scene"] = self._parse_scene(raw, f"grid point {k} ({desc})")
                    params = self._toml_params(task["scene"])
                else:
                    task.update(scene=self.scene_fn, scene_kwargs=scene_kw,
                                scene_takes_seed=self.scene_takes_seed)
                    params = self._callable_params(scene_kw)
                settings = self._settings(task["protocol"])
                params.update({f"protocol.{n}": v for n, v in _plain(settings).items()})
                if self.measure_obj is not None:
                    task["protocol"] = settings
                if self.scene_kind == "toml":
                    params.update({f"builder.{n}": task["builder"].get(n, d)
                                   for n, (_, d, _) in BUILDER_KEYS.items()})
                pid = point_id(dict(params, measure=self.measure_name), seed)
                task["id"] = pid
                points.append(Point(params=params, seed=seed, index=index, id=pid))
                tasks.append(task)
                index += 1
        return points, tasks

    def _settings(self, given):
        """Effective measurement settings of a point: the defaults (a configured
        instance's settings, else the signature's) overridden by ``given``; ``None``
        values (unset) are left out."""
        eff = {k: d for k, (_, d) in self.protocol_keys.items()}
        if self.scene_kind == "toml" and self.measure_kind != "callable":
            for k in FROM_SCENE:
                eff.pop(k, None)
        eff.update(given)
        if "levels" in given or self.measure_obj is not None:
            for k in ("nsteps", "alternate"):
                if k not in given:
                    eff.pop(k, None)
        return {k: v for k, v in eff.items() if v is not None}

    @staticmethod
    def _toml_params(scene):
        out = {}
        for sec in SCENE_SECTIONS:
            for k, v in scene[sec].items():
                out[f"{sec}.{k}"] = v
        if scene.get("loads"):
            out["loads"] = json.dumps(scene["loads"])
        return out

    def _callable_params(self, kw):
        out = _plain({k: d for k, (_, d) in self.scene_keys.items() if d is not None})
        out.update(kw)
        return out

    # -------------------------------------------------------------- description
    def to_dict(self) -> dict:
        """JSON-ready description of the sweep (stored in the results file)."""
        scene = self.scene_raw if self.scene_raw is not None else self.scene_name
        return {"scene_kind": self.scene_kind, "scene": scene, "measure": self.measure_name,
                "protocol": self.protocol, "builder": self.builder, "seeds": self.seeds,
                "grid": self.grid.to_dict(), "n_points": len(self.points)}

    def __len__(self):
        return len(self.points)

    def __repr__(self):
        return (f"Sweep({len(self)} points of {self.scene_name} x {self.measure_name}, "
                f"grid {', '.join(self.grid.names)}, seeds {self.seeds})")


# ---------------------------------------------------------------------- SWEEP.toml
def parse_sweep(data: Mapping, base_dir: str = ".") -> tuple[Sweep, str]:
    """Check a SWEEP.toml dict; returns the :class:`Sweep` and the store path (absolute,
    relative paths resolved against ``base_dir``, the sweep file's folder)."""
    if not isinstance(data, Mapping):
        raise SweepError("a sweep file must be a TOML table")
    for sec in data:
        if sec not in SWEEP_KEYS:
            raise SweepError(f"unknown section '{sec}'{_near(sec, SWEEP_KEYS)}; a sweep file "
                             f"has {', '.join(SWEEP_KEYS)}")
    head = data.get("sweep")
    if not isinstance(head, Mapping):
        raise SweepError("missing section [sweep]: add store = \"results.h5\" and "
                         "measure = \"spin\" (or \"elastic\", \"module:function\")")
    for k in head:
        if k not in SWEEP_KEYS["sweep"]:
            raise SweepError(f"unknown key 'sweep.{k}'{_near(k, SWEEP_KEYS['sweep'])}; "
                             f"[sweep] takes {', '.join(SWEEP_KEYS['sweep'])}")
    for k in ("store", "measure"):
        if k not in head:
            raise SweepError(f"missing key 'sweep.{k}': add `{k} = ...` to [sweep]")
        _check_type(f"sweep.{k}", str, head[k])
    store = os.path.abspath(os.path.join(base_dir, head["store"]))
    measure = head["measure"]
    if measure not in MEASURES and ":" in measure:
        measure = import_callable(measure, "sweep.measure")
    if "scene" in head and "scene" in data:
        raise SweepError("sweep.scene names a scene file and a [scene] table is given too: "
                         "keep one")
    if "scene" in head:
        _check_type("sweep.scene", str, head["scene"])
        scene: Any = os.path.join(base_dir, head["scene"])
    elif "scene" in data:
        scene = data["scene"]
        if not isinstance(scene, Mapping):
            raise SweepError(f"'scene' must be a table ([scene.lattice], ...), got {scene!r}")
    else:
        raise SweepError("missing scene: add sweep.scene = \"scene.toml\" or [scene.lattice], "
                         "[scene.model], [scene.drive], [scene.run] tables")
    if "grid" not in data and "zip" not in data:
        raise SweepError("missing section [grid]: add at least one axis, e.g. "
                         "model.eps = [0.0, 0.3, 0.6]")
    grid = Grid(data.get("grid", {}), zip=data.get("zip", ()))
    sweep = Sweep(scene, grid, measure, protocol=data.get("protocol"), seeds=head.get("seeds"),
                  builder=data.get("builder"), base_dir=base_dir)
    return sweep, store


def load_sweep(path) -> tuple[Sweep, str]:
    """Read and check a SWEEP.toml file; returns ``(sweep, store_path)``."""
    path = os.fspath(path)
    data = read_toml(path, "sweep", SweepError,
                     hint=" (`chiralgran sweep` takes a SWEEP.toml file)")
    return parse_sweep(data, os.path.dirname(os.path.abspath(path)))

