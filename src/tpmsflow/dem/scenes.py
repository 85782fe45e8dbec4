"""A small scene factory: the starting states that the tests and the benchmarks both build.

Used by the engine's tests (``tests/dem/``), the workflow-level tests of ``tests/`` (cells of a
few hand-placed spheres for :func:`tpmsflow.discharge.run_discharge`) and the benchmark scripts
(``benchmarks/scenes.py`` and the scripts that import it). They live in the package so that no
test imports another test module or ``benchmarks/``. A builder used by one test file only stays
in that file.

The scenes are deterministic (a fixed ``seed`` where they draw random numbers), and the tests
compare exact results of runs started from them: change one and those tests' measured values
change with it. The study's particles: diameter :data:`tpmsflow.params.D_PARTICLE` [m].
"""

from __future__ import annotations

import numpy as np

from ..params import D_PARTICLE
from .constants import FREE, FROZEN
from .state import make_state

# --- FCC blocks above a frozen floor; beds in a box of frozen spheres (tests and benchmarks)


def fcc_block(nx, ny, nz, spacing, jitter, seed=0, d=D_PARTICLE):
    """FCC lattice of nx x ny x nz cubic cells, nearest-neighbour distance ``spacing`` x d [1],
    every centre jittered by <= jitter x d [1] (uniform, ``seed``); d [m].

    Returns positions (4 nx ny nz, 3) [m] with the lowest sphere bottoms at z = 0 and x, y >= 0.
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
    """A square layer of sphere centres (spacing d [m]) covering [0, xmax] x [0, ymax] [m] at
    height z [m], with one spacing to spare on every side. Returns (M, 3) positions [m]."""
    xs = np.arange(-d, xmax + 2 * d, d)
    ys = np.arange(-d, ymax + 2 * d, d)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)


def settling_pack(n_target, seed=0, d=D_PARTICLE, spacing=1.08, jitter=0.03):
    """~n_target free spheres of diameter d [m] in an FCC block (:func:`fcc_block`, spacing
    and jitter in d; solid fraction ~0.59 at the defaults) above a frozen floor
    (:func:`floor_of_frozen`, centres at z = 0).

    Returns (state, box_lo, box_hi) [m]: the box leaves 5 d on every side, so nothing leaves it.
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
    """Square lattices (spacing d [m]) of frozen sphere centres one diameter outside [lo, hi]
    [m] (so a free centre anywhere in [lo, hi] does not overlap them): floor, four sides, and
    optionally a lid (``top``). Returns (M, 3) positions [m], each once."""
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
    """A relaxed random packing (phi = :data:`tpmsflow.params.PHI`, :mod:`tpmsflow.packing`,
    ``seed``) of ~n_target spheres of diameter d [m] in a cube centred on the origin, inside
    an open-topped box of frozen spheres (:func:`frozen_box_walls`); gravity makes it a dense
    settled bed.

    Returns (state, box_lo, box_hi) [m] (3 d beyond the cube). Making the packing takes
    minutes for a few thousand spheres: with ``cache`` (a folder) it is kept there as
    ``pack_<n_target>_<seed>.npz`` and read back by later calls; without, it is made anew.
    """
    from pathlib import Path

    from ..packing import make_packing
    from ..params import PHI

    L = (n_target * np.pi / (6 * PHI)) ** (1 / 3) * d
    f = None if cache is None else Path(cache) / f"pack_{n_target}_{seed}.npz"
    if f is not None and f.exists():
        pos = np.load(f)["position"]
    else:
        ds = make_packing(L, d=d, seed=seed)
        pos = ds["position"].values
        if f is not None:
            f.parent.mkdir(parents=True, exist_ok=True)
            np.savez(f, position=pos)
    a = L / 2
    lo, hi = np.full(3, -a), np.full(3, a)
    walls = frozen_box_walls(lo, hi, d)
    allpos = np.concatenate([pos, walls])
    kind = np.concatenate([np.full(len(pos), FREE), np.full(len(walls), FROZEN)])
    state = make_state(allpos, d / 2, kind=kind)
    return state, lo - 3 * d, hi + 3 * d


# --- engine-test scenes (tests/dem/, tests/test_atomic.py); spheres of diameter D_PARTICLE


def gas_in_frozen_box(n_side=10, speed=0.2, seed=0, walls=True):
    """n_side^3 free spheres (diameter d = :data:`~tpmsflow.params.D_PARTICLE`) on a loose
    cubic lattice filling [0, edge]^3 (spacing 1.6 d, edge = 1.6 d n_side [m], every centre
    jittered by <= 0.2 d) with random velocities (normal, rms speed ``speed`` [m s-1], total
    momentum zero; ``seed``), inside a closed box of frozen spheres (``walls=True``: square
    lattices of spacing 0.9 d on the six planes 0.5 d outside [0, edge]^3) or alone.

    Returns (state, box_lo, box_hi) [m]: the box is [-3 d, edge + 3 d]^3.
    """
    d, r = D_PARTICLE, D_PARTICLE / 2
    rng = np.random.default_rng(seed)
    spacing = 1.6 * d
    g = (np.arange(n_side) + 0.5) * spacing
    free = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    free += rng.uniform(-0.2, 0.2, free.shape) * d
    vel = rng.normal(0, speed / np.sqrt(3), free.shape)
    vel -= vel.mean(0)
    edge = n_side * spacing
    pos, kind, v = [free], [np.full(len(free), FREE)], [vel]
    if walls:
        s = np.arange(-0.5 * d, edge + 0.6 * d, 0.9 * d)
        a, b = np.meshgrid(s, s, indexing="ij")
        a, b = a.ravel(), b.ravel()
        faces = []
        for c in (-0.5 * d, edge + 0.5 * d):
            faces += [np.stack([np.full_like(a, c), a, b], 1), np.stack([a, np.full_like(a, c), b], 1),
                      np.stack([a, b, np.full_like(a, c)], 1)]
        wall = np.unique(np.round(np.concatenate(faces) / (1e-3 * d)).astype(np.int64), axis=0) * (1e-3 * d)
        pos.append(wall)
        kind.append(np.full(len(wall), FROZEN))
        v.append(np.zeros_like(wall))
    st = make_state(np.concatenate(pos), r, kind=np.concatenate(kind), velocity=np.concatenate(v))
    return st, (-3 * d,) * 3, (edge + 3 * d,) * 3


def draining_box(n_side=10, seed=1):
    """A loose block of n_side^3 free spheres (:func:`gas_in_frozen_box` without walls, rms
    speed 0.05 m s-1) in a box with nothing at its faces: under gravity they fall out through
    the floor. Returns (state, box_lo, box_hi) [m], the box [0, edge]^3 of the block."""
    st, lo, hi = gas_in_frozen_box(n_side, speed=0.05, seed=seed, walls=False)
    edge = np.asarray(hi) - 3 * D_PARTICLE
    return st, np.zeros(3), edge


def dense_pack(n_target=3000):
    """~n_target free spheres in a dense FCC block (spacing 1.0 d, jitter 0.02 d: neighbours
    all but touching) above a frozen floor: :func:`settling_pack` with those settings.
    Returns (state, box_lo, box_hi) [m]."""
    return settling_pack(n_target, spacing=1.0, jitter=0.02)


def frozen_shell_slab(layers=4, n=6):
    """A slab of ``layers`` layers of n x n frozen spheres (simple cubic, spacing d =
    :data:`~tpmsflow.params.D_PARTICLE`, 4 d thick by default) below z = 0, top layer centres
    at z = -d/2; returns positions (layers n^2, 3) [m] (the top-layer sphere under the origin
    is at (0, 0, -d/2))."""
    d, r = D_PARTICLE, D_PARTICLE / 2
    g = (np.arange(n) - n // 2) * d
    z = -r - d * np.arange(layers)
    a, b, c = np.meshgrid(g, g, z, indexing="ij")
    return np.stack([a.ravel(), b.ravel(), c.ravel()], 1)


# --- cells for the discharge step (tests/test_early_stop.py and the workflow-level tests)


def synthetic_cell(pos, kind, L):
    """A minimal cell dataset, the input of :func:`tpmsflow.discharge.run_discharge`: spheres
    of diameter :data:`~tpmsflow.params.D_PARTICLE` at ``pos`` (N, 3) [m] with ``kind`` (N,)
    (0: powder, 1: frozen shell) in a cell of edge ``L`` [m]; geometry "synthetic", seed 0,
    shell rule "none"."""
    import xarray as xr

    n = len(pos)
    return xr.Dataset(
        {"position": (("particle", "axis"), np.asarray(pos, float)),
         "radius": ("particle", np.full(n, D_PARTICLE / 2)),
         "kind": ("particle", np.asarray(kind, np.int8))},
        coords={"axis": ["x", "y", "z"]},
        attrs={"L": L, "geometry": "synthetic", "seed": 0, "shell_rule": "none"},
    )


def lattice(n_side, spacing, centre=(0.0, 0.0, 0.0)):
    """n_side^3 points of a simple cubic lattice of ``spacing`` [m] centred on ``centre`` [m];
    returns (n_side^3, 3) positions [m]."""
    g = (np.arange(n_side) - (n_side - 1) / 2) * spacing
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return p + np.asarray(centre)
