"""LAMMPS data files of 2D granular packings (``atom_style sphere``).

:func:`read_lammps_data` starts a chiralgran run from a LAMMPS granular setup;
:func:`write_lammps_data` writes a chiralgran packing for a comparison run in LAMMPS
(``dimension 2``, ``atom_style sphere``, ``read_data``).

Format (LAMMPS ``read_data``)::

    <comment line>
    N atoms
    T atom types
    xlo xhi / ylo yhi / zlo zhi
    xy xz yz                            (triclinic; xz = yz = 0 in 2D)
    Atoms # sphere
    id type diameter density x y z [ix iy iz]
    Velocities
    id vx vy vz wx wy wz

Conventions, both ways:

* LAMMPS treats the particles as spheres: mass = density * 4/3 pi (d/2)^3 (also in 2D; a
  diameter of 0 makes ``density`` the mass).  The masses round-trip; the moment of inertia
  LAMMPS uses is that of a sphere, 2/5 m R^2, where chiralgran's disc has 1/2 m R^2 -
  scale ``wz`` or the friction accordingly when comparing rotational dynamics.
* The box is LAMMPS's: a = (xhi - xlo, 0), b = (xy, yhi - ylo).  A chiralgran cell whose
  first vector is not along x is written rotated into that frame (with its positions and
  velocities).  LAMMPS before Aug 2023 also needs |xy| <= (xhi - xlo) / 2.
* The data file has no boundary style (``boundary p p p`` is the input script's), no
  angles of the discs (read as 0) and no units: values are used as they are (use ``units
  lj`` with chiralgran's reduced units).
* Numbers are written with 17 significant digits.
"""
from __future__ import annotations

import os

import numpy as np

__all__ = ["read_lammps_data", "write_lammps_data"]

_HEADER = {"atoms", "atom types", "xlo xhi", "ylo yhi", "zlo zhi", "xy xz yz", "avec",
           "bvec", "cvec", "abc origin"}
_SPHERE_COLUMNS = (7, 10)          # id type diameter density x y z [ix iy iz]


def _strip(line):
    return line.split("#", 1)[0].strip()


def _sphere_mass(diameter, density):
    r = 0.5 * diameter
    return np.where(r > 0, density * (4.0 / 3.0) * np.pi * r**3, density)


def _parse(path):
    """(header dict, {section: (comment, [rows])})."""
    with open(path) as fh:
        lines = fh.read().splitlines()
    if not lines:
        raise ValueError(f"{path} is empty, not a LAMMPS data file")
    header, sections, k = {}, {}, 1
    while k < len(lines):
        text = _strip(lines[k])
        if not text:
            k += 1
            continue
        words = text.split()
        keyword = " ".join(w for w in words if not _is_number(w))
        if not _is_number(words[0]) and keyword not in _HEADER:
            break                                   # the first section
        values = [float(w) for w in words if _is_number(w)]
        if keyword in _HEADER or keyword.endswith(("types", "per atom")) or keyword in (
                "bonds", "angles", "dihedrals", "impropers", "ellipsoids", "lines",
                "triangles", "bodies"):
            header[keyword] = values
        else:
            raise ValueError(f"{path}: line {k + 1} ({lines[k].strip()!r}) is not a header "
                             "line of a LAMMPS data file")
        k += 1
    name = None
    while k < len(lines):
        raw = lines[k]
        text = _strip(raw)
        if text:
            first = text.split()[0]
            if _is_number(first):
                if name is None:
                    raise ValueError(f"{path}: line {k + 1} holds numbers outside a section")
                sections[name][1].append(text.split())
            else:
                name = text
                comment = raw.split("#", 1)[1].strip() if "#" in raw else ""
                sections[name] = (comment, [])
        k += 1
    return header, sections


def _is_number(word):
    try:
        float(word)
        return True
    except ValueError:
        return False


def read_lammps_data(path, pbc=(True, True)):
    """Read a 2D ``atom_style sphere`` LAMMPS data file as chiralgran discs.

    Parameters
    ----------
    path : str
        The data file (as written by LAMMPS ``write_data`` or by hand).
    pbc : (bool, bool)
        Periodicity in x and y (the boundary style is in the LAMMPS input script, not in
        the data file).

    Returns
    -------
    ase.Atoms
        Discs ordered by atom ID with ``radii`` (= diameter / 2), masses (LAMMPS's
        density * 4/3 pi R^3), momenta, ``angular_velocities`` (wz; 0 without a
        Velocities section), ``angles`` 0, the cell from the box and tilt, positions
        unwrapped with the image flags, and arrays ``lammps_id`` and ``lammps_type``.

    Raises
    ------
    ValueError
        For another atom style, a 3D file (z, vz, wx, wy or a tilt xz/yz not 0), missing
        atoms or a malformed line, naming the line or atom.
    """
    from . import discs
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path} does not exist")
    try:
        header, sections = _parse(path)
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not a LAMMPS data file (not text)") from None
    if "atoms" not in header:
        raise ValueError(f"{path} has no 'N atoms' header line: not a LAMMPS data file")
    n = int(header["atoms"][0])
    atoms_sec = next((s for s in sections if s.split()[0] == "Atoms"), None)
    if atoms_sec is None:
        raise ValueError(f"{path} has no Atoms section")
    style, rows = sections[atoms_sec]
    if style and style.split()[0] != "sphere":
        raise ValueError(f"{path}: the Atoms section is atom_style {style.split()[0]!r}; "
                         "chiralgran reads atom_style sphere (id type diameter density x y "
                         "z), the style of LAMMPS granular runs")
    if len(rows) != n:
        raise ValueError(f"{path}: the header says {n} atoms, the Atoms section has "
                         f"{len(rows)} lines")
    ncol = {len(r) for r in rows}
    if not ncol <= set(_SPHERE_COLUMNS):
        raise ValueError(f"{path}: Atoms lines have {sorted(ncol)} columns; atom_style "
                         "sphere has 7 (id type diameter density x y z) or 10 (+ images)")
    ids = np.array([int(r[0]) for r in rows])
    order = np.argsort(ids)
    ids = ids[order]
    if len(set(ids.tolist())) != n:
        raise ValueError(f"{path}: atom IDs are not unique")
    data = np.array([[float(x) for x in r[2:7]] for r in rows])[order]
    types = np.array([int(r[1]) for r in rows])[order]
    image = (np.array([[int(x) for x in r[7:10]] for r in rows])[order]
             if ncol == {10} else np.zeros((n, 3), int))
    diameter, density, xyz = data[:, 0], data[:, 1], data[:, 2:5]
    if np.any(diameter <= 0):
        i = int(np.flatnonzero(diameter <= 0)[0])
        raise ValueError(f"{path}: atom {ids[i]} has diameter {diameter[i]:g}; chiralgran "
                         "discs need a diameter > 0")
    if np.any(xyz[:, 2] != 0) or np.any(image[:, 2] != 0):
        i = int(np.flatnonzero((xyz[:, 2] != 0) | (image[:, 2] != 0))[0])
        raise ValueError(f"{path}: atom {ids[i]} has z = {xyz[i, 2]:g} (image "
                         f"{image[i, 2]}); chiralgran packings are 2D (LAMMPS dimension 2, "
                         "z = 0)")
    # the box
    if "avec" in header:                       # general triclinic (LAMMPS >= 2024)
        av, bv = np.array(header["avec"]), np.array(header["bvec"])
        if av[2] or bv[2]:
            raise ValueError(f"{path}: avec/bvec have z components; not a 2D box")
        origin = np.array(header.get("abc origin", [0.0, 0.0, 0.0]))[:2]
        H = np.array([av[:2], bv[:2]])
    else:
        for key in ("xlo xhi", "ylo yhi"):
            if key not in header:
                raise ValueError(f"{path} has no '{key}' header line")
        (xlo, xhi), (ylo, yhi) = header["xlo xhi"][:2], header["ylo yhi"][:2]
        xy, xz, yz = header.get("xy xz yz", [0.0, 0.0, 0.0])[:3]
        if xz or yz:
            raise ValueError(f"{path}: tilt xz = {xz:g}, yz = {yz:g}; a 2D box has xz = yz = 0")
        H = np.array([[xhi - xlo, 0.0], [xy, yhi - ylo]])
        origin = np.array([xlo, ylo])
    pos = xyz[:, :2] - origin + image[:, :1] * H[0] + image[:, 1:2] * H[1]
    atoms = discs(pos, diameter / 2, H, pbc=tuple(bool(p) for p in pbc[:2]) + (False,))
    atoms.set_masses(_sphere_mass(diameter, density))
    vel_sec = next((s for s in sections if s.split()[0] == "Velocities"), None)
    if vel_sec is not None:
        vrows = sections[vel_sec][1]
        if len(vrows) != n or {len(r) for r in vrows} != {7}:
            raise ValueError(f"{path}: the Velocities section needs {n} lines of 7 columns "
                             "(id vx vy vz wx wy wz) for atom_style sphere")
        v = np.array([[float(x) for x in r] for r in vrows])
        v = v[np.argsort(v[:, 0])]
        if not np.array_equal(v[:, 0].astype(int), ids):
            raise ValueError(f"{path}: the Velocities section has other atom IDs than Atoms")
        if np.any(v[:, 3] != 0) or np.any(v[:, 4:6] != 0):
            i = int(np.flatnonzero((v[:, 3] != 0) | np.any(v[:, 4:6] != 0, axis=1))[0])
            raise ValueError(f"{path}: atom {ids[i]} has vz or wx, wy not 0; a 2D packing "
                             "moves in the plane and spins about z")
        mom = np.zeros((n, 3))
        mom[:, :2] = v[:, 1:3] * atoms.get_masses()[:, None]
        atoms.set_momenta(mom)
        atoms.arrays["angular_velocities"][:] = v[:, 6]
    atoms.set_array("lammps_id", ids)
    atoms.set_array("lammps_type", types)
    return atoms


def write_lammps_data(path, atoms, comment=None):
    """Write discs as a 2D ``atom_style sphere`` LAMMPS data file (atomically).

    Parameters
    ----------
    path : str
    atoms : ase.Atoms
        A chiralgran packing (``radii``, masses, momenta, ``angular_velocities``).  Arrays
        ``lammps_id`` / ``lammps_type`` are used when present (default 1..N, type 1).
    comment : str, optional
        The first line of the file.

    Returns
    -------
    str
        ``path``.  Read it in LAMMPS with ``dimension 2``, ``atom_style sphere``,
        ``boundary p p p`` (or ``p f p``), ``read_data path``.
    """
    from .. import __version__
    from ..runfiles import atomic_output
    n = len(atoms)
    H = np.asarray(atoms.cell.array[:2, :2], float)
    phi = float(np.arctan2(H[0, 1], H[0, 0]))
    R = np.eye(2) if phi == 0.0 else np.array([[np.cos(phi), np.sin(phi)],
                                                [-np.sin(phi), np.cos(phi)]])
    Hr = H @ R.T
    if not (Hr[0, 0] > 0 and Hr[1, 1] > 0):
        raise ValueError(f"LAMMPS needs a right-handed cell (a x b along +z), got {H.tolist()}")
    Hr[0, 1] = 0.0
    pos = atoms.positions[:, :2] @ R.T
    frac = np.linalg.solve(Hr.T, pos.T).T
    image = np.zeros((n, 3), int)
    for ax in range(2):
        if atoms.pbc[ax]:
            k = np.floor(frac[:, ax])
            image[:, ax] = k.astype(int)
    wrapped = pos - image[:, :1] * Hr[0] - image[:, 1:2] * Hr[1]
    r = np.asarray(atoms.arrays["radii"], float)
    m = atoms.get_masses()
    density = m / ((4.0 / 3.0) * np.pi * r**3)
    vel = atoms.get_velocities()[:, :2] @ R.T
    omega = np.asarray(atoms.arrays.get("angular_velocities", np.zeros(n)), float)
    ids = np.asarray(atoms.arrays.get("lammps_id", np.arange(1, n + 1)), int)
    types = np.asarray(atoms.arrays.get("lammps_type", np.ones(n, int)), int)
    g = "%.17g"
    head = comment or (f"LAMMPS data file written by chiralgran {__version__}: {n} discs, "
                       "atom_style sphere, dimension 2, units lj")
    out = [head.replace("\n", " "), "",
           f"{n} atoms", f"{int(types.max()) if n else 1} atom types", "",
           f"0 {g % Hr[0, 0]} xlo xhi", f"0 {g % Hr[1, 1]} ylo yhi", "-0.5 0.5 zlo zhi",
           f"{g % Hr[1, 0]} 0 0 xy xz yz", "", "Atoms # sphere", ""]
    for k in range(n):
        out.append(f"{ids[k]} {types[k]} {g % (2 * r[k])} {g % density[k]} "
                   f"{g % wrapped[k, 0]} {g % wrapped[k, 1]} 0 {image[k, 0]} {image[k, 1]} 0")
    out += ["", "Velocities", ""]
    for k in range(n):
        out.append(f"{ids[k]} {g % vel[k, 0]} {g % vel[k, 1]} 0 0 0 {g % omega[k]}")
    with atomic_output(path) as tmp, open(tmp, "w") as fh:
        fh.write("\n".join(out) + "\n")
    return os.fspath(path)
