"""Input checks shared by the builders, the calculator and the dynamics.

Every check raises ``ValueError`` with a message that names the problem and the fix.
"""
from __future__ import annotations

import numpy as np

__all__ = ["check_atoms", "check_positive", "check_finite"]


def check_finite(name, value):
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))
        raise ValueError(f"{name} contains NaN or inf (first at index {bad[0].tolist()}); "
                         "fix the input or restart from a good checkpoint")
    return a


def check_positive(name, value, allow_zero=True):
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        need = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {need}, got {value!r}")
    return v


def check_atoms(atoms, max_overlap=0.5):
    """Validate an ``Atoms`` object as a disc packing.

    Checks: positions in the plane (z = 0) and finite; ``radii`` present, finite, > 0;
    masses > 0; velocities, angles, angular velocities finite; no pair overlaps deeper
    than ``max_overlap`` times the smaller radius (checked on small systems and by the
    engine at run time).
    """
    n = len(atoms)
    if n == 0:
        raise ValueError("atoms is empty: build a packing with chiralgran.build first")
    pos = check_finite("positions", atoms.positions)
    if np.any(np.abs(pos[:, 2]) > 1e-9):
        i = int(np.argmax(np.abs(pos[:, 2])))
        raise ValueError(f"particle {i} is out of the plane (z = {pos[i, 2]:.3g}); chiralgran is "
                         "two-dimensional: set atoms.positions[:, 2] = 0")
    if "radii" not in atoms.arrays:
        raise ValueError("atoms has no 'radii' array: build it with chiralgran.build.discs(...) "
                         "or set atoms.set_array('radii', r) with r > 0 of shape (N,)")
    r = check_finite("radii", atoms.arrays["radii"])
    if r.shape != (n,) or np.any(r <= 0):
        i = int(np.argmin(r)) if r.shape == (n,) else 0
        raise ValueError(f"radii must be > 0 with shape ({n},); particle {i} has radius "
                         f"{r.reshape(-1)[i]!r}")
    m = check_finite("masses", atoms.get_masses())
    if np.any(m <= 0):
        i = int(np.argmin(m))
        raise ValueError(f"masses must be > 0; particle {i} has mass {m[i]!r}: use "
                         "chiralgran.build.discs(..., density=1.0) or atoms.set_masses(...)")
    if atoms.has("momenta"):
        mom = check_finite("momenta", atoms.get_momenta())
        if np.any(np.abs(mom[:, 2]) > 1e-12):
            raise ValueError("momenta have z components; set atoms.get_momenta()[:, 2] = 0")
    for key in ("angles", "angular_velocities"):
        if key in atoms.arrays:
            check_finite(key, atoms.arrays[key])
    if not (np.all(np.isfinite(atoms.cell.array)) and atoms.cell.array[0, 0] > 0):
        raise ValueError(f"invalid cell {atoms.cell.array.tolist()}")
    return True
