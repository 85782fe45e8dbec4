# Tiny sweep for CI: the whole chain (packing -> carve -> discharge -> aggregate -> figures) in
# about a minute. Physically meaningless (a 12 d cell jams); it checks plumbing and file contents.
# Run: snakemake --cores 2 --configfile .test/config.yaml --directory .test
geometries: [schwarz_p, gyroid]
k_c: [0, 35]
L_over_d: 12
seeds: [1]
run:
  time_unit: t_star
  duration: 0.3
  sample_interval: 0.05
  threads: 1
  progress_interval: 5
snapshots_t_star: [0.1, 0.2, 0.3]
