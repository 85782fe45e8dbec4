"""The force kernel's units and their balance among the threads.

The half list (:mod:`tpmsflow.dem.lists`) is paired with a split of the sorted particles into
*units* (:func:`force_units`: whole slabs of z-layers, :func:`layer_units`, or equal shares of
work cut at any particle where that balances the threads better): a pair of unit u joins
particles of unit u or unit u - 1, so units of equal parity never write the same particle and
the force kernel (:mod:`tpmsflow.dem.forces`) runs even units in parallel, then odd ones,
race-free and with a summation order that does not depend on the number of threads. The units
are split by work (particles + list entries + contacts, :func:`work_cost`), not by particle
count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._sources import cache_ok
from .constants import INDEX
from .lists import _near

#: the digest of the sibling sources these kernels compile in (their globals and the functions
#: they inline or call; listed in ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`.
#: Numba's on-disk cache is keyed on this file alone, so this line is what tells it that one of
#: those changed (``python -m tpmsflow.kernel_sources --write`` records it; a test checks it)
SOURCES_DIGEST = "d6137303ae5c6aba"
CACHE = cache_ok(__name__, SOURCES_DIGEST)


@njit(cache=CACHE)
def layer_units(start, slabs, n_units, cost):
    """Split the cell-sorted particles into at most ``n_units`` units of whole slabs of
    z-layers (one layer each in the z-major order, see :func:`~tpmsflow.dem.grid.cell_rows`).

    ``start`` is the cell range array of :func:`~tpmsflow.dem.grid.counting_sort`; ``slabs``
    (ns + 1,) the first cell of each slab (``Grid.slabs``); ``cost`` (n + 1,) the running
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
    (the force kernel's rule, :func:`~tpmsflow.dem.forces._unit_forces`, which compiles this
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
    force kernel deals the units to the threads by (``forces._unit_forces``)."""
    return np.ascontiguousarray(np.diff(cost[units]), INDEX)
