# The full speed-vs-error grid (hours on 2 cores; meant for a cluster):
#   snakemake --cores 2 --configfile config/speed_vs_error_full.yaml speed_vs_error
# everything else comes from config/config.yaml (the Snakefile loads it first).
speed_vs_error:
  grid: full
