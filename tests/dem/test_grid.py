"""The cell order of the grid (:mod:`tpmsflow.dem.grid`): the blocked order of large grids
(``grid.cell_rows``) is a permutation of the cells made of whole x-rows and whole z-layer slabs;
the engine on it lists the same pairs, keeps its force units race-free, its 1-vs-2-thread
bitwise equality and its checkpoints."""

import numpy as np
import pytest

from tpmsflow.dem import Material, Simulation
from tpmsflow.dem import grid
from tpmsflow.dem.grid import cell_rows
from tpmsflow.dem.scenes import dense_pack


def _all_cells(rows, nc):
    nx, ny, nz = nc
    cz, cy, cx = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return rows[cz * ny + cy] + cx, cz  # (nz, ny, nx) linear index and layer of every cell


@pytest.mark.parametrize("nc", [(7, 23, 19), (9, 4, 6), (3, 3, 1)])
def test_blocked_order_is_a_permutation_of_whole_rows_and_slabs(nc):
    nx, ny, nz = nc
    rows, slabs = cell_rows(np.array(nc), layer_cells=40, slab_layers=4, block_cells=20)
    lin, cz = _all_cells(rows, nc)
    assert np.array_equal(np.sort(lin.ravel()), np.arange(nx * ny * nz))
    assert np.all(rows % nx == 0)  # the cells of an x-row are consecutive
    assert slabs[0] == 0 and slabs[-1] == nx * ny * nz and np.all(np.diff(slabs) > 0)
    slab_of = np.searchsorted(slabs, lin, side="right") - 1
    blocked = nx * ny > 40
    lz = 4 if blocked else 1
    assert np.array_equal(slab_of, cz // lz)  # slabs hold whole z-layers, lz of them
    if blocked:
        # inside a slab, blocks of y-rows of <= ~20 cells per layer, each block z-major
        nb = -(-nx * ny // 20)
        by = -(-ny // nb)
        yy = np.arange(ny)
        key = [(z // lz, y // by, z, y) for z in range(nz) for y in yy]
        want = np.empty(nz * ny, np.int64)
        for rank, (_, _, z, y) in enumerate(sorted(key)):
            want[z * ny + y] = rank * nx
        assert np.array_equal(rows, want)
        assert slabs.size - 1 == -(-nz // lz)


def test_small_grids_keep_the_z_major_order():
    nc = np.array([26, 26, 26])
    rows, slabs = cell_rows(nc)  # the 10^4 bed's grid, 676 cells per layer: not blocked
    assert 26 * 26 <= grid.LAYER_CELLS
    assert np.array_equal(rows, np.arange(26 * 26) * 26)
    assert np.array_equal(slabs, np.arange(27) * 26 * 26)
    rows, slabs = cell_rows(np.array([91, 91, 91]))  # the 10^6 bed's grid: blocked
    assert slabs.size - 1 == -(-91 // grid.SLAB_LAYERS)


def _block_small_grids(monkeypatch):
    """Grids of more than 16 cells per layer get the blocked order, slabs of 3 layers."""
    monkeypatch.setattr(grid, "LAYER_CELLS", 16)
    monkeypatch.setattr(grid, "BLOCK_CELLS", 16)
    monkeypatch.setattr(grid, "SLAB_LAYERS", 3)


@pytest.fixture
def blocked(monkeypatch):
    _block_small_grids(monkeypatch)


def _bed(threads=None, steps=400):
    st, lo, hi = dense_pack(2000)
    sim = Simulation(st, lo, hi, Material(cohesion=35e3), dt=1e-6, n_threads=threads)
    sim.run(steps)
    return sim


def test_blocked_order_lists_and_units(blocked, monkeypatch, assert_lists_exact, unit_steps):
    """On a bed binned in the blocked order: the lists equal brute force, the one-scan build
    and its count + fill fallback give the same lists entry for entry (both in scan order,
    which the force kernel's summation order follows), and every half-list pair of a row in
    unit u joins a particle of unit u or u - 1."""
    import tpmsflow.dem.run as run_mod
    sim = _bed()
    nx, ny, nz = sim.grid.nc
    assert nx * ny > 16 and sim.grid.slabs.size - 1 == -(-nz // 3)
    sim._rebuild()
    assert_lists_exact(sim, ascending=False)
    capped = sim.nbf.copy(), sim.nbw.copy()
    monkeypatch.setattr(run_mod, "_row_cap", lambda off: 1)  # every row overflows: fallback
    sim._rebuild()  # (the particles' order is that of the last rebuild already)
    assert np.array_equal(sim.nbf, capped[0]) and np.array_equal(sim.nbw, capped[1])
    assert np.count_nonzero(np.diff(sim.units)) >= 4
    du = unit_steps(sim)
    assert du.min() >= -1 and du.max() <= 0 and np.any(du == -1)


def test_blocked_order_same_physics_as_z_major(monkeypatch):
    """The cell order changes only the summation order: after 300 steps the particles of the
    two orders sit within 1e-9 d of each other (the rounding of a few hundred steps), while
    they moved ~1000 times more."""
    ref = _bed(steps=300)
    _block_small_grids(monkeypatch)
    blk = _bed(steps=300)
    assert not np.array_equal(ref.grid.rows, blk.grid.rows)
    a, b = np.argsort(ref.pid), np.argsort(blk.pid)
    st, _, _ = dense_pack(2000)
    d = 2 * ref.radius.max()
    moved = np.abs(ref.x[a] - st.x[ref.pid[a]]).max()
    assert moved > 1e-5 * d
    assert np.abs(ref.x[a] - blk.x[b]).max() < 1e-9 * d
    assert np.abs(ref.v[a] - blk.v[b]).max() < 1e-9 * np.abs(ref.v).max()


def test_blocked_order_bitwise_one_and_two_threads(blocked):
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    out = [_bed(th, 1500) for th in (1, 2)]
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for k in ("pid", "x", "v", "w", "histf", "units"):
        assert np.array_equal(getattr(out[0], k), getattr(out[1], k)), k


def test_blocked_order_resumes_bitwise(blocked, tmp_path):
    """A checkpoint carries the cell order its frozen particles were binned in."""
    ref = _bed(steps=600)
    sim = _bed(steps=300)
    path = sim.save(tmp_path / "ckpt.npz")
    sim, _ = Simulation.load(path, material=Material(cohesion=35e3))
    assert np.array_equal(sim.grid.rows, ref.grid.rows)
    sim.run(300)
    for k in ("pid", "x", "v", "w", "histf", "histw"):
        assert np.array_equal(getattr(ref, k), getattr(sim, k)), k
