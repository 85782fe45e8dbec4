"""The benchmarks' own part of their scenes, for bench_engine.py, step_cost.py and
thread_scaling.py: the relaxed random packs of :func:`tpmsflow.dem.scenes.random_pack_in_box`
kept in ``benchmarks/.cache``, and those packs settled to rest (kept as checkpoints in
``--cache``). The scene builders themselves (FCC blocks above a frozen floor, boxes of frozen
spheres, random packs in such a box) are :mod:`tpmsflow.dem.scenes`, shared with the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tpmsflow.dem import scenes as _scenes
from tpmsflow.params import D_PARTICLE

#: where the packings of :func:`random_pack_in_box` are kept (gitignored)
CACHE = Path(__file__).resolve().parent / ".cache"


def random_pack_in_box(n_target, seed=0, d=D_PARTICLE, cache=None):
    """:func:`tpmsflow.dem.scenes.random_pack_in_box` with its packing kept in ``cache``
    (default :data:`CACHE`, ``benchmarks/.cache``): (state, box_lo, box_hi) [m]."""
    return _scenes.random_pack_in_box(n_target, seed, d, cache or CACHE)


def median_speed(sim):
    """Median speed of the free particles still in the box [m s-1]."""
    return float(np.median(np.linalg.norm(sim.snapshot()["velocity"], axis=1)))


def settled_simulation(st, lo, hi, kc, steps, speed, max_steps, stem, block=1000, threads=1):
    """A ``Simulation`` (``threads`` Numba threads) of the bed ``st`` (SJKR ``kc`` [J m-3],
    dt = 1 us) run ``steps`` steps, then on in blocks of ``block`` steps until the median speed
    of its free particles is at most ``speed`` [m s-1] at two checks in a row, ``block`` steps
    apart (0: ``steps`` only). Raises RuntimeError if that takes more than ``max_steps``.

    Why: the random packing is dropped into its box and falls, then compacts; a bed of 10^6
    (~96 d tall) takes several times longer to come to rest than one of 10^4 (~21 d), and
    until then its particles move faster and trigger more neighbour rebuilds. Measured
    (2026-12-20, SJKR 35 kJ/m3): after 1000 steps both beds still fall as a block (median speed
    9.7 / 9.8 mm/s, g x 1 ms); after 2000 steps 7.6 mm/s at 10^4, 19.6 mm/s at 10^6; the 10^4
    bed 1.4 / 0.63 mm/s after 4000 / 6000 steps. Timing such beds after a fixed number of steps
    compares a bed at rest with one still compacting. Two checks in a row, not one: a bed
    still at rest before it starts to fall (a few steps in: ~g t) or a ringing one at a slow
    instant (the 10^6 bed swung between 1.3 and 9.4 mm/s) passes a single check.

    The settled bed is kept as a checkpoint ``<stem>_kc<kc>_v<speed>x2_s<steps>.npz``
    (:meth:`Simulation.save`) and loaded from there by later runs with the same settings (the
    engine's results do not depend on the thread count, so neither does the checkpoint).
    """
    import time
    from pathlib import Path

    from tpmsflow.dem import CheckpointError, Material, Simulation

    path = Path(f"{stem}_kc{kc:g}_v{speed:g}x2_s{steps}.npz")
    mat = Material(cohesion=kc)
    if path.exists():
        try:
            sim = Simulation.load(path, material=mat, n_threads=threads)[0]
        except CheckpointError as exc:  # e.g. written by an engine with another layout
            print(f"{exc}: settling the bed again", flush=True)
        else:
            sim.run(100)  # kernels loaded and the first rebuild done outside the timings
            print(f"settled bed loaded from {path} and run 100 steps (step {sim.step}, median "
                  f"speed {median_speed(sim) * 1e3:.2f} mm/s)", flush=True)
            return sim
    sim = Simulation(st, lo, hi, mat, dt=1e-6, n_threads=threads)
    sim.run(steps)
    t0 = time.perf_counter()
    now = median_speed(sim)
    below = 0  # checks in a row at or below ``speed``
    while speed > 0:
        below = below + 1 if now <= speed else 0
        if below == 2:
            break
        if sim.step + block > max_steps:
            raise RuntimeError(f"the bed of {sim.n_free} is not settled after {sim.step} steps "
                               f"(median speed {now * 1e3:.2f} mm/s, wanted <= "
                               f"{speed * 1e3:g} mm/s at two checks {block} steps apart); "
                               f"raise --settle-max ({max_steps})")
        print(f"settling N = {sim.n_free}: step {sim.step}, median speed {now * 1e3:.2f} mm/s "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
        sim.run(block)
        now = median_speed(sim)
    print(f"settled N = {sim.n_free} after {sim.step} steps: median speed {now * 1e3:.2f} mm/s; "
          f"kept as {path}", flush=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    sim.save(path)
    return sim


def add_settle_arguments(ap, settle=1000):
    """The options of the scripts that time a settled bed (:func:`settled_bed`)."""
    from pathlib import Path

    ap.add_argument("--settle", type=int, default=settle,
                    help="steps every bed is settled at least (dt = 1 us)")
    ap.add_argument("--settled", type=float, default=1e-3, metavar="V",
                    help="then settle on in blocks of 1000 steps until the median speed of the "
                         "free particles is at most V [m s-1] at two checks in a row (0: "
                         "--settle steps only)")
    ap.add_argument("--settle-max", type=int, default=60000,
                    help="give up settling after this many steps (the run stops)")
    ap.add_argument("--cache", type=Path, default=Path(__file__).resolve().parent / ".cache",
                    help="folder for the settled beds (checkpoints, reused by later runs)")


def check_settle_arguments(ap, args):
    """Refuse settling options that cannot work, naming the values (``ap.error``)."""
    if args.settled < 0 or args.settle < 0 or args.settle_max < args.settle:
        ap.error(f"--settle {args.settle}, --settled {args.settled:g} m/s, --settle-max "
                 f"{args.settle_max}: need --settle >= 0, --settled >= 0 and --settle-max >= "
                 "--settle")


def settled_bed(n, kc, args, threads=1, prog="benchmark", bed=None):
    """(initial state, box lo, hi, settled ``Simulation``) of the bed of
    :func:`random_pack_in_box` with ~n particles (``bed``: that function's (state, lo, hi), if
    the caller built it already), settled as the options of :func:`add_settle_arguments` in
    ``args`` say (:func:`settled_simulation`); a bed that does not settle within
    ``--settle-max`` stops the script with the message."""
    import sys

    st, lo, hi = random_pack_in_box(n) if bed is None else bed
    try:
        sim = settled_simulation(st, lo, hi, kc, args.settle, args.settled, args.settle_max,
                                 args.cache / f"settled_{n}_0", threads=threads)
    except RuntimeError as exc:
        sys.exit(f"{prog}: {exc}")
    return st, lo, hi, sim
