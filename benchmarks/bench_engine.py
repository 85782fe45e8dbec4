"""Engine benchmark (issue 2): a dense random pack (phi = 0.62, tpmsflow.packing) of N free
spheres settling under gravity in an open box of frozen spheres.

the study's material (docs/model.md §2), dt = 1 us, N in {10k, 50k, 200k}, k_c in {0, 35} kJ/m3, 1 and 2 threads.
Each case is first settled (at least ``--settle`` steps, then until the median speed is at most
``--settled``, not timed; kept in ``--cache`` for later runs: ``scenes.settled_bed``;
compile time excluded), then timed over ``--steps`` steps, ``--repeats`` times, alternating
thread counts. Prints the median particle-steps per second (wall clock; and per CPU-second of
the process, which is less sensitive to other load on the machine), mean contacts per
particle, rebuilds per 1000 steps and peak RSS.

    python benchmarks/bench_engine.py                # full table (~15 min on 2 cores)
    python benchmarks/bench_engine.py --n 10000 --repeats 3
    python benchmarks/bench_engine.py --n 10000 50000 200000 1000000 --kc 35000   # flat cost, memory
"""

from __future__ import annotations

import argparse
import datetime as dt
import platform
import resource
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import (add_settle_arguments, check_settle_arguments,  # noqa: E402
                    random_pack_in_box, settled_bed)

from tpmsflow import params  # noqa: E402
from tpmsflow.dem import Material, Simulation  # noqa: E402
from tpmsflow.dem.scenes import settling_pack  # noqa: E402


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def engine_bytes(sim) -> int:
    """Bytes held by the engine's arrays (state, lists, springs, scratch; frozen included)."""
    return sum(a.nbytes for a in vars(sim).values() if isinstance(a, np.ndarray))


def bench_case(n, kc, threads, args):
    state, lo, hi = random_pack_in_box(n)
    rss0 = peak_rss_mb()
    sim = settled_bed(n, kc, args, threads=max(threads), prog="bench_engine.py",
                      bed=(state, lo, hi))[3]
    steps, repeats = args.steps, args.repeats
    rates = {t: [] for t in threads}
    cpu_rates = {t: [] for t in threads}
    contacts, rebuilds = [], []
    for _ in range(repeats):
        for t in threads:  # alternate thread counts so drifts of the machine hit both alike
            sim.n_threads = t
            r0, p0 = sim.rebuilds, sim.particle_steps
            t0, c0 = time.perf_counter(), time.process_time()
            sim.run(steps)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            rates[t].append((sim.particle_steps - p0) / wall)
            cpu_rates[t].append((sim.particle_steps - p0) / cpu)
            rebuilds.append(1000.0 * (sim.rebuilds - r0) / steps)
            contacts.append(2.0 * len(sim.contacts()["overlap"]) / sim.n_free)
    return {
        "n": sim.n_free, "kc": kc, "rates": {t: float(np.median(v)) for t, v in rates.items()},
        "cpu_rates": {t: float(np.median(v)) for t, v in cpu_rates.items()},
        "contacts": float(np.mean(contacts)), "rebuilds": float(np.mean(rebuilds)),
        "rss_mb": peak_rss_mb(), "rss_before_mb": rss0,
        "bytes_per_particle": engine_bytes(sim) / (sim.n_free + sim.xw.shape[0]),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[10_000, 50_000, 200_000])
    ap.add_argument("--kc", type=float, nargs="+", default=[0.0, 35e3], help="[J m-3]")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    add_settle_arguments(ap)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    check_settle_arguments(ap, args)
    # compile once on a tiny scene so no timed run pays for it
    st, lo, hi = settling_pack(500)
    Simulation(st, lo, hi, Material(cohesion=1.0)).run(20)
    print(f"# bench_engine {dt.date.today()} on {platform.node()} ({platform.processor() or platform.machine()}), "
          f"numba {numba.__version__}, {numba.config.NUMBA_NUM_THREADS} threads available")
    print("| N | k_c [kJ/m3] | " + " | ".join(f"{t} thr [p-steps/s]" for t in args.threads)
          + " | speed-up | " + " | ".join(f"{t} thr per CPU-s" for t in args.threads)
          + " | contacts/particle | rebuilds/1000 steps | peak RSS [MB] | RSS before the engine [MB] "
          "| engine arrays [B/particle] |")
    print("|---" * (8 + 2 * len(args.threads)) + "|")
    for n in args.n:
        for kc in args.kc:
            r = bench_case(n, kc, args.threads, args)
            rates = [r["rates"][t] for t in args.threads]
            sp = rates[-1] / rates[0] if len(rates) > 1 else 1.0
            cpu = [r["cpu_rates"][t] for t in args.threads]
            print(f"| {r['n']} | {params.kc_to_kj(kc):g} | " + " | ".join(f"{x:.3e}" for x in rates)
                  + f" | {sp:.2f} | " + " | ".join(f"{x:.3e}" for x in cpu)
                  + f" | {r['contacts']:.2f} | {r['rebuilds']:.1f} | {r['rss_mb']:.0f} "
                  f"| {r['rss_before_mb']:.0f} | {r['bytes_per_particle']:.0f} |",
                  flush=True)


if __name__ == "__main__":
    main()
