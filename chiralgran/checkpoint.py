"""Restart files: the complete state of a :class:`~chiralgran.DrivenDynamics` run.

A checkpoint holds ``Engine.get_state()`` (particles, last forces, cell, drive, contact
list with tangential history, neighbour-list build state) plus everything needed to rebuild
the Python objects: calculator parameters, the drive (type and parameters), point loads,
the dynamics parameters (dt, scheme, step count, overlap limit), the ``atoms`` cell and
pbc, the library version and a format version.  Resuming continues bit for bit.

File format: an uncompressed ``.npz`` (zip) archive with a JSON member ``meta`` and one
member ``state.<key>`` per engine-state entry.  Files are written atomically
(:func:`chiralgran.runfiles.atomic_output`: temporary file in the same folder, fsync,
``os.replace``), so a crash while writing never damages the previous checkpoint at that
path.  Zip CRCs detect truncation and corruption.
"""
from __future__ import annotations

import json
import os
import zipfile

import numpy as np

from .runfiles import atomic_output

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "CheckpointError",
    "Checkpointer",
    "drive_from_dict",
    "drive_to_dict",
    "load_checkpoint",
    "load_dynamics",
    "save_checkpoint",
]

FORMAT = "chiralgran-checkpoint"
#: (major, minor) written.  2.0 added the frame of the rotational drag
#: (``rotational_drag`` / ``rdrag_flow``); a 1.x reader would silently resume such a file in
#: the lab frame, so the major version changed and 1.x readers refuse it.
FORMAT_VERSION = (2, 0)
#: major versions this chiralgran reads (1.x files resume in the lab frame, their only one)
READABLE_MAJORS = (1, 2)


class CheckpointError(ValueError):
    """A checkpoint cannot be read (truncated, corrupt, not a checkpoint, wrong version)."""


# ---------------------------------------------------------------------- drives, loads
def calculator_to_dict(calc):
    """JSON-able calculator parameters: numbers as floats, strings (``rotational_drag``)
    as they are; other values are left out."""
    return {k: (v if isinstance(v, str) else float(v))
            for k, v in calc.parameters.items() if isinstance(v, (int, float, str))}


def drive_to_dict(drive):
    """JSON-able description of a drive (type + parameters)."""
    from .drives import BoundaryShear, NoDrive, OscillatoryShear, SteadyShear
    d = {"direction": np.asarray(drive.direction, float).tolist()}
    if type(drive) is NoDrive:
        d.update(type="none")
    elif type(drive) is OscillatoryShear:
        d.update(type="oscillatory", amplitude=drive.amplitude, period=drive.period,
                 phase=drive.phase)
    elif type(drive) is SteadyShear:
        d.update(type="steady", rate=drive.rate)
    elif type(drive) is BoundaryShear:
        d.update(type="boundary", amplitude=drive.amplitude, period=drive.period,
                 thickness=None if drive.thickness is None else float(drive.thickness))
    else:
        raise TypeError(f"cannot checkpoint a drive of type {type(drive).__name__}: only "
                        "NoDrive, OscillatoryShear, SteadyShear and BoundaryShear are supported")
    return d


def drive_from_dict(d):
    """Inverse of :func:`drive_to_dict`."""
    from .drives import BoundaryShear, NoDrive, OscillatoryShear, SteadyShear
    kind = d.get("type")
    if kind == "none":
        drive = NoDrive()
    elif kind == "oscillatory":
        drive = OscillatoryShear(d["amplitude"], d["period"], d.get("phase", 0.0))
    elif kind == "steady":
        drive = SteadyShear(d["rate"])
    elif kind == "boundary":
        drive = BoundaryShear(d["amplitude"], d["period"], d.get("thickness"))
    else:
        raise CheckpointError(f"unknown drive type {kind!r} in checkpoint")
    if "direction" in d:
        drive.direction = np.array(d["direction"], float).reshape(2, 2)
    return drive


def _loads_to_list(loads):
    return [{"indices": l.indices.tolist(), "force": l.force.tolist(),
             "torque": l.torque.tolist()} for l in loads]


def _loads_from_list(items):
    from .dynamics import PointLoad
    return [PointLoad(it["indices"], it["force"], it["torque"]) for it in items]


# ---------------------------------------------------------------------- writing
def _meta(dyn, extra):
    from . import __version__
    a = dyn.atoms
    return {
        "format": FORMAT,
        "format_version": list(FORMAT_VERSION),
        "chiralgran_version": __version__,
        "n": len(a),
        "calculator": calculator_to_dict(dyn.calc),
        "nthreads": int(dyn.calc.nthreads),
        "drive": drive_to_dict(dyn.drive),
        "loads": _loads_to_list(dyn.loads),
        "dynamics": {"dt": float(dyn.dt), "scheme": dyn.scheme,
                     "nsteps": int(dyn.nsteps), "max_overlap": float(dyn.max_overlap),
                     "time": float(dyn.time)},
        "atoms": {"cell": a.cell.array.tolist(), "pbc": [bool(p) for p in a.pbc],
                  "numbers": np.asarray(a.numbers).tolist()
                  if np.any(a.numbers) else 0},
        "extra": extra or {},
    }


def save_checkpoint(path, dyn, extra=None):
    """Write the full state of ``dyn`` to ``path`` atomically.  Returns the path.

    ``extra`` is a JSON-able dict stored with the checkpoint (the CLI keeps its output
    settings there so that ``chiralgran resume`` continues writing the same files).
    """
    state = dyn.get_state()
    bad = [k for k, v in state.items()
           if isinstance(v, np.ndarray) and v.dtype.kind == "f" and not np.all(np.isfinite(v))]
    if bad:
        from .dynamics import SimulationError
        raise SimulationError(f"step {dyn.nsteps}: refusing to checkpoint a non-finite state "
                              f"({', '.join(bad)}); the previous checkpoint is kept")
    meta = _meta(dyn, extra)
    arrays = {f"state.{k}": np.asarray(v) for k, v in state.items()}
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    path = os.fspath(path)
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    return path


# ---------------------------------------------------------------------- reading
def _check_version(meta, path):
    from . import __version__
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a chiralgran checkpoint (format "
                              f"{meta.get('format')!r})")
    ver = tuple(meta.get("format_version", (0, 0)))
    if not ver or ver[0] not in READABLE_MAJORS:
        readable = " and ".join(f"{m}.x" for m in READABLE_MAJORS)
        raise CheckpointError(
            f"{path} has checkpoint format version {'.'.join(map(str, ver))} (written by "
            f"chiralgran {meta.get('chiralgran_version', '?')}), but this chiralgran "
            f"{__version__} reads formats {readable}; resume it with the chiralgran "
            f"version that wrote it, or restart the run from its scene file")


def _file_kind(head):
    """What a file that is not a zip archive looks like, from its first bytes."""
    if head.startswith(b"\x89HDF"):
        return "an HDF5 file, e.g. a trajectory"
    if head.startswith(b"\x93NUM"):
        return "a .npy array"
    try:
        head.decode("utf-8")
        return "a text file"
    except UnicodeDecodeError:
        return "not a zip archive"


def load_checkpoint(path):
    """Read a checkpoint: returns ``(meta, state)``.

    Raises :class:`CheckpointError` naming the problem for a missing, truncated, corrupt
    or incompatible file.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise CheckpointError(f"checkpoint {path} does not exist")
    if os.path.isdir(path):
        raise CheckpointError(f"{path} is a folder, not a checkpoint")
    with open(path, "rb") as fh:
        head = fh.read(4)
    if head and not head.startswith(b"PK"):
        what = _file_kind(head)
        raise CheckpointError(f"{path} is not a chiralgran checkpoint ({what}); give the "
                              "run's .ckpt file, written by `chiralgran run` or "
                              "dyn.checkpoint(...)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, EOFError, ValueError, OSError, KeyError) as exc:
        raise CheckpointError(
            f"checkpoint {path} is truncated or corrupt ({type(exc).__name__}: {exc}); it was "
            "not written completely by chiralgran (which writes atomically) or was damaged "
            "afterwards: resume from an earlier checkpoint or restart the run") from exc
    if "meta" not in data:
        raise CheckpointError(f"{path} is not a chiralgran checkpoint (no 'meta' entry)")
    try:
        meta = json.loads(bytes(data.pop("meta")).decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"checkpoint {path} has corrupt metadata ({exc})") from exc
    _check_version(meta, path)
    state = {}
    for k, v in data.items():
        if k.startswith("state."):
            state[k[6:]] = v.item() if v.ndim == 0 else v
    missing = {"pos", "vel", "theta", "omega", "pair_s", "href", "t"} - set(state)
    if missing:
        raise CheckpointError(f"checkpoint {path} lacks engine state {sorted(missing)}")
    return meta, state


def load_dynamics(path, cls=None, nthreads=None, **kwargs):
    """Rebuild a :class:`DrivenDynamics` from a checkpoint; the run continues bit for bit.

    ``kwargs`` (trajectory, logfile, loginterval, ...) go to the dynamics constructor.
    """
    import inspect

    from .build import discs
    from .calculator import ChiralGranular
    from .dynamics import DrivenDynamics
    cls = DrivenDynamics if cls is None else cls
    meta, st = load_checkpoint(path)
    am = meta["atoms"]
    cell = np.array(am["cell"], float)
    atoms = discs(st["pos"], st["radius"], cell, pbc=tuple(am["pbc"]))
    if am.get("numbers"):
        atoms.numbers = np.array(am["numbers"], int)
    atoms.set_masses(st["mass"])
    mom = np.zeros((len(atoms), 3))
    mom[:, :2] = st["vel"] * st["mass"][:, None]
    atoms.set_momenta(mom)
    atoms.arrays["angles"][:] = st["theta"]
    atoms.arrays["angular_velocities"][:] = st["omega"]
    cpar = dict(meta["calculator"])
    # checkpoints written before the rotational-drag frame existed used the lab frame
    cpar.setdefault("rotational_drag", "lab")
    atoms.calc = ChiralGranular(**cpar,
                                nthreads=meta.get("nthreads") if nthreads is None else nthreads)
    dm = meta["dynamics"]
    opts = {"drive": drive_from_dict(meta["drive"]), "loads": _loads_from_list(meta["loads"]),
            "scheme": dm["scheme"], "affine_start": False, "check_timestep": False,
            "max_overlap": dm["max_overlap"]}
    if "initial_overlap" in inspect.signature(cls.__init__).parameters:
        opts["initial_overlap"] = None      # the state was accepted when it was written
    opts.update(kwargs)
    dyn = cls(atoms, dm["dt"], **opts)
    dyn.set_state(st)
    dyn.nsteps = int(dm["nsteps"])
    dyn._pull()
    dyn.checkpoint_meta = meta
    return dyn


class Checkpointer:
    """Observer writing a checkpoint of ``dyn`` to ``path`` whenever it is called.

    ``dyn.attach(Checkpointer("run.ckpt", dyn), interval=1000)``.  Each write replaces
    the previous file atomically.  ``extra`` (JSON-able dict) is stored with it.
    """

    def __init__(self, path, dyn, extra=None):
        self.path = os.fspath(path)
        self.dyn = dyn
        self.extra = dict(extra or {})
        self.nwritten = 0
        self.last_step = None

    def __call__(self):
        save_checkpoint(self.path, self.dyn, self.extra)
        self.nwritten += 1
        self.last_step = int(self.dyn.nsteps)
