"""The engine against the independent NumPy reference of docs/model.md (tests/reference.py).

One velocity-Verlet step of a random, overlapping, polydisperse packing in a tilted
periodic cell is taken by the engine and by the reference from the identical state;
everything must agree to round-off.  Tolerances: the engine and the reference evaluate
the same formulas in a different order, so they differ by a few ulps per operation;
1e-12 relative (to the largest value of each quantity) leaves a margin of ~1e3 over that
and is still 1e4 below the smallest physical effect tested (e.g. the O(dt^2) difference
between the two schemes, or between analytic and discrete drive rates).
"""
import numpy as np
import pytest

import chiralgran as cg
from probe import view
from reference import SCHEMES, drive_rates, reference_forces, reference_step, state_from_engine

#: drive-rate convention of the engine and of docs/model.md ("Drive rates"): finite
#: differences of D (reference.drive_rates), not the SM's analytic D' D^-1 and D'' D^-1.
ENGINE_RATES = "discrete"

RTOL = 1e-12
L_CELL, TILT, DT = 19.5, 0.3, 0.01
CONTACT = dict(kn=1.0, kt=2.0, zeta_n=0.3, zeta_t=0.2, mu=0.4, eps=0.5)


def packing(seed=1, n_side=8, vscale=0.15, wscale=0.3, **params):
    """n_side^2 discs (radii 1 and 1.4) on a jittered lattice of a tilted cell, overlapping
    (lattice spacing 2.44 < 2 x 1.4), with random velocities and spins; the two rows along
    the y boundary are large discs, so n_side contacts cross the sheared boundary."""
    rng = np.random.default_rng(seed)
    n = n_side * n_side
    frac = (np.stack(np.meshgrid(np.arange(n_side), np.arange(n_side), indexing="ij"), -1)
            .reshape(-1, 2) + 0.5 + rng.uniform(-0.04, 0.04, (n, 2))) / n_side
    H = np.array([[L_CELL, TILT * L_CELL], [0.0, L_CELL]])      # columns = cell vectors
    radii = np.where(rng.random(n) < 0.5, 1.0, 1.4)
    # the rows next to the y boundary are all large discs, so that every pair across the
    # sheared boundary touches (Lees-Edwards image offset and image velocity in the pair loop)
    row = np.arange(n) % n_side
    radii[(row == 0) | (row == n_side - 1)] = 1.4
    atoms = cg.build.discs(frac @ H.T, radii, H.T)              # ASE rows = vectors
    atoms.set_velocities(np.column_stack([rng.normal(0, vscale, (n, 2)), np.zeros(n)]))
    atoms.arrays["angular_velocities"][:] = rng.normal(0, wscale, n)
    p = dict(CONTACT)
    p.update(params)
    atoms.calc = cg.ChiralGranular(**p)
    return atoms


def dynamics(case, scheme, warm=30, seed=1, **model):
    """case "plain": contacts only; "driven": oscillatory shear (Lees-Edwards, SLLOD),
    translational and rotational drag (flow frame) and constant loads (force and torque);
    "driven-lab": the same with the rotational drag in the lab frame."""
    if case == "plain":
        atoms = packing(seed, **model)
        dyn = cg.DrivenDynamics(atoms, DT, scheme=scheme)
    else:
        frame = "lab" if case == "driven-lab" else "flow"
        atoms = packing(seed, zeta=0.2, zeta_r=0.1, rotational_drag=frame, **model)
        dyn = cg.DrivenDynamics(atoms, DT, scheme=scheme,
                                drive=cg.OscillatoryShear(amplitude=0.05, period=5.0),
                                loads=[cg.PointLoad([0, 5, 7], force=(0.05, -0.02), torque=0.01)])
    dyn.run(warm)
    return atoms, dyn


def close(a, b, scale, what, rtol=RTOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    err = float(np.max(np.abs(a - b))) if a.size else 0.0
    assert err <= rtol * scale, \
        f"{what}: max |engine - reference| = {err:.3e} > {rtol:g} x {scale:.3e}"


def scale(x):
    return max(float(np.max(np.abs(x))), 1e-300)


def engine_contacts(eng):
    ii, jj, _, ss, st, fn, ft = eng.pairs()
    return {(int(i), int(j)): (s, int(c), a, b)
            for i, j, s, c, a, b in zip(ii, jj, ss, st, fn, ft) if c != 0}


# ----------------------------------------------------------------------------- (a) one step
VARIANTS = {"force": {}, "velocity": dict(sense="velocity"),
            "centre-velocity": dict(sense="centre-velocity"),
            "spring-cap": dict(sense="velocity", truncation="spring")}


#: (case, scheme, contact-law variant): every case and scheme with the default law, and
#: every variant of docs/model.md ("Chiral sense") on the plain and driven cases
STEP_CASES = ([(c, s, "force") for c in ("plain", "driven", "driven-lab") for s in SCHEMES]
              + [(c, "verlet", v) for c in ("plain", "driven")
                 for v in ("velocity", "centre-velocity", "spring-cap")])


@pytest.mark.parametrize("case, scheme, variant", STEP_CASES)
def test_step_matches_reference(scheme, case, variant):
    """One step of engine and reference from the same state."""
    atoms, dyn = dynamics(case, scheme, **VARIANTS[variant])
    eng = view(dyn)
    # all kinds of closed contacts are present: sticking (1), sliding sense +1 (2), -1 (3)
    codes = np.array([c for _, c, _, _ in engine_contacts(eng).values()])
    for code in (1, 2, 3):
        assert np.sum(codes == code) >= 5, \
            f"too few contacts with state {code}: {np.bincount(codes)}"
    # rebuild (wrap) now so that no particle is wrapped inside the compared step (wrapping
    # mid-step is tested separately below); the history is carried over by the rebuild
    eng.rebuild_list()
    state, params = state_from_engine(eng)
    params["rates"] = ENGINE_RATES
    # ... and across the sheared y boundary (image ky != 0: the Lees-Edwards image offset
    # and image velocity enter the pair loop) every kind of contact is present too
    ii, jj, kk, _, st, _, _ = eng.pairs()
    across = (kk.astype(int) % 3 != 1) & (st != 0)
    for code in (1, 2, 3):
        assert np.sum(st[across] == code) >= 1, \
            f"no contact with state {code} across the y boundary: {np.bincount(st[across])}"
    dyn.record_contacts(True)
    dyn.run(1)
    new = reference_step(state, params, DT, scheme)
    g = eng.get_state()
    close(g["pos"], new["pos"], L_CELL, "positions")
    close(g["vel"], new["vel"], scale(new["vel"]), "velocities")
    close(g["theta"], new["theta"], max(1.0, scale(new["theta"])), "angles")
    close(g["omega"], new["omega"], scale(new["omega"]), "angular velocities")
    close(g["forces"], new["contact_force"], scale(new["contact_force"]), "contact forces")
    close(g["torques"], new["contact_torque"], scale(new["contact_torque"]), "contact torques")
    if case != "plain":
        assert g["have_onebody"]
        assert params["rdrag_flow"] == (case == "driven")
        ob = new["onebody_force"]
        close(g["onebody"][:, :2], ob, scale(ob), "one-body forces (drag, SLLOD, loads)")
        close(g["onebody"][:, 2], new["onebody_torque"], scale(new["onebody_torque"]),
              "one-body torques")
    # every contact: the same set, state code, spring s and pair forces
    ec = engine_contacts(eng)
    assert set(ec) == set(new["pairs"]), "engine and reference disagree on which pairs touch"
    smax = scale([p["s"] for p in new["pairs"].values()])
    fmax = scale([p["fn"] for p in new["pairs"].values()])
    for key, p in new["pairs"].items():
        s, code, fn, ft = ec[key]
        assert code == p["code"], f"pair {key}: state {code} != reference {p['code']}"
        close(s, p["s"], smax, f"pair {key} spring s")
        close([fn, ft], [p["fn"], p["ft"]], fmax, f"pair {key} (fn, ft)")
    # the step really moved things and exercised the drive
    assert np.max(np.abs(g["pos"] - state["pos"])) > 1e-4
    if case != "plain":
        assert np.max(np.abs(new["onebody_force"])) > 1e-3


def test_engine_drive_rates_are_not_the_analytic_ones():
    """The rates matter and are the documented ones: with the SM's analytic rates the driven
    step disagrees with the engine at O(dt^2) (>> round-off), while it agrees with the
    discrete rates of docs/model.md ("Drive rates") to round-off (test above)."""
    atoms, dyn = dynamics("driven", "verlet")
    eng = view(dyn)
    eng.rebuild_list()
    state, params = state_from_engine(eng)
    params["rates"] = "analytic"
    dyn.run(1)
    new = reference_step(state, params, DT, "verlet")
    err = np.max(np.abs(eng.vel - new["vel"])) / scale(new["vel"])
    assert 1e-9 < err < 1e-3, err


def test_wrap_during_step_keeps_lees_edwards_images():
    """A particle wrapped through the sheared boundary must move as its image would.

    Two free discs (no contact) under oscillatory shear; disc 0 crosses the top of the
    cell.  The reference never wraps; the engine wraps at the next list rebuild.  Image
    equivalence: r_eng = r_ref - H k and v_eng = v_ref - V href k with the image velocity
    V of the velocity type (full-step: central difference, as used by compute()).
    """
    H = np.array([[20.0, 0.0], [0.0, 20.0]])
    atoms = cg.build.discs([[5.0, 19.0], [12.0, 8.0]], 1.0, H)
    atoms.set_velocities([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    atoms.calc = cg.ChiralGranular(kn=1.0, kt=2.0, mu=0.4)
    dyn = cg.DrivenDynamics(atoms, DT, drive=cg.OscillatoryShear(amplitude=0.2, period=2.0))
    eng = view(dyn)
    for step in range(400):
        state, params = state_from_engine(eng)
        params["rates"] = ENGINE_RATES
        dyn.run(1)
        new = reference_step(state, params, DT, "verlet")
        k = np.rint((new["pos"] - eng.pos) @ np.linalg.inv(new["H"]).T)
        if not k[:, 1].any():
            close(eng.vel, new["vel"], scale(new["vel"]), f"step {step} velocities")
            continue
        V = drive_rates(state["drive"], new["t"], DT, "full", ENGINE_RATES)[0]
        close(eng.pos + k @ new["H"].T, new["pos"], 20.0, "wrapped positions")
        close(eng.vel + k @ (V @ state["href"]).T, new["vel"], scale(new["vel"]),
              f"step {step}: velocity of the particle wrapped by k = {k[0].tolist()}")
        return
    pytest.fail("disc 0 never crossed the boundary")


# ----------------------------------------------------------------------------- (b) calculator
@pytest.mark.parametrize("case", ["plain", "driven", "driven-lab"])
def test_calculator_matches_reference_forces(case):
    """atoms.get_forces(), calc.get_torques(), stress_full, stress, energy: a non-stepping
    evaluation with the committed history and the full-step velocities."""
    atoms, dyn = dynamics(case, "verlet")
    rng = np.random.default_rng(7)
    # change the state, so that the calculator evaluates afresh (not the dynamics' forces)
    v = atoms.get_velocities()
    v[:, :2] += rng.normal(0, 0.02, (len(atoms), 2))
    atoms.set_velocities(v)
    atoms.arrays["angular_velocities"] += rng.normal(0, 0.05, len(atoms))
    f = atoms.get_forces()
    tau = atoms.calc.get_torques()
    sig = atoms.calc.get_stress_full()
    voigt = atoms.get_stress()
    energy = atoms.get_potential_energy()
    state, params = state_from_engine(view(dyn))
    params["rates"] = ENGINE_RATES
    ref = reference_forces(state, params)
    assert np.all(f[:, 2] == 0.0)
    close(f[:, :2], ref["contact_force"], scale(ref["contact_force"]), "get_forces")
    close(tau, ref["contact_torque"], scale(ref["contact_torque"]), "get_torques")
    close(sig, ref["stress_full"], scale(ref["stress_full"]), "stress_full")
    s = ref["stress_full"]
    close(voigt, [s[0, 0], s[1, 1], 0, 0, 0, 0.5 * (s[0, 1] + s[1, 0])], scale(s), "stress")
    close(energy, ref["energy"], ref["energy"], "energy")
    # the IK tensor is asymmetric here (chiral torques), so stress_full is not redundant
    assert abs(s[0, 1] - s[1, 0]) > 1e-6 * scale(s)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_calculator_after_dynamics_step(scheme):
    """Right after a step, get_forces() returns the forces of the step (evaluated with the
    scheme's velocities and the updated history), and stress_full is a fresh evaluation at
    the full-step state."""
    atoms, dyn = dynamics("plain", scheme)
    eng = view(dyn)
    eng.rebuild_list()
    state, params = state_from_engine(eng)
    dyn.run(1)
    new = reference_step(state, params, DT, scheme)
    close(atoms.get_forces()[:, :2], new["contact_force"], scale(new["contact_force"]),
          "get_forces after a step")
    close(atoms.calc.get_torques(), new["contact_torque"], scale(new["contact_torque"]),
          "get_torques after a step")
    sig = atoms.calc.get_stress_full()
    after, params = state_from_engine(eng)
    ref = reference_forces(after, params)
    close(sig, ref["stress_full"], scale(ref["stress_full"]), "stress_full after a step")


@pytest.mark.parametrize("case", [
    "plain",
    "driven",
])
def test_property_query_does_not_perturb_dynamics(case):
    """Asking for the stress between two runs must not change the trajectory."""
    out = []
    for query in (False, True):
        atoms, dyn = dynamics(case, "verlet", warm=20)
        if query:
            atoms.calc.get_stress_full()
        dyn.run(5)
        eng = view(dyn)
        out.append((eng.pos, eng.vel, eng.omega))
    for a, b in zip(*out):
        assert np.array_equal(a, b), f"max difference {np.max(np.abs(a - b)):.3e}"


# ----------------------------------------------------------------------------- (c) Newton
@pytest.mark.parametrize("scheme", SCHEMES)
def test_newton_third_law_and_angular_momentum(scheme):
    """Without drive, drag and loads: sum_i F_i = 0 to round-off, and the torques balance
    the moment of the pair forces: sum_i tau_i = sum_contacts (f x r_ij) ... with the IK
    sums, sum tau = S_xy - S_yx, S_ab = sum_contacts f^a r^b (angular momentum of the
    isolated system is conserved)."""
    atoms, dyn = dynamics("plain", scheme)
    eng = view(dyn)
    f = eng.forces
    assert np.max(np.abs(f.sum(0))) <= 1e-14 * np.abs(f).sum()
    code, ev = eng.evaluation(stress=True)
    assert code == 0
    S = ev.stress_raw
    torque_sum = ev.torques.sum()
    assert abs(torque_sum - (S[0, 1] - S[1, 0])) <= 1e-13 * np.abs(ev.torques).sum()
    assert abs(torque_sum) > 1e-6 * np.abs(ev.torques).sum()   # not trivially zero
    # momentum of the isolated system is conserved by the dynamics to round-off
    p0 = (eng.mass[:, None] * eng.vel).sum(0)
    dyn.run(20)
    p1 = (eng.mass[:, None] * eng.vel).sum(0)
    assert np.max(np.abs(p1 - p0)) <= 1e-13 * (eng.mass[:, None] * np.abs(eng.vel)).sum()


def test_pair_forces_antisymmetric_under_relabeling():
    """f_ji = -f_ij: relabel the discs in reverse order, so that every pair is evaluated
    from the other side (i <-> j), with the same history (s is symmetric under i <-> j:
    n, t and v_c change sign, vt does not); every disc must get the same force and torque."""
    atoms, dyn = dynamics("plain", "verlet")
    eng = view(dyn)
    code, ev = eng.evaluation()
    assert code == 0
    f0, tau0 = ev.forces, ev.torques
    hist = {k: (s, c) for k, (s, c, _, _) in engine_contacts(eng).items()}
    perm = np.arange(len(atoms))[::-1]                  # new index a holds old disc perm[a]
    swapped = atoms[perm]
    swapped.calc = cg.ChiralGranular(**CONTACT)
    e2 = view(swapped.calc._engine_for(swapped))
    assert e2.prepare() == 0                            # builds the list (history empty)
    ii, jj, _, _, _, _, _ = e2.pairs()
    ss, st = np.zeros(len(ii)), np.zeros(len(ii), np.uint8)
    flipped = 0
    for q, (a, b) in enumerate(zip(ii, jj)):
        i, j = perm[a], perm[b]
        s, c = hist.get((min(i, j), max(i, j)), (0.0, 0))
        ss[q], st[q] = s, c
        flipped += (c != 0) and i > j
    assert flipped == len(hist) > 30                    # every contact seen from the other side
    assert e2.set_history(ss, st) == 0
    code, ev2 = e2.evaluation()
    assert code == 0
    close(ev2.forces[np.argsort(perm)], f0, scale(f0), "forces after relabeling")
    close(ev2.torques[np.argsort(perm)], tau0, scale(tau0), "torques after relabeling")
