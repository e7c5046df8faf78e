"""Closed-form results used as references by tests, examples and the CLI."""
from __future__ import annotations

import numpy as np

__all__ = ["reduced_mass", "damping_ratio", "restitution", "contact_time",
           "critical_timestep", "odd_modulus_prediction", "ODD_SIGN"]


def reduced_mass(m1, m2):
    """m1 m2 / (m1 + m2)."""
    return m1 * m2 / (m1 + m2)


def damping_ratio(kn, zeta_n, m_eff):
    """eta = zeta_n / (2 sqrt(m_eff kn)) of the linear spring-dashpot."""
    return zeta_n / (2.0 * np.sqrt(m_eff * kn))


def restitution(kn, zeta_n, m_eff):
    """Normal restitution e = exp(-pi eta / sqrt(1 - eta^2)) of the linear spring-dashpot
    (the contact ends when the overlap returns to zero)."""
    eta = damping_ratio(kn, zeta_n, m_eff)
    if eta >= 1:
        return 0.0
    return float(np.exp(-np.pi * eta / np.sqrt(1 - eta**2)))


def contact_time(kn, zeta_n, m_eff):
    """Duration pi / omega_d of a linear spring-dashpot collision,
    omega_d = sqrt(kn/m_eff - (zeta_n / (2 m_eff))^2)."""
    w2 = kn / m_eff - (zeta_n / (2 * m_eff)) ** 2
    if w2 <= 0:
        return np.inf
    return float(np.pi / np.sqrt(w2))


def critical_timestep(kn, kt, m_min, r_min, coordination=6, zeta_n=0.0, zeta_t=0.0,
                      zeta=0.0, zeta_r=0.0, mr2_min=None, scheme="verlet"):
    """Lower bound on the velocity-Verlet stability limit (Gershgorin, with damping).

    The largest contact-network frequency obeys
    omega_max^2 <= 2 z (kn + 3 kt) / m_min for discs (I = m R^2/2, so a tangential
    contact spring acts on an effective mass m/3 through translation plus rotation);
    the dashpots give a damping rate gamma <= (2 z (zeta_n + 3 zeta_t) + zeta) / m_min
    by the same bound.  A damped oscillator integrated by Verlet with the damping at the
    (half-step or predicted) velocity is stable for
    dt < (2 / omega) (sqrt(1 + xi^2) - xi),  xi = gamma / (2 omega),
    which is what is returned.  Measured limits (docs/performance.md,
    benchmarks/stability_limit.py, kt/kn = 10..100): 0.99-1.09 x this for a binary
    contact with ``coordination=1`` (where the Gershgorin bound is exact), 1.24-1.61 x
    this for a dense triangular lattice with ``coordination=6``.
    Without damping (zeta_n = zeta_t = zeta = zeta_r = 0) this is the undamped bound
    2/omega_max.

    The substrate drags act on different degrees of freedom, so the larger of the two
    rates enters: zeta / m_min on translation and zeta_r / I_min = 2 zeta_r / (m R^2)_min
    on rotation (``mr2_min``, default m_min r_min^2).  For a strong drag xi >> 1 and the
    bound tends to 2 / gamma, the explicit-drag limit of ``scheme="verlet"`` (drag at the
    half-step velocity).  ``scheme="verlet-predicted"`` evaluates the drag at the
    predicted velocity v + (dt/2) a, which halves that limit: for a damped oscillator its
    exact limit is the formula above with xi -> 2 xi (checked to 0.2 % for
    gamma / omega = 0.1 ... 50), so the drag rate is counted twice for it.  The contact
    dashpots keep the factor 1, which the measured limits of dense packings support
    (docs/performance.md, section 4).  A 4x4 lattice at dt = 0.01 with zeta_r = 1000
    (3.2 x beyond the estimate) blows up, with zeta_r = 300 (1.0 x) it runs, and with
    verlet-predicted zeta_r = 300 (2 x) is refused (``tests/test_stability.py``).
    """
    w2 = 2.0 * coordination * (kn + 3.0 * kt) / m_min
    w = np.sqrt(w2)
    if mr2_min is None:
        mr2_min = m_min * r_min * r_min
    if scheme not in ("verlet", "verlet-predicted"):
        raise ValueError(f"scheme must be 'verlet' or 'verlet-predicted', got {scheme!r}")
    drag = max(zeta / m_min, 2.0 * zeta_r / mr2_min)
    if scheme == "verlet-predicted":
        drag *= 2.0
    gamma = 2.0 * coordination * (zeta_n + 3.0 * zeta_t) / m_min + drag
    xi = gamma / (2.0 * w)
    return float(2.0 / w * (np.sqrt(1.0 + xi * xi) - xi))


def odd_modulus_prediction(mu, eps, G, spinning=True, Omega=None):
    """Heuristic of the paper (Eq. 4): |K^o| = mu (1 - |eps|) G when Omega != 0, else 0.

    Sign convention (measured, docs/validation.md): with K^o = (C23 - C32)/2 in the basis
    of :mod:`chiralgran.strain` and angles counterclockwise positive, a clockwise spin
    (Omega < 0, which eps > 0 gives) goes with K^o > 0, as in the paper (eps = 0.6:
    clockwise spin and K^o ~ +0.4 G).  With ``Omega`` given, the prediction carries that
    sign (+ for Omega < 0, - for Omega > 0); without it, the magnitude is returned.
    """
    if not spinning:
        return 0.0
    mag = mu * (1.0 - abs(eps)) * G   # mirror symmetry: eps -> -eps flips the sign only
    if Omega is None:
        return mag
    return mag * ODD_SIGN * (-1.0 if Omega > 0 else 1.0)


#: sign of K^o for a clockwise spin (Omega < 0)
ODD_SIGN = 1.0
