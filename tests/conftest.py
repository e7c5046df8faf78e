import numpy as np
import pytest

import chiralgran as cg

PAPER = dict(kn=1.0, kt=100.0, zeta_n=1.0, zeta_t=0.5, mu=1.0)


def driven_lattice(eps=0.6, nx=8, ny=8, phi=0.92, kt=100.0, amplitude=1e-3, period=1.0,
                   dt=0.01, **calc_kw):
    """A triangular lattice with the paper's contact law under oscillatory shear."""
    atoms = cg.build.triangular_lattice(nx, ny, phi)
    kw = dict(PAPER, kt=kt, eps=eps)
    kw.update(calc_kw)
    atoms.calc = cg.ChiralGranular(**kw)
    dyn = cg.DrivenDynamics(atoms, dt, drive=cg.OscillatoryShear(amplitude, period))
    return atoms, dyn


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
