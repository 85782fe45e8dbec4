"""Verlet neighbour lists (:mod:`tpmsflow.dem.lists`): free-free and free-frozen lists equal
brute force, fresh and rebuilt, and the free-frozen build skips free particles with no frozen
particle in their 27 cells (``lists.near_cells``)."""

import numpy as np
import pytest

from tpmsflow.dem import FREE, FROZEN, Material, Simulation, make_state
from tpmsflow.dem.grid import cell_of, cell_rows
from tpmsflow.dem.lists import brute_force_pairs, build_list, near_cells
from tpmsflow.dem.scenes import dense_pack
from tpmsflow.params import D_PARTICLE

D = D_PARTICLE  # [m]
R = D / 2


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


@pytest.mark.parametrize("blocked", [False, True])
def test_near_cells_is_the_27_cell_block(blocked):
    """Against a direct count over each cell's block of 3 x 3 x 3 (clamped at the grid's
    faces), on random occupancy, in the z-major order and in a blocked order."""
    nc = np.array([7, 5, 6])
    nx, ny, nz = nc
    rows, _ = cell_rows(nc, layer_cells=4, slab_layers=2, block_cells=10) if blocked \
        else cell_rows(nc)
    if blocked:  # the order really is another one
        assert not np.array_equal(rows, np.arange(nz * ny) * nx)
    rng = np.random.default_rng(5)
    occ = rng.random((nz, ny, nx)) < 0.06  # (cz, cy, cx)
    occ[0, 0, 0] = occ[nz - 1, ny - 1, nx - 1] = True  # corners: the clamped blocks
    counts = np.zeros(nx * ny * nz, np.int64)
    for cz, cy, cx in zip(*np.nonzero(occ)):
        counts[rows[cz * ny + cy] + cx] = rng.integers(1, 4)
    start = np.concatenate([[0], np.cumsum(counts)])
    near = near_cells(start, rows, nc)
    assert near.dtype == np.uint8 and near.shape == (nx * ny * nz,)
    n_near = 0
    for cz in range(nz):
        for cy in range(ny):
            for cx in range(nx):
                block = occ[max(cz - 1, 0):cz + 2, max(cy - 1, 0):cy + 2, max(cx - 1, 0):cx + 2]
                assert near[rows[cz * ny + cy] + cx] == int(block.any()), (cx, cy, cz)
                n_near += int(block.any())
    assert 0 < n_near < nx * ny * nz  # both kinds of cell occur


def test_free_frozen_lists_skip_far_particles_and_stay_exact():
    """A settled bed in a box of frozen spheres: most free particles lie in cells without a
    frozen neighbour cell and are skipped; the free-frozen list is brute force's, and the same
    as a build that scans every particle."""
    import pathlib

    from tpmsflow.dem.scenes import random_pack_in_box

    # the packing takes minutes to make: kept where the benchmarks keep theirs (gitignored)
    cache = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / ".cache"
    st, lo, hi = random_pack_in_box(3000, cache=cache)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6)
    sim.run(300)
    sim._rebuild()
    g = sim.grid
    cells = np.empty(sim.n_free, np.int64)
    cell_of(sim.x, g.lo, g.h, g.nc, g.rows, cells)
    near = sim._frozen_near()
    skipped = near[cells] == 0
    assert 0.3 < skipped.mean() < 1.0  # the skip is exercised, and so is the scan
    got = {(int(i), int(j)) for i in range(sim.n_free)
           for j in sim.nbw[sim.offw[i]:sim.offw[i + 1]]}
    ref = set(brute_force_pairs(sim.x, sim.radius, sim.xw, sim.radw, sim.skin, False))
    assert got == ref and len(ref) > 50
    assert not any(skipped[i] for i, _ in ref)  # no skipped particle has a frozen neighbour
    off, nb = build_list(sim.x, sim.radius, sim.xw, sim.radw, sim._startw, g, sim.skin, False)
    assert np.array_equal(off, sim.offw) and np.array_equal(nb, sim.nbw)
