"""The free-frozen list build skips free particles with no frozen particle in their 27 cells
(``lists.near_cells``): the flags are exactly the 27-cell block, and the lists stay those
of brute force."""

import numpy as np
import pytest

from tpmsflow.dem import Material, Simulation
from tpmsflow.dem.grid import cell_of, cell_rows
from tpmsflow.dem.lists import brute_force_pairs, build_list, near_cells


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
