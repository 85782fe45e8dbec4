"""Sleeping particles (``Simulation(sleep_speed=..., sleep_time=...)``, off by default): who
falls asleep, that sleepers stay put and are woken by a moving particle, and that the option
keeps the engine's invariants (thread count, checkpoints, the recorded contact table)."""

import numpy as np
import pytest

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state
from tpmsflow.params import D_PARTICLE

D = D_PARTICLE  # [m]
R = D / 2

G = 9.81
V_SLEEP = 0.01 * np.sqrt(G * D)  # [m s-1]


def floor_scene(drop_height=None, nx=5):
    """One free sphere resting on (just touching) a square floor of frozen spheres; with
    ``drop_height`` [m] a second free sphere that high above it, at rest."""
    xs = (np.arange(nx) - nx // 2) * D
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    floor = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], 1)
    # on top of the four floor spheres around (D/2, D/2): touching them, at rest
    z = np.sqrt(D**2 - 2 * (D / 2) ** 2)
    free = [[D / 2, D / 2, z]]
    if drop_height is not None:
        free.append([D / 2, D / 2, z + D + drop_height])
    x = np.concatenate([np.asarray(free), floor])
    kind = [FREE] * len(free) + [FROZEN] * len(floor)
    return make_state(x, R, kind=kind)


def bed(n_side=6, seed=1, drops=0):
    """n_side^3 free spheres on a jittered cubic lattice (spacing 1.02 d) in a cup of frozen
    spheres (floor and four side walls, spacing d): they settle into a bed of a few hundred
    contacts. ``drops`` more spheres start at rest 10 d above it, and land on it ~9.6 ms
    later."""
    rng = np.random.default_rng(seed)
    a = 1.02 * D
    g = np.arange(n_side) * a
    free = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    free[:, :2] += rng.uniform(-0.05, 0.05, (len(free), 2)) * D
    free[:, 2] += a
    side = np.arange(-1, n_side + 1) * D * (n_side * a + a) / ((n_side + 1) * D)
    up = np.arange(0, n_side + 2) * D
    u, w = (m.ravel() for m in np.meshgrid(side, side, indexing="ij"))
    walls = [np.stack([u, w, np.zeros_like(u)], 1)]
    u, w = (m.ravel() for m in np.meshgrid(side, up, indexing="ij"))
    for c in (side[0], side[-1]):
        walls += [np.stack([np.full_like(u, c), u, w], 1), np.stack([u, np.full_like(u, c), w], 1)]
    wall = np.unique(np.round(np.concatenate(walls) / (1e-3 * D)), axis=0) * (1e-3 * D)
    top = free[:, 2].max() + 10 * D
    k = np.arange(drops)
    above = np.stack([(0.5 + k % 3) * 1.6 * D, (0.5 + (k // 3) % 3) * 1.6 * D,
                      top + (k // 9) * 1.2 * D], 1)
    free = np.concatenate([free, above])
    x = np.concatenate([free, wall])
    kind = [FREE] * len(free) + [FROZEN] * len(wall)
    lo, hi = np.full(3, -3 * D), np.full(3, (n_side + 4) * D) + [0, 0, top]
    return make_state(x, R, kind=kind), lo, hi


def state_of(sim):
    return [sim.pid, sim.x, sim.v, sim.w, sim.f, sim.t, sim.histf, sim.histw, sim.quiet,
            np.array([sim.step, sim.rebuilds, sim.n_asleep])]


def test_off_by_default_and_arguments_checked(big):
    st = floor_scene()
    sim = Simulation(st, *big)
    assert sim.sleep_steps == 0 and sim.n_asleep == 0 and sim.quiet.size == 0
    on = Simulation(st, *big, dt=1e-6, sleep_speed=V_SLEEP, sleep_time=2.5e-4)
    assert on.sleep_steps == 250 and on.quiet.shape == (1,)
    for kw, word in (({"sleep_speed": V_SLEEP}, "both"), ({"sleep_time": 1e-4}, "both"),
                     ({"sleep_speed": -1.0, "sleep_time": 1e-4}, "sleep_speed"),
                     ({"sleep_speed": np.nan, "sleep_time": 1e-4}, "sleep_speed"),
                     ({"sleep_speed": V_SLEEP, "sleep_time": 1e-7}, "sleep_time"),
                     ({"sleep_speed": V_SLEEP, "sleep_time": 10.0}, "sleep_time")):
        with pytest.raises(ValueError, match=word):
            Simulation(st, *big, dt=1e-6, **kw)


@pytest.mark.parametrize("kc", [0.0, 35e3])
def test_a_threshold_nobody_reaches_changes_nothing(kc):
    """Sleeping on with a threshold no particle is ever below: bitwise the engine without it
    (the bookkeeping, the kernel's second distance loop and the kept springs change no sum)."""
    st, lo, hi = bed()
    mat = Material(cohesion=kc)
    ref = Simulation(st, lo, hi, mat, n_threads=2)
    on = Simulation(st, lo, hi, mat, n_threads=2, sleep_speed=1e-30, sleep_time=1e-6)
    ref.run(1500)
    on.run(1500)
    assert on.n_asleep == 0 and ref.nbf.size > 0 and np.count_nonzero(ref.histf) > 0
    for a, b in zip(state_of(ref)[:8], state_of(on)[:8]):
        assert np.array_equal(a, b)


def test_a_resting_particle_falls_asleep_and_stays_put(big):
    """The sphere on the floor settles into its Hertz overlap; once slower than the sleep
    speed for the window it sleeps: v = w = 0 and its position does not change any more."""
    win = 200
    sim = Simulation(floor_scene(), *big, dt=1e-6, sleep_speed=V_SLEEP, sleep_time=win * 1e-6)
    for _ in range(40):
        sim.run(250)
        if sim.n_asleep:
            break
    assert sim.n_asleep == 1, "the resting sphere never fell asleep"
    assert sim.quiet[0] == win
    x = sim.x.copy()
    sim.run(2000)
    assert np.array_equal(sim.x, x) and not sim.v.any() and not sim.w.any()
    # it rests on its contacts: awake, its speed would have stayed below the threshold
    ref = Simulation(floor_scene(), *big, dt=1e-6)
    ref.run(sim.step)
    assert np.linalg.norm(ref.v[0]) < V_SLEEP
    assert np.linalg.norm(ref.x[0] - sim.x[0]) < 1e-3 * D


def test_a_particle_in_free_fall_never_sleeps():
    """At rest at the start of its fall (the top of a flight), slower than the sleep speed for
    longer than the window: the net force on it is its weight, so it does not fall asleep."""
    st = make_state([[0.0, 0.0, 0.0]], R, kind=[FREE])
    sim = Simulation(st, (-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), dt=1e-6, sleep_speed=1.0,
                     sleep_time=1e-5)
    sim.run(1000)  # v = g t < 1 m/s for ~0.1 s, 10^4 windows
    assert sim.n_asleep == 0 and sim.quiet[0] == 0
    np.testing.assert_allclose(sim.v[0, 2], -G * sim.time, rtol=1e-9)


def test_a_falling_particle_wakes_the_sleeper_and_momentum_passes(big):
    """A second sphere dropped on the sleeping one wakes it; after the impact the lower one
    moves, and the pair's motion follows the engine without sleeping."""
    h = 2 * D
    t_fall = np.sqrt(2 * h / G)  # ~4.3 ms: the lower sphere sleeps long before
    kw = {"dt": 1e-6, "sleep_speed": V_SLEEP, "sleep_time": 2e-4}
    sim = Simulation(floor_scene(drop_height=h), *big, **kw)
    ref = Simulation(floor_scene(drop_height=h), *big, dt=1e-6)
    lower = lambda s: int(s.by_id([0])[0])  # noqa: E731
    sim.run(int(0.8 * t_fall / 1e-6))
    ref.run(sim.step)
    assert sim.quiet[lower(sim)] >= sim.sleep_steps  # asleep before the impact
    woke = False
    for _ in range(60):
        sim.run(100)
        ref.run(100)
        if sim.quiet[lower(sim)] < sim.sleep_steps:
            woke = True
            break
    assert woke, "the impact did not wake the lower sphere"
    sim.run(300)
    ref.run(300)
    i, k = lower(sim), lower(ref)
    assert np.linalg.norm(sim.v[i]) > 10 * V_SLEEP  # it was kicked by the impact
    # the impact as without sleeping: the lower sphere's velocity within 10 %
    np.testing.assert_allclose(sim.v[i], ref.v[k], atol=0.1 * np.linalg.norm(ref.v[k]))


def _sleepy_bed(threads, kc=35e3):
    """The bed asleep after ~4 ms; 18 spheres land on it from ~9.6 ms on and wake parts of it."""
    st, lo, hi = bed(drops=18)
    return Simulation(st, lo, hi, Material(cohesion=kc), n_threads=threads,
                      sleep_speed=5 * V_SLEEP, sleep_time=1e-4)


def test_sleeping_is_the_same_for_one_and_two_threads():
    a, b = _sleepy_bed(1), _sleepy_bed(2)
    a.run(9000)
    b.run(9000)
    asleep = a.quiet >= a.sleep_steps
    assert np.count_nonzero(asleep[a.pid < 216]) > 200, "the bed did not fall asleep"
    x_asleep = dict(zip(a.pid[asleep].tolist(), a.x[asleep]))
    a.run(3000)
    b.run(3000)
    moved = [p for i, p in enumerate(a.pid.tolist()) if p in x_asleep
             and np.any(a.x[i] != x_asleep[p])]
    assert len(moved) > 5, "the landing spheres woke nobody: no wake-up tested"
    for u, w in zip(state_of(a), state_of(b)):
        assert np.array_equal(u, w)


def test_sleeping_resumes_bitwise_from_a_checkpoint(tmp_path):
    ref = _sleepy_bed(1)
    ref.run(12000)
    sim = _sleepy_bed(1)
    sim.run(9700)  # just after the first landings
    assert sim.n_asleep > 0
    path = sim.save(tmp_path / "ckpt.npz")
    sim, _ = Simulation.load(path, material=Material(cohesion=35e3))
    sim.run(2300)
    for u, w in zip(state_of(ref), state_of(sim)):
        assert np.array_equal(u, w)


def test_recorded_contacts_include_sleepers():
    """At a recorded step every contact is evaluated, asleep or not: the contact table is that
    of the same positions in an engine without sleeping."""
    sim = _sleepy_bed(1)
    sim.run(9000)
    assert sim.n_asleep > 200
    c = sim.contacts()
    st = make_state(np.concatenate([sim.x, sim.xw]),
                    np.concatenate([sim.radius, sim.radw]),
                    kind=[FREE] * sim.n_free + [FROZEN] * sim.xw.shape[0])
    # a fresh engine from the same positions (ids 0.. in this order) records the same pairs
    fresh = Simulation(st, sim.lo, sim.hi, Material(cohesion=35e3))
    f = fresh.contacts()
    ids = np.concatenate([sim.pid, sim.pidw])

    def pairs(table, idmap):
        i, j = idmap[np.asarray(table["i_id"])], idmap[np.asarray(table["j_id"])]
        return set(map(tuple, np.sort(np.stack([i, j], 1), axis=1).tolist()))

    ours = pairs(c, np.arange(ids.max() + 1))
    theirs = pairs(f, ids)
    assert len(ours) > sim.n_free and ours == theirs


def _springs(sim):
    """{(id, id'): spring [m] as seen from id < id'} of the free-free list entries (the list
    order, and which particle of a pair stores its spring, change at rebuilds)."""
    rows = np.repeat(np.arange(sim.n_free), np.diff(sim.offf))
    a, b = sim.pid[rows], sim.pid[sim.nbf]
    return {(min(p, q), max(p, q)): (h if p < q else -h)
            for p, q, h in zip(a.tolist(), b.tolist(), sim.histf)}


def test_sleeping_contacts_keep_their_springs():
    """While two touching particles sleep their contact is not evaluated: its tangential spring
    stays exactly what it was (carried over the rebuilds, not zeroed)."""
    sim = _sleepy_bed(1)
    sim.run(7000)
    assert np.count_nonzero(sim.quiet[sim.pid < 216] >= sim.sleep_steps) > 200
    before = {k: h for k, h in _springs(sim).items() if k[1] < 216}
    x = dict(zip(sim.pid.tolist(), sim.x.copy()))
    r0 = sim.rebuilds
    sim.run(1500)  # the drops are still in the air; a few creeping particles stay awake
    after = _springs(sim)
    # the particles never woken meanwhile: bitwise where they were (any kick would move them)
    still = {p for i, p in enumerate(sim.pid.tolist()) if p < 216 and np.array_equal(sim.x[i], x[p])}
    assert len(still) > 180 and sim.rebuilds > r0
    kept = [k for k in before if k[0] in still and k[1] in still]
    assert sum(np.any(before[k] != 0) for k in kept) > 100
    assert all(np.array_equal(before[k], after[k]) for k in kept)
