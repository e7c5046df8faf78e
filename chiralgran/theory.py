"""Closed-form results used as references by tests, examples and the CLI."""
from __future__ import annotations

import numpy as np

# continuum consequences: docs/model.md, "Continuum consequences"
__all__ = [
    "ODD_SIGN",
    "acoustic_matrix",
    "box_mean_rotation",
    "contact_time",
    "critical_timestep",
    "critical_wavenumber",
    "cycle_work",
    "damping_ratio",
    "green_displacement",
    "isotropic_tensor",
    "kelvin_displacement",
    "mean_rotation_angle",
    "odd_cycle_work",
    "odd_modulus_prediction",
    "odd_wave_discriminant",
    "periodic_displacement",
    "periodic_green",
    "reduced_mass",
    "relative_l2",
    "restitution",
    "rotation_angle",
    "signed_area",
    "stiffness_tensor",
    "wave_growth_rates",
]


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


# ---------------------------------------------------------------------------------------
# Continuum consequences of odd elasticity (docs/model.md, "Continuum consequences")
# ---------------------------------------------------------------------------------------
# sigma_ij = sum_a s_a T_a[i, j] and e_b = sum_kl E_b[k, l] u_kl (basis of chiralgran.strain)
_T = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, -1.0], [1.0, 0.0]],
               [[1.0, 0.0], [0.0, -1.0]], [[0.0, 1.0], [1.0, 0.0]]])
_E = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [-1.0, 0.0]],
               [[1.0, 0.0], [0.0, -1.0]], [[0.0, 1.0], [1.0, 0.0]]])
_EPS2 = np.array([[0.0, 1.0], [-1.0, 0.0]])      # eps_xy = +1


def isotropic_tensor(B, G, Ko, A=0.0, Ke=0.0, Gamma=0.0):
    """4x4 tensor C_ab (SM Eq. constitutive_full) of an isotropic odd solid.

    Rows: stresses (s0..s3), columns: strains (e0..e3) of :mod:`chiralgran.strain`;
    C = [[B, 0, 0, 0], [A, Gamma, 0, 0], [0, 0, G, Ke + Ko], [0, 0, Ke - Ko, G]].
    """
    return np.array([[B, 0.0, 0.0, 0.0], [A, Gamma, 0.0, 0.0],
                     [0.0, 0.0, G, Ke + Ko], [0.0, 0.0, Ke - Ko, G]], float)


def stiffness_tensor(C):
    """C_ijkl (2, 2, 2, 2) with sigma_ij = C_ijkl u_kl, u_kl = d_l u_k, of a 4x4 C_ab."""
    C = np.asarray(C, float)
    if C.shape != (4, 4):
        raise ValueError(f"C must be a 4x4 matrix in the basis e0..e3, got shape {C.shape}")
    if not np.all(np.isfinite(C)):
        raise ValueError("C contains NaN or inf: pass a fully measured 4x4 tensor "
                         "(ElasticTensor with modes=(0, 1, 2, 3))")
    return np.einsum("aij,ab,bkl->ijkl", _T, C, _E)


def acoustic_matrix(kx, ky, C):
    """M_ik(k) = C_ijkl k_j k_l, shape (..., 2, 2) for wave vectors of shape (...).

    Force balance d_j sigma_ij + f_i = 0 reads M(k) u(k) = f(k) in Fourier space.
    """
    Cijkl = stiffness_tensor(C)
    k = np.stack(np.broadcast_arrays(np.asarray(kx, float), np.asarray(ky, float)), -1)
    return np.einsum("ijkl,...j,...l->...ik", Cijkl, k, k)


def _force(force):
    F = np.asarray(force, float).reshape(-1)
    if F.shape != (2,) or not np.all(np.isfinite(F)):
        raise ValueError(f"force must be a finite 2-vector (fx, fy), got {force!r}")
    return F


def green_displacement(x, y, force, B, G, Ko, a=1.0):
    """Displacement of a point force F delta(r) at the origin of an infinite isotropic odd
    medium (A = 0), the solution of (B d_i d_j + (G delta_ij + Ko eps_ij) d^2) u_j =
    -F_i delta(r) with eps_xy = +1 (SM Eq. green_de; derivation in docs/model.md):

        u = [-(B/2 + G) ln(r/a) F + (B/2) r_hat (r_hat . F) + Ko ln(r/a) eps F] / (2 pi D),
        D = G (B + G) + Ko^2,  (eps F) = (F_y, -F_x).

    The 2D log fixes u only up to a constant (a rigid translation): ``a`` is the radius at
    which the isotropic log term vanishes.

    Parameters
    ----------
    x, y : array_like
        Positions relative to the force (length), any broadcastable shapes.
    force : array_like, shape (2,)
        F (force).
    B, G, Ko : float
        Bulk, shear and odd moduli (force / length in 2D).
    a : float
        Cut-off length of the logarithm.

    Returns
    -------
    ux, uy : ndarray
        Shape of ``x`` and ``y`` broadcast; NaN at r = 0.
    """
    F = _force(force)
    if not a > 0:
        raise ValueError(f"cut-off a must be > 0, got {a!r}")
    D = G * (B + G) + Ko * Ko
    if not D > 0:
        raise ValueError(f"G (B + G) + Ko^2 must be > 0 for a solvable medium, got {D!r}")
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    r2 = x * x + y * y
    with np.errstate(divide="ignore", invalid="ignore"):
        L = 0.5 * np.log(r2 / (a * a))
        rf = (x * F[0] + y * F[1]) / r2          # (r . F) / r^2
        ux = -(0.5 * B + G) * L * F[0] + 0.5 * B * x * rf + Ko * L * F[1]
        uy = -(0.5 * B + G) * L * F[1] + 0.5 * B * y * rf - Ko * L * F[0]
    bad = r2 == 0
    ux, uy = np.where(bad, np.nan, ux), np.where(bad, np.nan, uy)
    return ux / (2 * np.pi * D), uy / (2 * np.pi * D)


def kelvin_displacement(x, y, force, mu, lam, a=1.0):
    """Kelvin's solution of a point force in an infinite isotropic (even) plane, in the
    textbook plane-strain form u_i = F_j [-(3 - 4 nu) delta_ij ln(r/a) + r_i r_j / r^2]
    / (8 pi mu (1 - nu)), nu = lam / (2 (lam + mu)), for the 2D Lame constants ``mu`` = G
    and ``lam`` = B - G of mu d^2 u + (lam + mu) grad div u = -F delta(r).
    Same shapes as :func:`green_displacement` (an independent reference for Ko = 0)."""
    F = _force(force)
    nu = lam / (2.0 * (lam + mu))
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    r2 = x * x + y * y
    with np.errstate(divide="ignore", invalid="ignore"):
        L = 0.5 * np.log(r2 / (a * a))
        rr = np.stack([[x * x / r2, x * y / r2], [x * y / r2, y * y / r2]])
        c = 1.0 / (8 * np.pi * mu * (1 - nu))
        u = [c * sum((-(3 - 4 * nu) * (i == j) * L + rr[i, j]) * F[j] for j in range(2))
             for i in range(2)]
    bad = r2 == 0
    return np.where(bad, np.nan, u[0]), np.where(bad, np.nan, u[1])


def _cell_lengths(cell):
    Lx, Ly = (float(v) for v in np.asarray(cell, float).reshape(-1)[:2])
    if not (Lx > 0 and Ly > 0):
        raise ValueError(f"cell must be (Lx, Ly) > 0 (a rectangular periodic cell), got {cell!r}")
    return Lx, Ly


def _spectrum(cell, force, C, shape):
    """Wave vectors (kx, ky) of the grid and u(k) = M(k)^-1 F for 0 < |n_x| < Nx/2 etc.;
    the k = 0 and the Nyquist modes are zero."""
    Lx, Ly = _cell_lengths(cell)
    nx, ny = (int(v) for v in shape)
    if nx < 4 or ny < 4:
        raise ValueError(f"grid shape must be at least (4, 4), got {shape!r}")
    F = _force(force)
    mx, my = np.fft.fftfreq(nx, 1.0 / nx), np.fft.fftfreq(ny, 1.0 / ny)
    kx, ky = np.meshgrid(2 * np.pi * mx / Lx, 2 * np.pi * my / Ly, indexing="ij")
    keep = np.ones((nx, ny), bool)
    keep[0, 0] = False
    if nx % 2 == 0:
        keep[nx // 2, :] = False
    if ny % 2 == 0:
        keep[:, ny // 2] = False
    M = acoustic_matrix(kx[keep], ky[keep], C)
    uk = np.zeros((nx, ny, 2), complex)
    uk[keep] = np.linalg.solve(M, np.broadcast_to(F, (len(M), 2))[..., None])[..., 0]
    return kx, ky, uk


def periodic_green(cell, force, C, shape=(128, 128)):
    """Point-force displacement in a periodic rectangular cell by FFT.

    Solves C_ijkl d_j d_l u_k = -(F delta(r) - F / A) (a point force at the origin and the
    uniform body force that cancels it, i.e. the k = 0 mode of the force removed) with
    <u> = 0 (the k = 0 mode of u removed).  This is what a periodic simulation does when the
    loaded disc gets F and every disc -F/N and the mean displacement is subtracted
    (docs/model.md).  The spectrum is band-limited (Nyquist modes dropped).

    Parameters
    ----------
    cell : (Lx, Ly)
        Cell lengths (length).
    force : array_like, shape (2,)
    C : array_like, shape (4, 4)
        Elastic tensor in the basis e0..e3 (e.g. :func:`isotropic_tensor` or
        ``ElasticTensor.C``).
    shape : (nx, ny)
        Grid points; grid node (0, 0) is the force.

    Returns
    -------
    x, y, ux, uy : ndarray, shape (nx, ny)
        Node positions in [0, L) and the displacement there.
    """
    Lx, Ly = _cell_lengths(cell)
    _kx, _ky, uk = _spectrum(cell, force, C, shape)
    nx, ny = uk.shape[:2]
    u = np.fft.ifft2(uk, axes=(0, 1)).real * (nx * ny / (Lx * Ly))
    x, y = np.meshgrid(np.arange(nx) * Lx / nx, np.arange(ny) * Ly / ny, indexing="ij")
    return x, y, u[..., 0], u[..., 1]


def periodic_displacement(points, cell, force, C, shape=(128, 128), chunk=4096):
    """The band-limited periodic solution of :func:`periodic_green` evaluated at arbitrary
    ``points`` (N, 2) relative to the force (Fourier series of the same spectrum).

    Returns
    -------
    ux, uy : ndarray, shape (N,)
    """
    Lx, Ly = _cell_lengths(cell)
    kx, ky, uk = _spectrum(cell, force, C, shape)
    keep = np.any(uk != 0, axis=-1)
    kv = np.column_stack([kx[keep], ky[keep]])
    uv = uk[keep]
    p = np.asarray(points, float)[:, :2]
    out = np.empty((len(p), 2))
    for s in range(0, len(p), chunk):
        ph = np.exp(1j * p[s:s + chunk] @ kv.T)
        out[s:s + chunk] = (ph @ uv).real / (Lx * Ly)
    return out[:, 0], out[:, 1]


def rotation_angle(ux, uy, force, form="arctan"):
    """Angle u_phi of the displacement relative to the force direction (rad, ccw > 0).

    ``form="arctan"``: arctan(u_perp / u_par) in (-pi/2, pi/2), the SM's form, which treats a
    displacement against the force like one along it (the angle of the axis);
    ``form="atan2"``: atan2(u_perp, u_par) in (-pi, pi], the angle of the vector.
    """
    F = _force(force)
    f = F / np.linalg.norm(F)
    ux, uy = np.asarray(ux, float), np.asarray(uy, float)
    par = ux * f[0] + uy * f[1]
    perp = uy * f[0] - ux * f[1]
    if form == "arctan":
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.arctan(perp / par)
    if form == "atan2":
        return np.arctan2(perp, par)
    raise ValueError(f"form must be 'arctan' or 'atan2', got {form!r}")


def mean_rotation_angle(ux, uy, force, form="arctan"):
    """<u_phi>: mean of :func:`rotation_angle` over the given points (NaNs ignored)."""
    return float(np.nanmean(rotation_angle(ux, uy, force, form)))


def box_mean_rotation(B, G, Ko, cell, a=1.0, n=200, form="arctan", force=(1.0, 0.0)):
    """<u_phi> of the infinite-medium solution :func:`green_displacement` over the box
    [-Lx/2, Lx/2] x [-Ly/2, Ly/2] (SM), midpoint rule on n x n cells (r = 0 never hit)."""
    Lx, Ly = _cell_lengths(cell)
    x = (np.arange(n) + 0.5) / n * Lx - Lx / 2
    y = (np.arange(n) + 0.5) / n * Ly - Ly / 2
    X, Y = np.meshgrid(x, y, indexing="ij")
    ux, uy = green_displacement(X, Y, force, B, G, Ko, a)
    return mean_rotation_angle(ux, uy, force, form)


def relative_l2(u, v):
    """||u - v|| / ||u|| over all entries (e.g. (N, 2) displacements of all discs)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    return float(np.linalg.norm(u - v) / np.linalg.norm(u))


def signed_area(e2, e3):
    """Signed area of the closed polygon (e2_k, e3_k) (shoelace), > 0 for a loop that is
    counterclockwise in the (e2, e3) plane (e2 to the right, e3 up)."""
    a, b = np.asarray(e2, float), np.asarray(e3, float)
    return float(0.5 * np.sum(a * np.roll(b, -1) - np.roll(a, -1) * b))


def cycle_work(strains, stresses):
    """W = (1/2) oint sigma_a de_a of a closed polygonal strain loop (SM, "Elastic engine
    cycles"), trapezoid rule on each edge (exact for a linear stress-strain law).

    Parameters
    ----------
    strains : array_like, shape (K, 4)
        Vertices e_k (e0..e3) in loop order; the loop closes from the last to the first.
    stresses : array_like, shape (K, 4)
        Time-averaged stresses (s0..s3) at the vertices (force / length).

    Returns
    -------
    float
        W (force / length).  With the tension-positive stress, oint sigma_ij du_ij is the
        work done on the material per unit area; in the (e2, e3) plane it equals
        oint (s2 de2 + s3 de3) = 2 W.  For an odd law W = -Ko x (signed area), so a
        counterclockwise (e2 -> e3) loop with Ko > 0 has W < 0: the material does work
        (:func:`odd_cycle_work`).
    """
    e = np.asarray(strains, float)
    s = np.asarray(stresses, float)
    if e.ndim != 2 or e.shape[1] != 4 or s.shape != e.shape:
        raise ValueError(f"strains and stresses must both have shape (K, 4), got {e.shape} "
                         f"and {s.shape}")
    de = np.roll(e, -1, axis=0) - e
    sm = 0.5 * (s + np.roll(s, -1, axis=0))
    return float(0.5 * np.sum(sm * de))


def odd_cycle_work(Ko, area):
    """W = (1/2) oint sigma_a de_a = -Ko x ``area`` of a loop in the (e2, e3) plane with the
    signed area ``area`` (:func:`signed_area`); the SM's "W = Ko x area" is the magnitude,
    the work the material gives per unit area per cycle in the SM's normalisation (the
    mechanical work oint sigma_ij du_ij is twice it)."""
    return -float(Ko) * float(area)


def odd_wave_discriminant(B, G, Ko, A=0.0):
    """Delta = Ko (Ko - A) - (B/2)^2.  The acoustic matrix of an isotropic odd solid has the
    eigenvalues k^2 [(B/2 + G) +- sqrt(-Delta)]: for Delta > 0 they are complex and the
    elastic waves are odd ("active", SM "Stability"); for Delta <= 0 they are real."""
    return float(Ko) * (float(Ko) - float(A)) - 0.25 * float(B) ** 2


def wave_growth_rates(kx, ky, C, density, drag=0.0, damping=None):
    """Rates s of the plane waves u ~ exp(i k.r + s t) of the time-averaged continuum
    rho u'' = -drag u' - D(k) u' - M(k) u  (Re s > 0: growing).

    Parameters
    ----------
    kx, ky : array_like
        Wave vectors (1/length), same shape (...).
    C : array_like, shape (4, 4)
        Elastic tensor (basis e0..e3).
    density : float
        Areal mass density rho = N m / A (mass / length^2); 0 means overdamped
        (then ``drag`` or ``damping`` must be > 0).
    drag : float
        Substrate drag per unit area, zeta N / A (mass / (length^2 time)).
    damping : array_like, shape (4, 4), optional
        A viscosity tensor in the basis e0..e3 (stress = damping . strain rate),
        D_ik = eta_ijkl k_j k_l, e.g. the contact dashpots.

    Returns
    -------
    ndarray, shape (..., 4) complex (density > 0) or (..., 2) (overdamped)
    """
    M = acoustic_matrix(kx, ky, C)
    shp = M.shape[:-2]
    M = M.reshape(-1, 2, 2)
    D = np.broadcast_to(float(drag) * np.eye(2), M.shape).copy()
    if damping is not None:
        D += acoustic_matrix(kx, ky, damping).reshape(-1, 2, 2)
    if density == 0:
        return np.linalg.eigvals(-np.linalg.solve(D, M)).reshape(shp + (2,))
    if not density > 0:
        raise ValueError(f"density must be >= 0, got {density!r}")
    comp = np.zeros((len(M), 4, 4))
    comp[:, :2, 2:] = np.eye(2)
    comp[:, 2:, :2] = -M / density
    comp[:, 2:, 2:] = -D / density
    return np.linalg.eigvals(comp).reshape(shp + (4,))


def critical_wavenumber(B, G, Ko, A, density, drag):
    """Isotropic odd solid with inertia and substrate drag: the waves grow for |k| > k_c,
    k_c^2 = drag^2 (B/2 + G) / (density Delta) with Delta = :func:`odd_wave_discriminant`
    (from Re s > 0 <=> drag^2 Re(lambda) < density Im(lambda)^2 for the eigenvalue lambda of
    M(k)).  Returns inf when Delta <= 0 (stable at every k) and 0 without drag."""
    d = odd_wave_discriminant(B, G, Ko, A)
    if d <= 0:
        return np.inf
    return float(np.sqrt(drag ** 2 * (0.5 * B + G) / (density * d)))
