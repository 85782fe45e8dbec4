"""The study's parameters (docs/model.md §2), in SI units, in one place.

Every other module takes these as defaults; nothing here is mutated at run time.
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
#: the study's cohesion energy densities [J m-3]
KC_STUDY = tuple(k * 1e3 for k in (0, 10, 20, 25, 30, 35, 37, 38, 39, 40, 45))
#: the paper's cube edge in particle diameters [1]
L_OVER_D_PAPER = 100
#: frozen shell thickness in particle diameters [1]
SHELL_OVER_D = 4
#: simulated time of the paper's runs [s]
RUN_TIME_PAPER = 0.25
#: sampling interval of retention [s]
SAMPLE_INTERVAL = 5e-3
#: snapshot instants of the kinematics figures, normalised t* = t / sqrt(2L/g) [1]
SNAPSHOT_TSTAR = (0.165, 0.825, 1.49, 2.15, 2.81, 3.47)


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
