"""The cell grid: its cell order (:func:`cell_rows`), :class:`Grid`, and the binning and
spatial sort of the particles into it (:func:`cell_of`, :func:`counting_sort`,
:func:`permuted`).

The particles are sorted by cell, in the cell order of :func:`cell_rows` (z-major, or on large
grids slabs of z-layers cut into blocks of y-rows); the neighbour lists
(:mod:`tpmsflow.dem.lists`) scan it and the force units (:mod:`tpmsflow.dem.partition`) are cut
in it.

The grid covers the box plus a margin; particles outside it are clamped into the edge cells,
which is safe because clamping never increases the index distance between two particles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ._sources import cache_ok
from .constants import FLOAT, INDEX

#: the digest of the sibling sources these kernels compile in (their globals and the functions
#: they inline or call; listed in ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`.
#: Numba's on-disk cache is keyed on this file alone, so this line is what tells it that one of
#: those changed (``python -m tpmsflow.kernel_sources --write`` records it; a test checks it)
SOURCES_DIGEST = "e700f7d98e1ca74f"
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
