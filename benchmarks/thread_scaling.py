"""Thread scaling 1 -> 2 of the engine, beside what the host's two CPUs give at the same
minutes (issue 5: the goal is >= 1.8x).

On a shared VM what the two vCPUs give moves from second to second with the other guests'
load. Measured on the AMD EPYC (Zen 5) VM, 2026-12-19, 40 probes of ~0.1 s in a row: the
throughput probe below scaled 1.0-2.6x (median 1.76, at least 1.8 in 16 of 40), the latency
probe 1.78-2.08x (median 1.99). A median of the engine's 1 -> 2 thread ratios then measures
the host as much as the engine.

So each round here brackets the engine's blocks with two probes of the host:

- ``throughput``: each thread multiplies and adds its own L1-resident row of 520 float64
  (SIMD, no memory traffic); the same two rows on 1 thread one after the other. The rows lie
  8704 B apart: in a first version they were adjacent, one cache line held the end of one and
  the start of the other, and that one line bouncing between the cores held the probe at
  ~1.0x (median of 40) where the padded rows scale 1.76x;
- ``latency``: each thread runs one dependent multiply-add chain.

Then the engine runs ``--steps`` steps on 1 thread and on 2 threads (the order alternating
round by round), on the same settled bed (the 1- and 2-thread results are bitwise equal, so the
bed stays one state). A round counts as "two cores" when the throughput probe scaled at least
``--cores-threshold`` both before and after it. Printed: every round, then the engine's median
scaling over all rounds and over the two-core rounds, and the probes'; and the ratio of the
fastest 2-thread blocks to the fastest 1-thread blocks (75th, 90th percentile and best of
each): the other guests only ever slow a block down, so these come nearest to what the engine
does on a quiet host (Zen 5 VM, 2026-12-19, dense 10k SJKR bed, three runs of 31 rounds:
medians 1.76-1.78x, fastest blocks (90th percentile) 1.86-1.90x; later that night 1.81x
over 101 rounds in a quiet stretch and 1.59-1.60x in shared ones; see benchmarks/README.md).

    python benchmarks/thread_scaling.py                       # dense settled 10k SJKR bed
    python benchmarks/thread_scaling.py --n 50000 --kc 0 --rounds 15
    python benchmarks/thread_scaling.py --n 10000x10 --rounds 7  # 10 x 10 cubes of 10k
    python benchmarks/thread_scaling.py --split --rounds 9     # the force kernel's split

``--split``: whether the force kernel's split of the work between the two threads is what
limits its scaling. Each phase's two groups of units (what each thread gets, by the engine's
own dealing rule ``neighbors.unit_group``) are timed alone on 1 thread, and each phase on 1
and on 2 threads, round by round. Printed: the split's balance by time (the phases' total
over 2 x the slower groups: 1 = both threads equally busy) and so the bound it puts on the
kernel's scaling, beside each phase's measured scaling.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import (add_settle_arguments, bed_argument, check_settle_arguments,  # noqa: E402
                    settled_bed)

import tpmsflow.dem  # noqa: E402,F401  (puts the OpenMP layer first)
from tpmsflow.dem.integrate import _unit_forces, scratch  # noqa: E402
from tpmsflow.dem.neighbors import unit_group, units_balance  # noqa: E402

_NO_REC = np.zeros((0, 3))

#: float64 per thread in the throughput probe: 4160 B, well inside any L1d
PROBE_ROW = 520
#: distance of the two threads' rows [float64]: 8704 B
PROBE_ROW_STRIDE = 1088


@njit(parallel=True, cache=True, fastmath=True)
def _throughput(a, m, reps):
    for c in prange(a.shape[0]):
        row = a[c, :m]
        for _ in range(reps):
            for i in range(m):
                row[i] = row[i] * 0.999999 + 1e-7


@njit(parallel=True, cache=True)
def _latency(out, n):
    for c in prange(out.shape[0]):
        x = 1.0 + c
        for _ in range(n):
            x = x * 1.0000001 + 1e-9
        out[c] = x


def probe(reps=400_000, chain=8_000_000):
    """(throughput, latency) scaling 1 -> 2 threads of the host now: the same work (two rows,
    two chains) on 1 thread, then on 2; ~0.1 s in all."""
    # rows PROBE_ROW_STRIDE float64 apart: no cache line shared between the two threads (and
    # not a multiple of 4 KB apart)
    a = np.ones((2, PROBE_ROW_STRIDE))
    out = np.zeros(2)
    t = {}
    for nth in (1, 2):
        numba.set_num_threads(nth)
        t0 = time.perf_counter()
        _throughput(a, PROBE_ROW, reps)
        t1 = time.perf_counter()
        _latency(out, chain)
        t[nth] = (t1 - t0, time.perf_counter() - t1)
    return t[1][0] / t[2][0], t[1][1] / t[2][1]


def _phase(sim, phase, units, uwork, scr):
    """One phase of the force kernel on ``units`` (sums added to f, t), scratch ``scr``."""
    _unit_forces(phase, units, uwork, sim.x, sim.v, sim.w, sim.radius, sim.mass, sim.f, sim.t,
                 sim.ovl, sim.xw, sim.radw, sim.offf, sim.nbf, sim.rowf, sim.histf, sim.touchf,
                 sim.offw, sim.nbw, sim.roww, sim.histw, sim.touchw, sim.pff, sim.pfw, sim.dt,
                 False, False, _NO_REC, _NO_REC, scr[0], scr[1], None, 0, 0.0)


def split(sim, rounds):
    """``--split``: each phase's two thread groups alone on 1 thread, each phase on 1 and 2
    threads [us], ``rounds`` rounds on the same state (restored after each timing)."""
    units, uwork = sim.units, sim.uwork
    nu = units.shape[0] - 1
    groups = {}
    for p in range(2):
        nph = (nu - p + 1) // 2
        total = int(sum(uwork[2 * uu + p] for uu in range(nph)))
        done = 0
        for uu in range(nph):
            u = 2 * uu + p
            groups.setdefault((p, unit_group(2, done, int(uwork[u]), total)), []).append(u)
            done += int(uwork[u])
    print(f"# {nu} force units; " + "; ".join(
        f"phase {p} group {g}: units {us[0]}-{us[-1]}, work {int(uwork[us].sum())}"
        for (p, g), us in sorted(groups.items())), flush=True)
    kept = (sim.f, sim.t, sim.histf, sim.histw, sim.touchf, sim.touchw)
    saved = [a.copy() for a in kept]
    cnt = max(5, int(3e6 // sim.n_free))
    one, two = scratch(1), scratch(2)
    t = {}

    def timed(key, fn):
        fn()
        t0 = time.perf_counter()
        for _ in range(cnt):
            fn()
        t.setdefault(key, []).append((time.perf_counter() - t0) / cnt * 1e6)
        for dst, src in zip(kept, saved):
            dst[...] = src

    for r in range(rounds):
        numba.set_num_threads(1)
        for (p, g), us in sorted(groups.items()):
            # the group's units are every other unit of a slice of the bounds: phase 0 of it
            sl, wk = units[us[0]:us[-1] + 2], uwork[us[0]:us[-1] + 1]
            timed((p, g), lambda: _phase(sim, 0, sl, wk, one))
        for p in range(2):
            timed((p, "1 thread"), lambda: _phase(sim, p, units, uwork, one))
        numba.set_num_threads(2)
        for p in range(2):
            timed((p, "2 threads"), lambda: _phase(sim, p, units, uwork, two))
        print(f"round {r}: " + "; ".join(
            f"phase {p}: groups " + " / ".join(f"{t[(p, g)][-1]:.0f}" for g in range(2)
                                             if (p, g) in t)
            + f" us alone, the phase {t[(p, '1 thread')][-1]:.0f} / "
            f"{t[(p, '2 threads')][-1]:.0f} us on 1 / 2 threads" for p in range(2)), flush=True)
    m = {k: float(np.median(v)) for k, v in t.items()}
    # a phase of one unit has one group: its other thread idles (counted as 0 us of work)
    slow = sum(max(m.get((p, 0), 0.0), m.get((p, 1), 0.0)) for p in range(2))
    bal = sum(m.get((p, 0), 0.0) + m.get((p, 1), 0.0) for p in range(2)) / (2 * slow)
    one_t = [a + b for a, b in zip(t[(0, "1 thread")], t[(1, "1 thread")])]
    two_t = [a + b for a, b in zip(t[(0, "2 threads")], t[(1, "2 threads")])]
    ratio = [a / b for a, b in zip(one_t, two_t)]
    print(f"split balance by time (medians): {bal:.3f}, i.e. the split alone allows "
          f"{2 * bal:.2f}x; the slower groups take {slow:.0f} us, both phases on 2 threads "
          f"{m[(0, '2 threads')] + m[(1, '2 threads')]:.0f} us; force kernel 1 -> 2 threads "
          f"round by round: median {np.median(ratio):.2f}x ({min(ratio):.2f}-{max(ratio):.2f}), "
          f"fastest blocks {min(one_t) / min(two_t):.2f}x", flush=True)


def _units_line(sim):
    """The force kernel's units at the last rebuild and how evenly the engine's dealing rule
    shares their work between 2 threads (``neighbors.units_balance``: 1 = equally busy)."""
    cost = np.concatenate(([0], np.cumsum(sim.uwork))).astype(np.int64)
    eff = units_balance(np.arange(cost.size, dtype=np.int64), cost, 2)
    return f"{sim.uwork.size} force units, their work shared between 2 threads to {eff:.3f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=bed_argument, default=(10000, 1), metavar="N[xK]",
                    help="the bed: N, the cube bed of ~N free particles, or NxK, K x K such "
                         "cubes side by side (~K^2 N particles at the depth of the N bed)")
    ap.add_argument("--kc", type=float, default=35e3, help="cohesion k_c [J m-3]")
    # the bed is settled to rest (a 50k k_c = 0 bed timed after 1000 steps ran 1.4-1.8x faster
    # in its first two rounds than later: it was still compacting)
    add_settle_arguments(ap)
    ap.add_argument("--steps", type=int, default=300, help="steps per timed block")
    ap.add_argument("--rounds", type=int, default=11)
    ap.add_argument("--cores-threshold", type=float, default=1.8,
                    help="throughput-probe scaling above which the host gave two cores")
    ap.add_argument("--split", action="store_true",
                    help="time the force kernel's two thread groups alone and each phase on 1 "
                         "and 2 threads (is the split the limit?)")
    args = ap.parse_args(argv)
    for name in ("steps", "rounds"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} = {getattr(args, name)}: must be >= 1")
    if not 1.0 <= args.cores_threshold <= 2.0:
        ap.error(f"--cores-threshold = {args.cores_threshold}: must be in [1, 2]")
    check_settle_arguments(ap, args)
    if numba.config.NUMBA_NUM_THREADS < 2:
        ap.error(f"Numba has {numba.config.NUMBA_NUM_THREADS} thread(s); this needs 2")

    probe(1000, 1000)  # compile the probes
    sim = settled_bed(args.n[0], args.kc, args, threads=2, prog="thread_scaling.py",
                      tiles=args.n[1])[3]
    for nth in (1, 2):  # first calls on each thread count outside the timing
        sim.n_threads = nth
        sim.run(5)
    if args.split:
        split(sim, args.rounds)
        return
    print(f"# {sim.n_free} free particles, k_c = {args.kc:g} J m-3, {args.steps} steps per "
          f"block, numba threading layer {numba.threading_layer()}; {_units_line(sim)}",
          flush=True)
    rows = []
    for r in range(args.rounds):
        before = probe()
        rate = {}
        for nth in ((1, 2) if r % 2 == 0 else (2, 1)):
            sim.n_threads = nth
            p0 = sim.particle_steps
            t0 = time.perf_counter()
            sim.run(args.steps)
            rate[nth] = (sim.particle_steps - p0) / (time.perf_counter() - t0)
        after = probe()
        two = min(before[0], after[0]) >= args.cores_threshold
        rows.append((rate[2] / rate[1], before, after, two, rate[1], rate[2]))
        print(f"round {r}: engine {rate[1]:.3e} / {rate[2]:.3e} particle-steps/s on 1 / 2 "
              f"threads = {rate[2] / rate[1]:.2f}x; host probes before / after: throughput "
              f"{before[0]:.2f} / {after[0]:.2f}x, latency {before[1]:.2f} / {after[1]:.2f}x"
              f"{' (two cores)' if two else ''}", flush=True)

    def summary(sel, label):
        if not sel:
            print(f"{label}: no round", flush=True)
            return
        s = np.array([x[0] for x in sel])
        thr = np.array([min(x[1][0], x[2][0]) for x in sel])
        r1 = np.median([x[4] for x in sel])
        r2 = np.median([x[5] for x in sel])
        print(f"{label} ({len(sel)} of {len(rows)} rounds): engine scaling median "
              f"{np.median(s):.2f}x ({s.min():.2f}-{s.max():.2f}); {r1:.3e} / {r2:.3e} "
              f"particle-steps/s (medians); "
              f"throughput probe (lower of the two) median {np.median(thr):.2f}x", flush=True)

    summary(rows, "all rounds")
    # noise from the other guests only ever slows a block down, so the fastest blocks of each
    # thread count come nearest to what the engine does on a quiet host
    r1 = np.array([x[4] for x in rows])
    r2 = np.array([x[5] for x in rows])
    print("fastest blocks: " + ", ".join(
        f"{q}th percentile {np.percentile(r1, q):.3e} / {np.percentile(r2, q):.3e} = "
        f"{np.percentile(r2, q) / np.percentile(r1, q):.2f}x" for q in (75, 90, 100))
          + " (1 / 2 threads, particle-steps/s)", flush=True)
    summary([x for x in rows if x[3]],
            f"two-core rounds (throughput probe >= {args.cores_threshold:g}x)")


if __name__ == "__main__":
    main()
