"""Verlet neighbour lists: CSR lists of the pairs closer than their cut-off plus a skin, from
a scan of the cell grid (:mod:`tpmsflow.dem.grid`).

Free particles keep two CSR lists: free-free (``nbf``), a *half* list (pair i > j listed once,
under i, the later particle in the spatially sorted order), and free-frozen (``nbw``), listed
under the free particle. Frozen particles are binned once into their own grid at set-up;
frozen-frozen pairs never appear. The half list is split into the force kernel's units by
:mod:`tpmsflow.dem.partition`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._sources import cache_ok
from .constants import INDEX, NBR
from .grid import Grid, _cell_xyz

#: the digest of the sibling sources these kernels compile in (their globals and the functions
#: they inline or call; listed in ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`.
#: Numba's on-disk cache is keyed on this file alone, so this line is what tells it that one of
#: those changed (``python -m tpmsflow.kernel_sources --write`` records it; a test checks it)
SOURCES_DIGEST = "2221d7669a7c86c7"
CACHE = cache_ok(__name__, SOURCES_DIGEST)


@njit(inline="always")
def _near(x, i, xs, j, cut):
    """|x_i - xs_j| < cut, compared squared (also the force kernel's contact test,
    ``forces._list_forces``, compiled in there: see :mod:`tpmsflow.dem._sources`)."""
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
    """uint8 per cell (linear cell index, the order of ``rows``,
    :func:`~tpmsflow.dem.grid.cell_rows`): 1 where the 27 cells around it (those that lie in
    the grid, as :func:`scan_neighbors` scans them) hold a particle of the set binned as
    ``start_s`` (its CSR cell starts), else 0.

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
    allocated by numpy, for its huge pages (see :func:`~tpmsflow.dem.grid.permuted`)."""
    rows = np.empty(offsets[-1], NBR)
    _fill_entry_rows(offsets, rows)
    return rows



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
