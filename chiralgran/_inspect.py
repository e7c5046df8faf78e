"""Read-only view of a dynamics' engine (white-box checks by the tests and benchmarks).

The engine has no public fields; tests that look inside it read copies through its typed
interface (``particles()``, ``masses()``, ``get_state()``, ``pairs()``, ``forces()``).  Every
attribute read returns a fresh copy, so a test cannot change the engine by accident; to
change the state a test goes through ``get_state()`` / ``set_state()`` like any user.
"""
from __future__ import annotations

import numpy as np

from ._engine import Evaluation


class EngineView:
    """``EngineView(dyn)``: ``pos``, ``vel``, ``theta``, ``omega`` (copies of the particle
    state), ``radius``, ``mass``, ``inertia``, ``mobile``, ``dt``, ``t``, ``skin``,
    ``npairs``, ``nbuilds``, ``rref``, ``forces``/``torques`` (the integrator's), and the
    engine's methods (``run``, ``get_state``, ``set_state``, ``pairs``, ``cell``,
    ``velocity_gradient``, ``drive_matrices``, ``evaluate``)."""

    def __init__(self, dyn_or_engine):
        self.dyn = getattr(dyn_or_engine, "_engine", None) and dyn_or_engine
        self.e = dyn_or_engine._engine if hasattr(dyn_or_engine, "_engine") else dyn_or_engine

    # particle state
    @property
    def pos(self):
        return self.e.particles()["pos"]

    @property
    def vel(self):
        return self.e.particles()["vel"]

    @property
    def theta(self):
        return self.e.particles()["theta"]

    @property
    def omega(self):
        return self.e.particles()["omega"]

    @property
    def radius(self):
        return self.e.masses()[0]

    @property
    def mass(self):
        return self.e.masses()[1]

    @property
    def inertia(self):
        return self.e.masses()[2]

    @property
    def mobile(self):
        return self.e.masses()[3]

    @property
    def forces(self):
        return self.e.forces()[0]

    @property
    def torques(self):
        return self.e.forces()[1]

    def __getattr__(self, name):
        return getattr(self.e, name)

    def evaluation(self, stress=True, energy=True, pairs=False):
        """A fresh :class:`Evaluation` of the current state."""
        ev = Evaluation(self.e.n, self.e.nthreads)
        code = self.e.evaluate(ev, stress=stress, energy=energy, pairs=pairs)
        return code, ev

    def set_history(self, s, state):
        """Overwrite the tangential springs and contact states of the listed pairs, then
        recompute the forces the next step starts from; returns the engine's code."""
        st = self.e.get_state()
        st["pair_s"] = np.asarray(s, float)
        st["pair_state"] = np.asarray(state, np.uint8)
        self.e.set_state(st)
        return self.e.prepare()

    def modify(self, **arrays):
        """Set state arrays (e.g. ``vel=...``) behind the dynamics' back: get_state, change,
        set_state (the integrator's forces are kept)."""
        st = self.e.get_state()
        for k, v in arrays.items():
            st[k] = np.asarray(v, float)
        self.e.set_state(st)


def view(dyn):
    return EngineView(dyn)
