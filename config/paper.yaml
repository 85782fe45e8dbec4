# The full study (SPEC section 2): 6 geometries x 11 k_c at L = 100 d, 0.25 s at dt = 1 us,
# retention every 5 ms, the paper's level-set shell 4 d thick, one packing seed as in the paper.
# About 4-5.5e5 powder particles per cell: hours per run, so run it on a cluster:
#   snakemake --configfile config/paper.yaml --profile profiles/slurm
geometries: [schwarz_p, gyroid, diamond, iwp, frd, i2y]
k_c: [0, 10, 20, 25, 30, 35, 37, 38, 39, 40, 45]   # kJ m-3
L_over_d: 100
seeds: [1]
particle:
  diameter: 4.5e-05   # m
  density: 7980.0     # kg m-3
  phi: 0.62
shell:
  rule: level_set
  thickness_over_d: 4
  side: negative
material:
  young: 2.11e+06     # Pa
  poisson: 0.3
  restitution: 0.64
  friction: 0.5
run:
  time_unit: s
  duration: 0.25         # s = 8.2538 t* at L = 4.5 mm
  sample_interval: 0.005 # s
  dt: 1.0e-06            # s
  threads: 4
  progress_interval: 300 # s of wall time
  checkpoint_interval: 600 # s of wall time between checkpoints: a requeued SLURM job resumes
early_stop:
  enabled: true
  window_t_star: 0.5
  kinetic_energy_ratio: 0.01
snapshots_t_star: [0.165, 0.825, 1.49, 2.15, 2.81, 3.47]
figures:
  # the paper's kinematics and contact figures (Fig. 8-11) are Schwarz-P and Gyroid at 0 and 35 kJ m-3
  detail_geometries: [schwarz_p, gyroid]
  detail_k_c: [0, 35]
