"""Numerical stability and blow-up handling (docs/performance.md, "Stability").

A blow-up must stop the run with a SimulationError naming the step and the particle(s);
the time-step thresholds of DrivenDynamics must sit below the measured stability limit;
Lees-Edwards wrapping must not change the peculiar momentum."""
import warnings

import numpy as np
import pytest

import chiralgran as cg
from chiralgran import defaults, theory
from chiralgran.dynamics import SimulationError
from probe import view

LAW = dict(kn=1.0, zeta_n=1.0, zeta_t=0.5, mu=1.0, eps=0.6)


def _peculiar_momentum(eng):
    L = eng.velocity_gradient(0)
    c = eng.vel - (eng.pos - eng.rref) @ L.T
    return (eng.mass[:, None] * c).sum(0)


def _lattice(kt=100.0, nx=8, ny=8, spacing=1.986, noise=0.0, seed=1, **kw):
    phi = np.pi / (np.sqrt(3) / 2 * spacing ** 2)
    atoms = cg.build.triangular_lattice(nx, ny, phi)
    if noise:
        rng = np.random.default_rng(seed)
        v = np.zeros((len(atoms), 3))
        v[:, :2] = rng.normal(0, noise, (len(atoms), 2))
        atoms.set_velocities(v)
    atoms.calc = cg.ChiralGranular(**dict(LAW, **kw), kt=kt, nthreads=1)
    return atoms


@pytest.mark.parametrize("scheme", ["verlet", "verlet-predicted"])
@pytest.mark.parametrize("zeta", [0.0, 0.1])
def test_peculiar_momentum_conserved_across_lees_edwards_wraps(scheme, zeta):
    """Discs that cross the sheared boundary are wrapped with the discrete streaming
    velocity of the integrator, so sum m (v - L r) stays at round-off (it drifted by
    ~1e-3 of sum m|v| when the analytic rate was used)."""
    rng = np.random.default_rng(2)
    atoms = cg.build.triangular_lattice(10, 10, 0.9)
    atoms.positions[:, :2] += rng.normal(0, 0.05, (100, 2))
    atoms.positions[:, 1] -= atoms.positions[:, 1].min() - 1e-3   # a row on the boundary
    atoms.positions[:, 0] -= atoms.positions[:, 0].min() - 1e-3
    v = np.zeros((100, 3))
    v[:, :2] = rng.normal(0, 0.05, (100, 2))
    v[:, :2] -= v[:, :2].mean(0)
    atoms.set_velocities(v)
    atoms.calc = cg.ChiralGranular(kt=10.0, eps=0.5, zeta=zeta, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, 0.02, drive=cg.OscillatoryShear(0.05, 3.0), scheme=scheme)
    eng = view(dyn)
    p0 = _peculiar_momentum(eng)
    dyn.run(3000)
    assert eng.nbuilds > 3            # wraps happened at the rebuilds
    p1 = _peculiar_momentum(eng)
    scale = (eng.mass * np.abs(eng.vel).sum(1)).sum()
    assert np.abs(p1 - p0).max() < 1e-12 * scale


@pytest.mark.parametrize("what", ["vel", "omega"])
def test_nonfinite_state_stops_with_step_and_particle(what):
    """A NaN velocity or spin (corrupted behind the dynamics' back) stops the next step
    with a SimulationError naming the step and a particle in contact with the bad one
    (a NaN spin used to run on with NaN angles: the guard only probed velocities)."""
    atoms = _lattice(kt=10.0)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0))
    dyn.run(20)
    eng = view(dyn)
    bad = eng.vel if what == "vel" else eng.omega
    if what == "vel":
        bad[7, 0] = np.nan
    else:
        bad[7] = np.nan
    eng.modify(**{what: bad})
    ii, jj, _, _, _, _, _ = eng.pairs()
    suspects = {7} | set(jj[ii == 7].tolist()) | set(ii[jj == 7].tolist())
    with pytest.raises(SimulationError, match=r"step 21: non-finite velocity or spin of "
                                              r"particle (\d+)") as exc:
        dyn.run(10)
    named = int(str(exc.value).split("particle ")[1].split(":")[0])
    assert named in suspects
    assert dyn.nsteps == 21


def test_nonfinite_spin_of_a_free_disc_is_caught():
    """A NaN spin on a disc without contacts does not reach any force or velocity; the
    guard probes the spins too, so the run stops at the next step naming the disc (it used
    to run on with NaN angles)."""
    atoms = cg.build.discs([[5.0, 5.0], [12.0, 12.0]], 1.0, (20.0, 20.0))
    atoms.calc = cg.ChiralGranular(**LAW, kt=10.0)
    dyn = cg.DrivenDynamics(atoms, 0.01)
    dyn.run(5)
    eng = view(dyn)
    w = eng.omega
    w[1] = np.nan
    eng.modify(omega=w)
    with pytest.raises(SimulationError, match=r"step 6: non-finite velocity or spin of "
                                              r"particle 1"):
        dyn.run(100)
    assert dyn.nsteps == 6


def test_overlap_beyond_limit_names_step_and_pair():
    atoms = cg.build.discs([[5.0, 10.0], [7.5, 10.0]], 1.0, (20.0, 20.0))
    v = np.zeros((2, 3))
    v[0, 0], v[1, 0] = 2.0, -2.0       # far too fast for kn = 1: deep overlap
    atoms.set_velocities(v)
    atoms.calc = cg.ChiralGranular(**LAW, kt=10.0, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, 0.01, max_overlap=0.5)
    with pytest.raises(SimulationError, match=r"step (\d+): overlap [\d.]+ between particles "
                                              r"0 and 1 exceeds 0.5 x the smaller radius"):
        dyn.run(1000)
    assert 0 < dyn.nsteps < 1000


@pytest.mark.parametrize("scheme", ["verlet", "verlet-predicted"])
def test_too_large_timestep_blows_up_and_is_caught(scheme):
    """3 x the measured limit (stiff sticky contacts): the run stops with a clear error
    long before the requested number of steps, instead of producing garbage."""
    atoms = _lattice(kt=100.0, noise=1e-4, mu=1e3)
    dyn = cg.DrivenDynamics(atoms, 0.2, drive=cg.OscillatoryShear(1e-3, 1.0), scheme=scheme,
                            check_timestep=False)
    with pytest.raises(SimulationError, match=r"step \d+: (overlap .* between particles \d+ "
                                              r"and \d+|non-finite velocity or spin of "
                                              r"particle \d+)"):
        dyn.run(5000)
    assert dyn.nsteps < 5000


@pytest.mark.parametrize("scheme", ["verlet", "verlet-predicted"])
@pytest.mark.parametrize("kt", [10.0, 100.0])
def test_largest_accepted_timestep_is_stable_on_dense_lattice(scheme, kt):
    """Just below the raise threshold (1.2 x the damped estimate) the densest packing
    (6 sticky contacts per disc) stays stable: the threshold is below the real limit."""
    est = theory.critical_timestep(1.0, kt, np.pi, 1.0, zeta_n=1.0, zeta_t=0.5)
    dt = 0.99 * defaults.TIMESTEP_RAISE_FACTOR * est
    atoms = _lattice(kt=kt, noise=1e-4, mu=1e3)
    with pytest.warns(cg.TimestepWarning, match="above half the stability estimate"):
        dyn = cg.DrivenDynamics(atoms, dt, drive=cg.OscillatoryShear(1e-3, 1.0),
                                scheme=scheme)
    dyn.run(3000)
    eng = view(dyn)
    L = eng.velocity_gradient(0)
    pec = eng.vel - (eng.pos - eng.rref) @ L.T
    assert np.isfinite(pec).all() and np.abs(pec).max() < 1e-3
    with pytest.raises(ValueError, match=r"exceeds the stability estimate [\d.]+ by more "
                                         r"than 1.2 x \(limit [\d.]+;.*kt=.*use dt <= [\d.]+"):
        cg.DrivenDynamics(_lattice(kt=kt), 1.02 * defaults.TIMESTEP_RAISE_FACTOR * est)


def _binary_energy_ratio(dt, kt, scheme):
    atoms = cg.build.discs([[10.0, 10.0], [12.3, 10.0]], 1.0, (30.0, 30.0))
    v = np.zeros((2, 3))
    v[0, :2] = [0.1, 0.1]
    atoms.set_velocities(v)
    atoms.calc = cg.ChiralGranular(**dict(LAW, mu=1e3), kt=kt, nthreads=1)
    ke0 = atoms.get_kinetic_energy()
    dyn = cg.DrivenDynamics(atoms, dt, scheme=scheme, check_timestep=False)
    try:
        dyn.run(int(np.ceil(30.0 / dt)))
    except SimulationError:
        return np.inf
    e = view(dyn)
    ke = 0.5 * (e.mass * (e.vel ** 2).sum(1)).sum() + 0.5 * (e.inertia * e.omega ** 2).sum()
    return ke / ke0


@pytest.mark.parametrize("scheme", ["verlet", "verlet-predicted"])
def test_estimate_is_tight_for_a_binary_contact(scheme):
    """For one contact the Gershgorin bound is exact: with coordination=1 the damped
    estimate is within ~10 % of the real limit (a dissipative collision gains energy
    above it)."""
    kt = 100.0
    est = theory.critical_timestep(1.0, kt, np.pi, 1.0, coordination=1, zeta_n=1.0,
                                   zeta_t=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert _binary_energy_ratio(0.9 * est, kt, scheme) < 1.0
        assert _binary_energy_ratio(1.15 * est, kt, scheme) > 1.0


def test_critical_timestep_reduces_to_undamped_bound():
    assert theory.critical_timestep(1.0, 10.0, np.pi, 1.0) == pytest.approx(
        2.0 / np.sqrt(12 * 31 / np.pi))
    assert theory.critical_timestep(1.0, 10.0, np.pi, 1.0, zeta_n=1.0, zeta_t=0.5) < \
        theory.critical_timestep(1.0, 10.0, np.pi, 1.0)


def _refused_and_blows_up(scene, scheme, drive, match):
    """dt = 0.01 is refused by the timestep check, and without the check the run really
    blows up."""
    with pytest.raises(ValueError, match=match):
        cg.DrivenDynamics(_lattice(**scene), 0.01, drive=drive, scheme=scheme)
    dyn = cg.DrivenDynamics(_lattice(**scene), 0.01, drive=drive, scheme=scheme,
                            check_timestep=False)
    with pytest.raises(SimulationError, match="non-finite"):
        dyn.run(3000)


@pytest.mark.parametrize("scheme", ["verlet", "verlet-predicted"])
def test_rotational_drag_enters_the_timestep_check(scheme):
    """A strong rotational drag is integrated explicitly, stable for dt < ~2 I / zeta_r
    (verlet) or ~I / zeta_r (verlet-predicted).  The estimate includes it: zeta_r = 1000 at
    dt = 0.01 (3.2 x the verlet estimate) is refused, and without the check it really
    blows up; zeta_r = 300 (1.0 x) only warns and runs with verlet, and is refused (2 x)
    and blows up with verlet-predicted."""
    drive = cg.OscillatoryShear(1e-3, 1.0)
    bad = dict(kt=10.0, nx=4, ny=4, noise=1e-4, eps=0.6, zeta_r=1000.0)
    _refused_and_blows_up(bad, scheme, drive, r"exceeds the stability estimate .*zeta_r=1000")
    mid = dict(bad, zeta_r=300.0)
    if scheme == "verlet":
        with pytest.warns(cg.TimestepWarning, match="above half the stability estimate"):
            dyn = cg.DrivenDynamics(_lattice(**mid), 0.01, drive=drive, scheme=scheme)
        dyn.run(3000)
        assert np.isfinite(view(dyn).omega).all() and np.abs(view(dyn).omega).max() < 0.1
    else:
        # the predicted drag velocity halves the explicit-drag limit (theory docstring)
        _refused_and_blows_up(mid, scheme, drive, r"exceeds the stability estimate")
    # the SM's drag scene (zeta = zeta_r = 100, dt = 0.01) is well inside the estimate
    with warnings.catch_warnings():
        warnings.simplefilter("error", cg.TimestepWarning)
        cg.DrivenDynamics(_lattice(**dict(bad, zeta=100.0, zeta_r=100.0)), 0.01, drive=drive)


@pytest.mark.parametrize("scheme, k", [("verlet", 1.0), ("verlet-predicted", 2.0)])
@pytest.mark.parametrize("gamma", [0.1, 1.0, 10.0, 50.0])
def test_damped_oscillator_limit_of_each_scheme(scheme, k, gamma):
    """The closed form behind critical_timestep: the damped oscillator x'' = -w^2 x -
    gamma x', integrated as the engine does (the damping at the half-step velocity, or at
    the predicted one v + (dt/2) a), is stable exactly below (2/w)(sqrt(1 + xi^2) - xi)
    with xi = k gamma / (2 w), k = 1 (verlet) and 2 (verlet-predicted); and
    critical_timestep gives that limit for one spring (z = 1, 2 kn / m = w^2) with a
    substrate drag gamma."""
    w = 1.0

    def grows(dt):
        x, v = 1.0, 0.0
        f = -w * w * x - gamma * v
        for _ in range(3000):
            u = v + 0.5 * dt * f
            x = x + dt * u
            f = -w * w * x - gamma * (u + 0.5 * dt * f if k == 2.0 else u)
            v = u + 0.5 * dt * f
        return abs(x) + abs(v) > 10.0

    xi = k * gamma / (2 * w)
    lim = 2 / w * (np.sqrt(1 + xi * xi) - xi)
    assert not grows(0.99 * lim) and grows(1.01 * lim)
    est = theory.critical_timestep(0.5, 0.0, 1.0, 1.0, coordination=1, zeta=gamma,
                                   scheme=scheme)
    assert est == pytest.approx(lim, rel=1e-12)
