"""How much of a discharge run the neighbour rebuilds take (issue 5): wall time of the run, the
number of rebuilds and the time spent in ``Simulation._rebuild``.

    python benchmarks/profile_rebuilds.py --cell results/cells/schwarz_p_L40_seed1_level_set.nc --t-star 1
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import add_cell_arguments, cell_simulation, time_rebuilds  # noqa: E402

from tpmsflow import params  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_cell_arguments(ap)
    args = ap.parse_args(argv)
    sim, L = cell_simulation(args.cell, args.kc, args.threads, args.skin_over_d)
    steps = int(round(args.t_star * params.time_scale(L) / params.DT))
    sim.run(10)  # compiled, first lists built
    spent = time_rebuilds(sim)
    r0 = sim.rebuilds
    t0 = time.perf_counter()
    sim.run(steps - 10, every=1000, callback=lambda s: None)
    wall = time.perf_counter() - t0
    nreb = sim.rebuilds - r0
    print(f"{args.cell}, k_c = {args.kc:g} J m-3, t* = {args.t_star} ({steps} steps), "
          f"{args.threads} thread(s): wall {wall:.1f} s, {nreb} rebuilds (every "
          f"{steps / max(nreb, 1):.0f} steps), {spent['s']:.1f} s in rebuilds ({spent['s'] / wall:.0%}), "
          f"{sim.particle_steps / wall:.3e} particle-steps/s, {sim.n_free} free particles left")


if __name__ == "__main__":
    main()
