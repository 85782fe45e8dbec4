"""The force driver: the forces and torques of the contacts in the neighbour lists on the
free particles (:func:`compute_forces`), by the contact law of
:func:`~tpmsflow.dem.contact.pair_force`.

Threading: the force kernel runs the half list's units of one parity at a time (see
:mod:`tpmsflow.dem.partition`). No races, no atomics, and the result does not depend on the
number of threads. Within a unit the list entries are processed in batches of ``BATCH`` whose
contact law runs as SIMD code (:func:`_list_forces`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .constants import BATCH, PREFETCH_AHEAD
from .contact import P_GN, P_GSTAR, P_GT, P_KC, P_MU, P_YSTAR, pair_force
from .lists import _near
from .partition import unit_group
from ._sources import cache_ok
from .prefetch import prefetch, prefetch_w

#: the digest of the sibling sources these kernels compile in (their globals and the functions
#: they inline or call; listed in ``_sources.KERNEL_MODULES``), see :mod:`tpmsflow.dem._sources`.
#: Numba's on-disk cache is keyed on this file alone, so this line is what tells it that one of
#: those changed (``python -m tpmsflow.kernel_sources --write`` records it; a test checks it)
SOURCES_DIGEST = "1d15c7bb4b8a424a"
CACHE = cache_ok(__name__, SOURCES_DIGEST)


@njit(inline="always")
def _start_sum(i, mass, f, t, gx, gy, gz):
    """Particle i's force sum starts at its weight m g [N], its torque at 0."""
    f[i, 0] = mass[i] * gx
    f[i, 1] = mass[i] * gy
    f[i, 2] = mass[i] * gz
    t[i, 0] = 0.0
    t[i, 1] = 0.0
    t[i, 2] = 0.0


@njit(parallel=True, cache=CACHE)
def _init_forces(n, mass, f, t, ovl, gx, gy, gz, track):
    for i in prange(n):
        _start_sum(i, mass, f, t, gx, gy, gz)
        if track:
            ovl[i] = 0.0


@njit(inline="always")
def _cross(ax, ay, az, bx, by, bz):
    """a × b, by components."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(parallel=True, cache=CACHE)
def frame_forces(n, x, v, w, rad, mass, f, t, om, dom):
    """Add the rotating cell frame's fictitious forces and torques to the started sums
    (docs/model.md §7): -m [Ω×(Ω×x) + 2 Ω×v + Ω̇×x] and (2/5) m r² [-Ω×ω - Ω̇], with ``om`` Ω
    [rad s-1] and ``dom`` dΩ/dt [rad s-2], (3,) in the cell frame; x, v, ω the positions and
    the (half-step) velocities and spins. The uniform part (g - a) is the start sum's gravity."""
    ox, oy, oz = om[0], om[1], om[2]
    ax, ay, az = dom[0], dom[1], dom[2]
    for i in prange(n):
        xi, yi, zi = x[i, 0], x[i, 1], x[i, 2]
        cx, cy, cz = _cross(ox, oy, oz, xi, yi, zi)                   # Ω×x
        ccx, ccy, ccz = _cross(ox, oy, oz, cx, cy, cz)                # Ω×(Ω×x)
        kx, ky, kz = _cross(ox, oy, oz, v[i, 0], v[i, 1], v[i, 2])    # Ω×v
        ex, ey, ez = _cross(ax, ay, az, xi, yi, zi)                   # Ω̇×x
        m = mass[i]
        f[i, 0] -= m * (ccx + 2.0 * kx + ex)
        f[i, 1] -= m * (ccy + 2.0 * ky + ey)
        f[i, 2] -= m * (ccz + 2.0 * kz + ez)
        inertia = 0.4 * m * rad[i] * rad[i]
        sx, sy, sz = _cross(ox, oy, oz, w[i, 0], w[i, 1], w[i, 2])    # Ω×ω
        t[i, 0] -= inertia * (sx + ax)
        t[i, 1] -= inertia * (sy + ay)
        t[i, 2] -= inertia * (sz + az)


# rows of a batch's scratch block (``scr[slot]``, row r at [r * BATCH, (r + 1) * BATCH)):
# the contact law's inputs ...
_DX, _RI, _RJ, _MI, _MJ, _VR, _WI, _WJ, _H0 = 0, 3, 4, 5, 6, 7, 10, 13, 16
# ... and its results: force on i, torques on i and j, spring, overlap, normal force
_F, _TI, _TJ, _H, _DELTA, _FN = 19, 22, 25, 28, 31, 32
#: rows of the float scratch block of one batch
N_SCRATCH = 33
# rows of the integer block (``sci[slot]``): i, j, list entry k of each contact; the entries
# whose contact ended (``touch`` set, not in contact now)
_I, _J, _K, _E = 0, 1, 2, 3
#: rows of the integer scratch block of one batch
N_SCRATCH_INT = 4


@njit(cache=CACHE, error_model="numpy", fastmath={"contract"})
def _batch_law(s, cnt, ystar, gstar, cn, ct, mu, kc, dt, frozen):
    """The contact law of the first ``cnt`` contacts of a scratch block ``s``.

    One loop over contiguous rows without branches: LLVM compiles it to SIMD code (4 contacts
    per AVX2 instruction; checked in the assembly: ``vsqrtpd``, ``vdivpd``). The row offsets
    are compile-time multiples of ``BATCH``, which lets LLVM prove that the result rows do not
    overlap the input rows (with a run-time row stride it did not vectorise). Measured on a
    synthetic batch: 15.9 ns per contact scalar, 5.5 ns vectorised. ``frozen``: partner j is a
    frozen particle (infinitely heavy: m* = m_i).

    Kept a function of its own: inlined into the units' ``prange`` body too (bitwise the
    same, still SIMD) it saved a call per batch only where batches hold no contact (falling
    10k lattice, force kernel 18.0 / 16.3 -> 15.8 / 15.4 ns per particle; dense beds 64.5 ->
    64.3, 87.2 -> 85.8 ns) and made the first compilation of the engine ~10 s longer.
    """
    for c0 in range(cnt):
        c = np.uint64(c0)
        mi = s[_MI * BATCH + c]
        mj = s[_MJ * BATCH + c]
        ms = mi if frozen else mi * mj / (mi + mj)
        fx, fy, fz, qx, qy, qz, hx, hy, hz, delta, fn = pair_force(
            s[_DX * BATCH + c], s[(_DX + 1) * BATCH + c], s[(_DX + 2) * BATCH + c],
            s[_RI * BATCH + c], s[_RJ * BATCH + c], ms,
            s[_VR * BATCH + c], s[(_VR + 1) * BATCH + c], s[(_VR + 2) * BATCH + c],
            s[_WI * BATCH + c], s[(_WI + 1) * BATCH + c], s[(_WI + 2) * BATCH + c],
            s[_WJ * BATCH + c], s[(_WJ + 1) * BATCH + c], s[(_WJ + 2) * BATCH + c],
            s[_H0 * BATCH + c], s[(_H0 + 1) * BATCH + c], s[(_H0 + 2) * BATCH + c],
            ystar, gstar, cn, ct, mu, kc, dt)
        # torque -c n x F_t on both (n and F_t both flip sign seen from j)
        ci = s[_RI * BATCH + c] - 0.5 * delta
        cj = s[_RJ * BATCH + c] - 0.5 * delta
        s[_F * BATCH + c] = fx
        s[(_F + 1) * BATCH + c] = fy
        s[(_F + 2) * BATCH + c] = fz
        s[_TI * BATCH + c] = -ci * qx
        s[(_TI + 1) * BATCH + c] = -ci * qy
        s[(_TI + 2) * BATCH + c] = -ci * qz
        s[_TJ * BATCH + c] = -cj * qx
        s[(_TJ + 1) * BATCH + c] = -cj * qy
        s[(_TJ + 2) * BATCH + c] = -cj * qz
        s[_H * BATCH + c] = hx
        s[(_H + 1) * BATCH + c] = hy
        s[(_H + 2) * BATCH + c] = hz
        s[_DELTA * BATCH + c] = delta
        s[_FN * BATCH + c] = fn


@njit(inline="always")
def _record(rec, k, s, c):
    """Contact record of list entry k from scratch column c: overlap, normal force, |F|."""
    fx = s[_F * BATCH + c]
    fy = s[(_F + 1) * BATCH + c]
    fz = s[(_F + 2) * BATCH + c]
    rec[k, 0] = s[_DELTA * BATCH + c]
    rec[k, 1] = s[_FN * BATCH + c]
    rec[k, 2] = math.sqrt(fx * fx + fy * fy + fz * fz)


@njit(inline="always")
def _both_asleep(quiet, i, j, nsleep, frozen):
    """Free particle i asleep and its partner j asleep too (a frozen partner counts as asleep)."""
    if quiet[i] < nsleep:
        return False
    return frozen or quiet[j] >= nsleep


@njit(inline="always")
def _wake(quiet, i, j, nsleep, wake2, vx, vy, vz):
    """In a free-free contact of relative velocity (vx, vy, vz) [m s-1] faster than
    sqrt(wake2), an asleep particle touched by an awake one is marked woken."""
    if vx * vx + vy * vy + vz * vz > wake2:
        if quiet[i] >= nsleep and quiet[j] < nsleep:
            quiet[i] = nsleep + 1
        elif quiet[j] >= nsleep and quiet[i] < nsleep:
            quiet[j] = nsleep + 1


@njit(inline="always", error_model="numpy", fastmath={"contract"})
def _list_forces(k0, k1, rows, nb, hist, touch, rec, x, v, w, rad, mass, xs, vs, ws, rads, masss,
                 f, t, ovl, s, si, coef, dt, record, track, frozen, quiet, nsleep, wake2):
    """The contacts of list entries [k0, k1) (entry k pairs particle ``rows[k]`` with
    ``nb[k]``), in batches of ``BATCH`` entries.

    Each batch: (1) distance test of every entry, (2) in the same loop, the contacts' entry
    numbers compacted (branch-free: every entry is stored, the count advances for a contact),
    and those of the contacts that ended (``touch[k]`` set, not in contact now), while
    ``touch[k]`` becomes the entry's contact flag; (3) the contacts' state copied into the
    scratch block ``s``, the ended contacts' springs zeroed (and at a recorded step the
    batch's records), so that entries not in contact end with a zero spring; an entry whose
    flag is 0 has a zero spring already (the invariant :func:`~tpmsflow.dem.history.touch_flags`
    starts from) and is not stored to; (4) the contact law of the
    whole batch as SIMD code (:func:`_batch_law`); (5) the results added to i (and subtracted
    from j, or nothing for a frozen partner: the same value, so Newton's third law holds
    bitwise) in entry order, springs written back. The partners are ``xs, vs, ws, rads,
    masss`` (``vs, ws, masss`` unused when ``frozen``).

    Sleeping particles (``quiet`` an array, see :func:`~tpmsflow.dem.integrate.sleep_pass`;
    ``quiet[i] >= nsleep``: i is asleep): an entry whose two particles are asleep (or an asleep
    particle and a frozen one) is skipped like one not in contact, its spring kept, except at
    a recorded step (``record``), where it is evaluated for the contact table only (no force,
    spring or overlap written: the state stays that of an unrecorded step, so that where a run
    is cut into blocks changes nothing). An asleep
    particle in a contact whose relative velocity exceeds sqrt(``wake2``) [m s-1] with an awake
    one is marked woken (``quiet = nsleep + 1``; it stays asleep for the rest of this force
    evaluation). ``quiet`` None (sleeping off): Numba compiles the kernel without any of this
    (its dead-branch pruning of ``is None`` tests), i.e. the code of the engine without
    sleeping. Measured against a copy of that engine in one process (1 thread, best of 11):
    10k SJKR bed 69.4 / 69.7 ns per particle, falling 10k lattice 17.0 / 17.1 ns. (A copy is
    the fair baseline: the installed package against a copy of itself differed by up to 4 %.)

    Measured (1 thread, alternating with the row-by-row scalar kernel it replaced, which
    evaluated each contact as its entry was met, branching on contact and on sliding):
    force kernel alone on the flowing L = 40 d cell 86-89 -> 64.6-65.5 ns per particle-step;
    on a settled bed, whose branches the scalar kernel predicted well, 80 -> 72.7 ns (10k
    SJKR bed of ``benchmarks/step_cost.py``). With (1) and (2) as two loops the falling 10k
    lattice (no contacts) lost 10-15 %; fused, it runs as before (3.1-3.2e7 particle-steps/s).
    Tried: gathering row by row as entries are met (76-78 ns against 60-62 for the batch
    test first, prototype); copying every entry's spring in loop (1) instead of the contacts'
    in (3) (falling lattice 2.7e7 against 3.0-3.2e7).

    Inlined into the ``prange`` body of :func:`_unit_forces` (which carries the same
    ``error_model`` and ``fastmath`` flags, so the code and the results are bitwise the same)
    instead of called twice per unit: Numba compiles a ``prange`` body with its arrays marked
    non-aliasing when it finds no aliases, and the ~20 arrays are not passed per call.
    Measured (this kernel alone, 1 thread, 11 alternating rounds in one process, best):
    settled 10k SJKR bed 71.0 -> 67.3 ns per particle, 10^6 bed 89.9 -> 85.7 ns, falling 10k
    lattice 20.8 / 18.7 -> 17.7 / 17.6 ns (two runs); first compilation ~5 s longer (a first
    Simulation with an empty cache: 25.8 -> 30.9 s, and 29.6-31.6 -> 36.5 s in a second
    measurement).

    Free-free entries prefetch the state (x, v, w) and sums (f, t) of the partner
    ``PREFETCH_AHEAD`` entries on (:mod:`~tpmsflow.dem.prefetch`; values unchanged bitwise): on
    beds whose data no longer fit the caches the kernel waited on those loads (the gather of
    v, w and the scatter to f, t; prefetching x alone gained nothing). Measured in
    ``constants.py`` and ``benchmarks/README.md`` (2026-12-19, morning): 10^6 bed 144 -> 130
    ns per particle (kernel alone), whole steps 10^6 / 10^4 1.36-1.46x -> 1.23-1.29x.
    """
    ystar, gstar, mu, kc = coef[P_YSTAR], coef[P_GSTAR], coef[P_MU], coef[P_KC]
    cn, ct = coef[P_GN], coef[P_GT]
    for kb in range(k0, k1, BATCH):
        ke = min(kb + BATCH, k1)
        # (1) distance tests, (2) the contacts' entries compacted (branch-free)
        cnt = 0
        cend = 0
        for q0 in range(kb, ke):
            q = np.uint64(q0)
            i = np.uint64(rows[q])
            j = np.uint64(nb[q])
            if PREFETCH_AHEAD > 0 and not frozen:  # (pruned when Numba compiles otherwise)
                # the partner PREFETCH_AHEAD entries on: its state and sums on their way in
                jj = np.uint64(nb[np.uint64(min(q0 + PREFETCH_AHEAD, k1 - 1))])
                prefetch(xs, jj)
                prefetch(vs, jj)
                prefetch(ws, jj)
                prefetch_w(f, jj)
                prefetch_w(t, jj)
            si[_K, cnt] = q0
            si[_E, cend] = q0
            near = int(_near(x, i, xs, j, rad[i] + rads[j]))
            was = int(touch[q])
            if quiet is not None:  # (pruned when sleeping is off)
                # a sleeping contact keeps its spring and its flag
                keep = int(_both_asleep(quiet, i, j, nsleep, frozen))
                if not record:
                    near *= 1 - keep
                cend += was * (1 - near) * (1 - keep)
                touch[q] = near | (was * keep)
            else:
                cend += was * (1 - near)
                touch[q] = near
            cnt += near
        # (3) gather
        for c0 in range(cnt):
            c = np.uint64(c0)
            k = np.uint64(si[_K, c])
            i = np.uint64(rows[k])
            j = np.uint64(nb[k])
            si[_I, c] = i
            si[_J, c] = j
            for a in range(3):
                s[(_DX + a) * BATCH + c] = x[i, a] - xs[j, a]
                s[(_H0 + a) * BATCH + c] = hist[k, a]
                s[(_WI + a) * BATCH + c] = w[i, a]
            s[_RI * BATCH + c] = rad[i]
            s[_RJ * BATCH + c] = rads[j]
            s[_MI * BATCH + c] = mass[i]
            if frozen:
                for a in range(3):
                    s[(_VR + a) * BATCH + c] = v[i, a]
                    s[(_WJ + a) * BATCH + c] = 0.0
            else:
                s[_MJ * BATCH + c] = masss[j]
                for a in range(3):
                    s[(_VR + a) * BATCH + c] = v[i, a] - vs[j, a]
                    s[(_WJ + a) * BATCH + c] = ws[j, a]
        # the springs of the contacts that ended are zeroed (those of open entries are zero
        # already; the contacts' are all written in (5))
        for e0 in range(cend):
            q = np.uint64(si[_E, e0])
            for a in range(3):
                hist[q, a] = 0.0
        if record:
            for q in range(kb, ke):
                for a in range(3):
                    rec[q, a] = 0.0
        # (4) the contact law, SIMD
        _batch_law(s, cnt, ystar, gstar, cn, ct, mu, kc, dt, frozen)
        # (5) scatter
        for c0 in range(cnt):
            c = np.uint64(c0)
            i = np.uint64(si[_I, c])
            j = np.uint64(si[_J, c])
            k = np.uint64(si[_K, c])
            if quiet is not None and record and _both_asleep(quiet, i, j, nsleep, frozen):
                _record(rec, k, s, c)  # in the table only: the same state as unrecorded
                continue
            for a in range(3):
                f[i, a] += s[(_F + a) * BATCH + c]
                t[i, a] += s[(_TI + a) * BATCH + c]
                hist[k, a] = s[(_H + a) * BATCH + c]
            if not frozen:
                for a in range(3):
                    f[j, a] -= s[(_F + a) * BATCH + c]
                    t[j, a] += s[(_TJ + a) * BATCH + c]
                if quiet is not None:
                    _wake(quiet, i, j, nsleep, wake2, s[_VR * BATCH + c],
                          s[(_VR + 1) * BATCH + c], s[(_VR + 2) * BATCH + c])
            if track:
                o = s[_DELTA * BATCH + c] / (s[_RI * BATCH + c] + s[_RJ * BATCH + c])
                ovl[i] = max(ovl[i], o)
                if not frozen:
                    ovl[j] = max(ovl[j], o)
            if record:
                _record(rec, k, s, c)


@njit(parallel=True, cache=CACHE, error_model="numpy", fastmath={"contract"})
def _unit_forces(phase, units, uwork, x, v, w, rad, mass, f, t, ovl, xw, radw, offf, nbf,
                 rowf, histf, touchf, offw, nbw, roww, histw, touchw, pff, pfw, dt, record, track,
                 recf, recw, scr, sci, quiet, nsleep, wake2):
    """Contacts of the units of one parity (``phase``): units 2u + phase never write the same
    particle, so they run in parallel; a unit's rows are contiguous, so its free-free and its
    free-frozen entries are two entry ranges.

    The phase's units are dealt to ``G`` = min(scratch slots, units) groups of consecutive
    units with about equal work (``uwork[u]``: particles, entries and contacts, see
    :func:`~tpmsflow.dem.partition.work_cost`; it only decides who evaluates a unit), one group per
    thread (the caller gives one slot per thread: :func:`scratch`; Numba's
    ``get_num_threads()`` here would stop the kernels from being cached), each with its own
    scratch blocks ``scr[g]``, ``sci[g]``. Which thread evaluates a unit changes neither what
    it adds nor the order: each unit's sums are those of its own entries in entry order, and
    units of a phase write disjoint particles, so the result is the same bitwise for any
    thread count. On the 10k falling lattice of ``compare_peers.py``, Numba's static split of
    the old 16 units (8 per phase, 4 to each of 2 threads; 1-3 layers of 338 particles each)
    left one thread 13 % more work than the mean in one phase; see ``N_UNITS`` for the
    measured scaling.

    Measured on the dense settled 50k bed (k_c = 0, 1 thread, this kernel alone, quiet VM),
    in the row-by-row kernel before the batches: row indices as unsigned integers
    (``np.uint64``: Numba skips the negative-index wraparound on every access) 121 -> 105 ns
    per particle-step; ``error_model="numpy"`` with ``fastmath={"contract"}`` 131 -> 121 ns.
    Both are kept in :func:`_list_forces`.
    """
    nu = units.shape[0] - 1
    nph = (nu - phase + 1) // 2
    ng = min(scr.shape[0], nph)
    total = 0
    for uu in range(nph):
        total += uwork[2 * uu + phase]
    for g in prange(ng):
        s = scr[g]
        si = sci[g]
        done = 0  # work of the phase's units before uu
        for uu in range(nph):
            u = 2 * uu + phase
            c = uwork[u]
            grp = unit_group(ng, done, c, total)
            done += c
            if grp != g:
                continue
            _list_forces(offf[units[u]], offf[units[u + 1]], rowf, nbf, histf, touchf, recf, x,
                         v, w, rad, mass, x, v, w, rad, mass, f, t, ovl, s, si, pff, dt, record,
                         track, False, quiet, nsleep, wake2)
            _list_forces(offw[units[u]], offw[units[u + 1]], roww, nbw, histw, touchw, recw, x,
                         v, w, rad, mass, xw, v, w, radw, mass, f, t, ovl, s, si, pfw, dt, record,
                         track, True, quiet, nsleep, wake2)


@njit(cache=CACHE)
def compute_forces(n, p, walls, ff, fw, work, gx, gy, gz, dt, record, track, quiet, nsleep,
                   wake2, init=True, rot=None):
    """Forces ``p.f`` [N] and torques ``p.t`` [N m] on the n free particles ``p``
    (:class:`~tpmsflow.dem.bundles.Free`) from their contacts with each other (the half list
    ``ff``) and with the frozen particles ``walls`` (the list ``fw``; both
    :class:`~tpmsflow.dem.bundles.Entries`), the units and scratch of ``work``
    (:class:`~tpmsflow.dem.bundles.Work`), gravity (gx, gy, gz) [m s-2], time step ``dt`` [s].
    With ``track``, ``ovl[i] = max delta/(r_i+r_j)`` over i's contacts (what the overlap guard reads; the time
    loop skips it between guard checks: measured +10 %, 9.2e6 -> 1.0e7 particle-steps/s on the
    dense 50k bed, 1 thread).

    Free-free pairs come from the half list (each evaluated once; the force on j is the exact
    negative of the force on i, so Newton's third law holds bitwise); ``units`` (see
    :func:`~tpmsflow.dem.partition.force_units`) are processed even ones in parallel, then odd
    ones, so the sum on each particle is taken in the same order for any thread count;
    ``uwork`` (m,) int64: the work of each unit, by which they are dealt to the threads
    (:func:`~tpmsflow.dem.partition.unit_work`; any values give the same result bitwise).
    When ``record`` is true, ``ff.rec[k]``/``fw.rec[k]`` get (delta [m], normal force [N], |F|
    [N]) of list entry k (delta = 0 for entries not in contact). ``work.scr``, ``work.sci``:
    scratch blocks, (slots, N_SCRATCH * BATCH) float and (slots, N_SCRATCH_INT, BATCH) int64,
    one slot per thread that may run the kernel (:func:`scratch`).

    Measured (dense settled 50k bed, k_c = 0, 1 thread, quiet VM): the half list with unit
    phases replaced a full list evaluated from both sides: forces 222 -> 134 ns per
    particle-step, whole run 4.12e6 -> 6.62e6 particle-steps/s (1 thread), 7.94e6 -> 1.24e7 (2).

    ``init`` False: f and t already hold m g and 0 (set by
    :func:`~tpmsflow.dem.integrate.initial_integrate`), and ``ovl`` is not reset (only valid
    without ``track``).

    ``rot`` (6,) [Ω, dΩ/dt] of a rotating cell frame (:func:`frame_forces`, added after the
    start sum with ``init``); None: none (pruned when Numba compiles).

    ``quiet``, ``nsleep``, ``wake2``: sleeping particles
    (:func:`~tpmsflow.dem.integrate.sleep_pass`, :func:`_list_forces`); ``quiet`` None: none.
    """
    # BATCH is compiled into the kernels: scratch of another size (a stale on-disk cache after
    # an edit of constants.py) must not be written past its end
    scr, sci = work.scr, work.sci
    if (sci.shape[2] != BATCH or sci.shape[1] != N_SCRATCH_INT
            or scr.shape[1] != N_SCRATCH * BATCH or sci.shape[0] < 1
            or scr.shape[0] != sci.shape[0]):
        raise ValueError("force-kernel scratch does not match the compiled BATCH/units")
    if init:
        _init_forces(n, p.mass, p.f, p.t, p.ovl, gx, gy, gz, track)
        if rot is not None:
            frame_forces(n, p.x, p.v, p.w, p.rad, p.mass, p.f, p.t, rot[:3], rot[3:])
    # the parallel kernel takes the arrays one by one (see tpmsflow.dem.bundles)
    for phase in range(2):
        _unit_forces(phase, work.units, work.uwork, p.x, p.v, p.w, p.rad, p.mass, p.f, p.t,
                     p.ovl, walls.x, walls.rad, ff.off, ff.nb, ff.row, ff.hist, ff.touch,
                     fw.off, fw.nb, fw.row, fw.hist, fw.touch, ff.coef, fw.coef, dt, record,
                     track, ff.rec, fw.rec, scr, sci, quiet, nsleep, wake2)


def scratch(slots):
    """Scratch blocks of the force kernel for up to ``slots`` threads (one per thread: the
    kernel runs on at most that many; zeroed, so that no stale non-finite value ever enters
    the SIMD law)."""
    slots = max(int(slots), 1)
    return (np.zeros((slots, N_SCRATCH * BATCH)), np.zeros((slots, N_SCRATCH_INT, BATCH),
                                                             np.int64))
