"""The study's parameters (docs/model.md §2), in SI units, in one place.

Every other module takes these as defaults; nothing here is mutated at run time. The config
schema (``tpmsflow/schemas/config.schema.yaml``) cannot refer to Python, so it repeats some of
them as its ``default:`` entries; ``tests/test_defaults.py`` checks that each copy equals the
constant here (and that the engine's own defaults, ``tpmsflow.dem.Material`` and
``tpmsflow.dem.Simulation``, are these).
"""

from __future__ import annotations

import math

#: particle diameter [m]
D_PARTICLE = 45e-6
#: particle density (powder and shell alike) [kg m-3]
DENSITY = 7980.0
#: Young's modulus (softened on purpose) [Pa]
YOUNG = 2.11e6
#: Poisson ratio [1]
POISSON = 0.3
#: coefficient of restitution [1]
RESTITUTION = 0.64
#: sliding friction coefficient [1]
FRICTION = 0.5
#: time step [s]
DT = 1e-6
#: gravitational acceleration magnitude (acts along -z) [m s-2]
GRAVITY = 9.81
#: packing solid fraction before carving [1]
PHI = 0.62
#: J m-3 per kJ m-3: the config, file names, tables and labels give k_c in kJ m-3, the engine
#: and the run files in J m-3 (convert with :func:`kc_to_si` and :func:`kc_to_kj`)
KC_PER_KJ = 1e3
#: the study's cohesion energy densities [J m-3]
KC_STUDY = tuple(k * KC_PER_KJ for k in (0, 10, 20, 25, 30, 35, 37, 38, 39, 40, 45))
#: the paper's cube edge in particle diameters [1]
L_OVER_D_PAPER = 100
#: the cube's six faces, through which powder leaves the cell, in the order of the engine's
#: exit-face codes and of the run files' ``face`` coordinate
FACES = ("-x", "+x", "-y", "+y", "-z", "+z")
#: frozen shell thickness in particle diameters [1]
SHELL_OVER_D = 4
#: simulated time of the paper's runs [s]
RUN_TIME_PAPER = 0.25
#: sampling interval of retention [s]
SAMPLE_INTERVAL = 5e-3
#: snapshot instants of the kinematics figures, normalised t* = t / sqrt(2L/g) [1]
SNAPSHOT_TSTAR = (0.165, 0.825, 1.49, 2.15, 2.81, 3.47)

# numerics of a discharge run: they change cost, not the contact law (results/speed_vs_error.md)
#: Verlet skin of the neighbour lists, as a fraction of the largest particle diameter [1]
SKIN_OVER_D = 0.15
#: stability-guard limit on an overlap, as a fraction of the pair's mean diameter,
#: delta / (r_i + r_j) [1]
MAX_OVERLAP_OVER_D = 0.15
#: sleeping particles' speed threshold over sqrt(g d) [1]; 0: sleeping off
SLEEP_SPEED_OVER_SQRT_GD = 0.0
#: how long a particle must stay slow before it sleeps (with sleeping on), in t* [1]
SLEEP_WINDOW_T_STAR = 0.1
#: early stop: no exit for this long counts as arrested (with negligible kinetic energy), in t* [1]
EARLY_STOP_WINDOW_T_STAR = 0.5
#: early stop: negligible kinetic energy per particle inside, as a fraction of m g d [1]
EARLY_STOP_KE_RATIO = 0.01
#: wall-clock interval between checkpoints of a discharge run [s]
CHECKPOINT_INTERVAL = 300.0

# the fixed bins of the contact histograms (counts; beyond the last edge counted as overflow)
#: upper edge of the overlap histogram, delta / d [1]
HIST_OVERLAP_MAX_OVER_D = 0.04
#: number of equal-width overlap bins from 0 [1]
HIST_OVERLAP_BINS = 200
#: upper edge of the contact force histogram, |F| / F_g [1]
HIST_FORCE_MAX_OVER_WEIGHT = 1000
#: number of equal-width contact force bins from 0 [1]
HIST_FORCE_BINS = 200


def kc_to_si(k_c_kj):
    """k_c [kJ m-3] (the config's unit) -> [J m-3] (the engine's); a number or an array."""
    return k_c_kj * KC_PER_KJ


def kc_to_kj(k_c):
    """k_c [J m-3] (the engine's unit) -> [kJ m-3] (the config's); a number or an array."""
    return k_c / KC_PER_KJ


def particle_mass(d: float = D_PARTICLE, rho: float = DENSITY) -> float:
    """Mass of one sphere [kg] of diameter ``d`` [m] and density ``rho`` [kg m-3]."""
    return rho * math.pi * d**3 / 6.0


def particle_weight(d: float = D_PARTICLE, rho: float = DENSITY, g: float = GRAVITY) -> float:
    """F_g = m g [N], the force unit of the contact histograms (3.735e-9 N at the study's values)."""
    return particle_mass(d, rho) * g


def time_scale(L: float, g: float = GRAVITY) -> float:
    """sqrt(2 L / g) [s]: t* = t / time_scale(L)."""
    return math.sqrt(2.0 * L / g)


def velocity_scale(L: float, g: float = GRAVITY) -> float:
    """sqrt(2 g L) [m s-1]: the free-fall speed over the cell edge."""
    return math.sqrt(2.0 * g * L)
