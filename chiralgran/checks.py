"""Input checks shared by the builders, the calculator and the dynamics.

Every check raises ``ValueError`` with a message that names the problem and the fix.
"""
from __future__ import annotations

import numpy as np

from .defaults import ROTATIONAL_DRAG_FRAMES

__all__ = ["check_atoms", "check_positive", "check_finite", "check_overlaps",
           "check_rotational_drag", "check_choice", "pair_overlaps", "deepest_overlap"]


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
        raise ValueError(f"{name} must be finite and {need}, got {value!r}: pass a finite "
                         f"{name} {need}")
    return v


def check_choice(name, value, choices, meaning=""):
    """``value`` if it is one of ``choices``, else ValueError naming ``name`` and the choices."""
    if value not in choices:
        import difflib
        near = difflib.get_close_matches(str(value), [str(c) for c in choices], n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(f"{name} must be one of {', '.join(repr(c) for c in choices)}"
                         f"{meaning}, got {value!r}{hint}")
    return value


def check_rotational_drag(value):
    """The frame of the rotational drag, ``"flow"`` or ``"lab"`` (returned unchanged)."""
    if value not in ROTATIONAL_DRAG_FRAMES:
        raise ValueError(f"rotational_drag must be 'flow' (drag relative to the rotation of "
                         f"the streaming medium) or 'lab' (relative to a fixed frame), got "
                         f"{value!r}")
    return value


def check_atoms(atoms, max_overlap=None):
    """Validate an ``Atoms`` object as a disc packing.

    Checks: positions in the plane (z = 0) and finite; ``radii`` present, finite, > 0;
    masses > 0; velocities, angles, angular velocities finite; a finite cell with positive
    area; and, when ``max_overlap`` is given, no pair overlapping deeper than
    ``max_overlap`` times the smaller radius (:func:`check_overlaps`).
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
                         f"{r.reshape(-1)[i]!r}: set atoms.set_array('radii', r) with every "
                         "r > 0")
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
    cell = check_finite("cell", atoms.cell.array)
    if not (cell[0, 0] > 0 and np.linalg.det(cell[:2, :2]) > 0):
        raise ValueError(f"invalid cell {cell.tolist()}: the first two cell vectors (rows) must "
                         "span a positive area with a_1 along +x, e.g. cell = (Lx, Ly)")
    if max_overlap is not None:
        check_overlaps(atoms, max_overlap)
    return True


def pair_overlaps(atoms, reach=0.0):
    """Pairs of discs closer than R_i + R_j + ``reach`` (minimum image, any cell tilt).

    Returns
    -------
    i, j : ndarray of int, shape (M,)
        Pair indices with i < j.
    dist : ndarray, shape (M,)
        Centre distances (length).

    Pairs come from a ``scipy.spatial.cKDTree`` on the positions wrapped into the cell and
    their eight periodic images, so the search costs O(N log N).
    """
    from scipy.spatial import cKDTree

    from .cell import Cell

    check_atoms(atoms)              # finite positions, radii > 0, valid cell first
    n = len(atoms)
    r = np.asarray(atoms.arrays["radii"], float)
    if n < 2:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    cell = Cell.from_atoms(atoms)
    base = cell.wrap(atoms.positions[:, :2])
    shifts = [(sx, sy) for sx in ((-1, 0, 1) if cell.pbc[0] else (0,))
              for sy in ((-1, 0, 1) if cell.pbc[1] else (0,))]
    ext = np.concatenate([base + cell.cartesian(np.array(s, float)) for s in shifts])
    owner = np.tile(np.arange(n), len(shifts))
    d = cKDTree(base).sparse_distance_matrix(cKDTree(ext), 2.0 * float(r.max()) + reach,
                                             output_type="ndarray")
    i, k, dist = d["i"], d["j"], d["v"]
    j = owner[k]
    keep = (i < j) & (dist < r[i] + r[j] + reach)
    return i[keep].astype(int), j[keep].astype(int), dist[keep]


def deepest_overlap(atoms):
    """Largest overlap (R_i + R_j - r_ij) / min(R_i, R_j) over all pairs (0 if none)."""
    i, j, dist = pair_overlaps(atoms)
    if len(i) == 0:
        return 0.0
    r = np.asarray(atoms.arrays["radii"], float)
    return float(max(((r[i] + r[j] - dist) / np.minimum(r[i], r[j])).max(), 0.0))


def check_overlaps(atoms, max_overlap=0.5):
    """Raise ValueError if two discs overlap by more than ``max_overlap`` times the smaller
    radius (minimum image in periodic directions, any cell tilt).  Returns the largest
    relative overlap found (0 if none); pairs from :func:`pair_overlaps`.
    """
    max_overlap = check_positive("max_overlap", max_overlap)
    i, j, dist = pair_overlaps(atoms)
    if len(i) == 0:
        return 0.0
    r = np.asarray(atoms.arrays["radii"], float)
    rel = (r[i] + r[j] - dist) / np.minimum(r[i], r[j])
    w = int(np.argmax(rel))
    if rel[w] > max_overlap:
        a, b = int(i[w]), int(j[w])
        raise ValueError(
            f"initial overlap too deep: particles {a} and {b} overlap by "
            f"{r[a] + r[b] - dist[w]:.4g} = {rel[w]:.3g} x the smaller radius, more than the "
            f"allowed {max_overlap:g}; {int(np.sum(rel > max_overlap))} pair(s) exceed it. "
            "Lower the packing fraction, enlarge the cell or relax the packing first "
            "(chiralgran.build.relax), or pass a larger limit (DrivenDynamics(..., "
            "initial_overlap=...), check_atoms(atoms, max_overlap=...)) if this is intended")
    return float(max(rel.max(), 0.0))
