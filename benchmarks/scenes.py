"""Benchmark scenes shared by bench_engine.py, compare_peers.py, bench_scene.py,
profile_rebuilds.py and step_cost.py."""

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
    walls = frozen_box_walls((-a, -a, -a), (a, a, a), d)
    allpos = np.concatenate([pos, walls])
    kind = np.concatenate([np.full(len(pos), FREE), np.full(len(walls), FROZEN)])
    state = make_state(allpos, d / 2, kind=kind)
    return state, np.full(3, -a - 3 * d), np.full(3, a + 3 * d)


def cell_simulation(path, kc=0.0, threads=1, skin_over_d=None, **options):
    """A ``Simulation`` of a carved TPMS cell (NetCDF of ``tpmsflow.tpms.carve``): powder free,
    shell frozen, box = the cube [-L/2, L/2]^3, SPEC material with cohesion ``kc`` [J m-3],
    Δt = SPEC's, skin ``skin_over_d`` x the largest diameter (None: the engine's default).
    ``options`` go to ``Simulation`` (measurement switches). Returns (sim, L [m])."""
    import xarray as xr

    from tpmsflow import params
    from tpmsflow.dem import Material, Simulation

    with xr.open_dataset(path) as cell:
        cell = cell.load()
    L = float(cell.attrs["L"])
    a = L / 2
    kind = np.where(cell["kind"].values == 1, FROZEN, FREE)
    st = make_state(cell["position"].values, cell["radius"].values, kind=kind)
    if skin_over_d is not None:
        options["skin"] = skin_over_d * 2.0 * float(cell["radius"].values.max())
    sim = Simulation(st, (-a,) * 3, (a,) * 3, Material(cohesion=kc), dt=params.DT,
                     n_threads=threads, **options)
    return sim, L


def add_cell_arguments(ap):
    """The command-line options of the scripts that run a carved cell (``cell_simulation``)."""
    ap.add_argument("--cell", required=True, help="carved cell NetCDF (tpmsflow.tpms.carve)")
    ap.add_argument("--t-star", type=float, default=1.0, help="run length [t*]")
    ap.add_argument("--kc", type=float, default=0.0, help="[J m-3]")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--skin-over-d", type=float, default=None,
                    help="Verlet skin / d [1] (default: the engine's)")


def time_rebuilds(sim):
    """Time this ``Simulation`` instance's neighbour rebuilds from now on: returns a dict whose
    ``"s"`` [s] and ``"n"`` accumulate (reset them between measurements)."""
    import time

    spent = {"s": 0.0, "n": 0}
    rebuild = sim._rebuild

    def timed():
        t0 = time.perf_counter()
        rebuild()
        spent["s"] += time.perf_counter() - t0
        spent["n"] += 1

    sim._rebuild = timed  # this instance only
    return spent
