"""GSD trajectories (HOOMD-blue's format, read natively by OVITO, freud and HOOMD).

A frame is the HOOMD schema of a 2D system (``configuration/dimensions = 2``)::

    configuration/step          the dynamics step
    configuration/box           [Lx, Ly, 0, xy, 0, 0]: a1 = (Lx, 0), a2 = (xy Ly, Ly)
    particles/N, types = ["disc"], typeid = 0
    particles/position          (N, 3), z = 0, centred box: -L/2 <= r < L/2 on periodic axes
    particles/image             (N, 3) periodic images (unwrapped = position + image . box)
    particles/diameter          2 R
    particles/mass, velocity    m; (vx, vy, 0)
    particles/orientation       quaternion (cos th/2, 0, 0, sin th/2) of the disc angle th
    particles/moment_inertia    (0, 0, I) with I = m R^2 / 2
    particles/angmom            HOOMD's quaternion momentum 2 q x (0, 0, 0, I omega)
    log/particles/chiralgran/{angle, angular_velocity, torque} (N,) float64; force (N, 3)
    log/chiralgran/time         (1,) float64
    log/chiralgran/<observable> the trajectory's observables (kinetic_energy, ...)
    log/chiralgran/cell_rotation  (1,) angle by which the ASE cell was rotated so that its
                                first vector lies along x (0 for chiralgran's cells)
    log/chiralgran/box          (3,) [Lx, Ly, xy] in float64 (configuration/box is float32)
    chiralgran/parameters       (frame 0, outside log/) the run's parameters, JSON as uint8

HOOMD's box has its first vector along x and its origin at the centre; ASE cells start at 0
and may point anywhere, so positions are rotated by ``-cell_rotation`` and shifted by half
the cell (vectors and the disc angles are rotated with them).  :class:`GSDReader` undoes
both and returns ``ase.Atoms`` like :class:`~chiralgran.h5md.H5MDReader` does.

Precision: ``precision="single"`` (default) writes HOOMD's float32 schema that every GSD
reader (OVITO, HOOMD < 7, freud) opens; ``"double"`` writes float64 (GSD >= 5, OVITO >=
3.15.2, HOOMD >= 7).  The logged chiralgran quantities are float64 either way; the exact
archive of a run is its H5MD file.  A non-periodic axis (``BoundaryShear``) is written in
the drive's cell, whose extent along y the discs may leave (HOOMD boxes are periodic).

``GSDWriter`` is an ASE-style observer like :class:`~chiralgran.h5md.H5MDWriter`; it needs
``pip install gsd`` (or ``pip install "chiralgran[gsd]"``).
"""
from __future__ import annotations

import contextlib
import json
import os

import numpy as np

from .frames import FrameFile

__all__ = ["GSDReader", "GSDWriter", "hoomd_frame", "is_gsd", "read_gsd", "write_gsd"]


def _gsd_hoomd():
    try:
        import gsd.hoomd
    except ImportError:
        raise ImportError("GSD files need the gsd package: pip install gsd (or "
                          "pip install 'chiralgran[gsd]')") from None
    return gsd.hoomd


def _open(hoomd, path, mode, precision="single"):
    """gsd.hoomd.open; precision="double" needs gsd >= 5 (older versions write float32)."""
    if precision == "single":
        return hoomd.open(path, mode)
    try:
        return hoomd.open(path, mode, precision=precision)
    except TypeError:
        raise ImportError("double-precision GSD files need gsd >= 5: pip install -U gsd, or "
                          "write precision='single'") from None


def is_gsd(path):
    """True if ``path`` is a GSD file (by its magic number)."""
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == bytes.fromhex("DF65DF65DF65DF65")
    except OSError:
        return False


def _rotation(H):
    """(R, phi): R rotates the first cell vector onto +x."""
    phi = float(np.arctan2(H[0, 1], H[0, 0]))
    if phi == 0.0:
        return np.eye(2), 0.0
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, s], [-s, c]]), phi


def hoomd_frame(atoms, step=0, time=None, observables=None):
    """The ``gsd.hoomd.Frame`` of one ``Atoms`` (see the module docstring).

    Parameters
    ----------
    atoms : ase.Atoms
        Discs with ``radii`` (and ``angles``, ``angular_velocities``, masses, momenta).
    step : int
    time : float, optional
        Default ``atoms.info.get("time", step)``.
    observables : dict name -> value, optional
        Per-frame scalars or arrays logged under ``log/chiralgran/<name>``.
    """
    from .defaults import disc_inertia
    hoomd = _gsd_hoomd()
    n = len(atoms)
    H = np.asarray(atoms.cell.array[:2, :2], float)
    R, phi = _rotation(H)
    Hr = H @ R.T                                  # rows: rotated cell vectors
    if not (Hr[1, 1] > 0 and Hr[0, 0] > 0):
        raise ValueError("GSD needs a right-handed cell (a x b along +z); this cell is "
                         f"{H.tolist()}")
    Lx, Ly = Hr[0, 0], Hr[1, 1]
    xy = Hr[1, 0] / Ly
    pbc = atoms.pbc[:2]
    pos = atoms.positions[:, :2] @ R.T
    frac = np.linalg.solve(Hr.T, pos.T).T
    image = np.zeros((n, 3), np.int32)
    for ax in range(2):
        if pbc[ax]:
            k = np.floor(frac[:, ax])
            frac[:, ax] -= k
            image[:, ax] = k.astype(np.int32)
    pos = (frac - 0.5) @ Hr                       # centred box
    radii = np.asarray(atoms.arrays["radii"], float)
    mass = atoms.get_masses()
    theta = np.asarray(atoms.arrays.get("angles", np.zeros(n)), float) - phi
    omega = np.asarray(atoms.arrays.get("angular_velocities", np.zeros(n)), float)
    inertia = disc_inertia(mass, radii)
    f = hoomd.Frame()
    f.configuration.step = int(step)
    f.configuration.dimensions = 2
    f.configuration.box = [Lx, Ly, 0.0, xy, 0.0, 0.0]
    p = f.particles
    p.N = n
    p.types = ["disc"]
    p.typeid = np.zeros(n, np.uint32)
    p.position = np.column_stack([pos, np.zeros(n)])
    p.image = image
    p.diameter = 2.0 * radii
    p.mass = mass
    vel = atoms.get_velocities()[:, :2] @ R.T
    p.velocity = np.column_stack([vel, np.zeros(n)])
    c, s = np.cos(theta / 2), np.sin(theta / 2)
    z = np.zeros(n)
    p.orientation = np.column_stack([c, z, z, s])
    p.moment_inertia = np.column_stack([z, z, inertia])
    L = inertia * omega
    p.angmom = np.column_stack([-2 * s * L, z, z, 2 * c * L])
    log = {"particles/chiralgran/angle": np.asarray(atoms.arrays.get("angles", np.zeros(n)),
                                                    float).copy(),
           "particles/chiralgran/angular_velocity": omega,
           "chiralgran/time": np.array([float(atoms.info.get("time", step)
                                              if time is None else time)]),
           "chiralgran/cell_rotation": np.array([phi]),
           # configuration/box is float32 in the schema: the exact box, for the reader
           "chiralgran/box": np.array([Lx, Ly, xy])}
    res = getattr(atoms.calc, "results", {}) if atoms.calc is not None else {}
    tq = res.get("torques", atoms.arrays.get("torques"))
    if tq is not None:
        log["particles/chiralgran/torque"] = np.asarray(tq, float)
    frc = res.get("forces")
    if frc is not None:
        fr = np.asarray(frc, float)[:, :2] @ R.T
        log["particles/chiralgran/force"] = np.column_stack([fr, np.zeros(n)])
    for name, v in (observables or {}).items():
        log[f"chiralgran/{name}"] = np.atleast_1d(np.asarray(v, float))
    f.log = log
    return f


def _append(traj, frame, parameters=None):
    """Append ``frame``; ``parameters`` (JSON-able) go to a chunk of their own,
    ``chiralgran/parameters`` (uint8 JSON text) outside ``log/``, which HOOMD and OVITO
    skip."""
    if parameters is not None:
        traj.file.write_chunk("chiralgran/parameters",
                              np.frombuffer(json.dumps(parameters).encode(), np.uint8))
    traj.append(frame)


def _atoms_from_frame(f, pbc):
    """ase.Atoms of a GSD frame written by :func:`hoomd_frame` (other GSD files: the
    frame rotation is taken as 0 and the disc angle from the orientation)."""
    from ase import Atoms
    from ase.calculators.singlepoint import SinglePointCalculator
    p, log = f.particles, f.log or {}
    n = int(p.N)
    if "chiralgran/box" in log:
        Lx, Ly, xy = (float(x) for x in np.asarray(log["chiralgran/box"], float))
    else:
        Lx, Ly, _, xy = (float(x) for x in f.configuration.box[:4])
    Hr = np.array([[Lx, 0.0], [xy * Ly, Ly]])
    phi = float(np.asarray(log.get("chiralgran/cell_rotation", [0.0]))[0])
    c, s = np.cos(phi), np.sin(phi)
    R = np.array([[c, s], [-s, c]])
    pos = np.asarray(p.position, float)[:, :2]
    frac = np.linalg.solve(Hr.T, pos.T).T + 0.5
    img = np.asarray(p.image if p.image is not None else np.zeros((n, 3)), float)[:, :2]
    pos = (frac + img) @ Hr @ R                   # back to the ASE frame
    cell = np.zeros((3, 3))
    cell[:2, :2] = Hr @ R
    cell[2, 2] = 1.0
    a = Atoms(numbers=np.zeros(n, int), positions=np.column_stack([pos, np.zeros(n)]),
              cell=cell, pbc=pbc)
    a.set_array("radii", np.asarray(p.diameter, float) / 2)
    a.set_masses(np.asarray(p.mass, float))
    if "particles/chiralgran/angle" in log:
        theta = np.asarray(log["particles/chiralgran/angle"], float)
    else:
        q = np.asarray(p.orientation, float)
        theta = 2 * np.arctan2(q[:, 3], q[:, 0])
    a.set_array("angles", theta.copy())
    om = log.get("particles/chiralgran/angular_velocity")
    a.set_array("angular_velocities", np.asarray(om, float).copy() if om is not None
                else np.zeros(n))
    mom = np.zeros((n, 3))
    mom[:, :2] = (np.asarray(p.velocity, float)[:, :2] @ R) * a.get_masses()[:, None]
    a.set_momenta(mom)
    if "particles/chiralgran/torque" in log:
        a.set_array("torques", np.asarray(log["particles/chiralgran/torque"], float).copy())
    a.info["step"] = int(f.configuration.step)
    if "chiralgran/time" in log:
        a.info["time"] = float(np.asarray(log["chiralgran/time"])[0])
    for key, v in log.items():
        if key.startswith("chiralgran/") and key.count("/") == 1 and key not in (
                "chiralgran/time", "chiralgran/cell_rotation", "chiralgran/box"):
            v = np.asarray(v, float)
            a.info[key.split("/", 1)[1]] = float(v[0]) if v.size == 1 else v.copy()
    if "particles/chiralgran/force" in log:
        frc = np.zeros((n, 3))
        frc[:, :2] = np.asarray(log["particles/chiralgran/force"], float)[:, :2] @ R
        a.calc = SinglePointCalculator(a, forces=frc)
    return a


def _steps(fl):
    """configuration/step of every frame of a gsd.fl file (HOOMD omits the chunk where
    it equals the default, 0)."""
    out = np.zeros(fl.nframes, np.int64)
    for k in range(fl.nframes):
        if fl.chunk_exists(k, "configuration/step"):
            out[k] = int(fl.read_chunk(k, "configuration/step")[0])
    return out


class GSDReader(FrameFile):
    """Random access to a GSD file: ``len``, ``[k]`` (``ase.Atoms``), ``[a:b]``,
    ``steps``, ``parameters``; a context manager."""

    def __init__(self, path):
        hoomd = _gsd_hoomd()
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise FileNotFoundError(f"{self.path} does not exist")
        try:
            self._traj = hoomd.open(self.path, "r")
        except (RuntimeError, OSError, ValueError) as exc:
            raise ValueError(f"{self.path} is not a readable GSD file ({exc})") from None
        fl = self._traj.file
        par = (fl.read_chunk(0, "chiralgran/parameters")
               if len(self._traj) and fl.chunk_exists(0, "chiralgran/parameters") else None)
        self.parameters = json.loads(bytes(np.asarray(par, np.uint8))) if par is not None \
            else {}
        pb = self.parameters.get("pbc")
        self.pbc = tuple(bool(x) for x in pb) + (False,) if pb else (True, True, False)

    def __len__(self):
        return len(self._traj)

    @property
    def steps(self):
        """Step of every frame (read from the step chunks only)."""
        return _steps(self._traj.file)

    def _frame(self, k):
        return _atoms_from_frame(self._traj[k], self.pbc)

    def close(self):
        self._traj.close()


def read_gsd(path, index=slice(None)):
    """Frames of a GSD file as ``ase.Atoms``: int -> one, slice (default all) -> list."""
    if isinstance(index, str):
        from ase.io.formats import string2index
        index = string2index(index)
    with GSDReader(path) as r:
        return r[index]


def _run_parameters(atoms, dyn):
    from .h5md import run_parameters
    p = run_parameters(atoms, dyn)
    p["pbc"] = [bool(x) for x in atoms.pbc[:2]]
    return p


def write_gsd(path, frames, precision="single"):
    """Write a list of ``Atoms`` (e.g. ``read_h5md(...)``) to a new GSD file, atomically;
    each frame's ``info`` gives its step, time and observables.  Returns the frame count."""
    from ase import Atoms

    from .runfiles import atomic_output
    hoomd = _gsd_hoomd()
    frames = [frames] if isinstance(frames, Atoms) else list(frames)
    if not frames:
        raise ValueError("no frames to write")
    skip = {"step", "time"}
    with atomic_output(path) as tmp, _open(hoomd, tmp, "w", precision) as t:
        for k, a in enumerate(frames):
            obs = {key: v for key, v in a.info.items() if key not in skip
                   and isinstance(v, (int, float, np.ndarray, np.floating))}
            par = {"pbc": [bool(x) for x in a.pbc[:2]]} if k == 0 else None
            _append(t, hoomd_frame(a, step=a.info.get("step", k), observables=obs), par)
    return len(frames)


class GSDWriter:
    """Write frames of ``atoms`` (and ``dyn``) to a GSD file; an ASE observer.

    ``dyn.attach(GSDWriter("run.gsd", atoms, dyn=dyn), interval=100)``.

    Parameters
    ----------
    path : str
    atoms : ase.Atoms
    dyn : DrivenDynamics, optional
        Gives step, time, drive and parameters (as :class:`~chiralgran.h5md.H5MDWriter`).
    mode : {"w", "a"}
        "w" creates (truncates); "a" appends.  When appending with ``dyn``, frames later
        than ``dyn.nsteps`` (written after the checkpoint the run resumed from) are
        dropped (the file is rewritten without them) and the current step is not stored
        twice.
    precision : {"single", "double"}
    observables : dict name -> callable(atoms), optional
        Added to the defaults (:func:`chiralgran.h5md.standard_observables`).
    """

    def __init__(self, path, atoms, dyn=None, mode="w", precision="single", observables=None,
                 default_observables=True):
        from .h5md import standard_observables
        hoomd = _gsd_hoomd()
        if mode not in ("w", "a"):
            raise ValueError(f"mode must be 'w' or 'a', got {mode!r}")
        if precision not in ("single", "double"):
            raise ValueError(f"precision must be 'single' or 'double', got {precision!r}")
        self.path = os.fspath(path)
        self.atoms, self.dyn, self.precision = atoms, dyn, precision
        obs = standard_observables(dyn) if default_observables else {}
        obs.update(observables or {})
        self.observables = obs
        self._last_step = None
        self._nframes = 0
        if mode == "a" and os.path.exists(self.path) and os.path.getsize(self.path):
            self._trim()
            self._traj = _open(hoomd, self.path, "a", precision)
            self._nframes = len(self._traj)
            if self._nframes:
                self._last_step = int(self._traj[self._nframes - 1].configuration.step)
        else:
            self._traj = _open(hoomd, self.path, "w", precision)

    def _trim(self):
        """Drop frames later than ``dyn.nsteps`` (rewriting the file, atomically)."""
        if self.dyn is None:
            return
        from .runfiles import atomic_output
        hoomd = _gsd_hoomd()
        with hoomd.open(self.path, "r") as t:
            steps = _steps(t.file)
            keep = int(np.searchsorted(steps, int(self.dyn.nsteps), side="right"))
            if keep == len(steps):
                return
            par = (t.file.read_chunk(0, "chiralgran/parameters")
                   if t.file.chunk_exists(0, "chiralgran/parameters") else None)
            with atomic_output(self.path) as tmp, \
                    _open(hoomd, tmp, "w", self.precision) as out:
                for k in range(keep):
                    if k == 0 and par is not None:
                        out.file.write_chunk("chiralgran/parameters", par)
                    out.append(t[k])

    def write(self, atoms=None):
        """Append one frame (the current state)."""
        atoms = self.atoms if atoms is None else atoms
        if self.dyn is not None:
            step, time = int(self.dyn.nsteps), float(self.dyn.get_time())
            if self._last_step == step:
                return                       # stored already (resumed run)
        else:
            step = self._nframes
            time = float(atoms.info.get("time", step))
        obs = {name: fn(atoms) for name, fn in self.observables.items()}
        par = _run_parameters(atoms, self.dyn) if self._nframes == 0 else None
        _append(self._traj, hoomd_frame(atoms, step, time, obs), par)
        self._traj.flush()
        self._nframes += 1
        self._last_step = step

    __call__ = write

    def close(self):
        if self._traj is not None:
            self._traj.close()
            self._traj = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        with contextlib.suppress(Exception):     # interpreter shutdown: nothing to report
            self.close()
