"""The tangential springs' bookkeeping across neighbour rebuilds: the springs carried from
the old lists to the new ones (:func:`remap_history`), and the force kernel's contact flags of
the list entries derived from them (:func:`touch_flags`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._sources import cache_ok

#: the digest of the sibling sources these kernels compile in (their globals and the functions
#: they inline or call; listed in ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`.
#: These compile in none (the digest of no file), recorded all the same so that a sibling
#: import added later is caught (``python -m tpmsflow.kernel_sources --write`` records it; a
#: test checks it)
SOURCES_DIGEST = "e3b0c44298fc1c14"
CACHE = cache_ok(__name__, SOURCES_DIGEST)


@njit(parallel=True, cache=CACHE)
def _fill_touch(hb, out):
    for k in prange(out.shape[0]):
        out[k] = (hb[k, 0] | hb[k, 1] | hb[k, 2]) != 0


def touch_flags(hist):
    """The contact flags (m,) uint8 of m list entries from their springs ``hist`` (m, 3): 1
    where a spring is not exactly +0.0 (any bit set). What the force kernel keeps the invariant
    of: an entry flagged 0 has a zero spring, so it is never stored again while it stays open
    (``forces._list_forces``); derived again after a rebuild and a checkpoint load.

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
