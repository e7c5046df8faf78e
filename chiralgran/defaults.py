"""One source for every default parameter and constant of chiralgran.

Everything a user might look up ("what is kt if I don't pass it?") is defined here once;
the calculator, the dynamics, the builders, the scene files and the CLI import it.

Model parameters are the SM's Table "params" (kn = 1, zeta_n = 1, zeta_t = 0.5, mu = 1,
no substrate drag) with kt = 10, the lower end of the SM's range 10-100 (the value at
which the Fig. 2b odd modulus Ko = 0.4 G is reproduced, docs/validation.md).
"""
from __future__ import annotations

import numpy as np

__all__ = ["MODEL", "ROTATIONAL_DRAG_FRAMES", "SENSE_RULES", "TRUNCATIONS", "INERTIA_FACTOR",
           "disc_inertia", "TIMESTEP_WARN_FRACTION", "TIMESTEP_RAISE_FACTOR", "MAX_OVERLAP",
           "INITIAL_OVERLAP", "MIN_STEPS_PER_PERIOD", "DENSITY", "RADIUS", "MODULI_SCENE"]

#: frames of the rotational substrate drag (docs/model.md, "Substrate drag")
ROTATIONAL_DRAG_FRAMES = ("flow", "lab")

#: rules for the chiral sense of the sliding threshold mu (1 + eps * sense)
#: (docs/model.md, "Chiral sense"):
#: ``force`` - the sense in which the trial tangential force points (main text: "depends on
#: the direction of the force"; default); ``velocity`` - minus the sign of the contact-point
#: tangential velocity (the SM's sign of v_ij x r_ij); ``centre-velocity`` - the same with
#: the centre velocities only (no spin contribution; a variant of docs/validation.md)
SENSE_RULES = ("force", "velocity", "centre-velocity")

#: what the Coulomb cap truncates: ``total`` - the whole tangential force -kt s - zeta_t vt
#: (SM, default); ``spring`` - the spring -kt s only, the dashpot added after (a variant of
#: docs/validation.md, "Why Ko/G differs from 0.4")
TRUNCATIONS = ("total", "spring")

#: default model parameters of :class:`chiralgran.ChiralGranular`
MODEL = dict(kn=1.0, kt=10.0, zeta_n=1.0, zeta_t=0.5, mu=1.0, eps=0.0, zeta=0.0, zeta_r=0.0,
             rotational_drag="flow", sense="force", truncation="total", skin=0.3)

#: default disc radius (length) and areal mass density (mass / length^2) of the builders
RADIUS = 1.0
DENSITY = 1.0

#: moment of inertia of a uniform disc, I = INERTIA_FACTOR m R^2
INERTIA_FACTOR = 0.5


def disc_inertia(mass, radius):
    """Moment of inertia I = m R^2 / 2 of uniform discs (mass length^2), shape of the inputs."""
    return INERTIA_FACTOR * np.asarray(mass, float) * np.asarray(radius, float) ** 2


#: dt above this fraction of :func:`chiralgran.theory.critical_timestep` warns
#: (:class:`chiralgran.TimestepWarning`): stable, but the end-state error is large
TIMESTEP_WARN_FRACTION = 0.5
#: dt above this factor x the estimate is refused: the smallest measured limit (dense
#: lattice, verlet-predicted, kt/kn = 100) is 1.24 x the estimate (docs/performance.md)
TIMESTEP_RAISE_FACTOR = 1.2

#: a periodic drive needs at least this many time steps per period (the scene files also
#: ask for a whole number of steps per period, which the period averages need)
MIN_STEPS_PER_PERIOD = 4

#: the dynamics stops when an overlap exceeds this fraction of the smaller radius
MAX_OVERLAP = 1.0
#: the dynamics refuses to start when an initial overlap exceeds this fraction
INITIAL_OVERLAP = 0.5

#: the scene and protocol of ``chiralgran moduli`` (docs/validation.md, "Default scene")
MODULI_SCENE = dict(eps=0.6, mu=MODEL["mu"], kn=MODEL["kn"], kt=MODEL["kt"],
                    zeta_n=MODEL["zeta_n"], zeta_t=MODEL["zeta_t"], phi=0.92, nx=8, ny=8,
                    amplitude=1e-3, period=1.0, dt=0.01, step=1e-6, nsteps=4, relax=200,
                    average=100, equilibrate=200, nblocks=5, passive_eps=0.0)
