"""Export frames for ASE and OVITO.

ASE's ``.traj`` format drops custom per-atom arrays (``radii``, ``angles``,
``angular_velocities``), so use extended XYZ: :func:`write_extxyz` keeps them, adds a
``Radius`` column (which OVITO maps to its particle radius) and a ``Spin`` column (the
angular velocity, for colouring), and is read back by ``ase.io.read(path, ":")``.
"""
from __future__ import annotations

import os

import numpy as np
from ase import Atoms
from ase.calculators.calculator import all_properties
from ase.calculators.singlepoint import SinglePointCalculator

__all__ = ["write_extxyz", "prepare_for_export"]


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


def write_extxyz(path, atoms_or_frames, append=False):
    """Write one ``Atoms`` or a list of frames to extended XYZ (``.extxyz``/``.xyz``).

    Columns: species, pos, masses, momenta, radii, angles, angular_velocities, Radius,
    Spin, torques (when present), forces (when known).  Per-frame ``info`` (step, time,
    observables) goes to the comment line.  Returns the number of frames written.
    """
    from ase.io import write
    frames = [atoms_or_frames] if isinstance(atoms_or_frames, Atoms) else list(atoms_or_frames)
    if not frames:
        raise ValueError("no frames to write")
    out = [prepare_for_export(a) for a in frames]
    write(os.fspath(path), out, format="extxyz", append=append)
    return len(out)
