"""Amorphous packings (issue 12): the bidisperse builder, D2min and force chains.

Small packings asserting the direction of each effect; the long runs of the paper's
Fig. 4d-j are behind ``-m validate`` at the end.
"""
import numpy as np
import pytest

import chiralgran as cg
from chiralgran.analysis import (
    D2minSeries,
    ForceChains,
    axial_difference,
    bond_angles,
    compression_axis,
    d2min,
    predicted_deflection,
    psi6,
)
from chiralgran.checks import deepest_overlap


@pytest.fixture(scope="module")
def glass():
    """300 discs of radii 1 and 1.4 at phi = 0.85, just above jamming."""
    return cg.build.bidisperse_packing(300, 0.85, seed=7)


def _deform(atoms, F):
    """Affine map r -> F r of positions and cell (a copy)."""
    b = atoms.copy()
    F = np.asarray(F, float)
    H = b.cell.array.copy()
    H[:2, :2] = H[:2, :2] @ F.T
    b.set_cell(H, scale_atoms=False)
    p = b.positions
    p[:, :2] = p[:, :2] @ F.T
    b.positions = p
    return b


# ------------------------------------------------------------------ builder
def test_bidisperse_packing_bounded_overlap_and_composition(glass):
    r = glass.arrays["radii"]
    assert len(glass) == 300
    assert np.sum(r == 1.0) == 150 and np.sum(r == 1.4) == 150
    assert deepest_overlap(glass) < 0.05
    area = glass.get_volume()
    assert np.pi * np.sum(r ** 2) / area == pytest.approx(0.85, rel=1e-12)
    assert np.allclose(glass.get_masses(), np.pi * r ** 2)
    # jammed, not a loose gas: mean contact number above the isostatic 4 minus rattlers
    i, _j, _ = cg.checks.pair_overlaps(glass)
    assert 2 * len(i) / len(glass) > 3.5


def test_bidisperse_packing_does_not_crystallise(glass):
    """The glass has no hexatic order, while a monodisperse quench by the same protocol
    (same seed) partly crystallises: local mean |psi6|, global |<psi6>| and the fraction
    of discs with |psi6| > 0.9 (measured 0.53 / 0.13 / 0.08 against 0.78 / 0.43 / 0.50)."""
    q = psi6(glass)
    qm = psi6(cg.build.bidisperse_packing(300, 0.85, radii=(1.0, 1.0), seed=7))
    assert np.abs(q).mean() < 0.62 < np.abs(qm).mean() - 0.1
    assert abs(q.mean()) < 0.2 < abs(qm.mean()) - 0.1
    assert np.mean(np.abs(q) > 0.9) < 0.2 < np.mean(np.abs(qm) > 0.9) - 0.2


def test_bidisperse_packing_is_deterministic_for_a_seed():
    a = cg.build.bidisperse_packing(60, 0.8, seed=3)
    b = cg.build.bidisperse_packing(60, 0.8, seed=3)
    c = cg.build.bidisperse_packing(60, 0.8, seed=4)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.arrays["radii"], b.arrays["radii"])
    assert not np.allclose(a.positions, c.positions)


@pytest.mark.parametrize("kw, match", [
    ({"phi": 0.95}, "cannot be reached"),
    ({"phi": 1.2}, "phi must be"),
    ({"phi": 0.0}, "phi must be"),
    ({"fraction": 1.5}, "fraction"),
    ({"fraction": -0.1}, "fraction"),
    ({"radii": (1.0, -1.4)}, "radii must be > 0"),
    ({"radii": (0.0, 1.4)}, "radii must be > 0"),
    ({"radii": (1.0,)}, "two radii"),
    ({"n": 1}, "n must be"),
])
def test_bidisperse_packing_bad_input(kw, match):
    args = {"n": 80, "phi": 0.8, "seed": 0} | kw
    with pytest.raises(ValueError, match=match):
        cg.build.bidisperse_packing(args.pop("n"), args.pop("phi"), **args)


def test_fraction_limits_give_one_species():
    a = cg.build.bidisperse_packing(40, 0.7, fraction=1.0, seed=0)
    b = cg.build.bidisperse_packing(40, 0.7, fraction=0.0, seed=0)
    assert np.all(a.arrays["radii"] == 1.0) and np.all(b.arrays["radii"] == 1.4)


# ------------------------------------------------------------------ D2min
AFFINE = {
    "simple shear 0.3": [[1.0, 0.3], [0.0, 1.0]],
    "dilation 5 %": [[1.05, 0.0], [0.0, 1.05]],
    "rotation 0.4 rad": [[np.cos(0.4), -np.sin(0.4)], [np.sin(0.4), np.cos(0.4)]],
    "pure shear": [[1.1, 0.0], [0.0, 1 / 1.1]],
    "general": [[1.02, -0.13], [0.07, 0.96]],
}


@pytest.mark.parametrize("name", AFFINE)
def test_d2min_vanishes_for_affine_maps(glass, name):
    F = np.array(AFFINE[name])
    cur = _deform(glass, F)
    D, J = d2min(glass, cur, rcut=3.6, return_gradient=True)
    assert np.all(np.isfinite(D))
    assert np.max(D) < 1e-20
    assert np.allclose(J, F, atol=1e-12)            # the best local map is F itself


def test_d2min_independent_of_wrapping_and_periodic_images(glass):
    """Positions wrapped into the cell, or shifted by cell vectors, give the same D2min."""
    rng = np.random.default_rng(1)
    cur = glass.copy()
    cur.positions = cur.positions + np.pad(rng.normal(0, 0.05, (len(cur), 2)), ((0, 0), (0, 1)))
    D = d2min(glass, cur, rcut=3.6)
    shifted = cur.copy()
    k = rng.integers(-2, 3, (len(cur), 2))
    shifted.positions = shifted.positions + np.pad(k @ cur.cell.array[:2, :2], ((0, 0), (0, 1)))
    assert np.allclose(d2min(glass, shifted, rcut=3.6), D, rtol=1e-9, atol=1e-14)


def test_d2min_positive_for_random_displacements_and_scales_quadratically(glass):
    rng = np.random.default_rng(2)
    noise = np.pad(rng.normal(0, 1.0, (len(glass), 2)), ((0, 0), (0, 1)))
    out = []
    for s in (1e-3, 2e-3):
        cur = glass.copy()
        cur.positions = cur.positions + s * noise
        out.append(d2min(glass, cur, rcut=3.6))
    assert np.all(out[0] > 0)
    assert np.allclose(out[1] / out[0], 4.0, rtol=1e-6)   # D2min is quadratic in u
    # random displacement on top of an affine shear: the shear is removed
    cur = _deform(glass, AFFINE["simple shear 0.3"])
    cur.positions = cur.positions + 1e-3 * noise
    sheared = d2min(glass, cur, rcut=3.6)
    assert np.median(sheared / out[0]) == pytest.approx(1.0, rel=0.2)


def test_d2min_single_displaced_disc_is_local(glass):
    """Move one disc: its D2min and its neighbours' are > 0, far discs 0 (round-off)."""
    cur = glass.copy()
    cur.positions[0, 0] += 0.1
    D = d2min(glass, cur, rcut=3.6)
    assert D[0] > 0
    from chiralgran.cell import Cell
    cell = Cell.from_atoms(glass)
    far = np.linalg.norm(cell.minimum_image(glass.positions[:, :2] - glass.positions[0, :2]),
                         axis=1) > 3.6
    assert np.all(D[far] < 1e-25)          # round-off only
    assert np.sum(D[~far] > 1e-6) > 3


def test_d2min_series_lags_and_guards(glass):
    s = D2minSeries(rcut=3.6, lag=2)
    with pytest.raises(RuntimeError):
        _ = s.mean
    rng = np.random.default_rng(5)
    frames = [glass.copy()]
    for _ in range(4):
        nxt = frames[-1].copy()
        nxt.positions = nxt.positions + np.pad(rng.normal(0, 0.01, (len(nxt), 2)),
                                               ((0, 0), (0, 1)))
        frames.append(nxt)
    for k, f in enumerate(frames):
        s.append(f, time=float(k))
    s.compute()
    assert s.particle_d2min.shape == (3, len(glass))
    assert np.array_equal(s.times, [0.0, 1.0, 2.0])
    assert np.all(s.mean > 0)
    assert np.allclose(s.particle_d2min[1], d2min(frames[1], frames[3], 3.6))
    assert np.array_equal(s.fraction_above(0.0), np.mean(s.particle_d2min > 0, axis=1))
    with pytest.raises(ValueError, match="lag"):
        D2minSeries(rcut=3.6, lag=0)


_D2MIN_KERNELS = {"cell_pairs", "neighbours", "separations", "d2min_from"}
_SERIES_KERNELS = {"cell_pairs", "max_move2", "series_d2min"}


def _on_both_paths(monkeypatch, compute, kernels=_D2MIN_KERNELS):
    """``compute()`` on the numpy reference path and on the compiled kernels; checks that
    the compiled run really called the ``kernels`` and the reference run called none."""
    from chiralgran.analysis import _d2min, deformation

    calls = []

    class Spy:
        def __getattr__(self, name):
            calls.append(name)
            return getattr(_d2min, name)

    monkeypatch.setattr(deformation, "_d2min", Spy())
    out = []
    for compiled in (False, True):
        monkeypatch.setattr(deformation, "_COMPILED", compiled)
        del calls[:]
        out.append(compute())
        assert (kernels <= set(calls)) if compiled else not calls
    return out


def _scrambled(atoms, rng, sigma):
    """A copy with Gaussian displacements ``sigma`` and every disc shifted by a random
    cell vector (-2..2 per axis), so that most pair separations need the minimum image."""
    b = atoms.copy()
    k = rng.integers(-2, 3, (len(b), 2))
    b.positions = b.positions + np.pad(rng.normal(0, sigma, (len(b), 2))
                                       + k @ b.cell.array[:2, :2], ((0, 0), (0, 1)))
    return b


def _assert_same(ref, new):
    """Compiled ``new`` against numpy ``ref``: 1e-12 relative (NaN where ref is NaN).  The
    floor, 1e-12 of the median, is for discs whose fit is exact (two neighbours: D2min is
    0 up to round-off, ~1e-30, on both paths)."""
    ref, new = np.asarray(ref), np.asarray(new)
    assert np.array_equal(np.isnan(ref), np.isnan(new))
    ok = ~np.isnan(ref)
    floor = np.median(np.abs(ref[ok]))
    assert floor > 1e-6
    assert np.all(np.abs(new[ok] - ref[ok]) <= 1e-12 * np.maximum(np.abs(ref[ok]), floor))


@pytest.mark.parametrize("case", ["random displacement", "Lees-Edwards tilted"])
def test_d2min_compiled_kernels_agree_with_numpy_reference(glass, monkeypatch, case):
    """The compiled kernels (_d2min.pyx) give the numpy path's D2min and J to 1e-12
    relative: a random displacement in the rectangular cell, and a Lees-Edwards packing
    (reference tilted by 0.3, current by 0.45 plus noise: the general minimum image of
    both cells, with D2min of the non-affine part only)."""
    rng = np.random.default_rng(11)
    if case == "random displacement":
        ref, cur = glass, _scrambled(glass, rng, 0.05)
    else:
        ref = _scrambled(_deform(glass, [[1.0, 0.3], [0.0, 1.0]]), rng, 0.0)
        cur = _scrambled(_deform(glass, [[1.0, 0.45], [0.0, 1.0]]), rng, 0.05)
        assert abs(cur.cell.array[1, 0]) > 10            # a tilted cell
    (D0, J0), (D1, J1) = _on_both_paths(
        monkeypatch, lambda: d2min(ref, cur, rcut=3.6, return_gradient=True))
    assert np.all(D0 > 1e-5)                            # non-affine: D2min well above 0
    _assert_same(D0, D1)
    assert np.allclose(J1, J0, rtol=0, atol=1e-12)
    # normalised, and a sparse cutoff that leaves discs without enough neighbours (NaN)
    for kw in ({"normalize": True}, {"rcut": 2.5}):
        a, b = _on_both_paths(monkeypatch, lambda: d2min(ref, cur, **({"rcut": 3.6} | kw)))
        _assert_same(a, b)
    assert np.any(np.isnan(a))


def test_d2min_series_compiled_agrees_with_numpy_reference(glass, monkeypatch):
    """D2minSeries on a sheared, displaced sequence (tilts 0 .. 0.4, steps that move discs
    beyond the skin so the list is rebuilt): the same per-disc series and rebuilds on both
    paths, and the same as d2min of each pair of frames."""
    rng = np.random.default_rng(12)
    frames = [_scrambled(_deform(glass, [[1.0, 0.1 * k], [0.0, 1.0]]), rng, 0.02 + 0.1 * k)
              for k in range(5)]

    def series():
        s = D2minSeries(rcut=3.6, lag=2, skin=0.5)
        for f in frames:
            s.append(f)
        return s.compute()

    a, b = _on_both_paths(monkeypatch, series, _SERIES_KERNELS)
    assert a.rebuilds == b.rebuilds > 1
    _assert_same(a.particle_d2min, b.particle_d2min)
    _assert_same(a.mean, b.mean)
    _assert_same(d2min(frames[2], frames[4], 3.6), b.particle_d2min[2])


def test_d2min_series_compiled_agrees_with_numpy_reference_reusing_the_list(glass,
                                                                           monkeypatch):
    """D2minSeries in a Lees-Edwards cell tilted by 0.3 with small steps (the skin list is
    reused over several frames, positions shifted by random cell vectors each frame) and
    one large step that forces a rebuild: the compiled path (candidates kept per reference
    frame, one kernel call per append) equals the numpy path to 1e-12, and both rebuild
    exactly twice."""
    rng = np.random.default_rng(14)
    base = _deform(glass, [[1.0, 0.3], [0.0, 1.0]])
    walk = np.zeros((len(glass), 2))
    frames = []
    for k in range(7):
        walk += rng.normal(0, 0.6 if k == 5 else 0.02, walk.shape)
        f = base.copy()
        f.positions = f.positions + np.pad(walk, ((0, 0), (0, 1)))
        frames.append(_scrambled(f, rng, 0.0))

    def series():
        s = D2minSeries(rcut=3.6, lag=2, skin=1.0)
        for f in frames:
            s.append(f)
        return s.compute()

    a, b = _on_both_paths(monkeypatch, series, _SERIES_KERNELS)
    assert a.rebuilds == b.rebuilds == 2
    _assert_same(a.particle_d2min, b.particle_d2min)
    _assert_same(a.mean, b.mean)
    _assert_same(d2min(frames[1], frames[3], 3.6), b.particle_d2min[1])


@pytest.mark.parametrize("case", ["rectangular", "Lees-Edwards tilted", "open y axis",
                                  "two cells across"])
def test_d2min_cell_list_candidates_equal_the_kdtree_pairs(glass, monkeypatch, case):
    """The compiled cell list (``_d2min.cell_pairs``) finds exactly the candidate pairs of
    the cKDTree reference (as a set; the order differs): unwrapped positions in a
    rectangular cell, a Lees-Edwards cell tilted by 0.45 (general minimum image), a cell
    open along y (extent of the discs), and a reach so long that an axis has fewer than
    3 cells (all discs along it tested)."""
    from chiralgran.analysis import deformation

    rng = np.random.default_rng(13)
    atoms, reach = _scrambled(glass, rng, 0.05), 4.6
    if case == "Lees-Edwards tilted":
        atoms = _scrambled(_deform(glass, [[1.0, 0.45], [0.0, 1.0]]), rng, 0.05)
    elif case == "open y axis":
        atoms = glass.copy()
        atoms.pbc = [True, False, False]
    elif case == "two cells across":
        reach = 0.45 * min(np.diag(glass.cell.array)[:2])
    pos, box = deformation._frame(atoms)
    found = []
    for compiled in (False, True):
        monkeypatch.setattr(deformation, "_COMPILED", compiled)
        i, j = deformation._candidate_pairs(pos, box, reach)
        found.append({(min(a, b), max(a, b)) for a, b in zip(i.tolist(), j.tolist())})
        assert len(found[-1]) == len(i)                  # every pair once
    assert len(found[0]) > 3 * len(glass)
    assert found[1] == found[0]


# ------------------------------------------------------------------ force chains
def test_angle_helpers():
    assert np.allclose(bond_angles(np.array([[1, 0], [0, 1], [-1, -1], [1, -1]])),
                       [0, np.pi / 2, np.pi / 4, 3 * np.pi / 4])
    assert np.allclose(axial_difference([0.1, 3.1], [3.0, 0.0]), [0.1 + np.pi - 3.0, 3.1 - np.pi])
    # simple shear u_x = gamma y: compression along 135 deg; pure compression along y: 90 deg
    assert compression_axis([[0, 1.0], [0, 0]]) == pytest.approx(3 * np.pi / 4)
    assert compression_axis([[0, -1.0], [0, 0]]) == pytest.approx(np.pi / 4)
    assert compression_axis([[0.0, 0], [0, -1.0]]) == pytest.approx(np.pi / 2)
    # the paper's clockwise rotation arctan(Ko/G)/2, from Ko, G or from the tensor
    assert predicted_deflection(Ko=0.4, G=1.0) == pytest.approx(-0.5 * np.arctan(0.4))
    C = np.diag([2.0, 0.0, 1.0, 1.0])
    C[2, 3], C[3, 2] = 0.4, -0.4
    assert predicted_deflection(C) == pytest.approx(-0.5 * np.arctan(0.4))


def _contacts_reference(atoms, history, fn, ft):
    """The closed contacts of a pair list, computed as ``DrivenDynamics.contacts`` did
    before it gathered with ``take`` and a table of image shifts: per-pair image vectors
    k @ H.T, np.linalg.norm, boolean masks, n and t = z x n stacked."""
    ii, jj, kk, ss, st = history[:5]
    H = atoms.cell.array[:2, :2].T
    pos, r = atoms.positions[:, :2], atoms.arrays["radii"]
    ki = kk.astype(np.int64)
    k = np.stack([ki // 3 - 1, ki % 3 - 1], axis=1).astype(float)
    rij = pos[ii] - pos[jj] - k @ H.T
    d = np.linalg.norm(rij, axis=1)
    on = d < r[ii] + r[jj]
    rij, d = rij[on], d[on]
    nvec = rij / d[:, None]
    tvec = np.column_stack([-nvec[:, 1], nvec[:, 0]])
    fn, ft = fn[on], ft[on]
    return dict(i=ii[on].astype(int), j=jj[on].astype(int), rij=rij, fn=fn, ft=ft,
                force=fn[:, None] * nvec + ft[:, None] * tvec, s=ss[on],
                state=st[on].astype(int), image=kk[on].astype(int))


def test_contacts_are_bit_identical_to_the_reference_under_steady_shear():
    """dyn.contacts() of a sheared chiral glass (Lees-Edwards box with flips, contacts
    across the boundary) against the per-pair reference from the public pair list:
    every array the same bit for bit, with the same dtype; source="step" all fields,
    source="evaluate" all but its own forces (fn, ft from evaluate; the force vector is
    still checked).  ForceChains of consecutive snapshots: the fabric of each."""
    atoms = cg.build.bidisperse_packing(200, 0.85, seed=3)
    atoms.calc = cg.ChiralGranular(eps=0.6)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.SteadyShear(0.1))
    dyn.record_contacts(True)
    fc = ForceChains()
    tilts = []
    for steps in (370, 610):
        dyn.run(steps)
        tilts.append(atoms.cell.array[1, 0])
        hist = dyn.pair_history()
        for source in ("step", "evaluate"):
            c = dyn.contacts(source)
            ref = _contacts_reference(atoms, hist, hist[5], hist[6])   # last step's forces
            for name in c._fields:
                if source == "evaluate" and name in ("fn", "ft", "force"):
                    continue
                got, want = getattr(c, name), ref[name]
                assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), name
            if source == "evaluate":
                n = c.rij / np.linalg.norm(c.rij, axis=1)[:, None]
                t = np.column_stack([-n[:, 1], n[:, 0]])
                want = c.fn[:, None] * n + c.ft[:, None] * t
                assert c.force.tobytes() == want.tobytes()
        assert np.any(c.image != 4) and np.all(c.i < c.j) and np.any(c.fn > 0)
        f = fc.compute(c).fabric                        # cached per snapshot, not across
        strong = c.fn > c.fn[c.fn > 0].mean()
        assert f.tobytes() == cg.analysis.fabric_tensor(c.rij[strong]).tobytes()
    assert tilts[0] > 1.0 > tilts[1]         # sheared, and the box flipped in between


@pytest.mark.parametrize("theta", [0.0, np.pi / 4, 1.0, 2.2])
def test_force_chains_of_uniaxially_compressed_frictionless_packing_follow_the_axis(glass,
                                                                                    theta):
    """A 1 % uniaxial compression along theta of the frictionless glass: the contacts above
    the mean normal force turn to the compression axis (fabric anisotropy up from the
    preparation's ~0.1 to > 0.4), deflection below 5 deg for every axis."""
    e = np.array([np.cos(theta), np.sin(theta)])
    b = _deform(glass, np.eye(2) - 0.01 * np.outer(e, e))
    b.calc = cg.ChiralGranular(mu=0.0)
    before = glass.copy()
    before.calc = cg.ChiralGranular(mu=0.0)
    fc0 = ForceChains(axis=theta).compute(cg.DrivenDynamics(before, 0.01).contacts())
    fc = ForceChains(axis=theta).compute(cg.DrivenDynamics(b, 0.01).contacts())
    assert fc.anisotropy > 0.4 > fc0.anisotropy + 0.2
    assert abs(np.degrees(fc.deflection)) < 5.0
    # the per-contact angle distribution peaks at the axis
    d = np.abs(fc.deflections)
    assert np.mean(d < np.pi / 4) > 0.7


def test_stress_compression_axis_of_sheared_stress():
    """Tension-positive stress -p I + tau (e_x e_y + e_y e_x): compression along 135 deg
    for tau > 0, 45 deg for tau < 0; an odd part tau_o s2 turns it by -arctan(tau_o/tau)/2,
    the rotation predicted_deflection gives for Ko/G = tau_o/tau."""
    from chiralgran.analysis import stress_compression_axis
    p, tau = 1.0, 0.1
    s3 = np.array([[0.0, 1.0], [1.0, 0.0]])
    s2 = np.array([[1.0, 0.0], [0.0, -1.0]])
    assert stress_compression_axis(-p * np.eye(2) + tau * s3) == pytest.approx(0.75 * np.pi)
    assert stress_compression_axis(-p * np.eye(2) - tau * s3) == pytest.approx(0.25 * np.pi)
    for ratio in (0.4, -0.25):
        sig = -p * np.eye(2) + tau * (s3 + ratio * s2)
        turn = axial_difference(stress_compression_axis(sig), 0.75 * np.pi)
        assert turn == pytest.approx(predicted_deflection(Ko=ratio, G=1.0), abs=1e-12)


# ------------------------------------------------------------------ long runs (validate)
def _driven(n, eps, amplitude, seed=1, mu=1.0):
    atoms = cg.build.bidisperse_packing(n, 0.85, seed=seed)
    atoms.calc = cg.ChiralGranular(eps=eps, mu=mu)
    return atoms, cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(amplitude, 1.0))


@pytest.mark.validate
def test_validate_plastic_rearrangements_need_a_large_enough_drive():
    """Fig. 4d (examples/fig4d_d2min.py, N = 1000, 1000 T_d): at gamma_d = 1e-2 a third or
    more of the discs rearrange (D2min > 0.01 per neighbour) in every 10 T_d, and keep
    doing so; at gamma_d = 1e-3 none do.  Here N = 500 over 300 T_d; the glass stays
    amorphous and spins clockwise for eps = 0.6."""
    out = {}
    for amp in (1e-3, 1e-2):
        atoms, dyn = _driven(500, 0.6, amp)
        ser = D2minSeries(3.6, lag=10, normalize=True)
        dyn.attach(lambda: ser.append(atoms, dyn.time), interval=100)   # noqa: B023
        th0 = atoms.arrays["angles"].copy()
        dyn.run(30000)
        ser.compute()
        f = ser.fraction_above(0.01)
        out[amp] = (f[:50].mean(), f[-50:].mean())
        assert np.abs(psi6(atoms)).mean() < 0.62
        assert np.mean(atoms.arrays["angles"] - th0) < 0            # clockwise
    assert out[1e-3][1] < 0.01
    assert out[1e-2][1] > 0.25 and out[1e-2][1] > 0.7 * out[1e-2][0]


@pytest.mark.validate
def test_validate_frictionless_steady_shear_chains_along_the_compression_axis():
    """Frictionless glasses (500 discs, 4 packings) in steady simple shear u_x = gamma y
    (cg.SteadyShear, strain 0.09 of transient, then 0.3 sampled every 0.003): the
    strong-contact fabric, averaged over the flow, points along the compression axis (135
    deg; 45 deg for the mirrored rate). One packing scatters by up to 4 deg (8 deg over a
    strain of 0.06), so the test takes the mean over packings of the part that is even
    under the mirror (d(+) - d(-)) / 2, which must be below 3 deg (measured -0.5), and of
    the odd part (d(+) + d(-)) / 2, which a frictionless packing cannot have: below 3 deg
    (measured -1.3, the sampling error of 4 packings)."""
    from chiralgran.analysis import principal_angle

    dev = {}
    for rate, axis in ((3e-4, 0.75 * np.pi), (-3e-4, 0.25 * np.pi)):
        assert compression_axis(rate * np.array([[0, 1.0], [0, 0]])) == pytest.approx(axis)
        for seed in (1, 2, 3, 4):
            atoms = cg.build.bidisperse_packing(500, 0.85, seed=seed)
            atoms.calc = cg.ChiralGranular(mu=0.0)
            dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.SteadyShear(rate))
            dyn.run(30000)
            fc = ForceChains(axis=axis)
            fab = []
            for _ in range(100):
                dyn.run(1000)
                fab.append(fc.compute(dyn.contacts()).fabric)
            ang = principal_angle(np.mean(fab, axis=0))
            dev[rate, seed] = np.degrees(axial_difference(ang, axis))
    plus = np.array([dev[3e-4, s] for s in (1, 2, 3, 4)])
    minus = np.array([dev[-3e-4, s] for s in (1, 2, 3, 4)])
    assert np.all(np.abs(plus) < 10) and np.all(np.abs(minus) < 10), dev
    assert abs(np.mean(plus - minus) / 2) < 3.0, dev
    assert abs(np.mean(plus + minus) / 2) < 3.0, dev
