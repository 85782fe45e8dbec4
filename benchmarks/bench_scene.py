"""What "model only what the scene needs" saves on a discharge scene (issue 5), measured by
switching each measure off in turn: frozen shell not integrated, shell-shell pairs skipped,
evacuated particles removed. (Early stop is measured from the workflow's runs: see README.)

    python benchmarks/bench_scene.py --cell results/cells/schwarz_p_L30_seed1_level_set.nc --t-star 1.0
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import add_cell_arguments, cell_simulation  # noqa: E402

from tpmsflow import params  # noqa: E402

VARIANTS = {
    "as shipped": {},
    # the shipped physics stepped one step at a time from Python, as the two measurement
    # switches below are (the engine runs them so): the baseline that separates what a switched
    # off measure costs from what the Python stepping costs
    "as shipped, stepped from Python": {"stepped": True},
    "shell integrated": {"integrate_frozen": True},
    "shell-shell pairs evaluated": {"frozen_pairs": True},
    "evacuated kept": {"remove_outside": False},
}


def _progress(name, t0, steps, L, every_s=60.0):
    """Callback printing to stderr, at most once a minute, how far a variant has got (t*,
    wall [s], free particles in the computation): an unfinished run still says where it was."""
    last = [time.perf_counter()]

    def report(sim):
        now = time.perf_counter()
        if now - last[0] >= every_s:
            last[0] = now
            print(f"#   {name}: step {sim.step} of {steps} (t* = "
                  f"{sim.time / params.time_scale(L):.3f}), {now - t0:.0f} s, "
                  f"{sim.n_free} free particles computed", file=sys.stderr, flush=True)

    return report


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_cell_arguments(ap)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    # (the default runs them all; "evacuated kept" alone takes > 20 min on the L = 40 d cell)
    args = ap.parse_args(argv)
    sim, L = cell_simulation(args.cell)
    steps = int(round(args.t_star * params.time_scale(L) / params.DT))
    print(f"# {args.cell}: {sim.n_initial_free} powder, {sim.xw.shape[0]} shell; "
          f"k_c = {args.kc:g} J m-3; {steps} steps (t* = {args.t_star}); {args.threads} thread(s)")
    print("| variant | wall [s] (median) | free particle-steps | particle-steps/s | wall / as shipped | retention at end |")
    print("|---|---|---|---|---|---|")
    base = None
    for name in args.variants:
        opts = dict(VARIANTS[name])
        stepped = opts.pop("stepped", False)
        walls = []
        for _ in range(args.repeats):
            sim, _ = cell_simulation(args.cell, args.kc, args.threads, args.skin_over_d, **opts)
            if stepped:
                sim._advance = sim._advance_stepped  # this instance only
            sim.run(10)  # compiled, first lists built
            t0 = time.perf_counter()
            sim.run(steps - 10, every=1000, callback=_progress(name, t0, steps, L))
            walls.append(time.perf_counter() - t0)
        w = float(np.median(walls))
        base = base or w
        print(f"| {name} | {w:.1f} | {sim.particle_steps:.3e} | {sim.particle_steps / w:.3e} | "
              f"{w / base:.2f} | {sim.n_inside / sim.n_initial_free:.4f} |", flush=True)


if __name__ == "__main__":
    main()
