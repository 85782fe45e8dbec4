"""Time and peak memory of tpmsflow.packing.make_packing at L = 20, 40, 60, 100 d.

Each size runs in a fresh Python process so that its peak resident memory is its own (the
kernels are compiled once into Numba's cache; the first size may include compilation). Long:
L = 100 d is ~1.18e6 particles; run it in the background with the output to a log::

    nohup python benchmarks/bench_packing.py > /tmp/bench_packing.log 2>&1 &
    python benchmarks/bench_packing.py --L 20 40 --threads 1 --out /tmp/packings

Prints one line per size: L/d, N, wall time [s], peak RSS [MiB], phi_measured, max overlap / d,
iterations.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, logging, resource, sys, time
logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(message)s")
from tpmsflow import packing, params
Ld, seed, threads, out = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
t = time.perf_counter()
ds = packing.make_packing(Ld * params.D_PARTICLE, seed=seed, progress_every=200,
                          n_threads=None if threads == "default" else int(threads))
wall = time.perf_counter() - t
if out != "-":
    packing.save_packing(ds, f"{out}/packing_L{Ld:g}_seed{seed}.nc")
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"L_over_d": Ld, "N": int(ds.sizes["particle"]), "wall_s": wall, "peak_rss_mib": rss,
                  "phi_measured": ds.attrs["phi_measured"], "max_overlap_over_d": ds.attrs["max_overlap_over_d"],
                  "iterations": ds.attrs["relax_iterations"], "rebuilds": ds.attrs["relax_rebuilds"]}))
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--L", type=float, nargs="+", default=[20, 40, 60, 100], help="cube edges in d")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", default="default", help="Numba threads, or 'default'")
    ap.add_argument("--out", default="-", help="folder to save the packings in ('-': do not save)")
    args = ap.parse_args(argv)
    print(f"{'L/d':>6} {'N':>9} {'wall [s]':>9} {'peak [MiB]':>10} {'phi_int':>8} {'ovl/d':>9} {'iter':>6}", flush=True)
    for Ld in args.L:
        r = subprocess.run([sys.executable, "-c", CHILD, str(Ld), str(args.seed), args.threads, args.out],
                           stdout=subprocess.PIPE, text=True)
        if r.returncode != 0:
            print(f"{Ld:6g} failed with exit status {r.returncode}", flush=True)
            continue
        res = json.loads(r.stdout.strip().splitlines()[-1])
        print(f"{res['L_over_d']:6g} {res['N']:9d} {res['wall_s']:9.1f} {res['peak_rss_mib']:10.0f} "
              f"{res['phi_measured']:8.4f} {res['max_overlap_over_d']:9.2e} {res['iterations']:6d}", flush=True)


if __name__ == "__main__":
    main()
