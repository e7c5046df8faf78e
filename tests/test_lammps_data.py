"""LAMMPS data files (atom_style sphere, 2D, triclinic): reader, writer, round trip, and
LAMMPS itself reading the written file (where the lammps package is installed: in this
interpreter, or the one named by CHIRALGRAN_LAMMPS_PYTHON)."""
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import chiralgran as cg
from chiralgran.build import read_lammps_data, write_lammps_data


def packing():
    """Polydisperse discs in a tilted cell, some outside it (image flags), moving and
    spinning: every column of the file carries information."""
    rng = np.random.default_rng(11)
    H = np.array([[10.0, 0.0], [1.3, 8.0]])
    frac = rng.uniform(-0.4, 1.4, (12, 2))
    a = cg.build.discs(frac @ H, rng.uniform(0.4, 0.6, 12), H)
    a.set_masses(a.get_masses() * rng.uniform(0.5, 2.0, 12))
    mom = np.zeros((12, 3))
    mom[:, :2] = rng.normal(0, 0.1, (12, 2))
    a.set_momenta(mom)
    a.arrays["angular_velocities"][:] = rng.normal(0, 0.3, 12)
    return a


def test_round_trip(tmp_path):
    a = packing()
    path = write_lammps_data(tmp_path / "a.data", a)
    b = read_lammps_data(path)
    assert np.array_equal(b.cell.array, a.cell.array)
    # wrapped into the box and unwrapped with the image flags: equal to rounding
    assert np.allclose(b.positions, a.positions, rtol=0, atol=1e-13)
    assert np.array_equal(b.arrays["radii"], a.arrays["radii"])
    assert np.allclose(b.get_masses(), a.get_masses(), rtol=1e-15, atol=0)
    assert np.allclose(b.get_velocities(), a.get_velocities(), rtol=1e-15, atol=0)
    assert np.array_equal(b.arrays["angular_velocities"], a.arrays["angular_velocities"])
    assert list(b.arrays["lammps_id"]) == list(range(1, 13))
    with open(path) as fh:
        text = fh.read()
    assert "Atoms # sphere" in text and "xy xz yz" in text
    rows = [line.split() for line in text.split("Atoms # sphere")[1].split("Velocities")[0]
            .splitlines() if line.strip()]
    assert {len(r) for r in rows} == {10}
    assert sorted({int(r[7]) for r in rows}) == [-1, 0, 1]          # images were needed


HAND = """LAMMPS data file, by hand

2 atoms
2 atom types
{box}
Atoms # sphere

7 2 2.0 {dens} 1.5 0.5 0.0 1 -1 0
3 1 1.0 2.0 9.0 3.0 0.0 0 0 0

Velocities

3 0.1 -0.2 0.0 0.0 0.0 0.25
7 0.0 0.0 0.0 0.0 0.0 -1.0
"""


@pytest.mark.parametrize("box", [
    "-1.0 9.0 xlo xhi\n2.0 6.0 ylo yhi\n-0.5 0.5 zlo zhi\n0.5 0.0 0.0 xy xz yz\n",
    "avec 10.0 0.0 0.0\nbvec 0.5 4.0 0.0\ncvec 0.0 0.0 1.0\nabc origin -1.0 2.0 -0.5\n",
])
def test_hand_written_file(tmp_path, box):
    """Analytic values: sorted by ID, mass = density 4/3 pi R^3, positions relative to the
    box origin and unwrapped by the images, the tilt in the second cell vector."""
    (tmp_path / "h.data").write_text(HAND.format(box=box, dens=3 / (4 * np.pi)))
    a = read_lammps_data(tmp_path / "h.data", pbc=(True, False))
    assert list(a.arrays["lammps_id"]) == [3, 7] and list(a.arrays["lammps_type"]) == [1, 2]
    assert np.allclose(a.cell.array[:2, :2], [[10.0, 0.0], [0.5, 4.0]])
    assert list(a.pbc) == [True, False, False]
    assert np.allclose(a.arrays["radii"], [0.5, 1.0])
    assert np.allclose(a.get_masses(), [2.0 * 4 / 3 * np.pi * 0.125, 1.0])
    # atom 7: (1.5, 0.5) - origin (-1, 2) + 1 a - 1 b
    assert np.allclose(a.positions[1, :2], [2.5 + 10.0 - 0.5, -1.5 - 4.0])
    assert np.allclose(a.positions[0, :2], [10.0, 1.0])
    assert np.allclose(a.get_velocities()[0, :2], [0.1, -0.2])
    assert np.allclose(a.arrays["angular_velocities"], [0.25, -1.0])
    assert np.all(a.arrays["angles"] == 0)


BOX = "0 10 xlo xhi\n0 10 ylo yhi\n-0.5 0.5 zlo zhi\n"


@pytest.mark.parametrize("text, msg", [
    (f"x\n\n1 atoms\n{BOX}\nAtoms # atomic\n\n1 1 0.0 0.0 0.0\n", "atom_style 'atomic'"),
    (f"x\n\n1 atoms\n{BOX}\nAtoms # sphere\n\n1 1 1.0 1.0 1.0 1.0 0.3\n", r"atom 1 has z = 0\.3"),
    (f"x\n\n2 atoms\n{BOX}\nAtoms\n\n1 1 1.0 1.0 1.0 1.0 0.0\n", "says 2 atoms.*has 1 lines"),
    (f"x\n\n1 atoms\n{BOX}\nAtoms\n\n1 1 0.0 1.0 1.0 1.0 0.0\n", "diameter 0"),
    (f"x\n\n1 atoms\n{BOX}1 0 1 xy xz yz\nAtoms\n\n1 1 1 1 1 1 0\n", "tilt xz = 0, yz = 1"),
    (f"x\n\n1 atoms\n{BOX}\nAtoms\n\n1 1 1 1 1 1 0\n\nVelocities\n\n1 0 0 0 0.1 0 0\n",
     "vz or wx, wy not 0"),
    ("just text\nwith words\n", "no 'N atoms' header line: not a LAMMPS data file"),
    ("x\n\n1 atoms\n1 widgets per box\n", "line 4 .* is not a header line"),
])
def test_bad_files(tmp_path, text, msg):
    (tmp_path / "bad.data").write_text(text)
    with pytest.raises(ValueError, match=msg):
        read_lammps_data(tmp_path / "bad.data")


LAMMPS_SIDE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from lammps import lammps
    data, out = sys.argv[1:3]
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none"])
    lmp.commands_string(f'''
    units lj
    dimension 2
    atom_style sphere
    boundary p p p
    read_data {data}
    write_data {out}
    ''')
    n = lmp.get_natoms()
    x = lmp.numpy.extract_atom("x")[:n]
    ids = lmp.numpy.extract_atom("id")[:n]
    order = np.argsort(ids)
    boxlo, boxhi, xy, yz, xz, periodicity, _ = lmp.extract_box()
    bits = 10 if lmp.extract_setting("imageint") == 4 else 21     # LAMMPS's IMGBITS
    packed = lmp.numpy.extract_atom("image")[:n][order].astype(np.int64)
    mask, half = (1 << bits) - 1, 1 << (bits - 1)
    image = np.column_stack([(packed & mask) - half, ((packed >> bits) & mask) - half])
    print(json.dumps({"n": n, "x": x[order].tolist(), "image": image.tolist(),
                      "radius": lmp.numpy.extract_atom("radius")[:n][order].tolist(),
                      "rmass": lmp.numpy.extract_atom("rmass")[:n][order].tolist(),
                      "v": lmp.numpy.extract_atom("v")[:n][order].tolist(),
                      "omega": lmp.numpy.extract_atom("omega")[:n][order].tolist(),
                      "boxlo": boxlo, "boxhi": boxhi, "xy": xy}))
""")


def _lammps_python():
    exe = os.environ.get("CHIRALGRAN_LAMMPS_PYTHON")
    if exe:
        return exe
    try:
        import lammps  # noqa: F401
        return sys.executable
    except ImportError:
        return None


def test_lammps_reads_the_written_file(tmp_path):
    exe = _lammps_python()
    if exe is None:
        pytest.skip("the lammps package is not installed here: pip install lammps mpich "
                    "(or set CHIRALGRAN_LAMMPS_PYTHON to a Python that has it)")
    a = packing()
    write_lammps_data(tmp_path / "a.data", a)
    (tmp_path / "side.py").write_text(LAMMPS_SIDE)
    env = dict(os.environ)
    if exe == sys.executable:
        # the PyPI lammps package loads the mpich library of its environment's lib folder
        lib = os.path.join(sys.prefix, "lib")
        env["LD_LIBRARY_PATH"] = os.pathsep.join(
            p for p in (lib, env.get("LD_LIBRARY_PATH", "")) if p)
    proc = subprocess.run([exe, str(tmp_path / "side.py"), str(tmp_path / "a.data"),
                           str(tmp_path / "lammps.data")], capture_output=True, text=True,
                          timeout=120, check=False, env=env)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["n"] == len(a)
    assert got["boxlo"][:2] == [0.0, 0.0]
    assert np.allclose(got["boxhi"][:2], [10.0, 8.0]) and got["xy"] == pytest.approx(1.3)
    # LAMMPS's unwrapped positions, radii, masses (sphere volume), velocities, spins
    x = np.array(got["x"])[:, :2]
    img = np.array(got["image"])
    H = a.cell.array[:2, :2]
    assert np.allclose(x + img[:, :1] * H[0] + img[:, 1:2] * H[1], a.positions[:, :2],
                       atol=1e-12)
    assert np.allclose(got["radius"], a.arrays["radii"], rtol=1e-15)
    assert np.allclose(got["rmass"], a.get_masses(), rtol=1e-14)
    assert np.allclose(np.array(got["v"])[:, :2], a.get_velocities()[:, :2], rtol=1e-14)
    assert np.allclose(np.array(got["omega"])[:, 2], a.arrays["angular_velocities"])
    # and the file LAMMPS writes (write_data) reads back as the same packing
    b = read_lammps_data(tmp_path / "lammps.data")
    assert np.allclose(b.positions, a.positions, atol=1e-12)
    assert np.allclose(b.get_masses(), a.get_masses(), rtol=1e-14)
    assert np.allclose(b.arrays["angular_velocities"], a.arrays["angular_velocities"])
