"""Export frames for ASE, OVITO, freud and HOOMD.

ASE's ``.traj`` format drops custom per-atom arrays (``radii``, ``angles``,
``angular_velocities``), so use extended XYZ: :func:`write_extxyz` keeps them, adds a
``Radius`` column (which OVITO maps to its particle radius) and a ``Spin`` column (the
angular velocity, for colouring), writes every number in full precision and is read back
by ``ase.io.read(path, ":")``.  GSD (HOOMD-blue's format) is :mod:`chiralgran.gsd`;
:func:`export_frames` writes either from a trajectory (``chiralgran export``).
"""
from __future__ import annotations

import os

import numpy as np
from ase import Atoms
from ase.calculators.calculator import all_properties
from ase.calculators.singlepoint import SinglePointCalculator

__all__ = ["FLOAT_FORMAT", "export_frames", "prepare_for_export", "write_extxyz"]


def prepare_for_export(atoms):
    """A copy of ``atoms`` with ``Radius``/``Spin`` columns and the forces of the last step
    in a SinglePointCalculator (so that ``extxyz`` writes them)."""
    a = atoms.copy()
    a.calc = None
    for key in list(a.info):
        if key in all_properties:       # e.g. an observable called "stress" or "energy":
            a.info[f"{key}_observable"] = a.info.pop(key)   # ASE would take it as a result
    if "radii" not in a.arrays:
        raise ValueError("atoms has no 'radii' array; is it a chiralgran packing?")
    a.set_array("Radius", np.asarray(atoms.arrays["radii"], float).copy())
    if "angular_velocities" in a.arrays:
        a.set_array("Spin", np.asarray(atoms.arrays["angular_velocities"], float).copy())
    calc = atoms.calc
    res = dict(getattr(calc, "results", {}) or {}) if calc is not None else {}
    kw = {}
    if res.get("forces") is not None:
        kw["forces"] = np.asarray(res["forces"], float)
    if res.get("energy") is not None:
        kw["energy"] = float(res["energy"])
    if res.get("torques") is not None and "torques" not in a.arrays:
        a.set_array("torques", np.asarray(res["torques"], float).copy())
    if kw:
        a.calc = SinglePointCalculator(a, **kw)
    return a


#: per-column format of a float: 17 significant digits, the repr-exact round trip
FLOAT_FORMAT = "%.17g"


def _column_formats(arrays, columns):
    fmts = []
    for c in columns:
        v = np.asarray(arrays[c])
        kind = v.dtype.kind
        f = {"f": FLOAT_FORMAT, "i": "%d", "u": "%d", "b": "%s"}.get(kind, "%s")
        fmts += [f] * (v.shape[1] if v.ndim == 2 else 1)
    return fmts


def _write_frame(fh, atoms):
    """One extxyz frame with full-precision columns; the comment line (Lattice,
    Properties, pbc, info) is ASE's own (``ase.io.extxyz.output_column_format``)."""
    from ase.io.extxyz import output_column_format
    columns = ["symbols", "positions"] + [k for k in atoms.arrays
                                          if k not in ("numbers", "positions")]
    arrays = dict(atoms.arrays)
    arrays["symbols"] = np.array(atoms.get_chemical_symbols())
    arrays["positions"] = atoms.positions
    calc = atoms.calc
    res = dict(getattr(calc, "results", {}) or {}) if calc is not None else {}
    info_backup = dict(atoms.info)
    if res.get("forces") is not None:
        arrays["forces"] = np.asarray(res["forces"], float)
        columns.append("forces")
    if res.get("energy") is not None:
        atoms.info["energy"] = float(res["energy"])
    try:
        comment, _, _, _ = output_column_format(atoms, columns, arrays, write_info=True)
    finally:
        atoms.info.clear()
        atoms.info.update(info_backup)
    cols = []
    for c in columns:
        v = np.asarray(arrays[c])
        if v.dtype.kind == "b":
            v = np.where(v, "T", "F")
        cols.append(v.reshape(len(atoms), -1))
    fmt = " ".join(_column_formats(arrays, columns)) + "\n"
    fh.write(f"{len(atoms)}\n{comment}\n")
    rows = [tuple(x for col in cols for x in col[k]) for k in range(len(atoms))]
    fh.write("".join(fmt % r for r in rows))


def write_extxyz(path, atoms_or_frames, append=False):
    """Write one ``Atoms`` or a list of frames to extended XYZ (``.extxyz``/``.xyz``).

    Columns: species, pos, masses, momenta, radii, angles, angular_velocities, Radius,
    Spin, torques (when present), forces (when known), every float with 17 significant
    digits (``FLOAT_FORMAT``: ``ase.io.read`` gives back the same doubles).  Per-frame
    ``info`` (step, time, observables) goes to the comment line.  The file is written
    under a temporary name and renamed into place when complete
    (:func:`chiralgran.runfiles.atomic_output`): a reader never sees a partial frame and a
    failed export leaves the previous file as it was.  ``append=True`` adds the frames to
    an existing file (rewritten the same way).  Returns the number of frames written.
    """
    from .runfiles import atomic_output
    frames = [atoms_or_frames] if isinstance(atoms_or_frames, Atoms) else list(atoms_or_frames)
    if not frames:
        raise ValueError("no frames to write")
    out = [prepare_for_export(a) for a in frames]
    path = os.fspath(path)
    with atomic_output(path) as tmp, open(tmp, "w") as fh:
        if append and os.path.exists(path):
            with open(path) as old:
                fh.write(old.read())
        for a in out:
            _write_frame(fh, a)
    return len(out)


def export_frames(source, dest, frames=slice(None), precision="single"):
    """Export frames of a trajectory ``source`` (H5MD, GSD, extxyz, checkpoint) to
    ``dest``: ``.extxyz``/``.xyz`` or ``.gsd``, chosen by its extension, written
    atomically.  ``frames`` selects them (a slice, or a string like ``"::10"``).
    Returns the number of frames written."""
    from .view import open_frames
    if isinstance(frames, str):
        from ase.io.formats import string2index
        frames = string2index(frames)
    dest = os.fspath(dest)
    ext = os.path.splitext(dest)[1].lower()
    if ext not in (".extxyz", ".xyz", ".gsd"):
        raise ValueError(f"export target must end in .extxyz, .xyz or .gsd, got {dest!r}")
    with open_frames(source) as src:
        idx = range(len(src))[frames] if isinstance(frames, slice) else [int(frames)]
        sel = [src[k] for k in idx]
    if not sel:
        raise ValueError(f"the frame selection picks none of the frames of {source}")
    if ext == ".gsd":
        from .gsd import write_gsd
        return write_gsd(dest, sel, precision=precision)
    return write_extxyz(dest, sel)
