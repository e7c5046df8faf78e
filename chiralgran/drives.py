"""Drives: homogeneous deformations of the cell (or of wall particles) as functions of time.

A drive is a deformation gradient D(t) = I + g(t) E with a scalar protocol g(t) and a
constant 2x2 direction E; it provides D, dD/dt and d2D/dt2.  How the drive acts:

* ``OscillatoryShear`` / ``SteadyShear``: the cell follows, H(t) = D(t) H_ref
  (Lees-Edwards), and mobile particles obey the lab-frame SLLOD equation of the SM,
  m r'' = F - zeta (r' - L (r - r_ref)) + m A (r - r_ref),
  with L = D' D^-1 (streaming velocity gradient) and A = D'' D^-1.
* ``BoundaryShear``: the cell is fixed; the top and bottom layers become walls that follow
  r_i(t) = r_ref + D(t) (r_i(0) - r_ref) and are not integrated.
* ``NoDrive``: nothing.

``r_ref`` is the centre of mass at the start of the run, so that the drive exerts no net
force on the centre of mass (the "y measured from the centre" of the SM).
"""
from __future__ import annotations

import numpy as np

__all__ = ["Drive", "NoDrive", "OscillatoryShear", "SteadyShear", "BoundaryShear",
           "SIMPLE_SHEAR_XY"]

#: direction of simple shear along x with gradient along y: u_x = gamma * y
SIMPLE_SHEAR_XY = np.array([[0.0, 1.0], [0.0, 0.0]])

_KIND = {"none": 0, "sin": 1, "linear": 2}


class Drive:
    """Base class: D(t) = I + g(t) E.

    Parameters
    ----------
    protocol : {"none", "sin", "linear"}
        g(t) = amplitude*sin(omega t + phase), amplitude*t, or 0.
    amplitude : float
        Strain amplitude (sin) or strain rate (linear, 1/time).
    omega : float
        Angular frequency (1/time), for "sin".
    phase : float
        Phase (rad), for "sin".
    direction : array_like (2, 2)
        E; simple shear u_x = g y by default.
    deforms_cell, sllod, walls : bool
        How the drive acts (see module docstring).
    """

    deforms_cell = False
    sllod = False
    walls = False

    def __init__(self, protocol="none", amplitude=0.0, omega=0.0, phase=0.0,
                 direction=SIMPLE_SHEAR_XY):
        if protocol not in _KIND:
            raise ValueError(f"protocol must be one of {sorted(_KIND)}, got {protocol!r}")
        for name, val in (("amplitude", amplitude), ("omega", omega), ("phase", phase)):
            if not np.isfinite(val):
                raise ValueError(f"drive {name} must be finite, got {val!r}")
        self.protocol = protocol
        self.amplitude = float(amplitude)
        self.omega = float(omega)
        self.phase = float(phase)
        self.direction = np.array(direction, float).reshape(2, 2)

    # g(t) and the deformation gradient --------------------------------------------
    def g(self, t):
        """(g, g', g'') at time t."""
        if self.protocol == "sin":
            a = self.omega * t + self.phase
            A, w = self.amplitude, self.omega
            return A * np.sin(a), A * w * np.cos(a), -A * w * w * np.sin(a)
        if self.protocol == "linear":
            return self.amplitude * t, self.amplitude, 0.0
        return 0.0, 0.0, 0.0

    def gradient(self, t):
        """(D, dD/dt, d2D/dt2) at time t, each (2, 2)."""
        g, gd, gdd = self.g(t)
        E = self.direction
        return np.eye(2) + g * E, gd * E, gdd * E

    def __call__(self, t):
        """Deformation gradient D(t), shape (2, 2)."""
        return self.gradient(t)[0]

    def velocity_gradient(self, t):
        """L = D' D^-1 (1/time), the streaming velocity gradient."""
        D, Dd, _ = self.gradient(t)
        return Dd @ np.linalg.inv(D)

    # hooks used by DrivenDynamics ---------------------------------------------------
    def wall_mask(self, atoms):
        """Boolean mask (N,) of particles the drive moves kinematically."""
        return np.zeros(len(atoms), dtype=bool)

    def check(self, atoms):
        """Raise ValueError if ``atoms`` cannot take this drive."""

    def _engine_spec(self):
        return _KIND[self.protocol], self.amplitude, self.omega, self.phase, self.direction

    def __repr__(self):
        return (f"{type(self).__name__}(protocol={self.protocol!r}, amplitude={self.amplitude}, "
                f"omega={self.omega})")


class NoDrive(Drive):
    """No drive: a fixed cell."""

    def __init__(self):
        super().__init__("none")


def _check_periodic_xy(atoms, name):
    if not (atoms.pbc[0] and atoms.pbc[1]):
        raise ValueError(
            f"{name} deforms a Lees-Edwards cell and needs periodic x and y, got "
            f"pbc = {tuple(bool(p) for p in atoms.pbc)}; set atoms.pbc = (True, True, False) "
            "or use BoundaryShear for wall-driven shear")


def _check_amplitude(name, amplitude):
    if not np.isfinite(amplitude):
        raise ValueError(f"drive amplitude must be finite, got {amplitude!r}")
    if amplitude < 0:
        raise ValueError(f"{name} amplitude must be >= 0, got {amplitude!r}: a negative "
                         "amplitude is the same drive half a period later; pass phase=pi "
                         "(OscillatoryShear) instead")


class OscillatoryShear(Drive):
    """Uniform oscillatory simple shear by SLLOD (SM Eq. sllod_osc).

    gamma(t) = amplitude * sin(2 pi t / period); the cell tilts with it (Lees-Edwards).

    Parameters
    ----------
    amplitude : float
        Strain amplitude gamma_d (dimensionless).
    period : float
        Drive period T_d (time).
    phase : float
        Phase offset (rad).
    """

    deforms_cell = True
    sllod = True

    def __init__(self, amplitude: float = 1e-3, period: float = 1.0, phase: float = 0.0):
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        _check_amplitude("OscillatoryShear", amplitude)
        super().__init__("sin", amplitude, 2 * np.pi / period, phase)
        self.period = float(period)

    def check(self, atoms):
        _check_periodic_xy(atoms, "OscillatoryShear")

    def __repr__(self):
        return f"OscillatoryShear(amplitude={self.amplitude}, period={self.period})"


class SteadyShear(Drive):
    """Steady simple shear at constant ``rate`` (1/time), Lees-Edwards with box flips."""

    deforms_cell = True
    sllod = True

    def __init__(self, rate: float = 1e-3):
        super().__init__("linear", rate)
        self.rate = float(rate)

    def check(self, atoms):
        _check_periodic_xy(atoms, "SteadyShear")

    def __repr__(self):
        return f"SteadyShear(rate={self.rate})"


class BoundaryShear(Drive):
    """Wall-driven oscillatory shear (SM "Boundary conditions and shear").

    The particles whose centres lie within ``thickness`` of the lowest and of the highest
    y become walls: r_i(t) = r_i(0) + (y_i - y_ref) gamma_d sin(omega t) x.  They are not
    integrated and do not rotate.  The cell must not be periodic in y (the walls would
    touch across the boundary).

    Parameters
    ----------
    amplitude : float
        gamma_d.
    period : float
        T_d.
    thickness : float, optional
        Wall layer thickness in y (length); default: one particle radius (one layer).
    """

    walls = True

    def __init__(self, amplitude: float = 1e-3, period: float = 1.0,
                 thickness: float | None = None):
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        _check_amplitude("BoundaryShear", amplitude)
        super().__init__("sin", amplitude, 2 * np.pi / period, 0.0)
        self.period = float(period)
        self.thickness = thickness

    def check(self, atoms):
        if atoms.pbc[1]:
            raise ValueError(
                "BoundaryShear needs a cell that is not periodic in y (walls at the top and "
                "bottom); set atoms.pbc = (True, False, False)")

    def wall_mask(self, atoms):
        y = atoms.positions[:, 1]
        r = atoms.arrays["radii"]
        h = float(np.min(r)) if self.thickness is None else float(self.thickness)
        return (y <= y.min() + h) | (y >= y.max() - h)

    def __repr__(self):
        return f"BoundaryShear(amplitude={self.amplitude}, period={self.period})"
