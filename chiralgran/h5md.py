"""HDF5 trajectories in the H5MD layout (https://www.nongnu.org/h5md/), with chiralgran data.

Layout (T frames, N discs, everything float64 unless noted)::

    h5md/                       attrs version=[1, 1]; author/ (name), creator/ (name, version)
    particles/all/
        box/                    attrs dimension=2, boundary=["periodic"|"none"] * 2
                                (dimension=3: the discs embedded in 3D, see H5MDWriter)
            edges/{step,time,value (T, 2, 2)}   cell vectors as rows (ASE convention)
        position/{step (T,) int64, time (T,), value (T, N, 2)}
        velocity/{..., value (T, N, 2)}
        force/{..., value (T, N, 2)}            forces of the last step (dynamics)
        angle/{..., value (T, N)}               accumulated, never wrapped (rad)
        angular_velocity/{..., value (T, N)}
        torque/{..., value (T, N)}
        radius  (N,)  fixed                     mass  (N,)  fixed
    observables/<name>/{step, time, value (T, ...)}
    parameters/                 attr "chiralgran" = JSON (calculator, drive, dt, scheme, ...)
    chiralgran/contacts/        (contacts=True) ragged per-frame contact network:
        step, time, offset (T,) int64, count (T,) int64,
        i, j (int32), s, fn, ft (float64), state (uint8: 1 stick, 2/3 slide +/-)  flat

Every ``step``/``time`` dataset is the same HDF5 dataset, hard-linked into each element.
Per-frame series are chunked one frame per chunk (each chunk written once) and compressed
(gzip by default, or lzf); the flat contact datasets are chunked uncompressed (their last
chunk is rewritten in place).  The file is flushed after every frame, so a killed run
leaves every frame written so far readable; a last frame torn by a kill during a flush
is skipped by the reader and dropped by an appending writer.

``H5MDWriter`` is an ASE-style observer::

    dyn.attach(H5MDWriter("run.h5", atoms, dyn=dyn, contacts=False), interval=100)
"""
from __future__ import annotations

import contextlib
import json
import os
import warnings

import h5py
import numpy as np
from ase import Atoms
from ase.calculators.singlepoint import SinglePointCalculator

from .defaults import disc_inertia
from .frames import FrameFile

__all__ = [
    "H5MDReader",
    "H5MDWriter",
    "is_h5md",
    "read_h5md",
    "run_parameters",
    "standard_observables",
]

_PER_FRAME = {  # element: (tail shape from N, source)
    "position": 2, "velocity": 2, "force": 2, "angle": 1, "angular_velocity": 1, "torque": 1,
}
_CONTACT_FIELDS = {"i": np.int32, "j": np.int32, "s": np.float64, "state": np.uint8,
                   "fn": np.float64, "ft": np.float64}


def _open_read(path):
    """Open for reading; a file whose writer was killed (SWMR consistency flags still
    set) is opened in SWMR-read mode, which HDF5 guarantees to be consistent."""
    try:
        return h5py.File(path, "r")
    except OSError:
        return h5py.File(path, "r", libver="latest", swmr=True)


def _recover(path):
    """Rewrite a file left open-for-write by a killed writer into a clean copy
    (written next to it, fsynced, renamed over it): what was written is kept.

    The whole tree is copied in one ``H5Ocopy``, which keeps the hard links of the shared
    step/time datasets (copying group by group would make separate copies of them)."""
    from .runfiles import fsync_dir
    tmp = f"{path}.recover.tmp"
    with _open_read(path) as src, h5py.File(tmp, "w", libver="latest") as dst:
        src.copy(src["/"], dst, name="_root")
        for key, val in src.attrs.items():
            dst.attrs[key] = val
        for name in list(dst["_root"]):
            dst.move(f"_root/{name}", name)
        del dst["_root"]
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    fsync_dir(os.path.dirname(os.path.abspath(path)))


def _relink_clock(f, step, time):
    """Make every ``step``/``time`` dataset the shared one again (files recovered by
    chiralgran <= 0.1.0 had separate copies that stopped growing)."""
    groups = [f["particles/all"][k] for k in f["particles/all"]
              if isinstance(f["particles/all"][k], h5py.Group)]
    groups.append(f["particles/all/box/edges"])
    if "observables" in f:
        groups += [f["observables"][k] for k in f["observables"]]
    if "chiralgran/contacts" in f:
        groups.append(f["chiralgran/contacts"])
    for g in groups:
        for name, ds in (("step", step), ("time", time)):
            if name in g and g[name] != ds:
                del g[name]
                g[name] = ds


def is_h5md(path):
    """True if ``path`` is an HDF5 file with an ``h5md`` group."""
    try:
        if not h5py.is_hdf5(path):
            return False
        with _open_read(path) as f:
            return "h5md" in f
    except OSError:
        return False


def run_parameters(atoms, dyn=None, n=None):
    """JSON-able parameters of a run: calculator, drive, point loads, dt, scheme, overlap
    limit (what a trajectory records in ``parameters/``)."""
    from . import __version__
    from .checkpoint import _loads_to_list, calculator_to_dict, drive_to_dict
    p = {"chiralgran_version": __version__, "n": len(atoms) if n is None else int(n)}
    calc = getattr(atoms, "calc", None)
    if calc is not None and hasattr(calc, "parameters"):
        p["calculator"] = calculator_to_dict(calc)
    if dyn is not None:
        try:
            p["drive"] = drive_to_dict(dyn.drive)
        except TypeError:
            p["drive"] = {"type": type(dyn.drive).__name__}
        p["loads"] = _loads_to_list(dyn.loads)
        p["dynamics"] = {"dt": float(dyn.dt), "scheme": dyn.scheme,
                         "max_overlap": float(dyn.max_overlap)}
    return p


def standard_observables(dyn=None):
    """Cheap scalar time series: kinetic/rotational energy, mean spin, drive strain."""
    def ekin(atoms):
        return float(atoms.get_kinetic_energy())

    def erot(atoms):
        m = atoms.get_masses()
        inertia = disc_inertia(m, atoms.arrays["radii"])
        return float(0.5 * np.sum(inertia * atoms.arrays["angular_velocities"] ** 2))

    def spin(atoms):
        return float(np.mean(atoms.arrays["angular_velocities"]))

    obs = {"kinetic_energy": ekin, "rotational_energy": erot, "mean_angular_velocity": spin}
    if dyn is not None:
        obs["strain"] = lambda atoms: float(dyn.drive.g(dyn.get_time())[0])
    return obs


class H5MDWriter:
    """Write frames of ``atoms`` (and of ``dyn``) to an H5MD file; an ASE observer.

    Parameters
    ----------
    path : str
        File name (``.h5``).
    atoms : ase.Atoms
        The discs (the same object the dynamics moves).
    dyn : DrivenDynamics, optional
        Gives step, time, drive and parameters; without it frames are numbered 0, 1, ...
        and the time is ``atoms.info.get("time", step)``.
    mode : {"w", "a"}
        "w" creates (truncates) the file; "a" appends to an existing file (or creates it).
        When appending with ``dyn``, frames later than ``dyn.nsteps`` (written after the
        checkpoint a run was resumed from) are removed, and a frame at the current step
        that is already stored is not written twice.
    contacts : bool
        Also store the contact network (i, j, s, state, fn, ft) of every frame.
    observables : dict name -> callable(atoms), optional
        Extra time series; the defaults (:func:`standard_observables`) are always written
        unless ``default_observables=False``.
    compression : {"gzip", "lzf", None}
    compression_opts : int
        gzip level.
    velocities, forces : bool
        Store velocity, force and torque.
    frames_per_chunk : int
        Frames per HDF5 chunk of the per-particle series.  1 keeps the per-frame flush
        cheap (a flush recompresses the partly filled last chunk); raise it for better
        compression of small systems written rarely.
    dimension : {2, 3}
        2: the 2D layout.  3: the same discs embedded in 3D (box dimension 3, edges
        (T, 3, 3) with the cell's third vector, position/velocity/force (T, N, 3) with
        z = 0), which the H5MD readers of 3D codes (MDAnalysis) require.  Both read back
        the same with :class:`H5MDReader`.  When appending, the file's layout is kept.
    """

    def __init__(self, path, atoms, dyn=None, mode="w", contacts=False, observables=None,
                 default_observables=True, compression="gzip", compression_opts=4,
                 velocities=True, forces=True, author=None, frames_per_chunk=1, dimension=2):
        if mode not in ("w", "a"):
            raise ValueError(f"mode must be 'w' or 'a', got {mode!r}")
        if dimension not in (2, 3):
            raise ValueError(f"dimension must be 2 or 3, got {dimension!r}")
        self.dimension = int(dimension)
        self.path = os.fspath(path)
        self.atoms = atoms
        self.dyn = dyn
        self.contacts = bool(contacts)
        self.n = len(atoms)
        obs = standard_observables(dyn) if default_observables else {}
        obs.update(observables or {})
        self.observables = obs
        self._comp = {} if compression is None else (
            {"compression": "gzip", "compression_opts": int(compression_opts)}
            if compression == "gzip" else {"compression": compression})
        self._elements = [k for k in _PER_FRAME
                          if (velocities or k != "velocity")
                          and (forces or k not in ("force", "torque"))]
        self._obs_nan = []
        self._frames_per_chunk = max(1, int(frames_per_chunk))
        exists = os.path.exists(self.path) and mode == "a"
        # libver="latest" + SWMR: the file on disk stays valid if the run is killed
        # mid-write (HDF5 orders its metadata flushes); all datasets exist before SWMR
        # starts, as it requires
        if exists:
            try:
                self.file = h5py.File(self.path, "a", libver="latest")
            except OSError:          # killed writer: consistency flags set, recover a copy
                _recover(self.path)
                self.file = h5py.File(self.path, "a", libver="latest")
        else:
            self.file = h5py.File(self.path, "w", libver="latest")
        if exists and "h5md" in self.file:
            self._open_existing()
        else:
            self._create(author)
        self._cache()
        self.file.flush()
        try:
            self.file.swmr_mode = True
        except (ValueError, RuntimeError, OSError):   # e.g. an old-format file appended to
            pass

    def _cache(self):
        f = self.file
        part = f["particles/all"]
        self._ds = {name: part[name]["value"] for name in self._elements}
        self._ds["box"] = part["box/edges/value"]
        self._obs_ds = {name: f["observables"][name]["value"]
                        for name in list(self.observables) + self._obs_nan}
        self._cont = ({name: f["chiralgran/contacts"][name]
                       for name in list(_CONTACT_FIELDS) + ["offset", "count"]}
                      if self.contacts else None)

    # ------------------------------------------------------------------ layout
    def _chunk(self, tail, itemsize=8):
        # few frames per chunk: every flush recompresses the partly filled last chunk
        return (self._frames_per_chunk,) + tuple(tail)

    def _series(self, group, name, tail, dtype=np.float64):
        g = group.require_group(name)
        g["step"] = self._step
        g["time"] = self._time
        g.create_dataset("value", shape=(0,) + tuple(tail), maxshape=(None,) + tuple(tail),
                         dtype=dtype, chunks=self._chunk(tail, np.dtype(dtype).itemsize),
                         **self._comp)
        return g

    def _create(self, author):
        from . import __version__
        f = self.file
        h = f.create_group("h5md")
        h.attrs["version"] = np.array([1, 1], dtype=np.int32)
        a = h.create_group("author")
        a.attrs["name"] = author or os.environ.get("USER", "unknown")
        c = h.create_group("creator")
        c.attrs["name"] = "chiralgran"
        c.attrs["version"] = __version__
        part = f.create_group("particles/all")
        # the shared step/time datasets
        tmp = part.create_group("position")
        self._step = tmp.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64,
                                        chunks=(1024,))
        self._time = tmp.create_dataset("time", shape=(0,), maxshape=(None,), dtype=np.float64,
                                        chunks=(1024,))
        d = self.dimension
        tmp.create_dataset("value", shape=(0, self.n, d), maxshape=(None, self.n, d),
                           dtype=np.float64, chunks=self._chunk((self.n, d)), **self._comp)
        for name in self._elements:
            if name != "position":
                self._series(part, name, (self.n,) if _PER_FRAME[name] == 1 else (self.n, d))
        box = part.create_group("box")
        box.attrs["dimension"] = np.int32(d)
        pbc = self.atoms.pbc
        box.attrs["boundary"] = np.array(["periodic" if p else "none" for p in pbc[:d]],
                                         dtype=h5py.string_dtype())
        self._series(box, "edges", (d, d))
        part.create_dataset("radius", data=np.asarray(self.atoms.arrays["radii"], float))
        part.create_dataset("mass", data=np.asarray(self.atoms.get_masses(), float))
        obs = f.create_group("observables")
        for name, fn in self.observables.items():
            val = np.asarray(fn(self.atoms), float)
            self._series(obs, name, val.shape)
        par = f.create_group("parameters")
        par.attrs["chiralgran"] = json.dumps(self._parameters())
        if self.contacts:
            cg = f.create_group("chiralgran/contacts")
            cg["step"] = self._step
            cg["time"] = self._time
            for name in ("offset", "count"):
                cg.create_dataset(name, shape=(0,), maxshape=(None,), dtype=np.int64,
                                  chunks=(1024,))
            for name, dt in _CONTACT_FIELDS.items():
                # uncompressed: a partly filled chunk is rewritten in place at every
                # flush, so a kill during a flush cannot tear the frames before it
                cg.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dt,
                                  chunks=(4096,))

    def _parameters(self):
        return run_parameters(self.atoms, self.dyn, self.n)

    def _open_existing(self):
        f = self.file
        part = f["particles/all"]
        nfile = part["radius"].shape[0]
        if nfile != self.n:
            raise ValueError(f"cannot append to {self.path}: it holds {nfile} particles, "
                             f"atoms has {self.n}; write to a new file")
        self._step = part["position/step"]
        self._time = part["position/time"]
        self.dimension = int(part["box"].attrs["dimension"])
        _relink_clock(f, self._step, self._time)
        self._elements = [k for k in _PER_FRAME if k in part]
        have = set(f["observables"].keys()) if "observables" in f else set()
        missing = set(self.observables) - have
        if missing:
            warnings.warn(f"{self.path} has no observables {sorted(missing)}; not written",
                          stacklevel=2)
        self.observables = {k: v for k, v in self.observables.items() if k in have}
        # series in the file that this writer does not compute get NaN, to stay aligned
        self._obs_nan = sorted(have - set(self.observables))
        self.contacts = self.contacts and "chiralgran/contacts" in f
        keep = _readable_frames(f)
        if self.dyn is not None and keep:
            keep = min(keep, int(np.searchsorted(self._step[:keep], self.dyn.nsteps,
                                                 side="right")))
        if keep < len(self._step) or any(ds.shape[0] != keep for ds in self._values()):
            self._truncate(keep)

    def _truncate(self, nframes):
        """Keep the first ``nframes`` frames (after a resume from an earlier checkpoint)."""
        f = self.file
        cont = f.get("chiralgran/contacts")
        if cont is not None:
            if len(cont["offset"]) > nframes:
                flat = int(cont["offset"][nframes])
            else:
                flat = (int(cont["offset"][nframes - 1]) + int(cont["count"][nframes - 1])
                        if nframes else 0)
            for name in _CONTACT_FIELDS:
                cont[name].resize((min(flat, cont[name].shape[0]),))
            cont["offset"].resize((nframes,))
            cont["count"].resize((nframes,))
        for ds in self._values():
            ds.resize((nframes,) + ds.shape[1:])
        self._step.resize((nframes,))
        self._time.resize((nframes,))
        self.file.flush()

    def _values(self):
        f = self.file
        out = [f["particles/all"][k]["value"] for k in self._elements]
        out.append(f["particles/all/box/edges/value"])
        out += [f["observables"][k]["value"] for k in list(self.observables) + self._obs_nan]
        return out

    # ------------------------------------------------------------------ writing
    def _append(self, ds, value):
        k = ds.shape[0]
        ds.resize((k + 1,) + ds.shape[1:])
        ds[k] = value

    def write(self, atoms=None):
        """Append one frame (the current state)."""
        atoms = self.atoms if atoms is None else atoms
        if len(atoms) != self.n:
            raise ValueError(f"atoms has {len(atoms)} particles, the file {self.n}")
        nframe = len(self._step)
        if self.dyn is not None:
            step, time = int(self.dyn.nsteps), float(self.dyn.get_time())
            if nframe and int(self._step[nframe - 1]) == step:
                return      # this frame is stored already (resumed run)
        else:
            step = nframe
            time = float(atoms.info.get("time", step))
        res = getattr(atoms.calc, "results", {}) if atoms.calc is not None else {}
        d = self.dimension
        data = {"position": atoms.positions[:, :d],
                "velocity": atoms.get_velocities()[:, :d],
                "angle": atoms.arrays["angles"],
                "angular_velocity": atoms.arrays["angular_velocities"]}
        frc = res.get("forces")
        data["force"] = np.asarray(frc)[:, :d] if frc is not None else np.full((self.n, d), np.nan)
        tq = res.get("torques")
        data["torque"] = np.asarray(tq) if tq is not None else np.full(self.n, np.nan)
        for name in self._elements:
            self._append(self._ds[name], data[name])
        self._append(self._ds["box"], atoms.cell.array[:d, :d])
        for name, fn in self.observables.items():
            self._append(self._obs_ds[name], np.asarray(fn(atoms), float))
        for name in self._obs_nan:
            ds = self._obs_ds[name]
            self._append(ds, np.full(ds.shape[1:], np.nan))
        if self.contacts:
            self._write_contacts()
        self._append(self._time, time)
        self._append(self._step, step)      # last: a frame counts once its step is there
        self.file.flush()

    def _write_contacts(self):
        cont = self._cont
        if self.dyn is None:
            ii = np.zeros(0, np.int32)
            sel = {"i": ii, "j": ii, "s": np.zeros(0), "state": np.zeros(0, np.uint8),
                   "fn": np.zeros(0), "ft": np.zeros(0)}
        else:
            # the closed contacts of this frame's state, with their forces: a function of
            # the state only, so a resumed run writes what the uninterrupted one does
            c = self.dyn.contacts()
            sel = {"i": c.i, "j": c.j, "s": c.s, "state": c.state, "fn": c.fn, "ft": c.ft}
        start = cont["i"].shape[0]
        cnt = len(sel["i"])
        for name, dtype in _CONTACT_FIELDS.items():
            ds = cont[name]
            ds.resize((start + cnt,))
            if cnt:
                ds[start:] = np.asarray(sel[name], dtype)
        self._append(cont["offset"], start)
        self._append(cont["count"], cnt)

    __call__ = write

    def close(self):
        if self.file.id.valid:
            self.file.flush()
            self.file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        with contextlib.suppress(Exception):     # interpreter shutdown: nothing to report
            self.close()


def _value_datasets(f):
    part = f["particles/all"]
    out = [part[k]["value"] for k in part
           if isinstance(part[k], h5py.Group) and "value" in part[k]]
    out.append(part["box/edges/value"])
    if "observables" in f:
        out += [f["observables"][k]["value"] for k in f["observables"]]
    return out


def _readable_frames(f, check=None):
    """Number of complete frames: every series has them and the last ``check`` frames
    (default: one chunk plus one) can be read (a kill during a flush may leave the frame
    being written torn)."""
    if check is None:
        check = 1 + max((ds.chunks or (1,))[0] for ds in _value_datasets(f))
    n = min([f["particles/all/position/step"].shape[0],
             f["particles/all/position/time"].shape[0]]
            + [ds.shape[0] for ds in _value_datasets(f)])
    cont = f.get("chiralgran/contacts")
    if cont is not None:
        n = min(n, cont["offset"].shape[0], cont["count"].shape[0])
    k = n
    while k > 0 and n - k < check:
        try:
            for ds in _value_datasets(f):
                ds[k - 1]
            if cont is not None:
                a, c = int(cont["offset"][k - 1]), int(cont["count"][k - 1])
                for name in _CONTACT_FIELDS:
                    if cont[name].shape[0] < a + c:
                        raise OSError("contacts incomplete")
                    cont[name][a: a + c]
            break
        except OSError:
            k -= 1
    return k


class H5MDReader(FrameFile):
    """Random access to the frames of an H5MD file written by :class:`H5MDWriter`.

    ``len(reader)``, ``reader[k]`` (``ase.Atoms``), ``reader[a:b]`` (list),
    ``reader.contacts(k)`` (dict of arrays), ``reader.observable(name)`` ((step, time,
    value)), ``reader.parameters`` (dict).
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise FileNotFoundError(f"{self.path} does not exist")
        try:
            self.file = _open_read(self.path)
        except OSError as exc:
            raise OSError(f"cannot open {self.path} as HDF5 ({exc}); the file is damaged or "
                          "not a trajectory") from exc
        if "h5md" not in self.file or "particles/all/position" not in self.file:
            self.file.close()
            raise ValueError(f"{self.path} is not an H5MD trajectory (no h5md group or "
                             "particles/all/position)")
        part = self.file["particles/all"]
        # complete frames: the writer appends the step last; a torn last frame is skipped
        self.nframes = _readable_frames(self.file)
        self.n = int(part["radius"].shape[0])
        self.radius = part["radius"][:]
        self.mass = part["mass"][:]
        bnd = [b.decode() if isinstance(b, bytes) else str(b)
               for b in part["box"].attrs["boundary"]]
        self.pbc = tuple(b == "periodic" for b in bnd[:2]) + (False,)
        self.dimension = int(part["box"].attrs["dimension"])
        par = self.file["parameters"].attrs.get("chiralgran") if "parameters" in self.file else None
        self.parameters = json.loads(par) if par else {}

    def __len__(self):
        return self.nframes

    @property
    def steps(self):
        return self.file["particles/all/position/step"][: self.nframes]

    @property
    def times(self):
        return self.file["particles/all/position/time"][: self.nframes]

    def observables(self):
        return list(self.file["observables"].keys()) if "observables" in self.file else []

    def observable(self, name):
        g = self.file["observables"][name]
        return g["step"][: self.nframes], g["time"][: self.nframes], g["value"][: self.nframes]

    def _frame(self, k):
        part = self.file["particles/all"]
        n = self.n
        pos = np.zeros((n, 3))
        pos[:, :2] = part["position/value"][k][:, :2]
        cell = np.zeros((3, 3))
        cell[2, 2] = 1.0
        cell[:2, :2] = part["box/edges/value"][k][:2, :2]
        atoms = Atoms(numbers=np.zeros(n, int), positions=pos, cell=cell, pbc=self.pbc)
        atoms.set_array("radii", self.radius.copy())
        atoms.set_masses(self.mass.copy())
        atoms.set_array("angles", part["angle/value"][k] if "angle" in part else np.zeros(n))
        atoms.set_array("angular_velocities",
                        part["angular_velocity/value"][k] if "angular_velocity" in part
                        else np.zeros(n))
        if "velocity" in part:
            mom = np.zeros((n, 3))
            mom[:, :2] = part["velocity/value"][k][:, :2] * self.mass[:, None]
            atoms.set_momenta(mom)
        if "torque" in part:
            atoms.set_array("torques", part["torque/value"][k])
        atoms.info["step"] = int(part["position/step"][k])
        atoms.info["time"] = float(part["position/time"][k])
        for name in self.observables():
            v = self.file["observables"][name]["value"][k]
            atoms.info[name] = np.array(v) if np.ndim(v) else float(v)
        if "force" in part:
            f = np.zeros((n, 3))
            f[:, :2] = part["force/value"][k][:, :2]
            if np.all(np.isfinite(f)):
                atoms.calc = SinglePointCalculator(atoms, forces=f)
        return atoms

    def contacts(self, k):
        """Contact network of frame ``k``: dict i, j, s, state, fn, ft."""
        if "chiralgran/contacts" not in self.file:
            raise KeyError(f"{self.path} has no contacts (write with contacts=True)")
        c = self.file["chiralgran/contacts"]
        k = range(self.nframes)[k]
        a, n = int(c["offset"][k]), int(c["count"][k])
        return {name: c[name][a: a + n] for name in _CONTACT_FIELDS}

    def close(self):
        self.file.close()


def read_h5md(path, index=slice(None)):
    """Frames of an H5MD trajectory as ``ase.Atoms`` (with ``radii``, ``angles``,
    ``angular_velocities``, ``torques`` arrays, forces in a SinglePointCalculator, and
    ``info['step']``, ``info['time']`` and the observables).  ``index``: int -> one Atoms,
    slice (default: all) -> list; a string like ``"::10"`` or ``"-1"`` is accepted."""
    if isinstance(index, str):
        from ase.io.formats import string2index
        index = string2index(index)
    with H5MDReader(path) as r:
        return r[index]
