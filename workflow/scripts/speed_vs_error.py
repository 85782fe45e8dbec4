"""Snakemake adapter: results/speed_vs_error.{nc,md,png,pdf} from the study's runs."""

import logging
import os

import matplotlib

matplotlib.use("Agg")

from tpmsflow import io
from tpmsflow import speed_vs_error as sve

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")

cfg = snakemake.params.config
plan = sve.plan(cfg)
paths = plan.run_files()
missing = sorted(set(paths.values()) - set(snakemake.input.runs))
if missing:
    raise RuntimeError(f"study runs not among the inputs: {missing[:3]} ...")
ds = sve.collect(plan, paths)
io.write_netcdf(ds, snakemake.output.nc)
text = sve.markdown(ds)
tmp = snakemake.output.md + ".tmp"
with open(tmp, "w") as fh:
    fh.write(text)
os.replace(tmp, snakemake.output.md)
sve.figure(ds, snakemake.output.png, snakemake.output.pdf)
logging.info("%d runs -> %s", len(paths), snakemake.output.nc)
