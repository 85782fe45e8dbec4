# Cluster settings for `snakemake --profile profiles/slurm` (pip install -e '.[slurm]':
# snakemake-executor-plugin-slurm). Packing, carving and discharge jobs go to SLURM; the
# aggregation and figure rules are local rules (they run where Snakemake runs). Rules declare
# only portable resources (threads, runtime in minutes, mem_mb).
#
# Your site: the account and partition are left to SLURM's defaults (the plugin asks sacctmgr
# for your default account). To name them, add them on the command line:
#   --default-resources slurm_account=ACCOUNT slurm_partition=PARTITION
# or here under default-resources. A cluster without accounting: --slurm-no-account.
#
# Threads: a discharge asks for run.threads CPUs (config), packing for 2, carving for 1. A job
# that asks for more CPUs than any node of its partition has stays PENDING for ever: see
# `squeue --me -o "%.10i %.30j %.8T %r"` (reason PartitionConfig or Resources) and lower
# run.threads (changing it re-runs nothing).
executor: slurm
jobs: 100
# at most this many cluster cores at once, and the cap on a job's threads; without it a dry
# run (-n) caps every job at 1 thread and shows its runtime for 1 thread
cores: 1024
latency-wait: 60
retries: 1
rerun-incomplete: true
printshellcmds: true
# sbatch --requeue: a job SLURM preempts or requeues after a node failure starts again, and
# resumes from its checkpoint (SIGTERM before the time limit writes one, see README)
slurm-requeue: true
default-resources:
  runtime: 30
  mem_mb: 2000
