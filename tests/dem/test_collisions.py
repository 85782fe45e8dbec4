"""Closed-form (docs/model.md §6) cases for binary contacts."""

import numpy as np
import pytest
from scipy.optimize import brentq

from tpmsflow.dem import lens_area
from tpmsflow.params import D_PARTICLE

pytestmark = pytest.mark.nojit_ok

D = D_PARTICLE  # [m]
R = D / 2


def collide(sim, max_steps=200000, chunk=1, free_index=0):
    """Run until the contact opens; return the trace of (step, overlap, normal force)."""
    trace = []
    touching = False
    for _ in range(max_steps):
        sim.run(chunk)
        c = sim.contacts()
        if c["overlap"].size:
            touching = True
            trace.append((sim.step, c["overlap"][0], c["normal_force"][0]))
        elif touching:
            break
    return np.array(trace)


def test_hertz_head_on_peak_overlap_force_and_duration(make_pair, mass, ystar):
    v = 0.2  # approach speed [m s-1]
    dt = 2e-8
    sim = make_pair(v, e=1.0, mu=0.0, dt=dt)
    tr = collide(sim, chunk=1)
    ms = mass() / 2
    rs = R / 2
    es = ystar()
    d_max = (15 * ms * v**2 / (16 * es * np.sqrt(rs))) ** 0.4
    f_max = 4 / 3 * es * np.sqrt(rs) * d_max**1.5
    t_c = 2.868 * (ms**2 / (rs * es**2 * v)) ** 0.2
    assert tr[:, 1].max() == pytest.approx(d_max, rel=1e-2)
    assert tr[:, 2].max() == pytest.approx(f_max, rel=1e-2)
    assert len(tr) * dt == pytest.approx(t_c, rel=1e-2)
    # undamped: the pair separates at the approach speed
    vrel = sim.v[1, 0] - sim.v[0, 0] if sim.pid[0] == 0 else sim.v[0, 0] - sim.v[1, 0]
    assert vrel == pytest.approx(v, rel=1e-4)


def measured_e(sim, v):
    """Run past the collision and return the rebound/approach speed ratio."""
    sim.run(int(3 * 2.2e-5 / sim.dt) + 10)
    assert sim.contacts()["overlap"].size == 0
    i0 = sim.by_id([0])[0]
    if sim.n_free == 1:
        return -sim.v[0, 0] / v
    i1 = sim.by_id([1])[0]
    return (sim.v[i1, 0] - sim.v[i0, 0]) / v


@pytest.mark.parametrize("frozen", [False, True], ids=["free-free", "free-frozen"])
@pytest.mark.parametrize("e", [0.1, 0.3, 0.5, 0.64, 0.9])
def test_restitution_resolved(e, frozen, make_pair):
    v = 0.1
    sim = make_pair(v, e=e, mu=0.5, frozen=frozen, dt=5e-8)  # ~400 steps per contact
    assert measured_e(sim, v) == pytest.approx(e, abs=1e-3)


def nominal_dt_shortfall(pair, frozen, e=0.64, v=0.1, dt=1e-6, n_phase=10):
    """Relative shortfall (e - e_measured)/e at dt, averaged over n_phase contact-onset phases
    (the initial gap spread uniformly over one step's travel v dt), and its spread; ``pair``:
    the ``make_pair`` fixture."""
    es = np.array([measured_e(pair(v, e=e, mu=0.5, frozen=frozen, dt=dt,
                                   gap=(k + 0.5) / n_phase * v * dt), v)
                   for k in range(n_phase)])
    s = (e - es) / e
    return s.mean(), s.min(), s.max()


#: measured with this engine (v = 0.1 m/s, e = 0.64, dt = 1 us, 10 onset phases)
EXPECTED_SHORTFALL = {False: 0.00366, True: 0.00281}


@pytest.mark.parametrize("frozen", [False, True], ids=["free-free", "free-frozen"])
def test_restitution_at_nominal_dt_shortfall(frozen, make_pair):
    """At dt = 1 us a contact lasts ~21 steps; with forces from half-step velocities the
    measured e depends on where in a step the contact starts (about +-1 %), and on average
    comes out a few tenths of a percent low, as in LIGGGHTS (docs/model.md §6)."""
    mean, lo, hi = nominal_dt_shortfall(make_pair, frozen)
    assert 0.0 < mean < 0.01
    assert mean == pytest.approx(EXPECTED_SHORTFALL[frozen], abs=5e-4)
    assert -0.015 < lo < hi < 0.015


def sjkr_root(ystar, kc):
    """The overlap [m] at which Hertz balances SJKR cohesion kc [J m-3] between two spheres
    (``ystar``: the fixture)."""
    rs, es = R / 2, ystar()
    g = lambda d: 4 / 3 * es * np.sqrt(rs) * d**1.5 - kc * lens_area(2 * R - d, R, R)
    return brentq(g, 1e-12 * D, 0.1 * D, xtol=1e-20, rtol=1e-15)


@pytest.mark.parametrize("kc", [10e3, 35e3, 45e3])
def test_sjkr_equilibrium_overlap(kc, make_pair, ystar):
    d_eq = sjkr_root(ystar, kc)
    # start at rest 5 % beyond the equilibrium overlap; damping settles the pair onto it
    sim = make_pair(0.0, e=0.64, mu=0.5, kc=kc, dt=5e-7, gap=-1.05 * d_eq)
    sim.run(20000)  # ~500 contact periods: the damped oscillation has died out
    c = sim.contacts()
    assert c["overlap"][0] == pytest.approx(d_eq, rel=1e-6)


def test_sjkr_closed_form_limits(ystar):
    """docs/model.md §6: the small-overlap limit R*(3 pi kc/(2E*))^2 is 0.5 % / 0.8 % above the root."""
    rs, es = R / 2, ystar()
    for kc, excess, ratio in ((35e3, 0.005, 0.0050), (45e3, 0.008, 0.0083)):
        limit = rs * (3 * np.pi * kc / (2 * es)) ** 2
        root = sjkr_root(ystar, kc)
        assert limit / root - 1 == pytest.approx(excess, abs=1e-3)
        assert root / D == pytest.approx(ratio, abs=1e-4)


def oblique_on_wall(box, e, vn=0.1, vt=0.5):
    """Oblique impact on a frozen sphere 1000x larger (locally flat: the normal barely turns),
    in ``box`` (lo, hi) [m]. Returns (tangential/normal impulse, normal rebound ratio, spin
    [rad s-1])."""
    from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state
    big = 1000 * R
    x = [[0.0, 0.0, 0.0], [R + big + 1e-9, 0.0, 0.0]]
    st = make_state(x, [R, big], kind=[FREE, FROZEN], velocity=[[vn, vt, 0.0], [0, 0, 0]])
    sim = Simulation(st, *box, material=Material(restitution=e, friction=0.5), dt=2e-8,
                     gravity=(0, 0, 0), skin=0.15 * D)
    sim.run(int(6e-5 / sim.dt))
    assert sim.contacts()["overlap"].size == 0
    dpn = sim.mass[0] * (sim.v[0, 0] - vn)
    dpt = sim.mass[0] * (sim.v[0, 1] - vt)
    assert dpn < 0 and dpt < 0
    return dpt / dpn, -sim.v[0, 0] / vn, abs(sim.w[0, 2])


def test_gross_sliding_impulse_ratio_on_frozen_wall(big):
    """v_t / v_n = 5 > 3.5 mu (1 + e): the contact slides throughout, so the tangential impulse
    is mu times the normal one, and the spin-up follows rigid-body theory 5/2 mu (1+e) v_n / R.
    Undamped normal (e = 1), so the normal force never turns attractive."""
    ratio, e_meas, spin = oblique_on_wall(big, e=1.0)
    assert ratio == pytest.approx(0.5, rel=1e-2)
    assert e_meas == pytest.approx(1.0, abs=3e-3)  # the normal turns by ~v_t t_c / R_wall
    # the lever arm is R - delta/2 (LIGGGHTS), not R: ~1.6 % less spin at this overlap
    assert spin == pytest.approx(2.5 * 0.5 * 2.0 * 0.1 / R, rel=3e-2)
    assert spin < 2.5 * 0.5 * 2.0 * 0.1 / R


def test_gross_sliding_with_damping_limit_uses_abs_normal_force(big):
    """With damping (e = 0.64) the Hertz + damping force turns attractive at the end of the
    contact; LIGGGHTS's limit mu |F_n| still applies there, so the impulse ratio exceeds mu.
    Measured with this engine: 0.535 (documented, docs/model.md §3 keeps the LIGGGHTS default)."""
    ratio, e_meas, _ = oblique_on_wall(big, e=0.64)
    assert ratio == pytest.approx(0.535, abs=2e-3)
    assert e_meas == pytest.approx(0.64, abs=2e-3)


def test_oblique_free_free_conserves_momentum_and_angular_momentum(big, mass):
    """Linear and angular momentum (orbital + spin) of an oblique, frictional free-free impact
    are conserved to round-off: contact forces are equal and opposite and act at one point."""
    from tpmsflow.dem import Material, Simulation, make_state
    vn, vt = 0.1, 0.3
    x = [[0.0, 0.0, 0.0], [D + 1e-9, 0.0, 0.0]]
    v = [[vn / 2, vt / 2, 0.0], [-vn / 2, -vt / 2, 0.0]]
    st = make_state(x, R, velocity=v)
    sim = Simulation(st, *big, material=Material(restitution=0.64, friction=0.5),
                     dt=2e-8, gravity=(0, 0, 0))

    def ang_mom(s):
        m, r = s.mass[:, None], s.radius[:, None]
        return (m * np.cross(s.x, s.v)).sum(0) + (0.4 * m * r**2 * s.w).sum(0)

    l0 = ang_mom(sim)
    p0 = (sim.mass[:, None] * sim.v).sum(0)
    sim.run(int(4e-5 / sim.dt))
    assert sim.contacts()["overlap"].size == 0
    assert np.abs(sim.w).max() > 100.0  # friction did spin the spheres up
    scale = mass() * vt * D
    assert np.abs(ang_mom(sim) - l0).max() < 1e-9 * scale
    assert np.abs((sim.mass[:, None] * sim.v).sum(0) - p0).max() < 1e-12 * mass() * vt
