# Cluster settings for `snakemake --profile profiles/slurm` (snakemake-executor-plugin-slurm).
# Rules declare only portable resources (threads, runtime in minutes, mem_mb); account and
# partition belong here. Edit slurm_account / slurm_partition for your site.
executor: slurm
jobs: 100
latency-wait: 60
retries: 1
rerun-incomplete: true
printshellcmds: true
default-resources:
  slurm_account: "your_account"
  slurm_partition: "standard"
  runtime: 30
  mem_mb: 2000
set-resources:
  discharge:
    slurm_partition: "standard"
  aggregate_retention:
    runtime: 15
  aggregate_kinematics:
    runtime: 15
    mem_mb: 8000
set-threads:
  packing: 4
