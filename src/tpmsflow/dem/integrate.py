"""Velocity Verlet as LAMMPS/LIGGGHTS ``fix nve/sphere`` does it, and the force driver.

One step: half kick + drift (:func:`initial_integrate`), neighbour check/rebuild, forces from
the new positions and the half-step velocities (:func:`compute_forces`), half kick
(:func:`final_integrate`). Only free particles are ever integrated; frozen ones only appear as
partners in ``compute_forces``.

Threading: the integration kernels are ``prange`` loops over free particles in which iteration i
writes only row i; the force kernel runs the half list's units of one parity at a time (see
:mod:`tpmsflow.dem.neighbors`). No races, no atomics, and the result does not depend on the
number of threads. Max reductions run over ``N_CHUNKS`` fixed chunks.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .constants import N_CHUNKS, NO_EXIT, STATUS_DONE, STATUS_REBUILD, STATUS_STEP_GUARD
import math

from .contact import P_GN, P_GSTAR, P_GT, P_KC, P_MU, P_YSTAR, pair_force


@njit(inline="always")
def _open_entry(hist, rec, k, record):
    """List entry k not in contact: its spring is zeroed (unconditional stores measured as fast
    as testing first, within noise), and its record row when recording."""
    hist[k, 0] = 0.0
    hist[k, 1] = 0.0
    hist[k, 2] = 0.0
    if record:
        rec[k, 0] = 0.0
        rec[k, 1] = 0.0
        rec[k, 2] = 0.0


@njit(cache=True)
def first_nonfinite_row(a):
    """Index of the first row of the 2-D array a holding a NaN or inf; -1 if none (one pass,
    no temporaries: the rebuild's NaN/inf guard took 0.46 ms with numpy, 0.06 ms so, for
    10k particles)."""
    for i in range(a.shape[0]):
        for c in range(a.shape[1]):
            if not np.isfinite(a[i, c]):
                return i
    return -1


@njit(inline="always")
def _start_sum(i, mass, f, t, gx, gy, gz):
    """Particle i's force sum starts at its weight m g [N], its torque at 0."""
    f[i, 0] = mass[i] * gx
    f[i, 1] = mass[i] * gy
    f[i, 2] = mass[i] * gz
    t[i, 0] = 0.0
    t[i, 1] = 0.0
    t[i, 2] = 0.0


@njit(parallel=True, cache=True)
def _init_forces(n, mass, f, t, ovl, gx, gy, gz, track):
    for i in prange(n):
        _start_sum(i, mass, f, t, gx, gy, gz)
        if track:
            ovl[i] = 0.0


@njit(parallel=True, cache=True, error_model="numpy", fastmath={"contract"})
def _unit_forces(phase, units, x, v, w, rad, mass, f, t, ovl,
                 xw, radw, offf, nbf, histf, offw, nbw, histw,
                 pff, pfw, dt, record, track, recf, recw):
    """Contacts of the units of one parity (``phase``): units 2u + phase run in parallel.

    Measured on the dense settled 50k bed (k_c = 0, 1 thread, this kernel alone, quiet VM):
    - row indices as unsigned integers (``np.uint64``): Numba then skips the negative-index
      wraparound on every array access, 121 -> 105 ns per particle-step, bitwise the same;
    - ``error_model="numpy"`` (no ZeroDivisionError check per division) with
      ``fastmath={"contract"}`` (fused multiply-add): 131 -> 121 ns. Neither changes the
      symmetry the tests check: the same code evaluates every pair once, with j's force the
      negated value;
    - flat loops over each unit's entries with the contacts compacted first (no mispredicted
      ``if in contact`` branch) measured 130 ns against 121 ns: not kept.
    """
    yff, gff, mff, kff = pff[P_YSTAR], pff[P_GSTAR], pff[P_MU], pff[P_KC]
    nff, tff = pff[P_GN], pff[P_GT]
    yfw, gfw, mfw, kfw = pfw[P_YSTAR], pfw[P_GSTAR], pfw[P_MU], pfw[P_KC]
    nfw, tfw = pfw[P_GN], pfw[P_GT]
    nu = units.shape[0] - 1
    for uu in prange((nu - phase + 1) // 2):
        u = 2 * uu + phase
        for i0 in range(units[u], units[u + 1]):
            i = np.uint64(i0)
            xi0 = x[i, 0]
            xi1 = x[i, 1]
            xi2 = x[i, 2]
            ri = rad[i]
            mi = mass[i]
            fx = 0.0
            fy = 0.0
            fz = 0.0
            tx = 0.0
            ty = 0.0
            tz = 0.0
            omax = ovl[i] if track else 0.0
            # free-free half list: each pair once, the force added to i and subtracted from j
            for k0 in range(offf[i], offf[i + 1]):
                k = np.uint64(k0)
                j = np.uint64(nbf[k])
                dx = xi0 - x[j, 0]
                dy = xi1 - x[j, 1]
                dz = xi2 - x[j, 2]
                r2 = dx * dx + dy * dy + dz * dz
                rj = rad[j]
                cut = ri + rj
                if r2 >= cut * cut:
                    _open_entry(histf, recf, k, record)
                    continue
                mj = mass[j]
                ms = mi * mj / (mi + mj)
                cfx, cfy, cfz, ctx, cty, ctz, delta, fn = pair_force(
                    dx, dy, dz, r2, ri, rj, ms,
                    v[i, 0] - v[j, 0], v[i, 1] - v[j, 1], v[i, 2] - v[j, 2],
                    w[i, 0], w[i, 1], w[i, 2], w[j, 0], w[j, 1], w[j, 2],
                    histf, k, yff, gff, nff, tff, mff, kff, dt)
                # torque -c n x F_t on both (n and F_t both flip sign seen from j)
                ci = ri - 0.5 * delta
                cj = rj - 0.5 * delta
                fx += cfx
                fy += cfy
                fz += cfz
                tx -= ci * ctx
                ty -= ci * cty
                tz -= ci * ctz
                f[j, 0] -= cfx
                f[j, 1] -= cfy
                f[j, 2] -= cfz
                t[j, 0] -= cj * ctx
                t[j, 1] -= cj * cty
                t[j, 2] -= cj * ctz
                if track:
                    o = delta / cut
                    if o > omax:
                        omax = o
                    if o > ovl[j]:
                        ovl[j] = o
                if record:
                    recf[k, 0] = delta
                    recf[k, 1] = fn
                    recf[k, 2] = math.sqrt(cfx * cfx + cfy * cfy + cfz * cfz)
            for k0 in range(offw[i], offw[i + 1]):
                k = np.uint64(k0)
                j = np.uint64(nbw[k])
                dx = xi0 - xw[j, 0]
                dy = xi1 - xw[j, 1]
                dz = xi2 - xw[j, 2]
                r2 = dx * dx + dy * dy + dz * dz
                cut = ri + radw[j]
                if r2 >= cut * cut:
                    _open_entry(histw, recw, k, record)
                    continue
                # a frozen partner is infinitely heavy: m* = m_i
                cfx, cfy, cfz, ctx, cty, ctz, delta, fn = pair_force(
                    dx, dy, dz, r2, ri, radw[j], mi,
                    v[i, 0], v[i, 1], v[i, 2],
                    w[i, 0], w[i, 1], w[i, 2], 0.0, 0.0, 0.0,
                    histw, k, yfw, gfw, nfw, tfw, mfw, kfw, dt)
                ci = ri - 0.5 * delta
                fx += cfx
                fy += cfy
                fz += cfz
                tx -= ci * ctx
                ty -= ci * cty
                tz -= ci * ctz
                if track:
                    o = delta / cut
                    if o > omax:
                        omax = o
                if record:
                    recw[k, 0] = delta
                    recw[k, 1] = fn
                    recw[k, 2] = math.sqrt(cfx * cfx + cfy * cfy + cfz * cfz)
            f[i, 0] += fx
            f[i, 1] += fy
            f[i, 2] += fz
            t[i, 0] += tx
            t[i, 1] += ty
            t[i, 2] += tz
            if track:
                ovl[i] = omax


@njit(cache=True)
def compute_forces(n, x, v, w, rad, mass, f, t, ovl,
                   xw, radw,
                   offf, nbf, histf, offw, nbw, histw, units,
                   pff, pfw, gx, gy, gz, dt, record, track, recf, recw, init=True):
    """Forces f [N] and torques t [N m] on the n free particles; with ``track``,
    ``ovl[i] = max delta/(r_i+r_j)`` over i's contacts (what the overlap guard reads; the time
    loop skips it between guard checks: measured +10 %, 9.2e6 -> 1.0e7 particle-steps/s on the
    dense 50k bed, 1 thread).

    Free-free pairs come from the half list (each evaluated once; the force on j is the exact
    negative of the force on i, so Newton's third law holds bitwise); ``units`` (see
    :func:`~tpmsflow.dem.neighbors.layer_units`) are processed even ones in parallel, then odd
    ones, so the sum on each particle is taken in the same order for any thread count.
    When ``record`` is true, ``recf[k]``/``recw[k]`` get (delta [m], normal force [N], |F| [N])
    of list entry k (delta = 0 for entries not in contact).

    Measured (dense settled 50k bed, k_c = 0, 1 thread, quiet VM): the half list with unit
    phases replaced a full list evaluated from both sides: forces 222 -> 134 ns per
    particle-step, whole run 4.12e6 -> 6.62e6 particle-steps/s (1 thread), 7.94e6 -> 1.24e7 (2).

    ``init`` False: f and t already hold m g and 0 (set by :func:`initial_integrate`), and
    ``ovl`` is not reset (only valid without ``track``).
    """
    if init:
        _init_forces(n, mass, f, t, ovl, gx, gy, gz, track)
    for phase in range(2):
        _unit_forces(phase, units, x, v, w, rad, mass, f, t, ovl, xw, radw, offf, nbf, histf,
                     offw, nbw, histw, pff, pfw, dt, record, track, recf, recw)


@njit(parallel=True, cache=True, error_model="numpy")
def initial_integrate(n, x, v, w, f, t, rad, mass, x0, dt, step, lo, hi,
                      exit_step, exit_face, chunk_max, kick_first=False, init=False,
                      gx=0.0, gy=0.0, gz=0.0):
    """Half kick + drift; flags free particles whose centre left the box [lo, hi].

    ``kick_first``: first apply the previous step's final half kick (same forces), i.e. the
    work of :func:`final_integrate` fused into this pass with the same operations in the same
    order per particle (bitwise identical; saves one sweep over the arrays per step: measured
    on the dense 50k bed, 1 thread, 8.1e6 -> 8.3e6 particle-steps/s).

    chunk_max[c] = (max |x - x0|^2 since the last build, max |dt v|^2 this step) over chunk c
    (non-finite values count as +inf so that they trigger the rebuild and its guard).

    ``init``: also start the next force sum, f = m g [N], t = 0 (what :func:`compute_forces`
    does first with ``init``), once the kicks have used the old forces: one parallel region
    and one sweep over f, t per step fewer (see :func:`advance`; measured on the 10k falling
    lattice of ``compare_peers.py``, 1 core: 3.07e7 -> 3.21e7 particle-steps/s, 2 cores within
    noise).
    """
    half = 0.5 * dt
    size = (n + N_CHUNKS - 1) // N_CHUNKS
    for c in prange(N_CHUNKS):
        dmax = 0.0
        smax = 0.0
        for i0 in range(c * size, min(n, (c + 1) * size)):
            i = np.uint64(i0)  # unsigned: no negative-index wraparound per access
            hm = half / mass[i]
            hi_ = half / (0.4 * mass[i] * rad[i] * rad[i])
            if kick_first:
                for a in range(3):
                    v[i, a] += hm * f[i, a]
                    w[i, a] += hi_ * t[i, a]
            for a in range(3):
                v[i, a] += hm * f[i, a]
                w[i, a] += hi_ * t[i, a]
                x[i, a] += dt * v[i, a]
            d2 = 0.0
            s2 = 0.0
            for a in range(3):
                dd = x[i, a] - x0[i, a]
                d2 += dd * dd
                ss = dt * v[i, a]
                s2 += ss * ss
            if init:
                _start_sum(i, mass, f, t, gx, gy, gz)
            if not (d2 < np.inf and s2 < np.inf):
                d2 = np.inf
                s2 = np.inf
            if d2 > dmax:
                dmax = d2
            if s2 > smax:
                smax = s2
            if exit_step[i] == NO_EXIT:
                # face code 2a (below lo) / 2a+1 (above hi) of the largest excursion
                best = 0.0
                face = -1
                for a in range(3):
                    e_lo = lo[a] - x[i, a]
                    e_hi = x[i, a] - hi[a]
                    if e_lo > best:
                        best = e_lo
                        face = 2 * a
                    if e_hi > best:
                        best = e_hi
                        face = 2 * a + 1
                if face >= 0:
                    exit_step[i] = step
                    exit_face[i] = face
        chunk_max[c, 0] = dmax
        chunk_max[c, 1] = smax


@njit(parallel=True, cache=True, error_model="numpy")
def final_integrate(n, v, w, f, t, rad, mass, dt):
    """Second half kick."""
    half = 0.5 * dt
    for i0 in prange(n):
        i = np.uint64(i0)
        hm = half / mass[i]
        hi_ = half / (0.4 * mass[i] * rad[i] * rad[i])
        for a in range(3):
            v[i, a] += hm * f[i, a]
            w[i, a] += hi_ * t[i, a]


@njit(cache=True)
def advance(nsteps, step0, n, x, v, w, f, t, ovl, rad, mass, x0, lo, hi, exit_step, exit_face,
            chunk_max, xw, radw, offf, nbf, histf, offw, nbw, histw, units, pff, pfw,
            gx, gy, gz, dt, rebuild_d2, guard_s2, recf, recw):
    """Run up to ``nsteps`` whole steps without leaving compiled code.

    Returns (steps started, status). On ``STATUS_REBUILD`` / ``STATUS_STEP_GUARD`` the last
    step stopped after its drift: the caller rebuilds (or raises), then computes forces and
    the final half kick of that step itself.
    """
    for s in range(nsteps):
        step = step0 + s + 1
        # from the second step on, the previous step's final half kick is fused in here
        initial_integrate(n, x, v, w, f, t, rad, mass, x0, dt, step, lo, hi,
                          exit_step, exit_face, chunk_max, s > 0, True, gx, gy, gz)
        dmax = 0.0
        smax = 0.0
        for c in range(chunk_max.shape[0]):
            dmax = max(dmax, chunk_max[c, 0])
            smax = max(smax, chunk_max[c, 1])
        if smax > guard_s2:
            return s + 1, STATUS_STEP_GUARD
        if dmax > rebuild_d2:
            return s + 1, STATUS_REBUILD
        compute_forces(n, x, v, w, rad, mass, f, t, ovl, xw, radw, offf, nbf, histf,
                       offw, nbw, histw, units, pff, pfw, gx, gy, gz, dt, False, False,
                       recf, recw, False)
    if nsteps > 0:
        final_integrate(n, v, w, f, t, rad, mass, dt)  # the last step's final half kick
    return nsteps, STATUS_DONE
