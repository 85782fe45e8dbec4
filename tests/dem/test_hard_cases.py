"""Numerical stability on hard cases (issue 6's engine part): each ends in the right physics or in
the stability guard's error, never in NaN or a silent wrong answer."""

import numpy as np
import pytest
from scipy.optimize import brentq

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, StabilityError, lens_area, make_state
from tpmsflow.dem.scenes import dense_pack, frozen_shell_slab, gas_in_frozen_box
from tpmsflow.params import D_PARTICLE, GRAVITY

D = D_PARTICLE  # [m]
R = D / 2


def impact(box, v, dt=1e-6, e=0.64):
    """A sphere just above a frozen slab, falling onto it at v [m s-1], in ``box`` (lo, hi) [m]."""
    wall = frozen_shell_slab()
    x = np.concatenate([[[0.0, 0.0, R + 1e-9]], wall])  # just above the top-layer sphere at (0,0,-R)
    vel = np.zeros_like(x)
    vel[0, 2] = -v
    st = make_state(x, R, kind=np.r_[FREE, np.full(len(wall), FROZEN)], velocity=vel)
    return Simulation(st, *box, Material(restitution=e, friction=0.5), dt=dt, gravity=(0, 0, 0))


def test_fast_impact_on_frozen_shell_follows_hertz(big, mass, ystar):
    """1 m/s (about 3x the cell's free-fall speed) at dt = 1 us: undamped, the peak overlap is
    Hertz theory's for a free sphere on a frozen one (m* = m, 13.56 % of d); damped (e = 0.64) it
    is lower and the sphere rebounds at ~e; no tunnelling either way."""
    v = 1.0
    d_max = (15 * mass() * v**2 / (16 * ystar() * np.sqrt(R / 2))) ** 0.4
    assert d_max / D == pytest.approx(0.1356, abs=5e-4)
    for e in (1.0, 0.64):
        sim = impact(big, v, e=e)
        peaks, zmin = [], []
        sim.run(60, callback=lambda s: (peaks.append(s.max_overlap()), zmin.append(s.x[0, 2])),
                every=1)
        assert min(zmin) > -R  # never below the top layer's centres: no tunnelling
        assert sim.v[0, 2] == pytest.approx(e * v, rel=0.03)
        if e == 1.0:
            assert max(peaks) == pytest.approx(d_max, rel=0.01)
        else:
            assert 0.7 * d_max < max(peaks) < d_max


def test_impact_at_5_m_s_stops_with_the_guard(big):
    """5 m/s would reach ~50 % of d: the guard stops the run with its message, no NaN."""
    sim = impact(big, 5.0)
    with pytest.raises(StabilityError, match=r"particle id 0: .* exceeds the limit") as err:
        sim.run(100)
    assert err.value.particle_id == 0
    assert np.all(np.isfinite(sim.x)) and np.all(np.isfinite(sim.v))


def test_heavily_overlapping_initial_state_is_refused(big):
    x = [[0, 0, 0], [0.7 * D, 0, 0]]  # 30 % of d
    st = make_state(x, R)
    with pytest.raises(StabilityError, match=r"overlap / d = 0\.3 exceeds the limit 0\.15"):
        Simulation(st, *big, Material(), dt=1e-6)


@pytest.mark.parametrize("factor, stable", [(2, True), (4, True), (8, False)])
def test_larger_time_steps(factor, stable):
    """Measured on a settling dense pack with k_c = 35 kJ/m3: 2 and 4 us run stably (overlaps stay
    ~1 % of d); 8 us is stopped by the guard within a few steps. Documented limit: dt <= 4 us."""
    dt = factor * 1e-6
    st, lo, hi = dense_pack(3000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=dt)
    n = int(4e-3 / dt)
    if stable:
        sim.run(n)
        assert sim.max_overlap() < 0.03 * D
        assert np.all(np.isfinite(sim.v))
    else:
        with pytest.raises(StabilityError, match="reduce dt"):
            sim.run(n)


def test_strongest_cohesion_resting_pair_keeps_equilibrium_without_creep(big, mass, ystar):
    """45 kJ/m3: a sphere resting on a frozen one under gravity settles where Hertz = k_c A + m g
    and stays there: no energy creep over 1e5 steps at the nominal dt."""
    kc = 45e3
    es, rs = ystar(), R / 2
    g = lambda d: 4 / 3 * es * np.sqrt(rs) * d**1.5 - kc * lens_area(2 * R - d, R, R) - mass() * GRAVITY
    d_eq = brentq(g, 1e-9 * D, 0.1 * D, xtol=1e-22, rtol=1e-15)
    x = [[0, 0, 2 * R - 1.02 * d_eq], [0, 0, 0]]
    st = make_state(x, R, kind=[FREE, FROZEN])
    sim = Simulation(st, *big, Material(restitution=0.64, friction=0.5, cohesion=kc), dt=1e-6)
    sim.run(20000)
    ke = []
    sim.run(100000, callback=lambda s: ke.append(s.kinetic_energy()), every=5000)
    c = sim.contacts()
    assert c["overlap"][0] == pytest.approx(d_eq, rel=1e-6)
    assert max(ke) < 1e-30  # [J]; the weight's energy over d_eq is ~1e-16 J


@pytest.mark.slow
def test_long_run_round_off_resting_pile_stays_at_rest(mass):
    """10^6 steps of a resting pile (64 spheres settled under gravity in a closed frozen box, e =
    0.64, mu = 0.5): round-off must not pump energy in. Measured (2026-12-14): after settling, the
    kinetic energy per particle stays ~1e-25 m g d and the potential energy drifts ~1e-15 m g d
    per particle over 2e5 steps; the bounds below leave 10^6-10^13 of margin and still catch any
    creep that moves the pile by 1e-9 d."""
    st, lo, hi = gas_in_frozen_box(n_side=4, speed=0.0, seed=1)
    sim = Simulation(st, lo, hi, Material(restitution=0.64, friction=0.5), dt=1e-6, n_threads=1)
    sim.run(100_000)  # settle
    nf = sim.n_inside
    unit = nf * mass() * GRAVITY * D  # m g d per particle, times N
    pe = lambda s: mass() * GRAVITY * float(np.sum(s.x[:nf, 2]))
    pe0, ke, dpe = pe(sim), [], []
    overlap0 = sim.max_overlap()
    sim.run(1_000_000, callback=lambda s: (ke.append(s.kinetic_energy()), dpe.append(pe(s) - pe0)),
            every=20_000)
    assert len(ke) == 50 and sim.n_inside == nf
    assert np.all(np.isfinite(ke)) and max(ke) / unit < 1e-12
    assert max(abs(x) for x in dpe) / unit < 1e-9  # the pile has not moved (sinks or rises)
    assert sim.max_overlap() == pytest.approx(overlap0, rel=1e-9)
