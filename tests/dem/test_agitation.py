"""Agitation: the engine in the frame of a vibrated or rotated cell (``Simulation(frame=...)``,
docs/model.md §7), held to physics written out here rather than to the code."""

import math

import numpy as np
import pytest

from tpmsflow import params
from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state
from tpmsflow.frame import Rotation, Vibration

D = params.D_PARTICLE  # [m]
R = D / 2
G = params.GRAVITY
MASS = params.particle_mass()  # [kg]
WIDE = (np.full(3, -40 * D), np.full(3, 40 * D))


def sphere_on_sphere(kc=0.0, frame=None):
    """A free sphere resting on top of a frozen one (touching, centres on the z axis): the one
    contact is exactly vertical, so nothing can tip it over."""
    st = make_state(np.array([[0.0, 0.0, D], [0.0, 0.0, 0.0]]), R, kind=[FREE, FROZEN])
    return Simulation(st, *WIDE, Material(cohesion=kc), frame=frame, n_threads=1)


def largest_gap(sim, periods, f):
    """Run ``periods`` periods of ``f`` [Hz]; the largest gap between the surfaces [m] (< 0:
    overlapping all along)."""
    n = int(round(periods / f / sim.dt))
    gaps = []
    sim.run(n, callback=lambda s: gaps.append(float(s.x[0, 2]) - D), every=5)
    return max(gaps)


def pull_off_force(kc, young=params.YOUNG, poisson=params.POISSON):
    """The largest tensile force [N] an SJKR contact of two equal spheres of radius R holds:
    max over delta of k_c A(delta) - (4/3) E* sqrt(R*) delta^1.5, with the lens area of two equal
    spheres at distance 2R - delta, A = pi (R delta - delta^2 / 4), and E* = E / (2 (1 - nu^2)),
    R* = R / 2 (written here from the geometry, not taken from the engine)."""
    estar = young / (2 * (1 - poisson**2))
    delta = np.linspace(0.0, 0.05 * D, 200_001)
    tensile = kc * math.pi * (R * delta - delta**2 / 4) - (4 / 3) * estar * math.sqrt(R / 2) * delta**1.5
    return float(tensile.max())


@pytest.mark.parametrize("gamma, leaves", [(0.9, False), (1.1, True)])
def test_cohesionless_sphere_leaves_its_support_when_gamma_exceeds_one(gamma, leaves):
    """Shaken vertically at 200 Hz, a resting cohesionless sphere is thrown off its support only
    when the peak acceleration exceeds g: the contact can push, not pull."""
    f = 200.0
    sim = sphere_on_sphere(frame=Vibration.from_gamma("z", gamma, f))
    gap = largest_gap(sim, 3, f)
    if leaves:
        assert gap > 1e-3 * D, gap
    else:
        assert gap < 0.0, gap


@pytest.mark.parametrize("margin, leaves", [(0.97, False), (1.03, True)])
def test_cohesive_sphere_leaves_at_the_gamma_its_pull_off_force_predicts(margin, leaves):
    """With SJKR cohesion it takes Γ = 1 + F_pull / (m g): the weight and the contact's largest
    tensile force must both be overcome (at 200 Hz the contact, ~50 kHz, follows quasi-statically)."""
    kc = 35e3
    gamma_c = 1 + pull_off_force(kc) / (MASS * G)
    assert 15 < gamma_c < 40  # about 23 at 35 kJ m-3 (a check on the closed form itself)
    f = 200.0
    sim = sphere_on_sphere(kc, Vibration.from_gamma("z", margin * gamma_c, f))
    gap = largest_gap(sim, 2, f)
    if leaves:
        assert gap > 1e-2 * D, gap
    else:
        assert gap < 0.0, gap


def rotating_fall_errors(rotation_matrix, dt, t_end=0.04):
    """Largest deviation of a free sphere's cell-frame position [m] and spin [rad s-1] from the
    inertial solution (see the test below), sampled every 0.008 s to ``t_end``; and the
    distance travelled [m]."""
    n = np.array([1.0, 0.5, -0.3]) / np.linalg.norm([1.0, 0.5, -0.3])
    om = 30.0  # [rad s-1]
    x0 = np.array([3.0, -2.0, 4.0]) * D
    v0 = np.array([0.01, -0.02, 0.005])
    w0 = np.array([50.0, 0.0, -20.0])
    st = make_state(x0[None], R, velocity=v0[None], angular_velocity=w0[None])
    sim = Simulation(st, np.full(3, -1.0), np.full(3, 1.0), frame=Rotation(n, om), n_threads=1,
                     dt=dt)
    W = om * n
    X0, V0, W0 = x0, v0 + np.cross(W, x0), w0 + W  # inertial, at t = 0 (R(0) = I)
    g = np.array([0.0, 0.0, -G])
    ex = ew = 0.0
    for _ in range(int(round(t_end / 0.008))):
        sim.run(int(round(0.008 / dt)))
        t = sim.time
        Rt = rotation_matrix(n, om * t)
        ex = max(ex, float(np.linalg.norm(sim.x[0] - Rt.T @ (X0 + V0 * t + 0.5 * g * t * t))))
        ew = max(ew, float(np.linalg.norm(sim.w[0] - (Rt.T @ W0 - W))))
    return ex, ew, float(np.linalg.norm(sim.x[0] - x0))


def test_free_sphere_in_a_rotating_cell_follows_the_inertial_straight_fall(rotation_matrix):
    """No contact: in the inertial frame the sphere falls on a parabola and keeps its spin; seen
    from a cell rotating at ω about n (1.2 rad in 0.04 s) it is that parabola turned by -ωt
    (x = Rᵀ X) and its spin Rᵀ W - Ω. The engine integrates the cell frame's centrifugal,
    Coriolis and spin terms with the half-step velocities of velocity Verlet (docs/model.md
    §3.8), so the deviation is first order in Δt: it halves when Δt does."""
    ex1, ew1, travel = rotating_fall_errors(rotation_matrix, 1e-6)
    ex2, ew2, _ = rotating_fall_errors(rotation_matrix, 0.5e-6)
    assert travel > 100 * D  # it did move
    assert ex1 < 1e-4 * travel and ew1 < 1e-4 * 80.0
    assert 1.6 < ex1 / ex2 < 2.4, (ex1, ex2)
    assert 1.6 < ew1 / ew2 < 2.4, (ew1, ew2)


def colliding_cloud(n=40, seed=3):
    """Free spheres on a jittered lattice with random velocities, no frozen ones: they collide
    (cohesive contacts) and only the body forces change their total momentum."""
    rng = np.random.default_rng(seed)
    k = int(round(n ** (1 / 3))) + 1
    g = np.arange(k) * 1.05 * D
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)[:n]
    x += rng.uniform(-0.02, 0.02, x.shape) * D
    v = rng.normal(0.0, 0.05, x.shape)
    return make_state(x, R, velocity=v)


def test_momentum_changes_by_the_vibration_impulse_alone():
    """Contacts between free particles cancel in pairs (bitwise, half list): the total momentum
    changes exactly by M ∫ (g - a(t)) dt, taken as the integrator applies it (velocity Verlet:
    the trapezoid over the step times)."""
    vib = Vibration((0.3, 0.0, 1.0), 4e-5, 400.0, phase=0.7)
    sim = Simulation(colliding_cloud(), *WIDE, Material(cohesion=35e3), frame=vib, n_threads=1)
    m_tot = float(sim.mass.sum())
    p0 = (sim.mass[:, None] * sim.v).sum(0)
    steps = 3000
    sim.run(steps)
    assert len(sim.contacts()["overlap"]) > 0
    a = vib.table(np.arange(steps + 1) * sim.dt)[:, :3]
    impulse = m_tot * sim.dt * (0.5 * (a[:-1] + a[1:])).sum(0)
    dp = (sim.mass[:, None] * sim.v).sum(0) - p0
    np.testing.assert_allclose(dp, impulse, rtol=1e-9, atol=1e-12 * m_tot * G * steps * sim.dt)


def test_total_force_in_a_rotating_cell_is_the_body_force_of_the_centre_of_mass():
    """Centrifugal, Coriolis and Euler forces are linear in position and velocity, so their sum
    over the particles is that of the centre of mass; the contacts add nothing to the total.
    Checked after steps of a reversing rotation (Ω̇ ≠ 0 in the ramps), with the half-step
    velocities at which the engine evaluates forces."""
    rot = Rotation((0.0, 1.0, 0.2), 40.0, reversal_period=2e-3)
    sim = Simulation(colliding_cloud(), *WIDE, Material(cohesion=35e3), frame=rot, n_threads=1)
    m = sim.mass[:, None]
    for steps in (1, 950, 60, 40, 700):  # some of these end inside a reversal ramp
        sim.run(steps)
        t = sim.time
        row = rot.table([t])[0]
        a_u, om, dom = row[:3], row[3:6], row[6:9]
        v_half = sim.v - 0.5 * sim.dt * sim.f / m
        x_cm = (m * sim.x).sum(0) / m.sum()
        v_cm = (m * v_half).sum(0) / m.sum()
        body = m.sum() * (a_u - np.cross(om, np.cross(om, x_cm)) - 2 * np.cross(om, v_cm) - np.cross(dom, x_cm))
        scale = np.abs(sim.f).sum()
        np.testing.assert_allclose(sim.f.sum(0), body, rtol=0, atol=1e-12 * scale)
    assert len(sim.contacts()["overlap"]) > 0


@pytest.mark.parametrize("motion", [Vibration("z", 0.0, 150.0), Rotation("x", 0.0)])
def test_a_motionless_frame_is_bitwise_the_run_without_one(motion):
    """Zero amplitude (or ω = 0) gives the same bits as no agitation at all."""
    out = []
    for frame in (None, motion):
        sim = Simulation(colliding_cloud(), *WIDE, Material(cohesion=35e3), frame=frame, n_threads=1)
        sim.run(1500)
        out.append((sim.x.copy(), sim.v.copy(), sim.w.copy(), sim.histf.copy()))
    for a, b in zip(*out):
        assert np.array_equal(a, b)


def test_sleeping_and_agitation_are_refused_together():
    """A sleeping particle is a wall; in a shaken cell nothing is at rest: refused, by name."""
    with pytest.raises(ValueError, match="sleep"):
        Simulation(colliding_cloud(), *WIDE, frame=Vibration("z", 1e-5, 100.0),
                   sleep_speed=1e-3, sleep_time=1e-3)
