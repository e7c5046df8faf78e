"""Builders of crystals with defects (chiralgran.build.crystals) and the direction of the
polycrystal effects under the drive (SM "Polycrystalline systems", "Stability")."""

import math

import numpy as np
import pytest

import chiralgran as cg
from chiralgran.analysis import Defects, psi6
from chiralgran.checks import deepest_overlap


def _phi(atoms):
    return float(
        np.pi * np.sum(atoms.arrays["radii"] ** 2) / abs(np.linalg.det(atoms.cell.array[:2, :2]))
    )


@pytest.fixture(scope="module")
def small_poly():
    return cg.build.polycrystal(300, 0.85, 3, seed=7)


def test_polycrystal_is_deterministic_at_phi_and_relaxed(small_poly):
    again = cg.build.polycrystal(300, 0.85, 3, seed=7)
    other = cg.build.polycrystal(300, 0.85, 3, seed=8)
    assert np.array_equal(small_poly.positions, again.positions)
    assert len(other) != len(small_poly) or not np.allclose(other.positions, small_poly.positions)
    assert abs(len(small_poly) - 300) <= 0.1 * 300  # "about n": a few removed
    assert _phi(small_poly) == pytest.approx(0.85, rel=1e-12)
    assert deepest_overlap(small_poly) <= 0.05
    assert set(np.unique(small_poly.arrays["grain"])) == {0, 1, 2}


def test_polycrystal_grains_carry_their_orientation(small_poly):
    """psi6 of the discs deep inside grain g has phase 6 x its orientation."""
    p = psi6(small_poly)
    g = small_poly.arrays["grain"]
    z = Defects().compute(small_poly).coordination
    for k, ang in enumerate(small_poly.info["grain_angles"]):
        sel = (g == k) & (np.abs(p) > 0.95) & (z == 6)
        if sel.sum() < 10:
            continue
        phase = np.angle(p[sel].mean()) / 6
        d = (math.degrees(phase) - ang + 30) % 60 - 30
        assert abs(d) < 3.0


def test_a_dense_polycrystal_cannot_meet_five_percent():
    """Converged frictionless relaxation of grain boundaries at phi = 0.92 leaves deeper
    overlaps than 5 %: the builder says so instead of returning a worse packing."""
    with pytest.raises(ValueError, match="max_overlap >="):
        cg.build.polycrystal(300, 0.92, 3, seed=7)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: cg.build.polycrystal(300, 0.85, 0), "grains must be >= 1"),
        (lambda: cg.build.polycrystal(300, 0.97, 3), "phi must be in"),
        (lambda: cg.build.polycrystal(300, 0.0, 3), "phi must be in"),
        (lambda: cg.build.polycrystal(300, float("nan"), 3), "phi must be in"),
        (lambda: cg.build.polycrystal(10, 0.85, 3), "too few discs"),
        (lambda: cg.build.circular_grain(16, 16, 0.85, 40.0, 10.0), "does not fit the cell"),
        (
            lambda: cg.build.circular_grain(16, 16, 0.85, 5.0, float("inf")),
            "misorientation must be a finite",
        ),
        (
            lambda: cg.build.dislocation_dipole(40, 16, 0.92, float("nan")),
            "burgers_angle must be a finite",
        ),
        (
            lambda: cg.build.dislocation_dipole(40, 16, 0.92, 0.0, separation=1.0),
            "separation must be between",
        ),
    ],
)
def test_bad_arguments_raise_with_the_reason(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize("mis", [12.0, -12.0])
def test_circular_grain_is_rotated_by_the_misorientation(mis):
    at = cg.build.circular_grain(24, 24, 0.85, 9.0, mis)
    p = psi6(at)
    r = np.linalg.norm(at.positions[:, :2] - at.info["grain_centre"], axis=1)
    inner = p[r < 0.6 * at.info["grain_radius"]]
    outer = p[r > at.info["grain_radius"] + 4.0]
    assert math.degrees(np.angle(inner.mean()) / 6) == pytest.approx(mis, abs=1.0)
    assert abs(math.degrees(np.angle(outer.mean()) / 6)) < 0.5
    assert Defects().compute(at).n_defects > 0  # the boundary is seen
    assert deepest_overlap(at) <= 0.05


@pytest.mark.parametrize("angle", [0.0, 45.0, 90.0, 135.0])
def test_dislocation_dipole_has_two_opposite_dislocations_of_b(angle):
    at = cg.build.dislocation_dipole(60, 16, 0.93, angle, max_overlap=0.1)
    assert abs(at.info["burgers_angle"] - angle) < 0.5 + 0.5
    d = Defects().compute(at)
    assert d.n_defects == 4 and d.n_dislocations == 2
    assert np.all(d.isolated)
    b = d.burgers_vectors
    assert np.allclose(b[0], -b[1], atol=1e-3 * np.linalg.norm(b[0]))
    expect = at.info["burgers_vectors"][0]
    got = b[np.argmax(b @ expect)]
    assert np.allclose(got, expect, atol=0.06 * np.linalg.norm(expect))
    # first core carries +b (info convention)
    k = np.argmin(np.linalg.norm(d.dislocation_positions - at.info["cores"][0], axis=1))
    assert np.dot(b[k], expect) > 0
    assert _phi(at) == pytest.approx(0.93, rel=1e-9)


@pytest.mark.parametrize("optimizer", ["fire", "ase"])
def test_both_relaxations_converge_below_the_target(optimizer):
    """numpy FIRE and ase.optimize.FIRE end with every force (from the calculator, an
    independent evaluation) below fmax and the overlaps below the target."""
    at = cg.build.polycrystal(200, 0.85, 3, seed=5, fmax=10.0, max_overlap=0.9)
    worst = cg.build.relax(at, max_overlap=0.05, fmax=1e-4, optimizer=optimizer)
    assert worst <= 0.05
    at.calc = cg.ChiralGranular(kn=1.0, kt=0.0, zeta_n=0.0, zeta_t=0.0, mu=0.0)
    assert np.linalg.norm(at.get_forces()[:, :2], axis=1).max() < 1e-4


def _driven_poly(mu, eps=0.6, amplitude=1e-2, periods=300, n=400, seed=3, grains=4):
    at = cg.build.polycrystal(n, 0.90, grains, seed=seed, max_overlap=0.25)
    at.calc = cg.ChiralGranular(mu=mu, eps=eps)
    dyn = cg.DrivenDynamics(at, 0.01, drive=cg.OscillatoryShear(amplitude, 1.0))
    d = Defects()
    rows = []
    dyn.attach(lambda: rows.append((np.abs(d.compute(at).psi6).mean(), d.n_defects)),
               interval=1000)
    dyn.run(100 * periods)
    r = np.array(rows)
    return r[0], r[-len(r) // 5:].mean(0)


def test_small_polycrystal_stays_ordered_at_mu1_and_proliferates_defects_at_mu4():
    """SM "Stability", CI size (400 discs, gamma_d = 1e-2, 300 T_d): at mu(1-eps) = 0.4 the
    order and the defect count stay near their start; at mu(1-eps) = 1.6 defects
    proliferate and mean |psi6| falls.  (That mean |psi6| *rises* at mu = 1 needs a larger
    sample and longer run: test_polycrystal_heals_validate.)"""
    s1, e1 = _driven_poly(1.0)
    s4, e4 = _driven_poly(4.0)
    assert np.allclose(s1, s4)                               # same start
    assert e1[0] > s1[0] - 0.03 and e1[1] < 1.5 * s1[1]
    assert e4[0] < s4[0] - 0.15 and e4[1] > 3 * s4[1]


def test_chirality_keeps_the_polycrystal_ordered_under_a_strong_drive():
    """gamma_d = 3e-2: the achiral packing (eps = 0, mu(1-eps) = 1) disorders, the chiral
    one (eps = 0.6, mu(1-eps) = 0.4) does not (fig4a_healing.py map)."""
    _, ch = _driven_poly(1.0, eps=0.6, amplitude=3e-2)
    start, ac = _driven_poly(1.0, eps=0.0, amplitude=3e-2)
    assert ch[0] > start[0] - 0.05 and ac[0] < start[0] - 0.2
    assert ac[1] > 3 * ch[1]


@pytest.mark.validate
def test_polycrystal_heals_validate():
    """Fig. 4a at the drive where it appears within 10^3 T_d (gamma_d = 1e-2; at the paper's
    1e-3 nothing changes in 10^3 T_d, docs/validation.md): ~1,900 discs, 8 grains: mean
    |psi6| rises and the defects fall by a third with eps = 0.6, not with eps = 0."""
    s, e = _driven_poly(1.0, amplitude=1e-2, periods=1000, n=2000, seed=1, grains=8)
    s0, e0 = _driven_poly(1.0, eps=0.0, amplitude=1e-2, periods=1000, n=2000, seed=1, grains=8)
    assert e[0] > s[0] + 0.015 and e[1] < 0.7 * s[1]
    assert e0[0] < s0[0] and e0[1] > s0[1]
