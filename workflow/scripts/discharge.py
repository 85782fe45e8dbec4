"""Snakemake adapter: one discharge run (tpmsflow.discharge.run_discharge) -> results/runs/*.nc."""

import time

import xarray as xr

from tpmsflow import io
from tpmsflow.discharge import run_discharge

with open(snakemake.log[0], "w", buffering=1) as log_file:

    def log(line):
        log_file.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")

    if not snakemake.input:
        raise SystemExit(
            f"{snakemake.output[0]} is a committed run without its cell (rebuild_intermediates: "
            "false); to run it again, delete the run file and run snakemake again"
        )
    settings = dict(snakemake.params.settings, threads=snakemake.threads)
    with xr.open_dataset(snakemake.input[0]) as cell:
        cell = cell.load()
    # the checkpoint is a param, not an output: Snakemake does not delete it when the job fails,
    # so running the job again (or a SLURM requeue) resumes from it
    ds = run_discharge(
        cell,
        settings,
        snakemake.params.k_c,
        log=log,
        config=dict(snakemake.params.run_config, threads=snakemake.threads),
        checkpoint=snakemake.params.checkpoint,
        checkpoint_interval=snakemake.params.checkpoint_interval,
        dump_dir=snakemake.params.dump_dir,
    )
    io.write_netcdf(ds, snakemake.output[0])
    log(f"wrote {snakemake.output[0]}")
