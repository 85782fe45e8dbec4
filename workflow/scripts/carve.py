"""Snakemake adapter: carve one TPMS cell out of a packing (tpmsflow.tpms.carve)."""

import logging
import time

from tpmsflow import integrity, io, tpms

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
log = logging.getLogger("carve")

p = snakemake.params
t0 = time.perf_counter()
packing_ds = integrity.read_input(snakemake.input.packing, "packing", d=snakemake.config["particle"]["diameter"])
cell = tpms.carve(packing_ds, p.geometry, p.rule, p.thickness, p.side)
io.write_netcdf(cell, snakemake.output[0])
log.info(
    "%s (%s, t = %g m, side %s): %s powder, %s shell, %.1f s", p.geometry, p.rule, p.thickness, p.side,
    cell.attrs.get("n_powder"), cell.attrs.get("n_shell"), time.perf_counter() - t0,
)
