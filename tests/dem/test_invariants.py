"""Invariants: energy, momentum, free fall, neighbour lists, mass, threads, stability guard."""

import numpy as np
import pytest

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, StabilityError, make_state
from tpmsflow.dem.lists import brute_force_pairs
from tpmsflow.dem.scenes import dense_pack, draining_box, gas_in_frozen_box, settling_pack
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


def random_spheres(rng, n, box, rmin, rmax, fixed=()):
    """Random sequential addition of n non-overlapping spheres in [0, box]^3 (after ``fixed``)."""
    pos, rad = [p for p, _ in fixed], [r for _, r in fixed]
    while len(pos) < n + len(fixed):
        p, r = rng.uniform(0, box, 3), rng.uniform(rmin, rmax)
        if all(np.linalg.norm(p - q) >= r + s for q, s in zip(pos, rad)):
            pos.append(p)
            rad.append(r)
    return np.array(pos[len(fixed):]), np.array(rad[len(fixed):])


@pytest.mark.parametrize("seed", range(10))
def test_neighbor_list_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    n, nw, box = 300, 120, 10 * D
    # 10 on box faces, 10 outside, then the rest; no sphere touches another, so nothing moves
    special = []
    for k in range(20):
        while True:
            p = rng.uniform(0, box, 3)
            p[[0, 2, 1, 0][k // 5]] = [0.0, box, -0.3 * D, box + 0.1 * D][k // 5]
            if all(np.linalg.norm(p - q) >= 1.0 * D for q in special):
                special.append(p)
                break
    fixed = [(p, 0.4 * D) for p in special]
    xw, radw = random_spheres(rng, nw, box, R, R, fixed=fixed)
    rest, rrest = random_spheres(rng, n - 20, box, 0.3 * D, 0.5 * D,
                                 fixed=fixed + list(zip(xw, radw)))
    x = np.concatenate([np.array(special), rest])
    rad = np.concatenate([np.full(20, 0.4 * D), rrest])
    pos = np.concatenate([x, xw])
    st = make_state(pos, np.concatenate([rad, radw]),
                    kind=np.r_[np.full(n, FREE), np.full(nw, FROZEN)])
    sim = Simulation(st, np.zeros(3), np.full(3, box), dt=1e-9, gravity=(0, 0, 0),
                     skin=0.3 * D, max_overlap=0.99)

    def check():
        # free-free: a half list, every unordered pair exactly once, listed under the higher row
        rows = [(i, int(j)) for i in range(sim.n_free) for j in sim.nbf[sim.offf[i]:sim.offf[i + 1]]]
        assert all(i > j for i, j in rows)
        got_f = [frozenset((int(sim.pid[i]), int(sim.pid[j]))) for i, j in rows]
        assert len(set(got_f)) == len(got_f)
        got_f = set(got_f)
        got_w = {(int(sim.pid[i]), int(sim.pidw[j])) for i in range(sim.n_free)
                 for j in sim.nbw[sim.offw[i]:sim.offw[i + 1]]}
        ref_f = {frozenset((int(sim.pid[i]), int(sim.pid[j]))) for i, j in
                 brute_force_pairs(sim.x, sim.radius, sim.x, sim.radius, sim.skin, True)}
        ref_w = {(int(sim.pid[i]), int(sim.pidw[j])) for i, j in
                 brute_force_pairs(sim.x, sim.radius, sim.xw, sim.radw, sim.skin, False)}
        assert got_f == ref_f and got_w == ref_w
        assert len(ref_f) > 50 and len(ref_w) > 20

    check()
    # the ten particles outside are flagged at the first step and removed at the next rebuild
    sim.run(1)
    assert sim.n_inside == n - 10 and sim.n_evacuated == 10
    sim._rebuild()
    assert sim.n_free == n - 10 and sim.n_removed == 10
    ex = sim.exits()
    assert dict(zip(ex["id"].tolist(), ex["face"].tolist())) == {
        **{i: 2 for i in range(10, 15)}, **{i: 1 for i in range(15, 20)}}
    check()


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


def test_stability_guard_fires_for_large_dt():
    st, lo, hi = dense_pack()
    sim = Simulation(st, lo, hi, Material(), dt=20e-6)
    with pytest.raises(StabilityError) as err:
        sim.run(2000)
    e = err.value
    assert e.limit in (0.15, 0.5 * sim.skin)
    assert e.value > e.limit
    msg = str(e)
    assert f"particle id {e.particle_id}" in msg and "reduce dt" in msg and "step" in msg
    assert np.all(np.isfinite(sim.x))


def test_stability_guard_quiet_at_nominal_dt():
    st, lo, hi = dense_pack()
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    sim.run(2000)
    assert sim.max_overlap() < 0.05 * D


def test_bitwise_identical_one_and_two_threads():
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    out = []
    for th in (1, 2):
        st, lo, hi = dense_pack(2000)
        sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6, n_threads=th)
        sim.run(1500)
        out.append((sim.pid.copy(), sim.x.copy(), sim.v.copy(), sim.w.copy(), sim.histf.copy()))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for a, b in zip(*out):
        assert np.array_equal(a, b)


def test_force_units_race_free(unit_steps):
    """The force kernel runs units of one parity in parallel: every half-list pair of a row
    in unit u must join a particle of unit u or u - 1, so that units two apart never write
    the same particle (on a dense bed, whose rows reach into the unit before)."""
    st, lo, hi = dense_pack(2000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    sim.run(400)
    u = sim.units
    assert u[0] == 0 and u[-1] == sim.n_free and np.all(np.diff(u) >= 0)
    assert np.count_nonzero(np.diff(u)) >= 8
    du = unit_steps(sim)
    assert du.min() >= -1 and du.max() <= 0 and np.any(du == -1)


def test_force_units_balance_cost_not_count():
    """Units are split at the layer start nearest to each equal share of the *work*
    (particles + list entries), not of the particle count: 100 layers of random size, the
    entries per particle twice as many in the upper half; every unit holds >= 1 layer, every
    bound lies within half the costliest layer of its share, and the lower units hold more
    particles than the upper ones."""
    from tpmsflow.dem.partition import layer_units
    rng = np.random.default_rng(3)
    nz, m = 100, 16
    per_layer = rng.integers(50, 150, nz)
    start = np.concatenate([[0], np.cumsum(per_layer)]).astype(np.int64)  # 1 cell per layer
    n = int(start[-1])
    w = np.where(np.arange(n) < start[nz // 2], 5, 10)  # work per particle
    cost = np.concatenate([[0], np.cumsum(w)]).astype(np.int64)
    b = layer_units(start, np.arange(nz + 1, dtype=np.int64), m, cost)  # 1 cell per slab
    assert b.size == m + 1 and b[0] == 0 and b[-1] == n
    assert np.all(np.isin(b, start)) and np.all(np.diff(b) > 0)
    layer_cost = np.diff(cost[start])
    target = cost[-1] * np.arange(1, m) // m
    assert np.all(np.abs(cost[b[1:-1]] - target) <= 0.5 * layer_cost.max())
    count = np.diff(b)
    assert count[: m // 2 - 1].mean() > 1.5 * count[m // 2 + 1:].mean()


def _sorted_start(sim):
    from tpmsflow.dem.constants import INDEX
    from tpmsflow.dem.grid import cell_of, counting_sort
    cells = np.empty(sim.n_free, INDEX)
    cell_of(sim.x, sim.grid.lo, sim.grid.h, sim.grid.nc, sim.grid.rows, cells)
    order, start = counting_sort(cells, np.ones(sim.n_free, np.bool_), sim._ncell)
    assert np.array_equal(order, np.arange(sim.n_free))  # called right after a rebuild
    return start


def test_force_units_balance_two_threads(unit_steps):
    """The engine's units split the force kernel's work (particles + entries + contacts, the
    measure they are cut by: ``work_cost``) evenly among 2 threads in both phases, where whole
    z-layers cannot (a bed of ~21 layers of cells: one layer per unit leaves one thread 14 %
    more than the mean), and they are race-free. (Measured by entries alone, without the
    contacts, the same units balance to 0.986.)"""
    from tpmsflow.dem.constants import N_UNITS
    from tpmsflow.dem.partition import layer_units, units_balance, work_cost
    st, lo, hi = dense_pack(2000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    sim.run(400)
    sim._rebuild()
    cost = work_cost(sim.x, sim.radius, sim.xw, sim.radw, sim.offf, sim.nbf, sim.offw, sim.nbw)
    layers = layer_units(_sorted_start(sim), sim.grid.slabs, N_UNITS, cost)
    assert units_balance(layers, cost, 2) < 0.9  # the scene is one where layers are coarse
    assert units_balance(sim.units, cost, 2) > 0.99
    assert units_balance(sim.units, cost, 4) >= units_balance(layers, cost, 4)
    du = unit_steps(sim)
    assert du.min() >= -1 and du.max() <= 0


def _landing_lattice(steps=3500):
    """A 3000-sphere lattice (spacing 1.08 d) fallen onto its frozen floor for ``steps``
    steps: contacts in the lowest layers only (the 10k falling scene of compare_peers.py in
    small), freshly rebuilt."""
    st, lo, hi = settling_pack(3000)
    sim = Simulation(st, lo, hi, Material(), dt=1e-6)
    sim.run(steps)
    sim._rebuild()
    return sim


def test_work_cost_counts_contacts():
    """The work measure of the force units is particles + list entries + CONTACT_WORK per entry
    whose pair overlaps: checked against the overlaps computed here with numpy and against
    the contacts the force kernel itself records at the same positions."""
    from tpmsflow.dem.partition import CONTACT_WORK, work_cost
    sim = _landing_lattice()
    n = sim.n_free
    rows_f = np.repeat(np.arange(n), np.diff(sim.offf))
    rows_w = np.repeat(np.arange(n), np.diff(sim.offw))
    ov_f = (np.linalg.norm(sim.x[rows_f] - sim.x[sim.nbf], axis=1)
            < sim.radius[rows_f] + sim.radius[sim.nbf])
    ov_w = (np.linalg.norm(sim.x[rows_w] - sim.xw[sim.nbw], axis=1)
            < sim.radius[rows_w] + sim.radw[sim.nbw])
    per_row = (np.bincount(rows_f[ov_f], minlength=n) + np.bincount(rows_w[ov_w], minlength=n))
    assert 100 < per_row.sum() < 0.5 * (sim.nbf.size + sim.nbw.size)  # some contacts, not all
    expect = (np.arange(n + 1) + sim.offf + sim.offw
              + CONTACT_WORK * np.concatenate([[0], np.cumsum(per_row)]))
    cost = work_cost(sim.x, sim.radius, sim.xw, sim.radw, sim.offf, sim.nbf, sim.offw, sim.nbw)
    assert CONTACT_WORK > 0 and np.array_equal(cost, expect)
    sim._forces(record=True)
    c = sim.contacts()
    assert c["overlap"].size == per_row.sum() and np.all(c["overlap"] > 0)
    assert np.array_equal(sim.uwork, np.diff(cost[sim.units]))


def test_force_units_balance_contacts(unit_steps):
    """Where the contacts crowd into the lowest layers (a lattice landing on its floor), the
    engine's units split the work *with* the contacts evenly among 2 threads in both phases,
    where units that balance particles and entries alone leave one thread more than 10 %
    over the even share; still race-free."""
    from tpmsflow.dem.constants import N_UNITS
    from tpmsflow.dem.partition import entry_cost, force_units, units_balance, work_cost
    sim = _landing_lattice()
    cost = work_cost(sim.x, sim.radius, sim.xw, sim.radw, sim.offf, sim.nbf, sim.offw, sim.nbw)
    by_entries = force_units(_sorted_start(sim), sim.grid.slabs, N_UNITS,
                             entry_cost(sim.offf, sim.offw), sim.offf, sim.nbf)
    assert units_balance(by_entries, cost, 2) < 0.9
    assert units_balance(sim.units, cost, 2) > 0.99
    du = unit_steps(sim)
    assert du.min() >= -1 and du.max() <= 0


def test_force_units_never_race():
    """Equal-work cuts are pulled down where a unit's rows reach below the unit before: a list in
    which every row pairs with the particle ``span`` behind (up to a layer of 40 particles, as
    a grid allows; 64 equal units would hold 19) gets units whose pairs join unit u or u - 1
    only, and still splits the work evenly in two in both phases."""
    from tpmsflow.dem.partition import force_units, units_balance
    n, nz = 1200, 30
    start = np.linspace(0, n, nz + 1).astype(np.int64)  # 1 cell per layer, 40 particles each
    slabs = np.arange(nz + 1, dtype=np.int64)  # 1 cell per slab
    for span in (1, 10, 25, 40):
        i = np.arange(span, n)
        offf = np.concatenate([[0], np.cumsum(np.r_[np.zeros(span), np.ones(n - span)])]).astype(np.int64)
        nbf = (i - span).astype(np.int32)
        cost = np.arange(n + 1, dtype=np.int64) + offf
        b = force_units(start, slabs, 64, cost, offf, nbf)
        assert b[0] == 0 and b[-1] == n and np.all(np.diff(b) >= 0)
        unit_of = np.searchsorted(b, np.arange(n), side="right") - 1
        du = unit_of[nbf] - unit_of[i]
        assert du.min() >= -1 and du.max() <= 0, span
        assert units_balance(b, cost, 2) > 0.99 and b.size - 1 >= 8, span


@pytest.mark.parametrize("cap", ["last build", "overflowing"])
def test_rebuilt_lists_exact(monkeypatch, cap, assert_lists_exact):
    """Lists rebuilt on a dense settling bed equal brute force, both through the one-scan
    build bounded by the last build's rows and through its fallback when a row overflows the
    bound (count, then fill); every row in scan order (ascending j: both ways of building
    must give the same list, and the force kernel's summation order depends on it)."""
    import tpmsflow.dem.run as run_mod
    if cap == "overflowing":
        monkeypatch.setattr(run_mod, "_row_cap", lambda off: 1)
    st, lo, hi = dense_pack(2000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    sim.run(400)
    sim._rebuild()
    assert_lists_exact(sim)


def _reference_forces(sim):
    """Forces, torques, springs and records of every list entry, evaluated one entry at a time
    in plain Python with the contact law (``pair_force.py_func``), as the row-by-row kernel did
    before the batches."""
    from tpmsflow.dem.contact import P_GN, P_GSTAR, P_GT, P_KC, P_MU, P_YSTAR, pair_force
    law = pair_force.py_func
    n = sim.n_free
    f = sim.mass[:, None] * sim.g[None, :]
    t = np.zeros((n, 3))
    out = {}
    for off, nb, hist, xs, rads, coef, frozen in (
            (sim.offf, sim.nbf, sim.histf, sim.x, sim.radius, sim.pff, False),
            (sim.offw, sim.nbw, sim.histw, sim.xw, sim.radw, sim.pfw, True)):
        h = np.zeros_like(hist)
        rec = np.zeros_like(hist)
        for i in range(n):
            for k in range(off[i], off[i + 1]):
                j = nb[k]
                d = sim.x[i] - xs[j]
                if d @ d >= (sim.radius[i] + rads[j]) ** 2:
                    continue
                mi = sim.mass[i]
                ms = mi if frozen else mi * sim.mass[j] / (mi + sim.mass[j])
                vr = sim.v[i] - (0.0 if frozen else sim.v[j])
                wj = np.zeros(3) if frozen else sim.w[j]
                fx, fy, fz, qx, qy, qz, hx, hy, hz, delta, fn = law(
                    *d, sim.radius[i], rads[j], ms, *vr, *sim.w[i], *wj, *hist[k],
                    coef[P_YSTAR], coef[P_GSTAR], coef[P_GN], coef[P_GT], coef[P_MU],
                    coef[P_KC], sim.dt)
                F, q = np.array([fx, fy, fz]), np.array([qx, qy, qz])
                f[i] += F
                t[i] -= (sim.radius[i] - 0.5 * delta) * q
                if not frozen:
                    f[j] -= F
                    t[j] -= (sim.radius[j] - 0.5 * delta) * q
                h[k] = hx, hy, hz
                rec[k] = delta, fn, np.linalg.norm(F)
        out["w" if frozen else "f"] = (h, rec)
    return f, t, out


def test_batched_force_kernel_equals_entry_by_entry_reference():
    """The force kernel tests list entries in batches, gathers the contacts, evaluates their
    law as SIMD code and scatters the results; on a dense cohesive bed (several full batches
    per unit, sliding and sticking contacts, frozen floor) it must give what evaluating each
    entry on its own gives: forces, torques, springs (zero for open entries) and records."""
    from tpmsflow.dem.constants import BATCH
    from tpmsflow.dem.contact import P_GSTAR, P_MU
    st, lo, hi = dense_pack(2000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    sim.run(400)
    # most units' free-free entries fill several batches; some last batch is partial
    per_unit = np.diff(sim.offf[sim.units])
    assert np.sum(per_unit > 2 * BATCH) >= 8 and np.any(per_unit % BATCH)
    sim.histf[:] += 1e-9  # springs also on open entries: they must come back zeroed
    sim._sync_touch()  # (flagged as such, as a rebuild or a load would)
    f_ref, t_ref, ref = _reference_forces(sim)
    sim._forces(record=True)
    for name, got, want in (("f", sim.f, f_ref), ("t", sim.t, t_ref),
                            ("histf", sim.histf, ref["f"][0]), ("histw", sim.histw, ref["w"][0]),
                            ("recf", sim._recf, ref["f"][1]), ("recw", sim._recw, ref["w"][1])):
        scale = np.abs(want).max(axis=0)
        assert np.all(scale > 0), name
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale.max(), err_msg=name)
    # open entries have exactly zero springs; both contact regimes occur
    open_f = sim._recf[:, 0] == 0
    assert open_f.any() and np.all(sim.histf[open_f] == 0)
    # sliding contacts sit on the Coulomb limit kt |h| = mu |F_n,Hertz+damping| (cohesion
    # excluded); sticking ones below it: both must occur for the test to cover the select
    r0 = sim.radius[0]
    assert np.all(sim.radius == r0)
    delta, fn = sim._recf[~open_f, 0], sim._recf[~open_f, 1]
    r = 2 * r0 - delta
    fn_hd = fn + 35e3 * np.pi * (r0**2 - (r / 2) ** 2)
    kt = 8 * sim.pff[P_GSTAR] * np.sqrt(0.5 * r0 * delta)
    kt_h = kt * np.linalg.norm(sim.histf[~open_f], axis=1)
    ratio = kt_h / (sim.pff[P_MU] * np.abs(fn_hd))
    assert np.all(ratio < 1 + 1e-6)
    assert np.sum(ratio > 1 - 1e-6) > 10 and np.sum(ratio < 0.9) > 10


def test_contact_flags_follow_the_contacts():
    """The force kernel's per-entry contact flags (only the springs of flagged entries are ever
    zeroed): after a force evaluation, between rebuilds too, an entry is flagged exactly when
    it was in contact (its record), and every unflagged entry has a spring of exactly +0.0, the
    invariant ``touch_flags`` derives at rebuilds and loads; checked on a dense cohesive bed
    settling, where contacts close and open (some ended within one step, without a rebuild)."""
    from tpmsflow.dem.history import touch_flags
    st, lo, hi = dense_pack(2000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    ended = 0
    for _ in range(8):
        rebuilds, was = sim.rebuilds, sim.touchf.copy()
        sim.run(23)
        if sim.rebuilds == rebuilds:
            ended += int(np.sum((was == 1) & (sim.touchf == 0)))
        for touch, hist, rec in ((sim.touchf, sim.histf, sim._recf),
                                 (sim.touchw, sim.histw, sim._recw)):
            assert np.array_equal(touch, (rec[:, 0] > 0).astype(np.uint8))
            assert not np.any(hist[touch == 0].view(np.int64))  # +0.0 exactly
            assert np.all(touch_flags(hist) <= touch)
    assert ended > 0


@pytest.mark.parametrize("layer", ["workqueue", "tbb"])
def test_warns_on_slow_threading_layer(monkeypatch, layer):
    """A Simulation warns (once) when Numba runs its kernels on the workqueue or TBB layer
    (measured 100 us to ms per parallel region against ~1 us with OpenMP), not on OpenMP."""
    import numba

    import tpmsflow.dem.run as run_mod
    monkeypatch.setattr(run_mod, "_LAYER_WARNED", [])
    monkeypatch.setattr(numba, "threading_layer", lambda: layer)
    st, lo, hi = gas_in_frozen_box(n_side=4, walls=False)
    import warnings
    with pytest.warns(RuntimeWarning, match=f"threading layer is '{layer}'.*libgomp1"):
        Simulation(st, lo, hi, Material(), dt=1e-6)
    with warnings.catch_warnings():  # once per process
        warnings.simplefilter("error")
        Simulation(st, lo, hi, Material(), dt=1e-6)
    monkeypatch.setattr(run_mod, "_LAYER_WARNED", [])
    monkeypatch.setattr(numba, "threading_layer", lambda: "omp")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Simulation(st, lo, hi, Material(), dt=1e-6)
