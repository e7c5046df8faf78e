"""Slow, independent NumPy reference for one velocity-Verlet step of docs/model.md.

Written from the document (sections "Contact geometry", "Contact law", "Tangential
spring", "Equations of motion", "Time integration", "Observables"), not from the Cython:
brute-force O(N^2) minimum-image pairs in a general cell H (columns = cell vectors), no
neighbour list, no wrapping, no box flips.  Meant to be read next to the document.

Where the document is silent or was found to differ from the engine, the choice is
marked ``NOTE``.

State (a plain dict; :func:`state_from_engine` builds one from ``Engine.get_state()``):

    pos, vel (N, 2); theta, omega (N,); radius, mass, inertia (N,)
    force (N, 2), torque (N,)      total F_n, tau_n used by the first half kick
    ext_force (N, 2), ext_torque (N,)
    history  {(i, j): (s, in_contact)} with i < j
    t        time t_n;  dt
    href     2x2 reference cell;  pbc (2,) bools
    drive    dict(kind 0/1/2 (none/sin/linear), amp, omega, phase, E (2x2),
                  cell_follows (H(t) = D(t) href), sllod)
    rref     (2,) reference point of the drive

Params: kn, kt, zeta_n, zeta_t, mu, eps, zeta, zeta_r, rdrag_flow (rotational drag relative
to the streaming rotation rate (L_yx - L_xy)/2 of a SLLOD drive), and ``rates`` (see
:func:`drive_rates`).
"""
from __future__ import annotations

import itertools

import numpy as np

SCHEMES = ("verlet", "verlet-predicted")


# ----------------------------------------------------------------------------- drive
def drive_g(drive, t):
    """(g, g', g'') of D(t) = I + g(t) E."""
    kind, A, w, ph = drive["kind"], drive["amp"], drive["omega"], drive["phase"]
    if kind == 1:
        return A * np.sin(w * t + ph), A * w * np.cos(w * t + ph), -A * w * w * np.sin(w * t + ph)
    if kind == 2:
        return A * t, A, 0.0
    return 0.0, 0.0, 0.0


def drive_D(drive, t):
    return np.eye(2) + drive_g(drive, t)[0] * np.asarray(drive["E"], float)


def drive_rates(drive, t, dt, velocity, rates):
    """(V, L, A) at time t for velocities of type ``velocity``.

    V plays dD/dt: image velocities are V href k, the streaming velocity gradient is
    L = V D^-1, and A plays D'' D^-1 (the SLLOD acceleration gradient).

    rates="analytic": the SM's rates V = D'(t), A = D''(t) D^-1 for every velocity type.
    rates="discrete": the rates of docs/model.md ("Drive rates") and of the engine
        (``drive_rates`` in _cell.pxd): finite differences of D that make velocity Verlet
        carry an affine state exactly with the cell:
            velocity "full" (compute, v_n):          V = (D(t+dt) - D(t-dt)) / 2dt
            velocity "half" (v_{n+1/2}):             V = (D(t) - D(t-dt)) / dt
            velocity "predicted" (v* = v_{n+1/2} + dt/2 a_n):
                                                     V = (3D(t) - 4D(t-dt) + D(t-2dt)) / 2dt
            A = (D(t+dt) - 2D(t) + D(t-dt)) / dt^2 D(t)^-1
        Each is the exact velocity of an affine motion r = D(t) X under Verlet.
    """
    E = np.asarray(drive["E"], float)
    D = drive_D(drive, t)
    Dinv = np.linalg.inv(D)
    if rates == "analytic":
        _, gd, gdd = drive_g(drive, t)
        V = gd * E
        A = (gdd * E) @ Dinv
    elif rates == "discrete":
        Dm, Dp = drive_D(drive, t - dt), drive_D(drive, t + dt)
        if velocity == "full":
            V = (Dp - Dm) / (2 * dt)
        elif velocity == "half":
            V = (D - Dm) / dt
        elif velocity == "predicted":
            V = (3 * D - 4 * Dm + drive_D(drive, t - 2 * dt)) / (2 * dt)
        else:
            raise ValueError(velocity)
        A = ((Dp - 2 * D + Dm) / dt**2) @ Dinv
    else:
        raise ValueError(f"rates must be 'analytic' or 'discrete', got {rates!r}")
    return V, V @ Dinv, A


def cell_at(state, t):
    """H(t): D(t) href for a Lees-Edwards drive, else href."""
    d = state["drive"]
    href = np.asarray(state["href"], float)
    return drive_D(d, t) @ href if d["cell_follows"] else href.copy()


def image_rate(state, t, velocity, rates):
    """The matrix W with image velocity W k (for k in lattice units): V href, or 0."""
    d = state["drive"]
    if not d["cell_follows"]:
        return np.zeros((2, 2))
    return drive_rates(d, t, state["dt"], velocity, rates)[0] @ np.asarray(state["href"], float)


# ----------------------------------------------------------------------------- pairs
def contacts(pos, radius, H, pbc):
    """All overlapping pairs (i, j, k) with i < j, brute force over images.

    r_ij = r_i - r_j - H k.  Several images of k0 = round(H^-1 (r_i - r_j)) are tried
    because rounding fractional coordinates is not the minimum image in a tilted cell.
    """
    Hinv = np.linalg.inv(H)
    out = []
    n = len(pos)
    shifts = [np.array(s) for s in itertools.product((-1, 0, 1), repeat=2)]
    for i in range(n):
        for j in range(i + 1, n):
            dr0 = pos[i] - pos[j]
            k0 = np.where(pbc, np.rint(Hinv @ dr0), 0.0)
            found = []
            for s in shifts:
                k = k0 + np.where(pbc, s, 0)
                if any(np.array_equal(k, f) for f in found):
                    continue
                dr = dr0 - H @ k
                if dr @ dr < (radius[i] + radius[j]) ** 2:
                    found.append(k)
            assert len(found) <= 1, f"pair {i},{j} overlaps two images: cell too small"
            if found:
                out.append((i, j, found[0]))
    return out


def kinematics(ri, rj, vi, vj, wi, wj, Ri, Rj, H, W, k):
    """Contact geometry of docs/model.md: n, t, d, delta, lever arms, v_c, vn, vt."""
    dr = ri - rj - H @ k
    d = np.sqrt(dr @ dr)
    n = dr / d
    t = np.array([-n[1], n[0]])                     # t = z x n
    ai, aj = Ri * d / (Ri + Rj), Rj * d / (Ri + Rj)
    vcc = vi - vj - W @ k                           # centre velocity of i rel. j's image
    vc = vcc - (ai * wi + aj * wj) * t              # contact-point velocity of i rel. j
    return dict(dr=dr, d=d, n=n, t=t, delta=Ri + Rj - d, ai=ai, aj=aj,
                vn=vc @ n, vt=vc @ t, vtc=vcc @ t)


def frictionless(p):
    return p["mu"] == 0.0 or (p["kt"] == 0.0 and p["zeta_t"] == 0.0)


def chiral_sense(p, f_trial, vt, vtc):
    """Sense of the sliding threshold mu (1 + eps sense), docs/model.md "Chiral sense".

    "force": the sign of the trial force (a trial force ft > 0 resists sliding with
    vt < 0, i's contact point clockwise around j, (v_c x r_ij).z > 0: sense +1);
    "velocity": +1 when the contact point of i slides clockwise around j (vt < 0), -1 when
    vt > 0, the trial force for vt = 0; "centre-velocity": the same with the tangential
    part vtc of v_i - v_j (no spin term)."""
    rule = p.get("sense", "force")
    if rule == "force":
        return float(np.sign(f_trial))
    v = vt if rule == "velocity" else vtc
    return 1.0 if v < 0 else (-1.0 if v > 0 else float(np.sign(f_trial)))


def contact_law(p, delta, vn, vt, s_trial, vtc=0.0):
    """Normal spring-dashpot and chiral Coulomb friction.  Returns (fn, ft, s, code);
    code 1 sticking, 2 sliding with sense +1 (mu(1+eps)), 3 sliding with sense -1.

    truncation "total" (default) caps -kt s - zeta_t vt; "spring" caps -kt s and adds the
    dashpot -zeta_t vt after the cap."""
    fn = p["kn"] * delta - p["zeta_n"] * vn         # dashpot not clipped
    if frictionless(p):
        return fn, 0.0, 0.0, 1
    if p.get("truncation", "total") == "spring":
        fs = -p["kt"] * s_trial
        sense = chiral_sense(p, fs, vt, vtc)
        limit = p["mu"] * (1.0 + p["eps"] * sense) * abs(fn)
        if abs(fs) > limit:
            fs = np.copysign(limit, fs)
            return fn, fs - p["zeta_t"] * vt, -fs / p["kt"], 2 if sense > 0 else 3
        return fn, fs - p["zeta_t"] * vt, s_trial, 1
    ft = -p["kt"] * s_trial - p["zeta_t"] * vt
    sense = chiral_sense(p, ft, vt, vtc)
    limit = p["mu"] * (1.0 + p["eps"] * sense) * abs(fn)
    if abs(ft) > limit:
        ft = np.copysign(limit, ft)
        s = -(ft + p["zeta_t"] * vt) / p["kt"] if p["kt"] > 0 else 0.0
        return fn, ft, s, 2 if sense > 0 else 3
    return fn, ft, s_trial, 1


# ----------------------------------------------------------------------------- forces
def _evaluate(state, params, pos, vel, omega, t, velocity, spring=None):
    """Contact and one-body forces at (pos, t) with dashpot velocities (vel, omega).

    spring: None for a non-stepping evaluation (committed s), else a callable
    (i, j, k, kin) -> increment ds of the tangential spring over the step.
    """
    rates = params.get("rates", "analytic")
    H = cell_at(state, t)
    W = image_rate(state, t, velocity, rates)
    R = np.asarray(state["radius"], float)
    n = len(pos)
    fric = not frictionless(params)
    fc = np.zeros((n, 2))
    tc = np.zeros(n)
    sraw = np.zeros((2, 2))
    energy = 0.0
    pairs, hist = {}, {}
    for i, j, k in contacts(pos, R, H, state["pbc"]):
        c = kinematics(pos[i], pos[j], vel[i], vel[j], omega[i], omega[j], R[i], R[j], H, W, k)
        s0, on = state["history"].get((i, j), (0.0, False))
        s0 = s0 if (on and fric) else 0.0           # a new contact starts from s = 0
        s_trial = s0 + (spring(i, j, k, c) if (spring is not None and fric) else 0.0)
        fn, ft, s, code = contact_law(params, c["delta"], c["vn"], c["vt"], s_trial,
                                      vtc=c["vtc"])
        f = fn * c["n"] + ft * c["t"]               # force on i; j gets -f
        fc[i] += f
        fc[j] -= f
        tc[i] -= c["ai"] * ft
        tc[j] -= c["aj"] * ft
        sraw += np.outer(f, c["dr"])                # sum over contacts f^a r^b
        energy += 0.5 * params["kn"] * c["delta"] ** 2 + 0.5 * params["kt"] * s ** 2 * fric
        pairs[(i, j)] = dict(fn=fn, ft=ft, s=s, code=code, k=k, f=f, **c)
        hist[(i, j)] = (s, True)                    # open contacts are erased
    # one-body terms
    ext_f = np.asarray(state["ext_force"], float)
    ext_t = np.asarray(state["ext_torque"], float)
    loads = bool(np.any(ext_f) or np.any(ext_t))
    fo = np.zeros((n, 2))
    to = np.zeros(n)
    d = state["drive"]
    rr = pos - np.asarray(state["rref"], float)
    if d["sllod"]:
        _, L, A = drive_rates(d, t, state["dt"], velocity, rates)
    else:
        L = A = np.zeros((2, 2))
    fo -= params["zeta"] * (vel - rr @ L.T)         # drag relative to L (r - r_ref)
    fo += np.asarray(state["mass"], float)[:, None] * (rr @ A.T)
    if fric or loads:
        # NOTE: rotational drag acts whenever rotation is integrated (doc: frictionless
        # mode has no angular integration; with external loads the engine rotates).
        w = 0.5 * (L[1, 0] - L[0, 1]) if params.get("rdrag_flow", False) else 0.0
        to -= params["zeta_r"] * (omega - w)
    fo += ext_f
    to += ext_t
    area = abs(np.linalg.det(H))
    return dict(contact_force=fc, contact_torque=tc, onebody_force=fo, onebody_torque=to,
                force=fc + fo, torque=tc + to, pairs=pairs, history=hist,
                stress_raw=sraw, stress_full=-sraw / area, energy=energy, H=H)


def rotates(state, params):
    """Angular integration: with friction, or (NOTE, as the engine) with external loads."""
    return (not frictionless(params)) or bool(np.any(state["ext_force"])
                                                or np.any(state["ext_torque"]))


def reference_forces(state, params):
    """Non-stepping evaluation (as ``ChiralGranular.get_forces()``): committed history,
    full-step velocities, no history update."""
    return _evaluate(state, params, np.asarray(state["pos"], float),
                     np.asarray(state["vel"], float), np.asarray(state["omega"], float),
                     state["t"], "full")


def reference_step(state, params, dt, scheme):
    """One velocity-Verlet step (docs/model.md, "Time integration").  Returns a new state
    dict with the same keys plus the evaluation results (pairs, stress, ...)."""
    if scheme not in SCHEMES:
        raise ValueError(scheme)
    assert dt == state["dt"]
    rates = params.get("rates", "analytic")
    m = np.asarray(state["mass"], float)
    inertia = np.asarray(state["inertia"], float)
    rot = rotates(state, params)
    F, tau = np.asarray(state["force"], float), np.asarray(state["torque"], float)
    # 1. half kick
    vh = state["vel"] + 0.5 * dt * F / m[:, None]
    wh = state["omega"] + (0.5 * dt * tau / inertia if rot else 0.0)
    # 2. drift; the cell is a function of time
    pos1 = state["pos"] + dt * vh
    th1 = state["theta"] + (dt * wh if rot else 0.0)
    t0, t1 = state["t"], state["t"] + dt
    R = np.asarray(state["radius"], float)
    if scheme == "verlet":
        # every velocity-dependent term and ds = dt vt use v_{n+1/2} at r_{n+1}
        vs, ws, velocity = vh, wh, "half"

        def spring(i, j, k, c):
            return dt * c["vt"]
    else:
        # dashpots, sense and drag use v* = v_{n+1/2} + dt/2 F_n/m; the spring uses the
        # half-step velocity at the mid-step geometry r_ij - dt/2 v_ij,{n+1/2}, image
        # velocity (H_{n+1} - H_n)/dt.
        vs = vh + 0.5 * dt * F / m[:, None]
        ws = wh + (0.5 * dt * tau / inertia if rot else 0.0)
        velocity = "predicted"
        H1 = cell_at(state, t1)
        if rates == "analytic":
            Wh = (H1 - cell_at(state, t0)) / dt
        else:
            Wh = image_rate(state, t1, "half", rates)   # identical: (D_{n+1}-D_n) href/dt

        def spring(i, j, k, c):
            vij = vh[i] - vh[j] - Wh @ k
            rm = c["dr"] - 0.5 * dt * vij
            dm = np.sqrt(rm @ rm)
            tm = np.array([-rm[1], rm[0]]) / dm
            # NOTE: lever arms also at the mid-step geometry (doc: "at the mid-step
            # geometry"; the engine does the same)
            vtm = vij @ tm - dm / (R[i] + R[j]) * (R[i] * wh[i] + R[j] * wh[j])
            return dt * vtm

    # 3. forces at r_{n+1}, t_{n+1}
    ev = _evaluate(state, params, pos1, vs, ws, t1, velocity, spring)
    # 4. second half kick
    v1 = vh + 0.5 * dt * ev["force"] / m[:, None]
    w1 = wh + (0.5 * dt * ev["torque"] / inertia if rot else 0.0)
    new = dict(state)
    new.update(pos=pos1, vel=v1, theta=th1, omega=w1, force=ev["force"], torque=ev["torque"],
               history=ev["history"], t=t1)
    new.update({k: ev[k] for k in ("contact_force", "contact_torque", "onebody_force",
                                   "onebody_torque", "pairs", "stress_raw", "stress_full",
                                   "energy", "H")})
    return new


# ----------------------------------------------------------------------------- adapter
def state_from_engine(eng):
    """(state, params) of the reference from a chiralgran Engine (via get_state)."""
    g = eng.get_state()
    force = g["forces"] + (g["onebody"][:, :2] if g["have_onebody"] else 0.0)
    torque = g["torques"] + (g["onebody"][:, 2] if g["have_onebody"] else 0.0)
    hist = {(int(i), int(j)): (float(s), bool(st != 0))
            for i, j, s, st in zip(g["pair_i"], g["pair_j"], g["pair_s"], g["pair_state"])}
    state = dict(pos=g["pos"], vel=g["vel"], theta=g["theta"], omega=g["omega"],
                 radius=g["radius"], mass=g["mass"], inertia=g["inertia"],
                 force=np.array(force), torque=np.array(torque),
                 ext_force=g["ext_force"] if g["use_ext"] else np.zeros_like(g["ext_force"]),
                 ext_torque=g["ext_torque"] if g["use_ext"] else np.zeros_like(g["ext_torque"]),
                 history=hist, t=g["t"], dt=g["dt"], href=g["href"],
                 pbc=np.array(g["pbc"], bool),
                 drive=dict(kind=g["gkind"], amp=g["gamp"], omega=g["gomega"],
                            phase=g["gphase"], E=g["E"], cell_follows=g["cell_follows_drive"],
                            sllod=g["sllod"]),
                 rref=g["rref"])
    params = {k: g[k] for k in ("kn", "kt", "zeta_n", "zeta_t", "mu", "eps", "zeta", "zeta_r",
                                "rdrag_flow")}
    params["sense"] = ("force", "velocity", "centre-velocity")[int(g.get("sense_rule", 0))]
    params["truncation"] = ("total", "spring")[int(g.get("trunc", 0))]
    return state, params
