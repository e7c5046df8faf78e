"""One point of a sweep, run where the executor puts it (a pool process, a dask worker or
the driver itself): build the scene, measure, return the row's results and metadata.

:func:`evaluate` never raises for a point's own errors: whatever the library raises while
building or measuring is recorded (status ``"failed"``, ``error`` = ``"Type: message"``)
and the sweep goes on.  It only reads its task, so the same task gives bit-identical
numbers in any process (the engine is deterministic).
"""
from __future__ import annotations

import datetime
import functools
import hashlib
import importlib.machinery
import inspect
import os
import socket
import subprocess
import time
import traceback
import warnings

import numpy as np

__all__ = [
    "MEASURES",
    "elastic_results",
    "evaluate",
    "flatten_results",
    "jitter_positions",
    "provenance",
    "spin_results",
]

#: built-in measurements by name: (module, class)
MEASURES = {"spin": ("chiralgran.measure", "EmergentSpin"),
            "elastic": ("chiralgran.measure", "ElasticTensor")}


def measure_class(name):
    """The class of a built-in measurement (``"spin"`` or ``"elastic"``)."""
    mod, cls = MEASURES[name]
    return getattr(importlib.import_module(mod), cls)


@functools.lru_cache(maxsize=1)
def provenance() -> dict:
    """What ran a point: chiralgran version, engine id, git commit, host (cached per process).

    ``engine_id`` is the first 12 hex digits of the SHA-256 of the compiled extension
    modules of the package (the binaries that ran); ``commit`` is ``git describe`` of the
    package's source tree with ``-dirty`` for uncommitted changes, or ``""`` when the
    package is not in a git work tree (an installed wheel)."""
    import chiralgran
    pkg = os.path.dirname(os.path.abspath(chiralgran.__file__))
    h = hashlib.sha256()
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    for name in sorted(os.listdir(pkg)):
        if name.endswith(suffixes):
            with open(os.path.join(pkg, name), "rb") as fh:
                h.update(name.split(".")[0].encode())
                h.update(hashlib.sha256(fh.read()).digest())
    commit = ""
    try:
        out = subprocess.run(["git", "-C", pkg, "describe", "--always", "--dirty",
                              "--abbrev=12", "--exclude", "*"], capture_output=True,
                             text=True, timeout=10, check=False)
        if out.returncode == 0:
            commit = out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return {"chiralgran_version": chiralgran.__version__, "engine_id": h.hexdigest()[:12],
            "commit": commit, "host": socket.gethostname()}


def _worker_name():
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return ""


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")


# ---------------------------------------------------------------------- results
def flatten_results(d: dict, prefix: str = "") -> dict:
    """A measure's dict -> flat ``name -> scalar``.

    Nested dicts are joined with ``.``; arrays go element by element with ``_i_j``
    suffixes (``C`` (4, 4) -> ``C_0_0`` .. ``C_3_3``; ``C_err`` -> ``C_0_0_err`` ..., so
    ``X_err`` stays the error of ``X``); ``None`` is NaN.  Values must be numbers, bools
    or strings."""
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten_results(v, name + "."))
            continue
        if isinstance(v, (list, tuple, np.ndarray)):
            a = np.asarray(v)
            if a.dtype == object:
                raise TypeError(f"result {name!r} is not an array of numbers: {v!r}")
            stem, tail = (name[:-4], "_err") if name.endswith("_err") else (name, "")
            for idx in np.ndindex(a.shape):
                out[stem + "".join(f"_{i}" for i in idx) + tail] = a[idx].item()
            continue
        if v is None:
            v = float("nan")
        if hasattr(v, "item") and not isinstance(v, (str, bytes)):
            v = v.item()
        if not isinstance(v, (bool, int, float, str)):
            raise TypeError(f"result {name!r} = {v!r} is not a number, bool or string")
        out[name] = v
    return out


def spin_results(sp) -> dict:
    """Results of a computed :class:`~chiralgran.measure.EmergentSpin`: Omega (mean spin,
    rad/time), its block error, the particle-to-particle spread, N."""
    return {"Omega": sp.mean, "Omega_err": sp.mean_err, "Omega_std": sp.std,
            "n_particles": len(sp.particle_spin)}


#: keys of ElasticTensor.to_dict() stored by the built-in "elastic" measure
ELASTIC_KEYS = ("C", "C_err", "B", "B_err", "Lambda", "Lambda_err", "A", "A_err", "Gamma",
                "Gamma_err", "G1", "G1_err", "G2", "G2_err", "Ke", "Ke_err", "Ko", "Ko_err",
                "G", "G_err", "Ko_over_G", "Ko_over_G_err", "Omega", "Omega_err",
                "Omega_std", "spinning", "Ko_predicted", "mu_1_minus_eps", "prestress",
                "prestress_err", "linear", "sliding_displacement", "bond_step", "mean_fn",
                "n_particles")


def elastic_results(et) -> dict:
    """Results of a computed :class:`~chiralgran.measure.ElasticTensor`: C and its errors
    (``C_i_j``, row = stress s_i, column = strain e_j), the named moduli and errors, G,
    Ko/G, Omega, the heuristic mu(1-eps)G, prestress, ``linear`` and the largest
    per-step spread of the linearity check (``linearity_spread``)."""
    d = et.to_dict()
    out = {k: d[k] for k in ELASTIC_KEYS if k in d}
    spreads = [np.nanmax(np.asarray(v, float)) for v in d["linearity_spread"].values()
               if np.isfinite(np.asarray(v, float)).any()]
    out["linearity_spread"] = float(max(spreads)) if spreads else float("nan")
    return flatten_results(out)


# ---------------------------------------------------------------------- building
def jitter_positions(dyn, jitter: float, seed: int):
    """Displace every disc by a Gaussian of standard deviation ``jitter`` x its radius in
    x and y (``numpy.random.default_rng(seed)``), through the public state API."""
    if jitter == 0:
        return
    rng = np.random.default_rng(seed)
    state = dyn.get_state()
    pos = np.array(state["pos"], float)
    radius = np.asarray(state["radius"], float)
    pos[:, :2] += jitter * radius[:, None] * rng.standard_normal((len(pos), 2))
    state["pos"] = pos
    dyn.set_state(state, recompute_forces=True)


def _build_toml(task):
    from ..scene import build_scene
    _, dyn = build_scene(task["scene"])
    jitter_positions(dyn, float(task["builder"].get("jitter", 0.0)), task["seed"])
    steps = int(task["scene"]["run"]["steps"])
    if steps:
        dyn.run(steps)
    return dyn


def _call_with_seed(fn, kwargs, seed, takes_seed):
    return fn(**kwargs, seed=seed) if takes_seed else fn(**kwargs)


def _measure(task):
    from ..dynamics import DrivenDynamics
    kind, measure = task["measure_kind"], task["measure"]
    protocol = dict(task["protocol"])
    if task["scene_kind"] == "toml":
        target = _build_toml(task)
    else:
        target = _call_with_seed(task["scene"], task["scene_kwargs"], task["seed"],
                                 task["scene_takes_seed"])
        from ase import Atoms
        if not isinstance(target, (Atoms, DrivenDynamics)):
            raise TypeError(f"the scene callable returned {type(target).__name__}; return "
                            "ase.Atoms with a ChiralGranular calculator or a DrivenDynamics")
        if kind == "callable" and not isinstance(target, DrivenDynamics):
            raise TypeError("a measure callable gets the dynamics: the scene callable must "
                            "return a DrivenDynamics, not Atoms")
    if kind == "callable":
        res = _call_with_seed(functools.partial(measure, target), protocol, task["seed"],
                              task["measure_takes_seed"])
        if not isinstance(res, dict):
            raise TypeError(f"the measure returned {type(res).__name__}, not a dict of numbers")
        return flatten_results(res)
    cls = measure_class(kind)
    if isinstance(target, DrivenDynamics):
        if task["scene_kind"] == "toml":
            drv = target.drive
            protocol.update(amplitude=drv.amplitude, period=drv.period, dt=target.dt)
        obj = cls(**protocol).compute(target.atoms, dyn=target)
    else:
        obj = cls(**protocol).compute(target)
    return spin_results(obj) if kind == "spin" else elastic_results(obj)


def evaluate(task: dict) -> dict:
    """Run one point; returns ``{"id", "meta", "results"}``.

    ``meta`` has ``status`` (``"done"`` / ``"failed"``), ``error`` (``"Type: message"`` of
    what the library raised, ``""`` when done), ``traceback``, ``warnings`` (the distinct
    warnings raised, one per line), ``wall_time`` and ``cpu_time`` (s; their ratio shows
    how much of a core the point had), ``started`` / ``finished`` (UTC ISO 8601),
    ``host``, ``pid``, ``worker`` (dask worker address or ``""``) and
    :func:`provenance`."""
    started, t0, c0 = _now(), time.perf_counter(), time.process_time()
    results, error, tb = {}, "", ""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            results = _measure(task)
            status = "done"
        except Exception as exc:           # noqa: BLE001 - every point error is recorded
            status = "failed"
            error = f"{type(exc).__name__}: {exc}"
            lines = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
            tb = "\n".join(lines.splitlines()[-40:])
    seen = []
    for w in caught:
        text = f"{w.category.__name__}: {w.message}"
        if text not in seen:
            seen.append(text)
    meta = dict(status=status, error=error, traceback=tb, warnings="\n".join(seen),
                wall_time=time.perf_counter() - t0, cpu_time=time.process_time() - c0,
                started=started, finished=_now(),
                pid=os.getpid(), worker=_worker_name(), **provenance())
    return {"id": task["id"], "meta": meta, "results": results}


def takes_seed(fn) -> bool:
    """Whether ``fn`` has a parameter named ``seed``."""
    try:
        return "seed" in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
