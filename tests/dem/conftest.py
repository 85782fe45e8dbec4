import numpy as np
import pytest

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state
from tpmsflow.params import D_PARTICLE, DENSITY, POISSON, YOUNG

D = D_PARTICLE
R = D / 2
BIG = (-1e-2, -1e-2, -1e-2), (1e-2, 1e-2, 1e-2)


def ystar(E=YOUNG, nu=POISSON):
    return 1.0 / (2 * (1 - nu**2) / E)


def mass(r=R):
    return DENSITY * 4 / 3 * np.pi * r**3


def pair(v_rel, e=0.64, mu=0.5, kc=0.0, frozen=False, dt=1e-6, gap=1e-9, offset=(0.0, 0.0),
         **kw):
    """Two spheres of diameter D along x approaching at relative speed v_rel; the second may be
    frozen (then the first moves at v_rel)."""
    x = [[0.0, 0.0, 0.0], [D + gap, offset[0], offset[1]]]
    if frozen:
        v = [[v_rel, 0.0, 0.0], [0.0, 0.0, 0.0]]
        kind = [FREE, FROZEN]
    else:
        v = [[v_rel / 2, 0.0, 0.0], [-v_rel / 2, 0.0, 0.0]]
        kind = [FREE, FREE]
    st = make_state(x, R, kind=kind, velocity=v)
    mat = Material(restitution=e, friction=mu, cohesion=kc)
    return Simulation(st, *BIG, material=mat, dt=dt, gravity=(0, 0, 0), **kw)


@pytest.fixture
def make_pair():
    return pair
