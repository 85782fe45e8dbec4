"""Whole-engine physical invariants: energy, momentum, Newton's third law, free fall, mass
conservation and exit faces."""

import numpy as np
import pytest

from tpmsflow.dem import Material, Simulation, make_state
from tpmsflow.dem.scenes import draining_box, gas_in_frozen_box
from tpmsflow.params import D_PARTICLE

D = D_PARTICLE  # [m]
R = D / 2


def test_energy_conserved_elastic_frictionless_gas():
    st, lo, hi = gas_in_frozen_box(10)
    sim = Simulation(st, lo, hi, Material(restitution=1.0, friction=0.0), dt=1e-7,
                     gravity=(0, 0, 0))
    e0 = sim.kinetic_energy() + sim.potential_energy()
    energies = []
    sim.run(10000, callback=lambda s: energies.append(s.kinetic_energy() + s.potential_energy()),
            every=500)
    assert sim.n_free >= 1000 and sim.n_inside == sim.n_free
    collisions = sim.rebuilds
    assert collisions > 5
    drift = np.abs(np.array(energies) - e0).max() / e0
    assert drift < 1e-4


def test_momentum_conserved_without_walls_and_gravity(big):
    st, _, _ = gas_in_frozen_box(8, walls=False)
    sim = Simulation(st, *big, Material(restitution=0.5, friction=0.5, cohesion=35e3),
                     dt=1e-6, gravity=(0, 0, 0))
    p0 = (sim.mass[:, None] * sim.v).sum(0)
    sim.run(3000)
    assert len(sim.contacts()["overlap"]) > 0 and sim.n_free == sim.n_initial_free
    p1 = (sim.mass[:, None] * sim.v).sum(0)
    scale = (sim.mass[:, None] * np.abs(sim.v)).sum()
    assert np.abs(p1 - p0).max() < 1e-13 * scale


def test_newton_third_law_bitwise(big):
    """Contact forces cancel pairwise: sum of (F - m g) over a free-only scene is round-off."""
    st, _, _ = gas_in_frozen_box(8, walls=False, speed=0.3)
    sim = Simulation(st, *big, Material(cohesion=35e3), dt=1e-6, gravity=(0, 0, -9.81))
    sim.run(2000)
    c = sim.contacts()
    assert len(c["overlap"]) > 10
    net = (sim.f - sim.mass[:, None] * sim.g).sum(0)
    assert np.abs(net).max() < 1e-12 * np.abs(c["total_force"]).sum()


@pytest.mark.nojit_ok
def test_free_fall_exact():
    x0 = np.array([[0.0, 0.0, 1e-3], [5 * D, 0.0, 0.5e-3]])
    v0 = np.array([[0.1, 0.0, 0.05], [0.0, -0.2, 0.0]])
    st = make_state(x0, R, velocity=v0)
    sim = Simulation(st, (-1, -1, -1), (1, 1, 1), dt=1e-6)
    sim.run(1000)
    t = sim.time
    g = np.array([0.0, 0.0, -9.81])
    i = sim.by_id([0, 1])
    np.testing.assert_allclose(sim.x[i], x0 + v0 * t + 0.5 * g * t**2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sim.v[i], v0 + g * t, rtol=0, atol=1e-14)
    assert np.all(sim.w == 0)


def test_mass_conservation_and_exit_faces():
    st, lo, hi = draining_box(6)
    sim = Simulation(st, lo, hi, Material(cohesion=10e3), dt=1e-6)
    n0 = sim.n_initial_free
    records = []

    def sample(s):
        records.append((s.n_inside, s.n_evacuated))

    sim.run(12000, callback=sample, every=1000)
    inside, evac = np.array(records).T
    assert np.all(inside + evac == n0)
    assert np.all(np.diff(inside) <= 0)
    assert evac[-1] > 0.5 * n0
    ex = sim.exits()
    assert len(ex["id"]) == evac[-1] == sim.exits_per_face().sum()
    faces = sim.exits_per_face()
    assert faces[4] > 2 * np.delete(faces, 4).max()  # mostly through the bottom (-z)
    assert np.all(np.diff(np.sort(ex["time"])) >= 0) and ex["time"].max() <= sim.time


def test_particle_leaving_through_side_and_top():
    x = [[0.5 * D, 5 * D, 5 * D], [5 * D, 5 * D, 9.5 * D], [8 * D, 8 * D, 10 * D]]
    v = [[-0.5, 0, 0], [0, 0, 0.5], [0, 0, 0]]
    st = make_state(x, R, velocity=v)
    sim = Simulation(st, (0, 0, 0), (10 * D,) * 3, dt=1e-6, gravity=(0, 0, 0))
    assert sim.n_inside == 3  # a centre exactly on a face is inside
    sim.run(200)
    ex = sim.exits()
    faces = dict(zip(ex["id"].tolist(), ex["face"].tolist()))
    assert faces == {0: 0, 1: 5}
    assert ex["time"][list(ex["id"]).index(0)] == pytest.approx(0.5 * D / 0.5, abs=2e-6)
