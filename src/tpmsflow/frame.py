"""Agitation: the rigid motion of the cell (shell and all) as seen from the cell (docs/model.md §7).

The frozen shell moves as one rigid body. The engine keeps integrating in the cell's own frame,
where the shell stays put (it is never integrated) and the motion appears as fictitious body
forces on the free particles only:

- translation of the cell with acceleration a(t): -m a(t) on every free particle;
- rotation of the cell with angular velocity Ω(t) about an axis through the cell centre (the
  origin of the engine's coordinates): gravity turns in the cell frame, g_c(t) = Rᵀ(t) g, and
  each free particle feels the centrifugal -m Ω×(Ω×x), Coriolis -2m Ω×v and Euler -m Ω̇×x
  forces; its spin (measured in the cell frame) the torque I(-Ω×ω - Ω̇).

The contact law is untouched: contacts see cell-frame velocities and spins, which give the same
relative surface velocity as the inertial ones (to first order in the overlap).

A :class:`Vibration` or :class:`Rotation` gives, per time, the 9 numbers the force kernel reads
(:meth:`table`): the uniform acceleration g_c(t) - a(t) [m s-2], Ω(t) [rad s-1] and Ω̇(t)
[rad s-2], all in the cell frame. This module is plain NumPy: the kernels only read the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import params

#: columns of a frame table: the uniform body acceleration, Ω, dΩ/dt (cell frame)
N_FRAME = 9
#: a rotation's reversal ramps Ω linearly over this fraction of its reversal period [1]
REVERSAL_RAMP = 0.05

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def unit_axis(axis) -> np.ndarray:
    """``"x"``, ``"y"``, ``"z"`` or a 3-vector -> (3,) unit vector; ValueError for a zero or
    non-finite vector."""
    if isinstance(axis, str):
        if axis not in _AXES:
            raise ValueError(f"axis {axis!r} is not one of x, y, z or a 3-vector")
        return np.array(_AXES[axis])
    a = np.asarray(axis, float).reshape(-1)
    n = float(np.linalg.norm(a)) if a.size == 3 else float("nan")
    if not (a.size == 3 and np.isfinite(n) and n > 0):
        raise ValueError(f"axis {axis!r} must be a non-zero finite 3-vector")
    return a / n


def _gravity(g):
    return np.array([0.0, 0.0, -params.GRAVITY]) if g is None else np.asarray(g, float).reshape(3)


@dataclass(frozen=True)
class Vibration:
    """Sinusoidal vibration of the cell along ``axis``: displacement A sin(2π f t + φ).

    amplitude [m], frequency [Hz], phase [rad]. The dimensionless peak acceleration is
    Γ = A (2π f)² / g (:attr:`gamma`; :meth:`from_gamma` builds one from Γ)."""

    axis: tuple
    amplitude: float
    frequency: float
    phase: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "axis", tuple(unit_axis(self.axis)))
        for name in ("amplitude", "frequency"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"vibration {name} = {v!r} must be finite and >= 0")
        if not math.isfinite(self.phase):
            raise ValueError(f"vibration phase = {self.phase!r} must be finite [rad]")

    @classmethod
    def from_gamma(cls, axis, gamma: float, frequency: float, phase: float = 0.0,
                   g: float = params.GRAVITY) -> "Vibration":
        """The vibration of peak acceleration Γ g at ``frequency`` [Hz]."""
        if not (math.isfinite(frequency) and frequency > 0):
            raise ValueError(f"vibration frequency = {frequency!r} Hz must be > 0 to set it by Γ")
        return cls(axis, gamma * g / (2 * math.pi * frequency) ** 2, frequency, phase)

    @property
    def gamma(self) -> float:
        """Peak acceleration over g [1]."""
        return self.amplitude * (2 * math.pi * self.frequency) ** 2 / params.GRAVITY

    @property
    def peak_velocity(self) -> float:
        """Peak speed of the cell [m s-1]."""
        return self.amplitude * 2 * math.pi * self.frequency

    def displacement(self, t) -> np.ndarray:
        """Cell displacement (n, 3) [m] at times ``t`` [s] (inertial frame)."""
        t = np.atleast_1d(np.asarray(t, float))
        w = 2 * math.pi * self.frequency
        return self.amplitude * np.sin(w * t + self.phase)[:, None] * np.asarray(self.axis)

    def table(self, t, g=None) -> np.ndarray:
        """(n, :data:`N_FRAME`) at times ``t`` [s]: g - a(t), Ω = 0, Ω̇ = 0."""
        t = np.atleast_1d(np.asarray(t, float))
        w = 2 * math.pi * self.frequency
        out = np.zeros((t.size, N_FRAME))
        # a(t) = -A w² sin(w t + φ) e, so g - a = g + A w² sin(w t + φ) e
        out[:, :3] = _gravity(g) + (self.amplitude * w * w) * np.sin(w * t + self.phase)[:, None] \
            * np.asarray(self.axis)
        return out


@dataclass(frozen=True)
class Rotation:
    """Rotation of the cell about ``axis`` through its centre at ``omega`` [rad s-1]; with
    ``reversal_period`` [s] the sense reverses every period (Ω ramps linearly between ±omega
    over :data:`REVERSAL_RAMP` of the period, so the Euler force stays finite)."""

    axis: tuple
    omega: float
    reversal_period: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "axis", tuple(unit_axis(self.axis)))
        if not math.isfinite(self.omega):
            raise ValueError(f"rotation omega = {self.omega!r} rad/s must be finite")
        p = self.reversal_period
        if p is not None and not (math.isfinite(p) and p > 0):
            raise ValueError(f"rotation reversal_period = {p!r} s must be > 0 (or absent)")

    def _sense(self, t):
        """s(t) in [-1, 1], ds/dt [s-1] and ∫₀ᵗ s [s]."""
        t = np.asarray(t, float)
        p = self.reversal_period
        if p is None:
            return np.ones_like(t), np.zeros_like(t), t.copy()
        r = REVERSAL_RAMP * p
        k = np.floor(t / p)
        u = t - k * p                       # time into the current period
        sign = np.where(k % 2 == 0, 1.0, -1.0)  # sense of the current period (before its ramp)
        ramp = u > p - r
        frac = np.where(ramp, (u - (p - r)) / r, 0.0)
        s = sign * (1.0 - 2.0 * frac)
        ds = np.where(ramp, -2.0 * sign / r, 0.0)
        # ∫ over one period with its end ramp: (p - r) + 0 = p - r, times the period's sign;
        # whole periods alternate in sign
        whole = np.where(k % 2 == 0, 0.0, 1.0) * (p - r)  # sum of +(p-r), -(p-r), ... over k periods
        within = np.where(ramp, (p - r) + r * (frac - frac * frac), u)
        return s, ds, whole + sign * within

    def angle(self, t) -> np.ndarray:
        """Rotation angle θ(t) [rad] of the cell since t = 0."""
        return self.omega * self._sense(t)[2]

    def table(self, t, g=None) -> np.ndarray:
        """(n, :data:`N_FRAME`) at times ``t`` [s]: gravity turned into the cell frame, Ω, Ω̇."""
        t = np.atleast_1d(np.asarray(t, float))
        s, ds, integral = self._sense(t)
        n = np.asarray(self.axis)
        theta = self.omega * integral
        g0 = _gravity(g)
        # g_c = Rᵀ(θ) g0: g0 rotated by -θ about n (Rodrigues)
        c, sn = np.cos(theta)[:, None], np.sin(theta)[:, None]
        out = np.zeros((t.size, N_FRAME))
        out[:, :3] = g0 * c - np.cross(n, g0) * sn + np.outer(1 - c[:, 0], n * (n @ g0))
        out[:, 3:6] = (self.omega * s)[:, None] * n
        out[:, 6:9] = (self.omega * ds)[:, None] * n
        return out
