"""Particle state: plain data, structure of arrays, float64 (jax-md / HOOMD style)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import params
from .constants import FLOAT, FREE, FROZEN, INDEX


@dataclass
class State:
    """Particle state. Shapes: N particles; every array contiguous.

    Attributes
    ----------
    x : (N, 3) float64  position [m]
    v : (N, 3) float64  velocity [m s-1]
    w : (N, 3) float64  angular velocity [rad s-1]
    radius : (N,) float64  [m]
    mass : (N,) float64  [kg]
    kind : (N,) int8  ``FREE`` (integrated powder) or ``FROZEN`` (wall, never integrated)
    pid : (N,) int64  stable particle id
    """

    x: np.ndarray
    v: np.ndarray
    w: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    kind: np.ndarray
    pid: np.ndarray

    @property
    def n(self) -> int:
        return self.x.shape[0]


def _as_vec3(name: str, a, n: int) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=FLOAT)
    if a.shape != (n, 3):
        raise ValueError(f"{name} must have shape ({n}, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def make_state(position, radius, kind=None, density: float = params.DENSITY, velocity=None,
               angular_velocity=None, ids=None) -> State:
    """Build and validate a :class:`State`.

    Parameters
    ----------
    position : (N, 3) array [m]
    radius : (N,) array or scalar [m], > 0
    kind : (N,) int array of ``FREE`` (0) / ``FROZEN`` (1); default all free
    density : [kg m-3], > 0; mass = density * 4/3 pi r^3 (default: the study's, ``params.DENSITY``)
    velocity, angular_velocity : (N, 3) [m s-1], [rad s-1]; default zero. Frozen particles
        must have zero velocity (they are never integrated).
    ids : (N,) int, unique; default 0..N-1
    """
    x = np.ascontiguousarray(position, dtype=FLOAT)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"position must have shape (N, 3), got {x.shape}")
    n = x.shape[0]
    x = _as_vec3("position", x, n)
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, dtype=FLOAT), (n,)))
    if not np.all(r > 0) or not np.all(np.isfinite(r)):
        raise ValueError("radius must be finite and > 0 [m]")
    if not (np.isfinite(density) and density > 0):
        raise ValueError(f"density = {density!r} must be > 0 [kg m-3]")
    k = np.zeros(n, np.int8) if kind is None else np.ascontiguousarray(kind, dtype=np.int8)
    if k.shape != (n,):
        raise ValueError(f"kind must have shape ({n},), got {k.shape}")
    bad = ~np.isin(k, (FREE, FROZEN))
    if bad.any():
        raise ValueError(f"kind must be {FREE} (free) or {FROZEN} (frozen); got {k[bad][0]}")
    v = np.zeros((n, 3), FLOAT) if velocity is None else _as_vec3("velocity", velocity, n).copy()
    w = (np.zeros((n, 3), FLOAT) if angular_velocity is None
         else _as_vec3("angular_velocity", angular_velocity, n).copy())
    if np.any(v[k == FROZEN] != 0) or np.any(w[k == FROZEN] != 0):
        raise ValueError("frozen particles must have zero velocity and angular velocity")
    pid = np.arange(n, dtype=INDEX) if ids is None else np.ascontiguousarray(ids, dtype=INDEX)
    if pid.shape != (n,) or np.unique(pid).size != n:
        raise ValueError(f"ids must be {n} unique integers")
    mass = density * (4.0 / 3.0) * np.pi * r**3
    return State(x=x.copy(), v=v, w=w, radius=r.copy(), mass=mass, kind=k, pid=pid)
