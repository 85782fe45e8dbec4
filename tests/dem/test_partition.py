"""Force units (:mod:`tpmsflow.dem.partition`): race-free, balanced between threads by their
work measure ``work_cost``."""

import numpy as np

from tpmsflow.dem import Material, Simulation
from tpmsflow.dem.scenes import dense_pack, settling_pack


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
