# Speed of the real discharge at the paper's size (docs/performance.md, "The paper-scale
# discharge"): the Schwarz-P cell at L = 100 d (1 184 113 particles, 549 925 free), k_c = 0, its
# first 4000 steps of 1 us, through the workflow. In a scratch directory (it makes the 100 d
# packing, about 4 min, and the cell, or symlink them from results/paper/ into <dir>/results/):
#   snakemake results/runs/schwarz_p_kc0_L100_seed1.nc --cores 2 --directory <dir> --configfile benchmarks/paper_scale_speed.yaml
#   ... --cores 1 --set-threads discharge=1 ...    (1 thread; delete <dir>/results/runs first)
# The log (<dir>/logs/discharge/) and the run file's attrs give particle-steps/s.
rebuild_intermediates: false
geometries: [schwarz_p]
k_c: [0]           # kJ m-3
L_over_d: 100
seeds: [1]
run:
  duration: 0.004          # s: 4000 steps
  sample_interval: 0.001   # s
  threads: 2
  progress_interval: 30    # s
snapshots_t_star: [0.05, 0.1]
