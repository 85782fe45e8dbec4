$schema: "https://json-schema.org/draft/2020-12/schema"
title: tpmsflow sweep configuration
description: >
  One discharge run per (geometry, k_c, packing seed). Every key has a description, a unit
  ("1" for dimensionless), a default and bounds; an unknown key, a wrong type or an
  out-of-range value is rejected before any job runs, with the key named in the message.
type: object
additionalProperties: false
properties:
  geometries:
    description: TPMS unit cells to discharge (closed set, docs/interfaces.md)
    unit: "1"
    type: array
    minItems: 1
    uniqueItems: true
    items:
      type: string
      enum: [schwarz_p, gyroid, diamond, iwp, frd, i2y]
    default: [schwarz_p, gyroid]
  k_c:
    description: >-
      SJKR cohesion energy densities of the sweep (converted to J m-3 for the engine): one list
      for every geometry, or a mapping from geometry to its own list (every geometry of
      `geometries` needs an entry, e.g. {schwarz_p: [0, 38, 39], gyroid: [0, 35]})
    unit: kJ m-3
    type: [array, object]
    minItems: 1
    uniqueItems: true
    items:
      type: number
      minimum: 0
      maximum: 200
    minProperties: 1
    propertyNames:
      enum: [schwarz_p, gyroid, diamond, iwp, frd, i2y]
    additionalProperties:
      type: array
      minItems: 1
      uniqueItems: true
      items:
        type: number
        minimum: 0
        maximum: 200
    default: [0, 35]
  results_dir:
    description: >-
      folder of the sweep's files (packings, cells, runs, checkpoints, retention.nc,
      kinematics.nc, figures), relative to the working directory
    unit: "-"
    type: string
    pattern: "^[^{}*?]+$"
    default: results
  rebuild_intermediates:
    description: >-
      make the packings and cells targets of the default rule, so a deleted one is re-made;
      false for a data release that commits its runs without them (config/paper.yaml): the
      missing runs are still made, from a packing and cell made on demand
    unit: "-"
    type: boolean
    default: true
  aggregate_existing_runs:
    description: >-
      make retention.nc, kinematics.nc and the figures from the runs whose files exist (a
      partial data release: `snakemake products figures --config aggregate_existing_runs=True`);
      false: every run of the sweep is an input, and a missing one is made first
    unit: "-"
    type: boolean
    default: false
  L_over_d:
    description: cube edge L in particle diameters (the paper uses 100)
    unit: "1"
    type: number
    minimum: 8
    maximum: 200
    default: 40
  seeds:
    description: packing seeds; one packing per seed, shared by every geometry and k_c
    unit: "1"
    type: array
    minItems: 1
    uniqueItems: true
    items:
      type: integer
      minimum: 0
      maximum: 2147483647
    default: [1]
  replicates:
    description: >-
      more packing seeds for chosen cases, to measure the run-to-run spread where the answer is
      chaotic (a cohesive cell near arrest): each (geometry, k_c) of replicates.k_c, which must
      be a case of the sweep, is also run from the packings of replicates.seeds
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      seeds:
        description: the extra packing seeds (distinct from seeds)
        unit: "1"
        type: array
        uniqueItems: true
        items:
          type: integer
          minimum: 0
          maximum: 2147483647
        default: []
      k_c:
        description: per geometry, the k_c of the sweep that get the extra seeds
        unit: kJ m-3
        type: object
        propertyNames:
          enum: [schwarz_p, gyroid, diamond, iwp, frd, i2y]
        additionalProperties:
          type: array
          uniqueItems: true
          items:
            type: number
            minimum: 0
            maximum: 200
        default: {}
  particle:
    description: particle size, density and packing
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      diameter:
        description: particle diameter d (monodisperse)
        unit: m
        type: number
        exclusiveMinimum: 0
        maximum: 0.01
        default: 4.5e-05
      density:
        description: particle density, powder and shell alike
        unit: kg m-3
        type: number
        exclusiveMinimum: 0
        maximum: 30000
        default: 7980.0
      phi:
        description: packing solid fraction before carving
        unit: "1"
        type: number
        exclusiveMinimum: 0.3
        exclusiveMaximum: 0.64
        default: 0.62
  shell:
    description: how the frozen shell is carved out of the packing
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      rule:
        description: level_set (the paper's C3 <= f <= C2) or distance (|f|/|grad f| <= t/2)
        unit: "-"
        type: string
        enum: [level_set, distance]
        default: level_set
      thickness_over_d:
        description: shell thickness in particle diameters (the paper uses 4)
        unit: "1"
        type: number
        minimum: 1
        maximum: 10
        default: 4
      side:
        description: which side of the shell holds the powder (negative = central chamber of Schwarz-P)
        unit: "-"
        type: string
        enum: [negative, positive]
        default: negative
  material:
    description: contact law parameters (docs/model.md §2); the same for powder-powder and powder-shell
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      young:
        description: Young's modulus E (softened on purpose)
        unit: Pa
        type: number
        exclusiveMinimum: 0
        maximum: 1.0e+12
        default: 2.11e+06
      poisson:
        description: Poisson ratio
        unit: "1"
        type: number
        minimum: 0
        exclusiveMaximum: 0.5
        default: 0.3
      restitution:
        description: coefficient of restitution e
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.64
      friction:
        description: sliding friction coefficient mu
        unit: "1"
        type: number
        minimum: 0
        maximum: 10
        default: 0.5
  run:
    description: length, clock and numerics of each discharge run
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      time_unit:
        description: unit of run.duration and run.sample_interval (s, or t_star = t / sqrt(2L/g))
        unit: "-"
        type: string
        enum: [s, t_star]
        default: s
      duration:
        description: simulated time of each run, in run.time_unit
        unit: s or 1
        type: number
        exclusiveMinimum: 0
        maximum: 100
        default: 0.25
      sample_interval:
        description: retention sampling interval, in run.time_unit
        unit: s or 1
        type: number
        exclusiveMinimum: 0
        maximum: 100
        default: 0.005
      dt:
        description: DEM time step
        unit: s
        type: number
        exclusiveMinimum: 0
        maximum: 1.0e-04
        default: 1.0e-06
      threads:
        description: Numba threads per discharge run (the rule's threads)
        unit: "1"
        type: integer
        minimum: 1
        maximum: 256
        default: 1
      max_overlap_over_d:
        description: stability limit; the engine stops with an error if an overlap exceeds this
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.15
      skin_over_d:
        description: >-
          Verlet skin of the neighbour lists over d (lists are rebuilt when a particle has moved
          half of it); changes speed only, not the contact law: see results/speed_vs_error.md
        unit: "1"
        type: number
        minimum: 0.02
        maximum: 1
        default: 0.15
      sleep_speed_over_sqrt_gd:
        description: >-
          sleeping particles (an approximation, off with 0): a powder particle slower than this
          x sqrt(g d) (and with a net force below half its weight) for sleep_window_t_star in a
          row is no longer integrated and its contacts with other sleeping particles and the
          shell are not evaluated, until a particle that fast hits it; what it costs in accuracy:
          docs/performance.md, "Sleeping particles"
        unit: "1"
        type: number
        minimum: 0
        maximum: 1
        default: 0
      sleep_window_t_star:
        description: how long a particle must stay slow before it sleeps (with sleeping on)
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 10
        default: 0.1
      checkpoint_interval:
        description: >-
          wall-clock interval between checkpoints of a discharge run (results/checkpoints/);
          a killed or pre-empted job resumes from the latest one, and on SIGTERM a checkpoint is
          written before the job exits
        unit: s
        type: number
        exclusiveMinimum: 0
        maximum: 86400
        default: 300
      progress_interval:
        description: wall-clock interval between progress lines in the log
        unit: s
        type: number
        exclusiveMinimum: 0
        maximum: 86400
        default: 30
      expected_particle_steps_per_s:
        description: throughput assumed per thread to size the runtime resource of a discharge job
        unit: s-1
        type: number
        exclusiveMinimum: 0
        maximum: 1.0e+10
        default: 2.0e+06
  early_stop:
    description: >
      stop a run once nothing more will happen: the cell is empty, or no particle has left
      for window_t_star and the kinetic energy is negligible; the remaining samples are filled
      with the final state and flagged arrested
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled:
        description: stop early when the cell is empty or arrested
        unit: "-"
        type: boolean
        default: true
      window_t_star:
        description: no exit for this long (in t*) counts as arrested if the kinetic energy is also negligible
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 100
        default: 0.5
      kinetic_energy_ratio:
        description: negligible kinetic energy, per particle inside, as a fraction of m g d
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 1000
        default: 0.01
  dumps:
    description: >
      optional particle dumps for ParaView/OVITO (extended XYZ): the shell once, then the free
      particles every_samples retention samples, under results/dumps/<run>/
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      every_samples:
        description: write a dump every this many samples; 0 switches dumps off
        unit: "1"
        type: integer
        minimum: 0
        maximum: 100000
        default: 0
  snapshots_t_star:
    description: normalised times t* of the kinematics snapshots and contact histograms (the paper's)
    unit: "1"
    type: array
    minItems: 1
    uniqueItems: true
    items:
      type: number
      minimum: 0
      maximum: 100
    default: [0.165, 0.825, 1.49, 2.15, 2.81, 3.47]
  histograms:
    description: fixed bins of the contact histograms (counts; beyond the last edge counted as overflow)
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      overlap_max_over_d:
        description: upper edge of the overlap histogram, delta / d
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.04
      overlap_bins:
        description: number of equal-width overlap bins from 0
        unit: "1"
        type: integer
        minimum: 1
        maximum: 10000
        default: 200
      force_max_over_weight:
        description: upper edge of the contact force histogram, |F| / F_g
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 1.0e+07
        default: 1000
      force_bins:
        description: number of equal-width contact force bins from 0
        unit: "1"
        type: integer
        minimum: 1
        maximum: 10000
        default: 200
  figures:
    description: which runs get the per-run figures (kinematics and contact histograms)
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      detail_geometries:
        description: geometries drawn in kinematics_* and contact_histograms_* figures (empty = all)
        unit: "-"
        type: array
        uniqueItems: true
        items:
          type: string
          enum: [schwarz_p, gyroid, diamond, iwp, frd, i2y]
        default: []
      detail_k_c:
        description: k_c values drawn in kinematics_* and contact_histograms_* figures (empty = all)
        unit: kJ m-3
        type: array
        uniqueItems: true
        items:
          type: number
          minimum: 0
          maximum: 200
        default: []
  speed_vs_error:
    description: >
      the speed-vs-error study (snakemake speed_vs_error; tpmsflow.speed_vs_error): one knob at a
      time away from this config's values, every case and seed, errors against each knob's finest
      value beside the seed-to-seed noise floor. Each knob list must contain this config's value.
    unit: "-"
    type: object
    additionalProperties: false
    default: {}
    properties:
      grid:
        description: which knob lists to run (small fits one 2-core machine in about an hour)
        unit: "-"
        type: string
        enum: [small, full]
        default: small
      geometries:
        description: geometries of the study's cases
        unit: "-"
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: string
          enum: [schwarz_p, gyroid, diamond, iwp, frd, i2y]
        default: [schwarz_p, gyroid]
      k_c:
        description: cohesion energy densities of the study's cases
        unit: kJ m-3
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: number
          minimum: 0
          maximum: 200
        default: [0, 35]
      seeds:
        description: packing seeds of every case (at least 2, for the noise floor)
        unit: "1"
        type: array
        minItems: 2
        uniqueItems: true
        items:
          type: integer
          minimum: 0
          maximum: 2147483647
        default: [1, 2, 3]
      duration_t_star:
        description: run length of every study run
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 100
        default: 8.25
      sample_interval_t_star:
        description: retention sampling interval of the study runs (the common t* grid)
        unit: "1"
        type: number
        exclusiveMinimum: 0
        maximum: 10
        default: 0.0825
      small: &knobs
        description: knob lists of the small grid
        unit: "-"
        type: object
        additionalProperties: false
        default: {}
        properties:
          dt:
            description: time steps
            unit: s
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0, maximum: 1.0e-04}
            default: [5.0e-07, 1.0e-06, 2.0e-06, 4.0e-06]
          L_over_d:
            description: cube edges over d
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, minimum: 8, maximum: 200}
            default: [20, 30, 40]
          skin_over_d:
            description: neighbour skins over d
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, minimum: 0.02, maximum: 1}
            default: [0.1, 0.15]
          early_stop_window_t_star:
            description: early-stop windows
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0, maximum: 100}
            default: [0.25, 0.5, 1.0, 2.0]
          early_stop_ke_ratio:
            description: early-stop kinetic-energy thresholds (per particle, over m g d)
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0, maximum: 1000}
            default: [0.1, 0.01, 0.001]
          shell_rule:
            description: shell rules (level_set is the reference)
            unit: "-"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: string, enum: [level_set, distance]}
            default: [level_set, distance]
          sleep_speed_over_sqrt_gd:
            description: sleep speeds over sqrt(g d) (0, sleeping off, is the reference)
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, minimum: 0, maximum: 1}
            default: [0, 0.01]
      full:
        <<: *knobs
        description: knob lists of the full grid (several hours on 2 cores; meant for a cluster)
        properties:
          dt:
            description: time steps
            unit: s
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0, maximum: 1.0e-04}
            default: [5.0e-07, 1.0e-06, 2.0e-06, 4.0e-06]
          L_over_d:
            description: cube edges over d
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, minimum: 8, maximum: 200}
            default: [20, 30, 40, 60, 100]
          skin_over_d:
            description: neighbour skins over d
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, minimum: 0.02, maximum: 1}
            default: [0.1, 0.15, 0.3]
          early_stop_window_t_star:
            description: early-stop windows
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0, maximum: 100}
            default: [0.25, 0.5, 1.0, 2.0, 4.0]
          early_stop_ke_ratio:
            description: early-stop kinetic-energy thresholds (per particle, over m g d)
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, exclusiveMinimum: 0, maximum: 1000}
            default: [0.1, 0.01, 0.001, 0.0001]
          shell_rule:
            description: shell rules (level_set is the reference)
            unit: "-"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: string, enum: [level_set, distance]}
            default: [level_set, distance]
          sleep_speed_over_sqrt_gd:
            description: sleep speeds over sqrt(g d) (0, sleeping off, is the reference)
            unit: "1"
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: number, minimum: 0, maximum: 1}
            default: [0, 0.003, 0.01, 0.03]
