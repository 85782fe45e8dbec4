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
# the speed-vs-error study's plumbing (snakemake speed_vs_error): 2 settings x 2 seeds, seconds
speed_vs_error:
  geometries: [schwarz_p]
  k_c: [0]
  seeds: [1, 2]
  duration_t_star: 0.3
  sample_interval_t_star: 0.05
  small:
    dt: [1.0e-06, 2.0e-06]
    L_over_d: [12]
    skin_over_d: [0.15]
    early_stop_window_t_star: [0.1, 0.5]
    early_stop_ke_ratio: [0.01]
    shell_rule: [level_set]
    sleep_speed_over_sqrt_gd: [0]
