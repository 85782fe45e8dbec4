# The default sweep (`snakemake --cores 2`): Schwarz-P and Gyroid at L = 30 d, four cohesion
# energy densities from free-flowing to arrested, one packing seed: a screening of the effect the
# study is about, in minutes on a 2-core machine. config/paper.yaml is the study itself (L = 100 d,
# results/paper/). Every key, its unit, default and bounds: src/tpmsflow/schemas/config.schema.yaml.
#
# Why these values:
# - L = 30 d, not the paper's 100 d: 37x fewer particles and, at the same t*, 1.8x fewer steps.
#   Cell size dominates every other error (results/speed_vs_error.md): at 30 d the necks are
#   3.3x narrower in particle diameters, so cohesive cells arrest at lower k_c than at 100 d and
#   their retentions are upper bounds, not the paper's numbers.
# - k_c = 0, 15, 25, 35 kJ m-3 span the rise at 30 d: final retention Schwarz-P 1.5, 2.4, 94.1
#   (arrested), 99.6 % (arrested); Gyroid 2.6, 3.8, 43.8, 89.5 % (arrested) (seed 1, this config).
# - Cost: 8 runs of 10 038 (Gyroid) and 12 282 (Schwarz-P) powder particles, 3.9e9 particle-steps
#   in all; 28 min 44 s end to end on one core beside two L = 100 d runs (1.7-3.1e6 particle-steps/s
#   per run). Alone on 2 cores (two runs side by side, ~7e6 particle-steps/s each) that is about
#   5 min of discharge plus packing, carving, compilation and 23 figure jobs: about 10 min, not yet
#   timed alone.
# - Time in t* so the run covers the paper's normalised window: 8.25 t* (the paper's 0.25 s at
#   100 d), sampled every 0.165 t* (its 5 ms); the snapshots are the paper's t*.
# - dt = 1 us, skin 0.15 d and the 0.5 t* early-stop window are within the seed-to-seed noise of
#   their finest values (results/speed_vs_error.md).
geometries: [schwarz_p, gyroid]
k_c: [0, 15, 25, 35]  # kJ m-3
L_over_d: 30          # paper: 100
seeds: [1]
particle:
  diameter: 4.5e-05   # m
  density: 7980.0     # kg m-3
  phi: 0.62
shell:
  rule: level_set     # the paper's C3 <= f <= C2
  thickness_over_d: 4
  side: negative
material:
  young: 2.11e+06     # Pa
  poisson: 0.3
  restitution: 0.64
  friction: 0.5
run:
  time_unit: t_star
  duration: 8.25          # t* (the paper's 0.25 s at L = 100 d); 0.137 s at L = 30 d
  sample_interval: 0.165  # t* (the paper's 5 ms at L = 100 d); 2.7 ms at L = 30 d
  dt: 1.0e-06             # s
  sleep_speed_over_sqrt_gd: 0  # sleeping particles off (an approximation: docs/performance.md)
  threads: 1              # two runs side by side on two cores
  progress_interval: 30   # s of wall time between progress lines
  checkpoint_interval: 300  # s of wall time between checkpoints (a killed job resumes)
early_stop:
  enabled: true
  window_t_star: 0.5        # no exit for 0.5 t* ...
  kinetic_energy_ratio: 0.01  # ... and KE per particle below 0.01 m g d: arrested
snapshots_t_star: [0.165, 0.825, 1.49, 2.15, 2.81, 3.47]
histograms:
  overlap_max_over_d: 0.04   # bins of 2e-4 d
  overlap_bins: 200
  force_max_over_weight: 1000  # bins of 5 F_g
  force_bins: 200
figures:
  detail_geometries: []   # all
  detail_k_c: []          # all
