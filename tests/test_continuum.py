"""Continuum consequences of odd elasticity (chiralgran.theory, chiralgran.cycles):
Green's function, box-averaged rotation, work cycles, wave stability, and short driven
runs (point force, strain loop, boundary drive) whose signs the theory predicts."""
import numpy as np
import pytest

import chiralgran as cg
from chiralgran import theory as th
from chiralgran.boundary import boundary_scene, layer_index, layer_profile
from chiralgran.cycles import StrainCycle, square_loop
from chiralgran.response import PointForceResponse

# the default scene's measured moduli (docs/figures/sm_full_tensor.json, case i)
B, G, KO = 0.8723, 0.4232, 0.1754


def _centred_grid(L, n, Ko, C=None):
    C = th.isotropic_tensor(B, G, Ko) if C is None else C
    x, y, ux, uy = th.periodic_green((L, L), (1.0, 0.0), C, (n, n))
    X = np.where(x >= L / 2, x - L, x)
    Y = np.where(y >= L / 2, y - L, y)
    return X, Y, ux, uy


def _differences(X, Y, ux, uy, sel, ref):
    return np.stack([ux - ux[ref][0], uy - uy[ref][0]], -1)[sel]


@pytest.mark.parametrize("Ko", [KO, 0.0, -0.6])
def test_closed_form_matches_fft_near_the_force(Ko):
    """Near the force the periodic solution is the infinite-medium one plus a smooth field
    that is even in r (no linear term): displacement differences agree to O((r/L)^2);
    the closed form with -Ko is far off (the odd part is resolved)."""
    L, n = 128.0, 256
    X, Y, ux, uy = _centred_grid(L, n, Ko)
    r = np.hypot(X, Y)
    sel, ref = (r > 4) & (r < L / 16), (X == 4) & (Y == 0)
    du = _differences(X, Y, ux, uy, sel, ref)
    gx, gy = th.green_displacement(X, Y, (1.0, 0.0), B, G, Ko)
    assert th.relative_l2(du, _differences(X, Y, gx, gy, sel, ref)) < 0.01
    if Ko != 0:
        wx, wy = th.green_displacement(X, Y, (1.0, 0.0), B, G, -Ko)
        assert th.relative_l2(du, _differences(X, Y, wx, wy, sel, ref)) > 0.1


def test_closed_form_solves_the_odd_navier_equation():
    """Finite differences of the closed form satisfy B grad div u + G lap u + Ko eps lap u = 0
    away from the origin (to the O(h^2) truncation error), and not with Ko -> -Ko."""
    h = 1e-3
    x0 = np.array([3.0, -2.0, 0.5])
    y0 = np.array([1.0, 4.0, -5.0])
    F = (0.3, -0.8)

    def u(dx, dy, Ko):
        return np.array(th.green_displacement(x0 + dx, y0 + dy, F, B, G, Ko))

    def residual(Ko_true, Ko_op):
        c = u(0, 0, Ko_true)
        uxx = (u(h, 0, Ko_true) - 2 * c + u(-h, 0, Ko_true)) / h**2
        uyy = (u(0, h, Ko_true) - 2 * c + u(0, -h, Ko_true)) / h**2
        uxy = (u(h, h, Ko_true) - u(h, -h, Ko_true) - u(-h, h, Ko_true)
               + u(-h, -h, Ko_true)) / (4 * h * h)
        lap = uxx + uyy
        grad_div = np.array([uxx[0] + uxy[1], uxy[0] + uyy[1]])
        odd = np.array([lap[1], -lap[0]])
        return B * grad_div + G * lap + Ko_op * odd, np.abs(G * lap).max()

    res, scale = residual(KO, KO)
    assert np.abs(res).max() < 1e-4 * scale
    res_wrong, _ = residual(KO, -KO)
    assert np.abs(res_wrong).max() > 0.1 * scale


def test_zero_odd_modulus_is_kelvin():
    """Ko = 0: the closed form is Kelvin's plane solution (Lame mu = G, lambda = B - G)."""
    rng = np.random.default_rng(1)
    x, y = rng.normal(0, 5, (2, 50))
    for F in ((1.0, 0.0), (0.2, -0.7)):
        for a in (1.0, 0.3):
            g = th.green_displacement(x, y, F, B, G, 0.0, a)
            k = th.kelvin_displacement(x, y, F, G, B - G, a)
            np.testing.assert_allclose(g, k, rtol=1e-12, atol=1e-15)
    # the odd part is a rotation-like extra: not Kelvin at Ko != 0
    g = th.green_displacement(x, y, (1.0, 0.0), B, G, KO)
    k = th.kelvin_displacement(x, y, (1.0, 0.0), G, B - G)
    assert np.abs(np.array(g) - np.array(k)).max() > 1e-2


def test_full_tensor_path_matches_the_isotropic_operator():
    """C_ijkl k_j k_l of the isotropic 4x4 C is B k k + (G I + Ko eps) k^2, and the Fourier
    series at the grid nodes equals the FFT grid (two code paths)."""
    kx, ky = np.array([0.3, -1.2]), np.array([0.8, 0.4])
    M = th.acoustic_matrix(kx, ky, th.isotropic_tensor(B, G, KO))
    eps = np.array([[0.0, 1.0], [-1.0, 0.0]])
    for i in range(2):
        k = np.array([kx[i], ky[i]])
        np.testing.assert_allclose(M[i], B * np.outer(k, k) + (G * np.eye(2) + KO * eps) * (k @ k))
    C = np.array([[0.87, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0],
                  [0.034, 0.0, 0.423, 0.173], [0.378, 0.0, -0.177, 0.423]])
    x, y, ux, uy = th.periodic_green((30.0, 26.0), (1.0, 0.5), C, (32, 24))
    pts = np.column_stack([x.ravel(), y.ravel()])[::7]
    px, py = th.periodic_displacement(pts, (30.0, 26.0), (1.0, 0.5), C, (32, 24))
    np.testing.assert_allclose(px, ux.ravel()[::7], atol=1e-12)
    np.testing.assert_allclose(py, uy.ravel()[::7], atol=1e-12)
    assert abs(ux.mean()) < 1e-14 and abs(uy.mean()) < 1e-14          # k = 0 removed


@pytest.mark.parametrize("form", ["arctan"])
def test_mean_rotation_zero_without_odd_modulus_and_odd_in_Ko(form):
    """<u_phi> = 0 at Ko = 0 (mirror symmetry y -> -y) and <u_phi>(-Ko) = -<u_phi>(Ko) != 0,
    for the infinite-medium box average and for the periodic solution; Ko > 0 turns the
    near field counterclockwise (docs/model.md)."""
    cell = (30.0, 26.0)
    assert abs(th.box_mean_rotation(B, G, 0.0, cell, form=form)) < 1e-12
    plus = th.box_mean_rotation(B, G, KO, cell, form=form)
    minus = th.box_mean_rotation(B, G, -KO, cell, form=form)
    assert plus > 0.05 and abs(plus + minus) < 1e-12
    per = []
    for Ko in (0.0, KO, -KO):
        _, _, ux, uy = th.periodic_green(cell, (1.0, 0.0), th.isotropic_tensor(B, G, Ko),
                                         (60, 52))
        per.append(th.mean_rotation_angle(ux, uy, (1.0, 0.0), form))
    assert abs(per[0]) < 1e-12 and per[1] > 0.02 and abs(per[1] + per[2]) < 1e-12
    # near the force the displacement turns counterclockwise for Ko > 0
    ux, uy = th.green_displacement(0.0, 2.0, (1.0, 0.0), B, G, KO, a=10.0)
    assert ux > 0 and uy > 0


def test_cycle_work_is_minus_Ko_times_signed_area_for_a_linear_law():
    """W = (1/2) oint sigma_a de_a = -Ko x signed area exactly for any linear law (G1 != G2,
    Ke, C20, C30 and a prestress do not contribute), on a rectangle and on a pentagon in the
    (e2, e3) plane; the sign flips with the sense of the loop."""
    rng = np.random.default_rng(7)
    C = rng.normal(size=(4, 4))
    s0 = rng.normal(size=4)
    Ko = 0.5 * (C[2, 3] - C[3, 2])
    loops = [np.array([[0, 0], [2e-4, 0], [2e-4, 1e-4], [0, 1e-4]]),
             np.array([[0, 0], [3e-4, -1e-4], [4e-4, 2e-4], [1e-4, 3e-4], [-1e-4, 1e-4]])]
    for p in loops:
        e = np.zeros((len(p), 4))
        e[:, 2:] = p
        area = th.signed_area(p[:, 0], p[:, 1])
        assert area > 0
        W = th.cycle_work(e, s0 + e @ C.T)
        assert W == pytest.approx(th.odd_cycle_work(Ko, area), rel=1e-10)
        Wr = th.cycle_work(e[::-1], (s0 + e @ C.T)[::-1])
        assert Wr == pytest.approx(-W, rel=1e-10)
    # a symmetric (Ko = 0) law gives no work
    Cs = C + C.T
    e = np.zeros((4, 4))
    e[:, 2:] = loops[0]
    assert abs(th.cycle_work(e, e @ Cs.T)) < 1e-20


def test_wave_stability_analytic_cases():
    """Plane waves of rho u'' = -Gamma u' - M(k) u against the closed-form conditions."""
    k = np.linspace(0.05, 3.0, 60)
    kx, ky = 0.6 * k, 0.8 * k
    # no odd waves (Delta < 0, the default lattice): never growing, with or without drag
    assert th.odd_wave_discriminant(B, G, KO) < 0
    C = th.isotropic_tensor(B, G, KO)
    assert th.wave_growth_rates(kx, ky, C, 0.92, drag=0.1).real.max() < 0
    assert th.wave_growth_rates(kx, ky, C, 0.92).real.max() < 1e-10
    assert th.critical_wavenumber(B, G, KO, 0.0, 0.92, 0.1) == np.inf
    # SM: A = 0, B = 2G -> odd waves for Ko > G
    assert th.odd_wave_discriminant(2 * G, G, 1.01 * G) > 0 > th.odd_wave_discriminant(
        2 * G, G, 0.99 * G)
    # odd waves (Ko = 1.6 G): without drag every k grows; with drag only |k| > k_c
    Ko = 1.6 * G
    C = th.isotropic_tensor(B, G, Ko)
    assert (th.wave_growth_rates(kx, ky, C, 0.92).real.max(-1) > 0).all()
    kc = th.critical_wavenumber(B, G, Ko, 0.0, 0.92, 0.3)
    for f, grows in ((0.9, False), (1.1, True)):
        s = th.wave_growth_rates(0.6 * f * kc, 0.8 * f * kc, C, 0.92, drag=0.3)
        assert (s.real.max() > 0) == grows
    # A enters as Ko (Ko - A): at A = Ko the waves are not odd
    assert th.odd_wave_discriminant(B, G, Ko, A=Ko) < 0
    # overdamped: s = -lambda / Gamma, oscillating at k^2 sqrt(Delta) / Gamma, decaying
    s = th.wave_growth_rates(kx, ky, C, 0.0, drag=0.3)
    d = th.odd_wave_discriminant(B, G, Ko)
    np.testing.assert_allclose(np.abs(s.imag).max(-1), k**2 * np.sqrt(d) / 0.3, rtol=1e-10)
    np.testing.assert_allclose(s.real.max(-1), -k**2 * (B / 2 + G) / 0.3, rtol=1e-10)


# ------------------------------------------------------------------ short driven runs
def _scene(eps):
    return cg.build.lattice_scene(8, 8, eps=eps)


@pytest.fixture(scope="module")
def tensor_8x8():
    """Full C of the driven 8x8 default lattice (the same entries as 16x16 to 1e-4)."""
    return cg.measure.ElasticTensor(step=1e-6, nsteps=1, relax=10, average=5,
                                    equilibrate=100).compute(_scene(0.6))


def _response(eps, F=1e-3, equilibrate=100):
    return PointForceResponse((F, 0.0), equilibrate=equilibrate, average=10).compute(
        _scene(eps))


def test_point_force_field_is_the_full_tensor_prediction(tensor_8x8):
    """Driven lattice: the measured field is the periodic prediction of the full measured C
    (rel. L2 < 0.2 without the loaded disc; 0.06 at 16x16) and not the isotropic one;
    <u_phi> in the arctan form has the sign of the isotropic Ko > 0 prediction (and of the
    SM's), in the atan2 form that of the full C; eps -> -eps is the exact mirror image."""
    et = tensor_8x8
    r = _response(0.6)
    cell = (r.cell[0, 0], r.cell[1, 1])
    u = r.displacement

    def pred(C):
        px, py = th.periodic_displacement(r.positions, cell, r.force, C, (16, 16))
        return np.column_stack([px, py])

    full = pred(et.C)
    iso = pred(th.isotropic_tensor(et.moduli["B"], et.G, et.moduli["Ko"]))
    e_full, e_iso = th.relative_l2(u[1:], full[1:]), th.relative_l2(u[1:], iso[1:])
    assert e_full < 0.2 and e_full < 0.5 * e_iso
    uphi = r.mean_angle()
    assert uphi > 0.02 and th.mean_rotation_angle(iso[:, 0], iso[:, 1], r.force) > 0
    assert r.mean_angle("atan2") * th.mean_rotation_angle(full[:, 0], full[:, 1], r.force,
                                                          "atan2") > 0
    m = _response(-0.6)
    assert m.mean_angle() == pytest.approx(-uphi, rel=1e-6)
    # the response is linear in F
    half = _response(0.6, 5e-4)
    assert th.relative_l2(u, 2 * half.displacement) < 1e-3


def test_point_force_passive_lattice_does_not_rotate():
    """eps = 0: the response is mirror symmetric, <u_phi> = 0 while the driven one is 0.1
    rad (after the ~450 periods in which the passive lattice locks)."""
    r = _response(0.0, 1e-4, equilibrate=500)
    assert abs(r.mean_angle()) < 1e-3


def test_strain_cycle_work_is_Ko_times_area(tensor_8x8):
    """A square loop in (e2, e3) on the driven lattice: W = -Ko x signed area with the Ko of
    ElasticTensor (to 1 %), W < 0 (work given) counterclockwise for eps > 0, and the
    sign flips with the sense of the loop."""
    Ko = tensor_8x8.moduli["Ko"]
    kw = {"substeps": 1, "equilibrate": 100, "relax": 10, "average": 4, "nblocks": 2}
    ccw = StrainCycle(square_loop(1e-4, "ccw"), **kw).compute(_scene(0.6))
    cw = StrainCycle(square_loop(1e-4, "cw"), **kw).compute(_scene(0.6))
    assert ccw.signed_area == pytest.approx(1e-8) and cw.signed_area == pytest.approx(-1e-8)
    assert ccw.work < 0 < cw.work
    assert ccw.work == pytest.approx(th.odd_cycle_work(Ko, ccw.signed_area), rel=0.01)
    assert cw.work == pytest.approx(th.odd_cycle_work(Ko, cw.signed_area), rel=0.01)
    assert abs(ccw.closure).max() < 1e-3 * abs(ccw.work) / 1e-4


def _boundary_profile(eps):
    atoms = boundary_scene(6, 12, eps=eps)
    lay = layer_index(atoms.positions[:, 1])
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.BoundaryShear(1e-3, 5.0))
    sp = cg.measure.EmergentSpin(amplitude=1e-3, period=5.0, equilibrate=20,
                                 average=20).compute(atoms, dyn=dyn)
    return layer_profile(sp.particle_spin, lay)[0]


def test_boundary_drive_spins_the_bulk():
    """12 layers driven by their walls (T_d = 5): the walls do not rotate, every layer's
    spin is finite, the bulk (layers 2-9) spins clockwise for eps > 0 (mean < -1e-5), the
    profile is reversed by eps -> -eps (to 1e-3: the mirror image also shifts the drive's
    phase by pi, which the time average forgets only to ~1e-4) and 100x weaker for
    eps = 0."""
    om = _boundary_profile(0.6)
    assert np.all(np.isfinite(om)) and om[0] == 0 and om[-1] == 0
    bulk = om[2:-2]
    assert bulk.mean() < -1e-5 and bulk.max() < 1e-8
    np.testing.assert_allclose(_boundary_profile(-0.6), -om, rtol=1e-3, atol=1e-9)
    assert np.abs(_boundary_profile(0.0)[2:-2]).max() < 1e-2 * abs(bulk.mean())


# ------------------------------------------------------------------ long validations
@pytest.mark.validate
def test_point_force_16x16_full_tensor_describes_the_field():
    """docs/validation.md, "Continuum consequences": at 16x16 the full-C prediction is
    within 8 % (rel. L2 without the loaded disc), the isotropic one off by > 30 %."""
    et = cg.measure.ElasticTensor(step=1e-6, nsteps=2, relax=50, average=20,
                                  equilibrate=200).compute(cg.build.lattice_scene(16, 16))
    r = PointForceResponse((1e-3, 0.0), equilibrate=200, average=50).compute(
        cg.build.lattice_scene(16, 16))
    cell = (r.cell[0, 0], r.cell[1, 1])
    errs = []
    for C in (et.C, th.isotropic_tensor(et.moduli["B"], et.G, et.moduli["Ko"])):
        px, py = th.periodic_displacement(r.positions, cell, r.force, C, (32, 32))
        errs.append(th.relative_l2(r.displacement[1:], np.column_stack([px, py])[1:]))
    assert errs[0] < 0.08 and errs[1] > 0.3


def _perturbation_growth(mu, gamma, periods=300):
    atoms = cg.build.lattice_scene(16, 16, mu=mu)
    ref = atoms.positions[:, :2].copy()
    atoms.positions[:, :2] += np.random.default_rng(1).normal(0, 1e-4, (len(atoms), 2))
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(gamma, 1.0))
    dyn.run(100 * periods)
    d = atoms.positions[:, :2] - ref
    H = np.asarray(atoms.cell)[:2, :2]
    fr = d @ np.linalg.inv(H)
    d = (fr - np.round(fr)) @ H
    return np.sqrt(((d - d.mean(0)) ** 2).sum(1).mean())


@pytest.mark.validate
def test_odd_waves_grow_where_predicted():
    """mu = 4, gamma_d = 2e-3 (Ko = 1.64 G, Delta > 0): a 1e-4 perturbation grows; the
    default lattice (Delta < 0) damps it (examples/stability_waves.py)."""
    assert _perturbation_growth(4.0, 2e-3) > 1e-3
    assert _perturbation_growth(1.0, 1e-3) < 1e-5
