"""Snakemake adapter: one discharge run (tpmsflow.discharge.run_discharge) -> results/runs/*.nc."""

import time

import numba

from tpmsflow import integrity, io
from tpmsflow.discharge import run_discharge

# bookkeeping read from the config, not from params: changing it re-runs no job
# (tpmsflow.config.BOOKKEEPING_RUN_KEYS)
run_cfg = snakemake.config["run"]
# Numba cannot use more threads than NUMBA_NUM_THREADS (an environment's cap): use what there is
threads = min(snakemake.threads, numba.config.NUMBA_NUM_THREADS)
bookkeeping = {
    "threads": threads,
    "progress_interval": run_cfg["progress_interval"],
    "checkpoint_interval": run_cfg["checkpoint_interval"],
}

# appended, not truncated: a job resumed from its checkpoint (after SIGTERM, Ctrl-C, a requeue)
# keeps the interrupted attempt's lines above its own
with open(snakemake.log[0], "a", buffering=1) as log_file:

    def log(line):
        log_file.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")

    if not snakemake.input:
        raise SystemExit(
            f"{snakemake.output[0]} is a committed run without its cell (rebuild_intermediates: "
            "false); to run it again, delete the run file and run snakemake again"
        )
    log(f"--- job {snakemake.rule} {snakemake.output[0]} started (threads {threads})")
    if threads < snakemake.threads:
        log(f"NUMBA_NUM_THREADS = {threads}: {threads} threads instead of the rule's {snakemake.threads}")
    settings = dict(
        snakemake.params.settings,
        threads=threads,
        progress_interval=bookkeeping["progress_interval"],
    )
    cell = integrity.read_input(snakemake.input[0], "cell", d=snakemake.config["particle"]["diameter"])
    # the checkpoint is a param, not an output: Snakemake does not delete it when the job fails,
    # so running the job again (or a SLURM requeue) resumes from it
    ds = run_discharge(
        cell,
        settings,
        snakemake.params.k_c,
        log=log,
        config=dict(snakemake.params.run_config, **bookkeeping),
        checkpoint=snakemake.params.checkpoint,
        checkpoint_interval=bookkeeping["checkpoint_interval"],
        dump_dir=snakemake.params.dump_dir,
    )
    io.write_netcdf(ds, snakemake.output[0])
    log(f"wrote {snakemake.output[0]}")
