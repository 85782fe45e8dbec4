# Default sweep: `snakemake --cores 2` took 22 min 53 s from scratch on the 2-core development
# machine while other work kept its load average near 8 (the jobs got ~30 % of a core each); the
# jobs' CPU time adds up to 10 min, so on an idle machine expect 6-8 min. See README, "Measured".
# Every key, its unit, default and bounds: workflow/schemas/config.schema.yaml.
#
# Why these values, and how far this is from the paper (config/paper.yaml is the paper's study):
# - L = 30 d instead of the paper's 100 d: 27x fewer particles (about 32 000 in the packing,
#   12 300 powder in Schwarz-P, 10 000 in Gyroid, against 4-5.5e5) and, at the same t*, 1.8x fewer
#   steps. Measured per run (CPU time): Schwarz-P k_c = 0 to t* = 8.25 in 110 s, Gyroid k_c = 0
#   in 35 s, a cohesive run that arrests near t* = 1-1.5 in 50-75 s; L = 40 d would cost 2.7x as
#   much and not fit in 30 min with two seeds on a loaded machine.
# - The cost of the small cell: its necks are 3.3x narrower in particle diameters, and the
#   paper's 4 d level-set shell takes a larger share of the cell (23 % of the packing's
#   particles in Schwarz-P, 37 % in Gyroid). Measured (mean +- spread of 2 seeds): at k_c = 0
#   Schwarz-P keeps 1.4 +- 0.14 % at t* = 8.25 (paper at 100 d: 0.31 %), Gyroid 2.7 +- 0.12 %
#   (paper: 0.79 %); at k_c = 35 kJ m-3 both arrest before t* = 1.5 with > 99 % retained
#   (paper: 4.1 % and 22 %). Cohesive retention here is an upper bound, not the paper's number:
#   the jamming the small cell adds is the effect the issue warns about.
# - Time in t* so the run covers the paper's normalised window: 8.25 t* is the paper's 0.25 s at
#   L = 100 d, sampled every 0.165 t* (the paper's 5 ms at L = 100 d); the snapshots are the
#   paper's t*.
# - Two geometries (the paper's kinematics figures are Schwarz-P and Gyroid), k_c = 0 and
#   35 kJ m-3 (the paper's two detailed cases), two packing seeds for a first spread.
# - Justified by the speed-vs-error study (results/speed_vs_error.md, README "Speed against
#   error"; 3 seeds, errors against each knob's finest value beside the seed-to-seed noise floor):
#   dt = 1 us is within the noise floor of 0.5 us (worst metric at 0.92 of it) at half the
#   cost, and keeps a 2x margin from 4 us, which silently loses cohesive arrest; skin 0.15 d costs
#   the same as 0.1 d with the same answer; the 0.5 t* early-stop window matches a 2 t* window
#   (0.06 of the floor) at 1.6x less cost. L = 30 d is NOT converged (L = 40 d differs by many
#   noise floors, e.g. Schwarz-P k_c = 0 t50* 2.15 vs 1.64) but costs 5.5x less: a screening size.
geometries: [schwarz_p, gyroid]
k_c: [0, 35]          # kJ m-3
L_over_d: 30          # paper: 100
seeds: [1, 2]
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
  sleep_speed_over_sqrt_gd: 0  # sleeping particles off (an approximation: benchmarks/README.md)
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
