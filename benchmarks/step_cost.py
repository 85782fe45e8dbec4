"""Cost per particle-step against N, with the rebuilds timed apart (issue 5, flat cost).

The SJKR 35 kJ/m3 bed of ``bench_engine.py`` (dense random pack settling in a frozen box),
1 thread, settled ``--settle`` steps, then ``--repeats`` x ``--steps`` steps; prints ns per
particle-step, the rebuilds' share and the rest. Give N several times (e.g. 10000 1000000
10000) to see the machine's drift between cases.

    python benchmarks/step_cost.py 10000 1000000 10000 200000
    python benchmarks/step_cost.py 10000 1000000 200000 --interleave --repeats 7
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import random_pack_in_box, time_rebuilds  # noqa: E402

from tpmsflow.dem import Material, Simulation  # noqa: E402


def _measure(sim, spent, steps):
    """One block of ``steps`` steps: (wall per particle-step [ns], rebuilds, rebuild time per
    particle-step [ns], per rebuilt particle [ns])."""
    spent.update(s=0.0, n=0)
    p0 = sim.particle_steps
    t0 = time.perf_counter()
    sim.run(steps)
    wall = time.perf_counter() - t0
    ps = sim.particle_steps - p0
    each = spent['s'] / max(spent['n'], 1) / sim.n_free * 1e9
    return wall / ps * 1e9, spent['n'], spent['s'] / ps * 1e9, each


def _line(sim, m):
    entries = (sim.nbf.size + sim.nbw.size) / sim.n_free
    return (f"N = {sim.n_free}: {m[0]:.1f} ns per particle-step; {m[1]} rebuilds, {m[2]:.1f} ns "
            f"per particle-step ({m[3]:.0f} ns per particle each); the rest {m[0] - m[2]:.1f} ns; "
            f"{entries:.2f} list entries per particle, {m[0] / entries:.1f} ns per entry")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("n", type=int, nargs="+")
    ap.add_argument("--settle", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kc", type=float, default=35e3, help="[J m-3]")
    ap.add_argument("--interleave", action="store_true",
                    help="build every case first, then take the repeats in turn (case 1, 2, .., "
                         "1, 2, ..), so that the machine's drift falls on all cases alike; "
                         "prints each case's median and its ratio to the first case's")
    args = ap.parse_args(argv)
    numba.set_num_threads(1)

    def settled_bed(n):
        st, lo, hi = random_pack_in_box(n)
        sim = Simulation(st, lo, hi, Material(cohesion=args.kc), dt=1e-6, n_threads=1)
        sim.run(args.settle)
        return sim, time_rebuilds(sim)

    if not args.interleave:
        for n in args.n:
            sim, spent = settled_bed(n)
            for _ in range(args.repeats):
                print(_line(sim, _measure(sim, spent, args.steps)), flush=True)
        return
    cases = [settled_bed(n) + ([],) for n in dict.fromkeys(args.n)]  # each size once
    for r in range(args.repeats):
        for sim, spent, out in cases:
            out.append(_measure(sim, spent, args.steps))
            print(f"round {r}: " + _line(sim, out[-1]), flush=True)
    ref = None
    for sim, _, out in cases:
        med = float(np.median([m[0] for m in out]))
        entries = (sim.nbf.size + sim.nbw.size) / sim.n_free
        ref = ref or (med, med / entries)
        print(f"N = {sim.n_free}: median {med:.1f} ns per particle-step ({med / ref[0]:.2f} x the "
              f"first case), {med / entries:.1f} ns per list entry "
              f"({med / entries / ref[1]:.2f} x)", flush=True)


if __name__ == "__main__":
    main()
