"""Contact law: Hertz + Mindlin tangential spring with history + SJKR cohesion (docs/model.md §3).

This is what LIGGGHTS computes for ``pair_style gran model hertz tangential history cohesion
sjkr`` with its defaults (no force clamp, cohesion excluded from the Coulomb limit). The pair
kernel is a small ``inline="always"`` function; the driver that loops over the contacts lives in
:mod:`tpmsflow.dem.forces`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .. import params
from .constants import FLOAT
from ._sources import cache_ok

#: the digest of the sibling sources this module's kernel compiles in (listed in
#: ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`
#: (``python -m tpmsflow.kernel_sources --write`` records it; a test checks it)
SOURCES_DIGEST = "e700f7d98e1ca74f"
CACHE = cache_ok(__name__, SOURCES_DIGEST)

#: layout of a pair-coefficient row (see :func:`pair_coefficients`)
P_YSTAR, P_GSTAR, P_BETA, P_MU, P_KC, P_GN, P_GT = range(7)
N_PAIR_COEF = 7


@dataclass(frozen=True)
class Material:
    """Contact material of one particle kind; the defaults are the study's (:mod:`tpmsflow.params`).

    Parameters
    ----------
    young : Young's modulus [Pa], > 0
    poisson : Poisson ratio [1], in (-1, 0.5]
    restitution : coefficient of restitution e [1], in (0, 1]
    friction : sliding friction coefficient mu [1], >= 0
    cohesion : SJKR cohesion energy density k_c [J m-3], >= 0
    """

    young: float = params.YOUNG
    poisson: float = params.POISSON
    restitution: float = params.RESTITUTION
    friction: float = params.FRICTION
    cohesion: float = 0.0

    def __post_init__(self):
        checks = [
            ("young", self.young, self.young > 0, "> 0 Pa"),
            ("poisson", self.poisson, -1.0 < self.poisson <= 0.5, "in (-1, 0.5]"),
            ("restitution", self.restitution, 0.0 < self.restitution <= 1.0, "in (0, 1]"),
            ("friction", self.friction, self.friction >= 0, ">= 0"),
            ("cohesion", self.cohesion, self.cohesion >= 0, ">= 0 J m-3"),
        ]
        for name, value, ok, allowed in checks:
            if not (np.isfinite(value) and ok):
                raise ValueError(f"Material.{name} = {value!r} is out of range: must be {allowed}")


def damping_beta(e: float) -> float:
    """beta = ln e / sqrt(ln^2 e + pi^2) [1] (negative; 0 for e = 1)."""
    le = math.log(e)
    return le / math.sqrt(le * le + math.pi * math.pi)


def pair_coefficients(mi: Material, mj: Material) -> np.ndarray:
    """Coefficients of one pair type: [E*, G*, -2 sqrt(5/6) beta, mu, k_c, c_n, c_t].

    E* [Pa], G* [Pa], beta coefficient [1] (>= 0), mu [1], k_c [J m-3], and the damping
    prefactors c_n = -2 sqrt(5/6) beta sqrt(2 E*), c_t = -2 sqrt(5/6) beta sqrt(8 G*) [Pa^0.5],
    so that gamma_n = c_n sqrt(sqrt(R* delta) m*) needs one square root per contact for both. Restitution, friction
    and cohesion of a mixed pair are taken as the mean of the two kinds' values (identical
    kinds give the kind's value; LIGGGHTS takes per-pair values from its input deck).
    """
    ystar = 1.0 / ((1 - mi.poisson**2) / mi.young + (1 - mj.poisson**2) / mj.young)
    gstar = 1.0 / (2 * (2 - mi.poisson) * (1 + mi.poisson) / mi.young
                   + 2 * (2 - mj.poisson) * (1 + mj.poisson) / mj.young)
    e = 0.5 * (mi.restitution + mj.restitution)
    row = np.empty(N_PAIR_COEF, dtype=FLOAT)
    row[P_YSTAR] = ystar
    row[P_GSTAR] = gstar
    row[P_BETA] = -2.0 * math.sqrt(5.0 / 6.0) * damping_beta(e)
    row[P_MU] = 0.5 * (mi.friction + mj.friction)
    row[P_KC] = 0.5 * (mi.cohesion + mj.cohesion)
    row[P_GN] = row[P_BETA] * math.sqrt(2.0 * ystar)
    row[P_GT] = row[P_BETA] * math.sqrt(8.0 * gstar)
    return row


# The kernels of forces.py inline this function (and integrate.py's time loop calls them);
# Numba's on-disk cache keys them on their own file alone, which records a digest of this
# file (see tpmsflow.dem._sources): after editing it, run
# `python -m tpmsflow.kernel_sources --write` (a test fails until then).
@njit(inline="always", cache=CACHE)
def pair_force(dx, dy, dz, ri, rj, ms, vrx, vry, vrz, wix, wiy, wiz, wjx, wjy, wjz,
               hx, hy, hz, ystar, gstar, cn, ct, mu, kc, dt):
    """Force and torque on particle i from a contact with j, and the updated spring.

    ``d = x_i - x_j`` [m] with ``|d| < ri + rj`` (caller checks); ``ms`` effective mass [kg];
    ``vr = v_i - v_j`` [m s-1]; ``w_i``, ``w_j`` [rad s-1]; ``h`` the tangential spring [m]
    before this step. Each pair is evaluated once (half list); the caller adds the force to i
    and subtracts the same value from j, so Newton's third law holds bitwise. The expressions
    are also written symmetric in (i, j): evaluated from j's side, the force would be the
    exact negative.

    ``cn``, ``ct``: damping prefactors of :func:`pair_coefficients`.

    Returns (fx, fy, fz, qx, qy, qz, hx, hy, hz, delta, fn_total): force on i [N],
    q = n x F_t [N] (the torque on i is -(r_i - delta/2) q, on j -(r_j - delta/2) q [N m]),
    the spring after this step [m], overlap [m], signed normal force incl. cohesion [N].

    Written without branches (the Coulomb limit and the cohesion term are selects) so that
    the force kernel's loop over a batch of contacts compiles to SIMD code (see
    :func:`tpmsflow.dem.forces._batch_law`). Cost notes (50k dense bench, 1 thread,
    scalar code): one shared square root for both damping coefficients and a squared Coulomb
    test gave ~10 %.
    """
    r2 = dx * dx + dy * dy + dz * dz
    r = math.sqrt(r2)
    rinv = 1.0 / r
    nx = dx * rinv
    ny = dy * rinv
    nz = dz * rinv
    cut = ri + rj
    delta = cut - r
    rstar = ri * rj / cut
    sqrd = math.sqrt(rstar * delta)
    kn = (4.0 / 3.0) * ystar * sqrd
    kt = 8.0 * gstar * sqrd
    # gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*), S_n = 2 E* sqrt(R* delta); likewise gamma_t
    sqm = math.sqrt(sqrd * ms)
    gamman = cn * sqm
    gammat = ct * sqm
    # normal relative velocity (half-step velocities, as LAMMPS/LIGGGHTS)
    vn = vrx * nx + vry * ny + vrz * nz
    fn = kn * delta - gamman * vn  # Hertz + damping, may be attractive (no clamp)
    # relative tangential velocity at the contact point: lever arms c = R - delta/2
    ci = ri - 0.5 * delta
    cj = rj - 0.5 * delta
    sx = ci * wix + cj * wjx
    sy = ci * wiy + cj * wjy
    sz = ci * wiz + cj * wjz
    vtx = vrx - vn * nx + (ny * sz - nz * sy)
    vty = vry - vn * ny + (nz * sx - nx * sz)
    vtz = vrz - vn * nz + (nx * sy - ny * sx)
    # tangential spring: integrate, then project onto the tangent plane
    hx += vtx * dt
    hy += vty * dt
    hz += vtz * dt
    rsht = hx * nx + hy * ny + hz * nz
    hx -= rsht * nx
    hy -= rsht * ny
    hz -= rsht * nz
    shr2 = hx * hx + hy * hy + hz * hz
    ft_fric = mu * abs(fn)  # cohesion excluded from the limit (LIGGGHTS default)
    # |F_t,spring| = kt |h| > mu |F_n| (compared squared): sliding, the spring is scaled back
    # to the Coulomb limit and the tangential damping dropped (LIGGGHTS). The scale is
    # computed for every contact and selected (shr2 = 0 never slides, so its inf is never
    # taken)
    slide = kt * kt * shr2 > ft_fric * ft_fric
    scale = ft_fric / (kt * math.sqrt(shr2))
    s = scale if slide else 1.0
    gt = 0.0 if slide else gammat
    hx *= s
    hy *= s
    hz *= s
    ftx = -kt * hx - gt * vtx
    fty = -kt * hy - gt * vty
    ftz = -kt * hz - gt * vtz
    # SJKR cohesion: k_c times the exact lens area, written symmetric in (ri, rj); computed
    # for every contact (kc = 0 adds an exact 0)
    dr = ri - rj
    area = -0.25 * math.pi * (r - cut) * (r + cut) * (r2 - dr * dr) / r2
    fn -= kc * area
    fx = fn * nx + ftx
    fy = fn * ny + fty
    fz = fn * nz + ftz
    # torque on i is -c_i n x F_t, on j -c_j n x F_t: the caller applies the lever arms
    qx = ny * ftz - nz * fty
    qy = nz * ftx - nx * ftz
    qz = nx * fty - ny * ftx
    return fx, fy, fz, qx, qy, qz, hx, hy, hz, delta, fn


def lens_area(r, ri, rj):
    """Area [m2] of the circle where spheres of radii ri, rj [m] at distance r [m] intersect."""
    return -0.25 * np.pi * (r - ri - rj) * (r + ri - rj) * (r - ri + rj) * (r + ri + rj) / r**2


def hertz_energy(delta, rstar, ystar):
    """Elastic energy [J] stored in a Hertz contact of overlap delta [m]: (8/15) E* sqrt(R*) delta^2.5."""
    return (8.0 / 15.0) * ystar * np.sqrt(rstar) * np.asarray(delta) ** 2.5
