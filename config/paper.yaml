# The published study (Schwarz-P, Gyroid and four more TPMS cells, L = 100 d), its 27 runs exactly:
# the paper's k_c per geometry, one packing seed, 0.25 s at dt = 1 us, retention every 5 ms, the
# level-set shell 4 d thick; plus two more packing seeds where the answer is chaotic (Schwarz-P
# 38, 39 and Gyroid 35, 39 kJ m-3: 8 runs) to measure the run-to-run spread. Its products are the data release under results/paper/ (committed:
# runs, retention.nc, kinematics.nc, figures; results/paper/README.md sets them beside the paper).
#   snakemake --cores 2 --configfile config/paper.yaml          # what is missing, made here
#   snakemake -n --configfile config/paper.yaml                 # which runs are still missing
#   snakemake --configfile config/paper.yaml --profile profiles/slurm   # on a cluster
# Packings and cells are not committed (rebuild_intermediates: false): on a clone the committed
# runs stand, and a missing run makes its packing and cell on demand (the packing regenerates
# bit for bit from its seed). Every key, its unit, default and bounds:
# src/tpmsflow/schemas/config.schema.yaml.
results_dir: results/paper
rebuild_intermediates: false
geometries: [schwarz_p, gyroid, diamond, iwp, frd, i2y]
k_c:                  # kJ m-3, the paper's runs
  schwarz_p: [0, 10, 20, 25, 35, 37, 38, 39, 40, 45]
  gyroid: [0, 20, 25, 30, 35, 37, 38, 39, 45]
  diamond: [0, 35]
  iwp: [0, 35]
  frd: [0, 35]
  i2y: [0, 35]
L_over_d: 100
seeds: [1]
replicates:           # the transition is chaotic near arrest: three packing seeds there
  seeds: [2, 3]
  k_c:
    schwarz_p: [38, 39]
    gyroid: [35, 39]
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
  duration: 0.25           # s = 8.2538 t* at L = 4.5 mm
  sample_interval: 0.005   # s
  dt: 1.0e-06              # s
  threads: 2               # one run at a time on a 2-core machine; a cluster profile sets its own
  progress_interval: 60    # s of wall time between progress lines
  checkpoint_interval: 600 # s of wall time between checkpoints: a killed or requeued job resumes
early_stop:
  enabled: true
  window_t_star: 0.5
  kinetic_energy_ratio: 0.01
snapshots_t_star: [0.165, 0.825, 1.49, 2.15, 2.81, 3.47]
figures:
  # the paper's kinematics and contact figures (its Fig. 8-11): Schwarz-P and Gyroid at 0 and 35
  detail_geometries: [schwarz_p, gyroid]
  detail_k_c: [0, 35]
