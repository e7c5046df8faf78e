"""Tests of chiralgran.measure (elastic tensor, emergent spin), results and the CLI.

Fast tests use 4x4 lattices (16 discs): a perfect driven lattice stays a Bravais lattice,
so its moduli do not depend on N (docs/validation.md, N row of the sensitivity table).
Long validations are marked ``validate`` (``pytest -m validate``).
"""
import json
import warnings

import numpy as np
import pytest

import chiralgran as cg
from chiralgran import measure, strain, theory
from chiralgran.cli import main
from chiralgran.build import lattice_scene
from chiralgran.measure import (ElasticTensor, EmergentSpin, StressStrainSeries, block_average,
                                fit_elastic_tensor, fit_slope, named_moduli,
                                static_elastic_tensor)

FAST = dict(step=1e-6, nsteps=2, relax=5, average=5, equilibrate=100, nblocks=5)


def triangular_G(kn, radius, phi):
    """Affine shear modulus of a triangular lattice of compressed harmonic bonds.

    sigma_ab = -(1/A0) sum_{3 bonds} f r n_a n_b with f = kn (2R - r) and
    A0 = sqrt(3)/2 a^2.  Under pure shear 2 (u_xy = u_yx = e/2), dr = e r n_x n_y and
    d(n_a n_b) = u_ac n_c n_b + n_a u_bc n_c - 2 n_a n_b (n.u.n); with
    sum n_x^2 n_y^2 = 3/8 over the three bond directions this gives
    G = (1/A0) [3/8 kn a^2 - 9/8 f a] = sqrt(3)/4 kn - (3 sqrt(3)/4) f / a:
    the bare spring modulus minus the contribution of the bond pre-tension (compression).
    """
    a = cg.build.lattice_spacing(phi, radius)
    f = kn * (2 * radius - a)
    return np.sqrt(3) / 4 * kn - 3 * np.sqrt(3) / 4 * f / a


def triangular_B(kn, radius, phi):
    """d s0 / d e0 = sqrt(3) kn R / a (same lattice)."""
    a = cg.build.lattice_spacing(phi, radius)
    return np.sqrt(3) * kn * radius / a


# ---------------------------------------------------------------------- building blocks
def test_basis_round_trip():
    for mode in range(4):
        gu = strain.displacement_gradient(mode, 0.3)
        e = strain.strain_components(gu)
        assert np.allclose(e, 0.3 * np.eye(4)[mode])
    # an arbitrary gradient is the sum of its components along the basis
    rng = np.random.default_rng(1)
    u = rng.normal(size=(2, 2))
    e = strain.strain_components(u)
    assert np.allclose(sum(e[m] * strain.STRAIN_BASIS[m] for m in range(4)), u)
    # stress components: s = (xx+yy)/2, (yx-xy)/2, (xx-yy)/2, (xy+yx)/2 and back
    s = rng.normal(size=(2, 2))
    c = strain.stress_components(s)
    back = np.array([[c[0] + c[2], c[3] - c[1]], [c[3] + c[1], c[0] - c[2]]])
    assert np.allclose(back, s)
    # n steps of h equal one step of n h (exponential map)
    F1 = np.linalg.matrix_power(strain.deformation_gradient(3, 1e-3), 4)
    assert np.allclose(F1, strain.deformation_gradient(3, 4e-3), atol=1e-15)


def test_moduli_from_C():
    m = named_moduli(np.arange(16.0).reshape(4, 4))
    assert (m["B"], m["Lambda"], m["A"], m["Gamma"]) == (0, 1, 4, 5)
    assert (m["G1"], m["G2"]) == (10, 15)
    assert m["Ke"] + m["Ko"] == 11 and m["Ke"] - m["Ko"] == 14


def _synthetic_series(C, levels, nper=20, noise=0.0, seed=0, oscillation=1e-3):
    """A stress-strain series of a linear law sigma = p0 + C e with a common oscillating
    part (the drive, removed by the baseline subtraction) and optional noise."""
    rng = np.random.default_rng(seed)
    x = np.asarray(levels, float)
    p0 = np.array([-0.01, 0.0, 2e-3, 1e-3])
    wave = oscillation * np.sin(np.arange(len(x) * nper)).reshape(len(x), nper, 1)
    base = p0 + wave + noise * rng.normal(size=(len(x), nper, 4))
    runs = {b: p0 + wave + x[:, None, None] * C[:, b] + noise * rng.normal(size=(len(x), nper, 4))
            for b in range(4)}
    return StressStrainSeries(strains=x, baseline=base, runs=runs,
                              baseline_spin=np.zeros((len(x), nper)))


def test_fit_recovers_a_synthetic_linear_law():
    """The fit of C is a pure function of the series: exact for a noise-free linear law
    (any C, including odd and anisotropic parts), with the baseline's oscillation removed,
    the prestress recovered, and errors that cover the truth when there is noise."""
    rng = np.random.default_rng(4)
    C = rng.normal(size=(4, 4))
    fit = fit_elastic_tensor(_synthetic_series(C, [1e-6, 2e-6, 3e-6, 4e-6]))
    assert np.allclose(fit.C, C, rtol=1e-6, atol=1e-9)
    assert np.allclose(fit.intercept, 0.0, atol=1e-12)
    assert fit.prestress[0] == pytest.approx(-0.01, abs=1e-4) and fit.linear
    noisy = fit_elastic_tensor(_synthetic_series(C, np.arange(1, 5) * 1e-3, noise=1e-5,
                                                 seed=5), nblocks=5)
    z = np.abs(noisy.C - C) / noisy.C_err
    assert np.all(noisy.C_err > 0) and np.median(z) < 2.0 and z.max() < 5.0
    # a response that saturates (non-linear) is flagged
    x = np.array([1.0, 2.0, 3.0, 4.0]) * 1e-6
    bent = _synthetic_series(np.eye(4), x)
    bent.runs = {b: r - 3e5 * (x ** 2)[:, None, None] * np.eye(4)[b] for b, r in
                 bent.runs.items()}
    assert not fit_elastic_tensor(bent).linear


def test_series_round_trip_and_refit(tmp_path, chiral):
    """The measured series saves to JSON and refits to the same C, to the last bit."""
    path = chiral.stress_strain.save(str(tmp_path / "series.json"))
    back = StressStrainSeries.load(path)
    et = ElasticTensor.from_series(back)
    assert np.array_equal(et.C, chiral.C, equal_nan=True)
    assert np.array_equal(et.C_err, chiral.C_err, equal_nan=True)
    assert et.Omega == chiral.Omega and et.mean_fn == chiral.mean_fn
    with pytest.raises(ValueError, match="not a chiralgran stress-strain series"):
        StressStrainSeries.from_dict({"schema": "x"})


def test_block_average_and_fit():
    x = np.arange(100.0)
    mean, err = block_average(np.ones(100) * 3.0)
    assert mean == 3.0 and err == 0.0
    rng = np.random.default_rng(0)
    mean, err = block_average(rng.normal(size=10000), nblocks=10)
    assert abs(mean) < 4 * err and 0.005 < err < 0.02
    s, e, c = fit_slope(x, 2 * x + 1)
    assert np.isclose(s, 2) and np.isclose(c, 1) and e < 1e-12
    y = np.column_stack([2 * x, -x])
    s, e, c = fit_slope(x, y, np.zeros_like(y))
    assert np.allclose(s, [2, -1])


def test_odd_modulus_prediction_sign():
    # clockwise spin (Omega < 0, eps > 0) goes with Ko > 0 (measured, docs/validation.md)
    assert theory.odd_modulus_prediction(1.0, 0.6, 1.0, Omega=-1e-3) == pytest.approx(0.4)
    assert theory.odd_modulus_prediction(1.0, -0.6, 1.0, Omega=+1e-3) == pytest.approx(-0.4)
    assert theory.odd_modulus_prediction(1.0, 0.6, 1.0, spinning=False) == 0.0


def test_restore_state_bit_for_bit():
    atoms = lattice_scene(4, 4, eps=0.6, kt=10)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0))
    dyn.run(2000)
    s0 = dyn.get_state()
    dyn.run(1000)
    pos, th = atoms.positions.copy(), atoms.arrays["angles"].copy()
    dyn.set_state(s0)
    assert not np.array_equal(atoms.positions, pos)        # the atoms went back too
    dyn.run(1000)
    assert np.array_equal(atoms.positions, pos) and np.array_equal(atoms.arrays["angles"], th)


def test_contact_statistics_do_not_perturb_a_run_with_drag():
    """The protocol's contact statistics evaluate the state without touching the
    integrator: with zeta > 0 (velocity-dependent one-body forces) the run after them is
    bit-identical to the run without them.  (Before the engine split they overwrote the
    one-body buffer: velocities moved by ~5e-7 after one step.)"""
    atoms = lattice_scene(8, 8, eps=0.6, kt=10, zeta=0.5)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0))
    dyn.run(250)
    s0 = dyn.get_state()
    dyn.run(100)
    ref = atoms.get_momenta().copy(), atoms.arrays["angular_velocities"].copy()
    dyn.set_state(s0)
    fn, bond, n = measure.contact_statistics(dyn)
    assert n > 2 * len(atoms) and 0 < fn < 2.0 - cg.build.lattice_spacing(0.92) + 0.01
    dyn.run(100)
    assert np.array_equal(atoms.get_momenta(), ref[0])
    assert np.array_equal(atoms.arrays["angular_velocities"], ref[1])


# ---------------------------------------------------------------------- frictionless
def test_frictionless_lattice_matches_affine_theory():
    """mu = 0: Ko = 0, G1 = G2 = analytic G, B analytic, and the driven measurement equals
    the static finite-difference tensor of the calculator (a second code path)."""
    phi = 0.92
    atoms = lattice_scene(4, 4, phi=phi, mu=0.0, eps=0.0)
    static = static_elastic_tensor(atoms)
    G = triangular_G(1.0, 1.0, phi)
    assert static[2, 2] == pytest.approx(G, rel=1e-6)
    assert static[3, 3] == pytest.approx(G, rel=1e-6)
    assert static[0, 0] == pytest.approx(triangular_B(1.0, 1.0, phi), rel=1e-6)
    et = ElasticTensor(**dict(FAST, equilibrate=20)).compute(atoms)
    m = et.moduli
    assert abs(m["Ko"]) < 1e-6 * G
    assert abs(m["Ke"]) < 1e-6 * G
    # drive amplitude 1e-3 changes the time-averaged moduli at second order only
    assert m["G1"] == pytest.approx(G, rel=1e-4)
    assert m["G2"] == pytest.approx(G, rel=1e-4)
    assert np.allclose(et.C, static, atol=1e-4)
    assert et.Omega == 0.0 and not et.spinning and et.Ko_predicted == 0.0
    assert et.linear


# ---------------------------------------------------------------------- chiral vs passive
@pytest.fixture(scope="module")
def chiral():
    atoms = lattice_scene(4, 4, eps=0.6, kt=10)
    return ElasticTensor(**FAST).compute(atoms)


def test_chiral_lattice_has_odd_modulus(chiral):
    m, e = chiral.moduli, chiral.moduli_err
    assert chiral.Omega < 0 and chiral.spinning          # clockwise for eps > 0
    assert m["Ko"] > 0.05 and m["Ko"] > 100 * e["Ko"]
    # no torque density without drag: A vanishes up to the transient left after 5 relaxation
    # periods (measured |A| = 7e-6 = 4e-5 Ko)
    assert abs(m["A"]) < 1e-3 * m["Ko"]
    assert abs(chiral.prestress[1]) < 1e-9               # tau0 = 0
    assert chiral.linear
    # Eq. 4: Ko = mu (1 - eps) G = 0.4 G; measured 0.4145 G on this lattice
    assert m["Ko"] == pytest.approx(chiral.Ko_predicted, rel=0.06)
    assert chiral.Ko_predicted == pytest.approx(0.4 * chiral.G, rel=1e-12)
    d = chiral.to_dict()
    for k in ("C", "C_err", "B", "A", "G1", "G2", "Ke", "Ko", "Omega", "Ko_predicted",
              "mean_fn", "parameters", "protocol"):
        assert k in d
    json.dumps(d)
    # mean |f_n| of the undeformed driven state ~ kn (2R - a) = 0.01429 (paper ~1.4e-2)
    assert chiral.mean_fn == pytest.approx(1.0 * (2.0 - cg.build.lattice_spacing(0.92)),
                                           rel=0.05)
    assert d["mean_fn"] == chiral.mean_fn
    with pytest.raises(AttributeError):
        chiral.mean_fn = 0.0
    with pytest.raises(RuntimeError):
        ElasticTensor().mean_fn  # noqa: B018 - the property raises before compute()


def test_headline_Ko_over_G_and_isotropic_shear():
    """The headline numbers of ``chiralgran moduli`` (docs/validation.md, Default scene:
    Ko/G = 0.4145, G1 = 0.4229, G2 = 0.4235) on the smallest lattice that gives the same
    digits: a perfect driven lattice is exactly periodic, so 4x4 equals 8x8 to 4 digits.
    Ko/G within 2 %, G1 = G2 within 0.5 %, G within 1 % of 0.4232."""
    et = ElasticTensor(step=1e-6, nsteps=4, relax=20, average=20, equilibrate=200,
                       modes=(2, 3)).compute(lattice_scene(4, 4, eps=0.6, kt=10))
    m = et.moduli
    assert et.linear and et.Omega < 0
    assert et.Ko_over_G == pytest.approx(0.4145, rel=0.02)
    assert m["G1"] == pytest.approx(m["G2"], rel=0.005)
    assert et.G == pytest.approx(0.4232, rel=0.01)


def test_passive_lattice_has_no_odd_modulus():
    atoms = lattice_scene(4, 4, eps=0.0, kt=10)
    with warnings.catch_warnings():
        # G1 of the passive lattice relaxes slowly (docs/validation.md); Ko is what we test
        warnings.simplefilter("ignore", measure.LinearityWarning)
        et = ElasticTensor(**dict(FAST, relax=100, average=20, modes=(2, 3))).compute(atoms)
    m = et.moduli
    assert not et.spinning
    assert abs(m["Ko"]) < 0.01 * et.G
    assert et.Ko_predicted == 0.0


def test_linearity_warning_for_large_steps():
    """The passive driven lattice (eps = 0, stick-slip without spin) responds
    non-linearly to steps of 1e-5: the check must catch it and say why."""
    atoms = lattice_scene(4, 4, eps=0.0, kt=10)
    with pytest.warns(measure.LinearityWarning, match="sliding displacement"):
        et = ElasticTensor(step=1e-5, nsteps=4, relax=50, average=50, equilibrate=200,
                           modes=(0,)).compute(atoms)
    assert not et.linear


def test_emergent_spin():
    sp = EmergentSpin(equilibrate=50, average=20).compute(lattice_scene(4, 4, eps=0.6))
    assert sp.mean < 0 and sp.std < 1e-6 * abs(sp.mean)
    y, om, cnt = sp.layer_profile()
    assert len(y) == 4 and cnt.sum() == 16 and np.allclose(om, sp.mean, rtol=1e-6)
    counts, edges = sp.histogram(5)
    assert counts.sum() == 16


# ---------------------------------------------------------------------- CLI
def test_cli_moduli_json(tmp_path, capsys):
    rc = main(["moduli", "--nx", "4", "--ny", "4", "--equilibrate", "30", "--relax", "2",
               "--average", "2", "--nsteps", "2", "--modes", "23", "--json", "--quiet",
               "--out", str(tmp_path)])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("C", "C_err", "B", "A", "G1", "G2", "Ke", "Ko", "Omega", "Ko_predicted",
              "parameters", "passive"):
        assert k in d
    assert np.array(d["C"], dtype=float).shape == (4, 4)
    assert (tmp_path / "moduli.json").exists() and (tmp_path / "stress_strain.png").exists()


def test_cli_moduli_rotational_drag(tmp_path, capsys):
    """--zeta-r and --rotational-drag reach the calculator, the JSON and the summary; the
    frame changes the dynamics (the spin differs), and in both frames the torque-density
    prestress is the (negative) drag torque N zeta_r Omega / (2 area)."""
    out = {}
    for frame in ("flow", "lab"):
        args = ["moduli", "--nx", "4", "--ny", "4", "--equilibrate", "30", "--relax", "2",
                "--average", "4", "--nsteps", "2", "--modes", "0", "--zeta-r", "5",
                "--rotational-drag", frame, "--no-passive", "--quiet", "--out", str(tmp_path),
                "--overwrite"]
        assert main(args + ["--json"]) == 0
        d = json.loads(capsys.readouterr().out)
        assert d["parameters"]["rotational_drag"] == frame
        assert d["parameters"]["zeta_r"] == 5.0
        assert d["Omega"] < 0
        assert d["prestress"][1] == pytest.approx(5.0 * d["Omega"] / (2 * np.pi / 0.92),
                                                  rel=1e-3)
        out[frame] = d["Omega"]
        assert main(args) == 0
        assert f"zeta_r=5 ({frame} frame)" in capsys.readouterr().out
    assert abs(out["flow"] - out["lab"]) > 0.05 * abs(out["lab"])


def test_cli_demo(capsys):
    assert main(["demo", "--nx", "4", "--ny", "4", "--equilibrate", "20", "--average", "10",
                 "--quiet"]) == 0
    assert "clockwise" in capsys.readouterr().out


# ---------------------------------------------------------------------- validations
def _default_tensor(eps):
    """``chiralgran moduli``'s default scene and protocol (cli.DEFAULT_SCENE: 8x8,
    kt = 10, phi = 0.92, steps of 1e-6 x 4, equilibrate 200 T, relax 200 T, average
    100 T), with LinearityWarning as an error."""
    from chiralgran.cli import DEFAULT_SCENE as S
    with warnings.catch_warnings():
        warnings.simplefilter("error", measure.LinearityWarning)
        return ElasticTensor(step=S["step"], nsteps=S["nsteps"], relax=S["relax"],
                             average=S["average"], equilibrate=S["equilibrate"],
                             amplitude=S["amplitude"], period=S["period"], dt=S["dt"]
                             ).compute(lattice_scene(S["nx"], S["ny"], phi=S["phi"], eps=eps,
                                                     kt=S["kt"]))


@pytest.fixture(scope="module")
def default_scene():
    """The default scene of docs/validation.md ("Default scene"), eps = 0.6 (~8 s)."""
    return _default_tensor(0.6)


@pytest.mark.validate
def test_default_scene_passive_twin_is_linear():
    """The passive twin (eps = 0) of the default scene: linear with the default protocol
    (no LinearityWarning), no spin, Ko = 0 (measured 5.5e-7 +- 4.3e-7), and its shear
    moduli G1 = 0.786, G2 = 0.486 (docs/validation.md, "Default scene")."""
    et = _default_tensor(0.0)
    m = et.moduli
    assert et.linear and not et.spinning
    assert abs(m["Ko"]) < 1e-4 * et.G and abs(m["Ke"]) < 1e-4 * et.G
    assert m["G1"] == pytest.approx(0.786, rel=0.01)
    assert m["G2"] == pytest.approx(0.486, rel=0.01)


@pytest.mark.validate
def test_default_scene_targets(default_scene):
    """Paper Fig. 2b and SM: G1 = G2 and Ke = 0 "within measurement error" (measured: 0.15 %
    and 0.005 G), Ko/G ~ 0.4 (measured 0.4145), A = 0 and tau0 = 0 without drag, mean
    |f_n| ~ 1.4e-2 (measured 0.01429); docs/validation.md, "Paper vs measured"."""
    et = default_scene
    m = et.moduli
    assert et.linear and et.spinning and et.Omega < 0
    assert m["G1"] == pytest.approx(m["G2"], rel=0.02)
    assert abs(m["Ke"]) < 0.02 * et.G
    assert abs(m["A"]) < 1e-6 * m["Ko"] and abs(et.prestress[1]) < 1e-12
    assert et.Ko_over_G == pytest.approx(0.4, rel=0.15)
    assert m["Ko"] == pytest.approx(et.Ko_predicted, rel=0.1)   # Eq. 4, mu (1 - eps) G
    assert et.mean_fn == pytest.approx(1.4e-2, rel=0.05)


@pytest.mark.validate
@pytest.mark.xfail(strict=True, reason="C30 = +0.378 = 0.89 G, larger than Ko and second "
                   "only to B, G1, G2; the SM calls it small (docs/validation.md, 'Open "
                   "discrepancies')")
def test_default_scene_C30_small(default_scene):
    """SM: the only anisotropy of the gamma_d = 1e-3 tensor is a "small but non-vanishing"
    C30.  Non-zero holds; "small" is read here as |C30| < 0.2 G (our reading)."""
    et = default_scene
    assert et.C[3, 0] != 0.0
    assert abs(et.C[3, 0]) < 0.2 * et.G


@pytest.mark.validate
@pytest.mark.parametrize("kt", [10, pytest.param(100, marks=pytest.mark.xfail(
    strict=True, reason="at kt = 100 some contacts slide in the rough direction during the "
    "cycle and Ko/G = 0.314 (docs/validation.md, 'Why Ko/G differs from 0.4' and "
    "'Open discrepancies')"))])
def test_paper_Ko_over_G(kt):
    et = ElasticTensor(step=1e-7 if kt > 30 else 1e-6, nsteps=4, relax=50, average=50,
                       equilibrate=200).compute(lattice_scene(8, 8, eps=0.6, kt=kt))
    assert et.linear
    assert et.Ko_over_G == pytest.approx(0.4, rel=0.15)


def _drag_tensor(frame, modes=(0, 2, 3)):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", measure.LinearityWarning)
        return ElasticTensor(step=1e-6, nsteps=4, relax=50, average=50, equilibrate=100,
                             modes=modes).compute(lattice_scene(8, 8, eps=0.6, kt=10,
                                                                zeta=100.0, zeta_r=100.0,
                                                                rotational_drag=frame))


@pytest.mark.validate
def test_drag_leaves_Ko_unchanged():
    """SM "Torque density": with substrate drag zeta = zeta_r = 100 (rotational drag
    relative to the sheared medium, docs/model.md), Ko is unaffected while A < 0 and the
    torque-density prestress tau0 < 0.  Ko/G is compared with the drag-free 0.414 (15 %),
    and the shear moduli stay isotropic."""
    et = _drag_tensor("flow")
    assert et.linear and et.spinning
    assert et.prestress[1] < 0 and et.moduli["A"] < 0
    assert et.Ko_over_G == pytest.approx(0.414, rel=0.15)
    assert abs(et.moduli["G1"] - et.moduli["G2"]) < 0.02 * et.G


@pytest.mark.validate
def test_lab_frame_drag_collapses_Ko():
    """The literal lab-frame drag -zeta_r theta_dot at zeta_r = 100 is a different model:
    it resists the oscillating rotation that the drive imposes, and Ko/G collapses to ~0.06
    with G1 != G2 (the 60-degree bonds then slide in the rough sense, measured in
    examples/c30_drag_investigation.py; docs/validation.md, "Drag: the frame of the
    rotational drag").  Pins that documented difference."""
    et = _drag_tensor("lab", modes=(2, 3))
    assert et.spinning
    assert et.Ko_over_G < 0.15
    assert et.moduli["G1"] - et.moduli["G2"] > 0.1


def test_cli_moduli_sense_reaches_the_model(tmp_path, capsys):
    """--sense velocity reaches the calculator, the JSON and the summary, and it changes
    the physics: the velocity rule caps some forces along the slip and Ko/G drops from
    0.414 to ~0.21 (docs/validation.md, 'Why Ko/G differs from 0.4')."""
    args = ["moduli", "--nx", "4", "--ny", "4", "--equilibrate", "100", "--relax", "10",
            "--average", "10", "--nsteps", "2", "--modes", "23", "--no-passive", "--quiet",
            "--no-figure", "--out", str(tmp_path), "--overwrite"]
    out = {}
    for sense in ("force", "velocity"):
        assert main(args + ["--sense", sense, "--json"]) == 0
        d = json.loads(capsys.readouterr().out)
        assert d["parameters"]["sense"] == sense
        out[sense] = d["Ko_over_G"]
    assert out["force"] == pytest.approx(0.414, rel=0.03)
    assert out["velocity"] < 0.7 * out["force"]
    assert main(args + ["--sense", "velocity"]) == 0
    assert "sense=velocity" in capsys.readouterr().out
