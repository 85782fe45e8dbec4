"""Snakemake adapter: one random packing of the cube (tpmsflow.packing.make_packing)."""

import logging
import time

import numba

from tpmsflow import packing

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
log = logging.getLogger("packing")

p = snakemake.params
t0 = time.perf_counter()
# Numba cannot use more threads than NUMBA_NUM_THREADS (an environment's cap): use what there is
threads = min(snakemake.threads, numba.config.NUMBA_NUM_THREADS)
if threads < snakemake.threads:
    log.warning("NUMBA_NUM_THREADS = %d: %d threads instead of the rule's %d", threads, threads, snakemake.threads)
log.info("packing L = %g m, d = %g m, phi = %g, seed = %d", p.L, p.d, p.phi, p.seed)
try:
    ds = packing.make_packing(p.L, p.d, p.phi, p.seed, n_threads=threads)
except RuntimeError as exc:  # the relaxation did not converge: name the case and what to do
    raise RuntimeError(
        f"packing {snakemake.output[0]} (L = {p.L:g} m, phi = {p.phi}, seed = {p.seed}) failed: {exc}. "
        f"Lower particle.phi (equal spheres jam near 0.64) or choose other seeds"
    ) from exc
packing.save_packing(ds, snakemake.output[0])
log.info("%d particles, phi measured %s, %.1f s", ds.sizes["particle"], ds.attrs.get("phi_measured"), time.perf_counter() - t0)
