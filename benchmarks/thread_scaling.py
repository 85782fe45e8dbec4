"""Thread scaling 1 -> 2 of the engine (the thread-scaling claim of docs/performance.md),
beside what the host's two CPUs give at the same minutes.

On a shared VM what the two vCPUs give moves from second to second with the other guests'
load (the throughput probe below scaled 1.0-2.6x over 40 probes in a row on one VM), so a
median of the engine's 1 -> 2 thread ratios measures the host as much as the engine. Each
round here brackets the engine's blocks with two probes of the host:

- ``throughput``: each thread multiplies and adds its own L1-resident row of 520 float64
  (SIMD, no memory traffic); the same two rows on 1 thread one after the other. The rows lie
  8704 B apart, so that no cache line is shared between the threads (adjacent rows held the
  probe at ~1.0x);
- ``latency``: each thread runs one dependent multiply-add chain.

Then the engine runs ``--steps`` steps on 1 thread and on 2 threads (the order alternating
round by round), on the same settled bed (the 1- and 2-thread results are bitwise equal, so the
bed stays one state). A round counts as "two cores" when the throughput probe scaled at least
``--cores-threshold`` both before and after it. Printed: every round, then the engine's median
scaling over all rounds and over the two-core rounds, and the probes'; and the ratio of the
fastest 2-thread blocks to the fastest 1-thread blocks (75th, 90th percentile and best of
each): the other guests only ever slow a block down, so these come nearest to what the engine
does on a quiet host.

    python benchmarks/thread_scaling.py --rounds 31          # dense settled 10k SJKR bed
    python benchmarks/thread_scaling.py --n 50000 --kc 0 --rounds 15
    python benchmarks/thread_scaling.py --n 1000000 --rounds 7 --steps 200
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
from scenes import add_settle_arguments, check_settle_arguments, settled_bed  # noqa: E402

import tpmsflow.dem  # noqa: E402,F401  (puts the OpenMP layer first)
from tpmsflow.dem.partition import units_balance  # noqa: E402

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


def _units_line(sim):
    """The force kernel's units at the last rebuild and how evenly the engine's dealing rule
    shares their work between 2 threads (``partition.units_balance``: 1 = equally busy)."""
    cost = np.concatenate(([0], np.cumsum(sim.uwork))).astype(np.int64)
    eff = units_balance(np.arange(cost.size, dtype=np.int64), cost, 2)
    return f"{sim.uwork.size} force units, their work shared between 2 threads to {eff:.3f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=10000, help="the bed: ~N free particles")
    ap.add_argument("--kc", type=float, default=35e3, help="cohesion k_c [J m-3]")
    # the bed is settled to rest (a 50k k_c = 0 bed timed after 1000 steps ran 1.4-1.8x faster
    # in its first two rounds than later: it was still compacting)
    add_settle_arguments(ap)
    ap.add_argument("--steps", type=int, default=300, help="steps per timed block")
    ap.add_argument("--rounds", type=int, default=11)
    ap.add_argument("--cores-threshold", type=float, default=1.8,
                    help="throughput-probe scaling above which the host gave two cores")
    args = ap.parse_args(argv)
    for name in ("n", "steps", "rounds"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} = {getattr(args, name)}: must be >= 1")
    if not 1.0 <= args.cores_threshold <= 2.0:
        ap.error(f"--cores-threshold = {args.cores_threshold}: must be in [1, 2]")
    check_settle_arguments(ap, args)
    if numba.config.NUMBA_NUM_THREADS < 2:
        ap.error(f"Numba has {numba.config.NUMBA_NUM_THREADS} thread(s); this needs 2")

    probe(1000, 1000)  # compile the probes
    sim = settled_bed(args.n, args.kc, args, threads=2, prog="thread_scaling.py")[3]
    for nth in (1, 2):  # first calls on each thread count outside the timing
        sim.n_threads = nth
        sim.run(5)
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
