"""Benchmark scenes shared by bench_engine.py, compare_peers.py, step_cost.py and
thread_scaling.py: FCC blocks above a frozen floor, boxes of frozen spheres, relaxed random
packs in such a box, and those packs settled to rest (kept as checkpoints in ``--cache``)."""

from __future__ import annotations

import numpy as np

from tpmsflow.dem import FREE, FROZEN, make_state
from tpmsflow.params import D_PARTICLE


def fcc_block(nx, ny, nz, spacing, jitter, seed=0, d=D_PARTICLE):
    """FCC lattice of nearest-neighbour distance ``spacing`` x d [1], jittered by <= jitter x d.

    Returns positions [m] with the lowest sphere bottoms at z = 0 and x, y >= 0.
    """
    rng = np.random.default_rng(seed)
    a = spacing * d * np.sqrt(2.0)  # cubic cell edge
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    ii, jj, kk = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    cells = np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=1)
    pos = (cells[:, None, :] + base[None, :, :]).reshape(-1, 3) * a
    pos += rng.uniform(-jitter, jitter, pos.shape) * d
    pos -= pos.min(axis=0)
    pos += d / 2
    return pos


def floor_of_frozen(xmax, ymax, z, d=D_PARTICLE):
    """A square layer of frozen spheres (spacing d) covering [0, xmax] x [0, ymax] at height z."""
    xs = np.arange(-d, xmax + 2 * d, d)
    ys = np.arange(-d, ymax + 2 * d, d)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)


def settling_pack(n_target, seed=0, d=D_PARTICLE, spacing=1.08, jitter=0.03):
    """~n_target free spheres in an FCC block (solid fraction ~0.59) above a frozen floor.

    Returns (state, box_lo, box_hi): the box leaves room on every side so nothing leaves it.
    """
    # block with roughly square footprint, height ~ 1.2 x width
    per = max(1, round((n_target / 4 / 1.2) ** (1 / 3)))
    nx = ny = per
    nz = max(1, round(n_target / (4 * nx * ny)))
    free = fcc_block(nx, ny, nz, spacing, jitter, seed, d)
    free[:, 2] += d  # above the floor centres at z = 0 (floor top at d/2)
    floor = floor_of_frozen(free[:, 0].max(), free[:, 1].max(), 0.0, d)
    pos = np.concatenate([free, floor])
    kind = np.concatenate([np.full(len(free), FREE), np.full(len(floor), FROZEN)])
    state = make_state(pos, d / 2, kind=kind)
    lo = pos.min(axis=0) - 5 * d
    hi = pos.max(axis=0) + 5 * d
    return state, lo, hi


def frozen_box_walls(lo, hi, d=D_PARTICLE, top=False):
    """Square lattices (spacing d) of frozen spheres one diameter outside [lo, hi] (so a free
    centre anywhere in [lo, hi] does not overlap them): floor, four sides, and optionally a lid.
    Returns (M, 3) positions [m]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    walls = []
    for axis in range(3):
        sides = [(lo[axis] - d)] + ([hi[axis] + d] if (axis < 2 or top) else [])
        a, b = [ax for ax in range(3) if ax != axis]
        ua = np.arange(lo[a] - d, hi[a] + 1.5 * d, d)
        ub = np.arange(lo[b] - d, hi[b] + 1.5 * d, d)
        ga, gb = np.meshgrid(ua, ub, indexing="ij")
        for c in sides:
            p = np.empty((ga.size, 3))
            p[:, axis], p[:, a], p[:, b] = c, ga.ravel(), gb.ravel()
            walls.append(p)
    w = np.concatenate(walls)
    # drop duplicates along the edges
    key = np.round(w / (1e-3 * d)).astype(np.int64)
    _, idx = np.unique(key, axis=0, return_index=True)
    return w[np.sort(idx)]


def random_pack_in_box(n_target, seed=0, d=D_PARTICLE, cache=None):
    """A relaxed random packing (phi = 0.62, tpmsflow.packing) of ~n_target spheres in a cube,
    inside an open-topped box of frozen spheres; gravity makes it a dense settled bed.

    Returns (state, box_lo, box_hi). Packings are cached as .npz under ``cache``.
    """
    from pathlib import Path

    from tpmsflow.packing import make_packing
    from tpmsflow.params import PHI

    L = (n_target * np.pi / (6 * PHI)) ** (1 / 3) * d
    cache = Path(cache or Path(__file__).resolve().parent / ".cache")
    f = cache / f"pack_{n_target}_{seed}.npz"
    if f.exists():
        pos = np.load(f)["position"]
    else:
        ds = make_packing(L, d=d, seed=seed)
        pos = ds["position"].values
        cache.mkdir(parents=True, exist_ok=True)
        np.savez(f, position=pos)
    a = L / 2
    lo, hi = np.full(3, -a), np.full(3, a)
    walls = frozen_box_walls(lo, hi, d)
    allpos = np.concatenate([pos, walls])
    kind = np.concatenate([np.full(len(pos), FREE), np.full(len(walls), FROZEN)])
    state = make_state(allpos, d / 2, kind=kind)
    return state, lo - 3 * d, hi + 3 * d


def median_speed(sim):
    """Median speed of the free particles still in the box [m s-1]."""
    return float(np.median(np.linalg.norm(sim.snapshot()["velocity"], axis=1)))


def settled_simulation(st, lo, hi, kc, steps, speed, max_steps, stem, block=1000, threads=1):
    """A ``Simulation`` (``threads`` Numba threads) of the bed ``st`` (SJKR ``kc`` [J m-3],
    dt = 1 us) run ``steps`` steps, then on in blocks of ``block`` steps until the median speed
    of its free particles is at most ``speed`` [m s-1] at two checks in a row, ``block`` steps
    apart (0: ``steps`` only). Raises RuntimeError if that takes more than ``max_steps``.

    Why: the random packing is dropped into its box and falls, then compacts; a bed of 10^6
    (~96 d tall) takes several times longer to come to rest than one of 10^4 (~21 d), and
    until then its particles move faster and trigger more neighbour rebuilds. Measured
    (2026-12-20, SJKR 35 kJ/m3): after 1000 steps both beds still fall as a block (median speed
    9.7 / 9.8 mm/s, g x 1 ms); after 2000 steps 7.6 mm/s at 10^4, 19.6 mm/s at 10^6; the 10^4
    bed 1.4 / 0.63 mm/s after 4000 / 6000 steps. Timing such beds after a fixed number of steps
    compares a bed at rest with one still compacting. Two checks in a row, not one: a bed
    still at rest before it starts to fall (a few steps in: ~g t) or a ringing one at a slow
    instant (the 10^6 bed swung between 1.3 and 9.4 mm/s) passes a single check.

    The settled bed is kept as a checkpoint ``<stem>_kc<kc>_v<speed>x2_s<steps>.npz``
    (:meth:`Simulation.save`) and loaded from there by later runs with the same settings (the
    engine's results do not depend on the thread count, so neither does the checkpoint).
    """
    import time
    from pathlib import Path

    from tpmsflow.dem import Material, Simulation
    from tpmsflow.dem.run import CheckpointError

    path = Path(f"{stem}_kc{kc:g}_v{speed:g}x2_s{steps}.npz")
    mat = Material(cohesion=kc)
    if path.exists():
        try:
            sim = Simulation.load(path, material=mat, n_threads=threads)[0]
        except CheckpointError as exc:  # e.g. written by an engine with another layout
            print(f"{exc}: settling the bed again", flush=True)
        else:
            sim.run(100)  # kernels loaded and the first rebuild done outside the timings
            print(f"settled bed loaded from {path} and run 100 steps (step {sim.step}, median "
                  f"speed {median_speed(sim) * 1e3:.2f} mm/s)", flush=True)
            return sim
    sim = Simulation(st, lo, hi, mat, dt=1e-6, n_threads=threads)
    sim.run(steps)
    t0 = time.perf_counter()
    now = median_speed(sim)
    below = 0  # checks in a row at or below ``speed``
    while speed > 0:
        below = below + 1 if now <= speed else 0
        if below == 2:
            break
        if sim.step + block > max_steps:
            raise RuntimeError(f"the bed of {sim.n_free} is not settled after {sim.step} steps "
                               f"(median speed {now * 1e3:.2f} mm/s, wanted <= "
                               f"{speed * 1e3:g} mm/s at two checks {block} steps apart); "
                               f"raise --settle-max ({max_steps})")
        print(f"settling N = {sim.n_free}: step {sim.step}, median speed {now * 1e3:.2f} mm/s "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
        sim.run(block)
        now = median_speed(sim)
    print(f"settled N = {sim.n_free} after {sim.step} steps: median speed {now * 1e3:.2f} mm/s; "
          f"kept as {path}", flush=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    sim.save(path)
    return sim


def add_settle_arguments(ap, settle=1000):
    """The options of the scripts that time a settled bed (:func:`settled_bed`)."""
    from pathlib import Path

    ap.add_argument("--settle", type=int, default=settle,
                    help="steps every bed is settled at least (dt = 1 us)")
    ap.add_argument("--settled", type=float, default=1e-3, metavar="V",
                    help="then settle on in blocks of 1000 steps until the median speed of the "
                         "free particles is at most V [m s-1] at two checks in a row (0: "
                         "--settle steps only)")
    ap.add_argument("--settle-max", type=int, default=60000,
                    help="give up settling after this many steps (the run stops)")
    ap.add_argument("--cache", type=Path, default=Path(__file__).resolve().parent / ".cache",
                    help="folder for the settled beds (checkpoints, reused by later runs)")


def check_settle_arguments(ap, args):
    """Refuse settling options that cannot work, naming the values (``ap.error``)."""
    if args.settled < 0 or args.settle < 0 or args.settle_max < args.settle:
        ap.error(f"--settle {args.settle}, --settled {args.settled:g} m/s, --settle-max "
                 f"{args.settle_max}: need --settle >= 0, --settled >= 0 and --settle-max >= "
                 "--settle")


def settled_bed(n, kc, args, threads=1, prog="benchmark", bed=None):
    """(initial state, box lo, hi, settled ``Simulation``) of the bed of
    :func:`random_pack_in_box` with ~n particles (``bed``: that function's (state, lo, hi), if
    the caller built it already), settled as the options of :func:`add_settle_arguments` in
    ``args`` say (:func:`settled_simulation`); a bed that does not settle within
    ``--settle-max`` stops the script with the message."""
    import sys

    st, lo, hi = random_pack_in_box(n) if bed is None else bed
    try:
        sim = settled_simulation(st, lo, hi, kc, args.settle, args.settled, args.settle_max,
                                 args.cache / f"settled_{n}_0", threads=threads)
    except RuntimeError as exc:
        sys.exit(f"{prog}: {exc}")
    return st, lo, hi, sim
