"""Defect analysis (chiralgran.analysis.defects, .order backends, .spin)."""

import math

import numpy as np
import pytest

import chiralgran as cg
from chiralgran.analysis import (
    Defects,
    DislocationTracker,
    SpinMap,
    coordination,
    particle_spin,
    psi6,
    voronoi_neighbors,
)
from chiralgran.build.crystals import _dipole_cell, commensurate_rotation


def _rotated_lattice(angle, nx=24, ny=12, phi=0.92):
    """Perfect lattice with a bond at ``angle`` degrees (a commensurate orientation)."""
    a = cg.build.lattice_spacing(phi)
    m, n, got = commensurate_rotation(angle)
    built = got + 60.0 * round((angle - got) / 60.0)
    p, H = _dipole_cell(nx, ny, a, m, n, built)
    return cg.build.discs(p, 1.0, H.T), built


@pytest.mark.parametrize("angle", [0.0, 15.0, 30.0, 45.0, 75.0])
def test_perfect_lattice_has_unit_psi6_and_no_defects_at_any_orientation(angle):
    at, built = _rotated_lattice(angle)
    d = Defects().compute(at)
    assert np.allclose(np.abs(d.psi6), 1.0, atol=1e-9)
    assert abs(d.psi6.mean() - np.exp(6j * math.radians(built))) < 1e-9
    assert d.n_defects == 0 and d.n_dislocations == 0
    assert np.all(d.coordination == 6)


def test_driven_lattice_stays_uniform_and_defect_free_in_the_sheared_cell():
    """Under oscillatory shear the cell tilts (Lees-Edwards); at every phase the lattice
    is uniform: |psi6| the same for every disc and no defects."""
    at = cg.build.triangular_lattice(16, 16, 0.92)
    at.calc = cg.ChiralGranular(eps=0.6)
    dyn = cg.DrivenDynamics(at, 0.01, drive=cg.OscillatoryShear(1e-2, 1.0))
    seen = []

    def check():
        d = Defects().compute(at)
        assert d.n_defects == 0
        a = np.abs(d.psi6)
        assert a.max() - a.min() < 1e-6
        seen.append(at.cell.array[1, 0])

    dyn.attach(check, interval=7)
    dyn.run(100)
    assert max(abs(x) for x in seen) > 0.3 * 1e-2 * at.cell.array[1, 1]  # tilted


def test_qhull_and_freud_give_the_same_neighbours():
    pytest.importorskip("freud")
    at = cg.build.polycrystal(400, 0.85, 4, seed=3)
    H = at.cell.array.copy()
    H[1, 0] += 0.37 * H[0, 0]  # a Lees-Edwards tilted cell
    at.set_cell(H, scale_atoms=True)
    i1, j1, r1 = voronoi_neighbors(at)
    i2, j2, r2 = voronoi_neighbors(at, backend="freud")
    assert np.array_equal(i1, i2) and np.array_equal(j1, j2)
    assert np.allclose(r1, r2, atol=1e-4)  # freud works in single precision
    assert np.allclose(psi6(at), psi6(at, backend="freud"), atol=1e-4)
    assert np.array_equal(coordination(at), coordination(at, backend="freud"))


def test_euler_topological_charge_vanishes_on_the_torus():
    """sum_i (6 - z_i) = 0 for any triangulation of a periodic cell."""
    for seed in (1, 2):
        at = cg.build.polycrystal(500, 0.85, 5, seed=seed)
        z = Defects().compute(at).coordination
        assert np.sum(6 - z) == 0
        assert np.any(z != 6)


def test_burgers_vector_is_the_57_bond_rotated_by_90_degrees():
    """Two constructions of b: the circuit, and the disclination dipole z x r_57."""
    at = cg.build.dislocation_dipole(60, 16, 0.93, 30.0, max_overlap=0.1)
    d = Defects().compute(at)
    th0 = np.angle(d.psi6.mean()) / 6
    a = np.linalg.norm(at.info["burgers_vectors"][0])
    assert np.all(d.burgers_method == "circuit")
    for b, r in zip(d.burgers_vectors, d.r57):
        zr = np.array([-r[1], r[0]])
        c = np.dot(b, zr) / np.linalg.norm(b) / np.linalg.norm(zr)
        assert c > math.cos(math.radians(15))
        # z x r_57 snapped to the nearest lattice vector is the circuit's b
        k = round((math.atan2(zr[1], zr[0]) - th0) / (math.pi / 3))
        snap = a * np.array([math.cos(th0 + k * math.pi / 3), math.sin(th0 + k * math.pi / 3)])
        assert np.allclose(b, snap, atol=0.02 * a)


def test_tracker_recovers_a_rigid_glide():
    """Translating the dipole rigidly by delta along b per frame: the +b dislocation glides
    at +delta / dt along b, the -b one at -delta / dt along its own b."""
    at = cg.build.dislocation_dipole(60, 16, 0.93, 0.0, max_overlap=0.1)
    b = at.info["burgers_vectors"][0]
    bh = b / np.linalg.norm(b)
    delta, dt = 0.35, 2.0
    tr = DislocationTracker()
    for k in range(8):
        f = at.copy()
        f.positions[:, :2] += k * delta * bh
        tr.update(k * dt, Defects().compute(f))
    v = tr.glide_velocities(min_length=8)
    assert len(v) == 2
    assert np.allclose(np.sort(v), [-delta / dt, delta / dt], rtol=1e-6)


def test_particle_spin_slope_and_endpoints():
    t = np.arange(0.0, 50.0, 1.0)
    om = np.array([-2e-3, 1e-3, 0.0])
    th = t[:, None] * om + 0.01 * np.sin(2 * np.pi * t[:, None] / 7.0) * np.array([1, 2, 3])
    w = particle_spin(th, t)
    assert np.allclose(w, om, atol=5e-4)
    lin = t[:, None] * om + 3.0
    assert np.allclose(particle_spin(lin, t), om, atol=1e-15)
    assert np.allclose(particle_spin(lin, t, method="endpoints"), om, atol=1e-15)
    sm = SpinMap().compute(lin, t)
    assert sm.fraction_clockwise == pytest.approx(1 / 3)
    s = sm.split_by(np.array([1.0, 0.0, 1.0]), 0.5)
    assert s["above"]["n"] == 2 and s["above"]["mean"] == pytest.approx(-1e-3)
    with pytest.raises(ValueError, match="method"):
        particle_spin(lin, t, method="median")


def test_incremental_analysis_equals_a_fresh_one_along_a_trajectory():
    """Re-using and flip-repairing the triangulation gives exactly the neighbours,
    coordination, psi6, 5-7 pairs and Burgers vectors of a fresh triangulation, over a
    driven polycrystal whose structure changes (strong drive)."""
    at = cg.build.polycrystal(400, 0.88, 4, seed=11, max_overlap=0.1)
    at.calc = cg.ChiralGranular(eps=0.6)
    dyn = cg.DrivenDynamics(at, 0.01, drive=cg.OscillatoryShear(3e-2, 1.0))
    inc = Defects()

    def check():
        a, f = inc.compute(at), Defects(reuse=False).compute(at)
        assert np.array_equal(a._neighbors.i, f._neighbors.i)
        assert np.array_equal(a._neighbors.j, f._neighbors.j)
        assert np.allclose(a._neighbors.rij, f._neighbors.rij, atol=1e-9)
        assert np.array_equal(a.coordination, f.coordination)
        assert np.allclose(a.psi6, f.psi6, atol=1e-12)
        assert np.array_equal(a.pairs, f.pairs)
        assert np.allclose(a.burgers_vectors, f.burgers_vectors, atol=1e-9, equal_nan=True)
        assert np.allclose(a.dislocation_positions, f.dislocation_positions, atol=1e-9)

    dyn.attach(check, interval=50)
    dyn.run(50 * 40)
    nb = inc._neighbors
    assert nb.n_reused + nb.n_repaired > 0 and nb.n_repaired > 0  # both paths were taken


def _compare_compiled_and_numpy(fast, slow, at, monkeypatch):
    """Analyse ``at`` with the compiled and the numpy path; assert they agree."""
    from chiralgran.analysis import order

    monkeypatch.setattr(order, "_USE_KERNEL", True)
    a = fast.compute(at)
    monkeypatch.setattr(order, "_USE_KERNEL", False)
    b = slow.compute(at)
    na, nb = a._neighbors, b._neighbors
    assert na._tri.compiled and not nb._tri.compiled
    assert ((na.n_built, na.n_reused, na.n_repaired, na._tri.n_flips)
            == (nb.n_built, nb.n_reused, nb.n_repaired, nb._tri.n_flips))
    assert np.array_equal(na.i, nb.i) and np.array_equal(na.j, nb.j)
    assert np.array_equal(na.rij, nb.rij)
    ta, tb = na._tri, nb._tri
    assert np.array_equal(ta.test, tb.test.T)  # rows (a, b, c, d) vs columns
    assert np.array_equal(ta.safe_T2, tb.safe_T2)
    assert np.array_equal(ta.safe_test2, tb.safe_test2)
    assert np.allclose(a.psi6, b.psi6, rtol=0, atol=1e-14)
    assert np.array_equal(a.pairs, b.pairs)
    assert np.allclose(a.burgers_vectors, b.burgers_vectors, atol=1e-12, equal_nan=True)


def test_compiled_triangulation_equals_the_numpy_path_along_a_trajectory(monkeypatch):
    """The compiled kernel of the incremental triangulation (analysis/_triangulation.pyx)
    against the numpy path it replaces, frame by frame along a driven polycrystal whose
    structure changes: the same decisions (re-use, flip repair, rebuild; the same number
    of flips), the same bonds, bit-identical bond vectors, tests and safe distances, psi6
    to rounding, the same 5-7 pairs and Burgers vectors."""
    at = cg.build.polycrystal(400, 0.88, 4, seed=11, max_overlap=0.1)
    at.calc = cg.ChiralGranular(eps=0.6)
    dyn = cg.DrivenDynamics(at, 0.01, drive=cg.OscillatoryShear(3e-2, 1.0))
    fast, slow = Defects(), Defects()
    dyn.attach(lambda: _compare_compiled_and_numpy(fast, slow, at, monkeypatch), interval=50)
    dyn.run(50 * 40)
    nb = fast._neighbors
    assert nb.n_repaired > 0 and nb.n_reused > 0 and nb._tri.n_flips > 0


def test_compiled_triangulation_equals_the_numpy_path_on_degenerate_frames(monkeypatch):
    """The same comparison where every path of the update is taken: a square lattice
    (every edge co-circular), random displacements that make about half of its edges
    illegal (Lawson repair), the square lattice again (co-circular: rebuilt), a disc
    jumping by 1.6 spacings into a hole (beyond the image layer: rebuilt)."""
    a = 2.2
    g = (np.arange(12) + 0.5) * a
    p = np.array([(x, y) for y in g for x in g])
    base = cg.build.discs(p, 1.0, np.diag([12 * a, 12 * a]))
    rng = np.random.default_rng(5)
    fast, slow = Defects(), Defects()
    flips = []
    for amp in (0.0, 0.02, 0.05, 0.0, 0.05, 0.2, "jump"):
        at = base.copy()
        if amp == "jump":
            at.positions[7, :2] += (1.5 * a, 0.5 * a)
        else:
            at.positions[:, :2] += amp * rng.standard_normal((len(at), 2))
        _compare_compiled_and_numpy(fast, slow, at, monkeypatch)
        flips.append(fast._neighbors._tri.n_flips)
    nb = fast._neighbors
    assert (nb.n_built, nb.n_repaired) == (3, 4) and min(flips[1], flips[4]) > 100
