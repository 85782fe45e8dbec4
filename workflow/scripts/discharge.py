"""Snakemake adapter: one discharge run (tpmsflow.discharge.run_discharge) -> results/runs/*.nc."""

import time
from pathlib import Path

import numba

from tpmsflow import integrity, io
from tpmsflow.config import RunSettings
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

# Snakemake deletes a job's log before every attempt; the lines of the attempts so far are kept
# beside the checkpoint (removed with it once the run is complete) and copied to the top of the
# log, so a job resumed after SIGTERM, Ctrl-C, a time limit or a requeue shows the interrupted
# attempts' lines above its own
attempts = Path(snakemake.params.checkpoint).with_suffix(".log")
attempts.parent.mkdir(parents=True, exist_ok=True)
earlier = attempts.read_text() if attempts.exists() else ""
with open(snakemake.log[0], "w", buffering=1) as log_file, open(attempts, "a", buffering=1) as kept:
    log_file.write(earlier)

    def log(line):
        text = f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n"
        log_file.write(text)
        kept.write(text)

    log(f"--- job {snakemake.rule} {snakemake.output[0]} started (threads {threads})")
    if threads < snakemake.threads:
        log(f"NUMBA_NUM_THREADS = {threads}: {threads} threads instead of the rule's {snakemake.threads}")
    settings = RunSettings.from_job_params(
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
    io.write_netcdf(ds, snakemake.output[0], compress=True)
    log(f"wrote {snakemake.output[0]}")
attempts.unlink(missing_ok=True)
