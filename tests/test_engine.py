"""Engine invariants: conservation laws, symmetries, and two code paths that must agree."""
import numpy as np
import pytest
from ase.optimize import FIRE

import chiralgran as cg
from chiralgran.observe import StressAverage, slab_regions
from conftest import PAPER, driven_lattice
from probe import view


def random_packing(rng, n=60, L=(24.0, 20.0), tilt=0.0, radii=(1.0, 1.4), speed=0.05):
    pos = rng.uniform(0, 1, (n, 2)) * L
    r = rng.choice(radii, n)
    cell = np.array([[L[0], 0.0], [tilt * L[0], L[1]]])
    atoms = cg.build.discs(pos, r, cell)
    # soften the worst overlaps so the configuration is a valid packing
    atoms.calc = cg.ChiralGranular(mu=0.0, zeta_n=0.0)
    FIRE(atoms, logfile=None).run(fmax=1e-3, steps=200)
    atoms.set_velocities(np.column_stack([rng.normal(0, speed, (n, 2)), np.zeros(n)]))
    atoms.arrays["angular_velocities"][:] = rng.normal(0, speed, n)
    return atoms


# ---------------------------------------------------------------- conservation laws
def test_momentum_conserved_without_drive_and_drag(rng):
    atoms = random_packing(rng, n=80, speed=0.2)
    atoms.calc = cg.ChiralGranular(**PAPER, eps=0.5)
    p0 = atoms.get_momenta().sum(0)
    dyn = cg.DrivenDynamics(atoms, 0.01)
    dyn.run(2000)
    _, _, _, _, st, _, _ = dyn.pair_history()
    assert (st > 0).sum() > 20, "the test needs many contacts"
    p1 = atoms.get_momenta().sum(0)
    # momentum: each pair force is applied with opposite signs; only round-off remains
    assert np.allclose(p1, p0, atol=1e-12 * np.abs(atoms.get_momenta()).sum())


def test_newton_third_law_pairwise(rng):
    """Every contact force acts with opposite signs on its two discs (the net force is
    zero), and the torques balance the moments of the pair forces, sum_i tau_i +
    sum_pairs r_ij x f_ij = 0, which holds only for the lever arms a_i + a_j = d of the SM
    torque formula.  Checked on the forces of a dynamics step (contacts recorded)."""
    atoms = random_packing(rng, n=60)
    atoms.calc = cg.ChiralGranular(**PAPER, eps=0.6)
    dyn = cg.DrivenDynamics(atoms, 0.01)
    dyn.record_contacts(True)
    dyn.run(50)
    f = atoms.get_forces()
    tau = atoms.calc.get_torques()
    assert np.abs(f.sum(0)).max() < 1e-14 * np.abs(f).sum()
    c = dyn.contacts(source="step")
    assert len(c.i) > 10 and np.abs(c.ft).max() > 1e-4     # frictional contacts
    scattered = np.zeros((len(atoms), 2))
    np.add.at(scattered, c.i, c.force)
    np.add.at(scattered, c.j, -c.force)
    np.testing.assert_allclose(scattered, f[:, :2], rtol=0, atol=1e-14)
    moment = (c.rij[:, 0] * c.force[:, 1] - c.rij[:, 1] * c.force[:, 0]).sum()
    assert abs(moment) > 1e-4                              # not trivially zero
    assert abs(tau.sum() + moment) < 1e-13 * np.abs(tau).sum()


def _total_energy(atoms):
    ke = atoms.get_kinetic_energy()
    I = 0.5 * atoms.get_masses() * atoms.arrays["radii"] ** 2
    ke_rot = 0.5 * (I * atoms.arrays["angular_velocities"] ** 2).sum()
    return ke + ke_rot + atoms.get_potential_energy()


@pytest.mark.parametrize("scheme", ["verlet", "verlet-predicted"])
def test_energy_conservation_second_order(scheme):
    """zeta_n = zeta_t = 0, mu huge (no sliding), contacts that never open (an opening
    contact erases its spring energy kt s^2/2 by the model's definition): the energy
    error is bounded and O(dt^2)."""
    errs = []
    for dt in (0.04, 0.02):
        atoms = cg.build.triangular_lattice(6, 6, 0.95)
        rng = np.random.default_rng(3)
        atoms.positions[:, :2] += rng.normal(0, 0.005, (36, 2))
        atoms.set_velocities(np.column_stack([rng.normal(0, 0.005, (36, 2)), np.zeros(36)]))
        atoms.arrays["angular_velocities"][:] = rng.normal(0, 0.01, 36)
        atoms.calc = cg.ChiralGranular(kn=1.0, kt=2.0, zeta_n=0.0, zeta_t=0.0, mu=1e6, eps=0.3)
        dyn = cg.DrivenDynamics(atoms, dt, scheme=scheme)
        e0 = _total_energy(atoms)
        es, ncontacts = [], []

        def obs():
            es.append(_total_energy(atoms))
            ncontacts.append((dyn.pair_history()[4] > 0).sum())

        dyn.attach(obs, interval=int(0.5 / dt))
        dyn.run(int(200 / dt))
        st = dyn.pair_history()[4]
        assert not np.any(st >= 2), "no contact may slide in this test"
        assert min(ncontacts[1:]) == max(ncontacts[1:]) == 108, "no contact may open"
        errs.append(np.max(np.abs(np.array(es) - e0)) / e0)
    order = np.log2(errs[0] / errs[1])
    assert errs[1] < 1e-3
    assert 1.6 < order < 2.4, (errs, order)


# ---------------------------------------------------------------- two code paths
def test_rebuild_every_step_matches_skin(rng):
    """A list rebuilt every step (skin 0.05) and one rebuilt by the skin criterion (skin
    0.3) give the same trajectory: the same positions up to lattice vectors (wrapping at
    rebuilds), spins and velocities, to round-off."""
    atoms = random_packing(rng, n=60, tilt=0.2, speed=0.1)
    results = []
    for rebuild in (0, 1):
        a = atoms.copy()
        a.calc = cg.ChiralGranular(**PAPER, eps=0.6, skin=0.3 if rebuild == 0 else 0.05)
        dyn = cg.DrivenDynamics(a, 0.01, drive=cg.OscillatoryShear(0.02, 1.0))
        view(dyn).set_integrator(0.01, False, dyn.max_overlap, rebuild)
        f0 = a.get_forces().copy()
        dyn.run(100)
        results.append((f0, a.get_positions(wrap=False).copy(), view(dyn).nbuilds,
                        a.arrays["angles"].copy(), a.get_velocities(), a.cell.array.copy()))
    (f0a, pa, na, tha, va, ca), (f0b, pb, nb, thb, vb, cb) = results
    assert nb >= 100 > na
    np.testing.assert_allclose(f0a, f0b, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ca, cb, rtol=0, atol=1e-12)   # the same cell at the end
    d = cg.Cell(ca[:2, :2].T).minimum_image(pa[:, :2] - pb[:, :2])
    assert np.abs(d).max() < 1e-10
    assert np.abs(pa - atoms.positions).max() > 0.3          # the discs did move
    assert np.abs(tha - thb).max() < 1e-10
    assert np.abs(va - vb).max() < 1e-10


def test_chunked_run_is_bit_identical():
    a1, d1 = driven_lattice(nx=8, ny=8)
    a2, d2 = driven_lattice(nx=8, ny=8)
    calls = []
    d2.attach(lambda: calls.append(d2.nsteps), interval=37)
    d1.run(500)
    d2.run(200)
    d2.run(300)
    assert calls == [0] + [37 * k for k in range(1, 14)]
    assert np.array_equal(a1.positions, a2.positions)
    assert np.array_equal(a1.arrays["angles"], a2.arrays["angles"])
    assert np.array_equal(a1.get_forces(), a2.get_forces())


def test_cell_minimum_image_matches_engine(rng):
    atoms = random_packing(rng, n=50, tilt=0.4)
    atoms.calc = cg.ChiralGranular(**PAPER)
    atoms.get_forces()
    eng = view(atoms.calc._engine)
    ii, jj, kk, *_ = eng.pairs()
    H = eng.cell()[0]
    cell = cg.Cell(H)
    kk = kk.astype(int)
    k = np.column_stack([kk // 3 - 1, kk % 3 - 1])
    r_engine = eng.pos[ii] - eng.pos[jj] - k @ H.T
    r_cell = cell.minimum_image(eng.pos[ii] - eng.pos[jj])
    np.testing.assert_allclose(r_engine, r_cell, atol=1e-12)


def test_all_contacts_found_against_brute_force(rng):
    atoms = random_packing(rng, n=70, tilt=0.45)
    atoms.calc = cg.ChiralGranular(**PAPER)
    atoms.get_forces()
    eng = view(atoms.calc._engine)
    cell = cg.Cell(eng.cell()[0])
    R = eng.radius
    i, j = np.triu_indices(len(R), 1)
    d = np.linalg.norm(cell.minimum_image(eng.pos[i] - eng.pos[j]), axis=1)
    brute = set(zip(i[d < R[i] + R[j] + eng.skin], j[d < R[i] + R[j] + eng.skin]))
    ii, jj, *_ = eng.pairs()
    assert set(zip(ii, jj)) == brute


# ---------------------------------------------------------------- Lees-Edwards
def test_pair_across_boundary_equals_pair_inside():
    L = 20.0
    out = []
    for shift in (0.0, 1.0):   # second pair straddles the y boundary of a tilted cell
        tilt = 3.0
        cell = np.array([[L, 0.0], [tilt, L]])
        y1 = 10.0 + shift * 9.6
        p = np.array([[5.0, y1], [5.7, y1 + 1.8]])
        if shift:
            p[1] -= [tilt, L]          # the image of disc 1 below the boundary
        atoms = cg.build.discs(p, 1.0, cell)
        atoms.set_velocities([[0.01, -0.02, 0], [-0.03, 0.01, 0]])
        atoms.arrays["angular_velocities"][:] = [0.05, -0.02]
        atoms.calc = cg.ChiralGranular(**PAPER, eps=0.4)
        dyn = cg.DrivenDynamics(atoms, 0.01)
        dyn.run(30)
        out.append((atoms.get_forces(), atoms.calc.get_torques(), atoms.get_velocities()))
    for a, b in zip(out[0], out[1]):
        np.testing.assert_allclose(a, b, atol=1e-12)
    assert np.abs(out[0][0]).max() > 1e-4


@pytest.mark.parametrize("scheme", ["verlet", "verlet-predicted"])
def test_frictionless_lattice_stays_affine_under_oscillatory_shear(scheme):
    """The integrator moves the affine state exactly with the cell (discrete SLLOD rates),
    so a perfect lattice sees no force at all, whatever the amplitude."""
    atoms = cg.build.triangular_lattice(8, 8, 0.92)
    atoms.calc = cg.ChiralGranular(**dict(PAPER, mu=0.0))
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.OscillatoryShear(0.02, 1.0), scheme=scheme)
    X = atoms.positions[:, :2].copy()
    rref = view(dyn).rref
    worst = fmax = 0.0
    for _ in range(20):
        dyn.run(37)
        affine = rref + (X - rref) @ dyn.drive(dyn.time).T
        d = cg.Cell.from_atoms(atoms).minimum_image(atoms.positions[:, :2] - affine)
        worst = max(worst, np.abs(d).max())
        fmax = max(fmax, np.abs(atoms.get_forces()).max())
    assert worst < 1e-12
    assert fmax < 1e-12
    # the drive did shear the contacts: the normal dashpots were active
    assert np.abs(atoms.get_stress()[5]) > 1e-4

# ---------------------------------------------------------------- chirality
def _spin(eps, periods=300, warm=300, nx=8):
    atoms, dyn = driven_lattice(eps=eps, nx=nx, ny=nx)
    dyn.run(int(warm / 0.01))
    th0 = atoms.arrays["angles"].copy()
    dyn.run(int(periods / 0.01))
    return (atoms.arrays["angles"] - th0) / periods


def test_spin_reverses_with_eps():
    sp, sm = _spin(0.6), _spin(-0.6)
    assert sp.mean() < 0, "eps > 0 must spin clockwise (paper convention)"
    assert sm.mean() > 0
    np.testing.assert_allclose(sp.mean(), -sm.mean(), rtol=1e-6)


def test_no_spin_without_chirality():
    s0 = _spin(0.0, periods=200, warm=100)
    sp = _spin(0.6, periods=200, warm=100)
    assert abs(s0.mean()) < 1e-3 * abs(sp.mean())


# ---------------------------------------------------------------- ASE interface
def test_check_state_sees_spins_and_velocities():
    atoms = cg.build.triangular_lattice(6, 6, 0.92)
    atoms.calc = cg.ChiralGranular(**PAPER, eps=0.6)
    f0 = atoms.get_forces().copy()
    atoms.arrays["angular_velocities"][0] = 0.3
    f1 = atoms.get_forces()
    assert not np.allclose(f0, f1)
    atoms.set_velocities(np.zeros((36, 3)) + [0.0, 0.01, 0.0] * (np.arange(36)[:, None] % 2))
    assert not np.allclose(f1, atoms.get_forces())


def test_get_forces_does_not_advance_history():
    atoms, dyn = driven_lattice()
    dyn.run(250)
    h0 = dyn.pair_history()[3].copy()
    for _ in range(3):
        atoms.get_forces()
        atoms.get_stress()
    atoms.positions[3, 0] += 1e-4     # forces a recomputation
    atoms.get_forces()
    assert np.array_equal(h0, dyn.pair_history()[3])


def test_frictionless_forces_are_minus_energy_gradient(rng):
    atoms = random_packing(rng, n=40)
    atoms.set_velocities(np.zeros((40, 3)))
    atoms.calc = cg.ChiralGranular(kn=1.0, mu=0.0, zeta_n=0.0)
    f = atoms.get_forces()
    h = 1e-6
    for i in (0, 7, 21):
        for a in (0, 1):
            ap, am = atoms.copy(), atoms.copy()
            ap.calc = am.calc = cg.ChiralGranular(kn=1.0, mu=0.0, zeta_n=0.0)
            ap.positions[i, a] += h
            ep = ap.get_potential_energy()
            am.calc = cg.ChiralGranular(kn=1.0, mu=0.0, zeta_n=0.0)
            am.positions[i, a] -= h
            em = am.get_potential_energy()
            assert abs(-(ep - em) / (2 * h) - f[i, a]) < 1e-7


def test_fire_relaxes_frictionless_packing(rng):
    pos = rng.uniform(0, 1, (50, 2)) * [15, 15]
    atoms = cg.build.discs(pos, rng.choice([1.0, 1.4], 50), (15.0, 15.0))
    atoms.calc = cg.ChiralGranular(mu=0.0)
    FIRE(atoms, logfile=None).run(fmax=1e-6, steps=5000)
    assert np.abs(atoms.get_forces()).max() < 1e-6


def test_stress_sign_and_symmetry():
    atoms = cg.build.triangular_lattice(6, 6, 0.92)
    atoms.calc = cg.ChiralGranular(**PAPER)
    s = atoms.get_stress()
    full = atoms.calc.get_stress_full()
    assert s[0] < 0 and s[1] < 0, "compressed lattice: negative stress"
    np.testing.assert_allclose(s[0], s[1], rtol=1e-10)
    np.testing.assert_allclose(full, full.T, atol=1e-15)
    # closed form for the static lattice: sigma = -(1/A) sum_bonds kn delta d n n
    a = cg.build.lattice_spacing(0.92)
    delta = 2 - a
    area = atoms.get_volume()
    expected = -(36 * 3) * delta * a * 0.5 / area
    np.testing.assert_allclose(s[0], expected, rtol=1e-10)


# ---------------------------------------------------------------- drives
def test_steady_shear_past_box_flips():
    atoms = cg.build.triangular_lattice(10, 10, 0.92)
    atoms.calc = cg.ChiralGranular(**dict(PAPER, kt=10.0), eps=0.5)
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.SteadyShear(rate=0.05))
    p0 = atoms.get_momenta().sum(0)
    tilts = []
    dyn.attach(lambda: tilts.append(cg.Cell.from_atoms(atoms).tilt), interval=50)
    dyn.run(4000)   # total strain 2 -> at least two flips
    assert max(abs(t) for t in tilts) <= 0.5 + 1e-9
    assert np.any(np.diff(tilts) < -0.5), "box flip expected"
    assert np.isfinite(atoms.positions).all()
    np.testing.assert_allclose(atoms.get_momenta().sum(0), p0, atol=1e-9)


def test_boundary_shear_walls_follow_prescription():
    atoms = cg.build.triangular_lattice(8, 10, 0.92)
    atoms.pbc = (True, False, False)
    atoms.calc = cg.ChiralGranular(**PAPER, eps=0.6)
    drive = cg.BoundaryShear(amplitude=1e-2, period=1.0)
    walls = drive.wall_mask(atoms)
    assert walls.sum() == 16
    X = atoms.positions[:, :2].copy()
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=drive)
    rref = view(dyn).rref
    dyn.run(123)
    t = dyn.time
    expect = X[walls].copy()
    expect[:, 0] += (X[walls, 1] - rref[1]) * 1e-2 * np.sin(2 * np.pi * t)
    np.testing.assert_allclose(atoms.positions[walls, :2], expect, atol=1e-12)
    assert np.all(atoms.arrays["angular_velocities"][walls] == 0)
    assert np.abs(atoms.positions[~walls, :2] - X[~walls]).max() > 1e-6


def test_boundary_shear_rejects_periodic_y():
    atoms = cg.build.triangular_lattice(6, 6, 0.92)
    atoms.calc = cg.ChiralGranular(**PAPER)
    with pytest.raises(ValueError, match="not periodic in y"):
        cg.DrivenDynamics(atoms, 0.01, drive=cg.BoundaryShear())


def test_step_strain_keeps_history_and_maps_positions():
    atoms, dyn = driven_lattice()
    dyn.run(300)
    ii, jj, kk, s0, st0, _, _ = dyn.pair_history()
    H0 = np.asarray(atoms.cell)[:2, :2].T.copy()
    X = atoms.positions[:, :2].copy()
    F = dyn.apply_strain(3, 1e-4)
    np.testing.assert_allclose(np.asarray(atoms.cell)[:2, :2].T, F @ H0, atol=1e-13)
    rref = view(dyn).rref
    np.testing.assert_allclose(atoms.positions[:, :2], rref + (X - rref) @ F.T, atol=1e-12)
    ii2, jj2, kk2, s1, st1, _, _ = dyn.pair_history()
    assert np.array_equal(s0, s1) and np.array_equal(st0, st1)
    dyn.run(100)   # runs on from the strained state


def test_point_load_accelerates_free_disc():
    atoms = cg.build.discs([[5.0, 5.0]], 1.0, (20.0, 20.0))
    atoms.calc = cg.ChiralGranular(**PAPER)
    load = cg.PointLoad([0], force=(0.2, -0.1), torque=0.05)
    dyn = cg.DrivenDynamics(atoms, 0.01, loads=[load])
    dyn.run(100)
    m = np.pi
    np.testing.assert_allclose(atoms.get_velocities()[0, :2], np.array([0.2, -0.1]) / m, rtol=1e-12)
    np.testing.assert_allclose(atoms.arrays["angular_velocities"][0], 0.05 / (m / 2), rtol=1e-12)


def test_region_stress_sums_to_total():
    """Sub-region IK stress: each contact gives half to the region of each of its discs,
    so slabs that tile the system add up to the whole-cell stress (time-accumulated too)."""
    atoms, dyn = driven_lattice(nx=8, ny=8)
    y = atoms.positions[:, 1]
    region = np.minimum((y / y.max() * 4).astype(int), 3)
    avg = StressAverage(dyn, regions=region).start()
    dyn.run(150)
    avg.compute()
    share = np.bincount(region) / len(atoms)
    np.testing.assert_allclose((avg.region_mean * share[:, None, None]).sum(0), avg.mean,
                               rtol=1e-12, atol=1e-16)
    assert avg.time == pytest.approx(1.5)
    assert np.all(np.abs(avg.region_mean[:, 0, 0]) > 0.1 * np.abs(avg.mean[0, 0]))


def test_stress_observers_coexist():
    """Two StressAverage objects on one dynamics have their own accumulators: one over 3.0
    time units and one over the last 1.0 report their own windows and means (before the
    engine split they shared one accumulator, and the first reported 1.0)."""
    atoms, dyn = driven_lattice(nx=8, ny=8, eps=0.6, kt=10.0)
    dyn.run(100)
    long = StressAverage(dyn).start()
    dyn.run(200)
    short = StressAverage(dyn, regions=slab_regions(atoms, 2)).start()
    dyn.run(100)
    long.compute()
    short.compute()
    assert long.time == pytest.approx(3.0) and short.time == pytest.approx(1.0)
    # the long window is the time-weighted mean of its parts: check it with a third
    # observer over the first 2.0 of a replay
    a2, d2 = driven_lattice(nx=8, ny=8, eps=0.6, kt=10.0)
    d2.run(100)
    first = StressAverage(d2).start()
    d2.run(200)
    first.compute()
    np.testing.assert_allclose(long.mean, (2.0 * first.mean + 1.0 * short.mean) / 3.0,
                               rtol=1e-10, atol=1e-16)
    assert not np.allclose(first.mean, short.mean, rtol=1e-6)   # the windows differ
    # the region observer saw the same cell stress as a cell-only one would
    np.testing.assert_allclose(short.region_mean.mean(0), short.mean, rtol=1e-9)


def test_stress_average_of_slabs_equals_cell_for_uniform_drive():
    """A perfect lattice under uniform SLLOD shear is homogeneous: every slab has the cell's
    time-averaged stress, and the cell average equals the mean of per-step stresses."""
    atoms, dyn = driven_lattice(nx=8, ny=8)
    dyn.run(200)
    avg = StressAverage(dyn, regions=slab_regions(atoms, 4)).start()
    samples = []
    area = atoms.get_volume()
    dyn.record_contacts(True)
    dyn.attach(lambda: samples.append(_step_stress(dyn, area)), interval=1)
    dyn.run(100)
    avg.compute()
    np.testing.assert_allclose(avg.region_mean, np.broadcast_to(avg.mean, (4, 2, 2)),
                               rtol=1e-9, atol=1e-13)
    # the per-step stresses of the dynamics (one observer call per step, from the pair
    # forces of each step) average to the same (the cell area is constant under simple
    # shear)
    assert len(samples) == 100
    np.testing.assert_allclose(np.mean(samples, axis=0), avg.mean, rtol=1e-12)
    assert avg.mean[0, 0] < 0 and avg.components.shape == (4,)


def _step_stress(dyn, area):
    """IK stress of the last step from its recorded pair forces."""
    c = dyn.contacts(source="step")
    return -np.einsum("ma,mb->ab", c.force, c.rij) / area


@pytest.mark.parametrize("frame, spin", [("flow", -0.5), ("lab", 0.0)])
def test_rotational_drag_frame_free_disc_in_shear_flow(frame, spin):
    """A free disc in SLLOD steady shear u_x = rate * y with rotational drag relaxes to
    omega = -rate / 2 (it co-rotates with the medium, the Jeffery result for a disc) in the
    flow frame and to omega = 0 in the lab frame, with relaxation time I / zeta_r."""
    rate, zeta_r = 0.02, 2.0
    atoms = cg.build.discs([[5.0, 7.0]], 1.0, (20.0, 20.0))
    atoms.calc = cg.ChiralGranular(**PAPER, zeta_r=zeta_r, rotational_drag=frame)
    atoms.arrays["angular_velocities"][:] = 0.03
    dyn = cg.DrivenDynamics(atoms, 0.01, drive=cg.SteadyShear(rate=rate))
    inertia = np.pi / 2
    dyn.run(int(round(20 * inertia / zeta_r / 0.01)))   # 20 relaxation times
    w = atoms.arrays["angular_velocities"][0]
    np.testing.assert_allclose(w, spin * rate, atol=1e-8 * rate)


def test_calc_set_between_runs_recomputes_the_forces():
    """Changing a parameter between two runs takes effect from the first half kick: the
    next step uses F_n of the new parameters (here kn, frictionless so that a fresh
    calculator on a copy gives F_n exactly), v_{n+1} = v_n + dt/2 (F_n + F_{n+1}) / m."""
    rng = np.random.default_rng(3)
    atoms = cg.build.triangular_lattice(6, 6, 0.95)
    atoms.positions[:, :2] += rng.normal(0, 0.02, (len(atoms), 2))
    atoms.calc = cg.ChiralGranular(kn=1.0, mu=0.0, zeta_n=0.3)
    dyn = cg.DrivenDynamics(atoms, 0.01)
    dyn.run(30)
    atoms.calc.set(kn=2.5)
    probe = atoms.copy()
    probe.calc = cg.ChiralGranular(kn=2.5, mu=0.0, zeta_n=0.3)
    f_new = probe.get_forces()[:, :2]
    eng = view(dyn)
    assert np.abs(f_new - eng.forces).max() > 1e-3     # the parameters matter
    v0 = eng.vel.copy()
    dyn.run(1)
    expect = v0 + 0.5 * 0.01 * (f_new + eng.forces) / eng.mass[:, None]
    np.testing.assert_allclose(eng.vel, expect, rtol=0, atol=1e-14)


def test_contacts_of_a_driven_lattice_do_not_perturb_the_run():
    """DrivenDynamics.contacts(): 6 contacts per disc in the phi = 0.92 lattice, and the
    trajectory is bit-identical with and without the call (zeta > 0: one-body buffer)."""
    def make():
        a = cg.build.lattice_scene(4, 4, eps=0.6, zeta=0.5)
        return a, cg.DrivenDynamics(a, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0))
    a1, d1 = make()
    a2, d2 = make()
    d1.run(150)
    d2.run(150)
    c = d2.contacts()
    assert len(c.i) == 3 * len(a2) and np.all(c.i < c.j)
    assert np.all(np.abs(c.ft) <= 1.6 * np.abs(c.fn) + 1e-15)     # mu (1 + eps) cap
    d1.run(50)
    d2.run(50)
    assert np.array_equal(a1.positions, a2.positions)
    assert np.array_equal(a1.get_momenta(), a2.get_momenta())
    assert np.array_equal(a1.arrays["angular_velocities"], a2.arrays["angular_velocities"])


def test_contact_forces_sum_to_the_calculator_forces():
    """Frictionless disordered packing at rest, contacts across the periodic boundary: the
    per-contact forces scattered onto the discs are the calculator's forces."""
    rng = np.random.default_rng(3)
    a = cg.build.triangular_lattice(6, 6, 0.95)
    a.positions[:, :2] += rng.normal(scale=0.05, size=(len(a), 2))
    a.calc = cg.ChiralGranular(mu=0.0)
    ref = a.copy()
    ref.calc = cg.ChiralGranular(mu=0.0)
    dyn = cg.DrivenDynamics(a, 0.01)
    c = dyn.contacts()
    f = np.zeros((len(a), 2))
    np.add.at(f, c.i, c.force)
    np.add.at(f, c.j, -c.force)
    assert np.any(c.image != 4)                   # some contacts cross the boundary
    assert np.allclose(f, ref.get_forces()[:, :2], rtol=0, atol=1e-13)
    assert np.abs(f).max() > 1e-3
    assert np.allclose(c.fn, 1.0 * (2.0 - np.linalg.norm(c.rij, axis=1)), atol=1e-13)


@pytest.mark.parametrize("nthreads", [1, 2])
def test_evaluate_changes_no_buffer(nthreads):
    """Evaluations never change the engine: every array it owns (state, integrator
    buffers, thread buffers, predicted velocities, the list with history and recorded pair
    forces) hashes the same before and after get_stress, get_potential_energy,
    get_stress_full, contacts(), the measurement's contact statistics and a raw
    Engine.evaluate with pair output; and the next step is the same as without them
    (zeta > 0 and a SLLOD drive: one-body forces depend on the velocities)."""
    import hashlib

    def digest(eng):
        h = hashlib.sha256()
        for k, v in sorted(eng._buffers().items()):
            h.update(k.encode())
            h.update(np.ascontiguousarray(v).tobytes())
        return h.hexdigest()

    def make():
        a = cg.build.lattice_scene(6, 6, eps=0.6, zeta=0.5, zeta_r=0.3, nthreads=nthreads)
        d = cg.DrivenDynamics(a, 0.01, drive=cg.OscillatoryShear(1e-3, 1.0),
                              scheme="verlet-predicted",
                              loads=[cg.PointLoad([2], force=(1e-4, 0.0))])
        d.record_contacts(True)
        d.run(237)
        return a, d
    a1, d1 = make()
    a2, d2 = make()
    before = digest(d2._engine)
    a2.get_stress()
    a2.get_potential_energy()
    a2.calc.get_stress_full()
    d2.contacts()
    d2.contacts(source="step")
    cg.measure.contact_statistics(d2)
    view(d2).evaluation(pairs=True)
    assert digest(d2._engine) == before
    d1.run(50)
    d2.run(50)
    assert digest(d1._engine) == digest(d2._engine)


def test_cell_wrap_and_box_flip_are_the_engines():
    """Cell.wrap and Cell.reduced are the compiled code of the engine: positions outside a
    tilted cell wrapped by a list rebuild equal Cell.wrap of them bit for bit, and a cell
    tilted past half a box length is flipped to Cell.reduced()."""
    rng = np.random.default_rng(8)
    H = np.array([[20.0, 14.0], [0.0, 18.0]])               # tilt 0.7: a flip is due
    pos = rng.uniform(-0.5, 1.5, (30, 2)) @ H.T              # many outside the cell
    atoms = cg.build.discs(pos, 0.5, H.T)
    atoms.calc = cg.ChiralGranular(**PAPER)
    cell = cg.Cell.from_atoms(atoms)
    red, m = cell.reduced()
    assert m == 1 and abs(red.tilt) <= 0.5
    eng = view(atoms.calc._engine_for(atoms))
    eng.rebuild_list()
    np.testing.assert_array_equal(eng.cell()[0], red.matrix)
    np.testing.assert_array_equal(eng.pos, red.wrap(pos))
    f = red.fractional(eng.pos)
    assert np.all((f >= 0) & (f < 1))
    assert np.abs(red.wrap(pos) - pos).max() > 1.0           # something was wrapped
    np.testing.assert_allclose(cell.widths, [20.0 * 18.0 / np.hypot(14.0, 18.0), 18.0])


def test_set_loads_on_a_running_dynamics():
    """Loads switched on between runs act from the next step: a free disc then accelerates
    as F/m, exactly as with the load given at construction."""
    def free(loads_at_start):
        atoms = cg.build.discs([[5.0, 5.0]], 1.0, (20.0, 20.0))
        atoms.calc = cg.ChiralGranular(**PAPER)
        load = [cg.PointLoad([0], force=(0.2, -0.1), torque=0.05)]
        dyn = cg.DrivenDynamics(atoms, 0.01, loads=load if loads_at_start else None)
        if not loads_at_start:
            dyn.run(0)
            dyn.set_loads(load)
        dyn.run(100)
        return atoms.get_velocities()[0, :2].copy(), atoms.arrays["angular_velocities"][0]
    a, b = free(True), free(False)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] and a[1] == pytest.approx(0.05 / (np.pi / 2), rel=1e-12)


@pytest.mark.parametrize("edit", ["none", "position", "momentum", "angle", "spin", "radius", "cell",
                                  "tiny_position"])
def test_in_place_edits_between_runs_reach_the_engine(edit):
    """Whatever a user changes in ``atoms`` between two runs (in place, by any amount, down
    to one ulp) is committed before the next step: the run continues from the edited state,
    exactly as a fresh dynamics built on the edited atoms does (the exact-equality fast
    path of ``check_state`` must not hide a change)."""
    def edited(a):
        if edit == "position":
            a.positions[3, 0] += 0.01
        elif edit == "tiny_position":
            a.positions[3, 0] = np.nextafter(a.positions[3, 0], np.inf)
        elif edit == "momentum":
            m = a.get_momenta()
            m[3, 1] += 0.01
            a.set_momenta(m, apply_constraint=False)
        elif edit == "angle":
            a.arrays["angles"][3] += 0.5
        elif edit == "spin":
            a.arrays["angular_velocities"][3] += 0.01
        elif edit == "radius":
            a.arrays["radii"][3] *= 1.01
        elif edit == "cell":
            c = a.cell.array.copy()
            c[0, 0] *= 1.001
            a.set_cell(c, scale_atoms=False)

    atoms = cg.build.triangular_lattice(6, 6, 0.92)
    atoms.calc = cg.ChiralGranular(**PAPER)
    dyn = cg.DrivenDynamics(atoms, 0.01)
    dyn.run(20)
    edited(atoms)
    fresh = atoms.copy()
    fresh.calc = cg.ChiralGranular(**PAPER)
    # a new owner of the edited state: at rest and undriven the lattice has no tangential
    # history to lose (but round-off), so the two runs agree only if the edit was committed
    ref = cg.DrivenDynamics(fresh, 0.01)
    dyn.run(15)
    ref.run(15)
    np.testing.assert_array_equal(atoms.positions, fresh.positions)
    # spins and velocities: equal to round-off of the lost history (1e-16 measured),
    # far below what any edit above changes
    np.testing.assert_allclose(atoms.arrays["angular_velocities"],
                               fresh.arrays["angular_velocities"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(atoms.get_velocities(), fresh.get_velocities(), rtol=0,
                               atol=1e-13)
    np.testing.assert_allclose(atoms.arrays["angles"], fresh.arrays["angles"], rtol=0,
                               atol=1e-13)
