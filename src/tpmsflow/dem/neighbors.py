"""Neighbour search: a uniform cell grid plus a Verlet skin, CSR neighbour lists.

Free particles keep two CSR lists: free-free (``nbf``), a *half* list (pair i > j listed once,
under i, the later particle in the spatially sorted order), and free-frozen (``nbw``), listed
under the free particle. Frozen particles are binned once into their own grid at set-up;
frozen-frozen pairs never appear.

The particles are sorted by cell, in the cell order of :func:`cell_rows` (z-major, or on large
grids slabs of z-layers cut into blocks of y-rows). The half list is paired with a split of the
sorted particles into *units* (:func:`force_units`: whole slabs of z-layers, :func:`layer_units`,
or equal shares of work cut at any particle where that balances the threads better): a pair of
unit u joins particles of unit u or unit u - 1, so units of equal parity never write the same
particle and the force kernel runs even units in parallel, then odd ones, race-free and with a
summation order that does not depend on the number of threads. The units are split by work
(particles + list entries + contacts, :func:`work_cost`), not by particle count.

The grid covers the box plus a margin; particles outside it are clamped into the edge cells,
which is safe because clamping never increases the index distance between two particles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ._sources import cache_ok
from .constants import FLOAT, INDEX, NBR

#: the digest of the sibling sources these kernels compile in (their globals and the functions
#: they inline or call; listed in ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`.
#: Numba's on-disk cache is keyed on this file alone, so this line is what tells it that one of
#: those changed (``python -m tpmsflow.kernel_sources --write`` records it; a test checks it)
SOURCES_DIGEST = "2c15d79f3096edaa"
CACHE = cache_ok(__name__, SOURCES_DIGEST)


#: the cell order is blocked where a z-layer of the grid has more cells than this, into blocks
#: of y-rows of at most ~``BLOCK_CELLS`` cells per layer (see :func:`cell_rows`)
LAYER_CELLS = 2048
BLOCK_CELLS = 1024
#: z-layers per slab of the blocked cell order (:func:`cell_rows`)
SLAB_LAYERS = 4


def cell_rows(nc, layer_cells=None, slab_layers=None, block_cells=None):
    """The cell order: ``rows`` (nz * ny,) int64, the linear index of the first cell of each
    x-row of cells (cz, cy) (cell (cx, cy, cz) is ``rows[cz * ny + cy] + cx``: the cells of a
    row stay consecutive), and ``slabs`` (ns + 1,) int64, the first cell of each slab of whole
    z-layers (the last entry: the number of cells). Defaults: ``LAYER_CELLS``,
    ``SLAB_LAYERS``, ``BLOCK_CELLS``, read at the call.

    A grid whose z-layer holds at most ``layer_cells`` cells is ordered z-major (cz, cy, cx),
    one slab per layer. A larger one is cut into slabs of ``slab_layers`` z-layers, each slab
    into blocks of y-rows of at most ~``block_cells`` cells per layer, ordered (slab, block,
    cz, cy, cx): a particle's partners then lie about one block layer ahead in memory rather
    than one whole z-layer. A pair of cells at most one apart on each axis lies in one slab or
    two consecutive ones, so the force units stay race-free when cut at slab starts.

    Why: in the z-major order the force kernel reads a particle's partners in the next z-layer
    about one layer after it read them the first time; at 10^6 particles (91^2 cells per layer,
    ~12 000 particles, ~1.6 MB of state) that no longer fits the 512 KB L2 of the AMD EPYC VM.
    Measured there (SJKR bed of ``benchmarks/step_cost.py``, 10^6 particles, 1 thread, one
    process, 5 rounds, medians, 2026-12-18): force kernel alone z-major 192.1 ns per particle,
    blocks of 1024 cells with slabs of 2 / 4 / 8 layers 178.6 / 166.1 / 173.3 ns; whole steps
    198.0 -> 192.3 / 181.9 / 178.4 ns; against a copy of the engine before, alternating:
    10^6 bed 155.0 -> 147.2 ns per particle-step on 1 thread, 81.7 -> 76.3 on 2; 2 x 10^5 bed
    152.3 -> 145.0 and 78.8 -> 75.2 (``benchmarks/README.md``, 2026-12-18 evening). Slabs of 4
    keep 16 units at 10^6 and 8 at 2 x 10^5 (the units are at least a slab long), enough to
    balance 8 and 4 threads. At 10^4 particles (26^2
    cells per layer) the order is z-major, as before: results bitwise those of the engine
    before it."""
    layer_cells = LAYER_CELLS if layer_cells is None else layer_cells
    slab_layers = SLAB_LAYERS if slab_layers is None else slab_layers
    block_cells = BLOCK_CELLS if block_cells is None else block_cells
    nx, ny, nz = (int(a) for a in nc)
    if nx * ny <= layer_cells:
        nb, lz = 1, 1
    else:
        nb, lz = -(-nx * ny // max(block_cells, 1)), max(int(slab_layers), 1)
    by = -(-ny // nb)
    rows = np.empty(nz * ny, INDEX)
    slabs = [0]
    c = 0
    for z0 in range(0, nz, lz):
        for y0 in range(0, ny, by):
            for cz in range(z0, min(z0 + lz, nz)):
                for cy in range(y0, min(y0 + by, ny)):
                    rows[cz * ny + cy] = c
                    c += nx
        slabs.append(c)
    return rows, np.asarray(slabs, INDEX)


@dataclass
class Grid:
    """Uniform cell grid. ``lo`` [m], ``h`` cell edge [m] (>= largest cut-off), ``nc`` cells per
    axis; ``rows``, ``slabs``: the cell order (:func:`cell_rows`, from ``nc``)."""

    lo: np.ndarray
    h: float
    nc: np.ndarray
    rows: np.ndarray | None = None
    slabs: np.ndarray | None = None

    def __post_init__(self):
        if self.rows is None or self.slabs is None:
            self.rows, self.slabs = cell_rows(self.nc)

    @classmethod
    def covering(cls, lo, hi, cutoff: float, margin: float, max_cells: int) -> "Grid":
        """Cells of edge >= cutoff over [lo - margin, hi + margin], at most ~max_cells of them
        (a sparse scene in a large box gets larger cells instead of a huge empty grid)."""
        lo = np.asarray(lo, FLOAT) - margin
        hi = np.asarray(hi, FLOAT) + margin
        cutoff = max(cutoff, float(np.prod(hi - lo) / max(max_cells, 1)) ** (1.0 / 3.0))
        nc = np.maximum(1, np.floor((hi - lo) / cutoff).astype(INDEX))
        h = float(np.max((hi - lo) / nc))
        nc = np.maximum(1, np.ceil((hi - lo) / h).astype(INDEX))
        return cls(lo=lo, h=h, nc=nc)


@njit(parallel=True, cache=CACHE)
def cell_of(x, lo, h, nc, rows, out):
    """Linear cell index of every row of x (clamped to the grid; ``rows``: the cell order,
    :func:`cell_rows`)."""
    n = x.shape[0]
    for i in prange(n):
        ix, iy, iz = _cell_xyz(x[i], lo, h, nc)
        out[i] = rows[iz * nc[1] + iy] + ix


@njit(cache=CACHE)
def counting_sort(cells, keep, ncell):
    """Stable counting sort of the kept particles by cell.

    Returns (order, start): ``order[k]`` is the old index of the k-th sorted particle,
    ``start[c]:start[c+1]`` the sorted range of cell c.
    """
    n = cells.shape[0]
    count = np.zeros(ncell + 1, INDEX)
    m = 0
    for i in range(n):
        if keep[i]:
            count[cells[i] + 1] += 1
            m += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    start = count.copy()
    fill = count[:-1].copy()
    order = np.empty(m, INDEX)
    for i in range(n):
        if keep[i]:
            c = cells[i]
            order[fill[c]] = i
            fill[c] += 1
    return order, start


@njit(parallel=True, cache=CACHE)
def gather_rows(order, a, out):
    """``out[:] = a[order]`` for a 2-D array, in parallel (numpy's fancy indexing is serial; the
    rebuild permutes 11 state arrays: 10k falling lattice, rebuild 5.2 -> 4.9 ms on 1 thread,
    3.3 -> 3.0 ms on 2). ``out`` comes from the caller: see :func:`permuted`."""
    for k in prange(order.shape[0]):
        for c in range(a.shape[1]):
            out[k, c] = a[order[k], c]


@njit(parallel=True, cache=CACHE)
def gather(order, a, out):
    """``out[:] = a[order]`` for a 1-D array, in parallel."""
    for k in prange(order.shape[0]):
        out[k] = a[order[k]]


def permuted(order, a):
    """``a[order]`` (1-D or 2-D) by the parallel gathers, into an array numpy allocates.

    numpy asks the kernel for transparent huge pages (``madvise(MADV_HUGEPAGE)``) on every
    allocation of >= 4 MiB; arrays allocated inside compiled code (Numba's allocator) get
    4 KiB pages, unless the system enables huge pages for all memory. The state arrays are
    where the force kernel's partners are read, in a window of ~two z-layers of cells that at
    10^6 particles spans several MB: with 4 KiB pages each partner row risks a TLB miss.
    Measured on the 10^6 SJKR bed of ``benchmarks/step_cost.py`` (1 thread): the force kernel
    alone 93.3 -> 90.8 ns per particle with the same state in numpy- instead of
    Numba-allocated arrays (one process, alternating); whole runs within the day's noise, and
    with these arrays no system THP setting stands apart any more (benchmarks/README.md,
    "Engine changes of 2026-12-16").
    """
    out = np.empty((order.shape[0],) + a.shape[1:], a.dtype)
    if a.ndim == 2:
        gather_rows(order, a, out)
    else:
        gather(order, a, out)
    return out


@njit(inline="always")
def _cell_xyz(xi, lo, h, nc):
    ix = int(np.floor((xi[0] - lo[0]) / h))
    iy = int(np.floor((xi[1] - lo[1]) / h))
    iz = int(np.floor((xi[2] - lo[2]) / h))
    ix = min(max(ix, 0), nc[0] - 1)
    iy = min(max(iy, 0), nc[1] - 1)
    iz = min(max(iz, 0), nc[2] - 1)
    return ix, iy, iz


@njit(inline="always")
def _near(x, i, xs, j, cut):
    """|x_i - xs_j| < cut, compared squared (also the force kernel's contact test,
    ``integrate._list_forces``, compiled in there: see :mod:`tpmsflow.dem._sources`)."""
    dx = x[i, 0] - xs[j, 0]
    dy = x[i, 1] - xs[j, 1]
    dz = x[i, 2] - xs[j, 2]
    return dx * dx + dy * dy + dz * dz < cut * cut


@njit(parallel=True, cache=CACHE)
def scan_neighbors(x, rad, xs, rads, start_s, lo, h, nc, rows, skin, same, fill, counts, offsets,
                   nb, capped, near):
    """Particles j of set s with |x_i - x_j| < r_i + r_j + skin, scanning the 27 cells around i
    (as 9 rows of 3 consecutive cells).

    ``near`` (uint8 per cell, :func:`near_cells` of set s) not empty: a particle whose cell has
    ``near`` 0 has no particle of s in its 27 cells and is not scanned (no entries).

    ``fill`` False: ``counts[i]`` = how many. ``fill`` True: write them into CSR ``nb`` from
    ``offsets[i]`` (same scan order). ``capped`` (n, cap) not empty: one pass, the first ``cap``
    of row i into ``capped[i]`` and ``counts[i]`` = how many in all (the caller falls back to
    count + fill when a row overflows). ``same``: set s is the cell-sorted set of i itself, and
    only j < i is listed (half list); in sorted order every j of a higher cell is > i, so
    ending each cell's range at i is the whole test.

    Why the pair is listed under the later particle (partners j < i, "backward"; the engine
    listed it under the earlier one until 2026-12-20): the force kernel then reads a partner's
    rows after the sweep over its own rows has brought them in, instead of being the first to
    touch them, ahead of that sweep, where the hardware prefetchers do not follow (counted by
    ``benchmarks/reuse.py``: at 10^6 and a 1 MB cache, partner-x misses 0.70 -> 0.36 per
    particle, the own rows' 0.09 -> 0.58, the total the same). Measured (``benchmarks/README.md``,
    2026-12-20 from 07:33), 1 thread, the settled SJKR beds of ``benchmarks/step_cost.py`` with
    their lists turned around, in one process: force kernel alone (11 rounds) 10^6 bed 89.9 ->
    75.6 ns per particle (round by round 0.915), 10k bed 69.3 -> 67.4 (0.994); whole steps
    (``--lists``, 9 rounds) 10^6 88.0 -> 83.8 ns per particle-step (0.926), 10k 68.2 -> 69.9
    (1.013): the flat cost 10^6 / 10^4 1.275 -> 1.196.
    """
    n = x.shape[0]
    skip = near.shape[0] > 0
    for i in prange(n):
        ix, iy, iz = _cell_xyz(x[i], lo, h, nc)
        if skip and near[rows[iz * nc[1] + iy] + ix] == 0:
            if not fill:
                counts[i] = 0
            continue
        k = offsets[i] if fill else 0
        c = 0
        cap = capped.shape[1]
        x0 = max(ix - 1, 0)
        x1 = min(ix + 2, nc[0])
        for cz in range(max(iz - 1, 0), min(iz + 2, nc[2])):
            for cy in range(max(iy - 1, 0), min(iy + 2, nc[1])):
                # the three cells cx - 1 .. cx + 1 of a row are consecutive in the cell order,
                # so their particles are one range of the sorted set: 9 ranges, not 27 cells
                # (measured on the L = 40 d discharge cell at t* = 0.16, 1 thread, beside two
                # other jobs: free-free list build 34 -> 19 ms, free-frozen 11 -> 6 ms)
                row = rows[cz * nc[1] + cy]
                j0 = start_s[row + x0]
                j1 = start_s[row + x1]
                if same and j1 > i:
                    j1 = i
                if fill:
                    for j in range(j0, j1):
                        if _near(x, i, xs, j, rad[i] + rads[j] + skin):
                            nb[k + c] = j
                            c += 1
                elif cap > 0:
                    # branch-free: every candidate is stored, the count advances only for a
                    # neighbour (a row that overflows the cap is rebuilt by the fallback);
                    # measured on the 10k falling lattice, 1 thread: scan 2.26 -> 1.78 ms
                    for j in range(j0, j1):
                        capped[i, min(c, cap - 1)] = j
                        c += int(_near(x, i, xs, j, rad[i] + rads[j] + skin))
                else:
                    for j in range(j0, j1):
                        c += int(_near(x, i, xs, j, rad[i] + rads[j] + skin))
        if not fill:
            counts[i] = c


_NO_CAP = np.zeros((0, 0), NBR)
_NO_NEAR = np.zeros(0, np.uint8)


def near_cells(start_s, rows, nc):
    """uint8 per cell (linear cell index, the order of ``rows``, :func:`cell_rows`): 1 where the
    27 cells around it (those that lie in the grid, as :func:`scan_neighbors` scans them) hold
    a particle of the set binned as ``start_s`` (its CSR cell starts), else 0.

    For the frozen particles, binned once and never moved: a free particle in a 0 cell has no
    frozen neighbour and :func:`scan_neighbors` skips it (the lists are the same entries in the
    same order, so results are bitwise unchanged). Measured (free-frozen list build alone on
    one state, with and without, 11 alternating rounds, 1 thread, medians, ns per free
    particle; AMD EPYC Zen 5 VM, 2026-12-19): settled 10k SJKR bed of
    ``benchmarks/step_cost.py`` 75.8 -> 38.1 (15 % of its free particles in flagged cells),
    10^6 bed 44.4 -> 15.6 (2.5 %), the L = 40 d Schwarz-P discharge cell at step 20 000
    77.0 -> 41.8 (22.5 %): about 8 % of a rebuild, which is 15-17 % of that discharge run.
    """
    nx, ny, nz = (int(a) for a in nc)
    lin = np.asarray(rows, INDEX).reshape(nz, ny)[:, :, None] + np.arange(nx, dtype=INDEX)
    d = np.diff(np.asarray(start_s))[lin] > 0  # (nz, ny, nx): cell holds a particle
    for ax in range(3):  # the 3 x 3 x 3 block as three one-axis dilations
        e = d.copy()
        up = [slice(None)] * 3
        down = [slice(None)] * 3
        up[ax], down[ax] = slice(1, None), slice(None, -1)
        e[tuple(down)] |= d[tuple(up)]
        e[tuple(up)] |= d[tuple(down)]
        d = e
    out = np.zeros(nx * ny * nz, np.uint8)
    out[lin.ravel()] = d.ravel()
    return out


def build_list(x, rad, xs, rads, start_s, grid: Grid, skin: float, same: bool, cap: int = 0,
               near=None):
    """CSR neighbour list (offsets int64 (n+1,), nb int32) of x against the binned set xs
    (``same``: x is xs itself, sorted by cell; half list, pairs i > j only). ``near``: the
    set's :func:`near_cells` (particles with nothing of the set in their 27 cells are not
    scanned), or None.

    ``cap`` > 0 (a bound on the row length, e.g. the last build's longest row plus a margin):
    one scan into an (n, cap) buffer, then compaction; rows longer than ``cap`` make it fall
    back to a counting scan and a filling scan. Measured on the L = 40 d discharge cell
    (30 528 free particles, 1 thread, beside one other job): free-free build 13.5 -> 8.3 ms,
    free-frozen 3.9 -> 2.4 ms.
    """
    n = x.shape[0]
    counts = np.empty(n, INDEX)
    offsets = np.zeros(n + 1, INDEX)
    nb = np.empty(0, NBR)
    capped = np.empty((n, cap), NBR) if cap > 0 else _NO_CAP
    near = _NO_NEAR if near is None else near
    scan_neighbors(x, rad, xs, rads, start_s, grid.lo, grid.h, grid.nc, grid.rows, skin, same,
                   False, counts, offsets, nb, capped, near)
    np.cumsum(counts, out=offsets[1:])
    nb = np.empty(offsets[-1], NBR)
    if cap > 0 and (n == 0 or counts.max() <= cap):
        compact_rows(capped, offsets, nb)
    else:
        scan_neighbors(x, rad, xs, rads, start_s, grid.lo, grid.h, grid.nc, grid.rows, skin,
                       same, True, counts, offsets, nb, _NO_CAP, near)
    return offsets, nb


@njit(parallel=True, cache=CACHE)
def compact_rows(capped, offsets, nb):
    """Rows of the (n, cap) scan buffer into the CSR array ``nb``."""
    n = offsets.shape[0] - 1
    for i in prange(n):
        k0 = offsets[i]
        for c in range(offsets[i + 1] - k0):
            nb[k0 + c] = capped[i, c]


@njit(parallel=True, cache=CACHE)
def _fill_entry_rows(offsets, rows):
    n = offsets.shape[0] - 1
    for i in prange(n):
        for k in range(offsets[i], offsets[i + 1]):
            rows[k] = i


def entry_rows(offsets):
    """The row of every entry of a CSR list: ``rows[k] = i`` for k in [offsets[i],
    offsets[i + 1]) (what lets the force kernel walk a unit's entries as one flat range);
    allocated by numpy, for its huge pages (see :func:`permuted`)."""
    rows = np.empty(offsets[-1], NBR)
    _fill_entry_rows(offsets, rows)
    return rows


@njit(cache=CACHE)
def layer_units(start, slabs, n_units, cost):
    """Split the cell-sorted particles into at most ``n_units`` units of whole slabs of
    z-layers (one layer each in the z-major order, see :func:`cell_rows`).

    ``start`` is the cell range array of :func:`counting_sort`; ``slabs`` (ns + 1,) the first
    cell of each slab (``Grid.slabs``); ``cost`` (n + 1,) the running
    cost of the sorted particles (``cost[k]``: of particles 0..k-1; e.g. k plus the list
    entries of rows < k, see :func:`entry_cost`). Returns the particle index bounds (m + 1,) of
    m units, each holding >= 1 slab (so that a half-list pair never skips a unit), each bound
    at the slab start nearest to an equal share of the cost. The split depends only on the
    particles and their lists, never on the thread count.
    """
    nz = slabs.shape[0] - 1
    m = min(n_units, nz)
    n = start[-1]
    bounds = np.empty(m + 1, INDEX)
    bounds[0] = 0
    layer = 0  # first slab of the current unit
    for u in range(1, m):
        target = (cost[n] * u) // m
        lay = layer + 1  # >= 1 slab per unit
        while lay < nz - (m - u) and cost[start[slabs[lay]]] < target:
            lay += 1
        # the nearer of the slab starts on either side of the target
        if lay > layer + 1 and (target - cost[start[slabs[lay - 1]]]
                                < cost[start[slabs[lay]]] - target):
            lay -= 1
        layer = lay
        bounds[u] = start[slabs[layer]]
    bounds[m] = n
    return bounds


#: thread counts whose balance :func:`force_units` compares, most important first (2: the
#: development machines and CI); the units never depend on the thread count actually used
BALANCE_THREADS = (2, 4, 8)
#: efficiencies closer than this count as equal (the next thread count decides)
BALANCE_TOL = 0.005


@njit(inline="always")
def unit_group(ng, done, c, total):
    """The group (of ``ng``) that gets a unit of work ``c`` when the phase's units before it
    hold ``done`` of the phase's ``total``: the group in which the middle of its work falls
    (the force kernel's rule, :func:`~tpmsflow.dem.integrate._unit_forces`, which compiles this
    in: see :mod:`tpmsflow.dem._sources`)."""
    return min((ng * (2 * done + c)) // (2 * total), ng - 1) if total > 0 else 0


@njit(cache=CACHE)
def units_balance(bounds, cost, g, load=None):
    """Efficiency of the force kernel's split of ``bounds`` among ``g`` threads, by the work
    measure ``cost`` (:func:`work_cost`): the phases' total work over g x the sum of the two
    phases' largest group (1 = every thread equally busy in both phases)."""
    nu = bounds.shape[0] - 1
    if load is None:
        load = np.zeros(g, INDEX)
    worst = 0
    for phase in range(2):
        nph = (nu - phase + 1) // 2
        ng = min(g, nph)
        if ng == 0:
            continue
        total = 0
        for uu in range(nph):
            u = 2 * uu + phase
            total += cost[bounds[u + 1]] - cost[bounds[u]]
        load[:ng] = 0
        done = 0
        for uu in range(nph):
            u = 2 * uu + phase
            c = cost[bounds[u + 1]] - cost[bounds[u]]
            load[unit_group(ng, done, c, total)] += c
            done += c
        worst += load[:ng].max()
    all_work = cost[bounds[nu]] - cost[bounds[0]]
    return all_work / (g * worst) if worst > 0 else 1.0


@njit(cache=CACHE)
def row_floor(offf, nbf):
    """``floor[k]`` (n + 1,): the smallest particle that a row >= k pairs with in the half list
    (at most k): the rows of a unit starting at k write no particle below it."""
    n = offf.shape[0] - 1
    floor = np.empty(n + 1, INDEX)
    floor[n] = n
    r = n
    for i in range(n - 1, -1, -1):
        r = min(r, i)
        for k in range(offf[i], offf[i + 1]):
            r = min(r, nbf[k])
        floor[i] = r
    return floor


@njit(inline="always")
def _better(eff, best):
    """``eff`` beats ``best``: at the first thread count where they differ by more than
    ``BALANCE_TOL`` it is the higher one."""
    for q in range(eff.shape[0]):
        if eff[q] > best[q] + BALANCE_TOL:
            return True
        if eff[q] < best[q] - BALANCE_TOL:
            return False
    return False


@njit(cache=CACHE)
def force_units(start, slabs, n_units, cost, offf, nbf):
    """The force kernel's units: the split of the sorted particles that balances the threads
    best (:func:`units_balance` for 2 threads, then 4, then 8: ``BALANCE_THREADS``) among

    - :func:`layer_units` (whole slabs of z-layers, always race-free), and
    - m = ``n_units`` .. 2 units of *equal work* cut at any particle (the first particle at
      or past each share of ``cost``), cut from the top, each bound pulled down as far as
      race-freedom needs: the rows of unit u must pair with no particle of unit u - 2 or below
      (``row_floor``), so every unit is about as long as a slab plus a row of cells at least;

    ties (within ``BALANCE_TOL`` for every thread count) go to the slab split, then to more
    units. Depends only on the particles and their
    list (never on the thread count), so results stay bitwise the same for any thread count.

    Why: whole layers are coarse where a grid has few of them. Balance for 2 threads (work of
    the busiest thread against the even share): 10k falling lattice of ``compare_peers.py``
    (layers alternately 338 and 676 particles) 0.92 with layer units, 1.00 with the chosen 8;
    10k SJKR bed 0.94 -> 1.00; L = 40 d discharge cell 0.89-0.95 -> 1.00 (see
    benchmarks/README.md, 2026-12-17). Measured (falling 10k, whole runs, two copies of the
    package alternating in one process, medians of 5-11 rounds): 2 threads +2 to +12 %,
    1 thread unchanged; the L = 40 d cell on 2 threads unchanged within noise. Cost: 0.43 ms
    per rebuild at 10k, 13.7 ms at 10^6 (1.3 % of the rebuild).
    """
    best = layer_units(start, slabs, n_units, cost)
    n = start[-1]
    if n == 0 or cost[n] == 0:
        return best
    nth = len(BALANCE_THREADS)
    best_eff = np.empty(nth)
    eff = np.empty(nth)
    load = np.empty(max(BALANCE_THREADS), INDEX)
    b = np.empty(n_units + 1, INDEX)
    for q in range(nth):
        best_eff[q] = units_balance(best, cost, BALANCE_THREADS[q], load)
    floor = row_floor(offf, nbf)
    for m in range(n_units, 1, -1):
        b = b[:m + 1]
        b[0] = 0
        b[m] = n
        for u in range(m - 1, 0, -1):  # from the top: the mirror of cuts made for pairs
            b[u] = np.searchsorted(cost, (cost[n] * u) // m)  # listed under the earlier one
            if u <= m - 2:  # pulled down where unit u + 1 would reach below it
                b[u] = min(b[u], floor[b[u + 1]])
        ok = True  # (true by construction; checked, as the kernel's race-freedom rests on it)
        for u in range(2, m + 1):
            if floor[b[u]] < b[u - 1]:
                ok = False
                break
        if not ok:
            continue
        for q in range(nth):
            eff[q] = units_balance(b, cost, BALANCE_THREADS[q], load)
        if _better(eff, best_eff):
            best = b.copy()
            best_eff[:] = eff
    return best


@njit(inline="always")
def work_before(k, offf, offw):
    """Work of the force kernel on the sorted particles 0..k-1 without its contacts: one per
    particle plus one per list entry, free-free and free-frozen (:func:`work_cost` adds the
    contacts)."""
    return k + offf[k] + offw[k]


@njit(cache=CACHE)
def entry_cost(offf, offw):
    """``work_before`` of every k in 0..n, int64 (n + 1,): the running cost of particles and
    list entries alone (:func:`work_cost` without contacts)."""
    out = np.empty(offf.shape[0], INDEX)
    for k in range(offf.shape[0]):
        out[k] = work_before(k, offf, offw)
    return out


#: work of one contact (an entry whose pair overlaps) in the measure the force units and the
#: threads' groups balance, on top of the 1 of its entry (particles count 1 each). Fitted to
#: the force kernel's time per unit (1 thread, each unit alone, AMD EPYC VM, 2026-12-18):
#: dense settled 50k bed 14.4 ns per entry and 26.9 per contact; the 10k falling lattice after
#: 2700 steps (its bottom layers on the floor) 9.2 and 38.8: a contact costs ~3 entries more
#: (``benchmarks/README.md``, 2026-12-18)
CONTACT_WORK = 3


@njit(parallel=True, cache=CACHE)
def _row_contacts(x, rad, xs, rads, off, nb, count):
    """``count[i]`` += the entries of row i whose pair overlaps now (the force kernel's test)."""
    n = off.shape[0] - 1
    for i in prange(n):
        c = 0
        for k in range(off[i], off[i + 1]):
            j = nb[k]
            if _near(x, i, xs, j, rad[i] + rads[j]):
                c += 1
        count[i] += c


def work_cost(x, rad, xw, radw, offf, nbf, offw, nbw):
    """The running work (n + 1,) int64 of the sorted free particles 0..k-1 in the force
    kernel: :func:`entry_cost` plus ``CONTACT_WORK`` per list entry (free-free and
    free-frozen) whose pair overlaps at the positions ``x`` [m]. What :func:`force_units`
    splits and the threads' groups balance (:func:`unit_work`).

    Why: where contacts crowd into a few units, entries alone misjudge the work. The 10k
    falling lattice of ``compare_peers.py`` after 2700 steps (~3000 contacts, all in its two
    lowest units of eight): the 8 units balanced by entries cost 157, 96 and 64-66 us (force
    kernel, 1 thread), i.e. 0.84 of an even split for 2 threads; the time per particle-step on
    2 threads grew 34 -> 48 ns over the run against 63 -> 74 on 1 (see benchmarks/README.md,
    2026-12-18, for what this measure gained). Cost: one distance test per entry per rebuild.
    Only the units' bounds change the results (the summation order); they still depend only on
    the particles and their lists, never on the thread count."""
    n = offf.shape[0] - 1
    contacts = np.zeros(n, INDEX)
    _row_contacts(x, rad, x, rad, offf, nbf, contacts)
    _row_contacts(x, rad, xw, radw, offw, nbw, contacts)
    out = entry_cost(offf, offw)
    out[1:] += CONTACT_WORK * np.cumsum(contacts)
    return out


def unit_work(units, cost):
    """Work (m,) int64 of each of the m units ``units`` by the running work ``cost``: what the
    force kernel deals the units to the threads by (``integrate._unit_forces``)."""
    return np.ascontiguousarray(np.diff(cost[units]), INDEX)


@njit(parallel=True, cache=CACHE)
def _fill_touch(hb, out):
    for k in prange(out.shape[0]):
        out[k] = (hb[k, 0] | hb[k, 1] | hb[k, 2]) != 0


def touch_flags(hist):
    """The contact flags (m,) uint8 of m list entries from their springs ``hist`` (m, 3): 1
    where a spring is not exactly +0.0 (any bit set). What the force kernel keeps the invariant
    of: an entry flagged 0 has a zero spring, so it is never stored again while it stays open
    (``integrate._list_forces``); derived again after a rebuild and a checkpoint load.

    Why: the kernel stored three zeros into every open entry's spring at every step (the
    springs are 24 B per entry, the bulk of a step's stores). Measured against a copy of the
    engine without the flags, in one process, results bitwise the same (AMD EPYC VM,
    2026-12-18, medians): falling 10k lattice 63.1 -> 53.8 ns per particle-step on 1 thread,
    35.1 -> 30.8 on 2; 10k SJKR bed 126.9 -> 121.5 (1 thread); 200k bed 155.2 -> 152.6."""
    out = np.empty(hist.shape[0], np.uint8)
    if hist.shape[0]:
        _fill_touch(np.ascontiguousarray(hist).view(np.int64), out)
    return out


@njit(parallel=True, cache=CACHE)
def remap_history(order, new_off, new_nb, old_off, old_nb, old_hist, half, new_hist):
    """Carry the tangential springs over a rebuild.

    New particle i was old particle ``order[i]``. ``half`` (free-free half list): new pair
    (i, j), i > j, was stored under old max(order[i], order[j]), as seen from that particle:
    the spring is copied, negated when the pair's order flipped. Otherwise (frozen list) j is
    unchanged. Springs of pairs absent from the old list start at zero.
    """
    n = new_off.shape[0] - 1
    for i in prange(n):
        for k in range(new_off[i], new_off[i + 1]):
            j = new_nb[k]
            a = order[i]
            b = j
            sign = 1.0
            if half:
                b = order[j]
                if b > a:
                    a, b = b, a
                    sign = -1.0
            new_hist[k, 0] = 0.0
            new_hist[k, 1] = 0.0
            new_hist[k, 2] = 0.0
            for kk in range(old_off[a], old_off[a + 1]):
                if old_nb[kk] == b:
                    new_hist[k, 0] = sign * old_hist[kk, 0]
                    new_hist[k, 1] = sign * old_hist[kk, 1]
                    new_hist[k, 2] = sign * old_hist[kk, 2]
                    break


def brute_force_pairs(x, rad, xs, rads, skin, same):
    """Reference: the set of (i, j) with |x_i - x_j| < r_i + r_j + skin, by O(N M) search (tests)."""
    out = set()
    for i in range(x.shape[0]):
        d = np.linalg.norm(xs - x[i], axis=1)
        js = np.nonzero(d < rad[i] + rads + skin)[0]
        for j in js:
            if same and j == i:
                continue
            out.add((i, int(j)))
    return out
