"""Per-slab elastic tensor of a wall-driven slab (paper Fig. 3f, SM "Driving from the
boundary"): ``ElasticTensor(drive=BoundaryShear, regions=slabs)``.

CI: a 6 x 20 slab (slabs of 5 layers, the walls their own regions) driven at T_d = 20.
Validate: the paper's 100-layer slab at T_d = 100 and T_d = 20."""
import numpy as np
import pytest

import chiralgran as cg
from chiralgran.boundary import boundary_scene, layer_index, slab_index
from chiralgran.measure import static_elastic_tensor

MU = 1.0


def _slab_tensor(eps, mu=MU):
    """ElasticTensor of a 6 x 20 wall-driven slab; regions: 4 slabs of 5 layers without
    the walls (0..3), the bottom wall (4) and the top wall (5)."""
    atoms = boundary_scene(6, 20, eps=eps, mu=mu)
    drive = cg.BoundaryShear(1e-3, 20.0)
    walls = drive.wall_mask(atoms)
    reg = slab_index(layer_index(atoms.positions[:, 1]), 5, exclude=walls)
    y = atoms.positions[:, 1]
    reg[walls & (y < y.mean())] = 4
    reg[walls & (y > y.mean())] = 5
    et = cg.measure.ElasticTensor(drive=drive, step=1e-5, levels=[1], relax=3, average=5,
                                  equilibrate=20, modes=(2, 3), regions=reg)
    et.compute(atoms)
    return et, np.bincount(reg) / len(atoms)


@pytest.fixture(scope="module")
def chiral():
    return _slab_tensor(0.6)


def _G(C):
    return 0.5 * (C[..., 2, 2] + C[..., 3, 3])


def _Ko(C):
    return 0.5 * (C[..., 2, 3] - C[..., 3, 2])


def test_region_tensors_recombine_to_the_cell_tensor(chiral):
    """Region stresses are shares of the cell's (half of each contact to each disc's
    region, normalised by the region's share of the discs), so the share-weighted sum of
    the region tensors is the cell tensor, column by column, to round-off."""
    et, share = chiral
    Cr = et.C_regions[:, :, 2:]
    np.testing.assert_allclose(np.einsum("r,rij->ij", share, Cr), et.C[:, 2:], rtol=1e-9,
                               atol=1e-12)


def test_frictionless_slab_has_affine_G_and_no_Ko_in_every_slab():
    """Frictionless discs (mu = 0) on a Bravais lattice respond affinely: every slab,
    the edge slabs included (walls left out of them), has the static G of the periodic
    lattice to 0.2 %, and Ko = 0 (below 1e-4 G; measured 3e-6 G).  Counting the wall row
    in the edge slab would lower its G by 13 % (the walls have no wall-wall bonds and half
    their contacts): that is why the walls are in no slab."""
    et, share = _slab_tensor(0.0, mu=0.0)
    C0 = static_elastic_tensor(cg.build.lattice_scene(6, 20, eps=0.0, mu=0.0))
    Cr = et.C_regions
    np.testing.assert_allclose(_G(Cr[:4]), _G(C0), rtol=2e-3)
    assert np.abs(_Ko(Cr[:4])).max() < 1e-4 * _G(C0)    # chiral: 0.4 G
    with_wall = (share[0] * Cr[0] + share[4] * Cr[4]) / (share[0] + share[4])
    assert _G(with_wall) < 0.9 * _G(C0)


def test_chiral_slab_has_Ko_mu_one_minus_eps_G_and_mirror_flips_it(chiral):
    """eps = 0.6, driven from the walls: every slab has Ko > 0 (clockwise spin, SM sign)
    with Ko / G = mu (1 - eps) (paper Eq. 4) to 10 %, G within 1 % of the frictionless
    affine value; the mirror image (eps -> -eps) has Ko -> -Ko and the same G to 1e-3."""
    et, _ = chiral
    Cr = et.C_regions[:4]
    G, Ko = _G(Cr), _Ko(Cr)
    assert np.all(Ko > 20 * et.C_regions_err[:4, 2, 3])
    np.testing.assert_allclose(Ko / G, MU * (1 - 0.6), rtol=0.1)
    C0 = static_elastic_tensor(cg.build.lattice_scene(6, 20, eps=0.0, mu=0.0))
    np.testing.assert_allclose(G, _G(C0), rtol=1e-2)
    mirror, _ = _slab_tensor(-0.6)
    np.testing.assert_allclose(_Ko(mirror.C_regions[:4]), -Ko, rtol=1e-3, atol=1e-5)
    np.testing.assert_allclose(_G(mirror.C_regions[:4]), G, rtol=1e-3)


# ------------------------------------------------------------------ validate (minutes)
def _paper_slab(period, gamma, equilibrate, relax, average):
    atoms = boundary_scene(10, 100)
    drive = cg.BoundaryShear(gamma, period)
    reg = slab_index(layer_index(atoms.positions[:, 1]), 10, exclude=drive.wall_mask(atoms))
    et = cg.measure.ElasticTensor(drive=drive, step=1e-5, levels=[1, -1], relax=relax,
                                  average=average, equilibrate=equilibrate, modes=(2, 3),
                                  regions=reg)
    et.compute(atoms)
    m, e = et.region_moduli()
    return m["Ko"], e["Ko"], 0.5 * (m["G1"] + m["G2"])


@pytest.mark.validate
def test_paper_slab_Ko_uniform_at_T100():
    """100 layers x 10, T_d = 100, gamma_d = 1e-3 (docs/validation.md, Boundary drive:
    measured spread 0.6 %, Ko / G = 0.403): the ten slab Ko agree to 5 % and Ko / G =
    mu (1 - eps) to 10 % in every slab, although the slab spin varies 24x (~3 min)."""
    ko, err, G = _paper_slab(100.0, 1e-3, 25, 5, 10)
    assert (ko.max() - ko.min()) < 0.05 * ko.mean() and np.all(err < 0.01)
    np.testing.assert_allclose(ko / G, MU * (1 - 0.6), rtol=0.1)


@pytest.mark.validate
def test_paper_slab_Ko_not_uniform_at_T20():
    """T_d = 20, gamma_d = 1e-3, the same protocol as fig3f_boundary_ko.py (measured: 0.167
    at the walls, 0.070-0.084 in the four central slabs; with relax 100 / equilibrate 600
    0.19 / 0.18 and 0.09-0.11 / 0.06-0.08): the four central slabs have on average less
    than 0.6 of the edge slabs' Ko, with errors below 0.03 (~4.5 min)."""
    ko, err, _ = _paper_slab(20.0, 1e-3, 300, 20, 60)
    assert ko[3:7].mean() < 0.6 * 0.5 * (ko[0] + ko[-1])
    assert np.all(err < 0.03) and np.all(ko > 0)
