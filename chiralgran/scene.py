"""TOML scene files for ``chiralgran run`` (schema in docs/data.md).

:func:`load_scene` reads and validates a file and returns a plain dict with every default
filled in; :func:`build_scene` turns it into a :class:`~chiralgran.DrivenDynamics`.
Errors are :class:`SceneError` naming the bad key, e.g.
``unknown key 'scene.drive.amplitud' (did you mean 'amplitude'?)``.
"""
from __future__ import annotations

import difflib
import os

from .defaults import (MIN_STEPS_PER_PERIOD, MODEL, ROTATIONAL_DRAG_FRAMES, SENSE_RULES,
                       TRUNCATIONS)

try:                                    # Python >= 3.11
    import tomllib
except ModuleNotFoundError:             # pragma: no cover - Python < 3.11
    import tomli as tomllib

__all__ = ["DRIVE_KEYS", "SCHEMA", "SceneError", "build_scene", "load_scene", "parse_scene"]

_REQ = object()

#: section -> key -> (type, default); _REQ marks required keys
SCHEMA = {
    "lattice": {"nx": (int, _REQ), "ny": (int, _REQ), "phi": (float, _REQ),
                "radius": (float, 1.0), "density": (float, 1.0), "angle": (float, 0.0)},
    "model": dict({k: (type(v), v) for k, v in MODEL.items()}, nthreads=(int, None)),
    "drive": {"type": (str, "none"), "amplitude": (float, None), "period": (float, None),
              "phase": (float, None), "rate": (float, None), "thickness": (float, None)},
    "run": {"dt": (float, _REQ), "steps": (int, _REQ), "scheme": (str, "verlet"),
            "max_overlap": (float, 1.0), "check_timestep": (bool, True)},
    "output": {"h5md": (str, None), "h5md_dimension": (int, 2), "gsd": (str, None),
               "gsd_precision": (str, "single"), "interval": (int, 100),
               "contacts": (bool, False),
               "compression": (str, "gzip"), "checkpoint": (str, None),
               "checkpoint_interval": (int, 1000), "extxyz": (str, None)},
}

#: drive type -> (required keys, optional keys with defaults)
DRIVE_KEYS = {
    "none": ((), {}),
    "oscillatory": (("amplitude", "period"), {"phase": 0.0}),
    "steady": (("rate",), {}),
    "boundary": (("amplitude", "period"), {"thickness": None}),
}


#: keys of one [[loads]] entry (a constant point force/torque on chosen discs)
LOAD_KEYS = {"indices": (list, _REQ), "force": (list, [0.0, 0.0]), "torque": (float, 0.0)}


class SceneError(ValueError):
    """A scene file is malformed; the message names the key and the fix."""


def _near(word, choices):
    m = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {m[0]!r}?)" if m else ""


def _check_table(where, given, keys, label):
    """Raise on a non-table or on a key of ``given`` not in ``keys``, naming the key."""
    if not isinstance(given, dict):
        raise SceneError(f"'{where}' must be a table ({label}), got {given!r}")
    for k in given:
        if k not in keys:
            raise SceneError(f"unknown key '{where}.{k}'{_near(k, keys)}; {label} takes "
                             f"{', '.join(keys)}")


def _coerce(where, typ, value):
    if typ is bool:
        if not isinstance(value, bool):
            raise SceneError(f"{where} must be true or false, got {value!r}")
        return value
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{where} must be an integer, got {value!r}")
        return value
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{where} must be a number, got {value!r}")
        return float(value)
    if not isinstance(value, str):
        raise SceneError(f"{where} must be a string, got {value!r}")
    return value


def parse_scene(data, base_dir="."):
    """Validate a scene dict (as read from TOML); returns it with defaults filled in.
    Output paths are made absolute relative to ``base_dir`` (the scene file's folder)."""
    if not isinstance(data, dict):
        raise SceneError("a scene must be a TOML table")
    sections = list(SCHEMA) + ["loads"]
    for sec in data:
        if sec not in sections:
            raise SceneError(f"unknown section 'scene.{sec}'{_near(sec, sections)}; sections "
                             f"are {', '.join(sections)}")
    out = {"loads": _parse_loads(data.get("loads", []))}
    for sec, keys in SCHEMA.items():
        given = data.get(sec, {})
        _check_table(f"scene.{sec}", given, keys, f"[{sec}]")
        sec_out = {}
        for k, (typ, default) in keys.items():
            where = f"scene.{sec}.{k}"
            if k in given:
                sec_out[k] = _coerce(where, typ, given[k])
            elif default is _REQ:
                raise SceneError(f"missing key '{where}': add `{k} = ...` to the [{sec}] "
                                 "section")
            else:
                sec_out[k] = default
        out[sec] = sec_out
    # drive: keys depend on the type
    drv = out["drive"]
    kind = drv["type"]
    if kind not in DRIVE_KEYS:
        raise SceneError(f"scene.drive.type = {kind!r} is not a drive{_near(kind, DRIVE_KEYS)}; "
                         f"choose one of {', '.join(DRIVE_KEYS)}")
    req, opt = DRIVE_KEYS[kind]
    allowed = set(req) | set(opt) | {"type"}
    for k in data.get("drive", {}):
        if k not in allowed:
            raise SceneError(f"key 'scene.drive.{k}' does not apply to drive type {kind!r}, "
                             f"which takes {', '.join(sorted(allowed - {'type'})) or 'no keys'}")
    for k in req:
        if drv[k] is None:
            raise SceneError(f"missing key 'scene.drive.{k}': drive type {kind!r} needs "
                             f"{', '.join(req)}")
    for k, v in opt.items():
        if drv[k] is None:
            drv[k] = v
    out["drive"] = {k: v for k, v in drv.items() if k in allowed}
    frame = out["model"]["rotational_drag"]
    if frame not in ROTATIONAL_DRAG_FRAMES:
        raise SceneError(f"scene.model.rotational_drag must be 'flow' (drag relative to the "
                         f"sheared medium) or 'lab', got {frame!r}")
    for key, choices in (("sense", SENSE_RULES), ("truncation", TRUNCATIONS)):
        if out["model"][key] not in choices:
            raise SceneError(f"scene.model.{key} must be one of "
                             f"{', '.join(repr(c) for c in choices)} (docs/model.md, "
                             f"'Chiral sense'), got {out['model'][key]!r}")
    # simple ranges (the library checks the physics)
    for sec, k in (("run", "steps"), ("output", "interval"), ("output", "checkpoint_interval")):
        if out[sec][k] < (0 if k == "steps" else 1):
            raise SceneError(f"scene.{sec}.{k} must be {'>= 0' if k == 'steps' else '>= 1'}, "
                             f"got {out[sec][k]}")
    _check_ranges(out)
    o = out["output"]
    if o["h5md_dimension"] not in (2, 3):
        raise SceneError(f"scene.output.h5md_dimension must be 2 (the 2D layout) or 3 (the "
                         f"discs embedded in 3D, for MDAnalysis), got {o['h5md_dimension']}")
    if o["gsd_precision"] not in ("single", "double"):
        raise SceneError(f"scene.output.gsd_precision must be 'single' or 'double', got "
                         f"{o['gsd_precision']!r}")
    comp = out["output"]["compression"]
    if comp not in ("gzip", "lzf", "none"):
        raise SceneError(f"scene.output.compression must be 'gzip', 'lzf' or 'none', got {comp!r}")
    for k in ("h5md", "gsd", "checkpoint", "extxyz"):
        if out["output"][k]:
            out["output"][k] = os.path.abspath(os.path.join(base_dir, out["output"][k]))
    return out


#: memory a disc needs in a run, bytes: 0.6-1.1 kB measured (engine, atoms, contacts;
#: docs/data.md), doubled as a margin
BYTES_PER_DISC = 2000
#: the engine indexes discs with 32-bit integers
MAX_DISCS = 2**31 - 1


def _available_memory():
    """Bytes of memory available (MemAvailable), or None where it is not known."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _bytes(n):
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0


def _check_ranges(sc):
    """Checks a scene needs before anything is built (the library checks the physics)."""
    lat, drv, run = sc["lattice"], sc["drive"], sc["run"]
    for k in ("nx", "ny"):
        if lat[k] < 1:
            raise SceneError(f"scene.lattice.{k} must be >= 1, got {lat[k]}")
    if lat["ny"] % 2:
        raise SceneError(f"scene.lattice.ny must be even (the rows of a periodic triangular "
                         f"lattice alternate), got {lat['ny']}")
    n = lat["nx"] * lat["ny"]
    need = n * BYTES_PER_DISC
    have = _available_memory()
    if n > MAX_DISCS or (have is not None and need > have):
        raise SceneError(
            f"scene.lattice: nx x ny = {n} discs need about {_bytes(need)} of memory"
            + (f", this machine has {_bytes(have)} available" if have is not None else "")
            + (f" (and at most {MAX_DISCS} discs are supported)" if n > MAX_DISCS else "")
            + "; reduce nx and ny")
    mo = run["max_overlap"]
    if not (mo > 0 and mo != float("inf")):
        raise SceneError(f"scene.run.max_overlap must be > 0 (the largest overlap, as a "
                         f"fraction of the smaller radius, before a run stops), got {mo!r}")
    if not (run["dt"] > 0 and run["dt"] != float("inf")):
        raise SceneError(f"scene.run.dt must be > 0, got {run['dt']!r}")
    if "amplitude" in drv and drv["amplitude"] < 0:
        raise SceneError(
            f"scene.drive.amplitude must be >= 0, got {drv['amplitude']!r}: a negative "
            "amplitude is the same drive half a period later"
            + (" (phase + pi)" if "phase" in drv else "")
            + "; give the amplitude as a magnitude" + (" and shift the phase" if "phase" in drv
                                                       else ""))
    if "period" in drv:
        T = drv["period"]
        if not T > 0:
            raise SceneError(f"scene.drive.period must be > 0, got {T!r}")
        steps = T / run["dt"]
        if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < MIN_STEPS_PER_PERIOD:
            raise SceneError(
                f"scene.drive.period = {T:g} is {steps:.6g} time steps of scene.run.dt = "
                f"{run['dt']:g}: it must be a whole number of steps, at least "
                f"{MIN_STEPS_PER_PERIOD} (a drive sampled at a fraction of a step drifts "
                "against the averages taken over periods)")


def _parse_loads(loads):
    """[[loads]] entries: indices = [i, ...], force = [fx, fy], torque = t."""
    if not isinstance(loads, list):
        raise SceneError("'scene.loads' must be an array of tables ([[loads]] entries), got "
                         f"{loads!r}")
    out = []
    for n, entry in enumerate(loads):
        where = f"scene.loads[{n}]"
        _check_table(where, entry, LOAD_KEYS, "[[loads]]")
        if "indices" not in entry:
            raise SceneError(f"missing key '{where}.indices': add `indices = [0, 5]` (the discs "
                             "that carry the load)")
        idx = entry["indices"]
        if not (isinstance(idx, list) and idx and all(isinstance(i, int) and
                                                     not isinstance(i, bool) for i in idx)):
            raise SceneError(f"{where}.indices must be a non-empty list of integers, got {idx!r}")
        force = entry.get("force", [0.0, 0.0])
        if not (isinstance(force, list) and len(force) == 2 and all(
                isinstance(f, (int, float)) and not isinstance(f, bool) for f in force)):
            raise SceneError(f"{where}.force must be [fx, fy] (two numbers), got {force!r}")
        torque = _coerce(f"{where}.torque", float, entry.get("torque", 0.0))
        out.append({"indices": idx, "force": [float(f) for f in force], "torque": torque})
    return out


def read_toml(path: str | os.PathLike, kind: str = "scene", error: type[Exception] = SceneError,
              hint: str = "") -> dict:
    """The table of TOML file ``path``; every way of failing is one line ``error``.

    ``kind`` names the file in the messages ("scene file ... does not exist", "... is a
    folder, not a scene file"); ``hint`` follows the message for a file that is not text.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{kind} file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path} is not a TOML {kind} file: byte {exc.start} is not UTF-8 "
                    f"text{hint}") from None
    except IsADirectoryError:
        raise error(f"{path} is a folder, not a {kind} file") from None


def load_scene(path):
    """Read and validate a TOML scene file."""
    path = os.fspath(path)
    data = read_toml(path, hint=" (is it a trajectory or checkpoint? `chiralgran run` takes "
                                "a .toml scene, `chiralgran resume` a .ckpt)")
    return parse_scene(data, os.path.dirname(os.path.abspath(path)))


def make_drive(d):
    from .checkpoint import drive_from_dict
    return drive_from_dict(d)


#: words of library messages -> the scene key they are about
_SYNONYMS = {"packing fraction": "phi", "timestep": "dt", "time step": "dt",
             "chirality": "eps", "radii": "radius", "radius": "radius"}


def _key_of(section, msg):
    """The key of ``section`` a library message is about (first key named in it)."""
    import re
    low = msg.lower()
    hits = []
    for k in SCHEMA.get(section, ()):
        m = re.search(rf"(?<![\w.]){re.escape(k)}(?![\w])", low)
        if m:
            hits.append((m.start(), k))
    for word, k in _SYNONYMS.items():
        pos = low.find(word)
        if pos >= 0 and k in SCHEMA.get(section, {}):
            hits.append((pos, k))
    return min(hits)[1] if hits else None


class _Keyed:
    """Context manager re-raising a library ValueError as a SceneError naming the scene
    key (``scene.<section>.<key>: message``) and re-issuing warnings the same way."""

    def __init__(self, section, key=None):
        self.section, self.key = section, key

    def where(self, msg):
        key = self.key or _key_of(self.section, msg)
        return f"scene.{self.section}" + (f".{key}" if key else "")

    def __enter__(self):
        import warnings
        self._catch = warnings.catch_warnings(record=True)
        self._caught = self._catch.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, typ, exc, tb):
        import warnings
        self._catch.__exit__(None, None, None)
        for w in self._caught:
            warnings.warn(f"{self.where(str(w.message))}: {_as_toml(str(w.message))}",
                          w.category, stacklevel=3)
        if typ is not None and issubclass(typ, ValueError) and not isinstance(exc, SceneError):
            msg = str(exc)
            raise SceneError(f"{self.where(msg)}: {_as_toml(msg)}") from exc
        return False


def _as_toml(msg):
    """Library advice in Python terms -> the scene file's terms."""
    return (msg.replace("pass check_timestep=False", "set `check_timestep = false` in [run]")
            .replace("check_timestep=False", "check_timestep = false"))


def build_scene(scene):
    """(atoms, dyn) for a validated scene dict.  Errors of the library (model parameters,
    drive, time step, initial overlaps) are :class:`SceneError` naming the scene key;
    its warnings (e.g. :class:`~chiralgran.TimestepWarning`) are re-issued naming it too."""
    from .build import triangular_lattice
    from .calculator import ChiralGranular
    from .dynamics import DrivenDynamics, PointLoad
    lat, mod, run = scene["lattice"], scene["model"], scene["run"]
    with _Keyed("lattice"):
        atoms = triangular_lattice(lat["nx"], lat["ny"], lat["phi"], radius=lat["radius"],
                                   density=lat["density"], angle=lat["angle"])
    if scene["drive"]["type"] == "boundary":
        atoms.pbc = (True, False, False)
    params = {k: v for k, v in mod.items() if k != "nthreads"}
    with _Keyed("model"):
        atoms.calc = ChiralGranular(**params, nthreads=mod["nthreads"])
    loads = []
    for n, ld in enumerate(scene.get("loads", [])):
        with _Keyed(f"loads[{n}]"):
            loads.append(PointLoad(ld["indices"], force=ld["force"], torque=ld["torque"]))
    for n, ld in enumerate(loads):
        if ld.indices.max() >= len(atoms) or ld.indices.min() < 0:
            raise SceneError(f"scene.loads[{n}].indices {ld.indices.tolist()} out of range for "
                             f"{len(atoms)} discs (0 .. {len(atoms) - 1})")
    with _Keyed("drive"):
        drive = make_drive(scene["drive"])
    with _Keyed("run"):
        try:
            dyn = DrivenDynamics(atoms, run["dt"], drive=drive, loads=loads,
                                 scheme=run["scheme"], max_overlap=run["max_overlap"],
                                 check_timestep=run["check_timestep"])
        except ValueError as exc:
            msg = str(exc)
            if "Lees-Edwards" in msg or "BoundaryShear" in msg:
                raise SceneError(f"scene.drive.type: {msg}") from exc
            if "overlap" in msg and "initial" in msg.lower():
                raise SceneError(f"scene.lattice.phi: {msg}") from exc
            raise
    return atoms, dyn
