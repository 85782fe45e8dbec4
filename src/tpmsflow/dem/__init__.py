"""Numba DEM engine: Hertz-Mindlin with tangential history + SJKR cohesion (docs/model.md §3).

Layers (each depends only on those above it), one concept each: ``constants`` -> ``state``
-> ``grid`` (cell order, binning, sorting) -> ``lists`` (Verlet neighbour lists) ->
``partition`` (force units and their thread balance) -> ``history`` (tangential springs across
rebuilds) -> ``contact`` (the contact law) -> ``bundles`` (the drivers' grouped arguments:
free particles, frozen ones, a neighbour list, the box, the threads' work) -> ``forces`` (the
force driver) -> ``integrate``
(velocity Verlet, sleeping, the compiled time loop) -> ``observe`` -> ``checkpoint`` ->
``run`` (:class:`Simulation`). Their default values (material, density, time step, gravity,
skin, stability limit) are the study's, from :mod:`tpmsflow.params`.
"""

from .checkpoint import CheckpointError
from .constants import FACES, FREE, FROZEN
from .contact import Material, damping_beta, lens_area, pair_coefficients
from .run import Simulation, StabilityError
from .state import State, make_state

__all__ = ["CheckpointError", "FACES", "FREE", "FROZEN", "Material", "Simulation", "StabilityError", "State",
           "damping_beta", "lens_area", "make_state", "pair_coefficients"]
