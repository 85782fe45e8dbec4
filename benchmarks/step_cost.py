"""Cost per particle-step against N (the flat-cost claim of docs/performance.md).

The SJKR 35 kJ/m3 bed of ``bench_engine.py`` (a dense random pack in an open box of frozen
spheres), 1 thread, settled to rest first (``scenes.settled_bed``: at least ``--settle`` steps,
then until the median speed of its particles is at most ``--settled`` at two checks 1000 steps
apart; kept in ``--cache`` and loaded by later runs).

Default: where a step's time goes, bed by bed, the beds alternating over ``--repeats`` rounds:
whole steps (blocks of ``--steps`` steps of ``Simulation.run``, rebuilds included), the force
kernel alone on the engine's own units, and the drift pass alone (half kicks, drift, exit
flags, the next force sum started), each part repeated on the same state, which is restored
after each round. Each round is bracketed by two probes of what one core streams from memory
now (a read-modify-write pass over ``PROBE_MB`` MB; GB/s): on a shared VM the beds that stream
from memory slow down with the other guests' memory traffic, the 10^4 bed, which runs from the
caches, much less. The summary gives each part's median and its ratio to the first bed's
round by round, over all rounds and over the rounds whose lower probe reached ``--quiet`` x
the run's best, and the ratio of the fastest blocks (each bed's best and 25th percentile):
the other guests only ever slow a block down.

``--ranges M ...``: where memory becomes the limit. The force kernel alone on the rows of a
range of M particles in the middle of one settled bed, each range evaluated ``--reps`` times in
a row (so a range whose data fits the caches runs from them), the ranges alternating over
``--repeats`` rounds. Same bed, same rows, same physics per particle: the growth of the cost
with M is the memory system alone.

    python benchmarks/step_cost.py 10000 1000000 --repeats 9
    python benchmarks/step_cost.py 1000000 --ranges 2000 10000 20000 50000 100000 200000 1000000 --repeats 5
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import add_settle_arguments, check_settle_arguments, settled_bed  # noqa: E402

from tpmsflow.dem.forces import compute_forces  # noqa: E402
from tpmsflow.dem.integrate import initial_integrate  # noqa: E402

#: bytes the force kernel reads per particle (x, v, w, f, t, radius, mass) and per list entry
#: (row, partner, contact flag, spring): what ``--ranges`` reports as a range's data
STATE_BYTES = 5 * 3 * 8 + 2 * 8
ENTRY_BYTES = 4 + 4 + 1 + 3 * 8
_NO_REC = np.zeros((0, 3))
#: size of the memory-bandwidth probe's buffer [MB]: ~10x the largest L3 met here (32 MB)
PROBE_MB = 256


@njit(cache=True)
def _stream(buf, passes):
    for _ in range(passes):
        for i in range(buf.shape[0]):
            buf[i] = buf[i] * 0.999999 + 1e-9


def bandwidth(buf, passes=2):
    """What one thread streams from memory now [GB/s]: read-modify-write passes over ``buf``
    (each byte read and written once per pass)."""
    t0 = time.perf_counter()
    _stream(buf, passes)
    return 2 * buf.nbytes * passes / (time.perf_counter() - t0) / 1e9


def probed_rounds(repeats, one_round, summary, quiet):
    """``one_round(r)`` for r < ``repeats``, each round between two memory probes
    (:func:`bandwidth`, the lower one kept); then ``summary(rounds)`` over all rounds and over
    the rounds whose probe reached ``quiet`` x the best probe of the run."""
    buf = np.ones(PROBE_MB * 2**20 // 8)
    bandwidth(buf, 1)  # compiled and the buffer's pages touched outside the probes
    probes = []
    for r in range(repeats):
        before = bandwidth(buf)
        one_round(r)
        probes.append(min(before, bandwidth(buf)))
        print(f"round {r}: memory probe (lower of before / after) {probes[-1]:.1f} GB/s",
              flush=True)
    best = max(probes)
    quiet_rounds = [r for r, b in enumerate(probes) if b >= quiet * best]
    for rounds, label in ((list(range(repeats)), "all rounds"),
                          (quiet_rounds, f"quiet rounds (memory probe >= {quiet:g} x the best, "
                                         f"{best:.1f} GB/s)")):
        print(f"{label} ({len(rounds)} of {repeats} rounds; memory probe median "
              f"{np.median([probes[r] for r in rounds]):.1f} GB/s):", flush=True)
        summary(rounds)


def _range_forces(sim, units, uwork=None):
    """The force kernel on the rows of ``units`` (bounds, as ``Simulation.units``) only, sums
    added to f, t (no reset); ``uwork`` the units' work (None: one unit)."""
    uwork = np.ones(units.shape[0] - 1, np.int64) if uwork is None else uwork
    compute_forces(sim.n_free, sim.x, sim.v, sim.w, sim.radius, sim.mass, sim.f, sim.t, sim.ovl,
                   sim.xw, sim.radw, sim.offf, sim.nbf, sim.rowf, sim.histf, sim.touchf, sim.offw,
                   sim.nbw, sim.roww, sim.histw, sim.touchw, units, uwork,
                   sim.pff, sim.pfw, sim.g[0], sim.g[1], sim.g[2], sim.dt, False, False, _NO_REC,
                   _NO_REC, sim._scr, sim._sci, None, 0, 0.0, False)


#: what a force evaluation writes: the sums, springs and contact flags
FORCE_OUTPUTS = ("f", "t", "histf", "histw", "touchf", "touchw")


@contextlib.contextmanager
def restored(sim, names=FORCE_OUTPUTS):
    """The arrays ``names`` of ``sim`` hold their values of now again on leaving (copied in
    place, into the arrays ``sim`` holds then)."""
    saved = {k: getattr(sim, k).copy() for k in names}
    try:
        yield
    finally:
        for k, v in saved.items():
            getattr(sim, k)[...] = v


def _timed_forces(sim, units, uwork, count):
    """Seconds per call of the force kernel on ``units`` (:func:`_range_forces`): one call
    untimed (the data in the caches, if it fits), then ``count`` timed; the sums, springs and
    contact flags are restored afterwards, so that the state stays the bed's."""
    with restored(sim):
        _range_forces(sim, units, uwork)
        t0 = time.perf_counter()
        for _ in range(count):
            _range_forces(sim, units, uwork)
        return (time.perf_counter() - t0) / count


def ranges(sim, sizes, repeats, reps):
    """``--ranges``: ns per particle of the force kernel on ranges of ``sizes`` particles,
    each evaluated ``reps`` times in a row (0: ~2e6 particle evaluations per range)."""
    n = sim.n_free
    out = {}
    for r in range(repeats):
        for m in sizes:
            a = (n - m) // 2
            units = np.array([a, a + m], np.int64)
            k = int(sim.offf[a + m] - sim.offf[a] + sim.offw[a + m] - sim.offw[a])
            mb = (m * STATE_BYTES + k * ENTRY_BYTES) / 2**20
            count = int(reps) if reps > 0 else max(2, int(2e6 // m))
            each = _timed_forces(sim, units, None, count) / m * 1e9
            out.setdefault(m, []).append(each)
            print(f"round {r}: rows of {m} particles ({k / m:.2f} entries each, {mb:.1f} MB of "
                  f"state + lists + springs): force kernel {each:.1f} ns per particle", flush=True)
    ref = None
    for m, v in out.items():
        med = float(np.median(v))
        ref = ref or med
        print(f"{m} particles: median {med:.1f} ns per particle ({med / ref:.2f} x the first "
              f"range)", flush=True)


def parts(beds, repeats, steps, quiet):
    """ns per particle of whole steps (blocks of ``steps``: long enough to hold the rebuilds in
    proportion), of the force kernel alone and of the drift pass alone on each settled bed of
    ``beds``, the beds alternating, ``repeats`` rounds, each round bracketed by
    two memory probes (:func:`bandwidth`). The summary gives each part's median and, for the
    beds after the first, each part's ratio to the first bed's round by round (median and
    range), over all rounds and again over the rounds whose lower probe reached ``quiet`` x the
    run's best, and the ratio of the beds' fastest blocks (best, 25th percentile)."""
    out = {}

    def one_round(r):
        for sim in beds:
            n = sim.n_free
            cnt = max(3, int(3e6 // n))

            def forces():  # the engine's units; the sums added to f, t (the drift pass resets)
                _range_forces(sim, sim.units, sim.uwork)

            def drift():  # the pass the time loop runs first in each step (kicks fused)
                initial_integrate(n, sim.x, sim.v, sim.w, sim.f, sim.t, sim._hm, sim._hr,
                                  sim.mass, sim.x0, sim.dt, sim.step + 1, sim.lo, sim.hi,
                                  sim.exit_step, sim.exit_face, sim._chunk_max, True, True,
                                  sim.g[0], sim.g[1], sim.g[2])

            row = out.setdefault(f"N = {n}", {"steps": [], "force kernel": [],
                                              "drift pass": []})
            with restored(sim, ("x", "v", "w", "exit_step", "exit_face") + FORCE_OUTPUTS):
                for name, fn in (("force kernel", forces), ("drift pass", drift)):
                    fn()
                    t0 = time.perf_counter()
                    for _ in range(cnt):
                        fn()
                    row[name].append((time.perf_counter() - t0) / cnt / n * 1e9)
            p0, t0 = sim.particle_steps, time.perf_counter()
            sim.run(steps)
            row["steps"].append((time.perf_counter() - t0) / (sim.particle_steps - p0) * 1e9)
            print(f"round {r}: N = {n}: "
                  + ", ".join(f"{k} {v[-1]:.1f}" for k, v in row.items()) + " ns per particle",
                  flush=True)

    def summary(rounds):
        first = next(iter(out.values()))
        for name, row in out.items():
            med = {k: float(np.median([v[r] for r in rounds])) for k, v in row.items()}
            rest = med["steps"] - med["force kernel"] - med["drift pass"]
            print(f"  {name}: medians " + ", ".join(f"{k} {v:.1f}" for k, v in med.items())
                  + f" ns per particle; steps less the two parts {rest:.1f} ns (rebuilds, the "
                  "recorded last step, guard checks)", flush=True)
            if row is first:
                continue
            ratios = []
            for k, v in row.items():
                paired = [v[r] / first[k][r] for r in rounds]
                ratios.append(f"{k} {np.median(paired):.3f} ({min(paired):.3f}-"
                              f"{max(paired):.3f})")
            print(f"    round by round against {next(iter(out))}: " + ", ".join(ratios),
                  flush=True)
            fast = []
            for k, v in row.items():
                mine, ref = [v[r] for r in rounds], [first[k][r] for r in rounds]
                fast.append(f"{k} {min(mine) / min(ref):.3f} (25th percentiles "
                            f"{np.percentile(mine, 25) / np.percentile(ref, 25):.3f})")
            print(f"    fastest blocks against {next(iter(out))}'s: " + ", ".join(fast),
                  flush=True)

    probed_rounds(repeats, one_round, summary, quiet)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("n", type=int, nargs="+", metavar="N",
                    help="beds of ~N free particles (the first is the reference)")
    add_settle_arguments(ap)
    ap.add_argument("--steps", type=int, default=300, help="steps per whole-step block")
    ap.add_argument("--repeats", type=int, default=3, help="rounds")
    ap.add_argument("--kc", type=float, default=35e3, help="[J m-3]")
    ap.add_argument("--ranges", type=int, nargs="+", metavar="M",
                    help="time the force kernel on ranges of M particles of one bed of N (give "
                         "one N); each range --reps times in a row, --repeats rounds")
    ap.add_argument("--quiet", type=float, default=0.9,
                    help="a round counts as quiet when its lower bandwidth probe reached this "
                         "fraction of the run's best probe (0-1]")
    ap.add_argument("--reps", type=int, default=0,
                    help="--ranges: evaluations per range and round (0: ~2e6 particle "
                         "evaluations)")
    args = ap.parse_args(argv)
    if not 0.0 < args.quiet <= 1.0:
        ap.error(f"--quiet = {args.quiet}: must be in (0, 1]")
    if min(args.n) < 1 or args.steps < 1 or args.repeats < 1:
        ap.error("N, --steps and --repeats must be >= 1")
    check_settle_arguments(ap, args)

    def settled(n):
        """The settled bed of ~n: settled on every thread Numba has (the engine's result does
        not depend on it), timed on 1."""
        sim = settled_bed(n, args.kc, args, threads=numba.config.NUMBA_NUM_THREADS,
                          prog="step_cost.py")[3]
        sim.n_threads = 1
        numba.set_num_threads(1)  # the kernels called directly (parts, --ranges) too
        return sim

    if args.ranges:
        if len(args.n) != 1:
            ap.error(f"--ranges takes one bed size N, got {len(args.n)}: {args.n}")
        sim = settled(args.n[0])
        for m in args.ranges:
            if not 1 <= m <= sim.n_free:
                ap.error(f"--ranges {m}: a range holds 1 .. {sim.n_free} particles (the bed)")
        ranges(sim, args.ranges, args.repeats, args.reps)
        return
    parts([settled(n) for n in dict.fromkeys(args.n)], args.repeats, args.steps, args.quiet)


if __name__ == "__main__":
    main()
