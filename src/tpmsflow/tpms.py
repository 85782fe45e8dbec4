"""TPMS unit cells (docs/model.md §4): the six surfaces, the frozen shell, and carving a packing.

Coordinates: the cube is centred at the origin, (x, y, z) in [-a, a]^3 with a = L/2, and the
surfaces are written in the reduced coordinates x̄ = π(x − a)/a (likewise ȳ, z̄), one full period
across the cube edge. Every surface is a function f(x̄, ȳ, z̄) whose zero set is the TPMS.

Shell rules (recorded in every carved cell as ``shell_rule``):

``level_set``
    The paper's rule, C3 <= f <= C2. The constants come from the paper's one-line procedure
    (its appendix): take an axis-parallel line that crosses f = 0 at right angles (∇f along the
    line), walk t/2 from the crossing each way, and read f there: C2 = f(p + t/2 ê),
    C3 = f(p − t/2 ê), with ê oriented along +∇f. :func:`perpendicular_crossings` finds every such
    crossing numerically; of these the one with the smallest |∇f| is used -- the place where the
    level-set shell is widest, which for Schwarz-P and Gyroid is the paper's line and reproduces
    its sin(nπd/(2a)) and √2 sin(nπd/(2a)) exactly (a test). A level set is not a shell of constant
    thickness where |∇f| varies: elsewhere the shell is thinner than t (measured, see :func:`carve`).
``distance``
    |s| <= t/2 with s the signed Euclidean distance to f = 0 (:func:`signed_distance`), so the
    shell is t thick everywhere. The study writes this rule (docs/model.md §4.3) as |f|/|∇f| <= t/2, the first-order
    distance (the first Newton step of the same root search); at t = 4 d that is not within the
    1 % the shell-thickness test asks for where the surface curves within t/2 (measured: shell
    particles up to 1.05 (Schwarz-P) – 1.32 (F-RD) t/2 from the surface and non-shell ones as
    near as 0.83 – 0.55 t/2 at L = 20 d; 1.02 – 1.10 and 0.97 – 0.90 at L = 100 d), so it is
    available as ``distance_method="first_order"`` and not the default.

Sides: ``negative`` keeps the powder where f is below the shell (f < C3, or f < 0 beyond t/2),
``positive`` where it is above. The default is ``negative`` for every surface; for Schwarz-P that
is the central chamber (f = −3 at the cube centre) which opens onto the six face centres.
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
import xarray as xr

from . import params

#: the closed set of geometry names (docs/interfaces.md)
GEOMETRIES = ("schwarz_p", "gyroid", "diamond", "iwp", "frd", "i2y")
#: shell classification rules
SHELL_RULES = ("level_set", "distance")
#: default shell rule (the paper's)
DEFAULT_RULE = "level_set"
#: which side of the shell holds the powder
SIDES = ("negative", "positive")
#: default powder side (Schwarz-P: the central chamber)
DEFAULT_SIDE = "negative"

#: kind codes of a carved cell (docs/interfaces.md): the file's convention, defined here where the
#: cells are carved; ``discharge.make_simulation`` maps them to the engine's own kinds
#: (``tpmsflow.dem.FREE``, ``FROZEN``), which are defined apart and may differ
POWDER = 0
SHELL = 1


# --------------------------------------------------------------------------------------------
# the six surfaces, in reduced coordinates
# --------------------------------------------------------------------------------------------

def _check_geometry(geometry: str) -> str:
    if geometry not in GEOMETRIES:
        raise ValueError(f"unknown geometry {geometry!r}; allowed: {', '.join(GEOMETRIES)}")
    return geometry


def surface(geometry: str, xb, yb, zb) -> np.ndarray:
    """f(x̄, ȳ, z̄) of ``geometry`` (docs/model.md §4.2), vectorised over arrays.

    Parameters
    ----------
    geometry : one of :data:`GEOMETRIES`
    xb, yb, zb : reduced coordinates x̄ = π(x − a)/a ... [rad]

    Returns
    -------
    f [1], broadcast over the inputs.
    """
    _check_geometry(geometry)
    x, y, z = np.asarray(xb, float), np.asarray(yb, float), np.asarray(zb, float)
    cx, cy, cz = np.cos(x), np.cos(y), np.cos(z)
    sx, sy, sz = np.sin(x), np.sin(y), np.sin(z)
    if geometry == "schwarz_p":
        return cx + cy + cz
    if geometry == "gyroid":
        return sx * cy + sz * cx + sy * cz
    if geometry == "diamond":
        return cx * cy * cz - sx * sy * sz
    c2x, c2y, c2z = np.cos(2 * x), np.cos(2 * y), np.cos(2 * z)
    if geometry == "iwp":
        return 2.0 * (cx * cy + cz * cx + cy * cz) - (c2x + c2y + c2z)
    if geometry == "frd":
        return 4.0 * cx * cy * cz - (c2x * c2y + c2z * c2x + c2y * c2z)
    # i2y
    s2x, s2y, s2z = np.sin(2 * x), np.sin(2 * y), np.sin(2 * z)
    return (-2.0 * (s2x * cy * sz + s2z * cx * sy + s2y * cz * sx)
            + (c2x * c2y + c2z * c2x + c2y * c2z))


def surface_gradient(geometry: str, xb, yb, zb) -> np.ndarray:
    """Analytic gradient (∂f/∂x̄, ∂f/∂ȳ, ∂f/∂z̄) [1 rad-1], stacked on a new last axis of length 3."""
    _check_geometry(geometry)
    x, y, z = np.asarray(xb, float), np.asarray(yb, float), np.asarray(zb, float)
    cx, cy, cz = np.cos(x), np.cos(y), np.cos(z)
    sx, sy, sz = np.sin(x), np.sin(y), np.sin(z)
    if geometry == "schwarz_p":
        gx, gy, gz = -sx, -sy, -sz
    elif geometry == "gyroid":
        gx = cx * cy - sz * sx
        gy = -sx * sy + cy * cz
        gz = cz * cx - sy * sz
    elif geometry == "diamond":
        gx = -sx * cy * cz - cx * sy * sz
        gy = -cx * sy * cz - sx * cy * sz
        gz = -cx * cy * sz - sx * sy * cz
    else:
        s2x, s2y, s2z = np.sin(2 * x), np.sin(2 * y), np.sin(2 * z)
        c2x, c2y, c2z = np.cos(2 * x), np.cos(2 * y), np.cos(2 * z)
        if geometry == "iwp":
            gx = -2.0 * sx * (cy + cz) + 2.0 * s2x
            gy = -2.0 * sy * (cz + cx) + 2.0 * s2y
            gz = -2.0 * sz * (cx + cy) + 2.0 * s2z
        elif geometry == "frd":
            gx = -4.0 * sx * cy * cz + 2.0 * s2x * (c2y + c2z)
            gy = -4.0 * cx * sy * cz + 2.0 * s2y * (c2z + c2x)
            gz = -4.0 * cx * cy * sz + 2.0 * s2z * (c2x + c2y)
        else:  # i2y
            gx = (-2.0 * (2.0 * c2x * cy * sz - s2z * sx * sy + s2y * cz * cx)
                  - 2.0 * s2x * (c2y + c2z))
            gy = (-2.0 * (-s2x * sy * sz + s2z * cx * cy + 2.0 * c2y * cz * sx)
                  - 2.0 * s2y * (c2x + c2z))
            gz = (-2.0 * (s2x * cy * cz + 2.0 * c2z * cx * sy - s2y * sz * sx)
                  - 2.0 * s2z * (c2x + c2y))
    return np.stack(np.broadcast_arrays(gx, gy, gz), axis=-1)


# --------------------------------------------------------------------------------------------
# physical coordinates
# --------------------------------------------------------------------------------------------

def _check_L(L: float) -> float:
    L = float(L)
    if not (L > 0.0 and math.isfinite(L)):
        raise ValueError(f"cube edge L = {L!r} m; allowed: a finite value > 0 m")
    return L


def reduced(xyz, L: float) -> np.ndarray:
    """Reduced coordinates x̄ = π(x − a)/a [rad] of points ``xyz`` (..., 3) [m] in a cube of edge ``L`` [m]."""
    a = 0.5 * _check_L(L)
    return np.pi * (np.asarray(xyz, float) - a) / a


def evaluate(geometry: str, xyz, L: float) -> tuple[np.ndarray, np.ndarray]:
    """f [1] and its gradient in physical units ∇f [m-1] (shape (..., 3)) at points ``xyz`` [m].

    Parameters
    ----------
    geometry : one of :data:`GEOMETRIES`
    xyz : points (..., 3) [m], cube centred at the origin
    L : cube edge [m]
    """
    a = 0.5 * _check_L(L)
    r = reduced(xyz, L)
    f = surface(geometry, r[..., 0], r[..., 1], r[..., 2])
    g = surface_gradient(geometry, r[..., 0], r[..., 1], r[..., 2]) * (np.pi / a)
    return f, g


def first_order_distance(geometry: str, xyz, L: float) -> np.ndarray:
    """f / |∇f| [m] with ∇f in physical units: the first-order signed distance (the ``distance`` rule)."""
    f, g = evaluate(geometry, xyz, L)
    gn = np.sqrt(np.einsum("...i,...i->...", g, g))
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(gn > 0.0, f / gn, np.where(f > 0, np.inf, -np.inf))
    return out


def _project(geometry, q, n_newton):
    """Newton root search along the gradient from reduced points q onto f = 0."""
    for _ in range(n_newton):
        f = surface(geometry, q[:, 0], q[:, 1], q[:, 2])
        g = surface_gradient(geometry, q[:, 0], q[:, 1], q[:, 2])
        g2 = np.einsum("ij,ij->i", g, g)
        step = np.where(g2 > 1e-12, f / np.maximum(g2, 1e-12), 0.0)
        q = q - step[:, None] * g
    return q


@functools.lru_cache(maxsize=None)
def _surface_samples(geometry: str, n: int = 48):
    """Points on f = 0 over one period [−π, π)³ (reduced units): grid points within one grid
    step of the surface, projected onto it by Newton steps along the gradient."""
    h = 2.0 * np.pi / n
    c = (np.arange(n) + 0.5) * h - np.pi
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    f = surface(geometry, X, Y, Z)
    g = surface_gradient(geometry, X, Y, Z)
    gn = np.sqrt(np.einsum("...i,...i->...", g, g))
    near = np.abs(f) < h * gn
    q = np.stack([X[near], Y[near], Z[near]], axis=1)
    q = _project(geometry, q, 6)
    ok = np.abs(surface(geometry, q[:, 0], q[:, 1], q[:, 2])) < 1e-10
    q = np.mod(q[ok], 2.0 * np.pi)  # into [0, 2π) for a periodic KD-tree
    q[q >= 2.0 * np.pi] = 0.0  # mod may round up to the period itself
    from scipy.spatial import cKDTree

    return cKDTree(q, boxsize=2.0 * np.pi), q, h


def _closest_point(geometry, p, q, n_iter):
    """Refine surface points q (reduced) towards a closest point of f = 0 to p.

    Projected descent on |p − q|²: step along the tangential part of p − q (step 1 is the
    classic alternating projection: foot of p on the tangent plane, then Newton steps along the
    gradient back onto f = 0), accepted only if it brings q closer and then grown by 1.5 (up to
    16: over-relaxation, 200k points in 30 → ~10 sweeps), halved otherwise. Monotone, so it cannot
    wander off where the surface curves towards p faster than 1/|p − q|."""
    q = q.copy()
    d2 = np.einsum("ij,ij->i", p - q, p - q)
    step = np.ones(len(p))
    active = np.arange(len(p))
    for _ in range(n_iter):
        qa, pa = q[active], p[active]
        g = surface_gradient(geometry, qa[:, 0], qa[:, 1], qa[:, 2])
        gn = np.sqrt(np.einsum("ij,ij->i", g, g))
        nrm = g / np.maximum(gn, 1e-300)[:, None]
        r = pa - qa
        tang = r - np.einsum("ij,ij->i", r, nrm)[:, None] * nrm
        qc = _project(geometry, qa + step[active, None] * tang, 3)
        fc = surface(geometry, qc[:, 0], qc[:, 1], qc[:, 2])
        d2c = np.einsum("ij,ij->i", pa - qc, pa - qc)
        better = (d2c < d2[active]) & (np.abs(fc) < 1e-12)
        ib = active[better]
        moved = np.zeros(len(active))
        moved[better] = np.max(np.abs(qc[better] - qa[better]), axis=1)
        q[ib] = qc[better]
        d2[ib] = d2c[better]
        step[ib] = np.minimum(16.0, 1.5 * step[ib])  # over-relax: the residual shrinks by ~Dκ per unit step
        step[active[~better]] *= 0.5
        tn = np.sqrt(np.einsum("ij,ij->i", tang, tang)) * step[active]
        # done: tangential residual below 1e-8 rad + 1e-5 |p − q| (distance error ~ residual²/|p − q|)
        active = active[(tn > 1e-8 + 1e-5 * np.sqrt(d2[active])) & ((moved > 1e-12) | ~better)]
        if not active.size:
            break
    return q


def signed_distance(geometry: str, xyz, L: float, *, n_iter: int = 30, k: int = 8) -> np.ndarray:
    """Signed Euclidean distance [m] from ``xyz`` to f = 0 (periodic surface), positive where f > 0.

    Points sampled on the surface (one period on a 48³ grid, projected onto f = 0: ~2·10⁴ points
    in a periodic KD-tree) give starting points; each is refined to the closest point by
    alternating projections: the foot of p on the tangent plane at q, then a Newton root search
    along the gradient back onto f = 0 (:func:`first_order_distance` is that search's first step).
    Besides the nearest sample, any of the ``k`` nearest that lies on another part of the
    surface (more than two grid steps from the nearest) and could still be closer is refined
    too, and the smallest distance is kept; a refined point is used only where it is on the
    surface and no farther than its sample. The result is exact (1e-9 a) near the surface,
    where the shell is decided, and within one grid step (L/48) of the truth deep in a chamber.

    Parameters
    ----------
    geometry : one of :data:`GEOMETRIES`
    xyz : points (..., 3) [m]
    L : cube edge [m]
    n_iter : closest-point iterations [1]
    k : samples considered per point [1]
    """
    L = _check_L(L)
    a = 0.5 * L
    pts = np.asarray(xyz, float)
    shape = pts.shape[:-1]
    p = np.pi * (pts.reshape(-1, 3) - a) / a  # reduced
    tree, samples, h = _surface_samples(geometry)
    two_pi = 2.0 * np.pi
    p0 = np.mod(p, two_pi)
    p0[p0 >= two_pi] = 0.0
    kk = max(1, min(int(k), len(samples)))
    dk, ik = tree.query(p0, k=kk)
    dk = dk.reshape(len(p), kk)
    ik = ik.reshape(len(p), kk)

    def image(row, col):
        """Sample ik[row, col] as the periodic image nearest p[row] (reduced coordinates)."""
        s = samples[ik[row, col]]
        return p[row] + (s - p0[row]) - two_pi * np.round((s - p0[row]) / two_pi)

    rows = np.arange(len(p))
    q = _closest_point(geometry, p, image(rows, np.zeros(len(p), int)), n_iter)
    fq = surface(geometry, q[:, 0], q[:, 1], q[:, 2])
    dq = np.sqrt(np.einsum("ij,ij->i", p - q, p - q))
    dist = np.where((np.abs(fq) < 1e-9) & (dq <= dk[:, 0] + 1e-12), dq, dk[:, 0])
    # other candidates: samples of another part of the surface within reach of the current best
    s0 = image(rows, np.zeros(len(p), int))
    for col in range(1, kk):
        sc = image(rows, np.full(len(p), col))
        far = np.sqrt(np.einsum("ij,ij->i", sc - s0, sc - s0)) > 2.0 * h
        cand = np.flatnonzero(far & (dk[:, col] < dist + h))
        if not cand.size:
            continue
        qc = _closest_point(geometry, p[cand], sc[cand], n_iter)
        fc = surface(geometry, qc[:, 0], qc[:, 1], qc[:, 2])
        dc = np.sqrt(np.einsum("ij,ij->i", p[cand] - qc, p[cand] - qc))
        dc = np.where((np.abs(fc) < 1e-9) & (dc <= dk[cand, col] + 1e-12), dc, dk[cand, col])
        dist[cand] = np.minimum(dist[cand], dc)
    fp = surface(geometry, p[:, 0], p[:, 1], p[:, 2])
    return (np.sign(fp) * dist * (a / np.pi)).reshape(shape)


# --------------------------------------------------------------------------------------------
# the paper's level-set constants, found numerically
# --------------------------------------------------------------------------------------------

def _check_thickness(thickness: float, L: float) -> float:
    t = float(thickness)
    if not (0.0 < t < L):
        raise ValueError(f"shell thickness = {t!r} m; allowed: 0 < thickness < L = {L!r} m (the cell edge)")
    return t


def paper_constants(geometry: str, L: float, thickness: float) -> tuple[float, float]:
    """The paper's closed forms (C2, C3) [1], Schwarz-P and Gyroid only, sign as C3 <= 0 <= C2.

    Schwarz-P: C2 = −C3 = sin(π t/(2a)); Gyroid: C2 = −C3 = √2 sin(π t/(2a)); t = n d [m], a = L/2 [m].
    """
    L = _check_L(L)
    t = _check_thickness(thickness, L)
    a = 0.5 * L
    c = math.sin(math.pi * t / (2.0 * a))
    if geometry == "schwarz_p":
        return c, -c
    if geometry == "gyroid":
        return math.sqrt(2.0) * c, -math.sqrt(2.0) * c
    _check_geometry(geometry)
    raise ValueError(f"the paper gives closed-form constants for geometry in (schwarz_p, gyroid), not {geometry!r}")


def _perp_residual(geometry, p, axis):
    g = surface_gradient(geometry, p[0], p[1], p[2])
    others = [k for k in range(3) if k != axis]
    return np.array([g[others[0]], g[others[1]], surface(geometry, p[0], p[1], p[2])])


@functools.lru_cache(maxsize=None)
def perpendicular_crossings(geometry: str) -> tuple[tuple[float, float, float, int, float], ...]:
    """Every point of f = 0 in one period where ∇f is parallel to a coordinate axis.

    Found by multistart root finding (scipy ``hybr``) of (∂f/∂ū, ∂f/∂v̄, f) = 0 for each axis,
    from a fixed 6×6×6 grid of starts, deduplicated modulo 2π. These are the axis-parallel lines
    along which the paper's one-line procedure measures the shell thickness.

    Returns
    -------
    tuple of (x̄, ȳ, z̄ [rad], axis [0, 1, 2], |∂f/∂axis| [1 rad-1]) sorted by |∇f| then position.
    """
    from scipy.optimize import root

    _check_geometry(geometry)
    starts = (np.arange(6) + 0.37) * (2.0 * np.pi / 6.0) - np.pi
    found = {}
    for axis in range(3):
        for sx in starts:
            for sy in starts:
                for sz in starts:
                    sol = root(lambda p: _perp_residual(geometry, p, axis), np.array([sx, sy, sz]),
                               method="hybr", options={"xtol": 1e-13})
                    if not sol.success:
                        continue
                    res = _perp_residual(geometry, sol.x, axis)
                    if np.max(np.abs(res)) > 1e-10:
                        continue
                    p = np.mod(sol.x + np.pi, 2.0 * np.pi) - np.pi
                    p = np.where(np.abs(p - np.pi) < 1e-7, -np.pi, p)  # +π and −π are the same line
                    key = (axis,) + tuple(np.round(p, 6))
                    if key not in found:
                        gk = surface_gradient(geometry, *p)[axis]
                        found[key] = (float(p[0]), float(p[1]), float(p[2]), axis, float(abs(gk)))
    return tuple(sorted(found.values(), key=lambda c: (round(c[4], 8), c[3], c[0], c[1], c[2])))


def _line_constants(geometry, crossing, L, t, n=2001):
    """(C2, C3, clamped2, clamped3) read t/2 either side of one crossing along its axis.

    If f has an extremum along the line closer than t/2 (the channel on that side is thinner than
    the half shell there), the walk stops at the extremum and the flag for that side is set.
    """
    a = 0.5 * L
    x, y, z, axis, _ = crossing
    p = np.array([x, y, z])
    e = np.zeros(3)
    e[axis] = 1.0
    if surface_gradient(geometry, *p)[axis] < 0.0:
        e = -e  # orient along +∇f so that C2 >= 0 >= C3
    half = np.pi * (0.5 * t) / a  # t/2 in reduced units
    out = []
    for sgn in (1.0, -1.0):
        s = np.linspace(0.0, sgn * half, n)
        q = p[None, :] + s[:, None] * e[None, :]
        prof = sgn * surface(geometry, q[:, 0], q[:, 1], q[:, 2])  # increasing away from 0
        turn = np.flatnonzero(np.diff(prof) <= 0.0)
        if turn.size:
            out.append((sgn * float(np.max(prof[: turn[0] + 1])), True))
        else:
            out.append((sgn * float(prof[-1]), False))
    return out[0][0], out[1][0], out[0][1], out[1][1]


def level_set_constants(geometry: str, L: float, thickness: float, *, return_all: bool = False):
    """(C2, C3) [1] of the ``level_set`` rule for a shell of ``thickness`` [m] in a cube of edge ``L`` [m].

    The paper's one-line procedure, done numerically for every surface: among the axis-parallel
    lines that cross f = 0 at right angles (:func:`perpendicular_crossings`), take those with the
    smallest |∇f| (the widest point of the level-set shell -- the paper's line for Schwarz-P and
    Gyroid), and read f at t/2 either side along the line: C2 = f(p + t/2 ê) >= 0 >= C3 = f(p − t/2 ê).
    For Schwarz-P this gives sin(π t/(2a)), for Gyroid √2 sin(π t/(2a)), as in the paper.

    Parameters
    ----------
    geometry : one of :data:`GEOMETRIES`
    L : cube edge [m]
    thickness : shell thickness t [m], 0 < t < L
    return_all : also return every candidate line as a list of dicts (crossing, |∇f|, C2, C3)

    Where f turns along the line before t/2 (the channel on that side is narrower than t/2 there:
    F-RD and I2-Y, positive side, at L < 24 d for t = 4 d), the walk stops at the extremum of f, so
    that side of the shell takes the whole channel along the line; a ``UserWarning`` says so.
    """
    L = _check_L(L)
    t = _check_thickness(thickness, L)
    cands = perpendicular_crossings(geometry)
    if not cands:
        raise RuntimeError(f"no perpendicular crossing of f = 0 found for {geometry!r}")
    gmin = cands[0][4]
    chosen = [c for c in cands if abs(c[4] - gmin) < 1e-7 * max(1.0, gmin)]
    vals = [_line_constants(geometry, c, L, t) for c in chosen]
    c2s = np.array([v[0] for v in vals])
    c3s = np.array([v[1] for v in vals])
    # lines of equal |∇f| are images of each other under the surface's symmetries; if not, take
    # the one with the narrowest range of f (the thinnest shell)
    k = int(np.argmin(c2s - c3s)) if (np.ptp(c2s) > 1e-9 or np.ptp(c3s) > 1e-9) else 0
    C2, C3, clamped2, clamped3 = vals[k]
    if clamped2 or clamped3:
        warnings.warn(
            f"{geometry}: at L = {L:.4g} m the channel on the {'positive' if clamped2 else 'negative'} "
            f"side of the level-set line is thinner than t/2 = {0.5 * t:.4g} m; the constant is taken "
            f"at the extremum of f along the line (C2 = {C2:.6g}, C3 = {C3:.6g})", stacklevel=2)
    if not return_all:
        return C2, C3
    allc = []
    for c in cands:
        c2, c3, k2, k3 = _line_constants(geometry, c, L, t)
        allc.append({"crossing": c[:3], "axis": c[3], "grad": c[4], "C2": c2, "C3": c3,
                     "clamped": (k2, k3)})
    return (C2, C3), allc


# --------------------------------------------------------------------------------------------
# classification and carving
# --------------------------------------------------------------------------------------------

#: how the ``distance`` rule measures the distance to the surface
DISTANCE_METHODS = ("euclidean", "first_order")


def _check_choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}; allowed: {', '.join(allowed)}")
    return value


def classify(geometry: str, xyz, L: float, rule: str = DEFAULT_RULE, thickness: float | None = None,
             side: str = DEFAULT_SIDE, d: float = params.D_PARTICLE, *,
             distance_method: str = "euclidean", distance=None) -> tuple[np.ndarray, dict]:
    """Label points: 1 shell, 0 powder (on ``side``), −1 deleted (the other side).

    Parameters
    ----------
    geometry : one of :data:`GEOMETRIES`
    xyz : points (n, 3) [m]
    L : cube edge [m]
    rule : ``level_set`` (C3 <= f <= C2) or ``distance`` (distance to f = 0 <= t/2)
    thickness : shell thickness t [m], 0 < t < L; default 4 d
    side : ``negative`` or ``positive``, the side whose particles are kept as powder
    d : particle diameter [m], for the default thickness
    distance_method : for ``distance``: ``euclidean`` (default, :func:`signed_distance`, a shell
        exactly t thick) or ``first_order`` (the study's |f|/|∇f| <= t/2, :func:`first_order_distance`;
        off by up to 5 % (Schwarz-P) to 45 % (F-RD, I2-Y) of t/2 at L = 20 d, where the surface
        curves within t/2, and 2–10 % at L = 100 d: see the module docstring)
    distance : precomputed :func:`signed_distance` at ``xyz`` [m] (saves the search)

    Returns
    -------
    label (n,) int8, and a dict with ``f``, ``thickness`` [m], ``C2``, ``C3`` (level_set) or
    ``distance`` [m] (distance rule).
    """
    _check_geometry(geometry)
    L = _check_L(L)
    _check_choice("shell rule", rule, SHELL_RULES)
    _check_choice("side", side, SIDES)
    _check_choice("distance method", distance_method, DISTANCE_METHODS)
    t = _check_thickness(params.SHELL_OVER_D * d if thickness is None else thickness, L)
    xyz = np.asarray(xyz, float).reshape(-1, 3)
    f, _ = evaluate(geometry, xyz, L)
    info = {"f": f, "thickness": t}
    if rule == "level_set":
        C2, C3 = level_set_constants(geometry, L, t)
        info.update(C2=C2, C3=C3)
        shell = (f >= C3) & (f <= C2)
        below, above = f < C3, f > C2
    else:
        if distance_method == "first_order":
            s = first_order_distance(geometry, xyz, L)
        else:
            s = signed_distance(geometry, xyz, L) if distance is None else np.asarray(distance, float)
        info["distance"] = s
        shell = np.abs(s) <= 0.5 * t
        below, above = (~shell) & (f < 0), (~shell) & (f > 0)
    keep = below if side == "negative" else above
    label = np.full(len(f), -1, np.int8)
    label[keep] = POWDER
    label[shell] = SHELL
    return label, info


def volume_fractions(geometry: str, L: float, rule: str = DEFAULT_RULE, thickness: float | None = None,
                     d: float = params.D_PARTICLE, *, distance_method: str = "euclidean",
                     n: int = 40) -> dict:
    """Fractions [1] of the cube volume with f < 0, f > 0, in the shell, and below / above it.

    Midpoint rule on an n³ grid over the cube (n = 40: error ~2e-3 on the shell fraction).
    """
    L = _check_L(L)
    a = 0.5 * L
    c = (np.arange(n) + 0.5) / n * L - a
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    lab, info = classify(geometry, pts, L, rule, thickness, "negative", d, distance_method=distance_method)
    f = info["f"]
    shell = lab == SHELL
    return {
        "fraction_negative": float(np.mean(f < 0)),
        "fraction_positive": float(np.mean(f > 0)),
        "fraction_shell": float(np.mean(shell)),
        "fraction_below_shell": float(np.mean(lab == POWDER)),
        "fraction_above_shell": float(np.mean((~shell) & (f > 0))),
    }


#: per-variable (units, long_name) of the carved cell
CARVED_METADATA = {
    "axis": ("1", "Cartesian axis"),
    "position": ("m", "particle centre position"),
    "radius": ("m", "particle radius"),
    "kind": ("1", "particle kind: 0 powder (free), 1 shell (frozen)"),
    "surface_distance": ("m", "signed Euclidean distance of the particle centre to the TPMS f = 0, positive where f > 0"),
    "f_value": ("1", "TPMS function f at the particle centre"),
    "shell_distance_bin": ("m", "centre of the signed surface-distance bin of shell particles"),
    "shell_distance_bin_bounds": ("m", "edges of the signed surface-distance bin of shell particles"),
    "shell_distance_hist": ("1", "number of shell particles per signed surface-distance bin"),
    "powder_distance_bin": ("m", "centre of the unsigned surface-distance bin of powder particles"),
    "powder_distance_bin_bounds": ("m", "edges of the unsigned surface-distance bin of powder particles"),
    "powder_distance_hist": ("1", "number of powder particles per unsigned surface-distance bin (last bin: beyond)"),
}


def carve(packing_ds: xr.Dataset, geometry: str, rule: str = DEFAULT_RULE, thickness: float | None = None,
          side: str = DEFAULT_SIDE, *, distance_method: str = "euclidean", n_bins: int = 48) -> xr.Dataset:
    """Carve a TPMS cell out of a packing: the shell (kind 1) and the powder on ``side`` (kind 0).

    Parameters
    ----------
    packing_ds : a packing (docs/interfaces.md, :func:`tpmsflow.packing.make_packing`): ``position``
        (particle, axis) [m], ``radius`` [m], attrs ``L`` [m], ``d`` [m], ``seed``
    geometry : one of :data:`GEOMETRIES`
    rule : ``level_set`` (the paper's) or ``distance`` (ours)
    thickness : shell thickness t [m], 0 < t < L; default 4 d
    side : ``negative`` (default; Schwarz-P's central chamber) or ``positive``
    distance_method : ``euclidean`` (default) or ``first_order``, see :func:`classify`
    n_bins : bins of each surface-distance histogram [1]

    Returns
    -------
    Dataset with the kept particles (shell first, then powder, each in packing order):
    ``position``, ``radius``, ``kind``, ``surface_distance`` (:func:`signed_distance`), ``f_value``;
    the measured distribution of shell distances (``shell_distance_hist`` over [−0.75 t, 0.75 t])
    and of powder distances (``powder_distance_hist`` over [0, 1.5 t]); attrs per
    docs/interfaces.md (``C2``/``C3`` for level_set only; lengths in m) plus
    ``max_shell_surface_distance`` and quantiles of the shell distances [m], the cube volume
    fractions on each side and in the shell, and the deleted count.
    """
    _check_geometry(geometry)
    L = float(packing_ds.attrs["L"])
    d = float(packing_ds.attrs["d"])
    t = _check_thickness(params.SHELL_OVER_D * d if thickness is None else thickness, L)
    pos = np.asarray(packing_ds["position"].values, float)
    rad = np.asarray(packing_ds["radius"].values, float)
    dist_all = signed_distance(geometry, pos, L)
    label, info = classify(geometry, pos, L, rule, t, side, d, distance_method=distance_method,
                           distance=dist_all)
    f = info["f"]
    shell_idx = np.flatnonzero(label == SHELL)
    powder_idx = np.flatnonzero(label == POWDER)
    keep = np.concatenate([shell_idx, powder_idx])
    kind = np.concatenate([np.full(len(shell_idx), SHELL, np.int8), np.full(len(powder_idx), POWDER, np.int8)])
    dist = dist_all[keep]
    d_shell = dist_all[shell_idx]
    d_powder = np.abs(dist_all[powder_idx])

    edges = np.linspace(-0.75 * t, 0.75 * t, n_bins + 1)
    h_shell, _ = np.histogram(np.clip(d_shell, edges[0], edges[-1]), edges)
    pedges = np.linspace(0.0, 1.5 * t, n_bins + 1)
    h_powder, _ = np.histogram(np.clip(d_powder, pedges[0], pedges[-1]), pedges)

    def _stat(fn, x):
        return float(fn(x)) if len(x) else float("nan")

    fr = volume_fractions(geometry, L, rule, t, d, distance_method=distance_method)
    attrs = {
        "geometry": geometry,
        "shell_rule": rule,
        "distance_method": distance_method if rule == "distance" else "n/a",
        "shell_thickness": t,
        "side": side,
        "n_powder": int(len(powder_idx)),
        "n_shell": int(len(shell_idx)),
        "n_deleted": int(np.sum(label < 0)),
        "seed": int(packing_ds.attrs.get("seed", -1)),
        "L": L,
        "d": d,
        "fraction_negative": fr["fraction_negative"],
        "fraction_positive": fr["fraction_positive"],
        "fraction_shell": fr["fraction_shell"],
        "fraction_below_shell": fr["fraction_below_shell"],
        "fraction_above_shell": fr["fraction_above_shell"],
        "particle_fraction_negative": float(np.mean(f < 0)) if len(f) else float("nan"),
        "min_powder_surface_distance": _stat(np.min, d_powder),
        "max_shell_surface_distance": _stat(np.max, np.abs(d_shell)),
        "shell_distance_mean": _stat(np.mean, d_shell),
        "shell_distance_std": _stat(np.std, d_shell),
        "shell_distance_p01": _stat(lambda x: np.quantile(x, 0.01), d_shell),
        "shell_distance_p99": _stat(lambda x: np.quantile(x, 0.99), d_shell),
    }
    if rule == "level_set":
        attrs["C2"] = float(info["C2"])
        attrs["C3"] = float(info["C3"])
    for k in ("phi_measured", "phi_target", "max_overlap_over_d"):
        if k in packing_ds.attrs:
            attrs[f"packing_{k}"] = packing_ds.attrs[k]
    from .io import provenance_attrs

    attrs = provenance_attrs(f"tpmsflow carved cell: {geometry}, {rule} shell, {side} side", **attrs)
    axis = packing_ds["axis"].values if "axis" in packing_ds.coords else np.array(["x", "y", "z"])
    out = xr.Dataset(
        {
            "position": (("particle", "axis"), pos[keep]),
            "radius": (("particle",), rad[keep]),
            "kind": (("particle",), kind),
            "surface_distance": (("particle",), dist),
            "f_value": (("particle",), f[keep]),
            "shell_distance_hist": (("shell_distance_bin",), h_shell.astype(np.int64)),
            "shell_distance_bin_bounds": (("shell_distance_bin", "bounds"), np.stack([edges[:-1], edges[1:]], 1)),
            "powder_distance_hist": (("powder_distance_bin",), h_powder.astype(np.int64)),
            "powder_distance_bin_bounds": (("powder_distance_bin", "bounds"), np.stack([pedges[:-1], pedges[1:]], 1)),
        },
        coords={
            "axis": ("axis", axis),
            "shell_distance_bin": ("shell_distance_bin", 0.5 * (edges[1:] + edges[:-1])),
            "powder_distance_bin": ("powder_distance_bin", 0.5 * (pedges[1:] + pedges[:-1])),
        },
        attrs=attrs,
    )
    for name in out.variables:
        u, ln = CARVED_METADATA[str(name)]
        out[name].attrs.update(units=u, long_name=ln)
    out["shell_distance_bin"].attrs["bounds"] = "shell_distance_bin_bounds"
    out["powder_distance_bin"].attrs["bounds"] = "powder_distance_bin_bounds"
    return out


def save_carved(ds: xr.Dataset, path):
    """Write a carved cell atomically (:func:`tpmsflow.io.write_netcdf`); returns the path."""
    from .io import write_netcdf

    return write_netcdf(ds, path)
