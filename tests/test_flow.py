"""Coarse-grained velocity field, vorticity and vortical clusters (issue 12).

Analytic cases: the vorticity of a rigid rotation is 2 Omega; uniform translation and pure
shear have none; the ellipse with the same second moments of a rasterised ellipse is that
ellipse, wherever it sits in the periodic cell.
"""
import numpy as np
import pytest

import chiralgran as cg
from chiralgran.analysis import VelocityField, mean_velocities, vortex_clusters


def _square_lattice(L=60.0, n=60, tilt=0.0):
    """Discs on a square grid of spacing L/n in a (possibly tilted) periodic cell."""
    s = (np.arange(n) + 0.5) / n
    f = np.stack(np.meshgrid(s, s, indexing="ij"), -1).reshape(-1, 2)
    H = np.array([[L, tilt * L], [0.0, L]])               # columns a1, a2
    return cg.build.discs(f @ H.T, 0.4, H.T), H


@pytest.mark.parametrize("Omega", [0.3, -0.05])
@pytest.mark.parametrize("tilt", [0.0, 0.3])
def test_vorticity_of_rigid_rotation_is_twice_its_angular_velocity(Omega, tilt):
    """v = Omega z x (r - c) inside a disc of radius 15 around the centre, zero outside:
    omega = 2 Omega more than 6 kernel widths inside it (central differences and Gaussian
    smoothing are exact for a linear field), 0 far outside; also in a tilted cell."""
    atoms, H = _square_lattice(tilt=tilt)
    c = H.sum(1) / 2
    d = atoms.positions[:, :2] - c
    inside = np.linalg.norm(d, axis=1) < 15.0
    v = np.where(inside[:, None], Omega * np.column_stack([-d[:, 1], d[:, 0]]), 0.0)
    vf = VelocityField(width=1.5, bins=(60, 60)).compute(atoms, v)   # discs on the nodes
    dist = np.linalg.norm(vf.points - c, axis=-1)
    w = vf.vorticity
    assert np.allclose(w[dist < 5.0], 2 * Omega, rtol=1e-5)     # 6.7 kernel widths inside
    far = dist > 24.0
    assert np.abs(w[far]).max() < 1e-4 * abs(Omega)      # kernel tails only
    assert np.allclose(vf.at(c[None, :]), 2 * Omega, rtol=1e-3)
    # sense: counterclockwise (Omega > 0) is positive
    assert np.sign(w[dist < 5.0]).mean() == np.sign(Omega)


def test_vorticity_of_rigid_rotation_from_random_discs():
    """The same with discs at random positions (not on the grid): 2 Omega within 5 %."""
    rng = np.random.default_rng(0)
    L = 60.0
    pos = rng.random((6000, 2)) * L
    atoms = cg.build.discs(pos, 0.3, (L, L))
    d = pos - L / 2
    v = np.where((np.linalg.norm(d, axis=1) < 18)[:, None],
                 0.2 * np.column_stack([-d[:, 1], d[:, 0]]), 0.0)
    vf = VelocityField(spacing=1.5, width=3.0).compute(atoms, v)
    dist = np.linalg.norm(vf.points - L / 2, axis=-1)
    assert np.mean(vf.vorticity[dist < 8]) == pytest.approx(0.4, rel=0.05)


@pytest.mark.parametrize("kind", ["translation", "pure shear"])
def test_irrotational_fields_have_no_vorticity(kind):
    atoms, _ = _square_lattice(L=40.0, n=40)
    r = atoms.positions[:, :2] - 20.0
    if kind == "translation":
        v = np.tile([0.3, -0.1], (len(atoms), 1))
    else:                                    # v = (x, -y) restricted to the interior
        v = np.where((np.abs(r).max(1) < 12)[:, None], np.column_stack([r[:, 0], -r[:, 1]]), 0)
    vf = VelocityField(spacing=1.0, width=1.0).compute(atoms, v)
    dist = np.abs(vf.points - 20.0).max(-1)
    assert np.abs(vf.vorticity[dist < 6]).max() < 1e-9
    if kind == "translation":
        assert np.allclose(vf.velocity, [0.3, -0.1])
        # mass density of the lattice: 1600 discs of mass pi 0.4^2 over 40^2
        assert np.allclose(vf.density, np.pi * 0.16, rtol=1e-9)


def test_mean_velocities_over_whole_periods_remove_the_drive():
    """A small driven glass: the displacement over whole periods of the oscillatory shear,
    divided by the window, is the slow motion; at mid-period the affine drive displacement
    (gamma_d y) dominates instead."""
    atoms = cg.build.bidisperse_packing(150, 0.85, seed=2)
    atoms.calc = cg.ChiralGranular(eps=0.6)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(0.02, 1.0))
    dyn.run(200)
    ref = atoms.copy()
    dyn.run(25)                                       # quarter period: gamma = gamma_d
    quarter = mean_velocities(ref, atoms, 0.25, subtract_mean=True)
    dyn.run(75)
    whole = mean_velocities(ref, atoms, 1.0)
    y = ref.positions[:, 1] - ref.positions[:, 1].mean()
    # the quarter-period field is the affine shear 0.02 y / 0.25 (slope 0.08), the whole
    # period one is far below it
    slope = np.polyfit(y, quarter[:, 0], 1)[0]
    assert slope == pytest.approx(0.08, rel=0.1)
    assert np.abs(whole).mean() < 0.05 * np.abs(quarter).mean()
    with pytest.raises(ValueError, match="duration"):
        mean_velocities(ref, atoms, 0.0)


# ------------------------------------------------------------------ clusters
def _ellipse(n0, n1, centre, a, b, angle, sign=1.0):
    x, y = np.meshgrid(np.arange(n0) + 0.5, np.arange(n1) + 0.5, indexing="ij")
    dx = (x - centre[0] + n0 / 2) % n0 - n0 / 2           # periodic distances
    dy = (y - centre[1] + n1 / 2) % n1 - n1 / 2
    c, s = np.cos(angle), np.sin(angle)
    u, w = c * dx + s * dy, -s * dx + c * dy
    return np.where((u / a) ** 2 + (w / b) ** 2 <= 1.0, sign, 0.0)


@pytest.mark.parametrize("centre", [(64.0, 64.0), (0.0, 0.0), (127.5, 40.0), (30.0, 0.3)],
                         ids=["middle", "corner", "x-edge", "y-edge"])
@pytest.mark.parametrize("angle", [0.0, 0.6])
def test_aspect_ratio_of_synthetic_ellipse_recovered_across_the_boundary(centre, angle):
    f = _ellipse(128, 128, centre, 21.0, 7.0, angle)
    cl = vortex_clusters(f, 0.5)
    assert len(cl) == 1 and cl.sign[0] == 1 and not cl.percolating[0]
    assert cl.aspect[0] == pytest.approx(3.0, rel=0.02)
    assert cl.a[0] == pytest.approx(21.0, rel=0.01) and cl.b[0] == pytest.approx(7.0, rel=0.02)
    assert cl.area[0] == pytest.approx(np.pi * 21 * 7, rel=0.02)
    assert cl.angle[0] == pytest.approx(angle, abs=0.01)
    d = (cl.centroid[0] - np.array(centre) + 64) % 128 - 64
    assert np.allclose(d, 0, atol=0.2)       # rasterisation of an off-grid centre


def test_clusters_separate_signs_and_use_the_cell_metric():
    """A positive and a negative ellipse; on a grid covering a 2:1 rectangular cell a
    circle in grid cells is an ellipse of aspect ratio 2 in space."""
    f = _ellipse(100, 100, (25, 25), 12, 4, 0.0) + _ellipse(100, 100, (70, 70), 10, 10, 0.0,
                                                              sign=-1.0)
    cl = vortex_clusters(f, 0.5)
    pos, neg = cl.select(1), cl.select(-1)
    assert pos.sum() == 1 and neg.sum() == 1
    assert cl.aspect[pos][0] == pytest.approx(3.0, rel=0.05)   # b = 4 cells only
    assert cl.aspect[neg][0] == pytest.approx(1.0, rel=0.02)
    cl2 = vortex_clusters(_ellipse(100, 100, (50, 50), 10, 10, 0.0), 0.5,
                          cell=np.diag([200.0, 100.0]))
    assert cl2.aspect[0] == pytest.approx(2.0, rel=0.02)
    assert cl2.angle[0] == pytest.approx(0.0, abs=1e-6)
    assert cl2.area[0] == pytest.approx(2 * np.pi * 100, rel=0.02)


def test_band_around_the_cell_is_percolating_and_min_size_filters():
    f = np.zeros((50, 40))
    f[:, 10:14] = 1.0                   # band along the whole first axis
    f[30, 30] = 1.0                     # single cell
    cl = vortex_clusters(f, 0.5)
    assert len(cl) == 2
    assert cl.percolating.sum() == 1
    assert cl.select(1).sum() == 1      # percolating excluded by default
    assert len(vortex_clusters(f, 0.5, min_size=2)) == 1
    with pytest.raises(ValueError, match="threshold"):
        vortex_clusters(f, -1.0)


def test_viewer_colours_discs_by_a_per_disc_array():
    """Movie S3 colours the discs by the vorticity at their positions through the viewer:
    any per-disc array of atoms.arrays is a colour quantity, diverging when signed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from chiralgran.view import quantity, render
    atoms, _ = _square_lattice(L=20.0, n=10)
    w = np.linspace(-1.0, 2.0, len(atoms))
    atoms.arrays["vorticity"] = w
    assert np.array_equal(quantity(atoms, "vorticity"), w)
    ax, coll = render(atoms, color="vorticity")
    assert coll.get_cmap().name == "coolwarm"
    assert coll.get_clim() == (-2.0, 2.0)           # symmetric about 0
    plt.close(ax.figure)
    with pytest.raises(ValueError, match="unknown colour quantity"):
        quantity(atoms, "vorticty")
