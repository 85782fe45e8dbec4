"""Cost per particle-step against N, with the rebuilds timed apart (issue 5, flat cost).

The SJKR 35 kJ/m3 bed of ``bench_engine.py`` (dense random pack settling in a frozen box),
1 thread, settled ``--settle`` steps, then ``--repeats`` x ``--steps`` steps; prints ns per
particle-step, the rebuilds' share and the rest. Give N several times (e.g. 10000 1000000
10000) to see the machine's drift between cases.

    python benchmarks/step_cost.py 10000 1000000 10000 200000
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import random_pack_in_box, time_rebuilds  # noqa: E402

from tpmsflow.dem import Material, Simulation  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("n", type=int, nargs="+")
    ap.add_argument("--settle", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kc", type=float, default=35e3, help="[J m-3]")
    args = ap.parse_args(argv)
    numba.set_num_threads(1)
    for n in args.n:
        st, lo, hi = random_pack_in_box(n)
        sim = Simulation(st, lo, hi, Material(cohesion=args.kc), dt=1e-6, n_threads=1)
        sim.run(args.settle)
        spent = time_rebuilds(sim)
        for _ in range(args.repeats):
            spent.update(s=0.0, n=0)
            p0 = sim.particle_steps
            t0 = time.perf_counter()
            sim.run(args.steps)
            wall = time.perf_counter() - t0
            ps = sim.particle_steps - p0
            each = spent['s'] / max(spent['n'], 1) / sim.n_free * 1e9
            print(f"N = {sim.n_free}: {wall / ps * 1e9:.1f} ns per particle-step; {spent['n']} "
                  f"rebuilds, {spent['s'] / ps * 1e9:.1f} ns per particle-step ({each:.0f} ns per "
                  f"particle each); the rest {(wall - spent['s']) / ps * 1e9:.1f} ns", flush=True)


if __name__ == "__main__":
    main()
