"""Fixtures of the engine tests (tests/dem/): a box to run small scenes in, the closed-form
quantities of the study's particles, a two-sphere collision and checks of the neighbour lists.

Test modules take these as fixtures, never by importing this file. What a module needs at
import time (in ``@pytest.mark.parametrize``, module constants, default arguments) cannot be a
fixture: the particle diameter comes from the package (:data:`tpmsflow.params.D_PARTICLE`),
the scenes from :mod:`tpmsflow.dem.scenes`.
"""

import numpy as np
import pytest

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state
from tpmsflow.dem.lists import brute_force_pairs
from tpmsflow.params import D_PARTICLE, DENSITY, POISSON, YOUNG

D = D_PARTICLE
R = D / 2
BIG = (-1e-2, -1e-2, -1e-2), (1e-2, 1e-2, 1e-2)


def _ystar(E=YOUNG, nu=POISSON):
    return 1.0 / (2 * (1 - nu**2) / E)


def _mass(r=R):
    return DENSITY * 4 / 3 * np.pi * r**3


def _pair(v_rel, e=0.64, mu=0.5, kc=0.0, frozen=False, dt=1e-6, gap=1e-9, offset=(0.0, 0.0),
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


def _unit_steps(sim):
    """For every free-free half-list pair (row i, partner j): unit of j minus unit of i in the
    force kernel's units (race-free: 0 or -1 only)."""
    unit_of = np.searchsorted(sim.units, np.arange(sim.n_free), side="right") - 1
    rows = np.repeat(np.arange(sim.n_free), np.diff(sim.offf))
    return unit_of[sim.nbf] - unit_of[rows]


def _assert_lists_exact(sim, ascending=True):
    """Both CSR lists of a freshly rebuilt ``sim`` equal brute force, their entry rows match;
    ``ascending``: every row in ascending j (the scan order of a z-major grid; in the blocked
    order of large grids the scan meets the cell ranges out of index order)."""
    for x2, r2, off, nb, same in ((sim.x, sim.radius, sim.offf, sim.nbf, True),
                                  (sim.xw, sim.radw, sim.offw, sim.nbw, False)):
        i = np.repeat(np.arange(sim.n_free), np.diff(off))
        got = {(int(a), int(b)) for a, b in zip(i, nb)}
        assert len(got) == nb.size
        ref = brute_force_pairs(sim.x, sim.radius, x2, r2, sim.skin, same)
        if same:
            ref = {(a, b) for a, b in ref if a > b}
        assert got == ref
        assert np.array_equal(sim.rowf if same else sim.roww, i)
        same_row = i[1:] == i[:-1]
        assert same_row.any()
        if ascending:
            assert np.all(nb[1:][same_row] > nb[:-1][same_row])


@pytest.fixture
def big():
    """(box_lo, box_hi) [m]: a cube of 2 cm around the origin, far beyond any test scene."""
    return BIG


@pytest.fixture(name="ystar")
def ystar_fixture():
    """``ystar(E=YOUNG, nu=POISSON)``: the effective Young's modulus E* of two equal spheres [Pa]."""
    return _ystar


@pytest.fixture(name="mass")
def mass_fixture():
    """``mass(r=R)``: the mass of a sphere of radius r [m] of the study's density [kg]."""
    return _mass


@pytest.fixture
def make_pair():
    """``make_pair(v_rel, e, mu, kc, frozen, dt, gap, offset, **kw)``: a ``Simulation`` of two
    spheres of diameter D along x approaching at v_rel [m s-1], gap [m] apart, in the
    :func:`big` box without gravity; the second may be frozen (then the first moves at v_rel)."""
    return _pair


@pytest.fixture
def unit_steps():
    """``unit_steps(sim)``: unit of j minus unit of i for every free-free half-list pair (row i,
    partner j) of ``sim`` in the force kernel's units (race-free: 0 or -1 only)."""
    return _unit_steps


@pytest.fixture
def assert_lists_exact():
    """``assert_lists_exact(sim, ascending=True)``: asserts that both CSR lists of a freshly
    rebuilt ``sim`` equal brute force and their entry rows match; ``ascending``: every row in
    ascending j."""
    return _assert_lists_exact
