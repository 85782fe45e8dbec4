"""Snakemake adapter: results/retention.nc from every run (tpmsflow.aggregate.aggregate_retention)."""

import logging

from tpmsflow import io
from tpmsflow.aggregate import aggregate_retention

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")

ds = aggregate_retention(snakemake.input.runs, geometries=snakemake.params.geometries)
io.write_netcdf(ds, snakemake.output[0], compress=True)
logging.info("%d runs -> %s, dims %s", len(snakemake.input.runs), snakemake.output[0], dict(ds.sizes))
