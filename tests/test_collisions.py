"""Two-disc collisions against closed-form results (HOOMD-style two-particle fixtures).

Geometry of every fixture: disc 0 on the left, disc 1 on the right, centres on the
line y = 25 of a 50 x 50 periodic cell (no images in range).  For the pair (0, 1) the
engine's contact frame is n = (r_0 - r_1)/d = -x and t = z x n = -y; "vn0" is the approach
speed and "vt0" the tangential contact-point velocity v_c . t of disc 0 relative to 1
(docs/model.md, "Contact geometry").  vt0 < 0 slides with sense +1 (threshold mu (1+eps)),
vt0 > 0 with sense -1 (mu (1-eps)).

Rigid-body theory of an oblique impact of two discs (2D version of Chung & Ooi 2011, tests
4, 5 and 7), lever arms a = R (overlaps here are < 1e-4 R).  An impulse J = J_n n + J_t t
on disc 0 (-J on disc 1) changes
    v_c . n by J_n (1/m0 + 1/m1)                                  = J_n / m_eff
    v_c . t by J_t (1/m0 + 1/m1) + J_t (R0^2/I0 + R1^2/I1)       = 3 J_t / m_eff  (I = m R^2/2)
    w_0 and w_1 by -R0 J_t / I0 and -R1 J_t / I1  (same sign: tau_i = -a_i f_t for both)
so the tangential impulse that stops sliding is J_stop = m_eff |vt0| / 3 (m |vt0| / 6 for two
equal discs; m |vt0| / 3 for a disc on a fixed wall).  The Coulomb law caps |f_t| by
mu_eff |f_n| at every instant, so the contact slides throughout (gross sliding) iff
mu_eff J_abs < J_stop, J_abs = int |f_n| dt, i.e.  |vt0| / vn0 > 3 mu_eff J_abs / (m_eff vn0)
~ 3 mu_eff (1 + e) * 1.06 (the unclipped dashpot pulls at the end of the contact, so
J_abs exceeds J_n = (1 + e) m_eff vn0 by ~6 %; closed form in normal_impulses).  Then
J_t = -sign(vt0) mu_eff J_abs.

Speeds are small (vn0 = 1e-4) so that the geometric corrections neglected by the rigid theory
(rotation of n, centrifugal term (vt0/vn0)^2 vn0 / (2 R omega_n)) are below 0.3 %: the
model is otherwise linear in the velocity scale.
"""
import numpy as np
import pytest

import chiralgran as cg

from probe import view
from chiralgran import theory

SCHEMES = ("verlet", "verlet-predicted")
L = 50.0
MU, EPS = 0.3, 0.5
OBLIQUE = dict(kn=1.0, kt=10.0, zeta_n=0.5, zeta_t=0.0, mu=MU, eps=EPS)
VN0 = 1e-4


@pytest.fixture
def two_discs():
    """Factory: two discs just apart (gap), relative contact-frame velocity (vn0, vt0),
    spins, contact parameters; returns (atoms, dynamics)."""
    def make(radii=(1.0, 1.0), gap=1e-8, vn0=0.0, vt0=0.0, omega=(0.0, 0.0), dt=1e-3,
             scheme="verlet", **params):
        c = np.array([L / 2, L / 2])
        d = radii[0] + radii[1] + gap
        atoms = cg.build.discs([c - [radii[0] + gap / 2, 0], c + [radii[1] + gap / 2, 0]],
                               list(radii), (L, L))
        assert np.isclose(atoms.get_distance(0, 1), d)
        m = atoms.get_masses()
        n, t = np.array([-1.0, 0.0]), np.array([0.0, -1.0])
        vrel = -vn0 * n + vt0 * t                  # v_0 - v_1; the centre of mass at rest
        v = np.zeros((2, 3))
        v[0, :2] = vrel * m[1] / m.sum()
        v[1, :2] = -vrel * m[0] / m.sum()
        atoms.set_velocities(v)
        atoms.arrays["angular_velocities"][:] = omega
        p = dict(OBLIQUE)
        p.update(params)
        atoms.calc = cg.ChiralGranular(**p)
        return atoms, cg.DrivenDynamics(atoms, dt, scheme=scheme)
    return make


def collide(dyn, max_steps=2_000_000):
    """Step until the discs separate, one compiled step at a time.  Returns the contact
    duration (steps with geometric overlap > 0), the impulses from the per-step pair forces
    (each force F_{n+1} acts for dt: half in this step's last kick, half in the next
    step's first kick), and the per-step contact state codes."""
    eng = view(dyn)
    dyn.record_contacts(True)
    R0, R1, dt = eng.radius[0], eng.radius[1], eng.dt
    steps, Jn, Jt, Jabs, J = 0, 0.0, 0.0, 0.0, np.zeros(2)
    codes = []
    for _ in range(max_steps):
        code, _ = eng.run(1)
        assert code == 0
        r = eng.pos[0] - eng.pos[1]
        d = np.hypot(*r)
        if d < R0 + R1:
            _, _, _, _, st, fn, ft = eng.pairs()
            n = r / d
            steps += 1
            Jn += fn[0] * dt
            Jt += ft[0] * dt
            Jabs += abs(fn[0]) * dt
            J += (fn[0] * n + ft[0] * np.array([-n[1], n[0]])) * dt
            codes.append(int(st[0]))
        elif steps:
            break
    else:
        raise AssertionError("the contact did not end")
    return dict(duration=steps * dt, Jn=Jn, Jt=Jt, Jabs=Jabs, J=J, codes=np.array(codes))


def steps_until(eng, condition, chunk=500, max_steps=10**6):
    """Advance the engine until condition(eng) first holds; returns the number of steps.
    Runs compiled chunks and replays the chunk in which the condition turns true one step
    at a time from a saved state (get_state/set_state continue bit for bit)."""
    done = 0
    while done < max_steps:
        saved = eng.get_state()
        assert eng.run(chunk)[0] == 0
        if not condition(eng):
            done += chunk
            continue
        eng.set_state(saved)
        for k in range(1, chunk + 1):
            assert eng.run(1)[0] == 0
            if condition(eng):
                return done + k
    raise AssertionError("condition never met")


def overlapping(eng):
    r = eng.pos[0] - eng.pos[1]
    return np.hypot(*r) < eng.radius[0] + eng.radius[1]


def contact_velocity(eng):
    """(vn, vt) of the contact point of 0 relative to 1 in the current contact frame."""
    r = eng.pos[0] - eng.pos[1]
    d = np.hypot(*r)
    n = r / d
    t = np.array([-n[1], n[0]])
    a0, a1 = eng.radius[0] * d / eng.radius.sum(), eng.radius[1] * d / eng.radius.sum()
    v = eng.vel[0] - eng.vel[1]
    return v @ n, v @ t - (a0 * eng.omega[0] + a1 * eng.omega[1])


def normal_impulses(kn, zeta_n, m_eff, vn0):
    """(J_n, J_abs) = (int f_n dt, int |f_n| dt) of a linear spring-dashpot collision.

    delta(t) = (vn0/wd) exp(-b t) sin(wd t), b = zeta_n / 2 m_eff, lasting pi / wd.
    f_n = kn delta + zeta_n delta' changes sign at wd t* = pi - atan(zeta_n wd / (kn - zeta_n b));
    over [t*, T] its integral is m_eff (delta'(t*) - delta'(T)) (Newton), negative.
    """
    b = zeta_n / (2 * m_eff)
    wd = np.sqrt(kn / m_eff - b * b)
    T = np.pi / wd

    def ddelta(t):
        return vn0 * np.exp(-b * t) * (np.cos(wd * t) - b / wd * np.sin(wd * t))

    ts = (np.pi - np.arctan2(zeta_n * wd, kn - zeta_n * b)) / wd
    Jn = m_eff * (ddelta(0.0) - ddelta(T))
    Jneg = m_eff * (ddelta(ts) - ddelta(T))
    return Jn, Jn - 2 * Jneg


def sliding_prediction(vt0, m, R, vn0=VN0, params=OBLIQUE):
    """Rigid-body gross-sliding result for two equal discs: (mu_eff, J_t, dw, vt_after)."""
    sense = -np.sign(vt0)
    mu_eff = params["mu"] * (1 + params["eps"] * sense)
    _, Jabs = normal_impulses(params["kn"], params["zeta_n"], m / 2, vn0)
    Jt = -np.sign(vt0) * mu_eff * Jabs
    return mu_eff, Jt, -R * Jt / (0.5 * m * R * R), vt0 + 6 * Jt / m


def test_normal_impulses_closed_form():
    """The closed form used as theory below, against brute-force quadrature."""
    kn, zn, me, v0 = 1.0, 0.5, np.pi / 2, 1e-4
    b = zn / (2 * me)
    wd = np.sqrt(kn / me - b * b)
    t = np.linspace(0, np.pi / wd, 200_001)
    delta = v0 / wd * np.exp(-b * t) * np.sin(wd * t)
    fn = kn * delta + zn * v0 * np.exp(-b * t) * (np.cos(wd * t) - b / wd * np.sin(wd * t))
    Jn, Jabs = normal_impulses(kn, zn, me, v0)
    assert np.isclose(Jn, np.trapezoid(fn, t), rtol=1e-8)
    assert np.isclose(Jabs, np.trapezoid(np.abs(fn), t), rtol=1e-8)
    e = theory.restitution(kn, zn, me)
    assert np.isclose(Jn, (1 + e) * me * v0, rtol=1e-12)
    assert 1.03 < Jabs / Jn < 1.1


# ----------------------------------------------------------------------------- head-on
@pytest.mark.parametrize("radii", [(1.0, 1.0), (1.0, 1.4)], ids=["equal", "unequal"])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_head_on_contact_time_and_restitution(two_discs, scheme, radii):
    """Duration pi/omega_d and restitution exp(-pi eta / sqrt(1 - eta^2)), m_eff = m0 m1 /
    (m0 + m1), at dt = 1e-4.  Tolerance 3e-4: the duration is resolved to one step
    (dt / T_c = 2.5e-5) and the dashpot's onset/release jumps make both schemes first order
    with an error ~ zeta_n dt / m_eff ~ 3e-5 (docs/model.md); the brief's 1e-3 is looser."""
    kn, zn = 1.0, 0.5
    atoms, dyn = two_discs(radii, gap=1e-3, vn0=0.1, dt=1e-4, scheme=scheme, kn=kn, zeta_n=zn)
    eng = view(dyn)
    m = eng.mass.copy()
    m_eff = theory.reduced_mass(m[0], m[1])
    v_before = eng.vel[0, 0] - eng.vel[1, 0]
    p_before = (m[:, None] * eng.vel).sum(0)
    steps_until(eng, overlapping)                      # first step with overlap > 0 ...
    # ... plus the k - 1 further overlapping steps before the first separated one
    duration = steps_until(eng, lambda e: not overlapping(e)) * eng.dt
    v_after = eng.vel[0, 0] - eng.vel[1, 0]
    e = -v_after / v_before
    assert abs(duration / theory.contact_time(kn, zn, m_eff) - 1) < 3e-4
    assert abs(e / theory.restitution(kn, zn, m_eff) - 1) < 3e-4
    # momentum of the pair conserved (round-off over 4e4 steps); no tangential motion or
    # spin from a head-on impact
    dp = (m[:, None] * eng.vel).sum(0) - p_before
    assert np.max(np.abs(dp)) <= 1e-12 * (m[:, None] * np.abs(eng.vel)).sum()
    assert np.all(eng.vel[:, 1] == 0.0)
    assert np.all(eng.omega == 0.0)


# ----------------------------------------------------------------------------- oblique
@pytest.mark.parametrize("sign", [-1, +1], ids=["sense+1", "sense-1"])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_gross_sliding(two_discs, scheme, sign):
    """Chung & Ooi test 5 (constant normal velocity, large tangential velocity) for two
    free discs: |vt0| = 6 vn0, above both sliding thresholds (2.2 for mu(1+eps), 0.73 for
    mu(1-eps))."""
    vt0 = sign * 6 * VN0
    atoms, dyn = two_discs(vn0=VN0, vt0=vt0, scheme=scheme)
    eng = view(dyn)
    m, R = eng.mass[0], eng.radius[0]
    p0 = eng.vel[0] * m
    res = collide(dyn)
    mu_eff, Jt, dw, vt_after = sliding_prediction(vt0, m, R)
    code = 2 if vt0 < 0 else 3
    # slides throughout, in one sense; the first few steps stick while the spring loads
    assert np.mean(res["codes"] == code) > 0.99
    assert not np.any(res["codes"] == 5 - code)
    # impulse ratio = mu(1 + eps sense): the deficit of the sticking start is ~3e-4
    assert abs(abs(res["Jt"]) / res["Jabs"] / mu_eff - 1) < 1e-3
    assert np.sign(res["Jt"]) == -np.sign(vt0)          # friction opposes sliding
    # the summed pair forces are the momentum change of disc 0 (nothing else acts)
    assert np.allclose(m * eng.vel[0] - p0, res["J"], rtol=0, atol=1e-12 * abs(res["Jabs"]))
    # rebound spins: equal (same sign) for equal discs, and as the rigid theory predicts
    w0, w1 = eng.omega
    assert abs(w0 - w1) <= 1e-12 * abs(w0)
    assert np.sign(w0) == np.sign(vt0)                  # vt0 < 0: clockwise
    assert abs(w0 / dw - 1) < 1e-2
    _, vt = contact_velocity(eng)
    assert abs((vt - vt0) / (vt_after - vt0) - 1) < 1e-2


@pytest.mark.parametrize("scheme", SCHEMES)
def test_chirality_asymmetry(two_discs, scheme):
    """Mirror-image impacts (vt0 -> -vt0): with eps the friction impulses differ by
    (1+eps)/(1-eps) (both slide); with eps = 0 they are equal and opposite."""
    out = {}
    for eps in (EPS, 0.0):
        for sign in (-1, 1):
            atoms, dyn = two_discs(vn0=VN0, vt0=sign * 6 * VN0, scheme=scheme, eps=eps)
            out[eps, sign] = (collide(dyn)["Jt"], view(dyn).omega[0])
    ratio = out[EPS, -1][0] / -out[EPS, 1][0]
    assert abs(ratio / ((1 + EPS) / (1 - EPS)) - 1) < 2e-3     # 1e-3 on each impulse
    assert abs(out[EPS, -1][1] / -out[EPS, 1][1] - ratio) < 1e-2 * ratio
    assert abs(out[0.0, -1][0] + out[0.0, 1][0]) < 1e-9 * abs(out[0.0, 1][0])
    assert abs(out[0.0, -1][1] + out[0.0, 1][1]) < 1e-9 * abs(out[0.0, 1][1])


@pytest.mark.parametrize("scheme", SCHEMES)
def test_sense_decides_sliding(two_discs, scheme):
    """|vt0| = vn0 lies between the two thresholds (0.73 and 2.2): sense -1 (mu(1-eps))
    slides through and rebounds as the sliding theory predicts; sense +1 (mu(1+eps)) is
    stopped: the contact-point velocity ends near zero (rigid theory: exactly zero; the
    compliant spring leaves ~1e-3) and the impulse is the rigid stopping impulse
    m_eff |vt0| / 3 < mu (1 + eps) J_abs."""
    atoms, dyn = two_discs(vn0=VN0, vt0=+VN0, scheme=scheme)
    res = collide(dyn)
    m, R = view(dyn).mass[0], view(dyn).radius[0]
    mu_eff, Jt, dw, vt_after = sliding_prediction(+VN0, m, R)
    assert np.mean(res["codes"] == 3) > 0.99
    _, vt = contact_velocity(view(dyn))
    assert abs((vt - VN0) / (vt_after - VN0) - 1) < 1e-2
    assert abs(view(dyn).omega[0] / dw - 1) < 1e-2

    atoms, dyn = two_discs(vn0=VN0, vt0=-VN0, scheme=scheme)
    res = collide(dyn)
    _, vt = contact_velocity(view(dyn))
    assert abs(vt) < 0.05 * VN0
    assert abs(res["Jt"]) / res["Jabs"] < 0.7 * MU * (1 + EPS)
    assert abs(res["Jt"] / (m / 2 * (vt + VN0) / 3) - 1) < 1e-2    # Delta vt = 3 J_t / m_eff
    assert np.any(res["codes"] == 1)


@pytest.mark.parametrize("sign", [-1, +1], ids=["sense+1", "sense-1"])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_sticking_at_small_angle(two_discs, scheme, sign):
    """|vt0| = 0.1 vn0, far below both thresholds: the tangential motion is mostly stopped
    and the impulse ratio stays below mu (1 - |eps|) (measured 0.02, limit 0.15).  Rigid
    sticking would leave vt = 0; the compliant tangential spring gives some of its energy
    back on unloading (tangential restitution), measured |vt|/|vt0| = 0.02 (sense +1) and
    0.20 (sense -1, where unloading reaches the weak threshold), so the bound is 0.3."""
    vt0 = sign * 0.1 * VN0
    atoms, dyn = two_discs(vn0=VN0, vt0=vt0, scheme=scheme)
    res = collide(dyn)
    eng = view(dyn)
    _, vt = contact_velocity(eng)
    assert abs(vt) < 0.3 * abs(vt0)
    assert abs(res["Jt"]) / res["Jabs"] < MU * (1 - abs(EPS))
    assert np.mean(res["codes"] == 1) > 0.5
    assert abs(eng.omega[0] - eng.omega[1]) <= 1e-12 * abs(eng.omega[0])


def test_incidence_angle_sweep(two_discs):
    """Chung & Ooi test 4 (constant speed, varying incidence angle theta, tan theta =
    |vt0| / vn): the contact slides throughout iff tan theta exceeds
    tan theta_c = 3 mu_eff J_abs / (m_eff vn), which the chirality splits into
    36 deg (sense -1) and 65 deg (sense +1).  Angles within 15 % of tan theta_c are not
    classified.  In gross sliding the rebound spin follows the rigid theory (1 %); below
    the transition the friction impulse stays under the Coulomb bound."""
    speed = VN0
    checked = 0
    for theta in np.radians(np.arange(10, 90, 10)):
        for sign in (-1, 1):
            vn, vt0 = speed * np.cos(theta), sign * speed * np.sin(theta)
            atoms, dyn = two_discs(vn0=vn, vt0=vt0)
            eng = view(dyn)
            m, R = eng.mass[0], eng.radius[0]
            res = collide(dyn)
            mu_eff, Jt, dw, _ = sliding_prediction(vt0, m, R, vn0=vn)
            _, Jabs = normal_impulses(1.0, OBLIQUE["zeta_n"], m / 2, vn)
            tan_c = 3 * mu_eff * Jabs / (m / 2 * vn)
            code = 2 if vt0 < 0 else 3
            gross = np.mean(res["codes"] == code) > 0.99
            x = np.tan(theta) / tan_c
            if x > 1.15:
                assert gross, (np.degrees(theta), sign)
                assert abs(eng.omega[0] / dw - 1) < 1e-2
                checked += 1
            elif x < 0.87:
                assert not gross, (np.degrees(theta), sign)
                assert abs(res["Jt"]) < 0.99 * mu_eff * res["Jabs"]
                checked += 1
    assert checked >= 14


@pytest.mark.parametrize("sign", [-1, +1])
def test_spinning_discs(two_discs, sign):
    """Chung & Ooi test 7: two identical discs with equal spins w0 hit head-on
    (vt0 = -2 R w0 = 6 vn0 sign, gross sliding).  Rigid theory: both spins change by
    -R J_t / I, and the centres deflect tangentially by +-J_t / m (opposite directions)."""
    w0 = -sign * 3 * VN0
    atoms, dyn = two_discs(vn0=VN0, omega=(w0, w0))
    eng = view(dyn)
    m, R = eng.mass[0], eng.radius[0]
    _, vt0 = contact_velocity(eng)
    assert abs(vt0 / (6 * sign * VN0) - 1) < 1e-6
    collide(dyn)
    mu_eff, Jt, dw, _ = sliding_prediction(vt0, m, R)
    t = np.array([0.0, -1.0])
    assert abs((eng.omega[0] - w0) / dw - 1) < 1e-2
    assert abs(eng.omega[0] - eng.omega[1]) <= 1e-12 * abs(eng.omega[0])
    assert abs(eng.vel[0] @ t / (Jt / m) - 1) < 1e-2
    assert abs(eng.vel[1] @ t / (-Jt / m) - 1) < 1e-2


# ----------------------------------------------------------------------------- static friction
P_LOAD = 0.0625          # powers of two below make the preset equilibrium exact in floating point
KT_STATIC = 8.0


def static_pair(Q, steps=300, dt=0.01, creep=0.0):
    """Two equal discs pressed together by a normal load P and sheared by a tangential
    load Q, in static equilibrium at t = 0 (docs/model.md contact law):
    disc 0 at +x of disc 1, so n = +x, t = +y; overlap delta = P / kn; loads
        disc 0: force -P n + Q t, torque -a Q;  disc 1: force +P n - Q t, torque -a Q
    (a = d/2: with f_t = -Q on disc 0 both discs balance forces and torques), and the
    tangential spring preset to s = Q / kt (f_t = -kt s = -Q) with set_history.
    With d = 1.9375, kn = 1, kt = 8 every force and torque cancels exactly, so the discs
    stay exactly at rest (vt == 0, the tie rule of the sense applies) unless the contact
    law truncates.  Q > 0 pushes disc 0's contact point along +t (vt > 0: sense -1,
    threshold mu(1-eps) P); Q < 0 the other way (sense +1, threshold mu(1+eps) P).
    ``creep`` gives disc 0 an initial tangential velocity (along +t) instead.
    Returns the relative displacement along t and n, spins, final state and |ft|/|fn|."""
    p = dict(kn=1.0, kt=KT_STATIC, zeta_n=0.5, zeta_t=0.5, mu=MU, eps=EPS)
    d = 2.0 - P_LOAD / p["kn"]
    c = L / 2
    atoms = cg.build.discs([[c + d / 2, c], [c - d / 2, c]], 1.0, (L, L))
    atoms.set_velocities([[0.0, creep, 0.0], [0.0, 0.0, 0.0]])
    atoms.calc = cg.ChiralGranular(**p)
    a = d / 2
    loads = [cg.PointLoad([0], force=(-P_LOAD, Q), torque=-a * Q),
             cg.PointLoad([1], force=(P_LOAD, -Q), torque=-a * Q)]
    dyn = cg.DrivenDynamics(atoms, dt, loads=loads)
    eng = view(dyn)
    assert eng.npairs == 1
    assert eng.set_history([Q / p["kt"]], [1]) == 0    # initial forces with the preset spring
    r0 = eng.pos[0] - eng.pos[1]
    dyn.record_contacts(True)
    dyn.run(steps)
    _, _, _, _, st, fn, ft = eng.pairs()
    dr = eng.pos[0] - eng.pos[1] - r0
    return dict(slip=dr[1], dn=dr[0], omega=eng.omega.copy(), code=int(st[0]),
                ratio=abs(ft[0]) / abs(fn[0]))


@pytest.mark.parametrize("level", [0.1, 0.3, 0.6])
@pytest.mark.parametrize("sign", [+1, -1], ids=["Q>0 (sense-1)", "Q<0 (sense+1)"])
def test_static_friction_thresholds(level, sign):
    """Below mu(1-eps) P = 0.15 P nothing moves (state 1, contact point fixed: the preset
    equilibrium is exact, 1e-14 allows for a change of summation order); above
    mu(1+eps) P = 0.45 P both senses slide; at 0.3 P only the sense with the lower threshold
    (Q > 0) slides.  A sliding contact carries |f_t| = mu_eff |f_n| to round-off and moves
    along Q (>= 1e-4 after 3 time units; the net tangential force is >= 0.15 P)."""
    Q = sign * level * P_LOAD
    sense = -sign
    mu_eff = MU * (1 + EPS * sense)
    res = static_pair(Q)
    if level < mu_eff:
        assert res["code"] == 1
        assert abs(res["slip"]) < 1e-14 and abs(res["dn"]) < 1e-14
        assert np.all(np.abs(res["omega"]) < 1e-14)
    else:
        assert res["code"] == (2 if sense > 0 else 3)
        assert np.sign(res["slip"]) == sign and abs(res["slip"]) > 1e-4
        assert abs(res["ratio"] / mu_eff - 1) < 1e-9


def test_strong_sense_hold_survives_creep():
    """The sense is that of the load (the trial force), not of the contact-point velocity:
    a contact loaded at 0.3 P towards its strong sense (Q < 0, threshold 0.45 P) keeps
    holding when its contact point creeps the other way (initial creep 1e-9 along +t).
    With a velocity-based sense the weak threshold 0.15 P would apply the moment vt > 0
    and the contact would slip by ~(0.3 - 0.15) P / kt = 1.2e-3 (docs/validation.md)."""
    Q = -0.3 * P_LOAD
    res = static_pair(Q, creep=1e-9)
    assert res["code"] == 1
    assert abs(res["slip"]) < 1e-3 * 0.15 * P_LOAD / KT_STATIC


# ----------------------------------------------------------------------------- convergence
def closed_contact(dt, scheme, zeta_n, zeta_t, T=2.0):
    """A sticking oblique contact that stays closed for T: discs overlapping by 0.02 with
    s = 0, approaching (vn = 0.01), sliding past (vt = 0.02), spinning; mu = 10 so the
    Coulomb cap is never reached (smooth dynamics).  Returns the state vector at T."""
    c = np.array([L / 2, L / 2])
    d = 2.0 - 0.02
    atoms = cg.build.discs([c - [d / 2, 0], c + [d / 2, 0]], 1.0, (L, L))
    atoms.set_velocities([[0.005, 0.01, 0], [-0.005, -0.01, 0]])
    atoms.arrays["angular_velocities"][:] = [0.01, -0.02]
    atoms.calc = cg.ChiralGranular(kn=1.0, kt=10.0, zeta_n=zeta_n, zeta_t=zeta_t, mu=10.0,
                                   eps=EPS)
    dyn = cg.DrivenDynamics(atoms, dt, scheme=scheme)
    eng = view(dyn)
    nsteps = int(round(T / dt))
    assert abs(nsteps * dt - T) < 1e-12
    for _ in range(10):
        dyn.run(nsteps // 10)
        assert eng.pairs()[4][0] == 1                   # closed and sticking throughout
    s = eng.pairs()[3][:1]
    return np.concatenate([eng.pos.ravel(), eng.vel.ravel(), eng.theta, eng.omega, s])


def observed_orders(scheme, zeta_n, zeta_t, dts):
    """log2 of successive self-convergence errors |X(dt) - X(dt/2)|."""
    X = [closed_contact(dt, scheme, zeta_n, zeta_t) for dt in dts]
    err = [np.linalg.norm(a - b) for a, b in zip(X, X[1:])]
    return np.log2(np.array(err[:-1]) / np.array(err[1:]))


PRACTICAL = 0.04 / 2.0 ** np.arange(4)                  # 0.04 ... 0.005
FINE = 3.125e-4 / 2.0 ** np.arange(3)                   # 3.1e-4 ... 7.8e-5


def test_order_predicted_with_damping():
    """verlet-predicted with dashpots (zeta_n = 1, zeta_t = 0.5) is second order, down to
    small steps (measured 2.00 at every ratio)."""
    p = observed_orders("verlet-predicted", 1.0, 0.5, 0.02 / 2.0 ** np.arange(6))
    assert np.all(np.abs(p - 2) < 0.3), p


def test_order_verlet_without_damping_practical():
    """verlet without dashpots looks second order at practical steps (measured 2.03,
    2.06 for dt = 0.04 ... 0.005); see the next test for small steps."""
    p = observed_orders("verlet", 0.0, 0.0, PRACTICAL)
    assert np.all(np.abs(p - 2) < 0.3), p


def test_order_verlet_without_damping_asymptotic():
    """verlet without dashpots looks second order at practical steps (previous test) but
    its spring increment s += dt vt(r_{n+1}, v_{n+1/2}) takes vt at the end-of-step
    geometry, a local O(dt^2) error ~ (dt^2/2) vn (vt/d + omega): asymptotically first
    order (measured 0.8-0.9 at dt < 3e-4), as docs/model.md states."""
    p = observed_orders("verlet", 0.0, 0.0, FINE)
    assert np.all(np.abs(p - 1) < 0.35), p


def test_order_verlet_with_damping():
    """verlet with dashpots is first order (the dashpots see v_{n+1/2}, an O(dt) lag;
    measured 1.04, 1.02), as docs/model.md states."""
    p = observed_orders("verlet", 1.0, 0.5, PRACTICAL)
    assert np.all(np.abs(p - 1) < 0.3), p


# ------------------------------------------------------- whole collision (onset, sliding)
def shifted_collisions(dt, scheme, zeta_n, ncopies=8, T=12.0):
    """ncopies time-shifted copies of one oblique collision with spin (R = 1 and 1.4,
    relative speed 0.2, impact parameter 0.8; kt = 100, zeta_t = 0.5, mu = 1, eps = 0.6:
    it sticks and slides in both senses), onsets at (k + 1/2)/ncopies of a step (the
    approach is a free flight, an extra gap 0.2 tau delays the onset by tau).  The exact
    end states (v, R w) of the copies are identical; returns them, (ncopies, 6)."""
    k = np.arange(ncopies)
    base = np.column_stack([10.0 * (k % 4) + 5.0, 10.0 * (k // 4) + 5.0])
    tau = dt * (k + 0.5) / ncopies
    off = np.column_stack([3.0 + 0.2 * tau, np.full(ncopies, 0.8)])
    pos = np.empty((2 * ncopies, 2))
    pos[0::2], pos[1::2] = base, base + off
    atoms = cg.build.discs(pos, np.tile([1.0, 1.4], ncopies), (L, L))
    v = np.zeros((2 * ncopies, 3))
    v[0::2, 0] = 0.2
    atoms.set_velocities(v)
    atoms.arrays["angular_velocities"][:] = np.tile([0.3, -0.1], ncopies)
    atoms.calc = cg.ChiralGranular(kn=1.0, kt=100.0, zeta_n=zeta_n, zeta_t=0.5, mu=1.0,
                                   eps=0.6, nthreads=1)
    dyn = cg.DrivenDynamics(atoms, dt, scheme=scheme, check_timestep=False)
    dyn.run(int(round(T / dt)))
    eng = view(dyn)
    assert eng.npairs == 0 or not np.any(eng.pairs()[4])     # all released
    return np.column_stack([eng.vel, eng.omega * eng.radius]).reshape(ncopies, 6)


DTS = 0.01 / 2.0 ** np.arange(4)


def collision_order(scheme, zeta_n, dts=DTS):
    ref = shifted_collisions(dts[-1] / 16, scheme, zeta_n)[0]
    err = [np.sqrt(np.mean(np.sum((shifted_collisions(dt, scheme, zeta_n) - ref) ** 2, 1)))
           / np.linalg.norm(ref) for dt in dts]
    return np.polyfit(np.log(dts), np.log(err), 1)[0], err


def test_order_predicted_sliding_collision_without_normal_dashpot():
    """With zeta_n = 0 the forces are continuous at onset and release (f_n = kn delta
    starts from 0 and |f_t| <= mu_eff |f_n|), and verlet-predicted is second order through
    a whole collision with sticking, sliding in both senses and the spring reset at the
    predicted velocity (measured 2.0): the sliding logic adds no first-order error."""
    p, err = collision_order("verlet-predicted", 0.0)
    assert abs(p - 2) < 0.25, (p, err)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_order_sliding_collision_with_normal_dashpot(scheme):
    """With zeta_n > 0 the normal dashpot switches on and off with a jump of zeta_n |vn|
    (and mu_eff |f_n| with it) at onset and release, which are not located inside the step:
    the whole collision is first order for both schemes, at the same level at small steps
    (docs/model.md, docs/performance.md "Work-precision"; this was the "error floor" of
    verlet-predicted, seen through onset phases that were commensurate with the steps)."""
    p, err = collision_order(scheme, 1.0)
    assert abs(p - 1) < 0.3, (p, err)
    assert 1e-5 < err[-1] < 1e-4, err
