"""Qualitative physics of the paper on small driven lattices (docs/validation.md, sections
"Full tensor", "Emergent spin against eps and phi", "Ko against eps and phi", "Forces over
one cycle"; scripts examples/sm_full_tensor.py, fig3ab_spin.py, fig3de_ko.py,
forces_one_cycle.py).

A perfect triangular lattice under the SLLOD drive stays a Bravais lattice (every disc
equivalent), so 4x4 lattices give the same numbers as 16x16 (checked in the scripts).  The
fast tests take a few seconds; the sweeps are marked ``validate`` (``pytest -m validate``).
"""
import warnings

import numpy as np
import pytest

import chiralgran as cg
from chiralgran.build import lattice_spacing
from chiralgran.measure import ElasticTensor, EmergentSpin
from chiralgran.build import lattice_scene

SPIN = dict(amplitude=1e-3, period=1.0, dt=0.01, equilibrate=100, average=50)
TENSOR_FAST = dict(step=1e-6, nsteps=2, relax=5, average=5, equilibrate=100)
ZERO = 1e-6                    # |Omega| below this counts as no spin (eps = 0.6: ~1e-3)


def spin(eps, phi=0.92, kt=10.0, n=4, **kw):
    atoms = lattice_scene(n, n, phi=phi, eps=eps, kt=kt)
    return EmergentSpin(**dict(SPIN, **kw)).compute(atoms)


def tensor(n=4, modes=(0, 1, 2, 3), amplitude=1e-3, eps=0.6, kt=10.0, phi=0.92,
           zeta=0.0, zeta_r=0.0, **proto):
    atoms = lattice_scene(n, n, phi=phi, eps=eps, kt=kt, zeta=zeta, zeta_r=zeta_r)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ElasticTensor(amplitude=amplitude, modes=modes,
                             **dict(TENSOR_FAST, **proto)).compute(atoms)


# ---------------------------------------------------------------------- fast
def test_spin_threshold_in_eps():
    """kt = 10: no spin at eps = 0 and 0.1 (below the threshold ~0.13), clockwise at 0.6."""
    w0, w1, w6 = (spin(e).mean for e in (0.0, 0.1, 0.6))
    assert w6 < -5e-4
    assert abs(w0) < ZERO
    assert abs(w1) < ZERO and abs(w1) < 1e-2 * abs(w6)


def test_spin_window_in_phi():
    """eps = 0.6, kt = 10: no contacts below pi/(2 sqrt 3) (no spin), spin just above,
    none again in the dense lattice (phi = 0.95)."""
    assert spin(0.6, phi=0.90).mean == 0.0
    w91, w92 = spin(0.6, phi=0.91).mean, spin(0.6, phi=0.92).mean
    assert w91 < w92 < -5e-4                  # |Omega| grows on dilation
    assert abs(spin(0.6, phi=0.95).mean) < ZERO


def test_no_drag_no_torque_density():
    """Without substrate drag the time-averaged torque density and A vanish."""
    et = tensor(modes=(0,), relax=20, average=20)
    assert et.spinning
    assert abs(et.prestress[1]) < 1e-12
    assert abs(et.moduli["A"]) < 1e-10


def test_rotational_drag_gives_negative_A_and_torque_density():
    """zeta_r = 100: tau0 < 0 equals the drag torque N zeta_r Omega / (2 area), and A < 0
    (SM "Torque density": sigma_1 = -4.8e-4, A < 0)."""
    et = tensor(modes=(0,), zeta=100.0, zeta_r=100.0)
    tau0, A = et.prestress[1], et.moduli["A"]
    assert et.Omega < 0
    assert tau0 < -1e-4
    assert A < -0.01
    area_per = np.pi / 0.92
    # steady state: interaction torque balances the drag (to the O(dt) lag of the drag)
    assert tau0 == pytest.approx(100.0 * et.Omega / (2 * area_per), rel=1e-4)


def test_mean_normal_force_per_contact():
    """Undeformed driven lattice: cycle-averaged <|f_n|> per contact = kn (2R - a) within
    10 % (paper ~1.4e-2 at phi = 0.92); the tangential forces on a disc cancel over a
    cycle (zero torque density)."""
    atoms = lattice_scene(4, 4, phi=0.92, eps=0.6, kt=10.0)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0))
    dyn.run(50 * 100)
    dyn.record_contacts(True)
    fns, ft0 = [], []

    def obs():
        ii, jj, _, _, _, fn, ft = dyn.pair_history()
        on = fn != 0.0
        fns.append(np.abs(fn[on]).mean())
        ft0.append(ft[on & ((ii == 0) | (jj == 0))].sum())

    dyn.attach(obs, interval=1)
    dyn.run(100)
    expected = 1.0 * (2.0 - lattice_spacing(0.92))
    assert expected == pytest.approx(1.43e-2, abs=5e-4)
    assert np.mean(fns) == pytest.approx(expected, rel=0.10)
    assert abs(np.mean(ft0)) < 1e-3 * expected


# ---------------------------------------------------------------------- sweeps
@pytest.mark.validate
@pytest.mark.parametrize("kt", [10.0, 100.0])
def test_spin_linear_in_eps_above_threshold(kt):
    eps = np.round(np.arange(0.0, 0.901, 0.05), 2)
    w = np.array([spin(e, kt=kt, n=4, equilibrate=200, average=100).mean for e in eps])
    assert abs(w[0]) < ZERO
    on = np.abs(w) > ZERO
    assert np.all(np.diff(w[on]) < 0)          # |Omega| grows with eps, clockwise
    first = eps[on][0]
    if kt == 10.0:                             # threshold near 0.13
        assert 0.1 <= first <= 0.2
        assert np.all(np.abs(w[eps <= 0.1]) < ZERO)
    else:                                      # kt = 100: no threshold
        assert first <= 0.05
    # roughly linear above the threshold (kt = 10: convex, residual 16 %; kt = 100: 8 %)
    sel = (eps >= first + 0.05) & (eps <= 0.6)
    s, c = np.polyfit(eps[sel], w[sel], 1)
    res = w[sel] - (s * eps[sel] + c)
    assert np.abs(res).max() < 0.2 * np.abs(w[sel]).max()


@pytest.mark.validate
def test_spin_window_in_phi_sweep():
    phi = np.array([0.88, 0.9, 0.905, 0.908, 0.91, 0.915, 0.92, 0.925, 0.93, 0.94, 0.95, 0.97])
    w = np.array([spin(0.6, phi=p, equilibrate=200, average=100).mean for p in phi])
    on = np.abs(w) > ZERO
    assert not on[phi < np.pi / (2 * np.sqrt(3))].any()
    assert on[(phi > 0.907) & (phi <= 0.93)].all()
    assert not on[phi >= 0.94].any()
    assert np.all(np.diff(w[on]) > 0)          # |Omega| largest at the loosest contact


@pytest.mark.validate
def test_full_tensor_cases():
    """SM full tensors: (i) gamma_d = 1e-3: G1 = G2, Ke = 0, A = 0, tau0 = 0, C30 non-zero
    (measured 0.9 G: larger than the paper's "small"); (ii) gamma_d = 1e-2: G1 != G2,
    Ke != 0, C20 and C30 comparable to the other entries; (iii) zeta = zeta_r = 100: A < 0,
    tau0 < 0, Ko and G as without drag (docs/validation.md)."""
    proto = dict(relax=50, average=50, equilibrate=100)
    i = tensor(n=8, **proto)
    ii = tensor(n=8, amplitude=1e-2, **proto)
    iii = tensor(n=8, zeta=100.0, zeta_r=100.0, **proto)
    for et in (i, ii, iii):
        assert et.linear and et.spinning and et.moduli["Ko"] > 0
    assert abs(i.moduli["A"]) < 1e-10 and abs(i.prestress[1]) < 1e-12
    assert abs(i.moduli["G1"] - i.moduli["G2"]) < 0.01 * i.G
    assert abs(i.moduli["Ke"]) < 0.01 * i.G
    assert i.Ko_over_G == pytest.approx(0.4, abs=0.03)
    assert i.C[3, 0] > 0.05 * i.G
    assert abs(ii.moduli["G1"] - ii.moduli["G2"]) > 0.03 * ii.G
    assert abs(ii.moduli["Ke"]) > 0.05 * ii.G
    assert abs(ii.C[2, 0]) > 0.1 * ii.G and abs(ii.C[3, 0]) > 0.3 * ii.G
    assert abs(ii.moduli["A"]) < 1e-10
    assert iii.moduli["A"] < -0.01 and iii.prestress[1] < -1e-4
    assert iii.Ko_over_G == pytest.approx(i.Ko_over_G, rel=0.05)
    assert abs(iii.moduli["G1"] - iii.moduli["G2"]) < 0.01 * iii.G


@pytest.mark.validate
@pytest.mark.parametrize("eps", [0.5, 0.7, 0.9])
def test_Ko_heuristic_above_eps_half(eps):
    """kt = 10, phi = 0.92: Ko = mu (1 - eps) G within 10 % for eps >= 0.5 (measured
    1.01-1.04; below eps = 0.5 it fails, docs/validation.md)."""
    et = tensor(n=4, modes=(2, 3), eps=eps, step=1e-7, nsteps=4, relax=20, average=20,
                equilibrate=200)
    pred = cg.theory.odd_modulus_prediction(1.0, eps, et.G, spinning=et.spinning,
                                            Omega=et.Omega)
    assert et.linear and et.spinning
    assert et.moduli["Ko"] == pytest.approx(pred, rel=0.1)
