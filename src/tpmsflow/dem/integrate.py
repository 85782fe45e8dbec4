"""Velocity Verlet as LAMMPS/LIGGGHTS ``fix nve/sphere`` does it, sleeping particles, and the
compiled time loop (:func:`advance`).

One step: half kick + drift (:func:`initial_integrate`), neighbour check/rebuild, forces from
the new positions and the half-step velocities (:func:`~tpmsflow.dem.forces.compute_forces`),
half kick (:func:`final_integrate`). Only free particles are ever integrated; frozen ones only
appear as partners in ``compute_forces``.

Threading: the integration kernels are ``prange`` loops over free particles in which iteration i
writes only row i (the force kernel's units: :mod:`tpmsflow.dem.forces`). No races, no atomics,
and the result does not depend on the number of threads. Max reductions run over ``N_CHUNKS``
fixed chunks.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .constants import N_CHUNKS, NO_EXIT, STATUS_DONE, STATUS_REBUILD, STATUS_STEP_GUARD
from .forces import _start_sum, compute_forces, frame_forces
from ._sources import cache_ok

#: the digest of the sibling sources these kernels compile in (their globals and the functions
#: they inline or call; listed in ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`.
#: Numba's on-disk cache is keyed on this file alone, so this line is what tells it that one of
#: those changed (``python -m tpmsflow.kernel_sources --write`` records it; a test checks it)
SOURCES_DIGEST = "6141485cf938ccb8"
CACHE = cache_ok(__name__, SOURCES_DIGEST)


@njit(cache=CACHE)
def first_nonfinite_row(a):
    """Index of the first row of the 2-D array a holding a NaN or inf; -1 if none (one pass,
    no temporaries: the rebuild's NaN/inf guard took 0.46 ms with numpy, 0.06 ms so, for
    10k particles)."""
    for i in range(a.shape[0]):
        for c in range(a.shape[1]):
            if not np.isfinite(a[i, c]):
                return i
    return -1


def kick_factors(mass, rad, dt):
    """The kick factors (dt/2m [s kg-1], dt/2I [s kg-1 m-2]) of each particle, I = 0.4 m r^2
    (solid sphere): what the kicks multiply the force and the torque by.

    Computed once per neighbour rebuild (mass and radius only change order there) instead of
    two divisions per particle and half kick: the same expressions in the same order, so the
    kicks are bitwise the same. Measured (drift pass alone, 10k falling lattice of
    ``compare_peers.py``, 1 thread, 15 alternating rounds): 10.9 -> 9.1 ns per particle.
    """
    half = 0.5 * dt
    return half / mass, half / (0.4 * mass * rad * rad)


#: a particle may only fall asleep while the net force on it (contacts + weight) is at most
#: this fraction of its weight: one in free fall (net force = weight), e.g. at rest at the top
#: of its flight or at the start of a run, never sleeps; one resting on its contacts does
SLEEP_NET_FORCE = 0.5


@njit(inline="always")
def _sleep_or_wake(i, v, w, hm, hr, mass, rad, dt, quiet, nsleep, sleep2, f2, g2):
    """The sleep counter of particle i after its drift (see :func:`sleep_pass`);
    ``f2`` = |net force|^2 of the forces its kicks used [N^2], ``g2`` = |g|^2 [m2 s-4]."""
    q = quiet[i]
    if q > nsleep:  # woken by the last force evaluation
        quiet[i] = 0
        half = 0.5 * dt  # the expressions of kick_factors: the same factors bitwise
        hm[i] = half / mass[i]
        hr[i] = half / (0.4 * mass[i] * rad[i] * rad[i])
    elif q < nsleep:
        s2 = 0.0
        r2 = 0.0
        for a in range(3):
            s2 += v[i, a] * v[i, a]
            r2 += w[i, a] * w[i, a]
        r2 *= rad[i] * rad[i]
        quiet_now = s2 < sleep2 and r2 < sleep2
        quiet_now = quiet_now and f2 <= SLEEP_NET_FORCE**2 * mass[i] * mass[i] * g2
        q = q + 1 if quiet_now else 0
        quiet[i] = q
        if q == nsleep:
            for a in range(3):
                v[i, a] = 0.0
                w[i, a] = 0.0
            hm[i] = 0.0
            hr[i] = 0.0


@njit(parallel=True, cache=CACHE, error_model="numpy")
def initial_integrate(n, x, v, w, f, t, hm, hr, mass, x0, dt, step, lo, hi,
                      exit_step, exit_face, chunk_max, kick_first=False, init=False,
                      gx=0.0, gy=0.0, gz=0.0):
    """Half kick + drift; flags free particles whose centre left the box [lo, hi].

    ``hm``, ``hr``: the kick factors dt/2m, dt/2I of each particle (:func:`kick_factors`).

    ``kick_first``: first apply the previous step's final half kick (same forces), i.e. the
    work of :func:`final_integrate` fused into this pass with the same operations in the same
    order per particle (bitwise identical; saves one sweep over the arrays per step: measured
    on the dense 50k bed, 1 thread, 8.1e6 -> 8.3e6 particle-steps/s).

    chunk_max[c] = (max |x - x0|^2 since the last build, max |dt v|^2 this step) over chunk c
    (non-finite values count as +inf so that they trigger the rebuild and its guard).

    ``init``: also start the next force sum, f = m g [N], t = 0 (what
    :func:`~tpmsflow.dem.forces.compute_forces` does first with ``init``), once the kicks have
    used the old forces: one parallel region and one sweep over f, t per step fewer (see
    :func:`advance`; measured on the 10k falling lattice of ``compare_peers.py``, 1 core:
    3.07e7 -> 3.21e7 particle-steps/s, 2 cores within noise).
    """
    size = (n + N_CHUNKS - 1) // N_CHUNKS
    for c in prange(N_CHUNKS):
        dmax = 0.0
        smax = 0.0
        for i0 in range(c * size, min(n, (c + 1) * size)):
            i = np.uint64(i0)  # unsigned: no negative-index wraparound per access
            km = hm[i]
            kr = hr[i]
            if kick_first:
                for a in range(3):
                    v[i, a] += km * f[i, a]
                    w[i, a] += kr * t[i, a]
            for a in range(3):
                v[i, a] += km * f[i, a]
                w[i, a] += kr * t[i, a]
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


@njit(parallel=True, cache=CACHE, error_model="numpy")
def sleep_pass(n, v, w, f, t, hm, hr, mass, rad, dt, quiet, nsleep, sleep2, init, gx, gy, gz):
    """Sleeping particles' bookkeeping after a drift made with ``init`` False (a pass of its
    own, run only when sleeping is on: the same test inside :func:`initial_integrate`, behind a
    run-time flag, made that pass without sleeping 8.3 -> 11.3 ns per particle, 10k bed,
    1 thread, in one process, best of 11; as a pass of its own, 8.3 / 8.3 ns).

    ``quiet[i]`` counts the consecutive steps after whose drift free particle i moved slower
    than sqrt(``sleep2``) [m s-1], in translation (|v|) and in rotation (|w| r, ``rad`` [m]),
    with a net force (``f``, the force its kicks used) of at most ``SLEEP_NET_FORCE`` x its
    weight (gravity ``gx, gy, gz``). When it reaches ``nsleep`` the particle falls asleep:
    v = w = 0 and kick factors 0, so no kick and no drift moves it, and
    :func:`~tpmsflow.dem.forces._list_forces` skips its contacts with other sleeping (and
    frozen) particles. The force kernel marks it woken (``nsleep + 1``) when an awake particle
    hits it; this pass then wakes it (counter 0, kick factors back) without its having been
    kicked with the incomplete force of the step it slept through: its first kick is the final
    half kick of the next step, after a force evaluation with all its contacts. ``init``: then
    start the next force sum (what :func:`initial_integrate` does with ``init``).
    """
    g2 = gx * gx + gy * gy + gz * gz
    for i0 in prange(n):
        i = np.uint64(i0)
        f2 = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2]
        _sleep_or_wake(i, v, w, hm, hr, mass, rad, dt, quiet, nsleep, sleep2, f2, g2)
        if init:
            _start_sum(i, mass, f, t, gx, gy, gz)


@njit(parallel=True, cache=CACHE, error_model="numpy")
def final_integrate(n, v, w, f, t, hm, hr):
    """Second half kick (``hm``, ``hr``: :func:`kick_factors`)."""
    for i0 in prange(n):
        i = np.uint64(i0)
        km = hm[i]
        kr = hr[i]
        for a in range(3):
            v[i, a] += km * f[i, a]
            w[i, a] += kr * t[i, a]


@njit(cache=CACHE)
def advance(nsteps, step0, n, p, box, walls, ff, fw, work, gx, gy, gz, dt, rebuild_d2, guard_s2,
            quiet, nsleep, sleep2, frame=None):
    """Run up to ``nsteps`` whole steps without leaving compiled code: the n free particles
    ``p`` in the box ``box``, their contacts with each other (``ff``) and with the frozen
    ``walls`` (``fw``), dealt to the threads by ``work`` (the bundles of
    :mod:`tpmsflow.dem.bundles`); gravity (gx, gy, gz) [m s-2]; ``dt`` [s]. A particle's drift
    since the last rebuild beyond sqrt(``rebuild_d2``) [m] stops the loop for a rebuild; a step
    beyond sqrt(``guard_s2``) [m] for the stability guard.

    Returns (steps started, status). On ``STATUS_REBUILD`` / ``STATUS_STEP_GUARD`` the last
    step stopped after its drift: the caller rebuilds (or raises), then computes forces and
    the final half kick of that step itself.

    ``frame`` (nsteps, 9): a moving cell frame's table (``tpmsflow.frame``), row s at the force
    time of step ``step0 + s + 1``: its g - a replaces (gx, gy, gz), and where Ω or dΩ/dt is
    non-zero :func:`~tpmsflow.dem.forces.frame_forces` adds the rotating frame's terms. None:
    gravity alone (pruned when Numba compiles; never together with sleeping).

    ``quiet``, ``nsleep``, ``sleep2``: sleeping (:func:`sleep_pass`); ``quiet`` None: off.
    """
    x, v, w, f, t, hm, hr, mass, x0 = p.x, p.v, p.w, p.f, p.t, p.hm, p.hr, p.mass, p.x0
    lo, hi, exit_step, exit_face, chunk_max = box.lo, box.hi, box.exit_step, box.exit_face, work.chunk_max
    for s in range(nsteps):
        step = step0 + s + 1
        # from the second step on, the previous step's final half kick is fused in here
        if quiet is not None:  # (quiet None: pruned when Numba compiles)
            initial_integrate(n, x, v, w, f, t, hm, hr, mass, x0, dt, step, lo, hi,
                              exit_step, exit_face, chunk_max, s > 0, False)
            sleep_pass(n, v, w, f, t, hm, hr, mass, p.rad, dt, quiet, nsleep, sleep2, True,
                       gx, gy, gz)
        elif frame is not None:  # (frame None: pruned when Numba compiles)
            initial_integrate(n, x, v, w, f, t, hm, hr, mass, x0, dt, step, lo, hi,
                              exit_step, exit_face, chunk_max, s > 0, True, frame[s, 0],
                              frame[s, 1], frame[s, 2])
            turning = False
            for c in range(3, 9):
                if frame[s, c] != 0.0:
                    turning = True
            if turning:
                frame_forces(n, x, v, w, p.rad, mass, f, t, frame[s, 3:6], frame[s, 6:9])
        else:
            initial_integrate(n, x, v, w, f, t, hm, hr, mass, x0, dt, step, lo, hi,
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
        compute_forces(n, p, walls, ff, fw, work, gx, gy, gz, dt, False, False, quiet, nsleep,
                       sleep2, False)
    if nsteps > 0:
        final_integrate(n, v, w, f, t, hm, hr)  # the last step's final half kick
    return nsteps, STATUS_DONE
