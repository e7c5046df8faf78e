"""psi6 and coordination from Voronoi neighbours (chiralgran.analysis.order)."""
import numpy as np
import pytest

import chiralgran as cg

freud = pytest.importorskip("freud")
from chiralgran.analysis import coordination, psi6  # noqa: E402


@pytest.mark.parametrize("angle", [0.0, 30.0, 90.0])
def test_perfect_lattice_has_unit_psi6_at_any_orientation(angle):
    atoms = cg.build.triangular_lattice(8, 8, 0.92, angle=angle)
    p = psi6(atoms)
    assert np.allclose(np.abs(p), 1.0, atol=1e-5)
    # the phase is 6 x the bond orientation: 0 for bonds along x, 180 deg for 30 deg
    assert np.allclose(np.exp(1j * np.angle(p)), np.exp(6j * np.deg2rad(angle)), atol=1e-5)
    assert np.all(coordination(atoms) == 6)


def test_psi6_is_lab_frame_in_a_rotated_cell():
    """Rotating cell and positions together by beta multiplies psi6 by exp(6 i beta)."""
    atoms = cg.build.triangular_lattice(8, 8, 0.92)
    rng = np.random.default_rng(1)
    atoms.positions[:, :2] += rng.normal(scale=0.05, size=(len(atoms), 2))
    ref = psi6(atoms)
    beta = 0.3
    R = np.array([[np.cos(beta), -np.sin(beta)], [np.sin(beta), np.cos(beta)]])
    rot = atoms.copy()
    c = rot.cell.array.copy()
    c[:2, :2] = c[:2, :2] @ R.T
    rot.set_cell(c, scale_atoms=False)
    pos = rot.positions.copy()
    pos[:, :2] = pos[:, :2] @ R.T
    rot.positions = pos
    assert np.allclose(psi6(rot), ref * np.exp(6j * beta), atol=1e-5)
    assert np.abs(ref).mean() < 1.0                # the perturbation is seen


def test_psi6_uniform_in_a_sheared_cell():
    """A lattice sheared affinely by a Lees-Edwards tilt of one full row spacing is the same
    lattice in a tilted cell: psi6 and the coordination do not change."""
    atoms = cg.build.triangular_lattice(8, 8, 0.92)
    H = atoms.cell.array.copy()
    a = cg.build.lattice_spacing(0.92)
    tilted = atoms.copy()
    H2 = H.copy()
    H2[1, 0] += a * 0.5 * 8           # a2 -> a2 + 4 a (a lattice vector): same lattice
    tilted.set_cell(H2, scale_atoms=False)
    p = psi6(tilted)
    assert np.allclose(np.abs(p), 1.0, atol=1e-5)
    assert np.all(coordination(tilted) == 6)


def test_relax_removes_overlaps_below_the_target():
    rng = np.random.default_rng(0)
    n, L = 40, 14.0                       # phi = 0.64
    atoms = cg.build.discs(rng.uniform(0, L, (n, 2)), 1.0, (L, L))
    assert cg.checks.deepest_overlap(atoms) > 0.3
    worst = cg.build.relax(atoms, max_overlap=0.05)
    assert worst <= 0.05
    assert worst == pytest.approx(cg.checks.deepest_overlap(atoms))
    assert atoms.calc is None                          # the caller's calculator is restored


def test_relax_refuses_an_impossible_density():
    atoms = cg.build.triangular_lattice(4, 4, 0.92)
    atoms.set_cell(atoms.cell.array * 0.7, scale_atoms=True)    # phi ~ 1.9
    with pytest.raises(ValueError, match="lower the packing fraction"):
        cg.build.relax(atoms, max_overlap=0.05, steps=300)


@pytest.mark.parametrize("cell", [(12.0, 10.0), (12.0, 10.0, 1.0), [12.0, 10.0, 5.0],
                                  (12.0, 10.0, 1.0, 90.0, 90.0, 90.0),
                                  [[12.0, 0.0], [0.0, 10.0]], np.diag([12.0, 10.0, 3.0])])
def test_discs_accepts_the_cells_ase_accepts(cell):
    a = cg.build.discs([[1.0, 1.0], [5.0, 5.0]], 1.0, cell)
    assert np.allclose(a.cell.array[:2, :2], [[12.0, 0.0], [0.0, 10.0]])
    assert a.get_volume() == pytest.approx(120.0 * a.cell.array[2, 2])


def test_discs_takes_a_tilted_cell_from_cell_parameters():
    a = cg.build.discs([[1.0, 1.0]], 1.0, (12.0, 10.0, 1.0, 90.0, 90.0, 60.0))
    assert np.allclose(a.cell.array[1, :2], [10.0 * np.cos(np.pi / 3), 10.0 * np.sin(np.pi / 3)])


def test_discs_refuses_a_cell_out_of_the_plane():
    with pytest.raises(ValueError, match="xy plane"):
        cg.build.discs([[1.0, 1.0]], 1.0, (12.0, 10.0, 1.0, 80.0, 90.0, 90.0))
