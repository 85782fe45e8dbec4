"""Numba DEM engine: Hertz-Mindlin with tangential history + SJKR cohesion (docs/model.md §3).

Layers (each depends only on those above it): ``constants`` -> ``state`` -> ``neighbors``
-> ``contact`` -> ``integrate`` -> ``observe`` -> ``run``. Their default values (material,
density, time step, gravity, skin, stability limit) are the study's, from :mod:`tpmsflow.params`.
"""

from .constants import FACES, FREE, FROZEN
from .contact import Material, damping_beta, lens_area, pair_coefficients
from .run import CheckpointError, Simulation, StabilityError
from .state import State, make_state

__all__ = ["CheckpointError", "FACES", "FREE", "FROZEN", "Material", "Simulation", "StabilityError", "State",
           "damping_beta", "lens_area", "make_state", "pair_coefficients"]
