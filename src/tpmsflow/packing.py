"""Random packings of monodisperse spheres at solid fraction φ (docs/model.md §2, §4.4), shared by every run.

Protocol (:func:`make_packing`):

1. N = round(φ L³ / (π d³/6)) centres drawn uniformly in a periodic box of edge L
   (``numpy.random.default_rng(seed)``), all with the final diameter d, so the solid fraction of
   the box is φ exactly (to 1/N) from the start.
2. The overlaps are relaxed away by minimising the harmonic soft-sphere energy
   E = Σ_pairs ½ k (d − r)² with FIRE (Bitzek et al. 2006, the semi-implicit Euler variant of
   Guénolé et al. 2020) until the largest overlap is below ``overlap_tol`` d. Below jamming
   (φ_J ≈ 0.64 for a quench of monodisperse spheres) that state exists, and the relaxation is
   stopped there: the spheres are touching or apart and at rest.
3. The cut: the periodic box *is* the cube, [−a, a)³ with a = L/2. Every centre is wrapped into
   it; cutting the periodic images only removes contacts, so the packing is homogeneous up to the
   faces and the overlap bound still holds.

Kernels are Numba, ``cache=True``, ``parallel=True`` over particles with a full (both-way)
neighbour list in CSR form built from a cell list, so each particle sums its own force and no two
threads write the same element (race-free by construction). Global sums are taken over fixed
blocks of particles, then added serially in block order, so the result does not depend on the
number of threads: a given seed gives the same packing bit for bit on any machine with the same
numpy/numba. No ``fastmath``.
"""

from __future__ import annotations

import logging
import math
import time

import numba
import numpy as np
import xarray as xr
from numba import njit, prange

from . import params

log = logging.getLogger(__name__)

#: default largest overlap left by the relaxation [1, in units of d]: prestress-free; at 2e-3 d the
#: contacts start pre-compressed by up to 40 % of the SJKR equilibrium overlap at 35 kJ m-3, which
#: bonds a cohesive powder into a network (docs/packing.md)
OVERLAP_TOL = 1e-6
#: contact number z counts pairs closer than this [1, in units of d]
CONTACT_GAP = 1.001
#: bond cutoff of the Steinhardt order parameters [1, in units of d]: the first shell
Q6_CUTOFF = 1.2
#: solid fraction bounds (exclusive) [1]
PHI_RANGE = (0.3, 0.64)
#: smallest cube edge in particle diameters [1]
L_MIN_OVER_D = 8.0
#: particles per block of the deterministic reductions
_BLOCK = 4096
#: per-variable (units, long_name) of the packing
PACKING_METADATA = {
    "axis": ("1", "Cartesian axis"),
    "position": ("m", "particle centre position"),
    "radius": ("m", "particle radius"),
}


# --------------------------------------------------------------------------------------------
# kernels (lengths in units of d inside the kernels)
# --------------------------------------------------------------------------------------------

@njit(cache=True)
def _wrap(x, Lb):
    """Wrap positions into [0, Lb) in place."""
    n = x.shape[0]
    for i in range(n):
        for k in range(3):
            v = x[i, k] - Lb * math.floor(x[i, k] / Lb)
            if v >= Lb:
                v -= Lb
            x[i, k] = v


@njit(cache=True)
def _cell_sort(x, Lb, nc):
    """Stable counting sort of particles by cell: (order, cell_start) with cells nc³, x in [0, Lb)."""
    n = x.shape[0]
    cs = Lb / nc
    cell = np.empty(n, np.int64)
    counts = np.zeros(nc * nc * nc + 1, np.int64)
    for i in range(n):
        cx = min(int(x[i, 0] / cs), nc - 1)
        cy = min(int(x[i, 1] / cs), nc - 1)
        cz = min(int(x[i, 2] / cs), nc - 1)
        c = (cx * nc + cy) * nc + cz
        cell[i] = c
        counts[c + 1] += 1
    for c in range(nc * nc * nc):
        counts[c + 1] += counts[c]
    start = counts.copy()
    fill = counts[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, start


@njit(inline="always")
def _min_image(d, Lb, half):
    """Minimum image of a separation with |d| < 1.5 Lb (positions are wrapped at every rebuild and
    move less than the skin between): two compares, 1.7-2.4x faster than d − Lb·floor(d/Lb + ½)
    in the force loop (measured 12.7 vs 21.2 ns per neighbour entry at L = 20 d)."""
    if d > half:
        return d - Lb
    if d < -half:
        return d + Lb
    return d


@njit(parallel=True, cache=True)
def _neighbour_pass(x, Lb, nc, start, rc2, offsets, nbr, fill):
    """Full neighbour list of particles sorted by cell. fill=False: count into offsets[i+1];
    fill=True: write into nbr from offsets[i]. Neighbours of i are in stencil then index order."""
    n = x.shape[0]
    cs = Lb / nc
    half = 0.5 * Lb
    for i in prange(n):
        xi, yi, zi = x[i, 0], x[i, 1], x[i, 2]
        cx = min(int(xi / cs), nc - 1)
        cy = min(int(yi / cs), nc - 1)
        cz = min(int(zi / cs), nc - 1)
        cnt = 0
        pos = offsets[i] if fill else 0
        for dx in range(-1, 2):
            ax = (cx + dx) % nc
            for dy in range(-1, 2):
                ay = (cy + dy) % nc
                for dz in range(-1, 2):
                    az = (cz + dz) % nc
                    c = (ax * nc + ay) * nc + az
                    for j in range(start[c], start[c + 1]):
                        if j == i:
                            continue
                        ddx = _min_image(x[j, 0] - xi, Lb, half)
                        ddy = _min_image(x[j, 1] - yi, Lb, half)
                        ddz = _min_image(x[j, 2] - zi, Lb, half)
                        if ddx * ddx + ddy * ddy + ddz * ddz < rc2:
                            if fill:
                                nbr[pos] = j
                                pos += 1
                            else:
                                cnt += 1
        if not fill:
            offsets[i + 1] = cnt


@njit(parallel=True, cache=True)
def _forces(x, v, Lb, offsets, nbr, F, blk, nblk):
    """Harmonic repulsion F_i = Σ_j (1 − r) r̂ (k = 1, σ = 1) and per-block sums.

    blk[b] = (energy, max overlap, F·v, F·F, v·v) over block b. Returns nothing; deterministic."""
    n = x.shape[0]
    half = 0.5 * Lb
    for b in prange(nblk):
        e = 0.0
        mo = 0.0
        fv = 0.0
        ff = 0.0
        vv = 0.0
        i0 = b * _BLOCK
        i1 = min(n, i0 + _BLOCK)
        for i in range(i0, i1):
            xi, yi, zi = x[i, 0], x[i, 1], x[i, 2]
            fx = 0.0
            fy = 0.0
            fz = 0.0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                dx = _min_image(xi - x[j, 0], Lb, half)
                dy = _min_image(yi - x[j, 1], Lb, half)
                dz = _min_image(zi - x[j, 2], Lb, half)
                r2 = dx * dx + dy * dy + dz * dz
                if r2 < 1.0:
                    r = math.sqrt(r2)
                    ov = 1.0 - r
                    if r > 1e-12:
                        s = ov / r
                        fx += s * dx
                        fy += s * dy
                        fz += s * dz
                    e += 0.25 * ov * ov  # ½ k δ², each pair seen twice
                    if ov > mo:
                        mo = ov
            F[i, 0] = fx
            F[i, 1] = fy
            F[i, 2] = fz
            fv += fx * v[i, 0] + fy * v[i, 1] + fz * v[i, 2]
            ff += fx * fx + fy * fy + fz * fz
            vv += v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        blk[b, 0] = e
        blk[b, 1] = mo
        blk[b, 2] = fv
        blk[b, 3] = ff
        blk[b, 4] = vv


@njit(parallel=True, cache=True)
def _fire_update(x, v, F, xref, dt, alpha, mixv, restart, dt_old, disp_blk, nblk):
    """One FIRE step: (restart: x −= ½ dt_old v, v = 0), kick v += dt F, mix
    v ← (1−α) v + α (|v|/|F|) F with the precomputed ratio ``mixv``, drift x += dt v.
    disp_blk[b] = max |x − xref|² over block b."""
    n = x.shape[0]
    for b in prange(nblk):
        dm = 0.0
        i0 = b * _BLOCK
        i1 = min(n, i0 + _BLOCK)
        for i in range(i0, i1):
            d2 = 0.0
            for k in range(3):
                vk = v[i, k]
                if restart:
                    x[i, k] -= 0.5 * dt_old * vk
                    vk = 0.0
                vk += dt * F[i, k]
                vk = (1.0 - alpha) * vk + mixv * F[i, k]
                v[i, k] = vk
                x[i, k] += dt * vk
                dd = x[i, k] - xref[i, k]
                d2 += dd * dd
            if d2 > dm:
                dm = d2
        disp_blk[b] = dm


@njit(parallel=True, cache=True)
def _max_overlap_brute(x, Lb, nc, start):
    """Largest overlap 1 − r over all pairs (cell list with rc = 1), per particle."""
    n = x.shape[0]
    cs = Lb / nc
    half = 0.5 * Lb
    out = np.zeros(n)
    for i in prange(n):
        xi, yi, zi = x[i, 0], x[i, 1], x[i, 2]
        cx = min(int(xi / cs), nc - 1)
        cy = min(int(yi / cs), nc - 1)
        cz = min(int(zi / cs), nc - 1)
        mo = 0.0
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    c = (((cx + dx) % nc) * nc + (cy + dy) % nc) * nc + (cz + dz) % nc
                    for j in range(start[c], start[c + 1]):
                        if j == i:
                            continue
                        ddx = _min_image(x[j, 0] - xi, Lb, half)
                        ddy = _min_image(x[j, 1] - yi, Lb, half)
                        ddz = _min_image(x[j, 2] - zi, Lb, half)
                        r2 = ddx * ddx + ddy * ddy + ddz * ddz
                        if r2 < 1.0:
                            ov = 1.0 - math.sqrt(r2)
                            if ov > mo:
                                mo = ov
        out[i] = mo
    return out


# Gauss-Legendre nodes on [-1, 1] for the sphere-box volume
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


@njit(inline="always")
def _chord(y, h, y0, y1):
    lo = max(y - h, y0)
    hi = min(y + h, y1)
    return hi - lo if hi > lo else 0.0


@njit(cache=True)
def _disk_rect_area(cx, cy, rho, x0, x1, y0, y1, gx, gw):
    """Area of the disk (cx, cy, rho) inside [x0, x1] × [y0, y1].

    x = cx + rho sin ψ removes the square-root ends of the chord length; Gauss-Legendre on the
    pieces between the kinks (where the chord meets y0 or y1)."""
    a = max(x0, cx - rho)
    b = min(x1, cx + rho)
    if b <= a:
        return 0.0
    brk = np.empty(6)
    nb = 0
    brk[nb] = a
    nb += 1
    for yb in (y0, y1):
        dy = yb - cy
        if abs(dy) < rho:
            w = math.sqrt(rho * rho - dy * dy)
            for xk in (cx - w, cx + w):
                if a < xk < b:
                    brk[nb] = xk
                    nb += 1
    brk[nb] = b
    nb += 1
    pts = np.sort(brk[:nb])
    area = 0.0
    for p in range(nb - 1):
        lo = math.asin(min(1.0, max(-1.0, (pts[p] - cx) / rho)))
        hi = math.asin(min(1.0, max(-1.0, (pts[p + 1] - cx) / rho)))
        if hi <= lo:
            continue
        half = 0.5 * (hi - lo)
        mid = 0.5 * (hi + lo)
        for q in range(gx.shape[0]):
            psi = mid + half * gx[q]
            c = math.cos(psi)
            area += half * gw[q] * rho * c * _chord(cy, rho * c, y0, y1)
    return area


@njit(parallel=True, cache=True)
def _sphere_box_volumes(pos, rad, lo, hi, gx, gw):
    """Volume of each sphere inside the box [lo, hi]: exact when inside or outside; when cut,
    z = zc + r sin θ and Gauss-Legendre in θ over the area of the disk inside the box's
    rectangle (relative error ~1e-8)."""
    n = pos.shape[0]
    out = np.zeros(n)
    for i in prange(n):
        r = rad[i]
        inside = True
        outside = False
        for k in range(3):
            if pos[i, k] - r < lo[k] or pos[i, k] + r > hi[k]:
                inside = False
            if pos[i, k] + r <= lo[k] or pos[i, k] - r >= hi[k]:
                outside = True
        if outside:
            continue
        if inside:
            out[i] = 4.0 / 3.0 * math.pi * r * r * r
            continue
        t0 = math.asin(min(1.0, max(-1.0, (lo[2] - pos[i, 2]) / r)))
        t1 = math.asin(min(1.0, max(-1.0, (hi[2] - pos[i, 2]) / r)))
        half = 0.5 * (t1 - t0)
        mid = 0.5 * (t1 + t0)
        v = 0.0
        for q in range(gx.shape[0]):
            th = mid + half * gx[q]
            c = math.cos(th)
            rho = r * c
            if rho <= 0.0:
                continue
            v += half * gw[q] * r * c * _disk_rect_area(pos[i, 0], pos[i, 1], rho,
                                                        lo[0], hi[0], lo[1], hi[1], gx, gw)
        out[i] = v
    return out


# --------------------------------------------------------------------------------------------
# Python API
# --------------------------------------------------------------------------------------------

def _check_inputs(L, d, phi):
    d = float(d)
    if not (d > 0.0 and math.isfinite(d)):
        raise ValueError(f"particle diameter d = {d!r} m; allowed: a finite value > 0 m")
    L = float(L)
    if not (math.isfinite(L) and L >= L_MIN_OVER_D * d):
        raise ValueError(f"cube edge L = {L!r} m = {L / d:.4g} d; allowed: L >= {L_MIN_OVER_D:g} d = {L_MIN_OVER_D * d!r} m")
    phi = float(phi)
    if not (PHI_RANGE[0] < phi < PHI_RANGE[1]):
        raise ValueError(f"solid fraction phi = {phi!r}; allowed: {PHI_RANGE[0]} < phi < {PHI_RANGE[1]}")
    return L, d, phi


def n_particles(L: float, d: float = params.D_PARTICLE, phi: float = params.PHI) -> int:
    """Number of spheres of diameter ``d`` [m] filling a cube of edge ``L`` [m] at solid fraction ``phi`` [1]."""
    L, d, phi = _check_inputs(L, d, phi)
    return int(round(phi * (L / d) ** 3 / (math.pi / 6.0)))


def sphere_box_volume(position, radius, lo, hi) -> np.ndarray:
    """Volume [m3] of each sphere (``position`` (n, 3) [m], ``radius`` (n,) [m]) inside the box [lo, hi] [m]."""
    pos = np.ascontiguousarray(position, float).reshape(-1, 3)
    rad = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, float), (len(pos),)))
    return _sphere_box_volumes(pos, rad, np.asarray(lo, float).reshape(3), np.asarray(hi, float).reshape(3), _GL_X, _GL_W)


def solid_fraction(position, radius, lo, hi) -> float:
    """Solid fraction [1] of the box [lo, hi] [m]: Σ sphere volume inside the box / box volume."""
    lo = np.asarray(lo, float).reshape(3)
    hi = np.asarray(hi, float).reshape(3)
    return float(np.sum(sphere_box_volume(position, radius, lo, hi)) / np.prod(hi - lo))


def structure(position, L: float, d: float, *, periodic: bool = True) -> dict:
    """Contact number and bond order of a packing of spheres of diameter ``d`` [m] in the cube of
    edge ``L`` [m] (``position`` (n, 3) [m] inside [−L/2, L/2)³; ``periodic``: pairs across the
    faces count, as in the periodic box the packing was relaxed in).

    Returns ``contact_number_z`` (2 × pairs closer than CONTACT_GAP d per particle [1]),
    ``q6_global`` (Steinhardt et al. 1983: Q6 = sqrt(4π/13 Σ_m |<Y6m>|²), the mean over all bonds
    closer than Q6_CUTOFF d; ~0 without long-range order, 0.575 for fcc), ``q6_local_mean``
    (the same per particle over its own bonds, averaged over particles with a bond: ~0.35-0.45 in
    a random packing, 0.575 fcc) and ``max_overlap_over_d`` (largest 1 − r/d over all pairs)."""
    from scipy.spatial import cKDTree

    x = (np.asarray(position, float) + 0.5 * L) / d
    Lb = L / d
    if periodic:
        x = np.mod(x, Lb)
        x[x >= Lb] = 0.0
    tree = cKDTree(x, boxsize=Lb if periodic else None)
    pairs = tree.query_pairs(Q6_CUTOFF, output_type="ndarray")
    n = len(x)
    sep = x[pairs[:, 1]] - x[pairs[:, 0]]
    if periodic:
        sep -= Lb * np.round(sep / Lb)
    r = np.sqrt(np.einsum("ij,ij->i", sep, sep))
    from scipy.special import sph_harm_y

    theta = np.arccos(np.clip(sep[:, 2] / r, -1.0, 1.0))  # polar angle of the bond
    phi = np.arctan2(sep[:, 1], sep[:, 0])  # azimuth
    nb = np.bincount(pairs.ravel(), minlength=n).astype(float)
    has = nb > 0
    glob = 0.0
    loc = np.zeros(n)
    # one m at a time (10^6 particles: 5e6 bonds); a bond seen from either end has the same
    # Y_6m, since Y_lm(−r̂) = (−1)^l Y_lm(r̂)
    for m in range(-6, 7):
        y = sph_harm_y(6, m, theta, phi)
        glob += abs(y.mean()) ** 2 if len(y) else np.nan
        for part in (y.real, y.imag):
            acc = np.bincount(pairs[:, 0], part, minlength=n) + np.bincount(pairs[:, 1], part, minlength=n)
            loc[has] += (acc[has] / nb[has]) ** 2
    q_glob = np.sqrt(4.0 * np.pi / 13.0 * glob)
    q_loc = np.sqrt(4.0 * np.pi / 13.0 * loc[has])
    return {
        "contact_number_z": 2.0 * int(np.count_nonzero(r < CONTACT_GAP)) / n,
        "q6_global": float(q_glob),
        "q6_local_mean": float(q_loc.mean()) if q_loc.size else float("nan"),
        "max_overlap_over_d": float(max(0.0, 1.0 - r.min())) if r.size else 0.0,
    }


def _n_cells(Lb, rc):
    nc = int(Lb / rc)
    if nc < 3:
        raise ValueError(f"box of {Lb:.4g} d is too small for the cell list (cutoff {rc:.4g} d); allowed: L >= {L_MIN_OVER_D:g} d")
    return nc


#: an ETA beyond this [s] (four weeks) is reported as unknown: the overlap has stopped decaying
_ETA_MAX = 28 * 86400.0
#: relative decrease of the largest overlap that counts as progress for the jamming check [1]
STALL_PROGRESS = 0.01


def _eta(hist, it, max_ov, tol, now):
    """Time left to reach ``tol`` [s, as h:mm:ss], from the decay rate of log(largest overlap) and
    the wall time per iteration over the last quarter of the history (FIRE's overlaps decay about
    exponentially once the configuration has untangled); "unknown" while it is not decaying."""
    if len(hist) < 4:
        return "unknown"
    i0, ov0, t0 = hist[len(hist) * 3 // 4 - 1]
    if it <= i0 or not (0.0 < max_ov < ov0):
        return "unknown"
    rate = (math.log(ov0) - math.log(max_ov)) / (it - i0)  # e-folds per iteration
    left = math.log(max_ov / tol) / rate * (now - t0) / (it - i0)
    if left > _ETA_MAX:
        return "unknown (the largest overlap is hardly decreasing)"
    m, sec = divmod(int(round(left)), 60)
    return f"{m // 60}:{m % 60:02d}:{sec:02d} (from the overlap's recent decay rate)"


def _relax(x, Lb, *, overlap_tol, max_iter, stall_iter, skin, dt0, dt_max, progress_every,
           progress_interval, n_threads):
    """FIRE minimisation of the harmonic energy in the periodic box; x (units of d) is modified.

    Stops with ``RuntimeError`` after ``max_iter`` iterations, or earlier, as jammed, once the
    largest overlap has not fallen by ``STALL_PROGRESS`` (1 %) of its best value for ``stall_iter``
    iterations (a relaxable packing gets there in a few thousand: 1653 at L = 100 d)."""
    n = x.shape[0]
    nblk = (n + _BLOCK - 1) // _BLOCK
    rc = 1.0 + skin
    nc = _n_cells(Lb, rc)
    v = np.zeros_like(x)
    F = np.zeros_like(x)
    blk = np.zeros((nblk, 5))
    disp = np.zeros(nblk)
    offsets = np.zeros(n + 1, np.int64)
    # FIRE parameters (Guénolé et al. 2020, Table 1)
    n_delay, f_inc, f_dec, a0, f_a = 20, 1.1, 0.5, 0.25, 0.99
    dt_min = 0.02 * dt0
    dt, alpha, n_pos = dt0, a0, 0
    half_skin2 = (0.5 * skin) ** 2
    rebuilds = 0
    t_start = time.perf_counter()
    t_last = t_start
    eta_hist = []  # (iteration, largest overlap, wall time) every progress_every iterations
    if n_threads is None and n < 50_000:
        n_threads = 1
    prev = None if n_threads is None else numba.get_num_threads()
    if n_threads is not None:
        numba.set_num_threads(int(n_threads))
    try:
        def rebuild():
            nonlocal x, v, nbr, xref, rebuilds
            _wrap(x, Lb)
            order, start = _cell_sort(x, Lb, nc)
            x = np.ascontiguousarray(x[order])
            v = np.ascontiguousarray(v[order])
            _neighbour_pass(x, Lb, nc, start, rc * rc, offsets, np.zeros(0, np.int64), False)
            np.cumsum(offsets, out=offsets)
            nbr = np.empty(offsets[-1], np.int64)
            _neighbour_pass(x, Lb, nc, start, rc * rc, offsets, nbr, True)
            xref = x.copy()
            rebuilds += 1

        nbr = xref = None
        rebuild()
        it = 0
        max_ov = np.inf
        best_ov, best_it = np.inf, 0
        restart, dt_old = False, dt
        while True:
            _forces(x, v, Lb, offsets, nbr, F, blk, nblk)
            energy = float(np.sum(blk[:, 0]))
            max_ov = float(np.max(blk[:, 1]))
            if max_ov < overlap_tol:
                break
            if it >= max_iter:
                raise RuntimeError(
                    f"packing relaxation did not converge in max_iter = {max_iter} iterations: "
                    f"largest overlap {max_ov:.3e} d > overlap_tol = {overlap_tol:.3e} d")
            if max_ov < best_ov * (1.0 - STALL_PROGRESS):
                best_ov, best_it = max_ov, it
            elif it - best_it >= stall_iter:
                raise RuntimeError(
                    f"packing relaxation jammed: the largest overlap has not fallen "
                    f"{100 * STALL_PROGRESS:g} % below its best, {best_ov:.3e} d (iteration {best_it}), "
                    f"in stall_iter = {stall_iter} iterations (now {max_ov:.3e} d); overlap_tol = {overlap_tol:.3e} d is not reachable at this "
                    f"solid fraction and seed")
            P = float(np.sum(blk[:, 2]))
            ff = float(np.sum(blk[:, 3]))
            vv = float(np.sum(blk[:, 4]))
            if P > 0.0:
                n_pos += 1
                if n_pos > n_delay:
                    dt = min(dt * f_inc, dt_max)
                    alpha *= f_a
                restart = False
            else:
                n_pos = 0
                dt_old = dt
                dt = max(dt * f_dec, dt_min)
                alpha = a0
                restart = True
                vv, P = 0.0, 0.0
            # |v| after the kick, from the sums at the current state
            vv_k = max(vv + 2.0 * dt * P + dt * dt * ff, 0.0)
            mixv = alpha * math.sqrt(vv_k / ff) if ff > 0.0 else 0.0
            _fire_update(x, v, F, xref, dt, alpha, mixv, restart, dt_old, disp, nblk)
            it += 1
            if float(np.max(disp)) > half_skin2:
                rebuild()
            if progress_every and it % progress_every == 0:
                now = time.perf_counter()
                if now - t_last >= progress_interval:
                    log.info("packing N=%d it=%d max_overlap=%.3e d (target %.1e d) energy/N=%.3e "
                             "dt=%.3f rebuilds=%d elapsed %.0f s, ETA %s", n, it, max_ov, overlap_tol,
                             energy / n, dt, rebuilds, now - t_start,
                             _eta(eta_hist, it, max_ov, overlap_tol, now))
                    t_last = now
                eta_hist.append((it, max_ov, now))
    finally:
        if prev is not None:
            numba.set_num_threads(prev)
    _wrap(x, Lb)
    return x, {"iterations": it, "rebuilds": rebuilds, "max_overlap_relax": max_ov,
               "relax_time": time.perf_counter() - t_start}


def make_packing(L: float, d: float = params.D_PARTICLE, phi: float = params.PHI, seed: int = 0, *,
                 overlap_tol: float = OVERLAP_TOL, max_iter: int = 1_000_000,
                 stall_iter: int = 50_000, skin: float = 0.3,
                 dt0: float = 0.05, dt_max: float = 0.25, interior_margin: float = 2.0,
                 progress_every: int = 100, progress_interval: float = 30.0,
                 n_threads: int | None = None) -> xr.Dataset:
    """A random packing of monodisperse spheres filling the cube [−L/2, L/2)³ at solid fraction ``phi``.

    Parameters
    ----------
    L : cube edge [m], at least 8 d
    d : particle diameter [m]; every radius is exactly d/2
    phi : solid fraction [1], 0.3 < phi < 0.64
    seed : seed of ``numpy.random.default_rng`` [1]; same seed, same packing
    overlap_tol : stop the relaxation when the largest overlap is below this [1, in units of d]
    max_iter : give up (``RuntimeError``) after this many FIRE iterations [1]
    stall_iter : give up earlier, as jammed (``RuntimeError``), when the largest overlap has not
        fallen by 1 % for this many iterations [1]; a packing that relaxes needs a few thousand
        iterations in all, a jammed one (phi near 0.64) would spend max_iter at a constant overlap
    skin : neighbour-list skin [1, in units of d]
    dt0, dt_max : initial and largest FIRE step [1, in units of sqrt(m/k)]
    interior_margin : the measured ``phi_measured`` is taken in the cube shrunk by this on every
        face [1, in units of d]
    progress_every : look at the clock every this many iterations; 0: never log progress [1]
    progress_interval : log a progress line (``logging``, INFO; largest overlap, ETA) at most
        this often [s]
    n_threads : Numba threads for the kernels [1]; default 1 below 50 000 particles (where the
        fork-join overhead of the parallel loops dominates: L = 20 d took 4.0 s on 1 thread,
        15.4 s on 2 on a loaded 2-core machine) and Numba's setting above. The result does not
        depend on it.

    Returns
    -------
    Dataset per docs/interfaces.md: ``position(particle, axis)`` [m], ``radius(particle)`` [m];
    attrs ``seed``, ``L``, ``d``, ``phi_target``, ``phi_measured`` (interior), ``phi_global`` (the
    whole periodic box, exact), ``max_overlap_over_d`` (all pairs, brute-force cell list),
    ``box_lo``, ``box_hi`` [m], ``n_particles``, relaxation counters, ``wall_time`` [s], and the
    structure of :func:`structure` in the periodic box: ``contact_number_z``, ``q6_global``,
    ``q6_local_mean`` with their cutoffs ``contact_gap_over_d``, ``q6_cutoff_over_d``.
    """
    L, d, phi = _check_inputs(L, d, phi)
    seed = int(seed)
    t0 = time.perf_counter()
    Lb = L / d
    n = n_particles(L, d, phi)
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3)) * Lb
    log.info("packing: L = %.4g d, N = %d, phi = %.4f, seed = %d", Lb, n, phi, seed)
    x, info = _relax(x, Lb, overlap_tol=float(overlap_tol), max_iter=int(max_iter),
                     stall_iter=int(stall_iter), skin=float(skin),
                     dt0=float(dt0), dt_max=float(dt_max), progress_every=int(progress_every),
                     progress_interval=float(progress_interval), n_threads=n_threads)
    # independent check of the overlaps over all pairs (cell list with cutoff d)
    nc1 = _n_cells(Lb, 1.0)
    order, start = _cell_sort(x, Lb, nc1)
    xs = np.ascontiguousarray(x[order])
    max_ov = float(np.max(_max_overlap_brute(xs, Lb, nc1, start))) if n > 1 else 0.0
    a = 0.5 * L
    pos = xs * d - a  # the cut: the periodic box is the cube [−a, a)
    pos = np.minimum(np.maximum(pos, -a), np.nextafter(a, -np.inf))
    rad = np.full(n, 0.5 * d)
    m = float(interior_margin) * d
    phi_int = solid_fraction(pos, rad, (-a + m,) * 3, (a - m,) * 3)
    phi_glob = n * math.pi / 6.0 / Lb**3
    st = structure(pos, L, d)
    wall = time.perf_counter() - t0
    log.info("packing done: N = %d, phi interior = %.4f, max overlap = %.2e d, z = %.3f, Q6 = %.4f, "
             "<q6> = %.4f, %d iterations, %.1f s", n, phi_int, max_ov, st["contact_number_z"],
             st["q6_global"], st["q6_local_mean"], info["iterations"], wall)
    from .io import provenance_attrs

    attrs = provenance_attrs(
        f"tpmsflow random packing, L = {Lb:g} d, phi = {phi:g}, seed = {seed}",
        seed=seed, L=L, d=d, phi_target=phi, phi_measured=phi_int, phi_global=phi_glob,
        phi_interior_margin=m, max_overlap_over_d=max_ov, box_lo=[-a] * 3, box_hi=[a] * 3,
        n_particles=n, relax_iterations=info["iterations"], relax_rebuilds=info["rebuilds"],
        overlap_tol=float(overlap_tol), wall_time=wall,
        contact_number_z=st["contact_number_z"], contact_gap_over_d=CONTACT_GAP,
        q6_global=st["q6_global"], q6_local_mean=st["q6_local_mean"], q6_cutoff_over_d=Q6_CUTOFF,
        method="uniform random centres in a periodic box of edge L, harmonic soft-sphere FIRE "
               "relaxation at fixed phi until max overlap < overlap_tol d, periodic box = cube",
    )
    ds = xr.Dataset(
        {"position": (("particle", "axis"), pos), "radius": (("particle",), rad)},
        coords={"axis": ("axis", np.array(["x", "y", "z"]))},
        attrs=attrs,
    )
    for name in ds.variables:
        u, ln = PACKING_METADATA[str(name)]
        ds[name].attrs.update(units=u, long_name=ln)
    return ds


def save_packing(ds: xr.Dataset, path):
    """Write a packing atomically (:func:`tpmsflow.io.write_netcdf`); returns the path."""
    from .io import write_netcdf

    return write_netcdf(ds, path)


def load_packing(path) -> xr.Dataset:
    """Read a packing written by :func:`save_packing` (loaded into memory, file closed)."""
    with xr.open_dataset(path) as ds:
        return ds.load()
