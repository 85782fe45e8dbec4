"""Cost per particle-step against N, with the rebuilds timed apart (issue 5, flat cost).

The SJKR 35 kJ/m3 bed of ``bench_engine.py`` (dense random pack settling in a frozen box),
1 thread, settled (at least ``--settle`` steps, then until the median speed of its particles
is at most ``--settled`` at two checks 1000 steps apart: see :func:`scenes.settled_simulation`;
settled on all of Numba's threads, the result is the same; the settled beds are kept in
``--cache`` for later runs), then ``--repeats`` x ``--steps`` steps; prints ns per
particle-step, the rebuilds' share and the rest. Give N several times (e.g. 10000 1000000
10000) to see the machine's drift between cases. ``NxK`` is a bed of K x K cubes of ~N side by
side: ~K^2 N particles at the depth of the N bed (a cube bed of 10^6 is 4.6x as deep as one of
10^4, and its particles hold 7 % more list entries under the greater load). Before 2026-12-20
the beds were timed after 1000 steps, while both were still falling and compacting
(``--settled 0`` gives that back).

    python benchmarks/step_cost.py 10000 1000000 10000 200000
    python benchmarks/step_cost.py 10000 1000000 200000 --interleave --repeats 7
    python benchmarks/step_cost.py 1000000 --ranges 2000 10000 50000 200000 1000000
    python benchmarks/step_cost.py 10000 1000000 --parts --repeats 7
    python benchmarks/step_cost.py 10000 10000x10 --interleave --repeats 9   # 10^6, 10^4's depth
    python benchmarks/step_cost.py 1000000 --blocks 1024,4 512,4 2048,4 --repeats 5
    python benchmarks/step_cost.py 10000 1000000 --springs --repeats 11
    python benchmarks/step_cost.py 10000 1000000 --state --repeats 11
    python benchmarks/step_cost.py 10000 1000000 --lists --repeats 9

With ``--interleave`` the summary also gives each case's ratio to the first case round by
round (each round's blocks follow one another within minutes), the median of those and their
range: on a host whose speed drifts over the run, this is steadier than the ratio of medians.
Each round is bracketed by two probes of what one core streams from memory now (a
read-modify-write pass over ``PROBE_MB`` MB, far beyond the caches; GB/s): on a shared VM the
beds that stream from memory slow down with the other guests' memory traffic and the 10^4
bed, which runs from the caches, much less (2026-12-19: 10^6 / 10^4 1.22 in a quiet stretch,
1.51 half an hour later). The summary repeats the ratios over the rounds whose lower probe
reached ``--quiet`` x the best probe of the run. The probe does not see CPU time taken by
other guests: when the first case's own blocks swing (the 10^4 bed ran 85-152 ns in one
such run), no gate makes the run usable.

``--ranges``: where memory becomes the limit. The force kernel alone (forces, torques, springs;
no drift, no rebuild) on the rows of a range of m particles in the middle of one settled bed of
N, each range evaluated ``--reps`` times in a row, so that a range whose data fits the caches
runs from them; the ranges alternate over ``--repeats`` rounds. Same bed, same rows, same
physics per particle: the growth of the cost with m is the memory system alone.

``--parts``: where a step's time goes, bed by bed, the beds alternating over ``--repeats``
rounds: whole steps (blocks of ``--steps`` steps of ``Simulation.run``, rebuilds included),
the force kernel alone on the engine's own units, and the drift pass alone (half kicks,
drift, exit flags, the next force sum started: what the time loop runs before the force
kernel), each part repeated on the same state, which is restored after each round. Each
round is bracketed by the memory probes of ``--interleave``; the summary gives each part's
ratio to the first bed's round by round, over all rounds and over the quiet ones, and the
ratio of the fastest blocks (each bed's best, and its 25th percentile): the other guests of a
shared host only ever slow a block down, so these come nearest to a quiet host's ratio (as
the fastest blocks of ``thread_scaling.py``).

``--blocks BC,SL ...``: the blocked cell order's parameters (``neighbors.BLOCK_CELLS``,
``SLAB_LAYERS``; the first pair is the reference) on this host's caches. One bed of N is
settled, then re-created from its settled positions and velocities once per pair (springs
start from zero in each, the same for all) and run 200 steps; the pairs then alternate over
``--repeats`` rounds: the force kernel alone (the engine's units) and a block of ``--steps``
whole steps. Grids with at most ``neighbors.LAYER_CELLS`` cells per layer are not blocked
(the 10^4 bed): give a bed large enough.

``--springs``: what the springs' bytes cost the force kernel. The force kernel alone (the
engine's units) on each bed, its free-free springs held four ways in turn: float64 (n, 3), the
engine's 24 B per entry; float32 (n, 3), 12 B; float64 (n, 6), 48 B (the first 3 columns
used); float32 (n, 6), 24 B (the float32 conversions at the engine's stride). The kernel is
generic in the springs' dtype and row stride; the engine itself keeps float64 (n, 3). The beds
and the layouts alternate over ``--repeats`` rounds; the summary gives each layout's median and
its ratio to the engine's layout round by round.

``--state``: what the layout of the particles' state costs the force kernel. The force kernel
alone (the engine's units) on each bed, the free particles' x, v, w (read) and f, t (written)
held in turn as the engine's arrays (one array each, "structure of arrays"), as fresh copies
of those (page-aligned, the same layout), and with a particle's vectors side by side in rows:
x | v, w | f, t in rows of 32, 64 and 64 B (each row within one cache line), or x, v, w | f, t
in rows of 96 and 48 B. Radius and mass stay arrays of their own. Every array keeps the
engine's type, so the same compiled kernel runs on each layout (see :func:`state_layout`); a
partner's vectors then lie in 3-4 cache lines instead of 5 arrays. The beds and the layouts
alternate over ``--repeats`` rounds; the summary gives each layout's median and its ratio to
the engine's arrays round by round.

``--lists``: which particle of a pair the half list lists it under. Each bed runs as two
Simulations from one state: the engine's (each pair under its later particle, partners
behind the row) and one whose lists are turned around after every rebuild (under the earlier
particle, partners ahead: the engine before 2026-12-20; ``neighbors.transposed_half_list``,
the same force units, which stay race-free). Timed in turn over ``--repeats`` rounds: the force
kernel alone and a block of ``--steps`` whole steps, the time spent turning the lists around
taken off the second's blocks. The two runs compute the same physics in another summation
order, so they drift apart by rounding over the blocks.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenes import (add_settle_arguments, bed_argument, check_settle_arguments,  # noqa: E402
                    settled_bed, time_rebuilds, two_counts)

from tpmsflow.dem import Simulation, neighbors  # noqa: E402
from tpmsflow.dem.state import State  # noqa: E402
from tpmsflow.dem.integrate import compute_forces, initial_integrate  # noqa: E402

#: bytes the force kernel reads per particle (x, v, w, f, t, radius, mass) and per list entry
#: (row, partner, contact flag, spring): what ``--ranges`` reports as a range's data
STATE_BYTES = 5 * 3 * 8 + 2 * 8
ENTRY_BYTES = 4 + 4 + 1 + 3 * 8
_NO_REC = np.zeros((0, 3))
#: size of the memory-bandwidth probe's buffer [MB]: ~10x the largest L3 met here (32 MB)
PROBE_MB = 256


@njit(cache=True)
def _stream(buf, passes):
    for _ in range(passes):
        for i in range(buf.shape[0]):
            buf[i] = buf[i] * 0.999999 + 1e-9


def bandwidth(buf, passes=2):
    """What one thread streams from memory now [GB/s]: read-modify-write passes over ``buf``
    (each byte read and written once per pass)."""
    t0 = time.perf_counter()
    _stream(buf, passes)
    return 2 * buf.nbytes * passes / (time.perf_counter() - t0) / 1e9


def probed_rounds(repeats, one_round, summary, quiet):
    """``one_round(r)`` for r < ``repeats``, each round between two memory probes
    (:func:`bandwidth`, the lower one kept); then ``summary(rounds)`` over all rounds and over
    the rounds whose probe reached ``quiet`` x the best probe of the run."""
    buf = np.ones(PROBE_MB * 2**20 // 8)
    bandwidth(buf, 1)  # compiled and the buffer's pages touched outside the probes
    probes = []
    for r in range(repeats):
        before = bandwidth(buf)
        one_round(r)
        probes.append(min(before, bandwidth(buf)))
        print(f"round {r}: memory probe (lower of before / after) {probes[-1]:.1f} GB/s",
              flush=True)
    best = max(probes)
    quiet_rounds = [r for r, b in enumerate(probes) if b >= quiet * best]
    for rounds, label in ((list(range(repeats)), "all rounds"),
                          (quiet_rounds, f"quiet rounds (memory probe >= {quiet:g} x the best, "
                                         f"{best:.1f} GB/s)")):
        print(f"{label} ({len(rounds)} of {repeats} rounds; memory probe median "
              f"{np.median([probes[r] for r in rounds]):.1f} GB/s):", flush=True)
        summary(rounds)


def _measure(sim, spent, steps):
    """One block of ``steps`` steps: (wall per particle-step [ns], rebuilds, rebuild time per
    particle-step [ns], per rebuilt particle [ns])."""
    spent.update(s=0.0, n=0)
    p0 = sim.particle_steps
    t0 = time.perf_counter()
    sim.run(steps)
    wall = time.perf_counter() - t0
    ps = sim.particle_steps - p0
    each = spent['s'] / max(spent['n'], 1) / sim.n_free * 1e9
    return wall / ps * 1e9, spent['n'], spent['s'] / ps * 1e9, each


def _name(sim):
    """How the summaries name a bed: ``N = <free particles>``, and the cubes of a tiled bed
    (``settle`` in :func:`main` sets ``_bench_name``)."""
    return getattr(sim, "_bench_name", f"N = {sim.n_free}")


def _line(sim, m):
    entries = (sim.nbf.size + sim.nbw.size) / sim.n_free
    return (f"{_name(sim)}: {m[0]:.1f} ns per particle-step; {m[1]} rebuilds, {m[2]:.1f} ns "
            f"per particle-step ({m[3]:.0f} ns per particle each); the rest {m[0] - m[2]:.1f} ns; "
            f"{entries:.2f} list entries per particle, {m[0] / entries:.1f} ns per entry")


def _range_forces(sim, units, uwork=None):
    """The force kernel on the rows of ``units`` (bounds, as ``Simulation.units``) only, sums
    added to f, t (no reset); ``uwork`` the units' work (None: one unit)."""
    uwork = np.ones(units.shape[0] - 1, np.int64) if uwork is None else uwork
    compute_forces(sim.n_free, sim.x, sim.v, sim.w, sim.radius, sim.mass, sim.f, sim.t, sim.ovl,
                   sim.xw, sim.radw, sim.offf, sim.nbf, sim.rowf, sim.histf, sim.touchf, sim.offw,
                   sim.nbw, sim.roww, sim.histw, sim.touchw, units, uwork,
                   sim.pff, sim.pfw, sim.g[0], sim.g[1], sim.g[2], sim.dt, False, False, _NO_REC,
                   _NO_REC, sim._scr, sim._sci, None, 0, 0.0, False)


#: what a force evaluation writes: the sums, springs and contact flags
FORCE_OUTPUTS = ("f", "t", "histf", "histw", "touchf", "touchw")


@contextlib.contextmanager
def restored(sim, names=FORCE_OUTPUTS):
    """The arrays ``names`` of ``sim`` hold their values of now again on leaving (copied in
    place, into the arrays ``sim`` holds then)."""
    saved = {k: getattr(sim, k).copy() for k in names}
    try:
        yield
    finally:
        for k, v in saved.items():
            getattr(sim, k)[...] = v


def _timed_forces(sim, units, uwork, count):
    """Seconds per call of the force kernel on ``units`` (:func:`_range_forces`): one call
    untimed (the data in the caches, if it fits), then ``count`` timed; the sums, springs and
    contact flags are restored afterwards, so that the state stays the bed's."""
    with restored(sim):
        _range_forces(sim, units, uwork)
        t0 = time.perf_counter()
        for _ in range(count):
            _range_forces(sim, units, uwork)
        return (time.perf_counter() - t0) / count


def ranges(sim, sizes, repeats, reps):
    """``--ranges``: ns per particle of the force kernel on ranges of ``sizes`` particles,
    each evaluated ``reps`` times in a row (0: ~2e6 particle evaluations per range)."""
    n = sim.n_free
    out = {}
    for r in range(repeats):
        for m in sizes:
            a = (n - m) // 2
            units = np.array([a, a + m], np.int64)
            k = int(sim.offf[a + m] - sim.offf[a] + sim.offw[a + m] - sim.offw[a])
            mb = (m * STATE_BYTES + k * ENTRY_BYTES) / 2**20
            count = int(reps) if reps > 0 else max(2, int(2e6 // m))
            each = _timed_forces(sim, units, None, count) / m * 1e9
            out.setdefault(m, []).append(each)
            print(f"round {r}: rows of {m} particles ({k / m:.2f} entries each, {mb:.1f} MB of "
                  f"state + lists + springs): force kernel {each:.1f} ns per particle", flush=True)
    ref = None
    for m, v in out.items():
        med = float(np.median(v))
        ref = ref or med
        print(f"{m} particles: median {med:.1f} ns per particle ({med / ref:.2f} x the first "
              f"range)", flush=True)


def parts(beds, repeats, steps, quiet):
    """``--parts``: ns per particle of whole steps (blocks of ``steps``: long enough to hold
    the rebuilds in proportion), of the force kernel alone and of the drift pass alone on each
    settled bed of ``beds``, the beds alternating, ``repeats`` rounds, each round bracketed by
    two memory probes (:func:`bandwidth`). The summary gives each part's median and, for the
    beds after the first, each part's ratio to the first bed's round by round (median and
    range), over all rounds and again over the rounds whose lower probe reached ``quiet`` x the
    run's best, and the ratio of the beds' fastest blocks (best, 25th percentile)."""
    out = {}

    def one_round(r):
        for sim, spent in beds:
            n = sim.n_free
            cnt = max(3, int(3e6 // n))
            def forces():  # the engine's units; the sums added to f, t (the drift pass resets)
                _range_forces(sim, sim.units, sim.uwork)

            def drift():  # the pass the time loop runs first in each step (kicks fused)
                initial_integrate(n, sim.x, sim.v, sim.w, sim.f, sim.t, sim._hm, sim._hr,
                                  sim.mass, sim.x0, sim.dt, sim.step + 1, sim.lo, sim.hi,
                                  sim.exit_step, sim.exit_face, sim._chunk_max, True, True,
                                  sim.g[0], sim.g[1], sim.g[2])

            row = out.setdefault(_name(sim), {"steps": [], "force kernel": [],
                                              "drift pass": []})
            with restored(sim, ("x", "v", "w", "exit_step", "exit_face") + FORCE_OUTPUTS):
                for name, fn in (("force kernel", forces), ("drift pass", drift)):
                    fn()
                    t0 = time.perf_counter()
                    for _ in range(cnt):
                        fn()
                    row[name].append((time.perf_counter() - t0) / cnt / n * 1e9)
            row["steps"].append(_measure(sim, spent, steps)[0])
            print(f"round {r}: {_name(sim)}: "
                  + ", ".join(f"{k} {v[-1]:.1f}" for k, v in row.items()) + " ns per particle",
                  flush=True)

    def summary(rounds):
        first = next(iter(out.values()))
        for name, row in out.items():
            med = {k: float(np.median([v[r] for r in rounds])) for k, v in row.items()}
            rest = med["steps"] - med["force kernel"] - med["drift pass"]
            print(f"  {name}: medians " + ", ".join(f"{k} {v:.1f}" for k, v in med.items())
                  + f" ns per particle; steps less the two parts {rest:.1f} ns (rebuilds, the "
                  "recorded last step, guard checks)", flush=True)
            if row is first:
                continue
            ratios = []
            for k, v in row.items():
                paired = [v[r] / first[k][r] for r in rounds]
                ratios.append(f"{k} {np.median(paired):.3f} ({min(paired):.3f}-"
                              f"{max(paired):.3f})")
            print(f"    round by round against {next(iter(out))}: " + ", ".join(ratios),
                  flush=True)
            fast = []
            for k, v in row.items():
                mine, ref = [v[r] for r in rounds], [first[k][r] for r in rounds]
                fast.append(f"{k} {min(mine) / min(ref):.3f} (25th percentiles "
                            f"{np.percentile(mine, 25) / np.percentile(ref, 25):.3f})")
            print(f"    fastest blocks against {next(iter(out))}'s: " + ", ".join(fast),
                  flush=True)

    probed_rounds(repeats, one_round, summary, quiet)


#: the springs' layouts of ``--springs``: name -> (dtype, columns)
SPRING_LAYOUTS = {"float64 x 3 (24 B, the engine's)": (np.float64, 3),
                  "float32 x 3 (12 B)": (np.float32, 3),
                  "float64 x 6 (48 B)": (np.float64, 6),
                  "float32 x 6 (24 B)": (np.float32, 6)}


def spring_layout(hist, dtype, cols):
    """A copy of the springs ``hist`` (k, 3) as ``dtype`` with ``cols`` >= 3 columns, the first
    three holding the springs (rounded to ``dtype``) and the rest zero."""
    if cols < hist.shape[1]:
        raise ValueError(f"a spring layout needs >= {hist.shape[1]} columns, got {cols}")
    out = np.zeros((hist.shape[0], cols), dtype)
    out[:, :hist.shape[1]] = hist
    return out


class EarlierLists(Simulation):
    """The engine with the free-free half list turned around after every rebuild: each pair
    listed under its earlier particle (``Simulation._turn_half_list``), as before
    2026-12-20. ``flip_seconds``: the time spent turning the lists around (for ``--lists`` to
    take off its blocks)."""

    flip_seconds = 0.0

    def _flip(self):
        t0 = time.perf_counter()
        self._turn_half_list()
        self._sync_touch()
        self._entry_rows()
        self.flip_seconds += time.perf_counter() - t0

    def _rebuild(self):
        self._flip()  # back under the later particle: what the rebuild's spring remap reads
        super()._rebuild()
        self._flip()


def lists(beds, repeats, steps, cache):
    """``--lists``: each bed as the engine runs it and as :class:`EarlierLists` from the same
    state (through a checkpoint in ``cache``), force kernel alone and whole steps, ns per
    particle, alternating over ``repeats`` rounds (see the module's text)."""
    pairs = []
    for sim, spent in beds:
        path = sim.save(cache / f".lists_{sim.n_free}.npz")
        try:
            early, _ = EarlierLists.load(path, sim.material, sim.wall_material, 1)
        finally:
            path.unlink()
        early._flip()
        early.flip_seconds = 0.0
        pairs.append((_name(sim), {"the engine's (later)": sim, "earlier particle": early}))
    out = {}
    for r in range(repeats):
        for bed, sims in pairs:
            line = []
            for name, s in (sims.items() if r % 2 == 0 else list(sims.items())[::-1]):
                n = s.n_free
                kernel = _timed_forces(s, s.units, s.uwork, max(3, int(3e6 // n))) / n * 1e9
                p0, f0 = s.particle_steps, getattr(s, "flip_seconds", 0.0)
                t0 = time.perf_counter()
                s.run(steps)
                spent_s = time.perf_counter() - t0 - (getattr(s, "flip_seconds", 0.0) - f0)
                whole = spent_s / (s.particle_steps - p0) * 1e9
                out.setdefault(bed, {}).setdefault(name, []).append((kernel, whole))
                line.append(f"{name}: force kernel {kernel:.1f}, whole steps {whole:.1f}")
            print(f"round {r}: {bed}: " + "; ".join(line) + " ns per particle", flush=True)
    for bed, row in out.items():
        ref = np.array(row["the engine's (later)"])
        got = np.array(row["earlier particle"])
        for c, what in enumerate(("force kernel", "whole steps")):
            q = ref[:, c] / got[:, c]
            print(f"  {bed}: {what}: the engine's lists {np.median(ref[:, c]):.1f}, turned "
                  f"around {np.median(got[:, c]):.1f} ns per particle (medians; best "
                  f"{ref[:, c].min():.1f} / {got[:, c].min():.1f}); round by round the engine's "
                  f"/ turned around {np.median(q):.3f} ({q.min():.3f}-{q.max():.3f})",
                  flush=True)


def _layout_summary(out, ref_name):
    """Each bed's layouts (``out``: bed -> layout -> ns per particle of each round, the
    reference layout first): median, best, and the median and range of the round-by-round
    ratios to the reference (``ref_name``)."""
    for bed, row in out.items():
        ref = np.array(next(iter(row.values())))
        print(f"  {bed}:", flush=True)
        for name, v in row.items():
            v = np.array(v)
            print(f"    {name}: median {np.median(v):.1f} ns per particle (best {v.min():.1f}); "
                  f"round by round {np.median(v / ref):.3f} x {ref_name} "
                  f"({(v / ref).min():.3f}-{(v / ref).max():.3f})", flush=True)


#: the state layouts of ``--state``: name -> None (the engine's arrays), "copies" (fresh
#: copies of them), or the rows of each group of vectors: ((width, names), ...), each group one
#: row of ``width`` float64 per particle holding its vectors side by side (radius and mass stay
#: arrays of their own)
STATE_LAYOUTS = {"the engine's arrays": None, "copies of them": "copies",
                 "rows x | v w | f t (32 + 64 + 64 B)": ((4, ("x",)), (8, ("v", "w")),
                                                         (8, ("f", "t"))),
                 "rows x v w | f t (96 + 48 B)": ((12, ("x", "v", "w")), (6, ("f", "t")))}
#: what ``--state`` lays out: the free particles' arrays the force kernel reads and writes
STATE_NAMES = ("x", "v", "w", "radius", "mass", "f", "t")


def _aligned(size, align=4096):
    """``size`` float64 (zeros) whose first one starts at a multiple of ``align`` B."""
    buf = np.zeros(size + align // 8, np.float64)
    off = (-buf.ctypes.data % align) // 8
    return buf[off:off + size]


def state_layout(sim, kind):
    """The arrays :data:`STATE_NAMES` of ``sim``, copied into the layout ``kind`` (a value of
    :data:`STATE_LAYOUTS`): name -> array, holding the same values.

    In the row layouts the vector k of a group of width W is the C-contiguous (n, W) array
    that starts 3k float64 into the group's buffer: the kernel reads and writes its columns
    0-2 only, so every array keeps the type of the engine's (float64, 2-D, C) and the same
    compiled kernel runs on each layout; only where the data lie changes."""
    a = {k: getattr(sim, k) for k in STATE_NAMES}
    n = a["x"].shape[0]
    if kind is None:
        return a
    out = {k: _aligned(v.size).reshape(v.shape) for k, v in a.items()}
    if kind != "copies":
        for width, names in kind:
            if width < 3 * len(names):
                raise ValueError(f"a row of {width} float64 cannot hold {len(names)} vectors")
            buf = _aligned(n * width + width)  # the last vector's view ends 3k past n rows
            for k, name in enumerate(names):
                out[name] = np.ndarray((n, width), np.float64, buffer=buf, offset=24 * k)
    for k, v in out.items():
        if v.ndim == 2:
            v[:, :3] = a[k]
        else:
            v[...] = a[k]
    return out


@contextlib.contextmanager
def state_in(sim, arrays):
    """``sim`` holds ``arrays`` (name -> array, :func:`state_layout`) in place of its own
    state arrays while inside; its own ones again on leaving."""
    own = {k: getattr(sim, k) for k in arrays}
    try:
        for k, v in arrays.items():
            setattr(sim, k, v)
        yield
    finally:
        for k, v in own.items():
            setattr(sim, k, v)


def state(beds, repeats):
    """``--state``: ns per particle of the force kernel alone on each bed with its state in
    each of :data:`STATE_LAYOUTS`, beds and layouts alternating over ``repeats`` rounds (see
    the module's text)."""
    layouts = [{name: state_layout(sim, kind) for name, kind in STATE_LAYOUTS.items()}
               for sim, _ in beds]
    out = {}
    for r in range(repeats):
        for (sim, _), lays in zip(beds, layouts):
            n = sim.n_free
            cnt = max(3, int(3e6 // n))
            line = []
            for name, arrays in lays.items():
                with state_in(sim, arrays):
                    each = _timed_forces(sim, sim.units, sim.uwork, cnt) / n * 1e9
                out.setdefault(_name(sim), {}).setdefault(name, []).append(each)
                line.append(f"{name} {each:.1f}")
            print(f"round {r}: {_name(sim)}: force kernel " + ", ".join(line)
                  + " ns per particle", flush=True)
    _layout_summary(out, "the engine's arrays")


def springs(beds, repeats):
    """``--springs``: ns per particle of the force kernel alone on each bed with its free-free
    springs in each of :data:`SPRING_LAYOUTS`, beds and layouts alternating over ``repeats``
    rounds (see the module's text)."""
    out = {}
    for r in range(repeats):
        for sim, _ in beds:
            n = sim.n_free
            cnt = max(3, int(3e6 // n))
            engine = sim.histf
            line = []
            try:
                for name, (dtype, cols) in SPRING_LAYOUTS.items():
                    sim.histf = spring_layout(engine, dtype, cols)
                    each = _timed_forces(sim, sim.units, sim.uwork, cnt) / n * 1e9
                    out.setdefault(_name(sim), {}).setdefault(name, []).append(each)
                    line.append(f"{name} {each:.1f}")
            finally:
                sim.histf = engine
            print(f"round {r}: {_name(sim)}: force kernel " + ", ".join(line)
                  + " ns per particle", flush=True)
    _layout_summary(out, "the engine's layout")


def recreated(sim, st, lo, hi, material, pairs):
    """The settled ``sim`` (from state ``st`` in the box [lo, hi]) re-created with each
    (block cells, slab layers) of ``pairs`` and run 200 steps: pair -> ``Simulation``."""
    where = {int(p): k for k, p in enumerate(st.pid)}
    rows = np.array([where[int(p)] for p in sim.pid], np.int64)
    x, v, w = st.x.copy(), st.v.copy(), st.w.copy()
    x[rows], v[rows], w[rows] = sim.x, sim.v, sim.w
    settled = State(x, v, w, st.radius.copy(), st.mass.copy(), st.kind.copy(), st.pid.copy())
    layer = int(sim.grid.nc[0] * sim.grid.nc[1])
    if layer <= neighbors.LAYER_CELLS:
        print(f"note: {layer} cells per z-layer <= LAYER_CELLS = {neighbors.LAYER_CELLS}: this "
              "grid is ordered z-major whatever the pairs (give a larger bed)", flush=True)
    kept_globals = neighbors.BLOCK_CELLS, neighbors.SLAB_LAYERS
    sims = {}
    try:
        for bc, sl in pairs:
            neighbors.BLOCK_CELLS, neighbors.SLAB_LAYERS = bc, sl
            s = Simulation(settled, lo, hi, material, dt=sim.dt, n_threads=1)
            s.run(200)
            sims[(bc, sl)] = s
            print(f"blocks of {bc} cells, slabs of {sl} layers: {len(s.grid.slabs) - 1} slabs, "
                  f"{s.units.shape[0] - 1} force units", flush=True)
    finally:
        neighbors.BLOCK_CELLS, neighbors.SLAB_LAYERS = kept_globals
    return sims


def blocks(sim, st, lo, hi, material, pairs, repeats, steps):
    """``--blocks``: the settled ``sim`` (from state ``st`` in the box [lo, hi]) re-created with
    each (block cells, slab layers) of ``pairs`` (:func:`recreated`); force kernel alone and
    whole steps, ns per particle, the pairs alternating over ``repeats`` rounds, each against
    the first pair."""
    sims = recreated(sim, st, lo, hi, material, pairs)
    out = {}
    for r in range(repeats):
        for key in (list(sims) if r % 2 == 0 else list(sims)[::-1]):
            s = sims[key]
            kernel = _timed_forces(s, s.units, s.uwork, 3) / s.n_free * 1e9
            p0 = s.particle_steps
            t0 = time.perf_counter()
            s.run(steps)
            whole = (time.perf_counter() - t0) / (s.particle_steps - p0) * 1e9
            out.setdefault(key, []).append((kernel, whole))
            print(f"round {r}: blocks {key[0]}, slabs {key[1]}: force kernel {kernel:.1f}, whole "
                  f"steps {whole:.1f} ns per particle", flush=True)
    ref = out[tuple(pairs[0])]
    for (bc, sl), got in out.items():
        med = [float(np.median([g[c] for g in got])) for c in range(2)]
        rel = [float(np.median([g[c] / f[c] for g, f in zip(got, ref)])) for c in range(2)]
        print(f"blocks {bc}, slabs {sl}: medians force kernel {med[0]:.1f}, whole steps "
              f"{med[1]:.1f} ns per particle; round by round against blocks {pairs[0][0]}, "
              f"slabs {pairs[0][1]}: {rel[0]:.3f}, {rel[1]:.3f}", flush=True)


def _pair(text):
    """``BC,SL`` of ``--blocks``: two integers >= 1."""
    return two_counts(text, ",", "BLOCK_CELLS,SLAB_LAYERS, e.g. 1024,4",
                      "block cells and slab layers")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("n", type=bed_argument, nargs="+", metavar="N[xK]",
                    help="beds: N, the cube bed of ~N particles, or NxK, K x K such cubes side "
                         "by side (~K^2 N particles at the depth of the N bed)")
    add_settle_arguments(ap)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kc", type=float, default=35e3, help="[J m-3]")
    ap.add_argument("--interleave", action="store_true",
                    help="build every case first, then take the repeats in turn (case 1, 2, .., "
                         "1, 2, ..), so that the machine's drift falls on all cases alike; "
                         "prints each case's median and its ratio to the first case's")
    ap.add_argument("--ranges", type=int, nargs="+", metavar="M",
                    help="time the force kernel on ranges of M particles of one bed of N (give "
                         "one N); each range --reps times in a row, --repeats rounds")
    ap.add_argument("--parts", action="store_true",
                    help="whole steps, the force kernel alone and the drift pass alone on each "
                         "bed, the beds alternating over --repeats rounds")
    ap.add_argument("--blocks", type=_pair, nargs="+", metavar="BC,SL",
                    help="re-create one settled bed of N with each blocked cell order (block "
                         "cells, slab layers; the first is the reference) and time them in turn")
    ap.add_argument("--springs", action="store_true",
                    help="the force kernel alone on each bed with its springs as float64 / "
                         "float32 x 3 / 6 columns (12-48 B per entry), alternating")
    ap.add_argument("--state", action="store_true",
                    help="the force kernel alone on each bed with the particles' state as the "
                         "engine's arrays, copies, or vectors side by side in rows, alternating")
    ap.add_argument("--lists", action="store_true",
                    help="the force kernel alone and whole steps on each bed with the half "
                         "list as the engine builds it and turned around, alternating")
    ap.add_argument("--quiet", type=float, default=0.9,
                    help="--interleave, --parts: a round counts as quiet when its lower "
                         "bandwidth probe reached this fraction of the run's best probe (0-1]")
    ap.add_argument("--reps", type=int, default=0,
                    help="evaluations per range and round (0: ~2e6 particle evaluations)")
    args = ap.parse_args(argv)
    if not 0.0 < args.quiet <= 1.0:
        ap.error(f"--quiet = {args.quiet}: must be in (0, 1]")
    numba.set_num_threads(1)

    check_settle_arguments(ap, args)

    def settle(bed):
        """(the bed's initial state, box lo, hi, the settled Simulation): see
        :func:`scenes.settled_simulation`; settled on every thread Numba has (the engine's
        result does not depend on it), timed on 1."""
        n, k = bed
        out = settled_bed(n, args.kc, args, threads=numba.config.NUMBA_NUM_THREADS,
                          prog="step_cost.py", tiles=k)
        out[3].n_threads = 1
        if k > 1:
            out[3]._bench_name = f"N = {out[3].n_free} ({k} x {k} cubes of {n})"
        numba.set_num_threads(1)  # the kernels called directly (--parts, --ranges) too
        return out

    def timed_bed(n):
        sim = settle(n)[3]
        return sim, time_rebuilds(sim)

    if args.blocks:
        if len(args.n) != 1:
            ap.error(f"--blocks takes one bed size N, got {len(args.n)}: {args.n}")
        st, lo, hi, sim = settle(args.n[0])
        blocks(sim, st, lo, hi, sim.material, args.blocks, args.repeats, args.steps)
        return

    if args.ranges:
        if len(args.n) != 1:
            ap.error(f"--ranges takes one bed size N, got {len(args.n)}: {args.n}")
        sim, _ = timed_bed(args.n[0])
        for m in args.ranges:
            if not 1 <= m <= sim.n_free:
                ap.error(f"--ranges {m}: a range holds 1 .. {sim.n_free} particles (the bed)")
        ranges(sim, args.ranges, args.repeats, args.reps)
        return
    if args.lists:
        lists([timed_bed(n) for n in dict.fromkeys(args.n)], args.repeats, args.steps,
              args.cache)
        return
    if args.state:
        state([timed_bed(n) for n in dict.fromkeys(args.n)], args.repeats)
        return
    if args.springs:
        springs([timed_bed(n) for n in dict.fromkeys(args.n)], args.repeats)
        return
    if args.parts:
        parts([timed_bed(n) for n in dict.fromkeys(args.n)], args.repeats, args.steps,
              args.quiet)
        return
    if not args.interleave:
        for n in args.n:
            sim, spent = timed_bed(n)
            for _ in range(args.repeats):
                print(_line(sim, _measure(sim, spent, args.steps)), flush=True)
        return
    cases = [timed_bed(n) + ([],) for n in dict.fromkeys(args.n)]  # each size once

    def one_round(r):
        for sim, spent, out in cases:
            out.append(_measure(sim, spent, args.steps))
            print(f"round {r}: " + _line(sim, out[-1]), flush=True)

    def summary(rounds):
        ref = None
        first = [cases[0][2][r][0] for r in rounds]
        for sim, _, out in cases:
            got = [out[r][0] for r in rounds]
            med = float(np.median(got))
            entries = (sim.nbf.size + sim.nbw.size) / sim.n_free
            ref = ref or (med, med / entries)
            # each round's ratio to the first case's block of the same round (minutes apart,
            # not the whole run): less exposed to the host's drift than the ratio of medians
            paired = [g / f for g, f in zip(got, first)]
            print(f"  {_name(sim)}: median {med:.1f} ns per particle-step ({med / ref[0]:.2f} "
                  f"x the first case), {med / entries:.1f} ns per list entry "
                  f"({med / entries / ref[1]:.2f} x); round by round {np.median(paired):.2f} x "
                  f"the first case (median; {min(paired):.2f}-{max(paired):.2f})", flush=True)

    probed_rounds(args.repeats, one_round, summary, args.quiet)


if __name__ == "__main__":
    main()
