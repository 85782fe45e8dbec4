"""What the force kernel's memory accesses reuse, counted (issue 5, flat cost).

The VMs this project runs on expose no hardware counters (no ``cpu`` event source: ``perf``
sees software events only), and on a shared host the timings of two cell orders or two layouts
swing more than they differ (``benchmarks/README.md``, 2026-12-20 from 07:33). This script
counts instead, exactly and without noise, what one force evaluation of the engine asks of the
memory system: the sequence of 64 B cache lines its loads, stores and software prefetches
touch, in the engine's order, on one thread (the units of phase 0, then of phase 1; in each
unit its free-free entries, then its free-frozen ones; in each batch of ``BATCH`` entries the
distance tests and prefetches, the gather of the contacts, the scatter), and for every access
the number of distinct lines touched since the same line was last touched (its LRU stack
distance). An access is a miss of a fully associative LRU cache of C lines when that distance
is at least C (or the line was never touched). Printed: misses per particle at the capacities
``--caches`` (of one evaluation from cold caches, or with ``--warm`` of the second of two in a
row, as the time loop meets them) for four kinds of access:

- ``own rows``: particle i's x, v, w, f, t, radius, mass;
- ``partner x``: the partner's x and radius (the distance test of every entry);
- ``partner v w f t``: the partner's v, w, mass (gather), f, t (scatter) and their prefetches,
  for the contacts (prefetches: every free-free entry);
- ``lists``: rows, partners, contact flags and springs of the entries.

What it leaves out: the hardware prefetchers (the own rows and the lists are sequential
streams, which they fetch ahead; the partners are what they cannot), set associativity, the
scratch blocks (~38 KB that stay in L1: take them off the L1's capacity), and the other
thread. So the counts rank cell orders and layouts by their locality; they are not times.
The arrays are taken to start at line boundaries, one after the other.

    python benchmarks/reuse.py 10000 1000000 --warm
    python benchmarks/reuse.py 1000000 --blocks 1024,4 512,4 256,4
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numba
import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import (add_settle_arguments, bed_argument, check_settle_arguments,  # noqa: E402
                    settled_bed)
from step_cost import _pair, recreated  # noqa: E402

from tpmsflow.dem.constants import BATCH, PREFETCH_AHEAD  # noqa: E402

LINE = 64
#: the kinds of access counted apart (see the module's text)
KINDS = ("own rows", "partner x", "partner v w f t", "lists")
OWN, PX, PVWFT, LISTS = range(4)
#: the arrays of the model, in the order their lines are numbered: (name, bytes per row)
ARRAYS = (("x", 24), ("v", 24), ("w", 24), ("f", 24), ("t", 24), ("radius", 8), ("mass", 8),
          ("xw", 24), ("radw", 8),
          ("rowf", 4), ("nbf", 4), ("touchf", 1), ("histf", 24),
          ("roww", 4), ("nbw", 4), ("touchw", 1), ("histw", 24))
#: default capacities [KB]: L1d, the L2s met on these hosts (512 KB, 1 MB), 2 MB, L3 shares
CACHES_KB = (48, 512, 1024, 2048, 8192, 32768)


def array_rows(sim):
    """The rows of each array of ``ARRAYS`` in ``sim``: free particles, frozen ones, entries."""
    rows = {k: sim.n_free for k in ("x", "v", "w", "f", "t", "radius", "mass")}
    rows.update(xw=sim.xw.shape[0], radw=sim.xw.shape[0])
    rows.update({k: sim.nbf.size for k in ("rowf", "nbf", "touchf", "histf")})
    rows.update({k: sim.nbw.size for k in ("roww", "nbw", "touchw", "histw")})
    return rows


def line_bases(sizes):
    """The first line number of each array of ``ARRAYS`` with ``sizes[name]`` rows: each
    array starts at a line boundary, after the one before."""
    bases, at = {}, 0
    for name, width in ARRAYS:
        bases[name] = at
        at += -(-sizes[name] * width // LINE) + 1
    return bases, at


@njit(inline="always")
def _touch(buf, kinds, m, base, width, r, kind):
    """Append the lines of row ``r`` of an array (first line ``base``, ``width`` B per row);
    an access to the line just appended is a hit at distance 0 and is not stored."""
    a = base + (r * width) // LINE
    b = base + (r * width + width - 1) // LINE
    for line in range(a, b + 1):
        if m == 0 or buf[m - 1] != line:
            buf[m] = line
            kinds[m] = kind
            m += 1
    return m


@njit(cache=True)
def _entry_accesses(buf, kinds, m, k0, k1, rows, nb, touch, base, frozen, scr_i, scr_k):
    """The lines of the entries [k0, k1) of one list, batch by batch, as the engine's
    ``_list_forces`` touches them. ``base``: first lines of x, v, w, f, t, radius, mass, the
    partners' x and radius, and the list's rows, partners, flags, springs."""
    bx, bv, bw, bf, bt, br, bm, bxs, brs, brow, bnb, btouch, bhist = (
        base[0], base[1], base[2], base[3], base[4], base[5], base[6], base[7], base[8],
        base[9], base[10], base[11], base[12])
    for kb in range(k0, k1, BATCH):
        ke = min(kb + BATCH, k1)
        cnt = 0
        for q in range(kb, ke):
            i = rows[q]
            j = nb[q]
            m = _touch(buf, kinds, m, brow, 4, q, LISTS)
            m = _touch(buf, kinds, m, bnb, 4, q, LISTS)
            if PREFETCH_AHEAD > 0 and not frozen:
                qq = min(q + PREFETCH_AHEAD, k1 - 1)
                jj = nb[qq]
                m = _touch(buf, kinds, m, bnb, 4, qq, LISTS)
                m = _touch(buf, kinds, m, bxs, 24, jj, PX)
                m = _touch(buf, kinds, m, bv, 24, jj, PVWFT)
                m = _touch(buf, kinds, m, bw, 24, jj, PVWFT)
                m = _touch(buf, kinds, m, bf, 24, jj, PVWFT)
                m = _touch(buf, kinds, m, bt, 24, jj, PVWFT)
            m = _touch(buf, kinds, m, bx, 24, i, OWN)
            m = _touch(buf, kinds, m, bxs, 24, j, PX)
            m = _touch(buf, kinds, m, br, 8, i, OWN)
            m = _touch(buf, kinds, m, brs, 8, j, PX)
            m = _touch(buf, kinds, m, btouch, 1, q, LISTS)
            scr_k[cnt] = q
            if touch[q]:  # (the bed's flags are its last evaluation's: no contact ends here)
                cnt += 1
        for c in range(cnt):
            q = scr_k[c]
            i = rows[q]
            j = nb[q]
            scr_i[c] = i
            m = _touch(buf, kinds, m, brow, 4, q, LISTS)
            m = _touch(buf, kinds, m, bnb, 4, q, LISTS)
            m = _touch(buf, kinds, m, bx, 24, i, OWN)
            m = _touch(buf, kinds, m, bxs, 24, j, PX)
            m = _touch(buf, kinds, m, bhist, 24, q, LISTS)
            m = _touch(buf, kinds, m, bw, 24, i, OWN)
            m = _touch(buf, kinds, m, br, 8, i, OWN)
            m = _touch(buf, kinds, m, brs, 8, j, PX)
            m = _touch(buf, kinds, m, bm, 8, i, OWN)
            m = _touch(buf, kinds, m, bv, 24, i, OWN)
            if not frozen:
                m = _touch(buf, kinds, m, bm, 8, j, PVWFT)
                m = _touch(buf, kinds, m, bv, 24, j, PVWFT)
                m = _touch(buf, kinds, m, bw, 24, j, PVWFT)
        for c in range(cnt):
            q = scr_k[c]
            i = scr_i[c]
            j = nb[q]
            m = _touch(buf, kinds, m, bf, 24, i, OWN)
            m = _touch(buf, kinds, m, bt, 24, i, OWN)
            m = _touch(buf, kinds, m, bhist, 24, q, LISTS)
            if not frozen:
                m = _touch(buf, kinds, m, bf, 24, j, PVWFT)
                m = _touch(buf, kinds, m, bt, 24, j, PVWFT)
    return m


@njit(cache=True)
def _kernel_accesses(units, offf, rowf, nbf, touchf, offw, roww, nbw, touchw, basef, basew,
                     size):
    """The line sequence (lines, kinds) of one force evaluation on one thread: the units of
    phase 0, then of phase 1, each its free-free entries, then its free-frozen ones."""
    buf = np.empty(size, np.int64)
    kinds = np.empty(size, np.int8)
    scr_i = np.empty(BATCH, np.int64)
    scr_k = np.empty(BATCH, np.int64)
    m = 0
    nu = units.shape[0] - 1
    for phase in range(2):
        for u in range(phase, nu, 2):
            m = _entry_accesses(buf, kinds, m, offf[units[u]], offf[units[u + 1]], rowf, nbf,
                                touchf, basef, False, scr_i, scr_k)
            m = _entry_accesses(buf, kinds, m, offw[units[u]], offw[units[u + 1]], roww, nbw,
                                touchw, basew, True, scr_i, scr_k)
    return buf[:m], kinds[:m]


@njit(cache=True)
def lru_misses(lines, kinds, caps, nlines, nkinds, count_from=0):
    """Misses (len(caps), nkinds) of fully associative LRU caches of ``caps`` lines on the
    access sequence ``lines`` (kind ``kinds`` each), and the cold ones (nkinds,): an access
    misses a cache of C lines when the line was never touched or at least C distinct other
    lines were touched since it last was (its stack distance, counted with a Fenwick tree over
    the accesses' times, marking each line's latest access). Accesses before ``count_from``
    only fill the cache: they are not counted."""
    t_n = lines.shape[0]
    tree = np.zeros(t_n + 1, np.int32)
    last = np.full(nlines, -1, np.int64)
    miss = np.zeros((caps.shape[0], nkinds), np.int64)
    cold = np.zeros(nkinds, np.int64)
    marks = 0  # markers set at times < t
    for t in range(t_n):
        line = lines[t]
        kind = kinds[t]
        p = last[line]
        counted = t >= count_from
        if p < 0:
            if counted:
                cold[kind] += 1
                for c in range(caps.shape[0]):
                    miss[c, kind] += 1
        else:
            below = 0  # markers at times <= p
            k = p + 1
            while k > 0:
                below += tree[k]
                k -= k & -k
            dist = marks - below  # lines touched after p (each at its latest time)
            if counted:
                for c in range(caps.shape[0]):
                    if dist >= caps[c]:
                        miss[c, kind] += 1
            k = p + 1
            while k <= t_n:
                tree[k] -= 1
                k += k & -k
            marks -= 1
        k = t + 1
        while k <= t_n:
            tree[k] += 1
            k += k & -k
        marks += 1
        last[line] = t
    return miss, cold


def kernel_accesses(sim):
    """(lines, kinds, number of lines) of one force evaluation of ``sim`` (see the module's
    text): the contacts are the entries flagged in contact now (``touchf``, ``touchw``: the
    state after the bed's last force evaluation)."""
    b, nlines = line_bases(array_rows(sim))
    own = [b[k] for k in ("x", "v", "w", "f", "t", "radius", "mass")]
    basef = np.array(own + [b["x"], b["radius"], b["rowf"], b["nbf"], b["touchf"], b["histf"]],
                     np.int64)
    basew = np.array(own + [b["xw"], b["radw"], b["roww"], b["nbw"], b["touchw"], b["histw"]],
                     np.int64)
    # at most: per entry 2 lines for each of ~14 rows touched in the distance loop and ~22 in
    # the gather and scatter
    size = 2 * (14 + 22) * (sim.nbf.size + sim.nbw.size) + 16
    lines, kinds = _kernel_accesses(sim.units, sim.offf, sim.rowf, sim.nbf, sim.touchf,
                                    sim.offw, sim.roww, sim.nbw, sim.touchw, basef, basew,
                                    size)
    return lines, kinds, nlines


def report(sim, caches_kb, label, warm=False):
    """Print the misses per particle of one force evaluation of ``sim`` at ``caches_kb``
    (``warm``: of the second of two in a row, the first filling the caches)."""
    lines, kinds, nlines = kernel_accesses(sim)
    caps = np.array([kb * 1024 // LINE for kb in caches_kb], np.int64)
    if warm:
        m = lines.size
        lines, kinds = np.concatenate([lines, lines]), np.concatenate([kinds, kinds])
        miss, cold = lru_misses(lines, kinds, caps, nlines, len(KINDS), m)
        lines = lines[m:]
    else:
        miss, cold = lru_misses(lines, kinds, caps, nlines, len(KINDS))
    n = sim.n_free
    print(f"{label}: {n} free particles, {(sim.nbf.size + sim.nbw.size) / n:.2f} entries and "
          f"{(sim.touchf.sum() + sim.touchw.sum()) / n:.2f} contacts per particle; "
          f"{lines.size / n:.1f} line accesses per particle, {cold.sum() / n:.2f} lines "
          f"first touched" + (" (the second of two evaluations)" if warm else ""), flush=True)
    print("    misses per particle, LRU cache of  " + "".join(f"{kb:>9d} KB" for kb in caches_kb),
          flush=True)
    for k, name in enumerate(KINDS):
        print(f"    {name:>32s}  " + "".join(f"{miss[c, k] / n:12.3f}" for c in range(len(caps))),
              flush=True)
    print(f"    {'all':>32s}  " + "".join(f"{miss[c].sum() / n:12.3f}" for c in range(len(caps))),
          flush=True)
    return miss, cold


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("n", type=bed_argument, nargs="+", metavar="N[xK]",
                    help="beds of step_cost.py: N (the cube of ~N) or NxK (K x K such cubes)")
    add_settle_arguments(ap)
    ap.add_argument("--kc", type=float, default=35e3, help="[J m-3]")
    ap.add_argument("--caches", type=int, nargs="+", default=list(CACHES_KB), metavar="KB",
                    help="capacities of the modelled caches [KB]")
    ap.add_argument("--warm", action="store_true",
                    help="count the second of two evaluations in a row (the first fills the "
                         "caches: what the time loop's evaluations meet), not one from cold")
    ap.add_argument("--blocks", type=_pair, nargs="+", metavar="BC,SL",
                    help="re-create the (one) bed with each blocked cell order (block cells, "
                         "slab layers) and count each")
    args = ap.parse_args(argv)
    check_settle_arguments(ap, args)
    if any(kb < 1 for kb in args.caches):
        ap.error(f"--caches {args.caches}: capacities must be >= 1 KB")
    if args.blocks and len(args.n) != 1:
        ap.error(f"--blocks takes one bed, got {len(args.n)}: {args.n}")
    for n, k in args.n:
        st, lo, hi, sim = settled_bed(n, args.kc, args, threads=numba.config.NUMBA_NUM_THREADS,
                                      prog="reuse.py", tiles=k)
        if not args.blocks:
            report(sim, args.caches, f"N = {sim.n_free}" + (f" ({k} x {k} cubes)" if k > 1
                                                             else ""), args.warm)
            continue
        for (bc, sl), s in recreated(sim, st, lo, hi, sim.material, args.blocks).items():
            report(s, args.caches, f"blocks of {bc} cells, slabs of {sl} layers", args.warm)


if __name__ == "__main__":
    main()
