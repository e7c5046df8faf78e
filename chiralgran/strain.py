"""Basis of strains and stresses of the SM table (Linear elasticity).

Strain u_ij = d_j u_i is written as e = (e0, e1, e2, e3):
  e0 = u_xx + u_yy (dilation), e1 = u_xy - u_yx (rotation),
  e2 = u_xx - u_yy (pure shear 1), e3 = u_xy + u_yx (pure shear 2).
Stress is written as sigma = (s0, s1, s2, s3):
  s0 = (xx + yy)/2 (pressure-like), s1 = (-xy + yx)/2 (torque density),
  s2 = (xx - yy)/2 (shear stress 1), s3 = (xy + yx)/2 (shear stress 2).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

__all__ = ["STRAIN_BASIS", "STRAIN_NAMES", "STRESS_NAMES", "displacement_gradient",
           "deformation_gradient", "stress_components", "strain_components"]

#: tau_alpha such that u_ij = sum_alpha e_alpha tau_alpha[i, j]
STRAIN_BASIS = np.array([
    [[0.5, 0.0], [0.0, 0.5]],     # e0 dilation
    [[0.0, 0.5], [-0.5, 0.0]],    # e1 rotation
    [[0.5, 0.0], [0.0, -0.5]],    # e2 pure shear 1
    [[0.0, 0.5], [0.5, 0.0]],     # e3 pure shear 2
])
STRAIN_NAMES = ("dilation", "rotation", "pure shear 1", "pure shear 2")
STRESS_NAMES = ("pressure", "torque density", "shear stress 1", "shear stress 2")


def displacement_gradient(mode, magnitude):
    """u_ij = d_j u_i (2, 2) of ``magnitude`` along basis strain ``mode`` (0..3)."""
    if mode not in (0, 1, 2, 3):
        raise ValueError(f"strain mode must be 0, 1, 2 or 3 (e0..e3), got {mode!r}")
    return magnitude * STRAIN_BASIS[mode]


def deformation_gradient(mode, magnitude):
    """F = exp(grad u) for a step along one basis strain.

    The exponential makes e1 an exact rotation and makes n steps of size h identical to
    one step of size n h; to first order F = I + grad u.
    """
    return expm(displacement_gradient(mode, magnitude))


def stress_components(sigma):
    """(s0, s1, s2, s3) of a full 2x2 stress (..., 2, 2) with sigma[a, b] = sigma_ab."""
    s = np.asarray(sigma, float)
    xx, xy, yx, yy = s[..., 0, 0], s[..., 0, 1], s[..., 1, 0], s[..., 1, 1]
    return np.stack([(xx + yy) / 2, (-xy + yx) / 2, (xx - yy) / 2, (xy + yx) / 2], axis=-1)


def strain_components(grad_u):
    """(e0, e1, e2, e3) of a displacement gradient (..., 2, 2)."""
    u = np.asarray(grad_u, float)
    xx, xy, yx, yy = u[..., 0, 0], u[..., 0, 1], u[..., 1, 0], u[..., 1, 1]
    return np.stack([xx + yy, xy - yx, xx - yy, xy + yx], axis=-1)
